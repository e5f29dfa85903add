//! The `tvc-hil` command line: parse arguments, build the bench from its
//! configuration, open the bus, run the loop, report.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use can_protocol::{Database, TVC_BENCH_DBC};
use clap::{Args, Parser, Subcommand};
use hil_core::log::{LogLayout, LogWriter};
use hil_core::rt::{RtRequest, RtStatus};
use hil_core::{
    Bus, ClockMode, LoopbackBus, OverrunPolicy, RunLimits, RunReport, Runner, RunnerOptions, SocketCanBus, StopReason,
};
use serde_json::json;
use thiserror::Error;

use crate::bench::{BoardSensors, BusProtocol, Mechanics, Tracking, TvcBench};
use crate::config::{BenchConfig, ClockKind, ConfigError};
use crate::mapping::{MappedProtocol, MappingContext, MappingFile};
use crate::protocol::{BenchProtocol, ProtocolError, RxCounters};
use crate::stand::TestStand;
use crate::standin::{self, StandinReport};
use crate::vehicle::Vehicle;

/// Hardware-in-the-loop bench simulator for the electro-mechanical actuators of a
/// rocket engine's thrust vector control, over SocketCAN.
#[derive(Debug, Parser)]
#[command(name = "tvc-hil", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the bench loop. With no options: the embedded CALLISTO-class default on the
    /// loopback bus, flown by the built-in flight-computer stand-in, in real time.
    Run(RunArgs),
    /// Measure the loop's own wake-up latency with no model work and cyclictest with the same
    /// period, priority, duration and CPU, in alternating rounds, and set the two side by side.
    Latency(crate::latency::LatencyArgs),
    /// Write report.html (self-contained, plots inline) and report.json for a run directory.
    Report(ReportArgs),
}

/// Options of `tvc-hil report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// A directory written by `tvc-hil run --out` or `tvc-hil latency --out`.
    #[arg(value_name = "RUN_DIR")]
    pub run_dir: PathBuf,
}

/// Options of `tvc-hil run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// TOML configuration (default: the embedded configs/callisto.toml; configs/callisto-flight.toml flies the vehicle).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// `loopback` (in-process, with the built-in stand-in peer) or a SocketCAN
    /// interface such as `vcan0` or `can0` (default: the config's bus.interface).
    #[arg(long, value_name = "IFACE|loopback")]
    pub bus: Option<String>,
    /// `realtime` (absolute deadlines) or `stepped` (one period per SYNC frame).
    #[arg(long, value_enum)]
    pub clock: Option<ClockKind>,
    /// Model time to run, s; 0 runs until stopped (Ctrl-C, or no SYNC for the
    /// sync timeout). Default: the config's loop.duration_s.
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Write signals.csv, tx_frames.jsonl, timing.csv and summary.json here.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// A fault scenario: a TOML file of `[[fault]]` tables (time-tagged or switched over CAN),
    /// used instead of the config's own `[[fault]]` list.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Stepped clock: stop after this long without a SYNC frame, s (default: the
    /// config's loop.sync_timeout_s).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub sync_timeout: Option<f64>,
    /// Realtime clock: SCHED_FIFO priority of the loop thread, 1..99; 0 runs at normal
    /// priority (default: the config's realtime.priority).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u8).range(0..=99))]
    pub priority: Option<u8>,
    /// Realtime clock: pin the loop thread to this CPU (default: the config's realtime.cpu).
    #[arg(long, value_name = "N")]
    pub cpu: Option<usize>,
    /// Realtime clock: `skip`, `halt` or `allow N` (default: the config's loop.overrun_policy).
    #[arg(long, value_name = "POLICY")]
    pub overrun: Option<OverrunPolicy>,
    /// Realtime clock: sleep to this long before each deadline and spin the rest, µs; 0
    /// sleeps all the way (default: the config's realtime.busy_wait_us).
    #[arg(long, value_name = "US")]
    pub busy_wait_us: Option<u64>,
    /// Show progress on stderr once a second (default: when stderr is a terminal).
    #[arg(long)]
    pub progress: bool,
    /// Realtime clock, with --out: run cyclictest (rt-tests) with the same period and
    /// duration, write cyclictest.json and the report beside it. With the loop pinned (--cpu)
    /// at SCHED_FIFO, cyclictest runs during the run on the same CPU one priority above the
    /// loop (the same window of host noise; the loop cannot delay it); otherwise right after
    /// the run, on the loop's CPU at its priority.
    #[arg(long)]
    pub compare_cyclictest: bool,
}

