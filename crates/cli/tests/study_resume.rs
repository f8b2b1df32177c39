//! `drdp study` killed (the whole process group, SIGKILL) at several points and rerun gives the
//! same results table as an uninterrupted run: every stage is idempotent and atomic.
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn tiny_preset(dir: &Path) -> PathBuf {
    std::fs::write(
        dir.join("dp.toml"),
        "batch = 16\nsteps = 40\nwarmup_steps = 5\nlearning_rate = 1e-3\ndiffusion_steps = 10\n\
         [model]\nd_model = 32\nheads = 2\nlayers = 1\nff_dim = 64\n",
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
             [eval]\nenvs = 2\nddim_steps = 2\nthreads = 1\n",
            root().join("models/expert-h1-wip").display()
        ),
    )
    .unwrap();
    p
}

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
    let preset = tiny_preset(&d);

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
