//! A real learning test, kept fast: PPO must learn a contextual continuous-control task
//! (action a*(x) = (x₀, −x₁) for a random context x) within a bounded number of steps.
use drdp_rl::config::PpoConfig;
use drdp_rl::learner::Learner;
use drdp_rl::storage::RolloutStorage;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

fn target(x: &[f32]) -> [f32; 2] {
    [x[0], -x[1]]
}

fn mse_of_mean(learner: &Learner, rng: &mut ChaCha8Rng) -> f32 {
    let xs: Vec<f32> = (0..256).map(|_| rng.random_range(-1.0..1.0)).collect();
    let mu = learner.mean_actions(&xs);
    xs.chunks(2)
        .zip(mu.chunks(2))
        .map(|(x, m)| {
            let t = target(x);
            (m[0] - t[0]).powi(2) + (m[1] - t[1]).powi(2)
        })
        .sum::<f32>()
        / 128.0
}

#[test]
fn ppo_learns_a_contextual_control_task() {
    tch::set_num_threads(1);
    let cfg = PpoConfig {
        num_envs: 64,
        steps_per_env: 8,
        hidden: vec![32, 32],
        learning_rate: 3e-3,
        entropy_coef: 0.0,
        init_noise_std: 0.5,
        ..PpoConfig::default()
    };
    let mut learner = Learner::new(2, 2, 2, &cfg, None, 0);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut eval_rng = ChaCha8Rng::seed_from_u64(1);
    let before = mse_of_mean(&learner, &mut eval_rng);
    let mut st = RolloutStorage::new(cfg.steps_per_env, cfg.num_envs, 2, 2, 2);
    for _ in 0..60 {
        st.clear();
        for _ in 0..cfg.steps_per_env {
            let obs: Vec<f32> = (0..cfg.num_envs * 2)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect();
            let noise: Vec<f32> = (0..cfg.num_envs * 2)
                .map(|_| StandardNormal.sample(&mut rng))
                .collect();
            let out = learner.act(&obs, &obs, &noise);
            let rewards: Vec<f32> = obs
                .chunks(2)
                .zip(out.actions.chunks(2))
                .map(|(x, a)| {
                    let t = target(x);
                    -((a[0] - t[0]).powi(2) + (a[1] - t[1]).powi(2))
                })
                .collect();
            st.push(
                &obs,
                &obs,
                &out.actions,
                &out.log_probs,
                &out.values,
                &out.means,
                &rewards,
                &vec![1u8; cfg.num_envs],
            );
        }
        st.compute_returns(
            &vec![0.0; cfg.num_envs],
            cfg.gamma as f32,
            cfg.lambda as f32,
        );
        learner.update(&st, &mut rng, None);
    }
    let after = mse_of_mean(&learner, &mut eval_rng);
    assert!(before > 0.3, "untrained error {before}");
    assert!(after < 0.05, "PPO did not learn: error {before} → {after}");
}
