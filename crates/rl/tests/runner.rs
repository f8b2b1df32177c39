//! The training runner on the real H1 env, at toy size: checkpoints load into a policy that
//! acts identically, a resumed run continues exactly, bad checkpoints are clear errors.
use drdp_rl::config::ExpertConfig;
use drdp_rl::policy::ExpertPolicy;
use drdp_rl::runner::Runner;
use drdp_sim::{default_assets_dir, BatchPolicy, OBS_DIM};
use std::path::PathBuf;

fn tiny() -> ExpertConfig {
    let mut c = ExpertConfig::default();
    c.ppo.num_envs = 4;
    c.ppo.steps_per_env = 4;
    c.ppo.minibatches = 2;
    c.ppo.epochs = 2;
    c.ppo.hidden = vec![16, 16];
    c.amp.disc_hidden = vec![16];
    c.amp.replay_size = 64;
    c.runner.iterations = 4;
    c.runner.checkpoint_every = 2;
    c.runner.env_threads = 1;
    c.runner.torch_threads = 1;
    c.env.randomization.terrain.enabled = false;
    c
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("drdp-rl-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn metrics(d: &PathBuf) -> Vec<serde_json::Value> {
    std::fs::read_to_string(d.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
            // Timings differ between runs; everything else must not.
            for k in ["steps_per_s", "rollout_s", "update_s", "rollout_split"] {
                v.as_object_mut().unwrap().remove(k);
            }
            v
        })
        .collect()
}

/// Runs `cfg` (4 iterations) straight into one fresh folder and as 2 + 2 resumed into another,
/// asserts the two logs are identical, and returns the folders (straight, resumed) and the
/// resumed runner.
fn straight_and_resumed(cfg: &ExpertConfig, name: &str) -> (PathBuf, PathBuf, Runner) {
    let assets = default_assets_dir();
    let a = dir(&format!("{name}-a"));
    Runner::new(cfg.clone(), &a, &assets)
        .unwrap()
        .run(|_| {})
        .unwrap();
    let b = dir(&format!("{name}-b"));
    let mut half = cfg.clone();
    half.runner.iterations = 2;
    Runner::new(half, &b, &assets).unwrap().run(|_| {}).unwrap();
    let mut r = Runner::resume(&b, &assets).unwrap();
    assert_eq!(r.iteration, 2);
    r.cfg.runner.iterations = 4;
    r.run(|_| {}).unwrap();
    assert_eq!(metrics(&a), metrics(&b));
    (a, b, r)
}

#[test]
fn resumed_run_continues_exactly() {
    let (a, b, _) = straight_and_resumed(&tiny(), "plain");
    // Every line says where its rollout's time went, within the rollout's wall time.
    for line in std::fs::read_to_string(a.join("metrics.jsonl"))
        .unwrap()
        .lines()
    {
        let s: drdp_rl::runner::IterationStats = serde_json::from_str(line).unwrap();
        let p = s.rollout_split.expect("rollout_split logged");
        assert!(
            p.physics_s > 0.0 && p.policy_s > 0.0 && p.style_s > 0.0,
            "{p:?}"
        );
        assert!(
            p.physics_s + p.policy_s + p.style_s <= s.rollout_s,
            "{p:?} vs {}",
            s.rollout_s
        );
    }
    let ta = std::fs::read(a.join("policy/policy.safetensors")).unwrap();
    let tb = std::fs::read(b.join("policy/policy.safetensors")).unwrap();
    assert!(ta == tb, "final weights differ");
    std::fs::remove_dir_all(&a).ok();
    std::fs::remove_dir_all(&b).ok();
}

