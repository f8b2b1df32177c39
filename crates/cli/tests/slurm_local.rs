//! The study on a real (one-node) Slurm: `scripts/slurm-local.sh` brings up MUNGE, slurmctld
//! and slurmd under a temp folder; a tiny preset goes through `drdp study --slurm` and
//! `submit.sh`; its results must equal a local `drdp study` byte for byte. Then the failure
//! path: one training task is cancelled mid-run (SIGTERM: the training checkpoints), the chain
//! behind it is cancelled, `--status` shows the failure, `submit.sh` again submits only what is
//! missing, and the results are still identical — with no stage run twice.
//!
//! Needs Debian's `slurm-wlm` and `munge` (`apt-get install slurm-wlm munge`) and root;
//! without them it says so and passes, unless DRDP_REQUIRE_SLURM=1. `make slurm-test` runs it
//! alone with its output.
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

mod common;
use common::{root, run_ok, tiny_preset};

fn have(tool: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {tool}")])
        .output()
        .is_ok_and(|o| o.status.success())
}

fn sh(conf: &Path, script: &str) -> (bool, String) {
    let out = Command::new("bash")
        .args(["-c", script])
        .env("SLURM_CONF", conf)
        .output()
        .unwrap();
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    (out.status.success(), text)
}

fn sha256(p: &Path) -> String {
    let out = Command::new("sha256sum").arg(p).output().unwrap();
    String::from_utf8_lossy(&out.stdout)
        .split_whitespace()
        .next()
        .unwrap_or("")
        .to_string()
}

/// Waits until none of the jobs `submit.sh` recorded is queued or running.
fn wait_idle(conf: &Path, jobs: &Path, limit: Duration) {
    let t0 = Instant::now();
    loop {
        let ids = std::fs::read_to_string(jobs)
            .unwrap()
            .trim()
            .replace('\n', ",");
        let (_, q) = sh(conf, &format!("squeue -h -o '%i %T' -j {ids} 2>/dev/null"));
        if q.trim().is_empty() {
            return;
        }
        assert!(
            t0.elapsed() < limit,
            "jobs still queued after {limit:?}: {q}"
        );
        std::thread::sleep(Duration::from_millis(500));
    }
}

struct Cluster(PathBuf);
impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new("bash")
            .arg(root().join("scripts/slurm-local.sh"))
            .arg("down")
            .arg(&self.0)
            .output();
    }
}

