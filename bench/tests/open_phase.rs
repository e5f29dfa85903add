//! The `open_phase` actuator fault end to end, through `faults.rs`: refused at start where the
//! motor has no phase windings (level 1, a torque source); on a dq motor the disconnected
//! phase reads exactly zero current in the actuator's outputs while the fault acts and
//! carries current again once it clears; and the scenario's `phase` key is checked.

mod common;

use bench::config::{BenchConfig, DEFAULT_CONFIG_TOML};
use bench::faults::{ActuatorModels, FaultConfig, FaultKind, FaultSet};
use bench::protocol::TvcCommand;
use bench::system::TvcBench;
use can_protocol::{Database, TVC_BENCH_DBC};
use ema_models::Phase;
use hil_core::{BenchSystem, LoopStatus, TxQueue};

fn open_phase(target: &str, phase: Option<Phase>, at_s: Option<f64>, until_s: Option<f64>) -> FaultConfig {
    FaultConfig {
        name: "open".into(),
        kind: FaultKind::OpenPhase,
        target: Some(target.into()),
        at_s,
        until_s,
        value: 0.0,
        seed: 1,
        phase,
    }
}

/// The shipped default with EMA1 on PDE 3 / motor 2 (the high-fidelity config's motor
/// without its losses); EMA2 stays a torque source.
fn level_2_config() -> BenchConfig {
    let text = DEFAULT_CONFIG_TOML
        .replacen(
            "level = 1                        # torque demand passes straight to the motor",
            "level = 3\ncurrent_loop_bandwidth_rad_s = 1800.0\ndc_bus_voltage_v = 270.0",
            1,
        )
        .replacen(
            "level = 1                        # ideal torque source on the rotor inertia",
            "level = 2\npole_pairs = 3\nstator_resistance_ohm = 0.2\nd_inductance_h = 0.8e-3\n\
             q_inductance_h = 1.0e-3\nflux_linkage_wb = 0.06",
            1,
        );
    assert!(text.contains("pole_pairs = 3") && text.contains("current_loop_bandwidth_rad_s"), "the edit missed");
    let c = BenchConfig::from_toml(&text, "level2.toml").unwrap();
    assert_eq!((c.actuator[0].pde.level(), c.actuator[0].motor.level(), c.actuator[1].motor.level()), (3, 2, 1));
    c
}

fn bench_with(c: &BenchConfig, faults: &[FaultConfig]) -> TvcBench {
    let names: Vec<String> = c.actuator.iter().map(|a| a.name.clone()).collect();
    let models: Vec<ActuatorModels> = c.actuator.iter().map(|a| ActuatorModels::of(&a.ema_params())).collect();
    assert_eq!(FaultSet::check_models(faults, &names, &models), None);
    let c = BenchConfig { fault: faults.to_vec(), ..c.clone() };
    common::build(&c)
}

/// Scheduled from 0.3 s to 0.6 s on EMA1's motor 2 (1 kHz loop, 100 µs physics step) while
/// the pitch command swings ±2° at 2 Hz: in every cycle of the fault phase a reads exactly 0 A
/// and phases b and c exactly opposite currents (the healthy phases' series loop), which do
/// carry the actuator's current; before and after, phase a carries current.
#[test]
fn a_scheduled_open_phase_zeroes_that_phase_current_while_it_acts() {
    let c = level_2_config();
    let mut b = bench_with(&c, &[open_phase("EMA1", Some(Phase::A), Some(0.3), Some(0.6))]);
    let (mut a_before, mut loop_during, mut a_after) = (0.0f64, 0.0f64, 0.0f64);
    let mut tx = TxQueue::with_capacity(64);
    for k in 0..900u64 {
        let t = k as f64 * c.loop_.period_s;
        b.set_command(TvcCommand { pitch_deg: 2.0 * (std::f64::consts::TAU * 2.0 * t).sin(), yaw_deg: 0.0 });
        b.update(k);
        tx.clear();
        b.write(k, &LoopStatus::default(), &mut tx);
        let i = b.mechanics().emas()[0].outputs().phase_currents_a;
        match k {
            0..300 => a_before = a_before.max(i[0].abs()),
            300..600 => {
                assert_eq!(i[0], 0.0, "cycle {k}: {i:?}");
                assert_eq!(i[1], -i[2], "cycle {k}: {i:?}");
                loop_during = loop_during.max(i[1].abs());
            }
            _ => a_after = a_after.max(i[0].abs()),
        }
    }
    assert!(a_before > 1.0 && loop_during > 1.0 && a_after > 1.0, "{a_before} A, {loop_during} A, {a_after} A");
    let r = b.faults().unwrap().reports();
    assert_eq!((r[0].activations, r[0].first_active_cycle, r[0].active_cycles), (1, Some(300), 300), "{r:?}");
}

