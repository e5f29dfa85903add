//! `report.json`'s figures from a run directory: the latency figures computed from
//! `histograms.json` (the same buckets the plots draw), checked against `summary.json`'s
//! counts, and cyclictest's beside the loop's.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

use crate::figures::{figures, ns_to_us, us_figures};
use crate::read::RunDir;
use crate::schema::{Comparison, CyclictestBrief, Figures, ReportSummary, ReportTiming};

/// The counters of a `rx` or `tx` record that the file holds, as `side.name`.
fn counters(side: &str, record: Option<&impl Serialize>) -> Vec<(String, serde_json::Value)> {
    match record.map(serde_json::to_value) {
        Some(Ok(serde_json::Value::Object(map))) => {
            map.into_iter().filter(|(_, v)| !v.is_null()).map(|(k, v)| (format!("{side}.{k}"), v)).collect()
        }
        _ => Vec::new(),
    }
}

pub(crate) fn summarize(dir: &Path, run: &RunDir) -> ReportSummary {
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
        stop_reason: s.stop_reason.clone(),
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
        bus_counters: counters("rx", s.rx.as_ref()).into_iter().chain(counters("tx", s.tx.as_ref())).collect(),
    }
}
