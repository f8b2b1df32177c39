//! N environments stepped in parallel on a dedicated rayon pool, with auto-reset and flat
//! `f32` batch buffers ready for a network. Each env owns its model copy, data and RNG
//! streams, so results are bit-identical for any thread count.
//!
//! Buffer layouts (row-major, one row per env, features in SPEC §2 order):
//! `obs[env][OBS_DIM]`, `privileged[env][PRIVILEGED_DIM]`, `reward[env]`,
//! `reward_terms[env][NUM_REWARD_TERMS]`, `terminated[env]`, `timed_out[env]` (0/1), and
//! `terminal_obs` / `terminal_privileged` (same layouts): the last observation of an episode
//! that ended this step, before the auto-reset overwrote `obs` (for time-out bootstrapping);
//! with a gait clock, `terminal_clock[env][CLOCK_DIM]` too (empty without one).
use crate::env::{check_len, EnvShared, H1Env, StepResult, ACTION_DIM, OBS_DIM, PRIVILEGED_DIM};
use crate::error::{Result, SimError};
use crate::randomization::EpisodeParams;
use crate::rewards::NUM_REWARD_TERMS;
use rayon::prelude::*;
use std::sync::Arc;

pub struct VecEnv {
    envs: Vec<H1Env>,
    pool: rayon::ThreadPool,
    pub obs: Vec<f32>,
    pub privileged: Vec<f32>,
    pub reward: Vec<f32>,
    pub reward_terms: Vec<f32>,
    pub terminated: Vec<u8>,
    pub timed_out: Vec<u8>,
    pub terminal_obs: Vec<f32>,
    pub terminal_privileged: Vec<f32>,
    /// The gait-clock features of those last states (empty when the envs have no clock).
    pub terminal_clock: Vec<f32>,
    /// Parameters of each episode that ended during the last step (env index, params).
    pub finished_episodes: Vec<(usize, EpisodeParams)>,
    /// Extra per-env features from the feature hook (e.g. AMP features), `[env][dim]`:
    /// `features` of the current state, `next_features` of the state each env reached in
    /// the last step, before any auto-reset.
    pub features: Vec<f32>,
    pub next_features: Vec<f32>,
    feature_dim: usize,
    hook: Option<FeatureHook>,
}

/// Computes extra features of an env's current state (it may refresh kinematics).
pub type FeatureHook = Arc<dyn Fn(&mut H1Env, &mut [f32]) + Send + Sync>;

impl VecEnv {
    /// `num_envs` environments with seeds derived from `seed`, stepped on `threads` threads.
    pub fn new(
        shared: Arc<EnvShared>,
        num_envs: usize,
        seed: u64,
        threads: usize,
    ) -> Result<VecEnv> {
        if num_envs == 0 {
            return Err(SimError::Usage("num_envs must be ≥ 1".into()));
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads.max(1))
            .thread_name(|i| format!("drdp-env-{i}"))
            .build()
            .map_err(|e| SimError::Usage(format!("cannot start {threads} threads: {e}")))?;
        let envs: Vec<H1Env> = pool.install(|| {
            (0..num_envs)
                .into_par_iter()
                .map(|i| H1Env::new(Arc::clone(&shared), seed, i as u64))
                .collect()
        });
        let clock_len = envs[0]
            .gait_clock_features()
            .map_or(0, |_| num_envs * crate::gait_clock::CLOCK_DIM);
        let mut v = VecEnv {
            envs,
            pool,
            obs: vec![0.0; num_envs * OBS_DIM],
            privileged: vec![0.0; num_envs * PRIVILEGED_DIM],
            reward: vec![0.0; num_envs],
            reward_terms: vec![0.0; num_envs * NUM_REWARD_TERMS],
            terminated: vec![0; num_envs],
            timed_out: vec![0; num_envs],
            terminal_obs: vec![0.0; num_envs * OBS_DIM],
            terminal_privileged: vec![0.0; num_envs * PRIVILEGED_DIM],
            terminal_clock: vec![0.0; clock_len],
            finished_episodes: Vec::new(),
            features: vec![0.0; num_envs],
            next_features: vec![0.0; num_envs],
            feature_dim: 1,
            hook: None,
        };
        v.write_all_observations();
        Ok(v)
    }

    /// Installs a feature hook of width `dim` and fills `features` for the current states.
    pub fn set_feature_hook(&mut self, dim: usize, hook: FeatureHook) {
        let n = self.envs.len();
        self.feature_dim = dim.max(1);
        self.features = vec![0.0; n * self.feature_dim];
        self.next_features = vec![0.0; n * self.feature_dim];
        self.hook = Some(hook);
        self.refresh_features();
    }

    fn refresh_features(&mut self) {
        if let Some(h) = &self.hook {
            let d = self.feature_dim;
            for (e, f) in self.envs.iter_mut().zip(self.features.chunks_mut(d)) {
                h(e, f);
            }
        }
    }

    /// Replaces every env by a fresh one seeded from `seed` (episode 0), as at construction.
    /// Training runs call this at checkpoints so a resumed run continues identically.
    pub fn restart(&mut self, seed: u64) {
        let shared = Arc::clone(self.envs[0].shared());
        self.restart_with(shared, seed);
    }

