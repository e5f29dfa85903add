//! The run report (`tvc-hil report RUN_DIR`): reads a run directory (docs/run-directory.md)
//! and writes `report.html`, one self-contained page a bench engineer can hand in (inline
//! SVG plots, inline CSS, no scripts, nothing fetched), and `report.json`, its figures for
//! tools.
//!
//! Latency figures are computed from `histograms.json`, the same buckets the plots draw,
//! so the table and the plots cannot disagree; `summary.json`'s own counts are checked
//! against them. Values are HDR bucket values (3 significant digits, each bucket's highest
//! equivalent value), so min and avg may differ from `summary.json` by up to 0.1%.

#![deny(missing_docs, missing_debug_implementations)]

pub mod cyclictest;
pub mod machine;

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};

use plotters::prelude::*;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::cyclictest::{CyclictestResult, LatencyUs};
use crate::machine::MachineFacts;

/// Why no report could be made.
#[derive(Debug, Error)]
pub enum ReportError {
    /// An input file is missing or malformed.
    #[error("{}: {reason}", file.display())]
    Input {
        /// The file.
        file: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// A plot could not be drawn.
    #[error("plot {plot}: {reason}")]
    Plot {
        /// Which plot.
        plot: String,
        /// Why.
        reason: String,
    },
    /// An output could not be written.
    #[error("cannot write {}: {reason}", file.display())]
    Write {
        /// The file.
        file: PathBuf,
        /// Why.
        reason: String,
    },
}

/// What [`write_report`] wrote.
#[derive(Clone, Debug)]
pub struct ReportOutput {
    /// `RUN_DIR/report.html`.
    pub html: PathBuf,
    /// `RUN_DIR/report.json`.
    pub json: PathBuf,
    /// The content of `report.json`.
    pub summary: ReportSummary,
}

/// A distribution's figures: count, min, avg, p50, p99, p99.9, max (the unit is in the key
/// that holds it).
pub type Figures = hil_core::Percentiles;

/// The loop's timing in `report.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReportTiming {
    /// Wake-up latency, ns.
    pub wake_latency_ns: Figures,
    /// Compute time per cycle, ns.
    pub compute_ns: Figures,
    /// Command received to telemetry sent, ns.
    pub rx_to_tx_ns: Figures,
    /// Inter-arrival time of each periodic incoming message, ns.
    pub inter_arrival_ns: BTreeMap<String, Figures>,
    /// Compute time p99.9 as a share of the period (0.3 = 30%).
    pub compute_p999_of_period: f64,
    /// Cycles that ended after the next deadline.
    pub overruns: u64,
    /// Deadlines skipped after overruns.
    pub skipped_cycles: u64,
    /// `skip`, `halt` or `allow N`.
    pub overrun_policy: Option<String>,
    /// `late_wakeup` or `compute`.
    pub last_overrun_cause: Option<String>,
}

/// The real-time setup asked for (the `rt.requested` record of `summary.json`).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RtRequested {
    /// SCHED_FIFO priority; `None`: normal priority.
    #[serde(default)]
    pub priority: Option<i64>,
    /// CPU to pin to.
    #[serde(default)]
    pub cpu: Option<usize>,
    /// `mlockall` asked.
    #[serde(default)]
    pub lock_memory: bool,
    /// Busy-wait tail before each deadline, µs.
    #[serde(default)]
    pub busy_wait_us: u64,
}

/// The real-time setup obtained (`rt.obtained`).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RtObtained {
    /// `SCHED_FIFO`, `SCHED_OTHER`...
    pub policy: String,
    /// Static priority (0 for SCHED_OTHER).
    pub priority: i64,
    /// CPU pinned to.
    #[serde(default)]
    pub cpu: Option<usize>,
    /// `mlockall` succeeded.
    #[serde(default)]
    pub memory_locked: bool,
    /// Stack bytes prefaulted.
    #[serde(default)]
    pub stack_prefaulted_bytes: u64,
}

/// The `rt` record of `summary.json`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RtRecord {
    /// Asked.
    pub requested: RtRequested,
    /// Obtained.
    pub obtained: RtObtained,
    /// Why something asked was not obtained.
    #[serde(default)]
    pub warnings: Vec<String>,
}

/// cyclictest's run, without its buckets.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CyclictestBrief {
    /// It ran and was understood.
    pub available: bool,
    /// The command.
    pub command: String,
    /// Figures, µs.
    pub latency_us: Option<LatencyUs>,
    /// Samples past its histogram.
    pub overflows: u64,
    /// Why not available.
    pub error: Option<String>,
    /// When it ran relative to the loop (`after`, `during`, `rounds`).
    pub when: Option<String>,
}

/// The loop's wake-up latency beside cyclictest's, µs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    /// The loop's wake-up latency, µs.
    pub loop_wake_latency_us: FiguresUs,
    /// cyclictest's, µs.
    pub cyclictest_latency_us: FiguresUs,
    /// Loop p99 / cyclictest p99 (`None` when cyclictest's p99 is 0).
    pub p99_ratio: Option<f64>,
}

/// Figures in µs (fractional, for the side-by-side comparison).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FiguresUs {
    /// Samples.
    pub count: u64,
    /// Smallest.
    pub min: f64,
    /// Mean.
    pub avg: f64,
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Largest.
    pub max: f64,
}

