//! A small ONNX graph builder over tract-onnx's protobuf messages: named inputs and outputs
//! with a symbolic batch dimension (every other dimension static), f32/i64 initializers, and
//! the handful of standard operators (opset 17) drdp's networks are made of. Layers that
//! recur (linear, LayerNorm, exact GELU) are methods, so the network files read like the
//! networks' `forward`.
use tract_onnx::pb;
use tract_onnx::pb::attribute_proto::AttributeType;
use tract_onnx::pb::tensor_proto::DataType;
use tract_onnx::pb::tensor_shape_proto::{dimension, Dimension};

/// The operator set the graphs use: LayerNormalization is standard from 17; GELU is written
/// with Erf (the Gelu operator needs 20, which older runtimes lack).
pub const OPSET: i64 = 17;
/// ONNX IR version 8 (opset 17's).
const IR_VERSION: i64 = 8;
/// The name of the symbolic batch dimension.
pub const BATCH: &str = "batch";

/// One dimension of an input or output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dim {
    Batch,
    Fixed(i64),
}

/// An input's or output's element type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Elem {
    F32,
    I64,
}

impl Elem {
    fn data_type(self) -> i32 {
        match self {
            Elem::F32 => DataType::Float as i32,
            Elem::I64 => DataType::Int64 as i32,
        }
    }
}

/// An operator attribute.
pub enum Attr {
    Int(i64),
    Float(f32),
    Ints(Vec<i64>),
}

#[derive(Default)]
pub struct Graph {
    name: String,
    nodes: Vec<pb::NodeProto>,
    initializers: Vec<pb::TensorProto>,
    inputs: Vec<pb::ValueInfoProto>,
    outputs: Vec<pb::ValueInfoProto>,
    counter: usize,
}

fn value_info(name: &str, elem: Elem, dims: &[Dim], doc: &str) -> pb::ValueInfoProto {
    let dim = dims
        .iter()
        .map(|d| Dimension {
            denotation: String::new(),
            value: Some(match d {
                Dim::Batch => dimension::Value::DimParam(BATCH.to_string()),
                Dim::Fixed(n) => dimension::Value::DimValue(*n),
            }),
        })
        .collect();
    pb::ValueInfoProto {
        name: name.to_string(),
        r#type: Some(pb::TypeProto {
            denotation: String::new(),
            value: Some(pb::type_proto::Value::TensorType(pb::type_proto::Tensor {
                elem_type: elem.data_type(),
                shape: Some(pb::TensorShapeProto { dim }),
            })),
        }),
        doc_string: doc.to_string(),
    }
}

impl Graph {
    pub fn new(name: &str) -> Graph {
        Graph {
            name: name.to_string(),
            ..Graph::default()
        }
    }

    /// Declares a graph input; returns its name for use as a node input.
    pub fn input(&mut self, name: &str, elem: Elem, dims: &[Dim], doc: &str) -> String {
        self.inputs.push(value_info(name, elem, dims, doc));
        name.to_string()
    }

    /// Makes `value` a graph output named `name` (through an Identity node, so any value
    /// can be exposed under a stable name).
    pub fn output(&mut self, value: &str, name: &str, elem: Elem, dims: &[Dim], doc: &str) {
        self.nodes.push(pb::NodeProto {
            input: vec![value.to_string()],
            output: vec![name.to_string()],
            name: format!("output_{name}"),
            op_type: "Identity".into(),
            ..Default::default()
        });
        self.outputs.push(value_info(name, elem, dims, doc));
    }

    /// An f32 initializer (row-major `data` of shape `dims`).
    pub fn constant_f32(&mut self, name: &str, dims: &[i64], data: &[f32]) -> String {
        let raw = data.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.initializer(name, dims, data.len(), DataType::Float, raw)
    }

    /// An i64 initializer.
    pub fn constant_i64(&mut self, name: &str, dims: &[i64], data: &[i64]) -> String {
        let raw = data.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.initializer(name, dims, data.len(), DataType::Int64, raw)
    }

    /// Stores `len` little-endian values (`raw`) as the initializer `name` of shape `dims`.
    fn initializer(
        &mut self,
        name: &str,
        dims: &[i64],
        len: usize,
        data_type: DataType,
        raw_data: Vec<u8>,
    ) -> String {
        assert_eq!(
            dims.iter().product::<i64>() as usize,
            len,
            "initializer `{name}`: {dims:?} does not hold {len} values"
        );
        self.initializers.push(pb::TensorProto {
            dims: dims.to_vec(),
            data_type: data_type as i32,
            name: name.to_string(),
            raw_data,
            ..Default::default()
        });
        name.to_string()
    }

