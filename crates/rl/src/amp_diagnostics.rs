//! Why can the AMP discriminator tell the policy from the reference? Per feature group, how far
//! apart the policy's (s, s′) transitions and the reference clips' are, in the space the
//! discriminator sees (the AMP normalizer's): the mean standardized shift, the spread ratio, the
//! best single-feature threshold accuracy (a feature that alone separates the two reaches
//! 1.0), and the Fréchet distance of the group's Gaussians.
use crate::normalizer::Normalizer;
use drdp_motion::feature_stats::{frechet_distance, select_columns};
use drdp_motion::{MotionLibrary, AMP_FEATURE_DIM};
use drdp_sim::{BatchPolicy, EnvShared, PrivilegedLayout, SimConfig, ACTION_DIM};
use std::ops::Range;
use std::path::Path;
use std::sync::Arc;
use tch::{Kind, Tensor};

/// The AMP feature groups (`drdp_motion::amp` layout), each once for s and once for s′.
pub const GROUPS: &[(&str, Range<usize>)] = &drdp_motion::AMP_FEATURE_GROUPS;

#[derive(Debug, Clone, serde::Serialize)]
pub struct GroupStat {
    pub group: &'static str,
    /// Mean over the group's features (s and s′) of |mean_policy − mean_reference| in
    /// normalized units.
    pub mean_shift: f64,
    /// Mean over the group's features of std_policy / std_reference.
    pub std_ratio: f64,
    /// The best accuracy a single threshold on one feature of the group reaches (0.5: no
    /// information, 1.0: that feature alone separates policy from reference).
    pub best_threshold_accuracy: f64,
    /// Which feature reaches it (index into the 2 × 57 pair layout; ≥ 57: of s′).
    pub best_feature: usize,
    /// Fréchet distance² between the group's Gaussians (policy vs reference), normalized
    /// units.
    pub frechet: f64,
}

/// Raw (s, s′) AMP-feature pairs (2 × `AMP_FEATURE_DIM` each) with the command each followed
/// (a command-conditioned discriminator sees its motion class).
#[derive(Debug, Clone, Default)]
pub struct Transitions {
    pub pairs: Vec<f32>,
    pub commands: Vec<[f64; 3]>,
}

impl Transitions {
    pub fn len(&self) -> usize {
        self.commands.len()
    }

    pub fn is_empty(&self) -> bool {
        self.commands.is_empty()
    }
}

/// (s, s′) AMP-feature pairs of `policy` acting in `steps` policy steps of `envs` envs on
/// `cfg`; pairs that straddle a reset are dropped. `action_noise`: N(0, σ²) added to every
/// action, as PPO's exploration adds it during training rollouts (0: the policy's mean),
/// white or AR(1) in time with `noise_correlation` ρ (`ppo.noise_correlation`); the features
/// low-passed with time constant `feature_filter_s` (`amp.feature_filter_s`; 0: raw), as the
/// run's discriminator saw them.
#[allow(clippy::too_many_arguments)]
pub fn policy_transitions(
    policy: &mut dyn BatchPolicy,
    cfg: SimConfig,
    envs: usize,
    steps: usize,
    seed: u64,
    threads: usize,
    action_noise: f32,
    noise_correlation: f64,
    feature_filter_s: f64,
    assets: &Path,
) -> Result<Transitions, drdp_sim::SimError> {
    use rand::SeedableRng;
    let cfg = drdp_sim::run_on_own_control(cfg, policy);
    let mut noise_rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0xAC71_0A5E);
    let mut noise = crate::exploration::ExplorationNoise::new(envs, ACTION_DIM, noise_correlation);
    let alpha = drdp_motion::amp::low_pass_alpha(feature_filter_s, cfg.control.policy_dt_s());
    let shared: Arc<EnvShared> = EnvShared::new(cfg, assets)?;
    let layout = shared.layout.clone();
    let mut venv = drdp_sim::VecEnv::new(shared, envs, seed, threads)?;
    venv.set_feature_hook(AMP_FEATURE_DIM, drdp_motion::amp::feature_hook(layout));
    venv.reset_all();
    for e in 0..envs {
        policy.reset_env(e);
    }
    let mut actions = vec![0.0f32; envs * ACTION_DIM];
    let mut out = Transitions {
        pairs: Vec::with_capacity(envs * steps * 2 * AMP_FEATURE_DIM),
        commands: Vec::with_capacity(envs * steps),
    };
    let mut low_pass = crate::amp::EnvFeatureLowPass::new(alpha, &venv.features);
    let mut before = vec![0.0f32; envs * AMP_FEATURE_DIM];
    let mut commands = vec![[0.0f64; 3]; envs];
    for _ in 0..steps {
        before.copy_from_slice(low_pass.current());
        for (e, c) in commands.iter_mut().enumerate() {
            *c = PrivilegedLayout::command(&venv.privileged, e);
        }
        policy.act(&venv.obs, &venv.privileged, &mut actions);
        if action_noise > 0.0 {
            for (a, z) in actions.iter_mut().zip(noise.next(&mut noise_rng)) {
                *a += action_noise * z;
            }
        }
        venv.step(&actions)?;
        let ended = venv.ended();
        let reached = low_pass.step(&venv.next_features, &venv.features, &ended);
        for (e, &ended) in ended.iter().enumerate() {
            if ended {
                policy.reset_env(e);
                noise.new_episode(e);
                continue;
            }
            let f = e * AMP_FEATURE_DIM..(e + 1) * AMP_FEATURE_DIM;
            out.pairs.extend_from_slice(&before[f.clone()]);
            out.pairs.extend_from_slice(&reached[f]);
            out.commands.push(commands[e]);
        }
    }
    Ok(out)
}

