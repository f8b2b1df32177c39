//! The exported graphs, loaded back by a pure-Rust ONNX runtime (tract), give drdp's own
//! outputs (`drdp_export::reference`) within 1e-4 on random inputs at batch 1 and 8: the
//! shipped expert's actor, a small diffusion policy's denoiser, and its one-step policy.
use drdp_diffusion::model::{Denoiser, ModelConfig};
use drdp_diffusion::normalize::MinMax;
use drdp_diffusion::policy::CheckpointMeta;
use drdp_diffusion::schedule::{Prediction, Spacing};
use drdp_diffusion::trainer::{Normalizers, TrainConfig};
use drdp_export::reference::{Sample, Values};
use drdp_sim::{ACTION_DIM, OBS_DIM};
use std::path::{Path, PathBuf};
use tch::{nn, Device, Kind, Tensor};
use tract_onnx::prelude::{
    Framework, InferenceFact, InferenceModelExt, IntoRunnable, IntoTValue, Tensor as TTensor,
};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("drdp-export-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs the graph at `path` on the sample's inputs (concrete shapes); returns the
/// largest |graph − drdp| over the first output.
fn tract_error(path: &Path, s: &Sample) -> f32 {
    let mut m = tract_onnx::onnx().model_for_path(path).unwrap();
    let mut inputs = Vec::new();
    for (i, n) in s.inputs.iter().enumerate() {
        let t = match &n.values {
            Values::F32(v) => TTensor::from_shape(&n.shape, v).unwrap(),
            Values::I64(v) => TTensor::from_shape(&n.shape, v).unwrap(),
        };
        m = m
            .with_input_fact(i, InferenceFact::dt_shape(t.datum_type(), n.shape.clone()))
            .unwrap();
        inputs.push(t.into_tvalue());
    }
    let plan = m.into_optimized().unwrap().into_runnable().unwrap();
    let out = plan.run(inputs.into_iter().collect()).unwrap();
    let got: Vec<f32> = out[0]
        .to_plain_array_view::<f32>()
        .unwrap()
        .iter()
        .copied()
        .collect();
    let want = s.outputs[0].as_f32();
    assert_eq!(got.len(), want.len());
    assert!(
        want.iter().any(|v| v.abs() > 0.05),
        "a degenerate comparison"
    );
    let err = got
        .iter()
        .zip(want)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max);
    eprintln!(
        "{}: batch {}, max |tract − drdp| {err:.2e}",
        path.display(),
        s.inputs[0].shape[0]
    );
    err
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[test]
fn the_expert_actor_matches_drdp_in_tract() {
    let expert = repo().join("models/expert-h1");
    let out = tmp("expert").join("actor.onnx");
    let w = drdp_export::export_expert(&expert, &out).unwrap();
    assert!(w.sidecar.exists() && w.bytes > 10_000);
    let side: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&w.sidecar).unwrap()).unwrap();
    assert_eq!(side["observation"]["dim"], OBS_DIM);
    assert_eq!(side["action"]["dim"], ACTION_DIM);
    assert_eq!(side["control"]["policy_rate_hz"], 50.0);
    for b in [1usize, 8] {
        let s = drdp_export::reference::expert(&expert, b, 11).unwrap();
        let err = tract_error(&out, &s);
        assert!(err < 1e-4, "batch {b}: max |Δ| = {err}");
    }
}

