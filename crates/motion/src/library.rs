//! The motion library: reference clips with per-clip weights, their AMP features precomputed,
//! sampling of (s, s′) transition pairs for the discriminator, and reference-state init for
//! the simulator (it implements `drdp_sim::init_state::InitStateSource`).
use crate::amp::{amp_features, AMP_FEATURE_DIM};
use crate::clip::Clip;
use crate::error::{MotionError, Result};
use drdp_sim::init_state::{InitState, InitStateSource};
use drdp_sim::math::{quat_from_yaw, quat_mul, quat_to_mat, yaw};
use drdp_sim::model::{build_model, Ground, H1Layout};
use drdp_sim::SimConfig;
use mujoco_rs::prelude::*;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::path::Path;

pub struct MotionLibrary {
    clips: Vec<Clip>,
    /// Cumulative normalized weights, for sampling a clip.
    cumulative: Vec<f64>,
    /// Per clip, per frame: the AMP features (row-major, `AMP_FEATURE_DIM` per frame).
    features: Vec<Vec<f32>>,
    /// Per clip, per frame: the command the clip follows there (`frame_command`).
    commands: Vec<Vec<[f64; 3]>>,
}

/// Half-width of the window `frame_command` averages over: about one step, so a gait's
/// sway within a stride averages out while a figure-8's changing turn is still followed.
const COMMAND_WINDOW_S: f64 = 0.5;

/// The velocity command a clip follows around frame `f`: its root velocity in its own heading
/// frame (vx, vy) and its yaw rate (world z of the body angular velocity), averaged over
/// ±`COMMAND_WINDOW_S`.
pub fn frame_command(clip: &Clip, f: usize) -> [f64; 3] {
    let half = (COMMAND_WINDOW_S * clip.fps).round() as usize;
    let (lo, hi) = (f.saturating_sub(half), (f + half).min(clip.frames() - 1));
    let mut sum = [0.0; 3];
    for i in lo..=hi {
        let q = clip.root_quat[i];
        let v = in_heading_frame(&q, &clip.root_lin_vel[i]);
        let (w, rz) = (clip.root_ang_vel[i], quat_to_mat(&q)[2]);
        sum[0] += v[0];
        sum[1] += v[1];
        sum[2] += rz[0] * w[0] + rz[1] * w[1] + rz[2] * w[2];
    }
    sum.map(|x| x / (hi - lo + 1) as f64)
}

/// A world-frame vector in the heading frame of orientation `q` (rotated by −yaw about z).
fn in_heading_frame(q: &[f64; 4], v: &[f64; 3]) -> [f64; 3] {
    let (s, c) = (-yaw(q)).sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]]
}

impl MotionLibrary {
    /// Builds the library; `weights` (one per clip, ≥ 0, not all 0) default to equal.
    pub fn new(
        clips: Vec<Clip>,
        weights: Option<Vec<f64>>,
        assets: &Path,
    ) -> Result<MotionLibrary> {
        if clips.is_empty() {
            return Err(MotionError::Invalid(
                "the motion library needs at least one clip".into(),
            ));
        }
        let weights = weights.unwrap_or_else(|| vec![1.0; clips.len()]);
        if weights.len() != clips.len() || weights.iter().any(|w| !(w.is_finite() && *w >= 0.0)) {
            return Err(MotionError::Invalid(format!(
                "clip weights: need {} non-negative numbers, got {weights:?}",
                clips.len()
            )));
        }
        let total: f64 = weights.iter().sum();
        if total <= 0.0 {
            return Err(MotionError::Invalid(
                "clip weights: at least one must be > 0".into(),
            ));
        }
        for c in &clips {
            if c.frames() < 2 {
                return Err(MotionError::Invalid(format!(
                    "clip `{}` has fewer than 2 frames",
                    c.name
                )));
            }
        }
        let mut acc = 0.0;
        let cumulative = weights
            .iter()
            .map(|w| {
                acc += w / total;
                acc
            })
            .collect();
        let h1 = build_model(assets, 1.0, &Ground::Plane, &SimConfig::default())?;
        let layout = H1Layout::from_model(&h1.model)?;
        let mut data = MjData::new(Box::new(h1.model));
        let features = clips
            .iter()
            .map(|c| {
                let mut f = vec![0.0f32; c.frames() * AMP_FEATURE_DIM];
                for i in 0..c.frames() {
                    let (qpos, qvel) = c.qpos_qvel(i);
                    data.qpos_mut().copy_from_slice(&qpos);
                    data.qvel_mut().copy_from_slice(&qvel);
                    data.kinematics();
                    amp_features(
                        &data,
                        &layout,
                        0.0,
                        &mut f[i * AMP_FEATURE_DIM..(i + 1) * AMP_FEATURE_DIM],
                    );
                }
                f
            })
            .collect();
        let commands = clips
            .iter()
            .map(|c| (0..c.frames()).map(|f| frame_command(c, f)).collect())
            .collect();
        Ok(MotionLibrary {
            clips,
            cumulative,
            features,
            commands,
        })
    }

