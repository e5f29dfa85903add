//! Drawing a campaign's inputs: each input's uniform variate (Latin hypercube or plain
//! Monte-Carlo), its correlations through a Gaussian copula (normal scores mixed by the
//! Cholesky factor of the correlation matrix), then its distribution's inverse CDF.
//! Every number comes from ChaCha8 streams keyed by the campaign seed, so a plan is the same
//! on every machine.

use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A dispersion's distribution, its parameters checked ([`Distribution::check`]).
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Distribution {
    /// Normal with mean and standard deviation.
    Normal { mean: f64, std: f64 },
    /// Uniform on [min, max].
    Uniform { min: f64, max: f64 },
    /// Normal(mean, std) truncated to [min, max].
    TruncatedNormal { mean: f64, std: f64, min: f64, max: f64 },
    /// One of `values`, with probabilities proportional to `weights`.
    Choice { values: Vec<toml::Value>, weights: Vec<f64> },
}

/// A drawn value: a number, or one of a choice's values.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Drawn {
    Number(f64),
    Value(toml::Value),
}

impl Distribution {
    /// Refuse parameters that make no distribution.
    pub(crate) fn check(&self) -> Result<(), String> {
        let finite =
            |name: &str, v: f64| if v.is_finite() { Ok(()) } else { Err(format!("{name} must be finite, got {v}")) };
        match self {
            Distribution::Normal { mean, std } => {
                finite("mean", *mean)?;
                finite("std", *std)?;
                if *std <= 0.0 {
                    return Err(format!("std must be positive, got {std}"));
                }
            }
            Distribution::Uniform { min, max } => {
                finite("min", *min)?;
                finite("max", *max)?;
                if min >= max {
                    return Err(format!("min ({min}) must be below max ({max})"));
                }
            }
            Distribution::TruncatedNormal { mean, std, min, max } => {
                for (n, v) in [("mean", mean), ("std", std), ("min", min), ("max", max)] {
                    finite(n, *v)?;
                }
                if *std <= 0.0 {
                    return Err(format!("std must be positive, got {std}"));
                }
                if min >= max {
                    return Err(format!("min ({min}) must be below max ({max})"));
                }
                let mass = norm_cdf((max - mean) / std) - norm_cdf((min - mean) / std);
                if mass < 1e-12 {
                    return Err(format!("[{min}, {max}] holds no probability of normal({mean}, {std})"));
                }
            }
            Distribution::Choice { values, weights } => {
                if values.is_empty() {
                    return Err("values must not be empty".into());
                }
                if weights.len() != values.len() {
                    return Err(format!("{} weights for {} values", weights.len(), values.len()));
                }
                if weights.iter().any(|w| !w.is_finite() || *w < 0.0) || weights.iter().sum::<f64>() <= 0.0 {
                    return Err("weights must be finite, non-negative and not all zero".into());
                }
            }
        }
        Ok(())
    }

    /// The value at probability `u` in (0, 1): the inverse CDF.
    pub(crate) fn quantile(&self, u: f64) -> Drawn {
        match self {
            Distribution::Normal { mean, std } => Drawn::Number(mean + std * norm_quantile(u)),
            Distribution::Uniform { min, max } => Drawn::Number(min + (max - min) * u),
            Distribution::TruncatedNormal { mean, std, min, max } => {
                let (a, b) = (norm_cdf((min - mean) / std), norm_cdf((max - mean) / std));
                Drawn::Number((mean + std * norm_quantile(a + u * (b - a))).clamp(*min, *max))
            }
            Distribution::Choice { values, weights } => {
                let total: f64 = weights.iter().sum();
                let mut acc = 0.0;
                for (v, w) in values.iter().zip(weights) {
                    acc += w / total;
                    if u < acc {
                        return Drawn::Value(v.clone());
                    }
                }
                Drawn::Value(values[values.len() - 1].clone())
            }
        }
    }
}

/// The standard normal CDF.
pub(crate) fn norm_cdf(x: f64) -> f64 {
    0.5 * libm::erfc(-x / std::f64::consts::SQRT_2)
}

