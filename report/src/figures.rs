//! Figures computed from recorded data: percentiles of bucket lists (the one definition of
//! a percentile's rank, shared with the cyclictest parser of `tvc-hil`), µs conversions and
//! the envelope-preserving decimation of plotted series.

use crate::schema::{Figures, FiguresUs, LatencyUs};

/// The rank (1-based) of the sample at quantile `q` of `count`: ⌈q·count⌉ in f64, at least
/// 1, exactly as hdrhistogram's `value_at_quantile` computes it, so the report's percentiles
/// are the loop's own (`summary.json`, the terminal summary).
pub fn quantile_rank(count: u64, q: f64) -> u64 {
    ((q * count as f64).ceil() as u64).max(1)
}

/// Figures of a bucket list: a percentile is the smallest bucket at which the cumulative
/// count reaches [`quantile_rank`].
pub fn figures(buckets: &[(u64, u64)]) -> Figures {
    // Saturating: a corrupt file's counts must not overflow into a panic.
    let count = buckets.iter().fold(0u64, |n, &(_, c)| n.saturating_add(c));
    if count == 0 {
        return Figures::default();
    }
    let quantile = |q: f64| {
        let target = quantile_rank(count, q);
        let mut cumulative = 0;
        buckets
            .iter()
            .find(|&&(_, c)| {
                cumulative = u64::saturating_add(cumulative, c);
                cumulative >= target
            })
            .map_or(0, |&(v, _)| v)
    };
    let nonzero = || buckets.iter().filter(|&&(_, c)| c > 0);
    Figures {
        count,
        min: nonzero().next().map_or(0, |&(v, _)| v),
        avg: buckets.iter().map(|&(v, c)| v as f64 * c as f64).sum::<f64>() / count as f64,
        p50: quantile(0.5),
        p99: quantile(0.99),
        p999: quantile(0.999),
        max: nonzero().next_back().map_or(0, |&(v, _)| v),
    }
}

/// ns figures in µs.
pub fn ns_to_us(f: &Figures) -> FiguresUs {
    FiguresUs {
        count: f.count,
        min: f.min as f64 / 1e3,
        avg: f.avg / 1e3,
        p50: f.p50 as f64 / 1e3,
        p99: f.p99 as f64 / 1e3,
        p999: f.p999 as f64 / 1e3,
        max: f.max as f64 / 1e3,
    }
}

/// Whole-µs figures as fractional ones.
pub fn us_figures(l: &LatencyUs) -> FiguresUs {
    FiguresUs {
        count: l.count,
        min: l.min as f64,
        avg: l.avg,
        p50: l.p50 as f64,
        p99: l.p99 as f64,
        p999: l.p999 as f64,
        max: l.max as f64,
    }
}

/// Keeps each bucket's smallest and largest value, in time order: the envelope survives,
/// a spike is not decimated away. Non-finite values are skipped.
#[derive(Debug)]
pub struct Decimator {
    bucket_rows: u64,
    in_bucket: u64,
    low: Option<(f64, f64)>,
    high: Option<(f64, f64)>,
    points: Vec<(f64, f64)>,
}

impl Decimator {
    /// A decimator keeping two points of every `bucket_rows` (at least 1).
    pub fn new(bucket_rows: u64) -> Self {
        Decimator { bucket_rows: bucket_rows.max(1), in_bucket: 0, low: None, high: None, points: Vec::new() }
    }

    /// The next row: value `v` at time `t`.
    pub fn push(&mut self, t: f64, v: f64) {
        if v.is_finite() && t.is_finite() {
            if self.low.is_none_or(|(_, lv)| v < lv) {
                self.low = Some((t, v));
            }
            if self.high.is_none_or(|(_, hv)| v > hv) {
                self.high = Some((t, v));
            }
        }
        self.in_bucket += 1;
        if self.in_bucket == self.bucket_rows {
            self.flush();
        }
    }

    fn flush(&mut self) {
        match (self.low.take(), self.high.take()) {
            (Some(a), Some(b)) if a == b => self.points.push(a),
            (Some(a), Some(b)) => {
                let (first, second) = if a.0 <= b.0 { (a, b) } else { (b, a) };
                self.points.extend([first, second]);
            }
            _ => {}
        }
        self.in_bucket = 0;
    }

    /// The points kept.
    pub fn finish(mut self) -> Vec<(f64, f64)> {
        self.flush();
        self.points
    }
}

/// `values` against `t`, decimated to each `bucket_rows` rows' min and max ([`Decimator`]).
pub fn decimate(t: &[f64], values: &[f64], bucket_rows: u64) -> Vec<(f64, f64)> {
    let mut d = Decimator::new(bucket_rows);
    for (&t, &v) in t.iter().zip(values) {
        d.push(t, v);
    }
    d.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_of_hand_made_buckets() {
        // 10 samples: 100 ns x4, 200 ns x5, 900 ns x1.
        let f = figures(&[(100, 4), (200, 5), (900, 1)]);
        assert_eq!(f.count, 10);
        // p50: ceil(5) = 5th sample -> 200; p99: ceil(9.9) = 10th -> 900.
        assert_eq!((f.min, f.p50, f.p99, f.p999, f.max), (100, 200, 900, 900, 900));
        assert!((f.avg - (400.0 + 1000.0 + 900.0) / 10.0).abs() < 1e-12);
        assert_eq!(figures(&[]), Figures::default());
    }

    #[test]
    fn decimation_keeps_the_envelope_in_time_order() {
        let mut d = Decimator::new(4);
        for (i, v) in [0.0, 5.0, -3.0, 1.0, 2.0, 2.0].iter().enumerate() {
            d.push(i as f64, *v);
        }
        // Bucket 1 (t 0..3): max 5 at t=1, min -3 at t=2. Bucket 2 (t 4,5): min = max = 2 at t=4.
        assert_eq!(d.finish(), vec![(1.0, 5.0), (2.0, -3.0), (4.0, 2.0)]);
    }
}
