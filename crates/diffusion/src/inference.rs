//! The denoiser's weights laid out for sampling: a frozen copy of a `Denoiser` whose linear
//! layers hold their weight transposed (`[in, out]`, contiguous) and whose attention
//! projections are fused (q‖k‖v for self-attention, k‖v for cross-attention).
//!
//! Why: at batch 1 the decoder multiplies 16 × 256 activations by 256 × 256 … 256 × 1024
//! weights. Given PyTorch's `[out, in]` layout, MKL repacks the whole weight on every call
//! (`sgemm_scopy_right…` was 13 % of a latency profile, more than the products themselves);
//! with `[in, out]` it reads the weight as it lies: 1.4–1.6× faster per product here, and three
//! products per layer instead of five. Same function (the test compares it with `Denoiser`).
use crate::model::{sinusoidal_embedding, Attention, DecoderLayer, Denoiser, Mlp2, ModelConfig};
use tch::{nn, Kind, Tensor};

/// `x·W + b` with `W` stored `[in, out]` (f32, or bf16: then the product runs in bf16 and the
/// result comes back as f32).
struct Dense {
    wt: Tensor,
    b: Tensor,
}

impl Dense {
    fn of(l: &nn::Linear, kind: Kind) -> Dense {
        Dense::stacked(&[l], kind)
    }
    /// The layers side by side: one product gives their outputs concatenated.
    fn stacked(ls: &[&nn::Linear], kind: Kind) -> Dense {
        let w = Tensor::cat(&ls.iter().map(|l| l.ws.detach()).collect::<Vec<_>>(), 0);
        let b = Tensor::cat(
            &ls.iter()
                .map(|l| {
                    l.bs.as_ref()
                        .map(|b| b.detach())
                        .unwrap_or_else(|| l.ws.zeros_like().select(1, 0))
                })
                .collect::<Vec<_>>(),
            0,
        );
        Dense {
            wt: w.transpose(0, 1).to_kind(kind).contiguous(),
            b: b.to_kind(kind).contiguous(),
        }
    }
    fn apply(&self, x: &Tensor) -> Tensor {
        let size = x.size();
        let (inner, rows) = (
            size[size.len() - 1],
            x.numel() as i64 / size[size.len() - 1],
        );
        let kind = self.wt.kind();
        let y = self
            .b
            .addmm(&x.reshape([rows, inner]).to_kind(kind), &self.wt)
            .to_kind(Kind::Float);
        let mut out = size;
        *out.last_mut().expect("rank ≥ 1") = self.wt.size()[1];
        y.view(out.as_slice())
    }
}

struct Norm {
    w: Tensor,
    b: Tensor,
    eps: f64,
}

impl Norm {
    fn of(l: &nn::LayerNorm) -> Norm {
        let d = l.normalized_shape[0];
        let opts = (tch::Kind::Float, tch::Device::Cpu);
        Norm {
            w: l.ws
                .as_ref()
                .map_or_else(|| Tensor::ones([d], opts), |t| t.detach()),
            b: l.bs
                .as_ref()
                .map_or_else(|| Tensor::zeros([d], opts), |t| t.detach()),
            // tch's LayerNormConfig default, which `Denoiser` uses.
            eps: 1e-5,
        }
    }
    fn apply(&self, x: &Tensor) -> Tensor {
        let d = self.w.size()[0];
        x.layer_norm([d], Some(&self.w), Some(&self.b), self.eps, false)
    }
}

struct Mlp {
    l0: Dense,
    l2: Dense,
}

impl Mlp {
    fn of(m: &Mlp2, kind: Kind) -> Mlp {
        Mlp {
            l0: Dense::of(&m.l0, kind),
            l2: Dense::of(&m.l2, kind),
        }
    }
    fn apply(&self, x: &Tensor) -> Tensor {
        self.l2.apply(&self.l0.apply(x).gelu("none"))
    }
}