/// `n` reference pairs sampled as the discriminator's expert batches are.
pub fn reference_transitions(lib: &MotionLibrary, n: usize, seed: u64) -> Transitions {
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut pairs = vec![0.0f32; n * 2 * AMP_FEATURE_DIM];
    let commands = lib.sample_transitions(&mut rng, &mut pairs);
    Transitions { pairs, commands }
}

/// How separable policy and reference pairs are to a discriminator that sees only
/// `features` (indices into the 2 × 57 pair layout): one trained from scratch as the run's is
/// (LSGAN loss, gradient penalty on reference inputs, hidden sizes `hidden`) for `steps`
/// batches of 512 on 80 % of the pairs, its accuracy on the other 20 % (policy and reference
/// averaged; 0.5: inseparable). Deterministic in `seed`.
#[allow(clippy::too_many_arguments)]
pub fn probe_accuracy(
    policy: &[f32],
    reference: &[f32],
    norm: &Normalizer,
    features: &[usize],
    hidden: &[i64],
    grad_penalty: f64,
    steps: usize,
    seed: u64,
) -> f64 {
    use rand::seq::SliceRandom;
    use rand::{Rng, SeedableRng};
    let width = 2 * AMP_FEATURE_DIM;
    let pick = |pairs: &[f32]| -> Vec<f32> {
        normalized_pairs(pairs, norm)
            .chunks(width)
            .flat_map(|r| features.iter().map(|&c| r[c]).collect::<Vec<_>>())
            .collect()
    };
    let (p, r) = (pick(policy), pick(reference));
    let k = features.len();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let split = |rows: &[f32], rng: &mut rand_chacha::ChaCha8Rng| {
        let n = rows.len() / k;
        let mut idx: Vec<usize> = (0..n).collect();
        idx.shuffle(rng);
        let cut = n * 4 / 5;
        let take = |ix: &[usize]| -> Vec<f32> {
            ix.iter()
                .flat_map(|&i| rows[i * k..(i + 1) * k].iter().copied())
                .collect()
        };
        (take(&idx[..cut]), take(&idx[cut..]))
    };
    let (p_train, p_test) = split(&p, &mut rng);
    let (r_train, r_test) = split(&r, &mut rng);
    // The initialization is the only draw from libtorch's one generator: held for it, so a
    // run initializing in another thread of the process cannot interleave (drdp_nn::rng).
    let (vs, disc) = drdp_nn::seeded(seed as i64, || {
        let vs = tch::nn::VarStore::new(tch::Device::Cpu);
        let disc = crate::networks::Discriminator::new(&vs.root(), k as i64, hidden);
        (vs, disc)
    });
    let mut opt = {
        use tch::nn::OptimizerConfig;
        tch::nn::Adam::default().build(&vs, 3e-4).expect("adam")
    };
    let b = 512usize;
    let batch = |rows: &[f32], rng: &mut rand_chacha::ChaCha8Rng| {
        let n = rows.len() / k;
        let v: Vec<f32> = (0..b)
            .flat_map(|_| {
                let i = rng.random_range(0..n);
                rows[i * k..(i + 1) * k].to_vec()
            })
            .collect();
        Tensor::from_slice(&v).view([b as i64, k as i64])
    };
    for _ in 0..steps {
        let pol = batch(&p_train, &mut rng);
        let exp = batch(&r_train, &mut rng).set_requires_grad(true);
        let (dp, de) = (disc.forward(&pol), disc.forward(&exp));
        let loss = crate::amp::lsgan_loss(&de, &dp)
            + crate::amp::gradient_penalty(&de, &exp) * grad_penalty;
        opt.zero_grad();
        loss.backward();
        opt.step();
    }
    tch::no_grad(|| {
        let acc = |rows: &[f32], sign: f64| {
            let n = (rows.len() / k) as i64;
            let d = disc.forward(&Tensor::from_slice(rows).view([n, k as i64]));
            (d * sign)
                .gt(0.0)
                .to_kind(Kind::Float)
                .mean(Kind::Float)
                .double_value(&[])
        };
        0.5 * (acc(&r_test, 1.0) + acc(&p_test, -1.0))
    })
}

