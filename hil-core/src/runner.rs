//! The cycle, in one place: read → update → write, paced by the clock.
//!
//! Order within a cycle, and why:
//! 1. **read** — every frame waiting on the bus goes to [`BenchSystem::on_frame`]
//!    in arrival order (stepped clock: up to and including the SYNC that triggers
//!    the cycle, so a command sent before SYNC k acts in cycle k);
//! 2. **update** — the system advances its models by exactly one period;
//! 3. **write** — the frames the system queued are sent, then the cycle's signals
//!    and timing are pushed to the log ring.
//!
//! Overruns (realtime clock): a cycle that ends after the next deadline is
//! counted and its cause kept (late wake-up or compute); missed deadlines are
//! skipped (not run in a burst) and counted, and model time advances by one
//! period per executed cycle. The [`OverrunPolicy`] decides whether the run goes
//! on (`skip`), stops at the first overrun (`halt`) or after N of them (`allow N`).
//!
//! An interface deleted and re-created during a run (a USB adapter replugged) costs the bus
//! its socket; the backend gets a new one off the loop's thread and the loop swaps it in at a
//! cycle boundary ([`Bus::swap_in_reopened`]), counted in [`BusCounters::bus_reopened`]. The
//! stepped clock loses no cycle to it: it waits for the next SYNC, which arrives on the new
//! socket.
//!
//! Measured per run, without allocating on the loop's path: wake-up latency,
//! compute time, RX-to-TX latency (kernel receive timestamp of a command to the
//! telemetry sent in answer) and the inter-arrival time of each periodic message.

use std::fmt;
use std::str::FromStr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use can_protocol::CanId;
use serde::Serialize;

use crate::bus::{realtime_now_ns, Bus, BusError, RxFrame, TxQueue};
use crate::clock::{minimise_timer_slack, monotonic_ns, sleep_until_ns, ClockMode};
use crate::log::{LogProducer, LogRecord, MAX_SIGNALS};
use crate::timing::{ArrivalStats, CycleTiming, HistogramDump, Percentiles, TimingStats, TimingSummary};

/// What a received frame meant to the system.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameKind {
    /// A valid SYNC: the stepped clock's trigger.
    Sync,
    /// A valid command: the telemetry sent at the end of this cycle answers it
    /// (its receive time starts the RX-to-TX latency).
    Command,
    /// Anything else (frames the system counted and ignored).
    Other,
}

/// What the realtime loop does when a cycle ends after the next deadline.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum OverrunPolicy {
    /// Drop the missed deadlines, count them, go on.
    #[default]
    Skip,
    /// Stop the run at the first overrun.
    Halt,
    /// Like `Skip` for the first N overruns; the next one stops the run.
    Allow(u64),
}

impl fmt::Display for OverrunPolicy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            OverrunPolicy::Skip => write!(f, "skip"),
            OverrunPolicy::Halt => write!(f, "halt"),
            OverrunPolicy::Allow(n) => write!(f, "allow {n}"),
        }
    }
}

impl FromStr for OverrunPolicy {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        let words: Vec<&str> = text.split_whitespace().collect();
        match words.as_slice() {
            ["skip"] => Ok(OverrunPolicy::Skip),
            ["halt"] => Ok(OverrunPolicy::Halt),
            ["allow", n] => n
                .parse()
                .map(OverrunPolicy::Allow)
                .map_err(|_| format!("\"allow N\" needs a whole number of overruns, got \"{n}\"")),
            _ => Err(format!("expected \"skip\", \"halt\" or \"allow N\", got \"{text}\"")),
        }
    }
}

impl Serialize for OverrunPolicy {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// Why the last overrun happened: the cycle woke too late, or its work took too long.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum OverrunCause {
    /// The wake-up latency was the larger share of the period.
    LateWakeup,
    /// The compute time was the larger share.
    Compute,
}

/// The loop's own state, given to the system each cycle so it can put it on the bus.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LoopStatus {
    /// Overruns so far.
    pub overruns: u64,
    /// Cause of the last overrun.
    pub last_overrun_cause: Option<OverrunCause>,
    /// Compute time of the previous cycle, ns.
    pub last_compute_ns: u64,
    /// Wake-up latency of this cycle, ns (0 for the stepped clock).
    pub wake_latency_ns: u64,
}

/// The application run by the loop (the vehicle and its actuators, wired to the bus).
pub trait BenchSystem {
    /// Read phase: one received frame. Must accept any frame without panicking.
    fn on_frame(&mut self, rx: &RxFrame) -> FrameKind;
    /// Update phase: advance the models by one period.
    fn update(&mut self, cycle: u64);
    /// Write phase: queue this cycle's telemetry; `status` is the loop's own state.
    fn write(&mut self, cycle: u64, status: &LoopStatus, tx: &mut TxQueue);
    /// Names of the values [`BenchSystem::signals`] writes (at most [`MAX_SIGNALS`]).
    fn signal_names(&self) -> Vec<String>;
    /// The cycle's logged signals, in the order of [`BenchSystem::signal_names`].
    fn signals(&self, out: &mut [f64]);
}

