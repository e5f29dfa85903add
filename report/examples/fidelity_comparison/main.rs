//! The paper's figure-16 comparison (§8.2) on the bench: one ascent-like command profile
//! (small angles, where backlash and friction show) flown by
//!
//! 1. a linear transfer-function actuator per axis (the designed closed loop, [`linear_tf`]), and
//! 2. the test stand with both EMAs at PDE 3 / motor 3 / transmission 6 (`configs/callisto-hifi.toml`),
//!
//! plus, as references, the stand with the default level-1 chain (`configs/callisto.toml`),
//! which should be the linear model up to the gimbal's small effects, and the hi-fi stand with
//! one transmission effect at a time changed (backlash, preload, dry friction, screw
//! efficiency), to see which of them makes the difference. Commands are held over each loop
//! period and the physics runs `substeps` steps per period, as on the bench.
//!
//! Run: `cargo run --release -p report --example fidelity_comparison -- --out docs/figures`.
//! Writes `fidelity-comparison.svg` and `fidelity-comparison.json` in the output folder and
//! prints the tracking-error table.

mod linear_tf;

use std::error::Error;
use std::f64::consts::TAU;
use std::path::{Path, PathBuf};

use bench::config::BenchConfig;
use ema_models::{Backlash, DryFriction, ScrewEfficiency, TransmissionParams};
use linear_tf::LinearActuator;
use nalgebra::Vector2;
use report::figures::decimate;
use report::plot::{self, Chart, Legend, Line, RGBColor, Style, YAxis, BLACK, PALETTE};
use vehicle_loop::gimbal::strokes_from_angles;
use vehicle_loop::mechanics::{stroke_inputs, Mechanics};
use vehicle_loop::stand::TestStand;

/// Length of the profile, s.
const DURATION_S: f64 = 8.0;

