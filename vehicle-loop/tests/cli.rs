//! The `tvc-hil` binary as a user meets it: the embedded default, bad input, and
//! the realtime run's timing report. No CAN needed (loopback bus).

use std::process::Command;

fn tvc_hil() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tvc-hil"))
}

fn run(args: &[&str]) -> (i32, String, String) {
    let out = tvc_hil().args(args).output().expect("the binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_malformed_config_names_file_key_and_reason() {
    let dir = std::env::temp_dir().join(format!("tvc-hil-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("broken.toml");
    let text = vehicle_loop::config::DEFAULT_CONFIG_TOML.replacen("substeps = 10", "substeps = -3", 1);
    std::fs::write(&path, text).unwrap();
    let (code, _, err) = run(&["run", "--config", path.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("broken.toml") && err.contains("loop.substeps") && err.contains("invalid value"), "{err}");
    let (code, _, err) = run(&["run", "--config", dir.join("missing.toml").to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("missing.toml") && err.contains("cannot read"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_missing_interface_says_how_to_create_it() {
    let (code, _, err) = run(&["run", "--bus", "nosuchcan0", "--duration", "0.01"]);
    assert_eq!(code, 2, "{err}");
    // Without kernel CAN support the message points at the VM runner; with it, at vcan-up.sh.
    assert!(err.contains("nosuchcan0") && err.contains("vcan-setup"), "{err}");
}

#[test]
fn bad_command_line_values_are_refused() {
    let (code, _, err) = run(&["run", "--duration", "-1"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--duration"), "{err}");
    let (code, _, err) = run(&["run", "--clock", "sometimes"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("sometimes"), "{err}");
}

/// The acceptance run of the loop: 10 s in real time on the loopback bus prints
/// its wake-up latency figures and the overrun count. What the figures are depends
/// on the machine; that they are reported, consistent and complete does not.
#[test]
fn a_ten_second_realtime_run_prints_its_timing() {
    let (code, out, err) = run(&["run", "--clock", "realtime", "--duration", "10"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("run: 10000 cycles"), "{out}");
    let line = out.lines().find(|l| l.starts_with("timing: wake-up latency min/avg/p99/max = ")).expect(&out);
    let figures: Vec<f64> =
        line.rsplit("= ").next().unwrap().trim_end_matches(" us").split('/').map(|v| v.parse().unwrap()).collect();
    assert_eq!(figures.len(), 4, "{line}");
    assert!(figures[0] <= figures[1] && figures[1] <= figures[3] && figures[2] <= figures[3], "{line}");
    assert!(out.contains("overruns "), "{out}");
    assert!(out.contains("0 bad CRC") && out.contains("0 E2E errors"), "{out}");
}

/// A compliant screw (level 2, k = 5e7 N/m) adds a mode at ω = √(k·(1/(J·N²) + 1/m)),
/// J·N² = 1.5e-4·(2π/5 mm)² = 236.9 kg, m = 30 kg·m²/(0.45 m)² = 148.1 kg: 740.7 rad/s.
/// A 1 ms step cannot resolve it; the error gives the largest step, 0.2/ω = 270 µs.
#[test]
fn a_step_too_large_for_the_chosen_levels_is_refused_with_the_largest_allowed() {
    let dir = std::env::temp_dir().join(format!("tvc-hil-step-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("stiff.toml");
    let text = vehicle_loop::config::DEFAULT_CONFIG_TOML.replacen("substeps = 10", "substeps = 1", 1).replace(
        "level = 1                        # rigid, lossless roller screw",
        "level = 2\nefficiency = 0.85\nstiffness_n_per_m = 5.0e7\ndamping_n_s_per_m = 2.0e3",
    );
    std::fs::write(&path, text).unwrap();
    let (code, _, err) = run(&["run", "--config", path.to_str().unwrap(), "--duration", "0.01"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("loop.substeps") && err.contains("actuator[0]"), "{err}");
    let allowed: f64 =
        err.split("largest step allowed is ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    let omega =
        (5.0e7f64 * (1.0 / (1.5e-4 * (std::f64::consts::TAU / 0.005f64).powi(2)) + 0.45f64.powi(2) / 30.0)).sqrt();
    assert!((allowed / (0.2 / omega * 1e6) - 1.0).abs() < 0.01, "{allowed} us vs {}", 0.2 / omega * 1e6);
    // The same actuator at the default 100 us step runs.
    let ok = std::fs::read_to_string(&path).unwrap().replacen("substeps = 1", "substeps = 10", 1);
    std::fs::write(&path, ok).unwrap();
    let (code, out, err) = run(&["run", "--config", path.to_str().unwrap(), "--clock", "stepped", "--duration", "0.5"]);
    assert_eq!(code, 0, "{out}{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The switched drive (PDE 4 at 20 kHz) needs 2π·f_c·dt ≤ 0.2: at most 1.59 µs. At 10 µs
/// the shipped PWM configuration is refused, naming the carrier and the largest step.
#[test]
fn a_step_too_coarse_for_the_pwm_carrier_is_refused() {
    let dir = std::env::temp_dir().join(format!("tvc-hil-pwm-step-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("coarse.toml");
    let shipped =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/callisto-pwm.toml")).unwrap();
    let text = shipped.replacen("substeps = 1000 ", "substeps = 100 ", 1);
    assert_ne!(text, shipped, "the shipped PWM config's substeps line changed");
    std::fs::write(&path, text).unwrap();
    let (code, _, err) = run(&["run", "--config", path.to_str().unwrap(), "--duration", "0.01"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("loop.substeps") && err.contains("PWM carrier"), "{err}");
    let allowed: f64 =
        err.split("largest step allowed is ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    let expected_us = 0.2 / (std::f64::consts::TAU * 20e3) * 1e6;
    assert!((allowed - expected_us).abs() < 0.05, "{allowed} us vs {expected_us}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The shipped switched-drive configuration (PDE 4 / motor 3 / transmission 6, 1 µs step)
/// flies the stand-in's profile with clean E2E in both directions.
#[test]
fn the_pwm_config_runs() {
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/callisto-pwm.toml");
    let (code, out, err) = run(&["run", "--config", config, "--clock", "stepped", "--duration", "0.5"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("run: 500 cycles") && out.contains("0 bad CRC") && out.contains("0 E2E errors"), "{out}");
}

/// The shipped high-fidelity configuration (PDE 3 / motor 3 / transmission 6) loads, passes
/// the step check and flies the stand-in's profile with clean E2E in both directions.
#[test]
fn the_high_fidelity_config_runs() {
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/callisto-hifi.toml");
    let (code, out, err) = run(&["run", "--config", config, "--clock", "stepped", "--duration", "1.2"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("run: 1200 cycles") && out.contains("0 bad CRC") && out.contains("0 E2E errors"), "{out}");
}
