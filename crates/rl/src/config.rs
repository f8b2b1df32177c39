//! Every hyperparameter of expert training in one struct, mirrored by
//! `configs/<preset>/expert.toml`. Unknown keys are errors; `validate()` names bad values.
use drdp_sim::SimConfig;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExpertConfig {
    /// Run seed: envs, action noise, minibatches.
    pub seed: u64,
    /// The simulated task (defaults: the `training` preset, all five families on).
    pub env: SimConfig,
    pub ppo: PpoConfig,
    pub amp: AmpConfig,
    pub runner: RunnerConfig,
    /// What `drdp expert train` does after the last iteration: rank the kept snapshots.
    pub rank: RankConfig,
    /// A schedule of env settings (`[[curriculum]]` stages), so one run does what a chain of
    /// runs with `init_from` did: flat ground first, then randomization, wider commands,
    /// other reward weights (see `CurriculumStage`).
    pub curriculum: Vec<CurriculumStage>,
}

/// One stage of the training curriculum: from checkpoint `from_iteration` on, the `env`
/// settings (TOML keys below `[env]`, e.g. `env.rewards.action_rate = -0.01` or
/// `env.randomization.terrain.enabled = true`) replace the ones before — stages apply in
/// order on top of `[env]`. A stage starts at a checkpoint (a multiple of
/// `runner.checkpoint_every`), where every env restarts anyway, so a resumed run meets the
/// same settings at the same iteration. `control` and `physics` cannot change mid-run.
/// A stage may also set the exploration-noise cap (`ppo.max_noise_std`), the KL target of
/// the adaptive learning rate (`ppo.desired_kl`), the task's share of the AMP reward
/// (`amp.task_lerp`) and the discriminator's instance noise (`amp.input_noise_std`); a stage
/// without one keeps the value before it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurriculumStage {
    pub from_iteration: usize,
    #[serde(default)]
    pub env: toml::Table,
    /// PPO settings a stage may change.
    #[serde(default, skip_serializing_if = "StagePpo::is_empty")]
    pub ppo: StagePpo,
    /// AMP settings a stage may change.
    #[serde(default, skip_serializing_if = "StageAmp::is_empty")]
    pub amp: StageAmp,
}

/// The PPO settings a curriculum stage may change (`ppo.max_noise_std = 0.1`,
/// `ppo.desired_kl = 0.003`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StagePpo {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_noise_std: Option<f64>,
    /// A smaller KL target late in training shrinks each update's step in policy space (the
    /// adaptive rate follows it down), so consecutive snapshots differ less: the step-size
    /// anneal that settles a policy which has stopped learning and only wanders.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub desired_kl: Option<f64>,
}

impl StagePpo {
    fn is_empty(&self) -> bool {
        self.max_noise_std.is_none() && self.desired_kl.is_none()
    }
}

/// The AMP settings a curriculum stage may change (`amp.task_lerp = 0.6`,
/// `amp.input_noise_std = 2.0`): the blend of style and task reward, which a stage may shift
/// once the prior has shaped the gait, and the discriminator's instance noise. The
/// discriminator keeps training either way, so its accuracy and the style reward stay logged.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageAmp {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub task_lerp: Option<f64>,
    /// Wide instance noise from the start keeps the mean-action walk from forming (run E:
    /// σ 2 stands still), while a walk already learned survives it (probe BM); so a stage
    /// may widen it once the walk is there, to blur what the discriminator tells the policy
    /// by in the second half of a run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input_noise_std: Option<f64>,
}

impl StageAmp {
    fn is_empty(&self) -> bool {
        self.task_lerp.is_none() && self.input_noise_std.is_none()
    }
}

