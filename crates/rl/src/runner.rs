//! The expert training loop: rollouts on the vector env, AMP style rewards mixed with the task
//! and regularization rewards, GAE with time-out bootstrapping, the PPO+AMP update, metrics,
//! checkpoints and exact resume.
//!
//! Exact resume: at every checkpoint the runner saves its whole learning state and restarts
//! every environment from a state seeded by (run seed, iteration). A resumed run restarts the
//! environments the same way, so it continues exactly as the uninterrupted run would.
use crate::amp::{style_reward, ReplayBuffer};
use crate::checkpoint::{
    err, read_json, read_tensors, write_json, write_tensors, CheckpointError, NormalizerState,
};
use crate::config::AmpNormalizer;
use crate::config::{AmpConfig, ExpertConfig};
use crate::history::append_clock;
use crate::learner::{DiscBatch, Learner, UpdateStats};
use crate::normalizer::Normalizer;
use crate::policy::{ExpertPolicy, PolicyMeta};
use crate::storage::RolloutStorage;
use drdp_motion::{MotionLibrary, AMP_FEATURE_DIM};
use drdp_sim::seeds::{stream, stream_seed};
use drdp_sim::{EnvShared, VecEnv, ACTION_DIM, OBS_DIM, PRIVILEGED_DIM};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Sim(#[from] drdp_sim::SimError),
    #[error(transparent)]
    Motion(#[from] drdp_motion::MotionError),
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error("{0}")]
    Config(String),
    #[error("training diverged at iteration {iteration} ({what}); the last good checkpoint is kept in {dir}")]
    Diverged {
        iteration: usize,
        what: String,
        dir: PathBuf,
    },
}

/// One line of `metrics.jsonl`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct IterationStats {
    pub iteration: usize,
    pub env_steps: u64,
    pub steps_per_s: f64,
    pub rollout_s: f64,
    pub update_s: f64,
    /// Where the rollout's time went (absent in logs written before it was measured).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rollout_split: Option<RolloutSplit>,
    /// Mean over recently finished episodes of the summed (scaled) reward.
    pub mean_return: f64,
    pub mean_episode_length_s: f64,
    /// Mean ‖v_xy − command_xy‖ over the rollout (m/s).
    pub tracking_error: f64,
    pub style_reward: f64,
    pub task_reward: f64,
    pub reward_terms: Vec<(String, f64)>,
    pub update: UpdateStats,
    /// Curriculum stages in force (absent without a curriculum).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub curriculum_stages: Option<usize>,
}

/// The rollout's wall time by stage (s per iteration): what item 6 of issue 16 asks to see
/// (physics, inference); the rest of `rollout_s` is observation handling, rewards and returns.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct RolloutSplit {
    /// `VecEnv::step`: the physics, observations, rewards and resets of every env.
    pub physics_s: f64,
    /// The actor and critic on the batch (and the mirrored observations, when on).
    pub policy_s: f64,
    /// The discriminator's scores and the replay buffer (AMP only).
    pub style_s: f64,
}

#[derive(Serialize, Deserialize)]
struct RunState {
    iteration: usize,
    env_steps: u64,
    learning_rate: f64,
    adam_step: i64,
    rng_seed: [u8; 32],
    rng_stream: u64,
    rng_word_pos: String,
    obs_norm: NormalizerState,
    critic_norm: NormalizerState,
    amp_norm: Option<NormalizerState>,
    replay_head: usize,
    replay_len: usize,
}

pub struct Runner {
    pub cfg: ExpertConfig,
    pub out: PathBuf,
    venv: VecEnv,
    learner: Learner,
    obs_norm: Normalizer,
    critic_norm: Normalizer,
    amp_norm: Option<Normalizer>,
    library: Option<Arc<MotionLibrary>>,
    replay: Option<ReplayBuffer>,
    /// Each env's low-passed AMP features, with `amp.feature_filter_s` > 0.
    amp_low_pass: Option<crate::amp::EnvFeatureLowPass>,
    rng: ChaCha8Rng,
    /// PPO's exploration noise (white, or AR(1) in time: `ppo.noise_correlation`).
    noise: crate::exploration::ExplorationNoise,
    storage: RolloutStorage,
    pub iteration: usize,
    pub env_steps: u64,
    ep_return: Vec<f64>,
    ep_len: Vec<u32>,
    recent: VecDeque<(f64, u32)>,
    /// Each env's recent observations, raw; the actor sees them stacked (`ppo.obs_history`).
    history: crate::history::ObsHistory,
    /// The observation's mirror map when the symmetry loss is on.
    obs_mirror: Option<drdp_sim::mirror::SignedPermutation>,
    /// The H1 model folder, to rebuild the envs when a curriculum stage begins.
    assets: PathBuf,
}