fn normalized_pairs(pairs: &[f32], norm: &Normalizer) -> Vec<f32> {
    // The normalizer is per frame; a pair is two frames.
    let mut v = pairs.to_vec();
    norm.apply(&mut v);
    v
}

fn column(rows: &[f32], width: usize, c: usize) -> Vec<f64> {
    rows.chunks(width).map(|r| r[c] as f64).collect()
}

fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len().max(1) as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = x.iter().map(|a| (a - m).powi(2)).sum::<f64>() / n;
    (m, v.sqrt())
}

/// The best accuracy of a threshold rule `x > t` (or `x < t`) telling `a` from `b`, with the
/// two classes weighted equally.
pub fn best_threshold_accuracy(a: &[f64], b: &[f64]) -> f64 {
    let mut all: Vec<(f64, bool)> = a
        .iter()
        .map(|&x| (x, true))
        .chain(b.iter().map(|&x| (x, false)))
        .collect();
    all.sort_by(|x, y| x.0.total_cmp(&y.0));
    let (na, nb) = (a.len() as f64, b.len() as f64);
    // Sweep: below the threshold count as "b"; accuracy = (b below + a above) / 2.
    let (mut a_below, mut b_below) = (0.0, 0.0);
    let mut best: f64 = 0.5;
    let mut i = 0;
    while i < all.len() {
        let x = all[i].0;
        while i < all.len() && all[i].0 == x {
            if all[i].1 {
                a_below += 1.0;
            } else {
                b_below += 1.0;
            }
            i += 1;
        }
        let acc = 0.5 * (b_below / nb + (na - a_below) / na);
        best = best.max(acc).max(1.0 - acc);
    }
    best
}

/// One feature of the (s, s′) pair layout, policy against reference.
#[derive(Debug, Clone, serde::Serialize)]
pub struct FeatureStat {
    /// Index into the 2 × 57 pair layout (≥ 57: of s′).
    pub feature: usize,
    /// Mean and standard deviation in the feature's own units (rad, rad/s, m/s, m), before
    /// the normalizer: what the robot would have to change.
    pub policy_mean: f64,
    pub policy_std: f64,
    pub reference_mean: f64,
    pub reference_std: f64,
    /// |mean_policy − mean_reference| in normalized units (the discriminator's).
    pub shift: f64,
    /// std_policy / std_reference.
    pub std_ratio: f64,
    /// The best accuracy of a single threshold on this feature (0.5: no information).
    pub threshold_accuracy: f64,
}

/// Per-feature statistics of `policy` vs `reference` pairs (raw features, 2 × 57 wide), the
/// shift and threshold accuracy in the space `norm` maps them to. A feature the clips hold
/// nearly constant is where one threshold can tell the two apart although the gait matches.
pub fn feature_stats(policy: &[f32], reference: &[f32], norm: &Normalizer) -> Vec<FeatureStat> {
    let (p, r) = (
        normalized_pairs(policy, norm),
        normalized_pairs(reference, norm),
    );
    per_feature(policy, reference, &p, &r)
}

/// `feature_stats` from the raw pairs and their normalized copies `p`, `r`.
fn per_feature(policy: &[f32], reference: &[f32], p: &[f32], r: &[f32]) -> Vec<FeatureStat> {
    let w = 2 * AMP_FEATURE_DIM;
    (0..w)
        .map(|c| {
            let (pn, rn) = (column(p, w, c), column(r, w, c));
            let ((mp, sp), (mr, sr)) = (mean_std(&pn), mean_std(&rn));
            let ((rmp, rsp), (rmr, rsr)) = (
                mean_std(&column(policy, w, c)),
                mean_std(&column(reference, w, c)),
            );
            FeatureStat {
                feature: c,
                policy_mean: rmp,
                policy_std: rsp,
                reference_mean: rmr,
                reference_std: rsr,
                shift: (mp - mr).abs(),
                std_ratio: sp / sr.max(1e-9),
                threshold_accuracy: best_threshold_accuracy(&pn, &rn),
            }
        })
        .collect()
}

