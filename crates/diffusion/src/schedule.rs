//! DDPM noise schedules and the two samplers' update rules (DDPM ancestral, DDIM with η), as
//! in diffusers' DDPMScheduler / DDIMScheduler with epsilon (or sample) prediction and
//! `clip_sample`.
//! Coefficients are computed in f64 from the schedule; updates are pure tensor functions.
use serde::{Deserialize, Serialize};
use tch::Tensor;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BetaSchedule {
    /// Nichol & Dhariwal's cosine schedule (diffusers `squaredcos_cap_v2`).
    SquaredcosCapV2,
    /// Linear betas from 1e−4 to 0.02 (Ho et al.).
    Linear,
}

/// What the denoiser predicts (diffusers `prediction_type`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Prediction {
    /// The added noise ε (SPEC §6, DDPM).
    #[default]
    Epsilon,
    /// The clean sample x₀ directly. x̂₀ = (x_t − √(1−ᾱ) ε̂) / √ᾱ divides by √ᾱ_T ≈ 0 at the
    /// noisiest step, so an ε-model cannot sample in one step; an x₀-model can.
    Sample,
}

impl Spacing {
    pub fn parse(s: &str) -> Option<Spacing> {
        match s {
            "leading" => Some(Spacing::Leading),
            "trailing" => Some(Spacing::Trailing),
            _ => None,
        }
    }
}

/// Which training steps a k-step DDIM run visits (diffusers `timestep_spacing`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Spacing {
    /// i·(N/k) for i = k−1 … 0 (diffusers' default): k = 1 visits only t = 0 and never
    /// starts from the noise level the sample actually has.
    #[default]
    Leading,
    /// N − i·N/k − 1 for i = 0 … k−1: always starts at t = N − 1 (Lin et al. 2024).
    Trailing,
}

