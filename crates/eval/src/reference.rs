//! The reference an evaluation's gait is measured against (issue 16): the shipped clip whose
//! motion is nearest the evaluation's command, with its own gait — the clip played
//! kinematically through the simulator (`replay_gait`) — and its AMP-feature transitions,
//! against which the policy's transitions give the Fréchet distance (`StyleDistance`). Both
//! are standardized on the whole library's feature statistics, as the expert's discriminator
//! normalizer is (std floored at `MIN_FEATURE_STD`), so distances to different clips share
//! one scale and match `drdp expert features`.
use crate::gait::{GaitSummary, GaitTracker};
use drdp_motion::amp::pair_columns;
use drdp_motion::feature_stats::{frechet_distance, select_columns, Standardizer};
use drdp_motion::{Clip, MotionLibrary, AMP_FEATURE_DIM, AMP_FEATURE_GROUPS};
use drdp_sim::{EnvShared, H1Env, SimConfig, SimError};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A floor on each feature's standard deviation when standardizing (feature units: rad,
/// rad/s, m/s, m), as the quick experts' `amp.min_feature_std`: the clips hold some joints
/// nearly still, and any departure there would dominate the distance.
pub const MIN_FEATURE_STD: f64 = 0.05;

/// The clip an evaluation compares against.
pub struct Reference {
    pub clip: String,
    /// The clip's gait, played kinematically (none if it never steps, e.g. `stand`).
    pub gait: Option<GaitSummary>,
    standardizer: Standardizer,
    /// The clip's consecutive-frame (s, s′) pairs, standardized.
    pairs: Vec<f32>,
}

/// How far a policy's AMP-feature transitions lie from the reference clip's: the Fréchet
/// distance² of the Gaussians fitted to each, on every (s, s′) feature and per feature
/// group, standardized on the motion library (a clip against itself: 0).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StyleDistance {
    pub clip: String,
    /// Policy transitions the distance is computed from.
    pub transitions: usize,
    pub frechet: f64,
    /// Per group (`drdp_motion::AMP_FEATURE_GROUPS`, s and s′ features together).
    pub groups: Vec<(String, f64)>,
    /// The reference clip's own gait, for the policy's to be read against.
    pub reference_gait: Option<GaitSummary>,
}

/// The clip's mean motion: (forward, lateral) root velocity in its own frame (m/s), yaw rate
/// (rad/s).
fn mean_motion(clip: &Clip) -> [f64; 3] {
    let n = clip.frames();
    let (mut vx, mut vy) = (0.0, 0.0);
    for i in 0..n {
        let v = clip.root_lin_vel_local(i);
        vx += v[0];
        vy += v[1];
    }
    [vx / n as f64, vy / n as f64, clip.mean_yaw_rate()]
}

/// How far above its lowest point in the clip an ankle may be and still count as on the
/// ground when the clip is replayed. The retargeted clips hold the stance foot ~1 mm above
/// the floor (MuJoCo finds no contact at all), so the replay's contacts are geometric:
/// stance ankles stay within 2 mm of their lowest point, swings rise 8 cm.
const REPLAY_CONTACT_HEIGHT_M: f64 = 0.01;

/// The clip's gait when its frames are posed in the simulator one after another (flat
/// ground, no randomization): foot positions from MuJoCo's kinematics, contact while an
/// ankle is within `REPLAY_CONTACT_HEIGHT_M` of its lowest height in the clip.
pub fn replay_gait(clip: &Clip, assets: &Path) -> Result<Option<GaitSummary>, SimError> {
    let mut cfg = SimConfig::default();
    cfg.randomization.only(&[]);
    let mut env = H1Env::new(EnvShared::new(cfg, assets)?, 0, 0);
    let feet: Vec<[[f64; 3]; 2]> = (0..clip.frames())
        .map(|i| {
            let (qpos, qvel) = clip.qpos_qvel(i);
            let data = env.data_mut();
            data.qpos_mut().copy_from_slice(&qpos);
            data.qvel_mut().copy_from_slice(&qvel);
            data.kinematics();
            env.feet_position()
        })
        .collect();
    let lowest = [0, 1].map(|s| feet.iter().map(|f| f[s][2]).fold(f64::INFINITY, f64::min));
    let mut tracker = GaitTracker::default();
    for f in &feet {
        let contact = [0, 1].map(|s| f[s][2] - lowest[s] < REPLAY_CONTACT_HEIGHT_M);
        tracker.record(1.0 / clip.fps, contact, *f, [0.0, 0.0]);
    }
    Ok(GaitSummary::of(&[tracker]))
}

