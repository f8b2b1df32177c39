//! Training the denoiser on windows of demonstration datasets: min–max normalization,
//! AdamW (lr 1e−4, wd 1e−3, betas 0.9/0.95), cosine schedule with warm-up, gradient clipping,
//! EMA of the weights (SPEC §6). Checkpoints and the CLI runner build on this.
use crate::ema::Ema;
use crate::lr::cosine_with_warmup;
use crate::model::{Denoiser, ModelConfig};
use crate::normalize::MinMax;
use crate::schedule::{BetaSchedule, Prediction, Schedule, Spacing};
use drdp_data::reader::{Dataset, WindowSampler};
use drdp_nn::Adam;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;
use tch::nn;
use tch::{Device, Kind, Tensor};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    pub model: ModelConfig,
    /// Diffusion steps of the training schedule (DiffuseLoco 10, Chi et al. 100).
    pub diffusion_steps: usize,
    pub beta_schedule: BetaSchedule,
    pub clip_sample: bool,
    /// What the denoiser predicts: `epsilon` (SPEC §6) or `sample` (x₀; needed for 1-step DDIM).
    pub prediction: Prediction,
    /// DDIM step spacing at inference: `leading` (diffusers' default) or `trailing` (starts
    /// at the noisiest step whatever the step count).
    pub ddim_spacing: Spacing,
    /// Normalization limits: 0 = each dimension's min and max (SPEC §6); q > 0 = its q and
    /// 1 − q quantiles, with the normalized actions (the diffusion targets) clamped to [−1, 1]
    /// so they stay inside `clip_sample`'s range. See `normalize`.
    pub normalization_quantile: f64,
    /// The decoder's matrix products in bf16 during training (f32 master weights; see
    /// `model::lin`). Off: SPEC's f32 training.
    pub bf16_matmul: bool,
    pub batch: i64,
    /// Gradient steps (when `epochs` is 0).
    pub steps: u64,
    /// Above 0: train for this many passes over the dataset instead, steps = ⌈epochs ·
    /// frames / batch⌉ (fixed when the trainer is built). The paper's training time grows with the
    /// dataset (1.4 h for 500K, 5 h for 2M, 23 h for 8M on a V100: about the same number of
    /// epochs), so a study's size axis is more data *and* more steps. 0: `steps` decides.
    pub epochs: f64,
    pub learning_rate: f64,
    pub weight_decay: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub warmup_steps: u64,
    pub grad_clip: f64,
    pub ema_power: f64,
    pub ema_max_decay: f64,
    pub seed: u64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            model: ModelConfig::default(),
            diffusion_steps: 100,
            beta_schedule: BetaSchedule::SquaredcosCapV2,
            clip_sample: true,
            prediction: Prediction::Epsilon,
            ddim_spacing: Spacing::Leading,
            normalization_quantile: 0.0,
            bf16_matmul: false,
            batch: 256,
            steps: 20_000,
            epochs: 0.0,
            learning_rate: 1e-4,
            weight_decay: 1e-3,
            beta1: 0.9,
            beta2: 0.95,
            warmup_steps: 500,
            grad_clip: 1.0,
            ema_power: 0.75,
            ema_max_decay: 0.9999,
            seed: 0,
        }
    }
}

impl TrainConfig {
    /// Reads a training config (TOML, or JSON by its extension). `steps` beside `epochs` is
    /// refused: `epochs` decides the steps, so the `steps` would be silently ignored.
    pub fn from_file(p: &Path) -> Result<TrainConfig, String> {
        let text = std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?;
        // The file's own keys, to tell a `steps` it sets from the default.
        let (cfg, steps_set) = if p.extension().is_some_and(|x| x == "json") {
            let cfg = serde_json::from_str::<TrainConfig>(&text)
                .map_err(|e| format!("{}: {e}", p.display()))?;
            let keys = serde_json::from_str::<serde_json::Map<String, serde_json::Value>>(&text)
                .map_err(|e| format!("{}: {e}", p.display()))?;
            (cfg, keys.contains_key("steps"))
        } else {
            let cfg = toml::from_str::<TrainConfig>(&text).map_err(|e| {
                format!(
                    "{}: {}",
                    p.display(),
                    e.to_string().trim().replace('\n', " ")
                )
            })?;
            let keys = toml::from_str::<toml::Table>(&text)
                .map_err(|e| format!("{}: {e}", p.display()))?;
            (cfg, keys.contains_key("steps"))
        };
        if cfg.epochs > 0.0 && steps_set {
            return Err(format!(
                "{}: `steps` and `epochs` are both set; `epochs` decides the steps, so remove `steps`",
                p.display()
            ));
        }
        Ok(cfg)
    }

