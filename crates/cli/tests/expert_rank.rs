//! `drdp expert rank` on a tiny run with snapshots: it evaluates every snapshot, and after a
//! killed write (a cache with a missing and a torn line) it redoes only what is missing and
//! prints the same ranking.
use std::path::Path;
use std::process::Command;

fn drdp(args: &[&str], dir: &Path) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_drdp"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "drdp {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn rank_evaluates_every_snapshot_and_resumes_a_torn_cache() {
    let d = std::env::temp_dir().join(format!("drdp-rank-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(
        d.join("tiny.toml"),
        "[ppo]\nnum_envs = 4\nsteps_per_env = 4\nminibatches = 2\nepochs = 1\nhidden = [16, 16]\n\
         [amp]\ndisc_hidden = [16]\nreplay_size = 64\n\
         [runner]\niterations = 4\ncheckpoint_every = 2\nenv_threads = 1\ntorch_threads = 1\n\
         keep_snapshots = true\n\
         [env.randomization.terrain]\nenabled = false\n",
    )
    .unwrap();
    drdp(
        &["expert", "train", "--config", "tiny.toml", "--out", "run"],
        &d,
    );
    let rank = [
        "expert",
        "rank",
        "run",
        "--target",
        "flat",
        "--envs",
        "2",
        "--threads",
        "1",
        "--json",
    ];
    let first = drdp(&rank, &d);
    let rows: Vec<serde_json::Value> = first
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let names: Vec<&str> = rows
        .iter()
        .map(|r| r["snapshot"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["it-00002", "it-00004"]);
    assert!(rows.iter().all(|r| r["result"]["episodes"] == 2));

    // A killed run: the second result missing, a torn line in its place.
    let cache = d.join("run/snapshots/ranking-flat-2-0.jsonl");
    let text = std::fs::read_to_string(&cache).unwrap();
    let kept = text.lines().next().unwrap();
    std::fs::write(&cache, format!("{kept}\n{{\"snapshot\":\"it-000")).unwrap();
    assert_eq!(drdp(&rank, &d), first);
    assert_eq!(std::fs::read_to_string(&cache).unwrap().lines().count(), 2);
    std::fs::remove_dir_all(&d).ok();
}
