//! The PPO learner (with the AMP discriminator when enabled): networks, optimizer, acting
//! and the update over one rollout. Environment-agnostic, so a toy task can test it.
use crate::amp::{gradient_penalty, lsgan_loss};
use crate::config::{AmpConfig, PpoConfig};
use crate::networks::{ActorCritic, Discriminator};
use crate::ppo::{adapt_learning_rate, dual_clipped_surrogate, gaussian_kl, ppo_loss};
use crate::storage::RolloutStorage;
use drdp_nn::Adam;
use rand::seq::SliceRandom;
use rand::Rng;
use tch::{nn, Device, Kind, Tensor};

pub struct Learner {
    pub vs: nn::VarStore,
    pub ac: ActorCritic,
    pub disc: Option<Discriminator>,
    pub opt: Adam,
    pub lr: f64,
    pub cfg: PpoConfig,
    pub amp_grad_penalty: f64,
    /// Pairs per discriminator step (0: the minibatch size).
    pub amp_disc_batch: usize,
    /// The discriminator's own learning rate (0: it shares `lr` and the clip).
    pub disc_lr: f64,
    /// Discriminator steps per update (0: every minibatch step).
    pub disc_steps: usize,
    pub obs_dim: usize,
    pub critic_dim: usize,
    pub act_dim: usize,
    pub amp_dim: usize,
    /// Upper bound on the exploration noise's standard deviation (0: none); see
    /// `set_max_noise_std`.
    max_noise_std: f64,
    /// The action's mirror map (index, sign) for the symmetry loss (`set_action_mirror`).
    action_mirror: Option<(Tensor, Tensor)>,
}

/// One discriminator batch: normalized policy and expert pairs as the discriminator trains on
/// them (with instance noise, when `amp.input_noise_std` > 0) and, when noised, the same rows
/// without the noise — on which its accuracies are logged too: through noise wide enough
/// every accuracy falls toward 0.5 whatever the policy does, so the noisy figure alone would
/// not say whether the policy got harder to tell from the clips.
pub struct DiscBatch {
    pub policy: Vec<f32>,
    pub expert: Vec<f32>,
    pub clean: Option<(Vec<f32>, Vec<f32>)>,
}

/// What `act` returns for a batch: flat `[B][·]` vectors.
pub struct ActOut {
    pub actions: Vec<f32>,
    pub log_probs: Vec<f32>,
    pub values: Vec<f32>,
    pub means: Vec<f32>,
}

#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct UpdateStats {
    pub surrogate: f64,
    pub value_loss: f64,
    pub entropy: f64,
    pub kl: f64,
    pub learning_rate: f64,
    pub disc_loss: f64,
    pub grad_penalty: f64,
    pub disc_expert_accuracy: f64,
    pub disc_policy_accuracy: f64,
    /// The accuracies on the same rows without the instance noise (equal to the two above
    /// when there is none).
    #[serde(default)]
    pub disc_expert_accuracy_clean: f64,
    #[serde(default)]
    pub disc_policy_accuracy_clean: f64,
    pub action_std: f64,
    /// Mean squared mirror mismatch of the actor's mean (0 when the loss is off).
    #[serde(default)]
    pub symmetry_loss: f64,
    /// Mean clipped surrogate of the mirrored transitions (0 without
    /// `ppo.symmetry_augmentation`).
    #[serde(default)]
    pub mirrored_surrogate: f64,
    /// Mean gradient norm before clipping: of both networks, or of the actor-critic alone
    /// when the discriminator has its own rate.
    #[serde(default)]
    pub grad_norm: f64,
}

/// The discriminator's parameters (named by `Discriminator::new` under `disc.`).
fn is_disc(name: &str) -> bool {
    name.starts_with("disc.")
}

pub fn tensor(data: &[f32], rows: usize, cols: usize) -> Tensor {
    Tensor::from_slice(data).view([rows as i64, cols as i64])
}

