//! Reference samples: random inputs for an exported graph and the outputs drdp's own code
//! computes for them (the expert's `ExpertPolicy::act_stacked`, `Denoiser::forward`, one DDIM step).
//! The parity tests and `bench/onnx_parity.py` run the graph on the same inputs and compare.
use crate::ExportError;
use drdp_diffusion::policy::{ddim_sample, Sampler};
use drdp_diffusion::schedule::{Prediction, Schedule, Spacing};
use drdp_sim::{ACTION_DIM, OBS_DIM};
use serde::{Deserialize, Serialize};
use std::path::Path;
use tch::{Device, Kind, Tensor};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Values {
    F32(Vec<f32>),
    I64(Vec<i64>),
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Named {
    pub name: String,
    pub shape: Vec<usize>,
    pub values: Values,
}

impl Named {
    fn f32(name: &str, shape: &[usize], v: Vec<f32>) -> Named {
        Named {
            name: name.into(),
            shape: shape.to_vec(),
            values: Values::F32(v),
        }
    }
    pub fn as_f32(&self) -> &[f32] {
        match &self.values {
            Values::F32(v) => v,
            Values::I64(_) => panic!("`{}` holds integers", self.name),
        }
    }
}

/// Inputs in the graph's input order, and drdp's outputs for them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    pub inputs: Vec<Named>,
    pub outputs: Vec<Named>,
}

fn randn(shape: &[usize], scale: f64) -> Vec<f32> {
    let n: usize = shape.iter().product();
    Vec::<f32>::try_from(&(Tensor::randn([n as i64], (Kind::Float, Device::Cpu)) * scale))
        .expect("float")
}

fn to_vec(t: &Tensor) -> Vec<f32> {
    Vec::<f32>::try_from(&t.flatten(0, -1).to_kind(Kind::Float)).expect("float")
}

/// `batch` random observations (std 2, some beyond the normalizer's clip) and the expert's
/// actions for them.
pub fn expert(dir: &Path, batch: usize, seed: i64) -> Result<Sample, ExportError> {
    let mut policy =
        drdp_rl::policy::ExpertPolicy::load(dir).map_err(|e| ExportError::msg(e.to_string()))?;
    let frames = policy.meta.obs_history;
    let obs = drdp_nn::rng::seeded(seed, || randn(&[batch, frames * OBS_DIM], 2.0));
    let clock_dim = policy.meta.clock_dim();
    // Any point of the unit circle is a phase.
    let clock: Vec<f32> = (0..batch)
        .flat_map(|b| {
            let a = b as f64 * 2.399963; // the golden angle: distinct, spread phases
            [a.sin() as f32, a.cos() as f32]
        })
        .take(batch * clock_dim)
        .collect();
    let mut act = vec![0.0f32; batch * ACTION_DIM];
    let mut shape = vec![batch];
    shape.extend(
        crate::expert::input_shape(&policy.meta)
            .iter()
            .map(|&d| d as usize),
    );
    // On stacked rows, so a history's frames are distinct (a fresh `act` would repeat one
    // observation k times); with one frame this is `act`.
    let rows = drdp_rl::history::append_clock(obs.clone(), frames * OBS_DIM, &clock);
    policy.act_stacked(&rows, &mut act);
    let mut inputs = vec![Named::f32(crate::expert::INPUT, &shape, obs)];
    if clock_dim > 0 {
        inputs.push(Named::f32(
            crate::expert::CLOCK_INPUT,
            &[batch, clock_dim],
            clock,
        ));
    }
    Ok(Sample {
        inputs,
        outputs: vec![Named::f32(crate::expert::OUTPUT, &[batch, ACTION_DIM], act)],
    })
}

/// The denoiser's sample (random noisy chunk, steps, normalized history and command → its
/// prediction) and, for an x₀-model, the one-step policy's (raw history, command, noise →
/// one trailing DDIM step, de-normalized).
pub fn dp(dir: &Path, batch: usize, seed: i64) -> Result<(Sample, Option<Sample>), ExportError> {
    let policy = drdp_diffusion::policy::DpPolicy::load(dir, 1, 1, 0)
        .map_err(|e| ExportError::msg(e.to_string()))?;
    let (meta, model) = (&policy.meta, policy.module());
    let c = &meta.train.model;
    let (h, a, n_obs, cd) = (
        c.horizon as usize,
        c.act_dim as usize,
        c.n_obs as usize,
        c.cmd_dim as usize,
    );
    let b = batch;
    let shape = |s: &[usize]| s.iter().map(|&d| d as i64).collect::<Vec<i64>>();
    let (noisy, obs, cmd, raw_obs, raw_cmd) = drdp_nn::rng::seeded(seed, || {
        (
            randn(&[b, h, a], 1.0),
            randn(&[b, n_obs, OBS_DIM], 1.0),
            randn(&[b, cd], 1.0),
            randn(&[b, n_obs, OBS_DIM], 1.5),
            randn(&[b, cd], 0.7),
        )
    });
    let steps = meta.train.diffusion_steps as i64;
    let t: Vec<i64> = (0..b as i64).map(|i| (i * 7 + 3) % steps).collect();
    let tensor = |v: &[f32], s: &[usize]| Tensor::from_slice(v).view(shape(s).as_slice());
    let pred = tch::no_grad(|| {
        model.forward(
            &tensor(&noisy, &[b, h, a]),
            &Tensor::from_slice(&t),
            &tensor(&obs, &[b, n_obs, OBS_DIM]),
            &tensor(&cmd, &[b, cd]),
            false,
        )
    });
    let denoiser = Sample {
        inputs: vec![
            Named::f32(crate::denoiser::NOISY, &[b, h, a], noisy.clone()),
            Named {
                name: crate::denoiser::TIMESTEP.into(),
                shape: vec![b],
                values: Values::I64(t),
            },
            Named::f32(crate::denoiser::OBS, &[b, n_obs, OBS_DIM], obs),
            Named::f32(crate::denoiser::CMD, &[b, cd], cmd),
        ],
        outputs: vec![Named::f32(
            crate::denoiser::PREDICTION,
            &[b, h, a],
            to_vec(&pred),
        )],
    };
    if meta.train.prediction != Prediction::Sample {
        return Ok((denoiser, None));
    }
    let (mut on, mut cn) = (raw_obs.clone(), raw_cmd.clone());
    meta.normalizers.obs.normalize(&mut on);
    meta.normalizers.command.normalize(&mut cn);
    let sched = Schedule::new(meta.train.beta_schedule, meta.train.diffusion_steps);
    let sampler = Sampler {
        ddim_steps: 1,
        clip: meta.train.clip_sample,
        prediction: Prediction::Sample,
        spacing: Spacing::Trailing,
    };
    let x = ddim_sample(
        model,
        &sched,
        tensor(&noisy, &[b, h, a]),
        &tensor(&on, &[b, n_obs, OBS_DIM]),
        &tensor(&cn, &[b, cd]),
        &sampler,
    );
    let mut chunk = to_vec(&x);
    meta.normalizers.action.denormalize(&mut chunk);
    let one_step = Sample {
        inputs: vec![
            Named::f32(crate::denoiser::OBS, &[b, n_obs, OBS_DIM], raw_obs),
            Named::f32(crate::denoiser::CMD, &[b, cd], raw_cmd),
            Named::f32(crate::denoiser::NOISE, &[b, h, a], noisy),
        ],
        outputs: vec![Named::f32(crate::denoiser::ACTION_CHUNK, &[b, h, a], chunk)],
    };
    Ok((denoiser, Some(one_step)))
}
