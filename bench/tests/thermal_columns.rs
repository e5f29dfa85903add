//! An actuator with a thermal network and inverter losses (issue 16) logs its losses and its
//! winding temperature; the other configurations keep their columns.

mod common;

use std::path::Path;

use bench::config::BenchConfig;
use hil_core::{BenchSystem, LoopStatus, TxQueue};

fn hifi_text() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/callisto-hifi.toml")).unwrap()
}

/// A one-node network and inverter figures, for EMA1 (the pitch actuator).
const HEAT: &str = r#"
[actuator.inverter]
igbt_threshold_v = 0.9
igbt_resistance_ohm = 0.012
diode_threshold_v = 0.8
diode_resistance_ohm = 0.009
switching_energy_j = 4.0e-3
recovery_energy_j = 1.2e-3
reference_voltage_v = 300.0
reference_current_a = 100.0
switching_frequency_hz = 20000.0

[actuator.thermal]
ambient_temperature_c = 40.0
resistance_temperature_coefficient_per_k = 3.93e-3
resistance_reference_temperature_c = 20.0
winding_node = "winding"

[[actuator.thermal.node]]
name = "winding"
capacitance_j_per_k = 0.5
resistance_k_per_w = 1.0
heated_by = ["copper", "inverter"]
"#;

#[test]
fn a_heated_actuator_logs_its_losses_and_winding_temperature() {
    let plain = BenchConfig::from_toml(&hifi_text(), "hifi").unwrap();
    let b = common::build(&plain);
    assert!(!b.signal_names().iter().any(|n| n.ends_with("winding_temperature_c")), "no network, no column");

    // Inserted before the second `[[actuator]]`: the tables belong to the first.
    let text = hifi_text();
    let second = text.match_indices("[[actuator]]").nth(1).expect("two actuators").0;
    let heated = format!("{}{HEAT}\n{}", &text[..second], &text[second..]);
    let c = BenchConfig::from_toml(&heated, "hifi + heat").unwrap();
    let mut b = common::build(&c);
    let names = b.signal_names();
    let column = |name: &str| names.iter().position(|n| n == name).unwrap_or_else(|| panic!("no column {name}"));
    let (t1, t2, inv1, loss1) = (
        column("ema1.winding_temperature_c"),
        column("ema2.winding_temperature_c"),
        column("ema1.inverter_loss_w"),
        column("ema1.motor_loss_w"),
    );
    let mut values = vec![0.0; names.len()];
    // A pitch step: EMA1 accelerates the engine and holds it against its offset gravity.
    b.set_command(bench::protocol::TvcCommand { pitch_deg: 3.0, yaw_deg: 0.0 });
    for k in 0..2000 {
        b.update(k);
        let mut tx = TxQueue::with_capacity(64);
        b.write(k, &LoopStatus::default(), &mut tx);
    }
    b.signals(&mut values);
    // EMA2 has no network: 0. EMA1 moves the engine 3°: current flows, its winding warms
    // above the ambient.
    assert_eq!(values[t2], 0.0);
    assert!(values[t1] > 40.0, "EMA1's winding at {} °C", values[t1]);
    assert!(values[inv1] > 0.0 && values[loss1] > 0.0, "losses {} W, {} W", values[inv1], values[loss1]);
    assert!(values.iter().all(|v| v.is_finite()));
}
