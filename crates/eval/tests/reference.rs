//! The evaluation's reference clip: its replayed gait, its style distance, and that measuring
//! the style changes no other number of an evaluation.
use drdp_eval::{evaluate_against, evaluate_with, Reference, Target};
use drdp_motion::{MotionLibrary, AMP_FEATURE_DIM};
use drdp_sim::{default_assets_dir, ZeroPolicy};

fn library() -> MotionLibrary {
    MotionLibrary::from_dir(&drdp_motion::default_clips_dir(), &default_assets_dir()).unwrap()
}

#[test]
fn the_command_picks_the_clip_and_its_replayed_gait_is_the_clip_s() {
    let lib = library();
    let assets = default_assets_dir();
    let fwd = Reference::for_command(&lib, [1.0, 0.0, 0.0], &assets).unwrap();
    assert_eq!(fwd.clip, "walk_forward");
    // The synthesized walk: 0.79 m/s at 102 steps/min (`drdp motions inspect`) — 1.7–1.8
    // steps/s, strides of ~0.9 m, no asymmetry.
    let g = fwd.gait.expect("walk_forward steps");
    assert!((1.6..2.0).contains(&g.step_frequency_hz), "{g:?}");
    assert!((0.8..1.0).contains(&g.stride_length_m), "{g:?}");
    assert!(g.step_time_asymmetry < 0.05, "{g:?}");
    assert!((0.04..0.15).contains(&g.foot_clearance_m), "{g:?}");
    assert_eq!(
        Reference::for_command(&lib, [-0.5, 0.0, 0.0], &assets)
            .unwrap()
            .clip,
        "walk_backward"
    );
    let stand = Reference::for_command(&lib, [0.0, 0.0, 0.0], &assets).unwrap();
    assert_eq!(stand.clip, "stand");
    assert!(stand.gait.is_none(), "standing does not step");
}

#[test]
fn the_clip_is_at_distance_zero_from_itself_and_a_shift_moves_it() {
    let lib = library();
    let i = lib
        .clips()
        .iter()
        .position(|c| c.name == "walk_forward")
        .unwrap();
    let r = Reference::of_clip(&lib, i, &default_assets_dir()).unwrap();
    let mut pairs = Vec::new();
    for f in 0..lib.clips()[i].frames() - 1 {
        pairs.extend_from_slice(lib.frame_features(i, f));
        pairs.extend_from_slice(lib.frame_features(i, f + 1));
    }
    let same = r.distance(&pairs).unwrap();
    assert!(same.frechet < 1e-6, "{same:?}");
    assert!(same.groups.iter().all(|(_, d)| *d < 1e-6), "{same:?}");
    // The base height raised by 5 cm in s and s′: only that group moves (by (0.05 / σ)² per
    // feature), and the whole distance with it.
    let (_, h) = drdp_motion::AMP_FEATURE_GROUPS
        .iter()
        .find(|(g, _)| *g == "base_height")
        .unwrap()
        .clone();
    let mut raised = pairs.clone();
    for row in raised.chunks_mut(2 * AMP_FEATURE_DIM) {
        for c in h.clone() {
            row[c] += 0.05;
            row[c + AMP_FEATURE_DIM] += 0.05;
        }
    }
    let d = r.distance(&raised).unwrap();
    let group = |name: &str| d.groups.iter().find(|(g, _)| g == name).unwrap().1;
    assert!(group("base_height") > 0.1, "{d:?}");
    assert!(
        group("joint_pos") < 1e-6 && group("feet_pos") < 1e-6,
        "{d:?}"
    );
    assert!(
        (d.frechet - group("base_height")).abs() < 1e-3 * d.frechet,
        "{d:?}"
    );
    assert!(
        r.distance(&pairs[..2 * AMP_FEATURE_DIM]).is_none(),
        "one row: no distance"
    );
}

#[test]
fn measuring_the_style_changes_no_other_number() {
    let assets = default_assets_dir();
    let mut cfg = Target::Flat.config().unwrap();
    cfg.episode.length_s = 1.0;
    let plain =
        evaluate_with(&mut ZeroPolicy, Target::Flat, cfg.clone(), 3, 0, 1, &assets).unwrap();
    let reference = Reference::shipped_for(&cfg, &assets).unwrap();
    let styled = evaluate_against(
        &mut ZeroPolicy,
        Target::Flat,
        cfg,
        3,
        0,
        1,
        &assets,
        Some(&reference),
    )
    .unwrap();
    let style = styled.style.clone().expect("a style distance");
    assert_eq!(style.clip, "walk_forward");
    // Every step of the 50 but the last, whose time-out resets the env.
    assert_eq!(style.transitions, 3 * 49);
    assert!(
        style.frechet > 1.0,
        "standing is far from walking: {style:?}"
    );
    assert_eq!(
        drdp_eval::EvalResult {
            style: None,
            ..styled
        },
        plain
    );
}
