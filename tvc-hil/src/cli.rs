//! The command line: subcommands and their options (clap).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};
use hil_core::ClockKind;
use hil_core::OverrunPolicy;

/// The version `--version` prints: the crate's, and the git revision built from.
pub const VERSION: &str = concat!(env!("CARGO_PKG_VERSION"), " (git ", env!("TVC_HIL_GIT_REVISION"), ")");

/// What every command's exit status means (in `--help` and the man page).
pub const EXIT_CODES: &str = "Exit codes:
  0  success (a manifest run: it passed its criteria)
  1  a manifest run that finished but failed its criteria (metrics.json says which)
  2  a bad configuration, command line, DBC, mapping or bus (the message names it)
  3  `run` stopped early: a stepped run without SYNC for the sync timeout before its
     duration, or the overrun policy halted a realtime run";

/// Hardware-in-the-loop bench simulator for the electro-mechanical actuators of a
/// rocket engine's thrust vector control, over SocketCAN.
#[derive(Debug, Parser)]
#[command(name = "tvc-hil", version = VERSION, about, long_about = None, after_help = EXIT_CODES)]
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
    Latency(LatencyArgs),
    /// Write report.html (self-contained, plots inline) and report.json for a run directory.
    Report(ReportArgs),
    /// Check a configuration, mapping or scenario file, show the effective configuration, or
    /// print the files' JSON Schemas and key reference.
    #[command(subcommand)]
    Config(ConfigCommand),
    /// Monte-Carlo campaigns: plan a spec into a manifest, run it on this machine's cores.
    #[command(subcommand)]
    Campaign(CampaignCommand),
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell) on stdout, e.g.
    /// `tvc-hil completions bash > /etc/bash_completion.d/tvc-hil`.
    Completions {
        /// The shell.
        #[arg(value_enum)]
        shell: clap_complete::Shell,
    },
    /// Print the man page (roff) on stdout, made from the same definition as `--help`, e.g.
    /// `tvc-hil man > tvc-hil.1; man ./tvc-hil.1`.
    Man,
}

/// `tvc-hil config` subcommands.
#[derive(Debug, Subcommand)]
pub enum ConfigCommand {
    /// Check FILE as `run` would, listing every error against the schema at once (file, key,
    /// reason, allowed values); a file that passes is then loaded and, for a configuration,
    /// its bench built (DBC, mapping, models). Exit 0 when it is fine, 2 when it is not.
    Check {
        /// The file.
        #[arg(value_name = "FILE")]
        file: std::path::PathBuf,
        /// What FILE is (default: told by its tables: only `[[rx]]`/`[[tx]]` is a mapping,
        /// only `[[fault]]` a scenario, anything else a configuration).
        #[arg(long, value_enum)]
        kind: Option<FileKindArg>,
    },
    /// Print the effective configuration of FILE (default: the embedded one) as TOML, every
    /// default filled in. Optional tables left out stay out: their absence means none.
    Show {
        /// The configuration file.
        #[arg(value_name = "FILE")]
        file: Option<std::path::PathBuf>,
    },
    /// Print the JSON Schema of a file kind (as shipped in schemas/).
    Schema {
        /// Which file.
        #[arg(value_enum, default_value = "config")]
        kind: FileKindArg,
    },
    /// Print the reference of every key (Markdown, as docs/config-reference.md).
    Reference,
}

