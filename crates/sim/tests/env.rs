//! Behaviour of the H1 environment against the real model: facts, standing, kicks,
//! randomization ranges, scale, terrain queries, determinism, config errors.
use drdp_sim::config::{Family, Range};
use drdp_sim::model::{self, Ground, H1Layout};
use drdp_sim::rewards::TrackingKernel::{self, Exponential as Exp, Gaussian as Gauss};
use drdp_sim::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;
use std::sync::Arc;

fn config(families: &[Family]) -> SimConfig {
    let mut cfg = SimConfig::default();
    cfg.randomization.only(families);
    cfg
}

fn shared(cfg: SimConfig) -> Arc<EnvShared> {
    EnvShared::new(cfg, &default_assets_dir()).expect("H1 model (run `make deps`)")
}

#[test]
fn model_facts_match_spec() {
    let cfg = SimConfig::default();
    let h1 = model::build_model(&default_assets_dir(), 1.0, &Ground::Plane, &cfg).unwrap();
    let layout = H1Layout::from_model(&h1.model).unwrap();
    assert_eq!((layout.nq, layout.nv, layout.nu), (26, 25, 19));
    let mass = model::total_mass(&h1.model);
    assert!((mass - 51.4).abs() < 0.1, "total mass {mass}");
    // Joint order: each actuated joint sits at qpos 7 + i in SPEC order (checked by
    // H1Layout::from_model, which fails otherwise) and its name is as in SPEC.
    assert_eq!(JOINT_NAMES[3], "left_knee");
    assert_eq!(JOINT_NAMES[10], "torso");
    assert_eq!(JOINT_NAMES[18], "right_elbow");
    // Our torque limits are Menagerie's ctrlrange.
    let ctrl = model::menagerie_ctrlrange(&default_assets_dir()).unwrap();
    for (i, lim) in layout.torque_limits.iter().enumerate() {
        assert_eq!(ctrl[i], [-lim, *lim], "joint {}", JOINT_NAMES[i]);
    }
    assert_eq!(h1.model.opt().timestep, 0.005);
}

/// Old policies' PD law (legs 600/5) holds the default pose with a zero action; the H1's own
/// gains do not (standing is the policy's job: the expert's standing is tested in the CLI's
/// `expert_stands` test).
#[test]
fn zero_action_stands_ten_seconds_on_the_legacy_stiff_legs() {
    let mut cfg = config(&[]);
    cfg.control = config::ControlConfig::legacy();
    let s = shared(cfg);
    let mut env = H1Env::new(s, 0, 0);
    let a = [0.0f32; ACTION_DIM];
    for step in 0..500 {
        let r = env.step(&a);
        assert!(!r.terminated, "fell at step {step}");
    }
    let h = env.base_height_above_terrain();
    assert!(h > 0.9, "pelvis at {h} m");
}

#[test]
fn observations_have_the_spec_layout() {
    let s = shared(config(&[]));
    let mut venv = VecEnv::new(s, 2, 1, 1).unwrap();
    venv.env_mut(0).set_command([0.5, -0.2, 0.3]);
    venv.step(&vec![0.3f32; 2 * ACTION_DIM]).unwrap();
    let obs = &venv.obs[..OBS_DIM];
    let privileged = &venv.privileged[..PRIVILEGED_DIM];
    // Standing: gravity points down in the base frame.
    assert!(obs[2] < -0.95, "projected gravity z {}", obs[2]);
    // Command and previous action are where SPEC §2 puts them.
    assert_eq!(&obs[41..44], &[0.5, -0.2, 0.3]);
    assert!(obs[44..63].iter().all(|&a| a == 0.3));
    // The privileged observation ends with the policy observation.
    assert_eq!(&privileged[6..], obs);
    let (lin, _) = venv.env(0).base_velocity_local();
    assert_eq!(privileged[0], lin[0] as f32);
}

#[test]
fn a_kick_changes_base_velocity_by_the_sampled_amount() {
    let mut cfg = config(&[Family::Perturbations]);
    cfg.randomization.perturbations.interval_s = 0.02; // a kick every policy step
    let s = shared(cfg);
    let mut env = H1Env::new(s, 7, 0);
    let a = [0.0f32; ACTION_DIM];
    for _ in 0..5 {
        env.step(&a);
    }
    // The kick lands after the physics of a step: compare with the velocity just before it.
    let before = env.base_lin_vel_world();
    env.kick([0.3, -0.4]);
    let after = env.base_lin_vel_world();
    assert!(
        (after[0] - before[0] - 0.3).abs() < 1e-12 && (after[1] - before[1] + 0.4).abs() < 1e-12
    );
    // Scheduled kicks are recorded with amplitudes within U(0, 0.6).
    env.step(&a);
    let kicks = &env.params().kicks;
    assert!(kicks.len() >= 6, "{} kicks", kicks.len());
    for k in kicks {
        let amp = (k.delta_vel_mps[0].powi(2) + k.delta_vel_mps[1].powi(2)).sqrt();
        assert!(amp <= 0.6 + 1e-12, "{amp}");
    }
}

#[test]
fn dynamics_parameters_stay_in_range_and_cover_it() {
    let cfg = config(&[Family::Dynamics]);
    let d = cfg.randomization.dynamics.clone();
    let s = shared(cfg);
    let mut env = H1Env::new(s, 11, 0);
    let mut seen: Vec<(&str, Range, f64, f64)> = vec![
        ("friction", d.friction, f64::MAX, f64::MIN),
        (
            "added_base_mass_kg",
            d.added_base_mass_kg,
            f64::MAX,
            f64::MIN,
        ),
        ("link_mass_mult", d.link_mass_mult, f64::MAX, f64::MIN),
        ("kp_mult", d.pd_gain_mult, f64::MAX, f64::MIN),
        ("kd_mult", d.pd_gain_mult, f64::MAX, f64::MIN),
        (
            "com_displacement_m",
            d.com_displacement_m,
            f64::MAX,
            f64::MIN,
        ),
        ("joint_friction", d.joint_friction, f64::MAX, f64::MIN),
        ("joint_damping", d.joint_damping, f64::MAX, f64::MIN),
    ];
    let nominal_mass = model::total_mass(&env.shared().models[0].model);
    for _ in 0..1000 {
        env.reset();
        let p = env.params().dynamics.clone().expect("dynamics on");
        let values: [Vec<f64>; 8] = [
            vec![p.friction_mult],
            vec![p.added_base_mass_kg],
            p.link_mass_mult[1..].to_vec(),
            vec![p.kp_mult],
            vec![p.kd_mult],
            p.com_displacement_m.to_vec(),
            vec![p.joint_friction],
            vec![p.joint_damping],
        ];
        for (s, vs) in seen.iter_mut().zip(values) {
            for v in vs {
                assert!(s.1.contains(v), "{} = {v} outside {:?}", s.0, s.1);
                s.2 = s.2.min(v);
                s.3 = s.3.max(v);
            }
        }
        // The values reach the model the physics uses.
        let m = env.data().model();
        assert!((m.dof_damping()[6] - p.joint_damping).abs() < 1e-12);
        assert!((m.dof_frictionloss()[24] - p.joint_friction).abs() < 1e-12);
        let (kp, _) = env.gains();
        let (kp0, _) = env.shared().cfg.control.gains.per_joint();
        assert!((kp[3] - kp0[3] * p.kp_mult).abs() < 1e-9);
        let mass = model::total_mass(m);
        assert!((mass - nominal_mass).abs() < 0.2 * nominal_mass + 2.0);
    }
    for (name, r, lo, hi) in seen {
        let span = r.max - r.min;
        assert!(
            lo < r.min + 0.05 * span && hi > r.max - 0.05 * span,
            "{name}: saw [{lo}, {hi}] of {r:?}"
        );
    }
}

