//! The diffusion policy's denoiser as ONNX, node for node `drdp_diffusion::model::Denoiser`
//! (memory tokens, pre-norm decoder layers, linear head), and — for an x₀-model — the
//! one-step policy: raw observation history + command + noise → normalization → the
//! denoiser at the noisiest step → clip → de-normalized action chunk, which is what one
//! trailing DDIM step computes (`drdp_diffusion::policy::ddim_sample`).
use crate::onnx::{Attr, Dim, Elem, Graph};
use crate::params::Params;
use crate::ExportError;
use drdp_diffusion::model::ModelConfig;
use drdp_diffusion::normalize::MinMax;
use drdp_diffusion::policy::CheckpointMeta;
use drdp_diffusion::schedule::{Prediction, Schedule, Spacing};
use tch::{Kind, Tensor};
use tract_onnx::pb::ModelProto;

pub const NOISY: &str = "noisy_action";
pub const TIMESTEP: &str = "timestep";
pub const OBS: &str = "observation_history";
pub const CMD: &str = "command";
pub const PREDICTION: &str = "prediction";
pub const NOISE: &str = "noise";
pub const ACTION_CHUNK: &str = "action_chunk";

/// The denoiser graph: normalized inputs → the model's prediction (ε or x₀, per the sidecar).
pub fn graph(params: &Params, meta: &CheckpointMeta) -> Result<ModelProto, ExportError> {
    let c = &meta.train.model;
    let mut g = Graph::new("drdp_dp_denoiser");
    let noisy = g.input(
        NOISY,
        Elem::F32,
        &[Dim::Batch, Dim::Fixed(c.horizon), Dim::Fixed(c.act_dim)],
        "noisy normalized action chunk x_t",
    );
    let t = g.input(
        TIMESTEP,
        Elem::I64,
        &[Dim::Batch],
        "diffusion step t in [0, train_steps)",
    );
    let (obs, cmd) = history_and_command(&mut g, c, "normalized");
    let out = body(&mut g, params, c, &noisy, &t, &obs, &cmd)?;
    g.output(
        &out,
        PREDICTION,
        Elem::F32,
        &[Dim::Batch, Dim::Fixed(c.horizon), Dim::Fixed(c.act_dim)],
        "the model's prediction (sidecar `diffusion.prediction`: epsilon or sample)",
    );
    Ok(g.finish("drdp diffusion-policy denoiser (transformer decoder, SPEC §6)"))
}

/// The one-step policy of an x₀-model (`prediction = "sample"`); `None` for an ε-model,
/// which cannot sample in one step (x̂₀ divides by √ᾱ_T ≈ 0).
pub fn one_step_graph(
    params: &Params,
    meta: &CheckpointMeta,
) -> Result<Option<ModelProto>, ExportError> {
    if meta.train.prediction != Prediction::Sample {
        return Ok(None);
    }
    let t_start = one_step_timestep(meta);
    let c = &meta.train.model;
    let n = &meta.normalizers;
    let mut g = Graph::new("drdp_dp_one_step");
    let (obs, cmd) = history_and_command(&mut g, c, "raw");
    let noise = g.input(
        NOISE,
        Elem::F32,
        &[Dim::Batch, Dim::Fixed(c.horizon), Dim::Fixed(c.act_dim)],
        "standard normal noise",
    );
    let obs_n = affine(&mut g, &obs, "obs_normalizer", &normalize_affine(&n.obs));
    let cmd_n = affine(
        &mut g,
        &cmd,
        "command_normalizer",
        &normalize_affine(&n.command),
    );
    // t = t_start for every row: a constant expanded to the batch taken from `noise`.
    let shape = g.op("Shape", &[&noise], vec![]);
    let (s0, s1) = (
        g.constant_i64("batch_slice.start", &[1], &[0]),
        g.constant_i64("batch_slice.end", &[1], &[1]),
    );
    let batch = g.op("Slice", &[&shape, &s0, &s1], vec![]);
    let t0 = g.constant_i64("t_start", &[1], &[t_start as i64]);
    let t = g.op("Expand", &[&t0, &batch], vec![]);
    let mut x0 = body(&mut g, params, c, &noise, &t, &obs_n, &cmd_n)?;
    if meta.train.clip_sample {
        let (lo, hi) = (g.scalar_f32(-1.0), g.scalar_f32(1.0));
        x0 = g.op("Clip", &[&x0, &lo, &hi], vec![]);
    }
    let act = affine(
        &mut g,
        &x0,
        "action_denormalizer",
        &denormalize_affine(&n.action),
    );
    g.output(
        &act,
        ACTION_CHUNK,
        Elem::F32,
        &[Dim::Batch, Dim::Fixed(c.horizon), Dim::Fixed(c.act_dim)],
        "the action chunk in the expert's action units; execute the first n_action",
    );
    Ok(Some(g.finish(
        "drdp diffusion policy, one trailing DDIM step of an x0-model: raw observation \
         history + command + noise -> action chunk",
    )))
}

