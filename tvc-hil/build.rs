//! The git revision the binary is built from, for `tvc-hil --version` ("unknown" outside a
//! git checkout, e.g. from a source archive).
use std::process::Command;

fn main() {
    let git = |args: &[&str]| {
        Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let revision = git(&["rev-parse", "--short=12", "HEAD"]).unwrap_or_else(|| "unknown".to_string());
    println!("cargo:rustc-env=TVC_HIL_GIT_REVISION={revision}");
    // A new commit or checkout changes HEAD or the ref it names.
    // (Only paths that exist: a missing one would make Cargo rerun this on every build.)
    // In a linked worktree the branch refs live in the common directory, not in the git dir.
    for dir in [git(&["rev-parse", "--git-dir"]), git(&["rev-parse", "--git-common-dir"])].into_iter().flatten() {
        for path in ["HEAD", "refs", "packed-refs"].map(|p| format!("{dir}/{p}")) {
            if std::path::Path::new(&path).exists() {
                println!("cargo:rerun-if-changed={path}");
            }
        }
    }
}
