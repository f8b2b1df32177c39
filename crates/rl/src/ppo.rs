//! The PPO objective (rsl_rl): clipped surrogate, clipped value loss, entropy bonus, and the
//! KL-adaptive learning rate. Pure functions over tensors; the update loop is in `learner`,
//! the rollout around it in `runner`.
use tch::{Kind, Tensor};

pub struct PpoLoss {
    pub total: Tensor,
    pub surrogate: f64,
    pub value: f64,
    pub entropy: f64,
}

/// Loss of one minibatch (all inputs `[B]`).
#[allow(clippy::too_many_arguments)]
pub fn ppo_loss(
    log_prob: &Tensor,
    old_log_prob: &Tensor,
    advantages: &Tensor,
    values: &Tensor,
    old_values: &Tensor,
    returns: &Tensor,
    entropy: &Tensor,
    clip: f64,
    value_coef: f64,
    entropy_coef: f64,
    clipped_value: bool,
) -> PpoLoss {
    let surrogate = clipped_surrogate(log_prob, old_log_prob, advantages, clip);
    let value_loss = if clipped_value {
        let clipped = old_values + (values - old_values).clamp(-clip, clip);
        let a = (values - returns).square();
        let b = (clipped - returns).square();
        a.maximum(&b).mean(Kind::Float)
    } else {
        (returns - values).square().mean(Kind::Float)
    };
    let ent = entropy.mean(Kind::Float);
    let total = &surrogate + &value_loss * value_coef - &ent * entropy_coef;
    PpoLoss {
        surrogate: surrogate.double_value(&[]),
        value: value_loss.double_value(&[]),
        entropy: ent.double_value(&[]),
        total,
    }
}

/// PPO's clipped surrogate (to minimize): mean of max(−A·ρ, −A·clip(ρ, 1 ± ε)), ρ the
/// probability ratio of the new policy to the one that the log-probabilities came from.
pub fn clipped_surrogate(
    log_prob: &Tensor,
    old_log_prob: &Tensor,
    advantages: &Tensor,
    clip: f64,
) -> Tensor {
    per_sample_surrogate(log_prob, old_log_prob, advantages, clip).mean(Kind::Float)
}

/// max(−A·ρ, −A·clip(ρ, 1 ± ε)) per sample.
fn per_sample_surrogate(
    log_prob: &Tensor,
    old_log_prob: &Tensor,
    advantages: &Tensor,
    clip: f64,
) -> Tensor {
    let ratio = (log_prob - old_log_prob).exp();
    let s1 = -advantages * &ratio;
    let s2 = -advantages * ratio.clamp(1.0 - clip, 1.0 + clip);
    s1.maximum(&s2)
}

/// The clipped surrogate with dual clip (Ye et al. 2020): for a negative advantage the loss
/// per sample is also capped at −c·A, so a ratio far above 1 cannot blow it up. Needed where
/// the transitions did not come from the old policy (the mirrored ones: a mirrored action can
/// be very unlikely under it, and the first step then sends the ratio to thousands).
pub fn dual_clipped_surrogate(
    log_prob: &Tensor,
    old_log_prob: &Tensor,
    advantages: &Tensor,
    clip: f64,
    cap: f64,
) -> Tensor {
    let clipped = per_sample_surrogate(log_prob, old_log_prob, advantages, clip);
    let capped = clipped.minimum(&(-advantages * cap));
    capped
        .where_self(&advantages.lt(0.0), &clipped)
        .mean(Kind::Float)
}

/// Mean KL(old ‖ new) between diagonal Gaussians; inputs `[B, A]` (log-std broadcast).
pub fn gaussian_kl(old_mu: &Tensor, old_log_std: &Tensor, mu: &Tensor, log_std: &Tensor) -> f64 {
    let kl = (log_std - old_log_std)
        + ((old_log_std * 2.0).exp() + (old_mu - mu).square()) / ((log_std * 2.0).exp() * 2.0)
        - 0.5;
    kl.sum_dim_intlist(-1, false, Kind::Float)
        .mean(Kind::Float)
        .double_value(&[])
}

