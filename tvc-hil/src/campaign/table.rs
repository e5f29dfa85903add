//! `campaign.csv`: one row per run (in index order) with its status, its inputs and its
//! metrics, made from the run directories alone, so the same runs give the same table
//! whoever ran them, in whatever order.

use std::path::Path;

use crate::error::AppError;
use crate::manifest::{run_dir, Manifest};
use crate::metrics::{lookup, METRIC_NAMES};

/// Where a failed run's reason is kept.
pub(crate) fn error_file(dir: &Path, index: u64) -> std::path::PathBuf {
    dir.join("errors").join(format!("{index:06}.txt"))
}

/// A run's state as its files tell it.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Status {
    Passed(serde_json::Value),
    Failed(serde_json::Value),
    Error(String),
    Pending,
}

/// What the campaign directory says of run `index`.
pub(crate) fn status(dir: &Path, index: u64) -> Status {
    let metrics = run_dir(dir, index).join("metrics.json");
    if let Ok(text) = std::fs::read_to_string(&metrics) {
        return match serde_json::from_str::<serde_json::Value>(&text) {
            Ok(v) if v["passed"] == true => Status::Passed(v),
            Ok(v) => Status::Failed(v),
            Err(e) => Status::Error(format!("unreadable metrics.json: {e}")),
        };
    }
    match std::fs::read_to_string(error_file(dir, index)) {
        Ok(reason) => Status::Error(reason.trim().to_string()),
        Err(_) => Status::Pending,
    }
}

fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

/// Write `DIR/campaign.csv`; returns the counts (passed, failed, error, pending).
pub(crate) fn write_table(dir: &Path, manifest: &Manifest) -> Result<[usize; 4], AppError> {
    let inputs = &manifest.header.inputs;
    let mut out = String::from("index,seed,status,reason");
    for name in inputs.iter().map(String::as_str).chain(METRIC_NAMES.iter().copied()) {
        out.push(',');
        out.push_str(&csv_field(name));
    }
    out.push('\n');
    let mut counts = [0; 4];
    for run in &manifest.runs {
        let st = status(dir, run.index);
        let (name, reason, metrics) = match &st {
            Status::Passed(m) => ("passed", String::new(), Some(m)),
            Status::Failed(m) => {
                let failed: Vec<String> = m["criteria"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .filter(|c| c["passed"] != true)
                    .map(|c| c["metric"].as_str().unwrap_or("?").to_string())
                    .collect();
                ("failed", format!("criteria: {}", failed.join(" ")), Some(m))
            }
            Status::Error(why) => ("error", why.clone(), None),
            Status::Pending => ("pending", String::new(), None),
        };
        counts[match name {
            "passed" => 0,
            "failed" => 1,
            "error" => 2,
            _ => 3,
        }] += 1;
        out += &format!("{},{},{name},{}", run.index, run.seed, csv_field(&reason));
        for key in inputs {
            out.push(',');
            out.push_str(&csv_field(&run.set.get(key).map_or(String::new(), |v| match v {
                serde_json::Value::String(s) => s.clone(),
                other => other.to_string(),
            })));
        }
        for name in METRIC_NAMES {
            out.push(',');
            if let Some(x) = metrics.and_then(|m| lookup(&m["figures"], name)) {
                out += &format!("{x:?}");
            }
        }
        out.push('\n');
    }
    let path = dir.join("campaign.csv");
    std::fs::write(&path, out).map_err(|e| AppError::Output(format!("cannot write {}: {e}", path.display())))?;
    Ok(counts)
}
