//! The denoiser of SPEC §6 (DiffuseLoco / diffusion_policy style): memory tokens from a
//! 2-layer MLP per observation step, a 2-layer MLP on the command, and a sinusoidal
//! diffusion-step embedding; pre-norm Transformer decoder layers (self-attention over the noisy
//! action sequence, cross-attention to the memory, GELU feed-forward); a linear head
//! predicting the noise ε or the clean actions x₀ (`prediction` in the training config). Parameter names follow PyTorch (`obs_encoder.0.weight`,
//! `layers.3.cross_attn.q.weight`, …) for safetensors checkpoints.
use serde::{Deserialize, Serialize};
use tch::nn::{self, Module};
use tch::{Kind, Tensor};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelConfig {
    pub obs_dim: i64,
    pub act_dim: i64,
    pub cmd_dim: i64,
    /// Observation history length (SPEC: 8).
    pub n_obs: i64,
    /// Predicted action sequence length (SPEC: 16).
    pub horizon: i64,
    pub d_model: i64,
    pub heads: i64,
    pub layers: i64,
    pub ff_dim: i64,
    pub dropout: f64,
}

impl Default for ModelConfig {
    /// The paper's model (SPEC §6).
    fn default() -> Self {
        ModelConfig {
            obs_dim: 63,
            act_dim: 19,
            cmd_dim: 3,
            n_obs: 8,
            horizon: 16,
            d_model: 256,
            heads: 8,
            layers: 6,
            ff_dim: 1024,
            dropout: 0.0,
        }
    }
}

/// `l(x)`, with the matrix product in bf16 when `bf16` (inputs, weights and bias cast down, the
/// result cast back to f32: autocast by hand, as tch has no CPU autocast). On CPUs with AMX
/// tiles oneDNN runs bf16 products ~10× faster than f32 ones (accumulating in f32); the f32
/// weights stay the optimizer's master copy, gradients flow back through the casts.
fn lin(l: &nn::Linear, x: &Tensor, bf16: bool) -> Tensor {
    if bf16 && x.kind() == Kind::Float {
        let b = Kind::BFloat16;
        x.to_kind(b)
            .linear(&l.ws.to_kind(b), l.bs.as_ref().map(|t| t.to_kind(b)))
            .to_kind(Kind::Float)
    } else {
        l.forward(x)
    }
}

pub(crate) struct Attention {
    pub(crate) q: nn::Linear,
    pub(crate) k: nn::Linear,
    pub(crate) v: nn::Linear,
    pub(crate) o: nn::Linear,
    pub(crate) heads: i64,
}

impl Attention {
    fn new(p: nn::Path, d: i64, heads: i64) -> Attention {
        let l = |n: &str| nn::linear(&p / n, d, d, Default::default());
        Attention {
            q: l("q"),
            k: l("k"),
            v: l("v"),
            o: l("o"),
            heads,
        }
    }
    /// Attention of queries from `x` `[B, Lq, d]` over keys/values from `kv` `[B, Lk, d]`.
    fn forward(&self, x: &Tensor, kv: &Tensor, bf16: bool) -> Tensor {
        let (b, lq, d) = x.size3().expect("[B, L, d]");
        let lk = kv.size()[1];
        let dh = d / self.heads;
        let split = |t: Tensor, l: i64| t.view([b, l, self.heads, dh]).transpose(1, 2);
        let q = split(lin(&self.q, x, bf16), lq);
        let k = split(lin(&self.k, kv, bf16), lk);
        let v = split(lin(&self.v, kv, bf16), lk);
        let y = Tensor::scaled_dot_product_attention(
            &q,
            &k,
            &v,
            None::<Tensor>,
            0.0,
            false,
            None,
            false,
        );
        lin(
            &self.o,
            &y.transpose(1, 2).contiguous().view([b, lq, d]),
            bf16,
        )
    }
}

pub(crate) struct DecoderLayer {
    pub(crate) ln1: nn::LayerNorm,
    pub(crate) self_attn: Attention,
    pub(crate) ln2: nn::LayerNorm,
    pub(crate) cross_attn: Attention,
    pub(crate) ln3: nn::LayerNorm,
    pub(crate) ff1: nn::Linear,
    pub(crate) ff2: nn::Linear,
    dropout: f64,
}