/// The peer of a batch run, played on the loop's own thread: before each cycle it puts the
/// cycle's frames on its end of the bus (its commands, then the SYNC that triggers the
/// cycle), after it it takes what the system sent. The frames the system reads are then the
/// same, in the same order, as under the stepped clock with the same peer on its own thread.
pub trait CyclePeer {
    /// Put cycle `cycle`'s frames on the bus.
    fn before_cycle(&mut self, cycle: u64);
    /// Take what the system sent in cycle `cycle`.
    fn after_cycle(&mut self, cycle: u64);
}

/// A batch peer that sends nothing (a run of it ends at its first cycle, without a SYNC).
#[derive(Clone, Copy, Debug, Default)]
pub struct NoPeer;

impl CyclePeer for NoPeer {
    fn before_cycle(&mut self, _cycle: u64) {}
    fn after_cycle(&mut self, _cycle: u64) {}
}

/// When a run ends.
#[derive(Clone, Copy, Debug, Default)]
pub struct RunLimits {
    /// Stop after this many cycles.
    pub max_cycles: Option<u64>,
    /// Stop when this flag becomes true (e.g. set by SIGINT).
    pub stop: Option<&'static AtomicBool>,
}

/// Why a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// The requested number of cycles ran.
    Duration,
    /// Stepped clock: no SYNC within the timeout (batch clock: no SYNC from the peer).
    SyncTimeout,
    /// The stop flag was raised (signal).
    Signal,
    /// The loopback peer went away.
    PeerClosed,
    /// An overrun that the overrun policy does not allow.
    Overrun,
}

/// Bus-level counters of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct BusCounters {
    /// Frames received and handed to the system.
    pub rx_frames: u64,
    /// Frames the backend discarded (remote, error, malformed).
    pub rx_discarded: u64,
    /// Receive errors (e.g. interface down).
    pub rx_errors: u64,
    /// Frames sent.
    pub tx_frames: u64,
    /// Frames not sent because the transmit queue was full.
    pub tx_queue_full: u64,
    /// Other send errors (interface down...).
    pub tx_errors: u64,
    /// Frames the system queued beyond the per-cycle capacity.
    pub tx_overflow: u64,
    /// The controller's error frames, bus-off among them.
    pub controller: crate::bus::ErrorFrameCounts,
    /// Frames the kernel dropped before the loop read them (receive queue full).
    pub rx_kernel_drops: u64,
    /// Times the loop took a socket reopened on its interface after the interface was deleted
    /// and re-created ([`Bus::swap_in_reopened`]).
    pub bus_reopened: u64,
}

/// What a run did.
#[derive(Clone, Debug, Serialize)]
pub struct RunReport {
    /// Cycles executed.
    pub cycles: u64,
    /// Why it ended.
    pub stop_reason: StopReason,
    /// Timing figures.
    pub timing: TimingSummary,
    /// The overrun policy in force.
    pub overrun_policy: OverrunPolicy,
    /// Cause of the last overrun.
    pub last_overrun_cause: Option<OverrunCause>,
    /// Inter-arrival time of each periodic incoming message, by name.
    pub inter_arrival_ns: Vec<(String, Percentiles)>,
    /// Every histogram, bucket by bucket.
    pub histograms: HistogramDump,
    /// Bus counters.
    pub bus: BusCounters,
    /// Log records dropped because the ring was full.
    pub log_dropped: u64,
}

/// How a [`Runner`] runs, beyond its bus and clock.
#[derive(Clone, Debug, Default)]
pub struct RunnerOptions {
    /// What an overrun does (realtime clock).
    pub overrun_policy: OverrunPolicy,
    /// Spin this long before each deadline instead of sleeping (realtime clock).
    pub busy_wait: Duration,
    /// Periodic incoming messages whose inter-arrival time is measured: (ID, name).
    pub periodic_rx: Vec<(CanId, String)>,
    /// Log the signals every this many cycles (0 and 1: every cycle).
    pub signal_decimation: u32,
    /// Set to the number of cycles done, for a progress display on another thread.
    pub progress: Option<Arc<AtomicU64>>,
}

/// Most frames read in one realtime cycle; the rest wait for the next cycle, so a
/// flooding peer cannot stretch a cycle without bound.
pub const MAX_RX_PER_CYCLE: usize = 256;
/// Most frames the system may queue per cycle.
pub const MAX_TX_PER_CYCLE: usize = 64;

/// Owns the bus and the clock and runs the cycle.
#[derive(Debug)]
pub struct Runner<B: Bus> {
    bus: B,
    clock: ClockMode,
    period_ns: i64,
    log: Option<LogProducer>,
    tx: TxQueue,
    stats: TimingStats,
    arrivals: ArrivalStats,
    counters: BusCounters,
    signal_buf: [f64; MAX_SIGNALS],
    options: RunnerOptions,
    busy_wait_ns: i64,
    status: LoopStatus,
    /// Receive time (CLOCK_REALTIME ns) of the newest command not yet answered.
    unanswered_command_ns: Option<i64>,
}

