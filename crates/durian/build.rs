//! Records the git commit the binary was built from (`DURIAN_GIT_COMMIT`, written into the
//! metadata of every table `durian collect` writes). An explicit `DURIAN_GIT_COMMIT` in the
//! environment wins; without git or a repository it is `unknown`. Uncommitted changes are
//! not detected (that would rebuild the binary on every edit).

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
        .filter(|s| !s.is_empty())
}

fn main() {
    println!("cargo:rerun-if-env-changed=DURIAN_GIT_COMMIT");
    let commit = std::env::var("DURIAN_GIT_COMMIT")
        .ok()
        .or_else(|| git(&["rev-parse", "HEAD"]))
        .unwrap_or_else(|| "unknown".into());
    // Rebuild when HEAD moves (a commit, a checkout); paths work in worktrees too.
    if let Some(p) = git(&["rev-parse", "--git-path", "HEAD"]) {
        println!("cargo:rerun-if-changed={p}");
    }
    if let Some(r) = git(&["symbolic-ref", "-q", "HEAD"]) {
        if let Some(p) = git(&["rev-parse", "--git-path", &r]) {
            println!("cargo:rerun-if-changed={p}");
        }
    }
    println!("cargo:rustc-env=DURIAN_GIT_COMMIT={commit}");
}
