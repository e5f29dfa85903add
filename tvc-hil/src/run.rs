//! `tvc-hil run`: resolve the configuration and the command line into a plan, build the
//! bench, open the bus, run the loop on its own thread, then summarize.

use std::io::Write;
use std::path::Path;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use bench::build::{build_bench, BuildInputs};
use bench::standin;
use bench::system::TvcBench;
use hil_core::log::{LogLayout, LogWriter};
use hil_core::rt::{RtRequest, RtStatus};
use hil_core::ClockKind;
use hil_core::{
    Bus, ClockMode, CyclePeer, LoopbackBus, RunLimits, RunReport, Runner, RunnerOptions, SocketCanBus, StopReason,
};

use crate::cli::RunArgs;
use crate::error::AppError;
use crate::plan::{plan, RunPlan};
use crate::rundir::RunDir;
use crate::summary::{
    print_summary, us, vehicle_record, write_file, write_json, write_report, write_summary_json, RunOutcome,
};

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn request_stop(_signal: libc::c_int) {
    STOP.store(true, Ordering::Relaxed);
}

pub(crate) fn install_stop_handler() -> &'static AtomicBool {
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, request_stop as extern "C" fn(libc::c_int) as libc::sighandler_t);
        libc::signal(libc::SIGTERM, request_stop as extern "C" fn(libc::c_int) as libc::sighandler_t);
    }
    &STOP
}

