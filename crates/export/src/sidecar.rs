//! The JSON beside each exported graph: everything a robot-side program needs to run it
//! without drdp — the graph's inputs and outputs, the observation layout, the action → PD
//! target law and gains, the control rate, the normalization, and for the diffusion policy
//! the noise schedule, the DDIM timesteps, horizon and execution steps.
use drdp_diffusion::policy::CheckpointMeta;
use drdp_diffusion::schedule::{Prediction, Schedule};
use drdp_rl::policy::PolicyMeta;
use drdp_sim::{SimConfig, ACTION_DIM, JOINT_NAMES, OBS_DIM};
use serde::Serialize;
use std::path::Path;

pub const FORMAT: &str = "drdp-onnx-sidecar/1";

#[derive(Debug, Clone, Serialize)]
pub struct Sidecar {
    pub format: &'static str,
    /// The graph file this describes (its file name).
    pub graph: String,
    /// "expert-actor", "dp-denoiser" or "dp-one-step".
    pub kind: &'static str,
    pub opset: i64,
    pub inputs: Vec<Io>,
    pub outputs: Vec<Io>,
    pub observation: Observation,
    pub action: Action,
    pub control: Control,
    pub normalization: serde_json::Value,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub diffusion: Option<Diffusion>,
    /// How to run it, in words.
    pub usage: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct Io {
    pub name: &'static str,
    pub dtype: &'static str,
    /// `"batch"` for the batch dimension.
    pub shape: Vec<serde_json::Value>,
}

fn io(name: &'static str, dtype: &'static str, dims: &[i64]) -> Io {
    let mut shape = vec![serde_json::Value::from(crate::onnx::BATCH)];
    shape.extend(dims.iter().map(|&d| serde_json::Value::from(d)));
    Io { name, dtype, shape }
}

#[derive(Debug, Clone, Serialize)]
pub struct Segment {
    pub name: &'static str,
    pub start: usize,
    pub len: usize,
    /// Multiplies the physical quantity (1: observations are unscaled).
    pub scale: f64,
    pub meaning: &'static str,
}

#[derive(Debug, Clone, Serialize)]
pub struct Observation {
    pub dim: usize,
    pub layout: Vec<Segment>,
    pub joint_order: Vec<&'static str>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Action {
    pub dim: usize,
    /// q_des = default_joint_pos_rad + scale · clip(a, ±clip).
    pub scale: f64,
    pub clip: f64,
    pub default_joint_pos_rad: Vec<f64>,
    pub law: &'static str,
}

#[derive(Debug, Clone, Serialize)]
pub struct Control {
    pub policy_rate_hz: f64,
    pub physics_dt_s: f64,
    pub decimation: u32,
    pub kp: Vec<f64>,
    pub kd: Vec<f64>,
    pub pd_law: &'static str,
}

#[derive(Debug, Clone, Serialize)]
pub struct Diffusion {
    pub train_steps: usize,
    pub beta_schedule: String,
    pub betas: Vec<f64>,
    pub alphas_cumprod: Vec<f64>,
    /// "epsilon" or "sample" (x₀).
    pub prediction: String,
    /// x̂₀ is clipped to [−1, 1] at every step.
    pub clip_sample: bool,
    pub ddim_spacing: String,
    pub ddim_eta: f64,
    /// The timesteps a DDIM run visits, noisiest first.
    pub ddim_timesteps: Vec<usize>,
    pub horizon: i64,
    pub n_obs: i64,
    /// Actions executed from each plan before replanning.
    pub n_action: usize,
}

fn observation() -> Observation {
    let seg = |name, start, len, meaning| Segment {
        name,
        start,
        len,
        scale: 1.0,
        meaning,
    };
    let n = ACTION_DIM;
    let layout = vec![
        seg(
            "projected_gravity",
            0,
            3,
            "gravity direction (0, 0, −1) in the base frame",
        ),
        seg(
            "joint_pos_rel",
            3,
            n,
            "q − default_joint_pos_rad (rad), joint_order",
        ),
        seg("joint_vel", 3 + n, n, "q̇ (rad/s), joint_order"),
        seg(
            "command",
            3 + 2 * n,
            3,
            "velocity command: vx, vy (m/s, base frame), yaw rate (rad/s)",
        ),
        seg(
            "last_action",
            6 + 2 * n,
            n,
            "the previous action, after clipping",
        ),
    ];
    debug_assert_eq!(6 + 3 * n, OBS_DIM);
    Observation {
        dim: OBS_DIM,
        layout,
        joint_order: JOINT_NAMES.to_vec(),
    }
}

fn action(env: &SimConfig) -> Action {
    Action {
        dim: ACTION_DIM,
        scale: env.control.action_scale,
        clip: env.control.action_clip,
        default_joint_pos_rad: env.control.default_joint_pos_rad.to_vec(),
        law: "q_des = default_joint_pos_rad + scale * clip(action, -clip, clip)",
    }
}

fn control(env: &SimConfig) -> Control {
    let (kp, kd) = env.control.gains.per_joint();
    Control {
        policy_rate_hz: 1.0 / env.control.policy_dt_s(),
        physics_dt_s: env.control.physics_dt_s,
        decimation: env.control.decimation,
        kp: kp.to_vec(),
        kd: kd.to_vec(),
        pd_law: "tau = kp * (q_des - q) - kd * qdot, at every physics step, clamped to the \
                 H1 model's actuator limits",
    }
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .and_then(|s| s.to_str())
        .unwrap_or_default()
        .to_string()
}

pub fn expert(meta: &PolicyMeta, env: &SimConfig, out: &Path) -> Sidecar {
    let n = &meta.obs_normalizer;
    Sidecar {
        format: FORMAT,
        graph: file_name(out),
        kind: "expert-actor",
        opset: crate::onnx::OPSET,
        inputs: std::iter::once(io(
            crate::expert::INPUT,
            "float32",
            &crate::expert::input_shape(meta),
        ))
        .chain(meta.gait_clock.map(|_| {
            io(
                crate::expert::CLOCK_INPUT,
                "float32",
                &[meta.clock_dim() as i64],
            )
        }))
        .collect(),
        outputs: vec![io(crate::expert::OUTPUT, "float32", &[ACTION_DIM as i64])],
        observation: observation(),
        action: action(env),
        control: control(env),
        normalization: serde_json::json!({
            "in_graph": true,
            "observation": {
                "law": "clip((o - mean) / (sqrt(var) + eps), -clip, clip)",
                "mean": n.mean, "var": n.var, "eps": crate::expert::NORMALIZER_EPS, "clip": n.clip,
            },
        }),
        diffusion: None,
        usage: format!(
            "every {:.0} ms: build the raw observation (layout), {}{}run the graph, send the \
             action through the action law to the PD loop",
            env.control.policy_dt_s() * 1e3,
            match meta.obs_history {
                1 => String::new(),
                k => format!(
                    "stack it after the {} before it (oldest first; at an episode start, the \
                     first observation repeated {k} times), ",
                    k - 1
                ),
            },
            match meta.gait_clock {
                None => String::new(),
                Some(c) if c.is_fixed() => format!(
                    "feed gait_clock = {} with φ = (k · {} / {}) mod 1 after k \
                     steps of the episode (0 at its first), ",
                    clock_law(&c),
                    c.dt_s,
                    c.period_s
                ),
                Some(c) => format!(
                    "feed gait_clock = {} with φ = 0 at the episode's first \
                     step and, after each step, φ ← (φ + {} · (1 / {} + {} · hypot(vx, vy))) \
                     mod 1 with (vx, vy) the command of the observation that step acted on, ",
                    clock_law(&c),
                    c.dt_s,
                    c.period_s,
                    c.hz_per_mps
                ),
            }
        ),
    }
}

/// Which of the two diffusion-policy graphs a sidecar describes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DpGraph {
    Denoiser,
    OneStep,
}