#[test]
fn scale_multiplies_mass_by_k_cubed_and_limits_by_k4() {
    let mut cfg = config(&[Family::Scale]);
    cfg.randomization.scale.values = vec![0.8, 1.0, 1.2];
    let s = shared(cfg);
    let base =
        model::total_mass(&s.models[s.models.iter().position(|m| m.scale == 1.0).unwrap()].model);
    for m in &s.models {
        let ratio = model::total_mass(&m.model) / base;
        assert!(
            (ratio / m.scale.powi(3) - 1.0).abs() < 0.01,
            "k {}: mass ratio {ratio}",
            m.scale
        );
    }
    let mut env = H1Env::new(s, 3, 0);
    let mut scales_seen = std::collections::BTreeSet::new();
    for _ in 0..30 {
        env.reset();
        let k = env.params().scale;
        scales_seen.insert((k * 10.0).round() as i64);
        let lim = env.torque_limits()[3];
        assert!((lim - 300.0 * k.powi(4)).abs() < 1e-9);
        // Lengths ×k: the standing pelvis height scales with the body.
        let h = env.base_height_above_terrain();
        assert!((h / k - 0.976).abs() < 0.02, "k {k}: pelvis at {h}");
        let mass = model::total_mass(env.data().model());
        assert!((mass / base / k.powi(3) - 1.0).abs() < 0.01);
    }
    assert_eq!(scales_seen.len(), 3);
}

#[test]
fn terrain_height_queries_match_mujoco_ray_casts() {
    let s = shared(config(&[Family::Terrain]));
    let t = s.cfg.randomization.terrain.clone();
    let mut env = H1Env::new(s, 5, 0);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let floor = env.shared().layout.floor_geom;
    for episode in 0..3 {
        if episode > 0 {
            env.reset();
        }
        let mut max_err: f64 = 0.0;
        for _ in 0..300 {
            let x = rng.random_range(-19.5..19.5);
            let y = rng.random_range(-19.5..19.5);
            let ours = env.terrain_height(x, y);
            assert!(ours.abs() <= t.max_height_m + 1e-9);
            let (geom, dist) =
                env.data_mut()
                    .ray(&[x, y, 5.0], &[0.0, 0.0, -1.0], None, true, Some(1), None);
            if geom != Some(floor) {
                continue; // the robot is in the way
            }
            max_err = max_err.max((5.0 - dist - ours).abs());
        }
        assert!(
            max_err < 1e-4,
            "episode {episode}: height query off by {max_err} m"
        );
    }
    // The robot stands on the terrain: feet rest at the height under them.
    let under = env.terrain_under_feet();
    let h = env.base_height_above_terrain();
    assert!(
        h > 0.85 && h < 1.2,
        "pelvis {h} m above terrain (feet over {under:?})"
    );
}

#[test]
fn results_are_identical_for_one_and_two_threads() {
    let run = |threads: usize| {
        let s = shared(config(&Family::ALL));
        let mut venv = VecEnv::new(s, 6, 42, threads).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut trace = Vec::new();
        for _ in 0..150 {
            let actions: Vec<f32> = (0..6 * ACTION_DIM)
                .map(|_| rng.random_range(-0.5..0.5))
                .collect();
            venv.step(&actions).unwrap();
            trace.extend_from_slice(&venv.obs);
            trace.extend_from_slice(&venv.reward);
            trace.extend(venv.terminated.iter().map(|&t| t as f32));
        }
        let params: Vec<_> = (0..6).map(|i| venv.env(i).params().clone()).collect();
        (trace, params)
    };
    let (a, pa) = run(1);
    let (b, pb) = run(2);
    assert_eq!(pa, pb);
    assert!(
        a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()),
        "traces differ"
    );
}

#[test]
fn episodes_end_and_auto_reset_with_terminal_observations() {
    let mut cfg = config(&[]);
    cfg.episode.length_s = 0.2; // 10 steps
    let s = shared(cfg);
    let mut venv = VecEnv::new(s, 2, 0, 1).unwrap();
    let a = vec![0.0f32; 2 * ACTION_DIM];
    for _ in 0..9 {
        venv.step(&a).unwrap();
        assert_eq!(venv.timed_out, vec![0, 0]);
    }
    venv.step(&a).unwrap();
    assert_eq!(venv.timed_out, vec![1, 1]);
    assert_eq!(venv.terminated, vec![0, 0]);
    assert_eq!(venv.finished_episodes.len(), 2);
    assert_eq!(venv.env(0).episode(), 1);
    assert_eq!(venv.env(0).step_in_episode(), 0);
    // The terminal observation holds the last action; the fresh one starts from zero.
    assert_ne!(&venv.terminal_obs[..OBS_DIM], &venv.obs[..OBS_DIM]);
    // A huge action throws the robot over: a true termination.
    let mut venv = VecEnv::new(shared(config(&[])), 1, 0, 1).unwrap();
    let mut ended = false;
    for _ in 0..200 {
        venv.step(&[3.0f32; ACTION_DIM]).unwrap();
        if venv.terminated[0] == 1 {
            ended = true;
            break;
        }
    }
    assert!(ended, "a wild action should make the robot fall");
}

