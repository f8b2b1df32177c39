//! PPO's exploration noise, per env and action dimension: white (rsl_rl's), or AR(1) in time,
//! n_t = ρ·n_{t−1} + √(1 − ρ²)·ε_t. Either way the unit noise is N(0, 1) at every step, so
//! the policy's per-step Gaussian likelihood (and PPO's ratio) is unchanged; with ρ > 0 it is
//! smooth from step to step instead of a 50 Hz jitter on the PD targets — a jitter no
//! reference clip has, and one the AMP discriminator sees in every (s, s′) transition
//! (BENCHMARKS.md, "What the runs' own discriminators pay").
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

pub struct ExplorationNoise {
    rho: f32,
    dim: usize,
    /// The last step's noise, `[envs][dim]`.
    state: Vec<f32>,
    /// Envs whose next noise is drawn afresh (a new episode, or every env after a restart).
    fresh: Vec<bool>,
}

impl ExplorationNoise {
    pub fn new(envs: usize, dim: usize, rho: f64) -> ExplorationNoise {
        assert!(
            (0.0..1.0).contains(&rho),
            "noise correlation {rho} outside [0, 1)"
        );
        ExplorationNoise {
            rho: rho as f32,
            dim,
            state: vec![0.0; envs * dim],
            fresh: vec![true; envs],
        }
    }

    /// The next step's unit noise of every env, `[envs][dim]`. Draws envs·dim standard
    /// normals from `rng` whatever ρ, in the same order, so ρ = 0 is the white noise bit for
    /// bit; written in place (this runs at every rollout step).
    pub fn next(&mut self, rng: &mut impl Rng) -> &[f32] {
        let rho = self.rho;
        let keep = (1.0 - rho * rho).sqrt();
        for (prev, fresh) in self.state.chunks_mut(self.dim).zip(self.fresh.iter_mut()) {
            // One draw per element in the same order either way (a resumed run is exact);
            // the branch is per env, not per element.
            if *fresh || rho == 0.0 {
                prev.iter_mut()
                    .for_each(|p| *p = StandardNormal.sample(rng));
            } else {
                for p in prev.iter_mut() {
                    let e: f32 = StandardNormal.sample(rng);
                    *p = rho * *p + keep * e;
                }
            }
            *fresh = false;
        }
        &self.state
    }

    /// Env `e` begins a new episode: its next noise is independent of the last.
    pub fn new_episode(&mut self, e: usize) {
        self.fresh[e] = true;
    }

    /// Every env restarts (at a checkpoint, and so on resume: a resumed run is exact).
    pub fn restart(&mut self) {
        self.fresh.iter_mut().for_each(|f| *f = true);
    }
}

/// A policy acting with white exploration noise N(0, σ²) on top of its mean actions — the
/// actions a training rollout takes (`drdp expert eval --action-noise σ`). Why: a policy's
/// mean actions and its noisy ones can do different things (the turn probe's mean actions
/// stand under turn commands while its training yaw term says the noisy rollouts turn), and
/// evaluations see only the mean unless asked.
pub struct NoisyPolicy<P> {
    inner: P,
    sigma: f32,
    rng: rand_chacha::ChaCha8Rng,
}

impl<P: drdp_sim::BatchPolicy> NoisyPolicy<P> {
    pub fn new(inner: P, sigma: f32, seed: u64) -> NoisyPolicy<P> {
        use rand::SeedableRng;
        NoisyPolicy {
            inner,
            sigma,
            rng: rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x4E01_5E00),
        }
    }
}

