//! `tvc-hil campaign run DIR`: the runs not yet complete, on a pool of worker threads, each
//! starting this binary as a child process for one run (`run --manifest M --index N`, its
//! output in `logs/NNNNNN.log`). A complete run (its `metrics.json` there) is skipped, so a
//! campaign stopped half-way resumes; a run that fails or crashes gets its reason in
//! `errors/NNNNNN.txt` and the others go on.

use std::collections::VecDeque;
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::Mutex;

use crate::error::AppError;
use crate::manifest::Manifest;

use super::table::{error_file, status, write_table, Status};
use super::{sha256_hex, MANIFEST, SPEC};

/// Read DIR's manifest and check it against the spec beside it.
pub(crate) fn open(dir: &Path) -> Result<Manifest, AppError> {
    let manifest = Manifest::read(&dir.join(MANIFEST))?;
    let spec = dir.join(SPEC);
    let text = std::fs::read(&spec).map_err(|e| AppError::Usage(format!("{}: cannot read: {e}", spec.display())))?;
    if sha256_hex(&text) != manifest.header.spec_sha256 {
        return Err(AppError::Usage(format!(
            "{}: the manifest does not match its spec (planned from another {}); plan the campaign again",
            dir.display(),
            SPEC
        )));
    }
    Ok(manifest)
}

/// Why a child run failed, from its exit status and the end of its log.
fn reason(status: std::process::ExitStatus, log: &Path) -> String {
    use std::os::unix::process::ExitStatusExt;
    let last = std::fs::read_to_string(log)
        .ok()
        .and_then(|t| t.lines().rev().find(|l| !l.trim().is_empty()).map(str::to_string))
        .unwrap_or_default();
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exit code {code}: {last}"),
        (None, Some(signal)) => format!("killed by signal {signal}: {last}"),
        _ => format!("ended without a status: {last}"),
    }
}

fn run_one(exe: &Path, dir: &Path, index: u64) -> Result<(), String> {
    let log_path = dir.join("logs").join(format!("{index:06}.log"));
    let log = std::fs::File::create(&log_path).map_err(|e| format!("{}: {e}", log_path.display()))?;
    let err = log.try_clone().map_err(|e| e.to_string())?;
    let status = Command::new(exe)
        .args(["run", "--manifest"])
        .arg(dir.join(MANIFEST))
        .args(["--index", &index.to_string()])
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("JOB_COMPLETION_INDEX")
        .stdin(Stdio::null())
        .stdout(log)
        .stderr(err)
        .status()
        .map_err(|e| format!("cannot start {}: {e}", exe.display()))?;
    // 0: passed, 1: failed its criteria; both leave a complete run directory.
    match (status.code(), super::table::status(dir, index)) {
        (Some(0 | 1), Status::Passed(_) | Status::Failed(_)) => Ok(()),
        _ => Err(reason(status, &log_path)),
    }
}

/// Run DIR's pending runs on `workers` processes at a time; then write `campaign.csv`.
/// Returns (ran now, skipped as complete, counts passed/failed/error/pending).
pub(crate) fn run_campaign(dir: &Path, workers: usize) -> Result<(usize, usize, [usize; 4]), AppError> {
    let manifest = open(dir)?;
    let exe = std::env::current_exe().map_err(|e| AppError::Output(format!("cannot find this binary: {e}")))?;
    for sub in ["logs", "errors", "runs"] {
        std::fs::create_dir_all(dir.join(sub)).map_err(|e| AppError::Output(format!("{}: {e}", dir.display())))?;
    }
    let pending: VecDeque<u64> = manifest
        .runs
        .iter()
        .map(|r| r.index)
        .filter(|&i| !matches!(status(dir, i), Status::Passed(_) | Status::Failed(_)))
        .collect();
    let (todo, skipped) = (pending.len(), manifest.runs.len() - pending.len());
    let queue = Mutex::new(pending);
    std::thread::scope(|scope| {
        for _ in 0..workers.max(1) {
            scope.spawn(|| loop {
                let Some(index) = queue.lock().expect("no worker panics holding it").pop_front() else { break };
                let _ = std::fs::remove_file(error_file(dir, index));
                if let Err(why) = run_one(&exe, dir, index) {
                    let _ = std::fs::write(error_file(dir, index), format!("{why}\n"));
                    eprintln!("campaign: run {index}: {why}");
                }
            });
        }
    });
    let counts = write_table(dir, &manifest)?;
    Ok((todo, skipped, counts))
}
