//! `tvc-hil latency`: the loop's own floor. The runner cycles with no model work and no
//! traffic, under the same real-time treatment as a bench run, and cyclictest (rt-tests)
//! runs with the same period, priority, duration and CPU, in the same job, so the two
//! wake-up latency distributions can be set side by side: the loop should add nothing
//! measurable to what the operating system gives any thread.
//!
//! The two take turns in rounds (loop, cyclictest, loop, ...) and each one's rounds are
//! merged: on a machine whose noise drifts (a VM, a shared host), back-to-back halves would
//! compare two different moments rather than two programs.

use std::process::ExitCode;
use std::time::Duration;

use hil_core::rt::RtRequest;
use hil_core::{BenchSystem, ClockMode, FrameKind, LoopStatus, LoopbackBus, RunLimits, Runner, RunnerOptions, RxFrame};
use hil_core::{RunReport, TxQueue};
use report::schema::{Histograms, LogRecord, RtRecord, Summary, SummaryTiming};

use crate::cli::LatencyArgs;
use crate::cyclictest::{self, CyclictestOutput, CyclictestParams, CyclictestResult};
use crate::error::AppError;
use report::machine::MachineFacts;

/// A bench system with no models and no telemetry: what is left is the loop itself.
#[derive(Debug, Default)]
struct IdleSystem;

impl BenchSystem for IdleSystem {
    fn on_frame(&mut self, _rx: &RxFrame) -> FrameKind {
        FrameKind::Other
    }
    fn update(&mut self, _cycle: u64) {}
    fn write(&mut self, _cycle: u64, _status: &LoopStatus, _tx: &mut TxQueue) {}
    fn signal_names(&self) -> Vec<String> {
        Vec::new()
    }
    fn signals(&self, _out: &mut [f64]) {}
}