/// `tvc-hil campaign` subcommands (see docs/campaigns.md).
#[derive(Debug, Subcommand)]
pub enum CampaignCommand {
    /// Check SPEC (a TOML campaign spec), draw every run's values, check each run's
    /// configuration as `run` would, and write DIR: spec.toml, base.toml, the profile and
    /// manifest.jsonl (a header line, then one line per run with its index, seed and values).
    Plan {
        /// The campaign spec.
        #[arg(value_name = "SPEC")]
        spec: PathBuf,
        /// The campaign directory.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
    /// Run DIR's runs not yet complete, each as `tvc-hil run --manifest DIR/manifest.jsonl
    /// --index N` in a child process, WORKERS at a time; a run that fails or crashes is
    /// recorded in DIR/errors/ and the others go on; then write DIR/campaign.csv. Exit 0 when
    /// every run completed (passed or failed its criteria), 1 when some could not.
    Run {
        /// The campaign directory (written by `campaign plan`).
        #[arg(value_name = "DIR")]
        dir: PathBuf,
        /// Runs at a time (default: the CPUs available).
        #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=4096))]
        workers: Option<u64>,
    },
    /// Write DIR/report.html (self-contained) and DIR/report.json: the pass rate with its
    /// 95 % Wilson interval, each metric's percentiles, histogram and rank correlation
    /// (Spearman) with each input, the worst runs of each criterion with the command that
    /// re-runs each alone; and DIR/campaign.csv.
    Report {
        /// The campaign directory.
        #[arg(value_name = "DIR")]
        dir: PathBuf,
    },
}

/// The files with a schema.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum FileKindArg {
    /// A bench configuration (`--config`).
    Config,
    /// A protocol mapping (`[bus] mapping`).
    Mapping,
    /// A fault scenario (`--scenario`).
    Scenario,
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
    /// `realtime` (absolute deadlines), `stepped` (one period per SYNC frame) or `batch` (as
    /// fast as the CPU allows, loopback only, the stand-in played on the loop's thread; the
    /// same results as `stepped`).
    #[arg(long, value_parser = clock_parser())]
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
    /// Override a configuration key, typed and checked as the same key in the file
    /// (`--set actuator.0.transmission.coulomb_n=310`; a number picks an `[[actuator]]`);
    /// repeatable, applied in order after a manifest's values.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// A scripted command profile for the stand-in, instead of `[standin] steps`: a TOML file
    /// of `[[command]]` tables (`t_s`, `pitch_deg`, `yaw_deg`; optional `throttle`,
    /// `engine_on`, `legs_deploy` send TVC_VEHICLE_CMD), each held until the next.
    #[arg(long, value_name = "FILE")]
    pub profile: Option<PathBuf>,
    /// Run one run of a campaign manifest (`tvc-hil campaign plan`): its base configuration,
    /// values, duration, profile and criteria, on the batch clock, into DIR/runs/NNNNNN
    /// beside the manifest unless --out; exit 1 when it fails the criteria.
    #[arg(long, value_name = "FILE")]
    pub manifest: Option<PathBuf>,
    /// The manifest's run to run (default: SLURM_ARRAY_TASK_ID, else JOB_COMPLETION_INDEX).
    #[arg(long, value_name = "N", requires = "manifest")]
    pub index: Option<u64>,
}

/// `realtime` or `stepped`, listed in `--help` and in the error for anything else.
fn clock_parser() -> impl clap::builder::TypedValueParser<Value = ClockKind> {
    use clap::builder::TypedValueParser as _;
    clap::builder::PossibleValuesParser::new(ClockKind::NAMES.map(|(name, _)| name))
        .map(|name| name.parse::<ClockKind>().expect("one of the possible values"))
}

/// Options of `tvc-hil latency`.
#[derive(Debug, Args)]
pub struct LatencyArgs {
    /// How long each of the two measurements runs in all, s (whole seconds, as cyclictest takes).
    #[arg(long, value_name = "S", default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=86_400))]
    pub duration: u64,
    /// Turns each takes (at most one per second of duration).
    #[arg(long, value_name = "N", default_value_t = 5, value_parser = clap::value_parser!(u64).range(1..=1000))]
    pub rounds: u64,
    /// Loop period, µs.
    #[arg(long, value_name = "US", default_value_t = 1000, value_parser = clap::value_parser!(u64).range(10..=1_000_000))]
    pub period_us: u64,
    /// SCHED_FIFO priority 1..99 of both; 0 runs both at normal priority.
    #[arg(long, value_name = "N", default_value_t = 80, value_parser = clap::value_parser!(u8).range(0..=99))]
    pub priority: u8,
    /// Pin both to this CPU.
    #[arg(long, value_name = "N")]
    pub cpu: Option<usize>,
    /// Spin the last N µs before each deadline (the loop only: cyclictest has no such mode).
    #[arg(long, value_name = "US", default_value_t = 0)]
    pub busy_wait_us: u64,
    /// Skip cyclictest (only the loop is measured).
    #[arg(long)]
    pub no_cyclictest: bool,
    /// Write summary.json, histograms.json, cyclictest.json and the report here.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}
