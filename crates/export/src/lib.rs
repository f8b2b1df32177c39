//! drdp-export: drdp's policies out of drdp, as ONNX graphs (opset 17, a symbolic `batch`
//! dimension, every other shape static, every input and output named) with a JSON sidecar
//! holding what a robot-side program needs without drdp (`sidecar`).
//!
//! - `onnx`: the graph builder over tract-onnx's protobuf messages.
//! - `expert`: the expert's actor with its observation normalizer folded in.
//! - `denoiser`: the diffusion policy's denoiser, and an x₀-model's one-step policy.
//! - `reference`: random inputs and drdp's own outputs for them (parity checks).
//! - `sidecar`: observation layout, action and PD interface, normalization, noise schedule.
pub mod denoiser;
pub mod expert;
pub mod onnx;
pub mod params;
pub mod reference;
pub mod sidecar;

use drdp_sim::SimConfig;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct ExportError(String);

impl ExportError {
    pub fn at(path: &Path, m: impl std::fmt::Display) -> ExportError {
        ExportError(format!("{}: {m}", path.display()))
    }
    pub fn msg(m: impl std::fmt::Display) -> ExportError {
        ExportError(m.to_string())
    }
}

/// One written graph: the `.onnx` file and its sidecar.
#[derive(Debug, Clone)]
pub struct Written {
    pub onnx: PathBuf,
    pub sidecar: PathBuf,
    pub bytes: usize,
}

/// The sidecar's path for a graph: `actor.onnx` → `actor.json`.
pub fn sidecar_path(onnx: &Path) -> PathBuf {
    onnx.with_extension("json")
}

fn write(
    onnx_path: &Path,
    model: &tract_onnx::pb::ModelProto,
    side: &sidecar::Sidecar,
) -> Result<Written, ExportError> {
    let bytes = onnx::encode(model);
    let sc = sidecar_path(onnx_path);
    let json = serde_json::to_string_pretty(side).expect("the sidecar serializes");
    // The sidecar first: a graph on disk always has its sidecar beside it.
    drdp_run::atomic::write_file(&sc, json.as_bytes()).map_err(ExportError::msg)?;
    drdp_run::atomic::write_file(onnx_path, &bytes).map_err(ExportError::msg)?;
    Ok(Written {
        onnx: onnx_path.to_path_buf(),
        sidecar: sc,
        bytes: bytes.len(),
    })
}

/// Exports the expert at `dir` to `out` (+ sidecar).
pub fn export_expert(dir: &Path, out: &Path) -> Result<Written, ExportError> {
    let (pdir, meta) =
        drdp_rl::policy::read_policy_meta(dir).map_err(|e| ExportError::msg(e.to_string()))?;
    let params = params::Params::read(&pdir.join("policy.safetensors"))?;
    let model = expert::graph(&params, &meta)?;
    let env_file = pdir.join("env.toml");
    let env = if env_file.exists() {
        let text = std::fs::read_to_string(&env_file)
            .map_err(|e| ExportError::at(&env_file, format!("cannot read: {e}")))?;
        SimConfig::from_toml_str(&text, &env_file).map_err(|e| ExportError::msg(e.to_string()))?
    } else {
        SimConfig::default()
    };
    let side = sidecar::expert(&meta, &env, out);
    write(out, &model, &side)
}

/// What `export_dp` wrote: the denoiser, and the one-step policy for an x₀-model.
#[derive(Debug, Clone)]
pub struct WrittenDp {
    pub denoiser: Written,
    pub one_step: Option<Written>,
}

/// `dp.onnx` → `dp-onestep.onnx`.
pub fn one_step_path(out: &Path) -> PathBuf {
    let stem = out.file_stem().and_then(|s| s.to_str()).unwrap_or("dp");
    out.with_file_name(format!("{stem}-onestep.onnx"))
}

/// Exports the diffusion policy at `dir` (model.safetensors + config.json) to `out`, and its
/// one-step graph beside it when the model predicts x₀. `ddim_steps` is the sampling the
/// sidecar describes; `env` the robot interface (when `None`: the H1 task with the control
/// block the policy was trained under, `CheckpointMeta::control`).
pub fn export_dp(
    dir: &Path,
    out: &Path,
    ddim_steps: usize,
    n_action: usize,
    env: Option<&SimConfig>,
) -> Result<WrittenDp, ExportError> {
    let meta = drdp_diffusion::policy::read_checkpoint_meta(dir)
        .map_err(|e| ExportError::msg(e.to_string()))?;
    let m = &meta.train.model;
    let params = params::Params::read(&dir.join("model.safetensors"))?;
    // The robot interface the policy learned on (its recorded control block) unless the
    // caller names another.
    let own_env = SimConfig {
        control: meta.control(),
        ..SimConfig::default()
    };
    let env = env.unwrap_or(&own_env);
    let n_action = n_action.clamp(1, m.horizon as usize);
    let model = denoiser::graph(&params, &meta)?;
    let side = sidecar::dp(
        &meta,
        env,
        ddim_steps,
        n_action,
        out,
        sidecar::DpGraph::Denoiser,
    );
    let written = write(out, &model, &side)?;
    let one_step = match denoiser::one_step_graph(&params, &meta)? {
        Some(g) => {
            let p = one_step_path(out);
            let side = sidecar::dp(&meta, env, 1, n_action, &p, sidecar::DpGraph::OneStep);
            Some(write(&p, &g, &side)?)
        }
        None => None,
    };
    Ok(WrittenDp {
        denoiser: written,
        one_step,
    })
}
