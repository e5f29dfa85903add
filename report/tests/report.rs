//! The run report against synthetic run directories built here per docs/run-directory.md.
//! Expected figures come from hdrhistogram's own quantiles and from the samples themselves,
//! not from the report code.

use std::path::{Path, PathBuf};

use hdrhistogram::Histogram;
use report::{write_report, MAX_POINTS_PER_SERIES};
use serde_json::{json, Value};

/// A fresh directory under the system's temp dir, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("tvc-report-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Deterministic pseudo-random numbers in [0, 1) (64-bit LCG, Knuth's constants).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Samples, their HDR histogram (the loop's bounds and precision) and its bucket dump.
struct Dist {
    samples: Vec<u64>,
    hist: Histogram<u64>,
}

impl Dist {
    fn new(samples: Vec<u64>) -> Self {
        let mut hist = Histogram::<u64>::new_with_bounds(1, 100_000_000_000, 3).unwrap();
        for &s in &samples {
            hist.record(s).unwrap();
        }
        Dist { samples, hist }
    }

    /// `[[value_ns, count], ...]` as histograms.json holds them: highest equivalent values.
    fn buckets(&self) -> Value {
        let h = &self.hist;
        Value::Array(
            h.iter_recorded()
                .map(|v| json!([h.highest_equivalent(v.value_iterated_to()), v.count_at_value()]))
                .collect(),
        )
    }

    fn count(&self) -> u64 {
        self.samples.len() as u64
    }

    fn mean(&self) -> f64 {
        self.samples.iter().map(|&s| s as f64).sum::<f64>() / self.samples.len() as f64
    }

    /// What summary.json holds for it (the runner's HDR figures).
    fn record(&self) -> Value {
        if self.samples.is_empty() {
            return json!({"count": 0, "min": 0, "avg": 0.0, "p50": 0, "p99": 0, "p999": 0, "max": 0});
        }
        let h = &self.hist;
        json!({"count": h.len(), "min": h.min(), "avg": h.mean(), "p50": h.value_at_quantile(0.5),
               "p99": h.value_at_quantile(0.99), "p999": h.value_at_quantile(0.999), "max": h.max()})
    }

    /// Check a report.json figures record against hdrhistogram and the raw samples.
    fn check(&self, what: &str, got: &Value) {
        let h = &self.hist;
        assert_eq!(got["count"], self.count(), "{what} count");
        if self.samples.is_empty() {
            for key in ["min", "p50", "p99", "p999", "max"] {
                assert_eq!(got[key], 0, "{what} {key}");
            }
            return;
        }
        assert_eq!(got["p50"], h.value_at_quantile(0.5), "{what} p50");
        assert_eq!(got["p99"], h.value_at_quantile(0.99), "{what} p99");
        assert_eq!(got["p999"], h.value_at_quantile(0.999), "{what} p999");
        assert_eq!(got["max"], h.max(), "{what} max");
        assert_eq!(got["min"], h.highest_equivalent(*self.samples.iter().min().unwrap()), "{what} min");
        // Bucket values are within 0.1% of the samples (3 significant digits).
        let avg = got["avg"].as_f64().unwrap();
        assert!((avg - self.mean()).abs() <= self.mean() * 1e-3, "{what} avg {avg} vs {}", self.mean());
    }
}

fn uniform(rng: &mut Lcg, n: usize, lo: f64, hi: f64) -> Vec<u64> {
    (0..n).map(|_| (lo + (hi - lo) * rng.next()) as u64).collect()
}

const CONFIG: &str = "# limits: 0 < stroke && stroke > -1 <script>alert(1)</script>\n[loop]\nperiod_s = 0.001\n";

/// cyclictest's histogram in the fixture: 1000 samples, by hand: cumulative 980 at 20 µs,
/// 995 at 30, 999 at 50, 1000 at 90 -> p50 20, p99 30, p99.9 50, max 90.
fn cyclictest_json() -> Value {
    json!({
        "available": true,
        "command": "cyclictest -m -t1 -p 80 -i 1000 -D 10 -h 10000 -q -a 1",
        "period_us": 1000, "priority": 80, "duration_s": 10, "cpu": 1,
        "latency_us": {"count": 1000, "min": 20, "avg": 20.47, "p50": 20, "p99": 30, "p999": 50, "max": 90},
        "histogram_us": [[20, 980], [30, 15], [50, 4], [90, 1]],
        "overflows": 0,
        "error": null
    })
}

