//! The trained actor as a `BatchPolicy`: normalizes observations with the saved statistics
//! and returns the deterministic mean action (the expert "acts deterministically"). An actor
//! trained on an observation history (`ppo.obs_history` > 1) keeps one per env here, reset
//! by `reset_env` at each episode start, as in training; an actor trained with a gait clock
//! (`env.rewards.gait_clock_period_s`) counts each env's steps since its episode start here
//! (a speed-driven clock integrates the commanded speed its observations show) and sees the
//! clock after its observations.
use crate::checkpoint::{
    err, read_json, write_json, write_tensors, CheckpointError, NormalizerState,
};
use crate::history::{extend_with_clock, ObsHistory};
use crate::networks::{mlp, Activation};
use crate::normalizer::Normalizer;
use drdp_sim::{BatchPolicy, SimConfig, ACTION_DIM, OBS_DIM};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use tch::nn::{self, Module};
use tch::{Device, Kind, Tensor};

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PolicyMeta {
    pub obs_dim: usize,
    pub act_dim: usize,
    pub hidden: Vec<i64>,
    pub obs_normalizer: NormalizerState,
    pub iteration: usize,
    pub env_steps: u64,
    /// Observation frames the actor takes, oldest first (its input is `obs_history · obs_dim`
    /// wide); 1 in policies written before the key existed.
    #[serde(
        default = "crate::history::one_frame",
        skip_serializing_if = "crate::history::is_one_frame"
    )]
    pub obs_history: usize,
    /// The gait clock the actor takes after its observations (absent: none), with the input
    /// scale it was trained under when it was saved (a stage can fade the clock).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gait_clock: Option<drdp_sim::GaitClock>,
}

impl PolicyMeta {
    /// Width of the actor's input row: the stacked observations, then the clock.
    pub fn actor_input_dim(&self) -> usize {
        self.obs_input_dim() + self.clock_dim()
    }

    /// The stacked observations' part of the input row.
    pub fn obs_input_dim(&self) -> usize {
        self.obs_history * self.obs_dim
    }

    /// The clock's part of the input row (0 without a clock).
    pub fn clock_dim(&self) -> usize {
        self.gait_clock
            .map_or(0, |_| drdp_sim::gait_clock::CLOCK_DIM)
    }
}

/// The policy folder of `dir` (a run folder holding `policy/`, or the policy folder itself)
/// and its `policy.json`, checked to fit the H1 task (63 observations → 19 actions).
pub fn read_policy_meta(dir: &Path) -> Result<(PathBuf, PolicyMeta), CheckpointError> {
    crate::checkpoint::recover_dir(&dir.join("policy"))?;
    let dir = if dir.join("policy").join("policy.json").exists() {
        dir.join("policy")
    } else {
        dir.to_path_buf()
    };
    let meta: PolicyMeta = read_json(&dir.join("policy.json"))?;
    if meta.obs_dim != OBS_DIM || meta.act_dim != ACTION_DIM {
        return Err(err(
            &dir.join("policy.json"),
            format!(
                "policy is {}→{}, the H1 task needs {OBS_DIM}→{ACTION_DIM}",
                meta.obs_dim, meta.act_dim
            ),
        ));
    }
    if let Err(m) = crate::history::check_frames(meta.obs_history) {
        return Err(err(&dir.join("policy.json"), format!("obs_history {m}")));
    }
    Ok((dir, meta))
}

pub struct ExpertPolicy {
    vs: nn::VarStore,
    actor: crate::networks::Mlp,
    norm: Normalizer,
    pub meta: PolicyMeta,
    /// The env config the expert was trained with (action scale, default pose, gains).
    pub env: Option<SimConfig>,
    /// Per env, the frames the actor sees (sized by the first `act`).
    history: Option<ObsHistory>,
    /// Per env, the control steps since its episode began and the gait clock's phase (a
    /// speed-driven clock integrates the commands its observations showed).
    steps: Vec<(u32, f64)>,
    buf: Vec<f32>,
}

impl ExpertPolicy {
    /// Writes `dir` (policy.safetensors, policy.json, env.toml) from actor tensors.
    pub fn export(
        dir: &Path,
        actor: Vec<(String, Tensor)>,
        meta: &PolicyMeta,
        env: &SimConfig,
    ) -> Result<(), CheckpointError> {
        drdp_run::atomic::commit_dir(dir, |tmp| {
            write_tensors(&tmp.join("policy.safetensors"), &actor)?;
            write_json(&tmp.join("policy.json"), meta)?;
            std::fs::write(tmp.join("env.toml"), env.to_toml()).map_err(|e| err(tmp, e))
        })
    }