/// The reference clips of `amp` (`motions_dir`, else the shipped set, plus `extra_clips`) with
/// its clip weights (clips it does not name get 1).
pub fn motion_library(
    amp: &AmpConfig,
    assets: &Path,
) -> Result<MotionLibrary, drdp_motion::MotionError> {
    let dir = amp
        .motions_dir
        .clone()
        .unwrap_or_else(drdp_motion::default_clips_dir);
    let mut clips = drdp_motion::load_clip_dir(&dir)?;
    for p in &amp.extra_clips {
        let c = drdp_motion::Clip::load(p)?;
        if clips.iter().any(|k| k.name == c.name) {
            return Err(drdp_motion::MotionError::Invalid(format!(
                "amp.extra_clips: {}: a clip named `{}` is already in the reference set; rename one",
                p.display(),
                c.name
            )));
        }
        clips.push(c);
    }
    if let Some(w) = &amp.clip_weights {
        if let Some(unknown) = w.keys().find(|k| !clips.iter().any(|c| &c.name == *k)) {
            let known: Vec<&str> = clips.iter().map(|c| c.name.as_str()).collect();
            return Err(drdp_motion::MotionError::Invalid(format!(
                "amp.clip_weights: no clip named `{unknown}` in the reference set (clips: {}); fix the name or add the clip to amp.extra_clips",
                known.join(", ")
            )));
        }
    }
    let weights = amp.clip_weights.as_ref().map(|w| {
        clips
            .iter()
            .map(|c| w.get(&c.name).copied().unwrap_or(1.0))
            .collect()
    });
    let mut lib = MotionLibrary::new(clips, weights, assets)?;
    if amp.feature_filter_s > 0.0 {
        lib.low_pass_features(amp.feature_filter_s);
    }
    Ok(lib)
}

/// The AMP-feature normalizer the discriminator's inputs go through: fitted on `library`'s
/// clip frames when given (`amp.normalizer = "expert"`), each std floored at
/// `amp.min_feature_std`, clipped to ±`clip`.
pub fn amp_feature_normalizer(
    library: Option<&MotionLibrary>,
    amp: &AmpConfig,
    clip: f64,
) -> Normalizer {
    let mut norm = Normalizer::new(AMP_FEATURE_DIM, clip);
    if let Some(lib) = library {
        norm.update(&lib.all_features());
    }
    norm.floor_std(amp.min_feature_std);
    norm
}

/// What a rollout adds up for the log: tracking error, style and task rewards, and each
/// weighted reward term, summed over steps and envs.
#[derive(Debug, Default)]
struct RolloutSums {
    track: f64,
    style: f64,
    task: f64,
    terms: Vec<f64>,
    split: RolloutSplit,
}

