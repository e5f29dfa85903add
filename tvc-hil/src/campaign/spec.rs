//! A campaign spec (TOML): the base configuration, the dispersions, the correlations, the
//! sampling, the seed, the criteria and the number of runs; read and checked whole before
//! anything is planned.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::sample::{Distribution, Sampling};
use crate::manifest::Criterion;

/// The spec file as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SpecFile {
    base_config: Option<PathBuf>,
    profile: Option<PathBuf>,
    duration_s: f64,
    runs: u64,
    seed: u64,
    #[serde(default = "default_sampling")]
    sampling: Sampling,
    #[serde(default)]
    criterion: Vec<Criterion>,
    #[serde(default)]
    dispersion: Vec<DispersionRow>,
    #[serde(default)]
    correlation: Vec<CorrelationRow>,
}

fn default_sampling() -> Sampling {
    Sampling::Lhs
}

/// One `[[dispersion]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DispersionRow {
    /// A dotted key; `actuator.*.…` applies it to every actuator.
    key: String,
    /// With `actuator.*`: one draw shared by every actuator (default: each its own).
    #[serde(default)]
    shared: bool,
    distribution: String,
    mean: Option<f64>,
    std: Option<f64>,
    min: Option<f64>,
    max: Option<f64>,
    values: Option<Vec<toml::Value>>,
    weights: Option<Vec<f64>>,
}

/// One `[[correlation]]`: two inputs' rank correlation through a Gaussian copula.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CorrelationRow {
    keys: [String; 2],
    rho: f64,
}

/// One input of the campaign: a draw that sets one or more keys.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Input {
    /// The name in the manifest's header and the table (the key as written, with the
    /// actuator index when expanded).
    pub(crate) name: String,
    /// The configuration keys it sets.
    pub(crate) keys: Vec<String>,
    pub(crate) distribution: Distribution,
}

/// A spec, read and checked.
#[derive(Clone, Debug)]
pub(crate) struct Spec {
    pub(crate) base_config: Option<PathBuf>,
    pub(crate) profile: Option<PathBuf>,
    pub(crate) duration_s: f64,
    pub(crate) runs: u64,
    pub(crate) seed: u64,
    pub(crate) sampling: Sampling,
    pub(crate) criteria: Vec<Criterion>,
    pub(crate) inputs: Vec<Input>,
    /// Index pairs into `inputs` and their correlation.
    pub(crate) correlations: Vec<(usize, usize, f64)>,
}

/// The most runs a campaign may plan.
pub(crate) const MAX_RUNS: u64 = 1_000_000;

