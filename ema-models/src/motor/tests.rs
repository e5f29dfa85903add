//! The motor's tests, with the records other modules' tests share.

use super::losses::PmsmLosses;
use super::*;
use crate::dq::dq_to_abc;
use crate::params::{MotorLossParams, RawMotorParams as MotorParams};

impl PmsmDq {
    /// The motor of a level 2–3 record in the configuration's shape.
    pub(crate) fn from_params(p: &MotorParams) -> Self {
        let typed = p.clone().typed();
        PmsmDq::new(typed.machine().unwrap(), typed.losses())
    }
}

pub(crate) fn salient() -> MotorParams {
    MotorParams {
        level: 2,
        rotor_inertia_kg_m2: 1.5e-4,
        pole_pairs: Some(4),
        stator_resistance_ohm: Some(0.2),
        d_inductance_h: Some(0.8e-3),
        q_inductance_h: Some(1.0e-3),
        flux_linkage_wb: Some(0.05),
        losses: None,
    }
}

/// Locked rotor, constant voltage on the d axis only: i_d = (V/R)(1 − e^{−tR/L_d}).
#[test]
fn locked_rotor_current_rises_with_the_electrical_time_constant() {
    let mut m = PmsmDq::from_params(&salient());
    let dt = 1e-7;
    let (v, r, ld) = (2.0, 0.2, 0.8e-3);
    let volts = dq_to_abc([v, 0.0], 0.0);
    let tau_e = ld / r;
    let mut t = 0.0;
    while t < 3.0 * tau_e {
        m.step(DriveOutput::PhaseVoltages { volts }, ShaftState::default(), dt);
        t += dt;
        let expected = v / r * (1.0 - (-t / tau_e).exp());
        assert!((m.id_a - expected).abs() < 2e-4 * v / r, "t {t}: {} vs {expected}", m.id_a);
    }
    assert!(m.iq_a.abs() < 1e-12);
}

/// Spinning at constant speed with shorted terminals: the steady currents solve
/// 0 = R·i_d − ω·L_q·i_q, 0 = R·i_q + ω·(L_d·i_d + ψ) (closed form below).
#[test]
fn short_circuit_at_constant_speed_reaches_the_closed_form_steady_state() {
    let p = salient();
    let mut m = PmsmDq::from_params(&p);
    let (r, ld, lq, psi) = (0.2, 0.8e-3, 1.0e-3, 0.05);
    let speed = 100.0; // mechanical rad/s
    let w = 4.0 * speed;
    let mut shaft = ShaftState { angle_rad: 0.0, speed_rad_s: speed };
    let dt = 1e-6;
    for _ in 0..200_000 {
        m.step(DriveOutput::PhaseVoltages { volts: [0.0; 3] }, shaft, dt);
        shaft.angle_rad += speed * dt;
    }
    let den = r * r + w * w * ld * lq;
    let id = -w * w * lq * psi / den;
    let iq = -r * w * psi / den;
    assert!((m.id_a - id).abs() < 1e-3 * id.abs(), "{} vs {id}", m.id_a);
    assert!((m.iq_a - iq).abs() < 2e-3 * iq.abs(), "{} vs {iq}", m.iq_a);
    // Torque of a salient machine: reluctance term included.
    let torque = 1.5 * 4.0 * (psi * iq + (ld - lq) * id * iq);
    assert!((m.torque_for(m.id_a, m.iq_a) - torque).abs() < 1e-9);
}

pub(crate) fn losses() -> MotorLossParams {
    MotorLossParams {
        friction_ref_power_w: 20.0,
        friction_ref_speed_rad_s: 500.0,
        friction_exponent: 2.0,
        core_ref_power_w: 30.0,
        core_ref_voltage_v: 100.0,
        core_ref_speed_rad_s: 2000.0,
        core_hysteresis_ratio: 0.3,
        magnet_ref_power_w: 5.0,
        magnet_ref_speed_rad_s: 500.0,
        magnet_ref_current_a: 40.0,
        magnet_constant_share: 0.2,
        slots: 12,
        cogging: vec![[0.05, 0.3], [0.01, 0.0]],
    }
}

