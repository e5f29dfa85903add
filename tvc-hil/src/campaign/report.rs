//! `tvc-hil campaign report DIR`: `report.html` (self-contained: tables and inline SVG
//! histograms, no scripts) and `report.json` of a campaign: the pass rate with its Wilson
//! interval, each metric's percentiles and histogram, the rank correlation (Spearman) of each
//! metric with each numeric input, and the worst runs of each criterion with the command that
//! re-runs each alone.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde_json::{json, Value};

use super::table::{status, write_table, Status};
use crate::error::AppError;
use crate::metrics::{lookup, METRIC_NAMES};

/// z of a two-sided 95 % interval.
const Z95: f64 = 1.959_963_984_540_054;

/// The Wilson score interval of `k` successes in `n` trials at `z`.
pub(crate) fn wilson(k: u64, n: u64, z: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (n, p) = (n as f64, k as f64 / n as f64);
    let centre = (p + z * z / (2.0 * n)) / (1.0 + z * z / n);
    let half = z / (1.0 + z * z / n) * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// Ranks 1..=n, ties given their average rank.
fn ranks(x: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..x.len()).collect();
    order.sort_by(|&a, &b| x[a].total_cmp(&x[b]));
    let mut r = vec![0.0; x.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && x[order[j + 1]] == x[order[i]] {
            j += 1;
        }
        for &k in &order[i..=j] {
            r[k] = (i + j) as f64 / 2.0 + 1.0;
        }
        i = j + 1;
    }
    r
}

/// Spearman's rank correlation (Pearson's of the ranks); `None` when either is constant.
pub(crate) fn spearman(x: &[f64], y: &[f64]) -> Option<f64> {
    let (rx, ry) = (ranks(x), ranks(y));
    let n = rx.len() as f64;
    let (mx, my) = (rx.iter().sum::<f64>() / n, ry.iter().sum::<f64>() / n);
    let cov: f64 = rx.iter().zip(&ry).map(|(a, b)| (a - mx) * (b - my)).sum();
    let (vx, vy): (f64, f64) = (rx.iter().map(|a| (a - mx).powi(2)).sum(), ry.iter().map(|b| (b - my).powi(2)).sum());
    (vx > 0.0 && vy > 0.0).then(|| cov / (vx * vy).sqrt())
}

/// The q-quantile of sorted `v` (linear between order statistics).
fn quantile(v: &[f64], q: f64) -> f64 {
    let h = (v.len() - 1) as f64 * q;
    let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
    v[lo] + (h - lo as f64) * (v[hi] - v[lo])
}

