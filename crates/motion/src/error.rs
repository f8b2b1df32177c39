//! The one error type of the motion crate.
use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum MotionError {
    /// A BVH file does not follow the format; `line` is 1-based.
    #[error("{path}:{line}: {message}")]
    Bvh {
        path: PathBuf,
        line: usize,
        message: String,
    },
    /// A clip file is unreadable or inconsistent; `field` names the array at fault.
    #[error("{path}: field `{field}`: {message}")]
    Clip {
        path: PathBuf,
        field: String,
        message: String,
    },
    #[error("{path}: {message}")]
    Io { path: PathBuf, message: String },
    #[error("config `{key}`: {message}")]
    Config { key: String, message: String },
    #[error(transparent)]
    Sim(#[from] drdp_sim::SimError),
    #[error("{0}")]
    Invalid(String),
}

pub type Result<T> = std::result::Result<T, MotionError>;
