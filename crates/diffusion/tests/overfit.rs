//! A tiny dataset is overfitted to near-zero loss by the trainer (windows, normalization,
//! AdamW with warm-up, EMA all in the loop).
use drdp_data::reader::Dataset;
use drdp_diffusion::model::ModelConfig;
use drdp_diffusion::trainer::{TrainConfig, Trainer};
use std::collections::BTreeMap;

#[test]
fn tiny_dataset_is_overfitted() {
    tch::set_num_threads(2);
    // Two episodes of 12 frames; actions a deterministic function of the state.
    let frames = 24;
    let state: Vec<f32> = (0..frames * 4)
        .map(|i| ((i * 37 % 17) as f32) / 17.0)
        .collect();
    let action: Vec<f32> = (0..frames)
        .flat_map(|f| [state[f * 4] - state[f * 4 + 1], 0.5 * state[f * 4 + 2]])
        .collect();
    let command = vec![0.3f32; frames * 3];
    let mut columns = BTreeMap::new();
    columns.insert("observation.state".to_string(), (4, state));
    columns.insert("action".to_string(), (2, action));
    columns.insert("observation.command".to_string(), (3, command));
    let data = Dataset {
        columns,
        episode_ends: vec![12, 24],
        sources: vec![],
        control: None,
    };
    let cfg = TrainConfig {
        model: ModelConfig {
            obs_dim: 4,
            act_dim: 2,
            cmd_dim: 3,
            n_obs: 2,
            horizon: 4,
            d_model: 64,
            heads: 4,
            layers: 2,
            ff_dim: 128,
            dropout: 0.0,
        },
        diffusion_steps: 20,
        batch: 64,
        steps: 1500,
        learning_rate: 2e-3,
        warmup_steps: 20,
        ..TrainConfig::default()
    };
    let mut t = Trainer::new(cfg, data).unwrap();
    let first = t.train_step();
    let mut last = vec![];
    for _ in 0..1499 {
        last.push(t.train_step());
    }
    let tail = last[last.len() - 50..].iter().sum::<f64>() / 50.0;
    assert!(first > 0.5, "initial loss {first}");
    assert!(tail < 0.05, "loss did not approach zero: {first} → {tail}");
}