#[test]
fn exported_policy_acts_like_the_trained_actor() {
    let assets = default_assets_dir();
    let d = dir("policy");
    let mut cfg = tiny();
    cfg.runner.iterations = 2;
    let mut r = Runner::new(cfg, &d, &assets).unwrap();
    r.run(|_| {}).unwrap();
    let obs: Vec<f32> = (0..3 * OBS_DIM)
        .map(|i| ((i * 7919) % 200) as f32 / 100.0 - 1.0)
        .collect();
    let want = r.mean_actions(&obs);
    let mut p = ExpertPolicy::load(&d).unwrap();
    let mut got = vec![0.0f32; want.len()];
    p.act(&obs, &[], &mut got);
    assert_eq!(got, want);
    // A corrupt weights file is an error naming the file.
    std::fs::write(d.join("policy/policy.safetensors"), b"garbage").unwrap();
    let e = ExpertPolicy::load(&d).err().unwrap().to_string();
    assert!(e.contains("policy.safetensors"), "{e}");
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn config_errors_name_the_key() {
    let d = dir("cfg");
    std::fs::create_dir_all(&d).unwrap();
    let p = d.join("e.toml");
    std::fs::write(&p, "[ppo]\nnum_envz = 3\n").unwrap();
    let e = ExpertConfig::from_file(&p).unwrap_err().to_string();
    assert!(e.contains("e.toml") && e.contains("num_envz"), "{e}");
    std::fs::write(&p, "[ppo]\nclip = 1.5\n").unwrap();
    let e = ExpertConfig::from_file(&p).unwrap_err().to_string();
    assert!(e.contains("ppo.clip"), "{e}");
    std::fs::write(&p, "[ppo]\nobs_history = 0\n").unwrap();
    let e = ExpertConfig::from_file(&p).unwrap_err().to_string();
    assert!(e.contains("ppo.obs_history"), "{e}");
    std::fs::write(&p, "[env.randomization.dynamics]\nfriction = [2.0, 1.0]\n").unwrap();
    let e = ExpertConfig::from_file(&p).unwrap_err().to_string();
    assert!(e.contains("friction"), "{e}");
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn init_from_starts_with_another_runs_weights() {
    let assets = default_assets_dir();
    let a = dir("init-a");
    let mut cfg = tiny();
    cfg.runner.iterations = 2;
    let mut r = Runner::new(cfg.clone(), &a, &assets).unwrap();
    r.run(|_| {}).unwrap();
    let obs: Vec<f32> = (0..2 * OBS_DIM)
        .map(|i| (i % 13) as f32 / 6.0 - 1.0)
        .collect();
    let want = r.mean_actions(&obs);
    cfg.runner.init_from = Some(a.clone());
    cfg.env.randomization.dynamics.enabled = false;
    let b = Runner::new(cfg, &dir("init-b"), &assets).unwrap();
    assert_eq!(b.iteration, 0);
    assert_eq!(b.mean_actions(&obs), want);
    std::fs::remove_dir_all(&a).ok();
}

#[test]
fn symmetric_run_keeps_every_snapshot() {
    let assets = default_assets_dir();
    let d = dir("snapshots");
    let mut cfg = tiny();
    cfg.ppo.symmetry_coef = 0.5;
    cfg.runner.keep_snapshots = true;
    Runner::new(cfg, &d, &assets).unwrap().run(|_| {}).unwrap();
    let m = metrics(&d);
    assert!(m
        .iter()
        .all(|v| v["update"]["symmetry_loss"].as_f64().unwrap() > 0.0));
    for it in ["it-00002", "it-00004"] {
        let s = d.join("snapshots").join(it);
        assert!(s.join("checkpoint/state.json").exists(), "{it}");
        assert!(
            !s.join("checkpoint/replay.safetensors").exists(),
            "{it} keeps no replay"
        );
        ExpertPolicy::load(&s.join("policy")).unwrap();
    }
    // The last snapshot is the final policy.
    let last = std::fs::read(d.join("snapshots/it-00004/policy/policy.safetensors")).unwrap();
    assert!(last == std::fs::read(d.join("policy/policy.safetensors")).unwrap());
    // A snapshot seeds a new run.
    let e = dir("from-snapshot");
    let mut cfg = tiny();
    cfg.runner.iterations = 1;
    cfg.runner.init_from = Some(d.join("snapshots/it-00002"));
    Runner::new(cfg, &e, &assets).unwrap().run(|_| {}).unwrap();
    std::fs::remove_dir_all(&d).ok();
    std::fs::remove_dir_all(&e).ok();
}

/// `runner.snapshot_every` adds snapshots between checkpoints without touching the run: its
/// metrics are those of the same config without them, and the final policy is the same.
#[test]
fn snapshots_between_checkpoints_change_no_number() {
    let assets = default_assets_dir();
    let (a, b) = (dir("snap-every-a"), dir("snap-every-b"));
    let mut cfg = tiny();
    cfg.runner.iterations = 6;
    cfg.runner.checkpoint_every = 3;
    cfg.runner.keep_snapshots = true;
    Runner::new(cfg.clone(), &a, &assets)
        .unwrap()
        .run(|_| {})
        .unwrap();
    cfg.runner.snapshot_every = 2;
    Runner::new(cfg, &b, &assets).unwrap().run(|_| {}).unwrap();
    assert_eq!(metrics(&a), metrics(&b));
    let names = |d: &PathBuf| {
        let mut v: Vec<String> = std::fs::read_dir(d.join("snapshots"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
            .collect();
        v.sort();
        v
    };
    assert_eq!(names(&a), ["it-00003", "it-00006"]);
    assert_eq!(names(&b), ["it-00002", "it-00003", "it-00004", "it-00006"]);
    ExpertPolicy::load(&b.join("snapshots/it-00004/policy")).unwrap();
    let policy = |d: &PathBuf| std::fs::read(d.join("policy/policy.safetensors")).unwrap();
    assert!(policy(&a) == policy(&b));
    // An in-between snapshot is a different policy from its neighbours.
    let snap = |it: &str| {
        std::fs::read(
            b.join("snapshots")
                .join(it)
                .join("policy/policy.safetensors"),
        )
        .unwrap()
    };
    assert!(snap("it-00004") != snap("it-00003") && snap("it-00004") != snap("it-00006"));
    std::fs::remove_dir_all(&a).ok();
    std::fs::remove_dir_all(&b).ok();
}

#[test]
fn every_shipped_expert_config_parses() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let mut n = 0;
    for preset in ["quick", "paper"] {
        for e in std::fs::read_dir(root.join(preset)).unwrap() {
            let p = e.unwrap().path();
            let name = p.file_name().unwrap().to_string_lossy().to_string();
            if name.starts_with("expert") && name.ends_with(".toml") {
                ExpertConfig::from_file(&p).unwrap_or_else(|e| panic!("{e}"));
                n += 1;
            }
        }
    }
    assert!(n >= 5, "found {n} expert configs");
}

#[test]
fn the_mocap_expert_config_trains_on_the_real_clips_beside_the_synthesized_ones() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut c = ExpertConfig::from_file(&root.join("configs/quick/expert-mocap.toml")).unwrap();
    // Its clip paths are relative to the repository root (where it is run from).
    c.amp.extra_clips = c.amp.extra_clips.iter().map(|p| root.join(p)).collect();
    let lib = drdp_rl::runner::motion_library(&c.amp, &default_assets_dir()).unwrap();
    let names: Vec<&str> = lib.clips().iter().map(|k| k.name.as_str()).collect();
    for real in [
        "cmu_02_01_walk",
        "cmu_02_02_walk_leftupleg_cm_yxz",
        "cmu_01_04_walk_turn",
        "cmu_02_10_stand",
    ] {
        assert!(names.contains(&real), "{real} missing from {names:?}");
    }
    assert_eq!(names.len(), 14, "{names:?}");
    // A weight for a clip that is not there is refused, naming it.
    c.amp
        .clip_weights
        .as_mut()
        .unwrap()
        .insert("cmu_02_01_wlak".into(), 1.0);
    let e = drdp_rl::runner::motion_library(&c.amp, &default_assets_dir())
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("amp.clip_weights") && e.contains("cmu_02_01_wlak"),
        "{e}"
    );
}

#[test]
fn extra_clips_join_the_reference_set_under_their_names() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/mocap/clips");
    let mut c = ExpertConfig::default();
    c.amp.extra_clips = vec![root.join("cmu_02_01_walk.npz")];
    c.amp.clip_weights = Some([("cmu_02_01_walk".to_string(), 3.0)].into_iter().collect());
    let lib = drdp_rl::runner::motion_library(&c.amp, &default_assets_dir()).unwrap();
    let names: Vec<&str> = lib.clips().iter().map(|k| k.name.as_str()).collect();
    assert_eq!(names.len(), 11, "{names:?}");
    assert!(names.contains(&"cmu_02_01_walk") && names.contains(&"walk_forward"));
    // The same clip twice is refused, naming the key and the clip.
    c.amp.extra_clips.push(root.join("cmu_02_01_walk.npz"));
    let e = drdp_rl::runner::motion_library(&c.amp, &default_assets_dir())
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("amp.extra_clips") && e.contains("cmu_02_01_walk"),
        "{e}"
    );
}

