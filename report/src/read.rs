//! Reading a run directory (docs/run-directory.md): its JSON files into the schema's
//! records, `config.toml` checked as TOML, and `signals.csv` parsed and decimated to the
//! plotted series.

use std::io::{BufRead, BufReader};
use std::path::Path;

use serde::de::DeserializeOwned;

use crate::figures::Decimator;
use crate::schema::{Buckets, CyclictestResult, Histograms, Summary};
use crate::{ReportError, MAX_POINTS_PER_SERIES};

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

/// One decimated series.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Series {
    pub(crate) name: String,
    pub(crate) points: Vec<(f64, f64)>,
}

/// A time-series plot: title, unit, wanted columns.
#[derive(Clone, Debug)]
pub(crate) struct SignalPlot {
    pub(crate) title: &'static str,
    pub(crate) unit: &'static str,
    pub(crate) columns: Vec<String>,
}

fn signal_plots(header: &[String]) -> Vec<SignalPlot> {
    let currents: Vec<String> = header.iter().filter(|h| h.ends_with(".current_a")).cloned().collect();
    let columns = |names: [&str; 2]| names.map(String::from).to_vec();
    let mut plots = vec![
        SignalPlot {
            title: "Pitch: command and measured",
            unit: "deg",
            columns: columns(["gimbal.pitch_cmd_deg", "gimbal.pitch_meas_deg"]),
        },
        SignalPlot {
            title: "Yaw: command and measured",
            unit: "deg",
            columns: columns(["gimbal.yaw_cmd_deg", "gimbal.yaw_meas_deg"]),
        },
        SignalPlot {
            title: "Actuator strokes (true)",
            unit: "mm",
            columns: columns(["ema1.stroke_true_mm", "ema2.stroke_true_mm"]),
        },
        SignalPlot {
            title: "Motor torques",
            unit: "N·m",
            columns: columns(["ema1.motor_torque_n_m", "ema2.motor_torque_n_m"]),
        },
    ];
    if !currents.is_empty() {
        plots.push(SignalPlot { title: "Motor currents (amplitude)", unit: "A", columns: currents });
    }
    plots
}

/// `signals.csv` columns before the signal catalogue's names (docs/run-directory.md): an older
/// run directory is read under today's names.
const LEGACY_COLUMNS: [(&str, &str); 44] = [
    ("pitch_cmd_deg", "gimbal.pitch_cmd_deg"),
    ("yaw_cmd_deg", "gimbal.yaw_cmd_deg"),
    ("pitch_deg", "gimbal.pitch_meas_deg"),
    ("yaw_deg", "gimbal.yaw_meas_deg"),
    ("stroke1_mm", "ema1.stroke_true_mm"),
    ("stroke1_cmd_mm", "ema1.stroke_cmd_mm"),
    ("stroke_rate1_mm_s", "ema1.stroke_rate_mm_s"),
    ("motor_speed1_rad_s", "ema1.motor_speed_true_rad_s"),
    ("motor_torque1_n_m", "ema1.motor_torque_n_m"),
    ("force1_n", "ema1.force_true_n"),
    ("motor_current1_a", "ema1.current_a"),
    ("stroke2_mm", "ema2.stroke_true_mm"),
    ("stroke2_cmd_mm", "ema2.stroke_cmd_mm"),
    ("stroke_rate2_mm_s", "ema2.stroke_rate_mm_s"),
    ("motor_speed2_rad_s", "ema2.motor_speed_true_rad_s"),
    ("motor_torque2_n_m", "ema2.motor_torque_n_m"),
    ("force2_n", "ema2.force_true_n"),
    ("motor_current2_a", "ema2.current_a"),
    ("rate_x_deg_s", "vehicle.rate_x_deg_s"),
    ("rate_y_deg_s", "vehicle.rate_y_deg_s"),
    ("rate_z_deg_s", "vehicle.rate_z_deg_s"),
    ("specific_force_x_m_s2", "vehicle.specific_force_x_m_s2"),
    ("specific_force_y_m_s2", "vehicle.specific_force_y_m_s2"),
    ("specific_force_z_m_s2", "vehicle.specific_force_z_m_s2"),
    ("quat_w", "vehicle.quat_w"),
    ("quat_x", "vehicle.quat_x"),
    ("quat_y", "vehicle.quat_y"),
    ("quat_z", "vehicle.quat_z"),
    ("position_x_m", "vehicle.position_x_m"),
    ("position_y_m", "vehicle.position_y_m"),
    ("position_z_m", "vehicle.position_z_m"),
    ("velocity_x_m_s", "vehicle.velocity_x_m_s"),
    ("velocity_y_m_s", "vehicle.velocity_y_m_s"),
    ("velocity_z_m_s", "vehicle.velocity_z_m_s"),
    ("thrust_n", "vehicle.thrust_n"),
    ("propellant_kg", "vehicle.propellant_kg"),
    ("slosh1_y_deg", "vehicle.slosh1_y_deg"),
    ("slosh1_z_deg", "vehicle.slosh1_z_deg"),
    ("slosh2_y_deg", "vehicle.slosh2_y_deg"),
    ("slosh2_z_deg", "vehicle.slosh2_z_deg"),
    ("stand_force_x_n", "vehicle.stand_force_x_n"),
    ("stand_force_z_n", "vehicle.stand_force_z_n"),
    ("stand_moment_y_n_m", "vehicle.stand_moment_y_n_m"),
    ("stand_moment_z_n_m", "vehicle.stand_moment_z_n_m"),
];

/// A header's column under today's name.
fn current_name(column: &str) -> String {
    LEGACY_COLUMNS.iter().find(|(old, _)| *old == column).map_or(column, |(_, new)| new).to_string()
}

/// The plotted signals of signals.csv, decimated, and how many rows it had.
#[derive(Debug)]
pub(crate) struct Signals {
    pub(crate) rows: u64,
    pub(crate) plots: Vec<(SignalPlot, Vec<Series>)>,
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
    // Errors name a column as the file has it; plots find it under today's name.
    let file_header: Vec<&str> = split_csv(&header_line);
    let header: Vec<String> = file_header.iter().map(|h| current_name(h)).collect();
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
                let column = file_header[col];
                input_error(path, format!("line {lineno}, column `{column}`: not a number: {:?}", fields[col]))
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

/// Everything read from a run directory.
#[derive(Debug)]
pub(crate) struct RunDir {
    pub(crate) summary: Summary,
    pub(crate) histograms: Histograms,
    /// `None` when the run logged no signals (`tvc-hil latency`).
    pub(crate) signals: Option<Signals>,
    pub(crate) config: Option<String>,
    pub(crate) cyclictest: Option<CyclictestResult>,
}

pub(crate) fn read_run_dir(dir: &Path) -> Result<RunDir, ReportError> {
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
