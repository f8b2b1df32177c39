//! Parquet in and out: episodes → record batches → files written under a temporary name,
//! fsynced and renamed, so a kill never leaves a partial file under a real name.
use crate::schema::{data_schema, SCALAR_COLUMNS, VECTOR_FEATURES};
use crate::{file_err, Result};
use arrow::array::{
    Array, ArrayRef, BooleanArray, FixedSizeListArray, Float32Array, Int64Array, RecordBatch,
};
use arrow::datatypes::{DataType, Field};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::properties::WriterProperties;
use std::fs::File;
use std::path::Path;
use std::sync::Arc;

/// One recorded episode, columns as flat vectors (`[step][width]`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Episode {
    pub state: Vec<f32>,
    pub privileged: Vec<f32>,
    pub action: Vec<f32>,
    pub command: Vec<f32>,
    pub reward: Vec<f32>,
    pub terminated: Vec<bool>,
    pub timeout: Vec<bool>,
    /// The sampled randomization parameters, as JSON.
    pub params_json: String,
    pub scale: f64,
}

impl Episode {
    pub fn len(&self) -> usize {
        self.reward.len()
    }
    pub fn is_empty(&self) -> bool {
        self.reward.is_empty()
    }
    /// Keeps the first `n` steps; the cut episode ends with a time-out (truncation).
    pub fn truncate(&mut self, n: usize) {
        use drdp_sim::{ACTION_DIM, OBS_DIM, PRIVILEGED_DIM};
        self.state.truncate(n * OBS_DIM);
        self.privileged.truncate(n * PRIVILEGED_DIM);
        self.action.truncate(n * ACTION_DIM);
        self.command.truncate(n * 3);
        self.reward.truncate(n);
        self.terminated.truncate(n);
        self.timeout.truncate(n);
        if n > 0 && !self.terminated[n - 1] {
            self.timeout[n - 1] = true;
        }
    }
    pub fn column(&self, feature: &str) -> &[f32] {
        match feature {
            "observation.state" => &self.state,
            "observation.privileged" => &self.privileged,
            "action" => &self.action,
            "observation.command" => &self.command,
            "next.reward" => &self.reward,
            other => panic!("no float column {other}"),
        }
    }
}

fn fixed_list(values: Vec<f32>, width: usize) -> ArrayRef {
    let field = Arc::new(Field::new("item", DataType::Float32, true));
    Arc::new(FixedSizeListArray::new(
        field,
        width as i32,
        Arc::new(Float32Array::from(values)),
        None,
    ))
}

/// The record batch of `episodes`, numbered from `first_episode` / `first_index`.
pub fn episodes_batch(
    episodes: &[Episode],
    first_episode: i64,
    first_index: i64,
    fps: f64,
) -> Result<RecordBatch> {
    let mut cols: Vec<ArrayRef> = Vec::new();
    for (name, w) in VECTOR_FEATURES {
        let v: Vec<f32> = episodes
            .iter()
            .flat_map(|e| e.column(name).iter().copied())
            .collect();
        cols.push(fixed_list(v, w));
    }
    let mut reward: Vec<f32> = episodes
        .iter()
        .flat_map(|e| e.reward.iter().copied())
        .collect();
    let mut term: Vec<bool> = episodes
        .iter()
        .flat_map(|e| e.terminated.iter().copied())
        .collect();
    let mut tout: Vec<bool> = episodes
        .iter()
        .flat_map(|e| e.timeout.iter().copied())
        .collect();
    let mut done: Vec<bool> = term.iter().zip(&tout).map(|(a, b)| *a || *b).collect();
    let mut ts = Vec::new();
    let mut frame = Vec::new();
    let mut ep = Vec::new();
    for (k, e) in episodes.iter().enumerate() {
        for f in 0..e.len() {
            ts.push(f as f32 / fps as f32);
            frame.push(f as i64);
            ep.push(first_episode + k as i64);
        }
    }
    let n = reward.len() as i64;
    let mut scalar = |name: &str| -> ArrayRef {
        match name {
            "next.reward" => Arc::new(Float32Array::from(std::mem::take(&mut reward))),
            "next.done" => Arc::new(BooleanArray::from(std::mem::take(&mut done))),
            "next.terminated" => Arc::new(BooleanArray::from(std::mem::take(&mut term))),
            "next.timeout" => Arc::new(BooleanArray::from(std::mem::take(&mut tout))),
            "timestamp" => Arc::new(Float32Array::from(std::mem::take(&mut ts))),
            "frame_index" => Arc::new(Int64Array::from(std::mem::take(&mut frame))),
            "episode_index" => Arc::new(Int64Array::from(std::mem::take(&mut ep))),
            "index" => Arc::new(Int64Array::from(
                (first_index..first_index + n).collect::<Vec<_>>(),
            )),
            "task_index" => Arc::new(Int64Array::from(vec![0i64; n as usize])),
            other => unreachable!(
                "schema::SCALAR_COLUMNS has `{other}`, episodes_batch no values for it"
            ),
        }
    };
    cols.extend(SCALAR_COLUMNS.iter().map(|(name, _)| scalar(name)));
    RecordBatch::try_new(data_schema(), cols)
        .map_err(|e| crate::DataError::Invalid(format!("building the data batch: {e}")))
}