impl Runner {
    /// A fresh run writing into `out`.
    pub fn new(cfg: ExpertConfig, out: &Path, assets: &Path) -> Result<Runner, TrainError> {
        cfg.validate().map_err(|e| TrainError::Config(e.0))?;
        crate::flush_denormals();
        tch::set_num_threads(cfg.runner.torch_threads as i32);
        let library = if cfg.amp.enabled || cfg.env.randomization.init_state.enabled {
            Some(Arc::new(motion_library(&cfg.amp, assets)?))
        } else {
            None
        };
        let source = library
            .clone()
            .map(|l| l as Arc<dyn drdp_sim::init_state::InitStateSource>);
        let env = cfg.env_at(0).map_err(|e| TrainError::Config(e.0))?;
        let shared = EnvShared::with_init_source(env, assets, source)?;
        let layout = shared.layout.clone();
        let mut venv = VecEnv::new(
            shared,
            cfg.ppo.num_envs,
            stream_seed(cfg.seed, stream::EXPERT_ENVS, 0),
            cfg.runner.env_threads,
        )?;
        if cfg.amp.enabled {
            venv.set_feature_hook(AMP_FEATURE_DIM, drdp_motion::amp::feature_hook(layout));
        }
        let amp = cfg
            .amp
            .enabled
            .then_some((&cfg.amp, cfg.amp.disc_input().width()));
        let frames = cfg.ppo.obs_history;
        let clock = cfg.env.gait_clock();
        let clock_dim = clock.map_or(0, |_| drdp_sim::gait_clock::CLOCK_DIM);
        let actor_dim = frames * OBS_DIM + clock_dim;
        let critic_dim = PRIVILEGED_DIM + clock_dim;
        let mut learner = Learner::new(actor_dim, critic_dim, ACTION_DIM, &cfg.ppo, amp, cfg.seed);
        let obs_mirror =
            (cfg.ppo.symmetry_coef > 0.0 || cfg.ppo.symmetry_augmentation).then(|| {
                let a = drdp_sim::mirror::action();
                learner.set_action_mirror(&a.index, &a.sign);
                drdp_sim::mirror::observation()
            });
        let clip = cfg.ppo.obs_clip;
        let n = cfg.ppo.num_envs;
        let init_from = cfg.runner.init_from.clone();
        let mut runner = Runner {
            storage: RolloutStorage::new(
                cfg.ppo.steps_per_env,
                n,
                actor_dim,
                critic_dim,
                ACTION_DIM,
            ),
            replay: cfg
                .amp
                .enabled
                .then(|| ReplayBuffer::new(cfg.amp.disc_input().width(), cfg.amp.replay_size)),
            amp_norm: cfg.amp.enabled.then(|| {
                let fit_on = library
                    .as_deref()
                    .filter(|_| cfg.amp.normalizer == AmpNormalizer::Expert);
                amp_feature_normalizer(fit_on, &cfg.amp, clip)
            }),
            amp_low_pass: (cfg.amp.enabled && cfg.amp.feature_filter_s > 0.0).then(|| {
                let dt = cfg.env.control.policy_dt_s();
                let alpha = drdp_motion::amp::low_pass_alpha(cfg.amp.feature_filter_s, dt);
                crate::amp::EnvFeatureLowPass::new(alpha, &venv.features)
            }),
            obs_norm: Normalizer::new(OBS_DIM, clip),
            critic_norm: Normalizer::new(PRIVILEGED_DIM, clip),
            rng: ChaCha8Rng::seed_from_u64(stream_seed(cfg.seed, stream::EXPERT_RUNNER, 1)),
            noise: crate::exploration::ExplorationNoise::new(
                n,
                ACTION_DIM,
                cfg.ppo.noise_correlation,
            ),
            out: out.to_path_buf(),
            venv,
            learner,
            library,
            iteration: 0,
            env_steps: 0,
            ep_return: vec![0.0; n],
            ep_len: vec![0; n],
            recent: VecDeque::new(),
            history: crate::history::ObsHistory::new(n, frames, OBS_DIM),
            obs_mirror,
            assets: assets.to_path_buf(),
            cfg,
        };
        if let Some(from) = init_from {
            let ck = if from.join("checkpoint").join("state.json").exists() {
                from.join("checkpoint")
            } else {
                from
            };
            runner.load_weights(&ck, false)?;
        }
        Ok(runner)
    }

    /// Continues the run in `out` from its checkpoint.
    pub fn resume(out: &Path, assets: &Path) -> Result<Runner, TrainError> {
        let ck = out.join("checkpoint");
        crate::checkpoint::recover_dir(&ck)?;
        let cfg_path = ck.join("config.toml");
        let cfg = crate::config::ExpertConfig::from_file(&cfg_path)
            .map_err(|e| TrainError::Config(e.0))?;
        let mut r = Runner::new(cfg, out, assets)?;
        let st = r.load_weights(&ck, true)?;
        r.learner.opt.step = st.adam_step;
        r.learner.lr = st.learning_rate;
        r.iteration = st.iteration;
        r.env_steps = st.env_steps;
        r.rng = ChaCha8Rng::from_seed(st.rng_seed);
        r.rng.set_stream(st.rng_stream);
        r.rng.set_word_pos(
            st.rng_word_pos
                .parse::<u128>()
                .map_err(|e| err(&ck.join("state.json"), e))?,
        );
        // The replay buffer is large and optional: a checkpoint shipped without it (as in
        // models/) resumes with an empty buffer, which is exact only from that point on.
        let replay_file = ck.join("replay.safetensors");
        if let (Some(rb), true) = (r.replay.as_mut(), replay_file.exists()) {
            let t = read_tensors(&replay_file)?;
            let data = &t
                .iter()
                .find(|(n, _)| n == "replay")
                .ok_or_else(|| err(&ck.join("replay.safetensors"), "missing tensor `replay`"))?
                .1;
            let v = Vec::<f32>::try_from(&data.flatten(0, -1))
                .map_err(|e| err(&ck.join("replay.safetensors"), e))?;
            if v.len() != rb.data.len() {
                return Err(err(
                    &ck.join("replay.safetensors"),
                    "replay buffer size differs from the config",
                )
                .into());
            }
            rb.data = v;
            rb.head = st.replay_head;
            rb.len = st.replay_len;
        }
        r.restart_envs()?;
        Ok(r)
    }