    /// Range checks, each naming the key and the allowed range.
    pub fn validate(&self) -> Result<(), String> {
        let check = |ok: bool, key: &str, want: &str| {
            if ok {
                Ok(())
            } else {
                Err(format!("`{key}` must be {want}"))
            }
        };
        check(self.diffusion_steps >= 1, "diffusion_steps", "≥ 1")?;
        check(self.batch >= 1, "batch", "≥ 1")?;
        check(self.steps >= 1, "steps", "≥ 1")?;
        check(
            self.epochs.is_finite() && self.epochs >= 0.0,
            "epochs",
            "≥ 0 (0: `steps` decides)",
        )?;
        check(self.learning_rate > 0.0, "learning_rate", "> 0")?;
        check(self.weight_decay >= 0.0, "weight_decay", "≥ 0")?;
        check((0.0..1.0).contains(&self.beta1), "beta1", "in [0, 1)")?;
        check((0.0..1.0).contains(&self.beta2), "beta2", "in [0, 1)")?;
        check(self.grad_clip > 0.0, "grad_clip", "> 0")?;
        check(
            (0.0..=1.0).contains(&self.ema_max_decay),
            "ema_max_decay",
            "in [0, 1]",
        )?;
        check(
            (0.0..0.5).contains(&self.normalization_quantile),
            "normalization_quantile",
            "in [0, 0.5) (0: min–max; e.g. 0.005 for the 0.5 % / 99.5 % quantiles)",
        )?;
        check(self.model.n_obs >= 1, "model.n_obs", "≥ 1")?;
        check(self.model.horizon >= 1, "model.horizon", "≥ 1")?;
        check(self.model.heads >= 1, "model.heads", "≥ 1")?;
        check(
            self.model.d_model % self.model.heads == 0,
            "model.d_model",
            "a multiple of model.heads",
        )
    }

    /// The gradient steps for a dataset of `frames` frames: `steps`, or with `epochs` > 0
    /// ⌈epochs · frames / batch⌉ (at least 1).
    pub fn steps_for(&self, frames: usize) -> u64 {
        if self.epochs > 0.0 {
            ((self.epochs * frames as f64 / self.batch as f64).ceil() as u64).max(1)
        } else {
            self.steps
        }
    }
}

/// The three normalizers stored with a checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Normalizers {
    pub obs: MinMax,
    pub action: MinMax,
    pub command: MinMax,
}

pub struct Trainer {
    pub cfg: TrainConfig,
    pub vs: nn::VarStore,
    pub model: Denoiser,
    pub opt: Adam,
    pub ema: Ema,
    pub sched: Schedule,
    pub norms: Normalizers,
    /// The control block the training data was collected under (`Dataset::control`).
    pub control: Option<drdp_sim::config::ControlConfig>,
    obs: Vec<f32>,
    act: Vec<f32>,
    cmd: Vec<f32>,
    sampler: WindowSampler,
    pub step: u64,
    /// Where the model and its optimizer live (batches are cut on the CPU and moved there).
    pub device: Device,
}

/// The seed of everything random in gradient step `step` (window picks, diffusion steps,
/// noise, dropout): a function of (seed, step) alone, so a resumed run draws what an
/// uninterrupted one would.
fn step_seed(seed: u64, step: u64) -> u64 {
    drdp_sim::seeds::stream_seed(seed, drdp_sim::seeds::stream::DP_TRAIN_STEPS, step)
}