impl Spec {
    /// Parse `text` of the spec at `path` (its relative paths are taken from its directory);
    /// `actuators` is how many `[[actuator]]` the base configuration has (for `actuator.*`).
    pub(crate) fn parse(
        text: &str,
        path: &Path,
        actuators: impl Fn(&Option<PathBuf>) -> Result<usize, String>,
    ) -> Result<Spec, String> {
        let file: SpecFile = toml::from_str(text).map_err(|e| one_line(e.to_string()))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let rel = |p: Option<PathBuf>| p.map(|p| if p.is_relative() { dir.join(p) } else { p });
        let base_config = rel(file.base_config);
        if !(file.duration_s.is_finite() && file.duration_s > 0.0) {
            return Err(format!("duration_s must be a positive number of seconds, got {}", file.duration_s));
        }
        if file.runs == 0 || file.runs > MAX_RUNS {
            return Err(format!("runs must be 1..={MAX_RUNS}, got {}", file.runs));
        }
        crate::metrics::check_criteria(&file.criterion)?;
        let count = actuators(&base_config)?;
        let mut inputs = Vec::new();
        for (i, d) in file.dispersion.iter().enumerate() {
            let at = format!("dispersion[{i}] ({})", d.key);
            let distribution = distribution(d).map_err(|why| format!("{at}: {why}"))?;
            distribution.check().map_err(|why| format!("{at}: {why}"))?;
            let expanded: Vec<String> = if d.key.contains('*') {
                let Some(rest) = d.key.strip_prefix("actuator.*.") else {
                    return Err(format!("{at}: `*` stands for the actuator index only: `actuator.*.KEY`"));
                };
                (0..count).map(|k| format!("actuator.{k}.{rest}")).collect()
            } else {
                vec![d.key.clone()]
            };
            if d.shared && !d.key.contains('*') {
                return Err(format!("{at}: `shared` applies to an `actuator.*` key"));
            }
            let new: Vec<Input> = if d.shared || expanded.len() == 1 {
                vec![Input { name: d.key.clone(), keys: expanded, distribution }]
            } else {
                expanded
                    .into_iter()
                    .map(|k| Input { name: k.clone(), keys: vec![k], distribution: distribution.clone() })
                    .collect()
            };
            for input in new {
                if let Some(dup) = inputs.iter().find(|o: &&Input| o.keys.iter().any(|k| input.keys.contains(k))) {
                    return Err(format!("{at}: sets a key that `{}` sets too", dup.name));
                }
                inputs.push(input);
            }
        }
        let mut correlations = Vec::new();
        for (i, c) in file.correlation.iter().enumerate() {
            let find = |name: &str| {
                inputs.iter().position(|x| x.name == name).ok_or_else(|| {
                    let names: Vec<&str> = inputs.iter().map(|x| x.name.as_str()).collect();
                    format!("correlation[{i}]: `{name}` is no input; the inputs: {}", names.join(", "))
                })
            };
            let (a, b) = (find(&c.keys[0])?, find(&c.keys[1])?);
            if a == b || !(c.rho.is_finite() && c.rho.abs() < 1.0) {
                return Err(format!("correlation[{i}]: needs two different inputs and |rho| < 1, got {}", c.rho));
            }
            if [a, b].iter().any(|&k| matches!(inputs[k].distribution, Distribution::Choice { .. })) {
                return Err(format!("correlation[{i}]: a discrete choice cannot be correlated"));
            }
            correlations.push((a, b, c.rho));
        }
        Ok(Spec {
            base_config,
            profile: rel(file.profile),
            duration_s: file.duration_s,
            runs: file.runs,
            seed: file.seed,
            sampling: file.sampling,
            criteria: file.criterion,
            inputs,
            correlations,
        })
    }
}

fn distribution(d: &DispersionRow) -> Result<Distribution, String> {
    let need = |name: &str, v: Option<f64>| v.ok_or_else(|| format!("{} needs `{name}`", d.distribution));
    let unused = |names: &[(&str, bool)]| match names.iter().find(|(_, given)| *given) {
        Some((name, _)) => Err(format!("`{name}` means nothing to a {} distribution", d.distribution)),
        None => Ok(()),
    };
    let (mean, std, min, max) = (d.mean, d.std, d.min, d.max);
    let choice = [("values", d.values.is_some()), ("weights", d.weights.is_some())];
    Ok(match d.distribution.as_str() {
        "normal" => {
            unused(&[("min", min.is_some()), ("max", max.is_some()), choice[0], choice[1]])?;
            Distribution::Normal { mean: need("mean", mean)?, std: need("std", std)? }
        }
        "uniform" => {
            unused(&[("mean", mean.is_some()), ("std", std.is_some()), choice[0], choice[1]])?;
            Distribution::Uniform { min: need("min", min)?, max: need("max", max)? }
        }
        "truncated_normal" => {
            unused(&choice)?;
            Distribution::TruncatedNormal {
                mean: need("mean", mean)?,
                std: need("std", std)?,
                min: need("min", min)?,
                max: need("max", max)?,
            }
        }
        "choice" => {
            unused(&[
                ("mean", mean.is_some()),
                ("std", std.is_some()),
                ("min", min.is_some()),
                ("max", max.is_some()),
            ])?;
            let values = d.values.clone().ok_or("choice needs `values`")?;
            let weights = d.weights.clone().unwrap_or_else(|| vec![1.0; values.len()]);
            Distribution::Choice { values, weights }
        }
        other => return Err(format!("unknown distribution `{other}`: normal, uniform, truncated_normal or choice")),
    })
}

fn one_line(text: String) -> String {
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}