impl DecoderLayer {
    fn new(p: nn::Path, c: &ModelConfig) -> DecoderLayer {
        let ln = |n: &str| nn::layer_norm(&p / n, vec![c.d_model], Default::default());
        DecoderLayer {
            ln1: ln("ln1"),
            self_attn: Attention::new(&p / "self_attn", c.d_model, c.heads),
            ln2: ln("ln2"),
            cross_attn: Attention::new(&p / "cross_attn", c.d_model, c.heads),
            ln3: ln("ln3"),
            ff1: nn::linear(&p / "ff1", c.d_model, c.ff_dim, Default::default()),
            ff2: nn::linear(&p / "ff2", c.ff_dim, c.d_model, Default::default()),
            dropout: c.dropout,
        }
    }
    /// Pre-norm: x + SA(LN x), + CA(LN x, memory), + FF(LN x).
    fn forward(&self, x: &Tensor, memory: &Tensor, train: bool, bf16: bool) -> Tensor {
        let h = self.ln1.forward(x);
        let x = x + self
            .self_attn
            .forward(&h, &h, bf16)
            .dropout(self.dropout, train);
        let x = &x
            + self
                .cross_attn
                .forward(&self.ln2.forward(&x), memory, bf16)
                .dropout(self.dropout, train);
        let f = lin(
            &self.ff2,
            &lin(&self.ff1, &self.ln3.forward(&x), bf16).gelu("none"),
            bf16,
        );
        &x + f.dropout(self.dropout, train)
    }
}

/// Linear → GELU → linear (parameter names `0.*` and `2.*`, as a PyTorch `nn.Sequential`).
#[derive(Debug)]
pub(crate) struct Mlp2 {
    pub(crate) l0: nn::Linear,
    pub(crate) l2: nn::Linear,
}

fn mlp2(p: nn::Path, input: i64, d: i64) -> Mlp2 {
    Mlp2 {
        l0: nn::linear(&p / "0", input, d, Default::default()),
        l2: nn::linear(&p / "2", d, d, Default::default()),
    }
}

impl Module for Mlp2 {
    fn forward(&self, x: &Tensor) -> Tensor {
        self.l2.forward(&self.l0.forward(x).gelu("none"))
    }
}

/// Sinusoidal embedding of diffusion steps `t` `[B]` → `[B, dim]` (sin half, cos half).
pub fn sinusoidal_embedding(t: &Tensor, dim: i64) -> Tensor {
    let half = dim / 2;
    let freqs = (Tensor::arange(half, (Kind::Float, t.device()))
        * (-(10000f64.ln()) / (half - 1).max(1) as f64))
        .exp();
    let args = t.to_kind(Kind::Float).unsqueeze(1) * freqs.unsqueeze(0);
    Tensor::cat(&[args.sin(), args.cos()], 1)
}

pub struct Denoiser {
    pub cfg: ModelConfig,
    pub(crate) obs_encoder: Mlp2,
    pub(crate) cmd_encoder: Mlp2,
    pub(crate) time_mlp: Mlp2,
    pub(crate) action_in: nn::Linear,
    pub(crate) action_pos: Tensor,
    pub(crate) memory_pos: Tensor,
    pub(crate) layers: Vec<DecoderLayer>,
    pub(crate) ln_f: nn::LayerNorm,
    pub(crate) head: nn::Linear,
    /// Decoder matrix products in bf16 (`lin`); off by default. A run-time switch, not part
    /// of the checkpoint.
    pub bf16_matmul: bool,
}