/// Ranking the run's own snapshots when training ends (`drdp expert train`; needs
/// `runner.keep_snapshots`): every snapshot's mean-action policy is evaluated on each target
/// with a validation seed — not the seeds results are reported on — and the best is written
/// as `RUN/best/` (its policy, and the ranking table). The evaluation of an expert swings
/// between checkpoints, and the last one is not the best one often enough to matter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RankConfig {
    pub enabled: bool,
    /// Evaluation targets (`flat`, `randomized`): a snapshot must do well on all of them.
    pub targets: Vec<String>,
    /// Episodes per snapshot and target.
    pub envs: usize,
    /// The validation seed of the episodes (terrains, parameters, pushes).
    pub seed: u64,
    /// The best snapshot is the one with the lowest mean error (linear tracking, m/s, plus
    /// yaw-rate error, rad/s) over the targets and commands among those with at least this
    /// success rate on every one (if none: the one whose worst success rate is highest).
    pub min_success: f64,
    /// More cases: each command (vx, vy, yaw rate) held for a whole episode on the flat
    /// target, e.g. `[[-0.5, 0, 0], [0, 0.3, 0], [0, 0, 0.5]]`, so a snapshot that walks
    /// forward well but ignores backward, sideways or turning commands does not win.
    pub commands: Vec<[f64; 3]>,
    /// Rank only the snapshots from this iteration on (0: all). The early snapshots of a run
    /// that walks by its middle never win, and each costs as much to evaluate as a late one
    /// (BD's 35 snapshots took ~25 min of a 2-core machine: BENCHMARKS, session 32).
    pub from_iteration: usize,
    /// Gait goals (`[rank.gait]`) the flat target's walk must meet: among the snapshots with
    /// the success rate, those that meet them rank first (then by error); when none does,
    /// the one nearest to them wins. Unset (the default, not written): gait is not judged.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gait: Option<GaitGoals>,
}

/// How an expert should walk at the flat target's 1 m/s (issue 55, SPEC §2): the numbers
/// `drdp expert eval --json` reports under `gait`. The defaults are SPEC's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GaitGoals {
    /// Touchdowns per second, [min, max] (Unitree's H1 policy 2.5, people 1.7–2.0).
    pub step_frequency_hz: [f64; 2],
    /// Distance between consecutive touchdowns of one foot, at least (m).
    pub min_stride_m: f64,
    /// Swing foot's rise above its stance height, at least (m).
    pub min_clearance_m: f64,
    /// Share of the time on both feet, [min, max].
    pub double_support: [f64; 2],
    /// |left − right step time| / their mean, at most.
    pub max_asymmetry: f64,
}

impl Default for GaitGoals {
    fn default() -> Self {
        GaitGoals {
            step_frequency_hz: [1.6, 3.0],
            min_stride_m: 0.65,
            min_clearance_m: 0.04,
            double_support: [0.05, 0.30],
            max_asymmetry: 0.1,
        }
    }
}

impl GaitGoals {
    /// How far a gait (step frequency, stride, clearance, double support, asymmetry) is
    /// from the goals: the sum of each miss relative to its bound, 0 when all are met.
    pub fn shortfall(&self, f: f64, stride: f64, clearance: f64, ds: f64, asym: f64) -> f64 {
        let below = |x: f64, lo: f64| (lo - x).max(0.0) / lo;
        let above = |x: f64, hi: f64| (x - hi).max(0.0) / hi;
        below(f, self.step_frequency_hz[0])
            + above(f, self.step_frequency_hz[1])
            + below(stride, self.min_stride_m)
            + below(clearance, self.min_clearance_m)
            + below(ds, self.double_support[0])
            + above(ds, self.double_support[1])
            + above(asym, self.max_asymmetry)
    }
    fn validate(&self) -> Result<(), String> {
        let [lo, hi] = self.step_frequency_hz;
        let [dlo, dhi] = self.double_support;
        let ok = lo > 0.0
            && hi >= lo
            && self.min_stride_m > 0.0
            && self.min_clearance_m > 0.0
            && dlo > 0.0
            && dhi >= dlo
            && dhi <= 1.0
            && self.max_asymmetry > 0.0;
        match ok {
            true => Ok(()),
            false => Err(
                "bounds must be > 0 with each [min, max] ordered (double_support within (0, 1])"
                    .into(),
            ),
        }
    }
}

impl Default for RankConfig {
    fn default() -> Self {
        RankConfig {
            enabled: false,
            targets: vec!["flat".into(), "randomized".into()],
            envs: 50,
            seed: 1000,
            min_success: 0.95,
            commands: Vec::new(),
            from_iteration: 0,
            gait: None,
        }
    }
}

