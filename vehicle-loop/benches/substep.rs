//! Cost of one physics substep of the whole stand (two actuators and the gimbal
//! multibody), per fidelity chain, and of the vehicle multibody (dry vehicle, engine, two
//! slosh tanks) with them. Run: `cargo bench -p vehicle-loop --bench substep`.
//! Prints ns per substep (median and best of several runs) and how much faster than
//! real time the chain runs at its substep. Results go in docs/performance.md. An argument
//! picks the cases whose name contains it (`-- landing`).

use std::hint::black_box;
use std::time::Instant;

use nalgebra::Vector2;
use vehicle_loop::gimbal::strokes_from_angles;
use vehicle_loop::mechanics::{new_mechanics, stroke_inputs, Mechanics};

#[path = "../tests/shipped/mod.rs"]
mod shipped_configs;
use shipped_configs::Shipped;

fn shipped(name: &str) -> Shipped {
    shipped_configs::load(name)
}

/// Whether the command line's filter (the first argument that is not an option) admits
/// `name` (`cargo bench -p vehicle-loop --bench substep -- landing`).
fn selected(name: &str) -> bool {
    std::env::args().skip(1).find(|a| !a.starts_with('-')).is_none_or(|f| name.contains(&f))
}

/// Prints the median and best of the runs' times per substep.
fn print_result(name: &str, dt: f64, per_step: &mut [f64]) {
    per_step.sort_by(f64::total_cmp);
    let median = per_step[per_step.len() / 2];
    println!(
        "{name:<48} dt {:>6.1} us: median {:>7.1} ns/substep, best {:>7.1} ns; {:>6.1}x real time",
        dt * 1e6,
        median * 1e9,
        per_step[0] * 1e9,
        dt / median
    );
}

/// Substeps per run: `default`, or `SUBSTEP_STEPS` (a short run under valgrind's callgrind,
/// which counts instructions where the machine's load would blur the times).
fn steps(default: usize) -> usize {
    std::env::var("SUBSTEP_STEPS").ok().and_then(|s| s.parse().ok()).unwrap_or(default)
}

fn measure(name: &str, config: &Shipped, dt: f64) {
    measure_split(name, config, dt, 1);
}

/// As [`measure`], with the actuators split into `electrical_substeps` electrical steps per
/// physics substep (`loop.electrical_substeps`); the time is per physics substep.
fn measure_split(name: &str, config: &Shipped, dt: f64, electrical_substeps: u32) {
    if !selected(name) {
        return;
    }
    let mut stand =
        new_mechanics(&config.stand, config.vehicle.as_ref(), &config.actuators()).expect("valid bench config");
    stand.set_electrical_substeps(electrical_substeps);
    let q_cmd = Vector2::new(1.0f64.to_radians(), -0.5f64.to_radians());
    let cmd = strokes_from_angles(stand.geometry(), q_cmd);
    let steps = steps(200_000);
    let mut per_step = Vec::new();
    for _ in 0..7 {
        let start = Instant::now();
        for i in 0..steps {
            // A command that keeps the loops busy: alternate every 2000 steps.
            let c = if (i / 2000) % 2 == 0 { cmd } else { -cmd };
            stand.step(&stroke_inputs(black_box(c)), dt);
        }
        per_step.push(start.elapsed().as_secs_f64() / steps as f64);
    }
    print_result(name, dt, &mut per_step);
    black_box(stand.angles_rad());
}

