//! Training the denoiser on windows of demonstration datasets: min–max normalization,
//! AdamW (lr 1e−4, wd 1e−3, betas 0.9/0.95), cosine schedule with warm-up, gradient clipping,
//! EMA of the weights (SPEC §6). Checkpoints and the CLI runner build on this.
use crate::ema::Ema;
use crate::lr::cosine_with_warmup;
use crate::model::{Denoiser, ModelConfig};
use crate::normalize::MinMax;
use crate::schedule::{BetaSchedule, Schedule};
use drdp_data::reader::{Dataset, WindowSampler};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tch::nn::{self, OptimizerConfig};
use tch::{Device, Kind, Tensor};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    pub model: ModelConfig,
    /// Diffusion steps of the training schedule (DiffuseLoco 10, Chi et al. 100).
    pub diffusion_steps: usize,
    pub beta_schedule: BetaSchedule,
    pub clip_sample: bool,
    pub batch: i64,
    /// Gradient steps.
    pub steps: u64,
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
            batch: 256,
            steps: 20_000,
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
    pub opt: nn::Optimizer,
    pub ema: Ema,
    pub sched: Schedule,
    pub norms: Normalizers,
    obs: Vec<f32>,
    act: Vec<f32>,
    cmd: Vec<f32>,
    sampler: WindowSampler,
    rng: ChaCha8Rng,
    pub step: u64,
}

impl Trainer {
    /// Normalizes the dataset's observation, action and command columns once, up front.
    pub fn new(cfg: TrainConfig, data: &Dataset) -> Result<Trainer, tch::TchError> {
        tch::manual_seed(cfg.seed as i64);
        let vs = nn::VarStore::new(Device::Cpu);
        let model = Denoiser::new(&vs.root(), &cfg.model);
        let opt = nn::AdamW {
            beta1: cfg.beta1,
            beta2: cfg.beta2,
            wd: cfg.weight_decay,
            ..Default::default()
        }
        .build(&vs, cfg.learning_rate)?;
        let ema = Ema::new(&vs, cfg.ema_power, cfg.ema_max_decay);
        let (od, ad) = (cfg.model.obs_dim as usize, cfg.model.act_dim as usize);
        let mut obs = data.column("observation.state").to_vec();
        let mut act = data.column("action").to_vec();
        let mut cmd = data.column("observation.command").to_vec();
        let norms = Normalizers {
            obs: MinMax::fit(&obs, od),
            action: MinMax::fit(&act, ad),
            command: MinMax::fit(&cmd, 3),
        };
        norms.obs.normalize(&mut obs);
        norms.action.normalize(&mut act);
        norms.command.normalize(&mut cmd);
        let sampler =
            WindowSampler::new(data, cfg.model.n_obs as usize, cfg.model.horizon as usize);
        Ok(Trainer {
            sched: Schedule::new(cfg.beta_schedule, cfg.diffusion_steps),
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            cfg,
            vs,
            model,
            opt,
            ema,
            norms,
            obs,
            act,
            cmd,
            sampler,
            step: 0,
        })
    }

    /// A batch of windows: (obs history, command at t, actions), normalized.
    fn batch(&mut self) -> (Tensor, Tensor, Tensor) {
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
            let i = self.rng.random_range(0..self.sampler.len());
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
        (
            Tensor::from_slice(&o).view([b as i64, m.n_obs, m.obs_dim]),
            Tensor::from_slice(&c).view([b as i64, 3]),
            Tensor::from_slice(&a).view([b as i64, m.horizon, m.act_dim]),
        )
    }

    /// One gradient step; returns the loss.
    pub fn train_step(&mut self) -> f64 {
        let (obs, cmd, x0) = self.batch();
        let b = self.cfg.batch as usize;
        let t: Vec<usize> = (0..b)
            .map(|_| self.rng.random_range(0..self.sched.train_steps()))
            .collect();
        let noise = Tensor::randn(x0.size(), (Kind::Float, Device::Cpu));
        let xt = self.sched.add_noise(&x0, &noise, &t);
        let tt = Tensor::from_slice(&t.iter().map(|&v| v as i64).collect::<Vec<_>>());
        let pred = self.model.forward(&xt, &tt, &obs, &cmd, true);
        let loss = (pred - noise).square().mean(Kind::Float);
        let lr = cosine_with_warmup(
            self.step,
            self.cfg.warmup_steps,
            self.cfg.steps,
            self.cfg.learning_rate,
        );
        self.opt.set_lr(lr);
        self.opt.zero_grad();
        loss.backward();
        if self.cfg.grad_clip > 0.0 {
            self.opt.clip_grad_norm(self.cfg.grad_clip);
        }
        self.opt.step();
        self.ema.update(&self.vs);
        self.step += 1;
        loss.double_value(&[])
    }
}
