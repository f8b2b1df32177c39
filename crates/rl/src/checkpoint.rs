//! Files of a training run. `DIR/checkpoint/` holds everything to resume exactly (weights,
//! Adam moments, normalizers, RNG state, replay buffer, config); `DIR/policy/` holds only
//! what acting needs (actor weights, log-std, observation normalizer, env config). Both are
//! written to a temporary folder, fsynced, and swapped in by rename.
use crate::normalizer::Normalizer;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use tch::Tensor;

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
}

pub fn err(path: &Path, message: impl std::fmt::Display) -> CheckpointError {
    CheckpointError::File {
        path: path.to_path_buf(),
        message: message.to_string(),
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct NormalizerState {
    pub mean: Vec<f64>,
    pub var: Vec<f64>,
    pub count: f64,
    pub clip: f64,
}

impl From<&Normalizer> for NormalizerState {
    fn from(n: &Normalizer) -> Self {
        NormalizerState {
            mean: n.mean.clone(),
            var: n.var.clone(),
            count: n.count,
            clip: n.clip,
        }
    }
}
impl From<&NormalizerState> for Normalizer {
    fn from(s: &NormalizerState) -> Self {
        Normalizer {
            mean: s.mean.clone(),
            var: s.var.clone(),
            count: s.count,
            clip: s.clip,
        }
    }
}

impl From<drdp_run::RunError> for CheckpointError {
    fn from(e: drdp_run::RunError) -> CheckpointError {
        CheckpointError::File {
            path: e.path,
            message: e.message,
        }
    }
}

/// A folder `drdp_run::atomic::commit_dir` wrote, put back whole if a kill fell inside the swap.
pub fn recover_dir(dir: &Path) -> Result<(), CheckpointError> {
    Ok(drdp_run::atomic::recover_dir(dir)?)
}

pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), CheckpointError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| err(path, e))?;
    std::fs::write(path, text).map_err(|e| err(path, e))
}

pub fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, CheckpointError> {
    let text = std::fs::read_to_string(path).map_err(|e| err(path, format!("cannot read: {e}")))?;
    serde_json::from_str(&text).map_err(|e| err(path, format!("malformed: {e}")))
}

pub fn write_tensors(path: &Path, tensors: &[(String, Tensor)]) -> Result<(), CheckpointError> {
    Tensor::write_safetensors(tensors, path).map_err(|e| err(path, e))
}

pub fn read_tensors(path: &Path) -> Result<Vec<(String, Tensor)>, CheckpointError> {
    Tensor::read_safetensors(path)
        .map_err(|e| err(path, format!("not a readable safetensors file: {e}")))
}