/// A run directory's files, as values the tests can spoil one at a time.
struct Fixture {
    summary: Value,
    histograms: Value,
    signals: String,
    config: Option<String>,
    cyclictest: Option<Value>,
    wake: Dist,
    compute: Dist,
    rx_to_tx: Dist,
    tvc_cmd: Dist,
}

const RT_WARNING: &str = "SCHED_FIFO priority 80 refused (EPERM): run as root or raise RLIMIT_RTPRIO";

fn signals_csv(rows: usize, columns: &[&str]) -> String {
    let mut s = format!("cycle,t_s,{}\n", columns.join(","));
    for k in 0..rows {
        let t = (k + 1) as f64 * 0.001;
        s += &format!("{k},{t}");
        for (j, _) in columns.iter().enumerate() {
            s += &format!(",{}", (t * (j + 1) as f64).sin());
        }
        s.push('\n');
    }
    s
}

const BENCH_COLUMNS: [&str; 8] = [
    "gimbal.pitch_cmd_deg",
    "gimbal.yaw_cmd_deg",
    "gimbal.pitch_meas_deg",
    "gimbal.yaw_meas_deg",
    "ema1.stroke_true_mm",
    "ema2.stroke_true_mm",
    "ema1.motor_torque_n_m",
    "ema2.motor_torque_n_m",
];

impl Fixture {
    fn realtime() -> Self {
        let mut rng = Lcg(7);
        // Wake-up: 20 000 samples 8..30 µs with 1% tail to 150 µs.
        let mut wake = uniform(&mut rng, 19_800, 8_000.0, 30_000.0);
        wake.extend(uniform(&mut rng, 200, 30_000.0, 150_000.0));
        let wake = Dist::new(wake);
        let compute = Dist::new(uniform(&mut rng, 20_000, 3_000.0, 12_000.0));
        let rx_to_tx = Dist::new(uniform(&mut rng, 1_000, 40_000.0, 900_000.0));
        let tvc_cmd = Dist::new(uniform(&mut rng, 1_000, 9_950_000.0, 10_050_000.0));
        let sync = Dist::new(Vec::new());
        let summary = json!({
            "cycles": 20_000, "clock": "realtime", "bus": "loopback", "period_s": 0.001, "substeps": 10,
            "stop_reason": "duration",
            "protocol": {"dbc": "boards/acme-ema-fd.dbc", "mapping": "boards/acme-ema-fd.toml"},
            "rx": {"frames": 1000, "bad_crc": 3, "bus_reopened": 1}, "tx": {"frames": 60_000, "errors": 7},
            "timing": {
                "wake_latency_ns": wake.record(), "compute_ns": compute.record(), "rx_to_tx_ns": rx_to_tx.record(),
                "overruns": 3, "skipped_cycles": 4, "overrun_policy": "skip", "last_overrun_cause": "late_wakeup",
                "inter_arrival_ns": {"TVC_CMD": tvc_cmd.record(), "SYNC": sync.record()}
            },
            "rt": {
                "requested": {"priority": 80, "cpu": 1, "lock_memory": true, "busy_wait_us": 0, "prefault_stack_bytes": 262144},
                "obtained": {"policy": "SCHED_OTHER", "priority": 0, "cpu": 1, "memory_locked": true,
                             "stack_prefaulted_bytes": 262144},
                "warnings": [RT_WARNING]
            },
            "machine": {"kernel_release": "6.1.0-rt-amd64", "kernel_version": "#1 SMP PREEMPT_RT Debian",
                        "preempt_rt": true, "cpu_model": "Test CPU <model> & co", "cpus": 2,
                        "governor": "performance", "hostname": "bench-pc"},
            "log": {"dropped": 0},
            "tracking": {"pitch_rms_deg": 0.01, "pitch_max_deg": 0.1, "yaw_rms_deg": 0.01, "yaw_max_deg": 0.1},
        });
        let histograms = json!({
            "wake_latency_ns": wake.buckets(), "compute_ns": compute.buckets(), "rx_to_tx_ns": rx_to_tx.buckets(),
            "inter_arrival_ns": {"TVC_CMD": tvc_cmd.buckets(), "SYNC": sync.buckets()}
        });
        Fixture {
            summary,
            histograms,
            signals: signals_csv(5000, &BENCH_COLUMNS),
            config: Some(CONFIG.to_string()),
            cyclictest: Some(cyclictest_json()),
            wake,
            compute,
            rx_to_tx,
            tvc_cmd,
        }
    }