/// `tiny` with a curriculum: from checkpoint 2 on, a strong action-rate penalty, commands
/// only backward, the exploration noise capped at σ 0.3 (it starts at 1), a KL target so small
/// that the adaptive learning rate falls at every minibatch, the task's share of the AMP
/// reward raised and instance noise on the discriminator's inputs (none before); the
/// exploration noise is correlated in time.
fn with_curriculum() -> ExpertConfig {
    let mut c = tiny();
    // AR(1) exploration noise: restarted with the envs, so the resume below stays exact.
    c.ppo.noise_correlation = 0.9;
    c.curriculum = toml::from_str::<ExpertConfig>(
        r#"
        [[curriculum]]
        from_iteration = 2
        env.rewards.action_rate = -2.0
        env.commands.lin_vel_x_mps = [-1.0, -0.9]
        ppo.max_noise_std = 0.3
        ppo.desired_kl = 1e-9
        amp.task_lerp = 0.9
        amp.input_noise_std = 3.0
        "#,
    )
    .unwrap()
    .curriculum;
    c
}

#[test]
fn a_curriculum_stage_begins_at_its_checkpoint_and_resumes_exactly() {
    let assets = default_assets_dir();
    let cfg = with_curriculum();
    assert_eq!(cfg.env_at(0).unwrap(), cfg.env);
    let later = cfg.env_at(2).unwrap();
    assert_eq!(later.rewards.action_rate, -2.0);
    assert_eq!(later.commands.lin_vel_x_mps.min, -1.0);
    assert_eq!(later.commands.lin_vel_y_mps, cfg.env.commands.lin_vel_y_mps);
    assert_eq!(
        (cfg.max_noise_std_at(1), cfg.max_noise_std_at(2)),
        (0.0, 0.3)
    );
    assert_eq!(
        (
            cfg.task_lerp_at(1),
            cfg.task_lerp_at(2),
            cfg.task_lerp_at(3)
        ),
        (cfg.amp.task_lerp, 0.9, 0.9)
    );
    assert_eq!(
        (cfg.desired_kl_at(1), cfg.desired_kl_at(2)),
        (cfg.ppo.desired_kl, 1e-9)
    );
    assert_eq!(
        (cfg.input_noise_std_at(1), cfg.input_noise_std_at(2)),
        (0.0, 3.0)
    );
    let mix = |i| drdp_rl::reward::RewardMix::at(&cfg, i);
    let terms = drdp_sim::RewardTerms {
        tracking_lin_vel: 1.0,
        ..Default::default()
    };
    // Style 0, task 1: the step pays λ (times the reward scale) before the stage and after.
    let paid = |i| mix(i).step(&terms, 0.0) / cfg.ppo.reward_scale as f32;
    assert!(
        (paid(1) - cfg.amp.task_lerp as f32).abs() < 1e-6,
        "{}",
        paid(1)
    );
    assert!((paid(2) - 0.9).abs() < 1e-6, "{}", paid(2));

    let a = dir("curriculum-a");
    Runner::new(cfg.clone(), &a, &assets)
        .unwrap()
        .run(|_| {})
        .unwrap();
    let m = metrics(&a);
    let stages: Vec<u64> = m
        .iter()
        .map(|v| v["curriculum_stages"].as_u64().unwrap())
        .collect();
    assert_eq!(stages, [0, 0, 1, 1]);
    let action_rate = |v: &serde_json::Value| {
        v["reward_terms"]
            .as_array()
            .unwrap()
            .iter()
            .find(|t| t[0] == "action_rate")
            .unwrap()[1]
            .as_f64()
            .unwrap()
    };
    // The penalty is 400× stronger in the second stage (−2 against the default −0.005).
    assert!(action_rate(&m[2]) < 20.0 * action_rate(&m[1]), "{m:?}");
    // The noise cap holds from the stage on, and not before.
    let std: Vec<f64> = m
        .iter()
        .map(|v| v["update"]["action_std"].as_f64().unwrap())
        .collect();
    assert!(std[0] > 0.9 && std[1] > 0.9, "{std:?}");
    assert!(std[2] <= 0.3 + 1e-6 && std[3] <= 0.3 + 1e-6, "{std:?}");
    // Under the stage's KL target every minibatch step divides the rate by 1.5 (down to
    // adapt_learning_rate's floor) but an update's first, where the policy has not moved yet
    // (KL 0): 2 iterations × (2 epochs × 2 minibatches − 1) after the stage.
    let lr: Vec<f64> = m
        .iter()
        .map(|v| v["update"]["learning_rate"].as_f64().unwrap())
        .collect();
    let expected = (lr[1] / 1.5f64.powi(6)).max(1e-5);
    assert!((lr[3] - expected).abs() < 1e-12, "{lr:?}");
    // The discriminator trains on noised rows from the stage on: before it the accuracies
    // on its batches are the noise-free ones, after it they are not.
    let accuracies = |v: &serde_json::Value| {
        let u = &v["update"];
        let f = |k: &str| u[k].as_f64().unwrap();
        (
            (f("disc_policy_accuracy"), f("disc_expert_accuracy")),
            (
                f("disc_policy_accuracy_clean"),
                f("disc_expert_accuracy_clean"),
            ),
        )
    };
    for (i, v) in m.iter().enumerate() {
        let (noisy, clean) = accuracies(v);
        assert_eq!(
            noisy == clean,
            i < 2,
            "iteration {}: {noisy:?} {clean:?}",
            i + 1
        );
    }

    // Killed at the stage's checkpoint and resumed: the same run.
    let b = dir("curriculum-b");
    let mut first = cfg.clone();
    first.runner.iterations = 2;
    Runner::new(first, &b, &assets)
        .unwrap()
        .run(|_| {})
        .unwrap();
    let mut r = Runner::resume(&b, &assets).unwrap();
    r.cfg.runner.iterations = 4;
    r.run(|_| {}).unwrap();
    assert_eq!(metrics(&a), metrics(&b));
    std::fs::remove_dir_all(&a).ok();
    std::fs::remove_dir_all(&b).ok();
}