/// The standard normal quantile: Acklam's rational approximation (relative error 1.15e-9)
/// refined by one Halley step on the CDF, to near double precision.
pub(crate) fn norm_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.38357751867269e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] =
        [-5.447609879822406e1, 1.615858368580409e2, -1.556989798598866e2, 6.680131188771972e1, -1.328068155288572e1];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [7.784695709041462e-3, 3.224671290700398e-1, 2.445134137142996, 3.754408661907416];
    if p <= 0.0 {
        return f64::NEG_INFINITY;
    }
    if p >= 1.0 {
        return f64::INFINITY;
    }
    let low = 0.02425;
    let x = if p < low {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else if p <= 1.0 - low {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        let q = (-2.0 * (1.0 - p).ln()).sqrt();
        -(((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    let e = norm_cdf(x) - p;
    let u = e * (2.0 * std::f64::consts::PI).sqrt() * (x * x / 2.0).exp();
    x - u / (1.0 + x * u / 2.0)
}

/// How the unit hypercube is filled.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum Sampling {
    /// Latin hypercube: each input's N values one in each of N equal strata, the strata in
    /// an independent random order per input.
    Lhs,
    /// Independent uniforms; run i's from its own stream, so it does not depend on N.
    Mc,
}

fn stream(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// A uniform in the open interval (0, 1).
fn open_unit(rng: &mut impl Rng) -> f64 {
    loop {
        let u: f64 = rng.random();
        if u > 0.0 {
            return u;
        }
    }
}

/// `runs × inputs` uniforms in (0, 1), by `sampling`, from the campaign `seed`.
pub(crate) fn uniforms(sampling: Sampling, seed: u64, runs: usize, inputs: usize) -> Vec<Vec<f64>> {
    match sampling {
        Sampling::Mc => (0..runs)
            .map(|i| {
                let mut rng = stream(seed, i as u64);
                (0..inputs).map(|_| open_unit(&mut rng)).collect()
            })
            .collect(),
        Sampling::Lhs => {
            let mut u = vec![vec![0.0; inputs]; runs];
            for j in 0..inputs {
                // Input j's strata order and jitter from stream 2^32 + j: independent of the MC streams.
                let mut rng = stream(seed, (1 << 32) + j as u64);
                let mut strata: Vec<usize> = (0..runs).collect();
                for k in (1..runs).rev() {
                    let pick = rng.random_range(0..=k);
                    strata.swap(k, pick);
                }
                for (i, row) in u.iter_mut().enumerate() {
                    row[j] = (strata[i] as f64 + open_unit(&mut rng)) / runs as f64;
                }
            }
            u
        }
    }
}

/// The lower Cholesky factor of a symmetric matrix, or why it is none (not positive definite).
pub(crate) fn cholesky(m: &[Vec<f64>]) -> Result<Vec<Vec<f64>>, String> {
    let n = m.len();
    let mut l = vec![vec![0.0; n]; n];
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
            if i == j {
                let d = m[i][i] - s;
                if d <= 1e-12 {
                    return Err("the correlations make no valid correlation matrix (not positive definite)".into());
                }
                l[i][j] = d.sqrt();
            } else {
                l[i][j] = (m[i][j] - s) / l[j][j];
            }
        }
    }
    Ok(l)
}

/// Correlate a row of uniforms: normal scores z = Φ⁻¹(u), mixed as L·z, back through Φ.
pub(crate) fn correlate(row: &[f64], l: &[Vec<f64>]) -> Vec<f64> {
    let z: Vec<f64> = row.iter().map(|&u| norm_quantile(u)).collect();
    (0..row.len())
        .map(|i| norm_cdf((0..=i).map(|k| l[i][k] * z[k]).sum::<f64>()).clamp(f64::MIN_POSITIVE, 1.0 - f64::EPSILON))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_normal_quantile_inverts_the_cdf_and_matches_tables() {
        // Table values: z(0.975) = 1.959963984540054, z(0.999) = 3.090232306167814.
        assert!((norm_quantile(0.975) - 1.959963984540054).abs() < 1e-12);
        assert!((norm_quantile(0.999) - 3.090232306167814).abs() < 1e-12);
        assert!((norm_quantile(1e-10) + 6.361340902404056).abs() < 1e-9);
        for p in [1e-6, 0.01, 0.3, 0.5, 0.77, 0.99] {
            assert!((norm_cdf(norm_quantile(p)) - p).abs() < 1e-14 * p.max(1e-3) / 1e-3, "{p}");
        }
    }

    #[test]
    fn a_latin_hypercube_puts_one_value_in_each_stratum() {
        let u = uniforms(Sampling::Lhs, 7, 50, 3);
        for j in 0..3 {
            let mut strata: Vec<usize> = u.iter().map(|row| (row[j] * 50.0) as usize).collect();
            strata.sort_unstable();
            assert_eq!(strata, (0..50).collect::<Vec<_>>());
        }
        // Plain Monte-Carlo: run i's values do not depend on how many runs there are.
        assert_eq!(uniforms(Sampling::Mc, 7, 10, 2)[3], uniforms(Sampling::Mc, 7, 4, 2)[3]);
    }

    #[test]
    fn impossible_parameters_are_refused() {
        assert!(Distribution::Normal { mean: 1.0, std: 0.0 }.check().is_err());
        assert!(Distribution::Uniform { min: 2.0, max: 1.0 }.check().is_err());
        assert!(Distribution::TruncatedNormal { mean: 0.0, std: 1.0, min: 40.0, max: 41.0 }.check().is_err());
        assert!(Distribution::Choice { values: vec![1.into()], weights: vec![-1.0] }.check().is_err());
        let bad = vec![vec![1.0, 0.9, 0.9], vec![0.9, 1.0, -0.9], vec![0.9, -0.9, 1.0]];
        assert!(cholesky(&bad).is_err());
    }

    #[test]
    fn truncated_normal_quantiles_stay_in_bounds_and_match_the_closed_form() {
        let d = Distribution::TruncatedNormal { mean: 0.0, std: 1.0, min: -1.0, max: 2.0 };
        // The median of N(0,1) truncated to [-1, 2]: Φ⁻¹((Φ(-1) + Φ(2)) / 2).
        let (a, b) = (0.15865525393145707, 0.9772498680518208);
        let Drawn::Number(m) = d.quantile(0.5) else { panic!() };
        assert!((m - norm_quantile((a + b) / 2.0)).abs() < 1e-12);
        for u in [1e-9, 0.5, 1.0 - 1e-9] {
            let Drawn::Number(x) = d.quantile(u) else { panic!() };
            assert!((-1.0..=2.0).contains(&x));
        }
    }
}