fn level3() -> PmsmDq {
    let mut p = salient();
    p.level = 3;
    p.losses = Some(losses());
    PmsmDq::from_params(&p)
}

/// No current, rotor turned by hand: the torque is the cogging series with
/// N_L = lcm(12 slots, 2·4 poles) = 24, i.e. a period of 2π/24 and the given amplitudes.
#[test]
fn cogging_has_the_slot_pole_period_and_the_configured_amplitude() {
    let mut m = level3();
    assert_eq!(m.cogging_order(), 24.0);
    let mut worst = 0.0f64;
    for k in 0..2_000 {
        let angle = k as f64 * 1e-3;
        let out = m.step(
            DriveOutput::PhaseVoltages { volts: [0.0; 3] },
            ShaftState { angle_rad: angle, speed_rad_s: 0.0 },
            1e-6,
        );
        let expected = 0.05 * (24.0 * angle + 0.3).sin() + 0.01 * (48.0 * angle).sin();
        worst = worst.max((out.torque_n_m - expected).abs());
        // Periodic in 2π/24.
        let shifted = angle + std::f64::consts::TAU / 24.0;
        let again = 0.05 * (24.0 * shifted + 0.3).sin() + 0.01 * (48.0 * shifted).sin();
        assert!((again - expected).abs() < 1e-12);
    }
    assert!(worst < 1e-9, "cogging off by {worst} N·m");
}

/// Friction power P_ref·(ω/ω_ref)^k at constant speed: at half the reference speed with
/// k = 2, a quarter of P_ref.
#[test]
fn friction_loss_follows_its_power_law() {
    let l = PmsmLosses::new(&losses(), 4);
    let speed = 250.0;
    assert!((l.friction.torque(speed) * speed - 20.0 / 4.0).abs() < 1e-12);
    assert!((l.friction.torque(-speed) + l.friction.torque(speed)).abs() < 1e-15);
    assert!(l.friction.torque(0.0) == 0.0);
    // A fractional exponent: P = P_ref·(ω/ω_ref)^1.5, 20 W·0.5^1.5 at half speed.
    let mut p = losses();
    p.friction_exponent = 1.5;
    let l = PmsmLosses::new(&p, 4);
    assert!((l.friction.torque(speed) * speed - 20.0 * 0.5f64.powf(1.5)).abs() < 1e-12);
}

/// Spinning with the terminal voltage equal to the back-EMF (so no winding current):
/// the core loss is P_ref·(r_h·ω_ref/ω_e + 1 − r_h)·(V/V_ref)²; at half the reference
/// speed (and so half the voltage) that is P_ref·(2·0.3 + 0.7)/4.
#[test]
fn core_loss_follows_the_hysteresis_and_eddy_current_law() {
    for (w_e, expected) in
        [(2000.0, 30.0 * (0.06f64 * 2000.0 / 100.0).powi(2)), (1000.0, 30.0 * 1.3 * (0.06f64 * 1000.0 / 100.0).powi(2))]
    {
        let mut p = salient();
        p.level = 3;
        p.flux_linkage_wb = Some(0.06);
        p.losses = Some(losses());
        let mut m = PmsmDq::from_params(&p);
        let speed = w_e / 4.0;
        let mut shaft = ShaftState { angle_rad: 0.0, speed_rad_s: speed };
        let mut out = MotorOutput::default();
        for _ in 0..100 {
            let volts = dq_to_abc([0.0, w_e * 0.06], 4.0 * shaft.angle_rad);
            out = m.step(DriveOutput::PhaseVoltages { volts }, shaft, 1e-6);
            shaft.angle_rad += speed * 1e-6;
        }
        assert!(m.id_a.abs() < 1e-6 && m.iq_a.abs() < 1e-6, "currents {} {}", m.id_a, m.iq_a);
        let core = out.losses.core_w;
        assert!((core - expected).abs() < 1e-3 * expected, "ω_e {w_e}: {core} W vs {expected} W");
    }
}

