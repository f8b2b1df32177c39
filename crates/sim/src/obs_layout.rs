//! Where each quantity sits in the policy and the privileged (critic) observation (SPEC §2):
//! the one place their layout is written down. The env writes them segment by segment from
//! these ranges, and every reader of a segment — collection's command column, the diffusion
//! policy's command conditioning, the runner's tracking error, the mirror maps — asks for it
//! by name.
use crate::model::NUM_JOINTS;
use std::ops::Range;

/// The policy observation (63): projected gravity 3, q − q_default 19, q̇ 19, command
/// (vx, vy, ω_yaw) 3, previous action 19.
pub struct ObsLayout;

impl ObsLayout {
    pub const GRAVITY: Range<usize> = 0..3;
    pub const JOINT_POS: Range<usize> = 3..3 + NUM_JOINTS;
    pub const JOINT_VEL: Range<usize> = Self::JOINT_POS.end..Self::JOINT_POS.end + NUM_JOINTS;
    pub const COMMAND: Range<usize> = Self::JOINT_VEL.end..Self::JOINT_VEL.end + 3;
    pub const PREV_ACTION: Range<usize> = Self::COMMAND.end..Self::COMMAND.end + NUM_JOINTS;
    pub const DIM: usize = Self::PREV_ACTION.end;
    /// Every segment in order, by name (what the dataset's feature names and the mirror
    /// follow).
    pub const SEGMENTS: [(&'static str, Range<usize>); 5] = [
        ("gravity", Self::GRAVITY),
        ("joint_pos", Self::JOINT_POS),
        ("joint_vel", Self::JOINT_VEL),
        ("command", Self::COMMAND),
        ("prev_action", Self::PREV_ACTION),
    ];
}

/// The privileged observation (69): base linear velocity 3 and angular velocity 3 (base
/// frame), then the policy observation.
pub struct PrivilegedLayout;

impl PrivilegedLayout {
    pub const BASE_LIN_VEL: Range<usize> = 0..3;
    pub const BASE_ANG_VEL: Range<usize> = 3..6;
    pub const POLICY_OBS: Range<usize> = 6..6 + ObsLayout::DIM;
    /// The command inside the embedded policy observation.
    pub const COMMAND: Range<usize> = Self::POLICY_OBS.start + ObsLayout::COMMAND.start
        ..Self::POLICY_OBS.start + ObsLayout::COMMAND.end;
    pub const DIM: usize = Self::POLICY_OBS.end;
    pub const SEGMENTS: [(&'static str, Range<usize>); 3] = [
        ("base_lin_vel", Self::BASE_LIN_VEL),
        ("base_ang_vel", Self::BASE_ANG_VEL),
        ("policy_obs", Self::POLICY_OBS),
    ];

    /// The command (vx, vy, yaw rate) of env `e` in a `[env][DIM]` privileged buffer.
    pub fn command(privileged: &[f32], e: usize) -> [f64; 3] {
        let c = &privileged[e * Self::DIM..(e + 1) * Self::DIM][Self::COMMAND];
        [c[0] as f64, c[1] as f64, c[2] as f64]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_tile_each_observation_in_order() {
        for segs in [&ObsLayout::SEGMENTS[..], &PrivilegedLayout::SEGMENTS[..]] {
            assert_eq!(segs[0].1.start, 0);
            for w in segs.windows(2) {
                assert_eq!(w[0].1.end, w[1].1.start, "{} → {}", w[0].0, w[1].0);
            }
        }
        assert_eq!(ObsLayout::DIM, 63);
        assert_eq!(PrivilegedLayout::DIM, 69);
        assert_eq!(ObsLayout::COMMAND, 41..44);
        assert_eq!(PrivilegedLayout::COMMAND, 47..50);
    }
}