impl Reference {
    /// The shipped clip (`models/motions`) nearest the command of `cfg` (its ranges'
    /// midpoints: the evaluation targets hold the command fixed).
    pub fn shipped_for(cfg: &SimConfig, assets: &Path) -> Result<Reference, SimError> {
        let dir = drdp_motion::default_clips_dir();
        let lib = MotionLibrary::from_dir(&dir, assets)
            .map_err(|e| SimError::Usage(format!("{}: {e}", dir.display())))?;
        let c = &cfg.commands;
        let mid = |r: &drdp_sim::config::Range| 0.5 * (r.min + r.max);
        let command = [
            mid(&c.lin_vel_x_mps),
            mid(&c.lin_vel_y_mps),
            mid(&c.ang_vel_yaw_radps),
        ];
        Reference::for_command(&lib, command, assets)
    }

    /// The library clip nearest `command` (vx, vy, yaw rate) in mean motion.
    pub fn for_command(
        lib: &MotionLibrary,
        command: [f64; 3],
        assets: &Path,
    ) -> Result<Reference, SimError> {
        let distance = |c: &Clip| {
            let m = mean_motion(c);
            (0..3).map(|i| (m[i] - command[i]).powi(2)).sum::<f64>()
        };
        let best = (0..lib.clips().len())
            .min_by(|&a, &b| distance(&lib.clips()[a]).total_cmp(&distance(&lib.clips()[b])))
            .expect("a motion library holds at least one clip");
        Reference::of_clip(lib, best, assets)
    }

    /// The library's clip `index`.
    pub fn of_clip(
        lib: &MotionLibrary,
        index: usize,
        assets: &Path,
    ) -> Result<Reference, SimError> {
        let clip = &lib.clips()[index];
        let w = 2 * AMP_FEATURE_DIM;
        let mut raw = Vec::with_capacity((clip.frames() - 1) * w);
        for f in 0..clip.frames() - 1 {
            raw.extend_from_slice(lib.frame_features(index, f));
            raw.extend_from_slice(lib.frame_features(index, f + 1));
        }
        // The library's per-frame statistics, for s and for s′.
        let frames = Standardizer::fit(&lib.all_features(), AMP_FEATURE_DIM, MIN_FEATURE_STD);
        let standardizer = Standardizer {
            mean: [frames.mean.clone(), frames.mean].concat(),
            std: [frames.std.clone(), frames.std].concat(),
        };
        Ok(Reference {
            clip: clip.name.clone(),
            gait: replay_gait(clip, assets)?,
            pairs: standardizer.apply(&raw),
            standardizer,
        })
    }

    /// The distance of `policy_pairs` (raw (s, s′) AMP features, `2 × AMP_FEATURE_DIM` per
    /// row) from the clip; none with fewer than two rows.
    pub fn distance(&self, policy_pairs: &[f32]) -> Option<StyleDistance> {
        let w = 2 * AMP_FEATURE_DIM;
        let n = policy_pairs.len() / w;
        if n < 2 {
            return None;
        }
        let p = self.standardizer.apply(policy_pairs);
        let groups = AMP_FEATURE_GROUPS
            .iter()
            .map(|(name, range)| {
                let cols = pair_columns(range);
                let d = frechet_distance(
                    &select_columns(&p, w, &cols),
                    &select_columns(&self.pairs, w, &cols),
                    cols.len(),
                );
                (name.to_string(), d)
            })
            .collect();
        Some(StyleDistance {
            clip: self.clip.clone(),
            transitions: n,
            frechet: frechet_distance(&p, &self.pairs, w),
            groups,
            reference_gait: self.gait,
        })
    }
}

impl std::fmt::Display for StyleDistance {
    /// "style vs CLIP: Fréchet F (joint_pos …, …); CLIP's own gait: …".
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "style vs {}: Fréchet {:.1} (", self.clip, self.frechet)?;
        for (i, (g, d)) in self.groups.iter().enumerate() {
            write!(f, "{}{g} {d:.1}", if i > 0 { ", " } else { "" })?;
        }
        write!(f, ")")?;
        match &self.reference_gait {
            Some(g) => write!(f, "; {}'s own {g}", self.clip),
            None => write!(f, "; {} does not step", self.clip),
        }
    }
}
