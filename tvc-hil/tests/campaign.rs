//! `tvc-hil campaign plan` and `campaign run`: a campaign's table does not depend on how many
//! workers ran it, a run re-run alone gives the same bytes, a stopped campaign resumes, a run
//! that cannot run is recorded without stopping the others, and bad specs are refused.

use std::path::{Path, PathBuf};
use std::process::Command;

fn run(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_tvc-hil")).args(args).output().expect("the binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tvc-hil-campaign-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A small campaign on the embedded default: 8 runs of 0.4 s, every kind of dispersion.
const SPEC: &str = r#"
duration_s = 0.4
runs = 8
seed = 2026
sampling = "lhs"

[[criterion]]
metric = "tracking.pitch_rms_deg"
max = 0.25

[[dispersion]]
key = "actuator.*.controller.natural_frequency_rad_s"
distribution = "uniform"
min = 10.0
max = 40.0

[[dispersion]]
key = "actuator.*.controller.damping_ratio"
shared = true
distribution = "truncated_normal"
mean = 0.7
std = 0.1
min = 0.5
max = 0.9

[[dispersion]]
key = "actuator.1.motor.rotor_inertia_kg_m2"
distribution = "choice"
values = [1.5e-4, 2.0e-4]
weights = [3, 1]

[[correlation]]
keys = ["actuator.0.controller.natural_frequency_rad_s", "actuator.1.controller.natural_frequency_rad_s"]
rho = 0.8
"#;

fn plan(dir: &Path, spec: &str) -> (i32, String, String) {
    let path = dir.join("spec.toml");
    std::fs::write(&path, spec).unwrap();
    run(&["campaign", "plan", path.to_str().unwrap(), "--out", dir.join("c").to_str().unwrap()])
}

#[test]
fn one_worker_or_two_give_the_same_table_and_a_run_alone_the_same_bytes() {
    let [one, two] = ["one", "two"].map(scratch);
    for (dir, workers) in [(&one, "1"), (&two, "2")] {
        let (code, o, e) = plan(dir, SPEC);
        assert_eq!(code, 0, "{o}{e}");
        let (code, o, e) = run(&["campaign", "run", dir.join("c").to_str().unwrap(), "--workers", workers]);
        assert_eq!(code, 0, "{o}{e}");
        assert!(o.contains("8 runs now, 0 complete before"), "{o}");
    }
    let table = read(&one.join("c/campaign.csv"));
    assert_eq!(table, read(&two.join("c/campaign.csv")));
    let rows: Vec<&str> = table.lines().collect();
    assert_eq!(rows.len(), 9, "{table}");
    assert!(rows[1..].iter().all(|r| r.contains(",passed,") || r.contains(",failed,criteria: tracking.pitch_rms_deg")));
    // The shared damping ratio is one draw on both actuators; the correlated bandwidths move together.
    let header: Vec<&str> = rows[0].split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("{name}"));
    let values = |name: &str| -> Vec<f64> {
        rows[1..].iter().map(|r| r.split(',').nth(col(name)).unwrap().parse().unwrap()).collect()
    };
    assert_eq!(values("actuator.0.controller.damping_ratio"), values("actuator.1.controller.damping_ratio"));
    assert!(values("actuator.0.controller.damping_ratio").iter().all(|z| (0.5..=0.9).contains(z)));
    assert!(values("actuator.1.motor.rotor_inertia_kg_m2").iter().all(|j| *j == 1.5e-4 || *j == 2.0e-4));
    // Run 5 again, alone, elsewhere: the same metrics.json, byte for byte.
    let alone = one.join("alone");
    let manifest = one.join("c/manifest.jsonl");
    let (code, o, e) =
        run(&["run", "--manifest", manifest.to_str().unwrap(), "--index", "5", "--out", alone.to_str().unwrap()]);
    assert!(code == 0 || code == 1, "{o}{e}");
    assert_eq!(read(&alone.join("metrics.json")), read(&one.join("c/runs/000005/metrics.json")));
    // The report counts what the table says and lists the worst run first.
    let (code, o, e) = run(&["campaign", "report", one.join("c").to_str().unwrap()]);
    assert_eq!(code, 0, "{o}{e}");
    let report: serde_json::Value = serde_json::from_str(&read(&one.join("c/report.json"))).unwrap();
    let passed = rows[1..].iter().filter(|r| r.contains(",passed,")).count();
    assert_eq!((report["complete"].as_u64(), report["passed"].as_u64()), (Some(8), Some(passed as u64)));
    let [lo, hi] = [0, 1].map(|k| report["pass_rate_wilson95"][k].as_f64().unwrap());
    assert!(lo <= passed as f64 / 8.0 && passed as f64 / 8.0 <= hi);
    let rms = values("tracking.pitch_rms_deg");
    let worst = rms.iter().cloned().fold(f64::MIN, f64::max);
    assert_eq!(report["worst"][0]["value"].as_f64(), Some(worst));
    assert!(report["worst"][0]["command"].as_str().unwrap().contains("--index"));
    assert!(read(&one.join("c/report.html")).contains("Wilson"));
}