    /// A stepped run: no wake-up latency, no cyclictest, no config, rt and machine not
    /// recorded, motor currents logged.
    fn stepped() -> Self {
        let mut f = Fixture::realtime();
        f.wake = Dist::new(Vec::new());
        f.summary["clock"] = json!("stepped");
        f.summary["timing"]["wake_latency_ns"] = f.wake.record();
        f.histograms["wake_latency_ns"] = json!([]);
        f.summary.as_object_mut().unwrap().remove("rt");
        f.summary.as_object_mut().unwrap().remove("machine");
        f.config = None;
        f.cyclictest = None;
        let mut cols: Vec<&str> = BENCH_COLUMNS[..6].to_vec();
        cols.extend(["ema1.current_a", "ema2.current_a", "ema1.motor_torque_n_m"]);
        f.signals = signals_csv(300, &cols);
        f
    }

    fn write(&self, dir: &Path) {
        let put = |name: &str, text: String| std::fs::write(dir.join(name), text).unwrap();
        put("summary.json", serde_json::to_string_pretty(&self.summary).unwrap());
        put("histograms.json", serde_json::to_string(&self.histograms).unwrap());
        put("signals.csv", self.signals.clone());
        if let Some(c) = &self.config {
            put("config.toml", c.clone());
        }
        if let Some(c) = &self.cyclictest {
            put("cyclictest.json", serde_json::to_string_pretty(c).unwrap());
        }
    }
}

fn report_json(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap()
}

/// The `<svg ...>...</svg>` elements of a page.
fn svgs(html: &str) -> Vec<&str> {
    html.match_indices("<svg").map(|(i, _)| &html[i..i + html[i..].find("</svg>").unwrap()]).collect()
}

/// Point counts of each `<polyline points="...">` of an SVG.
fn polyline_points(svg: &str) -> Vec<usize> {
    svg.match_indices("<polyline")
        .map(|(i, _)| {
            let rest = &svg[i..];
            let start = rest.find("points=\"").unwrap() + 8;
            let end = start + rest[start..].find('"').unwrap();
            rest[start..end].split_whitespace().count()
        })
        .collect()
}

