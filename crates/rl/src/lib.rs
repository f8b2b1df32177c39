//! drdp-rl: the AMP expert — PPO (rsl_rl-style) with an adversarial motion prior.
//!
//! - `networks`: actor, critic, discriminator (PyTorch-style parameter names).
//! - `ppo`, `amp`, `gae`: the maths, as pure functions with hand-checked tests.
//! - `adam`, `normalizer`: optimizer and observation statistics with savable state.
//! - `config`, `runner`, `checkpoint`, `policy`: the training loop, its files, and the
//!   trained actor as a `BatchPolicy`.
pub mod adam;
pub mod amp;
pub mod checkpoint;
pub mod config;
pub mod gae;
pub mod learner;
pub mod networks;
pub mod normalizer;
pub mod policy;
pub mod ppo;
pub mod runner;
pub mod storage;