/// The content of `report.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReportSummary {
    /// The run directory.
    pub run_dir: String,
    /// `realtime` or `stepped`.
    pub clock: String,
    /// Bus interface.
    pub bus: Option<String>,
    /// Loop period, s.
    pub period_s: f64,
    /// Cycles executed.
    pub cycles: u64,
    /// Why the run ended.
    pub stop_reason: Option<String>,
    /// Timing.
    pub timing: ReportTiming,
    /// Log records dropped by the writer.
    pub log_dropped: u64,
    /// Real-time setup asked and obtained (`None`: not recorded).
    pub rt: Option<RtRecord>,
    /// The machine (`None`: not recorded).
    pub machine: Option<MachineFacts>,
    /// cyclictest's run (`None`: no cyclictest.json).
    pub cyclictest: Option<CyclictestBrief>,
    /// Loop against cyclictest (both present, cyclictest available, wake-up latency measured).
    pub comparison: Option<Comparison>,
    /// Inconsistencies found in the run directory, and real-time warnings.
    pub warnings: Vec<String>,
    /// The protocol the run spoke: the DBC and, for a user protocol, the mapping file.
    #[serde(default)]
    pub protocol: Option<ProtocolRecord>,
    /// The bus counters of summary.json: `rx.*` and `tx.*`, by name.
    #[serde(default)]
    pub bus_counters: std::collections::BTreeMap<String, serde_json::Value>,
}

/// `protocol` of summary.json.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProtocolRecord {
    /// The DBC file (or the embedded reference DBC).
    pub dbc: String,
    /// The mapping file of a user protocol; None for the reference protocol.
    #[serde(default)]
    pub mapping: Option<String>,
}

// ---- inputs -------------------------------------------------------------------------

#[derive(Debug, Deserialize)]
struct Summary {
    /// `"latency"` for `tvc-hil latency`; absent for `tvc-hil run`.
    #[serde(default)]
    kind: Option<String>,
    #[serde(default)]
    bus: Option<String>,
    clock: String,
    period_s: f64,
    cycles: u64,
    #[serde(default)]
    stop_reason: Option<serde_json::Value>,
    timing: SummaryTiming,
    log: SummaryLog,
    #[serde(default)]
    rt: Option<RtRecord>,
    #[serde(default)]
    machine: Option<MachineFacts>,
    #[serde(default)]
    protocol: Option<ProtocolRecord>,
    #[serde(default)]
    rx: serde_json::Map<String, serde_json::Value>,
    #[serde(default)]
    tx: serde_json::Map<String, serde_json::Value>,
}

#[derive(Debug, Deserialize)]
struct SummaryTiming {
    wake_latency_ns: SummaryRecord,
    compute_ns: SummaryRecord,
    rx_to_tx_ns: SummaryRecord,
    #[serde(default)]
    inter_arrival_ns: BTreeMap<String, SummaryRecord>,
    overruns: u64,
    skipped_cycles: u64,
    #[serde(default)]
    overrun_policy: Option<String>,
    #[serde(default)]
    last_overrun_cause: Option<String>,
}

/// Only the count is needed from summary.json's records: the figures come from the buckets.
#[derive(Debug, Deserialize)]
struct SummaryRecord {
    count: u64,
}

#[derive(Debug, Deserialize)]
struct SummaryLog {
    dropped: u64,
}

type Buckets = Vec<(u64, u64)>;

#[derive(Debug, Deserialize)]
struct Histograms {
    wake_latency_ns: Buckets,
    compute_ns: Buckets,
    rx_to_tx_ns: Buckets,
    #[serde(default)]
    inter_arrival_ns: BTreeMap<String, Buckets>,
}

fn input_error(file: &Path, reason: impl Into<String>) -> ReportError {
    ReportError::Input { file: file.to_path_buf(), reason: reason.into() }
}

fn read_text(path: &Path, required: bool) -> Result<Option<String>, ReportError> {
    match std::fs::read_to_string(path) {
        Ok(text) => Ok(Some(text)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound && !required => Ok(None),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            Err(input_error(path, "missing (is this a run directory written by `tvc-hil run --out`?)"))
        }
        Err(e) => Err(input_error(path, format!("cannot read: {e}"))),
    }
}

fn parse_json<T: DeserializeOwned>(path: &Path, text: &str) -> Result<T, ReportError> {
    let mut de = serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let key = e.path().to_string();
        let inner = e.into_inner();
        if key == "." || inner.is_syntax() || inner.is_eof() {
            input_error(path, format!("not valid JSON: {inner}"))
        } else {
            input_error(path, format!("key `{key}`: {inner}"))
        }
    })
}

/// Bucket lists must be increasing in value, as the spec says; anything else was not
/// written by an HDR histogram.
fn check_buckets(path: &Path, key: &str, buckets: &Buckets) -> Result<(), ReportError> {
    for (i, pair) in buckets.windows(2).enumerate() {
        if pair[1].0 <= pair[0].0 {
            return Err(input_error(
                path,
                format!(
                    "key `{key}`: bucket values must increase, but entry {} ({}) follows {}",
                    i + 1,
                    pair[1].0,
                    pair[0].0
                ),
            ));
        }
    }
    Ok(())
}

// ---- figures -----------------------------------------------------------------------

/// The rank (1-based) of the sample at quantile `q` of `count`: ⌈q·count⌉ in f64, at least
/// 1, exactly as hdrhistogram's `value_at_quantile` computes it, so the report's percentiles
/// are the loop's own (`summary.json`, the terminal summary).
pub fn quantile_rank(count: u64, q: f64) -> u64 {
    ((q * count as f64).ceil() as u64).max(1)
}

/// Figures of a bucket list: a percentile is the smallest bucket at which the cumulative
/// count reaches [`quantile_rank`].
pub fn figures(buckets: &[(u64, u64)]) -> Figures {
    // Saturating: a corrupt file's counts must not overflow into a panic.
    let count = buckets.iter().fold(0u64, |n, &(_, c)| n.saturating_add(c));
    if count == 0 {
        return Figures::default();
    }
    let quantile = |q: f64| {
        let target = quantile_rank(count, q);
        let mut cumulative = 0;
        buckets
            .iter()
            .find(|&&(_, c)| {
                cumulative = u64::saturating_add(cumulative, c);
                cumulative >= target
            })
            .map_or(0, |&(v, _)| v)
    };
    let nonzero = || buckets.iter().filter(|&&(_, c)| c > 0);
    Figures {
        count,
        min: nonzero().next().map_or(0, |&(v, _)| v),
        avg: buckets.iter().map(|&(v, c)| v as f64 * c as f64).sum::<f64>() / count as f64,
        p50: quantile(0.5),
        p99: quantile(0.99),
        p999: quantile(0.999),
        max: nonzero().next_back().map_or(0, |&(v, _)| v),
    }
}

