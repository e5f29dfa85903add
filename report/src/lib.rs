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

pub mod figures;
mod html;
pub mod machine;
pub mod plot;
mod read;
pub mod schema;
mod summarize;

use std::path::{Path, PathBuf};

use thiserror::Error;

pub use figures::{figures, quantile_rank};
pub use html::html_escape;
pub use schema::{
    Comparison, CyclictestBrief, Figures, FiguresUs, ProtocolRecord, ReportSummary, ReportTiming, RtObtained, RtRecord,
    RtRequested,
};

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

impl From<plot::PlotError> for ReportError {
    fn from(e: plot::PlotError) -> Self {
        ReportError::Plot { plot: e.plot, reason: e.reason }
    }
}

/// At most this many points per plotted series (a min and a max per bucket of rows), so
/// an hour-long run still makes a page of a few hundred kB.
pub const MAX_POINTS_PER_SERIES: usize = 2000;

fn write_file(path: &Path, text: &str) -> Result<(), ReportError> {
    std::fs::write(path, text).map_err(|e| ReportError::Write { file: path.to_path_buf(), reason: e.to_string() })
}

/// Read the run directory `run_dir` and write `report.html` and `report.json` into it.
pub fn write_report(run_dir: &Path) -> Result<ReportOutput, ReportError> {
    let run = read::read_run_dir(run_dir)?;
    let summary = summarize::summarize(run_dir, &run);
    let html = html::render_html(&summary, &run)?;
    let html_path = run_dir.join("report.html");
    let json_path = run_dir.join("report.json");
    write_file(&html_path, &html)?;
    let json = serde_json::to_string_pretty(&summary)
        .map_err(|e| ReportError::Write { file: json_path.clone(), reason: e.to_string() })?;
    write_file(&json_path, &(json + "\n"))?;
    Ok(ReportOutput { html: html_path, json: json_path, summary })
}