/// The conditioning inputs: the observation history (oldest first; a new episode repeats its
/// first observation) and the command (vx, vy, yaw rate: the latest observation's command
/// slice), `kind` "raw" or "normalized".
fn history_and_command(g: &mut Graph, c: &ModelConfig, kind: &str) -> (String, String) {
    let obs = g.input(
        OBS,
        Elem::F32,
        &[Dim::Batch, Dim::Fixed(c.n_obs), Dim::Fixed(c.obs_dim)],
        &format!("{kind} observation history, oldest first"),
    );
    let cmd = g.input(
        CMD,
        Elem::F32,
        &[Dim::Batch, Dim::Fixed(c.cmd_dim)],
        &format!("{kind} velocity command (vx, vy, yaw rate)"),
    );
    (obs, cmd)
}

/// The step one trailing DDIM step starts from: the noisiest, N − 1.
pub fn one_step_timestep(meta: &CheckpointMeta) -> usize {
    Schedule::new(meta.train.beta_schedule, meta.train.diffusion_steps)
        .ddim_timesteps_spaced(1, Spacing::Trailing)[0]
}

/// `MinMax::normalize` as x · a + b (constant dimensions: a = b = 0).
fn normalize_affine(m: &MinMax) -> (Vec<f32>, Vec<f32>) {
    m.min
        .iter()
        .zip(&m.max)
        .map(|(&lo, &hi)| {
            let span = hi - lo;
            if span > 1e-6 {
                (2.0 / span, -2.0 * lo / span - 1.0)
            } else {
                (0.0, 0.0)
            }
        })
        .unzip()
}

/// `MinMax::denormalize` as x · a + b (constant dimensions: a = 0, b = min).
fn denormalize_affine(m: &MinMax) -> (Vec<f32>, Vec<f32>) {
    m.min
        .iter()
        .zip(&m.max)
        .map(|(&lo, &hi)| {
            let span = hi - lo;
            if span > 1e-6 {
                (0.5 * span, 0.5 * span + lo)
            } else {
                (0.0, lo)
            }
        })
        .unzip()
}

fn affine(g: &mut Graph, x: &str, prefix: &str, (a, b): &(Vec<f32>, Vec<f32>)) -> String {
    let d = a.len() as i64;
    let an = g.constant_f32(&format!("{prefix}.scale"), &[d], a);
    let bn = g.constant_f32(&format!("{prefix}.offset"), &[d], b);
    let y = g.mul(x, &an);
    g.add(&y, &bn)
}

/// The sinusoidal step embedding's frequencies, computed by the same tensor expression as
/// `drdp_diffusion::model::sinusoidal_embedding` so the values agree to the bit.
fn step_frequencies(dim: i64) -> Vec<f32> {
    let half = dim / 2;
    let f = (Tensor::arange(half, (Kind::Float, tch::Device::Cpu))
        * (-(10000f64.ln()) / (half - 1).max(1) as f64))
        .exp();
    Vec::<f32>::try_from(&f).expect("float")
}

/// Linear → GELU → linear (`Mlp2`, parameters `prefix.0.*`, `prefix.2.*`).
fn mlp2(
    g: &mut Graph,
    p: &Params,
    prefix: &str,
    x: &str,
    input: i64,
    d: i64,
) -> Result<String, ExportError> {
    let h = linear(g, p, &format!("{prefix}.0"), x, input, d)?;
    let h = g.gelu(&h);
    linear(g, p, &format!("{prefix}.2"), &h, d, d)
}

fn linear(
    g: &mut Graph,
    p: &Params,
    prefix: &str,
    x: &str,
    input: i64,
    output: i64,
) -> Result<String, ExportError> {
    Ok(g.linear(
        x,
        prefix,
        p.get(&format!("{prefix}.weight"), &[output, input])?,
        p.get(&format!("{prefix}.bias"), &[output])?,
    ))
}

fn layer_norm(
    g: &mut Graph,
    p: &Params,
    prefix: &str,
    x: &str,
    d: i64,
) -> Result<String, ExportError> {
    Ok(g.layer_norm(
        x,
        prefix,
        p.get(&format!("{prefix}.weight"), &[d])?,
        p.get(&format!("{prefix}.bias"), &[d])?,
    ))
}

fn unsqueeze(g: &mut Graph, x: &str, axis: i64) -> String {
    let axes = g.ints("axes", &[axis]);
    g.op("Unsqueeze", &[x, &axes], vec![])
}

