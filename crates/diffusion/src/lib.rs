//! drdp-diffusion: the transformer diffusion policy (SPEC §6).
//!
//! - `schedule`: DDPM betas (squaredcos_cap_v2, linear), DDPM and DDIM updates.
//! - `model`: the denoiser (memory tokens + pre-norm Transformer decoder).
//! - `inference`: a frozen copy of it laid out for fast sampling on the CPU.
pub mod ema;
pub mod inference;
pub mod lr;
pub mod model;
pub mod normalize;
pub mod policy;
pub mod schedule;
pub mod trainer;
