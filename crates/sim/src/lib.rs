//! drdp-sim: the Unitree H1 in MuJoCo, as the study needs it (SPEC §2–§4).
//!
//! - `config`: every number of the task, TOML presets (`configs/env/`).
//! - `model`: loading and editing Menagerie's H1 through MjSpec; joint order.
//! - `gait_clock`: the stepping phase a clock-driven actor sees and its feet are paid to follow.
//! - `env`: one environment (PD control, observations, rewards, terminations).
//! - `randomization`: the five families, sampled per episode.
//! - `terrain`: procedural height fields and height queries.
//! - `init_state`: where episodes start (reference-state init hooks in here).
//! - `mirror`: the left–right symmetry as signed permutations of observations and actions.
//! - `vec_env`: many environments in parallel with flat batch buffers.
//! - `view`: offscreen rendering of an env (tracking camera, kick arrows).
pub mod config;
pub mod env;
pub mod error;
pub mod gait_clock;
pub mod init_state;
pub mod math;
pub mod mirror;
pub mod model;
pub mod obs_layout;
pub mod policy;
pub mod randomization;
pub mod rewards;
pub mod seeds;
pub mod terrain;
pub mod vec_env;
pub mod view;

pub use config::{Family, SimConfig};
pub use env::{EnvShared, H1Env, StepResult, ACTION_DIM, OBS_DIM, PRIVILEGED_DIM};
pub use error::{Result, SimError};
pub use gait_clock::GaitClock;
pub use model::{default_assets_dir, JOINT_NAMES, NUM_JOINTS};
pub use obs_layout::{ObsLayout, PrivilegedLayout};
pub use policy::{run_on_own_control, BatchPolicy, ZeroPolicy};
pub use rewards::RewardTerms;
pub use vec_env::VecEnv;
