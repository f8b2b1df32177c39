//! drdp-diffusion: the transformer diffusion policy (SPEC §6).
//!
//! - `schedule`: DDPM betas (squaredcos_cap_v2, linear), DDPM and DDIM updates.
//! - `model`: the denoiser (memory tokens + pre-norm Transformer decoder).
//! - `inference`: a frozen copy of it laid out for fast sampling on the CPU.
//! - `trainer`: one gradient step at a time (normalization, EMA, AdamW, warmup-cosine LR),
//!   with its exact state for resume; `runner`: the training run around it (checkpoints,
//!   resume, metrics, periodic evaluation, stop, completion marker).
//! - `policy`: a checkpoint as a `BatchPolicy` (receding-horizon DDIM sampling);
//!   `replay`: its open-loop error on a dataset's recorded actions.
pub mod ema;
pub mod inference;
pub mod lr;
pub mod model;
pub mod normalize;
pub mod policy;
pub mod replay;
pub mod runner;
pub mod schedule;
pub mod trainer;
