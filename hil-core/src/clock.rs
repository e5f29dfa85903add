//! Pacing of the loop. `realtime` sleeps to absolute deadlines on CLOCK_MONOTONIC
//! (`clock_nanosleep` with TIMER_ABSTIME, so the period never drifts with the
//! work done); `stepped` advances one period per SYNC frame from the peer; `batch` runs
//! cycle after cycle as fast as the CPU allows, its peer played in-process
//! ([`crate::CyclePeer`]), for Monte-Carlo campaigns.

use std::time::Duration;

/// How the loop is paced.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ClockMode {
    /// One cycle per period of wall-clock time.
    Realtime,
    /// One cycle per SYNC frame; stop when none arrives within `sync_timeout`.
    Stepped {
        /// Longest wait for the next SYNC before the run ends.
        sync_timeout: Duration,
    },
    /// No pacing: each cycle starts when the previous one ends, after the in-process peer
    /// ([`crate::CyclePeer`]) has put its frames on the bus; the run ends when a cycle
    /// finds no SYNC.
    Batch,
}

/// Which clock paces the loop: what a configuration or a command line chooses; with its
/// settings it becomes the [`ClockMode`] the runner paces by.
#[derive(Clone, Copy, Debug, serde::Deserialize, serde::Serialize, PartialEq, Eq, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum ClockKind {
    /// Absolute deadlines on the monotonic clock.
    Realtime,
    /// One period per SYNC frame.
    Stepped,
    /// As fast as the CPU allows, the flight computer played in-process (loopback only).
    Batch,
}

impl ClockKind {
    /// Every clock, by the name the configuration and the command line use.
    pub const NAMES: [(&'static str, ClockKind); 3] =
        [("realtime", ClockKind::Realtime), ("stepped", ClockKind::Stepped), ("batch", ClockKind::Batch)];

    /// The pacing this clock gives: the stepped clock ends a run after `sync_timeout`
    /// without a SYNC.
    pub fn mode(self, sync_timeout: Duration) -> ClockMode {
        match self {
            ClockKind::Realtime => ClockMode::Realtime,
            ClockKind::Stepped => ClockMode::Stepped { sync_timeout },
            ClockKind::Batch => ClockMode::Batch,
        }
    }

    /// The clock's name.
    pub fn name(self) -> &'static str {
        match self {
            ClockKind::Realtime => "realtime",
            ClockKind::Stepped => "stepped",
            ClockKind::Batch => "batch",
        }
    }
}

impl std::str::FromStr for ClockKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::NAMES.iter().find(|(name, _)| *name == s).map(|(_, c)| *c).ok_or_else(|| format!("unknown clock `{s}`"))
    }
}

/// Nanoseconds of the given clock (CLOCK_MONOTONIC, CLOCK_REALTIME...).
pub fn clock_ns(clock: libc::clockid_t) -> i64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: valid pointer to a timespec; clock ids used here always exist on Linux.
    unsafe { libc::clock_gettime(clock, &mut ts) };
    ts.tv_sec * 1_000_000_000 + ts.tv_nsec
}

/// CLOCK_MONOTONIC now, in nanoseconds.
pub fn monotonic_ns() -> i64 {
    clock_ns(libc::CLOCK_MONOTONIC)
}

/// Ask the kernel to wake this thread on time: a normal (SCHED_OTHER) thread gets 50 µs of
/// timer slack by default, which would add up to 50 µs to every wake-up. Returns whether the
/// kernel took it.
pub fn minimise_timer_slack() -> bool {
    // SAFETY: PR_SET_TIMERSLACK takes a plain integer and affects only the calling thread.
    unsafe {
        libc::prctl(
            libc::PR_SET_TIMERSLACK,
            1 as libc::c_ulong,
            0 as libc::c_ulong,
            0 as libc::c_ulong,
            0 as libc::c_ulong,
        ) == 0
    }
}

/// Sleep until CLOCK_MONOTONIC reaches `deadline_ns` (absolute), resuming after signals.
pub fn sleep_until_ns(deadline_ns: i64) {
    let ts = libc::timespec {
        tv_sec: deadline_ns.div_euclid(1_000_000_000),
        tv_nsec: deadline_ns.rem_euclid(1_000_000_000),
    };
    loop {
        // SAFETY: valid timespec; a null remainder is allowed with TIMER_ABSTIME.
        let rc =
            unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, std::ptr::null_mut()) };
        if rc != libc::EINTR {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sleep_until_never_returns_before_the_deadline() {
        for _ in 0..20 {
            let deadline = monotonic_ns() + 200_000;
            sleep_until_ns(deadline);
            assert!(monotonic_ns() >= deadline);
        }
    }

    #[test]
    fn a_deadline_in_the_past_returns_at_once() {
        let before = monotonic_ns();
        sleep_until_ns(before - 1_000_000_000);
        // Not a timing assertion on speed: only that it did not sleep a second.
        assert!(monotonic_ns() - before < 1_000_000_000);
    }
}