/// On the shipped default (EMA1 a level-1 torque source) the fault is refused, naming the
/// fault and why (the command line's refusal at start: `tvc-hil/tests/cli.rs`).
#[test]
fn an_open_phase_on_a_torque_source_motor_is_refused_at_start() {
    let c = BenchConfig::embedded().unwrap();
    let names: Vec<String> = c.actuator.iter().map(|a| a.name.clone()).collect();
    let models: Vec<ActuatorModels> = c.actuator.iter().map(|a| ActuatorModels::of(&a.ema_params())).collect();
    let (i, why) = FaultSet::check_models(&[open_phase("EMA1", Some(Phase::B), Some(0.1), None)], &names, &models)
        .expect("refused");
    assert_eq!(i, 0);
    assert!(why.contains("open_phase") && why.contains("motor.level 2 or 3"), "{why}");
}

/// `phase` parses as "a" | "b" | "c"; an `open_phase` without one, a `phase` on another
/// kind, and a second open phase on the same actuator are refused, naming the key.
#[test]
fn the_open_phase_scenario_keys_are_checked() {
    let entry = |phase: &str| {
        format!(
            "{DEFAULT_CONFIG_TOML}\n[[fault]]\nname = \"open\"\nkind = \"open_phase\"\ntarget = \"EMA1\"\n{phase}\n"
        )
    };
    let c = BenchConfig::from_toml(&entry("phase = \"c\""), "f.toml").unwrap();
    assert_eq!((c.fault[0].kind, c.fault[0].phase), (FaultKind::OpenPhase, Some(Phase::C)));
    let err = BenchConfig::from_toml(&entry("phase = \"d\""), "f.toml").unwrap_err().to_string();
    assert!(err.contains("fault") && err.contains("phase"), "{err}");

    let db = Database::from_dbc_str(TVC_BENCH_DBC).unwrap();
    let names = vec!["EMA1".to_string(), "EMA2".to_string()];
    let mut bias_with_phase = open_phase("EMA1", Some(Phase::A), Some(0.0), None);
    bias_with_phase.kind = FaultKind::SensorBias;
    let cases = [
        (vec![open_phase("EMA1", None, Some(0.0), None)], "fault[0].phase", "\"a\", \"b\" or \"c\""),
        (vec![bias_with_phase], "fault[0].phase", "only open_phase"),
        (
            vec![
                open_phase("EMA1", Some(Phase::A), Some(0.0), None),
                open_phase("EMA1", Some(Phase::B), Some(1.0), None),
            ],
            "fault[1].phase",
            "two open phases",
        ),
    ];
    for (configs, key, why) in cases {
        let err = FaultSet::new(&configs, &names, &db, 1e-3).unwrap_err();
        assert_eq!(err.field, key, "{err:?}");
        assert!(err.reason.contains(why), "{err:?}");
    }
    // The same phase twice, or one phase on each actuator, is fine.
    let fine = [
        open_phase("EMA1", Some(Phase::A), Some(0.0), None),
        open_phase("EMA1", Some(Phase::A), None, None),
        open_phase("EMA2", Some(Phase::B), Some(0.0), None),
    ];
    assert!(FaultSet::new(&fine, &names, &db, 1e-3).is_ok());
}
