//! The limits of a run's timing (period, duration, cycles, SYNC timeout) that the
//! configuration's check and the command line share.

/// The shortest loop period, s (10 µs). One cycle's read–update–write on one core cannot be
/// much shorter than a few µs: the lightest shipped chain (`configs/callisto.toml`, 10
/// substeps) computes for 2.2 µs at best and 2.9 µs on average per cycle, before any wake-up
/// latency (docs/performance.md, "Real-time runs at 1 kHz"). A shorter period is a typo
/// (`1e-300` for `1e-3`), not a bench: its run could never end.
pub const MIN_PERIOD_S: f64 = 1e-5;
/// The longest loop period, s.
pub const MAX_PERIOD_S: f64 = 1.0;
/// The longest run, s of model time (about 116 days; `loop.duration_s` and `--duration`).
pub const MAX_DURATION_S: f64 = 1e7;
/// The most cycles a run may have: the cycle counter is a u64, but model time is computed
/// as `cycle · period` in f64, where every cycle number is exact only up to 2⁵³.
pub const MAX_CYCLES: u64 = 1 << 53;
/// The longest stepped-clock SYNC timeout, s (`loop.sync_timeout_s`, `--sync-timeout`).
pub const MAX_SYNC_TIMEOUT_S: f64 = 1e4;

/// The cycles of a run of `duration_s` at `period_s`: None for 0 (until stopped), else at
/// least one; or why the pair cannot run (a duration outside 0..=[`MAX_DURATION_S`], or more
/// cycles than the counters hold, [`MAX_CYCLES`]). Shared by the configuration's check and
/// `tvc-hil run --duration`.
pub fn run_cycles(duration_s: f64, period_s: f64) -> Result<Option<u64>, String> {
    if !(duration_s.is_finite() && duration_s >= 0.0) {
        return Err(format!("must be a number of seconds >= 0, got {duration_s}"));
    }
    if duration_s > MAX_DURATION_S {
        return Err(format!("{duration_s} s is longer than the longest run, {MAX_DURATION_S} s"));
    }
    if duration_s == 0.0 {
        return Ok(None);
    }
    let cycles = (duration_s / period_s).round().max(1.0);
    if !(cycles.is_finite() && cycles <= MAX_CYCLES as f64) {
        return Err(format!(
            "{duration_s} s at a period of {period_s} s is {cycles:e} cycles, more than the run's counters hold \
             ({MAX_CYCLES})"
        ));
    }
    Ok(Some(cycles as u64))
}