/// A small random diffusion policy written as a drdp checkpoint.
fn small_dp(dir: &Path) -> CheckpointMeta {
    let model = ModelConfig {
        d_model: 32,
        heads: 4,
        layers: 2,
        ff_dim: 64,
        n_obs: 3,
        horizon: 4,
        ..ModelConfig::default()
    };
    let train = TrainConfig {
        model: model.clone(),
        diffusion_steps: 50,
        prediction: Prediction::Sample,
        ddim_spacing: Spacing::Trailing,
        clip_sample: true,
        ..TrainConfig::default()
    };
    let limits = |d: usize, lo: f32| {
        let min: Vec<f32> = (0..d).map(|i| lo - (i % 5) as f32 * 0.3).collect();
        let mut max: Vec<f32> = min.iter().map(|m| m + 1.0 + 0.5 * m.abs()).collect();
        // One constant dimension, as recorded data have (normalizes to 0).
        max[1] = min[1];
        MinMax { min, max }
    };
    let meta = CheckpointMeta {
        train,
        normalizers: Normalizers {
            obs: limits(OBS_DIM, -1.0),
            action: limits(ACTION_DIM, -0.8),
            command: limits(3, -0.5),
        },
        step: 0,
        control: None,
    };
    drdp_nn::rng::seeded(12, || {
        let vs = nn::VarStore::new(Device::Cpu);
        let _m = Denoiser::new(&vs.root(), &model);
        // Wider than the initialization's positional embeddings, so that they matter.
        tch::no_grad(|| {
            for (name, mut v) in vs.variables() {
                if name.ends_with("_pos") {
                    v.copy_(&(Tensor::randn(v.size(), (Kind::Float, Device::Cpu)) * 0.5));
                }
            }
        });
        let tensors: Vec<(String, Tensor)> = vs.variables().into_iter().collect();
        Tensor::write_safetensors(&tensors, dir.join("model.safetensors")).unwrap();
    });
    std::fs::write(
        dir.join("config.json"),
        serde_json::to_string_pretty(&meta).unwrap(),
    )
    .unwrap();
    meta
}

#[test]
fn the_diffusion_policy_graphs_match_drdp_in_tract() {
    let dir = tmp("dp");
    small_dp(&dir);
    let out = dir.join("dp.onnx");
    let w = drdp_export::export_dp(&dir, &out, 10, 1, None).unwrap();
    let one = w.one_step.expect("an x0-model has a one-step graph");
    assert_eq!(one.onnx, dir.join("dp-onestep.onnx"));
    let side: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&w.denoiser.sidecar).unwrap()).unwrap();
    let ts = side["diffusion"]["ddim_timesteps"].as_array().unwrap();
    assert_eq!((ts.len(), ts[0].as_u64()), (10, Some(49)));
    for b in [1usize, 8] {
        let (den, step) = drdp_export::reference::dp(&dir, b, 13).unwrap();
        let err = tract_error(&w.denoiser.onnx, &den);
        assert!(err < 1e-4, "denoiser, batch {b}: max |Δ| = {err}");
        let err = tract_error(&one.onnx, &step.unwrap());
        assert!(err < 1e-4, "one-step, batch {b}: max |Δ| = {err}");
    }
}

#[test]
fn a_checkpoint_that_does_not_fit_its_config_is_refused_with_the_tensor_named() {
    let dir = tmp("bad");
    let mut meta = small_dp(&dir);
    meta.train.model.ff_dim = 128;
    std::fs::write(
        dir.join("config.json"),
        serde_json::to_string(&meta).unwrap(),
    )
    .unwrap();
    let out = dir.join("dp.onnx");
    let e = drdp_export::export_dp(&dir, &out, 10, 1, None)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("model.safetensors") && e.contains("layers.0.ff1.weight"),
        "{e}"
    );
    assert!(
        !out.exists() && !dir.join("dp.json").exists(),
        "nothing is left behind"
    );
}

/// An expert actor on a 3-frame observation history: the graph takes `[batch, 3, 63]` (oldest
/// frame first), normalizes each frame and gives the loaded policy's actions on the same
/// stacked rows.
#[test]
fn an_actor_on_an_observation_history_matches_drdp_in_tract() {
    let side = small_actor_matches_in_tract("history", 3, None);
    assert_eq!(side["inputs"].as_array().unwrap().len(), 1);
}

