//! The networks: a Gaussian actor (MLP mean, state-independent learnable log-std), a critic
//! on the privileged observation, and the AMP discriminator. Parameter names follow PyTorch
//! (`actor.0.weight`, `critic.4.bias`, `disc.trunk.2.weight`, …) so a Python user can load
//! the safetensors checkpoint into an equivalent `nn.Sequential`.
use tch::nn::{self, Module};
use tch::{Kind, Tensor};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Activation {
    Elu,
    Relu,
}

/// PyTorch's default `nn.Linear` initialization: weights and biases U(±1/√fan_in), times
/// `gain`. (tch's default Kaiming init is √6 times wider, which made a fresh 4-layer actor
/// output actions of magnitude ~1.5 and PPO's KL explode.)
pub fn torch_linear(p: nn::Path, fan_in: i64, fan_out: i64, gain: f64) -> nn::Linear {
    let b = gain / (fan_in as f64).sqrt();
    let cfg = nn::LinearConfig {
        ws_init: nn::Init::Uniform { lo: -b, up: b },
        bs_init: Some(nn::Init::Uniform { lo: -b, up: b }),
        bias: true,
    };
    nn::linear(p, fan_in, fan_out, cfg)
}

/// `l(x)`, with the matrix product in bf16 when `bf16`: input, weight and bias cast down,
/// the product accumulated in f32 by oneDNN and cast back up; gradients reach the f32
/// weights through the casts, so the optimizer keeps its f32 master copy. On CPUs with
/// AVX-512 BF16 (or AMX) tiles the products run ~2× (~10×) faster than in f32 (BENCHMARKS,
/// session 38), at bf16's ~3 significant digits in each product's inputs.
pub fn linear(l: &nn::Linear, x: &Tensor, bf16: bool) -> Tensor {
    match (bf16, &l.bs) {
        (true, Some(b)) => x
            .to_kind(Kind::BFloat16)
            .linear(
                &l.ws.to_kind(Kind::BFloat16),
                Some(&b.to_kind(Kind::BFloat16)),
            )
            .to_kind(Kind::Float),
        (true, None) => x
            .to_kind(Kind::BFloat16)
            .linear::<Tensor>(&l.ws.to_kind(Kind::BFloat16), None)
            .to_kind(Kind::Float),
        (false, _) => l.forward(x),
    }
}

/// A multilayer perceptron, its layers numbered as in PyTorch's `nn.Sequential` of
/// Linear/activation pairs (`0`, `2`, `4`, …).
#[derive(Debug)]
pub struct Mlp {
    hidden: Vec<nn::Linear>,
    out: nn::Linear,
    act: Activation,
}

impl Mlp {
    /// The forward pass, its matrix products in bf16 when `bf16` (see `linear`).
    pub fn forward_with(&self, x: &Tensor, bf16: bool) -> Tensor {
        let mut h = x.shallow_clone();
        for l in &self.hidden {
            h = linear(l, &h, bf16);
            h = match self.act {
                Activation::Elu => h.elu(),
                Activation::Relu => h.relu(),
            };
        }
        linear(&self.out, &h, bf16)
    }
}

impl Module for Mlp {
    fn forward(&self, x: &Tensor) -> Tensor {
        self.forward_with(x, false)
    }
}

/// An MLP of Linear/activation pairs, numbered as in PyTorch.
pub fn mlp(p: nn::Path, input: i64, hidden: &[i64], output: i64, act: Activation) -> Mlp {
    mlp_with_output_gain(p, input, hidden, output, act, 1.0)
}

/// As `mlp`, with the last layer's initialization scaled by `out_gain` (0.01 starts a policy
/// near the zero action, the default pose).
pub fn mlp_with_output_gain(
    p: nn::Path,
    input: i64,
    hidden: &[i64],
    output: i64,
    act: Activation,
    out_gain: f64,
) -> Mlp {
    let mut layers = Vec::with_capacity(hidden.len());
    let mut d = input;
    for (i, &h) in hidden.iter().enumerate() {
        layers.push(torch_linear(&p / (2 * i).to_string(), d, h, 1.0));
        d = h;
    }
    let out = torch_linear(&p / (2 * hidden.len()).to_string(), d, output, out_gain);
    Mlp {
        hidden: layers,
        out,
        act,
    }
}

pub struct ActorCritic {
    pub actor: Mlp,
    pub critic: Mlp,
    pub log_std: Tensor,
    /// Matrix products in bf16 (`ppo.bf16_matmul`; see `linear`).
    pub bf16: bool,
}

impl ActorCritic {
    pub fn new(
        vs: &nn::Path,
        obs_dim: i64,
        critic_dim: i64,
        act_dim: i64,
        hidden: &[i64],
        init_std: f64,
    ) -> ActorCritic {
        let actor = mlp_with_output_gain(
            vs / "actor",
            obs_dim,
            hidden,
            act_dim,
            Activation::Elu,
            0.01,
        );
        let critic = mlp(vs / "critic", critic_dim, hidden, 1, Activation::Elu);
        let log_std = vs.var("log_std", &[act_dim], nn::Init::Const(init_std.ln()));
        ActorCritic {
            actor,
            critic,
            log_std,
            bf16: false,
        }
    }

