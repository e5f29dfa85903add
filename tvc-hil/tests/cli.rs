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
    let text = bench::config::DEFAULT_CONFIG_TOML.replacen("substeps = 10", "substeps = -3", 1);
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
    let text = bench::config::DEFAULT_CONFIG_TOML.replacen("substeps = 10", "substeps = 1", 1).replace(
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

/// The multi-rate split: the PWM chain at a 50 µs physics step with 50 electrical steps
/// of 1 µs runs; with 5 electrical steps (10 µs) it is refused on `loop.electrical_substeps`,
/// naming the carrier and the largest electrical step, 0.2/(2π·20 kHz) = 1.59 µs.
#[test]
fn the_split_pwm_chain_runs_and_a_coarse_electrical_step_is_refused() {
    let dir = std::env::temp_dir().join(format!("tvc-hil-split-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("split.toml");
    let shipped =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/callisto-pwm.toml")).unwrap();
    let split = |n: u32| shipped.replacen("substeps = 1000 ", &format!("substeps = 20\nelectrical_substeps = {n} "), 1);
    assert_ne!(split(50), shipped, "the shipped PWM config's substeps line changed");
    std::fs::write(&path, split(5)).unwrap();
    let (code, _, err) = run(&["run", "--config", path.to_str().unwrap(), "--duration", "0.01"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("loop.electrical_substeps") && err.contains("PWM carrier"), "{err}");
    let allowed: f64 =
        err.split("largest step allowed is ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    let expected_us = 0.2 / (std::f64::consts::TAU * 20e3) * 1e6;
    assert!((allowed - expected_us).abs() < 0.005, "{allowed} us vs {expected_us}");
    std::fs::write(&path, split(50)).unwrap();
    let (code, out, err) = run(&["run", "--config", path.to_str().unwrap(), "--clock", "stepped", "--duration", "0.5"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("run: 500 cycles") && out.contains("0 bad CRC") && out.contains("0 E2E errors"), "{out}");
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

/// The run directory holds the effective configuration, the CAN trace of every frame both
/// ways, and the histograms; in lockstep each cycle answers exactly one command, so every
/// count follows from the cycle count the run was asked for.
#[test]
fn a_run_directory_holds_the_config_the_can_trace_and_the_histograms() {
    let dir = std::env::temp_dir().join(format!("tvc-hil-rundir-{}", std::process::id()));
    let cycles = 200u64;
    let (code, out, err) = run(&["run", "--clock", "stepped", "--duration", "0.2", "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 0, "{out}{err}");
    let config = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    assert_eq!(config, bench::config::DEFAULT_CONFIG_TOML);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["cycles"], cycles);
    // The stand-in sends TVC_CMD then SYNC per cycle; the bench answers with TVC_STATE every
    // cycle and EMA1/EMA2_STATUS every fifth (cycle times 1 ms and 5 ms in the DBC).
    let rx = 2 * cycles;
    let tx = cycles + 2 * cycles / 5;
    assert_eq!(summary["rx"]["frames"], rx);
    assert_eq!(summary["tx"]["frames"], tx);
    let trace = std::fs::read_to_string(dir.join("can.log")).unwrap();
    assert_eq!(trace.lines().count() as u64, rx + tx);
    let (cmd, state) = (trace.matches(" loopback 100#").count(), trace.matches(" loopback 180#").count());
    assert_eq!((cmd as u64, state as u64), (cycles, cycles));
    let histograms: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("histograms.json")).unwrap()).unwrap();
    let total = |h: &serde_json::Value| h.as_array().unwrap().iter().map(|b| b[1].as_u64().unwrap()).sum::<u64>();
    assert_eq!(total(&histograms["compute_ns"]), cycles);
    assert_eq!(total(&histograms["rx_to_tx_ns"]), cycles);
    assert_eq!(total(&histograms["wake_latency_ns"]), 0, "no wake-ups under the stepped clock");
    assert_eq!(total(&histograms["inter_arrival_ns"]["SYNC"]), cycles - 1);
    assert_eq!(summary["timing"]["rx_to_tx_ns"]["count"], cycles);
    assert_eq!(summary["timing"]["overrun_policy"], "skip");
    // Real-time treatment is for the realtime clock only.
    assert_eq!(summary["rt"]["requested"]["priority"], serde_json::Value::Null);
    std::fs::remove_dir_all(&dir).ok();
}

/// Realtime options on the command line: a priority out of range and an unknown overrun
/// policy are refused by name; `--overrun halt` with a period no loop can keep stops the run
/// at its first overrun with exit code 3.
#[test]
fn realtime_options_are_checked_and_halt_stops_the_run() {
    let (code, _, err) = run(&["run", "--priority", "120", "--duration", "0.01"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--priority"), "{err}");
    let (code, _, err) = run(&["run", "--overrun", "sometimes", "--duration", "0.01"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--overrun") && err.contains("allow N"), "{err}");
    // A 100 µs period of 100 PWM-chain substeps (~0.4 µs each, so ~40 µs of work) plus
    // a wake-up of tens of µs on this kernel: the first overrun comes within the second.
    let dir = std::env::temp_dir().join(format!("tvc-hil-halt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("tight.toml");
    let shipped =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/callisto-pwm.toml")).unwrap();
    let text = shipped.replacen("period_s = 0.001 ", "period_s = 0.0001 ", 1).replacen(
        "substeps = 1000 ",
        "substeps = 100 ",
        1,
    );
    assert_ne!(text, shipped);
    std::fs::write(&path, text).unwrap();
    let (code, out, err) =
        run(&["run", "--config", path.to_str().unwrap(), "--overrun", "halt", "--duration", "1", "--priority", "0"]);
    assert_eq!(code, 3, "{out}{err}");
    assert!(out.contains("stopped: Overrun") && out.contains("overruns 1 ") && out.contains("policy halt"), "{out}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A batch run faster than real time reports its progress once a second when asked.
#[test]
fn a_batch_run_shows_progress() {
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/callisto-pwm.toml");
    // Long enough to last past the first second (the PWM chain runs ~3.5x real time in a
    // release build, slower in the tests' opt-level 1 build).
    let (duration, cycles) = ("3", 3000);
    let (code, out, err) =
        run(&["run", "--config", config, "--clock", "stepped", "--duration", duration, "--progress"]);
    assert_eq!(code, 0, "{out}{err}");
    let line = err.lines().find(|l| l.starts_with("progress: ")).expect(&err);
    assert!(line.contains(&format!(" of {cycles} (")) && line.contains("x real time"), "{line}");
}

/// `tvc-hil latency` measures the idle loop and cyclictest in turns and writes a run
/// directory that `tvc-hil report` turns into a report with the comparison: counts follow
/// from the duration and period asked for (1 s of 1 ms wake-ups each, in two rounds).
#[test]
fn latency_measures_the_loop_beside_cyclictest_and_reports_it() {
    let dir = std::env::temp_dir().join(format!("tvc-hil-latency-{}", std::process::id()));
    let (code, out, err) = run(&["latency", "--duration", "2", "--rounds", "2", "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("latency: loop ") && out.contains("over 2000 wake-ups"), "{out}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["kind"], "latency");
    assert_eq!(summary["timing"]["wake_latency_ns"]["count"], 2000);
    assert!(summary["machine"]["kernel_release"].is_string(), "{summary}");
    let cyclictest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("cyclictest.json")).unwrap()).unwrap();
    let installed = std::process::Command::new("sh").args(["-c", "command -v cyclictest"]).output().unwrap();
    if installed.status.success() {
        assert_eq!(cyclictest["available"], true, "{cyclictest}");
        let samples = cyclictest["latency_us"]["count"].as_u64().unwrap();
        // cyclictest's own loop: about one wake-up per period for -D seconds, per round.
        assert!((1900..=2000).contains(&samples), "{samples} cyclictest samples");
        assert!(out.contains("p99 ratio loop/cyclictest = "), "{out}");
    } else {
        assert_eq!(cyclictest["available"], false);
    }
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    if installed.status.success() {
        assert!(report["comparison"]["p99_ratio"].as_f64().unwrap() > 0.0, "{report}");
    }
    assert!(std::fs::read_to_string(dir.join("report.html")).unwrap().contains("<svg"));
    std::fs::remove_dir_all(&dir).ok();
}

/// A directory that is not a run directory is refused with the file and the reason.
#[test]
fn report_refuses_what_is_not_a_run_directory() {
    let dir = std::env::temp_dir().join(format!("tvc-hil-notrun-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (code, _, err) = run(&["report", dir.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("summary.json"), "{err}");
    std::fs::write(dir.join("summary.json"), "{ not json").unwrap();
    let (code, _, err) = run(&["report", dir.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("summary.json"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Without privileges (as `nobody`, with every capability dropped) the realtime run says
/// what it could not get, records it in summary.json, and runs on at normal priority. Only
/// root can drop to nobody; under another user the test has nothing to drop and says so.
#[test]
fn without_privileges_the_run_warns_records_and_runs_on() {
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 || !std::path::Path::new("/usr/bin/setpriv").exists() {
        eprintln!("skipped: needs root and setpriv (util-linux) to run the binary as nobody");
        return;
    }
    let dir = std::env::temp_dir().join(format!("tvc-hil-nopriv-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::set_permissions(&dir, std::os::unix::fs::PermissionsExt::from_mode(0o777)).unwrap();
    let out = Command::new("/usr/bin/setpriv")
        .args(["--reuid=65534", "--regid=65534", "--clear-groups", "--inh-caps=-all", "--"])
        .arg(env!("CARGO_BIN_EXE_tvc-hil"))
        .args(["run", "--clock", "realtime", "--duration", "0.3", "--out", dir.to_str().unwrap()])
        .output()
        .unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert_eq!(out.status.code(), Some(0), "{stdout}{stderr}");
    assert!(stderr.contains("warning: SCHED_FIFO priority 80 refused"), "{stderr}");
    assert!(stdout.contains("scheduling=SCHED_OTHER") && stdout.contains("run: 300 cycles"), "{stdout}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["rt"]["obtained"]["policy"], "SCHED_OTHER");
    assert_eq!(summary["rt"]["requested"]["priority"], 80);
    let warnings = summary["rt"]["warnings"].as_array().unwrap();
    assert!(warnings.iter().any(|w| w.as_str().unwrap().contains("SCHED_FIFO")), "{warnings:?}");
    std::fs::remove_dir_all(&dir).ok();
}

/// `--compare-cyclictest` with the loop pinned runs cyclictest during the run on the loop's CPU
/// one priority above it (same period and duration) and records when and where it ran;
/// `--busy-wait-us` reaches the loop (and a tail as long as the period is refused).
#[test]
fn compare_cyclictest_runs_beside_a_pinned_loop() {
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    if cpus < 2 {
        eprintln!("one CPU: no CPU 1 to pin to");
        return;
    }
    let dir = std::env::temp_dir().join(format!("tvc-hil-beside-{}", std::process::id()));
    let (code, out, err) = run(&[
        "run",
        "--duration",
        "1",
        "--cpu",
        "1",
        "--priority",
        "80",
        "--busy-wait-us",
        "50",
        "--compare-cyclictest",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("during the run, on the loop's CPU 1, one priority above it"), "{out}");
    let ct: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("cyclictest.json")).unwrap()).unwrap();
    assert_eq!(ct["when"], "during", "{ct}");
    assert_eq!((ct["cpu"].as_u64(), ct["priority"].as_u64()), (Some(1), Some(81)), "{ct}");
    assert_eq!((ct["duration_s"].as_u64(), ct["period_us"].as_u64()), (Some(1), Some(1000)), "{ct}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["rt"]["requested"]["busy_wait_us"], 50, "{}", summary["rt"]);
    let report = std::fs::read_to_string(dir.join("report.html")).unwrap();
    assert!(report.contains("during the run, on the loop"), "the report says when cyclictest ran");
    std::fs::remove_dir_all(&dir).ok();
    let (code, _, err) = run(&["run", "--duration", "0.1", "--busy-wait-us", "1000"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--busy-wait-us 1000 is not shorter than the loop period"), "{err}");
}

/// A fault the configured models cannot have is refused at start, naming the fault; a valid
/// scenario runs and is reported per fault.
#[test]
fn a_fault_scenario_is_checked_against_the_models_and_reported() {
    let dir = std::env::temp_dir().join(format!("tvc-hil-faults-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("faults.toml");
    let shipped = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/callisto.toml")).unwrap();
    std::fs::write(
        &path,
        format!("{shipped}\n[[fault]]\nname = \"short\"\nkind = \"winding_short\"\ntarget = \"EMA1\"\nat_s = 0.1\n"),
    )
    .unwrap();
    let (code, _, err) = run(&["run", "--config", path.to_str().unwrap(), "--duration", "0.2", "--clock", "stepped"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("fault[0].kind") && err.contains("motor.level 2 or 3"), "{err}");
    std::fs::write(
        &path,
        format!("{shipped}\n[[fault]]\nname = \"lvdt\"\nkind = \"sensor_bias\"\ntarget = \"EMA2\"\nat_s = 0.1\nvalue = 1e-3\n"),
    )
    .unwrap();
    let (code, out, err) = run(&["run", "--config", path.to_str().unwrap(), "--duration", "0.3"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("fault lvdt (SensorBias on EMA2): 1 activations, 200 cycles active"), "{out}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The example user protocol (ACME board: a DBC plus a mapping) runs on loopback with a
/// silent peer and writes its FD frames to can.log; a stepped loopback run of it, and a
/// mapping with a mistake, are refused with the reason.
#[test]
fn a_user_protocol_runs_and_its_mistakes_are_refused() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let config = root.join("configs/callisto-acme-fd.toml");
    let dir = std::env::temp_dir().join(format!("tvc-hil-cli-acme-{}", std::process::id()));
    let (code, out, err) =
        run(&["run", "--config", config.to_str().unwrap(), "--duration", "0.05", "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("run: 50 cycles"), "{out}");
    let log = std::fs::read_to_string(dir.join("can.log")).unwrap();
    // candump's FD form: ID##<flags><data>; flags 1 = bit-rate switch. One feedback per cycle
    // and the 10 ms status at cycles 0, 10, ..., 40.
    assert_eq!(log.lines().filter(|l| l.contains(" 18FF2010##1")).count(), 50, "{log}");
    assert_eq!(log.lines().filter(|l| l.contains(" 18FF3010#")).count(), 5);

    let (code, _, err) =
        run(&["run", "--config", config.to_str().unwrap(), "--clock", "stepped", "--duration", "0.01"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("bus.mapping") && err.contains("loopback"), "{err}");

    let boards = dir.join("boards");
    std::fs::create_dir_all(&boards).unwrap();
    std::fs::copy(root.join("configs/boards/acme-ema-fd.dbc"), boards.join("acme-ema-fd.dbc")).unwrap();
    let mapping = std::fs::read_to_string(root.join("configs/boards/acme-ema-fd.toml")).unwrap();
    std::fs::write(boards.join("acme-ema-fd.toml"), mapping.replacen("\"ema1.force_meas_n\"", "\"ema1.load_n\"", 1))
        .unwrap();
    std::fs::copy(&config, dir.join("acme.toml")).unwrap();
    let (code, _, err) = run(&["run", "--config", dir.join("acme.toml").to_str().unwrap(), "--duration", "0.01"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("acme-ema-fd.toml") && err.contains("signals[7].from") && err.contains("ema1.load_n"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// `--scenario FILE` replaces the config's fault list with the file's `[[fault]]` tables
/// (copied into the run directory); a bad scenario names its own file and key.
#[test]
fn a_scenario_file_brings_its_faults() {
    let dir = std::env::temp_dir().join(format!("tvc-hil-scenario-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scenario = dir.join("lvdt-drift.toml");
    let text = "[[fault]]\nname = \"lvdt\"\nkind = \"sensor_bias\"\ntarget = \"EMA2\"\nat_s = 0.1\nuntil_s = 0.25\nvalue = 1e-3\n\n\
                [[fault]]\nname = \"sticky\"\nkind = \"friction\"\ntarget = \"EMA1\"\nvalue = 100.0\n";
    std::fs::write(&scenario, text).unwrap();
    let out_dir = dir.join("run");
    let (code, out, err) = run(&[
        "run",
        "--scenario",
        scenario.to_str().unwrap(),
        "--duration",
        "0.3",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{out}{err}");
    // 0.1 s to 0.25 s at 1 ms: 150 cycles; the friction is only switched over CAN (no at_s).
    assert!(out.contains("fault lvdt (SensorBias on EMA2): 1 activations, 150 cycles active"), "{out}");
    assert!(out.contains("fault sticky (Friction on EMA1): 0 activations"), "{out}");
    assert_eq!(std::fs::read_to_string(out_dir.join("scenario.toml")).unwrap(), text);

    std::fs::write(&scenario, text.replace("kind = \"friction\"", "kind = \"frictions\"")).unwrap();
    let (code, _, err) = run(&["run", "--scenario", scenario.to_str().unwrap(), "--duration", "0.01"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("lvdt-drift.toml") && err.contains("fault[1].kind") && err.contains("frictions"), "{err}");
    std::fs::write(&scenario, "[watchdog]\ncommand_timeout_s = 1.0\n").unwrap();
    let (code, _, err) = run(&["run", "--scenario", scenario.to_str().unwrap(), "--duration", "0.01"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("unknown field") && err.contains("watchdog"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// On the shipped default (EMA1 a level-1 torque source) an open-phase fault is refused at
/// start, naming the fault and why, before the run begins.
#[test]
fn an_open_phase_on_a_torque_source_motor_is_refused_at_start() {
    use bench::config::DEFAULT_CONFIG_TOML;
    let dir = std::env::temp_dir().join(format!("tvc-hil-open-phase-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("open.toml");
    let fault = "\n[[fault]]\nname = \"open\"\nkind = \"open_phase\"\ntarget = \"EMA1\"\nphase = \"b\"\nat_s = 0.1\n";
    std::fs::write(&path, format!("{DEFAULT_CONFIG_TOML}{fault}")).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_tvc-hil"))
        .args(["run", "--config", path.to_str().unwrap(), "--duration", "0.2", "--clock", "stepped"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("fault[0].kind") && err.contains("open_phase needs a motor with phase windings"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// `--version` names the git revision the binary was built from (as `git rev-parse` sees
/// this checkout; "unknown" outside one), and `--help` lists the exit codes.
#[test]
fn the_version_names_the_git_revision_and_the_help_the_exit_codes() {
    let (code, out, _) = run(&["--version"]);
    assert_eq!(code, 0);
    let head = Command::new("git").args(["rev-parse", "--short=12", "HEAD"]).output().ok();
    let expected = head
        .filter(|o| o.status.success())
        .map_or("unknown".to_string(), |o| String::from_utf8_lossy(&o.stdout).trim().to_string());
    assert_eq!(out.trim(), format!("tvc-hil {} (git {expected})", env!("CARGO_PKG_VERSION")));
    let (code, help, _) = run(&["--help"]);
    assert_eq!(code, 0);
    assert!(help.contains("Exit codes:") && help.contains("  2  ") && help.contains("  3  "), "{help}");
}

/// Completion scripts for the shells clap_complete knows name every subcommand; an unknown
/// shell is a usage error (exit 2) that lists the known ones.
#[test]
fn completions_cover_every_subcommand_and_a_wrong_shell_is_refused() {
    for shell in ["bash", "zsh", "fish"] {
        let (code, script, err) = run(&["completions", shell]);
        assert_eq!(code, 0, "{shell}: {err}");
        // Option names without their dashes: fish writes `-l compare-cyclictest`.
        for word in ["run", "latency", "report", "completions", "compare-cyclictest", "busy-wait-us"] {
            assert!(script.contains(word), "{shell} completion lacks {word}");
        }
    }
    let (code, _, err) = run(&["completions", "tcsh"]);
    assert_eq!(code, 2);
    assert!(err.contains("bash") && err.contains("zsh"), "{err}");
}

/// The man page is roff made from the same definition as `--help`: its options and exit codes.
#[test]
fn the_man_page_is_made_from_the_command_definition() {
    let (code, page, err) = run(&["man"]);
    assert_eq!(code, 0, "{err}");
    assert!(page.contains(".TH tvc-hil 1"), "{page}");
    for text in ["run", "latency", "completions", "Exit codes:"] {
        assert!(page.contains(text), "the man page lacks {text}");
    }
}