fn isotropic() -> MotorParams {
    MotorParams { d_inductance_h: Some(1.0e-3), q_inductance_h: Some(1.0e-3), ..salient() }
}

const PHASES: [Phase; 3] = [Phase::A, Phase::B, Phase::C];

/// Stator angle of the current vector `[0, i, −i]` makes with `phase` open: its axis
/// (a at 0, b at +2π/3, c at −2π/3) plus π/2.
fn loop_angle(phase: Phase) -> f64 {
    use std::f64::consts::{FRAC_PI_2, PI};
    [0.0, 2.0 * PI / 3.0, -2.0 * PI / 3.0][phase.index()] + FRAC_PI_2
}

/// Locked rotor at a fixed angle, a DC voltage across the two healthy phases: the loop
/// is `2R` in series with `2·L_u`, `L_u = L_d·cos²δ + L_q·sin²δ`, `δ = γ − p·θ` (= L for
/// L_d = L_q), so `i = V/(2R)·(1 − e^{−t·R/L_u})`: checked at one time constant
/// (1 − e⁻¹) and settled, for each phase open and for an isotropic and a salient motor.
/// The open phase carries exactly nothing in every step and the other two exactly
/// opposite currents, whatever voltage the open terminal is given.
#[test]
fn a_locked_rotor_loop_charges_with_its_loop_time_constant() {
    let angle = 0.3; // mechanical rad: θ_e = 1.2
    for params in [isotropic(), salient()] {
        let (r, ld, lq) = (0.2, params.d_inductance_h.unwrap(), params.q_inductance_h.unwrap());
        for phase in PHASES {
            let mut m = PmsmDq::from_params(&params);
            m.set_open_phase(Some(phase));
            let x = phase.index();
            let (y, z) = ((x + 1) % 3, (x + 2) % 3);
            let mut volts = [0.0; 3];
            volts[x] = 37.0; // a floating terminal: whatever the drive puts there is not seen
            volts[y] = 10.0;
            volts[z] = -2.0;
            let delta = loop_angle(phase) - 4.0 * angle;
            let lu = ld * delta.cos().powi(2) + lq * delta.sin().powi(2);
            let (final_a, tau) = (12.0 / (2.0 * r), 2.0 * lu / (2.0 * r));
            let dt = tau / 5000.0;
            let shaft = ShaftState { angle_rad: angle, speed_rad_s: 0.0 };
            let mut at_tau = f64::NAN;
            for k in 1..=(15.0 * tau / dt).round() as usize {
                let out = m.step(DriveOutput::PhaseVoltages { volts }, shaft, dt);
                let i = out.phase_currents_a;
                assert_eq!(i[x], 0.0, "step {k}: the open phase");
                assert_eq!(i[y], -i[z], "step {k}: a series loop");
                if k == 5000 {
                    at_tau = i[y];
                }
            }
            let expected_at_tau = final_a * (1.0 - (-1.0f64).exp());
            assert!(
                (at_tau / expected_at_tau - 1.0).abs() < 1e-6,
                "{phase:?}, L_u {lu}: {at_tau} vs {expected_at_tau}"
            );
            let settled = m.phase_currents_a[y];
            assert!((settled / final_a - 1.0).abs() < 1e-6, "{phase:?}: {settled} vs {final_a}");
        }
    }
}