/// Smooth start over the first 0.5 s, so the sum of sines begins at rest.
fn fade_in(t: f64) -> f64 {
    let x = (t / 0.5).clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// A doublet: +amplitude for `half_s`, −amplitude for `half_s`, from `start_s`; deg.
fn doublet(t: f64, start_s: f64, half_s: f64, amplitude_deg: f64) -> f64 {
    if t < start_s || t >= start_s + 2.0 * half_s {
        0.0
    } else if t < start_s + half_s {
        amplitude_deg
    } else {
        -amplitude_deg
    }
}

/// The command, `[pitch, yaw]` in deg: the slow, sub-degree steering of an ascent (a few
/// sines from 0.25 to 3 Hz) with one doublet per axis.
fn command_deg(t: f64) -> [f64; 2] {
    let s = |amplitude: f64, hz: f64, phase: f64| amplitude * (TAU * hz * t + phase).sin();
    let pitch = fade_in(t) * (s(0.30, 0.25, 0.0) + s(0.12, 0.9, 0.4) + s(0.05, 2.3, 1.1)) + doublet(t, 4.0, 0.4, 0.5);
    let yaw = fade_in(t) * (s(0.20, 0.35, 1.0) + s(0.10, 1.2, 2.0) + s(0.04, 3.1, 0.0)) + doublet(t, 6.0, 0.3, 0.4);
    [pitch, yaw]
}

/// Angles `[pitch, yaw]` (deg) sampled at each loop period's end, with their times.
struct Trace {
    t_s: Vec<f64>,
    angles_deg: Vec<[f64; 2]>,
}

/// Fly the profile on the stand of `config`.
fn fly_stand(config: &BenchConfig) -> Result<Trace, Box<dyn Error>> {
    let mut stand = TestStand::new(&config.stand, &config.actuator_params())?;
    let (period, substeps) = (config.loop_.period_s, config.loop_.substeps);
    let dt = period / f64::from(substeps);
    let cycles = (DURATION_S / period).round() as usize;
    let mut trace = Trace { t_s: Vec::with_capacity(cycles), angles_deg: Vec::with_capacity(cycles) };
    for k in 0..cycles {
        let c = command_deg(k as f64 * period);
        let strokes = strokes_from_angles(stand.geometry(), Vector2::new(c[0].to_radians(), c[1].to_radians()));
        for _ in 0..substeps {
            stand.step(&stroke_inputs(strokes), dt);
        }
        let q = stand.angles_rad();
        trace.t_s.push((k + 1) as f64 * period);
        trace.angles_deg.push([q[0].to_degrees(), q[1].to_degrees()]);
    }
    Ok(trace)
}

/// Fly the profile through one linear actuator per axis, tuned as EMA1 and EMA2 are.
fn fly_linear(config: &BenchConfig) -> Trace {
    let mut axes = [0, 1].map(|k| {
        let c = &config.actuator[k].controller;
        LinearActuator::new(c.natural_frequency_rad_s, c.damping_ratio, c.third_pole_ratio)
    });
    let (period, substeps) = (config.loop_.period_s, config.loop_.substeps);
    let dt = period / f64::from(substeps);
    let cycles = (DURATION_S / period).round() as usize;
    let mut trace = Trace { t_s: Vec::with_capacity(cycles), angles_deg: Vec::with_capacity(cycles) };
    for k in 0..cycles {
        let c = command_deg(k as f64 * period);
        let mut out = [0.0; 2];
        for (axis, (lin, u)) in axes.iter_mut().zip(c).enumerate() {
            for _ in 0..substeps {
                out[axis] = lin.step(u, dt);
            }
        }
        trace.t_s.push((k + 1) as f64 * period);
        trace.angles_deg.push(out);
    }
    trace
}

/// RMS and largest magnitude, deg.
#[derive(Clone, Copy, Debug, serde::Serialize)]
struct ErrorStats {
    rms_deg: f64,
    max_abs_deg: f64,
}

fn stats(values: impl Iterator<Item = f64>) -> ErrorStats {
    let (mut sum_sq, mut max, mut n) = (0.0, 0.0f64, 0usize);
    for v in values {
        sum_sq += v * v;
        max = max.max(v.abs());
        n += 1;
    }
    ErrorStats { rms_deg: (sum_sq / n as f64).sqrt(), max_abs_deg: max }
}

/// The sines-only stretch before the first doublet (after the fade-in), s.
const STEERING_S: (f64, f64) = (0.5, 4.0);

/// Per-axis statistics of `a − b` over the whole run and over the steering stretch.
fn difference(a: &Trace, b: impl Fn(usize) -> [f64; 2]) -> Difference {
    let over = |keep: &dyn Fn(f64) -> bool| {
        [0, 1]
            .map(|axis| stats((0..a.t_s.len()).filter(|&i| keep(a.t_s[i])).map(|i| a.angles_deg[i][axis] - b(i)[axis])))
    };
    Difference { whole_run: over(&|_| true), steering: over(&|t| (STEERING_S.0..STEERING_S.1).contains(&t)) }
}

/// `[pitch, yaw]` statistics of one difference.
#[derive(Clone, Copy, Debug, serde::Serialize)]
struct Difference {
    whole_run: [ErrorStats; 2],
    /// Sines only, 0.5–4 s: where friction and backlash show, without the doublets' steps.
    steering: [ErrorStats; 2],
}

/// Every difference is `[pitch, yaw]`, deg.
#[derive(serde::Serialize)]
struct Report {
    command: &'static str,
    hifi_config: String,
    duration_s: f64,
    period_s: f64,
    substeps: u32,
    steering_window_s: (f64, f64),
    linear_tf_minus_command: Difference,
    hifi_minus_command: Difference,
    hifi_minus_linear_tf: Difference,
    level1_stand_minus_command: Difference,
    level1_stand_minus_linear_tf: Difference,
    /// The hi-fi stand with one transmission effect changed, minus the linear TF: what each effect contributes.
    variants_minus_linear_tf: Vec<(String, Difference)>,
}

struct Args {
    out: PathBuf,
    hifi: PathBuf,
    level1: PathBuf,
}

fn args() -> Result<Args, String> {
    let configs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs");
    let mut a = Args {
        out: PathBuf::from("docs/figures"),
        hifi: configs.join("callisto-hifi.toml"),
        level1: configs.join("callisto.toml"),
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or(format!("{flag} needs a value"));
        match flag.as_str() {
            "--out" => a.out = value()?.into(),
            "--config" => a.hifi = value()?.into(),
            "--help" | "-h" => {
                return Err("usage: fidelity_comparison [--out DIR] [--config HIFI.toml]".to_string());
            }
            other => return Err(format!("unknown argument {other}")),
        }
    }
    Ok(a)
}

/// `path` relative to the workspace root when it lies inside it (so the report is the same on
/// every machine), else as given.
fn workspace_relative(path: &Path) -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    match (path.canonicalize(), root.canonicalize()) {
        (Ok(p), Ok(r)) => p.strip_prefix(&r).map_or_else(|_| path.display().to_string(), |p| p.display().to_string()),
        _ => path.display().to_string(),
    }
}