    /// Loads network weights (and, with `with_optimizer`, Adam moments) and normalizers from
    /// a checkpoint folder; returns its saved state.
    fn load_weights(&mut self, ck: &Path, with_optimizer: bool) -> Result<RunState, TrainError> {
        let st: RunState = read_json(&ck.join("state.json"))?;
        let file = ck.join("model.safetensors");
        let tensors = read_tensors(&file)?;
        let opt = &mut self.learner.opt;
        drdp_nn::weights::copy_named(
            &tensors,
            opt.params.iter_mut().map(|(n, t)| (n.as_str(), t)),
            "different network sizes?",
        )
        .map_err(|m| err(&file, m))?;
        if with_optimizer {
            opt.load_moments(|k| {
                drdp_nn::weights::find(&tensors, k)
                    .ok()
                    .map(|t| t.shallow_clone())
            })
            .map_err(|m| err(&file, m))?;
        }
        self.obs_norm = (&st.obs_norm).into();
        self.critic_norm = (&st.critic_norm).into();
        if self.amp_norm.is_some() {
            self.amp_norm = st.amp_norm.as_ref().map(Normalizer::from);
        }
        Ok(st)
    }

    /// Restarts every env from a seeded state (at checkpoints), under the curriculum's env
    /// settings for this iteration: the same settings and states a resumed run restarts with.
    fn restart_envs(&mut self) -> Result<(), TrainError> {
        let seed = stream_seed(self.cfg.seed, stream::EXPERT_ENVS, self.iteration as u64);
        let env = self
            .cfg
            .env_at(self.iteration)
            .map_err(|e| TrainError::Config(e.0))?;
        if env == self.venv.env(0).shared().cfg {
            self.venv.restart(seed);
        } else {
            let source = self
                .library
                .clone()
                .map(|l| l as Arc<dyn drdp_sim::init_state::InitStateSource>);
            let shared = EnvShared::with_init_source(env, &self.assets, source)?;
            self.venv.restart_with(shared, seed);
        }
        self.ep_return.iter_mut().for_each(|v| *v = 0.0);
        self.ep_len.iter_mut().for_each(|v| *v = 0);
        self.recent.clear();
        self.history.reset_all();
        self.noise.restart();
        if let Some(f) = self.amp_low_pass.as_mut() {
            f.restart(&self.venv.features);
        }
        Ok(())
    }

    /// Trains until `runner.iterations`, calling `on_iteration` after each.
    pub fn run(&mut self, mut on_iteration: impl FnMut(&IterationStats)) -> Result<(), TrainError> {
        let _lock = drdp_run::RunLock::acquire(&self.out, "drdp expert train")
            .map_err(CheckpointError::from)?;
        drdp_run::atomic::write_file(&self.out.join("config.toml"), self.cfg.to_toml().as_bytes())
            .map_err(CheckpointError::from)?;
        // Drop metric lines past the checkpoint (from a killed run), so none are duplicated.
        let iteration = self.iteration;
        let (mut metrics, _) = drdp_run::metrics::MetricsLog::resume(
            &self.out.join(drdp_run::metrics::METRICS_FILE),
            |v| {
                v["iteration"]
                    .as_u64()
                    .is_some_and(|i| i as usize <= iteration)
            },
        )
        .map_err(CheckpointError::from)?;
        while self.iteration < self.cfg.runner.iterations {
            let stats = self.iterate();
            if self.learner.diverged()
                || !stats.update.value_loss.is_finite()
                || !stats.update.surrogate.is_finite()
            {
                return Err(TrainError::Diverged {
                    iteration: self.iteration,
                    what: "NaN in the networks or losses".into(),
                    dir: self.out.join("checkpoint"),
                });
            }
            metrics.append(&stats).map_err(CheckpointError::from)?;
            on_iteration(&stats);
            if self.iteration % self.cfg.runner.checkpoint_every == 0
                || self.iteration == self.cfg.runner.iterations
            {
                metrics.flush().map_err(CheckpointError::from)?;
                self.save()?;
                self.restart_envs()?;
            } else if self.cfg.runner.snapshot_every > 0
                && self.iteration % self.cfg.runner.snapshot_every == 0
            {
                // `validate` refuses snapshot_every without keep_snapshots.
                self.save_snapshot()?;
            }
        }
        Ok(())
    }

    fn normalized(norm: &mut Normalizer, raw: &[f32], update: bool) -> Vec<f32> {
        if update {
            norm.update(raw);
        }
        let mut v = raw.to_vec();
        norm.apply(&mut v);
        v
    }

