//! The figures a Monte-Carlo campaign judges a run by, gathered per cycle without
//! allocating: each actuator's peak force and current, the time the gimbal spent against a
//! hard stop, and with a vehicle the peak attitude error (rotation from the initial
//! attitude) and the peak body rate.

use serde::Serialize;

use crate::signals::Snapshot;

/// What a run's actuators and vehicle reached.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct RunMetrics {
    /// Largest force magnitude of each actuator on its load, N.
    pub peak_force_n: [f64; 2],
    /// Largest motor current amplitude of each actuator, A (0 for a torque-source motor).
    pub peak_current_a: [f64; 2],
    /// Model time with the true gimbal angle on either axis at or beyond the hard stop, s.
    pub hard_stop_time_s: f64,
    /// Largest rotation of the vehicle from its initial attitude, deg (a vehicle only).
    pub peak_attitude_error_deg: Option<f64>,
    /// Largest body rate magnitude, deg/s (a vehicle only).
    pub peak_rate_deg_s: Option<f64>,
}

/// Gathers [`RunMetrics`] cycle by cycle.
#[derive(Clone, Copy, Debug)]
pub struct MetricsAccumulator {
    metrics: RunMetrics,
    hard_stop_rad: f64,
    period_s: f64,
    /// The vehicle's initial attitude `[w, x, y, z]` (body to world), with a vehicle.
    initial_attitude: Option<[f64; 4]>,
}

impl MetricsAccumulator {
    /// Counting time beyond `hard_stop_deg`, one `period_s` per cycle; a vehicle's attitude
    /// error measured from `initial_attitude`.
    pub fn new(hard_stop_deg: f64, period_s: f64, initial_attitude: Option<[f64; 4]>) -> Self {
        let metrics = RunMetrics {
            peak_attitude_error_deg: initial_attitude.map(|_| 0.0),
            peak_rate_deg_s: initial_attitude.map(|_| 0.0),
            ..RunMetrics::default()
        };
        MetricsAccumulator { metrics, hard_stop_rad: hard_stop_deg.to_radians(), period_s, initial_attitude }
    }

    /// One cycle's end state.
    pub fn observe(&mut self, s: &Snapshot) {
        let m = &mut self.metrics;
        for k in 0..2 {
            m.peak_force_n[k] = m.peak_force_n[k].max(s.ema[k].force_n.abs());
            m.peak_current_a[k] = m.peak_current_a[k].max(s.ema[k].motor_current_a.abs());
        }
        if s.gimbal_true_rad.iter().any(|a| a.abs() >= self.hard_stop_rad) {
            m.hard_stop_time_s += self.period_s;
        }
        if let (Some(q0), Some(v)) = (self.initial_attitude, s.vehicle.as_ref()) {
            let angle = rotation_between_deg(q0, v.attitude_wb);
            let rate = v.rate_b_rad_s.iter().map(|w| w * w).sum::<f64>().sqrt().to_degrees();
            m.peak_attitude_error_deg = m.peak_attitude_error_deg.map(|p| p.max(angle));
            m.peak_rate_deg_s = m.peak_rate_deg_s.map(|p| p.max(rate));
        }
    }

    /// The figures so far.
    pub fn metrics(&self) -> RunMetrics {
        self.metrics
    }
}

/// The angle of the rotation taking attitude `a` to `b` (unit quaternions `[w, x, y, z]`),
/// deg: 2·acos(|a·b|).
pub fn rotation_between_deg(a: [f64; 4], b: [f64; 4]) -> f64 {
    let dot: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
    2.0 * dot.abs().min(1.0).acos().to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rotation_between_two_attitudes_is_their_relative_angle() {
        let id = [1.0, 0.0, 0.0, 0.0];
        // 30 deg about z: [cos 15°, 0, 0, sin 15°]; q and -q are the same attitude.
        let h = 15f64.to_radians();
        let q = [h.cos(), 0.0, 0.0, h.sin()];
        assert!((rotation_between_deg(id, q) - 30.0).abs() < 1e-9);
        assert!((rotation_between_deg(id, q.map(|c| -c)) - 30.0).abs() < 1e-9);
        assert_eq!(rotation_between_deg(q, q), 0.0);
    }

    #[test]
    fn peaks_and_hard_stop_time_accumulate() {
        let mut acc = MetricsAccumulator::new(5.0, 0.001, None);
        let mut s = Snapshot::default();
        s.ema[0].force_n = -1200.0;
        s.ema[1].motor_current_a = 7.5;
        s.gimbal_true_rad = [5.1f64.to_radians(), 0.0];
        acc.observe(&s);
        s.ema[0].force_n = 300.0;
        s.gimbal_true_rad = [0.0, -4.9f64.to_radians()];
        acc.observe(&s);
        let m = acc.metrics();
        assert_eq!(m.peak_force_n, [1200.0, 0.0]);
        assert_eq!(m.peak_current_a, [0.0, 7.5]);
        assert!((m.hard_stop_time_s - 0.001).abs() < 1e-15);
        assert_eq!(m.peak_attitude_error_deg, None);
    }
}