/// rsl_rl's schedule: KL above 2× target → lr / 1.5, below half → lr × 1.5, within [1e−5, 1e−2].
pub fn adapt_learning_rate(lr: f64, kl: f64, target: f64) -> f64 {
    if kl > 2.0 * target {
        (lr / 1.5).max(1e-5)
    } else if kl < 0.5 * target && kl > 0.0 {
        (lr * 1.5).min(1e-2)
    } else {
        lr
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(v: &[f32]) -> Tensor {
        Tensor::from_slice(v)
    }

    #[test]
    fn dual_clip_caps_a_negative_advantage_at_a_large_ratio() {
        // Ratios e¹⁰ (A −1), e^{−0.5} ≈ 0.6065 (A −1), e^{1.6} (A +1); clip 0.2, cap 3.
        let lp = t(&[10.0, -0.5, 1.6]);
        let old = t(&[0.0, 0.0, 0.0]);
        let adv = t(&[-1.0, -1.0, 1.0]);
        let per = |lp: f32, a: f32| {
            let one = dual_clipped_surrogate(&t(&[lp]), &t(&[0.0]), &t(&[a]), 0.2, 3.0);
            one.double_value(&[])
        };
        // e¹⁰ ≈ 22026 capped at 3; max(0.6065, 0.8) = 0.8 under the cap; max(−4.95, −1.2).
        assert!((per(10.0, -1.0) - 3.0).abs() < 1e-5);
        assert!((per(-0.5, -1.0) - 0.8).abs() < 1e-5);
        assert!((per(1.6, 1.0) + 1.2).abs() < 1e-5);
        let mean = dual_clipped_surrogate(&lp, &old, &adv, 0.2, 3.0).double_value(&[]);
        assert!((mean - (3.0 + 0.8 - 1.2) / 3.0).abs() < 1e-5, "{mean}");
        // Without the cap the first sample alone is e¹⁰.
        let plain = clipped_surrogate(&t(&[10.0]), &t(&[0.0]), &t(&[-1.0]), 0.2);
        assert!(plain.double_value(&[]) > 2e4);
    }

    #[test]
    fn loss_matches_hand_computed_values() {
        // Two samples. Ratios e^{0.5} ≈ 1.6487 (clipped to 1.2) and e^{−0.5} ≈ 0.6065 (to 0.8).
        let lp = t(&[0.5, -0.5]);
        let old = t(&[0.0, 0.0]);
        let adv = t(&[1.0, -1.0]);
        let l = ppo_loss(
            &lp,
            &old,
            &adv,
            &t(&[1.0, 0.0]),
            &t(&[0.5, 0.0]),
            &t(&[2.0, 1.0]),
            &t(&[0.3, 0.3]),
            0.2,
            0.5,
            0.01,
            true,
        );
        // Sample 1: max(−1.6487, −1.2) = −1.2. Sample 2: max(0.6065, 0.8) = 0.8. Mean −0.2.
        assert!((l.surrogate + 0.2).abs() < 1e-5, "{}", l.surrogate);
        // Values: sample 1 unclipped (1−2)² = 1, clipped 0.5+0.2=0.7 → (0.7−2)² = 1.69 → 1.69;
        // sample 2: (0−1)² = 1 both → mean 1.345.
        assert!((l.value - 1.345).abs() < 1e-5, "{}", l.value);
        let total = l.total.double_value(&[]);
        assert!((total - (-0.2 + 0.5 * 1.345 - 0.01 * 0.3)).abs() < 1e-5);
    }

    #[test]
    fn kl_of_identical_gaussians_is_zero_and_lr_adapts() {
        let mu = Tensor::zeros(&[3, 2], (Kind::Float, tch::Device::Cpu));
        let ls = Tensor::zeros(&[2], (Kind::Float, tch::Device::Cpu));
        assert!(gaussian_kl(&mu, &ls, &mu, &ls).abs() < 1e-9);
        // KL(N(0,1) ‖ N(1,1)) = 0.5 per dim.
        let kl = gaussian_kl(&mu, &ls, &(&mu + 1.0), &ls);
        assert!((kl - 1.0).abs() < 1e-6);
        assert!((adapt_learning_rate(1e-3, 0.05, 0.01) - 1e-3 / 1.5).abs() < 1e-12);
        assert!((adapt_learning_rate(1e-3, 0.001, 0.01) - 1.5e-3).abs() < 1e-12);
        assert_eq!(adapt_learning_rate(1e-3, 0.01, 0.01), 1e-3);
    }
}