/// Why a run could not start or finish.
#[derive(Debug, Error)]
pub enum AppError {
    /// Bad configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Bad command-line value.
    #[error("{0}")]
    Usage(String),
    /// Bad DBC.
    #[error("{path}: {source}")]
    Dbc {
        /// File.
        path: String,
        /// Why.
        source: can_protocol::DbcLoadError,
    },
    /// The DBC lacks what the bench needs.
    #[error("{path}: {source}")]
    Protocol {
        /// File.
        path: String,
        /// Why.
        source: ProtocolError,
    },
    /// The bus could not be opened.
    #[error(transparent)]
    Bus(#[from] hil_core::BusError),
    /// Writing outputs failed.
    #[error("{0}")]
    Output(String),
    /// The report could not be made.
    #[error(transparent)]
    Report(#[from] crate::report::ReportError),
}

/// Run the command line; returns the process exit code.
pub fn main(cli: Cli) -> Result<ExitCode, AppError> {
    match cli.command {
        Command::Run(args) => run(args),
        Command::Latency(args) => crate::latency::run(args),
        Command::Report(args) => {
            let out = write_report(&args.run_dir)?;
            println!("report: {} and {}", out.html.display(), out.json.display());
            Ok(ExitCode::SUCCESS)
        }
    }
}

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn request_stop(_signal: libc::c_int) {
    STOP.store(true, Ordering::Relaxed);
}

fn install_stop_handler() -> &'static AtomicBool {
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, request_stop as extern "C" fn(libc::c_int) as libc::sighandler_t);
        libc::signal(libc::SIGTERM, request_stop as extern "C" fn(libc::c_int) as libc::sighandler_t);
    }
    &STOP
}

/// Everything a run needs, resolved from config and arguments.
struct RunPlan {
    config: BenchConfig,
    iface: String,
    clock: ClockKind,
    cycles: Option<u64>,
    sync_timeout: Duration,
    database: Database,
    dbc_name: String,
    config_name: String,
    /// The configuration's text, as read (copied into the run directory).
    config_text: String,
    /// The `--scenario` file's text, when given (copied into the run directory).
    scenario_text: Option<String>,
    overrun_policy: OverrunPolicy,
    rt_request: RtRequest,
}

