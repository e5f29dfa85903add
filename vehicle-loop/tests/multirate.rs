//! The multi-rate split (`loop.electrical_substeps`, `Ema::set_electrical_substeps`): each
//! actuator (controller, drive, windings, screw, rotor) at a fine step inside each physics
//! step, the load (the gimbal here) at the physics step, against the single-rate solution
//! with everything at the fine step.
//!
//! Compared at the end of every physics step: the strokes, and the motor torque averaged
//! over the physics step, i.e. the q-axis current times the torque constant (the split
//! hands the load that mean; the single-rate run's mean is taken over the same fine steps).
//! The end-of-step current samples the PWM ripple and the sampled current loop's chatter at
//! one instant, and would compare their phases rather than the coupling. Bound, from the
//! issue: within 0.5% of each signal's peak.
//!
//! The continuous chains (screws at level 3: compliance, viscous friction, screw mass)
//! are compared on both. The shipped level-6 screws add stiction and backlash, whose
//! stick and contact instants jump with any change of step (the single-rate solution at
//! 100 µs and at 10 µs differ by more than the split does): there the strokes are compared.

use ema_models::{PdeParams, TransmissionParams};
use nalgebra::Vector2;
use vehicle_loop::gimbal::strokes_from_angles;
use vehicle_loop::mechanics::{new_mechanics, stroke_inputs};

mod shipped;
use shipped::Shipped;

/// One sample per step: both strokes and both motor torques, and the vehicle's body rates
/// (zero on the stand).
#[derive(Clone, Copy, Debug, Default)]
struct Sample {
    stroke_m: [f64; 2],
    torque_n_m: [f64; 2],
    rate_rad_s: [f64; 3],
}

/// A shipped configuration with its screws at level 3 (no dry friction, no backlash, ideal
/// efficiency) and a PWM inverter without dead time (whose error flips with the current's
/// sign): a chain whose solution depends continuously on the step.
fn continuous(name: &str) -> Shipped {
    let mut c = shipped::load(name);
    for a in &mut c.actuator {
        if let TransmissionParams::L6 { lead_m, compliance, viscous, .. } = a.transmission {
            a.transmission = TransmissionParams::L3 { lead_m, compliance, viscous };
        }
        if let PdeParams::L4(p) = &mut a.pde {
            p.dead_time_s = 0.0;
        }
    }
    c
}

/// A 5 Hz pitch sine of 2° and a yaw of 1°·(1 − cos), from rest, over 0.2 s, sampled every
/// `step_s` (the physics step, split into `electrical_substeps`).
fn manoeuvre(c: &Shipped, step_s: f64, electrical_substeps: u32) -> Vec<Sample> {
    let mut stand = new_mechanics(&c.stand, c.vehicle.as_ref(), &c.actuators()).expect("valid mechanics");
    stand.set_electrical_substeps(electrical_substeps);
    let steps = (0.2 / step_s).round() as usize;
    let w = std::f64::consts::TAU * 5.0;
    (0..steps)
        .map(|i| {
            let t = i as f64 * step_s;
            let target = Vector2::new(2.0 * (w * t).sin(), 1.0 - (w * t).cos());
            let cmd = strokes_from_angles(stand.geometry(), target.map(f64::to_radians));
            stand.step(&stroke_inputs(cmd), step_s);
            let o = [stand.ema_outputs(0), stand.ema_outputs(1)];
            Sample {
                stroke_m: [o[0].stroke_m, o[1].stroke_m],
                torque_n_m: [o[0].motor_torque_n_m, o[1].motor_torque_n_m],
                rate_rad_s: stand.vehicle().map_or([0.0; 3], |v| v.outputs().rate_b_rad_s),
            }
        })
        .collect()
}

