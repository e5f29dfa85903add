//! Per-cycle timing: wake-up latency (how late the loop woke after its deadline),
//! compute time (read + update + write), RX-to-TX latency, and the inter-arrival
//! time of periodic incoming messages. Kept as HDR histograms, which record
//! without allocating, so the statistics cost nothing on the loop's path.

use can_protocol::CanId;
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

/// count/min/avg/p50/p99/p99.9/max of one quantity (ns here; the holder's name gives the
/// unit where it is not).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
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
    /// From a command's receive timestamp to the telemetry sent in answer.
    pub rx_to_tx_ns: Percentiles,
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
    rx_to_tx: Histogram<u64>,
    overruns: u64,
    skipped_cycles: u64,
}

/// Histograms span 1 ns .. 100 s with 3 significant digits.
const HIST_MAX_NS: u64 = 100_000_000_000;

fn new_histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, HIST_MAX_NS, 3).expect("static histogram bounds are valid")
}

impl TimingStats {
    /// Empty statistics (allocates the histograms once).
    pub fn new() -> Self {
        TimingStats {
            wake: new_histogram(),
            compute: new_histogram(),
            rx_to_tx: new_histogram(),
            overruns: 0,
            skipped_cycles: 0,
        }
    }

    /// Add one RX-to-TX latency, ns.
    pub fn record_rx_to_tx(&mut self, ns: u64) {
        self.rx_to_tx.saturating_record(ns.max(1));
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
            rx_to_tx_ns: percentiles(&self.rx_to_tx),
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

/// Inter-arrival times of a fixed set of periodic messages, by CAN ID.
#[derive(Debug)]
pub struct ArrivalStats {
    tracks: Vec<ArrivalTrack>,
}

#[derive(Debug)]
struct ArrivalTrack {
    id: CanId,
    name: String,
    last_ns: Option<i64>,
    histogram: Histogram<u64>,
}

impl ArrivalStats {
    /// Track these messages (ID, name); allocates everything now.
    pub fn new(messages: &[(CanId, String)]) -> Self {
        let tracks = messages
            .iter()
            .map(|(id, name)| ArrivalTrack { id: *id, name: name.clone(), last_ns: None, histogram: new_histogram() })
            .collect();
        ArrivalStats { tracks }
    }

    /// A frame with this ID arrived at `at_ns` (any clock, the same for every call).
    pub fn record(&mut self, id: CanId, at_ns: i64) {
        // A handful of tracked messages: a linear scan beats any map.
        if let Some(track) = self.tracks.iter_mut().find(|t| t.id == id) {
            if let Some(last) = track.last_ns {
                track.histogram.saturating_record(u64::try_from(at_ns - last).unwrap_or(0).max(1));
            }
            track.last_ns = Some(at_ns);
        }
    }

    /// Percentiles per tracked message.
    pub fn summary(&self) -> Vec<(String, Percentiles)> {
        self.tracks.iter().map(|t| (t.name.clone(), percentiles(&t.histogram))).collect()
    }
}

/// Every histogram of a run, as recorded buckets `[highest equivalent value, count]`
/// in increasing value (the `histograms.json` of a run directory).
#[derive(Clone, Debug, Default, Serialize)]
pub struct HistogramDump {
    /// Wake-up latency, ns.
    pub wake_latency_ns: Vec<[u64; 2]>,
    /// Compute time, ns.
    pub compute_ns: Vec<[u64; 2]>,
    /// RX-to-TX latency, ns.
    pub rx_to_tx_ns: Vec<[u64; 2]>,
    /// Inter-arrival time per message, ns.
    pub inter_arrival_ns: std::collections::BTreeMap<String, Vec<[u64; 2]>>,
}

impl HistogramDump {
    /// Copy out the buckets (allocates: end of run only).
    pub fn new(stats: &TimingStats, arrivals: &ArrivalStats) -> Self {
        HistogramDump {
            wake_latency_ns: buckets(&stats.wake),
            compute_ns: buckets(&stats.compute),
            rx_to_tx_ns: buckets(&stats.rx_to_tx),
            inter_arrival_ns: arrivals.tracks.iter().map(|t| (t.name.clone(), buckets(&t.histogram))).collect(),
        }
    }
}

fn buckets(h: &Histogram<u64>) -> Vec<[u64; 2]> {
    // Sized once: the report's allocations do not grow with the run (see the no-alloc test).
    let mut out = Vec::with_capacity(h.iter_recorded().count());
    out.extend(h.iter_recorded().map(|v| [h.highest_equivalent(v.value_iterated_to()), v.count_at_value()]));
    out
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

    /// Frames every 10 ms with one 30 ms gap: nine 10 ms intervals and one 30 ms; other IDs
    /// are ignored, and the first arrival starts the clock without a sample.
    #[test]
    fn inter_arrival_times_are_measured_per_message() {
        let mut arrivals = ArrivalStats::new(&[(CanId::Standard(0x100), "CMD".into())]);
        let mut t = 0i64;
        for k in 0..11 {
            t += if k == 5 { 30_000_000 } else { 10_000_000 };
            arrivals.record(CanId::Standard(0x100), t);
            arrivals.record(CanId::Standard(0x101), t + 1);
        }
        let (name, p) = &arrivals.summary()[0];
        assert_eq!(name, "CMD");
        assert_eq!(p.count, 10);
        assert!((p.min as f64 - 1e7).abs() <= 1e4 && (p.max as f64 - 3e7).abs() <= 3e4, "{p:?}");
        let dump = HistogramDump::new(&TimingStats::new(), &arrivals);
        let buckets = &dump.inter_arrival_ns["CMD"];
        assert_eq!(buckets.iter().map(|b| b[1]).sum::<u64>(), 10);
        assert_eq!(buckets.len(), 2, "{buckets:?}");
        assert_eq!(buckets[0][1], 9);
        assert!(dump.wake_latency_ns.is_empty());
    }
}
