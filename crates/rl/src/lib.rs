//! drdp-rl: the AMP expert — PPO (rsl_rl-style) with an adversarial motion prior.
//!
//! - `networks`: actor, critic, discriminator (PyTorch-style parameter names).
//! - `ppo`, `amp`, `gae`, `reward`: the maths, as pure functions with hand-checked tests.
//! - `exploration`: PPO's action noise (white, or AR(1) in time).
//! - `history`: the actor's stacked past observations (`ppo.obs_history`).
//! - `normalizer`: observation statistics with savable state (the optimizer is `drdp_nn::Adam`).
//! - `config`, `runner`, `checkpoint`, `policy`: the training loop, its files, and the
//!   trained actor as a `BatchPolicy`.
pub mod amp;
pub mod amp_diagnostics;
pub mod checkpoint;
pub mod config;
pub mod exploration;
pub mod gae;
pub mod history;
pub mod learner;
pub mod networks;
pub mod normalizer;
pub mod policy;
pub mod ppo;
pub mod reward;
pub mod runner;
pub mod storage;

/// Flushes subnormal floats to zero (FTZ + DAZ in MXCSR) on this thread and on every thread
/// it creates later (threads inherit the floating-point environment), i.e. libtorch's and
/// rayon's workers when called first. Without it, the update slowed 4× after ~100
/// iterations: Adam moments of dead discriminator units decay into subnormals, which the CPU
/// handles in microcode.
pub fn flush_denormals() {
    #[cfg(target_arch = "x86_64")]
    #[allow(deprecated)]
    // SAFETY: setting the FTZ (bit 15) and DAZ (bit 6) flags only changes how subnormal
    // results are rounded; it cannot violate memory safety.
    unsafe {
        use std::arch::x86_64::{_mm_getcsr, _mm_setcsr};
        _mm_setcsr(_mm_getcsr() | 0x8040);
    }
}
