//! Loading a safetensors file into a VarStore by name, with the checks a user needs when a file
//! does not match the network (missing tensor, wrong shape).
use std::borrow::BorrowMut;
use std::path::Path;
use tch::{nn, Tensor};

/// Copies every variable of `vs` from the same-named tensor of `file`; the message names the
/// tensor at fault (callers prefix the file).
pub fn load_into(vs: &nn::VarStore, file: &Path) -> Result<(), String> {
    let tensors = Tensor::read_safetensors(file)
        .map_err(|e| format!("not a readable safetensors file: {e}"))?;
    copy_named(&tensors, vs.variables(), "different network sizes?")
}

/// The tensor called `name` among a file's `tensors`.
pub fn find<'a>(tensors: &'a [(String, Tensor)], name: &str) -> Result<&'a Tensor, String> {
    tensors
        .iter()
        .find(|(n, _)| n == name)
        .map(|(_, t)| t)
        .ok_or_else(|| format!("missing tensor `{name}`"))
}

/// Copies `tensors` into the variables of the same names, each checked to be there with the
/// variable's shape; `hint` says what a missing tensor or a mismatch most likely means.
pub fn copy_named<N, T>(
    tensors: &[(String, Tensor)],
    vars: impl IntoIterator<Item = (N, T)>,
    hint: &str,
) -> Result<(), String>
where
    N: AsRef<str>,
    T: BorrowMut<Tensor>,
{
    tch::no_grad(|| {
        for (name, mut var) in vars {
            let name = name.as_ref();
            let src = find(tensors, name).map_err(|m| format!("{m} ({hint})"))?;
            let dst: &mut Tensor = var.borrow_mut();
            if src.size() != dst.size() {
                return Err(format!(
                    "tensor `{name}` has shape {:?}, expected {:?} ({hint})",
                    src.size(),
                    dst.size()
                ));
            }
            dst.copy_(src);
        }
        Ok(())
    })
}