impl Default for ExpertConfig {
    fn default() -> Self {
        ExpertConfig {
            seed: 1,
            env: SimConfig::default(),
            ppo: PpoConfig::default(),
            amp: AmpConfig::default(),
            runner: RunnerConfig::default(),
            rank: RankConfig::default(),
            curriculum: Vec::new(),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    /// Parallel environments (legged_gym: 4096 on a GPU; few, long-running ones on 2 cores).
    pub num_envs: usize,
    /// Steps per env per iteration (legged_gym: 24).
    pub steps_per_env: usize,
    /// Passes over each batch (legged_gym: 5).
    pub epochs: usize,
    /// Minibatches per pass (legged_gym: 4).
    pub minibatches: usize,
    pub clip: f64,
    pub gamma: f64,
    pub lambda: f64,
    pub value_coef: f64,
    pub entropy_coef: f64,
    /// Initial learning rate; adapted from the KL when `desired_kl` > 0.
    pub learning_rate: f64,
    pub desired_kl: f64,
    pub max_grad_norm: f64,
    pub init_noise_std: f64,
    /// Cap on the exploration noise's standard deviation (0: none); a curriculum stage can
    /// set it (`ppo.max_noise_std`). The discriminator judges the noisy rollouts, so a large
    /// σ hides the gait from it.
    pub max_noise_std: f64,
    /// ρ of AR(1) exploration noise in time (0: white noise, rsl_rl's; < 1): each action
    /// dimension's unit noise is ρ·previous + √(1 − ρ²)·fresh, so the noise is still
    /// N(0, σ²) at each step but no longer a step-to-step jitter the discriminator can see.
    pub noise_correlation: f64,
    /// Hidden sizes of actor and critic (SPEC: [512, 256, 128], ELU).
    pub hidden: Vec<i64>,
    pub clipped_value_loss: bool,
    /// Normalized observations are clipped to ±obs_clip.
    pub obs_clip: f64,
    /// Per-step reward multiplier (legged_gym scales rewards by the policy dt, 0.02).
    pub reward_scale: f64,
    /// Clip each step's total reward at 0 (legged_gym's `only_positive_rewards`): with the
    /// regularization terms dominating early, a negative per-step reward would teach the
    /// policy to fall as fast as possible.
    pub only_positive_rewards: bool,
    /// Weight of the mirror-symmetry loss ‖μ(M_o·o) − M_a·μ(o)‖² on the actor's mean
    /// (`drdp_sim::mirror`; rsl_rl's mirror loss). 0: off. A symmetric robot, reference set
    /// and command range do not by themselves keep PPO from settling into a lopsided gait.
    pub symmetry_coef: f64,
    /// Mirror-symmetry data augmentation (rsl_rl's `use_data_augmentation`): every minibatch's
    /// clipped surrogate is taken on the mirrored transitions too (M_o·o, M_a·a, the same
    /// advantage, the original's old log-probability, as rsl_rl, so a mirrored transition
    /// counts only as far as the old policy was symmetric there; dual-clipped, see
    /// `ppo::dual_clipped_surrogate`). Where the
    /// mirror loss only asks the actor to be equivariant — which standing still satisfies —
    /// this hands a behaviour found on one side (a turn to the left) to the other.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub symmetry_augmentation: bool,
    /// Frames of its own observation the actor sees, oldest first (`crate::history`; 1: the
    /// current one only, the paper's actor). The observation has no velocities (SPEC §2); the
    /// critic keeps its one privileged frame.
    #[serde(skip_serializing_if = "crate::history::is_one_frame")]
    pub obs_history: usize,
    /// The matrix products of every network the learner trains — actor, critic and the AMP
    /// discriminator, in the rollout's forward passes and in the update — in bf16 with f32
    /// accumulation and f32 weights (`drdp_rl::networks::linear`). Both halves of the PPO
    /// ratio go through the same products, so it is exactly 1 before a policy moves; the
    /// saved policy still runs in f32 (the ranking and every evaluation judge it so). Why:
    /// the update and the style scoring are about half of a run's time on the 2 cores, and
    /// this CPU multiplies in bf16 ~2× faster (AMX: ~10×). Default off (f32); `"auto"`: on
    /// where the CPU multiplies bf16 in hardware (see `Bf16Matmul`).
    #[serde(skip_serializing_if = "Bf16Matmul::is_off")]
    pub bf16_matmul: Bf16Matmul,
}

/// `ppo.bf16_matmul`. TOML: `true`, `false` or `"auto"`. Without AVX-512-BF16 libtorch
/// emulates the bf16 products ~20× slower than f32 (BENCHMARKS.md, session 40), so a config
/// meant for any machine (the quick one) says `"auto"`: bf16 where the CPU has it, f32 where
/// not — the same recipe, learned alike (runs CD/CF against QX until 1400, session 40), at
/// two speeds. Numbers are the same per machine kind, not across kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Bf16Matmul {
    #[default]
    Off,
    On,
    Auto,
}

impl Bf16Matmul {
    pub fn is_off(&self) -> bool {
        *self == Bf16Matmul::Off
    }

