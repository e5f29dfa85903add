//! The loop thread, once for every command that runs a loop: a thread of its own (so the
//! real-time treatment is the loop's alone and never the main thread's), which applies the
//! [`RtRequest`] to itself first, then makes its [`Runner`] and runs the caller's cycles on
//! it. Meanwhile the calling thread does what it has to beside the loop (progress, a
//! measurement taking turns with the loop), told when the loop thread has finished.

use std::thread::ScopedJoinHandle;

use crate::bus::Bus;
use crate::rt::{self, RtRequest, RtStatus};
use crate::runner::Runner;

/// Stack of the loop thread: room for the prefaulted part and the models.
pub const LOOP_STACK_BYTES: usize = 8 << 20;

/// Name of the loop thread (what `top -H` and the scheduler show).
pub const LOOP_THREAD_NAME: &str = "tvc-hil-loop";

/// The loop thread could not start, or panicked.
#[derive(Debug, thiserror::Error)]
pub enum LoopThreadError {
    /// The operating system refused the thread.
    #[error("cannot start the loop thread: {0}")]
    Spawn(std::io::Error),
    /// The loop panicked (a bug: the loop's own errors are values).
    #[error("the loop thread panicked")]
    Panicked,
}

/// Runs `cycles` on the loop thread: `request` applied to it, then its runner made by
/// `make_runner`, both on that thread; `beside` runs on the calling thread meanwhile, with a
/// function that says whether the loop thread has finished. Returns what `cycles` returned
/// and the real-time treatment obtained (whose warnings `cycles` may print at once).
pub fn run_on_loop_thread<B, T>(
    request: &RtRequest,
    make_runner: impl FnOnce() -> Runner<B> + Send,
    cycles: impl FnOnce(&mut Runner<B>, &RtStatus) -> T + Send,
    beside: impl FnOnce(&dyn Fn() -> bool),
) -> Result<(T, RtStatus), LoopThreadError>
where
    B: Bus,
    T: Send,
{
    let request = *request;
    std::thread::scope(|scope| {
        let handle: ScopedJoinHandle<'_, (T, RtStatus)> = std::thread::Builder::new()
            .name(LOOP_THREAD_NAME.into())
            .stack_size(LOOP_STACK_BYTES)
            .spawn_scoped(scope, move || {
                let (status, _guard) = rt::apply(&request);
                let mut runner = make_runner();
                let value = cycles(&mut runner, &status);
                (value, status)
            })
            .map_err(LoopThreadError::Spawn)?;
        beside(&|| handle.is_finished());
        handle.join().map_err(|_| LoopThreadError::Panicked)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bus::LoopbackBus;
    use crate::clock::ClockMode;
    use crate::runner::{BenchSystem, FrameKind, LoopStatus, RunLimits};
    use crate::{RxFrame, TxQueue};
    use std::time::Duration;

    #[derive(Debug, Default)]
    struct Counting {
        updates: u64,
        thread_name: Option<String>,
    }

    impl BenchSystem for Counting {
        fn on_frame(&mut self, _rx: &RxFrame) -> FrameKind {
            FrameKind::Other
        }
        fn update(&mut self, _cycle: u64) {
            self.updates += 1;
            self.thread_name = std::thread::current().name().map(str::to_string);
        }
        fn write(&mut self, _cycle: u64, _status: &LoopStatus, _tx: &mut TxQueue) {}
        fn signal_names(&self) -> Vec<String> {
            Vec::new()
        }
        fn signals(&self, _out: &mut [f64]) {}
    }

    /// The cycles run on the named loop thread, `beside` on the caller's, and `beside` sees
    /// the loop finish.
    #[test]
    fn the_cycles_run_on_the_loop_thread_while_the_caller_waits_beside() {
        let mut system = Counting::default();
        let caller = std::thread::current().id();
        let mut beside_ran_on = None;
        let (report, status) = run_on_loop_thread(
            &RtRequest::NONE,
            || {
                let (bus, _peer) = LoopbackBus::pair(4);
                Runner::new(bus, ClockMode::Realtime, Duration::from_micros(200), None)
            },
            |runner, _status| runner.run(&mut system, RunLimits { max_cycles: Some(25), stop: None }),
            |finished| {
                beside_ran_on = Some(std::thread::current().id());
                while !finished() {
                    std::thread::sleep(Duration::from_millis(1));
                }
            },
        )
        .unwrap();
        assert_eq!(report.cycles, 25);
        assert_eq!(system.updates, 25);
        assert_eq!(system.thread_name.as_deref(), Some(LOOP_THREAD_NAME));
        assert_eq!(beside_ran_on, Some(caller));
        assert_eq!(status.requested, RtRequest::NONE);
    }
}
