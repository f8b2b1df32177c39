//! Loading a safetensors file into a VarStore by name, with the checks a user needs when a file
//! does not match the network (missing tensor, wrong shape).
use std::path::Path;
use tch::{nn, Tensor};

/// Copies every variable of `vs` from the same-named tensor of `file`; the message names the
/// tensor at fault (callers prefix the file).
pub fn load_into(vs: &nn::VarStore, file: &Path) -> Result<(), String> {
    let tensors = Tensor::read_safetensors(file)
        .map_err(|e| format!("not a readable safetensors file: {e}"))?;
    for (name, mut var) in vs.variables() {
        let src = tensors
            .iter()
            .find(|(n, _)| *n == name)
            .ok_or_else(|| format!("missing tensor `{name}`"))?;
        if src.1.size() != var.size() {
            return Err(format!(
                "tensor `{name}` has shape {:?}, expected {:?} (different network sizes?)",
                src.1.size(),
                var.size()
            ));
        }
        tch::no_grad(|| var.copy_(&src.1));
    }
    Ok(())
}