fn ns_to_us(f: &Figures) -> FiguresUs {
    FiguresUs {
        count: f.count,
        min: f.min as f64 / 1e3,
        avg: f.avg / 1e3,
        p50: f.p50 as f64 / 1e3,
        p99: f.p99 as f64 / 1e3,
        p999: f.p999 as f64 / 1e3,
        max: f.max as f64 / 1e3,
    }
}

fn us_figures(l: &LatencyUs) -> FiguresUs {
    FiguresUs {
        count: l.count,
        min: l.min as f64,
        avg: l.avg,
        p50: l.p50 as f64,
        p99: l.p99 as f64,
        p999: l.p999 as f64,
        max: l.max as f64,
    }
}

// ---- signals.csv ---------------------------------------------------------------------

/// At most this many points per plotted series (a min and a max per bucket of rows), so
/// an hour-long run still makes a page of a few hundred kB.
pub const MAX_POINTS_PER_SERIES: usize = 2000;

/// One decimated series.
#[derive(Clone, Debug, PartialEq)]
struct Series {
    name: String,
    points: Vec<(f64, f64)>,
}

/// Keeps each bucket's smallest and largest value, in time order: the envelope survives,
/// a spike is not decimated away.
#[derive(Debug)]
struct Decimator {
    bucket_rows: u64,
    in_bucket: u64,
    low: Option<(f64, f64)>,
    high: Option<(f64, f64)>,
    points: Vec<(f64, f64)>,
}

impl Decimator {
    fn new(bucket_rows: u64) -> Self {
        Decimator { bucket_rows: bucket_rows.max(1), in_bucket: 0, low: None, high: None, points: Vec::new() }
    }

    fn push(&mut self, t: f64, v: f64) {
        if v.is_finite() && t.is_finite() {
            if self.low.is_none_or(|(_, lv)| v < lv) {
                self.low = Some((t, v));
            }
            if self.high.is_none_or(|(_, hv)| v > hv) {
                self.high = Some((t, v));
            }
        }
        self.in_bucket += 1;
        if self.in_bucket == self.bucket_rows {
            self.flush();
        }
    }

    fn flush(&mut self) {
        match (self.low.take(), self.high.take()) {
            (Some(a), Some(b)) if a == b => self.points.push(a),
            (Some(a), Some(b)) => {
                let (first, second) = if a.0 <= b.0 { (a, b) } else { (b, a) };
                self.points.extend([first, second]);
            }
            _ => {}
        }
        self.in_bucket = 0;
    }

    fn finish(mut self) -> Vec<(f64, f64)> {
        self.flush();
        self.points
    }
}

/// A time-series plot: title, unit, wanted columns.
#[derive(Clone, Debug)]
struct SignalPlot {
    title: &'static str,
    unit: &'static str,
    columns: Vec<String>,
}

fn signal_plots(header: &[String]) -> Vec<SignalPlot> {
    let currents: Vec<String> = header.iter().filter(|h| h.starts_with("motor_current")).cloned().collect();
    let mut plots = vec![
        SignalPlot {
            title: "Pitch: command and actual",
            unit: "deg",
            columns: vec!["pitch_cmd_deg".into(), "pitch_deg".into()],
        },
        SignalPlot {
            title: "Yaw: command and actual",
            unit: "deg",
            columns: vec!["yaw_cmd_deg".into(), "yaw_deg".into()],
        },
        SignalPlot { title: "Actuator strokes", unit: "mm", columns: vec!["stroke1_mm".into(), "stroke2_mm".into()] },
        SignalPlot {
            title: "Motor torques",
            unit: "N·m",
            columns: vec!["motor_torque1_n_m".into(), "motor_torque2_n_m".into()],
        },
    ];
    if !currents.is_empty() {
        plots.push(SignalPlot { title: "Motor currents (amplitude)", unit: "A", columns: currents });
    }
    plots
}

/// The plotted signals of signals.csv, decimated, and how many rows it had.
#[derive(Debug)]
struct Signals {
    rows: u64,
    plots: Vec<(SignalPlot, Vec<Series>)>,
}

fn split_csv(line: &str) -> Vec<&str> {
    line.split(',').map(str::trim).collect()
}

