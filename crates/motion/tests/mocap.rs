//! Real motion capture in (issue 19): the CMU clips in `models/mocap/` (see its README for
//! where each comes from) retarget within the limits — mean keypoint error ≤ 3 cm on a
//! walking clip, every frame beyond 10 cm reported — and each file's skeleton naming is
//! detected from its joint names, including Mixamo's prefixed names and LAFAN1's toes.
use drdp_motion::bvh::{self, Bvh, BvhImportConfig};
use drdp_motion::{IkConfig, Retargeter};
use drdp_sim::default_assets_dir;
use std::path::{Path, PathBuf};

fn mocap(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../models/mocap")
        .join(name)
}

/// (file, naming detected, mean error limit m, share of frames allowed beyond 10 cm, max m).
const CLIPS: &[(&str, &str, f64, f64, f64)] = &[
    // Walks on flat ground: ASF bone names, inches, Z Y X channels.
    ("cmu_02_01_walk.bvh", "cmu-asf", 0.03, 0.02, 0.12),
    // The LeftUpLeg scheme, centimetres, Y X Z channels.
    (
        "cmu_02_02_walk_leftupleg_cm_yxz.bvh",
        "cmu",
        0.03,
        0.02,
        0.12,
    ),
    // Walking over uneven ground onto a flat floor: steps up and down the floor cannot show.
    ("cmu_03_01_uneven.bvh", "cmu-asf", 0.03, 0.05, 0.16),
    // Walking a 330° left turn (playground, flat ground): heading wraps past ±π.
    ("cmu_01_04_walk_turn.bvh", "cmu-asf", 0.03, 0.02, 0.12),
    // Standing, washing hands and face: arms move, feet stay.
    ("cmu_02_10_stand.bvh", "cmu-asf", 0.03, 0.0, 0.10),
    // A stylized start–walk (toe-out, swinging arms): the 3ds Max-friendly naming, 30 Hz.
    (
        "cmu_131_01_start_walk_excerpt.bvh",
        "cmu-hip",
        0.035,
        0.35,
        0.18,
    ),
];

#[test]
fn real_cmu_clips_retarget_within_the_limits_and_their_naming_is_detected() {
    let mut rt = Retargeter::new(&default_assets_dir(), IkConfig::default()).unwrap();
    for &(file, naming, mean_max, over_share, max_m) in CLIPS {
        let path = mocap(file);
        let b = Bvh::load(&path).unwrap();
        let (skeleton, traj) =
            bvh::to_keypoints_detected(&b, &BvhImportConfig::default(), &path).unwrap();
        assert_eq!(skeleton, naming, "{file}");
        let (_, r) = rt.retarget(file, &traj).unwrap();
        let over = r.frames_over(0.10);
        eprintln!(
            "{file}: {} frames, mean {:.2} cm, max {:.1} cm, {over} frames over 10 cm",
            r.frames,
            100.0 * r.mean_keypoint_error_m,
            100.0 * r.max_keypoint_error_m
        );
        assert!(
            r.mean_keypoint_error_m <= mean_max,
            "{file}: mean {}",
            r.mean_keypoint_error_m
        );
        assert!(
            r.max_keypoint_error_m <= max_m,
            "{file}: max {}",
            r.max_keypoint_error_m
        );
        assert!(
            over as f64 <= over_share * r.frames as f64,
            "{file}: {over} of {} frames beyond 10 cm",
            r.frames
        );
        // Every frame beyond the limit is among the reported ones, worst first.
        let worst = r.worst_frames(over.max(1));
        assert!(worst.windows(2).all(|w| w[0].1 >= w[1].1));
        assert_eq!(worst.iter().filter(|w| w.1 > 0.10).count(), over, "{file}");
        assert_eq!(r.frame_errors.len(), r.frames);
    }
}

/// The retargeted turn still turns and the standing clip still stands: heading rate, speed and
/// cadence of the H1 clips against the human motion they came from.
#[test]
fn the_turn_turns_and_the_stand_stands_after_retargeting() {
    let mut rt = Retargeter::new(&default_assets_dir(), IkConfig::default()).unwrap();
    let mut clip_of = |file: &str| {
        let path = mocap(file);
        let b = Bvh::load(&path).unwrap();
        let (_, traj) = bvh::to_keypoints_detected(&b, &BvhImportConfig::default(), &path).unwrap();
        rt.retarget(file, &traj).unwrap().0
    };
    let turn = clip_of("cmu_01_04_walk_turn.bvh");
    // 5.5 s, about 330° to the left while walking at ~0.8 m/s (the human's pelvis).
    let heading = turn.mean_yaw_rate() * turn.duration_s();
    assert!(
        (5.3..6.3).contains(&heading),
        "heading change {heading} rad"
    );
    assert!(
        (0.6..1.0).contains(&turn.mean_root_speed()),
        "{}",
        turn.mean_root_speed()
    );
    assert!(
        (80.0..130.0).contains(&turn.cadence_steps_per_min()),
        "{}",
        turn.cadence_steps_per_min()
    );
    let stand = clip_of("cmu_02_10_stand.bvh");
    assert!(
        stand.mean_root_speed() < 0.05,
        "{}",
        stand.mean_root_speed()
    );
    assert_eq!(stand.cadence_steps_per_min(), 0.0);
    assert!(
        stand.mean_yaw_rate().abs() < 0.2,
        "{}",
        stand.mean_yaw_rate()
    );
}

#[test]
fn other_namings_are_detected_and_an_unknown_one_lists_the_joints() {
    let text = std::fs::read_to_string(mocap("cmu_02_02_walk_leftupleg_cm_yxz.bvh")).unwrap();
    let detect = |t: &str| {
        let b = Bvh::parse(t, Path::new("x.bvh")).unwrap();
        BvhImportConfig::default()
            .resolve(&b, Path::new("x.bvh"))
            .map(|(name, map)| (name, map.left_toe))
    };
    assert_eq!(detect(&text).unwrap().0, "cmu");
    // Mixamo: every joint behind a `mixamorig:` prefix.
    let mixamo = text
        .replace("JOINT ", "JOINT mixamorig:")
        .replace("ROOT Hips", "ROOT mixamorig:Hips");
    assert_eq!(
        detect(&mixamo).unwrap(),
        ("mixamo".into(), Some("LeftToeBase".into()))
    );
    // LAFAN1's toes.
    let lafan = text.replace("ToeBase", "Toe");
    assert_eq!(
        detect(&lafan).unwrap(),
        ("lafan1".into(), Some("LeftToe".into()))
    );
    // Toes named otherwise: cgspeed's naming without them.
    let no_toes = text.replace("ToeBase", "Digits");
    assert_eq!(detect(&no_toes).unwrap(), ("cmu".into(), None));
    // Legs only (no toes, no arm names known): the legs-only scheme.
    let legs_only = no_toes
        .replace("LeftArm", "LA")
        .replace("RightArm", "RA")
        .replace("LeftForeArm", "LF")
        .replace("RightForeArm", "RF")
        .replace("LeftHand", "LH")
        .replace("RightHand", "RH");
    assert_eq!(detect(&legs_only).unwrap(), ("generic".into(), None));
    // Nothing known: one message with the file's joints and the fix.
    let unknown = text.replace("LeftUpLeg", "Thigh_L");
    let e = detect(&unknown).unwrap_err().to_string();
    assert!(
        e.contains("no known skeleton naming")
            && e.contains("Thigh_L")
            && e.contains("[joint_map]"),
        "{e}"
    );
}
