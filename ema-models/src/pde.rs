//! Power drive electronics (paper section 5.3). Level 1 passes the torque demand
//! straight to the motor; level 2 gives the torque the second-order dynamics of a
//! closed current loop, `τ'' + 2ζω τ' + ω² τ = ω² τ_demand`, integrated exactly for a
//! demand held over the step (zero-order hold), so any step size is stable and
//! accurate. Level 3 is field-oriented dq current control on an ideal voltage source;
//! level 4 (in [`crate::pwm`]) switches a two-level inverter by PWM.

use crate::foc::FieldOrientedDrive;
use crate::params::{MotorParams, PdeParams};
use crate::ports::{DriveOutput, MotorFeedback, PowerDrive};
use crate::pwm::PwmInverterDrive;

/// Level 1: no dynamics.
#[derive(Clone, Copy, Debug, Default)]
pub struct IdealDrive;

impl PowerDrive for IdealDrive {
    fn step(&mut self, torque_demand_n_m: f64, _feedback: MotorFeedback, _dt: f64) -> DriveOutput {
        DriveOutput::Torque { torque_n_m: torque_demand_n_m }
    }
}

/// Level 2: the torque follows the demand through the closed current loop's
/// second-order dynamics.
#[derive(Clone, Copy, Debug)]
pub struct SecondOrderDrive {
    natural_frequency_rad_s: f64,
    damping_ratio: f64,
    torque_n_m: f64,
    torque_rate_n_m_s: f64,
    /// Transition matrix for `cached_dt` (rows: τ, τ').
    phi: [[f64; 2]; 2],
    cached_dt: f64,
}

impl SecondOrderDrive {
    /// A drive at rest with the given current-loop natural frequency and damping.
    pub fn new(natural_frequency_rad_s: f64, damping_ratio: f64) -> Self {
        SecondOrderDrive {
            natural_frequency_rad_s,
            damping_ratio,
            torque_n_m: 0.0,
            torque_rate_n_m_s: 0.0,
            phi: [[1.0, 0.0], [0.0, 1.0]],
            cached_dt: 0.0,
        }
    }

    /// `exp(A·dt)` for `A = [[0, 1], [−ω², −2ζω]]`, in closed form for each damping case.
    fn transition(w: f64, z: f64, dt: f64) -> [[f64; 2]; 2] {
        let decay = (-z * w * dt).exp();
        // With s = −ζω ± λ (λ real or imaginary): Φ = e^{−ζωt}[c + ζω·S, S; −ω²·S, c − ζω·S],
        // where c = cosh(λt) or cos, S = sinh(λt)/λ or sin/λ, or t when critically damped.
        let (c, s) = if (z - 1.0).abs() < 1e-9 {
            (1.0, dt)
        } else if z < 1.0 {
            let wd = w * (1.0 - z * z).sqrt();
            ((wd * dt).cos(), (wd * dt).sin() / wd)
        } else {
            // Overdamped: e^{−ζωt}·cosh(λt) and e^{−ζωt}·sinh(λt) as sums of decaying
            // exponentials (λ < ζω), so a long step gives 0, not 0·∞.
            let l = w * (z * z - 1.0).sqrt();
            let (slow, fast) = ((-(z * w - l) * dt).exp(), (-(z * w + l) * dt).exp());
            let (c, s) = (0.5 * (slow + fast), 0.5 * (slow - fast) / l);
            return [[c + z * w * s, s], [-w * w * s, c - z * w * s]];
        };
        [[decay * (c + z * w * s), decay * s], [-decay * w * w * s, decay * (c - z * w * s)]]
    }
}

impl PowerDrive for SecondOrderDrive {
    fn step(&mut self, torque_demand_n_m: f64, _feedback: MotorFeedback, dt: f64) -> DriveOutput {
        if dt != self.cached_dt {
            self.phi = Self::transition(self.natural_frequency_rad_s, self.damping_ratio, dt);
            self.cached_dt = dt;
        }
        // Exact for a held demand: the state relaxes towards (demand, 0) through Φ.
        let e0 = self.torque_n_m - torque_demand_n_m;
        let e1 = self.torque_rate_n_m_s;
        self.torque_n_m = torque_demand_n_m + self.phi[0][0] * e0 + self.phi[0][1] * e1;
        self.torque_rate_n_m_s = self.phi[1][0] * e0 + self.phi[1][1] * e1;
        DriveOutput::Torque { torque_n_m: self.torque_n_m }
    }
}

/// The drive chosen by the configuration.
#[derive(Clone, Copy, Debug)]
pub enum PdeModel {
    /// Level 1.
    Ideal(IdealDrive),
    /// Level 2.
    SecondOrder(SecondOrderDrive),
    /// Level 3.
    FieldOriented(FieldOrientedDrive),
    /// Level 4.
    Pwm(PwmInverterDrive),
}

impl PdeModel {
    /// The model for validated drive and motor records (levels 3–4 need the motor's R, L, p,
    /// ψ; validation pairs them with a dq motor, and a torque source leaves them ideal).
    pub fn from_params(params: &PdeParams, motor: &MotorParams) -> Self {
        match (params, motor.machine()) {
            (PdeParams::L2(p), _) => PdeModel::SecondOrder(SecondOrderDrive::new(
                p.current_loop_natural_frequency_rad_s,
                p.current_loop_damping_ratio,
            )),
            (PdeParams::L3(p), Some(m)) => PdeModel::FieldOriented(FieldOrientedDrive::new(p, m)),
            (PdeParams::L4(p), Some(m)) => PdeModel::Pwm(PwmInverterDrive::new(p, m)),
            _ => PdeModel::Ideal(IdealDrive),
        }
    }
}