/// Opening keeps the healthy loop's flux: for L_d = L_q the loop current starts at
/// `(i_y − i_z)/2`, and the energy of what was interrupted, `0.75·L·|i_dq|² − L·i²`, is
/// booked as the step's fault loss. Reconnecting continues from `[0, i, −i]`: the first
/// step after it (a nanosecond, so the currents cannot move) reads the same phase currents.
#[test]
fn opening_keeps_the_loop_flux_and_reconnecting_keeps_the_phase_currents() {
    let mut m = PmsmDq::from_params(&isotropic());
    let shaft = ShaftState { angle_rad: 0.1, speed_rad_s: 50.0 };
    let volts = dq_to_abc([3.0, 8.0], 0.4);
    for _ in 0..2_000 {
        m.step(DriveOutput::PhaseVoltages { volts }, ShaftState { speed_rad_s: 0.0, ..shaft }, 1e-5);
    }
    let before = m.phase_currents_a;
    let [id, iq] = m.currents_dq_a();
    assert!(before[0].abs() > 1.0, "a current to interrupt: {before:?}");
    m.set_open_phase(Some(Phase::A));
    let dt = 1e-9;
    let out = m.step(DriveOutput::PhaseVoltages { volts }, shaft, dt);
    let i = 0.5 * (before[1] - before[2]);
    let after = out.phase_currents_a;
    assert!((after[1] - i).abs() < 1e-6 * i.abs() && after[0] == 0.0 && after[2] == -after[1], "{after:?} vs {i}");
    let lost = 0.75 * 1e-3 * (id * id + iq * iq) - 1e-3 * i * i;
    assert!((out.losses.fault_w * dt / lost - 1.0).abs() < 1e-6, "{} J vs {lost} J", out.losses.fault_w * dt);
    // Open for a while at speed, then reconnected.
    for _ in 0..500 {
        m.step(DriveOutput::PhaseVoltages { volts }, shaft, 1e-5);
    }
    let open = m.phase_currents_a;
    m.set_open_phase(None);
    let out = m.step(DriveOutput::PhaseVoltages { volts }, shaft, dt);
    for k in 0..3 {
        assert!(
            (out.phase_currents_a[k] - open[k]).abs() < 1e-6 * open[1].abs(),
            "{:?} vs {open:?}",
            out.phase_currents_a
        );
    }
    assert_eq!(out.losses.fault_w, 0.0, "closing interrupts nothing");
    assert!(out.phase_currents_a[0] != 0.0 || open[0] == 0.0);
}

/// Spinning at a held speed with phase a open. Fed the back-EMF, the loop carries no
/// current and the motor no torque (an open circuit). With the loop shorted (terminals
/// at 0 V), the loop is `R_l = 2R`, `L_l = 2L` driven by the line-to-line back-EMF of
/// amplitude `E = √3·ω_e·ψ_m`, so its mean power is `E²/2·R_l/(R_l² + (ω_e·L_l)²)` and the
/// mean braking torque that over the shaft speed (here 300 W at 100 rad/s: −3 N·m).
#[test]
fn a_shorted_open_phase_loop_brakes_with_the_two_phase_short_circuit_torque() {
    let (r, l, psi, p) = (0.2, 1.0e-3, 0.05, 4.0);
    let speed = 100.0;
    let w_e = p * speed;
    let dt = 1e-6;
    let period = std::f64::consts::TAU / w_e;
    let settle = (0.1 / dt) as usize; // 20 L/R
    let window = (10.0 * period / dt).round() as usize;
    for shorted in [false, true] {
        let mut m = PmsmDq::from_params(&isotropic());
        m.set_open_phase(Some(Phase::A));
        let mut shaft = ShaftState { angle_rad: 0.0, speed_rad_s: speed };
        let (mut work, mut peak) = (0.0, 0.0f64);
        for k in 0..settle + window {
            let volts =
                if shorted { [0.0; 3] } else { dq_to_abc([0.0, w_e * psi], p * (shaft.angle_rad + 0.5 * speed * dt)) };
            let out = m.step(DriveOutput::PhaseVoltages { volts }, shaft, dt);
            if k >= settle {
                work += out.torque_n_m * dt;
                peak = peak.max(out.phase_currents_a[1].abs());
            }
            shaft.angle_rad += speed * dt;
        }
        let mean = work / (window as f64 * dt);
        if shorted {
            let (r_l, x_l, e) = (2.0 * r, w_e * 2.0 * l, 3f64.sqrt() * w_e * psi);
            let power = e * e / 2.0 * r_l / (r_l * r_l + x_l * x_l);
            let expected = -power / speed;
            assert!((mean / expected - 1.0).abs() < 0.01, "mean torque {mean} vs {expected} N·m");
            // The loop current's amplitude E/|Z|.
            let amplitude = e / (r_l * r_l + x_l * x_l).sqrt();
            assert!((peak / amplitude - 1.0).abs() < 0.01, "peak {peak} vs {amplitude} A");
        } else {
            assert!(peak < 1e-3 && mean.abs() < 1e-4, "open circuit: {peak} A, {mean} N·m");
        }
    }
}