/// An actor with a gait clock takes it as a second input, `[batch, 2]`, after its (here
/// stacked) observations; the sidecar names the period.
#[test]
fn an_actor_with_a_gait_clock_matches_drdp_in_tract() {
    let clock = drdp_sim::GaitClock::fixed(0.8, 0.02);
    for frames in [1, 2] {
        let side = small_actor_matches_in_tract(&format!("clock{frames}"), frames, Some(clock));
        assert_eq!(side["inputs"][1]["name"], "gait_clock");
        assert_eq!(side["inputs"][1]["shape"], serde_json::json!(["batch", 2]));
        let usage = side["usage"].as_str().unwrap();
        assert!(
            usage.contains("gait_clock") && usage.contains("0.8"),
            "{usage}"
        );
    }
    // A speed-driven clock: the same graph, and the sidecar says how the phase integrates.
    let fast = drdp_sim::GaitClock {
        hz_per_mps: 0.75,
        ..clock
    };
    let side = small_actor_matches_in_tract("clock-speed", 1, Some(fast));
    let usage = side["usage"].as_str().unwrap();
    assert!(
        usage.contains("hypot(vx, vy)") && usage.contains("0.75"),
        "{usage}"
    );
    assert!(!usage.contains("0.25 ·"), "{usage}");
    // A clock a run faded out: the sidecar says what the input is multiplied by.
    let faded = drdp_sim::GaitClock {
        input_scale: 0.25,
        ..fast
    };
    let side = small_actor_matches_in_tract("clock-faded", 1, Some(faded));
    let usage = side["usage"].as_str().unwrap();
    assert!(
        usage.contains("gait_clock = 0.25 · (sin 2πφ, cos 2πφ)"),
        "{usage}"
    );
    // A clock shown only at slow commands: the sidecar says where it is (0, 0).
    let gated = drdp_sim::GaitClock {
        max_speed_mps: Some(0.35),
        ..fast
    };
    let side = small_actor_matches_in_tract("clock-gated", 1, Some(gated));
    let usage = side["usage"].as_str().unwrap();
    assert!(
        usage.contains("hypot(vx, vy) ≤ 0.35 m/s, else (0, 0)"),
        "{usage}"
    );
}

/// Exports a small random actor taking `frames` observations (and `clock`), checks tract's
/// actions against the loaded policy's at batch 1 and 8, and returns the sidecar.
fn small_actor_matches_in_tract(
    name: &str,
    frames: usize,
    clock: Option<drdp_sim::GaitClock>,
) -> serde_json::Value {
    use drdp_rl::checkpoint::NormalizerState;
    use drdp_rl::policy::{ExpertPolicy, PolicyMeta};
    let dir = tmp(&format!("{name}-policy"));
    let hidden = vec![32, 16];
    let vs = nn::VarStore::new(Device::Cpu);
    tch::manual_seed(5);
    let meta = PolicyMeta {
        obs_dim: OBS_DIM,
        act_dim: ACTION_DIM,
        hidden: hidden.clone(),
        obs_normalizer: NormalizerState {
            mean: (0..OBS_DIM).map(|i| (i % 5) as f64 * 0.1 - 0.2).collect(),
            var: (0..OBS_DIM).map(|i| 0.5 + (i % 7) as f64 * 0.2).collect(),
            count: 100.0,
            clip: 5.0,
        },
        iteration: 1,
        env_steps: 1,
        obs_history: frames,
        gait_clock: clock,
    };
    let _actor = drdp_rl::networks::mlp(
        vs.root() / "actor",
        meta.actor_input_dim() as i64,
        &hidden,
        ACTION_DIM as i64,
        drdp_rl::networks::Activation::Elu,
    );
    let tensors: Vec<(String, Tensor)> = vs.variables().into_iter().collect();
    ExpertPolicy::export(&dir, tensors, &meta, &drdp_sim::SimConfig::default()).unwrap();
    let out = tmp(name).join("actor.onnx");
    let w = drdp_export::export_expert(&dir, &out).unwrap();
    let side: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&w.sidecar).unwrap()).unwrap();
    let shape = if frames == 1 {
        serde_json::json!(["batch", OBS_DIM])
    } else {
        serde_json::json!(["batch", frames, OBS_DIM])
    };
    assert_eq!(side["inputs"][0]["shape"], shape);
    for b in [1usize, 8] {
        let s = drdp_export::reference::expert(&dir, b, 11).unwrap();
        let err = tract_error(&out, &s);
        assert!(err < 1e-4, "{name} batch {b}: max |Δ| = {err}");
    }
    side
}