    /// A node with one output, named after the operator and a counter; returns that name.
    pub fn op(&mut self, op: &str, inputs: &[&str], attrs: Vec<(&str, Attr)>) -> String {
        self.counter += 1;
        let out = format!("{}_{}", op.to_lowercase(), self.counter);
        let attribute = attrs
            .into_iter()
            .map(|(name, a)| {
                let mut p = pb::AttributeProto {
                    name: name.to_string(),
                    ..Default::default()
                };
                match a {
                    Attr::Int(i) => {
                        p.r#type = AttributeType::Int as i32;
                        p.i = i;
                    }
                    Attr::Float(f) => {
                        p.r#type = AttributeType::Float as i32;
                        p.f = f;
                    }
                    Attr::Ints(v) => {
                        p.r#type = AttributeType::Ints as i32;
                        p.ints = v;
                    }
                }
                p
            })
            .collect();
        self.nodes.push(pb::NodeProto {
            input: inputs.iter().map(|s| s.to_string()).collect(),
            output: vec![out.clone()],
            name: out.clone(),
            op_type: op.to_string(),
            attribute,
            ..Default::default()
        });
        out
    }

    pub fn add(&mut self, a: &str, b: &str) -> String {
        self.op("Add", &[a, b], vec![])
    }

    pub fn mul(&mut self, a: &str, b: &str) -> String {
        self.op("Mul", &[a, b], vec![])
    }

    /// `x · wᵀ + b` for a PyTorch-layout weight `w` `[out, in]` (stored transposed, so the
    /// runtime multiplies without a Transpose node) and bias `b` `[out]`, named `prefix.*`.
    pub fn linear(&mut self, x: &str, prefix: &str, w: &Param, b: &Param) -> String {
        let (out_f, in_f) = (w.dims[0], w.dims[1]);
        let mut wt = vec![0.0f32; w.data.len()];
        for o in 0..out_f as usize {
            for i in 0..in_f as usize {
                wt[i * out_f as usize + o] = w.data[o * in_f as usize + i];
            }
        }
        let wn = self.constant_f32(&format!("{prefix}.weight_t"), &[in_f, out_f], &wt);
        let bn = self.constant_f32(&format!("{prefix}.bias"), &[out_f], &b.data);
        let y = self.op("MatMul", &[x, &wn], vec![]);
        self.add(&y, &bn)
    }

    /// LayerNormalization over the last axis (PyTorch's ε = 1e−5).
    pub fn layer_norm(&mut self, x: &str, prefix: &str, w: &Param, b: &Param) -> String {
        let d = w.dims[0];
        let s = self.constant_f32(&format!("{prefix}.weight"), &[d], &w.data);
        let bb = self.constant_f32(&format!("{prefix}.bias"), &[d], &b.data);
        self.op(
            "LayerNormalization",
            &[x, &s, &bb],
            vec![("axis", Attr::Int(-1)), ("epsilon", Attr::Float(1e-5))],
        )
    }

    /// Exact GELU, x · ½ (1 + erf(x / √2)) (PyTorch's `gelu("none")`).
    pub fn gelu(&mut self, x: &str) -> String {
        let c = self.scalar_f32(std::f32::consts::FRAC_1_SQRT_2);
        let half = self.scalar_f32(0.5);
        let one = self.scalar_f32(1.0);
        let e = self.mul(x, &c);
        let e = self.op("Erf", &[&e], vec![]);
        let e = self.add(&e, &one);
        let y = self.mul(x, &e);
        self.mul(&y, &half)
    }

    /// A scalar f32 constant (an initializer of shape []).
    pub fn scalar_f32(&mut self, v: f32) -> String {
        self.counter += 1;
        let name = format!("const_{}", self.counter);
        self.constant_f32(&name, &[], &[v])
    }

    /// A 1-D i64 constant (shapes, axes), auto-named `prefix_N`.
    pub fn ints(&mut self, prefix: &str, data: &[i64]) -> String {
        self.counter += 1;
        let name = format!("{prefix}_{}", self.counter);
        self.constant_i64(&name, &[data.len() as i64], data)
    }

    /// The finished model, with `doc` as its documentation string.
    pub fn finish(self, doc: &str) -> pb::ModelProto {
        pb::ModelProto {
            ir_version: IR_VERSION,
            opset_import: vec![pb::OperatorSetIdProto {
                domain: String::new(),
                version: OPSET,
            }],
            producer_name: "drdp".into(),
            producer_version: env!("CARGO_PKG_VERSION").into(),
            doc_string: doc.to_string(),
            graph: Some(pb::GraphProto {
                node: self.nodes,
                name: self.name,
                initializer: self.initializers,
                input: self.inputs,
                output: self.outputs,
                ..Default::default()
            }),
            ..Default::default()
        }
    }
}

/// A named parameter tensor read from a checkpoint: shape and row-major f32 values.
#[derive(Debug, Clone)]
pub struct Param {
    pub dims: Vec<i64>,
    pub data: Vec<f32>,
}

/// Encodes a model as ONNX protobuf bytes.
pub fn encode(model: &pb::ModelProto) -> Vec<u8> {
    prost::Message::encode_to_vec(model)
}