#[test]
fn realtime_run_with_cyclictest() {
    let tmp = TempDir::new("realtime");
    let f = Fixture::realtime();
    f.write(&tmp.0);
    let out = write_report(&tmp.0).unwrap();
    assert_eq!(out.html, tmp.0.join("report.html"));
    let r = report_json(&tmp.0);

    f.wake.check("wake", &r["timing"]["wake_latency_ns"]);
    f.compute.check("compute", &r["timing"]["compute_ns"]);
    f.rx_to_tx.check("rx_to_tx", &r["timing"]["rx_to_tx_ns"]);
    f.tvc_cmd.check("TVC_CMD", &r["timing"]["inter_arrival_ns"]["TVC_CMD"]);
    Dist::new(Vec::new()).check("SYNC", &r["timing"]["inter_arrival_ns"]["SYNC"]);
    assert_eq!(r["timing"]["overruns"], 3);
    assert_eq!(r["timing"]["skipped_cycles"], 4);
    assert_eq!(r["timing"]["overrun_policy"], "skip");
    assert_eq!(r["log_dropped"], 0);
    let share = r["timing"]["compute_p999_of_period"].as_f64().unwrap();
    assert!((share - f.compute.hist.value_at_quantile(0.999) as f64 / 1e6).abs() < 1e-12);

    // Loop p99 in µs over cyclictest's hand-computed p99 of 30 µs.
    let loop_p99_us = f.wake.hist.value_at_quantile(0.99) as f64 / 1e3;
    let ratio = r["comparison"]["p99_ratio"].as_f64().unwrap();
    assert!((ratio - loop_p99_us / 30.0).abs() < 1e-12, "{ratio}");
    assert_eq!(r["comparison"]["cyclictest_latency_us"]["p999"], 50.0);
    assert_eq!(r["cyclictest"]["available"], true);
    assert_eq!(r["machine"]["hostname"], "bench-pc");
    assert_eq!(r["rt"]["obtained"]["policy"], "SCHED_OTHER");
    assert_eq!(r["warnings"], json!([format!("real time: {RT_WARNING}")]));
    // The bus: which protocol, and every counter of summary.json's rx and tx.
    assert_eq!(r["protocol"]["mapping"], "boards/acme-ema-fd.toml");
    let counters =
        json!({"rx.frames": 1000, "rx.bad_crc": 3, "rx.bus_reopened": 1, "tx.frames": 60_000, "tx.errors": 7});
    assert_eq!(r["bus_counters"], counters);

    let html = std::fs::read_to_string(&out.html).unwrap();
    for (name, value) in counters.as_object().unwrap() {
        assert!(html.contains(&format!("<tr><td>{name}</td><td>{value}</td></tr>")), "{name} in the report");
    }
    assert!(html.contains("<tr><td>mapping</td><td>boards/acme-ema-fd.toml</td></tr>"));
    // 3 latency histograms + 4 signal plots, each drawing lines.
    let plots = svgs(&html);
    assert_eq!(plots.len(), 7);
    // Axes and ticks are 2-point polylines; a data line has many more.
    let data_lines = |svg: &str| polyline_points(svg).into_iter().filter(|&n| n >= 10).count();
    for svg in &plots {
        assert!(data_lines(svg) >= 1, "a plot without data lines");
    }
    assert_eq!(data_lines(plots[0]), 2, "wake-up latency: the loop's line and cyclictest's");
    // The wake-up plot overlays cyclictest's histogram (two lines and their legend).
    assert!(plots[0].contains("cyclictest (1000 samples"));
    assert!(plots[0].contains("tvc-hil loop (20000 samples)"));
    // 5000 rows decimated to at most 2000 points per line, but not to nothing.
    let signal_points: Vec<usize> = plots[3..].iter().flat_map(|s| polyline_points(s)).collect();
    assert!(signal_points.iter().all(|&n| n <= MAX_POINTS_PER_SERIES), "{signal_points:?}");
    assert!(signal_points.iter().any(|&n| n > MAX_POINTS_PER_SERIES / 2), "{signal_points:?}");
    // Escaped config, machine facts, the rt warning; self-contained.
    assert!(html.contains("# limits: 0 &lt; stroke &amp;&amp; stroke &gt; -1 &lt;script&gt;alert(1)&lt;/script&gt;"));
    assert!(!html.contains("<script"));
    assert!(html.contains("Test CPU &lt;model&gt; &amp; co"));
    assert!(html.contains(RT_WARNING));
    for external in [" src=", " href=", "<link", "@import", "url("] {
        assert!(!html.contains(external), "external resource: {external}");
    }
    assert!(html.contains("Motor torques"));
}

#[test]
fn stepped_run_without_optional_files() {
    let tmp = TempDir::new("stepped");
    let f = Fixture::stepped();
    f.write(&tmp.0);
    write_report(&tmp.0).unwrap();
    let r = report_json(&tmp.0);
    assert_eq!(r["timing"]["wake_latency_ns"]["count"], 0);
    for key in ["comparison", "cyclictest", "rt", "machine"] {
        assert_eq!(r[key], Value::Null, "{key}");
    }
    assert_eq!(r["warnings"], json!([]));
    f.compute.check("compute", &r["timing"]["compute_ns"]);
    let html = std::fs::read_to_string(tmp.0.join("report.html")).unwrap();
    // Wake-up latency is a note, not an empty plot: compute, RX-to-TX and 5 signal plots
    // (command/actual per axis, strokes, torques, currents).
    assert_eq!(svgs(&html).len(), 7);
    assert!(html.contains("no samples (stepped clock"));
    // Currents plotted beside the torques when logged.
    assert!(html.contains("Motor currents") && html.contains("ema2.current_a"));
    assert!(html.contains("Motor torques"));
    assert!(html.contains("not recorded in summary.json"));
    // 300 rows: no decimation, every row drawn.
    let pitch = svgs(&html)[2];
    assert!(polyline_points(pitch).contains(&300), "{:?}", polyline_points(pitch));
}

