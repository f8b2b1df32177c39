//! Columns of the data files (SPEC §7) and `meta/info.json`.
use arrow::datatypes::{DataType, Field, Schema};
use drdp_sim::{ACTION_DIM, JOINT_NAMES, OBS_DIM, PRIVILEGED_DIM};
use serde_json::{json, Value};
use std::sync::Arc;

pub const FPS: u32 = 50;
pub const CHUNK_SIZE: usize = 1000;
pub const TASK: &str = "walk following the velocity command";

/// Vector features: (column, width).
pub const VECTOR_FEATURES: [(&str, usize); 4] = [
    ("observation.state", OBS_DIM),
    ("observation.privileged", PRIVILEGED_DIM),
    ("action", ACTION_DIM),
    ("observation.command", 3),
];

/// The type of a scalar column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scalar {
    F32,
    Bool,
    I64,
}

impl Scalar {
    pub fn arrow(self) -> DataType {
        match self {
            Scalar::F32 => DataType::Float32,
            Scalar::Bool => DataType::Boolean,
            Scalar::I64 => DataType::Int64,
        }
    }
    /// LeRobot's name for it in info.json.
    pub fn dtype(self) -> &'static str {
        match self {
            Scalar::F32 => "float32",
            Scalar::Bool => "bool",
            Scalar::I64 => "int64",
        }
    }
}

/// Scalar columns, in file order after the vector features: the one list of them.
pub const SCALAR_COLUMNS: [(&str, Scalar); 9] = [
    ("next.reward", Scalar::F32),
    ("next.done", Scalar::Bool),
    ("next.terminated", Scalar::Bool),
    ("next.timeout", Scalar::Bool),
    ("timestamp", Scalar::F32),
    ("frame_index", Scalar::I64),
    ("episode_index", Scalar::I64),
    ("index", Scalar::I64),
    ("task_index", Scalar::I64),
];

pub fn data_path(chunk: usize, file: usize) -> String {
    format!("data/chunk-{chunk:03}/file-{file:03}.parquet")
}

pub fn episodes_path(chunk: usize, file: usize) -> String {
    format!("meta/episodes/chunk-{chunk:03}/file-{file:03}.parquet")
}

fn fixed(width: usize) -> DataType {
    DataType::FixedSizeList(
        Arc::new(Field::new("item", DataType::Float32, true)),
        width as i32,
    )
}

/// Arrow schema of a data file.
pub fn data_schema() -> Arc<Schema> {
    let mut fields: Vec<Field> = VECTOR_FEATURES
        .iter()
        .map(|(n, w)| Field::new(*n, fixed(*w), false))
        .collect();
    fields.extend(
        SCALAR_COLUMNS
            .iter()
            .map(|(n, t)| Field::new(*n, t.arrow(), false)),
    );
    Arc::new(Schema::new(fields))
}

fn names_of(feature: &str) -> Value {
    let joints: Vec<String> = JOINT_NAMES.iter().map(|s| s.to_string()).collect();
    let pre = |p: &str| joints.iter().map(|j| format!("{p}{j}")).collect::<Vec<_>>();
    let mut state: Vec<String> = vec!["gravity_x".into(), "gravity_y".into(), "gravity_z".into()];
    state.extend(pre("q_"));
    state.extend(pre("qd_"));
    state.extend(["cmd_vx".into(), "cmd_vy".into(), "cmd_yaw_rate".into()]);
    state.extend(pre("prev_action_"));
    match feature {
        "observation.state" => json!(state),
        "observation.privileged" => {
            let mut p: Vec<String> = [
                "base_vx", "base_vy", "base_vz", "base_wx", "base_wy", "base_wz",
            ]
            .iter()
            .map(|s| s.to_string())
            .collect();
            p.extend(state);
            json!(p)
        }
        "action" => json!(joints),
        "observation.command" => json!(["vx", "vy", "yaw_rate"]),
        _ => Value::Null,
    }
}

/// The `features` object of info.json.
pub fn features_json() -> Value {
    let mut f = serde_json::Map::new();
    for (n, w) in VECTOR_FEATURES {
        f.insert(
            n.into(),
            json!({"dtype": "float32", "shape": [w], "names": names_of(n)}),
        );
    }
    for (n, t) in SCALAR_COLUMNS {
        f.insert(
            n.into(),
            json!({"dtype": t.dtype(), "shape": [1], "names": null}),
        );
    }
    Value::Object(f)
}