/// A field-oriented drive (PDE 3) asking a constant torque of a motor spinning at a held
/// speed with phase a open. For L_d = L_q the torque is `√3·p·ψ_m·i·sin δ`, δ = γ − θ_e:
/// zero twice per electrical period whatever the drive does. Projected on the loop, the
/// drive's proportional feedback `−K_p·(2/√3)·i` and its feedforward `ω_e·ψ_m·sin δ` are
/// time-invariant, so (integrators steady) the loop current is a sinusoid at ω_e,
/// `I·sin(δ + φ)`, and the torque `(√3·p·ψ_m·I/2)·(cos φ − cos(2δ + φ))`: a mean and a
/// ripple at 2·ω_e at least as large as the mean, nothing else. With voltage to spare
/// (100 rad/s) the q integrator still zeroes the mean i_q error, and the torque is linear
/// in i_q, so the mean holds the demand; where the drive's limit on the whole dq voltage
/// binds (600 rad/s: the phase-open loop needs more of it than the healthy machine, which still
/// holds the demand there) the mean falls. Healthy, the torque is flat. (No field weakening:
/// the drive would otherwise trade i_d for voltage.)
#[test]
fn with_a_phase_open_a_constant_torque_demand_ripples_at_twice_the_electrical_frequency() {
    use crate::foc::FieldOrientedDrive;
    use crate::params::RawPdeParams as PdeParams;
    use crate::ports::PowerDrive;
    let pde = PdeParams {
        level: 3,
        current_loop_bandwidth_rad_s: Some(2000.0),
        dc_bus_voltage_v: Some(270.0),
        field_weakening: false,
        ..PdeParams::default()
    };
    let (demand, dt) = (2.0, 1e-6);
    for speed in [100.0, 600.0] {
        let w_e = 4.0 * speed;
        let period = std::f64::consts::TAU / w_e;
        let (settle, window) = ((0.1 / dt) as usize, (10.0 * period / dt).round() as usize);
        for open in [None, Some(Phase::A)] {
            let mut drive = FieldOrientedDrive::new(&pde.loops(), &isotropic().machine());
            let mut m = PmsmDq::from_params(&isotropic());
            m.set_open_phase(open);
            let mut shaft = ShaftState { angle_rad: 0.0, speed_rad_s: speed };
            let mut torque = Vec::with_capacity(window);
            for k in 0..settle + window {
                let feed = drive.step(demand, m.feedback(shaft), dt);
                let out = m.step(feed, shaft, dt);
                if k >= settle {
                    torque.push(out.torque_n_m);
                    assert!(open.is_none() || out.phase_currents_a[0] == 0.0);
                }
                shaft.angle_rad += speed * dt;
            }
            let span = window as f64 * dt;
            let mean = torque.iter().sum::<f64>() * dt / span;
            // Amplitude of each harmonic k·ω_e over the window's whole periods.
            let harmonic = |k: f64| {
                let (mut re, mut im) = (0.0, 0.0);
                for (n, x) in torque.iter().enumerate() {
                    let t = (n as f64 + 0.5) * dt;
                    re += x * (k * w_e * t).cos() * dt;
                    im += x * (k * w_e * t).sin() * dt;
                }
                2.0 * re.hypot(im) / span
            };
            let amplitudes: Vec<f64> = (1..=8).map(|k| harmonic(k as f64)).collect();
            let least = torque.iter().fold(f64::MAX, |a, &b| a.min(b.abs()));
            let case = format!("{speed} rad/s, {open:?}: mean {mean} N·m, least |τ| {least}, harmonics {amplitudes:?}");
            if open.is_none() {
                assert!((mean / demand - 1.0).abs() < 1e-3, "{case}");
                assert!(amplitudes.iter().all(|a| *a < 1e-3 * demand), "{case}");
                continue;
            }
            let dominant = 1 + (0..8).max_by(|&a, &b| amplitudes[a].total_cmp(&amplitudes[b])).unwrap();
            assert_eq!(dominant, 2, "{case}");
            assert!(amplitudes[1] >= 0.99 * mean, "{case}");
            assert!(least < 0.01 * demand, "{case}");
            if speed == 100.0 {
                assert!((mean / demand - 1.0).abs() < 0.01, "{case}");
                for (k, a) in amplitudes.iter().enumerate().filter(|(k, _)| *k != 1) {
                    assert!(*a < 1e-3 * amplitudes[1], "harmonic {}: {case}", k + 1);
                }
            } else {
                assert!(mean < 0.9 * demand, "{case}");
            }
        }
    }
}

