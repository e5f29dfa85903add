//! A run directory written atomically (batch runs): everything goes into a temporary sibling
//! (`.NAME.partial`), renamed to NAME at the end, so a run killed half-way leaves no NAME
//! that looks complete, and the next run of it starts afresh.

use std::path::{Path, PathBuf};

use crate::error::AppError;

/// Where a run writes, and where it ends up.
#[derive(Debug)]
pub(crate) struct RunDir {
    /// Where the files are written now.
    pub(crate) path: PathBuf,
    /// The final name (the same as `path` when not atomic).
    target: PathBuf,
}

fn output(dir: &Path, e: impl std::fmt::Display) -> AppError {
    AppError::Output(format!("--out {}: {e}", dir.display()))
}

/// The temporary name of `target` while its run writes.
pub(crate) fn partial_name(target: &Path) -> PathBuf {
    let name = target.file_name().map_or_else(|| "run".into(), |n| n.to_string_lossy().into_owned());
    target.with_file_name(format!(".{name}.partial"))
}

impl RunDir {
    /// Prepare `target`: in place (created when missing) or, `atomic`, in a fresh temporary
    /// sibling (a left-over one from a killed run is removed). An existing `target` that is
    /// neither empty nor a run directory (no `config.toml`) is refused rather than replaced.
    pub(crate) fn prepare(target: &Path, atomic: bool) -> Result<RunDir, AppError> {
        if !atomic {
            std::fs::create_dir_all(target).map_err(|e| output(target, e))?;
            return Ok(RunDir { path: target.to_path_buf(), target: target.to_path_buf() });
        }
        if target.exists() {
            let empty = std::fs::read_dir(target).map_err(|e| output(target, e))?.next().is_none();
            if !empty && !target.join("config.toml").is_file() {
                return Err(output(target, "exists and is not a run directory; not replacing it"));
            }
        }
        if let Some(parent) = target.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(|e| output(target, e))?;
        }
        let partial = partial_name(target);
        if partial.exists() {
            std::fs::remove_dir_all(&partial).map_err(|e| output(&partial, e))?;
        }
        std::fs::create_dir(&partial).map_err(|e| output(&partial, e))?;
        Ok(RunDir { path: partial, target: target.to_path_buf() })
    }

    /// Put the finished directory at its final name (replacing an earlier run of it).
    pub(crate) fn commit(self) -> Result<PathBuf, AppError> {
        if self.path != self.target {
            if self.target.exists() {
                std::fs::remove_dir_all(&self.target).map_err(|e| output(&self.target, e))?;
            }
            std::fs::rename(&self.path, &self.target).map_err(|e| output(&self.target, e))?;
        }
        Ok(self.target)
    }
}
