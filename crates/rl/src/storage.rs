//! Rollout storage: one iteration's transitions in flat `[step][env][feature]` buffers, and
//! the advantages/returns computed from them.
use crate::gae::gae;

pub struct RolloutStorage {
    pub steps: usize,
    pub envs: usize,
    pub obs_dim: usize,
    pub critic_dim: usize,
    pub act_dim: usize,
    /// Normalized observations as the networks saw them.
    pub obs: Vec<f32>,
    pub critic_obs: Vec<f32>,
    /// Normalized mirror images of the observations (`record_mirrored_obs`), for the
    /// symmetry loss; empty when it is off.
    pub mirrored_obs: Vec<f32>,
    pub actions: Vec<f32>,
    pub log_probs: Vec<f32>,
    pub values: Vec<f32>,
    pub means: Vec<f32>,
    pub rewards: Vec<f32>,
    pub dones: Vec<u8>,
    pub advantages: Vec<f32>,
    pub returns: Vec<f32>,
    pub filled: usize,
}

impl RolloutStorage {
    pub fn new(
        steps: usize,
        envs: usize,
        obs_dim: usize,
        critic_dim: usize,
        act_dim: usize,
    ) -> RolloutStorage {
        let n = steps * envs;
        RolloutStorage {
            steps,
            envs,
            obs_dim,
            critic_dim,
            act_dim,
            obs: vec![0.0; n * obs_dim],
            critic_obs: vec![0.0; n * critic_dim],
            mirrored_obs: Vec::new(),
            actions: vec![0.0; n * act_dim],
            log_probs: vec![0.0; n],
            values: vec![0.0; n],
            means: vec![0.0; n * act_dim],
            rewards: vec![0.0; n],
            dones: vec![0; n],
            advantages: vec![0.0; n],
            returns: vec![0.0; n],
            filled: 0,
        }
    }

    /// Records step `filled` (every slice covers all envs).
    #[allow(clippy::too_many_arguments)]
    pub fn push(
        &mut self,
        obs: &[f32],
        critic_obs: &[f32],
        actions: &[f32],
        log_probs: &[f32],
        values: &[f32],
        means: &[f32],
        rewards: &[f32],
        dones: &[u8],
    ) {
        let t = self.filled;
        let n = self.envs;
        let put = |dst: &mut Vec<f32>, src: &[f32], w: usize| {
            dst[t * n * w..(t + 1) * n * w].copy_from_slice(src)
        };
        put(&mut self.obs, obs, self.obs_dim);
        put(&mut self.critic_obs, critic_obs, self.critic_dim);
        put(&mut self.actions, actions, self.act_dim);
        put(&mut self.log_probs, log_probs, 1);
        put(&mut self.values, values, 1);
        put(&mut self.means, means, self.act_dim);
        put(&mut self.rewards, rewards, 1);
        self.dones[t * n..(t + 1) * n].copy_from_slice(dones);
        self.filled += 1;
    }

    /// Records the mirrored observations of the step the next `push` records.
    pub fn record_mirrored_obs(&mut self, mirrored: &[f32]) {
        let (t, w) = (self.filled, self.envs * self.obs_dim);
        if self.mirrored_obs.is_empty() {
            self.mirrored_obs = vec![0.0; self.steps * w];
        }
        self.mirrored_obs[t * w..(t + 1) * w].copy_from_slice(mirrored);
    }

    pub fn compute_returns(&mut self, last_values: &[f32], gamma: f32, lambda: f32) {
        let (adv, ret) = gae(
            &self.rewards,
            &self.values,
            &self.dones,
            last_values,
            self.envs,
            gamma,
            lambda,
        );
        self.advantages = adv;
        self.returns = ret;
    }

    pub fn clear(&mut self) {
        self.filled = 0;
    }

    pub fn len(&self) -> usize {
        self.steps * self.envs
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}
