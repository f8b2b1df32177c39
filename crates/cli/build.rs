//! The binary's build script: the shared one (rpath, assets) plus the git commit the binary
//! is built from, embedded as DRDP_COMMIT (`drdp --version`, and every study stage's timing
//! line) so results name the code that produced them. Outside a git checkout it is "unknown";
//! changes not yet committed are not flagged. Only this crate embeds it, so a commit relinks
//! the binary without rebuilding the libraries.
#[path = "../../build/rpath.rs"]
mod shared;

use std::process::Command;

fn main() {
    shared::main();
    let git = |args: &[&str]| -> Option<String> {
        let out = Command::new("git").args(args).output().ok()?;
        out.status
            .success()
            .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
    };
    let commit = git(&["rev-parse", "--short=12", "HEAD"]).unwrap_or_else(|| "unknown".into());
    println!("cargo::rustc-env=DRDP_COMMIT={commit}");
    // Rebuild when HEAD moves (a commit or a checkout).
    if let Some(dir) = git(&["rev-parse", "--absolute-git-dir"]) {
        println!("cargo::rerun-if-changed={dir}/HEAD");
        if let Some(r) = git(&["symbolic-ref", "-q", "HEAD"]) {
            println!("cargo::rerun-if-changed={dir}/{r}");
        }
    }
}
