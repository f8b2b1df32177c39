//! What several CLI tests share: the tiny study preset and running a command that must succeed.
#![allow(dead_code)]
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A study of 2 setups × 1 size (600 transitions) × 1 seed on the flat target with a tiny
/// diffusion policy trained `dp_steps` steps; `extra` is appended to the preset (e.g. a
/// `[slurm]` table).
pub fn tiny_preset(dir: &Path, dp_steps: u32, extra: &str) -> PathBuf {
    std::fs::write(
        dir.join("dp.toml"),
        format!(
            "batch = 16\nsteps = {dp_steps}\nwarmup_steps = 5\nlearning_rate = 1e-3\ndiffusion_steps = 10\n\
             [model]\nd_model = 32\nheads = 2\nlayers = 1\nff_dim = 64\n"
        ),
    )
    .unwrap();
    let p = dir.join("study.toml");
    std::fs::write(
        &p,
        format!(
            "name = \"tiny\"\nexpert = \"{}\"\nsetups = [\"none\", \"all\"]\nsizes = [\"600\"]\n\
             seeds = [1]\ntargets = [\"flat\"]\n\
             [collect]\nenvs = 8\nthreads = 1\ntransitions_per_file = 200\n\
             [dp]\nconfig = \"dp.toml\"\nthreads = 1\n\
             [eval]\nenvs = 2\nddim_steps = 2\nthreads = 1\n{extra}",
            root().join("models/expert-h1-wip").display()
        ),
    )
    .unwrap();
    p
}

/// Runs `cmd`, failing the test with its stderr unless it succeeds.
pub fn run_ok(cmd: &mut Command) -> Output {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{cmd:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}