#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct ResumeError(pub String);

impl From<drdp_run::RunError> for ResumeError {
    fn from(e: drdp_run::RunError) -> ResumeError {
        ResumeError(e.to_string())
    }
}

impl Trainer {
    /// Normalizes the dataset's observation, action and command columns once, up front, in
    /// place: the columns move into the trainer, so an 8M-transition dataset is held once
    /// (2.7 GB of f32 for observations, actions and commands), not twice.
    pub fn new(cfg: TrainConfig, data: Dataset) -> Result<Trainer, tch::TchError> {
        Trainer::with_device(cfg, data, Device::Cpu)
    }

    /// As `new`, training on `device` (see `drdp_nn::device::select`).
    pub fn with_device(
        cfg: TrainConfig,
        data: Dataset,
        device: Device,
    ) -> Result<Trainer, tch::TchError> {
        let mut cfg = cfg;
        cfg.steps = cfg.steps_for(data.frames());
        let vs = nn::VarStore::new(device);
        let mut model = drdp_nn::seeded(cfg.seed as i64, || Denoiser::new(&vs.root(), &cfg.model));
        model.bf16_matmul = cfg.bf16_matmul;
        let params: Vec<(String, Tensor)> = vs.variables().into_iter().collect();
        let opt = Adam::adamw(params, cfg.beta1, cfg.beta2, cfg.weight_decay);
        let ema = Ema::new(&vs, cfg.ema_power, cfg.ema_max_decay);
        let (od, ad) = (cfg.model.obs_dim as usize, cfg.model.act_dim as usize);
        let sampler =
            WindowSampler::new(&data, cfg.model.n_obs as usize, cfg.model.horizon as usize);
        let mut data = data;
        let control = data.control.take();
        let mut take =
            |name: &str| -> Vec<f32> { data.columns.remove(name).map(|c| c.1).unwrap_or_default() };
        let mut obs = take("observation.state");
        let mut act = take("action");
        let mut cmd = take("observation.command");
        let q = cfg.normalization_quantile;
        let norms = Normalizers {
            obs: MinMax::fit_quantile(&obs, od, q),
            action: MinMax::fit_quantile(&act, ad, q),
            command: MinMax::fit_quantile(&cmd, 3, q),
        };
        norms.obs.normalize(&mut obs);
        norms.action.normalize(&mut act);
        norms.command.normalize(&mut cmd);
        if q > 0.0 {
            act.iter_mut().for_each(|a| *a = a.clamp(-1.0, 1.0));
        }
        Ok(Trainer {
            sched: Schedule::new(cfg.beta_schedule, cfg.diffusion_steps),
            cfg,
            vs,
            model,
            opt,
            ema,
            norms,
            control,
            obs,
            act,
            cmd,
            sampler,
            step: 0,
            device,
        })
    }

    /// A batch of windows: (obs history, command at t, actions), normalized.
    fn batch(&self, rng: &mut ChaCha8Rng) -> (Tensor, Tensor, Tensor) {
        let m = &self.cfg.model;
        let (od, ad, b) = (
            m.obs_dim as usize,
            m.act_dim as usize,
            self.cfg.batch as usize,
        );
        let (mut o, mut c, mut a) = (
            Vec::with_capacity(b * m.n_obs as usize * od),
            Vec::with_capacity(b * 3),
            Vec::with_capacity(b * m.horizon as usize * ad),
        );
        for _ in 0..b {
            let i = rng.random_range(0..self.sampler.len());
            let (oi, ai) = self.sampler.window(i);
            for f in &oi {
                o.extend_from_slice(&self.obs[f * od..(f + 1) * od]);
            }
            let t = *oi.last().expect("n_obs ≥ 1");
            c.extend_from_slice(&self.cmd[t * 3..t * 3 + 3]);
            for f in &ai {
                a.extend_from_slice(&self.act[f * ad..(f + 1) * ad]);
            }
        }
        let d = self.device;
        (
            Tensor::from_slice(&o)
                .view([b as i64, m.n_obs, m.obs_dim])
                .to_device(d),
            Tensor::from_slice(&c).view([b as i64, 3]).to_device(d),
            Tensor::from_slice(&a)
                .view([b as i64, m.horizon, m.act_dim])
                .to_device(d),
        )
    }