/// What the clock input is: scaled by `input_scale` (a run that faded its clock), and (0, 0)
/// above `max_speed_mps` (a clock for slow commands only).
fn clock_law(c: &drdp_sim::GaitClock) -> String {
    let law = if c.input_scale == 1.0 {
        "(sin 2πφ, cos 2πφ)".into()
    } else {
        format!("{} · (sin 2πφ, cos 2πφ)", c.input_scale)
    };
    match c.max_speed_mps {
        None => law,
        Some(max) => format!(
            "{law} while the observation's commanded hypot(vx, vy) ≤ {max} m/s, else (0, 0)"
        ),
    }
}

fn spelled<T: Serialize>(v: &T) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|j| j.as_str().map(str::to_string))
        .unwrap_or_default()
}

pub fn dp(
    meta: &CheckpointMeta,
    env: &SimConfig,
    ddim_steps: usize,
    n_action: usize,
    out: &Path,
    which: DpGraph,
) -> Sidecar {
    let m = &meta.train.model;
    let t = &meta.train;
    let sched = Schedule::new(t.beta_schedule, t.diffusion_steps);
    let spacing = match which {
        DpGraph::Denoiser => t.ddim_spacing,
        DpGraph::OneStep => drdp_diffusion::schedule::Spacing::Trailing,
    };
    let chunk = [m.horizon, m.act_dim];
    let (inputs, outputs, kind, usage, in_graph) = match which {
        DpGraph::Denoiser => (
            vec![
                io(crate::denoiser::NOISY, "float32", &chunk),
                io(crate::denoiser::TIMESTEP, "int64", &[]),
                io(crate::denoiser::OBS, "float32", &[m.n_obs, m.obs_dim]),
                io(crate::denoiser::CMD, "float32", &[m.cmd_dim]),
            ],
            vec![io(crate::denoiser::PREDICTION, "float32", &chunk)],
            "dp-denoiser",
            "normalize the last n_obs observations (a new episode repeats its first) and the \
             command (observation.command of the latest) with normalization.observation / \
             .command; x = N(0, I); for each DDIM timestep: predict, x̂₀ (clipped to [−1, 1] \
             if clip_sample), deterministic DDIM step (η = 0) to the next timestep; \
             de-normalize x̂₀ with normalization.action; execute the first n_action actions, \
             then plan again",
            false,
        ),
        DpGraph::OneStep => (
            vec![
                io(crate::denoiser::OBS, "float32", &[m.n_obs, m.obs_dim]),
                io(crate::denoiser::CMD, "float32", &[m.cmd_dim]),
                io(crate::denoiser::NOISE, "float32", &chunk),
            ],
            vec![io(crate::denoiser::ACTION_CHUNK, "float32", &chunk)],
            "dp-one-step",
            "raw last n_obs observations (a new episode repeats its first), the latest \
             command, standard normal noise → the action chunk; execute the first n_action \
             actions, then plan again",
            true,
        ),
    };
    let lim = |mm: &drdp_diffusion::normalize::MinMax| serde_json::json!({ "min": mm.min, "max": mm.max });
    let nz = &meta.normalizers;
    Sidecar {
        format: FORMAT,
        graph: file_name(out),
        kind,
        opset: crate::onnx::OPSET,
        inputs,
        outputs,
        observation: observation(),
        action: action(env),
        control: control(env),
        normalization: serde_json::json!({
            "in_graph": in_graph,
            "law": "normalize: 2 (x - min) / (max - min) - 1; de-normalize: (x + 1) / 2 \
                    (max - min) + min; a dimension with max - min <= 1e-6 normalizes to 0 and \
                    de-normalizes to min",
            "observation": lim(&nz.obs),
            "command": lim(&nz.command),
            "action": lim(&nz.action),
        }),
        diffusion: Some(Diffusion {
            train_steps: t.diffusion_steps,
            beta_schedule: spelled(&t.beta_schedule),
            betas: sched.betas.clone(),
            alphas_cumprod: sched.alphas_cumprod.clone(),
            prediction: match t.prediction {
                Prediction::Epsilon => "epsilon".into(),
                Prediction::Sample => "sample".into(),
            },
            clip_sample: t.clip_sample,
            ddim_spacing: spelled(&spacing),
            ddim_eta: 0.0,
            ddim_timesteps: sched.ddim_timesteps_spaced(ddim_steps, spacing),
            horizon: m.horizon,
            n_obs: m.n_obs,
            n_action,
        }),
        usage: usage.into(),
    }
}
