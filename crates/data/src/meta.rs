//! The LeRobot metadata files — `meta/info.json`, `meta/stats.json`, `meta/tasks.parquet`,
//! `meta/episodes/…` — written from the manifest and the data files: the one place their
//! schemas live.
use crate::files::{f32_col, f32_list, read_parquet, write_parquet};
use crate::manifest::Manifest;
use crate::schema::{
    data_path, episodes_path, features_json, CHUNK_SIZE, FPS, TASK, VECTOR_FEATURES,
};
use crate::stats::{FeatureStats, StatsAccumulator};
use crate::{file_err, DataError, Result};
use arrow::array::{ArrayRef, Float64Array, Int64Array, ListArray, RecordBatch, StringArray};
use arrow::datatypes::{DataType, Field, Float64Type, Schema};
use serde_json::json;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

/// Statistics of every float feature over the whole dataset (streamed file by file).
pub fn compute_stats(out: &Path, manifest: &Manifest) -> Result<BTreeMap<String, FeatureStats>> {
    let total: u64 = manifest.shards.iter().map(|s| s.transitions).sum();
    let mut acc: Vec<(String, usize, StatsAccumulator)> = VECTOR_FEATURES
        .iter()
        .map(|(n, w)| (n.to_string(), *w, StatsAccumulator::new(*w, total)))
        .collect();
    acc.push(("next.reward".into(), 1, StatsAccumulator::new(1, total)));
    for s in &manifest.shards {
        let path = out.join(data_path(s.chunk_index, s.file_index));
        let batch = read_parquet(&path, None)?;
        for (name, _, a) in acc.iter_mut() {
            let v = if name == "next.reward" {
                f32_col(&batch, name, &path)?
            } else {
                f32_list(&batch, name, &path)?
            };
            a.push_rows(&v);
        }
    }
    Ok(acc.into_iter().map(|(n, _, a)| (n, a.finish())).collect())
}

fn per_episode_stats(
    batch: &RecordBatch,
    path: &Path,
    lengths: &[i64],
) -> Result<Vec<(String, Vec<FeatureStats>)>> {
    let mut out = Vec::new();
    for (name, w) in VECTOR_FEATURES {
        let v = f32_list(batch, name, path)?;
        let mut at = 0usize;
        let mut per = Vec::new();
        for &l in lengths {
            let l = l as usize;
            let mut a = StatsAccumulator::new(w, l as u64);
            a.push_rows(&v[at * w..(at + l) * w]);
            per.push(a.finish());
            at += l;
        }
        out.push((name.to_string(), per));
    }
    Ok(out)
}

fn list_f64(rows: Vec<Vec<f64>>) -> ArrayRef {
    Arc::new(ListArray::from_iter_primitive::<Float64Type, _, _>(
        rows.into_iter().map(|r| Some(r.into_iter().map(Some))),
    ))
}

/// Writes info.json, stats.json, tasks.parquet and the episodes metadata.
pub fn write_meta(out: &Path, manifest: &Manifest) -> Result<()> {
    let meta = out.join("meta");
    std::fs::create_dir_all(&meta).map_err(|e| file_err(&meta, e))?;
    write_info(out, manifest)?;
    let stats = compute_stats(out, manifest)?;
    write_text(
        &meta.join("stats.json"),
        &serde_json::to_string_pretty(&stats).expect("json"),
    )?;
    write_tasks(out)?;
    write_episodes(out, manifest)
}

/// `meta/info.json`: totals, layout, features, and how the data was made.
fn write_info(out: &Path, manifest: &Manifest) -> Result<()> {
    let total: u64 = manifest.shards.iter().map(|s| s.transitions).sum();
    let episodes: i64 = manifest.shards.iter().map(|s| s.episodes).sum();
    let mut data_mb = 0.0f64;
    for s in &manifest.shards {
        let p = out.join(data_path(s.chunk_index, s.file_index));
        data_mb =
            data_mb.max(std::fs::metadata(&p).map_err(|e| file_err(&p, e))?.len() as f64 / 1e6);
    }
    let info = json!({
        "codebase_version": "v3.0",
        "robot_type": "unitree_h1",
        "total_episodes": episodes,
        "total_frames": total,
        "total_tasks": 1,
        "chunks_size": CHUNK_SIZE,
        "data_files_size_in_mb": data_mb.ceil().max(1.0),
        "video_files_size_in_mb": 0,
        "fps": FPS,
        "splits": {"train": format!("0:{episodes}")},
        "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
        "video_path": null,
        "features": features_json(),
        "drdp": {
            "setup": manifest.config.setup.name(),
            "expert": manifest.config.expert,
            "seed": manifest.config.seed,
            "transitions_per_file": manifest.config.transitions_per_file,
            "env": manifest.env,
        },
    });
    write_text(
        &out.join("meta/info.json"),
        &serde_json::to_string_pretty(&info).expect("json"),
    )
}

