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
//! counted; missed deadlines are skipped (not run in a burst) and counted, and
//! model time advances by one period per executed cycle.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use serde::Serialize;

use crate::bus::{Bus, BusError, RxFrame, TxQueue};
use crate::clock::{minimise_timer_slack, monotonic_ns, sleep_until_ns, ClockMode};
use crate::log::{LogProducer, LogRecord, MAX_SIGNALS};
use crate::timing::{CycleTiming, TimingStats, TimingSummary};

/// What a received frame meant to the system.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameKind {
    /// A valid SYNC: the stepped clock's trigger.
    Sync,
    /// Anything else (commands, or frames the system counted and ignored).
    Other,
}

/// The application run by the loop (the vehicle and its actuators, wired to the bus).
pub trait BenchSystem {
    /// Read phase: one received frame. Must accept any frame without panicking.
    fn on_frame(&mut self, rx: &RxFrame) -> FrameKind;
    /// Update phase: advance the models by one period.
    fn update(&mut self, cycle: u64);
    /// Write phase: queue this cycle's telemetry.
    fn write(&mut self, cycle: u64, tx: &mut TxQueue);
    /// Names of the values [`BenchSystem::signals`] writes (at most [`MAX_SIGNALS`]).
    fn signal_names(&self) -> Vec<String>;
    /// The cycle's logged signals, in the order of [`BenchSystem::signal_names`].
    fn signals(&self, out: &mut [f64]);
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
    /// Stepped clock: no SYNC within the timeout.
    SyncTimeout,
    /// The stop flag was raised (signal).
    Signal,
    /// The loopback peer went away.
    PeerClosed,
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
}

/// What a run did.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct RunReport {
    /// Cycles executed.
    pub cycles: u64,
    /// Why it ended.
    pub stop_reason: StopReason,
    /// Timing figures.
    pub timing: TimingSummary,
    /// Bus counters.
    pub bus: BusCounters,
    /// Log records dropped because the ring was full.
    pub log_dropped: u64,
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
    counters: BusCounters,
    signal_buf: [f64; MAX_SIGNALS],
}

impl<B: Bus> Runner<B> {
    /// A runner with the given bus, clock and period; `log` receives the records.
    pub fn new(bus: B, clock: ClockMode, period: Duration, log: Option<LogProducer>) -> Self {
        Runner {
            bus,
            clock,
            period_ns: i64::try_from(period.as_nanos()).unwrap_or(i64::MAX).max(1),
            log,
            tx: TxQueue::with_capacity(MAX_TX_PER_CYCLE),
            stats: TimingStats::new(),
            counters: BusCounters::default(),
            signal_buf: [0.0; MAX_SIGNALS],
        }
    }

    /// Give back the log producer (dropping it lets the writer finish).
    pub fn take_log(&mut self) -> Option<LogProducer> {
        self.log.take()
    }

    /// Run until a limit is reached.
    pub fn run<S: BenchSystem>(&mut self, system: &mut S, limits: RunLimits) -> RunReport {
        let signal_count = system.signal_names().len().min(MAX_SIGNALS);
        let (cycles, stop_reason) = match self.clock {
            ClockMode::Realtime => self.run_realtime(system, limits, signal_count),
            ClockMode::Stepped { sync_timeout } => self.run_stepped(system, limits, signal_count, sync_timeout),
        };
        RunReport {
            cycles,
            stop_reason,
            timing: self.stats.summary(),
            bus: BusCounters { rx_discarded: self.bus.discarded(), tx_overflow: self.tx.overflowed(), ..self.counters },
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
            sleep_until_ns(deadline);
            let woke = monotonic_ns();
            for _ in 0..MAX_RX_PER_CYCLE {
                match self.bus.try_recv() {
                    Ok(Some(rx)) => {
                        self.counters.rx_frames += 1;
                        // SYNC means nothing to the realtime clock; the system counts it.
                        let _ = system.on_frame(&rx);
                    }
                    Ok(None) => break,
                    Err(_) => {
                        self.counters.rx_errors += 1;
                        break;
                    }
                }
            }
            self.update_and_write(system, cycle, signal_count);
            let done = monotonic_ns();
            let next_deadline = deadline + self.period_ns;
            let overrun = done > next_deadline;
            self.finish_cycle(CycleTiming {
                cycle,
                wake_latency_ns: Some(u64::try_from(woke - deadline).unwrap_or(0)),
                compute_ns: u64::try_from(done - woke).unwrap_or(0),
                overrun,
            });
            deadline = next_deadline;
            if overrun {
                let missed = (done - deadline) / self.period_ns + 1;
                deadline += missed * self.period_ns;
                self.stats.record_skipped(u64::try_from(missed).unwrap_or(0));
            }
            cycle += 1;
        }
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
            if let Err(reason) = self.read_until_sync(system, &limits, timeout_ns) {
                return (cycle, reason);
            }
            let start = monotonic_ns();
            self.update_and_write(system, cycle, signal_count);
            let done = monotonic_ns();
            self.finish_cycle(CycleTiming {
                cycle,
                wake_latency_ns: None,
                compute_ns: u64::try_from(done - start).unwrap_or(0),
                overrun: false,
            });
            cycle += 1;
        }
    }

    /// Stepped read phase: hand frames to the system until one is a SYNC.
    fn read_until_sync<S: BenchSystem>(
        &mut self,
        system: &mut S,
        limits: &RunLimits,
        timeout_ns: i64,
    ) -> Result<(), StopReason> {
        let give_up_at = monotonic_ns().saturating_add(timeout_ns);
        loop {
            match self.bus.try_recv() {
                Ok(Some(rx)) => {
                    self.counters.rx_frames += 1;
                    if system.on_frame(&rx) == FrameKind::Sync {
                        return Ok(());
                    }
                    continue;
                }
                Ok(None) => {}
                Err(_) => self.counters.rx_errors += 1,
            }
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

    fn update_and_write<S: BenchSystem>(&mut self, system: &mut S, cycle: u64, signal_count: usize) {
        system.update(cycle);
        self.tx.clear();
        system.write(cycle, &mut self.tx);
        for frame in self.tx.frames() {
            match self.bus.send(frame) {
                Ok(()) => {
                    self.counters.tx_frames += 1;
                    if let Some(log) = self.log.as_mut() {
                        log.push(LogRecord::Tx { cycle, frame: *frame });
                    }
                }
                Err(BusError::TxQueueFull) => self.counters.tx_queue_full += 1,
                Err(_) => self.counters.tx_errors += 1,
            }
        }
        if let Some(log) = self.log.as_mut() {
            system.signals(&mut self.signal_buf[..signal_count]);
            log.push(LogRecord::Signals { cycle, values: self.signal_buf, len: signal_count });
        }
    }

    fn finish_cycle(&mut self, timing: CycleTiming) {
        self.stats.record(&timing);
        if let Some(log) = self.log.as_mut() {
            log.push(LogRecord::Timing(timing));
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
    }

    impl BenchSystem for Recorder {
        fn on_frame(&mut self, rx: &RxFrame) -> FrameKind {
            self.frames += 1;
            if rx.frame.id() == SYNC_ID {
                FrameKind::Sync
            } else {
                self.command = rx.frame.data().first().copied().unwrap_or(0);
                FrameKind::Other
            }
        }
        fn update(&mut self, cycle: u64) {
            self.seen.push((cycle, self.command));
            if let Some(d) = self.sleep_in_update {
                std::thread::sleep(d);
            }
        }
        fn write(&mut self, cycle: u64, tx: &mut TxQueue) {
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
}
