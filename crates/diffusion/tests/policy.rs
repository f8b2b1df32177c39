//! The diffusion policy's checkpoint round trip gives identical actions for the same seed,
//! and it drives the H1 vector env with a receding horizon.
use drdp_data::reader::Dataset;
use drdp_diffusion::model::ModelConfig;
use drdp_diffusion::policy::{save_checkpoint, DpPolicy};
use drdp_diffusion::trainer::{TrainConfig, Trainer};
use drdp_sim::{
    default_assets_dir, BatchPolicy, EnvShared, SimConfig, VecEnv, ACTION_DIM, OBS_DIM,
};
use std::collections::BTreeMap;

#[test]
fn checkpoint_round_trip_and_control() {
    tch::set_num_threads(1);
    let frames = 40;
    let state: Vec<f32> = (0..frames * OBS_DIM)
        .map(|i| ((i * 31 % 23) as f32) / 23.0 - 0.5)
        .collect();
    let action: Vec<f32> = (0..frames * ACTION_DIM)
        .map(|i| ((i * 7 % 11) as f32) / 11.0 - 0.5)
        .collect();
    let command: Vec<f32> = (0..frames * 3).map(|i| (i % 5) as f32 / 5.0).collect();
    let mut columns = BTreeMap::new();
    columns.insert("observation.state".to_string(), (OBS_DIM, state));
    columns.insert("action".to_string(), (ACTION_DIM, action));
    columns.insert("observation.command".to_string(), (3, command));
    let data = Dataset {
        columns,
        episode_ends: vec![20, 40],
        sources: vec![],
        // Data collected on the H1's own gains with a wider action scale.
        control: Some(drdp_sim::config::ControlConfig {
            action_scale: 0.3,
            ..Default::default()
        }),
    };
    let cfg = TrainConfig {
        model: ModelConfig {
            d_model: 32,
            heads: 4,
            layers: 1,
            ff_dim: 64,
            ..ModelConfig::default()
        },
        diffusion_steps: 10,
        batch: 8,
        steps: 5,
        warmup_steps: 1,
        ..TrainConfig::default()
    };
    let mut t = Trainer::new(cfg, data).unwrap();
    for _ in 0..5 {
        t.train_step();
    }
    let dir = std::env::temp_dir().join(format!("drdp-dp-{}", std::process::id()));
    save_checkpoint(&t, &dir).unwrap();
    let obs: Vec<f32> = (0..2 * OBS_DIM).map(|i| (i % 9) as f32 / 9.0).collect();
    let mut a1 = vec![0.0f32; 2 * ACTION_DIM];
    let mut a2 = vec![0.0f32; 2 * ACTION_DIM];
    DpPolicy::load(&dir, 5, 1, 7)
        .unwrap()
        .act(&obs, &[], &mut a1);
    DpPolicy::load(&dir, 5, 1, 7)
        .unwrap()
        .act(&obs, &[], &mut a2);
    assert_eq!(a1, a2);
    assert!(a1.iter().all(|v| v.is_finite()));
    // The policy runs on the control block of its data, recorded in its config.json ...
    let control = DpPolicy::load(&dir, 5, 1, 7).unwrap().control().unwrap();
    assert_eq!(control.action_scale, 0.3);
    let cfg = drdp_sim::run_on_own_control(
        SimConfig::default(),
        &DpPolicy::load(&dir, 5, 1, 7).unwrap(),
    );
    assert_eq!(cfg.control, control);
    // ... and a checkpoint written before it was recorded runs on the legacy stiff legs.
    let cj = dir.join("config.json");
    let mut meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&cj).unwrap()).unwrap();
    assert!(meta.as_object_mut().unwrap().remove("control").is_some());
    let old = dir.with_extension("old");
    std::fs::create_dir_all(&old).unwrap();
    std::fs::copy(dir.join("model.safetensors"), old.join("model.safetensors")).unwrap();
    std::fs::write(old.join("config.json"), meta.to_string()).unwrap();
    let legacy = DpPolicy::load(&old, 5, 1, 7).unwrap().control().unwrap();
    assert_eq!(legacy, drdp_sim::config::ControlConfig::legacy());
    std::fs::remove_dir_all(&old).ok();
    // Receding horizon in the real env: 10 steps with n_action = 2 (a replan every 2 steps).
    let mut p = DpPolicy::load(&dir, 3, 2, 0).unwrap();
    let mut env_cfg = SimConfig::default();
    env_cfg.randomization.only(&[]);
    let mut venv = VecEnv::new(
        EnvShared::new(env_cfg, &default_assets_dir()).unwrap(),
        2,
        0,
        1,
    )
    .unwrap();
    let mut actions = vec![0.0f32; 2 * ACTION_DIM];
    for _ in 0..10 {
        p.act(&venv.obs.clone(), &venv.privileged.clone(), &mut actions);
        venv.step(&actions).unwrap();
    }
    // A corrupt checkpoint is a clear error.
    std::fs::write(dir.join("model.safetensors"), b"junk").unwrap();
    let e = DpPolicy::load(&dir, 5, 1, 0).err().unwrap().to_string();
    assert!(e.contains("model.safetensors"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}