impl<B: Bus> Runner<B> {
    /// A runner with the given bus, clock and period; `log` receives the records.
    pub fn new(bus: B, clock: ClockMode, period: Duration, log: Option<LogProducer>) -> Self {
        Self::with_options(bus, clock, period, log, RunnerOptions::default())
    }

    /// A runner with explicit [`RunnerOptions`].
    pub fn with_options(
        bus: B,
        clock: ClockMode,
        period: Duration,
        log: Option<LogProducer>,
        options: RunnerOptions,
    ) -> Self {
        Runner {
            bus,
            clock,
            period_ns: i64::try_from(period.as_nanos()).unwrap_or(i64::MAX).max(1),
            log,
            tx: TxQueue::with_capacity(MAX_TX_PER_CYCLE),
            stats: TimingStats::new(),
            arrivals: ArrivalStats::new(&options.periodic_rx),
            counters: BusCounters::default(),
            signal_buf: [0.0; MAX_SIGNALS],
            busy_wait_ns: i64::try_from(options.busy_wait.as_nanos()).unwrap_or(0),
            options,
            status: LoopStatus::default(),
            unanswered_command_ns: None,
        }
    }

    /// Give back the log producer (dropping it lets the writer finish).
    pub fn take_log(&mut self) -> Option<LogProducer> {
        self.log.take()
    }

    /// Run until a limit is reached (a batch clock with no peer: [`NoPeer`]).
    pub fn run<S: BenchSystem>(&mut self, system: &mut S, limits: RunLimits) -> RunReport {
        self.run_with_peer(system, limits, &mut NoPeer)
    }

    /// Run until a limit is reached; the batch clock's cycles are framed by `peer` (the other
    /// clocks do not use it).
    pub fn run_with_peer<S: BenchSystem>(
        &mut self,
        system: &mut S,
        limits: RunLimits,
        peer: &mut dyn CyclePeer,
    ) -> RunReport {
        let signal_count = system.signal_names().len().min(MAX_SIGNALS);
        let (cycles, stop_reason) = match self.clock {
            ClockMode::Realtime => self.run_realtime(system, limits, signal_count),
            ClockMode::Stepped { sync_timeout } => self.run_stepped(system, limits, signal_count, sync_timeout),
            ClockMode::Batch => self.run_batch(system, limits, signal_count, peer),
        };
        RunReport {
            cycles,
            stop_reason,
            timing: self.stats.summary(),
            overrun_policy: self.options.overrun_policy,
            last_overrun_cause: self.status.last_overrun_cause,
            inter_arrival_ns: self.arrivals.summary(),
            histograms: HistogramDump::new(&self.stats, &self.arrivals),
            bus: BusCounters {
                rx_discarded: self.bus.discarded(),
                tx_overflow: self.tx.overflowed(),
                controller: self.bus.error_frames(),
                rx_kernel_drops: self.bus.kernel_rx_drops(),
                ..self.counters
            },
            log_dropped: self.log.as_ref().map_or(0, LogProducer::dropped),
        }
    }

    fn should_stop(limits: &RunLimits, cycle: u64) -> Option<StopReason> {
        if limits.max_cycles.is_some_and(|max| cycle >= max) {
            return Some(StopReason::Duration);
        }
        if limits.stop.is_some_and(|flag| flag.load(Ordering::Relaxed)) {
            return Some(StopReason::Signal);
        }
        None
    }

    fn run_realtime<S: BenchSystem>(
        &mut self,
        system: &mut S,
        limits: RunLimits,
        signal_count: usize,
    ) -> (u64, StopReason) {
        // Best effort: without it the kernel may defer each wake-up by up to 50 µs.
        let _ = minimise_timer_slack();
        let mut cycle = 0u64;
        let mut deadline = monotonic_ns() + self.period_ns;
        loop {
            if let Some(reason) = Self::should_stop(&limits, cycle) {
                return (cycle, reason);
            }
            self.wait_for(deadline);
            let woke = monotonic_ns();
            let wake_latency_ns = u64::try_from(woke - deadline).unwrap_or(0);
            self.swap_point();
            for _ in 0..MAX_RX_PER_CYCLE {
                match self.bus.try_recv() {
                    Ok(Some(rx)) => {
                        // SYNC means nothing to the realtime clock; the system counts it.
                        let _ = self.hand_over(system, cycle, &rx);
                    }
                    Ok(None) => break,
                    Err(_) => {
                        self.counters.rx_errors += 1;
                        break;
                    }
                }
            }
            self.status.wake_latency_ns = wake_latency_ns;
            self.update_and_write(system, cycle, signal_count);
            let done = monotonic_ns();
            let compute_ns = u64::try_from(done - woke).unwrap_or(0);
            let next_deadline = deadline + self.period_ns;
            let overrun = done > next_deadline;
            self.finish_cycle(CycleTiming { cycle, wake_latency_ns: Some(wake_latency_ns), compute_ns, overrun });
            deadline = next_deadline;
            cycle += 1;
            if overrun {
                self.status.overruns += 1;
                self.status.last_overrun_cause =
                    Some(if wake_latency_ns >= compute_ns { OverrunCause::LateWakeup } else { OverrunCause::Compute });
                let allowed = match self.options.overrun_policy {
                    OverrunPolicy::Skip => true,
                    OverrunPolicy::Halt => false,
                    OverrunPolicy::Allow(n) => self.status.overruns <= n,
                };
                if !allowed {
                    return (cycle, StopReason::Overrun);
                }
                let missed = (done - deadline) / self.period_ns + 1;
                deadline += missed * self.period_ns;
                self.stats.record_skipped(u64::try_from(missed).unwrap_or(0));
            }
        }
    }

