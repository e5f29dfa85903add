//! Power drive electronics level 3 (paper section 5.3): field-oriented dq current
//! control on an ideal voltage source limited by the DC bus. Level 4 ([`crate::pwm`])
//! samples the same loops once per carrier period.

use crate::dq::{abc_to_dq_at, dq_to_abc_at, linear_voltage_limit};
use crate::params::{FieldOrientedDriveParams, PmsmParams};
use crate::ports::{DriveOutput, MotorFeedback, PowerDrive};

/// Level 3: field-oriented current control. The torque demand sets `i_q* = τ*/(1.5·p·ψ_m)`
/// with `i_d* = 0`; a PI loop per axis (gains `K_p = L·ω_c`, `K_i = R·ω_c`, which cancel the
/// winding's R/L pole and leave a first-order loop of bandwidth ω_c), with the back-EMF and
/// cross-coupling fed forward, gives the dq voltage; it is limited to the inverter's linear
/// range `V_dc/√3` (the integrators stop while limited), then turned into phase voltages by
/// the inverse Park and Clarke transforms and applied by an ideal source.
#[derive(Clone, Copy, Debug)]
pub struct FieldOrientedDrive {
    pole_pairs: f64,
    ld_h: f64,
    lq_h: f64,
    flux_wb: f64,
    kp: [f64; 2],
    ki: [f64; 2],
    voltage_limit_v: f64,
    integral_v: [f64; 2],
    bandwidth_rad_s: f64,
}

impl FieldOrientedDrive {
    /// From validated current-loop and machine records (the gains need the motor's R and L).
    pub fn new(pde: &FieldOrientedDriveParams, motor: &PmsmParams) -> Self {
        let w = pde.current_loop_bandwidth_rad_s;
        let r = motor.stator_resistance_ohm;
        let (ld, lq) = (motor.d_inductance_h, motor.q_inductance_h);
        FieldOrientedDrive {
            pole_pairs: f64::from(motor.pole_pairs),
            ld_h: ld,
            lq_h: lq,
            flux_wb: motor.flux_linkage_wb,
            kp: [ld * w, lq * w],
            ki: [r * w, r * w],
            voltage_limit_v: linear_voltage_limit(pde.dc_bus_voltage_v),
            integral_v: [0.0; 2],
            bandwidth_rad_s: w,
        }
    }
}

impl FieldOrientedDrive {
    /// One control update of length `dt` (s): the dq voltage to apply, already limited to
    /// the inverter's linear range.
    pub fn voltage_dq(&mut self, torque_demand_n_m: f64, feedback: MotorFeedback, dt: f64) -> [f64; 2] {
        let sin_cos = (self.pole_pairs * feedback.rotor_angle_rad).sin_cos();
        self.voltage_dq_at(torque_demand_n_m, feedback, sin_cos, dt)
    }

    /// [`FieldOrientedDrive::voltage_dq`] with the sensed rotor angle's `(sin θ_e, cos θ_e)`.
    fn voltage_dq_at(
        &mut self,
        torque_demand_n_m: f64,
        feedback: MotorFeedback,
        sin_cos: (f64, f64),
        dt: f64,
    ) -> [f64; 2] {
        let w_e = self.pole_pairs * feedback.rotor_speed_rad_s;
        let i = abc_to_dq_at(feedback.phase_currents_a, sin_cos);
        let reference = self.current_reference_dq(torque_demand_n_m);
        let error = [reference[0] - i[0], reference[1] - i[1]];
        let feedforward = [-w_e * self.lq_h * i[1], w_e * (self.ld_h * i[0] + self.flux_wb)];
        let v_pi = |k: usize| self.kp[k] * error[k] + self.integral_v[k] + feedforward[k];
        let mut v = [v_pi(0), v_pi(1)];
        let magnitude = (v[0] * v[0] + v[1] * v[1]).sqrt();
        if magnitude > self.voltage_limit_v {
            let scale = self.voltage_limit_v / magnitude;
            v = [v[0] * scale, v[1] * scale];
        } else {
            for ((integral, ki), e) in self.integral_v.iter_mut().zip(self.ki).zip(error) {
                *integral += ki * e * dt;
            }
        }
        v
    }

    /// The dq current asked for a torque: `i_d* = 0`, `i_q* = τ*/(1.5·p·ψ_m)`, A.
    pub fn current_reference_dq(&self, torque_demand_n_m: f64) -> [f64; 2] {
        [0.0, torque_demand_n_m / (1.5 * self.pole_pairs * self.flux_wb)]
    }

    /// Motor pole pairs.
    pub fn pole_pairs(&self) -> f64 {
        self.pole_pairs
    }

    /// Bandwidth of the current loops, rad/s: sampled at the physics step, which must resolve it.
    pub fn bandwidth_rad_s(&self) -> f64 {
        self.bandwidth_rad_s
    }
}

