//! A campaign's manifest (`manifest.jsonl`, written by `tvc-hil campaign plan`): a header
//! line (the spec's hash, the base configuration, the criteria), then one line per run with
//! its index, its seed and the values it sets. `tvc-hil run --manifest FILE --index N` runs
//! one of its lines alone.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::AppError;
pub(crate) use crate::metrics::Criterion;
use crate::overrides::Override;

/// The manifest format written and read by this version.
pub(crate) const MANIFEST_VERSION: u32 = 1;

/// The manifest's first line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Header {
    /// [`MANIFEST_VERSION`].
    pub(crate) manifest: u32,
    /// SHA-256 of the spec file the manifest was planned from.
    pub(crate) spec_sha256: String,
    /// The campaign seed.
    pub(crate) seed: u64,
    /// Runs planned.
    pub(crate) runs: u64,
    /// The base configuration, relative to the manifest's directory.
    pub(crate) base_config: String,
    /// A scripted command profile, relative to the manifest's directory.
    #[serde(default)]
    pub(crate) profile: Option<String>,
    /// Model time of each run, s.
    pub(crate) duration_s: f64,
    /// The criteria every run is judged by.
    pub(crate) criteria: Vec<Criterion>,
    /// The dispersed keys, in the order of the spec.
    pub(crate) inputs: Vec<String>,
}

/// One run's line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RunLine {
    pub(crate) index: u64,
    pub(crate) seed: u64,
    /// Dotted configuration key → value.
    pub(crate) set: BTreeMap<String, serde_json::Value>,
}

/// A manifest, read and checked.
#[derive(Clone, Debug)]
pub(crate) struct Manifest {
    pub(crate) dir: PathBuf,
    pub(crate) header: Header,
    pub(crate) runs: Vec<RunLine>,
}

/// One run of a manifest, as `run` takes it.
#[derive(Clone, Debug)]
pub(crate) struct ManifestRun {
    pub(crate) base_config: PathBuf,
    pub(crate) profile: Option<PathBuf>,
    pub(crate) duration_s: f64,
    pub(crate) criteria: Vec<Criterion>,
    pub(crate) line: RunLine,
    pub(crate) overrides: Vec<Override>,
    /// Where its run directory goes by default: `DIR/runs/NNNNNN`.
    pub(crate) out: PathBuf,
}

/// The run directory of run `index` of the campaign in `dir`.
pub(crate) fn run_dir(dir: &Path, index: u64) -> PathBuf {
    dir.join("runs").join(format!("{index:06}"))
}

impl Manifest {
    /// Read `path`: every line parsed, the header's version and run count and the indices
    /// 0..runs in order checked, so a truncated or edited manifest is refused.
    pub(crate) fn read(path: &Path) -> Result<Manifest, AppError> {
        let name = path.display().to_string();
        let bad = |why: String| AppError::Usage(format!("manifest {name}: {why}"));
        let text = std::fs::read_to_string(path).map_err(|e| bad(format!("cannot read: {e}")))?;
        let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
        let (_, first) = lines.next().ok_or_else(|| bad("empty".into()))?;
        let header: Header = serde_json::from_str(first).map_err(|e| bad(format!("line 1 (header): {e}")))?;
        if header.manifest != MANIFEST_VERSION {
            return Err(bad(format!("format {} is not this version's ({MANIFEST_VERSION})", header.manifest)));
        }
        crate::metrics::check_criteria(&header.criteria).map_err(bad)?;
        let mut runs = Vec::new();
        for (n, line) in lines {
            let run: RunLine = serde_json::from_str(line).map_err(|e| bad(format!("line {}: {e}", n + 1)))?;
            if run.index != runs.len() as u64 {
                return Err(bad(format!("line {}: run index {} where {} was due", n + 1, run.index, runs.len())));
            }
            for key in run.set.keys() {
                if !header.inputs.contains(key) {
                    return Err(bad(format!("line {}: key `{key}` is not one of the header's inputs", n + 1)));
                }
            }
            runs.push(run);
        }
        if runs.len() as u64 != header.runs {
            return Err(bad(format!("{} run lines, the header says {}", runs.len(), header.runs)));
        }
        let dir = path.parent().map_or_else(|| PathBuf::from("."), Path::to_path_buf);
        Ok(Manifest { dir, header, runs })
    }