fn gather(src: &[f32], dim: usize, idx: &[usize]) -> Tensor {
    let mut out = Vec::with_capacity(idx.len() * dim);
    for &i in idx {
        out.extend_from_slice(&src[i * dim..(i + 1) * dim]);
    }
    tensor(&out, idx.len(), dim)
}

fn to_vec(t: &Tensor) -> Vec<f32> {
    Vec::<f32>::try_from(&t.flatten(0, -1).to_kind(Kind::Float)).expect("float tensor")
}

impl Learner {
    /// `amp`: (config, feature-pair width) when the discriminator is on.
    pub fn new(
        obs_dim: usize,
        critic_dim: usize,
        act_dim: usize,
        cfg: &PpoConfig,
        amp: Option<(&AmpConfig, usize)>,
        seed: u64,
    ) -> Learner {
        let vs = nn::VarStore::new(Device::Cpu);
        let root = vs.root();
        let (ac, disc) = drdp_nn::seeded(seed as i64, || {
            let ac = ActorCritic::new(
                &root,
                obs_dim as i64,
                critic_dim as i64,
                act_dim as i64,
                &cfg.hidden,
                cfg.init_noise_std,
            );
            let disc = amp.map(|(a, dim)| Discriminator::new(&root, dim as i64, &a.disc_hidden));
            (ac, disc)
        });
        let (trunk_wd, head_wd) = amp.map_or((0.0, 0.0), |(a, _)| {
            (a.trunk_weight_decay, a.head_weight_decay)
        });
        let params: Vec<(String, Tensor)> = vs.variables().into_iter().collect();
        let opt = Adam::new(params, |name| {
            if name.starts_with("disc.trunk") {
                trunk_wd
            } else if name.starts_with("disc.head") {
                head_wd
            } else {
                0.0
            }
        });
        let mut learner = Learner {
            vs,
            ac,
            disc,
            opt,
            lr: cfg.learning_rate,
            cfg: cfg.clone(),
            amp_grad_penalty: amp.map_or(0.0, |(a, _)| a.grad_penalty),
            amp_disc_batch: amp.map_or(0, |(a, _)| a.disc_batch),
            disc_lr: amp.map_or(0.0, |(a, _)| a.disc_learning_rate),
            disc_steps: amp.map_or(0, |(a, _)| a.disc_steps),
            obs_dim,
            critic_dim,
            act_dim,
            amp_dim: amp.map_or(0, |(_, d)| d),
            action_mirror: None,
            max_noise_std: cfg.max_noise_std,
        };
        let bf16 = cfg.bf16_matmul.active();
        learner.ac.bf16 = bf16;
        if let Some(d) = learner.disc.as_mut() {
            d.bf16 = bf16;
        }
        learner.clamp_noise_std();
        learner
    }

    /// Turns on the symmetry loss (with `cfg.symmetry_coef` > 0 and mirrored observations
    /// in the storage): `mirrored[i] = sign[i] · action[index[i]]`.
    pub fn set_action_mirror(&mut self, index: &[usize], sign: &[f32]) {
        assert_eq!(index.len(), self.act_dim);
        assert_eq!(sign.len(), self.act_dim);
        let idx: Vec<i64> = index.iter().map(|&i| i as i64).collect();
        self.action_mirror = Some((Tensor::from_slice(&idx), Tensor::from_slice(sign)));
    }

    /// Samples actions mean + std·noise (noise `[B][A]` from the caller's RNG, so the run's
    /// randomness is all in seeded Rust RNGs).
    pub fn act(&self, obs: &[f32], critic_obs: &[f32], noise: &[f32]) -> ActOut {
        let b = obs.len() / self.obs_dim;
        tch::no_grad(|| {
            let o = tensor(obs, b, self.obs_dim);
            let c = tensor(critic_obs, b, self.critic_dim);
            let mean = self.ac.mean(&o);
            let std = self.ac.log_std.exp();
            let actions = &mean + tensor(noise, b, self.act_dim) * &std;
            let (lp, _) = self.ac.log_prob_entropy(&mean, &actions);
            let v = self.ac.value(&c);
            ActOut {
                actions: to_vec(&actions),
                log_probs: to_vec(&lp),
                values: to_vec(&v),
                means: to_vec(&mean),
            }
        })
    }