/// `ppo.bf16_matmul` reads `true`, `false` and `"auto"` and writes them back the same (the
/// checkpoint keeps the config); anything else is a clear error naming what it accepts.
#[test]
fn bf16_matmul_reads_a_bool_or_auto() {
    use drdp_rl::config::Bf16Matmul;
    let parse = |v: &str| toml::from_str::<ExpertConfig>(&format!("[ppo]\nbf16_matmul = {v}\n"));
    for (text, want) in [
        ("true", Bf16Matmul::On),
        ("false", Bf16Matmul::Off),
        ("\"auto\"", Bf16Matmul::Auto),
    ] {
        let c = parse(text).unwrap();
        assert_eq!(c.ppo.bf16_matmul, want, "{text}");
        let back: ExpertConfig = toml::from_str(&toml::to_string(&c).unwrap()).unwrap();
        assert_eq!(back.ppo.bf16_matmul, want, "{text} round trip");
    }
    let e = parse("\"yes\"").unwrap_err().to_string();
    assert!(e.contains("true, false or \"auto\""), "{e}");
    assert!(parse("1").is_err());
    assert!(Bf16Matmul::On.active() && !Bf16Matmul::Off.active());
    assert_eq!(
        Bf16Matmul::Auto.active(),
        drdp_nn::device::cpu_multiplies_bf16()
    );
}

/// `ppo.bf16_matmul`: a run whose products are bf16 is its own deterministic run — killed
/// and resumed, the same — and not the f32 one, though close to it at the start.
#[test]
fn a_run_with_bf16_products_resumes_exactly_and_stays_near_the_f32_run() {
    let assets = default_assets_dir();
    let mut cfg = tiny();
    cfg.ppo.bf16_matmul = drdp_rl::config::Bf16Matmul::On;
    let (a, b, _) = straight_and_resumed(&cfg, "bf16");
    let c = dir("bf16-f32");
    Runner::new(tiny(), &c, &assets)
        .unwrap()
        .run(|_| {})
        .unwrap();
    let (mb, mf) = (metrics(&a), metrics(&c));
    assert_ne!(mb, mf, "the switch must change the products");
    let value_loss = |m: &[serde_json::Value]| m[0]["update"]["value_loss"].as_f64().unwrap();
    let (vb, vf) = (value_loss(&mb), value_loss(&mf));
    assert!(
        (vb - vf).abs() < 0.1 * vf.abs(),
        "value loss {vb} against {vf}"
    );
    for d in [a, b, c] {
        std::fs::remove_dir_all(&d).ok();
    }
}

#[test]
fn a_bad_curriculum_is_a_clear_error() {
    let err = |edit: &dyn Fn(&mut ExpertConfig)| {
        let mut c = with_curriculum();
        edit(&mut c);
        c.validate().unwrap_err().to_string()
    };
    let e = err(&|c| c.curriculum[0].from_iteration = 3);
    assert!(
        e.contains("not a checkpoint") && e.contains("checkpoint_every (2)"),
        "{e}"
    );
    let e = err(&|c| {
        c.curriculum[0].env.insert(
            "rewards".into(),
            toml::Value::Table(toml::from_str("actoin_rate = 1.0").unwrap()),
        );
    });
    assert!(e.contains("curriculum") && e.contains("actoin_rate"), "{e}");
    let e = err(&|c| {
        c.curriculum[0]
            .env
            .insert("control".into(), toml::Value::Table(toml::Table::new()));
    });
    assert!(e.contains("env.control cannot change"), "{e}");
    let e = err(&|c| {
        let s = c.curriculum[0].clone();
        c.curriculum.push(s);
    });
    assert!(e.contains("in order"), "{e}");
    let e = err(&|c| c.curriculum[0].ppo.max_noise_std = Some(-0.1));
    assert!(e.contains("curriculum.ppo.max_noise_std"), "{e}");
    let e = err(&|c| c.curriculum[0].ppo.desired_kl = Some(f64::NAN));
    assert!(e.contains("curriculum.ppo.desired_kl"), "{e}");
    let e = err(&|c| c.curriculum[0].amp.task_lerp = Some(1.5));
    assert!(
        e.contains("curriculum.amp.task_lerp") && e.contains("[0, 1]"),
        "{e}"
    );
    let e = err(&|c| c.curriculum[0].amp.input_noise_std = Some(-1.0));
    assert!(
        e.contains("curriculum.amp.input_noise_std") && e.contains("≥ 0"),
        "{e}"
    );
    let e = err(&|c| c.ppo.noise_correlation = 1.0);
    assert!(e.contains("ppo.noise_correlation"), "{e}");
    let e = err(&|c| {
        c.rank.enabled = true;
        c.runner.keep_snapshots = false;
    });
    assert!(e.contains("keep_snapshots"), "{e}");
    let e = err(&|c| c.runner.snapshot_every = 10);
    assert!(
        e.contains("runner.snapshot_every") && e.contains("keep_snapshots"),
        "{e}"
    );
    let e = err(&|c| {
        c.rank.enabled = true;
        c.runner.keep_snapshots = true;
        c.rank.commands = vec![[0.0, f64::NAN, 0.0]];
    });
    assert!(e.contains("rank.commands"), "{e}");
    let e = err(&|c| {
        c.rank.enabled = true;
        c.runner.keep_snapshots = true;
        c.rank.from_iteration = c.runner.iterations + 1;
    });
    assert!(
        e.contains("rank.from_iteration") && e.contains("no snapshot would be ranked"),
        "{e}"
    );
    let e = err(&|c| {
        c.curriculum[0].env.insert(
            "rewards".into(),
            toml::Value::Table(toml::from_str("gait_clock_period_s = 0.8").unwrap()),
        );
    });
    assert!(
        e.contains("gait_clock_period_s") && e.contains("cannot change"),
        "{e}"
    );
}