fn props() -> WriterProperties {
    WriterProperties::builder()
        .set_compression(Compression::SNAPPY)
        .set_created_by("drdp".into())
        .build()
}

/// Writes `batch` to `path` atomically.
pub fn write_parquet(path: &Path, batch: &RecordBatch) -> Result<()> {
    Ok(drdp_run::atomic::write_file_with(path, |tmp| {
        let file = File::create(tmp).map_err(|e| format!("cannot create: {e}"))?;
        let mut w =
            ArrowWriter::try_new(file, batch.schema(), Some(props())).map_err(|e| e.to_string())?;
        w.write(batch).map_err(|e| e.to_string())?;
        w.into_inner().map(drop).map_err(|e| e.to_string())
    })?)
}

/// Reads a whole Parquet file (optionally only some columns) into one batch.
pub fn read_parquet(path: &Path, columns: Option<&[&str]>) -> Result<RecordBatch> {
    let file = File::open(path).map_err(|e| file_err(path, format!("cannot open: {e}")))?;
    let builder = ParquetRecordBatchReaderBuilder::try_new(file)
        .map_err(|e| file_err(path, format!("not a readable Parquet file: {e}")))?;
    let builder = match columns {
        Some(cols) => {
            let schema = builder.parquet_schema();
            let idx: Vec<usize> = cols
                .iter()
                .map(|c| {
                    (0..schema.num_columns())
                        .find(|&i| schema.column(i).path().parts()[0] == *c)
                        .ok_or_else(|| file_err(path, format!("has no column `{c}`")))
                })
                .collect::<Result<_>>()?;
            let mask = parquet::arrow::ProjectionMask::leaves(schema, idx);
            builder.with_projection(mask)
        }
        None => builder,
    };
    let reader = builder
        .with_batch_size(65536)
        .build()
        .map_err(|e| file_err(path, e))?;
    let schema = arrow::array::RecordBatchReader::schema(&reader);
    let batches: Vec<RecordBatch> = reader
        .collect::<std::result::Result<_, _>>()
        .map_err(|e| file_err(path, format!("corrupt data: {e}")))?;
    arrow::compute::concat_batches(&schema, &batches).map_err(|e| file_err(path, e))
}

/// A FixedSizeList<f32> column as flat values.
pub fn f32_list(batch: &RecordBatch, name: &str, path: &Path) -> Result<Vec<f32>> {
    let col = batch
        .column_by_name(name)
        .ok_or_else(|| file_err(path, format!("has no column `{name}`")))?;
    let list = col
        .as_any()
        .downcast_ref::<FixedSizeListArray>()
        .ok_or_else(|| {
            file_err(
                path,
                format!("column `{name}` is not a fixed-size float list"),
            )
        })?;
    let vals = list
        .values()
        .as_any()
        .downcast_ref::<Float32Array>()
        .ok_or_else(|| file_err(path, format!("column `{name}` does not hold float32")))?;
    Ok(vals.values().to_vec())
}

pub fn f32_col(batch: &RecordBatch, name: &str, path: &Path) -> Result<Vec<f32>> {
    let col = batch
        .column_by_name(name)
        .ok_or_else(|| file_err(path, format!("has no column `{name}`")))?;
    let a = col
        .as_any()
        .downcast_ref::<Float32Array>()
        .ok_or_else(|| file_err(path, format!("column `{name}` is not float32")))?;
    Ok(a.values().to_vec())
}

pub fn i64_col(batch: &RecordBatch, name: &str, path: &Path) -> Result<Vec<i64>> {
    let col = batch
        .column_by_name(name)
        .ok_or_else(|| file_err(path, format!("has no column `{name}`")))?;
    let a = col
        .as_any()
        .downcast_ref::<Int64Array>()
        .ok_or_else(|| file_err(path, format!("column `{name}` is not int64")))?;
    Ok(a.values().to_vec())
}

pub fn bool_col(batch: &RecordBatch, name: &str, path: &Path) -> Result<Vec<bool>> {
    let col = batch
        .column_by_name(name)
        .ok_or_else(|| file_err(path, format!("has no column `{name}`")))?;
    let a = col
        .as_any()
        .downcast_ref::<BooleanArray>()
        .ok_or_else(|| file_err(path, format!("column `{name}` is not boolean")))?;
    Ok((0..a.len()).map(|i| a.value(i)).collect())
}