    /// Caps the exploration noise at `max` (0: no cap): the learned log σ is clamped now and
    /// after every update. The discriminator judges the noisy rollout transitions, so with
    /// a large σ every policy transition looks alike to it and the style reward hardly
    /// depends on the gait (issue 16, run H); a cap keeps the jitter below the gait.
    pub fn set_max_noise_std(&mut self, max: f64) {
        self.max_noise_std = max;
        self.clamp_noise_std();
    }

    fn clamp_noise_std(&mut self) {
        if self.max_noise_std > 0.0 {
            let hi = self.max_noise_std.ln();
            tch::no_grad(|| {
                let _ = self.ac.log_std.clamp_max_(hi);
            });
        }
    }

    pub fn mean_actions(&self, obs: &[f32]) -> Vec<f32> {
        let b = obs.len() / self.obs_dim;
        tch::no_grad(|| to_vec(&self.ac.mean(&tensor(obs, b, self.obs_dim))))
    }

    pub fn values(&self, critic_obs: &[f32]) -> Vec<f32> {
        let b = critic_obs.len() / self.critic_dim;
        tch::no_grad(|| to_vec(&self.ac.value(&tensor(critic_obs, b, self.critic_dim))))
    }

    /// Discriminator scores of normalized (s, s′) pairs.
    pub fn disc_scores(&self, pairs: &[f32]) -> Vec<f32> {
        let d = self.disc.as_ref().expect("AMP enabled");
        let b = pairs.len() / self.amp_dim;
        tch::no_grad(|| to_vec(&d.forward(&tensor(pairs, b, self.amp_dim))))
    }