impl<P: drdp_sim::BatchPolicy> drdp_sim::BatchPolicy for NoisyPolicy<P> {
    fn act(&mut self, obs: &[f32], privileged: &[f32], actions: &mut [f32]) {
        self.inner.act(obs, privileged, actions);
        // White noise: the draws `ExplorationNoise` makes at ρ = 0, in the same order.
        for a in actions.iter_mut() {
            let z: f32 = StandardNormal.sample(&mut self.rng);
            *a += self.sigma * z;
        }
    }
    fn reset_env(&mut self, env: usize) {
        self.inner.reset_env(env);
    }
    fn name(&self) -> String {
        format!("{}+noise{}", self.inner.name(), self.sigma)
    }
    fn control(&self) -> Option<drdp_sim::config::ControlConfig> {
        self.inner.control()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use drdp_sim::BatchPolicy;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Acts 0.5 everywhere.
    struct Half;
    impl BatchPolicy for Half {
        fn act(&mut self, _obs: &[f32], _privileged: &[f32], actions: &mut [f32]) {
            actions.iter_mut().for_each(|a| *a = 0.5);
        }
        fn name(&self) -> String {
            "half".into()
        }
    }

    #[test]
    fn noisy_policy_adds_sigma_times_white_noise_reproducibly() {
        let dim = drdp_sim::ACTION_DIM;
        let (envs, steps) = (8, 2000);
        let run = |sigma: f32, seed: u64| {
            let mut p = NoisyPolicy::new(Half, sigma, seed);
            let mut out = Vec::new();
            let mut a = vec![0.0f32; envs * dim];
            for _ in 0..steps {
                p.act(&[], &[], &mut a);
                out.extend_from_slice(&a);
            }
            out
        };
        let a = run(0.3, 1);
        assert_eq!(a, run(0.3, 1), "same seed, same actions");
        assert_ne!(a, run(0.3, 2));
        let n = a.len() as f64;
        let mean = a.iter().map(|&x| x as f64).sum::<f64>() / n;
        let var = a.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / n;
        assert!((mean - 0.5).abs() < 0.005, "mean {mean}");
        assert!((var.sqrt() - 0.3).abs() < 0.005, "std {}", var.sqrt());
        assert!(run(0.0, 1).iter().all(|&x| x == 0.5), "σ 0 is the mean");
    }

    /// Variance and lag-1 autocorrelation of one env's noise over `steps` steps.
    fn moments(rho: f64, steps: usize) -> (f64, f64) {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut n = ExplorationNoise::new(2, 3, rho);
        let xs: Vec<f64> = (0..steps).map(|_| n.next(&mut rng)[4] as f64).collect();
        let var = xs.iter().map(|x| x * x).sum::<f64>() / steps as f64;
        let lag1 = xs.windows(2).map(|w| w[0] * w[1]).sum::<f64>() / (steps - 1) as f64;
        (var, lag1 / var)
    }

    #[test]
    fn unit_variance_and_the_asked_correlation() {
        let (var, corr) = moments(0.9, 200_000);
        assert!((var - 1.0).abs() < 0.05, "variance {var}");
        assert!((corr - 0.9).abs() < 0.01, "lag-1 correlation {corr}");
        let (var, corr) = moments(0.0, 200_000);
        assert!(
            (var - 1.0).abs() < 0.02 && corr.abs() < 0.01,
            "{var} {corr}"
        );
    }

    #[test]
    fn white_noise_is_the_plain_draws_and_a_new_episode_forgets() {
        let mut a = ChaCha8Rng::seed_from_u64(5);
        let mut b = a.clone();
        let plain: Vec<f32> = (0..6).map(|_| StandardNormal.sample(&mut b)).collect();
        assert_eq!(ExplorationNoise::new(2, 3, 0.0).next(&mut a), &plain[..]);

        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut n = ExplorationNoise::new(2, 3, 0.9);
        let first = n.next(&mut rng).to_vec();
        let mut peek = rng.clone();
        let eps: Vec<f32> = (0..6).map(|_| StandardNormal.sample(&mut peek)).collect();
        n.new_episode(1);
        let second = n.next(&mut rng).to_vec();
        // Env 0 carries its noise on; env 1 starts afresh.
        let keep = (1.0f32 - 0.81).sqrt();
        assert!((second[0] - (0.9 * first[0] + keep * eps[0])).abs() < 1e-6);
        assert_eq!(&second[3..], &eps[3..]);
    }
}