    /// One rollout and one update.
    pub fn iterate(&mut self) -> IterationStats {
        self.learner
            .set_max_noise_std(self.cfg.max_noise_std_at(self.iteration));
        self.learner.cfg.desired_kl = self.cfg.desired_kl_at(self.iteration);
        let t0 = Instant::now();
        let sums = self.rollout();
        let rollout_s = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        tch::set_num_threads(self.cfg.runner.torch_threads as i32);
        let update = self.update();
        let update_s = t1.elapsed().as_secs_f64();
        self.iteration += 1;
        let steps = (self.cfg.ppo.num_envs * self.cfg.ppo.steps_per_env) as u64;
        self.env_steps += steps;
        self.iteration_stats(&sums, steps as f64, rollout_s, update_s, update)
    }

    /// `steps_per_env` steps of every env into the storage, then the returns (GAE).
    fn rollout(&mut self) -> RolloutSums {
        let n = self.cfg.ppo.num_envs;
        let mix = crate::reward::RewardMix::at(&self.cfg, self.iteration);
        self.storage.clear();
        // Rollout: one libtorch thread, so OpenMP workers do not spin on the env cores.
        tch::set_num_threads(1);
        let mut sums = RolloutSums {
            terms: vec![0.0; drdp_sim::rewards::NUM_REWARD_TERMS],
            ..RolloutSums::default()
        };
        let disc = self.cfg.amp.disc_input();
        let mut pair = vec![0.0f32; n * disc.width()];
        for _ in 0..self.cfg.ppo.steps_per_env {
            // The statistics are of single observations; every stacked frame is normalized
            // with them.
            self.obs_norm.update(&self.venv.obs);
            self.history.push(&self.venv.obs);
            let clock = self.clock_features();
            let stacked = self.history.stacked();
            let obs = append_clock(
                Self::normalized(&mut self.obs_norm, stacked, false),
                self.history.width(),
                &clock,
            );
            let cobs = append_clock(
                Self::normalized(&mut self.critic_norm, &self.venv.privileged, true),
                PRIVILEGED_DIM,
                &clock,
            );
            let noise = self.noise.next(&mut self.rng);
            let t = Instant::now();
            let out = self.learner.act(&obs, &cobs, noise);
            if let Some(m) = &self.obs_mirror {
                let mut mirrored = m.apply(self.history.stacked());
                self.obs_norm.apply(&mut mirrored);
                let clock: Vec<f32> = clock
                    .chunks(drdp_sim::gait_clock::CLOCK_DIM)
                    .flat_map(drdp_sim::gait_clock::mirrored)
                    .collect();
                let mirrored = append_clock(mirrored, self.history.width(), &clock);
                self.storage.record_mirrored_obs(&mirrored);
            }
            sums.split.policy_s += t.elapsed().as_secs_f64();
            // s of each (s, s′) pair: the features before the step, and the class of the
            // command the step follows.
            if self.amp_norm.is_some() {
                let s = match &self.amp_low_pass {
                    Some(f) => f.current(),
                    None => &self.venv.features,
                };
                for (e, (p, f)) in pair
                    .chunks_mut(disc.width())
                    .zip(s.chunks(AMP_FEATURE_DIM))
                    .enumerate()
                {
                    p[..AMP_FEATURE_DIM].copy_from_slice(f);
                    let c = drdp_sim::PrivilegedLayout::command(&self.venv.privileged, e);
                    disc.set_class(p, c);
                }
            }
            let t = Instant::now();
            self.venv
                .step(&out.actions)
                .expect("action buffer has the env's size");
            sums.split.physics_s += t.elapsed().as_secs_f64();
            let t = Instant::now();
            let style = self.style_rewards(&mut pair);
            sums.split.style_s += t.elapsed().as_secs_f64();
            let mut rewards = vec![0.0f32; n];
            let mut dones = vec![0u8; n];
            let mut timeouts = Vec::new();
            for e in 0..n {
                let (reward, done, timeout) = self.account_step(e, style[e], &mix, &mut sums);
                rewards[e] = reward;
                dones[e] = done as u8;
                if done {
                    self.noise.new_episode(e);
                    self.history.reset(e);
                }
                if timeout {
                    timeouts.push(e);
                }
            }
            self.bootstrap_timeouts(&timeouts, &mut rewards, &mix);
            self.track_episodes(&rewards, &dones);
            self.storage.push(
                &obs,
                &cobs,
                &out.actions,
                &out.log_probs,
                &out.values,
                &out.means,
                &rewards,
                &dones,
            );
        }
        let mut last = self.venv.privileged.clone();
        self.critic_norm.apply(&mut last);
        let last = append_clock(last, PRIVILEGED_DIM, &self.clock_features());
        let last_values = self.learner.values(&last);
        self.storage
            .compute_returns(&last_values, mix.gamma, self.cfg.ppo.lambda as f32);
        sums
    }