fn plan(args: &RunArgs) -> Result<RunPlan, AppError> {
    if args.compare_cyclictest && args.out.is_none() {
        return Err(AppError::Usage("--compare-cyclictest needs --out DIR (it writes cyclictest.json there)".into()));
    }
    let (mut config, config_text) = match &args.config {
        Some(path) => {
            let config = BenchConfig::from_file(path)?;
            (config, std::fs::read_to_string(path).unwrap_or_default())
        }
        None => (BenchConfig::embedded()?, crate::config::DEFAULT_CONFIG_TOML.to_string()),
    };
    let scenario_text = match &args.scenario {
        Some(path) => {
            let file = path.display().to_string();
            let text = std::fs::read_to_string(path)
                .map_err(|e| ConfigError::Read { file: file.clone(), reason: e.to_string() })?;
            config.fault = crate::config::scenario_from_toml(&text, &file)?;
            config.validate().map_err(|e| ConfigError::Key { file, key: e.field, reason: e.reason })?;
            Some(text)
        }
        None => None,
    };
    let period = config.loop_.period_s;
    let duration = args.duration.unwrap_or(config.loop_.duration_s);
    if !(duration.is_finite() && duration >= 0.0) {
        return Err(AppError::Usage(format!("--duration: must be a number of seconds >= 0, got {duration}")));
    }
    let cycles = (duration > 0.0).then(|| (duration / period).round().max(1.0) as u64);
    let sync_timeout_s = args.sync_timeout.unwrap_or(config.loop_.sync_timeout_s);
    if !(sync_timeout_s.is_finite() && sync_timeout_s > 0.0) {
        return Err(AppError::Usage(format!(
            "--sync-timeout: must be a positive number of seconds, got {sync_timeout_s}"
        )));
    }
    let (database, dbc_name) = match &config.bus.dbc {
        Some(path) => {
            let name = path.display().to_string();
            let db = Database::from_file(path).map_err(|source| AppError::Dbc { path: name.clone(), source })?;
            (db, name)
        }
        None => {
            let name = "<embedded can-protocol/dbc/tvc_bench.dbc>".to_string();
            let db =
                Database::from_dbc_str(TVC_BENCH_DBC).map_err(|source| AppError::Dbc { path: name.clone(), source })?;
            (db, name)
        }
    };
    for s in &database.skipped {
        eprintln!(
            "warning: {dbc_name}: message {} ({:#x}) left out ({}); its frames count as unknown IDs",
            s.name,
            s.id.raw(),
            s.reason
        );
    }
    if args.compare_cyclictest && args.clock.unwrap_or(config.loop_.clock) != ClockKind::Realtime {
        return Err(AppError::Usage("--compare-cyclictest needs the realtime clock (--clock realtime)".into()));
    }
    let rt = &config.realtime;
    let priority = args.priority.unwrap_or(rt.priority);
    let busy_wait_us = args.busy_wait_us.unwrap_or(rt.busy_wait_us);
    if busy_wait_us as f64 * 1e-6 >= config.loop_.period_s {
        return Err(AppError::Usage(format!(
            "--busy-wait-us {busy_wait_us} is not shorter than the loop period ({} s)",
            config.loop_.period_s
        )));
    }
    let rt_request = RtRequest {
        priority: (priority > 0).then_some(priority),
        cpu: args.cpu.or(rt.cpu),
        lock_memory: rt.lock_memory,
        busy_wait_us,
        prefault_stack_bytes: rt.prefault_stack_kib * 1024,
        zero_cpu_wakeup_latency: rt.zero_cpu_wakeup_latency,
    };
    Ok(RunPlan {
        iface: args.bus.clone().unwrap_or_else(|| config.bus.interface.clone()),
        clock: args.clock.unwrap_or(config.loop_.clock),
        overrun_policy: args.overrun.unwrap_or(config.loop_.overrun_policy),
        rt_request,
        config_text,
        scenario_text,
        cycles,
        sync_timeout: Duration::from_secs_f64(sync_timeout_s),
        database,
        dbc_name,
        config_name: args
            .config
            .as_ref()
            .map_or(crate::config::DEFAULT_CONFIG_NAME.to_string(), |p| p.display().to_string()),
        config,
    })
}

/// The bus protocol: the reference protocol's names in the DBC, or the configured mapping.
fn build_protocol(plan: &RunPlan) -> Result<BusProtocol, AppError> {
    let c = &plan.config;
    let Some(path) = &c.bus.mapping else {
        let protocol = BenchProtocol::new(plan.database.clone(), c.loop_.period_s, c.bus.max_counter_jump)
            .map_err(|source| AppError::Protocol { path: plan.dbc_name.clone(), source })?;
        return Ok(protocol.into());
    };
    let mapping = MappingFile::from_file(path)?;
    let file = path.display().to_string();
    let ctx = MappingContext {
        period_s: c.loop_.period_s,
        max_counter_jump: c.bus.max_counter_jump,
        has_vehicle: c.vehicle.is_some(),
        torque_constants_n_m_per_a: [
            c.actuator[0].torque_constant_n_m_per_a(),
            c.actuator[1].torque_constant_n_m_per_a(),
        ],
        file: &file,
    };
    Ok(MappedProtocol::new(plan.database.clone(), &mapping, ctx)?.into())
}

