//! drdp-motion: reference motions for the AMP expert (SPEC §2, §7).
//!
//! Every source produces a `KeypointTrajectory` (`keypoints`): the gait synthesizer (`synth`)
//! and BVH mocap import (`bvh`). `retarget` solves IK on H1 to turn keypoints into a `Clip`
//! (`clip`, saved as `.npz`). `amp` maps simulator states to discriminator features and
//! `library` holds clips for transition sampling and reference-state init; `motion_class`
//! names the kind of clip a command asks for (a conditioned discriminator's extra input);
//! `feature_stats` measures how far two feature distributions lie apart (Fréchet distance).
pub mod amp;
pub mod bvh;
pub mod clip;
pub mod error;
pub mod feature_stats;
pub mod h1_points;
pub mod keypoints;
pub mod library;
pub mod motion_class;
pub mod retarget;
pub mod synth;

pub use amp::{amp_features, AMP_FEATURE_DIM, AMP_FEATURE_GROUPS};
pub use clip::Clip;
pub use error::{MotionError, Result};
pub use keypoints::{Keypoint, KeypointTrajectory, Track};
pub use library::{default_clips_dir, load_clip_dir, MotionLibrary};
pub use motion_class::{motion_class, MOTION_CLASS_DIM};
pub use retarget::{IkConfig, RetargetReport, Retargeter};
pub use synth::{synthesize, ClipKind, GaitParams, Nominal};

use std::path::Path;

/// Synthesizes and retargets the default reference set (every `ClipKind`) — what
/// `drdp motions synth` writes and what the expert uses when given no clips.
pub fn default_reference_set(
    assets: &Path,
    params: &GaitParams,
    seed: u64,
) -> Result<Vec<(Clip, RetargetReport)>> {
    reference_clips(assets, params, seed, &ClipKind::ALL)
}

/// As `default_reference_set`, for the given clip kinds only (e.g. a faster forward walk
/// beside the shipped set).
pub fn reference_clips(
    assets: &Path,
    params: &GaitParams,
    seed: u64,
    kinds: &[ClipKind],
) -> Result<Vec<(Clip, RetargetReport)>> {
    let mut rt = Retargeter::new(assets, IkConfig::default())?;
    let pose = drdp_sim::SimConfig::default().control.default_joint_pos_rad;
    let nominal = Nominal::of_h1(&mut rt, &pose);
    kinds
        .iter()
        .map(|&kind| {
            let traj = synthesize(kind, params, &nominal, seed);
            rt.retarget(kind.name(), &traj)
        })
        .collect()
}
