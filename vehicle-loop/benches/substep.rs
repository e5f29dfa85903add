//! Cost of one physics substep of the whole stand (two actuators and the gimbal
//! multibody), per fidelity chain, and of the vehicle multibody (dry vehicle, engine, two
//! slosh tanks) with them. Run: `cargo bench -p vehicle-loop --bench substep`.
//! Prints ns per substep (median and best of several runs) and how much faster than
//! real time the chain runs at its substep. Results go in docs/performance.md.

use std::hint::black_box;
use std::time::Instant;

use nalgebra::Vector2;
use vehicle_loop::gimbal::strokes_from_angles;
use vehicle_loop::mechanics::{new_mechanics, stroke_inputs};

#[path = "../tests/shipped/mod.rs"]
mod shipped_configs;
use shipped_configs::Shipped;

fn shipped(name: &str) -> Shipped {
    shipped_configs::load(name)
}

fn measure(name: &str, config: &Shipped, dt: f64) {
    let mut stand =
        new_mechanics(&config.stand, config.vehicle.as_ref(), &config.actuators()).expect("valid bench config");
    let q_cmd = Vector2::new(1.0f64.to_radians(), -0.5f64.to_radians());
    let cmd = strokes_from_angles(stand.geometry(), q_cmd);
    let steps = 200_000;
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
    per_step.sort_by(f64::total_cmp);
    let median = per_step[per_step.len() / 2];
    println!(
        "{name:<48} dt {:>6.1} us: median {:>7.1} ns/substep, best {:>7.1} ns; {:>6.1}x real time",
        dt * 1e6,
        median * 1e9,
        per_step[0] * 1e9,
        dt / median
    );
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
}