/// Run `tvc-hil latency`.
pub fn run(args: LatencyArgs) -> Result<ExitCode, AppError> {
    if args.busy_wait_us >= args.period_us {
        return Err(AppError::Usage(format!(
            "--busy-wait-us: must be shorter than the period ({} us), got {}",
            args.period_us, args.busy_wait_us
        )));
    }
    let priority = (args.priority > 0).then_some(args.priority);
    let request = RtRequest {
        priority,
        cpu: args.cpu,
        lock_memory: true,
        busy_wait_us: args.busy_wait_us,
        prefault_stack_bytes: 512 * 1024,
        // As cyclictest does by default: both measured under the same PM QoS.
        zero_cpu_wakeup_latency: true,
    };
    let period = Duration::from_micros(args.period_us);
    let rounds = args.rounds.min(args.duration);
    let round_s = args.duration / rounds;
    let cycles_per_round = round_s * 1_000_000 / args.period_us;
    println!(
        "latency: {rounds} rounds of {round_s} s ({cycles_per_round} cycles of {} us) for the loop, then as many for \
         cyclictest{}, at {}",
        args.period_us,
        if args.no_cyclictest { " (skipped)" } else { "" },
        priority.map_or("normal priority".to_string(), |p| format!("SCHED_FIFO {p}"))
    );
    // The loop thread runs a round each time it is told to, then waits (outside any cycle);
    // cyclictest takes its turn in between, from this thread.
    let (go, rounds_to_run) = std::sync::mpsc::channel::<()>();
    let (round_done, finished_rounds) = std::sync::mpsc::channel::<()>();
    let params = CyclictestParams::new(args.period_us, priority, round_s, args.cpu);
    let mut cyclictest_rounds = Vec::new();
    let (report, rt) = hil_core::run_on_loop_thread(
        &request,
        move || {
            let (bus, _peer) = LoopbackBus::pair(16);
            let options =
                RunnerOptions { busy_wait: Duration::from_micros(request.busy_wait_us), ..Default::default() };
            // One runner for every round: its histograms accumulate.
            Runner::with_options(bus, ClockMode::Realtime, period, None, options)
        },
        move |runner, _rt| {
            let mut report = None;
            while rounds_to_run.recv().is_ok() {
                let limits = RunLimits { max_cycles: Some(cycles_per_round), stop: None };
                report = Some(runner.run(&mut IdleSystem, limits));
                let _ = round_done.send(());
            }
            report
        },
        |_finished| {
            for _ in 0..rounds {
                if go.send(()).is_err() || finished_rounds.recv().is_err() {
                    break;
                }
                if !args.no_cyclictest {
                    cyclictest_rounds.push(cyclictest::run(&params));
                }
            }
            drop(go);
        },
    )
    .map_err(|e| AppError::Output(e.to_string()))?;
    let report = report.ok_or_else(|| AppError::Output("the loop thread ran no round".into()))?;
    for warning in &rt.warnings {
        eprintln!("warning: {warning}");
    }
    let cyclictest = (!args.no_cyclictest).then(|| merge_rounds(&params, rounds, &cyclictest_rounds));
    print_comparison(&report, cyclictest.as_ref());
    if let Some(dir) = &args.out {
        let machine = MachineFacts::read();
        std::fs::create_dir_all(dir).map_err(|e| AppError::Output(format!("--out {}: {e}", dir.display())))?;
        let summary = Summary {
            kind: Some("latency".into()),
            // Every round's cycles (the report of the last round counts its own only).
            cycles: report.timing.compute_ns.count,
            clock: "realtime".into(),
            bus: Some("none (idle loop)".into()),
            period_s: args.period_us as f64 * 1e-6,
            rounds: Some(rounds),
            substeps: 0,
            stop_reason: report::schema::name_of(&report.stop_reason),
            protocol: None,
            rx: None,
            tx: None,
            timing: SummaryTiming::from(&report),
            rt: Some(RtRecord::from(&rt)),
            machine: Some(machine),
            log: LogRecord { dropped: report.log_dropped },
            tracking: None,
            standin: None,
            vehicle: None,
            watchdog: None,
            faults: None,
        };
        crate::summary::write_summary(dir, &summary)?;
        crate::summary::write_json(&dir.join("histograms.json"), &Histograms::from(&report.histograms))?;
        if let Some(c) = &cyclictest {
            cyclictest::write_json(dir, c).map_err(|e| AppError::Output(e.to_string()))?;
        }
        crate::summary::write_report(dir)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// One result from cyclictest's rounds: histograms and overflows summed, min and max over
/// all, percentiles recomputed on the merged histogram. Any failed round makes the whole
/// unavailable (with that round's reason).
fn merge_rounds(params: &CyclictestParams, rounds: u64, results: &[CyclictestResult]) -> CyclictestResult {
    let mut merged = cyclictest::from_output(params, "");
    merged.command = format!("{} (x{rounds} rounds)", params.command_line());
    merged.duration_s = params.duration_s * rounds;
    if let Some(failed) = results.iter().find(|r| !r.available) {
        merged.error = failed.error.clone();
        return merged;
    }
    let mut buckets = std::collections::BTreeMap::new();
    let mut out = CyclictestOutput { buckets: params.histogram_max_us, ..CyclictestOutput::default() };
    for r in results {
        for &(us, count) in &r.histogram_us {
            *buckets.entry(us).or_insert(0u64) += count;
        }
        out.overflows += r.overflows;
        if let Some(l) = r.latency_us {
            out.min = Some(out.min.map_or(l.min, |m| m.min(l.min)));
            out.max = Some(out.max.map_or(l.max, |m| m.max(l.max)));
        }
    }
    out.histogram_us = buckets.into_iter().collect();
    merged.available = !results.is_empty();
    merged.error = if results.is_empty() { Some("no round ran".into()) } else { None };
    merged.latency_us = merged.available.then(|| cyclictest::latency(&out));
    merged.histogram_us = out.histogram_us;
    merged.overflows = out.overflows;
    merged.when = Some("rounds".into());
    merged
}

fn print_comparison(report: &RunReport, cyclictest: Option<&CyclictestResult>) {
    let w = &report.timing.wake_latency_ns;
    let us = |ns: u64| ns as f64 / 1000.0;
    println!(
        "latency: loop        min/avg/p50/p99/p99.9/max = {:.1}/{:.1}/{:.1}/{:.1}/{:.1}/{:.1} us over {} wake-ups, {} overruns",
        us(w.min),
        w.avg / 1000.0,
        us(w.p50),
        us(w.p99),
        us(w.p999),
        us(w.max),
        w.count,
        report.timing.overruns
    );
    match cyclictest {
        None => {}
        Some(CyclictestResult { latency_us: Some(c), .. }) => {
            println!(
                "latency: cyclictest  min/avg/p50/p99/p99.9/max = {}/{:.1}/{}/{}/{}/{} us over {} wake-ups",
                c.min, c.avg, c.p50, c.p99, c.p999, c.max, c.count
            );
            if c.p99 > 0 {
                println!("latency: p99 ratio loop/cyclictest = {:.2}", us(w.p99) / c.p99 as f64);
            }
        }
        Some(c) => println!("latency: cyclictest not available: {}", c.error.as_deref().unwrap_or("unknown reason")),
    }
}
