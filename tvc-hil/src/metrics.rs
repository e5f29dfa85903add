//! `metrics.json`: the figures a campaign judges a run by (the tracking error, each
//! actuator's peak force and current, the time against a hard stop, overruns, and with a
//! vehicle its peak attitude error and rate), and the verdict on the campaign's criteria.
//! Only model figures: no wall-clock time, so a run re-run alone gives the same bytes.

use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

use bench::metrics::RunMetrics;
use bench::protocol::RxCounters;
use bench::system::Tracking;
use hil_core::RunReport;

/// A pass/fail criterion on a metric of `metrics.json` (dotted path): `max` and/or `min`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Criterion {
    pub(crate) metric: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(crate) max: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(crate) min: Option<f64>,
}

/// Every metric a criterion may name (dotted paths into `metrics.json`).
pub(crate) const METRIC_NAMES: &[&str] = &[
    "model_time_s",
    "tracking.pitch_rms_deg",
    "tracking.pitch_max_deg",
    "tracking.yaw_rms_deg",
    "tracking.yaw_max_deg",
    "tracking.rms_deg",
    "tracking.max_deg",
    "actuator.0.peak_force_n",
    "actuator.1.peak_force_n",
    "actuator.0.peak_current_a",
    "actuator.1.peak_current_a",
    "peak_force_n",
    "peak_current_a",
    "hard_stop_time_s",
    "overruns",
    "rx_errors",
    "vehicle.peak_attitude_error_deg",
    "vehicle.peak_rate_deg_s",
];

/// One criterion's verdict.
#[derive(Clone, Debug, Serialize)]
pub(crate) struct Verdict {
    #[serde(flatten)]
    pub(crate) criterion: Criterion,
    pub(crate) value: Option<f64>,
    pub(crate) passed: bool,
}

/// The figures of a finished run (before the verdict).
pub(crate) fn figures(report: &RunReport, t: &Tracking, rx: &RxCounters, period_s: f64, m: &RunMetrics) -> Value {
    let rx_errors = rx.bad_crc + rx.bad_counter + rx.bad_dlc + rx.unknown_id;
    let actuators: Vec<Value> =
        (0..2).map(|k| json!({ "peak_force_n": m.peak_force_n[k], "peak_current_a": m.peak_current_a[k] })).collect();
    json!({
        "cycles": report.cycles,
        "model_time_s": report.cycles as f64 * period_s,
        "stop_reason": report::schema::name_of(&report.stop_reason),
        "tracking": {
            "pitch_rms_deg": t.pitch_rms_deg,
            "pitch_max_deg": t.pitch_max_deg,
            "yaw_rms_deg": t.yaw_rms_deg,
            "yaw_max_deg": t.yaw_max_deg,
            "rms_deg": (t.pitch_rms_deg.powi(2) + t.yaw_rms_deg.powi(2)).sqrt(),
            "max_deg": t.pitch_max_deg.max(t.yaw_max_deg),
        },
        "actuator": actuators,
        "peak_force_n": m.peak_force_n[0].max(m.peak_force_n[1]),
        "peak_current_a": m.peak_current_a[0].max(m.peak_current_a[1]),
        "hard_stop_time_s": m.hard_stop_time_s,
        "overruns": report.timing.overruns,
        "rx_errors": rx_errors,
        "vehicle": m.peak_attitude_error_deg.map(|a| json!({
            "peak_attitude_error_deg": a,
            "peak_rate_deg_s": m.peak_rate_deg_s,
        })),
    })
}

/// The value at a dotted path (`actuator.0.peak_force_n`), when it is a number.
pub(crate) fn lookup(figures: &Value, path: &str) -> Option<f64> {
    let mut here = figures;
    for part in path.split('.') {
        here = match part.parse::<usize>() {
            Ok(i) => here.get(i)?,
            Err(_) => here.get(part)?,
        };
    }
    here.as_f64()
}

/// Judge `figures` by `criteria`: a criterion passes when its metric is a number within its
/// bounds (a metric the run does not have, e.g. a vehicle's on a test stand, fails it).
pub(crate) fn judge(figures: &Value, criteria: &[Criterion]) -> Vec<Verdict> {
    criteria
        .iter()
        .map(|c| {
            let value = lookup(figures, &c.metric);
            let passed = value.is_some_and(|v| c.max.is_none_or(|max| v <= max) && c.min.is_none_or(|min| v >= min));
            Verdict { criterion: c.clone(), value, passed }
        })
        .collect()
}

/// Check that every criterion names a known metric and has a finite bound.
pub(crate) fn check_criteria(criteria: &[Criterion]) -> Result<(), String> {
    for (i, c) in criteria.iter().enumerate() {
        if !METRIC_NAMES.contains(&c.metric.as_str()) {
            return Err(format!("criterion[{i}]: unknown metric `{}`; known: {}", c.metric, METRIC_NAMES.join(", ")));
        }
        if c.max.is_none() && c.min.is_none() {
            return Err(format!("criterion[{i}] ({}): needs `max` or `min`", c.metric));
        }
        if [c.max, c.min].into_iter().flatten().any(|b| !b.is_finite()) {
            return Err(format!("criterion[{i}] ({}): bounds must be finite", c.metric));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_listed_metric_is_found_in_the_figures() {
        let figures = json!({
            "model_time_s": 1.0,
            "tracking": { "pitch_rms_deg": 0.1, "pitch_max_deg": 0.2, "yaw_rms_deg": 0.1, "yaw_max_deg": 0.3,
                          "rms_deg": 0.14, "max_deg": 0.3 },
            "actuator": [{ "peak_force_n": 5.0, "peak_current_a": 1.0 }, { "peak_force_n": 7.0, "peak_current_a": 2.0 }],
            "peak_force_n": 7.0, "peak_current_a": 2.0, "hard_stop_time_s": 0.0, "overruns": 0, "rx_errors": 0,
            "vehicle": { "peak_attitude_error_deg": 1.0, "peak_rate_deg_s": 2.0 },
        });
        for name in METRIC_NAMES {
            assert!(lookup(&figures, name).is_some(), "{name}");
        }
        assert_eq!(lookup(&figures, "actuator.1.peak_force_n"), Some(7.0));
        let c = |metric: &str, max: Option<f64>, min: Option<f64>| Criterion { metric: metric.into(), max, min };
        let v = judge(
            &figures,
            &[c("peak_force_n", Some(7.0), None), c("overruns", None, Some(1.0)), c("nope", Some(1.0), None)],
        );
        assert_eq!(v.iter().map(|v| v.passed).collect::<Vec<_>>(), [true, false, false]);
        assert!(check_criteria(&[c("nope", Some(1.0), None)]).unwrap_err().contains("unknown metric"));
        assert!(check_criteria(&[c("overruns", None, None)]).unwrap_err().contains("max"));
    }
}
