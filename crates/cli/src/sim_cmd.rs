//! `drdp sim …`: model summary, zero-policy rollouts, the env speed benchmark.
use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use drdp_sim::config::Family;
use drdp_sim::model::{self, build_model, Ground, H1Layout};
use drdp_sim::{default_assets_dir, EnvShared, SimConfig, VecEnv, ACTION_DIM, JOINT_NAMES};
use serde_json::json;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Subcommand)]
pub enum SimCommand {
    /// Model summary: sizes, mass, joint order, torque limits.
    Info(InfoArgs),
    /// Roll out a policy in one environment and report how it ended.
    Rollout(RolloutArgs),
    /// Environment steps per second against a bare mj_step loop.
    Bench(BenchArgs),
}

#[derive(Args)]
pub struct EnvArgs {
    /// Env config (TOML); default: the embedded `training` preset.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Embedded preset instead of --config: training, eval-flat, eval-randomized.
    #[arg(long, conflicts_with = "config")]
    preset: Option<String>,
    /// Families to switch on: none, all, or a list like dynamics,terrain (overrides the config's switches).
    #[arg(long)]
    randomize: Option<String>,
    /// Folder holding Menagerie's unitree_h1 (default: .deps/unitree_h1).
    #[arg(long)]
    assets: Option<PathBuf>,
}

impl EnvArgs {
    fn config(&self) -> Result<SimConfig> {
        let mut cfg = match (&self.config, &self.preset) {
            (Some(path), _) => SimConfig::from_file(path)?,
            (None, Some(name)) => SimConfig::preset(name)?,
            (None, None) => SimConfig::default(),
        };
        if let Some(list) = &self.randomize {
            cfg.randomization.only(&Family::parse_list(list)?);
        }
        Ok(cfg)
    }
    fn assets(&self) -> PathBuf {
        self.assets.clone().unwrap_or_else(default_assets_dir)
    }
}

