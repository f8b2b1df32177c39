//! The H1's left–right mirror symmetry (reflection through the base's sagittal x–z plane),
//! as signed permutations of the joint vector, the observations and the action.
//!
//! Why: a policy trained without it can settle into an asymmetric gait — the quick expert's
//! first stages walked ~7° crabwise at a straight-ahead command — although the robot, the
//! reference clips and the command distribution are mirror-symmetric. The PPO learner can add
//! a symmetry loss ‖π(M_o·o) − M_a·π(o)‖² built from these maps (rsl_rl's "mirror loss",
//! `ppo.symmetry_coef`). (Fine-tuning the shipped expert with it did not remove the bias:
//! BENCHMARKS.md, stage 5.)
//!
//! Under the reflection y → −y: joints about x (roll) and z (yaw, torso) change sign, joints
//! about y (pitch, knee, ankle, elbow) keep it, and left and right swap. Menagerie's H1 has
//! the same axes on both sides and mirrored body frames (e.g. the shoulder quats ±0.216), so
//! the maps are exact for its kinematics; its link inertias are mirror images only to ~1 %
//! (the physics test drives two H1s with mirrored actions and bounds the difference).
use crate::env::{ACTION_DIM, OBS_DIM, PRIVILEGED_DIM};
use crate::model::NUM_JOINTS;
use crate::obs_layout::{ObsLayout, PrivilegedLayout};

/// `out[i] = sign[i] · x[index[i]]`, row by row.
#[derive(Debug, Clone, PartialEq)]
pub struct SignedPermutation {
    pub index: Vec<usize>,
    pub sign: Vec<f32>,
}

impl SignedPermutation {
    pub fn dim(&self) -> usize {
        self.index.len()
    }

    /// Applies the map to every row of `x` (`[rows][dim]`).
    pub fn apply(&self, x: &[f32]) -> Vec<f32> {
        let d = self.dim();
        assert_eq!(x.len() % d, 0, "rows of {d} values");
        let mut out = vec![0.0f32; x.len()];
        for (o, r) in out.chunks_mut(d).zip(x.chunks(d)) {
            for ((v, &i), &s) in o.iter_mut().zip(&self.index).zip(&self.sign) {
                *v = s * r[i];
            }
        }
        out
    }

    fn push(&mut self, index: usize, sign: f32) {
        self.index.push(index);
        self.sign.push(sign);
    }

    /// Appends `other` acting on the `other.dim()` values starting at `offset`.
    fn extend(&mut self, other: &SignedPermutation, offset: usize) {
        for (&i, &s) in other.index.iter().zip(&other.sign) {
            self.push(offset + i, s);
        }
    }

    /// A 3-vector reflected through the x–z plane; `pseudo` for angular quantities
    /// (a pseudo-vector picks up det = −1: (−x, y, −z)).
    fn vector3(pseudo: bool) -> SignedPermutation {
        let s = if pseudo {
            [-1.0, 1.0, -1.0]
        } else {
            [1.0, -1.0, 1.0]
        };
        SignedPermutation {
            index: vec![0, 1, 2],
            sign: s.to_vec(),
        }
    }
}

/// The 19 joints (order of `JOINT_NAMES`): legs swap (0–4 ↔ 5–9), arms swap
/// (11–14 ↔ 15–18); yaw and roll joints and the torso change sign.
pub fn joints() -> SignedPermutation {
    // Per joint: (mirror partner, sign).
    const LEG: [f32; 5] = [-1.0, -1.0, 1.0, 1.0, 1.0]; // hip yaw, hip roll, hip pitch, knee, ankle
    const ARM: [f32; 4] = [1.0, -1.0, -1.0, 1.0]; // shoulder pitch, roll, yaw, elbow
    let mut m = SignedPermutation {
        index: Vec::with_capacity(NUM_JOINTS),
        sign: Vec::with_capacity(NUM_JOINTS),
    };
    for side in [5, 0] {
        (0..5).for_each(|k| m.push(side + k, LEG[k]));
    }
    m.push(10, -1.0);
    for side in [15, 11] {
        (0..4).for_each(|k| m.push(side + k, ARM[k]));
    }
    m
}

/// The action (joint-position offsets, joint order).
pub fn action() -> SignedPermutation {
    debug_assert_eq!(ACTION_DIM, NUM_JOINTS);
    joints()
}

/// The policy observation: gravity in the base frame (a vector), joint positions − default,
/// joint velocities, command (vx, vy, ω_yaw → vx, −vy, −ω_yaw), previous action.
pub fn observation() -> SignedPermutation {
    let j = joints();
    let mut m = SignedPermutation {
        index: Vec::with_capacity(OBS_DIM),
        sign: Vec::with_capacity(OBS_DIM),
    };
    m.extend(&SignedPermutation::vector3(false), ObsLayout::GRAVITY.start);
    m.extend(&j, ObsLayout::JOINT_POS.start);
    m.extend(&j, ObsLayout::JOINT_VEL.start);
    let c = ObsLayout::COMMAND.start;
    m.push(c, 1.0);
    m.push(c + 1, -1.0);
    m.push(c + 2, -1.0);
    m.extend(&j, ObsLayout::PREV_ACTION.start);
    debug_assert_eq!(m.dim(), OBS_DIM);
    m
}

/// The privileged observation: base linear velocity (vector), angular velocity
/// (pseudo-vector), then the policy observation.
pub fn privileged() -> SignedPermutation {
    let mut m = SignedPermutation {
        index: Vec::with_capacity(PRIVILEGED_DIM),
        sign: Vec::with_capacity(PRIVILEGED_DIM),
    };
    m.extend(
        &SignedPermutation::vector3(false),
        PrivilegedLayout::BASE_LIN_VEL.start,
    );
    m.extend(
        &SignedPermutation::vector3(true),
        PrivilegedLayout::BASE_ANG_VEL.start,
    );
    m.extend(&observation(), PrivilegedLayout::POLICY_OBS.start);
    debug_assert_eq!(m.dim(), PRIVILEGED_DIM);
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_map_is_an_involution() {
        for m in [joints(), observation(), privileged()] {
            let x: Vec<f32> = (0..2 * m.dim()).map(|i| i as f32 * 0.37 - 5.0).collect();
            assert_eq!(m.apply(&m.apply(&x)), x);
            let mut seen = m.index.clone();
            seen.sort_unstable();
            assert_eq!(seen, (0..m.dim()).collect::<Vec<_>>(), "a permutation");
        }
    }

    #[test]
    fn joint_ranges_and_default_pose_are_mirror_symmetric() {
        // The default pose (q0) must map onto itself, or `q − q0` would not mirror.
        let q0 = crate::config::ControlConfig::default().default_joint_pos_rad;
        let q: Vec<f32> = q0.iter().map(|&v| v as f32).collect();
        assert_eq!(joints().apply(&q), q);
    }
}
