//! The expert's actor as ONNX: raw 63-value observation → observation normalizer (folded in:
//! (o − mean) / (std + 0.01), clipped) → ELU MLP → 19 actions, the deterministic mean the
//! expert acts with (`drdp_rl::policy::ExpertPolicy`). An actor trained on an observation
//! history (`ppo.obs_history` = k > 1) takes `[batch, k, 63]`, oldest frame first; the
//! caller keeps the history (at an episode start, the first observation repeated k times).
//! An actor trained with a gait clock takes a second input, `gait_clock` = (sin 2πφ, cos 2πφ)
//! with φ = (steps since the episode began · dt / period) mod 1, or for a speed-driven clock
//! the phase integrated from the commanded speed (the sidecar's usage says which, with the
//! numbers).
use crate::onnx::{Attr, Dim, Elem, Graph};
use crate::params::Params;
use crate::ExportError;
use drdp_rl::policy::PolicyMeta;
use drdp_sim::{ACTION_DIM, OBS_DIM};
use tract_onnx::pb::ModelProto;

pub const INPUT: &str = "observation";
pub const OUTPUT: &str = "action";
/// The second input of an actor trained with a gait clock.
pub const CLOCK_INPUT: &str = "gait_clock";

/// The normalizer's ε, as in `drdp_rl::normalizer::Normalizer::apply`.
pub const NORMALIZER_EPS: f64 = 1e-2;

/// The input's shape without the batch dimension (the graph's, the sidecar's and the
/// reference sample's): `[63]`, or `[k, 63]` for a k-frame history.
pub fn input_shape(meta: &PolicyMeta) -> Vec<i64> {
    if meta.obs_history == 1 {
        vec![OBS_DIM as i64]
    } else {
        vec![meta.obs_history as i64, OBS_DIM as i64]
    }
}

pub fn graph(params: &Params, meta: &PolicyMeta) -> Result<ModelProto, ExportError> {
    let mut g = Graph::new("drdp_expert_actor");
    let obs = g.input(
        INPUT,
        Elem::F32,
        &std::iter::once(Dim::Batch)
            .chain(input_shape(meta).into_iter().map(Dim::Fixed))
            .collect::<Vec<_>>(),
        if meta.obs_history == 1 {
            "raw policy observation (layout in the sidecar JSON)"
        } else {
            "the last obs_history raw policy observations, oldest first (layout in the sidecar JSON)"
        },
    );
    let n = &meta.obs_normalizer;
    let mean: Vec<f32> = n.mean.iter().map(|&m| m as f32).collect();
    let inv: Vec<f32> = n
        .var
        .iter()
        .map(|&v| (1.0 / (v.sqrt() + NORMALIZER_EPS)) as f32)
        .collect();
    let d = OBS_DIM as i64;
    let mean = g.constant_f32("obs_normalizer.mean", &[d], &mean);
    let inv = g.constant_f32("obs_normalizer.inv_std", &[d], &inv);
    let lo = g.scalar_f32(-n.clip as f32);
    let hi = g.scalar_f32(n.clip as f32);
    let x = g.op("Sub", &[&obs, &mean], vec![]);
    let x = g.mul(&x, &inv);
    let mut x = g.op("Clip", &[&x, &lo, &hi], vec![]);
    if meta.obs_history > 1 {
        x = g.op("Flatten", &[&x], vec![("axis", Attr::Int(1))]);
    }
    if meta.gait_clock.is_some() {
        let clock = g.input(
            CLOCK_INPUT,
            Elem::F32,
            &[Dim::Batch, Dim::Fixed(meta.clock_dim() as i64)],
            "(sin 2πφ, cos 2πφ) of the gait phase φ = (steps since the episode began · dt / period) mod 1",
        );
        x = g.op("Concat", &[&x, &clock], vec![("axis", Attr::Int(1))]);
    }
    // `actor.{0,2,4,…}` are the Linear layers of the PyTorch-numbered Sequential.
    let mut fan_in = meta.actor_input_dim() as i64;
    let mut widths = meta.hidden.clone();
    widths.push(ACTION_DIM as i64);
    for (k, &w) in widths.iter().enumerate() {
        let prefix = format!("actor.{}", 2 * k);
        let wt = params.get(&format!("{prefix}.weight"), &[w, fan_in])?;
        let b = params.get(&format!("{prefix}.bias"), &[w])?;
        x = g.linear(&x, &prefix, wt, b);
        if k + 1 < widths.len() {
            x = g.op("Elu", &[&x], vec![("alpha", Attr::Float(1.0))]);
        }
        fan_in = w;
    }
    g.output(
        &x,
        OUTPUT,
        Elem::F32,
        &[Dim::Batch, Dim::Fixed(ACTION_DIM as i64)],
        "action a (q_des = q_default + action_scale · clip(a, ±action_clip))",
    );
    Ok(g.finish(
        "drdp expert actor (AMP/PPO, Unitree H1): observation → deterministic action; \
         the observation normalizer is part of the graph",
    ))
}
