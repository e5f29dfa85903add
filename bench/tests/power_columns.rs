//! The shipped power bench (`configs/callisto-power.toml`: each board's DC link, protection,
//! inverter losses and thermal network, issue 16) logs its bus and protection columns, and a
//! scheduled brown-out on EMA1 (its supply lost just before the second pitch step, which then
//! runs on the link's capacitor alone) trips that board's under-voltage protection alone.

mod common;

use std::path::Path;

use bench::config::BenchConfig;
use bench::faults::{FaultConfig, FaultKind};
use hil_core::{BenchSystem, LoopStatus, TxQueue};

fn power() -> BenchConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/callisto-power.toml");
    BenchConfig::from_file(&path).unwrap()
}

/// Run `cycles` of the 1 kHz loop on a 2° pitch command and from 0.2 s a −3° one; the last
/// signal values by name.
fn run(c: &BenchConfig, cycles: u64) -> impl Fn(&str) -> f64 {
    let mut b = common::build(c);
    b.set_command(bench::protocol::TvcCommand { pitch_deg: 2.0, yaw_deg: 0.0 });
    for k in 0..cycles {
        if k == 200 {
            b.set_command(bench::protocol::TvcCommand { pitch_deg: -3.0, yaw_deg: 0.0 });
        }
        b.update(k);
        let mut tx = TxQueue::with_capacity(64);
        b.write(k, &LoopStatus::default(), &mut tx);
    }
    let names = b.signal_names();
    let mut values = vec![0.0; names.len()];
    b.signals(&mut values);
    move |name: &str| values[names.iter().position(|n| n == name).unwrap_or_else(|| panic!("no column {name}"))]
}

#[test]
fn the_power_bench_logs_its_bus_and_a_brown_out_trips_one_board() {
    let c = power();
    let healthy = run(&c, 500);
    // After the steps both links sit between the supply's sag under load and the chopper's
    // 320 V (braking the step regenerates into the link, which the supply does not take back:
    // it drains only as the drive draws), nothing trips, nothing derates at
    // these temperatures.
    for n in [1, 2] {
        let v = healthy(&format!("ema{n}.dc_bus_voltage_v"));
        assert!(v > 260.0 && v < 320.5, "ema{n} bus {v} V");
        assert_eq!(healthy(&format!("ema{n}.trip_flags")), 0.0);
        assert_eq!(healthy(&format!("ema{n}.derating_factor")), 1.0);
    }

    let brown_out = FaultConfig {
        name: "brown-out".into(),
        kind: FaultKind::SupplySag,
        target: Some("EMA1".into()),
        at_s: Some(0.19),
        until_s: None,
        value: 1.0,
        seed: 1,
        phase: None,
    };
    let faulted = run(&BenchConfig { fault: vec![brown_out], ..c.clone() }, 500);
    assert_eq!(faulted("ema1.trip_flags"), 4.0, "EMA1 trips on under-voltage alone");
    assert!(faulted("ema1.dc_bus_voltage_v") < 200.0);
    assert_eq!(faulted("ema2.trip_flags"), 0.0, "EMA2's board has its own link");
    assert!(faulted("ema2.dc_bus_voltage_v") > 260.0);
}

/// The new fault kinds are refused on an actuator without the model they act on.
#[test]
fn power_faults_need_their_models() {
    let plain =
        BenchConfig::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/callisto-hifi.toml")).unwrap();
    for (kind, needs) in [
        (FaultKind::SupplySag, "[actuator.dc_bus]"),
        (FaultKind::ChopperOpen, "[actuator.dc_bus.chopper]"),
        (FaultKind::CoolingLoss, "[actuator.thermal]"),
    ] {
        let value = if kind == FaultKind::CoolingLoss { 2.0 } else { 0.5 };
        let fault = FaultConfig {
            name: "f".into(),
            kind,
            target: Some("EMA1".into()),
            at_s: Some(0.1),
            until_s: None,
            value,
            seed: 1,
            phase: None,
        };
        let names: Vec<String> = plain.actuator.iter().map(|a| a.name.clone()).collect();
        let models: Vec<_> =
            plain.actuator.iter().map(|a| bench::faults::ActuatorModels::of(&a.ema_params())).collect();
        let (i, why) =
            bench::faults::FaultSet::check_models(std::slice::from_ref(&fault), &names, &models).expect("refused");
        assert!(i == 0 && why.contains(needs), "{kind:?}: {why}");
        let power = power();
        let models: Vec<_> =
            power.actuator.iter().map(|a| bench::faults::ActuatorModels::of(&a.ema_params())).collect();
        assert_eq!(bench::faults::FaultSet::check_models(&[fault], &names, &models), None);
    }
}

/// A board at the `ema_controller` cut point reads its trips in EMA*_FEEDBACK's `Trips`:
/// EMA1's under-voltage threshold set above the 270 V supply trips it at once (bit 4), EMA2's
/// board reads none.
#[test]
fn the_board_feedback_carries_the_trips() {
    let mut c = power();
    for a in &mut c.actuator {
        a.cut_point = bench::config::CutPoint::EmaController;
    }
    c.actuator[0].protection.as_mut().unwrap().under_voltage_v = Some(275.0);
    let mut b = common::build(&c);
    let db = common::reference_db();
    let mut tx = TxQueue::with_capacity(64);
    for k in 0..3 {
        b.update(k);
        tx = TxQueue::with_capacity(64);
        b.write(k, &LoopStatus::default(), &mut tx);
    }
    for (name, expected) in [("EMA1_FEEDBACK", 4.0), ("EMA2_FEEDBACK", 0.0)] {
        let m = db.message(name).unwrap();
        let frame = tx.frames().iter().find(|f| f.id() == m.id).unwrap_or_else(|| panic!("no {name}"));
        let trips = m.signals.iter().find(|s| s.name == "Trips").expect("a Trips signal");
        assert_eq!(trips.decode(frame.data()), expected, "{name}");
    }
}
