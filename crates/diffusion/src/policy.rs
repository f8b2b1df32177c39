//! The trained diffusion policy as a `BatchPolicy`: keeps each env's observation history,
//! samples an action horizon with DDIM (or DDPM), executes the first `n_action` actions and
//! replans (receding horizon, SPEC §6). Checkpoints: `model.safetensors` (EMA weights,
//! PyTorch-style names) + `config.json` (training config and normalizers).
use crate::inference::{Denoise, FrozenDenoiser};
use crate::model::Denoiser;
use crate::schedule::{ddim_step_from_x0, x0_and_eps, Prediction, Schedule, Spacing};
use crate::trainer::{Normalizers, TrainConfig, Trainer};
use drdp_run::atomic::Commit;
use drdp_sim::{BatchPolicy, ObsLayout, ACTION_DIM, OBS_DIM};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::path::Path;
use tch::nn;
use tch::{Device, Kind, Tensor};

#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct CheckpointError {
    pub path: String,
    pub message: String,
}

impl From<drdp_run::RunError> for CheckpointError {
    fn from(e: drdp_run::RunError) -> CheckpointError {
        CheckpointError {
            path: e.path.display().to_string(),
            message: e.message,
        }
    }
}

fn cerr(path: &Path, m: impl std::fmt::Display) -> CheckpointError {
    CheckpointError {
        path: path.display().to_string(),
        message: m.to_string(),
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CheckpointMeta {
    pub train: TrainConfig,
    pub normalizers: Normalizers,
    pub step: u64,
    /// The control block (gains, action scale, default pose) of the datasets the policy
    /// learned from: what it runs on everywhere (`BatchPolicy::control`). Absent in
    /// checkpoints written before it was recorded, which were all trained on data collected
    /// under `ControlConfig::legacy()`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control: Option<drdp_sim::config::ControlConfig>,
}

impl CheckpointMeta {
    /// The control block the policy runs on (see `control`).
    pub fn control(&self) -> drdp_sim::config::ControlConfig {
        self.control
            .clone()
            .unwrap_or_else(drdp_sim::config::ControlConfig::legacy)
    }
}

/// Adds the inference checkpoint — EMA weights and their metadata — to `commit`, so the two
/// files appear together (see `drdp_run::atomic::Commit`).
pub fn add_checkpoint(trainer: &Trainer, commit: &mut Commit) -> Result<(), CheckpointError> {
    let cpu: Vec<(String, Tensor)> = trainer
        .ema
        .shadow
        .iter()
        .map(|(n, t)| (n.clone(), t.to_device(Device::Cpu)))
        .collect();
    let meta = CheckpointMeta {
        train: trainer.cfg.clone(),
        normalizers: trainer.norms.clone(),
        step: trainer.step,
        control: trainer.control.clone(),
    };
    add_policy_files(commit, &cpu, &meta)
}

/// A policy's two files (weights under their module names, metadata) into `commit`.
pub fn add_policy_files(
    commit: &mut Commit,
    tensors: &[(String, Tensor)],
    meta: &CheckpointMeta,
) -> Result<(), CheckpointError> {
    commit.file_with("model.safetensors", |tmp| {
        Tensor::write_safetensors(tensors, tmp).map_err(|e| e.to_string())
    })?;
    commit.bytes(
        "config.json",
        serde_json::to_string_pretty(meta).expect("json").as_bytes(),
    )?;
    Ok(())
}

/// Writes the inference checkpoint into `dir` as one commit.
pub fn save_checkpoint(trainer: &Trainer, dir: &Path) -> Result<(), CheckpointError> {
    let mut commit = Commit::new(dir)?;
    add_checkpoint(trainer, &mut commit)?;
    Ok(commit.finish()?)
}

/// A checkpoint's `config.json`, checked to fit the H1 task (63 observations → 19 actions).
pub fn read_checkpoint_meta(dir: &Path) -> Result<CheckpointMeta, CheckpointError> {
    // A commit a kill interrupted is finished first, so model and config agree.
    drdp_run::atomic::recover(dir)?;
    let cj = dir.join("config.json");
    let meta: CheckpointMeta = serde_json::from_str(
        &std::fs::read_to_string(&cj).map_err(|e| cerr(&cj, format!("cannot read: {e}")))?,
    )
    .map_err(|e| cerr(&cj, format!("malformed: {e}")))?;
    let m = &meta.train.model;
    if m.obs_dim as usize != OBS_DIM || m.act_dim as usize != ACTION_DIM {
        return Err(cerr(
            &cj,
            format!(
                "the model is {}→{}, the H1 task needs {OBS_DIM}→{ACTION_DIM}",
                m.obs_dim, m.act_dim
            ),
        ));
    }
    Ok(meta)
}

pub struct DpPolicy {
    _vs: nn::VarStore,
    /// The trained module, kept to re-lay its weights (`use_bf16_weights`).
    module: Denoiser,
    /// What sampling runs: the module's weights re-laid (`inference`).
    model: FrozenDenoiser,
    sched: Schedule,
    pub meta: CheckpointMeta,
    pub ddim_steps: usize,
    pub n_action: usize,
    history: Vec<VecDeque<Vec<f32>>>,
    plans: Vec<VecDeque<Vec<f32>>>,
    rng: ChaCha8Rng,
}

impl DpPolicy {
    pub fn load(
        dir: &Path,
        ddim_steps: usize,
        n_action: usize,
        seed: u64,
    ) -> Result<DpPolicy, CheckpointError> {
        let meta = read_checkpoint_meta(dir)?;
        let mut vs = nn::VarStore::new(Device::Cpu);
        let model = drdp_nn::rng::building_to_load(|| Denoiser::new(&vs.root(), &meta.train.model));
        let wf = dir.join("model.safetensors");
        drdp_nn::weights::load_into(&vs, &wf).map_err(|m| cerr(&wf, m))?;
        vs.freeze();
        let n_action = n_action.clamp(1, meta.train.model.horizon as usize);
        Ok(DpPolicy {
            sched: Schedule::new(meta.train.beta_schedule, meta.train.diffusion_steps),
            model: FrozenDenoiser::of(&model),
            module: model,
            _vs: vs,
            meta,
            ddim_steps,
            n_action,
            history: vec![],
            plans: vec![],
            rng: ChaCha8Rng::seed_from_u64(seed),
        })
    }

    /// The trained denoiser (EMA weights) as loaded, for code that runs it directly.
    pub fn module(&self) -> &Denoiser {
        &self.module
    }

    /// Samples with the linear layers' weights in bf16 (`FrozenDenoiser::of_bf16`: ~1.2–1.3×
    /// faster at batch 1 here, outputs within bf16 precision), or back in f32.
    pub fn use_bf16_weights(&mut self, on: bool) {
        self.model = if on {
            FrozenDenoiser::of_bf16(&self.module)
        } else {
            FrozenDenoiser::of(&self.module)
        };
    }

    /// Samples normalized action horizons `[B, H, A]` for normalized inputs.
    pub fn sample(&mut self, obs: &Tensor, cmd: &Tensor) -> Tensor {
        let m = &self.meta.train.model;
        let b = obs.size()[0];
        let noise: Vec<f32> = (0..b * m.horizon * m.act_dim)
            .map(|_| StandardNormal.sample(&mut self.rng))
            .collect();
        let x = Tensor::from_slice(&noise).view([b, m.horizon, m.act_dim]);
        ddim_sample(
            &self.model,
            &self.sched,
            x,
            obs,
            cmd,
            &Sampler::for_model(&self.meta.train, self.ddim_steps),
        )
    }
}

impl BatchPolicy for DpPolicy {
    fn act(&mut self, obs: &[f32], _privileged: &[f32], actions: &mut [f32]) {
        let n = obs.len() / OBS_DIM;
        let n_obs = self.meta.train.model.n_obs as usize;
        let horizon = self.meta.train.model.horizon as usize;
        self.history.resize_with(n, VecDeque::new);
        self.plans.resize_with(n, VecDeque::new);
        let mut need = Vec::new();
        for e in 0..n {
            let mut o = obs[e * OBS_DIM..(e + 1) * OBS_DIM].to_vec();
            self.meta.normalizers.obs.normalize(&mut o);
            let h = &mut self.history[e];
            if h.is_empty() {
                // A new episode: pad the history with its first observation.
                for _ in 0..n_obs - 1 {
                    h.push_back(o.clone());
                }
            }
            h.push_back(o);
            while h.len() > n_obs {
                h.pop_front();
            }
            if self.plans[e].is_empty() {
                need.push(e);
            }
        }
        if !need.is_empty() {
            let b = need.len();
            let mut ob = Vec::with_capacity(b * n_obs * OBS_DIM);
            let mut cb = Vec::with_capacity(b * 3);
            for &e in &need {
                for f in &self.history[e] {
                    ob.extend_from_slice(f);
                }
                let mut c = obs[e * OBS_DIM..(e + 1) * OBS_DIM][ObsLayout::COMMAND].to_vec();
                self.meta.normalizers.command.normalize(&mut c);
                cb.extend_from_slice(&c);
            }
            let x = self.sample(
                &Tensor::from_slice(&ob).view([b as i64, n_obs as i64, OBS_DIM as i64]),
                &Tensor::from_slice(&cb).view([b as i64, 3]),
            );
            let mut flat = Vec::<f32>::try_from(&x.flatten(0, -1)).expect("float");
            self.meta.normalizers.action.denormalize(&mut flat);
            for (k, &e) in need.iter().enumerate() {
                for s in 0..self.n_action {
                    let at = (k * horizon + s) * ACTION_DIM;
                    self.plans[e].push_back(flat[at..at + ACTION_DIM].to_vec());
                }
            }
        }
        for e in 0..n {
            let a = self.plans[e].pop_front().expect("a plan was made");
            actions[e * ACTION_DIM..(e + 1) * ACTION_DIM].copy_from_slice(&a);
        }
    }

    fn reset_env(&mut self, env: usize) {
        if env < self.history.len() {
            self.history[env].clear();
            self.plans[env].clear();
        }
    }

    fn name(&self) -> String {
        format!("dp@{}", self.meta.step)
    }
    fn control(&self) -> Option<drdp_sim::config::ControlConfig> {
        Some(self.meta.control())
    }
}

/// How `ddim_sample` runs: steps, clipping of x̂₀, what the model predicts, step spacing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sampler {
    pub ddim_steps: usize,
    pub clip: bool,
    pub prediction: Prediction,
    pub spacing: Spacing,
}

impl Sampler {
    /// `ddim_steps` steps with the prediction, spacing and clipping the model was trained for.
    pub fn for_model(train: &TrainConfig, ddim_steps: usize) -> Sampler {
        Sampler {
            ddim_steps,
            clip: train.clip_sample,
            prediction: train.prediction,
            spacing: train.ddim_spacing,
        }
    }
}

/// Deterministic DDIM (η = 0) from the noise `x` through `s.ddim_steps` steps.
pub fn ddim_sample(
    model: &impl Denoise,
    sched: &Schedule,
    mut x: Tensor,
    obs: &Tensor,
    cmd: &Tensor,
    s: &Sampler,
) -> Tensor {
    let b = x.size()[0];
    let steps = sched.ddim_timesteps_spaced(s.ddim_steps, s.spacing);
    tch::no_grad(|| {
        // The memory (observation, command, step tokens) is re-encoded at every step: caching
        // the constant tokens' cross-attention keys/values measured no faster (8 of ~190 MFLOP
        // per step at the paper size, and the concatenations cost what they save).
        for (i, &t) in steps.iter().enumerate() {
            let tt = Tensor::full([b], t as i64, (Kind::Int64, x.device()));
            let out = model.denoise(&x, &tt, obs, cmd);
            let (x0, eps) = x0_and_eps(sched, &x, out, t, s.prediction, s.clip);
            x = ddim_step_from_x0(sched, &x0, &eps, t, steps.get(i + 1).copied(), 0.0, None);
        }
    });
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::ModelConfig;

    /// One trailing DDIM step of an x₀-model returns its clipped prediction at t = N − 1;
    /// one leading step of it would be taken at t = 0.
    #[test]
    fn one_step_sample_prediction_returns_the_clipped_model_output() {
        let _rng = drdp_nn::rng::hold(5);
        let cfg = ModelConfig {
            d_model: 16,
            heads: 2,
            layers: 1,
            ff_dim: 32,
            n_obs: 2,
            horizon: 3,
            ..ModelConfig::default()
        };
        let vs = nn::VarStore::new(Device::Cpu);
        let model = Denoiser::new(&vs.root(), &cfg);
        let sched = Schedule::new(crate::schedule::BetaSchedule::SquaredcosCapV2, 50);
        let opts = (Kind::Float, Device::Cpu);
        let obs = Tensor::randn([2, 2, cfg.obs_dim], opts);
        let cmd = Tensor::randn([2, cfg.cmd_dim], opts);
        // Large inputs, so that clipping is exercised.
        let x = Tensor::randn([2, 3, cfg.act_dim], opts) * 5.0;
        for (spacing, t) in [(Spacing::Trailing, 49), (Spacing::Leading, 0)] {
            let s = Sampler {
                ddim_steps: 1,
                clip: true,
                prediction: Prediction::Sample,
                spacing,
            };
            let got = ddim_sample(&model, &sched, x.copy(), &obs, &cmd, &s);
            let want = tch::no_grad(|| {
                let tt = Tensor::full([2], t, (Kind::Int64, Device::Cpu));
                model.forward(&x, &tt, &obs, &cmd, false).clamp(-1.0, 1.0)
            });
            let err = (got - want).abs().max().double_value(&[]);
            assert!(err < 1e-4, "{spacing:?}: {err}");
        }
    }
}