/// Largest error of the split run against the single-rate one, as a fraction of the
/// single-rate peak, for strokes and torques of both actuators, and the body rates.
fn errors(c: &Shipped, fine_s: f64, n: u32) -> ([[f64; 2]; 2], [f64; 3]) {
    let split = manoeuvre(c, fine_s * f64::from(n), n);
    let fine = manoeuvre(c, fine_s, 1);
    // The single-rate run over each physics step: its last stroke, its mean torque.
    let single: Vec<Sample> = fine
        .chunks(n as usize)
        .map(|w| Sample {
            stroke_m: w[w.len() - 1].stroke_m,
            torque_n_m: [0, 1].map(|k| w.iter().map(|s| s.torque_n_m[k]).sum::<f64>() / w.len() as f64),
            rate_rad_s: w[w.len() - 1].rate_rad_s,
        })
        .collect();
    assert_eq!(single.len(), split.len());
    let rel = |f: &dyn Fn(&Sample) -> f64| {
        let peak = single.iter().map(|s| f(s).abs()).fold(0.0, f64::max);
        let err = single.iter().zip(&split).map(|(a, b)| (f(a) - f(b)).abs()).fold(0.0, f64::max);
        err / peak
    };
    let rates = [0, 1, 2].map(|k| rel(&|s: &Sample| s.rate_rad_s[k]));
    ([0, 1].map(|k| [rel(&|s: &Sample| s.stroke_m[k]), rel(&|s: &Sample| s.torque_n_m[k])]), rates)
}

fn check(name: &str, c: &Shipped, fine_s: f64, n: u32, torques_too: bool) -> [f64; 3] {
    let (actuators, rates) = errors(c, fine_s, n);
    for (k, [stroke, torque]) in actuators.into_iter().enumerate() {
        println!(
            "{name}, {n} x {fine_s:e} s, EMA{}: stroke {:.3}%, mean torque {:.3}% of peak",
            k + 1,
            stroke * 100.0,
            torque * 100.0
        );
        assert!(stroke <= 5e-3, "{name} EMA{}: stroke error {:.3}% of peak", k + 1, stroke * 100.0);
        if torques_too {
            assert!(torque <= 5e-3, "{name} EMA{}: torque error {:.3}% of peak", k + 1, torque * 100.0);
        }
    }
    rates
}

// The physics step is 50 µs in these tests: the split's error grows with it (the load sees
// each physics step's mean force, an explicit coupling across the chain's spring), and at
// 100 µs the PWM chain's torque error reaches the 0.5% bound (docs/models.md).

#[test]
fn the_pwm_drive_split_50_times_tracks_its_single_rate_solution() {
    let _ = check("PDE 4 / motor 3 / screw 3", &continuous("callisto-pwm.toml"), 1e-6, 50, true);
}

/// The flying vehicle (dry body, engine, two slosh pendulums) at the 50 µs physics step
/// with the switched drives at 1 µs, against everything at 1 µs: strokes, torques and the
/// body rates (the engine's Tail-Wags-Dog reaction and the thrust's) within 0.5% of peak.
#[test]
fn the_flying_vehicle_with_the_split_drives_tracks_its_single_rate_solution() {
    let rates =
        check("vehicle + PDE 4 / motor 3 / screw 3", &continuous("callisto-flight-pwm.toml"), 1.5625e-6, 32, true);
    println!("body rates: {:.3}% {:.3}% {:.3}% of peak", rates[0] * 100.0, rates[1] * 100.0, rates[2] * 100.0);
    for (axis, r) in ["x", "y", "z"].into_iter().zip(rates) {
        assert!(r <= 5e-3, "body rate {axis}: error {:.3}% of peak", r * 100.0);
    }
}

#[test]
fn the_field_oriented_drive_split_5_times_tracks_its_single_rate_solution() {
    let _ = check("PDE 3 / motor 3 / screw 3", &continuous("callisto-hifi.toml"), 1e-5, 5, true);
}

#[test]
fn the_shipped_chains_split_keep_their_strokes() {
    let _ = check("callisto-pwm.toml", &shipped::load("callisto-pwm.toml"), 1e-6, 50, false);
    let _ = check("callisto-hifi.toml", &shipped::load("callisto-hifi.toml"), 1e-5, 5, false);
}