    /// Whether the products run in bf16 on this machine (the expert's learner is on the CPU).
    pub fn active(self) -> bool {
        match self {
            Bf16Matmul::Off => false,
            Bf16Matmul::On => true,
            Bf16Matmul::Auto => drdp_nn::device::cpu_multiplies_bf16(),
        }
    }
}

impl From<bool> for Bf16Matmul {
    fn from(on: bool) -> Self {
        if on {
            Bf16Matmul::On
        } else {
            Bf16Matmul::Off
        }
    }
}

impl Serialize for Bf16Matmul {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Bf16Matmul::Off => s.serialize_bool(false),
            Bf16Matmul::On => s.serialize_bool(true),
            Bf16Matmul::Auto => s.serialize_str("auto"),
        }
    }
}

impl<'de> Deserialize<'de> for Bf16Matmul {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = Bf16Matmul;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("true, false or \"auto\"")
            }
            fn visit_bool<E: serde::de::Error>(self, v: bool) -> Result<Bf16Matmul, E> {
                Ok(v.into())
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Bf16Matmul, E> {
                match v {
                    "auto" => Ok(Bf16Matmul::Auto),
                    _ => Err(E::invalid_value(serde::de::Unexpected::Str(v), &self)),
                }
            }
        }
        d.deserialize_any(V)
    }
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            num_envs: 64,
            steps_per_env: 24,
            epochs: 5,
            minibatches: 4,
            clip: 0.2,
            gamma: 0.99,
            lambda: 0.95,
            value_coef: 1.0,
            entropy_coef: 0.01,
            learning_rate: 1e-3,
            desired_kl: 0.01,
            max_grad_norm: 1.0,
            init_noise_std: 1.0,
            max_noise_std: 0.0,
            noise_correlation: 0.0,
            hidden: vec![512, 256, 128],
            clipped_value_loss: true,
            obs_clip: 5.0,
            reward_scale: 0.02,
            only_positive_rewards: true,
            symmetry_coef: 0.0,
            symmetry_augmentation: false,
            obs_history: 1,
            bf16_matmul: Bf16Matmul::Off,
        }
    }
}

