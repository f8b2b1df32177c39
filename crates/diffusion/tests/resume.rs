//! Exact resume: 12 steps in one go equal 5 steps, a save, a fresh trainer loading the state,
//! and 7 more — weights, EMA and losses bit for bit. A different config is refused.
use drdp_data::reader::Dataset;
use drdp_diffusion::model::ModelConfig;
use drdp_diffusion::trainer::{TrainConfig, Trainer};
use drdp_sim::{ACTION_DIM, OBS_DIM};
use std::collections::BTreeMap;

fn data() -> Dataset {
    let frames = 60;
    let col = |dim: usize, k: usize| -> (usize, Vec<f32>) {
        (
            dim,
            (0..frames * dim)
                .map(|i| ((i * k % 17) as f32) / 17.0 - 0.5)
                .collect(),
        )
    };
    let mut columns = BTreeMap::new();
    columns.insert("observation.state".to_string(), col(OBS_DIM, 31));
    columns.insert("action".to_string(), col(ACTION_DIM, 7));
    columns.insert("observation.command".to_string(), col(3, 3));
    Dataset {
        columns,
        episode_ends: vec![25, 60],
        sources: vec![],
        control: None,
    }
}

fn cfg() -> TrainConfig {
    TrainConfig {
        model: ModelConfig {
            d_model: 32,
            heads: 4,
            layers: 1,
            ff_dim: 64,
            dropout: 0.1,
            ..ModelConfig::default()
        },
        diffusion_steps: 10,
        batch: 8,
        steps: 12,
        warmup_steps: 2,
        seed: 3,
        ..TrainConfig::default()
    }
}

fn flat(t: &Trainer) -> Vec<f32> {
    let mut out = Vec::new();
    for (_, s) in &t.ema.shadow {
        out.extend(Vec::<f32>::try_from(&s.flatten(0, -1)).unwrap());
    }
    let mut vars: Vec<_> = t.vs.variables().into_iter().collect();
    vars.sort_by(|a, b| a.0.cmp(&b.0));
    for (_, v) in vars {
        out.extend(Vec::<f32>::try_from(&v.detach().flatten(0, -1)).unwrap());
    }
    out
}

#[test]
fn resumed_training_equals_an_uninterrupted_run() {
    tch::set_num_threads(1);
    let d = data();
    let mut a = Trainer::new(cfg(), d.clone()).unwrap();
    let la: Vec<f64> = (0..12).map(|_| a.train_step()).collect();

    let dir = std::env::temp_dir().join(format!("drdp-dp-resume-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut b = Trainer::new(cfg(), d.clone()).unwrap();
    let mut lb: Vec<f64> = (0..5).map(|_| b.train_step()).collect();
    b.save_state(&dir).unwrap();
    drop(b);
    let mut c = Trainer::new(cfg(), d.clone()).unwrap();
    assert!(Trainer::has_state(&dir));
    c.load_state(&dir).unwrap();
    assert_eq!(c.step, 5);
    lb.extend((0..7).map(|_| c.train_step()));
    assert_eq!(la, lb);
    assert_eq!(flat(&a), flat(&c));

    let mut other = cfg();
    other.learning_rate = 1e-3;
    let mut x = Trainer::new(other, d.clone()).unwrap();
    let e = x.load_state(&dir).unwrap_err().to_string();
    assert!(e.contains("different training config"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