pub(crate) fn run(args: RunArgs) -> Result<ExitCode, AppError> {
    let plan = plan(&args)?;
    let inputs = BuildInputs {
        config_name: &plan.config_name,
        database: &plan.database,
        dbc_name: &plan.dbc_name,
        send_loop_status: plan.clock == ClockKind::Realtime,
    };
    let mut bench = build_bench(&plan.config, inputs)?;
    let period_s = plan.config.loop_.period_s;
    let clock = plan.clock.mode(plan.sync_timeout);
    // A batch run's directory appears whole or not at all (campaigns resume by it).
    let run_dir = match &plan.out {
        Some(dir) => Some(RunDir::prepare(dir, plan.clock == ClockKind::Batch)?),
        None => None,
    };
    let out = run_dir.as_ref().map(|d| d.path.clone());
    if let Some(dir) = &out {
        write_file(&dir.join("config.toml"), &plan.config_text)?;
        if let Some(text) = &plan.scenario_text {
            write_file(&dir.join("scenario.toml"), text)?;
        }
    }
    if let (ClockKind::Realtime, Some(cpu)) = (plan.clock, plan.rt_request.cpu) {
        // The log writer and the stand-in, created below, inherit this: they keep off the
        // loop's core (the loop thread pins itself to it).
        hil_core::rt::keep_off_cpu(cpu);
    }
    let (log, writer) = match &out {
        Some(dir) => {
            let layout = LogLayout {
                dir: dir.clone(),
                signal_names: hil_core::BenchSystem::signal_names(&bench),
                database: plan.database.clone(),
                period_s,
                interface: plan.iface.clone(),
            };
            let (producer, writer) = LogWriter::start(layout, 1 << 16)
                .map_err(|e| AppError::Output(format!("--out {}: {e}", dir.display())))?;
            (Some(producer), Some(writer))
        }
        None => (None, None),
    };
    let limits = RunLimits { max_cycles: plan.cycles, stop: Some(install_stop_handler()) };
    let show_progress = args.progress || is_terminal(libc::STDERR_FILENO);
    // cyclictest during the run on the loop's own CPU, one priority above it: the OS floor in
    // the very same window and CPU; cyclictest preempts the loop's compute, so the loop
    // cannot delay it, and its few µs of work touch the loop only if the phases coincide.
    let beside = match (args.compare_cyclictest, plan.rt_request.cpu, plan.rt_request.priority, plan.cycles) {
        (true, Some(cpu), Some(priority), Some(cycles)) if priority < 99 => {
            let mut params = cyclictest_params(&plan, cycles, Some(cpu));
            params.priority = Some(priority + 1);
            println!(
                "cyclictest: {} (during the run, on the loop's CPU {cpu}, one priority above it) ...",
                params.command_line()
            );
            Some(std::thread::spawn(move || {
                let mut result = crate::cyclictest::run(&params);
                result.when = Some("during".into());
                result
            }))
        }
        _ => None,
    };
    let (execution, standin) = if plan.clock == ClockKind::Batch {
        // The flight computer played on the loop's own thread: no peer thread, no waiting.
        let (sim_end, peer_end) = LoopbackBus::pair(4096);
        let mut standin =
            standin::InProcessStandin::new(peer_end, plan.database.clone(), plan.profile.clone(), period_s)
                .map_err(|e| AppError::Output(format!("cannot start the flight-computer stand-in: {e}")))?;
        let execution = execute(sim_end, clock, log, &mut bench, limits, &plan, show_progress, Some(&mut standin))?;
        (execution, Some(standin.report()))
    } else if plan.iface == "loopback" && plan.config.bus.mapping.is_some() {
        // The stand-in speaks the reference protocol only: a user protocol on loopback runs
        // with a silent peer that takes the frames (they are in can.log).
        if plan.clock == ClockKind::Stepped {
            return Err(AppError::Usage(
                "a stepped run of a user protocol (bus.mapping) needs its board on a CAN interface \
                 (--bus vcan0): the loopback stand-in speaks the reference protocol only"
                    .into(),
            ));
        }
        let (sim_end, peer_end) = LoopbackBus::pair(4096);
        let done = AtomicBool::new(false);
        let execution = std::thread::scope(|scope| {
            scope.spawn(|| drain(peer_end, &done));
            let execution = execute(sim_end, clock, log, &mut bench, limits, &plan, show_progress, None);
            done.store(true, Ordering::Relaxed);
            execution
        })?;
        (execution, None)
    } else if plan.iface == "loopback" {
        let (sim_end, peer_end) = LoopbackBus::pair(4096);
        let stepped = plan.clock == ClockKind::Stepped;
        // Unbounded runs get a stepped stand-in that goes on until the simulator stops.
        let standin_cycles = plan.cycles.unwrap_or(u64::MAX);
        let handle =
            standin::spawn(peer_end, plan.database.clone(), plan.profile.clone(), period_s, stepped, standin_cycles)
                .map_err(|e| AppError::Output(format!("cannot start the flight-computer stand-in: {e}")))?;
        let execution = execute(sim_end, clock, log, &mut bench, limits, &plan, show_progress, None)?;
        let standin = handle.join().ok();
        (execution, standin)
    } else {
        // Printed by the bus's watcher thread (never the loop's) once a socket is open on the
        // re-created interface: a peer may send from then on (see tests/tvc_peer/sim.py).
        let iface = plan.iface.clone();
        let bus = SocketCanBus::open_with_notice(&plan.iface, move |count| {
            println!("tvc-hil bus reopened bus={iface} count={count}");
            let _ = std::io::stdout().flush();
        })?;
        if let (false, Some(message)) = (bus.fd_capable(), bench.protocol().fd_message()) {
            return Err(AppError::Usage(format!(
                "interface {} carries classic CAN only (MTU 16), but message {message} is CAN FD; \
                 give it the CAN FD MTU: `ip link set {} down; ip link set {} mtu 72 up` (vcan) or \
                 vcan-setup/can-up.sh with a data bit rate (a real controller)",
                plan.iface, plan.iface, plan.iface
            )));
        }
        (execute(bus, clock, log, &mut bench, limits, &plan, show_progress, None)?, None)
    };
    if let Some(writer) = writer {
        writer.finish().map_err(|e| AppError::Output(format!("writing the run's logs: {e}")))?;
    }
    let stopped_early = execution.report.stop_reason == StopReason::SyncTimeout && plan.cycles.is_some();
    let halted = execution.report.stop_reason == StopReason::Overrun;
    let outcome = RunOutcome {
        report: execution.report,
        rt: execution.rt,
        tracking: bench.tracking(),
        rx: bench.protocol().counters(),
        tx_clamped: bench.protocol().tx_clamped(),
        standin,
        vehicle: bench.mechanics().vehicle().map(|v| vehicle_record(v, &bench.landing())),
        watchdog: bench.watchdog(),
        faults: bench.faults().map(|f| f.reports()),
    };
    print_summary(&plan, &outcome);
    let figures =
        crate::metrics::figures(&outcome.report, &outcome.tracking, &outcome.rx, period_s, &bench.run_metrics());
    let criteria = plan.manifest_run.as_ref().map_or(&[][..], |m| &m.criteria[..]);
    let verdicts = crate::metrics::judge(&figures, criteria);
    let passed = verdicts.iter().all(|v| v.passed);
    if let Some(dir) = &out {
        write_summary_json(dir, &plan, &outcome)?;
        write_json(&dir.join("histograms.json"), &report::schema::Histograms::from(&outcome.report.histograms))?;
        let mut metrics = serde_json::json!({ "figures": figures, "criteria": verdicts, "passed": passed });
        if let Some(m) = &plan.manifest_run {
            metrics["index"] = m.line.index.into();
            metrics["seed"] = m.line.seed.into();
            metrics["set"] = serde_json::to_value(&m.line.set).unwrap_or_default();
        }
        write_json(&dir.join("metrics.json"), &metrics)?;
        if args.compare_cyclictest {
            let during = beside.and_then(|handle| handle.join().ok());
            compare_with_cyclictest(dir, &plan, &outcome, during)?;
        }
    }
    if let Some(dir) = run_dir {
        let dir = dir.commit()?;
        if plan.clock == ClockKind::Batch {
            println!("run directory: {}", dir.display());
        }
    }
    for v in verdicts.iter().filter(|v| !v.passed) {
        let c = &v.criterion;
        println!(
            "criterion failed: {} = {} (min {}, max {})",
            c.metric,
            v.value.map_or("not available".to_string(), |x| x.to_string()),
            c.min.map_or("-".to_string(), |x| x.to_string()),
            c.max.map_or("-".to_string(), |x| x.to_string())
        );
    }
    Ok(if stopped_early || halted {
        ExitCode::from(3)
    } else if !passed {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

/// cyclictest with the run's period, priority and (model) duration on `cpu`.
pub(crate) fn cyclictest_params(
    plan: &RunPlan,
    cycles: u64,
    cpu: Option<usize>,
) -> crate::cyclictest::CyclictestParams {
    let period_us = (plan.config.loop_.period_s * 1e6).round() as u64;
    let duration_s = ((cycles as f64 * plan.config.loop_.period_s).round() as u64).max(1);
    crate::cyclictest::CyclictestParams::new(period_us, plan.rt_request.priority, duration_s, cpu)
}

/// The operating system's floor for this run: cyclictest's run beside it (`during`), or else
/// cyclictest with the run's period, priority, CPU and duration right after it; then the
/// report that sets them side by side.
pub(crate) fn compare_with_cyclictest(
    dir: &Path,
    plan: &RunPlan,
    outcome: &RunOutcome,
    during: Option<crate::cyclictest::CyclictestResult>,
) -> Result<(), AppError> {
    let result = match during {
        Some(result) => result,
        None => {
            let params = cyclictest_params(plan, outcome.report.cycles, plan.rt_request.cpu);
            println!("cyclictest: {} (after the run) ...", params.command_line());
            let mut result = crate::cyclictest::run(&params);
            result.when = Some("after".into());
            result
        }
    };
    match &result.latency_us {
        Some(c) => println!(
            "cyclictest: min/avg/p99/max = {}/{:.1}/{}/{} us; loop p99 {} us",
            c.min,
            c.avg,
            c.p99,
            c.max,
            us(outcome.report.timing.wake_latency_ns.p99 as f64)
        ),
        None => println!("cyclictest: not available: {}", result.error.as_deref().unwrap_or("unknown reason")),
    }
    crate::cyclictest::write_json(dir, &result).map_err(|e| AppError::Output(e.to_string()))?;
    let report = write_report(dir)?;
    println!("report: {}", report.html.display());
    Ok(())
}

pub(crate) fn is_terminal(fd: libc::c_int) -> bool {
    // SAFETY: isatty only inspects the descriptor.
    unsafe { libc::isatty(fd) == 1 }
}

/// What the loop thread hands back.
pub(crate) struct Execution {
    pub(crate) report: RunReport,
    pub(crate) rt: RtStatus,
}

/// Take and drop every frame sent to `bus` until `done`.
pub(crate) fn drain(mut bus: LoopbackBus, done: &AtomicBool) {
    while !done.load(Ordering::Relaxed) {
        while let Ok(Some(_)) = bus.try_recv() {}
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Run the loop on its own thread (real-time setup applies to it alone) while this thread
/// shows progress; the log producer is dropped at the end so the writer can finish.
// The loop's inputs, each used once on its thread; a struct would only rename them.
#[allow(clippy::too_many_arguments)]
pub(crate) fn execute<B: Bus + Send>(
    bus: B,
    clock: ClockMode,
    log: Option<hil_core::log::LogProducer>,
    bench: &mut TvcBench,
    limits: RunLimits,
    plan: &RunPlan,
    show_progress: bool,
    peer: Option<&mut (dyn CyclePeer + Send)>,
) -> Result<Execution, AppError> {
    let c = &plan.config;
    let progress = Arc::new(AtomicU64::new(0));
    let periodic_rx = bench.protocol().periodic_rx();
    let options = RunnerOptions {
        overrun_policy: plan.overrun_policy,
        busy_wait: Duration::from_micros(plan.rt_request.busy_wait_us),
        periodic_rx,
        signal_decimation: c.log.signal_decimation,
        progress: Some(progress.clone()),
    };
    let period = Duration::from_secs_f64(c.loop_.period_s);
    let rt_request = if clock == ClockMode::Realtime { plan.rt_request } else { RtRequest::NONE };
    let (report, rt) = hil_core::run_on_loop_thread(
        &rt_request,
        move || Runner::with_options(bus, clock, period, log, options),
        |runner, rt| {
            for warning in &rt.warnings {
                eprintln!("warning: {warning}");
            }
            println!(
                "tvc-hil ready bus={} clock={} period_s={} scheduling={} {}",
                plan.iface,
                plan.clock.name(),
                c.loop_.period_s,
                rt.obtained.policy,
                rt.obtained.priority
            );
            let _ = std::io::stdout().flush();
            let report = match peer {
                Some(peer) => runner.run_with_peer(bench, limits, peer),
                None => runner.run(bench, limits),
            };
            drop(runner.take_log());
            report
        },
        |finished| {
            if show_progress {
                report_progress(finished, &progress, plan);
            }
        },
    )
    .map_err(|e| AppError::Output(e.to_string()))?;
    Ok(Execution { report, rt })
}

/// Once a second on stderr: cycles done, model time, and the speed against real time.
pub(crate) fn report_progress(finished: &dyn Fn() -> bool, progress: &AtomicU64, plan: &RunPlan) {
    let start = Instant::now();
    let period_s = plan.config.loop_.period_s;
    let mut next = Duration::from_secs(1);
    while !finished() {
        std::thread::sleep(Duration::from_millis(50));
        if start.elapsed() < next {
            continue;
        }
        next += Duration::from_secs(1);
        let done = progress.load(Ordering::Relaxed);
        let model_s = done as f64 * period_s;
        let total = plan.cycles.map_or(String::new(), |n| format!(" of {n} ({:.0}%)", 100.0 * done as f64 / n as f64));
        eprintln!(
            "progress: {done} cycles{total}, {model_s:.1} s model time, {:.1}x real time",
            model_s / start.elapsed().as_secs_f64()
        );
    }
}