fn build_bench(plan: &RunPlan) -> Result<TvcBench, AppError> {
    let c = &plan.config;
    let protocol = build_protocol(plan)?;
    let config_error = |e: ema_models::ParamError| {
        AppError::Config(ConfigError::Key { file: plan.config_name.clone(), key: e.field, reason: e.reason })
    };
    let stand = match &c.vehicle {
        None => Mechanics::Stand(TestStand::new(&c.stand, &c.actuator).map_err(config_error)?),
        Some(v) => Mechanics::Vehicle(Box::new(Vehicle::new(v, &c.stand, &c.actuator).map_err(config_error)?)),
    };
    let step_s = c.loop_.period_s / f64::from(c.loop_.substeps);
    let (max_step_s, limited_by) = stand.max_step_s();
    if step_s > max_step_s {
        let needed = (c.loop_.period_s / max_step_s).ceil();
        return Err(AppError::Config(ConfigError::Key {
            file: plan.config_name.clone(),
            key: "loop.substeps".into(),
            reason: format!(
                "a physics step of {:.1} us is too large for {limited_by}: the largest step allowed is {:.1} us \
                 (substeps >= {needed} at period {} s)",
                step_s * 1e6,
                max_step_s * 1e6,
                c.loop_.period_s
            ),
        }));
    }
    let mut bench = TvcBench::new(protocol, stand, c.stand.gimbal_limit_deg, c.loop_.period_s, c.loop_.substeps);
    let mut sensors = [None, None];
    for (k, (slot, a)) in sensors.iter_mut().zip(&c.actuator).enumerate() {
        if let Some(p) = &a.stroke_sensor {
            let sensor = ema_models::sensor::Sensor::new(p, c.loop_.period_s, 0.0).map_err(|e| {
                let e = e.within(&format!("actuator[{k}].stroke_sensor"));
                AppError::Config(ConfigError::Key { file: plan.config_name.clone(), key: e.field, reason: e.reason })
            })?;
            *slot = Some(sensor);
        }
    }
    bench.set_stroke_sensors(sensors);
    let mut boards = [BoardSensors::default(), BoardSensors::default()];
    for (k, (slot, a)) in boards.iter_mut().zip(&c.actuator).enumerate() {
        if let Some(b) = &a.board_sensors {
            *slot = BoardSensors::new(b, c.loop_.period_s).map_err(|e| {
                let e = e.within(&format!("actuator[{k}].board_sensors"));
                AppError::Config(ConfigError::Key { file: plan.config_name.clone(), key: e.field, reason: e.reason })
            })?;
        }
    }
    bench.set_board_sensors(boards);
    bench.set_cut_points([c.actuator[0].cut_point, c.actuator[1].cut_point]);
    if let Some(w) = &c.watchdog {
        bench.set_watchdog(w, c.loop_.period_s);
    }
    if !c.fault.is_empty() {
        let names: Vec<String> = c.actuator.iter().map(|a| a.name.clone()).collect();
        let levels: Vec<(u8, u8)> = c.actuator.iter().map(|a| (a.transmission.level(), a.motor.level())).collect();
        if let Some((i, why)) = crate::faults::FaultSet::check_models(&c.fault, &names, &levels) {
            return Err(config_error(ema_models::ParamError::new(format!("fault[{i}].kind"), why)));
        }
        let faults =
            crate::faults::FaultSet::new(&c.fault, &names, &plan.database, c.loop_.period_s).map_err(config_error)?;
        bench.set_faults(faults);
    }
    Ok(bench)
}