impl PowerDrive for FieldOrientedDrive {
    fn step(&mut self, torque_demand_n_m: f64, feedback: MotorFeedback, dt: f64) -> DriveOutput {
        let sin_cos = (self.pole_pairs * feedback.rotor_angle_rad).sin_cos();
        let v = self.voltage_dq_at(torque_demand_n_m, feedback, sin_cos, dt);
        DriveOutput::PhaseVoltages { volts: dq_to_abc_at(v, sin_cos) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dq::abc_to_dq;
    use crate::params::{RawMotorParams as MotorParams, RawPdeParams as PdeParams};

    fn motor_params() -> MotorParams {
        MotorParams {
            level: 2,
            rotor_inertia_kg_m2: 1.5e-4,
            pole_pairs: Some(4),
            stator_resistance_ohm: Some(0.2),
            d_inductance_h: Some(1.0e-3),
            q_inductance_h: Some(1.0e-3),
            flux_linkage_wb: Some(0.05),
            losses: None,
        }
    }

    /// A level-3 drive (ω_c = 2000 rad/s) on a bus of `dc_bus_v`, and its level-2 motor.
    fn drive_and_motor(dc_bus_v: f64) -> (FieldOrientedDrive, crate::motor::PmsmDq) {
        let pde = PdeParams {
            level: 3,
            current_loop_bandwidth_rad_s: Some(2000.0),
            dc_bus_voltage_v: Some(dc_bus_v),
            ..PdeParams::default()
        };
        let mp = motor_params();
        (FieldOrientedDrive::new(&pde.loops(), &mp.machine()), crate::motor::PmsmDq::from_params(&mp))
    }

    fn run_current_loop(speed_rad_s: f64, torque_demand: f64, dc_bus_v: f64, steps: usize) -> (Vec<f64>, f64) {
        use crate::ports::{Motor, ShaftState};
        let (mut drive, mut motor) = drive_and_motor(dc_bus_v);
        let mut shaft = ShaftState { angle_rad: 0.3, speed_rad_s };
        let dt = 1e-6;
        let mut iq = Vec::with_capacity(steps);
        let mut torque = 0.0;
        for _ in 0..steps {
            let feed = drive.step(torque_demand, motor.feedback(shaft), dt);
            torque = motor.step(feed, shaft, dt).torque_n_m;
            shaft.angle_rad += speed_rad_s * dt;
            iq.push(motor.currents_dq_a()[1]);
        }
        (iq, torque)
    }

    /// PI gains L·ω_c, R·ω_c cancel the R/L pole: i_q follows i_q* as 1 − e^{−ω_c·t},
    /// whatever the speed (back-EMF and cross-coupling fed forward).
    #[test]
    fn level_3_current_loop_is_first_order_at_its_bandwidth() {
        for speed in [0.0, 300.0] {
            let (iq, torque) = run_current_loop(speed, 3.0, 270.0, 5_000);
            let target = 3.0 / (1.5 * 4.0 * 0.05);
            for (k, &i) in iq.iter().enumerate() {
                let t = (k + 1) as f64 * 1e-6;
                let expected = target * (1.0 - (-2000.0 * t).exp());
                assert!((i - expected).abs() < 0.01 * target, "speed {speed}, t {t}: {i} vs {expected}");
            }
            assert!((torque - 3.0).abs() < 0.01 * 3.0, "torque {torque}");
        }
    }

    /// On a low DC bus at speed the back-EMF eats the voltage: the applied dq voltage never
    /// exceeds V_dc/√3 and sits at it while the demand is out of reach; the integrators do
    /// not wind up, so once the demand is reachable again the voltage leaves the limit at
    /// once and the current settles on the new demand.
    #[test]
    fn level_3_voltage_is_limited_by_the_dc_bus_without_windup() {
        use crate::ports::{Motor, ShaftState};
        let dc_bus = 108.0;
        let (mut drive, mut motor) = drive_and_motor(dc_bus);
        let speed = 300.0; // ω_e = 1200 rad/s: back-EMF ψ·ω_e = 60 V of the 62.4 V available
        let mut shaft = ShaftState { angle_rad: 0.0, speed_rad_s: speed };
        let (dt, v_max) = (1e-6, dc_bus / 3f64.sqrt());
        let mut step = |demand: f64, shaft: &mut ShaftState| {
            let feed = drive.step(demand, motor.feedback(*shaft), dt);
            let DriveOutput::PhaseVoltages { volts } = feed else { panic!("torque from a dq drive") };
            let v = abc_to_dq(volts, 4.0 * shaft.angle_rad);
            motor.step(feed, *shaft, dt);
            shaft.angle_rad += speed * dt;
            (v[0].hypot(v[1]), motor.currents_dq_a()[1])
        };
        let mut last = (0.0, 0.0);
        for _ in 0..50_000 {
            last = step(3.0, &mut shaft); // asks 10 A of i_q: out of reach
            assert!(last.0 <= v_max * (1.0 + 1e-12), "{} V over the limit {v_max} V", last.0);
        }
        assert!((last.0 - v_max).abs() < 1e-9 * v_max, "not at the limit: {} V", last.0);
        assert!(last.1 < 9.0, "i_q {} A: should be held back by the bus", last.1);
        // A reachable demand again: 1 N·m, 3.33 A. A wound-up integrator (50 ms of a 6.7 A
        // error at K_i = R·ω_c is ~130 V) would pin the voltage at the limit for ~0.1 s; here
        // it leaves the limit within 1 ms. The last bit of error then decays with the
        // winding's own L/R = 5 ms (the pole the PI cancels only for reference changes).
        let target = 1.0 / (1.5 * 4.0 * 0.05);
        for _ in 0..1_000 {
            last = step(1.0, &mut shaft);
        }
        assert!(last.0 < v_max * (1.0 - 1e-3), "still at the voltage limit after 1 ms: wound up");
        for _ in 0..30_000 {
            last = step(1.0, &mut shaft);
        }
        assert!((last.1 - target).abs() < 0.01 * target, "i_q {} A vs {target} A", last.1);
    }
}