fn histogram_svg(v: &[f64]) -> String {
    let (min, max) = (v[0], v[v.len() - 1]);
    let bins = 20;
    let mut counts = vec![0usize; bins];
    for &x in v {
        let b = if max > min { (((x - min) / (max - min)) * bins as f64) as usize } else { 0 };
        counts[b.min(bins - 1)] += 1;
    }
    let top = *counts.iter().max().unwrap_or(&1) as f64;
    let mut svg = String::from(r#"<svg xmlns="http://www.w3.org/2000/svg" width="220" height="60">"#);
    for (i, c) in counts.iter().enumerate() {
        let h = 56.0 * *c as f64 / top;
        let _ = write!(svg, r#"<rect x="{}" y="{:.1}" width="10" height="{h:.1}" fill="green"/>"#, i * 11, 58.0 - h);
    }
    svg + "</svg>"
}

fn esc(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// Write DIR/report.html and DIR/report.json; returns their paths.
pub(crate) fn write_report(dir: &Path) -> Result<(PathBuf, PathBuf), AppError> {
    let manifest = super::pool::open(dir)?;
    let [passed, failed, errors, pending] = write_table(dir, &manifest)?;
    let runs: Vec<(u64, Value)> = manifest
        .runs
        .iter()
        .filter_map(|r| match status(dir, r.index) {
            Status::Passed(m) | Status::Failed(m) => Some((r.index, m)),
            _ => None,
        })
        .collect();
    let complete = runs.len() as u64;
    let (lo, hi) = wilson(passed as u64, complete, Z95);
    let line = |index: u64| manifest.runs.iter().find(|r| r.index == index).expect("a run of the manifest");
    let input_value = |index: u64, key: &str| line(index).set.get(key).and_then(Value::as_f64);
    let mut metrics = Vec::new();
    let mut html_metrics = String::new();
    for name in METRIC_NAMES {
        let pairs: Vec<(u64, f64)> =
            runs.iter().filter_map(|(i, m)| lookup(&m["figures"], name).map(|v| (*i, v))).collect();
        if pairs.is_empty() {
            continue;
        }
        let mut v: Vec<f64> = pairs.iter().map(|p| p.1).collect();
        v.sort_by(f64::total_cmp);
        let pct = [0.0, 0.05, 0.5, 0.95, 1.0].map(|q| quantile(&v, q));
        let mut correlations = serde_json::Map::new();
        for key in &manifest.header.inputs {
            let xy: Vec<(f64, f64)> = pairs.iter().filter_map(|(i, y)| input_value(*i, key).map(|x| (x, *y))).collect();
            let (x, y): (Vec<f64>, Vec<f64>) = xy.into_iter().unzip();
            if let Some(rho) = (x.len() > 2).then(|| spearman(&x, &y)).flatten() {
                correlations.insert(key.clone(), json!(rho));
            }
        }
        let strongest = correlations
            .iter()
            .max_by(|a, b| a.1.as_f64().unwrap_or(0.0).abs().total_cmp(&b.1.as_f64().unwrap_or(0.0).abs()))
            .map_or("-".to_string(), |(k, r)| format!("{} ({:.2})", esc(k), r.as_f64().unwrap_or(0.0)));
        let _ = write!(
            html_metrics,
            "<tr><td>{}</td><td>{}</td><td>{:.4e}</td><td>{:.4e}</td><td>{:.4e}</td><td>{:.4e}</td><td>{:.4e}</td><td>{strongest}</td><td>{}</td></tr>",
            esc(name), v.len(), pct[0], pct[1], pct[2], pct[3], pct[4], histogram_svg(&v)
        );
        metrics.push(json!({
            "metric": name, "runs": v.len(), "min": pct[0], "p5": pct[1], "p50": pct[2], "p95": pct[3], "max": pct[4],
            "spearman": correlations,
        }));
    }
    let manifest_path = dir.join(super::MANIFEST);
    let mut worst = Vec::new();
    let mut html_worst = String::new();
    for c in &manifest.header.criteria {
        // How far past its bound each run is (positive: failed by that much).
        let mut excess: Vec<(u64, f64, f64)> = runs
            .iter()
            .filter_map(|(i, m)| lookup(&m["figures"], &c.metric).map(|v| (*i, v)))
            .map(|(i, v)| {
                (i, v, c.max.map_or(f64::NEG_INFINITY, |b| v - b).max(c.min.map_or(f64::NEG_INFINITY, |b| b - v)))
            })
            .collect();
        excess.sort_by(|a, b| b.2.total_cmp(&a.2).then(a.0.cmp(&b.0)));
        for &(index, value, by) in excess.iter().take(5) {
            let command =
                format!("tvc-hil run --manifest {} --index {index} --out rerun-{index}", manifest_path.display());
            let _ = write!(
                html_worst,
                "<tr><td>{}</td><td>{index}</td><td>{value:.6e}</td><td>{by:+.3e}</td><td><code>{}</code></td></tr>",
                esc(&c.metric),
                esc(&command)
            );
            worst.push(json!({ "metric": c.metric, "index": index, "value": value, "excess": by, "command": command }));
        }
    }
    let summary = json!({
        "runs": manifest.runs.len(), "complete": complete, "passed": passed, "failed": failed, "errors": errors,
        "pending": pending, "pass_rate": if complete > 0 { passed as f64 / complete as f64 } else { 0.0 },
        "pass_rate_wilson95": [lo, hi], "metrics": metrics, "worst": worst,
        "seed": manifest.header.seed, "inputs": manifest.header.inputs,
    });
    let json_path = dir.join("report.json");
    let html_path = dir.join("report.html");
    let text = serde_json::to_string_pretty(&summary).map_err(|e| AppError::Output(e.to_string()))? + "\n";
    std::fs::write(&json_path, text).map_err(|e| AppError::Output(format!("{}: {e}", json_path.display())))?;
    let html = format!(
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>Campaign {dir}</title><style>body{{font-family:sans-serif}}\
         table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:2px 6px;font-size:13px}}</style></head><body>\
         <h1>Campaign {dir}</h1><p>{n} runs (seed {seed}): {passed} passed, {failed} failed their criteria, {errors} could \
         not run, {pending} pending. Pass rate {rate:.3} of {complete} complete runs, 95 % Wilson interval [{lo:.3}, {hi:.3}].</p>\
         <h2>Metrics</h2><table><tr><th>metric</th><th>runs</th><th>min</th><th>p5</th><th>p50</th><th>p95</th><th>max</th>\
         <th>most correlated input (Spearman)</th><th>histogram</th></tr>{html_metrics}</table>\
         <h2>Worst runs per criterion</h2><table><tr><th>criterion</th><th>run</th><th>value</th><th>past the bound by</th>\
         <th>re-run alone</th></tr>{html_worst}</table><p>Every run's inputs and metrics: campaign.csv.</p></body></html>\n",
        dir = esc(&dir.display().to_string()),
        n = manifest.runs.len(),
        seed = manifest.header.seed,
        rate = summary["pass_rate"].as_f64().unwrap_or(0.0),
    );
    std::fs::write(&html_path, html).map_err(|e| AppError::Output(format!("{}: {e}", html_path.display())))?;
    Ok((html_path, json_path))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wilson_interval_matches_published_values() {
        // Newcombe (1998), table I: 0/10 -> [0, 0.2775]; 81/263 -> [0.2553, 0.3662].
        let (lo, hi) = wilson(0, 10, Z95);
        assert!(lo == 0.0 && (hi - 0.2775).abs() < 5e-5, "{hi}");
        let (lo, hi) = wilson(81, 263, Z95);
        assert!((lo - 0.2553).abs() < 5e-5 && (hi - 0.3662).abs() < 5e-5, "{lo} {hi}");
    }

    #[test]
    fn spearman_follows_its_closed_form() {
        // No ties: 1 - 6 sum(d^2) / (n (n^2 - 1)); d = [1, -1, 1, -1, 0] gives 0.8.
        let r = spearman(&[1.0, 2.0, 3.0, 4.0, 5.0], &[2.0, 1.0, 4.0, 3.0, 5.0]).unwrap();
        assert!((r - 0.8).abs() < 1e-12);
        let x = [0.1, 0.5, 0.2, 0.9];
        assert!((spearman(&x, &x.map(|v: f64| v.powi(3))).unwrap() - 1.0).abs() < 1e-12);
        assert!((spearman(&x, &x.map(|v: f64| -v)).unwrap() + 1.0).abs() < 1e-12);
        assert_eq!(spearman(&x, &[1.0; 4]), None);
        assert_eq!(ranks(&[3.0, 1.0, 3.0]), vec![2.5, 1.0, 2.5]);
    }
}