/// The feature hook (AMP's (s, s′) pairs) sees the live simulation: after every step
/// `next_features` are the state the step reached (before an auto-reset) and `features` the
/// state each env is in now — the reset state when an episode ended. (Until session 8 the
/// step never called the hook: s stayed at the last restart and s′ at zero.)
#[test]
fn feature_hook_features_follow_every_step_and_reset() {
    let mut cfg = config(&[]);
    cfg.episode.length_s = 0.2; // 10 steps
    let mut venv = VecEnv::new(shared(cfg), 2, 0, 1).unwrap();
    // Features: the base position and the joint angles, as the state holds them.
    let hook: drdp_sim::vec_env::FeatureHook = Arc::new(|env: &mut H1Env, out: &mut [f32]| {
        let q = env.data().qpos();
        for (o, v) in out.iter_mut().zip(q.iter()) {
            *o = *v as f32;
        }
    });
    venv.set_feature_hook(8, hook);
    let qpos8 = |venv: &VecEnv, e: usize| -> Vec<f32> {
        venv.env(e).data().qpos()[..8]
            .iter()
            .map(|&v| v as f32)
            .collect()
    };
    assert_eq!(&venv.features[..8], qpos8(&venv, 0).as_slice());
    let a = vec![0.3f32; 2 * ACTION_DIM];
    let mut last = venv.features.clone();
    for step in 0..10 {
        venv.step(&a).unwrap();
        for e in 0..2 {
            let f = e * 8..(e + 1) * 8;
            assert_eq!(
                &venv.features[f.clone()],
                qpos8(&venv, e).as_slice(),
                "step {step}"
            );
            if venv.timed_out[e] == 0 {
                assert_eq!(venv.next_features[f.clone()], venv.features[f.clone()]);
            } else {
                // The step reached a state the reset replaced.
                assert_ne!(venv.next_features[f.clone()], venv.features[f.clone()]);
            }
            assert_ne!(
                venv.next_features[f.clone()],
                last[f.clone()],
                "the state moved"
            );
        }
        last = venv.features.clone();
    }
    assert_eq!(venv.timed_out, vec![1, 1]);
}

