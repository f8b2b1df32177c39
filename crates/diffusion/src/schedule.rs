//! DDPM noise schedules and the two samplers' update rules (DDPM ancestral, DDIM with η), as
//! in diffusers' DDPMScheduler / DDIMScheduler with epsilon prediction and `clip_sample`.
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
        let n = self.train_steps();
        let k = k.clamp(1, n);
        let ratio = n / k;
        (0..k).rev().map(|i| i * ratio).collect()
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
    let abar = sched.alphas_cumprod[t];
    let abar_prev = prev.map_or(1.0, |p| sched.alphas_cumprod[p]);
    let x0 = predict_x0(sched, x_t, eps, t, clip);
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
