//! Embeds the source commit (`KAPPA_GIT_COMMIT`) for the provenance of every stored file
//! (`kappa_store::layout::build_commit`, which the runner and the report both call): the commit
//! the binary was built from, not whatever repository it later runs in.

use std::path::PathBuf;
use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_owned())
}

fn main() {
    let commit = git(&["rev-parse", "HEAD"]).unwrap_or_default();
    println!("cargo:rustc-env=KAPPA_GIT_COMMIT={commit}");
    // Rebuilt when HEAD moves: the HEAD file (a checkout), the branch's ref (a commit) and
    // packed-refs, in the worktree's and the common git directory.
    if let (Some(dir), Some(common)) = (git(&["rev-parse", "--git-dir"]), git(&["rev-parse", "--git-common-dir"])) {
        let (dir, common) = (PathBuf::from(dir), PathBuf::from(common));
        println!("cargo:rerun-if-changed={}", dir.join("HEAD").display());
        println!("cargo:rerun-if-changed={}", common.join("packed-refs").display());
        if let Some(branch) = git(&["symbolic-ref", "-q", "HEAD"]) {
            println!("cargo:rerun-if-changed={}", common.join(branch).display());
        }
    }
}