    /// One gradient step; returns the loss.
    pub fn train_step(&mut self) -> f64 {
        let seed = step_seed(self.cfg.seed, self.step);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (obs, cmd, x0) = self.batch(&mut rng);
        let b = self.cfg.batch as usize;
        let t: Vec<usize> = (0..b)
            .map(|_| rng.random_range(0..self.sched.train_steps()))
            .collect();
        let tt = Tensor::from_slice(&t.iter().map(|&v| v as i64).collect::<Vec<_>>())
            .to_device(self.device);
        // The noise and the dropout masks come from libtorch's generator, seeded per step.
        let (noise, pred) = drdp_nn::seeded(seed as i64 & i64::MAX, || {
            let noise = Tensor::randn(x0.size(), (Kind::Float, self.device));
            let xt = self.sched.add_noise(&x0, &noise, &t);
            let pred = self.model.forward(&xt, &tt, &obs, &cmd, true);
            (noise, pred)
        });
        let target = match self.cfg.prediction {
            Prediction::Epsilon => noise,
            Prediction::Sample => x0,
        };
        let loss = (pred - target).square().mean(Kind::Float);
        let lr = cosine_with_warmup(
            self.step,
            self.cfg.warmup_steps,
            self.cfg.steps,
            self.cfg.learning_rate,
        );
        self.opt.zero_grad();
        loss.backward();
        self.opt.clip_grad_norm(self.cfg.grad_clip);
        self.opt.step(lr);
        self.ema.update(&self.vs);
        self.step += 1;
        loss.double_value(&[])
    }
}

/// Training-state files in a run folder (beside the inference checkpoint).
pub const STATE_FILE: &str = "train_state.safetensors";
pub const STATE_META: &str = "train_state.json";

#[derive(Serialize, Deserialize)]
struct StateMeta {
    train: TrainConfig,
    step: u64,
    ema_step: u64,
    adam_step: i64,
}

impl Trainer {
    /// Adds what `--resume` needs to continue bit for bit — weights, EMA, AdamW moments and
    /// the step — to `commit` (beside the inference checkpoint, so both are of one step).
    pub fn add_state(&self, commit: &mut drdp_run::atomic::Commit) -> Result<(), ResumeError> {
        let mut tensors: Vec<(String, Tensor)> = self
            .vs
            .variables()
            .into_iter()
            .map(|(n, t)| (format!("model.{n}"), t.detach()))
            .collect();
        tensors.extend(
            self.ema
                .shadow
                .iter()
                .map(|(n, t)| (format!("ema.{n}"), t.shallow_clone())),
        );
        tensors.extend(self.opt.moments());
        let mut tensors: Vec<(String, Tensor)> = tensors
            .into_iter()
            .map(|(n, t)| (n, t.to_device(Device::Cpu)))
            .collect();
        tensors.sort_by(|a, b| a.0.cmp(&b.0));
        commit.file_with(STATE_FILE, |tmp| {
            Tensor::write_safetensors(&tensors, tmp).map_err(|x| x.to_string())
        })?;
        let meta = StateMeta {
            train: self.cfg.clone(),
            step: self.step,
            ema_step: self.ema.step,
            adam_step: self.opt.step,
        };
        commit.bytes(
            STATE_META,
            serde_json::to_string_pretty(&meta)
                .expect("json")
                .as_bytes(),
        )?;
        Ok(())
    }

    /// Saves the training state into `dir` as one commit.
    pub fn save_state(&self, dir: &Path) -> Result<(), ResumeError> {
        let mut commit = drdp_run::atomic::Commit::new(dir)?;
        self.add_state(&mut commit)?;
        Ok(commit.finish()?)
    }

