//! `tvc-hil`: the command line of the bench.
use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = vehicle_loop::app::Cli::parse();
    match vehicle_loop::app::main(cli) {
        Ok(code) => code,
        Err(err) => {
            eprintln!("tvc-hil: error: {err}");
            ExitCode::from(2)
        }
    }
}