impl BetaSchedule {
    pub fn parse(s: &str) -> Option<BetaSchedule> {
        match s {
            "squaredcos_cap_v2" => Some(BetaSchedule::SquaredcosCapV2),
            "linear" => Some(BetaSchedule::Linear),
            _ => None,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    pub betas: Vec<f64>,
    pub alphas_cumprod: Vec<f64>,
}

impl Schedule {
    pub fn new(kind: BetaSchedule, train_steps: usize) -> Schedule {
        let t = train_steps as f64;
        let betas: Vec<f64> = match kind {
            BetaSchedule::SquaredcosCapV2 => {
                let abar = |x: f64| {
                    ((x / t + 0.008) / 1.008 * std::f64::consts::FRAC_PI_2)
                        .cos()
                        .powi(2)
                };
                (0..train_steps)
                    .map(|i| (1.0 - abar(i as f64 + 1.0) / abar(i as f64)).min(0.999))
                    .collect()
            }
            BetaSchedule::Linear => {
                if train_steps == 1 {
                    vec![1e-4]
                } else {
                    (0..train_steps)
                        .map(|i| 1e-4 + (0.02 - 1e-4) * i as f64 / (t - 1.0))
                        .collect()
                }
            }
        };
        let mut acc = 1.0;
        let alphas_cumprod = betas
            .iter()
            .map(|b| {
                acc *= 1.0 - b;
                acc
            })
            .collect();
        Schedule {
            betas,
            alphas_cumprod,
        }
    }

    pub fn train_steps(&self) -> usize {
        self.betas.len()
    }

    /// DDIM timesteps ("leading" spacing): k steps from the noisiest, e.g. 100/10 → 90, 80, …, 0.
    pub fn ddim_timesteps(&self, k: usize) -> Vec<usize> {
        self.ddim_timesteps_spaced(k, Spacing::Leading)
    }

    /// The k training steps a DDIM run visits, noisiest first.
    pub fn ddim_timesteps_spaced(&self, k: usize, spacing: Spacing) -> Vec<usize> {
        let n = self.train_steps();
        let k = k.clamp(1, n);
        match spacing {
            Spacing::Leading => {
                let ratio = n / k;
                (0..k).rev().map(|i| i * ratio).collect()
            }
            Spacing::Trailing => {
                let ratio = n as f64 / k as f64;
                (0..k)
                    .map(|i| ((n as f64 - i as f64 * ratio).round() as usize).saturating_sub(1))
                    .collect()
            }
        }
    }

    /// q(x_t | x_0) = N(√ᾱ_t x_0, (1 − ᾱ_t) I): the noisy sample for training.
    pub fn add_noise(&self, x0: &Tensor, noise: &Tensor, t: &[usize]) -> Tensor {
        let a: Vec<f32> = t
            .iter()
            .map(|&i| self.alphas_cumprod[i].sqrt() as f32)
            .collect();
        let s: Vec<f32> = t
            .iter()
            .map(|&i| (1.0 - self.alphas_cumprod[i]).sqrt() as f32)
            .collect();
        let shape = [t.len() as i64, 1, 1];
        let d = x0.device();
        x0 * Tensor::from_slice(&a).view(shape).to_device(d)
            + noise * Tensor::from_slice(&s).view(shape).to_device(d)
    }

    /// DDPM posterior q(x_{t−1} | x_t, x̂_0): (coefficient of x̂_0, coefficient of x_t, variance).
    pub fn posterior(&self, t: usize) -> (f64, f64, f64) {
        let abar = self.alphas_cumprod[t];
        let abar_prev = if t > 0 {
            self.alphas_cumprod[t - 1]
        } else {
            1.0
        };
        let beta = self.betas[t];
        let c0 = abar_prev.sqrt() * beta / (1.0 - abar);
        let ct = (1.0 - beta).sqrt() * (1.0 - abar_prev) / (1.0 - abar);
        let var = (beta * (1.0 - abar_prev) / (1.0 - abar)).max(1e-20);
        (c0, ct, var)
    }
}

/// x̂_0 from an epsilon prediction, optionally clipped to [−1, 1].
pub fn predict_x0(sched: &Schedule, x_t: &Tensor, eps: &Tensor, t: usize, clip: bool) -> Tensor {
    let abar = sched.alphas_cumprod[t];
    let x0 = (x_t - eps * (1.0 - abar).sqrt()) / abar.sqrt();
    if clip {
        x0.clamp(-1.0, 1.0)
    } else {
        x0
    }
}

/// (x̂₀, ε̂) from the denoiser's output at step t, whatever it predicts; x̂₀ clipped to
/// [−1, 1] with `clip`. The update rules take both.
pub fn x0_and_eps(
    sched: &Schedule,
    x_t: &Tensor,
    out: Tensor,
    t: usize,
    prediction: Prediction,
    clip: bool,
) -> (Tensor, Tensor) {
    match prediction {
        Prediction::Epsilon => (predict_x0(sched, x_t, &out, t, clip), out),
        Prediction::Sample => {
            let x0 = if clip { out.clamp(-1.0, 1.0) } else { out };
            let eps = eps_from_x0(sched, x_t, &x0, t);
            (x0, eps)
        }
    }
}

/// The ε that, with `x_t`, gives `x0` at step t: (x_t − √ᾱ x₀) / √(1 − ᾱ). Turns a sample
/// prediction into the ε the update rules take.
pub fn eps_from_x0(sched: &Schedule, x_t: &Tensor, x0: &Tensor, t: usize) -> Tensor {
    let abar = sched.alphas_cumprod[t];
    (x_t - x0 * abar.sqrt()) / (1.0 - abar).max(1e-12).sqrt()
}

/// One DDPM ancestral step t → t−1 ("fixed_small" variance); `noise` ~ N(0, I).
pub fn ddpm_step(
    sched: &Schedule,
    x_t: &Tensor,
    eps: &Tensor,
    t: usize,
    noise: &Tensor,
    clip: bool,
) -> Tensor {
    let x0 = predict_x0(sched, x_t, eps, t, clip);
    let (c0, ct, var) = sched.posterior(t);
    let mean = x0 * c0 + x_t * ct;
    if t > 0 {
        mean + noise * var.sqrt()
    } else {
        mean
    }
}

/// One DDIM step t → prev (prev = None: to ᾱ = 1, the clean sample), with stochasticity η.
pub fn ddim_step(
    sched: &Schedule,
    x_t: &Tensor,
    eps: &Tensor,
    t: usize,
    prev: Option<usize>,
    eta: f64,
    noise: Option<&Tensor>,
    clip: bool,
) -> Tensor {
    let x0 = predict_x0(sched, x_t, eps, t, clip);
    ddim_step_from_x0(sched, &x0, eps, t, prev, eta, noise)
}

/// The DDIM update from a predicted clean sample `x0` and the matching `eps`.
pub fn ddim_step_from_x0(
    sched: &Schedule,
    x0: &Tensor,
    eps: &Tensor,
    t: usize,
    prev: Option<usize>,
    eta: f64,
    noise: Option<&Tensor>,
) -> Tensor {
    let abar = sched.alphas_cumprod[t];
    let abar_prev = prev.map_or(1.0, |p| sched.alphas_cumprod[p]);
    let sigma =
        eta * ((1.0 - abar_prev) / (1.0 - abar)).sqrt() * (1.0 - abar / abar_prev).max(0.0).sqrt();
    let dir = eps * (1.0 - abar_prev - sigma * sigma).max(0.0).sqrt();
    let mut x = x0 * abar_prev.sqrt() + dir;
    if let (true, Some(z)) = (sigma > 0.0, noise) {
        x = x + z * sigma;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9 * (1.0 + b.abs())
    }

    #[test]
    fn ddim_spacings() {
        let s = Schedule::new(BetaSchedule::SquaredcosCapV2, 50);
        assert_eq!(s.ddim_timesteps_spaced(1, Spacing::Leading), vec![0]);
        assert_eq!(s.ddim_timesteps_spaced(1, Spacing::Trailing), vec![49]);
        assert_eq!(s.ddim_timesteps_spaced(2, Spacing::Trailing), vec![49, 24]);
        assert_eq!(
            s.ddim_timesteps_spaced(5, Spacing::Leading),
            vec![40, 30, 20, 10, 0]
        );
        assert_eq!(
            s.ddim_timesteps_spaced(5, Spacing::Trailing),
            vec![49, 39, 29, 19, 9]
        );
    }

    #[test]
    fn eps_from_x0_inverts_predict_x0() {
        let s = Schedule::new(BetaSchedule::SquaredcosCapV2, 50);
        let x0 = Tensor::from_slice(&[0.3f32, -0.7, 0.9]);
        let xt = Tensor::from_slice(&[1.2f32, -0.4, 0.1]);
        for t in [0usize, 20, 45] {
            let eps = eps_from_x0(&s, &xt, &x0, t);
            let back = predict_x0(&s, &xt, &eps, t, false);
            let err = (back - &x0).abs().max().double_value(&[]);
            assert!(err < 1e-4, "t {t}: {err}");
        }
    }

    #[test]
    fn cosine_alphas_cumprod_follow_the_closed_form() {
        let s = Schedule::new(BetaSchedule::SquaredcosCapV2, 100);
        let f = |t: f64| {
            ((t / 100.0 + 0.008) / 1.008 * std::f64::consts::FRAC_PI_2)
                .cos()
                .powi(2)
        };
        // ᾱ_t = f(t+1)/f(0) while no beta is capped.
        for t in [0usize, 10, 50, 90] {
            assert!(
                close(s.alphas_cumprod[t], f(t as f64 + 1.0) / f(0.0)),
                "t {t}"
            );
        }
        // The last beta is capped at 0.999.
        assert_eq!(s.betas[99], 0.999);
        let l = Schedule::new(BetaSchedule::Linear, 10);
        assert!(close(l.betas[0], 1e-4) && close(l.betas[9], 0.02));
        assert!(close(
            l.alphas_cumprod[1],
            (1.0 - 1e-4) * (1.0 - (1e-4 + 0.0199 / 9.0))
        ));
    }

    #[test]
    fn posterior_matches_hand_computation() {
        let s = Schedule::new(BetaSchedule::Linear, 10);
        let t = 5;
        let (abar, abar_p, b) = (s.alphas_cumprod[5], s.alphas_cumprod[4], s.betas[5]);
        let (c0, ct, var) = s.posterior(t);
        assert!(close(c0, abar_p.sqrt() * b / (1.0 - abar)));
        assert!(close(ct, (1.0 - b).sqrt() * (1.0 - abar_p) / (1.0 - abar)));
        assert!(close(var, b * (1.0 - abar_p) / (1.0 - abar)));
        // The posterior mean of a noised x0 with the true noise is a convex mix pulling to x0.
        let x0 = Tensor::from_slice(&[0.5f32]).view([1, 1, 1]);
        let eps = Tensor::from_slice(&[-0.3f32]).view([1, 1, 1]);
        let xt = s.add_noise(&x0, &eps, &[t]);
        let zero = Tensor::zeros_like(&xt);
        let mean = ddpm_step(&s, &xt, &eps, t, &zero, false).double_value(&[0, 0, 0]);
        let want = c0 * 0.5 + ct * xt.double_value(&[0, 0, 0]);
        assert!((mean - want).abs() < 1e-6);
    }

    #[test]
    fn ddim_with_true_noise_recovers_the_clean_sample() {
        let s = Schedule::new(BetaSchedule::SquaredcosCapV2, 100);
        assert_eq!(
            s.ddim_timesteps(10),
            vec![90, 80, 70, 60, 50, 40, 30, 20, 10, 0]
        );
        let x0 = Tensor::from_slice(&[0.4f32, -0.7]).view([1, 1, 2]);
        let eps = Tensor::from_slice(&[1.2f32, 0.3]).view([1, 1, 2]);
        let x = s.add_noise(&x0, &eps, &[90]);
        // η = 0, the exact noise: x_prev = √ᾱ_prev x0 + √(1 − ᾱ_prev) ε.
        let prev = ddim_step(&s, &x, &eps, 90, Some(80), 0.0, None, false);
        let want = s.add_noise(&x0, &eps, &[80]);
        assert!((prev - want).abs().max().double_value(&[]) < 1e-5);
        let last = ddim_step(&s, &x, &eps, 90, None, 0.0, None, false);
        assert!((last - &x0).abs().max().double_value(&[]) < 1e-4);
        // Clipping keeps x̂0 inside [−1, 1].
        let big = Tensor::from_slice(&[5.0f32]).view([1, 1, 1]);
        let x0c = predict_x0(&s, &big, &Tensor::zeros_like(&big), 0, true);
        assert_eq!(x0c.double_value(&[0, 0, 0]), 1.0);
    }
}