fn read_signals(path: &Path) -> Result<Signals, ReportError> {
    let open = || -> Result<BufReader<std::fs::File>, ReportError> {
        match std::fs::File::open(path) {
            Ok(f) => Ok(BufReader::new(f)),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                Err(input_error(path, "missing (is this a run directory written by `tvc-hil run --out`?)"))
            }
            Err(e) => Err(input_error(path, format!("cannot read: {e}"))),
        }
    };
    let read_err = |e: std::io::Error| input_error(path, format!("cannot read: {e}"));
    // Pass 1: the row count, to size the decimation buckets.
    let mut rows = 0u64;
    let mut lines = open()?.lines();
    let header_line = match lines.next() {
        Some(line) => line.map_err(read_err)?,
        None => return Err(input_error(path, "empty: no header line")),
    };
    for line in lines {
        if !line.map_err(read_err)?.trim().is_empty() {
            rows += 1;
        }
    }
    let header: Vec<String> = split_csv(&header_line).into_iter().map(String::from).collect();
    let t_col = header
        .iter()
        .position(|h| h == "t_s")
        .ok_or_else(|| input_error(path, format!("line 1: no `t_s` column in the header ({})", header_line.trim())))?;
    let plots = signal_plots(&header);
    let wanted: Vec<Vec<Option<usize>>> =
        plots.iter().map(|p| p.columns.iter().map(|c| header.iter().position(|h| h == c)).collect()).collect();
    let buckets = (MAX_POINTS_PER_SERIES / 2) as u64;
    let bucket_rows = if rows <= MAX_POINTS_PER_SERIES as u64 { 1 } else { rows.div_ceil(buckets) };
    let mut decimators: Vec<Vec<Option<Decimator>>> =
        wanted.iter().map(|cols| cols.iter().map(|c| c.map(|_| Decimator::new(bucket_rows))).collect()).collect();
    // Pass 2: parse and decimate.
    for (n, line) in open()?.lines().enumerate().skip(1) {
        let line = line.map_err(read_err)?;
        if line.trim().is_empty() {
            continue;
        }
        let lineno = n + 1;
        let fields = split_csv(&line);
        if fields.len() != header.len() {
            return Err(input_error(
                path,
                format!("line {lineno}: {} fields, the header has {}", fields.len(), header.len()),
            ));
        }
        let number = |col: usize| -> Result<f64, ReportError> {
            fields[col].parse::<f64>().map_err(|_| {
                input_error(path, format!("line {lineno}, column `{}`: not a number: {:?}", header[col], fields[col]))
            })
        };
        let t = number(t_col)?;
        for (cols, decs) in wanted.iter().zip(decimators.iter_mut()) {
            for (col, dec) in cols.iter().zip(decs.iter_mut()) {
                if let (Some(col), Some(dec)) = (col, dec) {
                    dec.push(t, number(*col)?);
                }
            }
        }
    }
    let plots = plots
        .into_iter()
        .zip(decimators)
        .map(|(plot, decs)| {
            let series = plot
                .columns
                .iter()
                .zip(decs)
                .filter_map(|(name, dec)| dec.map(|d| Series { name: name.clone(), points: d.finish() }))
                .collect();
            (plot, series)
        })
        .collect();
    Ok(Signals { rows, plots })
}

// ---- plots ---------------------------------------------------------------------------

const PLOT_SIZE: (u32, u32) = (900, 340);
const COLORS: [RGBColor; 4] =
    [RGBColor(31, 119, 180), RGBColor(214, 39, 40), RGBColor(44, 160, 44), RGBColor(148, 103, 189)];
const CYCLICTEST_COLOR: RGBColor = RGBColor(255, 127, 14);

fn plot_error(plot: &str) -> impl Fn(String) -> ReportError + '_ {
    move |reason| ReportError::Plot { plot: plot.to_string(), reason }
}

/// Bins of a latency histogram plot, at most (about 400 are aimed at).
const MAX_BINS: u64 = 2000;

/// The smallest of 1, 2, 5 × 10^k µs that is at least `span/bins` and `floor`.
fn nice_bin_width_us(span_us: f64, bins: f64, floor_us: f64) -> f64 {
    let want = (span_us / bins).max(floor_us);
    (-3..=17)
        .flat_map(|k| [1.0, 2.0, 5.0].map(|m| m * 10f64.powi(k)))
        .find(|&w| w >= want * (1.0 - 1e-9))
        .unwrap_or(1e17)
}

/// Counts per bin of `width_ns`, from (value_ns, count) pairs.
fn rebin(values_ns: impl Iterator<Item = (u64, u64)>, width_ns: u64, bins: usize) -> Vec<u64> {
    let mut out = vec![0u64; bins];
    for (v, c) in values_ns {
        let k = ((v / width_ns) as usize).min(bins - 1);
        out[k] = out[k].saturating_add(c);
    }
    out
}

/// A histogram's outline as a step line; empty bins drop to `base` (log axes have no 0).
fn step_points(counts: &[u64], width_us: f64, base: f64) -> Vec<(f64, f64)> {
    let mut pts = vec![(0.0, base)];
    for (k, &c) in counts.iter().enumerate() {
        let y = if c == 0 { base } else { c as f64 };
        pts.push((k as f64 * width_us, y));
        pts.push(((k + 1) as f64 * width_us, y));
    }
    pts.push((counts.len() as f64 * width_us, base));
    pts
}

/// One histogram line of a latency plot.
struct HistLine<'a> {
    label: String,
    color: RGBColor,
    /// (value_ns, count).
    buckets: &'a [(u64, u64)],
}

