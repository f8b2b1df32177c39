//! drdp-run: how every long job (collect, expert train, dp train, study) writes its folder, in
//! one place and with one set of guarantees. The bottom of the crate stack (std and serde
//! only), so the physics, data and learning crates can all use it.
//!
//! - `atomic`: a file written whole or not at all (temp name, fsync, rename, folder fsync); a
//!   group of files committed together ([`atomic::commit_files`]) so a model and its config
//!   can never disagree after a kill; a folder swapped in whole ([`atomic::commit_dir`]).
//! - `metrics`: the `metrics.jsonl` log: append a line, and on resume drop the lines a killed
//!   run wrote after its last checkpoint.
//! - `marker`: completion markers (`train_done.json`, …) that a resumed job checks first.
//! - `lock`: one job per folder; a second refuses at once naming the holder's pid, and a lock
//!   left by a killed job is taken over.
pub mod atomic;
pub mod lock;
pub mod marker;
pub mod metrics;

pub use lock::RunLock;

use std::path::{Path, PathBuf};

/// A file operation that failed, with the path it failed on.
#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct RunError {
    pub path: PathBuf,
    pub message: String,
}

impl RunError {
    pub fn new(path: &Path, message: impl std::fmt::Display) -> RunError {
        RunError {
            path: path.to_path_buf(),
            message: message.to_string(),
        }
    }
}

pub type Result<T> = std::result::Result<T, RunError>;
