//! Power drive electronics level 4: the current loops of level 3 drive a three-phase
//! two-level inverter by pulse-width modulation, with dead time.
//!
//! - Regular-sampled, centre-aligned PWM: once per carrier period `T_c` the current PI loops
//!   run on the sampled currents (taken at the period start, the middle of the zero vector,
//!   where the ripple crosses its mean) and set a duty per leg for the whole period. The dq
//!   reference is turned into phase references at the rotor angle of the period's middle,
//!   which cancels the half-period lag of the mean voltage behind a rotating reference.
//! - Min-max zero-sequence injection (`v* − (max + min)/2`, equivalent to space-vector PWM)
//!   makes the linear range `V_dc/√3`, level 3's voltage limit.
//! - Each leg is high (its upper switch on) on a window centred in the period,
//!   `[T_c(1 − d)/2, T_c(1 + d)/2]`. Dead time `t_d` delays every turn-on; while both
//!   switches are off the current's free-wheeling diode sets the leg: a current flowing into
//!   the motor (i > 0) holds it low, so the high window shrinks to start `t_d` later; a
//!   current flowing out holds it high, so the window ends `t_d` later. Per period the leg
//!   loses `sign(i)·t_d·V_dc` volt-seconds: the classical dead-time error. Uncompensated,
//!   it is a voltage that flips with the current, which the slow integral of a PI tuned as
//!   `K_i = R·ω_c` cannot follow through a zero crossing; by default (as in EMA drives) the
//!   drive adds `sign(i*)·t_d·f_c·V_dc` to each leg's reference, by the reference current.
//! - The switch states are integrated exactly over each physics step: the drive returns the
//!   step's mean leg voltage (volt-seconds / dt), so no edge is lost whatever the step,
//!   and the ripple is resolved as finely as the step resolves the carrier.
//! - The leg voltages are relative to the DC bus midpoint; the motor's floating star point
//!   removes their common mode (the Clarke transform ignores it). Switches and diodes are
//!   ideal (no on-state drop, no switching loss), so the inverter is lossless and the DC bus
//!   delivers exactly what the motor terminals draw. Edges at the boundary of a 100%-duty
//!   period are not given dead time.

use crate::dq::dq_to_abc;
use crate::foc::FieldOrientedDrive;
use crate::params::{PmsmParams, PwmDriveParams};
use crate::ports::{DriveOutput, MotorFeedback, PowerDrive};

/// Overlap of the intervals `[a0, a1]` and `[b0, b1]`, s.
fn overlap(a0: f64, a1: f64, b0: f64, b1: f64) -> f64 {
    (a1.min(b1) - a0.max(b0)).max(0.0)
}

/// A three-phase two-level inverter under regular-sampled centre-aligned PWM.
#[derive(Clone, Copy, Debug)]
pub struct Modulator {
    dc_bus_v: f64,
    carrier_period_s: f64,
    dead_time_s: f64,
    /// Time since the current carrier period started, s.
    time_in_period_s: f64,
    /// Each leg's commanded high window in the current period, s from its start.
    window_s: [[f64; 2]; 3],
    /// Whether a period has been loaded yet.
    started: bool,
}

impl Modulator {
    /// An inverter on `dc_bus_v` switching at `carrier_hz` with `dead_time_s`, before its first period.
    pub fn new(dc_bus_v: f64, carrier_hz: f64, dead_time_s: f64) -> Self {
        Modulator {
            dc_bus_v,
            carrier_period_s: 1.0 / carrier_hz,
            dead_time_s,
            time_in_period_s: 0.0,
            window_s: [[0.0; 2]; 3],
            started: false,
        }
    }

    /// Switch between the rails of a DC bus of `dc_bus_v` (V) from the next step on.
    pub fn set_dc_bus_voltage(&mut self, dc_bus_v: f64) {
        self.dc_bus_v = dc_bus_v;
    }

    /// Carrier period, s.
    pub fn carrier_period_s(&self) -> f64 {
        self.carrier_period_s
    }

    /// Set the duty windows of a new period from phase voltage references, V.
    fn load(&mut self, reference_v: [f64; 3]) {
        let max = reference_v[0].max(reference_v[1]).max(reference_v[2]);
        let min = reference_v[0].min(reference_v[1]).min(reference_v[2]);
        let zero_sequence = -0.5 * (max + min);
        for (window, v) in self.window_s.iter_mut().zip(reference_v) {
            let duty = (0.5 + (v + zero_sequence) / self.dc_bus_v).clamp(0.0, 1.0);
            *window = [0.5 * self.carrier_period_s * (1.0 - duty), 0.5 * self.carrier_period_s * (1.0 + duty)];
        }
    }

