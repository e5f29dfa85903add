//! `tvc-fmu`: package the FMUs. `cargo run --release -p tvc-fmu -- fmu [--out DIR]` builds
//! this crate's library with it and writes DIR/tvc_stand.fmu and DIR/tvc_vehicle.fmu
//! (default DIR: target/fmu next to the library); `tvc-fmu description stand|vehicle`
//! prints a model description.

use std::path::PathBuf;
use std::process::ExitCode;

use tvc_fmu::package::{library_extension, write_fmu};
use tvc_fmu::variables::Variant;

const USAGE: &str = "usage: tvc-fmu fmu [--out DIR] [--lib PATH]\n       tvc-fmu description stand|vehicle";

fn main() -> ExitCode {
    match run(std::env::args().skip(1).collect()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(why) => {
            eprintln!("tvc-fmu: error: {why}");
            ExitCode::from(2)
        }
    }
}

fn run(args: Vec<String>) -> Result<(), String> {
    let exe = std::env::current_exe().map_err(|e| format!("cannot locate myself: {e}"))?;
    let exe_dir = exe.parent().ok_or("no directory of the executable")?.to_path_buf();
    match args.first().map(String::as_str) {
        Some("fmu") => {
            // Cargo puts the cdylib beside the binary it built with it.
            let mut lib = exe_dir.join(format!("libtvc_fmu.{}", library_extension()));
            let mut out = exe_dir.parent().unwrap_or(&exe_dir).join("fmu");
            let mut rest = args[1..].iter();
            while let Some(flag) = rest.next() {
                let value = rest.next().ok_or_else(|| format!("{flag} needs a value\n{USAGE}"))?;
                match flag.as_str() {
                    "--out" => out = PathBuf::from(value),
                    "--lib" => lib = PathBuf::from(value),
                    _ => return Err(format!("unknown option {flag}\n{USAGE}")),
                }
            }
            for variant in Variant::ALL {
                println!("{}", write_fmu(variant, &lib, &out)?.display());
            }
            Ok(())
        }
        Some("description") => {
            let variant = match args.get(1).map(String::as_str) {
                Some("stand") => Variant::Stand,
                Some("vehicle") => Variant::Vehicle,
                _ => return Err(USAGE.into()),
            };
            print!("{}", tvc_fmu::description::model_description(variant)?);
            Ok(())
        }
        _ => Err(USAGE.into()),
    }
}