/// Where the AMP-feature normalizer's statistics come from. TOML: `"expert"` or `"policy"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AmpNormalizer {
    /// Fitted once on the reference clips, then fixed.
    Expert,
    /// Running statistics of the policy's states. A policy that stands still then has
    /// near-zero feature variance, every walking clip frame lands far outside ±clip and the
    /// discriminator wins at once.
    Policy,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AmpConfig {
    /// Off: plain PPO on task + regularization rewards.
    pub enabled: bool,
    /// Discriminator hidden sizes (SPEC: [1024, 512]).
    pub disc_hidden: Vec<i64>,
    /// Weight of the gradient penalty on expert samples (SPEC: 10).
    pub grad_penalty: f64,
    /// λ in (1 − λ)·style + λ·task (SPEC: 0.3).
    pub task_lerp: f64,
    /// Policy transitions kept for the discriminator (Escontrela et al.: 1M).
    pub replay_size: usize,
    /// L2 weight decay of the discriminator trunk and head (Escontrela et al.: 1e−3, 1e−1).
    pub trunk_weight_decay: f64,
    pub head_weight_decay: f64,
    /// Reference clips (`.npz`); default: the shipped set in `models/motions`.
    pub motions_dir: Option<PathBuf>,
    /// More clip files added to that set, e.g. real mocap from `drdp motions retarget`
    /// (`models/mocap/clips/*.npz`); `clip_weights` names them by their clip name.
    pub extra_clips: Vec<PathBuf>,
    /// Per-clip sampling weights by clip name, for style transitions and reference-state
    /// init (default: equal; clips not named get 1).
    pub clip_weights: Option<std::collections::BTreeMap<String, f64>>,
    /// (s, s′) pairs per discriminator step, policy and expert each (0: the PPO minibatch
    /// size). The discriminator is ~85 % of the update's FLOPs, and it wins anyway.
    pub disc_batch: usize,
    /// Where the AMP-feature normalizer's statistics come from (see `AmpNormalizer`).
    pub normalizer: AmpNormalizer,
    /// A floor on each AMP feature's standard deviation in the normalizer (feature units; 0:
    /// none; with `normalizer = "policy"` it holds until the running statistics replace it).
    /// The clips hold some features nearly constant (the shoulder yaws within ±0.008 rad), and
    /// (x − mean) / (std + 0.01) turns any departure there into a saturated input.
    pub min_feature_std: f64,
    /// Instance noise: N(0, σ²) added to every normalized discriminator input, expert and
    /// policy alike, while the discriminator trains (0: none). It blurs differences finer than
    /// σ, so D cannot separate the two on a feature the clips hold nearly constant.
    pub input_noise_std: f64,
    /// The discriminator's own fixed Adam learning rate, its gradients unclipped
    /// (AMP_for_hardware clips only the actor-critic's); 0: it shares the PPO step — the
    /// KL-adapted rate and the global gradient clip over both networks (the old behaviour).
    /// The KL schedule knows nothing of the discriminator, and the clip let D's large
    /// penalty gradients shrink every PPO step.
    pub disc_learning_rate: f64,
    /// Discriminator steps per PPO update, spread evenly over its `epochs × minibatches`
    /// minibatch steps (0: one with every minibatch step, the old behaviour). The
    /// discriminator is most of the update's FLOPs, and it wins with every step it gets.
    pub disc_steps: usize,
    /// The discriminator also sees each transition's motion class (`drdp_motion::motion_class`:
    /// the kind of clip the command asks for — a clip frame's from the command it follows, a
    /// policy transition's from the env's command), so it judges a transition against the
    /// clips of its own class. Without it one discriminator judges every command against all
    /// clips, and standing still — the stand clip, matched almost perfectly — earns more style
    /// reward than any stepping gait whatever the command (BENCHMARKS, session 21).
    pub condition_on_command: bool,
    /// Time constant (s) of an exponential low-pass on the AMP features the discriminator
    /// sees, policy and clips alike (0: none, SPEC's AMP). Each episode's filter starts at its
    /// first state, each clip's at its first frame. The rollouts' white exploration noise
    /// jitters the joint velocities from step to step, and the discriminator tells the policy
    /// by that jitter alone (judged reference: ~0.3 % of noisy transitions against 27–60 % of
    /// the same policy's mean-action ones, BENCHMARKS sessions 12 and 22), so in training the
    /// style reward barely depends on the gait; a filter of a few steps removes most of the
    /// jitter and keeps the stride (1.8 steps/s).
    pub feature_filter_s: f64,
    /// With `condition_on_command`: this share of each discriminator batch's policy side is
    /// clip transitions under another clip's class (a matching-aware discriminator, Reed et
    /// al. 2016, GAN-INT-CLS), so D must learn that a motion under the wrong class is not
    /// the reference — standing still under a turn class included — instead of ignoring
    /// the class when the features alone tell the policy apart (0: none). The training log's
    /// `disc_policy_accuracy` then counts these rows too.
    pub mismatched_class_fraction: f64,
}

impl AmpConfig {
    /// The layout of the discriminator's input rows.
    pub fn disc_input(&self) -> crate::amp::DiscInput {
        crate::amp::DiscInput {
            conditioned: self.condition_on_command,
        }
    }
}