struct Layer {
    ln1: Norm,
    qkv: Dense,
    self_o: Dense,
    ln2: Norm,
    cross_q: Dense,
    cross_kv: Dense,
    cross_o: Dense,
    ln3: Norm,
    ff1: Dense,
    ff2: Dense,
    heads: i64,
}

/// Attention over `[B, H, L, dh]` views, back to `[B, Lq, d]`.
fn attend(q: &Tensor, k: &Tensor, v: &Tensor) -> Tensor {
    let (b, h, lq, dh) = q.size4().expect("[B, H, L, dh]");
    Tensor::scaled_dot_product_attention(q, k, v, None::<Tensor>, 0.0, false, None, false)
        .transpose(1, 2)
        .contiguous()
        .view([b, lq, h * dh])
}

impl Layer {
    fn of(l: &DecoderLayer, kind: Kind) -> Layer {
        let (sa, ca): (&Attention, &Attention) = (&l.self_attn, &l.cross_attn);
        Layer {
            ln1: Norm::of(&l.ln1),
            qkv: Dense::stacked(&[&sa.q, &sa.k, &sa.v], kind),
            self_o: Dense::of(&sa.o, kind),
            ln2: Norm::of(&l.ln2),
            cross_q: Dense::of(&ca.q, kind),
            cross_kv: Dense::stacked(&[&ca.k, &ca.v], kind),
            cross_o: Dense::of(&ca.o, kind),
            ln3: Norm::of(&l.ln3),
            ff1: Dense::of(&l.ff1, kind),
            ff2: Dense::of(&l.ff2, kind),
            heads: sa.heads,
        }
    }

    fn apply(&self, x: &Tensor, memory: &Tensor) -> Tensor {
        let (b, l, d) = x.size3().expect("[B, L, d]");
        let lk = memory.size()[1];
        let (h, dh) = (self.heads, d / self.heads);
        // [B, L, n·d] → n tensors [B, H, L, dh] (views; no copies).
        let heads_of = |t: Tensor, len: i64, n: i64| {
            t.view([b, len, n, h, dh])
                .permute([2, 0, 3, 1, 4])
                .unbind(0)
        };
        let qkv = heads_of(self.qkv.apply(&self.ln1.apply(x)), l, 3);
        let x = x + self.self_o.apply(&attend(&qkv[0], &qkv[1], &qkv[2]));
        let q = heads_of(self.cross_q.apply(&self.ln2.apply(&x)), l, 1);
        let kv = heads_of(self.cross_kv.apply(memory), lk, 2);
        let x = &x + self.cross_o.apply(&attend(&q[0], &kv[0], &kv[1]));
        let f = self
            .ff2
            .apply(&self.ff1.apply(&self.ln3.apply(&x)).gelu("none"));
        &x + f
    }
}

/// What a sampler needs of a denoiser: the model output for noisy actions at steps `t`.
pub trait Denoise {
    fn denoise(&self, noisy: &Tensor, t: &Tensor, obs: &Tensor, cmd: &Tensor) -> Tensor;
}

impl Denoise for Denoiser {
    fn denoise(&self, noisy: &Tensor, t: &Tensor, obs: &Tensor, cmd: &Tensor) -> Tensor {
        self.forward(noisy, t, obs, cmd, false)
    }
}

impl Denoise for FrozenDenoiser {
    fn denoise(&self, noisy: &Tensor, t: &Tensor, obs: &Tensor, cmd: &Tensor) -> Tensor {
        self.forward(noisy, t, obs, cmd)
    }
}

/// A frozen `Denoiser` for sampling (no autograd, f32, dropout off).
pub struct FrozenDenoiser {
    pub cfg: ModelConfig,
    obs_encoder: Mlp,
    cmd_encoder: Mlp,
    time_mlp: Mlp,
    action_in: Dense,
    action_pos: Tensor,
    memory_pos: Tensor,
    layers: Vec<Layer>,
    ln_f: Norm,
    head: Dense,
}

impl FrozenDenoiser {
    /// Copies `model`'s current weights (later changes to `model` are not seen).
    pub fn of(model: &Denoiser) -> FrozenDenoiser {
        FrozenDenoiser::with_kind(model, Kind::Float)
    }