    pub fn load(dir: &Path) -> Result<ExpertPolicy, CheckpointError> {
        let (dir, meta) = read_policy_meta(dir)?;
        let mut vs = nn::VarStore::new(Device::Cpu);
        let actor = drdp_nn::rng::building_to_load(|| {
            mlp(
                vs.root() / "actor",
                meta.actor_input_dim() as i64,
                &meta.hidden,
                meta.act_dim as i64,
                Activation::Elu,
            )
        });
        let wf = dir.join("policy.safetensors");
        drdp_nn::weights::load_into(&vs, &wf).map_err(|m| err(&wf, m))?;
        vs.freeze();
        // The training env (its control block is what the expert runs on everywhere): a
        // policy folder without one predates env.toml; a malformed one is an error, not a
        // silent fall-back to other gains.
        let ef = dir.join("env.toml");
        let env = match std::fs::read_to_string(&ef) {
            Ok(t) => Some(SimConfig::from_toml_str(&t, &ef).map_err(|e| err(&ef, e))?),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
            Err(e) => return Err(err(&ef, format!("cannot read: {e}"))),
        };
        let norm = Normalizer::from(&meta.obs_normalizer);
        Ok(ExpertPolicy {
            vs,
            actor,
            norm,
            meta,
            env,
            history: None,
            steps: Vec::new(),
            buf: Vec::new(),
        })
    }

    /// Mean actions for raw actor inputs: rows of `meta.obs_history` observations, oldest
    /// first, then the gait clock when the actor has one (what `act` builds from its history
    /// and step counts; the ONNX graph's input).
    pub fn act_stacked(&mut self, stacked: &[f32], actions: &mut [f32]) {
        self.buf.clear();
        self.buf.extend_from_slice(stacked);
        self.act_on_buf(actions);
    }

    /// Mean actions for the raw actor inputs in `buf`, normalized there in place.
    fn act_on_buf(&mut self, actions: &mut [f32]) {
        let width = self.meta.actor_input_dim();
        self.norm
            .apply_leading(&mut self.buf, width, self.meta.obs_input_dim());
        let b = self.buf.len() / width;
        let out = tch::no_grad(|| {
            self.actor
                .forward(&Tensor::from_slice(&self.buf).view([b as i64, width as i64]))
        });
        let v = Vec::<f32>::try_from(&out.flatten(0, -1).to_kind(Kind::Float)).expect("float");
        actions.copy_from_slice(&v);
    }

    pub fn num_parameters(&self) -> i64 {
        self.vs.variables().values().map(|t| t.numel() as i64).sum()
    }
}

impl BatchPolicy for ExpertPolicy {
    fn act(&mut self, obs: &[f32], _privileged: &[f32], actions: &mut [f32]) {
        let b = obs.len() / OBS_DIM;
        if self.steps.len() != b {
            // Another batch size starts every env afresh.
            self.steps = vec![(0, 0.0); b];
        }
        let clock: Vec<f32> = match self.meta.gait_clock {
            Some(c) => {
                let cmd = drdp_sim::ObsLayout::COMMAND.start;
                let mut clock = Vec::with_capacity(b * drdp_sim::gait_clock::CLOCK_DIM);
                // This step's clock, then the phase the next step will show.
                for ((k, phase), o) in self.steps.iter_mut().zip(obs.chunks(OBS_DIM)) {
                    let xy = [o[cmd], o[cmd + 1]];
                    clock.extend(c.features(*phase, xy));
                    *phase = c.next_phase(*phase, *k, xy);
                    *k += 1;
                }
                clock
            }
            None => Vec::new(),
        };
        self.buf.clear();
        if self.meta.obs_history == 1 {
            extend_with_clock(&mut self.buf, obs, OBS_DIM, &clock);
        } else {
            let frames = self.meta.obs_history;
            let h = self
                .history
                .get_or_insert_with(|| ObsHistory::new(b, frames, OBS_DIM));
            if h.envs() != b {
                *h = ObsHistory::new(b, frames, OBS_DIM);
            }
            h.push(obs);
            extend_with_clock(&mut self.buf, h.stacked(), h.width(), &clock);
        }
        self.act_on_buf(actions);
    }
    fn reset_env(&mut self, env: usize) {
        if let Some(h) = self.history.as_mut().filter(|h| env < h.envs()) {
            h.reset(env);
        }
        if let Some(k) = self.steps.get_mut(env) {
            *k = (0, 0.0);
        }
    }
    fn name(&self) -> String {
        format!("expert@{}", self.meta.iteration)
    }
    fn control(&self) -> Option<drdp_sim::config::ControlConfig> {
        self.env.as_ref().map(|e| e.control.clone())
    }
}