    /// The high window of each leg after dead time, for the current's direction.
    fn windows_with_dead_time(&self, currents_a: [f64; 3]) -> [[f64; 2]; 3] {
        let mut out = self.window_s;
        for (w, i) in out.iter_mut().zip(currents_a) {
            let full = w[0] <= 0.0 && w[1] >= self.carrier_period_s;
            if !full {
                if i > 0.0 {
                    w[0] += self.dead_time_s;
                } else if i < 0.0 {
                    w[1] = (w[1] + self.dead_time_s).min(self.carrier_period_s);
                }
            }
        }
        out
    }

    /// Mean leg voltages over a step of `dt` (s), V, relative to the DC bus midpoint.
    /// `currents_a` (positive into the motor) decide the legs during dead time. At each
    /// carrier period start within the step, `sample(elapsed_s)` gives the phase voltage
    /// references for the new period, `elapsed_s` after the step's start.
    pub fn step(&mut self, currents_a: [f64; 3], dt: f64, mut sample: impl FnMut(f64) -> [f64; 3]) -> [f64; 3] {
        let period = self.carrier_period_s;
        // A period boundary closer than this is reached (rounding of accumulated steps).
        let boundary_tolerance = 1e-9 * period;
        let mut windows = self.windows_with_dead_time(currents_a);
        let mut high_s = [0.0; 3];
        let mut elapsed = 0.0;
        while elapsed < dt {
            if !self.started || period - self.time_in_period_s <= boundary_tolerance {
                self.load(sample(elapsed));
                windows = self.windows_with_dead_time(currents_a);
                self.time_in_period_s = 0.0;
                self.started = true;
            }
            let segment = (dt - elapsed).min(period - self.time_in_period_s);
            let (t0, t1) = (self.time_in_period_s, self.time_in_period_s + segment);
            for (h, w) in high_s.iter_mut().zip(windows) {
                *h += overlap(t0, t1, w[0], w[1]);
            }
            self.time_in_period_s = t1;
            elapsed = if segment == dt - elapsed { dt } else { elapsed + segment };
        }
        high_s.map(|h| self.dc_bus_v * (h / dt - 0.5))
    }
}

/// Level 4: level 3's field-oriented current loops, sampled once per carrier period,
/// switching a two-level inverter.
#[derive(Clone, Copy, Debug)]
pub struct PwmInverterDrive {
    control: FieldOrientedDrive,
    modulator: Modulator,
    carrier_hz: f64,
    dead_time_s: f64,
    /// Mean leg voltage added along each reference current's sign, V (0 without compensation).
    dead_time_compensation_v: f64,
}

impl PwmInverterDrive {
    /// From validated level-4 drive and machine records.
    pub fn new(pde: &PwmDriveParams, motor: &PmsmParams) -> Self {
        let carrier_hz = pde.carrier_frequency_hz;
        let (dc_bus_v, dead_time_s) = (pde.current_loops.dc_bus_voltage_v, pde.dead_time_s);
        PwmInverterDrive {
            control: FieldOrientedDrive::new(&pde.current_loops, motor),
            modulator: Modulator::new(dc_bus_v, carrier_hz, dead_time_s),
            carrier_hz,
            dead_time_s,
            dead_time_compensation_v: if pde.dead_time_compensation {
                dead_time_s * carrier_hz * dc_bus_v
            } else {
                0.0
            },
        }
    }

    /// Run on a DC bus of `dc_bus_v` (V) from the next step on: the modulator's rails, the
    /// loops' voltage limit and the dead-time compensation follow the measured bus.
    pub fn set_dc_bus_voltage(&mut self, dc_bus_v: f64) {
        self.modulator.set_dc_bus_voltage(dc_bus_v);
        self.control.set_dc_bus_voltage(dc_bus_v);
        if self.dead_time_compensation_v > 0.0 {
            self.dead_time_compensation_v = self.dead_time_s * self.carrier_hz * dc_bus_v;
        }
    }

    /// The current loops.
    pub fn control_mut(&mut self) -> &mut FieldOrientedDrive {
        &mut self.control
    }

    /// The carrier's angular frequency, rad/s: the physics step must resolve it.
    pub fn carrier_rad_s(&self) -> f64 {
        std::f64::consts::TAU * self.carrier_hz
    }
}

