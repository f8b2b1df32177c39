//! A checkpoint's tensors by their PyTorch-style names, as f32 arrays for the graph builder.
use crate::onnx::Param;
use crate::ExportError;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use tch::{Kind, Tensor};

pub struct Params {
    file: PathBuf,
    map: BTreeMap<String, Param>,
}

impl Params {
    pub fn read(file: &Path) -> Result<Params, ExportError> {
        let tensors = Tensor::read_safetensors(file)
            .map_err(|e| ExportError::at(file, format!("not a readable safetensors file: {e}")))?;
        let map = tensors
            .into_iter()
            .map(|(name, t)| {
                let dims = t.size();
                let data = Vec::<f32>::try_from(&t.to_kind(Kind::Float).flatten(0, -1))
                    .expect("a float tensor converts to Vec<f32>");
                (name, Param { dims, data })
            })
            .collect();
        Ok(Params {
            file: file.to_path_buf(),
            map,
        })
    }

    /// The tensor `name` with shape `dims`, or an error naming the file and the tensor.
    pub fn get(&self, name: &str, dims: &[i64]) -> Result<&Param, ExportError> {
        let p = self
            .map
            .get(name)
            .ok_or_else(|| ExportError::at(&self.file, format!("missing tensor `{name}`")))?;
        if p.dims != dims {
            return Err(ExportError::at(
                &self.file,
                format!(
                    "tensor `{name}` has shape {:?}, the config says {dims:?}",
                    p.dims
                ),
            ));
        }
        Ok(p)
    }
}
