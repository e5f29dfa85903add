//! `tvc-hil run`'s plan: the configuration file (or the embedded default), the scenario, the
//! DBC and the command-line overrides, resolved and checked once, before anything starts.

use std::path::{Path, PathBuf};
use std::time::Duration;

use bench::config::{BenchConfig, ConfigError};
use can_protocol::{Database, TVC_BENCH_DBC};
use hil_core::rt::RtRequest;
use hil_core::ClockKind;
use hil_core::OverrunPolicy;

use bench::standin::Profile;

use crate::cli::RunArgs;
use crate::error::AppError;
use crate::manifest::{index_from, Manifest, ManifestRun};
use crate::overrides::Override;

/// Everything a run needs, resolved from config and arguments.
pub(crate) struct RunPlan {
    pub(crate) config: BenchConfig,
    pub(crate) iface: String,
    pub(crate) clock: ClockKind,
    pub(crate) cycles: Option<u64>,
    pub(crate) sync_timeout: Duration,
    pub(crate) database: Database,
    pub(crate) dbc_name: String,
    pub(crate) config_name: String,
    /// The configuration's text, as read (copied into the run directory).
    pub(crate) config_text: String,
    /// The `--scenario` file's text, when given (copied into the run directory).
    pub(crate) scenario_text: Option<String>,
    pub(crate) overrun_policy: OverrunPolicy,
    pub(crate) rt_request: RtRequest,
    /// What the stand-in flies: `--profile`, else `[standin] steps`.
    pub(crate) profile: Profile,
    /// The run directory (`--out`, else a manifest run's own).
    pub(crate) out: Option<PathBuf>,
    /// A manifest run: its line and criteria.
    pub(crate) manifest_run: Option<ManifestRun>,
}

