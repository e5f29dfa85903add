//! Power drive electronics level 3 (paper section 5.3): field-oriented dq current
//! control on an ideal voltage source limited by the DC bus. Level 4 ([`crate::pwm`])
//! samples the same loops once per carrier period.

use crate::dq::{abc_to_dq_at, dq_to_abc_at, linear_voltage_limit};
use crate::params::{FieldOrientedDriveParams, PmsmParams};
use crate::ports::{DriveOutput, MotorFeedback, PowerDrive};

/// Level 3: field-oriented current control. The torque demand sets the dq current
/// reference ([`FieldOrientedDrive::current_reference_dq`]: field weakening, the current
/// limit with d-axis priority, the reluctance torque of a salient machine); a PI loop per
/// axis (gains `K_p = L·ω_c`, `K_i = R·ω_c`, which cancel the winding's R/L pole and leave a
/// first-order loop of bandwidth ω_c), with the back-EMF and cross-coupling fed forward,
/// gives the dq voltage; it is limited to the inverter's linear range `V_dc/√3` (the
/// integrators stop while limited), then turned into phase voltages by the inverse Park and
/// Clarke transforms and applied by an ideal source.
#[derive(Clone, Copy, Debug)]
pub struct FieldOrientedDrive {
    pole_pairs: f64,
    ld_h: f64,
    lq_h: f64,
    flux_wb: f64,
    kp: [f64; 2],
    ki: [f64; 2],
    resistance_ohm: f64,
    voltage_limit_v: f64,
    /// `|i_dq|` limit, A (infinite without one).
    current_limit_a: f64,
    field_weakening: bool,
    integral_v: [f64; 2],
    bandwidth_rad_s: f64,
    /// The reference of the last control update, A.
    reference_a: [f64; 2],
}

