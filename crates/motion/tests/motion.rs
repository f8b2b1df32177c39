//! Reference motions end to end on the real H1 model: synthesized clips retarget within
//! tolerance, IK round trips, AMP features agree between simulator and clips, BVH import,
//! and reference-state init through the simulator.
use drdp_motion::bvh::{self, Bvh, BvhImportConfig};
use drdp_motion::*;
use drdp_sim::config::Family;
use drdp_sim::model::QPOS_JOINTS;
use drdp_sim::{default_assets_dir, EnvShared, H1Env, SimConfig, NUM_JOINTS};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

/// The clip of the default reference set named `name`.
fn reference_clip(name: &str) -> &'static Clip {
    &reference_set()
        .iter()
        .find(|(c, _)| c.name == name)
        .unwrap_or_else(|| panic!("no clip {name}"))
        .0
}

fn reference_set() -> &'static Vec<(Clip, RetargetReport)> {
    static SET: OnceLock<Vec<(Clip, RetargetReport)>> = OnceLock::new();
    SET.get_or_init(|| {
        default_reference_set(&default_assets_dir(), &GaitParams::default(), 0).unwrap()
    })
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

#[test]
fn synthesized_clips_retarget_within_tolerance() {
    let set = reference_set();
    assert_eq!(set.len(), 10);
    let rt = Retargeter::new(&default_assets_dir(), IkConfig::default()).unwrap();
    let ranges = rt.layout().joint_ranges;
    for (clip, r) in set {
        assert_eq!(r.frames, 501, "{}", clip.name);
        assert!(
            r.mean_keypoint_error_m <= 0.02,
            "{}: mean error {}",
            clip.name,
            r.mean_keypoint_error_m
        );
        assert!(
            r.max_keypoint_error_m <= 0.05,
            "{}: max error {}",
            clip.name,
            r.max_keypoint_error_m
        );
        assert!(
            r.max_foot_penetration_m <= 0.01,
            "{}: feet {} m into the floor",
            clip.name,
            r.max_foot_penetration_m
        );
        for q in &clip.joint_pos {
            for j in 0..NUM_JOINTS {
                assert!(
                    q[j] >= ranges[j][0] - 1e-9 && q[j] <= ranges[j][1] + 1e-9,
                    "{}: joint {j} at {}",
                    clip.name,
                    q[j]
                );
            }
        }
    }
    let forward = &set
        .iter()
        .find(|(c, _)| c.name == "walk_forward")
        .unwrap()
        .0;
    let speed = forward.mean_root_speed();
    assert!(
        (speed / GaitParams::default().speed_mps - 1.0).abs() <= 0.1,
        "forward speed {speed}"
    );
    let stand = &set.iter().find(|(c, _)| c.name == "stand").unwrap().0;
    assert!(stand.mean_root_speed() < 1e-6);
}

#[test]
fn ik_round_trip_recovers_poses() {
    let mut rt = Retargeter::new(&default_assets_dir(), IkConfig::default()).unwrap();
    let ranges = rt.layout().joint_ranges;
    let pose = SimConfig::default().control.default_joint_pos_rad;
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let amp: Vec<f64> = (0..NUM_JOINTS)
        .map(|_| rng.random_range(0.05..0.3))
        .collect();
    let phase: Vec<f64> = (0..NUM_JOINTS)
        .map(|_| rng.random_range(0.0..6.28))
        .collect();
    let kinds = Keypoint::ALL;
    let n = 100;
    let mut tracks: Vec<Track> = kinds
        .iter()
        .map(|&k| Track {
            keypoint: k,
            pos: vec![],
            quat: None,
        })
        .collect();
    for k in [0, 1, 2] {
        tracks[k].quat = Some(vec![]);
    }
    for f in 0..n {
        let t = f as f64 / 50.0;
        let mut qpos = [0.0; 26];
        qpos[0] = 0.3 * t;
        // High enough that no foot touches the floor (the retargeter would lift it).
        qpos[2] = 1.3 + 0.02 * (3.0 * t).sin();
        let yaw = 0.4 * t;
        qpos[3] = (yaw / 2.0).cos();
        qpos[6] = (yaw / 2.0).sin();
        for j in 0..NUM_JOINTS {
            let q = pose[j] + amp[j] * (2.0 * t + phase[j]).sin();
            qpos[QPOS_JOINTS + j] = q.clamp(ranges[j][0] + 0.05, ranges[j][1] - 0.05);
        }
        for (tr, (p, q)) in tracks.iter_mut().zip(rt.keypoints_of(&qpos, &kinds)) {
            tr.pos.push(p);
            if let Some(qs) = tr.quat.as_mut() {
                qs.push(q);
            }
        }
    }
    let traj = KeypointTrajectory { fps: 50.0, tracks };
    let (_, report) = rt.retarget("round_trip", &traj).unwrap();
    assert!(
        report.max_keypoint_error_m <= 0.01,
        "round trip error {report:?}"
    );
}