    /// Whether `dir` holds a saved training state.
    pub fn has_state(dir: &Path) -> bool {
        let _ = drdp_run::atomic::recover(dir);
        dir.join(STATE_META).exists() && dir.join(STATE_FILE).exists()
    }

    /// Restores a state saved by `save_state` into a trainer built with the same config and
    /// data. A different config is refused (the run would not be the one that was started).
    pub fn load_state(&mut self, dir: &Path) -> Result<(), ResumeError> {
        drdp_run::atomic::recover(dir)?;
        let mp = dir.join(STATE_META);
        let e = |p: &Path, m: String| ResumeError(format!("{}: {m}", p.display()));
        let text = std::fs::read_to_string(&mp).map_err(|x| e(&mp, x.to_string()))?;
        let meta: StateMeta = serde_json::from_str(&text)
            .map_err(|x| e(&mp, format!("malformed training state: {x}")))?;
        if meta.train != self.cfg {
            return Err(e(
                &mp,
                "was saved with a different training config; resume with the same --config and --seed, or use another --out".into(),
            ));
        }
        let sp = dir.join(STATE_FILE);
        let tensors = Tensor::read_safetensors(&sp)
            .map_err(|x| e(&sp, format!("unreadable training state: {x}")))?;
        let mut vars = self.vs.variables();
        let model = vars.iter_mut().map(|(n, v)| (format!("model.{n}"), v));
        let ema = self
            .ema
            .shadow
            .iter_mut()
            .map(|(n, s)| (format!("ema.{n}"), s));
        drdp_nn::weights::copy_named(&tensors, model.chain(ema), "different model sizes?")
            .map_err(|m| e(&sp, m))?;
        self.opt
            .load_moments(|k| {
                drdp_nn::weights::find(&tensors, k)
                    .ok()
                    .map(|t| t.shallow_clone())
            })
            .map_err(|m| e(&sp, m))?;
        self.opt.step = meta.adam_step;
        self.step = meta.step;
        self.ema.step = meta.ema_step;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn epochs_set_the_steps_from_the_dataset_size() {
        let mut c = TrainConfig {
            batch: 256,
            steps: 4000,
            ..TrainConfig::default()
        };
        assert_eq!(c.steps_for(1_000_000), 4000, "epochs 0: steps decides");
        c.epochs = 5.0;
        // 5 · 25 000 / 256 = 488.28… → 489; four times the data, four times the steps.
        assert_eq!(c.steps_for(25_000), 489);
        assert_eq!(c.steps_for(100_000), 1954);
        assert_eq!(c.steps_for(400_000), 7813);
        assert_eq!(c.steps_for(0), 1, "at least one step");
        c.epochs = -1.0;
        assert!(c.validate().unwrap_err().contains("`epochs`"));
        c.epochs = f64::NAN;
        assert!(c.validate().is_err());
    }

    #[test]
    fn validate_names_the_bad_key() {
        assert!(TrainConfig::default().validate().is_ok());
        let bad = TrainConfig {
            normalization_quantile: 0.7,
            ..TrainConfig::default()
        };
        assert!(bad
            .validate()
            .unwrap_err()
            .contains("normalization_quantile"));
        let mut bad = TrainConfig::default();
        bad.model.heads = 3; // 256 is not a multiple of 3
        assert!(bad.validate().unwrap_err().contains("model.d_model"));
        let mut bad = TrainConfig::default();
        bad.model.heads = 0;
        assert!(bad.validate().unwrap_err().contains("model.heads"));
        // Old checkpoints' config.json (without the new keys) still parse.
        let old = r#"{"model":{},"diffusion_steps":50}"#;
        let c: TrainConfig = serde_json::from_str(old).expect("defaults fill the new keys");
        assert_eq!(c.prediction, Prediction::Epsilon);
        assert_eq!(c.ddim_spacing, Spacing::Leading);
        assert!(!c.bf16_matmul);
    }
}