    /// As `restart`, on another env config (a training curriculum's next stage).
    pub fn restart_with(&mut self, shared: Arc<EnvShared>, seed: u64) {
        let n = self.envs.len();
        self.envs = self.pool.install(|| {
            (0..n)
                .into_par_iter()
                .map(|i| H1Env::new(Arc::clone(&shared), seed, i as u64))
                .collect()
        });
        self.write_all_observations();
        self.refresh_features();
    }

    pub fn num_envs(&self) -> usize {
        self.envs.len()
    }

    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    pub fn env(&self, i: usize) -> &H1Env {
        &self.envs[i]
    }

    pub fn env_mut(&mut self, i: usize) -> &mut H1Env {
        &mut self.envs[i]
    }

    /// Resets every env to its next episode and refreshes `obs`/`privileged`.
    pub fn reset_all(&mut self) {
        self.pool
            .install(|| self.envs.par_iter_mut().for_each(|e| e.reset()));
        self.write_all_observations();
        self.refresh_features();
    }

    fn write_all_observations(&mut self) {
        for (i, e) in self.envs.iter().enumerate() {
            let (o, p) = (i * OBS_DIM, i * PRIVILEGED_DIM);
            e.write_observations(
                &mut self.obs[o..o + OBS_DIM],
                &mut self.privileged[p..p + PRIVILEGED_DIM],
            );
        }
    }

    /// Whether each env's episode ended (terminated or timed out) in the last step.
    pub fn ended(&self) -> Vec<bool> {
        self.terminated
            .iter()
            .zip(&self.timed_out)
            .map(|(&t, &o)| t == 1 || o == 1)
            .collect()
    }

    /// Steps every env with `actions[env][ACTION_DIM]`; envs that end are reset at once.
    pub fn step(&mut self, actions: &[f32]) -> Result<()> {
        self.step_active(actions, None)
    }

    /// As `step`, but envs with `active[env] == false` are left as they are (not stepped, no
    /// reward, not ended): an evaluation that runs one episode per env stops paying for the
    /// envs whose episode is over. The active envs evolve exactly as under `step` (each env
    /// has its own state and random stream).
    pub fn step_active(&mut self, actions: &[f32], active: Option<&[bool]>) -> Result<()> {
        check_len("actions", actions.len(), self.envs.len() * ACTION_DIM)?;
        if let Some(a) = active {
            check_len("active", a.len(), self.envs.len())?;
        }
        let Self {
            envs,
            pool,
            obs,
            privileged,
            terminal_obs,
            terminal_privileged,
            features,
            next_features,
            feature_dim,
            hook,
            ..
        } = self;
        let d = *feature_dim;
        let hook = hook.as_ref();
        type Ended = Option<(EpisodeParams, Option<[f32; crate::gait_clock::CLOCK_DIM]>)>;
        let results: Vec<(StepResult, Ended)> = pool.install(|| {
            envs.par_iter_mut()
                .zip(actions.par_chunks(ACTION_DIM))
                .zip(obs.par_chunks_mut(OBS_DIM))
                .zip(privileged.par_chunks_mut(PRIVILEGED_DIM))
                .zip(terminal_obs.par_chunks_mut(OBS_DIM))
                .zip(terminal_privileged.par_chunks_mut(PRIVILEGED_DIM))
                .zip(features.par_chunks_mut(d))
                .zip(next_features.par_chunks_mut(d))
                .enumerate()
                .map(|(i, (((((((env, a), o), p), to), tp), f), nf))| {
                    if active.is_some_and(|m| !m[i]) {
                        return (StepResult::default(), None);
                    }
                    let r = env.step(a);
                    // s′ of the transition: the state the step reached, before any reset.
                    if let Some(h) = hook {
                        h(env, nf);
                    }
                    let mut ended = None;
                    if r.done() {
                        env.write_observations(to, tp);
                        ended = Some((env.params().clone(), env.gait_clock_features()));
                        env.reset();
                    }
                    env.write_observations(o, p);
                    // s of the next transition: the state the env is in now.
                    if let Some(h) = hook {
                        if ended.is_some() {
                            h(env, f);
                        } else {
                            f.copy_from_slice(nf);
                        }
                    }
                    (r, ended)
                })
                .collect()
        });
        self.finished_episodes.clear();
        for (i, (r, ended)) in results.into_iter().enumerate() {
            self.reward[i] = r.reward;
            self.reward_terms[i * NUM_REWARD_TERMS..(i + 1) * NUM_REWARD_TERMS]
                .copy_from_slice(&r.terms.to_array());
            self.terminated[i] = r.terminated as u8;
            self.timed_out[i] = r.timed_out as u8;
            if let Some((p, clock)) = ended {
                if let Some(c) = clock {
                    let k = crate::gait_clock::CLOCK_DIM;
                    self.terminal_clock[i * k..(i + 1) * k].copy_from_slice(&c);
                }
                self.finished_episodes.push((i, p));
            }
        }
        Ok(())
    }

    /// The bare physics loop of `sim bench`: for `policy_steps` rounds, `decimation` mj_steps
    /// per env on the same pool (same interleaving, so the same cache behaviour as `step`),
    /// PD holding the default pose, no observations, rewards or resets.
    pub fn step_physics_only(&mut self, policy_steps: u32) {
        let envs = &mut self.envs;
        let decimation = envs[0].shared().cfg.control.decimation;
        for _ in 0..policy_steps {
            self.pool.install(|| {
                envs.par_iter_mut()
                    .for_each(|e| e.step_physics_only(decimation))
            });
        }
    }
}