#[test]
fn clip_npz_round_trip_keeps_the_clip() {
    let (clip, _) = &reference_set()[0];
    let dir = std::env::temp_dir().join(format!("drdp-motion-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("walk.npz");
    clip.save(&path).unwrap();
    let back = Clip::load(&path).unwrap();
    assert_eq!(back.joint_pos, clip.joint_pos);
    assert_eq!(back.root_quat.len(), clip.root_quat.len());
    assert_eq!(back.keypoints.as_ref().unwrap().frames(), 501);
    // A truncated file is a clear error, not a panic.
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let e = Clip::load(&path).unwrap_err().to_string();
    assert!(e.contains("walk.npz"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn amp_features_of_simulator_and_clip_frames_agree() {
    let clips: Vec<Clip> = reference_set().iter().map(|(c, _)| c.clone()).collect();
    let lib = MotionLibrary::new(clips, None, &default_assets_dir()).unwrap();
    let mut cfg = SimConfig::default();
    cfg.randomization.only(&[]);
    let shared = EnvShared::new(cfg, &default_assets_dir()).unwrap();
    let mut env = H1Env::new(shared, 0, 0);
    let layout = env.shared().layout.clone();
    let mut out = [0.0f32; AMP_FEATURE_DIM];
    for (c, frame) in [(0, 0), (0, 123), (4, 250), (8, 499)] {
        let (qpos, qvel) = lib.clips()[c].qpos_qvel(frame);
        let data = env.data_mut();
        data.qpos_mut().copy_from_slice(&qpos);
        data.qvel_mut().copy_from_slice(&qvel);
        data.kinematics();
        amp_features(env.data(), &layout, 0.0, &mut out);
        assert_eq!(
            &out[..],
            lib.frame_features(c, frame),
            "clip {c} frame {frame}"
        );
    }
    // Every frame of every clip played kinematically through the hook the training's vector
    // env calls (terrain height from the env, kinematics refreshed by the hook): the features
    // the discriminator sees for a policy in that state equal the library's for the frame.
    let hook = drdp_motion::amp::feature_hook(layout.clone());
    for (c, clip) in lib.clips().iter().enumerate() {
        for frame in 0..clip.frames() {
            let (qpos, qvel) = clip.qpos_qvel(frame);
            let data = env.data_mut();
            data.qpos_mut().copy_from_slice(&qpos);
            data.qvel_mut().copy_from_slice(&qvel);
            hook(&mut env, &mut out);
            let want = lib.frame_features(c, frame);
            let err = out
                .iter()
                .zip(want)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f32::max);
            assert!(
                err < 1e-5,
                "clip {} frame {frame}: max |Δ| {err}",
                clip.name
            );
        }
    }
    // Transitions are consecutive frames.
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut pairs = vec![0.0f32; 8 * 2 * AMP_FEATURE_DIM];
    lib.sample_transitions(&mut rng, &mut pairs);
    for p in pairs.chunks(2 * AMP_FEATURE_DIM) {
        let found = (0..lib.clips().len()).any(|c| {
            (0..lib.clips()[c].frames() - 1).any(|f| {
                lib.frame_features(c, f) == &p[..AMP_FEATURE_DIM]
                    && lib.frame_features(c, f + 1) == &p[AMP_FEATURE_DIM..]
            })
        });
        assert!(found, "a sampled pair is not two consecutive clip frames");
    }
}

#[test]
fn clip_weights_steer_sampling() {
    let clips: Vec<Clip> = reference_set()
        .iter()
        .take(2)
        .map(|(c, _)| c.clone())
        .collect();
    let lib = MotionLibrary::new(clips, Some(vec![0.0, 1.0]), &default_assets_dir()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    use drdp_sim::init_state::InitStateSource;
    for _ in 0..50 {
        assert_eq!(lib.sample(&mut rng).source, "walk_backward");
    }
    let e = MotionLibrary::new(vec![], None, &default_assets_dir())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("at least one clip"), "{e}");
}

#[test]
fn reference_state_init_starts_episodes_from_clip_frames() {
    let clips: Vec<Clip> = reference_set().iter().map(|(c, _)| c.clone()).collect();
    let lib = Arc::new(MotionLibrary::new(clips, None, &default_assets_dir()).unwrap());
    let mut cfg = SimConfig::default();
    cfg.randomization.only(&[Family::InitState]);
    cfg.randomization.init_state.noise_prob = 0.0;
    let shared =
        EnvShared::with_init_source(cfg, &default_assets_dir(), Some(lib.clone())).unwrap();
    let mut env = H1Env::new(shared, 3, 0);
    let mut names = std::collections::BTreeSet::new();
    for _ in 0..40 {
        env.reset();
        let p = env.params().init_state.clone().unwrap();
        let clip = lib
            .clips()
            .iter()
            .find(|c| c.name == p.source)
            .expect("a clip frame");
        let q = env.data().qpos();
        for j in 0..NUM_JOINTS {
            assert!((q[QPOS_JOINTS + j] - clip.joint_pos[p.frame][j]).abs() < 1e-9);
        }
        names.insert(p.source);
        // The env survives a few steps from a reference state with zero action.
        let r = env.step(&[0.0; NUM_JOINTS]);
        assert!(!r.terminated || env.step_in_episode() > 0);
    }
    assert!(names.len() >= 5, "only {names:?}");
}

#[test]
fn hand_written_bvh_parses_and_retargets() {
    let path = fixture("walk_small.bvh");
    let b = Bvh::load(&path).unwrap();
    assert_eq!(b.joints.len(), 16);
    assert_eq!(b.frames(), 25);
    assert_eq!(b.num_channels, 51);
    let traj = bvh::import(&path, &BvhImportConfig::default()).unwrap();
    assert_eq!(traj.fps, 50.0);
    assert_eq!(traj.frames(), 49); // 0.96 s at 50 Hz
                                   // Forward along +x at 0.2 m/s × H1 scale (0.8 / 0.84).
    let pel = &traj.track(Keypoint::Pelvis).unwrap().pos;
    let speed = (pel.last().unwrap()[0] - pel[0][0]) / 0.96;
    assert!((speed - 0.2 * 0.8 / 0.84).abs() < 0.01, "{speed}");
    let mut rt = Retargeter::new(&default_assets_dir(), IkConfig::default()).unwrap();
    let (clip, report) = rt.retarget("walk_small", &traj).unwrap();
    assert_eq!(clip.frames(), 49);
    assert!(
        report.mean_keypoint_error_m < 0.02 && report.max_keypoint_error_m < 0.05,
        "{report:?}"
    );
}

#[test]
fn malformed_bvh_gives_line_and_expectation() {
    let good = std::fs::read_to_string(fixture("walk_small.bvh")).unwrap();
    let cases: Vec<(String, &str, &str)> = vec![
        (
            good.replacen("HIERARCHY", "HIERARCHIES", 1),
            ":1:",
            "expected `HIERARCHY`",
        ),
        (
            good.replacen("Xrotation", "Wrotation", 1),
            ":5:",
            "unknown channel `Wrotation`",
        ),
        (
            good.replacen("OFFSET 9.00", "OFFSET nine", 1),
            ":8:",
            "expected OFFSET x (a number), found `nine`",
        ),
        (
            good.replacen("Frames: 25", "Frames: 0", 1),
            "",
            "Frames: must be ≥ 1",
        ),
        (good.replacen("MOTION", "MOVES", 1), "", "expected `MOTION`"),
        (
            good.rsplitn(3, '\n').nth(2).unwrap().to_string(),
            "",
            "only",
        ),
        (
            good.replacen(
                "    CHANNELS 3 Zrotation Xrotation Yrotation\n    JOINT LeftLeg",
                "    JOINT LeftLeg",
                1,
            ),
            ":9:",
            "expected `CHANNELS`",
        ),
        (
            format!("{good} 1.0"),
            "",
            "unexpected `1.0` after the last frame",
        ),
        (
            good.replacen("Frame Time: 0.04", "Frame Time: -1", 1),
            "",
            "Frame Time: must be > 0",
        ),
    ];
    for (text, line, what) in cases {
        let e = Bvh::parse(&text, Path::new("bad.bvh"))
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("bad.bvh:") && e.contains(line) && e.contains(what),
            "wanted {line} {what}, got: {e}"
        );
    }
    // A named skeleton without the mapped joints names the field to fix.
    let b = Bvh::parse(&good.replace("LeftFoot", "LFoot"), Path::new("x.bvh")).unwrap();
    let cmu = BvhImportConfig {
        skeleton: "cmu".into(),
        ..BvhImportConfig::default()
    };
    let e = bvh::to_keypoints(&b, &cmu, Path::new("x.bvh"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("joint_map.left_foot") && e.contains("LFoot"),
        "{e}"
    );
}

mod fuzz {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

        #[test]
        fn arbitrary_text_never_panics(s in "\\PC{0,400}") {
            let _ = Bvh::parse(&s, Path::new("fuzz.bvh"));
        }

        #[test]
        fn mutated_files_never_panic(cut in 0usize..4000, junk in "[A-Za-z0-9{}:. \n-]{0,12}", at in 0usize..4000) {
            let good = std::fs::read_to_string(fixture("walk_small.bvh")).unwrap();
            let mut s: String = good.chars().take(cut.max(1) + 600).collect();
            let at = at.min(s.len());
            if s.is_char_boundary(at) {
                s.insert_str(at, &junk);
            }
            if let Ok(b) = Bvh::parse(&s, Path::new("fuzz.bvh")) {
                let _ = bvh::to_keypoints(&b, &BvhImportConfig::default(), Path::new("fuzz.bvh"));
            }
        }
    }
}

/// The largest difference of any joint position between two clips (rad).
fn max_joint_difference(a: &Clip, b: &Clip) -> f64 {
    a.joint_pos
        .iter()
        .zip(&b.joint_pos)
        .flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs()))
        .fold(0.0f64, f64::max)
}

#[test]
fn shipped_reference_clips_match_a_fresh_synthesis() {
    let shipped = load_clip_dir(&default_clips_dir())
        .expect("models/motions (run `drdp motions synth --out models/motions`)");
    assert_eq!(shipped.len(), 10);
    for (fresh, _) in reference_set() {
        let s = shipped
            .iter()
            .find(|c| c.name == fresh.name)
            .unwrap_or_else(|| panic!("{} not shipped", fresh.name));
        let worst = max_joint_difference(s, &fresh);
        assert!(
            worst < 1e-6,
            "{}: shipped clip differs from synthesis by {worst} rad; regenerate models/motions",
            fresh.name
        );
    }
}

#[test]
fn the_fast_forward_clip_matches_a_fresh_synthesis_from_its_parameters() {
    // models/motions-fast: `drdp motions synth --params … --kinds walk_forward --suffix _fast`
    // with the gait parameters written beside it; a forward walk at the evaluation's 1 m/s.
    let dir = default_clips_dir().join("../motions-fast");
    let params: GaitParams =
        toml::from_str(&std::fs::read_to_string(dir.join("gait_params.toml")).unwrap()).unwrap();
    let shipped = Clip::load(&dir.join("walk_forward_fast.npz")).unwrap();
    assert_eq!(shipped.name, "walk_forward_fast");
    let (fresh, _) = reference_clips(&default_assets_dir(), &params, 0, &[ClipKind::Forward])
        .unwrap()
        .remove(0);
    assert_eq!(fresh.name, "walk_forward");
    let worst = max_joint_difference(&shipped, &fresh);
    assert!(worst < 1e-6, "differs from synthesis by {worst} rad");
    assert!(
        (shipped.mean_root_speed() - 1.0).abs() < 0.03,
        "{}",
        shipped.mean_root_speed()
    );
}

/// With `amp.condition_on_command` each clip frame is judged under the class of the command
/// it follows: past the start ramp every synthesized clip has the class its kind names.
#[test]
fn every_clip_frame_has_the_motion_class_of_its_kind_past_the_start() {
    let expected: [(&str, [f32; 3]); 10] = [
        ("walk_forward", [1.0, 0.0, 0.0]),
        ("walk_backward", [-1.0, 0.0, 0.0]),
        ("walk_sideways_left", [0.0, 1.0, 0.0]),
        ("walk_sideways_right", [0.0, -1.0, 0.0]),
        ("turn_in_place_left", [0.0, 0.0, 1.0]),
        ("turn_in_place_right", [0.0, 0.0, -1.0]),
        ("circle_left", [1.0, 0.0, 1.0]),
        ("circle_right", [1.0, 0.0, -1.0]),
        ("figure_8", [1.0, 0.0, 1.0]),
        ("stand", [0.0; 3]),
    ];
    for (name, want) in expected {
        let clip = reference_clip(name);
        // From a fifth in to the figure 8's first loop's end (its second turns the other way).
        let end = if name == "figure_8" {
            clip.frames() * 2 / 5
        } else {
            clip.frames() * 9 / 10
        };
        for f in clip.frames() / 5..end {
            let got = drdp_motion::motion_class(library::frame_command(clip, f));
            assert_eq!(
                got,
                want,
                "{name} frame {f}: {:?}",
                library::frame_command(clip, f)
            );
        }
    }
}

#[test]
fn frame_commands_are_the_commands_the_clips_were_synthesized_for() {
    // GaitParams::default(): 0.8 m/s, 10 s clips; figure 8 turns 2π/5 rad/s in its first half.
    let v = 0.8;
    let expected = [
        ("walk_forward", [v, 0.0, 0.0]),
        ("walk_backward", [-0.6 * v, 0.0, 0.0]),
        ("walk_sideways_left", [0.0, 0.4 * v, 0.0]),
        ("walk_sideways_right", [0.0, -0.4 * v, 0.0]),
        ("turn_in_place_left", [0.0, 0.0, 0.8]),
        ("turn_in_place_right", [0.0, 0.0, -0.8]),
        ("circle_left", [0.75 * v, 0.0, 0.5]),
        ("figure_8", [0.5 * v, 0.0, 2.0 * std::f64::consts::PI / 5.0]),
        ("stand", [0.0; 3]),
    ];
    for (name, want) in expected {
        let clip = reference_clip(name);
        // A quarter in: past the start ramp, in the figure 8's first loop.
        let got = library::frame_command(clip, clip.frames() / 4);
        for k in 0..3 {
            assert!(
                (got[k] - want[k]).abs() < 0.08,
                "{name}: command {got:?}, synthesized for {want:?}"
            );
        }
    }
}