    /// Every env's gait-clock features for its current state, `[envs][CLOCK_DIM]` (empty
    /// without a clock).
    fn clock_features(&self) -> Vec<f32> {
        if self.cfg.env.gait_clock().is_none() {
            return Vec::new();
        }
        (0..self.venv.num_envs())
            .flat_map(|e| {
                self.venv
                    .env(e)
                    .gait_clock_features()
                    .expect("every stage's env has the run's clock")
            })
            .collect()
    }

    /// The style reward of every env's last transition (0 without AMP): completes the (s, s′)
    /// pairs with the features after the step, normalizes them, keeps them in the replay
    /// buffer and scores them with the discriminator.
    fn style_rewards(&mut self, pair: &mut [f32]) -> Vec<f32> {
        let n = self.cfg.ppo.num_envs;
        let mut style = vec![0.0f32; n];
        if let (Some(norm), Some(rb)) = (self.amp_norm.as_mut(), self.replay.as_mut()) {
            let disc = self.cfg.amp.disc_input();
            // s′: the state each step reached, through the filter when there is one.
            let v = &self.venv;
            let reached = match self.amp_low_pass.as_mut() {
                Some(f) => f.step(&v.next_features, &v.features, &v.ended()),
                None => &v.next_features,
            };
            for (p, f) in pair
                .chunks_mut(disc.width())
                .zip(reached.chunks(AMP_FEATURE_DIM))
            {
                p[AMP_FEATURE_DIM..2 * AMP_FEATURE_DIM].copy_from_slice(f);
            }
            if self.cfg.amp.normalizer == AmpNormalizer::Policy {
                norm.update(reached);
            }
            disc.normalize(pair, norm);
            rb.push_rows(pair);
            let d = self.learner.disc_scores(pair);
            for e in 0..n {
                style[e] = style_reward(d[e]);
            }
        }
        style
    }

    /// Env `e`'s step: its PPO reward (before any bootstrap), whether it ended and whether by
    /// a time-out; its terms, style, task and tracking error go into `sums`.
    fn account_step(
        &self,
        e: usize,
        style: f32,
        mix: &crate::reward::RewardMix,
        sums: &mut RolloutSums,
    ) -> (f32, bool, bool) {
        let nt = drdp_sim::rewards::NUM_REWARD_TERMS;
        let t = &self.venv.reward_terms[e * nt..(e + 1) * nt];
        let terms = drdp_sim::RewardTerms::from_slice(t);
        for (s, v) in sums.terms.iter_mut().zip(t) {
            *s += *v as f64;
        }
        sums.style += style as f64;
        sums.task += terms.task() as f64;
        let (term, tout) = (self.venv.terminated[e] == 1, self.venv.timed_out[e] == 1);
        // The state the step reached: the terminal one when the episode ended (the env has
        // already reset).
        let src = if term || tout {
            &self.venv.terminal_privileged[e * PRIVILEGED_DIM..(e + 1) * PRIVILEGED_DIM]
        } else {
            &self.venv.privileged[e * PRIVILEGED_DIM..(e + 1) * PRIVILEGED_DIM]
        };
        let (vel, cmd) = (
            &src[drdp_sim::PrivilegedLayout::BASE_LIN_VEL],
            &src[drdp_sim::PrivilegedLayout::COMMAND],
        );
        sums.track += ((vel[0] - cmd[0]) as f64).hypot((vel[1] - cmd[1]) as f64);
        (mix.step(&terms, style), term || tout, tout)
    }

    /// Time-outs are not failures: their rewards are bootstrapped with the value of the state
    /// reached.
    fn bootstrap_timeouts(
        &mut self,
        timeouts: &[usize],
        rewards: &mut [f32],
        mix: &crate::reward::RewardMix,
    ) {
        if timeouts.is_empty() {
            return;
        }
        let mut tp = Vec::with_capacity(timeouts.len() * PRIVILEGED_DIM);
        for &e in timeouts {
            tp.extend_from_slice(
                &self.venv.terminal_privileged[e * PRIVILEGED_DIM..(e + 1) * PRIVILEGED_DIM],
            );
        }
        self.critic_norm.apply(&mut tp);
        // The clock of each time-out's terminal state, as the env left it.
        let k = drdp_sim::gait_clock::CLOCK_DIM;
        let clock: Vec<f32> = match self.cfg.env.gait_clock() {
            Some(_) => timeouts
                .iter()
                .flat_map(|&e| self.venv.terminal_clock[e * k..(e + 1) * k].iter().copied())
                .collect(),
            None => Vec::new(),
        };
        let tp = append_clock(tp, PRIVILEGED_DIM, &clock);
        let v = self.learner.values(&tp);
        for (k, &e) in timeouts.iter().enumerate() {
            rewards[e] = mix.bootstrapped(rewards[e], v[k]);
        }
    }