#[test]
fn a_stopped_campaign_resumes_and_a_run_that_cannot_run_is_recorded() {
    let dir = scratch("resume");
    let (code, o, e) = plan(&dir, &SPEC.replace("runs = 8", "runs = 4"));
    assert_eq!(code, 0, "{o}{e}");
    let c = dir.join("c");
    let cs = c.to_str().unwrap();
    assert_eq!(run(&["campaign", "run", cs, "--workers", "2"]).0, 0);
    let table = read(&c.join("campaign.csv"));
    // A kill half-way through run 2: its directory gone, a partial one left.
    std::fs::remove_dir_all(c.join("runs/000002")).unwrap();
    std::fs::create_dir_all(c.join("runs/.000002.partial")).unwrap();
    let (code, o, _) = run(&["campaign", "run", cs]);
    assert_eq!(code, 0);
    assert!(o.contains("1 runs now, 3 complete before"), "{o}");
    assert_eq!(read(&c.join("campaign.csv")), table);
    assert!(!c.join("runs/.000002.partial").exists());
    // Run 1's line made impossible (a negative bandwidth): recorded with its reason, the
    // others still complete.
    let manifest = read(&c.join("manifest.jsonl"));
    let mut lines: Vec<String> = manifest.lines().map(str::to_string).collect();
    let mut line: serde_json::Value = serde_json::from_str(&lines[2]).unwrap();
    line["set"]["actuator.0.controller.natural_frequency_rad_s"] = serde_json::json!(-5.0);
    lines[2] = line.to_string();
    std::fs::write(c.join("manifest.jsonl"), lines.join("\n") + "\n").unwrap();
    std::fs::remove_dir_all(c.join("runs/000001")).unwrap();
    let (code, o, e) = run(&["campaign", "run", cs]);
    assert_eq!(code, 1, "{o}{e}");
    assert!(o.contains("1 could not run"), "{o}");
    let reason = read(&c.join("errors/000001.txt"));
    assert!(reason.contains("exit code 2") && reason.contains("natural_frequency_rad_s"), "{reason}");
    let table = read(&c.join("campaign.csv"));
    assert!(
        table.lines().nth(2).unwrap().starts_with("1,") && table.lines().nth(2).unwrap().contains(",error,"),
        "{table}"
    );
    // The spec edited after planning: the manifest no longer matches it.
    std::fs::write(c.join("spec.toml"), SPEC.replace("seed = 2026", "seed = 7")).unwrap();
    let (code, _, e) = run(&["campaign", "run", cs]);
    assert!(code == 2 && e.contains("does not match its spec"), "{e}");
}

#[test]
fn bad_specs_are_refused_naming_what_is_wrong() {
    let dir = scratch("bad");
    for (from, to, wanted) in [
        ("controller.damping_ratio\"", "controller.damping\"", "damping"),
        ("std = 0.1", "std = -0.1", "std must be positive"),
        ("min = 10.0\nmax = 40.0", "min = 40.0\nmax = 10.0", "must be below max"),
        ("rho = 0.8", "rho = 1.5", "|rho| < 1"),
        ("distribution = \"uniform\"", "distribution = \"lognormal\"", "unknown distribution"),
        ("metric = \"tracking.pitch_rms_deg\"", "metric = \"tracking.pitch\"", "unknown metric"),
        ("runs = 8", "runs = 0", "runs must be"),
        ("values = [1.5e-4, 2.0e-4]", "values = [\"big\", \"small\"]", "run 0"),
    ] {
        let spec = SPEC.replace(from, to);
        assert_ne!(spec, SPEC, "{from}");
        let (code, _, e) = plan(&dir, &spec);
        assert_eq!(code, 2, "{to}: {e}");
        assert!(e.contains(wanted), "{to}: {e}");
    }
}