pub(crate) fn plan(args: &RunArgs) -> Result<RunPlan, AppError> {
    if args.compare_cyclictest && args.out.is_none() {
        return Err(AppError::Usage("--compare-cyclictest needs --out DIR (it writes cyclictest.json there)".into()));
    }
    let manifest_run = match &args.manifest {
        Some(path) => {
            if args.config.is_some() {
                return Err(AppError::Usage("--manifest names the base configuration: leave out --config".into()));
            }
            let manifest = Manifest::read(path)?;
            let index = index_from(args.index, &|name| std::env::var(name).ok())?;
            Some(manifest.run(index)?)
        }
        None => None,
    };
    let config_path = args.config.clone().or_else(|| manifest_run.as_ref().map(|m| m.base_config.clone()));
    let mut overrides: Vec<Override> = manifest_run.as_ref().map_or_else(Vec::new, |m| m.overrides.clone());
    for text in &args.set {
        overrides.push(crate::overrides::parse(text)?);
    }
    let (text, name, dir) = match &config_path {
        Some(path) => {
            let name = path.display().to_string();
            let text = std::fs::read_to_string(path)
                .map_err(|e| ConfigError::Read { file: name.clone(), reason: e.to_string() })?;
            (text, name, path.parent().unwrap_or(Path::new(".")).to_path_buf())
        }
        None => (bench::config::DEFAULT_CONFIG_TOML.to_string(), bench::config::DEFAULT_CONFIG_NAME.into(), ".".into()),
    };
    let (config_text, file_label) = if overrides.is_empty() {
        (text, name)
    } else {
        let keys: Vec<&str> = overrides.iter().map(|o| o.key.as_str()).collect();
        (crate::overrides::apply(&text, &name, &overrides)?, format!("{name} with --set {}", keys.join(", ")))
    };
    let mut config = BenchConfig::from_toml_in(&config_text, &file_label, &dir)?;
    let scenario_text = match &args.scenario {
        Some(path) => {
            let file = path.display().to_string();
            let text = std::fs::read_to_string(path)
                .map_err(|e| ConfigError::Read { file: file.clone(), reason: e.to_string() })?;
            config.fault = bench::config::scenario_from_toml(&text, &file)?;
            config.validate().map_err(|e| ConfigError::Key { file, key: e.field, reason: e.reason })?;
            Some(text)
        }
        None => None,
    };
    let period = config.loop_.period_s;
    let duration = args.duration.or(manifest_run.as_ref().map(|m| m.duration_s)).unwrap_or(config.loop_.duration_s);
    // The configuration's own pair was checked at load; `--duration` is checked the same way
    // (a duration outside 0..=1e7 s, or more cycles at the period than the counters hold).
    let cycles = bench::config::run_cycles(duration, period)
        .map_err(|why| AppError::Usage(format!("--duration: {why} (loop.period_s = {period} s)")))?;
    let sync_timeout_s = args.sync_timeout.unwrap_or(config.loop_.sync_timeout_s);
    let max_sync_timeout_s = bench::config::MAX_SYNC_TIMEOUT_S;
    if !(sync_timeout_s.is_finite() && sync_timeout_s > 0.0 && sync_timeout_s <= max_sync_timeout_s) {
        return Err(AppError::Usage(format!(
            "--sync-timeout: must be a positive number of seconds, at most {max_sync_timeout_s}, got {sync_timeout_s}"
        )));
    }
    let config_name =
        config_path.as_ref().map_or(bench::config::DEFAULT_CONFIG_NAME.to_string(), |p| p.display().to_string());
    let profile_path = args.profile.clone().or_else(|| manifest_run.as_ref().and_then(|m| m.profile.clone()));
    let profile = match &profile_path {
        Some(path) => {
            let file = path.display().to_string();
            let text = std::fs::read_to_string(path)
                .map_err(|e| ConfigError::Read { file: file.clone(), reason: e.to_string() })?;
            bench::profile_file::profile_from_toml(&text, &file, config.stand.gimbal_limit_deg)?
        }
        None => Profile::from_steps(&config.standin.steps),
    };
    let clock = match (args.clock, &manifest_run) {
        (Some(clock), _) => clock,
        (None, Some(_)) => ClockKind::Batch,
        (None, None) => config.loop_.clock,
    };
    let iface = args.bus.clone().unwrap_or_else(|| config.bus.interface.clone());
    if clock == ClockKind::Batch && (iface != "loopback" || config.bus.mapping.is_some()) {
        return Err(AppError::Usage(format!(
            "the batch clock plays the flight computer in-process: it needs the loopback bus and the \
             reference protocol (bus {iface}{})",
            if config.bus.mapping.is_some() { ", with a bus.mapping" } else { "" }
        )));
    }
    for note in config.notes() {
        eprintln!("note: {config_name}: {note}");
    }
    let (database, dbc_name) = load_dbc(&config)?;
    for s in &database.skipped {
        eprintln!(
            "warning: {dbc_name}: message {} ({:#x}) left out ({}); its frames count as unknown IDs",
            s.name,
            s.id.raw(),
            s.reason
        );
    }
    if args.compare_cyclictest && clock != ClockKind::Realtime {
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
        iface,
        clock,
        profile,
        out: args.out.clone().or_else(|| manifest_run.as_ref().map(|m| m.out.clone())),
        manifest_run,
        overrun_policy: args.overrun.unwrap_or(config.loop_.overrun_policy),
        rt_request,
        config_text,
        scenario_text,
        cycles,
        sync_timeout: Duration::from_secs_f64(sync_timeout_s),
        database,
        dbc_name,
        config_name,
        config,
    })
}

/// The DBC the configuration names, or the embedded reference DBC; and its name for messages.
pub(crate) fn load_dbc(config: &BenchConfig) -> Result<(Database, String), AppError> {
    match &config.bus.dbc {
        Some(path) => {
            let name = path.display().to_string();
            let db = Database::from_file(path).map_err(|source| AppError::Dbc { path: name.clone(), source })?;
            Ok((db, name))
        }
        None => {
            let name = "<embedded can-protocol/dbc/tvc_bench.dbc>".to_string();
            let db =
                Database::from_dbc_str(TVC_BENCH_DBC).map_err(|source| AppError::Dbc { path: name.clone(), source })?;
            Ok((db, name))
        }
    }
}
