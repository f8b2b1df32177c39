//! The networks: a Gaussian actor (MLP mean, state-independent learnable log-std), a critic
//! on the privileged observation, and the AMP discriminator. Parameter names follow PyTorch
//! (`actor.0.weight`, `critic.4.bias`, `disc.trunk.2.weight`, …) so a Python user can load
//! the safetensors checkpoint into an equivalent `nn.Sequential`.
use tch::nn::{self, Module};
use tch::Tensor;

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

/// An MLP as an `nn::Sequential` of Linear/activation pairs, numbered as in PyTorch.
pub fn mlp(
    p: nn::Path,
    input: i64,
    hidden: &[i64],
    output: i64,
    act: Activation,
) -> nn::Sequential {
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
) -> nn::Sequential {
    let mut seq = nn::seq();
    let mut d = input;
    let mut idx = 0;
    for &h in hidden {
        seq = seq.add(torch_linear(&p / idx.to_string(), d, h, 1.0));
        seq = match act {
            Activation::Elu => seq.add_fn(|x| x.elu()),
            Activation::Relu => seq.add_fn(|x| x.relu()),
        };
        idx += 2;
        d = h;
    }
    seq.add(torch_linear(&p / idx.to_string(), d, output, out_gain))
}

pub struct ActorCritic {
    pub actor: nn::Sequential,
    pub critic: nn::Sequential,
    pub log_std: Tensor,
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
        }
    }

    /// Mean action for normalized observations `[B, obs]`.
    pub fn mean(&self, obs: &Tensor) -> Tensor {
        self.actor.forward(obs)
    }

    /// V(s) for normalized privileged observations `[B, critic]` → `[B]`.
    pub fn value(&self, critic_obs: &Tensor) -> Tensor {
        self.critic.forward(critic_obs).squeeze_dim(-1)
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
    pub trunk: nn::Sequential,
    pub head: nn::Linear,
}

impl Discriminator {
    pub fn new(vs: &nn::Path, input: i64, hidden: &[i64]) -> Discriminator {
        let p = vs / "disc";
        let mut trunk = nn::seq();
        let mut d = input;
        for (i, &h) in hidden.iter().enumerate() {
            trunk = trunk
                .add(torch_linear(&p / "trunk" / (2 * i).to_string(), d, h, 1.0))
                .add_fn(|x| x.relu());
            d = h;
        }
        let head = torch_linear(&p / "head", d, 1, 1.0);
        Discriminator { trunk, head }
    }
    pub fn forward(&self, x: &Tensor) -> Tensor {
        self.head.forward(&self.trunk.forward(x)).squeeze_dim(-1)
    }
}
