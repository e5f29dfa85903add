//! Per-cycle timing: wake-up latency (how late the loop woke after its deadline)
//! and compute time (read + update + write). Kept as HDR histograms, which record
//! without allocating, so the statistics cost nothing on the loop's path.

use hdrhistogram::Histogram;
use serde::Serialize;

/// Timing of one cycle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct CycleTiming {
    /// Cycle index.
    pub cycle: u64,
    /// Wake-up latency in ns (realtime clock only).
    pub wake_latency_ns: Option<u64>,
    /// Read + update + write time in ns.
    pub compute_ns: u64,
    /// The cycle ended after the next cycle's deadline.
    pub overrun: bool,
}

/// min/avg/p99/max of one quantity, in ns.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Percentiles {
    /// Samples.
    pub count: u64,
    /// Smallest.
    pub min: u64,
    /// Mean.
    pub avg: f64,
    /// Median.
    pub p50: u64,
    /// 99th percentile.
    pub p99: u64,
    /// 99.9th percentile.
    pub p999: u64,
    /// Largest.
    pub max: u64,
}

/// Whole-run timing figures.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct TimingSummary {
    /// Wake-up latency (empty for the stepped clock).
    pub wake_latency_ns: Percentiles,
    /// Compute time per cycle.
    pub compute_ns: Percentiles,
    /// Cycles that ended after the next deadline.
    pub overruns: u64,
    /// Deadlines skipped to catch up after overruns.
    pub skipped_cycles: u64,
}

/// Accumulates [`CycleTiming`]s.
#[derive(Debug)]
pub struct TimingStats {
    wake: Histogram<u64>,
    compute: Histogram<u64>,
    overruns: u64,
    skipped_cycles: u64,
}

/// Histograms span 1 ns .. 100 s with 3 significant digits.
const HIST_MAX_NS: u64 = 100_000_000_000;

impl TimingStats {
    /// Empty statistics (allocates the histograms once).
    pub fn new() -> Self {
        let hist = || Histogram::new_with_bounds(1, HIST_MAX_NS, 3).expect("static histogram bounds are valid");
        TimingStats { wake: hist(), compute: hist(), overruns: 0, skipped_cycles: 0 }
    }

    /// Add one cycle.
    pub fn record(&mut self, timing: &CycleTiming) {
        if let Some(wake) = timing.wake_latency_ns {
            self.wake.saturating_record(wake.max(1));
        }
        self.compute.saturating_record(timing.compute_ns.max(1));
        if timing.overrun {
            self.overruns += 1;
        }
    }

    /// Count deadlines dropped after an overrun.
    pub fn record_skipped(&mut self, cycles: u64) {
        self.skipped_cycles += cycles;
    }

    /// The figures so far.
    pub fn summary(&self) -> TimingSummary {
        TimingSummary {
            wake_latency_ns: percentiles(&self.wake),
            compute_ns: percentiles(&self.compute),
            overruns: self.overruns,
            skipped_cycles: self.skipped_cycles,
        }
    }
}

impl Default for TimingStats {
    fn default() -> Self {
        Self::new()
    }
}

fn percentiles(h: &Histogram<u64>) -> Percentiles {
    if h.is_empty() {
        return Percentiles::default();
    }
    Percentiles {
        count: h.len(),
        min: h.min(),
        avg: h.mean(),
        p50: h.value_at_quantile(0.5),
        p99: h.value_at_quantile(0.99),
        p999: h.value_at_quantile(0.999),
        max: h.max(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_of_known_samples() {
        let mut stats = TimingStats::new();
        for i in 1..=1000u64 {
            stats.record(&CycleTiming { cycle: i, wake_latency_ns: Some(i * 1000), compute_ns: 5000, overrun: i == 7 });
        }
        let s = stats.summary();
        assert_eq!(s.wake_latency_ns.count, 1000);
        assert_eq!(s.wake_latency_ns.min, 1000);
        // 3 significant digits: values are exact to 0.1%.
        assert!((s.wake_latency_ns.max as f64 - 1_000_000.0).abs() <= 1000.0);
        assert!((s.wake_latency_ns.p99 as f64 - 990_000.0).abs() <= 1000.0);
        assert!((s.wake_latency_ns.avg - 500_500.0).abs() <= 600.0);
        assert_eq!(s.overruns, 1);
        assert_eq!(s.compute_ns.min, 5000);
    }

    #[test]
    fn stepped_cycles_leave_wake_latency_empty() {
        let mut stats = TimingStats::new();
        stats.record(&CycleTiming { cycle: 0, wake_latency_ns: None, compute_ns: 10, overrun: false });
        assert_eq!(stats.summary().wake_latency_ns.count, 0);
    }
}
