//! `manifest.json`: what a collection has committed — its config, the env it ran in, and one
//! record per data file (shard) with its episodes and the SHA-256 of its bytes. A shard is
//! listed only once its file is on disk, so the manifest is what a resumed collection trusts
//! and what `verify` checks the files against.
use crate::schema::data_path;
use crate::setup::Setup;
use crate::{file_err, Result};
use drdp_sim::SimConfig;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::io::Read;
use std::path::Path;

pub const MANIFEST_FILE: &str = "manifest.json";

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CollectConfig {
    pub setup: Setup,
    /// Total transitions.
    pub size: u64,
    pub seed: u64,
    pub num_envs: usize,
    pub threads: usize,
    /// Transitions per data file (the size cap; ~38 MB per 100k at 95 floats a row, before
    /// compression).
    pub transitions_per_file: u64,
    /// Who acted, for the metadata (e.g. the expert folder and its iteration).
    pub expert: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardRecord {
    pub file_index: usize,
    pub chunk_index: usize,
    pub transitions: u64,
    pub first_episode: i64,
    pub episodes: i64,
    /// Per episode: length, randomization parameters (JSON), body scale.
    pub episode_lengths: Vec<i64>,
    pub episode_params: Vec<String>,
    /// SHA-256 of the data file as committed (hex). Datasets written before it existed lack
    /// it; `drdp dataset verify` then checks their contents only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sha256: Option<String>,
}

impl ShardRecord {
    /// The shard's data file, relative to the dataset folder.
    pub fn data_path(&self) -> String {
        data_path(self.chunk_index, self.file_index)
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub config: CollectConfig,
    /// The env config the data was collected under (setup applied).
    pub env: SimConfig,
    pub shards: Vec<ShardRecord>,
    pub complete: bool,
}

/// Writes the manifest atomically.
pub fn write_manifest(out: &Path, manifest: &Manifest) -> Result<()> {
    let path = out.join(MANIFEST_FILE);
    let text = serde_json::to_string_pretty(manifest).map_err(|e| file_err(&path, e))?;
    Ok(drdp_run::atomic::write_file(&path, text.as_bytes())?)
}

pub fn read_manifest(out: &Path) -> Result<Option<Manifest>> {
    let p = out.join(MANIFEST_FILE);
    if !p.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&p).map_err(|e| file_err(&p, e))?;
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| file_err(&p, format!("malformed manifest: {e}")))
}

/// Runs (or resumes) a collection into `out`. `progress(done, total)` is called per step.
/// SHA-256 of a file's bytes, as lowercase hex.
pub fn sha256_of(path: &Path) -> Result<String> {
    let mut f =
        std::fs::File::open(path).map_err(|e| file_err(path, format!("cannot open: {e}")))?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = f
            .read(&mut buf)
            .map_err(|e| file_err(path, format!("cannot read: {e}")))?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}