/// Per-group statistics of `policy` vs `reference` pairs (raw features), both normalized with
/// `norm` as the discriminator sees them.
pub fn compare(policy: &[f32], reference: &[f32], norm: &Normalizer) -> Vec<GroupStat> {
    let w = 2 * AMP_FEATURE_DIM;
    let p = normalized_pairs(policy, norm);
    let r = normalized_pairs(reference, norm);
    let per_feature = per_feature(policy, reference, &p, &r);
    GROUPS
        .iter()
        .map(|(name, range)| {
            let cols = drdp_motion::amp::pair_columns(range);
            let stats: Vec<&FeatureStat> = cols.iter().map(|&c| &per_feature[c]).collect();
            // Ties keep the first feature (s before s′), at least 0.5 (no information).
            let best =
                stats
                    .iter()
                    .fold((0.5, cols[0]), |(b, f), s| match s.threshold_accuracy > b {
                        true => (s.threshold_accuracy, s.feature),
                        false => (b, f),
                    });
            let k = cols.len() as f64;
            let sub = |rows: &[f32]| select_columns(rows, w, &cols);
            GroupStat {
                group: name,
                mean_shift: stats.iter().map(|s| s.shift).sum::<f64>() / k,
                std_ratio: stats.iter().map(|s| s.std_ratio).sum::<f64>() / k,
                best_threshold_accuracy: best.0,
                best_feature: best.1,
                frechet: frechet_distance(&sub(&p), &sub(&r), cols.len()),
            }
        })
        .collect()
}

/// A run's trained discriminator, loaded from a checkpoint folder's `model.safetensors`
/// (its `disc.*` tensors): what style reward the run itself gives a set of transitions.
pub struct TrainedDiscriminator {
    _vs: tch::nn::VarStore,
    disc: crate::networks::Discriminator,
    input: crate::amp::DiscInput,
}

/// How a trained discriminator scores a set of (s, s′) pairs.
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct DiscriminatorView {
    /// Mean style reward, max(0, 1 − ¼(d − 1)²): what PPO is paid for these transitions.
    pub style_reward: f64,
    /// Mean score d (LSGAN targets: +1 reference, −1 policy).
    pub score: f64,
    /// Share with d > 0: judged reference (training's accuracy counts the rest on policy
    /// samples).
    pub judged_reference: f64,
}

/// A trained discriminator's verdict on a policy's transitions beside the clips'.
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct Verdict {
    pub policy: DiscriminatorView,
    pub reference: DiscriminatorView,
}

impl TrainedDiscriminator {
    /// Scores raw `policy` and `reference` pairs (normalized with `norm`).
    pub fn verdict(
        &self,
        policy: &Transitions,
        reference: &Transitions,
        norm: &Normalizer,
    ) -> Verdict {
        Verdict {
            policy: self.view(policy, norm),
            reference: self.view(reference, norm),
        }
    }

    /// Loads the discriminator of `checkpoint` (a `checkpoint/` folder) as `amp` builds it
    /// (`disc_hidden` layers, conditioned or not).
    pub fn load(
        checkpoint: &Path,
        amp: &crate::config::AmpConfig,
    ) -> Result<TrainedDiscriminator, crate::checkpoint::CheckpointError> {
        let file = checkpoint.join("model.safetensors");
        let tensors = crate::checkpoint::read_tensors(&file)?;
        let vs = tch::nn::VarStore::new(tch::Device::Cpu);
        let input = amp.disc_input();
        let disc = drdp_nn::rng::building_to_load(|| {
            crate::networks::Discriminator::new(&vs.root(), input.width() as i64, &amp.disc_hidden)
        });
        drdp_nn::weights::copy_named(
            &tensors,
            vs.variables(),
            "AMP off in this run, or amp.disc_hidden or amp.condition_on_command differs?",
        )
        .map_err(|m| crate::checkpoint::err(&file, m))?;
        Ok(TrainedDiscriminator {
            _vs: vs,
            disc,
            input,
        })
    }