#[test]
fn the_quick_expert_config_is_one_command_from_scratch() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let c = ExpertConfig::from_file(&root.join("configs/quick/expert.toml")).unwrap();
    assert!(c.runner.init_from.is_none(), "no hand stages");
    assert!(c.rank.enabled && c.runner.keep_snapshots);
    assert_eq!(c.rank.targets, ["flat", "randomized"]);
    // Backward, sideways and turning held commands rank too (run G stood under them).
    assert!(c.rank.commands.iter().any(|v| v[0] < 0.0));
    assert!(c.rank.commands.iter().any(|v| v[1] != 0.0));
    assert!(c.rank.commands.iter().any(|v| v[2] != 0.0));
    assert_ne!(
        c.rank.seed, 0,
        "ranked on a validation seed, not a reported one"
    );
    // The second half's snapshots only.
    assert!(c.rank.from_iteration > 0 && c.rank.from_iteration < c.runner.iterations);
    // Flat ground first, then the height field, harder from iteration 700.
    assert!(!c.env_at(0).unwrap().randomization.terrain.enabled);
    let rough = c.env_at(300).unwrap().randomization.terrain;
    assert!(rough.enabled && rough.difficulty.max == 0.4);
    assert_eq!(
        c.env_at(700).unwrap().randomization.terrain.difficulty.max,
        0.7
    );
    // Once the walk is learned, the polish (run BH: noise capped, kernel narrowed, from 2000
    // in run BX), then the step-size anneal (run BK: a smaller KL target for the last updates).
    let polish = 2000;
    let rewards = |i| c.env_at(i).unwrap().rewards;
    assert!(rewards(polish).tracking_sigma < rewards(700).tracking_sigma);
    assert!(c.max_noise_std_at(polish) > 0.0);
    assert_eq!(c.max_noise_std_at(polish - 1), 0.0);
    assert!(c.desired_kl_at(c.runner.iterations - 1) < c.desired_kl_at(polish));
    // The yaw term weighs as much as the linear one until the polish (run BV: under half the
    // weight the penalized runs never turned in place), half as much in it (run BX).
    assert_eq!(rewards(0).tracking_ang_vel, rewards(0).tracking_lin_vel);
    assert!(rewards(polish).tracking_ang_vel < rewards(polish - 1).tracking_ang_vel);
    // The joint-deviation penalties (run BQ), the hip's lifted in the polish (run BT).
    assert!(rewards(0).joint_deviation_arms < 0.0 && rewards(0).joint_deviation_hip < 0.0);
    assert_eq!(rewards(polish).joint_deviation_hip, 0.0);
}

#[test]
fn a_runs_discriminator_loads_from_its_checkpoint_and_scores_transitions() {
    use drdp_rl::amp_diagnostics::{reference_transitions, TrainedDiscriminator};
    let d = dir("trained-disc");
    let cfg = tiny();
    let assets = default_assets_dir();
    let mut r = Runner::new(cfg.clone(), &d, &assets).unwrap();
    r.run(|_| {}).unwrap();
    let lib = drdp_rl::runner::motion_library(&cfg.amp, &assets).unwrap();
    let norm = drdp_rl::runner::amp_feature_normalizer(Some(&lib), &cfg.amp, cfg.ppo.obs_clip);
    let disc = TrainedDiscriminator::load(&d.join("checkpoint"), &cfg.amp).unwrap();
    let clips = reference_transitions(&lib, 200, 1);
    let v = disc.view(&clips, &norm);
    assert!((0.0..=1.0).contains(&v.style_reward), "{v:?}");
    assert!((0.0..=1.0).contains(&v.judged_reference), "{v:?}");
    // Scores depend on the input: the same pairs shifted far score differently.
    let mut shifted = clips.clone();
    shifted.pairs.iter_mut().for_each(|x| *x += 5.0);
    assert_ne!(disc.view(&shifted, &norm).score, v.score);
    // The wrong architecture is a clear error naming the key.
    let mut other = cfg.amp.clone();
    other.disc_hidden = vec![32];
    let e = TrainedDiscriminator::load(&d.join("checkpoint"), &other)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("amp.disc_hidden") && e.contains("model.safetensors"),
        "{e}"
    );
    std::fs::remove_dir_all(&d).ok();
}