    /// Episode returns and lengths, and the last 100 finished episodes' for the log.
    fn track_episodes(&mut self, rewards: &[f32], dones: &[u8]) {
        for e in 0..rewards.len() {
            self.ep_return[e] += rewards[e] as f64;
            self.ep_len[e] += 1;
            if dones[e] == 1 {
                self.recent.push_back((self.ep_return[e], self.ep_len[e]));
                if self.recent.len() > 100 {
                    self.recent.pop_front();
                }
                self.ep_return[e] = 0.0;
                self.ep_len[e] = 0;
            }
        }
    }

    /// The PPO (+ AMP) update of the filled storage. The discriminator's batches — policy
    /// pairs from the replay buffer, clip transitions from the library, instance noise — come
    /// from the iteration's own random stream, so a resumed run draws the same.
    fn update(&mut self) -> crate::learner::UpdateStats {
        let (lib, rb, rng) = (self.library.clone(), self.replay.as_ref(), &mut self.rng);
        let amp_norm = self.amp_norm.clone();
        let noise_std = self.cfg.input_noise_std_at(self.iteration) as f32;
        let (true, Some(lib), Some(rb), Some(norm)) = (self.cfg.amp.enabled, lib, rb, amp_norm)
        else {
            return self.learner.update(&self.storage, rng, None);
        };
        let mut sample_rng = ChaCha8Rng::seed_from_u64(stream_seed(
            self.cfg.seed,
            stream::DISC_BATCHES,
            self.iteration as u64,
        ));
        let disc = self.cfg.amp.disc_input();
        let mismatched = self.cfg.amp.mismatched_class_fraction;
        let mut sampler = move |m: usize| {
            use rand::Rng;
            let idx: Vec<usize> = (0..m).map(|_| sample_rng.random_range(0..rb.len)).collect();
            let mut pol = Vec::new();
            rb.gather(&idx, &mut pol);
            if mismatched > 0.0 {
                let k = (m as f64 * mismatched).round() as usize;
                let rows = crate::amp::mismatched_class_rows(&lib, k, &norm, &mut sample_rng);
                pol[..rows.len()].copy_from_slice(&rows);
            }
            let mut pairs = vec![0.0f32; m * 2 * AMP_FEATURE_DIM];
            let commands = lib.sample_transitions(&mut sample_rng, &mut pairs);
            let mut exp = disc.rows(&pairs, &commands, &norm);
            let mut clean = None;
            if noise_std > 0.0 {
                clean = Some((pol.clone(), exp.clone()));
                let mut z = || -> f32 { StandardNormal.sample(&mut sample_rng) };
                disc.add_noise(&mut pol, noise_std, &mut z);
                disc.add_noise(&mut exp, noise_std, &mut z);
            }
            DiscBatch {
                policy: pol,
                expert: exp,
                clean,
            }
        };
        self.learner.update(&self.storage, rng, Some(&mut sampler))
    }

    /// The metrics line of the iteration just done.
    fn iteration_stats(
        &self,
        sums: &RolloutSums,
        count: f64,
        rollout_s: f64,
        update_s: f64,
        update: crate::learner::UpdateStats,
    ) -> IterationStats {
        let (ret, len) = if self.recent.is_empty() {
            (0.0, 0.0)
        } else {
            let k = self.recent.len() as f64;
            (
                self.recent.iter().map(|r| r.0).sum::<f64>() / k,
                self.recent.iter().map(|r| r.1 as f64).sum::<f64>() / k,
            )
        };
        IterationStats {
            iteration: self.iteration,
            env_steps: self.env_steps,
            steps_per_s: count / (rollout_s + update_s),
            rollout_s,
            update_s,
            rollout_split: Some(sums.split),
            mean_return: ret,
            mean_episode_length_s: len * self.cfg.env.control.policy_dt_s(),
            tracking_error: sums.track / count,
            style_reward: sums.style / count,
            task_reward: sums.task / count,
            reward_terms: drdp_sim::rewards::REWARD_TERM_NAMES
                .iter()
                .zip(&sums.terms)
                .map(|(n, s)| (n.to_string(), s / count))
                .collect(),
            update,
            curriculum_stages: (!self.cfg.curriculum.is_empty()).then(|| {
                let it = self.iteration;
                self.cfg
                    .curriculum
                    .iter()
                    .filter(|c| c.from_iteration < it)
                    .count()
            }),
        }
    }

