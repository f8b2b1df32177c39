//! `drdp study` killed (the whole process group, SIGKILL) at several points and rerun gives the
//! same results table as an uninterrupted run: every stage is idempotent and atomic.
use std::path::Path;
use std::process::Command;
use std::time::Duration;

mod common;
use common::tiny_preset;

fn study(preset: &Path, out: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_drdp"));
    c.args(["study", "--preset"])
        .arg(preset)
        .arg("--out")
        .arg(out)
        .arg("--json")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null());
    c
}

#[test]
fn killed_three_times_the_study_finishes_with_the_uninterrupted_results() {
    let d = std::env::temp_dir().join(format!("drdp-study-kill-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let preset = tiny_preset(&d, 40, "");

    let a = d.join("a");
    assert!(study(&preset, &a).status().unwrap().success());
    let want = std::fs::read_to_string(a.join("results.csv")).unwrap();
    assert_eq!(want.lines().count(), 1 + 3, "{want}");

    let b = d.join("b");
    for wait_ms in [900u64, 1700, 2600] {
        use std::os::unix::process::CommandExt;
        let mut child = study(&preset, &b).process_group(0).spawn().unwrap();
        std::thread::sleep(Duration::from_millis(wait_ms));
        // The whole group: the study and whichever stage it is running.
        let _ = Command::new("kill")
            .args(["-9", "--", &format!("-{}", child.id())])
            .status();
        let _ = child.wait();
    }
    assert!(study(&preset, &b).status().unwrap().success());
    let got = std::fs::read_to_string(b.join("results.csv")).unwrap();
    assert_eq!(got, want);
    let _ = std::fs::remove_dir_all(&d);
}
