//! The policy uses its conditioning: on data where the action is a fixed function of the current
//! observation, the trained policy's actions (through the whole train → checkpoint → DpPolicy
//! path) track that function far better than the mean action does. (With longer histories and
//! horizons the same toy needs ~3× more steps before attention finds the current frame — a
//! plateau, then a sudden drop — so the test keeps both at 1 to stay fast.)
use drdp_data::reader::Dataset;
use drdp_diffusion::model::ModelConfig;
use drdp_diffusion::policy::{save_checkpoint, DpPolicy};
use drdp_diffusion::trainer::{TrainConfig, Trainer};
use drdp_sim::{BatchPolicy, ACTION_DIM, OBS_DIM};
use rand::{Rng, SeedableRng};
use std::collections::BTreeMap;

fn target(o: &[f32]) -> Vec<f32> {
    (0..ACTION_DIM)
        .map(|j| (o[j] - 0.5 * o[j + 20]).tanh())
        .collect()
}

#[test]
fn actions_follow_the_observation() {
    tch::set_num_threads(2);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let frames = 4000;
    let obs: Vec<f32> = (0..frames * OBS_DIM)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let act: Vec<f32> = obs.chunks(OBS_DIM).flat_map(target).collect();
    let cmd: Vec<f32> = (0..frames * 3)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let mut columns = BTreeMap::new();
    columns.insert("observation.state".to_string(), (OBS_DIM, obs.clone()));
    columns.insert("action".to_string(), (ACTION_DIM, act.clone()));
    columns.insert("observation.command".to_string(), (3, cmd));
    let data = Dataset {
        columns,
        episode_ends: (1..=40).map(|k| k * 100).collect(),
        sources: vec![],
        control: None,
    };
    let cfg = TrainConfig {
        model: ModelConfig {
            d_model: 64,
            heads: 4,
            layers: 2,
            ff_dim: 128,
            n_obs: 1,
            horizon: 1,
            ..ModelConfig::default()
        },
        diffusion_steps: 50,
        batch: 128,
        steps: 1500,
        warmup_steps: 50,
        learning_rate: 1e-3,
        ..TrainConfig::default()
    };
    let mut t = Trainer::new(cfg, data).unwrap();
    for _ in 0..1500 {
        t.train_step();
    }
    let dir = std::env::temp_dir().join(format!("drdp-dp-cond-{}", std::process::id()));
    save_checkpoint(&t, &dir).unwrap();
    let mut p = DpPolicy::load(&dir, 10, 1, 0).unwrap();
    // Fresh observations, one env per row, each its first step.
    let n = 64;
    let test: Vec<f32> = (0..n * OBS_DIM)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let mut out = vec![0.0f32; n * ACTION_DIM];
    p.act(&test, &[], &mut out);
    let (mut err, mut base) = (0.0f64, 0.0f64);
    for (e, o) in test.chunks(OBS_DIM).enumerate() {
        for (j, want) in target(o).into_iter().enumerate() {
            err += ((out[e * ACTION_DIM + j] - want) as f64).powi(2);
            base += (want as f64).powi(2); // the mean action is ≈ 0
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert!(
        err < 0.3 * base,
        "policy error {err:.2} vs mean-action error {base:.2}"
    );
}