    /// As `of`, with the matrices of the linear layers in bf16 (norms, attention and the
    /// residual stream stay f32). At batch 1 the products only stream their weights, and bf16
    /// halves the bytes.
    pub fn of_bf16(model: &Denoiser) -> FrozenDenoiser {
        FrozenDenoiser::with_kind(model, Kind::BFloat16)
    }

    fn with_kind(model: &Denoiser, kind: Kind) -> FrozenDenoiser {
        tch::no_grad(|| FrozenDenoiser {
            cfg: model.cfg.clone(),
            obs_encoder: Mlp::of(&model.obs_encoder, kind),
            cmd_encoder: Mlp::of(&model.cmd_encoder, kind),
            time_mlp: Mlp::of(&model.time_mlp, kind),
            action_in: Dense::of(&model.action_in, kind),
            action_pos: model.action_pos.detach().copy(),
            memory_pos: model.memory_pos.detach().copy(),
            layers: model.layers.iter().map(|l| Layer::of(l, kind)).collect(),
            ln_f: Norm::of(&model.ln_f),
            head: Dense::of(&model.head, kind),
        })
    }

    /// As `Denoiser::forward` with `train = false`.
    pub fn forward(&self, noisy: &Tensor, t: &Tensor, obs: &Tensor, cmd: &Tensor) -> Tensor {
        tch::no_grad(|| {
            let obs_tokens = self.obs_encoder.apply(obs);
            let cmd_token = self.cmd_encoder.apply(cmd).unsqueeze(1);
            let time_token = self
                .time_mlp
                .apply(&sinusoidal_embedding(t, self.cfg.d_model))
                .unsqueeze(1);
            let memory = Tensor::cat(&[obs_tokens, cmd_token, time_token], 1) + &self.memory_pos;
            let mut x = self.action_in.apply(noisy) + &self.action_pos;
            for layer in &self.layers {
                x = layer.apply(&x, &memory);
            }
            self.head.apply(&self.ln_f.apply(&x))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Device;

    #[test]
    fn frozen_forward_equals_the_model() {
        let _rng = drdp_nn::rng::hold(3);
        let cfg = ModelConfig {
            d_model: 32,
            heads: 4,
            layers: 2,
            ff_dim: 64,
            n_obs: 3,
            horizon: 5,
            ..ModelConfig::default()
        };
        let vs = nn::VarStore::new(Device::Cpu);
        let model = Denoiser::new(&vs.root(), &cfg);
        let frozen = FrozenDenoiser::of(&model);
        let opts = (Kind::Float, Device::Cpu);
        for b in [1i64, 4] {
            let x = Tensor::randn([b, cfg.horizon, cfg.act_dim], opts);
            let obs = Tensor::randn([b, cfg.n_obs, cfg.obs_dim], opts);
            let cmd = Tensor::randn([b, cfg.cmd_dim], opts);
            let t = Tensor::from_slice(&(0..b).map(|i| 7 * i + 3).collect::<Vec<i64>>());
            let want = tch::no_grad(|| model.forward(&x, &t, &obs, &cmd, false));
            let got = frozen.forward(&x, &t, &obs, &cmd);
            assert_eq!(got.size(), want.size());
            let err = (&got - &want).abs().max().double_value(&[]);
            let scale = want.abs().max().double_value(&[]);
            assert!(
                err < 1e-5 * scale.max(1.0),
                "batch {b}: {err} (scale {scale})"
            );
            // bf16 weights: within bf16's ~3 significant digits.
            let got16 = FrozenDenoiser::of_bf16(&model).forward(&x, &t, &obs, &cmd);
            let err16 = (&got16 - &want).abs().max().double_value(&[]);
            assert!(
                err16 < 0.03 * scale.max(1.0),
                "bf16, batch {b}: {err16} (scale {scale})"
            );
            assert!(
                err16 > 0.0,
                "bf16 weights should change the numbers a little"
            );
        }
    }
}