#[test]
fn config_errors_name_the_key() {
    let missing = EnvShared::new(SimConfig::default(), Path::new("/nonexistent/unitree_h1"));
    let e = missing.err().expect("must fail").to_string();
    assert!(
        e.contains("/nonexistent/unitree_h1") && e.contains("make deps"),
        "{e}"
    );
    let e = Family::parse_list("dynamics,wind").unwrap_err().to_string();
    assert!(e.contains("wind"), "{e}");
    let e = SimConfig::from_toml_str("[randomization.scale]\nvalues = []\n", Path::new("s.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("randomization.scale.values"), "{e}");
    let e = VecEnv::new(shared(config(&[])), 1, 0, 1)
        .unwrap()
        .step(&[0.0; 3])
        .unwrap_err()
        .to_string();
    assert!(e.contains("expected 19"), "{e}");
}

#[test]
fn self_collisions_off_keeps_ground_contacts_only() {
    let mut cfg = SimConfig::default();
    let with = model::build_model(&default_assets_dir(), 1.0, &Ground::Plane, &cfg).unwrap();
    cfg.physics.self_collisions = false;
    let without = model::build_model(&default_assets_dir(), 1.0, &Ground::Plane, &cfg).unwrap();
    let (ct, ca) = (
        without.model.geom_contype(),
        without.model.geom_conaffinity(),
    );
    let bodies = without.model.geom_bodyid();
    let mut robot_colliders = 0;
    for g in 0..ct.len() {
        let collides_before =
            with.model.geom_contype()[g] != 0 || with.model.geom_conaffinity()[g] != 0;
        if bodies[g] == 0 {
            // The floor is untouched: it still meets every robot geom (contype 1).
            assert_eq!((ct[g], ca[g]), (1, 1));
        } else if collides_before {
            assert_eq!((ct[g], ca[g]), (0, 1), "geom {g}");
            robot_colliders += 1;
        } else {
            assert_eq!((ct[g], ca[g]), (0, 0), "visual geom {g}");
        }
    }
    assert!(robot_colliders > 20, "{robot_colliders} collision geoms");
    // And the robot still stands on the ground (with a zero action on the stiff legs: on the
    // H1's own gains standing is a policy's job).
    cfg.control = config::ControlConfig::legacy();
    let s = shared(cfg);
    let mut env = H1Env::new(s, 0, 0);
    for _ in 0..100 {
        assert!(!env.step(&[0.0f32; ACTION_DIM]).terminated);
    }
    assert!(env.base_height_above_terrain() > 0.9);
}

/// The mirror maps agree with the physics: an env driven by mirrored actions under the
/// mirrored command produces (nearly) the mirrored observations. Nearly: Menagerie's link
/// inertias are not exactly mirror images and the contact solver is not bit-symmetric, so the
/// twins drift apart by ~1 % of the velocities within a few steps; a wrong sign or partner
/// in a map gives an error as large as the signal itself.
#[test]
fn mirrored_actions_give_mirrored_observations() {
    use drdp_sim::mirror;
    let s = shared(config(&[]));
    let (mut env, mut twin) = (H1Env::new(s.clone(), 0, 0), H1Env::new(s, 0, 0));
    let (m_priv, m_act) = (mirror::privileged(), mirror::action());
    env.set_command([0.6, 0.25, -0.4]);
    twin.set_command([0.6, -0.25, 0.4]);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (mut o, mut p) = (vec![0.0f32; OBS_DIM], vec![0.0f32; PRIVILEGED_DIM]);
    let (mut to, mut tp) = (o.clone(), p.clone());
    let dist = |a: &[f32], b: &[f32]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| ((x - y) as f64).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    // Six steps (0.12 s): the errors stay ≤ 2 % of the asymmetric signal (measured: ≤ 1.5 %).
    for step in 0..6 {
        // A clearly asymmetric motion: a sway plus per-joint offsets.
        let phase = step as f32 * 0.3;
        let a: Vec<f32> = (0..ACTION_DIM)
            .map(|j| 0.3 * (phase + j as f32).sin() + rng.random_range(-0.05..0.05))
            .collect();
        env.step(&a);
        twin.step(&m_act.apply(&a));
        env.write_observations(&mut o, &mut p);
        twin.write_observations(&mut to, &mut tp);
        let mp = m_priv.apply(&p);
        // Each block of the privileged observation (which holds the policy one).
        for (name, r) in [
            ("base linear velocity", 0..3),
            ("base angular velocity", 3..6),
            ("projected gravity", 6..9),
            ("joint positions", 9..28),
            ("joint velocities", 28..47),
            ("command", 47..50),
            ("previous action", 50..69),
        ] {
            let (err, raw) = (
                dist(&mp[r.clone()], &tp[r.clone()]),
                dist(&p[r.clone()], &tp[r.clone()]),
            );
            assert!(
                err <= 0.05 * raw + 1e-4,
                "step {step}, {name}: mirrored error {err:.5} vs unmirrored {raw:.5}"
            );
        }
    }
}

#[test]
fn standing_fraction_sets_that_share_of_commands_to_zero() {
    let mut cfg = config(&[]);
    cfg.commands.standing_fraction = 0.3;
    let mut env = H1Env::new(shared(cfg), 0, 0);
    let n = 400;
    let standing = (0..n)
        .filter(|_| {
            env.reset();
            env.command() == [0.0; 3]
        })
        .count();
    let share = standing as f64 / n as f64;
    assert!((share - 0.3).abs() < 0.07, "standing share {share}");
    // Off (the default): never exactly zero, and the command stream is the one without the key.
    let mut plain = H1Env::new(shared(config(&[])), 0, 0);
    plain.reset();
    assert_ne!(plain.command(), [0.0; 3]);
}

#[test]
fn axis_zero_fraction_zeroes_each_command_component_independently() {
    let mut cfg = config(&[]);
    cfg.commands.axis_zero_fraction = 0.5;
    let mut env = H1Env::new(shared(cfg), 0, 0);
    let n = 800;
    let mut zero = [0usize; 3];
    let mut pure_turn = 0;
    for _ in 0..n {
        env.reset();
        let c = env.command();
        for (k, v) in c.iter().enumerate() {
            zero[k] += (*v == 0.0) as usize;
        }
        pure_turn += (c[0] == 0.0 && c[1] == 0.0 && c[2] != 0.0) as usize;
    }
    for (k, z) in zero.iter().enumerate() {
        let share = *z as f64 / n as f64;
        assert!((share - 0.5).abs() < 0.06, "axis {k}: zero share {share}");
    }
    // Independent: a turn in place (vx = vy = 0, ω ≠ 0) comes up about 1/8 of the time.
    let share = pure_turn as f64 / n as f64;
    assert!((share - 0.125).abs() < 0.04, "turn-in-place share {share}");
}

#[test]
fn turn_in_place_fraction_sets_the_share_of_pure_turns() {
    let mut cfg = config(&[]);
    cfg.commands.turn_in_place_fraction = 0.4;
    cfg.commands.standing_fraction = 0.1;
    let (lo, hi) = (
        cfg.commands.ang_vel_yaw_radps.min,
        cfg.commands.ang_vel_yaw_radps.max,
    );
    let mut env = H1Env::new(shared(cfg), 0, 0);
    let n = 1000;
    let (mut turns, mut standing, mut left) = (0usize, 0usize, 0usize);
    for _ in 0..n {
        env.reset();
        let c = env.command();
        if c == [0.0; 3] {
            standing += 1;
        } else if c[0] == 0.0 && c[1] == 0.0 {
            turns += 1;
            assert!((lo..=hi).contains(&c[2]), "{c:?}");
            left += (c[2] > 0.0) as usize;
        } else {
            // The rest are drawn from the whole box: no component zero.
            assert!(c.iter().all(|v| *v != 0.0), "{c:?}");
        }
    }
    let share = |k: usize| k as f64 / n as f64;
    // Standing first (0.1), then a turn in 0.4 of the rest: 0.36.
    assert!(
        (share(standing) - 0.1).abs() < 0.03,
        "standing {}",
        share(standing)
    );
    assert!((share(turns) - 0.36).abs() < 0.05, "turns {}", share(turns));
    // Both directions, as the range is symmetric.
    assert!(
        (left as f64 / turns as f64 - 0.5).abs() < 0.1,
        "left {left} of {turns}"
    );
}

/// The base's world yaw (rad).
fn heading(env: &H1Env) -> f64 {
    let q = env.data().qpos();
    drdp_sim::math::yaw(&[q[3], q[4], q[5], q[6]])
}

#[test]
fn heading_commands_ask_for_the_yaw_rate_that_closes_the_heading_error() {
    let mut cfg = config(&[]);
    cfg.commands.heading_fraction = 1.0;
    cfg.commands.heading_gain = 0.5;
    cfg.commands.ang_vel_yaw_radps = Range::new(-1.0, 1.0);
    let mut env = H1Env::new(shared(cfg), 0, 0);
    let expected = |env: &H1Env| {
        let target = env.heading_target().expect("a heading command");
        (0.5 * drdp_sim::math::wrap_angle(target - heading(env))).clamp(-1.0, 1.0)
    };
    let (mut clipped, mut left, n) = (0, 0, 400);
    for _ in 0..n {
        env.reset();
        let c = env.command();
        let target = env.heading_target().expect("every command holds a heading");
        // Within ±π of the start heading, both ways.
        let offset = target - heading(&env);
        assert!((-std::f64::consts::PI..std::f64::consts::PI).contains(&offset));
        left += (offset > 0.0) as usize;
        assert!((c[2] - expected(&env)).abs() < 1e-12, "{c:?}");
        clipped += (c[2].abs() == 1.0) as usize;
    }
    // 0.5·|offset| > 1 for |offset| > 2 rad: (π − 2)/π ≈ 36 % of the draws.
    let share = clipped as f64 / n as f64;
    assert!((share - 0.36).abs() < 0.07, "clipped share {share}");
    assert!(
        (left as f64 / n as f64 - 0.5).abs() < 0.08,
        "left {left} of {n}"
    );

    // The command follows the robot's heading step by step: turn the base by hand to
    // 0.3 rad short of the target and the next step asks for ~0.15 rad/s.
    env.reset();
    let target = env.heading_target().unwrap();
    {
        let d = env.data_mut();
        let q = drdp_sim::math::quat_from_yaw(target - 0.3);
        d.qpos_mut()[3..7].copy_from_slice(&q);
        d.forward();
    }
    let zero = vec![0.0f32; ACTION_DIM];
    env.step(&zero);
    let c = env.command();
    assert!((c[2] - expected(&env)).abs() < 1e-12);
    assert!((c[2] - 0.15).abs() < 0.02, "{c:?}");
    // Past the target: turn back.
    {
        let d = env.data_mut();
        let q = drdp_sim::math::quat_from_yaw(target + 0.4);
        d.qpos_mut()[3..7].copy_from_slice(&q);
        d.forward();
    }
    env.step(&zero);
    assert!((env.command()[2] + 0.2).abs() < 0.02, "{:?}", env.command());
    // A command set by hand holds its own yaw rate.
    env.set_command([0.5, 0.0, 0.3]);
    assert!(env.heading_target().is_none());
    env.step(&zero);
    assert_eq!(env.command(), [0.5, 0.0, 0.3]);
}

#[test]
fn the_heading_fraction_sets_the_share_of_heading_commands() {
    for (p, lo, hi) in [(0.0, 0.0, 0.0), (0.5, 0.42, 0.58)] {
        let mut cfg = config(&[]);
        cfg.commands.heading_fraction = p;
        cfg.commands.standing_fraction = 0.1;
        let mut env = H1Env::new(shared(cfg), 1, 0);
        let (mut heading, mut standing, n) = (0usize, 0usize, 500);
        for _ in 0..n {
            env.reset();
            if env.command() == [0.0; 3] {
                standing += 1;
                // Standing holds no heading: it stands still, whatever its heading.
                assert!(env.heading_target().is_none());
            }
            heading += env.heading_target().is_some() as usize;
        }
        let moving = (n - standing) as f64;
        let share = heading as f64 / moving;
        assert!((lo..=hi).contains(&share), "p {p}: heading share {share}");
    }
}

/// Bodies whose geoms touched the terrain during 4 s of a limp robot (no torque: it
/// collapses onto the rough ground), and the pelvis height at every physics step.
fn collapse_on_terrain(contacts: config::TerrainContacts) -> (Vec<String>, Vec<f64>) {
    let mut cfg = config(&[Family::Terrain]);
    cfg.physics.terrain_contacts = contacts;
    let s = shared(cfg);
    let mut env = H1Env::new(s, 3, 0);
    let floor = env.shared().layout.floor_geom;
    let mut bodies = std::collections::BTreeSet::new();
    let mut heights = Vec::new();
    for _ in 0..800 {
        let data = env.data_mut();
        data.ctrl_mut().iter_mut().for_each(|u| *u = 0.0);
        data.step();
        heights.push(env.data().qpos()[2]);
        let geom_body = env.data().model().geom_bodyid().to_vec();
        for c in env.data().contact() {
            let (g1, g2) = (c.geom[0] as usize, c.geom[1] as usize);
            let other = if g1 == floor {
                g2
            } else if g2 == floor {
                g1
            } else {
                continue;
            };
            let b = geom_body[other] as usize;
            bodies.insert(
                env.data()
                    .model()
                    .id_to_name(mujoco_rs::wrappers::mj_model::MjtObjBase::mjOBJ_BODY, b)
                    .unwrap_or("?")
                    .to_string(),
            );
        }
    }
    (bodies.into_iter().collect(), heights)
}

#[test]
fn terrain_contacts_keep_the_chosen_geoms_off_the_terrain() {
    let (all, h_all) = collapse_on_terrain(config::TerrainContacts::All);
    let (feet, h_feet) = collapse_on_terrain(config::TerrainContacts::Feet);
    assert!(
        all.iter().any(|b| !b.contains("ankle")),
        "the fall touched only feet: {all:?}"
    );
    assert!(
        feet.iter()
            .all(|b| b.contains("ankle") || b.starts_with("torso")),
        "{feet:?}"
    );
    // Until anything but a foot meets the ground the two are the same physics.
    assert_eq!(h_all[..50], h_feet[..50]);
    assert_ne!(h_all, h_feet);
}

/// The tracking terms against the base velocities, low-passed by hand: with
/// `rewards.tracking_filter_s` they follow the filtered ones, without it the instantaneous;
/// the env scores errors with `kernel` (σ 0.3, off the default so that σ is seen to be used)
/// and the hand-made terms with `by_hand`.
fn tracking_terms_follow(
    filter_s: f64,
    kernel: TrackingKernel,
    by_hand: TrackingKernel,
) -> (f64, f64) {
    let (err, gap, _) = tracking_terms_follow_with(filter_s, None, None, kernel, by_hand);
    (err, gap)
}

/// As `tracking_terms_follow`, with the yaw term's own filter `yaw_filter_s` and σ
/// `yaw_sigma` (both env and hand-made terms); also returns the largest gap between the
/// linear term and the one of the instantaneous velocities.
fn tracking_terms_follow_with(
    filter_s: f64,
    yaw_filter_s: Option<f64>,
    yaw_sigma: Option<f64>,
    kernel: TrackingKernel,
    by_hand: TrackingKernel,
) -> (f64, f64, f64) {
    let mut cfg = config(&[]);
    cfg.rewards.tracking_lin_vel = 1.0;
    cfg.rewards.tracking_ang_vel = 1.0;
    cfg.rewards.tracking_filter_s = filter_s;
    cfg.rewards.yaw_tracking_filter_s = yaw_filter_s;
    cfg.rewards.tracking_kernel = kernel;
    cfg.rewards.tracking_sigma = 0.3;
    cfg.rewards.yaw_tracking_sigma = yaw_sigma;
    let dt = cfg.control.policy_dt_s();
    let mut env = H1Env::new(shared(cfg), 3, 0);
    let planar = |env: &H1Env| {
        let (lin, ang) = env.base_velocity_local();
        [lin[0], lin[1], ang[2]]
    };
    let mut f = planar(&env);
    let alpha = |tau: f64| match tau {
        0.0 => 1.0,
        tau => 1.0 - (-dt / tau).exp(),
    };
    let alphas = [
        alpha(filter_s),
        alpha(filter_s),
        alpha(yaw_filter_s.unwrap_or(filter_s)),
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    // Worst gap between the terms and the hand-filtered velocities, and between the
    // terms and the instantaneous ones (the filter must make a difference).
    let (mut err, mut gap, mut lin_gap) = (0.0f64, 0.0f64, 0.0f64);
    for step in 0..60 {
        let r = env.step(&jittery_action(&mut rng));
        assert!(
            !r.terminated,
            "fell at step {step}, pelvis {}",
            env.base_height_above_terrain()
        );
        let v = planar(&env);
        for k in 0..3 {
            f[k] += alphas[k] * (v[k] - f[k]);
        }
        let c = env.command();
        let k = |e: f64, sigma: f64| match by_hand {
            TrackingKernel::Exponential => (-e).exp(),
            TrackingKernel::Gaussian => (-e * e / sigma).exp(),
        };
        let lin = |u: [f64; 3]| k(((c[0] - u[0]).powi(2) + (c[1] - u[1]).powi(2)).sqrt(), 0.3);
        let ang = |u: [f64; 3]| k((c[2] - u[2]).abs(), yaw_sigma.unwrap_or(0.3));
        let (tl, ta) = (
            r.terms.tracking_lin_vel as f64,
            r.terms.tracking_ang_vel as f64,
        );
        err = err.max((tl - lin(f)).abs()).max((ta - ang(f)).abs());
        gap = gap.max((ta - ang(v)).abs());
        lin_gap = lin_gap.max((tl - lin(v)).abs());
    }
    (err, gap, lin_gap)
}

#[test]
fn tracking_filter_low_passes_the_velocities_the_tracking_terms_see() {
    let (err, gap) = tracking_terms_follow(0.3, Exp, Exp);
    assert!(err < 1e-5, "terms off the filtered velocities by {err}");
    assert!(
        gap > 0.05,
        "filtered yaw term within {gap} of the instantaneous one"
    );
    // Off (the default): the instantaneous velocities, as paper eq. 1.
    let (err, gap) = tracking_terms_follow(0.0, Exp, Exp);
    assert!(err < 1e-5 && gap < 1e-5, "{err} {gap}");
    // The yaw term on its own filter: yaw low-passed, the linear term instantaneous.
    let (err, gap, lin_gap) = tracking_terms_follow_with(0.0, Some(0.5), None, Exp, Exp);
    assert!(
        err < 1e-5,
        "terms off the hand-filtered velocities by {err}"
    );
    assert!(gap > 0.05, "yaw term within {gap} of the instantaneous one");
    assert!(lin_gap < 1e-5, "linear term filtered: {lin_gap}");
    // And the other way: linear filtered, yaw instantaneous.
    let (err, gap, lin_gap) = tracking_terms_follow_with(0.3, Some(0.0), None, Exp, Exp);
    assert!(err < 1e-5 && gap < 1e-5, "{err} {gap}");
    assert!(
        lin_gap > 0.01,
        "linear term within {lin_gap} of the instantaneous one"
    );
}

#[test]
fn gaussian_tracking_kernel_scores_the_error_squared_over_sigma() {
    let (err, _) = tracking_terms_follow(0.0, Gauss, Gauss);
    assert!(err < 1e-5, "terms off exp(−e²/σ) by {err}");
    // And the kernel is in use: exp(−e) of the same steps' errors is not what the env paid.
    let (off, _) = tracking_terms_follow(0.0, Gauss, Exp);
    assert!(
        off > 0.01,
        "the gaussian run's terms match exp(−e) within {off}"
    );
    // The yaw term on its own σ (0.05 against the linear term's 0.3): the env pays exactly
    // the hand-made terms, and less than with one σ for both.
    let (err, _, _) = tracking_terms_follow_with(0.0, None, Some(0.05), Gauss, Gauss);
    assert!(err < 1e-5, "terms off the per-term kernels by {err}");
    let mut cfg = config(&[]);
    cfg.rewards.tracking_kernel = Gauss;
    cfg.rewards.tracking_sigma = 0.3;
    cfg.rewards.yaw_tracking_sigma = Some(0.05);
    let tight = yaw_terms_under_jitter(cfg.clone());
    cfg.rewards.yaw_tracking_sigma = None;
    let loose = yaw_terms_under_jitter(cfg);
    assert!(
        tight < loose - 0.01,
        "yaw term at σ 0.05 {tight} not below σ 0.3's {loose}"
    );
}

/// The mean yaw term over 40 jittery steps of env 3 under `cfg`.
fn yaw_terms_under_jitter(cfg: SimConfig) -> f64 {
    let mut env = H1Env::new(shared(cfg), 3, 0);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut sum = 0.0;
    for _ in 0..40 {
        sum += env.step(&jittery_action(&mut rng)).terms.tracking_ang_vel as f64;
    }
    sum / 40.0
}

/// A jittery action: the pelvis shakes, as under exploration noise.
fn jittery_action(rng: &mut ChaCha8Rng) -> Vec<f32> {
    (0..ACTION_DIM)
        .map(|_| rng.random_range(-0.3..0.3))
        .collect()
}

/// A reference-state source that starts every episode in the default pose but says it is in
/// the middle of following `command` (as a clip library's frame does).
struct PoseWithCommand(Option<[f64; 3]>);

impl init_state::InitStateSource for PoseWithCommand {
    fn sample(&self, rng: &mut ChaCha8Rng) -> init_state::InitState {
        let pose = SimConfig::default().control.default_joint_pos_rad;
        let default = init_state::DefaultPose { joint_pos: pose };
        let mut s = init_state::InitStateSource::sample(&default, rng);
        s.command = self.0;
        s
    }
}

/// The first command of each of `episodes` episodes of env 0, with the start source saying
/// `start_command`, at `commands.reference_command_fraction = fraction`.
fn first_commands(
    start_command: Option<[f64; 3]>,
    fraction: f64,
    episodes: usize,
) -> Vec<[f64; 3]> {
    let mut cfg = config(&[Family::InitState]);
    cfg.commands.reference_command_fraction = fraction;
    let s = EnvShared::with_init_source(
        cfg,
        &default_assets_dir(),
        Some(Arc::new(PoseWithCommand(start_command))),
    )
    .unwrap();
    let mut env = H1Env::new(s, 4, 0);
    (0..episodes)
        .map(|_| {
            let c = env.command();
            env.reset();
            c
        })
        .collect()
}

#[test]
fn reference_command_fraction_hands_a_clip_start_its_own_command() {
    let clip = [0.1, -0.2, 0.7];
    // Always: every episode starts on the clip's command.
    assert!(first_commands(Some(clip), 1.0, 6)
        .iter()
        .all(|c| *c == clip));
    // Never (the default): the drawn commands, exactly as from a source that knows none.
    let drawn = first_commands(None, 0.0, 20);
    assert_eq!(first_commands(Some(clip), 0.0, 20), drawn);
    assert!(drawn.iter().all(|c| *c != clip));
    // Half: some episodes on each (20 episodes: all one way has probability 2·2⁻²⁰).
    let half = first_commands(Some(clip), 0.5, 20);
    let matched = half.iter().filter(|c| **c == clip).count();
    assert!(0 < matched && matched < 20, "{matched} of 20 matched");
    // A start with no command of its own keeps the drawn one whatever the fraction.
    assert!(first_commands(None, 1.0, 6).iter().all(|c| *c != clip));
}

/// `randomization.init_state.default_pose_fraction`: that share of episodes starts standing in
/// the default pose (as the study's targets do) instead of from the reference source, and at 0
/// the source starts every episode as before.
#[test]
fn default_pose_fraction_starts_episodes_standing() {
    struct Clip;
    impl init_state::InitStateSource for Clip {
        fn sample(&self, rng: &mut ChaCha8Rng) -> init_state::InitState {
            let mut s = PoseWithCommand(None).sample(rng);
            s.source = "clip".into();
            s
        }
    }
    let sources = |fraction: f64| -> Vec<String> {
        let mut cfg = config(&[Family::InitState]);
        cfg.randomization.init_state.default_pose_fraction = fraction;
        let s =
            EnvShared::with_init_source(cfg, &default_assets_dir(), Some(Arc::new(Clip))).unwrap();
        let mut env = H1Env::new(s, 4, 0);
        (0..20)
            .map(|_| {
                let name = env.params().init_state.as_ref().unwrap().source.clone();
                env.reset();
                name
            })
            .collect()
    };
    assert!(sources(0.0).iter().all(|n| n == "clip"));
    assert!(sources(1.0).iter().all(|n| n == "default-pose"));
    let half = sources(0.5).iter().filter(|n| *n == "default-pose").count();
    assert!(0 < half && half < 20, "{half} of 20 standing");
    let mut bad = config(&[Family::InitState]);
    bad.randomization.init_state.default_pose_fraction = 1.5;
    let e = bad.validate().unwrap_err().to_string();
    assert!(
        e.contains("randomization.init_state.default_pose_fraction"),
        "{e}"
    );
}

/// The `positive-biped` air-time rule against contact and swing times kept by hand from the
/// feet's contacts along a stepping gait: it pays min(stance time, swing time), capped, in
/// single stance only.
#[test]
fn positive_biped_air_time_pays_what_the_contacts_say() {
    let mut cfg = config(&[]);
    cfg.rewards.feet_air_time = 1.0;
    cfg.rewards.feet_air_time_target_s = 0.3;
    cfg.rewards.feet_air_time_rule = drdp_sim::rewards::FeetAirTimeRule::PositiveBiped;
    let dt = cfg.control.policy_dt_s();
    let mut env = H1Env::new(shared(cfg), 4, 0);
    env.set_command([0.5, 0.0, 0.0]);
    let (mut air, mut stance) = ([0.0f64; 2], [0.0f64; 2]);
    let (mut err, mut paid, mut single) = (0.0f64, 0.0f64, 0);
    for step in 0..150 {
        // Lift the feet in turn (hip pitch back, knee bent), 1 Hz.
        let s = (std::f64::consts::TAU * step as f64 * dt).sin();
        let mut a = vec![0.0f32; ACTION_DIM];
        for (leg, lift) in [(0, s.max(0.0)), (5, (-s).max(0.0))] {
            a[leg + 2] = (-1.6 * lift) as f32;
            a[leg + 3] = (3.2 * lift) as f32;
        }
        let r = env.step(&a);
        if r.terminated {
            break;
        }
        let contact = env.feet_touching_ground();
        for f in 0..2 {
            air[f] += dt;
            stance[f] = if contact[f] { stance[f] + dt } else { 0.0 };
        }
        let want = if contact[0] != contact[1] {
            single += 1;
            let mode = |f: usize| if contact[f] { stance[f] } else { air[f] };
            mode(0).min(mode(1)).min(0.3)
        } else {
            0.0
        };
        for f in 0..2 {
            if contact[f] {
                air[f] = 0.0;
            }
        }
        let got = r.terms.feet_air_time as f64;
        err = err.max((got - want).abs());
        paid = paid.max(got);
    }
    assert!(single > 20, "only {single} steps in single stance");
    assert!(err < 1e-6, "term off the hand-kept times by {err}");
    assert!(paid > 0.05 && paid <= 0.3 + 1e-6, "largest payment {paid}");
}

/// With the gait clock on, every step pays `gait_contact` × the feet whose contact agrees
/// with their phase at the state reached (left at φ, right half a cycle later) and
/// `gait_joint_reference` × the legs' closeness to their phase's bend, and the clock the actor
/// would see restarts with each episode.
#[test]
fn the_gait_terms_pay_the_legs_that_follow_the_clock() {
    let mut cfg = config(&[]);
    cfg.rewards.gait_clock_period_s = Some(0.8);
    cfg.rewards.gait_contact = 0.25;
    cfg.rewards.gait_joint_reference = 0.5;
    cfg.rewards.gait_stance_fraction = 0.6;
    cfg.commands.standing_fraction = 0.0;
    let clock = cfg.gait_clock().unwrap();
    let default_q = cfg.control.default_joint_pos_rad;
    let mut env = H1Env::new(shared(cfg), 3, 0);
    let at = |step: u32| drdp_sim::gait_clock::features(clock.phase(step));
    assert_eq!(env.gait_clock_features(), Some(at(0)));
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let (mut paid, mut unpaid) = (0, 0);
    for step in 1..=60 {
        let r = env.step(&jittery_action(&mut rng));
        assert!(!r.done(), "ended at step {step}");
        let phases = drdp_sim::gait_clock::leg_phases(clock.phase(step));
        let want =
            drdp_sim::rewards::gait_contact(env.feet_touching_ground(), phases, 0.6, env.command());
        assert_eq!(r.terms.gait_contact, (0.25 * want) as f32, "step {step}");
        let q = &env.data().qpos()[7..26];
        let reference = drdp_sim::rewards::gait_joint_reference(
            q,
            &default_q,
            phases,
            0.6,
            0.25,
            env.command(),
        );
        assert_eq!(
            r.terms.gait_joint_reference,
            (0.5 * reference) as f32,
            "step {step}"
        );
        assert_eq!(env.gait_clock_features(), Some(at(step)));
        if want > 0.0 && reference > 0.0 {
            paid += 1;
        } else {
            unpaid += 1;
        }
    }
    assert!(paid > 0, "no step was paid ({unpaid} unpaid)");
    env.reset();
    assert_eq!(env.gait_clock_features(), Some(at(0)));
}

/// A speed-driven clock (`rewards.gait_clock_hz_per_mps`) advances each step by dt · f under
/// the command that step ran with — faster than the fixed clock under a walking command,
/// through command changes within the episode — and restarts with each episode.
#[test]
fn a_speed_driven_clock_integrates_the_commands_the_steps_ran_under() {
    let mut cfg = config(&[]);
    cfg.rewards.gait_clock_period_s = Some(0.5);
    cfg.rewards.gait_clock_hz_per_mps = 1.5;
    cfg.rewards.gait_contact = 0.25;
    cfg.commands.standing_fraction = 0.0;
    cfg.commands.resample_interval_s = 0.4;
    let clock = cfg.gait_clock().unwrap();
    assert!(!clock.is_fixed());
    let mut env = H1Env::new(shared(cfg), 3, 0);
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let (mut phase, mut commands) = (0.0, Vec::new());
    for step in 0..60u32 {
        let c = env.command();
        commands.push(c);
        let xy = [c[0] as f32, c[1] as f32];
        phase = clock.next_phase(phase, step, xy);
        let r = env.step(&jittery_action(&mut rng));
        assert!(!r.done(), "ended at step {}", step + 1);
        assert_eq!(
            env.gait_clock_features(),
            Some(drdp_sim::gait_clock::features(phase)),
            "step {}",
            step + 1
        );
        let want = drdp_sim::rewards::gait_contact(
            env.feet_touching_ground(),
            drdp_sim::gait_clock::leg_phases(phase),
            clock_stance(),
            env.command(),
        );
        assert_eq!(
            r.terms.gait_contact,
            (0.25 * want) as f32,
            "step {}",
            step + 1
        );
    }
    commands.dedup();
    assert!(
        commands.len() > 2,
        "the command changed within the episode: {commands:?}"
    );
    let fixed = clock.phase(60);
    assert!(
        (phase - fixed).abs() > 1e-3,
        "{phase} vs the fixed clock's {fixed}"
    );
    env.reset();
    assert_eq!(
        env.gait_clock_features(),
        Some(drdp_sim::gait_clock::features(0.0))
    );
}

/// The default stance fraction (unitree_rl_gym's).
fn clock_stance() -> f64 {
    drdp_sim::SimConfig::default().rewards.gait_stance_fraction
}

/// A faded clock (`rewards.gait_clock_input_scale`) scales only what the actor sees: under
/// the same seed and actions the env steps, and pays the feet, as with the full clock.
#[test]
fn a_faded_clock_scales_the_input_and_nothing_else() {
    let mut cfg = config(&[]);
    cfg.rewards.gait_clock_period_s = Some(0.4);
    cfg.rewards.gait_contact = 0.25;
    let mut faded_cfg = cfg.clone();
    faded_cfg.rewards.gait_clock_input_scale = 0.5;
    let mut full = H1Env::new(shared(cfg), 5, 0);
    let mut faded = H1Env::new(shared(faded_cfg), 5, 0);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for step in 1..=30 {
        let a = jittery_action(&mut rng);
        let (r, s) = (full.step(&a), faded.step(&a));
        assert_eq!(r.terms.gait_contact, s.terms.gait_contact, "step {step}");
        assert_eq!(full.data().qpos(), faded.data().qpos(), "step {step}");
        let (f, g) = (
            full.gait_clock_features().unwrap(),
            faded.gait_clock_features().unwrap(),
        );
        assert!(
            (g[0] - 0.5 * f[0]).abs() < 1e-6 && (g[1] - 0.5 * f[1]).abs() < 1e-6,
            "step {step}: {f:?} {g:?}"
        );
    }
}

/// A gated clock (`rewards.gait_clock_max_speed_mps`) is the plain clock under slow commands
/// and hidden — (0, 0) to the actor, nothing paid — under faster ones; the physics and the
/// phase do not change. Commands resampled every 0.2 s over 0–1 m/s land on both sides.
#[test]
fn a_gated_clock_shows_and_pays_only_under_slow_commands() {
    let mut cfg = config(&[]);
    // Jittery actions about the default pose stand 80 steps on the stiff legs.
    cfg.control = config::ControlConfig::legacy();
    cfg.rewards.gait_clock_period_s = Some(0.4);
    cfg.rewards.gait_clock_hz_per_mps = 0.8;
    cfg.rewards.gait_contact = 0.25;
    cfg.commands.standing_fraction = 0.0;
    cfg.commands.resample_interval_s = 0.2;
    cfg.commands.lin_vel_x_mps = Range::new(0.0, 1.0);
    cfg.commands.lin_vel_y_mps = Range::new(0.0, 0.0);
    let mut gated_cfg = cfg.clone();
    gated_cfg.rewards.gait_clock_max_speed_mps = Some(0.35);
    gated_cfg.validate().unwrap();
    let mut always = H1Env::new(shared(cfg), 5, 0);
    let mut gated = H1Env::new(shared(gated_cfg), 5, 0);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let (mut hidden, mut shown, mut withheld) = (0, 0, 0.0f32);
    for step in 1..=80 {
        let a = jittery_action(&mut rng);
        let (r, g) = (always.step(&a), gated.step(&a));
        assert!(!r.done(), "ended at step {step}");
        assert_eq!(always.data().qpos(), gated.data().qpos(), "step {step}");
        let c = gated.command();
        if c[0].hypot(c[1]) <= 0.35 {
            shown += 1;
            assert_eq!(g.terms.gait_contact, r.terms.gait_contact, "step {step}");
            assert_eq!(gated.gait_clock_features(), always.gait_clock_features());
        } else {
            hidden += 1;
            assert_eq!(g.terms.gait_contact, 0.0, "step {step}");
            assert_eq!(gated.gait_clock_features(), Some([0.0, 0.0]));
            withheld += r.terms.gait_contact;
        }
    }
    assert!(hidden > 5 && shown > 5, "{hidden} hidden, {shown} shown");
    assert!(
        withheld > 0.0,
        "the always-on clock paid where the gated one did not"
    );
    let mut bad = SimConfig::default();
    bad.rewards.gait_clock_max_speed_mps = Some(0.3);
    let e = bad.validate().unwrap_err().to_string();
    assert!(
        e.contains("gait_clock_max_speed_mps") && e.contains("gait_clock_period_s"),
        "{e}"
    );
    bad.rewards.gait_clock_period_s = Some(0.4);
    bad.rewards.gait_clock_max_speed_mps = Some(-1.0);
    let e = bad.validate().unwrap_err().to_string();
    assert!(e.contains("gait_clock_max_speed_mps"), "{e}");
}