    /// Sleep to `deadline` (CLOCK_MONOTONIC ns); with a busy-wait tail, sleep to just
    /// before it and spin the rest, which trades a core for a tighter wake-up.
    fn wait_for(&self, deadline: i64) {
        if self.busy_wait_ns > 0 {
            sleep_until_ns(deadline - self.busy_wait_ns);
            while monotonic_ns() < deadline {
                std::hint::spin_loop();
            }
        } else {
            sleep_until_ns(deadline);
        }
    }

    /// Read phase for one frame: arrival statistics, the CAN trace, then the system.
    fn hand_over<S: BenchSystem>(&mut self, system: &mut S, cycle: u64, rx: &RxFrame) -> FrameKind {
        self.counters.rx_frames += 1;
        let received_ns = rx.timestamp_ns.unwrap_or_else(realtime_now_ns);
        self.arrivals.record(rx.frame.id(), received_ns);
        if let Some(log) = self.log.as_mut() {
            log.push(LogRecord::Rx { cycle, frame: rx.frame, timestamp_ns: received_ns });
        }
        let kind = system.on_frame(rx);
        if kind == FrameKind::Command {
            self.unanswered_command_ns = Some(received_ns);
        }
        kind
    }

    fn run_stepped<S: BenchSystem>(
        &mut self,
        system: &mut S,
        limits: RunLimits,
        signal_count: usize,
        sync_timeout: Duration,
    ) -> (u64, StopReason) {
        let timeout_ns = i64::try_from(sync_timeout.as_nanos()).unwrap_or(i64::MAX);
        let mut cycle = 0u64;
        loop {
            if let Some(reason) = Self::should_stop(&limits, cycle) {
                return (cycle, reason);
            }
            if let Err(reason) = self.read_until_sync(system, &limits, timeout_ns, cycle) {
                return (cycle, reason);
            }
            let start = monotonic_ns();
            self.update_and_write(system, cycle, signal_count);
            let done = monotonic_ns();
            let compute_ns = u64::try_from(done - start).unwrap_or(0);
            self.finish_cycle(CycleTiming { cycle, wake_latency_ns: None, compute_ns, overrun: false });
            cycle += 1;
        }
    }

    /// Batch clock: no waiting anywhere; the peer frames each cycle on this thread.
    fn run_batch<S: BenchSystem>(
        &mut self,
        system: &mut S,
        limits: RunLimits,
        signal_count: usize,
        peer: &mut dyn CyclePeer,
    ) -> (u64, StopReason) {
        let mut cycle = 0u64;
        loop {
            if let Some(reason) = Self::should_stop(&limits, cycle) {
                return (cycle, reason);
            }
            peer.before_cycle(cycle);
            let mut synced = false;
            loop {
                match self.bus.try_recv() {
                    Ok(Some(rx)) => {
                        if self.hand_over(system, cycle, &rx) == FrameKind::Sync {
                            synced = true;
                            break;
                        }
                    }
                    Ok(None) => break,
                    Err(_) => {
                        self.counters.rx_errors += 1;
                        break;
                    }
                }
            }
            if !synced {
                return (cycle, StopReason::SyncTimeout);
            }
            let start = monotonic_ns();
            self.update_and_write(system, cycle, signal_count);
            let done = monotonic_ns();
            let compute_ns = u64::try_from(done - start).unwrap_or(0);
            self.finish_cycle(CycleTiming { cycle, wake_latency_ns: None, compute_ns, overrun: false });
            peer.after_cycle(cycle);
            cycle += 1;
        }
    }

    /// Stepped read phase: hand frames to the system until one is a SYNC.
    fn read_until_sync<S: BenchSystem>(
        &mut self,
        system: &mut S,
        limits: &RunLimits,
        timeout_ns: i64,
        cycle: u64,
    ) -> Result<(), StopReason> {
        let give_up_at = monotonic_ns().saturating_add(timeout_ns);
        loop {
            match self.bus.try_recv() {
                Ok(Some(rx)) => {
                    if self.hand_over(system, cycle, &rx) == FrameKind::Sync {
                        return Ok(());
                    }
                    continue;
                }
                Ok(None) => {}
                Err(_) => self.counters.rx_errors += 1,
            }
            // Nothing to read: a socket reopened on a re-created interface is taken here, so the
            // SYNC the peer sends to the new interface is the next one read.
            self.swap_point();
            if limits.stop.is_some_and(|flag| flag.load(Ordering::Relaxed)) {
                return Err(StopReason::Signal);
            }
            let left_ns = give_up_at - monotonic_ns();
            if left_ns <= 0 {
                return Err(StopReason::SyncTimeout);
            }
            // Wake at least every 100 ms to notice the stop flag.
            let wait = Duration::from_nanos(u64::try_from(left_ns).unwrap_or(0)).min(Duration::from_millis(100));
            if self.bus.wait_readable(wait).is_err() {
                // Counted; a short pause keeps a failing bus from spinning the loop.
                self.counters.rx_errors += 1;
                std::thread::sleep(wait.min(Duration::from_millis(10)));
            }
            if self.bus.is_closed() {
                return Err(StopReason::PeerClosed);
            }
        }
    }