    /// One PPO (+AMP) update over a filled storage. `amp_batch(n)` returns n normalized
    /// policy pairs and n normalized expert pairs (`DiscBatch`).
    pub fn update(
        &mut self,
        st: &RolloutStorage,
        rng: &mut impl Rng,
        mut amp_batch: Option<&mut dyn FnMut(usize) -> DiscBatch>,
    ) -> UpdateStats {
        let n = st.len();
        // Normalize advantages over the whole batch (rsl_rl).
        let m = st.advantages.iter().sum::<f32>() / n as f32;
        let s =
            (st.advantages.iter().map(|a| (a - m).powi(2)).sum::<f32>() / n as f32).sqrt() + 1e-8;
        let adv: Vec<f32> = st.advantages.iter().map(|a| (a - m) / s).collect();
        let mb = n / self.cfg.minibatches;
        let mut stats = UpdateStats::default();
        let mut count = 0.0;
        let total_steps = self.cfg.epochs * self.cfg.minibatches;
        let disc_steps = match self.disc_steps {
            0 => total_steps,
            k => k.min(total_steps),
        };
        let mut disc_count = 0.0;
        let mut order: Vec<usize> = (0..n).collect();
        let mirror_on = self.cfg.symmetry_coef > 0.0 && !st.mirrored_obs.is_empty();
        let mirrored_actions = self.mirrored_actions(st);
        for epoch in 0..self.cfg.epochs {
            order.shuffle(rng);
            for k in 0..self.cfg.minibatches {
                // The discriminator steps at `disc_steps` of the update's minibatch steps,
                // spread evenly (step i when ⌊(i+1)·K/N⌋ passes ⌊i·K/N⌋).
                let i = epoch * self.cfg.minibatches + k;
                let with_disc = (i + 1) * disc_steps / total_steps > i * disc_steps / total_steps;
                let idx = &order[k * mb..(k + 1) * mb];
                let obs = gather(&st.obs, st.obs_dim, idx);
                let cobs = gather(&st.critic_obs, st.critic_dim, idx);
                let actions = gather(&st.actions, st.act_dim, idx);
                let old_mu = gather(&st.means, st.act_dim, idx);
                let pick =
                    |v: &[f32]| Tensor::from_slice(&idx.iter().map(|&i| v[i]).collect::<Vec<_>>());
                let (old_lp, old_v, ret, a) = (
                    pick(&st.log_probs),
                    pick(&st.values),
                    pick(&st.returns),
                    pick(&adv),
                );
                let old_log_std = self.ac.log_std.detach();
                let mean = self.ac.mean(&obs);
                if self.cfg.desired_kl > 0.0 {
                    let kl = gaussian_kl(
                        &old_mu,
                        &old_log_std,
                        &mean.detach(),
                        &self.ac.log_std.detach(),
                    );
                    self.lr = adapt_learning_rate(self.lr, kl, self.cfg.desired_kl);
                    stats.kl += kl;
                }
                let (lp, ent) = self.ac.log_prob_entropy(&mean, &actions);
                let values = self.ac.value(&cobs);
                let loss = ppo_loss(
                    &lp,
                    &old_lp,
                    &a,
                    &values,
                    &old_v,
                    &ret,
                    &ent,
                    self.cfg.clip,
                    self.cfg.value_coef,
                    self.cfg.entropy_coef,
                    self.cfg.clipped_value_loss,
                );
                let mut total = loss.total;
                if let Some(actions_m) = &mirrored_actions {
                    // The original's old log-probability, as rsl_rl: it equals the mirrored
                    // one's only where the old policy was symmetric, so the ratio leaves the
                    // clip range — and the sample stops counting — where it was not. (With
                    // the mirrored sample's own old probability every sample counted fully,
                    // the far-off-policy ones with huge score gradients, and the turn probe
                    // grew more asymmetric and fell sooner.)
                    let mean_m = self.ac.mean(&gather(&st.mirrored_obs, st.obs_dim, idx));
                    let actions_m = gather(actions_m, st.act_dim, idx);
                    let (lp_m, _) = self.ac.log_prob_entropy(&mean_m, &actions_m);
                    let sur = dual_clipped_surrogate(&lp_m, &old_lp, &a, self.cfg.clip, 3.0);
                    stats.mirrored_surrogate += sur.double_value(&[]);
                    total = total + sur;
                }
                if mirror_on {
                    if let Some(sym) = self.symmetry_loss(st, idx, &mean, &mut stats) {
                        total = total + sym * self.cfg.symmetry_coef;
                    }
                }
                let mut disc_stepped = false;
                if let (Some(sample), true) = (amp_batch.as_mut(), with_disc) {
                    if let Some((l, gp)) = self.discriminator_loss(&mut **sample, mb, &mut stats) {
                        total = total + l + gp * self.amp_grad_penalty;
                        disc_stepped = true;
                        disc_count += 1.0;
                    }
                }
                self.opt.zero_grad();
                total.backward();
                // With its own rate the discriminator steps outside the PPO clip; otherwise
                // one clip and one rate cover both networks.
                let (own, ppo_lr, disc_lr) = (self.disc_lr > 0.0, self.lr, self.disc_lr);
                stats.grad_norm += self
                    .opt
                    .clip_grad_norm_of(self.cfg.max_grad_norm, |n| !(own && is_disc(n)));
                self.opt.step_with(|n| match (is_disc(n), disc_stepped) {
                    (true, false) => None,
                    (true, true) if own => Some(disc_lr),
                    _ => Some(ppo_lr),
                });
                stats.surrogate += loss.surrogate;
                stats.value_loss += loss.value;
                stats.entropy += loss.entropy;
                count += 1.0;
            }
        }
        for v in [
            &mut stats.surrogate,
            &mut stats.value_loss,
            &mut stats.entropy,
            &mut stats.kl,
            &mut stats.symmetry_loss,
            &mut stats.mirrored_surrogate,
            &mut stats.grad_norm,
        ] {
            *v /= count;
        }
        for v in [
            &mut stats.disc_loss,
            &mut stats.grad_penalty,
            &mut stats.disc_expert_accuracy,
            &mut stats.disc_policy_accuracy,
            &mut stats.disc_expert_accuracy_clean,
            &mut stats.disc_policy_accuracy_clean,
        ] {
            *v /= f64::max(disc_count, 1.0);
        }
        stats.learning_rate = self.lr;
        self.clamp_noise_std();
        stats.action_std = self.ac.log_std.exp().mean(Kind::Float).double_value(&[]);
        stats
    }