/// A cyclictest-style histogram: latency in µs on x, count on a log y axis.
fn histogram_svg(title: &str, x_desc: &str, lines: &[HistLine], floor_bin_us: f64) -> Result<String, ReportError> {
    let err = plot_error(title);
    let max_ns = lines.iter().filter_map(|l| l.buckets.iter().rev().find(|b| b.1 > 0)).map(|b| b.0).max().unwrap_or(1);
    let width_us = nice_bin_width_us(max_ns as f64 / 1e3, 400.0, floor_bin_us);
    let width_ns = ((width_us * 1e3).round() as u64).max(1);
    // Bounded whatever the values, so a corrupt bucket cannot ask for a huge allocation.
    let bins = (max_ns / width_ns).saturating_add(1).min(MAX_BINS) as usize;
    let binned: Vec<Vec<u64>> = lines.iter().map(|l| rebin(l.buckets.iter().copied(), width_ns, bins)).collect();
    let top = binned.iter().flatten().copied().max().unwrap_or(1).max(1) as f64;
    let base = 0.8;
    let x_end = bins as f64 * width_us;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, PLOT_SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(format!("{title} (bins of {width_us} µs)"), ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..x_end, (base..top * 2.0).log_scale())
            .map_err(|e| err(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc("count")
            .y_label_formatter(&|v| format!("{v:.0}"))
            .draw()
            .map_err(|e| err(e.to_string()))?;
        for (line, counts) in lines.iter().zip(&binned) {
            let color = line.color;
            chart
                .draw_series(LineSeries::new(step_points(counts, width_us, base), color.stroke_width(2)))
                .map_err(|e| err(e.to_string()))?
                .label(line.label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(e.to_string()))?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    Ok(svg)
}

/// A time series plot of a few signals against model time.
fn series_svg(plot: &SignalPlot, series: &[Series]) -> Result<String, ReportError> {
    let err = plot_error(plot.title);
    let all = || series.iter().flat_map(|s| s.points.iter());
    let (mut t0, mut t1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(t, y) in all() {
        t0 = t0.min(t);
        t1 = t1.max(t);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if t1 <= t0 {
        t1 = t0 + 1.0;
    }
    let pad = if y1 > y0 { (y1 - y0) * 0.05 } else { 1.0 };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, PLOT_SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(plot.title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(t0..t1, (y0 - pad)..(y1 + pad))
            .map_err(|e| err(e.to_string()))?;
        chart.configure_mesh().x_desc("model time, s").y_desc(plot.unit).draw().map_err(|e| err(e.to_string()))?;
        for (i, s) in series.iter().enumerate() {
            let color = COLORS[i % COLORS.len()];
            chart
                .draw_series(LineSeries::new(s.points.iter().copied(), color.stroke_width(2)))
                .map_err(|e| err(e.to_string()))?
                .label(s.name.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(e.to_string()))?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    Ok(svg)
}

// ---- the report ----------------------------------------------------------------------

/// Everything read from a run directory.
struct RunDir {
    summary: Summary,
    histograms: Histograms,
    /// `None` when the run logged no signals (`tvc-hil latency`).
    signals: Option<Signals>,
    config: Option<String>,
    cyclictest: Option<CyclictestResult>,
}

fn read_run_dir(dir: &Path) -> Result<RunDir, ReportError> {
    if !dir.is_dir() {
        return Err(input_error(dir, "not a directory"));
    }
    let summary_path = dir.join("summary.json");
    let summary_text = read_text(&summary_path, true)?.unwrap_or_default();
    let summary: Summary = parse_json(&summary_path, &summary_text)?;
    if !(summary.period_s.is_finite() && summary.period_s > 0.0) {
        return Err(input_error(&summary_path, format!("key `period_s`: must be > 0 s, got {}", summary.period_s)));
    }
    let hist_path = dir.join("histograms.json");
    let hist_text = read_text(&hist_path, true)?.unwrap_or_default();
    let histograms: Histograms = parse_json(&hist_path, &hist_text)?;
    check_buckets(&hist_path, "wake_latency_ns", &histograms.wake_latency_ns)?;
    check_buckets(&hist_path, "compute_ns", &histograms.compute_ns)?;
    check_buckets(&hist_path, "rx_to_tx_ns", &histograms.rx_to_tx_ns)?;
    for (name, b) in &histograms.inter_arrival_ns {
        check_buckets(&hist_path, &format!("inter_arrival_ns.{name}"), b)?;
    }
    // A latency run has no models, hence no signals.csv; every other run writes one.
    let signals_path = dir.join("signals.csv");
    let signals = if summary.kind.as_deref() == Some("latency") && !signals_path.exists() {
        None
    } else {
        Some(read_signals(&signals_path)?)
    };
    let config_path = dir.join("config.toml");
    let config = read_text(&config_path, false)?;
    if let Some(text) = &config {
        if let Err(e) = text.parse::<toml::Table>() {
            return Err(input_error(&config_path, format!("not valid TOML: {}", e.to_string().trim())));
        }
    }
    let ct_path = dir.join("cyclictest.json");
    let cyclictest = match read_text(&ct_path, false)? {
        Some(text) => Some(parse_json::<CyclictestResult>(&ct_path, &text)?),
        None => None,
    };
    Ok(RunDir { summary, histograms, signals, config, cyclictest })
}

fn json_text(value: &serde_json::Value) -> String {
    match value {
        serde_json::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn summarize(dir: &Path, run: &RunDir) -> ReportSummary {
    let s = &run.summary;
    let h = &run.histograms;
    let mut warnings = Vec::new();
    let mut check = |what: &str, summary_count: u64, f: &Figures| {
        if summary_count != f.count {
            warnings.push(format!(
                "{what}: summary.json counts {summary_count} samples but histograms.json holds {}",
                f.count
            ));
        }
    };
    let wake = figures(&h.wake_latency_ns);
    let compute = figures(&h.compute_ns);
    let rx_to_tx = figures(&h.rx_to_tx_ns);
    check("wake-up latency", s.timing.wake_latency_ns.count, &wake);
    check("compute time", s.timing.compute_ns.count, &compute);
    check("RX-to-TX latency", s.timing.rx_to_tx_ns.count, &rx_to_tx);
    let mut inter_arrival = BTreeMap::new();
    for (name, buckets) in &h.inter_arrival_ns {
        let f = figures(buckets);
        if let Some(rec) = s.timing.inter_arrival_ns.get(name) {
            check(&format!("{name} inter-arrival"), rec.count, &f);
        }
        inter_arrival.insert(name.clone(), f);
    }
    for name in s.timing.inter_arrival_ns.keys().filter(|n| !h.inter_arrival_ns.contains_key(*n)) {
        warnings.push(format!("{name} inter-arrival: in summary.json but not in histograms.json"));
    }
    if let Some(rt) = &s.rt {
        warnings.extend(rt.warnings.iter().map(|w| format!("real time: {w}")));
    }
    let cyclictest = run.cyclictest.as_ref().map(|c| CyclictestBrief {
        available: c.available,
        command: c.command.clone(),
        latency_us: c.latency_us,
        overflows: c.overflows,
        error: c.error.clone(),
        when: c.when.clone(),
    });
    let comparison = match &run.cyclictest {
        Some(c) if !c.available => {
            warnings.push(format!("cyclictest did not run: {}", c.error.as_deref().unwrap_or("no reason given")));
            None
        }
        Some(c) => match c.latency_us {
            Some(l) if wake.count > 0 && l.count > 0 => Some(Comparison {
                loop_wake_latency_us: ns_to_us(&wake),
                cyclictest_latency_us: us_figures(&l),
                p99_ratio: (l.p99 > 0).then(|| (wake.p99 as f64 / 1e3) / l.p99 as f64),
            }),
            _ => None,
        },
        None => None,
    };
    ReportSummary {
        run_dir: dir.display().to_string(),
        clock: s.clock.clone(),
        bus: s.bus.clone(),
        period_s: s.period_s,
        cycles: s.cycles,
        stop_reason: s.stop_reason.as_ref().map(json_text),
        timing: ReportTiming {
            wake_latency_ns: wake,
            compute_ns: compute,
            rx_to_tx_ns: rx_to_tx,
            inter_arrival_ns: inter_arrival,
            compute_p999_of_period: compute.p999 as f64 / (s.period_s * 1e9),
            overruns: s.timing.overruns,
            skipped_cycles: s.timing.skipped_cycles,
            overrun_policy: s.timing.overrun_policy.clone(),
            last_overrun_cause: s.timing.last_overrun_cause.clone(),
        },
        log_dropped: s.log.dropped,
        rt: s.rt.clone(),
        machine: s.machine.clone(),
        cyclictest,
        comparison,
        warnings,
        protocol: s.protocol.clone(),
        bus_counters: [("rx", &s.rx), ("tx", &s.tx)]
            .into_iter()
            .flat_map(|(side, map)| map.iter().map(move |(k, v)| (format!("{side}.{k}"), v.clone())))
            .collect(),
    }
}

/// Escape text for HTML content and attribute values.
pub fn html_escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

const CSS: &str = "body{font-family:system-ui,sans-serif;margin:0 auto;max-width:960px;padding:16px;color:#222}\
h1{margin:0 0 4px}h2{border-bottom:1px solid #ccc;padding-bottom:4px;margin-top:32px}\
.sub{color:#555;margin:0 0 12px}.cards{display:flex;flex-wrap:wrap;gap:8px}\
.card{border:1px solid #ccc;border-radius:6px;padding:8px 12px;min-width:130px}\
.card b{display:block;font-size:1.3em}.card span{color:#555;font-size:.85em}.bad{border-color:#c00;background:#fee}\
.warn{border:2px solid #c00;background:#fee;border-radius:6px;padding:8px 16px;margin:16px 0}\
.warn h2{margin:4px 0;border:none;color:#a00}table{border-collapse:collapse;margin:8px 0}\
td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}td:first-child,th:first-child{text-align:left}\
.kv td{text-align:left}td.none{text-align:center;color:#777}.plot{margin:12px 0}.plot svg{max-width:100%;height:auto}\
.note{border:1px dashed #999;color:#555;padding:24px;text-align:center;margin:12px 0}\
pre{background:#f6f6f6;border:1px solid #ddd;padding:8px;overflow:auto;font-size:.85em}";

fn us(ns: f64) -> String {
    format!("{:.1}", ns / 1e3)
}

fn card(out: &mut String, label: &str, value: &str, bad: bool) {
    let class = if bad { "card bad" } else { "card" };
    let _ =
        write!(out, "<div class=\"{class}\"><b>{}</b><span>{}</span></div>", html_escape(value), html_escape(label));
}

fn figures_row(out: &mut String, label: &str, f: &FiguresUs) {
    let _ = write!(out, "<tr><td>{}</td><td>{}</td>", html_escape(label), f.count);
    if f.count == 0 {
        out.push_str("<td colspan=\"6\" class=\"none\">no samples</td></tr>\n");
        return;
    }
    for v in [f.min, f.avg, f.p50, f.p99, f.p999, f.max] {
        let _ = write!(out, "<td>{v:.1}</td>");
    }
    out.push_str("</tr>\n");
}

fn plot_block(out: &mut String, svg: &str) {
    out.push_str("<div class=\"plot\">");
    out.push_str(svg);
    out.push_str("</div>\n");
}

fn note(out: &mut String, title: &str, text: &str) {
    let _ = writeln!(out, "<div class=\"note\"><b>{}</b>: {}</div>", html_escape(title), html_escape(text));
}

fn rt_obtained_text(rt: &RtRecord) -> String {
    let o = &rt.obtained;
    let mut s = if o.policy == "SCHED_OTHER" { o.policy.clone() } else { format!("{} {}", o.policy, o.priority) };
    if let Some(cpu) = o.cpu {
        let _ = write!(s, ", CPU {cpu}");
    }
    if o.memory_locked {
        s.push_str(", memory locked");
    }
    s
}

fn render_html(summary: &ReportSummary, run: &RunDir) -> Result<String, ReportError> {
    let t = &summary.timing;
    let mut h = String::new();
    let title = format!("tvc-hil run report: {}", summary.run_dir);
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title><style>{CSS}</style></head><body>\n",
        html_escape(&title)
    );
    let _ = writeln!(h, "<header><h1>tvc-hil run report</h1>");
    let _ = writeln!(
        h,
        "<p class=\"sub\">{} · {} clock · bus {} · period {} ms · {} cycles · stopped: {}</p>",
        html_escape(&summary.run_dir),
        html_escape(&summary.clock),
        html_escape(summary.bus.as_deref().unwrap_or("unknown")),
        summary.period_s * 1e3,
        summary.cycles,
        html_escape(summary.stop_reason.as_deref().unwrap_or("unknown"))
    );
    h.push_str("<div class=\"cards\">");
    let w = &t.wake_latency_ns;
    card(&mut h, "wake-up latency p99, µs", &if w.count > 0 { us(w.p99 as f64) } else { "n/a".into() }, false);
    card(&mut h, "wake-up latency max, µs", &if w.count > 0 { us(w.max as f64) } else { "n/a".into() }, false);
    if let Some(c) = &summary.comparison {
        card(&mut h, "cyclictest p99, µs", &format!("{:.0}", c.cyclictest_latency_us.p99), false);
        card(&mut h, "loop p99 / cyclictest p99", &c.p99_ratio.map_or("n/a".into(), |r| format!("{r:.2}")), false);
    }
    card(&mut h, "compute p99.9, % of period", &format!("{:.1}", t.compute_p999_of_period * 100.0), false);
    card(&mut h, "overruns", &t.overruns.to_string(), t.overruns > 0);
    card(&mut h, "log samples dropped", &summary.log_dropped.to_string(), summary.log_dropped > 0);
    match &summary.rt {
        Some(rt) => card(&mut h, "scheduling obtained", &rt_obtained_text(rt), !rt.warnings.is_empty()),
        None => card(&mut h, "scheduling obtained", "not recorded", false),
    }
    h.push_str("</div></header>\n");

    if !summary.warnings.is_empty() {
        h.push_str("<section class=\"warn\"><h2>Warnings</h2><ul>\n");
        for warning in &summary.warnings {
            let _ = writeln!(h, "<li>{}</li>", html_escape(warning));
        }
        h.push_str("</ul></section>\n");
    }

    h.push_str("<section><h2>Latency histograms</h2>\n");
    let stepped = summary.clock == "stepped";
    let hist = &run.histograms;
    let ct_ns: Vec<(u64, u64)> = match &run.cyclictest {
        Some(c) if c.available => c.histogram_us.iter().map(|&(us, n)| (us.saturating_mul(1000), n)).collect(),
        _ => Vec::new(),
    };
    if w.count == 0 {
        let why = if stepped {
            "no samples (stepped clock: the loop waits for SYNC frames, not for deadlines)"
        } else {
            "no samples"
        };
        note(&mut h, "Wake-up latency", why);
    } else {
        let mut lines = vec![HistLine {
            label: format!("tvc-hil loop ({} samples)", w.count),
            color: COLORS[0],
            buckets: &hist.wake_latency_ns,
        }];
        if let Some(c) = run.cyclictest.as_ref().filter(|c| c.available) {
            let count = c.latency_us.map_or(0, |l| l.count);
            lines.push(HistLine {
                label: format!("cyclictest ({count} samples, {} past its range)", c.overflows),
                color: CYCLICTEST_COLOR,
                buckets: &ct_ns,
            });
        }
        // 1 µs bins at least: cyclictest's own resolution, so the two lines compare.
        plot_block(&mut h, &histogram_svg("Wake-up latency", "latency, µs", &lines, 1.0)?);
    }
    for (title, x_desc, buckets, f, empty) in [
        ("Compute time per cycle", "compute time, µs", &hist.compute_ns, &t.compute_ns, "no samples (no cycle ran)"),
        (
            "RX-to-TX latency",
            "latency, µs",
            &hist.rx_to_tx_ns,
            &t.rx_to_tx_ns,
            "no samples (no command frame was answered)",
        ),
    ] {
        if f.count == 0 {
            note(&mut h, title, empty);
        } else {
            let line = HistLine { label: format!("{} samples", f.count), color: COLORS[0], buckets };
            plot_block(&mut h, &histogram_svg(title, x_desc, &[line], 0.0)?);
        }
    }
    h.push_str("</section>\n");

    h.push_str("<section><h2>Percentiles</h2>\n<table><tr><th>µs</th><th>count</th><th>min</th><th>avg</th><th>p50</th><th>p99</th><th>p99.9</th><th>max</th></tr>\n");
    figures_row(&mut h, "wake-up latency", &ns_to_us(&t.wake_latency_ns));
    if let Some(c) = &summary.comparison {
        figures_row(&mut h, "cyclictest latency", &c.cyclictest_latency_us);
    }
    figures_row(&mut h, "compute time", &ns_to_us(&t.compute_ns));
    figures_row(&mut h, "RX-to-TX latency", &ns_to_us(&t.rx_to_tx_ns));
    for (name, f) in &t.inter_arrival_ns {
        figures_row(&mut h, &format!("{name} inter-arrival"), &ns_to_us(f));
    }
    h.push_str("</table>\n");
    let _ = writeln!(
        h,
        "<p>Overruns: {} ({} deadlines skipped); policy: {}; last cause: {}.</p>",
        t.overruns,
        t.skipped_cycles,
        html_escape(t.overrun_policy.as_deref().unwrap_or("unknown")),
        html_escape(t.last_overrun_cause.as_deref().unwrap_or("none"))
    );
    h.push_str("</section>\n");

    h.push_str("<section><h2>Signals</h2>\n");
    match &run.signals {
        None => h.push_str("<p class=\"note\">No signals: a latency run has no models (the loop cycles idle).</p>\n"),
        Some(signals) => {
            for (plot, series) in &signals.plots {
                if signals.rows == 0 {
                    note(&mut h, plot.title, "signals.csv has no rows");
                } else if series.is_empty() {
                    note(
                        &mut h,
                        plot.title,
                        &format!("signals.csv has none of the columns {}", plot.columns.join(", ")),
                    );
                } else if series.iter().all(|s| s.points.is_empty()) {
                    note(&mut h, plot.title, &format!("no finite values in {}", plot.columns.join(", ")));
                } else {
                    plot_block(&mut h, &series_svg(plot, series)?);
                }
            }
            let _ = writeln!(
                h,
                "<p>{} rows in signals.csv, at most {MAX_POINTS_PER_SERIES} points per line drawn (each bucket's min and max).</p>",
                signals.rows
            );
        }
    }
    h.push_str("</section>\n");

    h.push_str("<section><h2>Real time and machine</h2>\n<table class=\"kv\">\n");
    let row = |h: &mut String, k: &str, v: &str| {
        let _ = writeln!(h, "<tr><td>{}</td><td>{}</td></tr>", html_escape(k), html_escape(v));
    };
    match &summary.rt {
        Some(rt) => {
            let r = &rt.requested;
            let asked = format!(
                "{}, CPU {}, lock memory {}, busy-wait {} µs",
                r.priority.map_or("normal priority".into(), |p| format!("SCHED_FIFO {p}")),
                r.cpu.map_or("any".into(), |c| c.to_string()),
                if r.lock_memory { "yes" } else { "no" },
                r.busy_wait_us
            );
            row(&mut h, "asked", &asked);
            row(&mut h, "obtained", &rt_obtained_text(rt));
            row(&mut h, "stack prefaulted", &format!("{} bytes", rt.obtained.stack_prefaulted_bytes));
        }
        None => row(&mut h, "real-time setup", "not recorded in summary.json"),
    }
    match &summary.machine {
        Some(m) => {
            row(&mut h, "kernel", &format!("{} {}", m.kernel_release, m.kernel_version));
            row(&mut h, "PREEMPT_RT", if m.preempt_rt { "yes" } else { "no" });
            row(&mut h, "CPU", &format!("{} ({} online)", m.cpu_model, m.cpus));
            row(&mut h, "governor", m.governor.as_deref().unwrap_or("none (no cpufreq)"));
            row(&mut h, "host", &m.hostname);
        }
        None => row(&mut h, "machine", "not recorded in summary.json"),
    }
    if let Some(c) = &summary.cyclictest {
        row(&mut h, "cyclictest", &c.command);
        let when = match c.when.as_deref() {
            Some("during") => "during the run, on the loop's CPU one priority above it (the same window and CPU)",
            Some("after") => "right after the run, on the loop's CPU",
            Some("rounds") => "in rounds alternating with the idle loop",
            _ => "not recorded",
        };
        row(&mut h, "cyclictest ran", when);
        if let Some(e) = &c.error {
            row(&mut h, "cyclictest error", e);
        }
    }
    h.push_str("</table></section>\n");

    h.push_str("<section><h2>Bus</h2>\n<table class=\"kv\">\n");
    match &summary.protocol {
        Some(p) => {
            row(&mut h, "DBC", &p.dbc);
            row(&mut h, "mapping", p.mapping.as_deref().unwrap_or("none (the reference protocol's names)"));
        }
        None => row(&mut h, "protocol", "not recorded in summary.json"),
    }
    for (name, value) in &summary.bus_counters {
        row(&mut h, name, &json_text(value));
    }
    h.push_str("</table></section>\n");

    h.push_str("<section><h2>Bench configuration</h2>\n");
    match &run.config {
        Some(text) => {
            let _ = writeln!(h, "<pre>{}</pre>", html_escape(text));
        }
        None => note(&mut h, "config.toml", "not in the run directory"),
    }
    h.push_str("</section>\n</body></html>\n");
    Ok(h)
}

fn write_file(path: &Path, text: &str) -> Result<(), ReportError> {
    std::fs::write(path, text).map_err(|e| ReportError::Write { file: path.to_path_buf(), reason: e.to_string() })
}

/// Read the run directory `run_dir` and write `report.html` and `report.json` into it.
pub fn write_report(run_dir: &Path) -> Result<ReportOutput, ReportError> {
    let run = read_run_dir(run_dir)?;
    let summary = summarize(run_dir, &run);
    let html = render_html(&summary, &run)?;
    let html_path = run_dir.join("report.html");
    let json_path = run_dir.join("report.json");
    write_file(&html_path, &html)?;
    let json = serde_json::to_string_pretty(&summary)
        .map_err(|e| ReportError::Write { file: json_path.clone(), reason: e.to_string() })?;
    write_file(&json_path, &(json + "\n"))?;
    Ok(ReportOutput { html: html_path, json: json_path, summary })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_of_hand_made_buckets() {
        // 10 samples: 100 ns x4, 200 ns x5, 900 ns x1.
        let f = figures(&[(100, 4), (200, 5), (900, 1)]);
        assert_eq!(f.count, 10);
        // p50: ceil(5) = 5th sample -> 200; p99: ceil(9.9) = 10th -> 900.
        assert_eq!((f.min, f.p50, f.p99, f.p999, f.max), (100, 200, 900, 900, 900));
        assert!((f.avg - (400.0 + 1000.0 + 900.0) / 10.0).abs() < 1e-12);
        assert_eq!(figures(&[]), Figures::default());
    }

    #[test]
    fn decimation_keeps_the_envelope_in_time_order() {
        let mut d = Decimator::new(4);
        for (i, v) in [0.0, 5.0, -3.0, 1.0, 2.0, 2.0].iter().enumerate() {
            d.push(i as f64, *v);
        }
        // Bucket 1 (t 0..3): max 5 at t=1, min -3 at t=2. Bucket 2 (t 4,5): min = max = 2 at t=4.
        assert_eq!(d.finish(), vec![(1.0, 5.0), (2.0, -3.0), (4.0, 2.0)]);
    }

    #[test]
    fn bin_widths_are_round_numbers() {
        assert_eq!(nice_bin_width_us(100.0, 400.0, 1.0), 1.0);
        assert_eq!(nice_bin_width_us(100.0, 400.0, 0.0), 0.5);
        assert_eq!(nice_bin_width_us(2100.0, 400.0, 1.0), 10.0);
        assert!((nice_bin_width_us(3.0, 400.0, 0.0) - 0.01).abs() < 1e-12);
    }

    #[test]
    fn rebinning_sums_counts_per_bin() {
        // 1 µs bins: 999 ns -> bin 0, 1000 and 1999 -> bin 1, 5000 -> bin 5.
        assert_eq!(rebin([(999, 1), (1000, 2), (1999, 3), (5000, 4)].into_iter(), 1000, 6), vec![1, 5, 0, 0, 0, 4]);
    }

    #[test]
    fn escaping() {
        assert_eq!(html_escape("a<b>&\"c'"), "a&lt;b&gt;&amp;&quot;c&#39;");
    }
}