    /// Where a bus that lost its interface takes its new socket: at the start of a realtime
    /// cycle, and while the stepped clock waits for SYNC (between cycles, so model time goes
    /// on from the cycle it stopped at). One atomic load when nothing happened.
    fn swap_point(&mut self) {
        if self.bus.swap_in_reopened() {
            self.counters.bus_reopened += 1;
        }
    }

    fn update_and_write<S: BenchSystem>(&mut self, system: &mut S, cycle: u64, signal_count: usize) {
        system.update(cycle);
        self.tx.clear();
        system.write(cycle, &self.status, &mut self.tx);
        let mut sent = false;
        for frame in self.tx.frames() {
            match self.bus.send(frame) {
                Ok(()) => {
                    sent = true;
                    self.counters.tx_frames += 1;
                    if let Some(log) = self.log.as_mut() {
                        log.push(LogRecord::Tx { cycle, frame: *frame, timestamp_ns: realtime_now_ns() });
                    }
                }
                Err(BusError::TxQueueFull) => self.counters.tx_queue_full += 1,
                Err(_) => self.counters.tx_errors += 1,
            }
        }
        if sent {
            if let Some(received_ns) = self.unanswered_command_ns.take() {
                self.stats.record_rx_to_tx(u64::try_from(realtime_now_ns() - received_ns).unwrap_or(0));
            }
        }
        let decimation = u64::from(self.options.signal_decimation.max(1));
        if let Some(log) = self.log.as_mut().filter(|_| cycle.is_multiple_of(decimation)) {
            system.signals(&mut self.signal_buf[..signal_count]);
            log.push(LogRecord::Signals { cycle, values: self.signal_buf, len: signal_count });
        }
    }