impl PdeModel {
    /// The field-oriented current loops of levels 3–4.
    pub fn current_loops_mut(&mut self) -> Option<&mut FieldOrientedDrive> {
        match self {
            PdeModel::FieldOriented(d) => Some(d),
            PdeModel::Pwm(d) => Some(d.control_mut()),
            _ => None,
        }
    }

    /// Run on a DC bus of `dc_bus_v` (V) from the next step on (levels 3–4; the others take a
    /// torque and ignore it).
    pub fn set_dc_bus_voltage(&mut self, dc_bus_v: f64) {
        match self {
            PdeModel::FieldOriented(d) => d.set_dc_bus_voltage(dc_bus_v),
            PdeModel::Pwm(d) => d.set_dc_bus_voltage(dc_bus_v),
            _ => {}
        }
    }

    /// Fastest rate the physics step must resolve, rad/s (0 when none), and what it is: the
    /// bandwidth of the current loop that level 3 samples at the step, or level 4's carrier.
    pub fn fastest_rate_rad_s(&self) -> (f64, &'static str) {
        match self {
            PdeModel::FieldOriented(d) => (d.bandwidth_rad_s(), "current loop sampled at the step"),
            PdeModel::Pwm(d) => (d.carrier_rad_s(), "PWM carrier"),
            _ => (0.0, "drive"),
        }
    }
}

impl PowerDrive for PdeModel {
    fn step(&mut self, torque_demand_n_m: f64, feedback: MotorFeedback, dt: f64) -> DriveOutput {
        match self {
            PdeModel::Ideal(drive) => drive.step(torque_demand_n_m, feedback, dt),
            PdeModel::SecondOrder(drive) => drive.step(torque_demand_n_m, feedback, dt),
            PdeModel::FieldOriented(drive) => drive.step(torque_demand_n_m, feedback, dt),
            PdeModel::Pwm(drive) => drive.step(torque_demand_n_m, feedback, dt),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn torque(out: DriveOutput) -> f64 {
        match out {
            DriveOutput::Torque { torque_n_m } => torque_n_m,
            DriveOutput::PhaseVoltages { .. } => panic!("voltages from a torque drive"),
        }
    }

    const FB: MotorFeedback =
        MotorFeedback { phase_currents_a: [0.0; 3], rotor_angle_rad: 0.0, rotor_speed_rad_s: 0.0 };

    /// Unit-step response of ω²/(s² + 2ζωs + ω²), textbook closed forms.
    fn closed_form(w: f64, z: f64, t: f64) -> f64 {
        if z < 1.0 {
            let wd = w * (1.0 - z * z).sqrt();
            1.0 - (-z * w * t).exp() * ((wd * t).cos() + z / (1.0 - z * z).sqrt() * (wd * t).sin())
        } else if z == 1.0 {
            1.0 - (-w * t).exp() * (1.0 + w * t)
        } else {
            let r = (z * z - 1.0).sqrt();
            let (s1, s2) = (-w * (z - r), -w * (z + r));
            1.0 + (s2 * (s1 * t).exp() - s1 * (s2 * t).exp()) / (s1 - s2)
        }
    }

    #[test]
    fn level_2_step_response_is_the_second_order_closed_form() {
        for &(w, z) in &[(6283.0, 0.7), (3000.0, 1.0), (2000.0, 1.8), (5000.0, 0.2)] {
            for &dt in &[1e-6, 1e-5, 1e-4] {
                let mut drive = SecondOrderDrive::new(w, z);
                let mut t = 0.0;
                for _ in 0..(2e-2 / dt) as usize {
                    let out = torque(drive.step(2.5, FB, dt));
                    t += dt;
                    let expected = 2.5 * closed_form(w, z, t);
                    assert!((out - expected).abs() < 1e-9, "w {w} z {z} dt {dt} t {t}: {out} vs {expected}");
                }
            }
        }
    }

    /// Overshoot of a second-order step: exp(−πζ/√(1−ζ²)).
    #[test]
    fn level_2_overshoot_matches_the_damping_ratio() {
        let (w, z) = (4000.0, 0.5);
        let mut drive = SecondOrderDrive::new(w, z);
        let peak = (0..20_000).map(|_| torque(drive.step(1.0, FB, 1e-6))).fold(f64::MIN, f64::max);
        let expected = 1.0 + (-std::f64::consts::PI * z / (1.0 - z * z).sqrt()).exp();
        assert!((peak - expected).abs() < 1e-4, "{peak} vs {expected}");
    }

    /// The stiffest, most damped loop the ranges allow (1e5 rad/s, ζ = 10) held over the
    /// longest step (1 s): the state settles on the demand, nothing overflows.
    #[test]
    fn level_2_takes_the_extreme_in_range_loop_over_a_long_step() {
        let mut drive = SecondOrderDrive::new(1e5, 10.0);
        for _ in 0..3 {
            assert_eq!(torque(drive.step(2.5, FB, 1.0)), 2.5);
        }
        assert!(drive.torque_rate_n_m_s.is_finite());
    }

    #[test]
    fn level_1_passes_the_demand_through() {
        assert_eq!(torque(IdealDrive.step(-3.0, FB, 1e-4)), -3.0);
    }
}
