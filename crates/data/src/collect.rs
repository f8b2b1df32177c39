//! Collection: the expert acts (deterministically) in the vector env under one setup, and
//! every transition is recorded. Work is split into shards of `transitions_per_file`
//! transitions; shard k is produced by envs seeded from (seed, k) alone, written as one data
//! file, and listed in `manifest.json` only once on disk. A killed collection, rerun with the
//! same command, skips the listed shards and redoes the rest: no transition is lost or
//! duplicated, and the final bytes equal an uninterrupted run's.
use crate::files::{episodes_batch, write_parquet, Episode};
pub use crate::manifest::{read_manifest, CollectConfig, Manifest, ShardRecord};
use crate::manifest::{sha256_of, write_manifest};
use crate::schema::{data_path, CHUNK_SIZE, FPS};
use crate::{file_err, DataError, Result};
use drdp_sim::init_state::InitStateSource;
use drdp_sim::seeds::{stream, stream_seed};
use drdp_sim::{
    BatchPolicy, EnvShared, ObsLayout, SimConfig, VecEnv, ACTION_DIM, OBS_DIM, PRIVILEGED_DIM,
};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CollectReport {
    pub transitions: u64,
    pub episodes: i64,
    pub files: usize,
    pub resumed_shards: usize,
    pub seconds: f64,
    pub transitions_per_s: f64,
}