fn run(args: RunArgs) -> Result<ExitCode, AppError> {
    let plan = plan(&args)?;
    let mut bench = build_bench(&plan)?;
    bench.send_loop_status(plan.clock == ClockKind::Realtime);
    let period_s = plan.config.loop_.period_s;
    let clock = match plan.clock {
        ClockKind::Realtime => ClockMode::Realtime,
        ClockKind::Stepped => ClockMode::Stepped { sync_timeout: plan.sync_timeout },
    };
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).map_err(|e| AppError::Output(format!("--out {}: {e}", dir.display())))?;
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
    let (log, writer) = match &args.out {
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
    let (execution, standin) = if plan.iface == "loopback" && plan.config.bus.mapping.is_some() {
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
            let execution = execute(sim_end, clock, log, &mut bench, limits, &plan, show_progress);
            done.store(true, Ordering::Relaxed);
            execution
        })?;
        (execution, None)
    } else if plan.iface == "loopback" {
        let (sim_end, peer_end) = LoopbackBus::pair(4096);
        let stepped = plan.clock == ClockKind::Stepped;
        // Unbounded runs get a stepped stand-in that goes on until the simulator stops.
        let standin_cycles = plan.cycles.unwrap_or(u64::MAX);
        let handle = standin::spawn(
            peer_end,
            plan.database.clone(),
            plan.config.standin.steps.clone(),
            period_s,
            stepped,
            standin_cycles,
        )
        .map_err(|e| AppError::Output(format!("cannot start the flight-computer stand-in: {e}")))?;
        let execution = execute(sim_end, clock, log, &mut bench, limits, &plan, show_progress)?;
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
        (execute(bus, clock, log, &mut bench, limits, &plan, show_progress)?, None)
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
        vehicle: bench.stand().vehicle().map(vehicle_json),
        watchdog: bench.watchdog(),
        faults: bench.faults().map(|f| f.reports()),
    };
    print_summary(&plan, &outcome);
    if let Some(dir) = &args.out {
        write_summary_json(dir, &plan, &outcome)?;
        write_json(&dir.join("histograms.json"), &outcome.report.histograms)?;
        if args.compare_cyclictest {
            let during = beside.and_then(|handle| handle.join().ok());
            compare_with_cyclictest(dir, &plan, &outcome, during)?;
        }
    }
    Ok(if stopped_early || halted { ExitCode::from(3) } else { ExitCode::SUCCESS })
}

/// cyclictest with the run's period, priority and (model) duration on `cpu`.
fn cyclictest_params(plan: &RunPlan, cycles: u64, cpu: Option<usize>) -> crate::cyclictest::CyclictestParams {
    let period_us = (plan.config.loop_.period_s * 1e6).round() as u64;
    let duration_s = ((cycles as f64 * plan.config.loop_.period_s).round() as u64).max(1);
    crate::cyclictest::CyclictestParams::new(period_us, plan.rt_request.priority, duration_s, cpu)
}

/// The operating system's floor for this run: cyclictest's run beside it (`during`), or else
/// cyclictest with the run's period, priority, CPU and duration right after it; then the
/// report that sets them side by side.
fn compare_with_cyclictest(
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

fn write_file(path: &Path, text: &str) -> Result<(), AppError> {
    std::fs::write(path, text).map_err(|e| AppError::Output(format!("cannot write {}: {e}", path.display())))
}

/// Write a value as pretty JSON.
pub(crate) fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<(), AppError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| AppError::Output(e.to_string()))?;
    write_file(path, &(text + "\n"))
}

/// Make a run directory's report.
pub(crate) fn write_report(dir: &Path) -> Result<crate::report::ReportOutput, AppError> {
    Ok(crate::report::write_report(dir)?)
}

/// The `timing` record of `summary.json`.
pub(crate) fn timing_json(r: &RunReport) -> Result<serde_json::Value, AppError> {
    let mut timing = serde_json::to_value(r.timing).map_err(|e| AppError::Output(e.to_string()))?;
    timing["overrun_policy"] = json!(r.overrun_policy);
    timing["last_overrun_cause"] = json!(r.last_overrun_cause);
    timing["inter_arrival_ns"] = r.inter_arrival_ns.iter().map(|(name, p)| (name.clone(), json!(p))).collect();
    Ok(timing)
}

fn is_terminal(fd: libc::c_int) -> bool {
    // SAFETY: isatty only inspects the descriptor.
    unsafe { libc::isatty(fd) == 1 }
}

/// What the loop thread hands back.
struct Execution {
    report: RunReport,
    rt: RtStatus,
}

