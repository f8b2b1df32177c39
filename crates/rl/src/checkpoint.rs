//! Files of a training run. `DIR/checkpoint/` holds everything to resume exactly (weights,
//! Adam moments, normalizers, RNG state, replay buffer, config); `DIR/policy/` holds only
//! what acting needs (actor weights, log-std, observation normalizer, env config). Both are
//! written to a temporary folder, fsynced, and swapped in by rename.
use crate::normalizer::Normalizer;
use serde::{Deserialize, Serialize};
use std::fs::File;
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

/// Writes `files` (name → writer) into `dir` atomically.
pub fn write_dir_atomically(
    dir: &Path,
    write: impl FnOnce(&Path) -> Result<(), CheckpointError>,
) -> Result<(), CheckpointError> {
    let tmp = dir.with_extension("tmp");
    let old = dir.with_extension("old");
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).map_err(|e| err(&tmp, format!("cannot create: {e}")))?;
    write(&tmp)?;
    for entry in std::fs::read_dir(&tmp).map_err(|e| err(&tmp, e))? {
        let p = entry.map_err(|e| err(&tmp, e))?.path();
        File::open(&p)
            .and_then(|f| f.sync_all())
            .map_err(|e| err(&p, format!("fsync: {e}")))?;
    }
    let _ = std::fs::remove_dir_all(&old);
    if dir.exists() {
        std::fs::rename(dir, &old).map_err(|e| err(dir, e))?;
    }
    std::fs::rename(&tmp, dir).map_err(|e| err(dir, e))?;
    let _ = std::fs::remove_dir_all(&old);
    Ok(())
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