#[derive(Args)]
pub struct InfoArgs {
    #[command(flatten)]
    env: EnvArgs,
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct RolloutArgs {
    #[command(flatten)]
    env: EnvArgs,
    /// Policy: `zero` (hold the default pose).
    #[arg(long, default_value = "zero")]
    policy: String,
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct BenchArgs {
    #[command(flatten)]
    env: EnvArgs,
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Simulated seconds per environment for each of the two loops.
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// Environments (default: 8 per thread).
    #[arg(long)]
    envs: Option<usize>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[arg(long)]
    json: bool,
}

pub fn run(cmd: SimCommand) -> Result<()> {
    match cmd {
        SimCommand::Info(a) => info(a),
        SimCommand::Rollout(a) => rollout(a),
        SimCommand::Bench(a) => bench(a),
    }
}

fn info(a: InfoArgs) -> Result<()> {
    let cfg = a.env.config()?;
    let assets = a.env.assets();
    let h1 = build_model(&assets, 1.0, &Ground::Plane, &cfg)?;
    let layout = H1Layout::from_model(&h1.model)?;
    let ctrl = model::menagerie_ctrlrange(&assets)?;
    let mass = model::total_mass(&h1.model);
    let out = json!({
        "mujoco_version": mujoco_rs::mujoco_version(),
        "assets": assets,
        "nq": layout.nq, "nv": layout.nv, "nu": layout.nu,
        "nbody": h1.model.ffi().nbody, "ngeom": h1.model.ffi().ngeom,
        "total_mass_kg": mass,
        "timestep_s": h1.model.opt().timestep,
        "joints": JOINT_NAMES.iter().enumerate().map(|(i, n)| json!({
            "index": i, "name": n, "qpos": 7 + i, "qvel": 6 + i,
            "range_rad": layout.joint_ranges[i],
            "torque_limit_nm": ctrl[i][1],
            "default_rad": cfg.control.default_joint_pos_rad[i],
        })).collect::<Vec<_>>(),
    });
    if a.json {
        println!("{out}");
    } else {
        println!(
            "Unitree H1 (MuJoCo {}) from {}",
            mujoco_rs::mujoco_version(),
            assets.display()
        );
        println!(
            "nq {}  nv {}  nu {}  bodies {}  total mass {:.3} kg",
            layout.nq,
            layout.nv,
            layout.nu,
            h1.model.ffi().nbody,
            mass
        );
        println!(
            "{:>3}  {:<22} {:>16} {:>9} {:>8}",
            "#", "joint", "range (rad)", "τmax N·m", "default"
        );
        for (i, n) in JOINT_NAMES.iter().enumerate() {
            let r = layout.joint_ranges[i];
            println!(
                "{:>3}  {:<22} [{:>6.2}, {:>5.2}] {:>9.0} {:>8.3}",
                i, n, r[0], r[1], ctrl[i][1], cfg.control.default_joint_pos_rad[i]
            );
        }
    }
    Ok(())
}

fn shared(env: &EnvArgs) -> Result<std::sync::Arc<EnvShared>> {
    let cfg = env.config()?;
    let assets = env.assets();
    EnvShared::new(cfg, &assets).with_context(|| format!("loading H1 from {}", assets.display()))
}

fn rollout(a: RolloutArgs) -> Result<()> {
    anyhow::ensure!(
        a.policy == "zero",
        "unknown policy `{}`: only `zero` exists so far",
        a.policy
    );
    anyhow::ensure!(a.seconds > 0.0, "--seconds must be > 0");
    let mut shared = shared(&a.env)?;
    // A rollout shows one episode: stretch the time-out to the requested length.
    {
        let s = std::sync::Arc::get_mut(&mut shared).expect("sole owner");
        s.cfg.episode.length_s = s.cfg.episode.length_s.max(a.seconds + 1.0);
    }
    let mut venv = VecEnv::new(shared, 1, a.seed, 1)?;
    let steps = (a.seconds / venv.env(0).shared().cfg.control.policy_dt_s()).round() as u32;
    let params = venv.env(0).params().clone();
    let actions = vec![0.0f32; ACTION_DIM];
    let mut terminated = false;
    let mut steps_done = 0;
    let mut ret = 0.0f64;
    let mut final_height = 0.0;
    for _ in 0..steps {
        let height_before = venv.env(0).base_height_above_terrain();
        venv.step(&actions)?;
        steps_done += 1;
        ret += venv.reward[0] as f64;
        if venv.terminated[0] == 1 {
            terminated = true;
            final_height = height_before;
            break;
        }
        final_height = venv.env(0).base_height_above_terrain();
    }
    let end_params = if terminated {
        venv.finished_episodes
            .first()
            .map(|(_, p)| p.clone())
            .unwrap_or(params)
    } else {
        venv.env(0).params().clone()
    };
    let out = json!({
        "policy": a.policy,
        "seconds": a.seconds,
        "steps": steps_done,
        "terminated": terminated,
        "survived_s": steps_done as f64 * venv.env(0).shared().cfg.control.policy_dt_s(),
        "final_pelvis_height_m": final_height,
        "return": ret,
        "randomize": venv.env(0).shared().cfg.randomization.enabled_families().iter().map(|f| f.name()).collect::<Vec<_>>(),
        "params": end_params,
    });
    if a.json {
        println!("{out}");
    } else {
        println!(
            "{} after {:.2} s, pelvis {:.3} m above terrain, return {:.2}",
            if terminated { "fell" } else { "standing" },
            out["survived_s"].as_f64().unwrap_or(0.0),
            final_height,
            ret
        );
    }
    Ok(())
}

fn bench(a: BenchArgs) -> Result<()> {
    anyhow::ensure!(a.threads >= 1, "--threads must be ≥ 1");
    anyhow::ensure!(a.seconds > 0.0, "--seconds must be > 0");
    // What it times: the zero action on the stiff legs of the legacy control block, so every
    // env holds its default pose for the whole bench (no falls, no resets). On the H1's own
    // gains a zero action falls (standing is a policy's job there); the PD law costs the
    // same whatever its gains, so this is the physics and env cost of a standing robot.
    let mut cfg = a.env.config()?;
    cfg.control.gains = drdp_sim::config::GainsConfig::stiff_legs();
    let assets = a.env.assets();
    let shared = EnvShared::new(cfg, &assets)
        .with_context(|| format!("loading H1 from {}", assets.display()))?;
    let n = a.envs.unwrap_or(8 * a.threads);
    let decimation = shared.cfg.control.decimation;
    let steps = (a.seconds / shared.cfg.control.policy_dt_s()).round() as u32;
    let mut venv = VecEnv::new(std::sync::Arc::clone(&shared), n, a.seed, a.threads)?;
    let mut raw = VecEnv::new(shared, n, a.seed, a.threads)?;
    let actions = vec![0.0f32; n * ACTION_DIM];
    eprintln!(
        "sim bench: {n} envs, {} threads, {steps} policy steps each, best of 3; the zero action \
         on the legacy stiff legs (600/5), so each env stands the whole time",
        a.threads
    );
    // Alternate the two loops and keep the best of each, so warm-up and noise from other
    // processes hit both alike.
    let (mut env_s, mut raw_s) = (f64::MAX, f64::MAX);
    for _ in 0..3 {
        let t = Instant::now();
        raw.step_physics_only(steps);
        raw_s = raw_s.min(t.elapsed().as_secs_f64());
        let t = Instant::now();
        for _ in 0..steps {
            venv.step(&actions)?;
        }
        env_s = env_s.min(t.elapsed().as_secs_f64());
    }
    let env_steps_per_s = (n as f64 * steps as f64) / env_s;
    let raw_mj_steps_per_s = (n as f64 * (steps * decimation) as f64) / raw_s;
    let overhead_ratio = env_steps_per_s * decimation as f64 / raw_mj_steps_per_s;
    let out = json!({
        "env_steps_per_s": env_steps_per_s,
        "raw_mj_steps_per_s": raw_mj_steps_per_s,
        "overhead_ratio": overhead_ratio,
        "threads": a.threads,
        "envs": n,
        "policy_steps_per_env": steps,
        "decimation": decimation,
        "timed": "zero action, legacy stiff legs (standing, no resets)",
        "randomize": venv.env(0).shared().cfg.randomization.enabled_families().iter().map(|f| f.name()).collect::<Vec<_>>(),
    });
    if a.json {
        println!("{out}");
    } else {
        println!("env steps/s {env_steps_per_s:.0}  raw mj_step/s {raw_mj_steps_per_s:.0}  overhead ratio {overhead_ratio:.3}  ({} threads)", a.threads);
    }
    Ok(())
}