/// Level 3 with phase c open: the core-loss current flows in the loop too, so the open
/// terminal still carries exactly nothing.
#[test]
fn level_3_losses_keep_the_open_phase_at_zero_current() {
    let mut m = level3();
    m.set_open_phase(Some(Phase::C));
    let speed = 200.0;
    let mut shaft = ShaftState { angle_rad: 0.0, speed_rad_s: speed };
    let mut seen = 0.0f64;
    for _ in 0..20_000 {
        let volts = dq_to_abc([0.0, 60.0], 4.0 * shaft.angle_rad);
        let out = m.step(DriveOutput::PhaseVoltages { volts }, shaft, 1e-6);
        assert_eq!(out.phase_currents_a[2], 0.0);
        assert_eq!(out.phase_currents_a[0], -out.phase_currents_a[1]);
        assert!(out.losses.core_w + out.losses.friction_w + out.losses.magnet_w > 0.0);
        seen = seen.max(out.phase_currents_a[0].abs());
        shaft.angle_rad += speed * 1e-6;
    }
    assert!(seen > 1.0, "the loop carries current: {seen} A");
}

/// Level 3 turned at a held speed while a rotating voltage drives it: the terminal energy
/// equals the change of stored energy (magnetic, cogging) plus the shaft work plus each
/// named loss, and the named losses add up to their total.
#[test]
fn the_named_losses_close_the_motor_energy_balance() {
    let mut m = level3();
    let (speed, dt) = (150.0, 1e-6);
    let mut shaft = ShaftState { angle_rad: 0.1, speed_rad_s: speed };
    let stored_before = m.stored_energy_j(shaft);
    let (mut terminal, mut work, mut named) = (0.0, 0.0, 0.0);
    for _ in 0..50_000 {
        let theta_e = 4.0 * shaft.angle_rad;
        let volts = dq_to_abc([-2.0, 4.0 * speed * 0.05 + 3.0], theta_e);
        let out = m.step(DriveOutput::PhaseVoltages { volts }, shaft, dt);
        let l = out.losses;
        let sum = l.copper_w + l.core_w + l.friction_w + l.magnet_w + l.fault_w;
        assert!((sum - l.total_w).abs() <= 1e-12 * l.total_w.abs().max(1.0), "{l:?}");
        terminal += out.electrical_power_w * dt;
        work += out.torque_n_m * speed * dt;
        named += sum * dt;
        shaft.angle_rad += speed * dt;
    }
    let stored = m.stored_energy_j(shaft) - stored_before;
    assert!(named > 0.01 * terminal.abs(), "the losses matter here: {named} J of {terminal} J");
    let miss = terminal - (stored + work + named);
    assert!(miss.abs() < 1e-3 * terminal.abs(), "{terminal} J in vs {stored} + {work} + {named} J");
}
