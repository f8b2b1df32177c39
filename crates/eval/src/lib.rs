//! drdp-eval: the study's evaluation protocol (SPEC §5), shared by the expert and the
//! diffusion policies, and the study itself.
//!
//! - `target`: flat without randomization, or randomized (terrain + evaluation dynamics).
//! - `metrics`: success, tracking and smoothness as per-episode accumulators.
//! - `evaluate`: N environments, one episode each, any `BatchPolicy`.
//! - `gait`, `reference`: how it walks, and how far from the reference clip nearest the command.
//! - `study`: the grid (setups × sizes × seeds × targets) from a preset, its stages and
//!   their completion markers, the results table, and the Slurm job-array script.
//! - `progress`: how far a study is from its folder alone (stage markers, `--status`).
//! - `report`: the paper-layout tables (Markdown, LaTeX, CSV) with the paper's numbers beside,
//!   and the comparison with the paper (`report::comparison`).
//! - `compare`: the comparison's statistics (Spearman with ties, Wilson intervals) and the
//!   paper's claims as checks with verdicts.
pub mod compare;
pub mod evaluate;
pub mod gait;
pub mod metrics;
pub mod progress;
pub mod reference;
pub mod report;
pub mod slurm;
pub mod study;
pub mod target;

pub use evaluate::{evaluate, evaluate_against, evaluate_with, EvalResult};
pub use reference::{Reference, StyleDistance};
pub use target::Target;