impl Default for AmpConfig {
    fn default() -> Self {
        AmpConfig {
            enabled: true,
            disc_hidden: vec![1024, 512],
            grad_penalty: 10.0,
            task_lerp: 0.3,
            replay_size: 200_000,
            trunk_weight_decay: 1e-3,
            head_weight_decay: 1e-1,
            motions_dir: None,
            extra_clips: Vec::new(),
            clip_weights: None,
            disc_batch: 0,
            normalizer: AmpNormalizer::Expert,
            min_feature_std: 0.0,
            input_noise_std: 0.0,
            disc_learning_rate: 0.0,
            disc_steps: 0,
            condition_on_command: false,
            feature_filter_s: 0.0,
            mismatched_class_fraction: 0.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunnerConfig {
    pub iterations: usize,
    /// Checkpoint (and restart every env from a seeded state) every this many iterations.
    pub checkpoint_every: usize,
    /// Threads of the env pool and of libtorch. They alternate (rollout, then update), so
    /// both may use every core.
    pub env_threads: usize,
    pub torch_threads: usize,
    /// Start from the weights and normalizers of another run (its folder or its
    /// `checkpoint/`), e.g. a flat-ground stage before full randomization. Optimizer state
    /// and counters start fresh.
    pub init_from: Option<PathBuf>,
    /// Also keep every checkpoint (without the replay buffer) and its exported policy under
    /// `snapshots/it-NNNNN/`, so the best one by evaluation can be picked — and continued —
    /// after the run (the evaluation of an expert swings between checkpoints).
    pub keep_snapshots: bool,
    /// With `keep_snapshots`: also snapshot every this many iterations between checkpoints
    /// (0: at checkpoints only). Unlike a checkpoint, such a snapshot restarts no env, so the
    /// run's numbers stay those of the same config without it; it gives the end-of-run ranking
    /// more candidates from a policy whose evaluation swings from one snapshot to the next.
    pub snapshot_every: usize,
}

impl Default for RunnerConfig {
    fn default() -> Self {
        RunnerConfig {
            iterations: 2000,
            checkpoint_every: 50,
            env_threads: 2,
            torch_threads: 2,
            init_from: None,
            keep_snapshots: false,
            snapshot_every: 0,
        }
    }
}

#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct ConfigError(pub String);

impl ExpertConfig {
    pub fn from_file(path: &Path) -> Result<ExpertConfig, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError(format!("{}: cannot read: {e}", path.display())))?;
        let cfg: ExpertConfig = toml::from_str(&text).map_err(|e| {
            ConfigError(format!(
                "{}: {}",
                path.display(),
                e.to_string().trim().replace('\n', " ")
            ))
        })?;
        cfg.validate()
            .map_err(|e| ConfigError(format!("{}: {}", path.display(), e.0)))?;
        Ok(cfg)
    }

    /// The env settings in force after checkpoint `iteration`: `[env]` with every curriculum
    /// stage whose `from_iteration` ≤ `iteration` applied in order.
    pub fn env_at(&self, iteration: usize) -> Result<SimConfig, ConfigError> {
        let stages = self
            .curriculum
            .iter()
            .filter(|s| s.from_iteration <= iteration);
        if stages.clone().next().is_none() {
            return Ok(self.env.clone());
        }
        let at = |e: drdp_sim::SimError| {
            let m = match e {
                drdp_sim::SimError::Config { key, message } if key == "curriculum" => message,
                drdp_sim::SimError::Config { key, message } => format!("env.{key}: {message}"),
                other => other.to_string(),
            };
            ConfigError(format!(
                "config `curriculum` (stage from iteration {iteration}): {m}"
            ))
        };
        let mut env = self.env.clone();
        for s in stages {
            env = env.with_table(&s.env, "curriculum").map_err(at)?;
        }
        Ok(env)
    }

    /// The exploration-noise cap in force after checkpoint `iteration` (0: none): the last
    /// stage at or before it that sets one, else `ppo.max_noise_std`.
    pub fn max_noise_std_at(&self, iteration: usize) -> f64 {
        self.staged_at(iteration, self.ppo.max_noise_std, |s| s.ppo.max_noise_std)
    }

    /// The adaptive learning rate's KL target after checkpoint `iteration` (0: the rate is
    /// not adapted): the last stage at or before it that sets one, else `ppo.desired_kl`.
    pub fn desired_kl_at(&self, iteration: usize) -> f64 {
        self.staged_at(iteration, self.ppo.desired_kl, |s| s.ppo.desired_kl)
    }

    /// The task's share λ of the AMP reward after checkpoint `iteration`: the last stage at or
    /// before it that sets one, else `amp.task_lerp`.
    pub fn task_lerp_at(&self, iteration: usize) -> f64 {
        self.staged_at(iteration, self.amp.task_lerp, |s| s.amp.task_lerp)
    }

    /// The standard deviation of the discriminator's instance noise after checkpoint
    /// `iteration` (0: none): the last stage at or before it that sets one, else
    /// `amp.input_noise_std`.
    pub fn input_noise_std_at(&self, iteration: usize) -> f64 {
        self.staged_at(iteration, self.amp.input_noise_std, |s| {
            s.amp.input_noise_std
        })
    }

    /// A non-env setting a stage may change, after checkpoint `iteration`: the last stage at
    /// or before it that sets it (`pick`), else `base`.
    fn staged_at(
        &self,
        iteration: usize,
        base: f64,
        pick: impl Fn(&CurriculumStage) -> Option<f64>,
    ) -> f64 {
        self.curriculum
            .iter()
            .filter(|s| s.from_iteration <= iteration)
            .filter_map(pick)
            .last()
            .unwrap_or(base)
    }

    /// Such a setting's base value and every stage's, each with the key that names it in an
    /// error (`key`, and `curriculum.key` for a stage's).
    fn staged_values<'a>(
        &'a self,
        key: &'static str,
        base: f64,
        pick: impl Fn(&CurriculumStage) -> Option<f64> + 'a,
    ) -> impl Iterator<Item = (String, f64)> + 'a {
        std::iter::once((key.to_string(), base)).chain(
            self.curriculum
                .iter()
                .filter_map(pick)
                .map(move |v| (format!("curriculum.{key}"), v)),
        )
    }

    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("ExpertConfig serializes")
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        self.env.validate().map_err(|e| {
            ConfigError(format!(
                "env.{}",
                e.to_string().trim_start_matches("config `")
            ))
        })?;
        let p = &self.ppo;
        let bad = |k: &str, m: &str| Err(ConfigError(format!("config `{k}`: {m}")));
        if p.num_envs == 0 {
            return bad("ppo.num_envs", "must be ≥ 1");
        }
        if p.steps_per_env == 0 {
            return bad("ppo.steps_per_env", "must be ≥ 1");
        }
        if p.epochs == 0 {
            return bad("ppo.epochs", "must be ≥ 1");
        }
        if p.minibatches == 0 || p.minibatches > p.num_envs * p.steps_per_env {
            return bad("ppo.minibatches", "must be in 1..=num_envs·steps_per_env");
        }
        if !(p.clip > 0.0 && p.clip < 1.0) {
            return bad("ppo.clip", "must lie in (0, 1)");
        }
        if !(p.gamma > 0.0 && p.gamma <= 1.0) {
            return bad("ppo.gamma", "must lie in (0, 1]");
        }
        if !(p.lambda >= 0.0 && p.lambda <= 1.0) {
            return bad("ppo.lambda", "must lie in [0, 1]");
        }
        if !(p.learning_rate > 0.0) {
            return bad("ppo.learning_rate", "must be > 0");
        }
        if !(p.init_noise_std > 0.0) {
            return bad("ppo.init_noise_std", "must be > 0");
        }
        if !(0.0..1.0).contains(&p.noise_correlation) {
            return bad(
                "ppo.noise_correlation",
                "must lie in [0, 1) (0: white noise)",
            );
        }
        for (key, v) in self.staged_values("ppo.max_noise_std", p.max_noise_std, |c| {
            c.ppo.max_noise_std
        }) {
            if !(v >= 0.0 && v.is_finite()) {
                return bad(&key, "must be ≥ 0 (0: no cap on the exploration noise)");
            }
        }
        for (key, v) in self.staged_values("ppo.desired_kl", p.desired_kl, |c| c.ppo.desired_kl) {
            if !(v >= 0.0 && v.is_finite()) {
                return bad(
                    &key,
                    "must be ≥ 0 (0: a fixed learning rate; rsl_rl's is 0.01)",
                );
            }
        }
        if p.hidden.is_empty() || p.hidden.iter().any(|&h| h <= 0) {
            return bad("ppo.hidden", "needs positive layer sizes");
        }
        if !(p.symmetry_coef >= 0.0 && p.symmetry_coef.is_finite()) {
            return bad(
                "ppo.symmetry_coef",
                "must be ≥ 0 (0 turns the mirror loss off)",
            );
        }
        if let Err(m) = crate::history::check_frames(p.obs_history) {
            return bad("ppo.obs_history", &m);
        }
        let a = &self.amp;
        for (key, v) in self.staged_values("amp.task_lerp", a.task_lerp, |c| c.amp.task_lerp) {
            if !(0.0..=1.0).contains(&v) {
                return bad(
                    &key,
                    "must lie in [0, 1] (the task's share of the AMP reward)",
                );
            }
        }
        if a.enabled && a.replay_size == 0 {
            return bad("amp.replay_size", "must be ≥ 1");
        }
        if !(a.min_feature_std >= 0.0 && a.min_feature_std.is_finite()) {
            return bad("amp.min_feature_std", "must be ≥ 0 (0: no floor)");
        }
        for (key, v) in self.staged_values("amp.input_noise_std", a.input_noise_std, |c| {
            c.amp.input_noise_std
        }) {
            if !(v >= 0.0 && v.is_finite()) {
                return bad(&key, "must be ≥ 0 (0: no instance noise)");
            }
        }
        if !(0.0..=1.0).contains(&a.feature_filter_s) {
            return bad(
                "amp.feature_filter_s",
                "must lie in [0, 1] s (0: no filter; a few policy steps, e.g. 0.06)",
            );
        }
        if !(0.0..1.0).contains(&a.mismatched_class_fraction) {
            return bad(
                "amp.mismatched_class_fraction",
                "must lie in [0, 1) (0: none), e.g. 0.25",
            );
        }
        if a.mismatched_class_fraction > 0.0 && !a.condition_on_command {
            return bad(
                "amp.mismatched_class_fraction",
                "needs amp.condition_on_command = true (without classes nothing can mismatch)",
            );
        }
        if !(a.disc_learning_rate >= 0.0 && a.disc_learning_rate < 1.0) {
            return bad(
                "amp.disc_learning_rate",
                "must be in [0, 1) (0: share the PPO learning rate), e.g. 1e-5",
            );
        }
        let minibatch_steps = self.ppo.epochs * self.ppo.minibatches;
        if a.disc_steps > minibatch_steps {
            return bad(
                "amp.disc_steps",
                &format!(
                    "must be ≤ ppo.epochs × ppo.minibatches ({minibatch_steps}), the update's minibatch steps (0: all)"
                ),
            );
        }
        if a.disc_hidden.is_empty() || a.disc_hidden.iter().any(|&h| h <= 0) {
            return bad("amp.disc_hidden", "needs positive layer sizes");
        }
        let mut last = None;
        for c in &self.curriculum {
            if last.is_some_and(|l| c.from_iteration <= l) {
                return bad(
                    "curriculum",
                    "stages must come in order of from_iteration, each later than the last",
                );
            }
            last = Some(c.from_iteration);
            if c.from_iteration % self.runner.checkpoint_every.max(1) != 0 {
                return bad(
                    "curriculum.from_iteration",
                    &format!(
                        "{} is not a checkpoint: use a multiple of runner.checkpoint_every ({})",
                        c.from_iteration, self.runner.checkpoint_every
                    ),
                );
            }
            if let Some(k) = ["control", "physics"]
                .iter()
                .find(|k| c.env.contains_key(**k))
            {
                return bad(
                    "curriculum.env",
                    &format!("env.{k} cannot change during a run; set it in [env]"),
                );
            }
            let stage = self.env_at(c.from_iteration)?;
            // Only its input scale may change (`rewards.gait_clock_input_scale`: a clock faded
            // out); the phase law is the actor's input and stays.
            let unscaled = |c: Option<drdp_sim::GaitClock>| c.map(|c| c.unscaled());
            if unscaled(stage.gait_clock()) != unscaled(self.env.gait_clock()) {
                return bad(
                    "curriculum.env.rewards.gait_clock_period_s",
                    "the gait clock is part of the actor's input and cannot change during a run (a stage may fade it with rewards.gait_clock_input_scale); set it in [env.rewards]",
                );
            }
        }
        let k = &self.rank;
        if k.enabled {
            if !self.runner.keep_snapshots {
                return bad(
                    "rank.enabled",
                    "ranks the kept snapshots: set runner.keep_snapshots = true",
                );
            }
            if k.targets.is_empty() {
                return bad("rank.targets", "name at least one of flat, randomized");
            }
            if let Some(t) = k
                .targets
                .iter()
                .find(|t| !["flat", "randomized"].contains(&t.as_str()))
            {
                return bad(
                    "rank.targets",
                    &format!("unknown target `{t}`; choose flat or randomized"),
                );
            }
            if k.envs == 0 {
                return bad("rank.envs", "must be ≥ 1");
            }
            if !(0.0..=1.0).contains(&k.min_success) {
                return bad("rank.min_success", "must be in [0, 1]");
            }
            if let Some(c) = k.commands.iter().find(|c| c.iter().any(|v| !v.is_finite())) {
                return bad("rank.commands", &format!("{c:?} is not finite"));
            }
            if let Some(Err(m)) = k.gait.as_ref().map(GaitGoals::validate) {
                return bad("rank.gait", &m);
            }
            if k.gait.is_some() && !k.targets.iter().any(|t| t == "flat") {
                return bad(
                    "rank.gait",
                    "judges the flat target's walk: add \"flat\" to rank.targets",
                );
            }
            if k.from_iteration > self.runner.iterations {
                return bad(
                    "rank.from_iteration",
                    &format!(
                        "{} is past runner.iterations ({}): no snapshot would be ranked",
                        k.from_iteration, self.runner.iterations
                    ),
                );
            }
        }
        let r = &self.runner;
        if r.checkpoint_every == 0 {
            return bad("runner.checkpoint_every", "must be ≥ 1");
        }
        if r.snapshot_every > 0 && !r.keep_snapshots {
            return bad(
                "runner.snapshot_every",
                "snapshots only with runner.keep_snapshots = true (or set snapshot_every = 0)",
            );
        }
        if r.env_threads == 0 || r.torch_threads == 0 {
            return bad("runner.env_threads", "threads must be ≥ 1");
        }
        Ok(())
    }
}
