//! drdp-nn: what the PPO/AMP expert and the diffusion policy share on the libtorch side.
//!
//! - `adam`: Adam (coupled L2, PyTorch `Adam`) and AdamW (decoupled, PyTorch `AdamW`) with
//!   their moments in plain tensors, so checkpoints hold them and `--resume` is exact
//!   (tch's built-in optimizers cannot save their state).
//! - `weights`: a safetensors file into a VarStore, by name, with clear mismatch errors.
//! - `device`: `--device cpu|cuda|auto`, loading libtorch's CUDA backend on demand.
//! - `rng`: libtorch's one random generator, held while a seeded piece of work draws from it.
pub mod adam;
pub mod device;
pub mod rng;
pub mod weights;

pub use adam::Adam;
pub use rng::seeded;