    /// Run `index`, ready for `run`.
    pub(crate) fn run(&self, index: u64) -> Result<ManifestRun, AppError> {
        let line =
            self.runs.get(index as usize).cloned().ok_or_else(|| {
                AppError::Usage(format!("--index {index}: the manifest has runs 0..{}", self.runs.len()))
            })?;
        let overrides = line
            .set
            .iter()
            .map(|(key, value)| Ok(Override { key: key.clone(), value: json_to_toml(key, value)? }))
            .collect::<Result<Vec<_>, AppError>>()?;
        Ok(ManifestRun {
            base_config: self.dir.join(&self.header.base_config),
            profile: self.header.profile.as_ref().map(|p| self.dir.join(p)),
            duration_s: self.header.duration_s,
            criteria: self.header.criteria.clone(),
            out: run_dir(&self.dir, index),
            line,
            overrides,
        })
    }
}

/// A manifest value as the TOML value it sets (a choice may set an array or a table).
pub(crate) fn json_to_toml(key: &str, value: &serde_json::Value) -> Result<toml::Value, AppError> {
    use serde_json::Value as J;
    Ok(match value {
        J::Bool(b) => toml::Value::Boolean(*b),
        J::Number(n) => match n.as_i64() {
            Some(i) => toml::Value::Integer(i),
            None => toml::Value::Float(n.as_f64().unwrap_or(f64::NAN)),
        },
        J::String(s) => toml::Value::String(s.clone()),
        J::Array(items) => toml::Value::Array(items.iter().map(|v| json_to_toml(key, v)).collect::<Result<_, _>>()?),
        J::Object(map) => toml::Value::Table(
            map.iter().map(|(k, v)| Ok((k.clone(), json_to_toml(key, v)?))).collect::<Result<_, AppError>>()?,
        ),
        J::Null => return Err(AppError::Usage(format!("manifest key `{key}`: null sets nothing"))),
    })
}

/// The run index from `--index`, else `SLURM_ARRAY_TASK_ID`, else `JOB_COMPLETION_INDEX`
/// (a Kubernetes indexed job).
pub(crate) fn index_from(arg: Option<u64>, env: &dyn Fn(&str) -> Option<String>) -> Result<u64, AppError> {
    if let Some(i) = arg {
        return Ok(i);
    }
    for var in ["SLURM_ARRAY_TASK_ID", "JOB_COMPLETION_INDEX"] {
        if let Some(text) = env(var) {
            return text
                .trim()
                .parse()
                .map_err(|_| AppError::Usage(format!("{var}={text}: a run index must be a whole number")));
        }
    }
    Err(AppError::Usage(
        "--manifest needs the run's index: --index N, or SLURM_ARRAY_TASK_ID or JOB_COMPLETION_INDEX set".into(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_index_comes_from_the_flag_then_slurm_then_kubernetes() {
        let env = |vars: &'static [(&'static str, &'static str)]| {
            move |name: &str| vars.iter().find(|(k, _)| *k == name).map(|(_, v)| v.to_string())
        };
        let both = env(&[("SLURM_ARRAY_TASK_ID", "7"), ("JOB_COMPLETION_INDEX", "9")]);
        assert_eq!(index_from(Some(3), &both).unwrap(), 3);
        assert_eq!(index_from(None, &both).unwrap(), 7);
        assert_eq!(index_from(None, &env(&[("JOB_COMPLETION_INDEX", "9")])).unwrap(), 9);
        assert!(index_from(None, &env(&[])).unwrap_err().to_string().contains("--index"));
        assert!(index_from(None, &env(&[("SLURM_ARRAY_TASK_ID", "x")])).unwrap_err().to_string().contains("SLURM"));
    }
}