    /// Mean action for normalized observations `[B, obs]`.
    pub fn mean(&self, obs: &Tensor) -> Tensor {
        self.actor.forward_with(obs, self.bf16)
    }

    /// V(s) for normalized privileged observations `[B, critic]` → `[B]`.
    pub fn value(&self, critic_obs: &Tensor) -> Tensor {
        self.critic
            .forward_with(critic_obs, self.bf16)
            .squeeze_dim(-1)
    }

    /// log π(a|s) summed over action dimensions, and the entropy, for Gaussian (mean, log_std).
    pub fn log_prob_entropy(&self, mean: &Tensor, actions: &Tensor) -> (Tensor, Tensor) {
        gaussian_log_prob_entropy(mean, &self.log_std, actions)
    }
}

/// Diagonal Gaussian log-density (summed over the last axis) and entropy (per sample).
pub fn gaussian_log_prob_entropy(
    mean: &Tensor,
    log_std: &Tensor,
    actions: &Tensor,
) -> (Tensor, Tensor) {
    let ln_2pi = (2.0 * std::f64::consts::PI).ln();
    let var = (log_std * 2.0).exp();
    let lp = ((actions - mean).square() / &var * -0.5 - log_std - 0.5 * ln_2pi).sum_dim_intlist(
        -1,
        false,
        tch::Kind::Float,
    );
    let ent = (log_std + 0.5 * (1.0 + ln_2pi)).sum(tch::Kind::Float);
    let ent = ent.expand(&[mean.size()[0]], false);
    (lp, ent)
}

/// The AMP discriminator: ReLU trunk on (s, s′), then a linear head to one score.
pub struct Discriminator {
    pub trunk: Vec<nn::Linear>,
    pub head: nn::Linear,
    /// Matrix products in bf16 (`ppo.bf16_matmul`; see `linear`).
    pub bf16: bool,
}

impl Discriminator {
    pub fn new(vs: &nn::Path, input: i64, hidden: &[i64]) -> Discriminator {
        let p = vs / "disc";
        let mut trunk = Vec::with_capacity(hidden.len());
        let mut d = input;
        for (i, &h) in hidden.iter().enumerate() {
            trunk.push(torch_linear(&p / "trunk" / (2 * i).to_string(), d, h, 1.0));
            d = h;
        }
        let head = torch_linear(&p / "head", d, 1, 1.0);
        Discriminator {
            trunk,
            head,
            bf16: false,
        }
    }
    pub fn forward(&self, x: &Tensor) -> Tensor {
        let mut h = x.shallow_clone();
        for l in &self.trunk {
            h = linear(l, &h, self.bf16).relu();
        }
        linear(&self.head, &h, self.bf16).squeeze_dim(-1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind};

    /// bf16 products give the f32 forward to bf16's precision, differ from it, and train the
    /// f32 weights (their gradients close to the f32 ones).
    #[test]
    fn bf16_products_are_close_to_f32_and_reach_the_f32_weights() {
        let vs = nn::VarStore::new(Device::Cpu);
        let net = drdp_nn::seeded(3, || {
            mlp(vs.root() / "m", 40, &[64, 32], 5, Activation::Elu)
        });
        let x = drdp_nn::seeded(4, || Tensor::randn([256, 40], (Kind::Float, Device::Cpu)));
        let (f, b) = (net.forward_with(&x, false), net.forward_with(&x, true));
        assert_eq!(b.kind(), Kind::Float);
        let scale = f.abs().max().double_value(&[]);
        let err = (&f - &b).abs().max().double_value(&[]);
        assert!(err > 0.0, "the bf16 path must not be the f32 one");
        assert!(err < 0.02 * scale, "max error {err} at scale {scale}");
        let grads = |bf16: bool| {
            for (_, t) in vs.variables() {
                let mut g = t.grad();
                if g.defined() {
                    let _ = g.zero_();
                }
            }
            net.forward_with(&x, bf16)
                .square()
                .sum(Kind::Float)
                .backward();
            vs.variables()
                .into_iter()
                .map(|(n, t)| (n, t.grad().copy()))
                .collect::<std::collections::BTreeMap<_, _>>()
        };
        let (gf, gb) = (grads(false), grads(true));
        assert_eq!(gf.len(), 6);
        for (n, g) in &gf {
            let h = &gb[n];
            assert_eq!(h.kind(), Kind::Float, "{n}");
            let rel = (g - h).norm().double_value(&[]) / g.norm().double_value(&[]);
            assert!(rel < 0.05, "{n}: relative gradient error {rel}");
        }
    }
}
