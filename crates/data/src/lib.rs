//! drdp-data: demonstration datasets in the LeRobotDataset v3.0 layout (SPEC §7).
//!
//! - `setup`: the 8 collection setups of the study (which randomization families are on).
//! - `schema`: the columns, their shapes and names, and `meta/info.json`.
//! - `collect`: the expert acting in the vector env, written in fixed-size shards, so a killed
//!   collection resumes to the same bytes.
//! - `manifest`: what a collection has committed (shards, their episodes and file hashes).
//! - `files`: Parquet writing (atomic, via drdp-run) and reading; the data batch.
//! - `meta`: the LeRobot metadata files (info, stats, tasks, episodes).
//! - `stats`: per-feature statistics (`meta/stats.json` and per episode).
//! - `verify`: consistency checks of a dataset folder (reads only).
//! - `reader`: datasets loaded as flat f32 arrays with episode boundaries, and the window
//!   sampler for diffusion-policy training.
pub mod collect;
pub mod files;
pub mod manifest;
pub mod meta;
pub mod reader;
pub mod schema;
pub mod setup;
pub mod stats;
pub mod verify;

pub use collect::{collect, CollectConfig, CollectReport};
pub use setup::Setup;

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum DataError {
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
    #[error("{0}")]
    Invalid(String),
    #[error(transparent)]
    Sim(#[from] drdp_sim::SimError),
}

pub type Result<T> = std::result::Result<T, DataError>;

impl From<drdp_run::RunError> for DataError {
    fn from(e: drdp_run::RunError) -> DataError {
        DataError::File {
            path: e.path,
            message: e.message,
        }
    }
}

pub(crate) fn file_err(path: &std::path::Path, message: impl std::fmt::Display) -> DataError {
    DataError::File {
        path: path.to_path_buf(),
        message: message.to_string(),
    }
}

/// Parses sizes like `500K`, `2M`, `8M` or a plain number of transitions.
pub fn parse_size(s: &str) -> Result<u64> {
    let t = s.trim();
    let (num, mult) = match t.chars().last() {
        Some('K') | Some('k') => (&t[..t.len() - 1], 1_000.0),
        Some('M') | Some('m') => (&t[..t.len() - 1], 1_000_000.0),
        _ => (t, 1.0),
    };
    let v: f64 = num.parse().map_err(|_| {
        DataError::Invalid(format!(
            "--size `{s}`: expected a number of transitions like 500K, 2M or 8000000"
        ))
    })?;
    if !(v.is_finite() && v >= 1.0) {
        return Err(DataError::Invalid(format!(
            "--size `{s}`: must be at least 1 transition"
        )));
    }
    Ok((v * mult).round() as u64)
}

#[cfg(test)]
mod tests {
    #[test]
    fn sizes_parse() {
        assert_eq!(super::parse_size("500K").unwrap(), 500_000);
        assert_eq!(super::parse_size("2M").unwrap(), 2_000_000);
        assert_eq!(super::parse_size("1234").unwrap(), 1234);
        assert!(super::parse_size("lots").is_err());
        assert!(super::parse_size("0").is_err());
    }
}
