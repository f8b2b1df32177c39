//! Completion markers: a small JSON file whose presence says a job's output is whole (the
//! study checks them to skip finished stages). Written atomically, last, after everything the
//! marker vouches for; removed first when a fresh job starts in the folder.
use crate::{atomic, Result, RunError};
use serde::Serialize;
use std::path::Path;

/// A diffusion-policy training run that reached its last step.
pub const TRAIN_DONE: &str = "train_done.json";

/// Writes marker `name` in `dir` with `value`.
pub fn set(dir: &Path, name: &str, value: &impl Serialize) -> Result<()> {
    let text = serde_json::to_string(value).map_err(|e| RunError::new(&dir.join(name), e))?;
    atomic::write_file(&dir.join(name), text.as_bytes())
}

pub fn is_set(dir: &Path, name: &str) -> bool {
    dir.join(name).exists()
}

/// Removes marker `name` (a fresh job in an old folder must not look finished).
pub fn clear(dir: &Path, name: &str) -> Result<()> {
    match std::fs::remove_file(dir.join(name)) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(RunError::new(&dir.join(name), e))
        }
        _ => Ok(()),
    }
}
