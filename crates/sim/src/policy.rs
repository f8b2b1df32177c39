//! The interface every controller offers to the vector env: a batch of observations in,
//! a batch of actions out. The expert (PPO actor), the diffusion policy and the zero policy
//! implement it, so evaluation and data collection drive them all the same way.
use crate::env::{ACTION_DIM, OBS_DIM};

pub trait BatchPolicy {
    /// `obs` is `[N][OBS_DIM]`, `privileged` `[N][PRIVILEGED_DIM]`; write `[N][ACTION_DIM]`.
    fn act(&mut self, obs: &[f32], privileged: &[f32], actions: &mut [f32]);
    /// Env `env` started a new episode: forget its history (for policies that keep one).
    fn reset_env(&mut self, _env: usize) {}
    fn name(&self) -> String;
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
