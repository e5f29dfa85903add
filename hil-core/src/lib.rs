//! The bench loop of tvc-hil and everything it touches that is not physics.
//!
//! One cycle is read → update → write (as in ros2_control): the [`Runner`] reads
//! every frame the [`Bus`] has for this cycle and hands it to the
//! [`BenchSystem`], asks the system to advance its models by one period, then
//! sends the frames the system queued. The cycle is paced by a [`ClockMode`]:
//! `realtime` sleeps to absolute deadlines, `stepped` advances one period per
//! SYNC frame so that a test gets the same result on any machine.
//!
//! Nothing on the loop's path allocates, locks or logs: records go to a
//! lock-free ring ([`log`]) drained by a writer thread.
#![deny(missing_docs, missing_debug_implementations)]

pub mod bus;
pub mod clock;
pub mod log;
pub mod loop_thread;
pub mod rt;
pub mod runner;
pub mod timing;

pub use bus::{Bus, BusError, LoopbackBus, RxFrame, SocketCanBus, TxQueue};
pub use clock::{ClockKind, ClockMode};
pub use loop_thread::{run_on_loop_thread, LoopThreadError};
pub use runner::{
    BenchSystem, CyclePeer, FrameKind, LoopStatus, NoPeer, OverrunCause, OverrunPolicy, RunLimits, RunReport, Runner,
    RunnerOptions, StopReason,
};
pub use timing::{ArrivalStats, CycleTiming, HistogramDump, Percentiles, TimingStats, TimingSummary};