#[test]
fn unavailable_cyclictest_is_a_warning() {
    let tmp = TempDir::new("no-cyclictest");
    let mut f = Fixture::realtime();
    f.cyclictest = Some(json!({
        "available": false, "command": "cyclictest -m -t1 -p 80 -i 1000 -D 10 -h 10000 -q",
        "period_us": 1000, "priority": 80, "duration_s": 10, "cpu": null, "latency_us": null,
        "histogram_us": [], "overflows": 0, "error": "cyclictest not found (install rt-tests)"
    }));
    f.write(&tmp.0);
    write_report(&tmp.0).unwrap();
    let r = report_json(&tmp.0);
    assert_eq!(r["comparison"], Value::Null);
    let warnings = r["warnings"].as_array().unwrap();
    assert!(warnings.iter().any(|w| w == "cyclictest did not run: cyclictest not found (install rt-tests)"));
    let html = std::fs::read_to_string(tmp.0.join("report.html")).unwrap();
    assert!(!svgs(&html)[0].contains("cyclictest ("));
}

#[test]
fn counts_that_disagree_between_files_are_warned_about() {
    let tmp = TempDir::new("mismatch");
    let mut f = Fixture::realtime();
    f.summary["timing"]["compute_ns"]["count"] = json!(19_999);
    f.write(&tmp.0);
    write_report(&tmp.0).unwrap();
    let r = report_json(&tmp.0);
    assert!(r["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .any(|w| w == "compute time: summary.json counts 19999 samples but histograms.json holds 20000"));
}

/// Spoil one file of a valid fixture; the error must name the file and say what is wrong.
fn expect_error(name: &str, spoil: impl FnOnce(&mut Fixture, &Path), file: &str, says: &str) {
    let tmp = TempDir::new(name);
    let mut f = Fixture::realtime();
    f.write(&tmp.0);
    spoil(&mut f, &tmp.0);
    let err = write_report(&tmp.0).expect_err(name).to_string();
    assert!(err.contains(&tmp.0.join(file).display().to_string()), "{name}: {err}");
    assert!(err.contains(says), "{name}: {err}");
    assert!(!tmp.0.join("report.html").exists(), "{name}: wrote a report anyway");
}

#[test]
fn bad_run_directories_name_the_file_and_the_fault() {
    let write = |dir: &Path, name: &str, text: &str| std::fs::write(dir.join(name), text).unwrap();
    expect_error("no-summary", |_, d| std::fs::remove_file(d.join("summary.json")).unwrap(), "summary.json", "missing");
    expect_error(
        "no-hist",
        |_, d| std::fs::remove_file(d.join("histograms.json")).unwrap(),
        "histograms.json",
        "missing",
    );
    expect_error("no-signals", |_, d| std::fs::remove_file(d.join("signals.csv")).unwrap(), "signals.csv", "missing");
    expect_error(
        "summary-type",
        |f, d| {
            f.summary["timing"]["compute_ns"]["count"] = json!("many");
            write(d, "summary.json", &f.summary.to_string());
        },
        "summary.json",
        "key `timing.compute_ns.count`: invalid type: string \"many\"",
    );
    expect_error(
        "summary-no-timing",
        |f, d| {
            f.summary.as_object_mut().unwrap().remove("timing");
            write(d, "summary.json", &f.summary.to_string());
        },
        "summary.json",
        "missing field `timing`",
    );
    expect_error(
        "hist-syntax",
        |_, d| write(d, "histograms.json", "{\"wake_latency_ns\": [[1, 2],"),
        "histograms.json",
        "not valid JSON",
    );
    expect_error(
        "hist-order",
        |f, d| {
            f.histograms["compute_ns"] = json!([[5000, 1], [4000, 2]]);
            write(d, "histograms.json", &f.histograms.to_string());
        },
        "histograms.json",
        "key `compute_ns`: bucket values must increase, but entry 1 (4000) follows 5000",
    );
    expect_error(
        "hist-negative",
        |f, d| {
            f.histograms["rx_to_tx_ns"] = json!([[-5, 1]]);
            write(d, "histograms.json", &f.histograms.to_string());
        },
        "histograms.json",
        "key `rx_to_tx_ns[0][0]`",
    );
    expect_error(
        "signals-number",
        |_, d| write(d, "signals.csv", "cycle,t_s,pitch_deg\n0,0.001,0.5\n1,0.002,abc\n"),
        "signals.csv",
        "line 3, column `pitch_deg`: not a number: \"abc\"",
    );
    expect_error(
        "signals-fields",
        |_, d| write(d, "signals.csv", "cycle,t_s,pitch_deg\n0,0.001\n"),
        "signals.csv",
        "line 2: 2 fields, the header has 3",
    );
    expect_error(
        "signals-no-t",
        |_, d| write(d, "signals.csv", "cycle,gimbal.pitch_meas_deg\n"),
        "signals.csv",
        "no `t_s` column",
    );
    expect_error("signals-empty", |_, d| write(d, "signals.csv", ""), "signals.csv", "empty");
    expect_error("config", |_, d| write(d, "config.toml", "[loop\nperiod_s = 1\n"), "config.toml", "not valid TOML");
    expect_error(
        "cyclictest",
        |_, d| write(d, "cyclictest.json", "{\"available\": true}"),
        "cyclictest.json",
        "missing field",
    );
    let missing = std::env::temp_dir().join(format!("tvc-report-nonexistent-{}", std::process::id()));
    let err = write_report(&missing).unwrap_err().to_string();
    assert!(err.contains(&missing.display().to_string()) && err.contains("not a directory"), "{err}");
}

#[test]
fn extreme_but_well_formed_values_make_a_report() {
    let tmp = TempDir::new("extreme");
    let mut f = Fixture::realtime();
    // A latency of u64::MAX ns: the plot's bins stay bounded, the figures exact.
    f.histograms["wake_latency_ns"] = json!([[1000, 1], [u64::MAX, 1]]);
    f.summary["timing"]["wake_latency_ns"]["count"] = json!(2);
    f.signals =
        "cycle,t_s,gimbal.pitch_cmd_deg,gimbal.pitch_meas_deg,gimbal.yaw_cmd_deg,gimbal.yaw_meas_deg\n0,0.001,NaN,inf,1,2\n1,0.002,NaN,-inf,1,2\n".into();
    f.write(&tmp.0);
    write_report(&tmp.0).unwrap();
    let r = report_json(&tmp.0);
    assert_eq!(r["timing"]["wake_latency_ns"]["max"], u64::MAX);
    assert_eq!(r["timing"]["wake_latency_ns"]["p50"], 1000);
    let html = std::fs::read_to_string(tmp.0.join("report.html")).unwrap();
    assert!(html.contains("no finite values in gimbal.pitch_cmd_deg, gimbal.pitch_meas_deg"));
    assert!(html.contains("signals.csv has none of the columns ema1.stroke_true_mm, ema2.stroke_true_mm"));
}

/// A run directory of an earlier version, whose signals.csv has the names before the signal
/// catalogue (docs/run-directory.md), is still plotted: its columns are read under today's
/// names.
#[test]
fn an_older_run_directory_is_plotted_under_todays_names() {
    let tmp = TempDir::new("legacy-names");
    let mut f = Fixture::realtime();
    f.signals =
        "cycle,t_s,pitch_cmd_deg,pitch_deg,stroke1_mm,stroke2_mm\n0,0.001,1,0.5,2,3\n1,0.002,1,0.7,2.5,3.5\n".into();
    f.write(&tmp.0);
    write_report(&tmp.0).unwrap();
    let html = std::fs::read_to_string(tmp.0.join("report.html")).unwrap();
    assert!(html.contains("gimbal.pitch_meas_deg") && html.contains("ema2.stroke_true_mm"), "legacy columns plotted");
    assert!(!html.contains("signals.csv has none of the columns ema1.stroke_true_mm"));
    // The yaw columns are absent under either name.
    assert!(html.contains("signals.csv has none of the columns gimbal.yaw_cmd_deg, gimbal.yaw_meas_deg"));
}
