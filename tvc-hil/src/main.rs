//! `tvc-hil`: the command line of the bench.
#![deny(missing_docs, missing_debug_implementations)]

use std::process::ExitCode;

use clap::{CommandFactory, Parser};

mod campaign;
mod cli;
mod config_cmd;
mod cyclictest;
mod error;
mod latency;
mod manifest;
mod metrics;
mod overrides;
mod plan;
mod run;
mod rundir;
mod summary;

use cli::{CampaignCommand, Cli, Command};
use error::AppError;

fn main() -> ExitCode {
    let cli = Cli::parse();
    match dispatch(cli) {
        Ok(code) => code,
        Err(err) => {
            eprintln!("tvc-hil: error: {err}");
            ExitCode::from(2)
        }
    }
}

/// Run the command line; returns the process exit code.
fn dispatch(cli: Cli) -> Result<ExitCode, AppError> {
    match cli.command {
        Command::Run(args) => run::run(args),
        Command::Latency(args) => crate::latency::run(args),
        Command::Report(args) => {
            let out = summary::write_report(&args.run_dir)?;
            println!("report: {} and {}", out.html.display(), out.json.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Config(command) => config_cmd::run(command),
        Command::Campaign(CampaignCommand::Plan { spec, out }) => {
            let manifest = campaign::plan(&spec, &out)?;
            println!("campaign: planned {}", manifest.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Campaign(CampaignCommand::Report { dir }) => {
            let (html, json) = campaign::write_report(&dir)?;
            println!("campaign report: {} and {}", html.display(), json.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Campaign(CampaignCommand::Run { dir, workers }) => {
            let workers =
                workers.map_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()), |n| n as usize);
            let (ran, skipped, [passed, failed, errors, pending]) = campaign::run_campaign(&dir, workers)?;
            println!(
                "campaign: {ran} runs now, {skipped} complete before; {passed} passed, {failed} failed their \
                 criteria, {errors} could not run, {pending} pending; table {}",
                dir.join("campaign.csv").display()
            );
            Ok(if errors + pending > 0 { ExitCode::from(1) } else { ExitCode::SUCCESS })
        }
        Command::Completions { shell } => {
            clap_complete::generate(shell, &mut Cli::command(), "tvc-hil", &mut std::io::stdout());
            Ok(ExitCode::SUCCESS)
        }
        Command::Man => {
            clap_mangen::Man::new(Cli::command())
                .render(&mut std::io::stdout())
                .map_err(|e| AppError::Output(format!("writing the man page: {e}")))?;
            Ok(ExitCode::SUCCESS)
        }
    }
}