    /// Low-passes every clip's AMP features along the clip with time constant `tau_s`
    /// (`amp.feature_filter_s`; `crate::amp::low_pass_frames` at the clip's own frame rate),
    /// from its first frame, as a policy episode's are from its first step.
    pub fn low_pass_features(&mut self, tau_s: f64) {
        for (c, f) in self.clips.iter().zip(self.features.iter_mut()) {
            crate::amp::low_pass_frames(f, crate::amp::low_pass_alpha(tau_s, 1.0 / c.fps));
        }
    }

    /// Loads every `.npz` clip of `dir` (sorted by file name), equal weights.
    pub fn from_dir(dir: &Path, assets: &Path) -> Result<MotionLibrary> {
        let clips = load_clip_dir(dir)?;
        MotionLibrary::new(clips, None, assets)
    }

    pub fn clips(&self) -> &[Clip] {
        &self.clips
    }

    /// Every frame's AMP features, all clips concatenated (row-major, `AMP_FEATURE_DIM` wide).
    pub fn all_features(&self) -> Vec<f32> {
        self.features.concat()
    }

    /// AMP features of frame `frame` of clip `clip`.
    pub fn frame_features(&self, clip: usize, frame: usize) -> &[f32] {
        &self.features[clip][frame * AMP_FEATURE_DIM..(frame + 1) * AMP_FEATURE_DIM]
    }

    fn sample_clip(&self, rng: &mut impl Rng) -> usize {
        let u: f64 = rng.random();
        self.cumulative
            .iter()
            .position(|&c| u < c)
            .unwrap_or(self.clips.len() - 1)
    }

    /// Fills `out` (n × 2 × `AMP_FEATURE_DIM`) with n expert transitions (s, s′), consecutive
    /// frames of weighted-random clips; returns the command each follows (`frame_command` at
    /// s), for a command-conditioned discriminator.
    pub fn sample_transitions(&self, rng: &mut impl Rng, out: &mut [f32]) -> Vec<[f64; 3]> {
        let pair = 2 * AMP_FEATURE_DIM;
        let mut commands = Vec::with_capacity(out.len() / pair);
        for chunk in out.chunks_mut(pair) {
            let (c, frame) = self.sample_transition_start(rng);
            chunk[..AMP_FEATURE_DIM].copy_from_slice(self.frame_features(c, frame));
            chunk[AMP_FEATURE_DIM..].copy_from_slice(self.frame_features(c, frame + 1));
            commands.push(self.frame_command_of(c, frame));
        }
        commands
    }

    /// (clip, frame) of one expert transition's s, drawn as `sample_transitions` draws it.
    pub fn sample_transition_start(&self, rng: &mut impl Rng) -> (usize, usize) {
        let c = self.sample_clip(rng);
        (c, rng.random_range(0..self.clips[c].frames() - 1))
    }

    /// The command clip `clip` follows at `frame` (`frame_command`, precomputed).
    pub fn frame_command_of(&self, clip: usize, frame: usize) -> [f64; 3] {
        self.commands[clip][frame]
    }
}

impl InitStateSource for MotionLibrary {
    /// A random frame of a weighted-random clip, heading removed (the env adds its own).
    fn sample(&self, rng: &mut ChaCha8Rng) -> InitState {
        let c = self.sample_clip(rng);
        let clip = &self.clips[c];
        let f = rng.random_range(0..clip.frames());
        let q = clip.root_quat[f];
        let unyaw = quat_from_yaw(-yaw(&q));
        InitState {
            root_quat: quat_mul(&unyaw, &q),
            root_lin_vel: in_heading_frame(&q, &clip.root_lin_vel[f]),
            root_ang_vel: clip.root_ang_vel[f],
            joint_pos: clip.joint_pos[f],
            joint_vel: clip.joint_vel[f],
            source: clip.name.clone(),
            frame: f,
            command: Some(self.commands[c][f]),
        }
    }
}

/// Every `.npz` clip in `dir`, sorted by file name.
pub fn load_clip_dir(dir: &Path) -> Result<Vec<Clip>> {
    let entries = std::fs::read_dir(dir).map_err(|e| MotionError::Io {
        path: dir.to_path_buf(),
        message: format!("cannot list clips: {e}"),
    })?;
    let mut paths: Vec<_> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "npz"))
        .collect();
    paths.sort();
    if paths.is_empty() {
        return Err(MotionError::Io {
            path: dir.to_path_buf(),
            message: "holds no .npz clips".into(),
        });
    }
    paths.iter().map(|p| Clip::load(p)).collect()
}

/// The shipped reference set: `models/motions/` of this checkout (`drdp motions synth` output).
pub fn default_clips_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/motions")
}