    fn finish_cycle(&mut self, timing: CycleTiming) {
        self.stats.record(&timing);
        self.status.last_compute_ns = timing.compute_ns;
        if let Some(log) = self.log.as_mut() {
            log.push(LogRecord::Timing(timing));
        }
        if let Some(progress) = &self.options.progress {
            progress.store(timing.cycle + 1, Ordering::Relaxed);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bus::LoopbackBus;
    use can_protocol::{CanId, Frame};

    const SYNC_ID: CanId = CanId::Standard(0x80);

    /// A toy system: counts frames, records which cycle saw which "command" value,
    /// and echoes the cycle index.
    #[derive(Default)]
    struct Recorder {
        command: u8,
        seen: Vec<(u64, u8)>,
        frames: u64,
        sleep_in_update: Option<Duration>,
        statuses: Vec<LoopStatus>,
    }

    impl BenchSystem for Recorder {
        fn on_frame(&mut self, rx: &RxFrame) -> FrameKind {
            self.frames += 1;
            if rx.frame.id() == SYNC_ID {
                FrameKind::Sync
            } else {
                self.command = rx.frame.data().first().copied().unwrap_or(0);
                FrameKind::Command
            }
        }
        fn update(&mut self, cycle: u64) {
            self.seen.push((cycle, self.command));
            if let Some(d) = self.sleep_in_update {
                std::thread::sleep(d);
            }
        }
        fn write(&mut self, cycle: u64, status: &LoopStatus, tx: &mut TxQueue) {
            self.statuses.push(*status);
            tx.push(Frame::new(CanId::Standard(0x180), &[cycle as u8]).unwrap());
        }
        fn signal_names(&self) -> Vec<String> {
            vec!["command".into()]
        }
        fn signals(&self, out: &mut [f64]) {
            out[0] = f64::from(self.command);
        }
    }

    fn sync() -> Frame {
        Frame::new(SYNC_ID, &[0]).unwrap()
    }

    #[test]
    fn stepped_clock_runs_one_cycle_per_sync_and_a_command_acts_in_its_cycle() {
        let (sim, mut peer) = LoopbackBus::pair(64);
        let stepped = ClockMode::Stepped { sync_timeout: Duration::from_millis(200) };
        let mut runner = Runner::new(sim, stepped, Duration::from_millis(1), None);
        // Cycle 0 with command 0, cycle 1 with command 7; then command 9 arrives after the
        // last SYNC, so it must not reach any cycle.
        peer.send(&sync()).unwrap();
        peer.send(&Frame::new(CanId::Standard(0x100), &[7]).unwrap()).unwrap();
        peer.send(&sync()).unwrap();
        peer.send(&Frame::new(CanId::Standard(0x100), &[9]).unwrap()).unwrap();
        let mut system = Recorder::default();
        let report = runner.run(&mut system, RunLimits::default());
        assert_eq!(report.stop_reason, StopReason::SyncTimeout);
        assert_eq!(report.cycles, 2);
        assert_eq!(system.seen, vec![(0, 0), (1, 7)]);
        assert_eq!(report.bus.tx_frames, 2);
        assert_eq!(report.timing.wake_latency_ns.count, 0);
        let echoed: Vec<u8> = std::iter::from_fn(|| peer.try_recv().unwrap()).map(|rx| rx.frame.data()[0]).collect();
        assert_eq!(echoed, vec![0, 1]);
    }

    /// Plays command `cycle * 3` then SYNC for the first `cycles` cycles, and collects the
    /// echoes after each.
    struct Scripted {
        bus: LoopbackBus,
        cycles: u64,
        echoes: Vec<(u64, u8)>,
    }

    impl CyclePeer for Scripted {
        fn before_cycle(&mut self, cycle: u64) {
            if cycle < self.cycles {
                self.bus.send(&Frame::new(CanId::Standard(0x100), &[(cycle * 3) as u8]).unwrap()).unwrap();
                self.bus.send(&sync()).unwrap();
            }
        }
        fn after_cycle(&mut self, cycle: u64) {
            while let Some(rx) = self.bus.try_recv().unwrap() {
                self.echoes.push((cycle, rx.frame.data()[0]));
            }
        }
    }

    #[test]
    fn batch_clock_frames_each_cycle_by_its_peer_and_stops_without_a_sync() {
        let (sim, bus) = LoopbackBus::pair(64);
        let mut runner = Runner::new(sim, ClockMode::Batch, Duration::from_millis(1), None);
        let mut peer = Scripted { bus, cycles: 4, echoes: Vec::new() };
        let mut system = Recorder::default();
        let report = runner.run_with_peer(&mut system, RunLimits::default(), &mut peer);
        // The command sent before cycle k's SYNC acts in cycle k; the fifth cycle finds no SYNC.
        assert_eq!(system.seen, vec![(0, 0), (1, 3), (2, 6), (3, 9)]);
        assert_eq!((report.cycles, report.stop_reason), (4, StopReason::SyncTimeout));
        // Each cycle's telemetry is taken by the peer right after that cycle.
        assert_eq!(peer.echoes, vec![(0, 0), (1, 1), (2, 2), (3, 3)]);
        // A cycle limit ends it first.
        let (sim, bus) = LoopbackBus::pair(64);
        let mut runner = Runner::new(sim, ClockMode::Batch, Duration::from_millis(1), None);
        let mut peer = Scripted { bus, cycles: 10, echoes: Vec::new() };
        let limits = RunLimits { max_cycles: Some(2), stop: None };
        let report = runner.run_with_peer(&mut Recorder::default(), limits, &mut peer);
        assert_eq!((report.cycles, report.stop_reason), (2, StopReason::Duration));
    }

    /// A bus whose interface goes away: once `old` has nothing more to read it reports
    /// [`BusError::InterfaceGone`] once and is dead (nothing received, sends fail) until the
    /// swap point "reopens" it after `polls_until_reopen` calls; from then on it is `new`.
    struct Replugged {
        old: LoopbackBus,
        new: LoopbackBus,
        state: Socket,
        polls_until_reopen: u32,
        swap_calls: u32,
    }

    #[derive(Clone, Copy, PartialEq)]
    enum Socket {
        Old,
        Gone,
        New,
    }

    impl Replugged {
        fn new(old: LoopbackBus, new: LoopbackBus, polls_until_reopen: u32) -> Self {
            Replugged { old, new, state: Socket::Old, polls_until_reopen, swap_calls: 0 }
        }
    }

    impl Bus for Replugged {
        fn try_recv(&mut self) -> Result<Option<RxFrame>, BusError> {
            match self.state {
                Socket::Old => match self.old.try_recv()? {
                    Some(rx) => Ok(Some(rx)),
                    None => {
                        self.state = Socket::Gone;
                        Err(BusError::InterfaceGone)
                    }
                },
                Socket::Gone => Ok(None),
                Socket::New => self.new.try_recv(),
            }
        }
        fn send(&mut self, frame: &Frame) -> Result<(), BusError> {
            match self.state {
                Socket::Old => self.old.send(frame),
                Socket::Gone => Err(BusError::InterfaceGone),
                Socket::New => self.new.send(frame),
            }
        }
        fn wait_readable(&mut self, timeout: Duration) -> Result<bool, BusError> {
            std::thread::sleep(timeout.min(Duration::from_millis(1)));
            Ok(false)
        }
        fn swap_in_reopened(&mut self) -> bool {
            self.swap_calls += 1;
            if self.state != Socket::Gone {
                return false;
            }
            if self.polls_until_reopen > 0 {
                self.polls_until_reopen -= 1;
                return false;
            }
            self.state = Socket::New;
            true
        }
    }

    /// Two SYNCs on the old interface, then it is gone; the peer sends two more SYNCs and a
    /// command to the new one: the stepped run does four cycles with no index lost or repeated,
    /// counts one reopening and one receive error, and the command acts in its cycle.
    #[test]
    fn a_reopened_bus_is_swapped_in_between_stepped_cycles_and_counted() {
        let (old, mut old_peer) = LoopbackBus::pair(16);
        let (new, mut new_peer) = LoopbackBus::pair(16);
        old_peer.send(&sync()).unwrap();
        old_peer.send(&sync()).unwrap();
        new_peer.send(&sync()).unwrap();
        new_peer.send(&Frame::new(CanId::Standard(0x100), &[5]).unwrap()).unwrap();
        new_peer.send(&sync()).unwrap();
        let bus = Replugged::new(old, new, 3);
        let stepped = ClockMode::Stepped { sync_timeout: Duration::from_secs(5) };
        let mut runner = Runner::new(bus, stepped, Duration::from_millis(1), None);
        let mut system = Recorder::default();
        let report = runner.run(&mut system, RunLimits { max_cycles: Some(4), stop: None });
        assert_eq!((report.stop_reason, report.cycles), (StopReason::Duration, 4));
        assert_eq!(system.seen, vec![(0, 0), (1, 0), (2, 0), (3, 5)]);
        assert_eq!((report.bus.bus_reopened, report.bus.rx_errors, report.bus.tx_errors), (1, 1, 0));
        let echoed = |peer: &mut LoopbackBus| -> Vec<u8> {
            std::iter::from_fn(|| peer.try_recv().unwrap()).map(|rx| rx.frame.data()[0]).collect()
        };
        assert_eq!(echoed(&mut old_peer), vec![0, 1]);
        assert_eq!(echoed(&mut new_peer), vec![2, 3]);
    }

    /// Under the realtime clock the swap point is polled once per cycle; until the new socket
    /// comes, the cycles go on and their sends fail (counted), then they go to the new socket.
    #[test]
    fn the_realtime_loop_polls_the_swap_point_once_per_cycle() {
        let (old, _old_peer) = LoopbackBus::pair(16);
        let (new, mut new_peer) = LoopbackBus::pair(64);
        let bus = Replugged::new(old, new, 2);
        let mut runner = Runner::new(bus, ClockMode::Realtime, Duration::from_millis(1), None);
        let report = runner.run(&mut Recorder::default(), RunLimits { max_cycles: Some(6), stop: None });
        assert_eq!(report.cycles, 6);
        assert_eq!(runner.bus.swap_calls, 6);
        // Cycle 0 reads the error; the swap point says "not yet" in cycles 1 and 2 and swaps in
        // cycle 3 (its sends, and those of 4 and 5, reach the new peer).
        assert_eq!((report.bus.bus_reopened, report.bus.rx_errors), (1, 1));
        assert_eq!((report.bus.tx_errors, report.bus.tx_frames), (3, 3));
        let echoed: Vec<u8> =
            std::iter::from_fn(|| new_peer.try_recv().unwrap()).map(|rx| rx.frame.data()[0]).collect();
        assert_eq!(echoed, vec![3, 4, 5]);
    }

    #[test]
    fn stepped_clock_stops_when_the_loopback_peer_is_gone() {
        let (sim, peer) = LoopbackBus::pair(8);
        drop(peer);
        let stepped = ClockMode::Stepped { sync_timeout: Duration::from_secs(60) };
        let mut runner = Runner::new(sim, stepped, Duration::from_millis(1), None);
        let report = runner.run(&mut Recorder::default(), RunLimits::default());
        assert_eq!(report.stop_reason, StopReason::PeerClosed);
        assert_eq!(report.cycles, 0);
    }

    #[test]
    fn realtime_clock_runs_the_requested_cycles_and_measures_them() {
        let (sim, _peer) = LoopbackBus::pair(64);
        let mut runner = Runner::new(sim, ClockMode::Realtime, Duration::from_millis(1), None);
        let limits = RunLimits { max_cycles: Some(50), stop: None };
        let mut system = Recorder::default();
        let report = runner.run(&mut system, limits);
        assert_eq!(report.stop_reason, StopReason::Duration);
        assert_eq!(report.cycles, 50);
        assert_eq!(report.timing.wake_latency_ns.count, 50);
        assert_eq!(report.timing.compute_ns.count, 50);
        assert_eq!(system.seen.len(), 50);
    }

    /// A cycle that sleeps 2.5 periods always ends after the next deadline: every cycle is
    /// an overrun, and at least two deadlines are skipped after each.
    #[test]
    fn overruns_are_counted_and_missed_deadlines_skipped() {
        let (sim, _peer) = LoopbackBus::pair(64);
        let mut runner = Runner::new(sim, ClockMode::Realtime, Duration::from_millis(2), None);
        let mut system = Recorder { sleep_in_update: Some(Duration::from_millis(5)), ..Recorder::default() };
        let report = runner.run(&mut system, RunLimits { max_cycles: Some(5), stop: None });
        assert_eq!(report.cycles, 5);
        assert_eq!(report.timing.overruns, 5);
        assert!(report.timing.skipped_cycles >= 10, "{:?}", report.timing);
    }

    #[test]
    fn a_raised_stop_flag_ends_the_run() {
        static STOP: AtomicBool = AtomicBool::new(true);
        let (sim, _peer) = LoopbackBus::pair(8);
        let mut runner = Runner::new(sim, ClockMode::Realtime, Duration::from_millis(1), None);
        let report = runner.run(&mut Recorder::default(), RunLimits { max_cycles: None, stop: Some(&STOP) });
        assert_eq!(report.stop_reason, StopReason::Signal);
    }

    #[test]
    fn overrun_policies_parse_and_print() {
        assert_eq!("skip".parse::<OverrunPolicy>(), Ok(OverrunPolicy::Skip));
        assert_eq!("halt".parse::<OverrunPolicy>(), Ok(OverrunPolicy::Halt));
        assert_eq!(" allow  12 ".parse::<OverrunPolicy>(), Ok(OverrunPolicy::Allow(12)));
        assert_eq!(OverrunPolicy::Allow(3).to_string(), "allow 3");
        for bad in ["", "allow", "allow -1", "allow x", "stop", "skip 2"] {
            let err = bad.parse::<OverrunPolicy>().unwrap_err();
            assert!(err.contains("skip") || err.contains("whole number"), "{bad}: {err}");
        }
    }

    fn overrunning_run(policy: OverrunPolicy, cycles: u64) -> (RunReport, Recorder) {
        let (sim, _peer) = LoopbackBus::pair(64);
        let options = RunnerOptions { overrun_policy: policy, ..RunnerOptions::default() };
        let mut runner = Runner::with_options(sim, ClockMode::Realtime, Duration::from_millis(2), None, options);
        let mut system = Recorder { sleep_in_update: Some(Duration::from_millis(5)), ..Recorder::default() };
        let report = runner.run(&mut system, RunLimits { max_cycles: Some(cycles), stop: None });
        (report, system)
    }

    /// Every cycle overruns (5 ms of work in a 2 ms period): `halt` stops after the first,
    /// `allow 2` after the third, `skip` never; the cause is the compute time, and the
    /// system sees the count grow in its loop status.
    #[test]
    fn the_overrun_policy_decides_when_the_run_stops() {
        let (halt, _) = overrunning_run(OverrunPolicy::Halt, 10);
        assert_eq!((halt.stop_reason, halt.cycles, halt.timing.overruns), (StopReason::Overrun, 1, 1));
        assert_eq!(halt.last_overrun_cause, Some(OverrunCause::Compute));
        let (allow, system) = overrunning_run(OverrunPolicy::Allow(2), 10);
        assert_eq!((allow.stop_reason, allow.cycles, allow.timing.overruns), (StopReason::Overrun, 3, 3));
        let seen: Vec<u64> = system.statuses.iter().map(|s| s.overruns).collect();
        assert_eq!(seen, vec![0, 1, 2]);
        assert!(system.statuses[1].last_compute_ns >= 5_000_000, "{:?}", system.statuses[1]);
        let (skip, _) = overrunning_run(OverrunPolicy::Skip, 4);
        assert_eq!((skip.stop_reason, skip.cycles, skip.timing.overruns), (StopReason::Duration, 4, 4));
    }

    /// A command answered in its cycle gives one RX-to-TX sample, no longer than the time
    /// between its send and the run's end; SYNC and command inter-arrivals are tracked.
    #[test]
    fn commands_start_the_rx_to_tx_clock_and_arrivals_are_tracked() {
        let (sim, mut peer) = LoopbackBus::pair(64);
        let stepped = ClockMode::Stepped { sync_timeout: Duration::from_millis(100) };
        let options = RunnerOptions {
            periodic_rx: vec![(SYNC_ID, "SYNC".into()), (CanId::Standard(0x100), "CMD".into())],
            ..RunnerOptions::default()
        };
        let mut runner = Runner::with_options(sim, stepped, Duration::from_millis(1), None, options);
        let sent_at = realtime_now_ns();
        for k in 0..3u8 {
            peer.send(&Frame::new(CanId::Standard(0x100), &[k]).unwrap()).unwrap();
            peer.send(&sync()).unwrap();
        }
        let report = runner.run(&mut Recorder::default(), RunLimits { max_cycles: Some(3), stop: None });
        let elapsed = u64::try_from(realtime_now_ns() - sent_at).unwrap();
        assert_eq!(report.timing.rx_to_tx_ns.count, 3);
        assert!(report.timing.rx_to_tx_ns.max <= elapsed + elapsed / 1000, "{:?}", report.timing.rx_to_tx_ns);
        let names: Vec<&str> = report.inter_arrival_ns.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["SYNC", "CMD"]);
        assert!(report.inter_arrival_ns.iter().all(|(_, p)| p.count == 2));
        assert_eq!(report.histograms.rx_to_tx_ns.iter().map(|b| b[1]).sum::<u64>(), 3);
    }
}
