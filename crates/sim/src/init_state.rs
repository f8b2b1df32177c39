//! Where episodes start. The env asks an `InitStateSource` for a reference state (the
//! motion crate's clip library implements it for reference-state init); without one,
//! `DefaultPose` starts every episode standing still in the default pose.
use crate::model::NUM_JOINTS;
use rand_chacha::ChaCha8Rng;

/// A full robot state without the root position (the env places the robot on the ground).
#[derive(Debug, Clone, PartialEq)]
pub struct InitState {
    /// Root orientation (w, x, y, z); the env adds the episode's spawn yaw.
    pub root_quat: [f64; 4],
    /// Root linear velocity, world frame (m/s).
    pub root_lin_vel: [f64; 3],
    /// Root angular velocity, body frame (rad/s), as in MuJoCo's free-joint qvel.
    pub root_ang_vel: [f64; 3],
    pub joint_pos: [f64; NUM_JOINTS],
    pub joint_vel: [f64; NUM_JOINTS],
    /// Name of the clip (or `default-pose`) and frame index, for the episode metadata.
    pub source: String,
    pub frame: usize,
    /// The velocity command the start is in the middle of following (base frame: vx, vy m/s,
    /// yaw rate rad/s), for `commands.reference_command_fraction`; `None` when the source
    /// knows none (the default pose).
    pub command: Option<[f64; 3]>,
}

/// Supplies reference states for reference-state init (RSI).
pub trait InitStateSource: Send + Sync {
    fn sample(&self, rng: &mut ChaCha8Rng) -> InitState;
}

/// Standing still in the default pose.
pub struct DefaultPose {
    pub joint_pos: [f64; NUM_JOINTS],
}

impl InitStateSource for DefaultPose {
    fn sample(&self, _rng: &mut ChaCha8Rng) -> InitState {
        InitState {
            root_quat: [1.0, 0.0, 0.0, 0.0],
            root_lin_vel: [0.0; 3],
            root_ang_vel: [0.0; 3],
            joint_pos: self.joint_pos,
            joint_vel: [0.0; NUM_JOINTS],
            source: "default-pose".into(),
            frame: 0,
            command: None,
        }
    }
}
