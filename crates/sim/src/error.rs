//! The one error type of the simulation crate.
use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A configuration value is out of range or inconsistent; `key` is its TOML path.
    #[error("config `{key}`: {message}")]
    Config { key: String, message: String },
    /// A configuration file could not be read or parsed.
    #[error("{path}: {message}")]
    ConfigFile { path: PathBuf, message: String },
    /// The H1 model folder is missing or incomplete.
    #[error("H1 model not found at {path}: {hint}")]
    MissingAssets { path: PathBuf, hint: String },
    /// MuJoCo refused the model (load, edit or compile).
    #[error("MuJoCo model error: {0}")]
    Model(String),
    /// An argument from the caller does not fit the environment (wrong buffer size, etc.).
    #[error("{0}")]
    Usage(String),
}

pub type Result<T> = std::result::Result<T, SimError>;

pub(crate) fn config_err(key: impl Into<String>, message: impl Into<String>) -> SimError {
    SimError::Config {
        key: key.into(),
        message: message.into(),
    }
}