impl Denoiser {
    pub fn new(p: &nn::Path, cfg: &ModelConfig) -> Denoiser {
        let d = cfg.d_model;
        Denoiser {
            obs_encoder: mlp2(p / "obs_encoder", cfg.obs_dim, d),
            cmd_encoder: mlp2(p / "cmd_encoder", cfg.cmd_dim, d),
            time_mlp: mlp2(p / "time_mlp", d, d),
            action_in: nn::linear(p / "action_in", cfg.act_dim, d, Default::default()),
            action_pos: p.var(
                "action_pos",
                &[1, cfg.horizon, d],
                nn::Init::Randn {
                    mean: 0.0,
                    stdev: 0.02,
                },
            ),
            memory_pos: p.var(
                "memory_pos",
                &[1, cfg.n_obs + 2, d],
                nn::Init::Randn {
                    mean: 0.0,
                    stdev: 0.02,
                },
            ),
            layers: (0..cfg.layers)
                .map(|i| DecoderLayer::new(p / "layers" / i.to_string(), cfg))
                .collect(),
            ln_f: nn::layer_norm(p / "ln_f", vec![d], Default::default()),
            head: nn::linear(p / "head", d, cfg.act_dim, Default::default()),
            bf16_matmul: false,
            cfg: cfg.clone(),
        }
    }

    /// Memory tokens `[B, n_obs + 2, d]`: the observation steps, the command, the step.
    pub fn memory(&self, obs: &Tensor, cmd: &Tensor, t: &Tensor) -> Tensor {
        let obs_tokens = self.obs_encoder.forward(obs);
        let cmd_token = self.cmd_encoder.forward(cmd).unsqueeze(1);
        let time_token = self
            .time_mlp
            .forward(&sinusoidal_embedding(t, self.cfg.d_model).to_kind(obs.kind()))
            .unsqueeze(1);
        Tensor::cat(&[obs_tokens, cmd_token, time_token], 1) + &self.memory_pos
    }

    /// The prediction (ε or x₀, per the training config) `[B, H, A]` for noisy actions `[B, H, A]` at steps `t` `[B]`, given the
    /// observation history `[B, n_obs, obs]` and the command `[B, cmd]`.
    pub fn forward(
        &self,
        noisy: &Tensor,
        t: &Tensor,
        obs: &Tensor,
        cmd: &Tensor,
        train: bool,
    ) -> Tensor {
        let memory = self.memory(obs, cmd, t);
        let mut x = self.action_in.forward(noisy) + &self.action_pos;
        for layer in &self.layers {
            x = layer.forward(&x, &memory, train, self.bf16_matmul);
        }
        self.head.forward(&self.ln_f.forward(&x))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Device;

    /// The bf16 products give the f32 forward to bf16 precision, and gradients still reach
    /// the f32 weights.
    #[test]
    fn bf16_matmul_forward_is_close_and_trains_f32_weights() {
        let _rng = drdp_nn::rng::hold(7);
        let cfg = ModelConfig {
            d_model: 32,
            heads: 4,
            layers: 2,
            ff_dim: 64,
            n_obs: 2,
            horizon: 4,
            ..ModelConfig::default()
        };
        let vs = nn::VarStore::new(Device::Cpu);
        let mut m = Denoiser::new(&vs.root(), &cfg);
        let opts = (Kind::Float, Device::Cpu);
        let obs = Tensor::randn([3, 2, cfg.obs_dim], opts);
        let cmd = Tensor::randn([3, cfg.cmd_dim], opts);
        let x = Tensor::randn([3, 4, cfg.act_dim], opts);
        let t = Tensor::from_slice(&[0i64, 10, 40]);
        let f32_out = m.forward(&x, &t, &obs, &cmd, false);
        m.bf16_matmul = true;
        let bf_out = m.forward(&x, &t, &obs, &cmd, false);
        assert_eq!(bf_out.kind(), Kind::Float);
        let scale = f32_out.abs().max().double_value(&[]);
        let err = (&bf_out - &f32_out).abs().max().double_value(&[]);
        assert!(err > 0.0, "the bf16 path was not taken");
        assert!(err < 0.05 * scale.max(1.0), "error {err} (scale {scale})");
        bf_out.square().mean(Kind::Float).backward();
        let w = &vs.variables()["layers.0.ff1.weight"];
        assert_eq!(w.kind(), Kind::Float);
        assert!(w.grad().abs().sum(Kind::Float).double_value(&[]) > 0.0);
    }
}
