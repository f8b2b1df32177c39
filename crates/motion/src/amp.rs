//! AMP features: the one function mapping a simulator state to the discriminator's per-frame
//! features, used both on the live simulation and on clip frames (so the two agree exactly).
//!
//! Layout (`AMP_FEATURE_DIM` = 57): joint positions 19, joint velocities 19, base linear
//! velocity 3 and angular velocity 3 (base frame), base height above the terrain 1, then left
//! foot, right foot, left hand, right hand positions relative to the base, in the base frame
//! (4 × 3).
use crate::h1_points::{world_point, HAND_OFFSET};
use drdp_sim::math::{quat_to_mat, rotate_inverse};
use drdp_sim::model::{H1Layout, QPOS_JOINTS, QVEL_JOINTS};
use drdp_sim::NUM_JOINTS;
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::traits::ModelType;

pub const AMP_FEATURE_DIM: usize = 57;

/// The feature groups of the layout above, by name, in order.
pub const AMP_FEATURE_GROUPS: [(&str, std::ops::Range<usize>); 7] = [
    ("joint_pos", 0..19),
    ("joint_vel", 19..38),
    ("base_lin_vel", 38..41),
    ("base_ang_vel", 41..44),
    ("base_height", 44..45),
    ("feet_pos", 45..51),
    ("hands_pos", 51..57),
];

/// The columns of a feature group (a range of `AMP_FEATURE_GROUPS`) in the (s, s′) pair
/// layout the discriminator sees: the group's features of s, then of s′.
pub fn pair_columns(group: &std::ops::Range<usize>) -> Vec<usize> {
    group
        .clone()
        .chain(group.clone().map(|c| c + AMP_FEATURE_DIM))
        .collect()
}

/// The per-step factor α of an exponential low-pass with time constant `tau_s` at steps of
/// `dt_s`: y ← y + α (x − y), α = 1 − e^(−dt/τ) (τ ≤ 0: 1, no filtering).
pub fn low_pass_alpha(tau_s: f64, dt_s: f64) -> f32 {
    if tau_s <= 0.0 {
        1.0
    } else {
        (1.0 - (-dt_s / tau_s).exp()) as f32
    }
}

/// Low-passes a sequence of feature frames (`AMP_FEATURE_DIM` each) in place: the first
/// frame stays, each later one becomes y_t = y_(t−1) + α (x_t − y_(t−1)) — what a policy
/// episode's features go through from its first step (`amp.feature_filter_s`).
pub fn low_pass_frames(frames: &mut [f32], alpha: f32) {
    let d = AMP_FEATURE_DIM;
    let mut raw = vec![0.0f32; d];
    for t in 1..frames.len() / d {
        let (done, rest) = frames.split_at_mut(t * d);
        let (prev, y) = (&done[(t - 1) * d..], &mut rest[..d]);
        raw.copy_from_slice(y);
        y.copy_from_slice(prev);
        low_pass_step(y, &raw, alpha);
    }
}

/// One step of the low-pass, y ← y + α (x − y), element by element; α = 1 passes x through
/// bit for bit (an unfiltered run's features stay exactly the raw ones).
pub fn low_pass_step(y: &mut [f32], x: &[f32], alpha: f32) {
    if alpha == 1.0 {
        y.copy_from_slice(x);
        return;
    }
    for (y, x) in y.iter_mut().zip(x) {
        *y += alpha * (x - *y);
    }
}

/// The vector env's feature hook for AMP: refreshes kinematics (xpos lags `mj_step` by one
/// integration step) and writes `amp_features` above the terrain under the base.
pub fn feature_hook(layout: H1Layout) -> drdp_sim::vec_env::FeatureHook {
    std::sync::Arc::new(move |env: &mut drdp_sim::H1Env, out: &mut [f32]| {
        env.data_mut().kinematics();
        let q = env.data().qpos();
        let th = env.terrain_height(q[0], q[1]);
        amp_features(env.data(), &layout, th, out);
    })
}

/// Writes the features of `data`'s state into `out`. Body positions are read from
/// `data.xpos`, so kinematics must be current for qpos (call `data.kinematics()` after
/// setting a state or after `mj_step`, whose xpos lag one integration step).
pub fn amp_features<M: ModelType>(
    data: &MjData<M>,
    layout: &H1Layout,
    terrain_height_m: f64,
    out: &mut [f32],
) {
    debug_assert_eq!(out.len(), AMP_FEATURE_DIM);
    let qpos = data.qpos();
    let qvel = data.qvel();
    let quat = [qpos[3], qpos[4], qpos[5], qpos[6]];
    let r = quat_to_mat(&quat);
    let mut i = 0;
    let mut put = |v: f64| {
        out[i] = v as f32;
        i += 1;
    };
    (0..NUM_JOINTS).for_each(|j| put(qpos[QPOS_JOINTS + j]));
    (0..NUM_JOINTS).for_each(|j| put(qvel[QVEL_JOINTS + j]));
    rotate_inverse(&r, &[qvel[0], qvel[1], qvel[2]])
        .iter()
        .for_each(|&v| put(v));
    (3..6).for_each(|k| put(qvel[k]));
    put(qpos[2] - terrain_height_m);
    let base = [qpos[0], qpos[1], qpos[2]];
    for (body, local) in [
        (layout.left_foot_body, [0.0; 3]),
        (layout.right_foot_body, [0.0; 3]),
        (layout.left_hand_body, HAND_OFFSET),
        (layout.right_hand_body, HAND_OFFSET),
    ] {
        let p = world_point(data, body, &local);
        let rel = rotate_inverse(&r, &[p[0] - base[0], p[1] - base[1], p[2] - base[2]]);
        rel.iter().for_each(|&v| put(v));
    }
    debug_assert_eq!(i, AMP_FEATURE_DIM);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_low_pass_follows_a_step_exponentially_and_leaves_the_first_frame() {
        let d = AMP_FEATURE_DIM;
        // A step from 0 to 1 at frame 1, τ = 2 steps: 1 − e^(−t/2) after t steps.
        let mut frames: Vec<f32> = (0..6).flat_map(|t| vec![(t > 0) as u8 as f32; d]).collect();
        let alpha = low_pass_alpha(0.04, 0.02);
        assert!((alpha - (1.0 - (-0.5f32).exp())).abs() < 1e-6);
        low_pass_frames(&mut frames, alpha);
        assert_eq!(frames[0], 0.0);
        for t in 1..6 {
            let want = 1.0 - (-(t as f32) / 2.0).exp();
            assert!((frames[t * d + 7] - want).abs() < 1e-5, "frame {t}");
        }
        // τ = 0: the frames pass unchanged.
        assert_eq!(low_pass_alpha(0.0, 0.02), 1.0);
    }
}