/// Stack of the loop thread: room for the prefaulted part and the models.
const LOOP_STACK_BYTES: usize = 8 << 20;

/// Run the loop on its own thread (real-time setup applies to it alone) while this thread
/// shows progress; the log producer is dropped at the end so the writer can finish.
/// Take and drop every frame sent to `bus` until `done`.
fn drain(mut bus: LoopbackBus, done: &AtomicBool) {
    while !done.load(Ordering::Relaxed) {
        while let Ok(Some(_)) = bus.try_recv() {}
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn execute<B: Bus + Send>(
    bus: B,
    clock: ClockMode,
    log: Option<hil_core::log::LogProducer>,
    bench: &mut TvcBench,
    limits: RunLimits,
    plan: &RunPlan,
    show_progress: bool,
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
    std::thread::scope(|scope| {
        let handle = std::thread::Builder::new()
            .name("tvc-hil-loop".into())
            .stack_size(LOOP_STACK_BYTES)
            .spawn_scoped(scope, move || {
                let (rt, _rt_guard) = hil_core::rt::apply(&rt_request);
                for warning in &rt.warnings {
                    eprintln!("warning: {warning}");
                }
                let mut runner = Runner::with_options(bus, clock, period, log, options);
                println!(
                    "tvc-hil ready bus={} clock={} period_s={} scheduling={} {}",
                    plan.iface,
                    clock_name(plan.clock),
                    c.loop_.period_s,
                    rt.obtained.policy,
                    rt.obtained.priority
                );
                let _ = std::io::stdout().flush();
                let report = runner.run(bench, limits);
                drop(runner.take_log());
                Execution { report, rt }
            })
            .map_err(|e| AppError::Output(format!("cannot start the loop thread: {e}")))?;
        if show_progress {
            report_progress(&handle, &progress, plan);
        }
        handle.join().map_err(|_| AppError::Output("the loop thread panicked".into()))
    })
}

/// Once a second on stderr: cycles done, model time, and the speed against real time.
fn report_progress<T>(handle: &std::thread::ScopedJoinHandle<'_, T>, progress: &AtomicU64, plan: &RunPlan) {
    let start = Instant::now();
    let period_s = plan.config.loop_.period_s;
    let mut next = Duration::from_secs(1);
    while !handle.is_finished() {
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

fn clock_name(clock: ClockKind) -> &'static str {
    match clock {
        ClockKind::Realtime => "realtime",
        ClockKind::Stepped => "stepped",
    }
}

fn us(ns: f64) -> String {
    format!("{:.1}", ns / 1000.0)
}

/// Everything a finished run reports, for the terminal summary and `summary.json`.
struct RunOutcome {
    report: RunReport,
    rt: RtStatus,
    tracking: Tracking,
    rx: RxCounters,
    tx_clamped: u64,
    standin: Option<StandinReport>,
    /// The vehicle's state at the end of the run, when there is a vehicle.
    vehicle: Option<serde_json::Value>,
    /// What the command watchdog did, when configured.
    watchdog: Option<crate::bench::WatchdogReport>,
    /// What each fault of the scenario did, when there is one.
    faults: Option<Vec<crate::faults::FaultReport>>,
}

/// The vehicle at the end of a run: mass properties and the navigation truth.
fn vehicle_json(v: &Vehicle) -> serde_json::Value {
    let p = v.mass_properties();
    let o = v.outputs();
    let i = p.inertia_com_s;
    json!({
        "mode": v.mode(),
        "time_s": v.time_s(),
        "mass_kg": p.mass_kg,
        "com_structure_m": [p.com_s_m[0], p.com_s_m[1], p.com_s_m[2]],
        "inertia_com_structure_kg_m2": [[i[(0, 0)], i[(0, 1)], i[(0, 2)]], [i[(1, 0)], i[(1, 1)], i[(1, 2)]], [i[(2, 0)], i[(2, 1)], i[(2, 2)]]],
        "propellant_kg": o.propellant_kg,
        "thrust_n": o.thrust_n,
        "position_world_m": o.position_w_m,
        "velocity_world_m_s": o.velocity_w_m_s,
        "attitude_wb": o.attitude_wb,
        "rate_body_rad_s": o.rate_b_rad_s,
        "stand_force_body_n": o.stand_force_b_n,
        "stand_moment_body_n_m": o.stand_moment_b_n_m,
    })
}

fn print_summary(plan: &RunPlan, outcome: &RunOutcome) {
    let RunOutcome { report: r, rt, tracking: t, rx, tx_clamped, standin, vehicle: _, watchdog, faults } = outcome;
    let period = plan.config.loop_.period_s;
    println!(
        "run: {} cycles ({:.3} s model time) on {}, {} clock, period {} ms, {} substeps; stopped: {:?}",
        r.cycles,
        r.cycles as f64 * period,
        plan.iface,
        clock_name(plan.clock),
        period * 1e3,
        plan.config.loop_.substeps,
        r.stop_reason
    );
    println!(
        "rx: {} frames, {} commands accepted, {} bad CRC, {} bad counter, {} unknown id, {} bad DLC, {} SYNC ({} gaps), {} discarded, {} errors",
        rx.frames, rx.cmd_accepted, rx.bad_crc, rx.bad_counter, rx.unknown_id, rx.bad_dlc, rx.sync, rx.sync_gaps, r.bus.rx_discarded, r.bus.rx_errors
    );
    if r.bus.rx_kernel_drops > 0 {
        println!("rx: {} frames dropped by the kernel (the socket's receive queue was full)", r.bus.rx_kernel_drops);
    }
    let c = r.bus.controller;
    if c.error_frames > 0 || r.bus.bus_reopened > 0 {
        println!(
            "bus: {} controller error frames, {} bus-off, {} restarts, {} reopened (interface re-created)",
            c.error_frames, c.bus_off, c.restarted, r.bus.bus_reopened
        );
    }
    println!(
        "tx: {} frames, {} queue full, {} errors, {} over the per-cycle queue, {} values clamped to the DBC range",
        r.bus.tx_frames, r.bus.tx_queue_full, r.bus.tx_errors, r.bus.tx_overflow, tx_clamped
    );
    println!(
        "tracking: pitch error rms {:.4} deg, max {:.4} deg; yaw error rms {:.4} deg, max {:.4} deg",
        t.pitch_rms_deg, t.pitch_max_deg, t.yaw_rms_deg, t.yaw_max_deg
    );
    // min/avg/p99/max in µs, the shape of every timing line.
    let figures = |p: &hil_core::Percentiles| {
        format!("{}/{}/{}/{}", us(p.min as f64), us(p.avg), us(p.p99 as f64), us(p.max as f64))
    };
    if r.timing.wake_latency_ns.count > 0 {
        println!("timing: wake-up latency min/avg/p99/max = {} us", figures(&r.timing.wake_latency_ns));
    }
    println!(
        "timing: compute min/avg/p99/max = {} us; overruns {} ({} deadlines skipped, policy {})",
        figures(&r.timing.compute_ns),
        r.timing.overruns,
        r.timing.skipped_cycles,
        r.overrun_policy
    );
    let l = &r.timing.rx_to_tx_ns;
    if l.count > 0 {
        println!("timing: rx-to-tx latency min/avg/p99/max = {} us over {} commands", figures(l), l.count);
    }
    if plan.clock == ClockKind::Realtime {
        let o = &rt.obtained;
        println!(
            "rt: {} priority {}, cpu {}, memory {}{}",
            o.policy,
            o.priority,
            o.cpu.map_or("not pinned".to_string(), |c| c.to_string()),
            if o.memory_locked { "locked" } else { "not locked" },
            if rt.warnings.is_empty() { String::new() } else { format!(" ({} warnings)", rt.warnings.len()) }
        );
    }
    if let Some(s) = standin {
        println!(
            "stand-in: {} commands sent, {} frames received, {} E2E errors",
            s.commands_sent, s.frames_received, s.e2e_errors
        );
    }
    if r.log_dropped > 0 {
        println!("log: {} records dropped (writer too slow)", r.log_dropped);
    }
    if let Some(w) = watchdog {
        println!(
            "watchdog: {} trips, {} recoveries ({:?} after {} cycles without a valid command){}",
            w.trips,
            w.recoveries,
            w.safe_action,
            w.timeout_cycles,
            if w.tripped { "; tripped at the end" } else { "" }
        );
    }
    for f in faults.iter().flatten() {
        println!(
            "fault {} ({:?}{}): {} activations, {} cycles active{}",
            f.name,
            f.kind,
            f.target.as_deref().map_or(String::new(), |t| format!(" on {t}")),
            f.activations,
            f.active_cycles,
            if f.frames_affected > 0 { format!(", {} frames affected", f.frames_affected) } else { String::new() }
                + &if f.frames_lost > 0 {
                    format!(", {} lost (delay line full)", f.frames_lost)
                } else {
                    String::new()
                }
        );
    }
    if let Some(v) = outcome.vehicle.as_ref() {
        let f = |key: &str, i: usize| v[key][i].as_f64().unwrap_or(f64::NAN);
        println!(
            "vehicle ({}): mass {:.1} kg, propellant {:.1} kg; position [{:.2}, {:.2}, {:.2}] m, velocity [{:.2}, {:.2}, {:.2}] m/s (world)",
            v["mode"].as_str().unwrap_or("?"),
            v["mass_kg"].as_f64().unwrap_or(f64::NAN),
            v["propellant_kg"].as_f64().unwrap_or(f64::NAN),
            f("position_world_m", 0),
            f("position_world_m", 1),
            f("position_world_m", 2),
            f("velocity_world_m_s", 0),
            f("velocity_world_m_s", 1),
            f("velocity_world_m_s", 2),
        );
    }
}

fn write_summary_json(dir: &Path, plan: &RunPlan, outcome: &RunOutcome) -> Result<(), AppError> {
    let RunOutcome { report: r, rt, tracking: t, rx, tx_clamped, standin, vehicle, watchdog, faults } = outcome;
    let timing = timing_json(r)?;
    let summary = json!({
        "cycles": r.cycles,
        "clock": clock_name(plan.clock),
        "bus": plan.iface,
        "period_s": plan.config.loop_.period_s,
        "substeps": plan.config.loop_.substeps,
        "stop_reason": r.stop_reason,
        "protocol": {
            "dbc": plan.dbc_name,
            "mapping": plan.config.bus.mapping.as_ref().map(|p| p.display().to_string()),
        },
        "rx": {
            "frames": rx.frames,
            "cmd_accepted": rx.cmd_accepted,
            "bad_crc": rx.bad_crc,
            "bad_counter": rx.bad_counter,
            "unknown_id": rx.unknown_id,
            "bad_dlc": rx.bad_dlc,
            "sync": rx.sync,
            "sync_gaps": rx.sync_gaps,
            "fault_cmds": rx.fault_cmds,
            "demand_accepted": rx.demand_accepted,
            "discarded": r.bus.rx_discarded,
            "kernel_drops": r.bus.rx_kernel_drops,
            "error_frames": r.bus.controller.error_frames,
            "bus_off": r.bus.controller.bus_off,
            "bus_restarts": r.bus.controller.restarted,
            "bus_reopened": r.bus.bus_reopened,
            "errors": r.bus.rx_errors,
        },
        "tx": {
            "frames": r.bus.tx_frames,
            "errors": r.bus.tx_errors,
            "queue_full": r.bus.tx_queue_full,
            "overflow": r.bus.tx_overflow,
            "clamped_values": tx_clamped,
        },
        "timing": timing,
        "rt": rt,
        "machine": crate::machine::MachineFacts::read(),
        "log": { "dropped": r.log_dropped },
        "tracking": t,
        "standin": standin,
        "vehicle": vehicle,
        "watchdog": watchdog,
        "faults": faults,
    });
    write_json(&dir.join("summary.json"), &summary)
}