/// Multi-head attention of queries from `x` `[B, lq, d]` over `kv` `[B, lk, d]`
/// (`Attention::forward`: softmax(q kᵀ / √dh) v, heads merged, output projection).
#[allow(clippy::too_many_arguments)]
fn attention(
    g: &mut Graph,
    p: &Params,
    prefix: &str,
    x: &str,
    kv: &str,
    lq: i64,
    lk: i64,
    c: &ModelConfig,
) -> Result<String, ExportError> {
    let (d, h) = (c.d_model, c.heads);
    let dh = d / h;
    let q = linear(g, p, &format!("{prefix}.q"), x, d, d)?;
    let k = linear(g, p, &format!("{prefix}.k"), kv, d, d)?;
    let v = linear(g, p, &format!("{prefix}.v"), kv, d, d)?;
    // Reshape's 0 copies the batch dimension.
    let split_q = g.ints("shape", &[0, lq, h, dh]);
    let split_k = g.ints("shape", &[0, lk, h, dh]);
    let q = g.op("Reshape", &[&q, &split_q], vec![]);
    let q = g.op(
        "Transpose",
        &[&q],
        vec![("perm", Attr::Ints(vec![0, 2, 1, 3]))],
    );
    let k = g.op("Reshape", &[&k, &split_k], vec![]);
    let kt = g.op(
        "Transpose",
        &[&k],
        vec![("perm", Attr::Ints(vec![0, 2, 3, 1]))],
    );
    let v = g.op("Reshape", &[&v, &split_k], vec![]);
    let v = g.op(
        "Transpose",
        &[&v],
        vec![("perm", Attr::Ints(vec![0, 2, 1, 3]))],
    );
    let s = g.op("MatMul", &[&q, &kt], vec![]);
    let scale = g.scalar_f32(1.0 / (dh as f32).sqrt());
    let s = g.mul(&s, &scale);
    let a = g.op("Softmax", &[&s], vec![("axis", Attr::Int(-1))]);
    let y = g.op("MatMul", &[&a, &v], vec![]);
    let y = g.op(
        "Transpose",
        &[&y],
        vec![("perm", Attr::Ints(vec![0, 2, 1, 3]))],
    );
    let merge = g.ints("shape", &[0, lq, d]);
    let y = g.op("Reshape", &[&y, &merge], vec![]);
    linear(g, p, &format!("{prefix}.o"), &y, d, d)
}

/// `Denoiser::forward` on graph values; returns the prediction `[B, H, A]`.
fn body(
    g: &mut Graph,
    p: &Params,
    c: &ModelConfig,
    noisy: &str,
    t: &str,
    obs: &str,
    cmd: &str,
) -> Result<String, ExportError> {
    let d = c.d_model;
    if d % 2 != 0 || d % c.heads != 0 {
        return Err(ExportError::msg(format!(
            "d_model {d} must be even and divisible by heads {}",
            c.heads
        )));
    }
    // Memory tokens: observation steps, command, diffusion step.
    let obs_tokens = mlp2(g, p, "obs_encoder", obs, c.obs_dim, d)?;
    let cmd_token = mlp2(g, p, "cmd_encoder", cmd, c.cmd_dim, d)?;
    let cmd_token = unsqueeze(g, &cmd_token, 1);
    let tf = g.op("Cast", &[t], vec![("to", Attr::Int(1))]);
    let tf = unsqueeze(g, &tf, 1);
    let freqs = step_frequencies(d);
    let freqs = g.constant_f32("time_embedding.frequencies", &[1, d / 2], &freqs);
    let args = g.mul(&tf, &freqs);
    let (sin, cos) = (g.op("Sin", &[&args], vec![]), g.op("Cos", &[&args], vec![]));
    let emb = g.op("Concat", &[&sin, &cos], vec![("axis", Attr::Int(1))]);
    let time_token = mlp2(g, p, "time_mlp", &emb, d, d)?;
    let time_token = unsqueeze(g, &time_token, 1);
    let memory = g.op(
        "Concat",
        &[&obs_tokens, &cmd_token, &time_token],
        vec![("axis", Attr::Int(1))],
    );
    let lk = c.n_obs + 2;
    let mpos = p.get("memory_pos", &[1, lk, d])?;
    let mpos = g.constant_f32("memory_pos", &mpos.dims, &mpos.data);
    let memory = g.add(&memory, &mpos);
    // The action sequence.
    let x = linear(g, p, "action_in", noisy, c.act_dim, d)?;
    let apos = p.get("action_pos", &[1, c.horizon, d])?;
    let apos = g.constant_f32("action_pos", &apos.dims, &apos.data);
    let mut x = g.add(&x, &apos);
    for i in 0..c.layers {
        let l = format!("layers.{i}");
        let h = layer_norm(g, p, &format!("{l}.ln1"), &x, d)?;
        let sa = attention(
            g,
            p,
            &format!("{l}.self_attn"),
            &h,
            &h,
            c.horizon,
            c.horizon,
            c,
        )?;
        x = g.add(&x, &sa);
        let h = layer_norm(g, p, &format!("{l}.ln2"), &x, d)?;
        let ca = attention(
            g,
            p,
            &format!("{l}.cross_attn"),
            &h,
            &memory,
            c.horizon,
            lk,
            c,
        )?;
        x = g.add(&x, &ca);
        let h = layer_norm(g, p, &format!("{l}.ln3"), &x, d)?;
        let f = linear(g, p, &format!("{l}.ff1"), &h, d, c.ff_dim)?;
        let f = g.gelu(&f);
        let f = linear(g, p, &format!("{l}.ff2"), &f, c.ff_dim, d)?;
        x = g.add(&x, &f);
    }
    let x = layer_norm(g, p, "ln_f", &x, d)?;
    linear(g, p, "head", &x, d, c.act_dim)
}