/// Share of the linear voltage range the field weakening plans the steady state for: the
/// rest is the current loops' headroom for changing the current.
pub const FIELD_WEAKENING_VOLTAGE_SHARE: f64 = 0.95;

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
            resistance_ohm: r,
            voltage_limit_v: linear_voltage_limit(pde.dc_bus_voltage_v),
            current_limit_a: pde.current_limit_a.unwrap_or(f64::INFINITY),
            field_weakening: pde.field_weakening,
            integral_v: [0.0; 2],
            bandwidth_rad_s: w,
            reference_a: [0.0; 2],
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
        let reference = self.current_reference_dq(torque_demand_n_m, w_e);
        self.reference_a = reference;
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

    /// The dq current asked for a torque at the electrical speed `w_e` (rad/s), A:
    /// - `i_d* = 0`, or with field weakening the largest `i_d ≤ 0` whose steady-state voltage
    ///   `v_d = R·i_d − ω_e·L_q·i_q`, `v_q = R·i_q + ω_e·(L_d·i_d + ψ_m)` fits
    ///   [`FIELD_WEAKENING_VOLTAGE_SHARE`] of the linear range for the `i_q` of the demand
    ///   (the root of that quadratic in `i_d`; the voltage's minimum when no `i_d` reaches it);
    /// - the current limit with the d axis first: `|i_d*| ≤ I_max`, `|i_q*| ≤ √(I_max² − i_d*²)`;
    /// - `i_q* = τ*/(1.5·p·(ψ_m + (L_d − L_q)·i_d*))`, the reluctance torque counted, so the
    ///   machine gives the demand (not more) while it is within the limits.
    pub fn current_reference_dq(&self, torque_demand_n_m: f64, w_e: f64) -> [f64; 2] {
        let (ld, lq, psi, r) = (self.ld_h, self.lq_h, self.flux_wb, self.resistance_ohm);
        let i_max = self.current_limit_a;
        let k_t = 1.5 * self.pole_pairs;
        let mut i_d = 0.0;
        if self.field_weakening {
            let i_q = (torque_demand_n_m / (k_t * psi)).clamp(-i_max, i_max);
            let v = FIELD_WEAKENING_VOLTAGE_SHARE * self.voltage_limit_v;
            // |v|² = V² as a·i_d² + b·i_d + c = 0.
            let a = r * r + (w_e * ld).powi(2);
            let b = 2.0 * (-r * w_e * lq * i_q + (r * i_q + w_e * psi) * w_e * ld);
            let c = (w_e * lq * i_q).powi(2) + (r * i_q + w_e * psi).powi(2) - v * v;
            if a > 0.0 && c > 0.0 {
                let disc = b * b - 4.0 * a * c;
                let root = if disc >= 0.0 { (-b + disc.sqrt()) / (2.0 * a) } else { -b / (2.0 * a) };
                i_d = root.clamp(-i_max, 0.0);
            }
        }
        let i_q_max = (i_max * i_max - i_d * i_d).max(0.0).sqrt();
        // A machine with L_d > L_q loses flux to a negative i_d: keep the torque constant's sign.
        let flux = (psi + (ld - lq) * i_d).max(0.1 * psi);
        let i_q = (torque_demand_n_m / (k_t * flux)).clamp(-i_q_max, i_q_max);
        [i_d, i_q]
    }

    /// Run on a DC bus of `dc_bus_v` (V) from now on: the voltage limit `V_dc/√3` follows it.
    pub fn set_dc_bus_voltage(&mut self, dc_bus_v: f64) {
        self.voltage_limit_v = linear_voltage_limit(dc_bus_v);
    }

    /// The current limit from now on, A (a derating).
    pub fn set_current_limit_a(&mut self, limit_a: f64) {
        self.current_limit_a = limit_a;
    }

    /// The configured current limit, A (infinite without one).
    pub fn current_limit_a(&self) -> f64 {
        self.current_limit_a
    }

    /// The current reference of the last control update, A.
    pub fn last_reference_dq(&self) -> [f64; 2] {
        self.reference_a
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
        // The phase voltages are held over the step while the rotor turns by ω_e·dt: turned
        // out at the step's mid-angle, their dq mean has the intended direction (the delay
        // compensation of digital drives; without it the vector lags by ω_e·dt/2).
        let mid = (self.pole_pairs * (feedback.rotor_angle_rad + 0.5 * feedback.rotor_speed_rad_s * dt)).sin_cos();
        DriveOutput::PhaseVoltages { volts: dq_to_abc_at(v, mid) }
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

    /// A level-3 drive (ω_c = 2000 rad/s) on a bus of `dc_bus_v`, without field weakening
    /// or a current limit, and its level-2 motor.
    fn drive_and_motor(dc_bus_v: f64) -> (FieldOrientedDrive, crate::motor::PmsmDq) {
        let pde = PdeParams {
            level: 3,
            current_loop_bandwidth_rad_s: Some(2000.0),
            dc_bus_voltage_v: Some(dc_bus_v),
            field_weakening: false,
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

    /// A level-3 drive with the given limit and field weakening, on the motor of `mp`.
    fn limited_drive(mp: &MotorParams, dc_bus_v: f64, limit_a: Option<f64>, fw: bool) -> FieldOrientedDrive {
        let pde = PdeParams {
            level: 3,
            current_loop_bandwidth_rad_s: Some(2000.0),
            dc_bus_voltage_v: Some(dc_bus_v),
            current_limit_a: limit_a,
            field_weakening: fw,
            ..PdeParams::default()
        };
        FieldOrientedDrive::new(&pde.loops(), &mp.machine())
    }

    /// Runs `drive` on the level-2 motor of `mp` at a fixed speed; returns the last dq
    /// currents, torque and the largest applied dq voltage.
    fn settle(
        drive: &mut FieldOrientedDrive,
        mp: &MotorParams,
        speed: f64,
        demand: f64,
        steps: usize,
    ) -> ([f64; 2], f64, f64) {
        use crate::ports::{Motor, ShaftState};
        let mut motor = crate::motor::PmsmDq::from_params(mp);
        let p = f64::from(mp.pole_pairs.unwrap());
        let mut shaft = ShaftState { angle_rad: 0.1, speed_rad_s: speed };
        let (mut torque, mut v_max) = (0.0, 0.0f64);
        for _ in 0..steps {
            let feed = drive.step(demand, motor.feedback(shaft), 1e-6);
            let DriveOutput::PhaseVoltages { volts } = feed else { panic!("torque from a dq drive") };
            let v = abc_to_dq(volts, p * shaft.angle_rad);
            v_max = v_max.max(v[0].hypot(v[1]));
            torque = motor.step(feed, shaft, 1e-6).torque_n_m;
            shaft.angle_rad += speed * 1e-6;
        }
        (motor.currents_dq_a(), torque, v_max)
    }

    /// At standstill a demand of 10 N·m asks 33.3 A of i_q (K_t = 1.5·4·0.05 = 0.3 N·m/A);
    /// a 10 A limit holds the current vector at 10 A, all of it on q (no field weakening
    /// needed at rest), so the machine gives K_t·10 A = 3 N·m.
    #[test]
    fn the_current_limit_saturates_the_torque_demand() {
        let mp = motor_params();
        let mut drive = limited_drive(&mp, 270.0, Some(10.0), true);
        assert_eq!(drive.current_reference_dq(10.0, 0.0), [0.0, 10.0]);
        assert_eq!(drive.current_reference_dq(-10.0, 0.0), [0.0, -10.0]);
        let (i, torque, _) = settle(&mut drive, &mp, 0.0, 10.0, 20_000);
        assert!(i[0].abs() < 1e-6 && (i[1] - 10.0).abs() < 1e-3, "i_dq {i:?}");
        assert!((torque - 3.0).abs() < 1e-3, "torque {torque}");
    }

    /// The case the bus alone cannot serve (`level_3_voltage_is_limited_by_the_dc_bus_without_windup`:
    /// 10 A of i_q at ω_e = 1200 rad/s on 108 V): field weakening finds the i_d whose
    /// steady-state voltage is 95% of V_dc/√3, and with it the demand is met. Checked
    /// against the machine's own voltage equations at that current, and the motor's torque.
    #[test]
    fn field_weakening_reaches_a_demand_the_bus_alone_cannot() {
        let mp = motor_params();
        let (dc_bus, speed, demand) = (108.0, 300.0, 3.0);
        let mut drive = limited_drive(&mp, dc_bus, None, true);
        let w_e = 4.0 * speed;
        let [i_d, i_q] = drive.current_reference_dq(demand, w_e);
        let (r, l, psi) = (0.2, 1.0e-3, 0.05);
        let v = (r * i_d - w_e * l * i_q).hypot(r * i_q + w_e * (l * i_d + psi));
        let v_lim = dc_bus / 3f64.sqrt();
        assert!(i_d < -1.0, "no field weakening: i_d {i_d} A");
        assert!((v - 0.95 * v_lim).abs() < 1e-9 * v_lim, "steady voltage {v} V vs {} V", 0.95 * v_lim);
        assert!((i_q - demand / 0.3).abs() < 1e-12, "i_q {i_q} A (isotropic: no reluctance torque)");
        let (i, torque, v_max) = settle(&mut drive, &mp, speed, demand, 50_000);
        assert!((i[0] - i_d).abs() < 0.01 * i_q.abs() && (i[1] - i_q).abs() < 0.01 * i_q, "i_dq {i:?}");
        assert!((torque - demand).abs() < 0.01 * demand, "torque {torque} N·m");
        assert!(v_max <= v_lim * (1.0 + 1e-12), "{v_max} V over {v_lim} V");
    }

    /// With the d axis first: where the field weakening takes 6 A of a 10 A limit, i_q gets
    /// at most √(10² − 6²) = 8 A. And on a salient machine (L_d = 0.8 mH < L_q = 1.0 mH) the
    /// reluctance torque of that negative i_d, 1.5·p·(L_d − L_q)·i_d·i_q, is counted in
    /// i_q*: the machine gives the demand, not more.
    #[test]
    fn the_d_axis_has_priority_and_the_reluctance_torque_is_counted() {
        let mut mp = motor_params();
        mp.d_inductance_h = Some(0.8e-3);
        let (dc_bus, demand) = (108.0, 2.0);
        let drive = limited_drive(&mp, dc_bus, Some(10.0), true);
        // The speed at which the weakening asks i_d = −6 A for the demand's current.
        let w_e = (1000..30_000)
            .map(f64::from)
            .find(|&w| drive.current_reference_dq(100.0, w)[0] <= -6.0)
            .expect("a speed that weakens the field by 6 A");
        let [i_d, i_q] = drive.current_reference_dq(100.0, w_e);
        assert!((i_d * i_d + i_q * i_q).sqrt() <= 10.0 * (1.0 + 1e-12), "|i| {} A", i_d.hypot(i_q));
        assert!((i_q - (100.0 - i_d * i_d).sqrt()).abs() < 1e-9, "i_q {i_q} A beside i_d {i_d} A");
        // A reachable demand at a speed that weakens the field (no limit): the torque is the demand.
        let mut drive = limited_drive(&mp, dc_bus, None, true);
        let speed = 330.0;
        let [i_d, i_q] = drive.current_reference_dq(demand, 4.0 * speed);
        let reluctance_share = (0.8e-3 - 1.0e-3) * i_d / 0.05;
        assert!(reluctance_share > 0.03, "the reluctance torque would not show: {reluctance_share}, i_d {i_d} A");
        let k_t = 1.5 * 4.0;
        assert!((k_t * (0.05 + (0.8e-3 - 1.0e-3) * i_d) * i_q - demand).abs() < 1e-12);
        let (_, torque, _) = settle(&mut drive, &mp, speed, demand, 50_000);
        assert!((torque - demand).abs() < 0.01 * demand, "torque {torque} N·m vs {demand}");
    }

    /// A drive told its bus is now 108 V (a sagging DC link) behaves as one built on 108 V:
    /// the same voltages, step for step, through the voltage limit of the bus.
    #[test]
    fn the_voltage_limit_follows_the_measured_bus() {
        use crate::ports::{Motor, ShaftState};
        let (mut built, mut motor_a) = drive_and_motor(108.0);
        let (mut told, mut motor_b) = drive_and_motor(270.0);
        told.set_dc_bus_voltage(108.0);
        let mut shaft = ShaftState { angle_rad: 0.0, speed_rad_s: 300.0 };
        let mut limited = 0;
        for _ in 0..20_000 {
            let a = built.step(3.0, motor_a.feedback(shaft), 1e-6);
            let b = told.step(3.0, motor_b.feedback(shaft), 1e-6);
            assert_eq!(a, b);
            let DriveOutput::PhaseVoltages { volts } = a else { panic!("torque from a dq drive") };
            let v = abc_to_dq(volts, 4.0 * (shaft.angle_rad + 0.5 * 300.0 * 1e-6));
            if v[0].hypot(v[1]) > 0.999 * 108.0 / 3f64.sqrt() {
                limited += 1;
            }
            motor_a.step(a, shaft, 1e-6);
            motor_b.step(b, shaft, 1e-6);
            shaft.angle_rad += 300.0 * 1e-6;
        }
        assert!(limited > 10_000, "the 108 V limit held only {limited} steps");
    }
}
