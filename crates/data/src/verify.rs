//! `verify`: re-reads a dataset folder — every data file against the manifest (row counts,
//! indices, episode boundaries, finite values, the SHA-256 of its bytes) and the metadata
//! against the data — and reports the first inconsistency precisely. It writes nothing.
use crate::files::{bool_col, f32_list, i64_col, read_parquet};
use crate::manifest::{read_manifest, sha256_of, ShardRecord, MANIFEST_FILE};
use crate::schema::{episodes_path, VECTOR_FEATURES};
use crate::stats::FeatureStats;
use crate::{file_err, Result};
use std::collections::BTreeMap;
use std::path::Path;

pub use crate::meta::compute_stats;

/// Checks a dataset folder: every file readable and unchanged since it was committed, counts
/// match the metadata, indices contiguous, no NaN. Returns (frames, episodes) or the first
/// problem found.
pub fn verify(out: &Path) -> Result<(u64, i64)> {
    let manifest = read_manifest(out)?.ok_or_else(|| {
        file_err(
            &out.join(MANIFEST_FILE),
            "missing: not a drdp dataset (or collection never started)",
        )
    })?;
    if !manifest.complete {
        return Err(file_err(
            &out.join(MANIFEST_FILE),
            "the collection is incomplete: rerun the same `drdp collect` command to finish it",
        ));
    }
    let mut next = Position::default();
    for s in &manifest.shards {
        verify_shard(out, s, &mut next)?;
    }
    verify_meta(out, next)?;
    Ok((next.index as u64, next.episode))
}

/// Where the next shard must start: its first row index and episode.
#[derive(Debug, Default, Clone, Copy)]
struct Position {
    index: i64,
    episode: i64,
}

fn verify_shard(out: &Path, s: &ShardRecord, next: &mut Position) -> Result<()> {
    let path = out.join(s.data_path());
    // Bytes first: a flipped bit inside a float column reads back as a valid number.
    if let Some(want) = &s.sha256 {
        let got = sha256_of(&path)?;
        if &got != want {
            return Err(file_err(
                &path,
                format!(
                    "its contents changed since it was written (SHA-256 {}…, the manifest says {}…); the file is corrupt: delete it and its manifest entry, or collect again",
                    &got[..12],
                    &want[..12.min(want.len())]
                ),
            ));
        }
    }
    let b = read_parquet(&path, None)?;
    if b.num_rows() as u64 != s.transitions {
        return Err(file_err(
            &path,
            format!(
                "has {} rows, the manifest says {}",
                b.num_rows(),
                s.transitions
            ),
        ));
    }
    let index = i64_col(&b, "index", &path)?;
    for (r, &i) in index.iter().enumerate() {
        if i != next.index + r as i64 {
            return Err(file_err(
                &path,
                format!(
                    "row {r}: index {i}, expected {} (not contiguous)",
                    next.index + r as i64
                ),
            ));
        }
    }
    let ep = i64_col(&b, "episode_index", &path)?;
    let frame = i64_col(&b, "frame_index", &path)?;
    let mut r = 0usize;
    for (k, &l) in s.episode_lengths.iter().enumerate() {
        for f in 0..l as usize {
            if ep[r] != next.episode + k as i64 || frame[r] != f as i64 {
                return Err(file_err(
                    &path,
                    format!(
                        "row {r}: episode {} frame {}, expected episode {} frame {f}",
                        ep[r],
                        frame[r],
                        next.episode + k as i64
                    ),
                ));
            }
            r += 1;
        }
    }
    for (name, _) in VECTOR_FEATURES {
        let v = f32_list(&b, name, &path)?;
        if let Some(p) = v.iter().position(|x| !x.is_finite()) {
            return Err(file_err(
                &path,
                format!(
                    "column `{name}` has a NaN or infinite value at row {}",
                    p / (v.len() / b.num_rows().max(1))
                ),
            ));
        }
    }
    let done = bool_col(&b, "next.done", &path)?;
    let mut end = 0usize;
    for &l in &s.episode_lengths {
        end += l as usize;
        if !done[end - 1] {
            return Err(file_err(
                &path,
                format!("episode ending at row {} is not marked done", end - 1),
            ));
        }
    }
    next.index += s.transitions as i64;
    next.episode += s.episodes;
    Ok(())
}

/// The metadata files against the data: totals in info.json, one episodes row per episode,
/// readable tasks and stats.
fn verify_meta(out: &Path, data: Position) -> Result<()> {
    let info_path = out.join("meta/info.json");
    let info: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(&info_path).map_err(|e| file_err(&info_path, e))?,
    )
    .map_err(|e| file_err(&info_path, e))?;
    let want = |key: &str, got: i64| -> Result<()> {
        match info.get(key).and_then(|v| v.as_i64()) {
            Some(v) if v == got => Ok(()),
            other => Err(file_err(
                &info_path,
                format!("`{key}` is {other:?}, the data holds {got}"),
            )),
        }
    };
    want("total_frames", data.index)?;
    want("total_episodes", data.episode)?;
    let ep_path = out.join(episodes_path(0, 0));
    let eb = read_parquet(&ep_path, Some(&["episode_index", "length"]))?;
    if eb.num_rows() as i64 != data.episode {
        return Err(file_err(
            &ep_path,
            format!(
                "has {} episodes, the data holds {}",
                eb.num_rows(),
                data.episode
            ),
        ));
    }
    read_parquet(&out.join("meta/tasks.parquet"), None)?;
    let stats_path = out.join("meta/stats.json");
    let _: BTreeMap<String, FeatureStats> = serde_json::from_str(
        &std::fs::read_to_string(&stats_path).map_err(|e| file_err(&stats_path, e))?,
    )
    .map_err(|e| file_err(&stats_path, format!("malformed: {e}")))?;
    Ok(())
}
