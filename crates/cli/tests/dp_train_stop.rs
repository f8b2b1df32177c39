//! `drdp dp train` stopped by SIGTERM (a Slurm preemption, `scancel`) checkpoints and exits
//! with a one-line message; `--resume` then finishes the run to the same weights, training
//! state and metrics as a run never stopped (the diffusion `Runner`, issue 18).
mod common;
use common::{root, run_ok};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn drdp() -> Command {
    Command::new(env!("CARGO_BIN_EXE_drdp"))
}

fn train(ds: &Path, cfg: &Path, out: &Path) -> Command {
    let mut c = drdp();
    c.args([
        "dp",
        "train",
        "--seed",
        "2",
        "--threads",
        "1",
        "--checkpoint-every",
        "50",
    ])
    .arg("--dataset")
    .arg(ds)
    .arg("--config")
    .arg(cfg)
    .arg("--out")
    .arg(out);
    c
}

fn losses(out: &Path) -> Vec<(u64, f64)> {
    std::fs::read_to_string(out.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            (v["step"].as_u64().unwrap(), v["loss"].as_f64().unwrap())
        })
        .collect()
}

#[test]
fn a_stopped_run_resumes_to_the_bytes_of_an_unstopped_one() {
    let dir = std::env::temp_dir().join(format!("drdp-dp-stop-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let ds = dir.join("ds");
    run_ok(
        drdp()
            .args(["collect", "--setup", "none", "--size", "600", "--envs", "4"])
            .args(["--threads", "1", "--out"])
            .arg(&ds)
            .arg("--expert")
            .arg(root().join("models/expert-h1")),
    );
    let cfg = dir.join("dp.toml");
    std::fs::write(
        &cfg,
        "batch = 16\nsteps = 1500\nwarmup_steps = 5\nlearning_rate = 1e-3\ndiffusion_steps = 10\n\
         [model]\nd_model = 32\nheads = 2\nlayers = 1\nff_dim = 64\n",
    )
    .unwrap();
    let whole = dir.join("whole");
    run_ok(&mut train(&ds, &cfg, &whole));

    let cut = dir.join("cut");
    let child = train(&ds, &cfg, &cut)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Stop it once it has checkpointed at least once and is well short of the end.
    let t0 = Instant::now();
    while !cut.join("train_state.json").exists() {
        assert!(t0.elapsed() < Duration::from_secs(120), "no checkpoint");
        std::thread::sleep(Duration::from_millis(20));
    }
    // SAFETY: sending SIGTERM to our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    let last = stderr.trim().lines().last().unwrap_or("");
    assert!(
        last.contains("stopped by SIGTERM after step") && last.contains("--resume"),
        "{stderr}"
    );
    assert!(!cut.join("train_done.json").exists());
    let stopped_at = losses(&cut).len();
    assert!(stopped_at < 1500, "stopped at {stopped_at}");

    run_ok(train(&ds, &cfg, &cut).arg("--resume"));
    assert!(cut.join("train_done.json").exists());
    for f in [
        "model.safetensors",
        "config.json",
        "train_state.safetensors",
        "train_state.json",
    ] {
        assert!(
            std::fs::read(whole.join(f)).unwrap() == std::fs::read(cut.join(f)).unwrap(),
            "{f} differs after stop and resume"
        );
    }
    let (a, b) = (losses(&whole), losses(&cut));
    assert_eq!(a.len(), 1500);
    assert_eq!(a, b, "every step logged once, with the same loss");
    assert!(!cut.join(".lock").exists() && !cut.join(".commit.json").exists());
    std::fs::remove_dir_all(&dir).ok();
}