#[test]
fn the_study_on_slurm_equals_the_local_run_and_survives_a_cancelled_task() {
    let tools = [
        "munged",
        "mungekey",
        "slurmctld",
        "slurmd",
        "sbatch",
        "squeue",
        "scancel",
    ];
    let missing: Vec<&str> = tools.iter().copied().filter(|t| !have(t)).collect();
    let root_user = Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| o.stdout.trim_ascii() == b"0");
    if !missing.is_empty() || !root_user {
        assert!(
            std::env::var("DRDP_REQUIRE_SLURM").as_deref() != Ok("1"),
            "DRDP_REQUIRE_SLURM=1 but Slurm cannot run here (missing: {missing:?}, root: {root_user})"
        );
        eprintln!(
            "skipped: needs root and `apt-get install slurm-wlm munge` (missing: {missing:?})"
        );
        return;
    }
    let exe = env!("CARGO_BIN_EXE_drdp");
    let d = std::env::temp_dir().join(format!("drdp-slurm-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    // A training long enough (1500 steps, a few seconds) to be cancelled mid-run.
    let preset = tiny_preset(
        &d,
        1500,
        "[slurm]\ncpus_per_task = 1\nmem = \"1G\"\ncollect_time = \"00:10:00\"\n\
         train_time = \"00:10:00\"\neval_time = \"00:10:00\"\ntrain_gpus = 0\n",
    );

    // The cluster, on ports of its own.
    let cl = d.join("cluster");
    let port = 20000 + 2 * (std::process::id() % 5000);
    let up = Command::new("bash")
        .arg(root().join("scripts/slurm-local.sh"))
        .arg("up")
        .arg(&cl)
        .env("DRDP_SLURM_PORT", port.to_string())
        .output()
        .unwrap();
    let _cluster = Cluster(cl.clone());
    assert!(
        up.status.success(),
        "slurm-local.sh up failed: {}",
        String::from_utf8_lossy(&up.stderr)
    );
    let conf = cl.join("slurm.conf");
    eprintln!("{}", String::from_utf8_lossy(&up.stderr).trim());

    // The local run: the reference.
    let local = d.join("local");
    run_ok(
        Command::new(exe)
            .args(["study", "--json", "--preset"])
            .arg(&preset)
            .arg("--out")
            .arg(&local),
    );
    let want = sha256(&local.join("results.csv"));
    eprintln!("local run: results.csv sha256 {want}");

    // A: straight through.
    let (a, sa) = (d.join("a"), d.join("slurm-a"));
    let gen = |out: &Path, scripts: &Path| {
        run_ok(
            Command::new(exe)
                .args(["study", "--preset"])
                .arg(&preset)
                .arg("--out")
                .arg(out)
                .arg("--slurm")
                .arg(scripts),
        );
        for kind in ["collect", "train", "eval", "merge"] {
            let f = scripts.join(format!("{kind}.sbatch"));
            let (ok, text) = sh(
                &conf,
                &format!("bash -n '{0}' && sbatch --test-only '{0}'", f.display()),
            );
            assert!(ok, "{kind}.sbatch: {text}");
        }
    };
    let submit = |scripts: &Path, what: &str| {
        let (ok, text) = sh(
            &conf,
            &format!("bash '{}'", scripts.join("submit.sh").display()),
        );
        assert!(ok, "submit.sh: {text}");
        eprintln!("{what}:\n{}", text.trim());
        text
    };
    gen(&a, &sa);
    submit(&sa, "run A submitted");
    wait_idle(&conf, &sa.join("jobs.txt"), Duration::from_secs(600));
    let got = sha256(&a.join("results.csv"));
    eprintln!("run A: results.csv sha256 {got}");
    assert_eq!(got, want, "Slurm results differ from the local run's");

    // B: one training task cancelled mid-run, then resubmitted.
    let (b, sb) = (d.join("b"), d.join("slurm-b"));
    gen(&b, &sb);
    submit(&sb, "run B submitted");
    let t0 = Instant::now();
    let task = loop {
        let (_, r) = sh(&conf, "squeue -h -t R -n drdp-tiny-train -o %i");
        if let Some(t) = r.lines().next().filter(|t| !t.is_empty()) {
            break t.to_string();
        }
        assert!(
            t0.elapsed() < Duration::from_secs(300),
            "no training task started"
        );
        std::thread::sleep(Duration::from_millis(200));
    };
    // Let it train a little, so a checkpoint mid-run is what the cancel leaves.
    std::thread::sleep(Duration::from_secs(2));
    let (ok, text) = sh(&conf, &format!("scancel {task}"));
    assert!(ok, "scancel: {text}");
    eprintln!("cancelled training task {task}");
    wait_idle(&conf, &sb.join("jobs.txt"), Duration::from_secs(600));
    assert!(
        !b.join("results.csv").exists(),
        "the merge ran despite a cancelled task"
    );
    let status = Command::new(exe)
        .args(["study", "--status"])
        .arg(&b)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&status.stdout).to_string();
    eprintln!("after the cancel, drdp study --status:\n{}", text.trim());
    assert_eq!(status.status.code(), Some(3), "{text}");
    assert!(
        text.contains("failed train") && text.contains("stopped by SIGTERM"),
        "{text}"
    );
    let train_log = std::fs::read_dir(sb.join("logs"))
        .unwrap()
        .filter_map(|e| std::fs::read_to_string(e.unwrap().path()).ok())
        .find(|t| t.contains("stopped by SIGTERM after step"))
        .expect("a training checkpointed on SIGTERM");
    assert!(train_log.contains("checkpoint saved"), "{train_log}");

    let text = submit(&sb, "run B resubmitted");
    assert!(text.contains("collect: nothing missing"), "{text}");
    wait_idle(&conf, &sb.join("jobs.txt"), Duration::from_secs(600));
    let got = sha256(&b.join("results.csv"));
    eprintln!("run B: results.csv sha256 {got}");
    assert_eq!(
        got, want,
        "results after the cancel and resubmission differ"
    );
    // Every stage finished exactly once (a finished one is never redone).
    let timings = std::fs::read_to_string(b.join("timings.jsonl")).unwrap();
    let mut stages: Vec<String> = timings
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["stage"]
                .as_str()
                .unwrap()
                .to_string()
        })
        .collect();
    let n = stages.len();
    stages.sort();
    stages.dedup();
    assert_eq!(stages.len(), n, "a stage ran twice: {timings}");
    assert_eq!(n, 2 + 2 + 3, "{timings}");
    let status = Command::new(exe)
        .args(["study", "--status"])
        .arg(&b)
        .status()
        .unwrap();
    assert!(status.success());
    let _ = std::fs::remove_dir_all(&d);
}