    /// Saves the checkpoint and exports the policy (and, with `runner.keep_snapshots`, a
    /// copy of both under `snapshots/it-NNNNN/`, without the replay buffer).
    pub fn save(&self) -> Result<(), TrainError> {
        self.write_checkpoint(&self.out.join("checkpoint"), true)?;
        self.export_policy(&self.out.join("policy"))?;
        if self.cfg.runner.keep_snapshots {
            self.save_snapshot()?;
        }
        Ok(())
    }

    /// The checkpoint (without the replay buffer) and exported policy of this iteration under
    /// `snapshots/it-NNNNN/`. Reads the run's state only, so it changes none of its numbers.
    fn save_snapshot(&self) -> Result<(), TrainError> {
        let snap = self
            .out
            .join("snapshots")
            .join(format!("it-{:05}", self.iteration));
        std::fs::create_dir_all(&snap).map_err(|e| err(&snap, e))?;
        self.write_checkpoint(&snap.join("checkpoint"), false)?;
        self.export_policy(&snap.join("policy"))
    }

    fn write_checkpoint(&self, dir: &Path, with_replay: bool) -> Result<(), TrainError> {
        let opt = &self.learner.opt;
        let mut tensors: Vec<(String, tch::Tensor)> = Vec::new();
        for (name, p) in opt.params.iter() {
            tensors.push((name.clone(), p.detach()));
        }
        tensors.extend(opt.moments());
        let st = RunState {
            iteration: self.iteration,
            env_steps: self.env_steps,
            learning_rate: self.learner.lr,
            adam_step: opt.step,
            rng_seed: self.rng.get_seed(),
            rng_stream: self.rng.get_stream(),
            rng_word_pos: self.rng.get_word_pos().to_string(),
            obs_norm: (&self.obs_norm).into(),
            critic_norm: (&self.critic_norm).into(),
            amp_norm: self.amp_norm.as_ref().map(NormalizerState::from),
            replay_head: self.replay.as_ref().map_or(0, |r| r.head),
            replay_len: self.replay.as_ref().map_or(0, |r| r.len),
        };
        drdp_run::atomic::commit_dir(dir, |tmp| -> Result<(), CheckpointError> {
            write_tensors(&tmp.join("model.safetensors"), &tensors)?;
            write_json(&tmp.join("state.json"), &st)?;
            std::fs::write(tmp.join("config.toml"), self.cfg.to_toml()).map_err(|e| err(tmp, e))?;
            if let Some(rb) = self.replay.as_ref().filter(|_| with_replay) {
                write_tensors(
                    &tmp.join("replay.safetensors"),
                    &[("replay".to_string(), tch::Tensor::from_slice(&rb.data))],
                )?;
            }
            Ok(())
        })?;
        Ok(())
    }

    fn export_policy(&self, dir: &Path) -> Result<(), TrainError> {
        let opt = &self.learner.opt;
        let actor: Vec<(String, tch::Tensor)> = opt
            .params
            .iter()
            .filter(|(n, _)| n.starts_with("actor.") || n == "log_std")
            .map(|(n, p)| (n.clone(), p.detach()))
            .collect();
        let meta = PolicyMeta {
            obs_dim: OBS_DIM,
            act_dim: ACTION_DIM,
            hidden: self.cfg.ppo.hidden.clone(),
            obs_normalizer: (&self.obs_norm).into(),
            iteration: self.iteration,
            env_steps: self.env_steps,
            obs_history: self.cfg.ppo.obs_history,
            // The envs' clock: the stage this policy was trained under may scale its input.
            gait_clock: self.venv.env(0).shared().cfg.gait_clock(),
        };
        ExpertPolicy::export(dir, actor, &meta, &self.venv.env(0).shared().cfg)?;
        Ok(())
    }

    /// Mean actions of the current actor for raw actor inputs: rows of `ppo.obs_history`
    /// stacked observations, oldest first, then the gait clock when there is one (tests
    /// compare against a loaded policy).
    pub fn mean_actions(&self, raw_obs: &[f32]) -> Vec<f32> {
        let mut o = raw_obs.to_vec();
        let lead = self.cfg.ppo.obs_history * OBS_DIM;
        let clock_dim = self
            .cfg
            .env
            .gait_clock()
            .map_or(0, |_| drdp_sim::gait_clock::CLOCK_DIM);
        self.obs_norm.apply_leading(&mut o, lead + clock_dim, lead);
        self.learner.mean_actions(&o)
    }
}
