//! One job per folder (issue 18): a second `drdp collect` on the `--out` of a running one
//! refuses at once with one line naming the holder's pid, instead of racing it on the same
//! temp names; after the first is killed (SIGKILL: no chance to clean up), the next collect
//! takes the stale lock over and carries on.
mod common;
use common::root;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn collect(out: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_drdp"));
    c.args([
        "collect", "--setup", "none", "--size", "200000", "--envs", "4",
    ])
    .args(["--threads", "1", "--seed", "3", "--out"])
    .arg(out)
    .arg("--expert")
    .arg(root().join("models/expert-h1"));
    c
}

fn wait_for_lock_of(child: &Child, lock: &Path) {
    let t0 = Instant::now();
    let pid = child.id().to_string();
    while !std::fs::read_to_string(lock).is_ok_and(|t| t.starts_with(&format!("{pid} "))) {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no lock from pid {pid}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn a_second_job_on_a_folder_is_refused_and_a_killed_ones_lock_is_taken_over() {
    let dir = std::env::temp_dir().join(format!("drdp-lock-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.join("ds");
    let lock = out.join(".lock");
    let mut first = collect(&out).stderr(Stdio::null()).spawn().unwrap();
    wait_for_lock_of(&first, &lock);

    let t0 = Instant::now();
    let second = collect(&out).output().unwrap();
    let stderr = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("in use by drdp collect")
            && stderr.contains(&format!("pid {}", first.id())),
        "{stderr}"
    );
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(t0.elapsed() < Duration::from_secs(10), "refused at once");

    // SIGKILL leaves the lock behind; the next job on the folder takes it over.
    first.kill().unwrap();
    first.wait().unwrap();
    assert!(lock.exists());
    let mut third = collect(&out).stderr(Stdio::null()).spawn().unwrap();
    wait_for_lock_of(&third, &lock);
    assert!(third.try_wait().unwrap().is_none(), "the third job runs");
    third.kill().unwrap();
    third.wait().unwrap();
    std::fs::remove_dir_all(&dir).ok();
}
