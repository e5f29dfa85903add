//! The run contract of a campaign: the batch clock gives the stepped clock's results, `--set`
//! overrides are checked as the file is, a manifest run finds its line and its criteria, and
//! a batch run's directory is written whole or not at all.

use std::path::{Path, PathBuf};
use std::process::Command;

fn run_env(args: &[&str], env: &[(&str, &str)]) -> (i32, String, String) {
    let mut command = Command::new(env!("CARGO_BIN_EXE_tvc-hil"));
    command.args(args).env_remove("SLURM_ARRAY_TASK_ID").env_remove("JOB_COMPLETION_INDEX");
    for (k, v) in env {
        command.env(k, v);
    }
    let out = command.output().expect("the binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn run(args: &[&str]) -> (i32, String, String) {
    run_env(args, &[])
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tvc-hil-batch-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn repo_file(path: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(path).display().to_string()
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&read(path)).unwrap()
}

/// The same inputs on the stepped clock (the stand-in on its own thread, one SYNC per cycle)
/// and on the batch clock (played on the loop's thread): the same signals, bit for bit, and
/// the same metrics, for the stand and for the flying vehicle.
#[test]
fn the_batch_clock_gives_the_stepped_clocks_results_bit_for_bit() {
    let dir = scratch("same");
    for (name, config, duration) in [
        ("stand", repo_file("configs/callisto.toml"), "0.5"),
        ("flight", repo_file("configs/callisto-flight.toml"), "0.3"),
    ] {
        let [stepped, batch] = ["stepped", "batch"].map(|clock| dir.join(format!("{name}-{clock}")));
        for (clock, out) in [("stepped", &stepped), ("batch", &batch)] {
            let (code, o, e) = run(&[
                "run",
                "--config",
                &config,
                "--clock",
                clock,
                "--duration",
                duration,
                "--out",
                out.to_str().unwrap(),
            ]);
            assert_eq!(code, 0, "{clock}: {o}{e}");
        }
        let signals = read(&stepped.join("signals.csv"));
        assert!(signals.lines().count() > 250, "{name}: a signal row per cycle");
        assert!(signals == read(&batch.join("signals.csv")), "{name}: signals.csv differs between the clocks");
        assert_eq!(read(&stepped.join("metrics.json")), read(&batch.join("metrics.json")), "{name}");
        let metrics = json(&batch.join("metrics.json"));
        assert_eq!(metrics["figures"]["vehicle"].is_object(), name == "flight", "{metrics}");
        let summary = json(&batch.join("summary.json"));
        assert_eq!(summary["clock"], "batch");
        assert_eq!(summary["tracking"], json(&stepped.join("summary.json"))["tracking"]);
    }
}

/// `--set` lands in the effective configuration and changes the run as the same key in the
/// file would; an unknown key, a wrong type and an out-of-range value are refused naming it.
#[test]
fn overrides_are_typed_and_checked_like_the_file() {
    let dir = scratch("set");
    let out = dir.join("run");
    let (code, o, e) = run(&[
        "run",
        "--clock",
        "batch",
        "--duration",
        "0.5",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "actuator.0.controller.natural_frequency_rad_s=15",
    ]);
    assert_eq!(code, 0, "{o}{e}");
    let config: toml::Table = toml::from_str(&read(&out.join("config.toml"))).unwrap();
    assert_eq!(config["actuator"][0]["controller"]["natural_frequency_rad_s"].as_integer(), Some(15));
    assert_eq!(config["actuator"][1]["controller"]["natural_frequency_rad_s"].as_float(), Some(30.0));
    // A slower pitch actuator tracks the same steps (the first at 0.3 s) worse.
    let base = dir.join("base");
    assert_eq!(run(&["run", "--clock", "batch", "--duration", "0.5", "--out", base.to_str().unwrap()]).0, 0);
    let rms = |d: &Path| json(&d.join("metrics.json"))["figures"]["tracking"]["pitch_rms_deg"].as_f64().unwrap();
    assert!(rms(&out) > rms(&base), "{} vs {}", rms(&out), rms(&base));
    for (set, key, why) in [
        ("actuator.0.controller.natural_frequency=15", "natural_frequency", "unknown field"),
        ("actuator.0.controller.natural_frequency_rad_s=fast", "natural_frequency_rad_s", "invalid type"),
        ("loop.period_s=-1", "loop.period_s", ""),
        ("actuator.2.motor.level=1", "actuator", "2 elements"),
    ] {
        let (code, _, e) = run(&["run", "--clock", "batch", "--duration", "0.01", "--set", set]);
        assert_eq!(code, 2, "{set}: {e}");
        assert!(e.contains(key) && e.contains(why), "{set}: {e}");
    }
}

/// A scripted profile file flies the same as the same steps in `[standin] steps`.
#[test]
fn a_profile_file_flies_like_the_same_standin_steps() {
    let dir = scratch("profile");
    let profile = dir.join("profile.toml");
    std::fs::write(&profile, "[[command]]\nt_s = 0.0\npitch_deg = 0.0\nyaw_deg = 0.0\n\n[[command]]\nt_s = 0.05\npitch_deg = 1.5\nyaw_deg = -0.5\n").unwrap();
    let (a, b) = (dir.join("a"), dir.join("b"));
    let (code, o, e) = run(&[
        "run",
        "--clock",
        "batch",
        "--duration",
        "0.2",
        "--profile",
        profile.to_str().unwrap(),
        "--out",
        a.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{o}{e}");
    let (code, o, e) = run(&[
        "run",
        "--clock",
        "batch",
        "--duration",
        "0.2",
        "--set",
        "standin.steps=[[0.0, 0.0, 0.0], [0.05, 1.5, -0.5]]",
        "--out",
        b.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{o}{e}");
    assert!(read(&a.join("signals.csv")) == read(&b.join("signals.csv")));
    std::fs::write(&profile, "[[command]]\nt_s = 0.0\npitch_deg = 120.0\nyaw_deg = 0.0\n").unwrap();
    let (code, _, e) = run(&["run", "--clock", "batch", "--duration", "0.01", "--profile", profile.to_str().unwrap()]);
    assert!(code == 2 && e.contains("command[0]"), "{e}");
}

fn write_manifest(dir: &Path, criteria: &str, lines: &[&str]) -> PathBuf {
    std::fs::copy(repo_file("configs/callisto.toml"), dir.join("base.toml")).unwrap();
    let header = format!(
        r#"{{"manifest":1,"spec_sha256":"x","seed":1,"runs":{},"base_config":"base.toml","duration_s":0.5,"criteria":[{criteria}],"inputs":["actuator.0.controller.natural_frequency_rad_s"]}}"#,
        lines.len()
    );
    let path = dir.join("manifest.jsonl");
    std::fs::write(&path, [header.as_str()].iter().chain(lines).map(|l| format!("{l}\n")).collect::<String>()).unwrap();
    path
}

/// `--manifest FILE --index N` (or the index from Slurm's or Kubernetes' variable) runs that
/// line on the batch clock into the campaign's run directory; its criteria decide the exit.
#[test]
fn a_manifest_run_takes_its_line_its_directory_and_its_verdict() {
    let dir = scratch("manifest");
    let lines = [
        r#"{"index":0,"seed":11,"set":{"actuator.0.controller.natural_frequency_rad_s":30.0}}"#,
        r#"{"index":1,"seed":12,"set":{"actuator.0.controller.natural_frequency_rad_s":10.0}}"#,
    ];
    // The slower actuator tracks worse (see the override test); the bound only has to lie
    // between the two runs' pitch rms over these 0.5 s (0.24 and 0.36 deg).
    let manifest = write_manifest(&dir, r#"{"metric":"tracking.pitch_rms_deg","max":0.3}"#, &lines);
    let m = manifest.to_str().unwrap();
    let (code, o, e) = run(&["run", "--manifest", m, "--index", "0"]);
    assert_eq!(code, 0, "{o}{e}");
    let metrics = json(&dir.join("runs/000000/metrics.json"));
    assert_eq!(
        (metrics["index"].as_u64(), metrics["seed"].as_u64(), metrics["passed"].as_bool()),
        (Some(0), Some(11), Some(true))
    );
    let (code, o, e) = run_env(&["run", "--manifest", m], &[("SLURM_ARRAY_TASK_ID", "1")]);
    assert_eq!(code, 1, "fails its criterion: {o}{e}");
    assert!(o.contains("criterion failed: tracking.pitch_rms_deg"), "{o}");
    let metrics = json(&dir.join("runs/000001/metrics.json"));
    assert_eq!((metrics["index"].as_u64(), metrics["passed"].as_bool()), (Some(1), Some(false)));
    let (code, _, _) = run_env(&["run", "--manifest", m], &[("JOB_COMPLETION_INDEX", "0")]);
    assert_eq!(code, 0);
    // Bad input: no index, one beyond the runs, a manifest whose lines do not match its header.
    let (code, _, e) = run(&["run", "--manifest", m]);
    assert!(code == 2 && e.contains("--index"), "{e}");
    let (code, _, e) = run(&["run", "--manifest", m, "--index", "2"]);
    assert!(code == 2 && e.contains("runs 0..2"), "{e}");
    let bad = write_manifest(&dir, "", &lines[1..]);
    let (code, _, e) = run(&["run", "--manifest", bad.to_str().unwrap(), "--index", "0"]);
    assert!(code == 2 && e.contains("run index 1 where 0 was due"), "{e}");
    let bad = write_manifest(&dir, r#"{"metric":"tracking.nope","max":1}"#, &lines);
    let (code, _, e) = run(&["run", "--manifest", bad.to_str().unwrap(), "--index", "0"]);
    assert!(code == 2 && e.contains("unknown metric `tracking.nope`"), "{e}");
}

/// A batch run writes into `.NAME.partial` and renames it at the end: a left-over partial
/// directory of a killed run is redone, and a directory that is no run directory is kept.
#[test]
fn a_batch_run_directory_is_written_whole_or_not_at_all() {
    let dir = scratch("atomic");
    let out = dir.join("run");
    let partial = dir.join(".run.partial");
    std::fs::create_dir_all(&partial).unwrap();
    std::fs::write(partial.join("signals.csv"), "half-written").unwrap();
    let (code, o, e) = run(&["run", "--clock", "batch", "--duration", "0.05", "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{o}{e}");
    assert!(!partial.exists() && out.join("metrics.json").is_file());
    assert!(read(&out.join("signals.csv")).starts_with("cycle,"));
    // Running it again replaces it.
    let (code, _, _) = run(&["run", "--clock", "batch", "--duration", "0.05", "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0);
    let other = dir.join("photos");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join("cat.jpg"), "meow").unwrap();
    let (code, _, e) = run(&["run", "--clock", "batch", "--duration", "0.05", "--out", other.to_str().unwrap()]);
    assert!(code == 2 && e.contains("not a run directory"), "{e}");
    assert_eq!(read(&other.join("cat.jpg")), "meow");
    // The batch clock needs the in-process stand-in.
    let (code, _, e) = run(&["run", "--clock", "batch", "--bus", "vcan0", "--duration", "0.05"]);
    assert!(code == 2 && e.contains("loopback"), "{e}");
}
