//! `tvc-hil campaign`: plan a Monte-Carlo campaign from a spec into a manifest, and run it on
//! this machine's cores, each run a child process of this binary (`run --manifest M
//! --index N`), as a cluster's scheduler would start them.

mod pool;
mod report;
mod sample;
mod spec;
mod table;

use std::path::{Path, PathBuf};

use bench::config::BenchConfig;
use sha2::{Digest, Sha256};

use crate::error::AppError;
use crate::manifest::{Header, RunLine, MANIFEST_VERSION};
use crate::overrides::Override;
use sample::{cholesky, correlate, uniforms, Drawn};
use spec::Spec;

pub(crate) use pool::run_campaign;
pub(crate) use report::write_report;

/// The files of a campaign directory.
pub(crate) const MANIFEST: &str = "manifest.jsonl";
pub(crate) const SPEC: &str = "spec.toml";
pub(crate) const BASE: &str = "base.toml";
pub(crate) const PROFILE: &str = "profile.toml";

/// SHA-256 of `bytes`, in hex.
pub(crate) fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

/// A run's own seed, from the campaign seed and its index (SplitMix64 of their sum: distinct
/// for every index, the same on every machine).
pub(crate) fn run_seed(seed: u64, index: u64) -> u64 {
    let mut z = seed.wrapping_add(index.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn usage(spec: &Path, why: impl std::fmt::Display) -> AppError {
    AppError::Usage(format!("campaign spec {}: {why}", spec.display()))
}

fn read_text(path: &Path) -> Result<String, AppError> {
    std::fs::read_to_string(path).map_err(|e| AppError::Usage(format!("{}: cannot read: {e}", path.display())))
}

fn write_text(path: &Path, text: &str) -> Result<(), AppError> {
    std::fs::write(path, text).map_err(|e| AppError::Output(format!("cannot write {}: {e}", path.display())))
}

/// `tvc-hil campaign plan SPEC --out DIR`: check the spec, draw every run's values, check
/// each run's configuration as `run` would, and write DIR (spec, base configuration,
/// profile and the manifest). Returns the manifest's path.
pub(crate) fn plan(spec_path: &Path, out: &Path) -> Result<PathBuf, AppError> {
    let spec_text = read_text(spec_path)?;
    let base_text = |base: &Option<PathBuf>| match base {
        Some(path) => read_text(path),
        None => Ok(bench::config::DEFAULT_CONFIG_TOML.to_string()),
    };
    let count_actuators = |base: &Option<PathBuf>| -> Result<usize, String> {
        let text = base_text(base).map_err(|e| e.to_string())?;
        let table: toml::Table = toml::from_str(&text).map_err(|e| format!("base_config: {}", e.message()))?;
        Ok(table.get("actuator").and_then(|a| a.as_array()).map_or(0, Vec::len))
    };
    let spec = Spec::parse(&spec_text, spec_path, count_actuators).map_err(|why| usage(spec_path, why))?;
    let base = base_text(&spec.base_config)?;
    let base_name =
        spec.base_config.as_ref().map_or(bench::config::DEFAULT_CONFIG_NAME.to_string(), |p| p.display().to_string());
    let base_dir = spec.base_config.as_ref().and_then(|p| p.parent()).unwrap_or(Path::new(".")).to_path_buf();
    BenchConfig::from_toml_in(&base, &base_name, &base_dir)?;
    let spec_sha256 = sha256_hex(spec_text.as_bytes());
    let manifest_path = out.join(MANIFEST);
    if let Ok(existing) = crate::manifest::Manifest::read(&manifest_path) {
        if existing.header.spec_sha256 != spec_sha256 {
            return Err(AppError::Usage(format!(
                "{} holds a campaign planned from another spec; plan into another directory",
                out.display()
            )));
        }
    }
    let runs = draw(&spec).map_err(|why| usage(spec_path, why))?;
    // Every run's configuration is read and checked now, not on a node at 3 a.m.
    for run in &runs {
        let overrides = run
            .set
            .iter()
            .map(|(key, value)| Ok(Override { key: key.clone(), value: crate::manifest::json_to_toml(key, value)? }))
            .collect::<Result<Vec<_>, AppError>>()?;
        let text = crate::overrides::apply(&base, &base_name, &overrides)?;
        let label = format!("{base_name} with run {}'s values", run.index);
        BenchConfig::from_toml_in(&text, &label, &base_dir)?;
    }
    std::fs::create_dir_all(out).map_err(|e| AppError::Output(format!("--out {}: {e}", out.display())))?;
    write_text(&out.join(SPEC), &spec_text)?;
    write_text(&out.join(BASE), &base)?;
    let profile = match &spec.profile {
        Some(path) => {
            write_text(&out.join(PROFILE), &read_text(path)?)?;
            Some(PROFILE.to_string())
        }
        None => None,
    };
    let header = Header {
        manifest: MANIFEST_VERSION,
        spec_sha256,
        seed: spec.seed,
        runs: spec.runs,
        base_config: BASE.to_string(),
        profile,
        duration_s: spec.duration_s,
        criteria: spec.criteria.clone(),
        inputs: spec.inputs.iter().flat_map(|i| i.keys.clone()).collect(),
    };
    let mut text = serde_json::to_string(&header).map_err(|e| AppError::Output(e.to_string()))? + "\n";
    for run in &runs {
        text += &(serde_json::to_string(run).map_err(|e| AppError::Output(e.to_string()))? + "\n");
    }
    let partial = out.join(format!(".{MANIFEST}.partial"));
    write_text(&partial, &text)?;
    std::fs::rename(&partial, &manifest_path)
        .map_err(|e| AppError::Output(format!("{}: {e}", manifest_path.display())))?;
    Ok(manifest_path)
}

/// Every run's line: uniforms by the sampling, correlated, through each input's quantile.
fn draw(spec: &Spec) -> Result<Vec<RunLine>, String> {
    let n = spec.inputs.len();
    let mut u = uniforms(spec.sampling, spec.seed, spec.runs as usize, n);
    if !spec.correlations.is_empty() {
        let mut m = vec![vec![0.0; n]; n];
        for (i, row) in m.iter_mut().enumerate() {
            row[i] = 1.0;
        }
        for &(a, b, rho) in &spec.correlations {
            m[a][b] = rho;
            m[b][a] = rho;
        }
        let l = cholesky(&m)?;
        for row in &mut u {
            *row = correlate(row, &l);
        }
    }
    Ok(u.iter()
        .enumerate()
        .map(|(index, row)| {
            let mut set = std::collections::BTreeMap::new();
            for (input, &p) in spec.inputs.iter().zip(row) {
                let value = match input.distribution.quantile(p) {
                    Drawn::Number(x) => serde_json::Value::from(x),
                    Drawn::Value(v) => serde_json::to_value(v).unwrap_or_default(),
                };
                for key in &input.keys {
                    set.insert(key.clone(), value.clone());
                }
            }
            RunLine { index: index as u64, seed: run_seed(spec.seed, index as u64), set }
        })
        .collect())
}