/// `amp.condition_on_command`: the run resumes exactly; the replay rows carry the motion class
/// of each env's command after the normalized pair; the trained discriminator loads only as
/// conditioned and its scores depend on the class.
#[test]
fn a_command_conditioned_run_resumes_exactly_and_its_discriminator_reads_the_class() {
    use drdp_rl::amp_diagnostics::{reference_transitions, TrainedDiscriminator};
    let assets = default_assets_dir();
    let mut cfg = tiny();
    cfg.amp.condition_on_command = true;
    cfg.env.commands.axis_zero_fraction = 0.0;
    let (a, b, _) = straight_and_resumed(&cfg, "cond");

    let w = 2 * drdp_motion::AMP_FEATURE_DIM + drdp_motion::MOTION_CLASS_DIM;
    let t = drdp_rl::checkpoint::read_tensors(&a.join("checkpoint/replay.safetensors")).unwrap();
    let rows = Vec::<f32>::try_from(
        &t.iter()
            .find(|(n, _)| n == "replay")
            .unwrap()
            .1
            .flatten(0, -1),
    )
    .unwrap();
    assert_eq!(rows.len() % w, 0);
    let classes: Vec<&[f32]> = rows.chunks(w).map(|r| &r[w - 3..]).collect();
    assert!(classes
        .iter()
        .flat_map(|c| c.iter())
        .all(|v| [-1.0, 0.0, 1.0].contains(v)));
    assert!(
        classes.iter().any(|c| c.iter().any(|v| *v != 0.0)),
        "every replay row has the stand class"
    );

    let lib = drdp_rl::runner::motion_library(&cfg.amp, &assets).unwrap();
    let norm = drdp_rl::runner::amp_feature_normalizer(Some(&lib), &cfg.amp, cfg.ppo.obs_clip);
    let disc = TrainedDiscriminator::load(&a.join("checkpoint"), &cfg.amp).unwrap();
    let clips = reference_transitions(&lib, 200, 1);
    let mut turning = clips.clone();
    turning
        .commands
        .iter_mut()
        .for_each(|c| *c = [0.0, 0.0, 0.5]);
    assert_ne!(
        disc.view(&clips, &norm).score,
        disc.view(&turning, &norm).score
    );
    let e = TrainedDiscriminator::load(&a.join("checkpoint"), &tiny().amp)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("amp.condition_on_command"), "{e}");
    std::fs::remove_dir_all(&a).ok();
    std::fs::remove_dir_all(&b).ok();
}

/// `amp.feature_filter_s`: the run resumes exactly, and the clip features the discriminator
/// sees are the raw ones low-passed along each clip.
#[test]
fn a_low_passed_run_resumes_exactly_and_its_clips_are_filtered_alike() {
    let mut cfg = tiny();
    cfg.amp.feature_filter_s = 0.1;
    let (a, b, _) = straight_and_resumed(&cfg, "low-pass");
    let assets = default_assets_dir();
    let raw = drdp_rl::runner::motion_library(&tiny().amp, &assets).unwrap();
    let filtered = drdp_rl::runner::motion_library(&cfg.amp, &assets).unwrap();
    let alpha = drdp_motion::amp::low_pass_alpha(0.1, 1.0 / raw.clips()[0].fps);
    let (f0, f1) = (raw.frame_features(0, 0), raw.frame_features(0, 1));
    assert_eq!(filtered.frame_features(0, 0), f0);
    for k in 0..drdp_motion::AMP_FEATURE_DIM {
        let want = f0[k] + alpha * (f1[k] - f0[k]);
        assert!((filtered.frame_features(0, 1)[k] - want).abs() < 1e-5);
    }
    let mut bad = tiny();
    bad.amp.feature_filter_s = -0.1;
    assert!(bad
        .validate()
        .unwrap_err()
        .0
        .contains("amp.feature_filter_s"));
    std::fs::remove_dir_all(&a).ok();
    std::fs::remove_dir_all(&b).ok();
}

/// `amp.mismatched_class_fraction`: clip transitions under another clip's class. With only
/// the stand and forward-walk clips drawn, every stand transition comes back under the walk
/// class and every walking one under the stand class; a run with them resumes exactly; the
/// key needs the conditioning.
#[test]
fn mismatched_class_rows_carry_another_clips_class_and_the_run_resumes_exactly() {
    use rand::SeedableRng;
    let assets = default_assets_dir();
    let mut amp = tiny().amp;
    let lib0 = drdp_rl::runner::motion_library(&amp, &assets).unwrap();
    amp.clip_weights = Some(
        lib0.clips()
            .iter()
            .map(|c| {
                let w = ["stand", "walk_forward"].contains(&c.name.as_str()) as u8 as f64;
                (c.name.clone(), w)
            })
            .collect(),
    );
    let lib = drdp_rl::runner::motion_library(&amp, &assets).unwrap();
    let norm = drdp_rl::normalizer::Normalizer::new(drdp_motion::AMP_FEATURE_DIM, 100.0);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let rows = drdp_rl::amp::mismatched_class_rows(&lib, 200, &norm, &mut rng);
    let w = 2 * drdp_motion::AMP_FEATURE_DIM + drdp_motion::MOTION_CLASS_DIM;
    assert!(rows.len() >= 150 * w, "{} rows", rows.len() / w);
    // Which clip a row's s came from: the nearest frame (the normalizer divides by 1.01).
    let nearest = |x: &[f32], clip: usize| -> f32 {
        (0..lib.clips()[clip].frames())
            .map(|f| {
                let g = lib.frame_features(clip, f);
                x.iter()
                    .zip(g)
                    .map(|(a, b)| (a * 1.01 - b).powi(2))
                    .sum::<f32>()
            })
            .fold(f32::INFINITY, f32::min)
    };
    let index = |name: &str| lib.clips().iter().position(|c| c.name == name).unwrap();
    let (si, wi) = (index("stand"), index("walk_forward"));
    let (mut stand, mut walk) = (0, 0);
    for r in rows.chunks(w) {
        let s = &r[..drdp_motion::AMP_FEATURE_DIM];
        let from_stand = nearest(s, si) < nearest(s, wi);
        match (from_stand, &r[w - 3..]) {
            (true, [1.0, 0.0, 0.0]) => stand += 1,
            (false, [0.0, 0.0, 0.0]) => walk += 1,
            (_, c) => panic!(
                "a transition of the {} clip under class {c:?}",
                if from_stand { "stand" } else { "walk" }
            ),
        }
    }
    assert!(stand > 10 && walk > 10, "{stand} stand, {walk} walk");

    let mut cfg = tiny();
    cfg.amp.condition_on_command = true;
    cfg.amp.mismatched_class_fraction = 0.25;
    let (a, b, _) = straight_and_resumed(&cfg, "mismatch");
    std::fs::remove_dir_all(&a).ok();
    std::fs::remove_dir_all(&b).ok();
    cfg.amp.condition_on_command = false;
    assert!(cfg
        .validate()
        .unwrap_err()
        .0
        .contains("amp.condition_on_command"));
}