struct Series<'a> {
    label: &'a str,
    color: RGBColor,
    values: Vec<f64>,
}

/// The panels in a column under the figure's title, each line decimated to the min and max
/// of every 5 samples (chatter faster than the plot's resolution still shows as a band).
fn plot(path: &Path, t: &[f64], panels: &[(String, Vec<Series>)]) -> Result<(), Box<dyn Error>> {
    let charts: Vec<Chart> = panels
        .iter()
        .map(|(title, series)| {
            let (lo, hi) = series
                .iter()
                .flat_map(|s| s.values.iter())
                .fold((f64::MAX, f64::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
            let pad = 0.08 * (hi - lo).max(1e-6);
            Chart {
                caption: title.clone(),
                x_desc: "t, s".into(),
                y_desc: "deg".into(),
                x: (0.0, DURATION_S),
                y: YAxis::Linear(lo - pad, hi + pad),
                lines: series
                    .iter()
                    .map(|s| Line { label: s.label.into(), color: s.color, points: decimate(t, &s.values, 5) })
                    .collect(),
                legend: Legend::UpperRight,
            }
        })
        .collect();
    let title = "TVC deflection: linear TF actuator vs stand with PDE 3 / motor 3 / transmission 6 EMAs";
    std::fs::write(path, plot::svg((1100, 1650), Some(title), &Style::FIGURE, &charts)?)?;
    Ok(())
}

fn main() -> Result<(), Box<dyn Error>> {
    let args = args().unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(2)
    });
    let hifi_config = BenchConfig::from_file(&args.hifi)?;
    let level1_config = BenchConfig::from_file(&args.level1)?;
    let hifi = fly_stand(&hifi_config)?;
    let level1 = fly_stand(&level1_config)?;
    let linear = fly_linear(&hifi_config);
    let command: Vec<[f64; 2]> = linear.t_s.iter().map(|&t| command_deg(t)).collect();

    let lin_cmd = difference(&linear, |i| command[i]);
    let hifi_cmd = difference(&hifi, |i| command[i]);
    let hifi_lin = difference(&hifi, |i| linear.angles_deg[i]);
    let l1_cmd = difference(&level1, |i| command[i]);
    let l1_lin = difference(&level1, |i| linear.angles_deg[i]);
    // The hifi screw is level 6: each variant edits one of its parts.
    type Edit = fn(&mut DryFriction, &mut ScrewEfficiency, &mut Backlash);
    let variants: [(&str, Edit); 5] = [
        ("no backlash (30 um -> 0)", |_, _, b| b.backlash_m = 0.0),
        ("no dry friction (F_C = F_S = 0)", |f, _, _| {
            f.coulomb_friction_n = 0.0;
            f.breakaway_friction_n = 0.0;
        }),
        ("lossless screw (eta_d = eta_b = 1)", |_, e, _| {
            e.efficiency_direct = 1.0;
            e.efficiency_back = 1.0;
        }),
        ("backlash x10 (300 um)", |_, _, b| b.backlash_m *= 10.0),
        ("no preload spring in the play (k_p = 0)", |_, _, b| b.preload_stiffness_n_per_m = 0.0),
    ];
    let mut variants_minus_linear_tf = Vec::new();
    for (name, edit) in variants {
        let mut c = hifi_config.clone();
        for a in &mut c.actuator {
            if let TransmissionParams::L6 { dry_friction, efficiency, backlash, .. } = &mut a.transmission {
                edit(dry_friction, efficiency, backlash);
            }
        }
        let trace = fly_stand(&c)?;
        variants_minus_linear_tf.push((name.to_string(), difference(&trace, |i| linear.angles_deg[i])));
    }
    let report = Report {
        command: "pitch: fade-in·(0.30 sin(2π·0.25t) + 0.12 sin(2π·0.9t + 0.4) + 0.05 sin(2π·2.3t + 1.1)) + doublet ±0.5° \
                  (0.4 s each) at 4 s; yaw: fade-in·(0.20 sin(2π·0.35t + 1) + 0.10 sin(2π·1.2t + 2) + 0.04 sin(2π·3.1t)) \
                  + doublet ±0.4° (0.3 s each) at 6 s; deg; held over each loop period",
        hifi_config: workspace_relative(&args.hifi),
        duration_s: DURATION_S,
        period_s: hifi_config.loop_.period_s,
        substeps: hifi_config.loop_.substeps,
        steering_window_s: STEERING_S,
        linear_tf_minus_command: lin_cmd,
        hifi_minus_command: hifi_cmd,
        hifi_minus_linear_tf: hifi_lin,
        level1_stand_minus_command: l1_cmd,
        level1_stand_minus_linear_tf: l1_lin,
        variants_minus_linear_tf,
    };

    println!(
        "{:<64} whole run: pitch, yaw        | steering {:.1}-{:.1} s: pitch, yaw",
        "deg, rms / max", STEERING_S.0, STEERING_S.1
    );
    let row = |name: &str, d: &Difference| {
        let cell = |s: ErrorStats| format!("{:.4} / {:.4}", s.rms_deg, s.max_abs_deg);
        println!(
            "  {name:<62} {}  {}  | {}  {}",
            cell(d.whole_run[0]),
            cell(d.whole_run[1]),
            cell(d.steering[0]),
            cell(d.steering[1])
        );
    };
    row("linear TF − command", &lin_cmd);
    row("hi-fi stand (3/3/6) − command", &hifi_cmd);
    row("hi-fi − linear TF", &hifi_lin);
    row("level-1 stand − command", &l1_cmd);
    row("level-1 stand − linear TF", &l1_lin);
    for (name, d) in &report.variants_minus_linear_tf {
        row(&format!("hi-fi with {name} − linear TF"), d);
    }

    std::fs::create_dir_all(&args.out)?;
    let json = args.out.join("fidelity-comparison.json");
    std::fs::write(&json, serde_json::to_string_pretty(&report)? + "\n")?;
    let svg = args.out.join("fidelity-comparison.svg");
    let column = |trace: &Trace, axis: usize| trace.angles_deg.iter().map(|a| a[axis]).collect::<Vec<f64>>();
    let minus = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x - y).collect::<Vec<f64>>();
    let [blue, red, green, purple] = PALETTE;
    let panels: Vec<(String, Vec<Series>)> = ["Pitch", "Yaw"]
        .iter()
        .enumerate()
        .map(|(axis, name)| {
            let cmd: Vec<f64> = command.iter().map(|c| c[axis]).collect();
            (
                format!("{name}: command and responses"),
                vec![
                    Series { label: "command", color: BLACK, values: cmd },
                    Series { label: "linear TF", color: blue, values: column(&linear, axis) },
                    Series { label: "hi-fi stand", color: red, values: column(&hifi, axis) },
                ],
            )
        })
        .chain(["Pitch", "Yaw"].iter().enumerate().map(|(axis, name)| {
            let cmd: Vec<f64> = command.iter().map(|c| c[axis]).collect();
            (
                format!("{name}: tracking error, response − command"),
                vec![
                    Series { label: "linear TF − command", color: blue, values: minus(&column(&linear, axis), &cmd) },
                    Series { label: "hi-fi − command", color: red, values: minus(&column(&hifi, axis), &cmd) },
                ],
            )
        }))
        .chain(std::iter::once((
            "Hi-fi stand − linear TF (what the EMA physics adds)".to_string(),
            vec![
                Series { label: "pitch", color: green, values: minus(&column(&hifi, 0), &column(&linear, 0)) },
                Series { label: "yaw", color: purple, values: minus(&column(&hifi, 1), &column(&linear, 1)) },
            ],
        )))
        .collect();
    plot(&svg, &linear.t_s, &panels)?;
    println!("wrote {} and {}", svg.display(), json.display());
    Ok(())
}
