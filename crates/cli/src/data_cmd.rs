//! `drdp collect` and `drdp dataset …`: demonstrations from the expert, in the LeRobot v3
//! layout; inspection and verification.
use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use drdp_data::collect::{collect, read_manifest, CollectConfig};
use drdp_data::{parse_size, Setup};
use drdp_rl::policy::ExpertPolicy;
use drdp_sim::{default_assets_dir, SimConfig};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;
use std::path::PathBuf;
use std::sync::Arc;

#[derive(Args)]
pub struct CollectArgs {
    /// The expert: a run folder (with policy/) or a policy folder.
    #[arg(long)]
    expert: PathBuf,
    /// none, dynamics, perturbations, terrain, scales, init-state, terrain+perturbations, all.
    #[arg(long)]
    setup: String,
    /// Transitions: 500K, 2M, 8M or a number.
    #[arg(long)]
    size: String,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[arg(long)]
    out: PathBuf,
    #[arg(long, default_value_t = 64)]
    envs: usize,
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Transitions per data file.
    #[arg(long, default_value_t = 250_000)]
    transitions_per_file: u64,
    /// Reference clips for the init-state family (default: models/motions).
    #[arg(long)]
    motions: Option<PathBuf>,
    #[arg(long)]
    assets: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

#[derive(Subcommand)]
pub enum DatasetCommand {
    /// Totals, per-feature statistics, setup, expert and seed of a dataset.
    Inspect {
        dir: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Re-read every file and check counts, indices and values; exit ≠ 0 on any problem.
    Verify { dir: PathBuf },
}

pub fn run_collect(a: CollectArgs) -> Result<()> {
    let assets = a.assets.unwrap_or_else(default_assets_dir);
    let setup = Setup::parse(&a.setup)?;
    let size = parse_size(&a.size)?;
    let mut policy = ExpertPolicy::load(&a.expert)
        .with_context(|| format!("loading the expert from {}", a.expert.display()))?;
    // The expert's own training task (gains, pose, commands) with the setup's families.
    let base = policy.env.clone().unwrap_or_else(SimConfig::default);
    let source = if setup
        .families()
        .contains(&drdp_sim::config::Family::InitState)
    {
        let dir = a
            .motions
            .clone()
            .unwrap_or_else(drdp_motion::default_clips_dir);
        Some(
            Arc::new(drdp_motion::MotionLibrary::from_dir(&dir, &assets)?)
                as Arc<dyn drdp_sim::init_state::InitStateSource>,
        )
    } else {
        None
    };
    let cfg = CollectConfig {
        setup,
        size,
        seed: a.seed,
        num_envs: a.envs,
        threads: a.threads,
        transitions_per_file: a.transitions_per_file,
        expert: format!("{} ({})", a.expert.display(), policy.meta.iteration),
    };
    // Inference batches are small: one libtorch thread. More would spin in OpenMP between
    // steps and steal the cores the environments need (27 % of the time, measured with perf).
    tch::set_num_threads(1);
    let bar = ProgressBar::new(size);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} transitions {per_sec} eta {eta}")
            .expect("template"),
    );
    let report = collect(
        &mut policy,
        &cfg,
        &base,
        &a.out,
        &assets,
        source,
        &mut |d, _| bar.set_position(d),
    )?;
    bar.finish_and_clear();
    if a.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "{}: {} transitions, {} episodes in {} files ({} resumed); {:.0} transitions/s",
            a.out.display(),
            report.transitions,
            report.episodes,
            report.files,
            report.resumed_shards,
            report.transitions_per_s
        );
    }
    Ok(())
}

pub fn run_dataset(cmd: DatasetCommand) -> Result<()> {
    match cmd {
        DatasetCommand::Verify { dir } => {
            let (frames, episodes) = drdp_data::verify::verify(&dir)?;
            println!(
                "{}: ok ({frames} frames, {episodes} episodes)",
                dir.display()
            );
            Ok(())
        }
        DatasetCommand::Inspect { dir, json } => {
            let m = read_manifest(&dir)?.ok_or_else(|| {
                anyhow::anyhow!("{}: no manifest.json (not a drdp dataset)", dir.display())
            })?;
            let stats_path = dir.join("meta/stats.json");
            let stats: serde_json::Value = std::fs::read_to_string(&stats_path)
                .ok()
                .and_then(|t| serde_json::from_str(&t).ok())
                .unwrap_or(serde_json::Value::Null);
            let frames: u64 = m.shards.iter().map(|s| s.transitions).sum();
            let episodes: i64 = m.shards.iter().map(|s| s.episodes).sum();
            let bytes: u64 = walk_size(&dir);
            let out = json!({
                "dir": dir, "setup": m.config.setup.name(), "expert": m.config.expert, "seed": m.config.seed,
                "complete": m.complete, "frames": frames, "episodes": episodes, "files": m.shards.len(),
                "size_bytes": bytes, "mb_per_million_transitions": bytes as f64 / 1e6 / (frames.max(1) as f64 / 1e6),
                "stats": stats,
            });
            if json {
                println!("{out}");
            } else {
                println!(
                    "{} — setup {}, expert {}, seed {}",
                    dir.display(),
                    m.config.setup.name(),
                    m.config.expert,
                    m.config.seed
                );
                println!(
                    "{frames} frames, {episodes} episodes, {} files, {:.1} MB{}",
                    m.shards.len(),
                    bytes as f64 / 1e6,
                    if m.complete { "" } else { " (incomplete)" }
                );
            }
            Ok(())
        }
    }
}

fn walk_size(dir: &std::path::Path) -> u64 {
    let mut total = 0;
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            let p = e.path();
            total += if p.is_dir() {
                walk_size(&p)
            } else {
                e.metadata().map_or(0, |m| m.len())
            };
        }
    }
    total
}