fn main() {
    let default = shipped("callisto.toml");
    measure("PDE 1 / motor 1 / transmission 1 (default)", &default, 1e-4);
    let hifi = shipped("callisto-hifi.toml");
    measure("PDE 3 / motor 3 / transmission 6 (hifi)", &hifi, 1e-4);
    measure("PDE 3 / motor 3 / transmission 6 (hifi)", &hifi, 1e-6);
    let pwm = shipped("callisto-pwm.toml");
    measure("PDE 4 / motor 3 / transmission 6 (pwm, 20 kHz)", &pwm, 1e-6);
    // The flight vehicle (two tanks, one slosh mode each) with the level-1 actuators and
    // with the hifi ones.
    let flight = shipped("callisto-flight.toml");
    measure("vehicle, 2 tanks + PDE 1 / motor 1 / trans. 1", &flight, 1e-4);
    let mut flight_hifi = flight.clone();
    flight_hifi.actuator = hifi.actuator.clone();
    measure("vehicle, 2 tanks + PDE 3 / motor 3 / trans. 6", &flight_hifi, 1e-4);
    let mut three_modes = flight_hifi.clone();
    for t in &mut three_modes.vehicle.as_mut().expect("vehicle").tank {
        t.slosh_modes = 3;
    }
    measure("vehicle, 2 tanks x 3 modes + PDE 3 / motor 3 / trans. 6", &three_modes, 1e-4);
    // The multi-rate split (issue 16): the PWM chain's actuators at 1 µs inside a 50 µs
    // physics substep on the stand, and at 1.5625 µs on the flight vehicle
    // (configs/callisto-flight-pwm.toml).
    measure_split("split 50 x 1 us: PDE 4 / motor 3 / trans. 6", &pwm, 5e-5, 50);
    let flight_pwm = shipped("callisto-flight-pwm.toml");
    measure_split("split 32 x 1.56 us: vehicle, 2 tanks + PDE 4 / motor 3 / trans. 6", &flight_pwm, 5e-5, 32);
    // The landing vehicle (issue 14) with the hifi actuators: two tanks, four multibody legs
    // and five contact points (four leg tips and the nozzle exit) on a ground, RCS. Two
    // phases: the legs deploying (each leg a free degree of freedom, the contacts evaluated
    // but out of contact), and standing on the pad on four tips (the legs latched).
    let mut landing = shipped("callisto-landing.toml");
    landing.actuator = hifi.actuator.clone();
    measure_landing("landing, legs deploying + PDE 3 / motor 3 / trans. 6", &landing, 1e-4, false);
    let mut on_pad = landing.clone();
    let v = on_pad.vehicle.as_mut().expect("vehicle");
    v.legs.as_mut().expect("legs").initially_deployed = true;
    v.engine.as_mut().expect("engine").initial_throttle = None;
    v.initial_position_m = [1.66, 0.0, 0.0]; // the tips 3 mm above the pad; settled for 2 s first
    measure_landing("landing, on 4 tips + PDE 3 / motor 3 / trans. 6", &on_pad, 1e-4, true);
}

/// As [`measure`], for the landing vehicle: the legs commanded out first (the deploying
/// case restarts from the stowed vehicle each run, so every run measures the deployment).
fn measure_landing(name: &str, config: &Shipped, dt: f64, settled: bool) {
    if !selected(name) {
        return;
    }
    use vehicle_loop::vehicle::{Vehicle, VehicleCommand};
    let build = || {
        let mut v = Vehicle::new(config.vehicle.as_ref().expect("vehicle"), &config.stand, &config.actuators())
            .expect("valid landing config");
        // In the air the engine holds the hover and the legs open; on the pad it is off.
        v.command(&VehicleCommand {
            engine_on: !settled,
            throttle: 0.6,
            legs_deploy: true,
            ..VehicleCommand::default()
        });
        v
    };
    let steps = steps(8_000); // 0.8 s: inside the deployment (the first latch is at about 1 s)
    let hold = strokes_from_angles(build().geometry(), Vector2::zeros());
    let mut per_step = Vec::new();
    for _ in 0..7 {
        let mut v = build();
        if settled {
            for _ in 0..20_000 {
                v.step(&stroke_inputs(hold), dt);
            }
        }
        let start = Instant::now();
        for _ in 0..steps {
            v.step(&stroke_inputs(black_box(hold)), dt);
        }
        per_step.push(start.elapsed().as_secs_f64() / steps as f64);
        let o = v.outputs().landing;
        assert!(settled || o.legs[..4].iter().all(|l| l.lambda_rad > 0.0 && !l.latched), "measured while deploying");
        assert!(!settled || o.contacts_touching == 4, "measured on four tips");
    }
    print_result(name, dt, &mut per_step);
}