/// `meta/tasks.parquet`: the one task.
fn write_tasks(out: &Path) -> Result<()> {
    // LeRobot reads tasks.parquet with pandas and expects the task string as the index:
    // pandas metadata marks the `task` column as the index.
    let pandas = json!({
        "index_columns": ["task"],
        "column_indexes": [],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64", "metadata": null},
            {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object", "metadata": null}
        ],
        "creator": {"library": "drdp", "version": env!("CARGO_PKG_VERSION")},
        "pandas_version": "2.2.0"
    });
    let task_schema = Schema::new(vec![
        Field::new("task_index", DataType::Int64, false),
        Field::new("task", DataType::Utf8, false),
    ])
    .with_metadata(
        [("pandas".to_string(), pandas.to_string())]
            .into_iter()
            .collect(),
    );
    let tasks = RecordBatch::try_new(
        Arc::new(task_schema),
        vec![
            Arc::new(Int64Array::from(vec![0i64])),
            Arc::new(StringArray::from(vec![TASK])),
        ],
    )
    .map_err(|e| DataError::Invalid(e.to_string()))?;
    write_parquet(&out.join("meta/tasks.parquet"), &tasks)
}

/// `meta/episodes/…`: one row per episode, with file locations, index ranges, randomization
/// and per-episode stats.
fn write_episodes(out: &Path, manifest: &Manifest) -> Result<()> {
    let (mut idx, mut len, mut chunk, mut file, mut from, mut to, mut params, mut scale) = (
        vec![],
        vec![],
        vec![],
        vec![],
        vec![],
        vec![],
        vec![],
        vec![],
    );
    let mut stats_cols: BTreeMap<String, Vec<Vec<f64>>> = BTreeMap::new();
    let mut at = 0i64;
    for s in &manifest.shards {
        let path = out.join(data_path(s.chunk_index, s.file_index));
        let batch = read_parquet(&path, Some(&VECTOR_FEATURES.map(|f| f.0)))?;
        let per = per_episode_stats(&batch, &path, &s.episode_lengths)?;
        for (k, &l) in s.episode_lengths.iter().enumerate() {
            idx.push(s.first_episode + k as i64);
            len.push(l);
            chunk.push(s.chunk_index as i64);
            file.push(s.file_index as i64);
            from.push(at);
            to.push(at + l);
            at += l;
            let p = &s.episode_params[k];
            scale.push(
                serde_json::from_str::<serde_json::Value>(p)
                    .ok()
                    .and_then(|v| v.get("scale")?.as_f64())
                    .unwrap_or(1.0),
            );
            params.push(p.clone());
            for (name, st) in &per {
                for (stat, v) in [
                    ("min", &st[k].min),
                    ("max", &st[k].max),
                    ("mean", &st[k].mean),
                    ("std", &st[k].std),
                ] {
                    stats_cols
                        .entry(format!("stats/{name}/{stat}"))
                        .or_default()
                        .push(v.clone());
                }
            }
        }
    }
    let mut fields = vec![
        Field::new("episode_index", DataType::Int64, false),
        Field::new("length", DataType::Int64, false),
        Field::new(
            "tasks",
            DataType::List(Arc::new(Field::new("item", DataType::Utf8, true))),
            false,
        ),
        Field::new("data/chunk_index", DataType::Int64, false),
        Field::new("data/file_index", DataType::Int64, false),
        Field::new("dataset_from_index", DataType::Int64, false),
        Field::new("dataset_to_index", DataType::Int64, false),
        Field::new("meta/episodes/chunk_index", DataType::Int64, false),
        Field::new("meta/episodes/file_index", DataType::Int64, false),
        Field::new("randomization", DataType::Utf8, false),
        Field::new("scale", DataType::Float64, false),
    ];
    let n = idx.len();
    let tasks_list = {
        let mut b = arrow::array::ListBuilder::new(arrow::array::StringBuilder::new());
        for _ in 0..n {
            b.values().append_value(TASK);
            b.append(true);
        }
        b.finish()
    };
    let mut cols: Vec<ArrayRef> = vec![
        Arc::new(Int64Array::from(idx)),
        Arc::new(Int64Array::from(len)),
        Arc::new(tasks_list),
        Arc::new(Int64Array::from(chunk)),
        Arc::new(Int64Array::from(file)),
        Arc::new(Int64Array::from(from)),
        Arc::new(Int64Array::from(to)),
        Arc::new(Int64Array::from(vec![0i64; n])),
        Arc::new(Int64Array::from(vec![0i64; n])),
        Arc::new(StringArray::from(params)),
        Arc::new(Float64Array::from(scale)),
    ];
    for (name, rows) in stats_cols {
        fields.push(Field::new(
            name,
            DataType::List(Arc::new(Field::new("item", DataType::Float64, true))),
            false,
        ));
        cols.push(list_f64(rows));
    }
    let batch = RecordBatch::try_new(Arc::new(Schema::new(fields)), cols)
        .map_err(|e| DataError::Invalid(e.to_string()))?;
    write_parquet(&out.join(episodes_path(0, 0)), &batch)
}

fn write_text(path: &Path, text: &str) -> Result<()> {
    Ok(drdp_run::atomic::write_file(path, text.as_bytes())?)
}