/// An actor on a 3-frame observation history: the run resumes exactly, its config writes the
/// key (and a 1-frame one does not), and the exported policy, fed one observation per step,
/// acts like the trained actor on the stacked frames — the first observation repeated at the
/// start and again after `reset_env`.
#[test]
fn history_actor_resumes_exactly_and_acts_on_its_stacked_frames() {
    let mut cfg = tiny();
    cfg.ppo.obs_history = 3;
    assert!(cfg.to_toml().contains("obs_history = 3"));
    assert!(!tiny().to_toml().contains("obs_history"));
    let (a, b, r) = straight_and_resumed(&cfg, "hist");

    let frames: Vec<Vec<f32>> = (0..5)
        .map(|t| {
            (0..OBS_DIM)
                .map(|i| ((i * 31 + t * 17) % 50) as f32 / 25.0 - 1.0)
                .collect()
        })
        .collect();
    let stack =
        |ids: [usize; 3]| -> Vec<f32> { ids.iter().flat_map(|&t| frames[t].clone()).collect() };
    let mut p = ExpertPolicy::load(&b).unwrap();
    assert_eq!(p.meta.obs_history, 3);
    let mut got = vec![0.0f32; drdp_sim::ACTION_DIM];
    for (t, ids) in [[0, 0, 0], [0, 0, 1], [0, 1, 2], [1, 2, 3]]
        .into_iter()
        .enumerate()
    {
        p.act(&frames[t], &[], &mut got);
        assert_eq!(got, r.mean_actions(&stack(ids)), "step {t}");
    }
    p.reset_env(0);
    p.act(&frames[4], &[], &mut got);
    assert_eq!(got, r.mean_actions(&stack([4, 4, 4])), "after reset_env");
    assert_ne!(
        r.mean_actions(&stack([4, 4, 4])),
        r.mean_actions(&stack([2, 3, 4])),
        "the actor ignores its past frames"
    );
    std::fs::remove_dir_all(&a).ok();
    std::fs::remove_dir_all(&b).ok();
}

/// An actor with a speed-driven gait clock (and the symmetry augmentation, which mirrors the
/// clock too): the run resumes exactly, pays the feet for following the clock, and the
/// exported policy, fed one observation per step, acts like the trained actor on the
/// observation followed by the clock phase the observed commands integrate to — from 0 again
/// after `reset_env`.
#[test]
fn clock_actor_resumes_exactly_and_sees_the_clock_of_its_step() {
    let mut cfg = tiny();
    cfg.env.rewards.gait_clock_period_s = Some(0.8);
    cfg.env.rewards.gait_clock_hz_per_mps = 0.5;
    cfg.env.rewards.gait_contact = 0.3;
    cfg.ppo.symmetry_augmentation = true;
    let (a, b, r) = straight_and_resumed(&cfg, "clock");
    let paid: f64 = metrics(&a)
        .iter()
        .flat_map(|m| m["reward_terms"].as_array().unwrap().clone())
        .filter(|t| t[0] == "gait_contact")
        .map(|t| t[1].as_f64().unwrap())
        .sum();
    assert!(paid > 0.0, "the feet earned nothing for the clock");

    let mut p = ExpertPolicy::load(&b).unwrap();
    let clock = p.meta.gait_clock.expect("the policy keeps its clock");
    assert_eq!((clock.period_s, clock.hz_per_mps), (0.8, 0.5));
    let obs: Vec<f32> = (0..OBS_DIM).map(|i| (i % 9) as f32 / 4.0 - 1.0).collect();
    let cmd = &obs[drdp_sim::ObsLayout::COMMAND];
    let xy = [cmd[0], cmd[1]];
    assert!(
        clock.frequency_hz(xy) > 1.0 / 0.8,
        "the observed command walks: {xy:?}"
    );
    let row = |phase: f64| -> Vec<f32> {
        obs.iter()
            .copied()
            .chain(drdp_sim::gait_clock::features(phase))
            .collect()
    };
    let mut got = vec![0.0f32; drdp_sim::ACTION_DIM];
    let mut phase = 0.0;
    for step in 0..3 {
        p.act(&obs, &[], &mut got);
        assert_eq!(got, r.mean_actions(&row(phase)), "step {step}");
        phase = clock.next_phase(phase, step, xy);
    }
    assert!(
        (phase - clock.phase(3)).abs() > 1e-3,
        "it ran at the standing rate"
    );
    p.reset_env(0);
    p.act(&obs, &[], &mut got);
    assert_eq!(got, r.mean_actions(&row(0.0)), "after reset_env");
    assert_ne!(
        r.mean_actions(&row(0.0)),
        r.mean_actions(&row(0.25)),
        "the actor ignores its clock"
    );
    std::fs::remove_dir_all(&a).ok();
    std::fs::remove_dir_all(&b).ok();
}

