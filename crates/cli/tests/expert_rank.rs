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

/// A fresh folder `name` holding `tiny.toml`: a 4-iteration expert with snapshots at 2 and 4,
/// flat ground, on the legacy stiff legs (so that its untrained policies stand the whole
/// episode: these tests are about the ranking's machinery), and `extra` appended.
fn tiny_run_folder(name: &str, extra: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("drdp-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(
        d.join("tiny.toml"),
        format!(
            "[ppo]\nnum_envs = 4\nsteps_per_env = 4\nminibatches = 2\nepochs = 1\nhidden = [16, 16]\n\
             [amp]\ndisc_hidden = [16]\nreplay_size = 64\n\
             [runner]\niterations = 4\ncheckpoint_every = 2\nenv_threads = 1\ntorch_threads = 1\n\
             keep_snapshots = true\n\
             [env.randomization.terrain]\nenabled = false\n\
             [env.control.gains]\nhip = {{ kp = 600.0, kd = 5.0 }}\nknee = {{ kp = 600.0, kd = 5.0 }}\n\
             ankle = {{ kp = 600.0, kd = 5.0 }}\nshoulder = {{ kp = 100.0, kd = 2.0 }}\n{extra}"
        ),
    )
    .unwrap();
    d
}

#[test]
fn rank_evaluates_every_snapshot_and_resumes_a_torn_cache() {
    let d = tiny_run_folder("rank", "");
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

#[test]
fn train_with_rank_writes_the_best_snapshot_and_its_table() {
    // One command: flat ground first, terrain from checkpoint 2 on, then the ranking.
    let d = tiny_run_folder(
        "train-rank",
        "[rank]\nenabled = true\nenvs = 2\nseed = 7\ncommands = [[0.0, 0.0, 0.5]]\n\
         [rank.gait]\n\
         [[curriculum]]\nfrom_iteration = 2\nenv.randomization.terrain.enabled = true\n",
    );
    let table = drdp(
        &["expert", "train", "--config", "tiny.toml", "--out", "run"],
        &d,
    );
    assert!(
        table.contains("| it-00002") && table.contains("| it-00004"),
        "{table}"
    );
    assert_eq!(table.matches("(best)").count(), 1, "{table}");
    // The gait goals' columns: a policy that stands has no gait and misses them all.
    assert!(
        table.contains("flat steps/s") && table.contains("gait shortfall"),
        "{table}"
    );
    let best = d.join("run/best");
    assert_eq!(
        std::fs::read_to_string(best.join("ranking.md")).unwrap(),
        table.trim_end_matches('\n').to_string() + "\n"
    );
    let ranking: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(best.join("ranking.json")).unwrap()).unwrap();
    let name = ranking["best"].as_str().unwrap();
    assert!(table.contains(&format!("| {name} (best)")), "{table}");
    assert_eq!(ranking["snapshots"].as_array().unwrap().len(), 2);
    // Three cases: both targets and the held turning command, each result measuring the
    // yaw-rate error against its own command.
    assert_eq!(
        ranking["cases"],
        serde_json::json!(["flat", "randomized", "flat @ (0, 0, 0.5)"])
    );
    assert!(
        table.contains("flat @ (0, 0, 0.5) yaw err rad/s"),
        "{table}"
    );
    for snap in ranking["snapshots"].as_array().unwrap() {
        let results = snap[1].as_array().unwrap();
        assert_eq!(results.len(), 3);
        let turn = &results[2];
        let err = turn["yaw_rate_error"].as_f64().unwrap();
        let reached = turn["mean_yaw_rate"].as_f64().unwrap();
        // Each episode's error is ≥ its |mean miss| (|mean(x)| ≤ mean|x|).
        assert!(err + 1e-9 >= (0.5 - reached).abs(), "{turn}");
    }
    assert!(d
        .join("run/snapshots/ranking-flat-cmd0_0_0.5-2-7.jsonl")
        .exists());
    // Each snapshot's own discriminator on its mean-action flat walking: a column per
    // snapshot, a summary line, and the same verdict `expert features` gives that snapshot
    // (same envs, seed, 10 s, no noise).
    assert!(table.contains("D accuracy on mean actions"), "{table}");
    assert!(table.contains("over the last 1 snapshots"), "{table}");
    let judged = ranking["discriminator"].as_array().unwrap();
    assert_eq!(judged.len(), 2);
    let features = drdp(
        &[
            "expert",
            "features",
            "--checkpoint",
            "run/snapshots/it-00004",
            "--envs",
            "2",
            "--seed",
            "7",
            "--threads",
            "1",
            "--json",
        ],
        &d,
    );
    let f: serde_json::Value = serde_json::from_str(features.trim()).unwrap();
    assert_eq!(judged[1][0], "it-00004");
    for side in ["policy", "reference"] {
        for key in ["style_reward", "score", "judged_reference"] {
            let (a, b) = (
                judged[1][1][side][key].as_f64().unwrap(),
                f["trained_discriminator"][side][key].as_f64().unwrap(),
            );
            assert!(
                (a - b).abs() < 1e-9,
                "{side}.{key}: ranking {a}, features {b}"
            );
        }
    }
    // Every single feature, named; each group's best is the most separable of its own.
    let feats = f["features"].as_array().unwrap();
    assert_eq!(feats.len(), 114);
    assert_eq!(feats[70]["name"], "s'.joint_pos[13] left_shoulder_yaw");
    let acc = |i: usize| feats[i]["threshold_accuracy"].as_f64().unwrap();
    for g in f["policy_vs_reference"].as_array().unwrap() {
        let best = g["best_feature"].as_u64().unwrap() as usize;
        assert_eq!(
            g["best_threshold_accuracy"].as_f64().unwrap(),
            acc(best),
            "{g}"
        );
    }
    // `expert rank --best` redoes that ranking from the run's own config (all cached here).
    let again = drdp(&["expert", "rank", "run", "--best", "--threads", "1"], &d);
    assert_eq!(again, table);
    // best/ holds that snapshot's policy, byte for byte, and it evaluates.
    let policy = |p: &Path| std::fs::read(p.join("policy/policy.safetensors")).unwrap();
    assert_eq!(policy(&best), policy(&d.join("run/snapshots").join(name)));
    for t in ["flat", "randomized"] {
        assert!(d
            .join(format!("run/snapshots/ranking-{t}-2-7.jsonl"))
            .exists());
    }
    let out = drdp(
        &[
            "expert",
            "eval",
            "--checkpoint",
            "run/best",
            "--envs",
            "1",
            "--threads",
            "1",
            "--json",
        ],
        &d,
    );
    let r: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(r["style"]["clip"], "walk_forward", "{out}");
    // With the training rollouts' noise on the mean actions: the policy says so, and a
    // negative σ is a clear error.
    let noisy = |sigma: &str| {
        Command::new(env!("CARGO_BIN_EXE_drdp"))
            .args(["expert", "eval", "--checkpoint", "run/best", "--envs", "1"])
            .args(["--threads", "1", "--json", "--action-noise", sigma])
            .current_dir(&d)
            .output()
            .unwrap()
    };
    let out = noisy("0.2");
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(r["policy"].as_str().unwrap().ends_with("+noise0.2"), "{r}");
    let bad = noisy("-1");
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--action-noise must be ≥ 0"));
    // Ranking from a later iteration evaluates only the later snapshots; the earlier ones'
    // cached results stay for a ranking of them all.
    let late = drdp(
        &[
            "expert",
            "rank",
            "run",
            "--best",
            "--threads",
            "1",
            "--from-iteration",
            "3",
        ],
        &d,
    );
    assert!(
        late.starts_with("1 snapshots")
            && late.contains("| it-00004")
            && !late.contains("it-00002"),
        "{late}"
    );
    let ranking: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(best.join("ranking.json")).unwrap()).unwrap();
    assert_eq!(ranking["best"], "it-00004");
    let cached = std::fs::read_to_string(d.join("run/snapshots/ranking-flat-2-7.jsonl")).unwrap();
    assert_eq!(cached.lines().count(), 2, "{cached}");
    // The curriculum's second stage ran on terrain: the metrics say so.
    let m = std::fs::read_to_string(d.join("run/metrics.jsonl")).unwrap();
    let stages: Vec<u64> = m
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["curriculum_stages"]
                .as_u64()
                .unwrap()
        })
        .collect();
    assert_eq!(stages, [0, 0, 1, 1]);
    std::fs::remove_dir_all(&d).ok();
}