pub fn collect(
    policy: &mut dyn BatchPolicy,
    cfg: &CollectConfig,
    base_env: &SimConfig,
    out: &Path,
    assets: &Path,
    init_source: Option<Arc<dyn InitStateSource>>,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<CollectReport> {
    if cfg.num_envs == 0 || cfg.transitions_per_file == 0 {
        return Err(DataError::Invalid(
            "num_envs and transitions_per_file must be ≥ 1".into(),
        ));
    }
    let env = cfg.setup.env_config(base_env);
    std::fs::create_dir_all(out)
        .map_err(|e| file_err(out, format!("cannot create (read-only or disk full?): {e}")))?;
    // One collection per folder: a second one would race on the same temp names.
    let _lock = drdp_run::RunLock::acquire(out, "drdp collect")?;
    let mut manifest = match read_manifest(out)? {
        Some(m) => {
            if m.config != *cfg || m.env != env {
                return Err(DataError::Invalid(format!(
                    "{} already holds a different collection (setup {}, size {}, seed {}); choose another --out or delete it",
                    out.display(), m.config.setup.name(), m.config.size, m.config.seed
                )));
            }
            m
        }
        None => Manifest {
            config: cfg.clone(),
            env: env.clone(),
            shards: Vec::new(),
            complete: false,
        },
    };
    let resumed = manifest.shards.len();
    let start = std::time::Instant::now();
    let shared = EnvShared::with_init_source(env.clone(), assets, init_source)?;
    let fps = FPS as f64;
    let shards = cfg.size.div_ceil(cfg.transitions_per_file) as usize;
    let mut done: u64 = manifest.shards.iter().map(|s| s.transitions).sum();
    for k in manifest.shards.len()..shards {
        let target = (cfg.size - k as u64 * cfg.transitions_per_file).min(cfg.transitions_per_file);
        let episodes = run_shard(policy, &shared, cfg, k, target, done, cfg.size, progress)?;
        let first_episode = manifest
            .shards
            .last()
            .map_or(0, |s| s.first_episode + s.episodes);
        let first_index = (k as u64 * cfg.transitions_per_file) as i64;
        let batch = episodes_batch(&episodes, first_episode, first_index, fps)?;
        let (chunk, file) = (k / CHUNK_SIZE, k % CHUNK_SIZE);
        let path = out.join(data_path(chunk, file));
        write_parquet(&path, &batch)?;
        manifest.shards.push(ShardRecord {
            file_index: file,
            chunk_index: chunk,
            transitions: target,
            first_episode,
            episodes: episodes.len() as i64,
            episode_lengths: episodes.iter().map(|e| e.len() as i64).collect(),
            episode_params: episodes.iter().map(|e| e.params_json.clone()).collect(),
            sha256: Some(sha256_of(&path)?),
        });
        write_manifest(out, &manifest)?;
        done += target;
    }
    crate::meta::write_meta(out, &manifest)?;
    manifest.complete = true;
    write_manifest(out, &manifest)?;
    let seconds = start.elapsed().as_secs_f64();
    let fresh: u64 = manifest.shards[resumed..]
        .iter()
        .map(|s| s.transitions)
        .sum();
    Ok(CollectReport {
        transitions: done,
        episodes: manifest.shards.iter().map(|s| s.episodes).sum(),
        files: manifest.shards.len(),
        resumed_shards: resumed,
        seconds,
        transitions_per_s: fresh as f64 / seconds.max(1e-9),
    })
}

/// Produces exactly `target` transitions for shard `k`: whole episodes in the order they end
/// (ties by env index), the last one cut to fit (and marked as a time-out).
#[allow(clippy::too_many_arguments)]
fn run_shard(
    policy: &mut dyn BatchPolicy,
    shared: &Arc<EnvShared>,
    cfg: &CollectConfig,
    k: usize,
    target: u64,
    done_before: u64,
    total: u64,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Vec<Episode>> {
    let n = cfg.num_envs;
    let mut venv = VecEnv::new(
        Arc::clone(shared),
        n,
        stream_seed(cfg.seed, stream::COLLECT_SHARDS, k as u64),
        cfg.threads,
    )?;
    let mut actions = vec![0.0f32; n * ACTION_DIM];
    let mut open: Vec<Episode> = (0..n).map(|_| Episode::default()).collect();
    for e in 0..n {
        policy.reset_env(e);
        open[e].scale = venv.env(e).params().scale;
    }
    let mut finished: Vec<Episode> = Vec::new();
    let mut have: u64 = 0;
    while have < target {
        let obs = venv.obs.clone();
        let privileged = venv.privileged.clone();
        policy.act(&obs, &privileged, &mut actions);
        venv.step(&actions)?;
        let mut ended = venv.finished_episodes.iter();
        for e in 0..n {
            let ep = &mut open[e];
            ep.state
                .extend_from_slice(&obs[e * OBS_DIM..(e + 1) * OBS_DIM]);
            ep.privileged
                .extend_from_slice(&privileged[e * PRIVILEGED_DIM..(e + 1) * PRIVILEGED_DIM]);
            ep.action
                .extend_from_slice(&actions[e * ACTION_DIM..(e + 1) * ACTION_DIM]);
            ep.command
                .extend_from_slice(&obs[e * OBS_DIM..(e + 1) * OBS_DIM][ObsLayout::COMMAND]);
            ep.reward.push(venv.reward[e]);
            ep.terminated.push(venv.terminated[e] == 1);
            ep.timeout.push(venv.timed_out[e] == 1);
            if venv.terminated[e] == 1 || venv.timed_out[e] == 1 {
                let params = ended.find(|(i, _)| *i == e).map(|(_, p)| p.clone());
                let mut ep = std::mem::take(&mut open[e]);
                ep.params_json = params
                    .map(|p| serde_json::to_string(&p).unwrap_or_default())
                    .unwrap_or_default();
                have += ep.len() as u64;
                finished.push(ep);
                policy.reset_env(e);
                open[e].scale = venv.env(e).params().scale;
            }
        }
        progress(done_before + have.min(target), total);
    }
    // Cut to exactly `target` transitions.
    let mut kept = Vec::new();
    let mut sum = 0u64;
    for mut ep in finished {
        if sum >= target {
            break;
        }
        let room = (target - sum) as usize;
        if ep.len() > room {
            ep.truncate(room);
        }
        sum += ep.len() as u64;
        kept.push(ep);
    }
    Ok(kept)
}