impl PowerDrive for PwmInverterDrive {
    fn step(&mut self, torque_demand_n_m: f64, feedback: MotorFeedback, dt: f64) -> DriveOutput {
        let control = &mut self.control;
        let period = self.modulator.carrier_period_s();
        let compensation_v = self.dead_time_compensation_v;
        let volts = self.modulator.step(feedback.phase_currents_a, dt, |elapsed_s| {
            let v_dq = control.voltage_dq(torque_demand_n_m, feedback, period);
            let mid_period_angle = feedback.rotor_angle_rad + feedback.rotor_speed_rad_s * (elapsed_s + 0.5 * period);
            let theta_e = control.pole_pairs() * mid_period_angle;
            let mut reference_v = dq_to_abc(v_dq, theta_e);
            if compensation_v > 0.0 {
                // By the reference current's sign, which is smooth where the measured one chatters.
                let i_ref = dq_to_abc(control.last_reference_dq(), theta_e);
                for (v, i) in reference_v.iter_mut().zip(i_ref) {
                    if i != 0.0 {
                        *v += compensation_v * i.signum();
                    }
                }
            }
            reference_v
        });
        DriveOutput::PhaseVoltages { volts }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motor::PmsmDq;
    use crate::params::{RawMotorParams as MotorParams, RawPdeParams as PdeParams};
    use crate::ports::{Motor, ShaftState};
    use std::f64::consts::{PI, TAU};

    const VDC: f64 = 270.0;
    const FC: f64 = 20e3;

    /// Complex amplitude of the component at `freq_hz` of a signal sampled every `dt`
    /// (each sample the mean over its step), over a whole number of its periods.
    fn fundamental(samples: &[f64], dt: f64, freq_hz: f64) -> (f64, f64) {
        let (mut re, mut im) = (0.0, 0.0);
        for (k, x) in samples.iter().enumerate() {
            // Exact for step means: integrate cos/sin over the step.
            let (t0, t1) = (k as f64 * dt, (k + 1) as f64 * dt);
            let w = TAU * freq_hz;
            re += x * ((w * t1).sin() - (w * t0).sin()) / w;
            im += x * ((w * t0).cos() - (w * t1).cos()) / w;
        }
        let span = samples.len() as f64 * dt;
        (2.0 * re / span, 2.0 * im / span)
    }

    /// Line-to-neutral voltages of a star with floating neutral.
    fn phase_to_neutral(legs: [f64; 3]) -> [f64; 3] {
        let common = (legs[0] + legs[1] + legs[2]) / 3.0;
        legs.map(|v| v - common)
    }

    /// The volt-seconds of each leg over a period are exactly `(d − ½)·V_dc·T_c` with the duty
    /// the reference asks, whatever the step (here one that does not divide the period).
    #[test]
    fn volt_seconds_per_period_follow_the_duty() {
        let reference = [60.0, -20.0, -30.0];
        // Min-max injection: offset −(60 − 30)/2 = −15 V.
        let expected_mean = reference.map(|v| v - 15.0);
        for dt in [1e-6, 0.7e-6, 3.3e-6] {
            let mut m = Modulator::new(VDC, FC, 0.0);
            let periods = 7.0;
            let steps = (periods / FC / dt).round() as usize;
            let mut volt_seconds = [0.0; 3];
            for _ in 0..steps {
                let v = m.step([0.0; 3], dt, |_| reference);
                for k in 0..3 {
                    volt_seconds[k] += v[k] * dt;
                }
            }
            let span = steps as f64 * dt;
            // The last period may be cut by a fraction of a step; its window is centred, so
            // the mean is exact only over whole periods: compare with a step's worth of slack.
            for k in 0..3 {
                let mean = volt_seconds[k] / span;
                assert!(
                    (mean - expected_mean[k]).abs() < VDC * dt * FC,
                    "dt {dt}, leg {k}: {mean} vs {}",
                    expected_mean[k]
                );
            }
        }
    }

    /// Inside one period, a leg is high exactly on its centred window: step means are 1 or 0
    /// (±V_dc/2) away from the two edges, and each edge step holds the exact fraction.
    #[test]
    fn legs_switch_at_the_centred_window_edges() {
        let dt = 1e-6;
        let mut m = Modulator::new(VDC, FC, 0.0);
        let reference = [50.0, -25.0, -25.0];
        // Min-max injection shifts every leg by −(max + min)/2.
        let offset = -0.5 * (50.0 - 25.0);
        let duty = 0.5 + (50.0 + offset) / VDC;
        let (on, off) = (0.5 / FC * (1.0 - duty), 0.5 / FC * (1.0 + duty));
        for k in 0..50 {
            let v = m.step([0.0; 3], dt, |_| reference)[0];
            let (t0, t1) = (k as f64 * dt, (k + 1) as f64 * dt);
            let high = overlap(t0, t1, on, off) / dt;
            assert!((v - VDC * (high - 0.5)).abs() < 1e-9, "step {k}: {v}");
            let on_edge = t0 < on && on < t1 || t0 < off && off < t1;
            assert!(on_edge || !(1e-9..=1.0 - 1e-9).contains(&high), "step {k}: partly high away from the edges");
        }
    }

    /// Dead time costs each leg `sign(i)·t_d·f_c·V_dc` of mean voltage (i > 0 into the motor).
    #[test]
    fn dead_time_error_is_sign_i_td_fc_vdc() {
        let (td, dt) = (1.5e-6, 0.5e-6);
        let reference = [40.0, 10.0, -50.0];
        let currents = [5.0, -2.0, -3.0];
        let mean = |td: f64| {
            let mut m = Modulator::new(VDC, FC, td);
            let steps = (10.0 / FC / dt).round() as usize;
            let mut sum = [0.0; 3];
            for _ in 0..steps {
                let v = m.step(currents, dt, |_| reference);
                (0..3).for_each(|k| sum[k] += v[k] / steps as f64);
            }
            sum
        };
        let (ideal, real) = (mean(0.0), mean(td));
        for k in 0..3 {
            let expected = -f64::signum(currents[k]) * td * FC * VDC;
            assert!((real[k] - ideal[k] - expected).abs() < 1e-6, "leg {k}: {} vs {expected}", real[k] - ideal[k]);
        }
    }

    /// Under a rotating reference of amplitude V and a sinusoidal current, the line-to-neutral
    /// voltage's fundamental is the reference minus the dead-time square wave's fundamental,
    /// `(4/π)·t_d·f_c·V_dc` in phase with the current (Murai et al. 1987; Holmes & Lipo 2003,
    /// ch. 5). Without dead time it is the reference itself.
    #[test]
    fn fundamental_is_the_reference_minus_the_dead_time_square_wave() {
        let (f_e, amplitude, current_lag): (f64, f64, f64) = (200.0, 100.0, 0.6);
        let dt = 0.5e-6;
        let steps = (5.0 / f_e / dt).round() as usize; // five electrical periods
        for td in [0.0, 2e-6] {
            let mut m = Modulator::new(VDC, FC, td);
            let mut va = Vec::with_capacity(steps);
            for k in 0..steps {
                let t = k as f64 * dt;
                let current = [0.0, 1.0, 2.0].map(|n: f64| (TAU * f_e * t - current_lag - n * TAU / 3.0).cos());
                let legs = m.step(current, dt, |elapsed| {
                    // Reference held over the period, taken at its middle.
                    let t_mid = t + elapsed + 0.5 / FC;
                    [0.0, 1.0, 2.0].map(|n: f64| amplitude * (TAU * f_e * t_mid - n * TAU / 3.0).cos())
                });
                va.push(phase_to_neutral(legs)[0]);
            }
            let (re, im) = fundamental(&va, dt, f_e);
            let error = 4.0 / PI * td * FC * VDC;
            let expected = (amplitude - error * current_lag.cos(), error * current_lag.sin());
            // Regular sampling and the current's sign changing inside a period leave a small
            // residue: bound it at 0.3% of the reference.
            let miss = (re - expected.0).hypot(-im - expected.1);
            assert!(miss < 3e-3 * amplitude, "t_d {td}: ({re}, {}) vs {expected:?}", -im);
        }
    }

    fn drive_params(dead_time_s: f64) -> PdeParams {
        PdeParams {
            level: 4,
            current_loop_bandwidth_rad_s: Some(2000.0),
            dc_bus_voltage_v: Some(VDC),
            carrier_frequency_hz: Some(FC),
            dead_time_s: Some(dead_time_s),
            ..PdeParams::default()
        }
    }

    fn motor_params(resistance_ohm: f64, inductance_h: f64) -> MotorParams {
        MotorParams {
            level: 2,
            rotor_inertia_kg_m2: 1.5e-4,
            pole_pairs: Some(4),
            stator_resistance_ohm: Some(resistance_ohm),
            d_inductance_h: Some(inductance_h),
            q_inductance_h: Some(inductance_h),
            flux_linkage_wb: Some(0.05),
            losses: None,
        }
    }

    /// Peak-to-peak current ripple of a half bridge into an inductance, the textbook
    /// `ΔI = V·D(1 − D)/(L·f)` for pulses of height V at frequency f. Here at standstill with
    /// the q axis on phase a, legs b and c switch together, so phase a sees pulses of
    /// `(2/3)·V_dc` on its own inductance, `D = d_a − d_b` of the time. Centre-aligned PWM
    /// with min-max injection (d_a + d_b = 1) splits each period's pulse into two equal
    /// halves evenly spaced, so the pulse frequency is `2·f_c`:
    /// `ΔI_a = (2/3)·V_dc·D(1 − D)/(2·L·f_c)`.
    #[test]
    fn current_ripple_matches_the_half_bridge_formula() {
        let (r, l, i_q) = (0.5, 5e-3, 20.0);
        let mp = motor_params(r, l);
        let mut drive = PwmInverterDrive::new(&drive_params(0.0).pwm(), &mp.machine());
        let mut motor = PmsmDq::from_params(&mp);
        // θ_e = −π/2 puts the q axis on phase a: i_a = i_q, i_b = i_c = −i_q/2.
        let shaft = ShaftState { angle_rad: -PI / 2.0 / 4.0, speed_rad_s: 0.0 };
        let torque = 1.5 * 4.0 * 0.05 * i_q;
        let dt = 0.25e-6;
        let per_period = (1.0 / FC / dt).round() as usize;
        let mut ia = Vec::new();
        for _ in 0..200 * per_period {
            let feed = drive.step(torque, motor.feedback(shaft), dt);
            motor.step(feed, shaft, dt);
            ia.push(motor.feedback(shaft).phase_currents_a[0]);
        }
        let last = &ia[ia.len() - per_period..];
        let ripple = last.iter().fold(f64::MIN, |a, &b| a.max(b)) - last.iter().fold(f64::MAX, |a, &b| a.min(b));
        let mean = last.iter().sum::<f64>() / last.len() as f64;
        // Steady state: v_a* = R·i_a, v_b* = v_c* = −R·i_a/2, so D = 1.5·R·i_a/V_dc.
        let duty_difference = 1.5 * r * i_q / VDC;
        let expected = 2.0 / 3.0 * VDC * duty_difference * (1.0 - duty_difference) / (2.0 * l * FC);
        assert!((mean - i_q).abs() < 0.01 * i_q, "mean {mean} A");
        // The formula neglects R (R·T_c/L = 0.5%); the step is 1/200 of T_c.
        assert!((ripple - expected).abs() < 0.02 * expected, "ripple {ripple} A vs {expected} A");
    }

    /// The switched drive at speed delivers the averaged (level-3) drive's currents and
    /// torque, and its phase voltage's fundamental is level 3's phase voltage; with dead time
    /// too, once compensated. Uncompensated, the dead time's square wave (4/π·t_d·f_c·V_dc =
    /// 13.8 V here) at f_e is more than the current loop rejects.
    #[test]
    fn at_speed_the_switched_drive_matches_the_averaged_model() {
        let mp = motor_params(0.2, 1e-3);
        let speed = 300.0; // ω_e = 1200 rad/s, f_e ≈ 191 Hz, back-EMF 60 V of the 156 V available
        let f_e = 4.0 * speed / TAU;
        let dt = 0.5e-6;
        let run = |pde: PdeParams| {
            let mut drive = crate::pde::PdeModel::from_params(&pde.clone().typed(), &mp.clone().typed());
            let mut motor = PmsmDq::from_params(&mp);
            let mut shaft = ShaftState { angle_rad: 0.0, speed_rad_s: speed };
            let settle = (0.01 / dt) as usize;
            let measured = (4.0 / f_e / dt).round() as usize; // four electrical periods
            let (mut iq, mut iq_sq, mut torque, mut va) = (0.0, 0.0, 0.0, Vec::with_capacity(measured));
            for k in 0..settle + measured {
                let feed = drive.step(3.0, motor.feedback(shaft), dt);
                let out = motor.step(feed, shaft, dt);
                if k >= settle {
                    let i = motor.currents_dq_a()[1];
                    iq += i / measured as f64;
                    iq_sq += i * i / measured as f64;
                    torque += out.torque_n_m / measured as f64;
                    let DriveOutput::PhaseVoltages { volts } = feed else { panic!("no voltages") };
                    va.push(phase_to_neutral(volts)[0]);
                }
                shaft.angle_rad += speed * dt;
            }
            let (re, im) = fundamental(&va, dt, f_e);
            (iq, (iq_sq - iq * iq).max(0.0).sqrt(), torque, re.hypot(im))
        };
        let (iq3, _, torque3, v3) = run(PdeParams { level: 3, ..drive_params(0.0) });
        let target = 3.0 / (1.5 * 4.0 * 0.05);
        assert!((iq3 - target).abs() < 1e-3 * target, "level 3 i_q {iq3}");
        let mut compensated_ripple = 0.0;
        for dead_time in [0.0, 2e-6] {
            let (iq4, ripple4, torque4, v4) = run(drive_params(dead_time));
            compensated_ripple = ripple4;
            assert!((iq4 - iq3).abs() < 0.01 * iq3, "t_d {dead_time}: i_q {iq4} vs {iq3}");
            assert!((torque4 - torque3).abs() < 0.01 * torque3, "t_d {dead_time}: torque {torque4} vs {torque3}");
            assert!((v4 - v3).abs() < 0.01 * v3, "t_d {dead_time}: fundamental {v4} V vs {v3} V");
        }
        // Uncompensated: the mean torque sags and i_q carries the dead time's sixth harmonic.
        let (_, ripple, torque, _) = run(PdeParams { dead_time_compensation: false, ..drive_params(2e-6) });
        assert!(torque < 0.99 * torque3, "uncompensated torque {torque} vs {torque3}");
        assert!(ripple > 1.2 * compensated_ripple, "uncompensated i_q ripple {ripple} vs {compensated_ripple} A rms");
    }

    /// Level 4 shares level 3's reference: 20 N·m asked at standstill of a 15 A limit
    /// (K_t = 1.5·4·0.05 = 0.3 N·m/A, so 66.7 A asked) gives a mean i_q of 15 A over a
    /// carrier period, and K_t·15 A = 4.5 N·m of mean torque.
    #[test]
    fn the_switched_drive_keeps_the_current_limit() {
        let mp = motor_params(0.5, 5e-3);
        let pde = PdeParams { current_limit_a: Some(15.0), ..drive_params(0.0) };
        let mut drive = PwmInverterDrive::new(&pde.pwm(), &mp.machine());
        let mut motor = PmsmDq::from_params(&mp);
        let shaft = ShaftState { angle_rad: 0.2, speed_rad_s: 0.0 };
        let dt = 0.25e-6;
        let per_period = (1.0 / FC / dt).round() as usize;
        let (mut iq, mut torque) = (Vec::new(), Vec::new());
        for _ in 0..400 * per_period {
            let feed = drive.step(20.0, motor.feedback(shaft), dt);
            torque.push(motor.step(feed, shaft, dt).torque_n_m);
            iq.push(motor.currents_dq_a()[1]);
        }
        let mean = |v: &[f64]| v[v.len() - per_period..].iter().sum::<f64>() / per_period as f64;
        assert!((mean(&iq) - 15.0).abs() < 0.01 * 15.0, "mean i_q {} A", mean(&iq));
        assert!((mean(&torque) - 4.5).abs() < 0.01 * 4.5, "mean torque {} N·m", mean(&torque));
    }

    /// A PWM drive told its bus is now 200 V switches as one built on 200 V: its rails, its
    /// loops' voltage limit and its dead-time compensation follow the measured bus.
    #[test]
    fn the_switched_voltages_follow_the_measured_bus() {
        let mp = motor_params(0.2, 1e-3);
        let mut built_params = drive_params(1e-6);
        built_params.dc_bus_voltage_v = Some(200.0);
        let mut built = PwmInverterDrive::new(&built_params.pwm(), &mp.machine());
        let mut told = PwmInverterDrive::new(&drive_params(1e-6).pwm(), &mp.machine());
        told.set_dc_bus_voltage(200.0);
        let (mut motor_a, mut motor_b) = (PmsmDq::from_params(&mp), PmsmDq::from_params(&mp));
        let mut shaft = ShaftState { angle_rad: 0.2, speed_rad_s: 400.0 };
        for _ in 0..5_000 {
            let a = built.step(4.0, motor_a.feedback(shaft), 1e-6);
            let b = told.step(4.0, motor_b.feedback(shaft), 1e-6);
            assert_eq!(a, b);
            motor_a.step(a, shaft, 1e-6);
            motor_b.step(b, shaft, 1e-6);
            shaft.angle_rad += 400.0 * 1e-6;
        }
    }
}
