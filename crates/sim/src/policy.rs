//! The interface every controller offers to the vector env: a batch of observations in,
//! a batch of actions out. The expert (PPO actor), the diffusion policy and the zero policy
//! implement it, so evaluation and data collection drive them all the same way.
use crate::config::{ControlConfig, SimConfig};
use crate::env::{ACTION_DIM, OBS_DIM};

pub trait BatchPolicy {
    /// `obs` is `[N][OBS_DIM]`, `privileged` `[N][PRIVILEGED_DIM]`; write `[N][ACTION_DIM]`.
    fn act(&mut self, obs: &[f32], privileged: &[f32], actions: &mut [f32]);
    /// Env `env` started a new episode: forget its history (for policies that keep one).
    fn reset_env(&mut self, _env: usize) {}
    fn name(&self) -> String;
    /// The control block (PD gains, action scale, default pose, rates) the policy was
    /// trained under, when it knows it. Evaluation, collection, play, render and export run
    /// a policy on its own control block (`run_on_own_control`): an evaluation target sets
    /// the terrain and the randomization, not the robot's PD law. `None`: the env's own.
    fn control(&self) -> Option<ControlConfig> {
        None
    }
}

/// `cfg` with its control block replaced by the one `policy` was trained under (when the
/// policy records one), so that a policy trained on other gains is judged on its own.
pub fn run_on_own_control(mut cfg: SimConfig, policy: &dyn BatchPolicy) -> SimConfig {
    if let Some(c) = policy.control() {
        cfg.control = c;
    }
    cfg
}

/// Always zero: hold the default pose.
pub struct ZeroPolicy;

impl BatchPolicy for ZeroPolicy {
    fn act(&mut self, obs: &[f32], _privileged: &[f32], actions: &mut [f32]) {
        debug_assert_eq!(obs.len() / OBS_DIM * ACTION_DIM, actions.len());
        actions.iter_mut().for_each(|a| *a = 0.0);
    }
    fn name(&self) -> String {
        "zero".into()
    }
}
