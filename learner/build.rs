//! Records where this learner binary came from, for the provenance that config.json
//! and eval.json carry (`learner::provenance`): the git commit it was built from,
//! whether the checkout had uncommitted changes, and the compiler's version. Outside
//! a git checkout (a source tarball) the commit is `unknown`.
//!
//! "Dirty" means uncommitted changes to what the binaries are built from (the
//! crates' sources and manifests, `Cargo.lock`; not tests, scripts or docs). The
//! script reruns when the checkout moves (HEAD, the index, the refs) or any of
//! those sources changes, so the flag is the build's own.

use std::path::{Path, PathBuf};
use std::process::Command;

/// What the binaries are built from, relative to the workspace root.
const BUILD_INPUTS: [&str; 10] = [
    "Cargo.toml",
    "Cargo.lock",
    "sim/src",
    "sim/data",
    "sim/Cargo.toml",
    "shared",
    "learner/src",
    "learner/Cargo.toml",
    "actor/src",
    "actor/Cargo.toml",
];

fn main() {
    let manifest_dir = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_default());
    let workspace = manifest_dir.parent().unwrap_or(&manifest_dir).to_path_buf();

    let git = |args: &[&str]| -> Option<String> {
        let output = Command::new("git")
            .arg("-C")
            .arg(&workspace)
            .args(args)
            .output()
            .ok()?;
        output
            .status
            .success()
            .then(|| String::from_utf8_lossy(&output.stdout).trim().to_string())
    };
    let commit = git(&["rev-parse", "HEAD"]).filter(|c| !c.is_empty());
    let mut status = vec!["status", "--porcelain", "--untracked-files=no", "--"];
    status.extend(BUILD_INPUTS);
    let dirty = commit
        .as_ref()
        .and_then(|_| git(&status).map(|s| !s.is_empty()));
    println!(
        "cargo:rustc-env=PRIORNAV_GIT_COMMIT={}",
        commit.as_deref().unwrap_or("unknown")
    );
    println!(
        "cargo:rustc-env=PRIORNAV_GIT_DIRTY={}",
        match dirty {
            Some(true) => "true",
            Some(false) => "false",
            None => "unknown",
        }
    );

    let rustc = std::env::var_os("RUSTC").unwrap_or_else(|| "rustc".into());
    let rustc_version = Command::new(rustc)
        .arg("--version")
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".to_string());
    println!("cargo:rustc-env=PRIORNAV_RUSTC_VERSION={rustc_version}");

    if let Some(git_dir) = git(&["rev-parse", "--absolute-git-dir"]) {
        let git_dir = Path::new(&git_dir);
        for name in ["HEAD", "index", "refs", "packed-refs"] {
            println!("cargo:rerun-if-changed={}", git_dir.join(name).display());
        }
    }
    for source in BUILD_INPUTS {
        println!(
            "cargo:rerun-if-changed={}",
            workspace.join(source).display()
        );
    }
}