    /// For `ppo.symmetry_augmentation`: the mirrored actions of the whole storage; None when
    /// off.
    fn mirrored_actions(&self, st: &RolloutStorage) -> Option<Vec<f32>> {
        if !self.cfg.symmetry_augmentation || st.mirrored_obs.is_empty() {
            return None;
        }
        let (index, sign) = self.action_mirror.as_ref()?;
        let n = st.len();
        let actions = tensor(&st.actions, n, st.act_dim).index_select(1, index) * sign;
        Some(to_vec(&actions))
    }

    /// The mirror-symmetry loss of a minibatch: the mirrored state's action should be the
    /// mirrored action; the original side is the target (rsl_rl detaches it too).
    fn symmetry_loss(
        &self,
        st: &RolloutStorage,
        idx: &[usize],
        mean: &Tensor,
        stats: &mut UpdateStats,
    ) -> Option<Tensor> {
        let (index, sign) = self.action_mirror.as_ref()?;
        let mirrored = self.ac.mean(&gather(&st.mirrored_obs, st.obs_dim, idx));
        let target = mean.detach().index_select(1, index) * sign;
        let sym = (mirrored - target).square().mean(Kind::Float);
        stats.symmetry_loss += sym.double_value(&[]);
        Some(sym)
    }

    /// The discriminator's losses on one batch of policy and expert pairs — LSGAN, and the
    /// gradient penalty on the expert side (unweighted) — with its accuracies logged; None
    /// without AMP.
    fn discriminator_loss(
        &self,
        sample: &mut dyn FnMut(usize) -> DiscBatch,
        minibatch: usize,
        stats: &mut UpdateStats,
    ) -> Option<(Tensor, Tensor)> {
        let disc = self.disc.as_ref()?;
        let db = match self.amp_disc_batch {
            0 => minibatch,
            d => d.min(minibatch),
        };
        let batch = sample(db);
        let pol = tensor(&batch.policy, db, self.amp_dim);
        let exp = tensor(&batch.expert, db, self.amp_dim).set_requires_grad(true);
        let dp = disc.forward(&pol);
        let de = disc.forward(&exp);
        let l = lsgan_loss(&de, &dp);
        let gp = gradient_penalty(&de, &exp);
        let share = |t: Tensor| t.to_kind(Kind::Float).mean(Kind::Float).double_value(&[]);
        // (expert, policy) accuracies of the discriminator's outputs on the two classes.
        let accuracies = |de: &Tensor, dp: &Tensor| (share(de.gt(0.0)), share(dp.lt(0.0)));
        stats.disc_loss += l.double_value(&[]);
        stats.grad_penalty += gp.double_value(&[]);
        let (acc_e, acc_p) = accuracies(&de, &dp);
        stats.disc_expert_accuracy += acc_e;
        stats.disc_policy_accuracy += acc_p;
        let (clean_e, clean_p) = match &batch.clean {
            Some((cp, ce)) => tch::no_grad(|| {
                let forward = |rows: &[f32]| disc.forward(&tensor(rows, db, self.amp_dim));
                accuracies(&forward(ce), &forward(cp))
            }),
            None => (acc_e, acc_p),
        };
        stats.disc_expert_accuracy_clean += clean_e;
        stats.disc_policy_accuracy_clean += clean_p;
        Some((l, gp))
    }

    /// True when any parameter is NaN or infinite.
    pub fn diverged(&self) -> bool {
        self.vs
            .variables()
            .values()
            .any(|t| !bool::try_from(t.isfinite().all()).unwrap_or(false))
    }
}