    /// Scores raw (s, s′) pairs after normalizing them with `norm` (no instance noise: the
    /// style reward is computed without it).
    pub fn view(&self, t: &Transitions, norm: &Normalizer) -> DiscriminatorView {
        let x = self.input.rows(&t.pairs, &t.commands, norm);
        let w = self.input.width();
        let n = x.len() / w;
        let d: Vec<f32> = tch::no_grad(|| {
            let t = Tensor::from_slice(&x).view([n as i64, w as i64]);
            Vec::<f32>::try_from(self.disc.forward(&t)).expect("scores")
        });
        let mean = |f: &dyn Fn(f32) -> f64| d.iter().map(|&v| f(v)).sum::<f64>() / n.max(1) as f64;
        DiscriminatorView {
            style_reward: mean(&|v| crate::amp::style_reward(v) as f64),
            score: mean(&|v| v as f64),
            judged_reference: mean(&|v| (v > 0.0) as u8 as f64),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn threshold_accuracy_is_one_for_separated_classes_and_a_half_for_equal_ones() {
        let a: Vec<f64> = (0..100).map(|i| i as f64).collect();
        let b: Vec<f64> = (0..100).map(|i| 200.0 + i as f64).collect();
        assert_eq!(best_threshold_accuracy(&a, &b), 1.0);
        assert_eq!(best_threshold_accuracy(&b, &a), 1.0);
        let acc = best_threshold_accuracy(&a, &a);
        assert!(acc <= 0.51, "{acc}");
        // Half overlapping: 75 %.
        let c: Vec<f64> = (50..150).map(|i| i as f64).collect();
        assert!((best_threshold_accuracy(&a, &c) - 0.75).abs() < 0.01);
    }

    #[test]
    fn per_feature_stats_find_the_one_feature_that_separates_and_report_raw_units() {
        // Every feature N(0, 1) on both sides but feature 70 (s′ of feature 13), which the
        // reference holds at 0 ± 0.01 and the policy at 0.1 ± 0.01: one threshold separates
        // them there, and the group's best feature is that one.
        let _g = drdp_nn::rng::hold(6);
        let w = 2 * AMP_FEATURE_DIM;
        let n = 2000;
        let draw = || Vec::<f32>::try_from(Tensor::randn([n * w as i64], tch::kind::FLOAT_CPU));
        let (mut p, mut r) = (draw().unwrap(), draw().unwrap());
        for (rp, rr) in p.chunks_mut(w).zip(r.chunks_mut(w)) {
            rp[70] = 0.1 + 0.01 * rp[70];
            rr[70] *= 0.01;
        }
        let norm = Normalizer::new(AMP_FEATURE_DIM, 10.0);
        let f = feature_stats(&p, &r, &norm);
        assert_eq!(f.len(), w);
        assert_eq!(f[70].threshold_accuracy, 1.0);
        assert!((f[70].policy_mean - 0.1).abs() < 1e-3, "{:?}", f[70]);
        assert!(f[70].reference_mean.abs() < 1e-3, "{:?}", f[70]);
        assert!((f[70].reference_std - 0.01).abs() < 1e-3, "{:?}", f[70]);
        // Normalized by std + 0.01 (the normalizer's floor).
        assert!((f[70].shift - 0.1 / 1.01).abs() < 1e-3, "{:?}", f[70]);
        let others = f.iter().filter(|s| s.feature != 70);
        assert!(others.clone().all(|s| s.threshold_accuracy < 0.56));
        assert!(others.clone().all(|s| (s.std_ratio - 1.0).abs() < 0.1));
        let joints = &compare(&p, &r, &norm)[0];
        assert_eq!((joints.group, joints.best_feature), ("joint_pos", 70));
        assert_eq!(joints.best_threshold_accuracy, 1.0);
    }

    #[test]
    fn a_probe_separates_what_differs_and_only_that() {
        // Policy and reference pairs equal in every feature but one: the probe that sees that
        // feature separates them, the one that does not stays near chance.
        let w = 2 * AMP_FEATURE_DIM;
        let n = 3000;
        // Drawn under the generator's lock, released before the probes take it themselves.
        let draw = || Vec::<f32>::try_from(Tensor::randn([n * w as i64], tch::kind::FLOAT_CPU));
        let (r, mut p) = drdp_nn::seeded(5, || (draw().unwrap(), draw().unwrap()));
        for row in p.chunks_mut(w) {
            row[3] += 3.0;
        }
        let norm = Normalizer::new(AMP_FEATURE_DIM, 10.0);
        let sees = probe_accuracy(&p, &r, &norm, &[2, 3, 4], &[32], 0.0, 300, 1);
        let blind = probe_accuracy(&p, &r, &norm, &[2, 4, 5], &[32], 0.0, 300, 1);
        assert!(sees > 0.9, "{sees}");
        assert!((blind - 0.5).abs() < 0.06, "{blind}");
    }
}
