//! Cost of one physics substep of the whole stand (two actuators and the gimbal
//! multibody), per fidelity chain. Run: `cargo bench -p vehicle-loop --bench substep`.
//! Prints ns per substep (median and best of several runs) and how much faster than
//! real time the chain runs at its substep. Results go in docs/performance.md.

use std::hint::black_box;
use std::time::Instant;

use nalgebra::Vector2;
use vehicle_loop::config::{ActuatorConfig, BenchConfig};
use vehicle_loop::stand::{strokes_from_angles, TestStand};

fn electric(a: &mut ActuatorConfig, transmission_level: u8) {
    a.pde.level = 3;
    a.pde.current_loop_bandwidth_rad_s = Some(2000.0);
    a.pde.dc_bus_voltage_v = Some(270.0);
    a.motor.level = 3;
    a.motor.losses = BenchConfig::from_file(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../configs/callisto-hifi.toml"
    )))
    .expect("the shipped hi-fi config")
    .actuator[0]
        .motor
        .losses
        .clone();
    a.motor.pole_pairs = Some(4);
    a.motor.stator_resistance_ohm = Some(0.2);
    a.motor.d_inductance_h = Some(0.8e-3);
    a.motor.q_inductance_h = Some(1.0e-3);
    a.motor.flux_linkage_wb = Some(0.06);
    let t = &mut a.transmission;
    t.level = transmission_level;
    if transmission_level >= 2 {
        t.stiffness_n_per_m = Some(5.0e7);
        t.damping_n_s_per_m = Some(2.0e3);
        t.efficiency = Some(0.85);
        t.viscous_friction_n_s_per_m = Some(500.0);
        t.screw_mass_kg = Some(2.0);
        t.coulomb_friction_n = Some(200.0);
        t.breakaway_friction_n = Some(300.0);
        t.stribeck_velocity_m_s = Some(0.002);
        t.efficiency_direct = Some(0.9);
        t.efficiency_back = Some(0.8);
        t.backlash_m = Some(30e-6);
        t.preload_stiffness_n_per_m = Some(1.0e6);
    }
}

fn measure(name: &str, config: &BenchConfig, dt: f64) {
    let mut stand = TestStand::new(&config.stand, &config.actuator).expect("valid bench config");
    let q_cmd = Vector2::new(1.0f64.to_radians(), -0.5f64.to_radians());
    let cmd = strokes_from_angles(stand.geometry(), q_cmd);
    let steps = 200_000;
    let mut per_step = Vec::new();
    for _ in 0..7 {
        let start = Instant::now();
        for i in 0..steps {
            // A command that keeps the loops busy: alternate every 2000 steps.
            let c = if (i / 2000) % 2 == 0 { cmd } else { -cmd };
            stand.step(black_box(c), dt);
        }
        per_step.push(start.elapsed().as_secs_f64() / steps as f64);
    }
    per_step.sort_by(f64::total_cmp);
    let median = per_step[per_step.len() / 2];
    println!(
        "{name:<44} dt {:>6.1} us: median {:>7.1} ns/substep, best {:>7.1} ns; {:>6.1}x real time",
        dt * 1e6,
        median * 1e9,
        per_step[0] * 1e9,
        dt / median
    );
    black_box(stand.angles_rad());
}

fn main() {
    let base = BenchConfig::embedded().expect("embedded config");
    measure("PDE 1 / motor 1 / transmission 1 (default)", &base, 1e-4);
    let mut chain = base.clone();
    for a in chain.actuator.iter_mut() {
        electric(a, 6);
    }
    measure("PDE 3 / motor 3 / transmission 6", &chain, 1e-4);
    measure("PDE 3 / motor 3 / transmission 6", &chain, 1e-6);
}