/// A stage that fades the gait clock out (`rewards.gait_clock_input_scale = 0` from
/// checkpoint 2): the run resumes exactly across it, each saved policy carries the scale it
/// was trained under (1 in the snapshot at 2, 0 at the end), and the faded actor is fed a
/// zero clock whatever the phase.
#[test]
fn a_faded_clock_is_saved_with_its_scale_and_fed_as_zeros() {
    let mut cfg = tiny();
    cfg.env.rewards.gait_clock_period_s = Some(0.4);
    cfg.env.rewards.gait_contact = 0.3;
    cfg.runner.keep_snapshots = true;
    cfg.curriculum = toml::from_str::<ExpertConfig>(
        r#"
        [[curriculum]]
        from_iteration = 2
        env.rewards.gait_contact = 0.0
        env.rewards.gait_clock_input_scale = 0.0
        "#,
    )
    .unwrap()
    .curriculum;
    cfg.validate().unwrap();
    let (a, b, r) = straight_and_resumed(&cfg, "faded-clock");
    let scale = |d: PathBuf| {
        ExpertPolicy::load(&d)
            .unwrap()
            .meta
            .gait_clock
            .expect("the policy keeps its clock")
            .input_scale
    };
    assert_eq!(scale(a.join("snapshots/it-00002/policy")), 1.0);
    assert_eq!(scale(a.join("policy")), 0.0);

    let mut p = ExpertPolicy::load(&b).unwrap();
    let obs: Vec<f32> = (0..OBS_DIM).map(|i| (i % 7) as f32 / 3.0 - 1.0).collect();
    let row: Vec<f32> = obs.iter().copied().chain([0.0, 0.0]).collect();
    let mut got = vec![0.0f32; drdp_sim::ACTION_DIM];
    for step in 0..4 {
        p.act(&obs, &[], &mut got);
        assert_eq!(got, r.mean_actions(&row), "step {step}");
    }
    std::fs::remove_dir_all(&a).ok();
    std::fs::remove_dir_all(&b).ok();
}

/// A clock shown only under slow commands (`rewards.gait_clock_max_speed_mps`): the run
/// resumes exactly, the saved policy keeps the gate, and it is fed the clock of its phase
/// under a slow observed command and (0, 0) under a fast one, its phase running on.
#[test]
fn a_gated_clock_is_saved_with_its_gate_and_hidden_at_speed() {
    let mut cfg = tiny();
    cfg.env.rewards.gait_clock_period_s = Some(0.4);
    cfg.env.rewards.gait_clock_max_speed_mps = Some(0.35);
    cfg.env.rewards.gait_contact = 0.3;
    cfg.validate().unwrap();
    let (a, b, r) = straight_and_resumed(&cfg, "gated-clock");
    let mut p = ExpertPolicy::load(&b).unwrap();
    let clock = p.meta.gait_clock.expect("the policy keeps its clock");
    assert_eq!(clock.max_speed_mps, Some(0.35));
    let with_command = |vx: f32| -> Vec<f32> {
        let mut o: Vec<f32> = (0..OBS_DIM).map(|i| (i % 7) as f32 / 3.0 - 1.0).collect();
        let c = drdp_sim::ObsLayout::COMMAND.start;
        (o[c], o[c + 1], o[c + 2]) = (vx, 0.0, 0.5);
        o
    };
    let row = |o: &[f32], clock: [f32; 2]| -> Vec<f32> { o.iter().copied().chain(clock).collect() };
    let mut got = vec![0.0f32; drdp_sim::ACTION_DIM];
    let (slow, fast) = (with_command(0.0), with_command(1.0));
    let mut phase = 0.0;
    for (step, o) in [&slow, &fast, &fast, &slow].into_iter().enumerate() {
        p.act(o, &[], &mut got);
        let c = &o[drdp_sim::ObsLayout::COMMAND];
        let shown = if c[0] == 0.0 {
            drdp_sim::gait_clock::features(phase)
        } else {
            [0.0, 0.0]
        };
        assert_eq!(got, r.mean_actions(&row(o, shown)), "step {step}");
        phase = clock.next_phase(phase, step as u32, [c[0], c[1]]);
    }
    assert!(phase > 0.0, "the phase ran on");
    std::fs::remove_dir_all(&a).ok();
    std::fs::remove_dir_all(&b).ok();
}

/// libtorch has one random generator per process: loading a policy (its throw-away
/// initialization draws from it) in another thread while a run initializes its networks must
/// not change that run's numbers. Before the loaders took the generator's lock, two tests
/// doing this in parallel made `a_low_passed_run_resumes_exactly…` fail now and then.
#[test]
fn loading_policies_in_another_thread_leaves_a_run_unchanged() {
    let assets = default_assets_dir();
    let mut cfg = tiny();
    cfg.runner.iterations = 1;
    let alone = dir("rng-alone");
    Runner::new(cfg.clone(), &alone, &assets)
        .unwrap()
        .run(|_| {})
        .unwrap();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let loader = {
        let (stop, policy) = (stop.clone(), alone.join("policy"));
        std::thread::spawn(move || {
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                ExpertPolicy::load(&policy).unwrap();
            }
        })
    };
    for k in 0..3 {
        let beside = dir(&format!("rng-beside-{k}"));
        Runner::new(cfg.clone(), &beside, &assets)
            .unwrap()
            .run(|_| {})
            .unwrap();
        assert_eq!(
            metrics(&alone),
            metrics(&beside),
            "run {k} beside the loads"
        );
        std::fs::remove_dir_all(&beside).ok();
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    loader.join().unwrap();
    std::fs::remove_dir_all(&alone).ok();
}
