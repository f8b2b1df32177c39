//! `drdp expert …`: train the AMP expert (resumable) and evaluate it on the study's targets.
use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use drdp_eval::{evaluate, Target};
use drdp_rl::config::ExpertConfig;
use drdp_rl::policy::ExpertPolicy;
use drdp_rl::runner::Runner;
use drdp_sim::default_assets_dir;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;

#[derive(Subcommand)]
pub enum ExpertCommand {
    /// Train with PPO + AMP under domain randomization.
    Train(TrainArgs),
    /// Evaluate a trained expert with the study's protocol (SPEC §5).
    Eval(EvalArgs),
    /// Draw the learning curves of a run (DIR/learning_curves.png and .svg).
    Plot {
        /// The run folder (holding metrics.jsonl).
        run: PathBuf,
    },
}

#[derive(Args)]
pub struct TrainArgs {
    /// Expert config (TOML); default: the built-in defaults (quick scale).
    #[arg(long)]
    config: Option<PathBuf>,
    #[arg(long)]
    out: PathBuf,
    /// Continue the run in --out from its checkpoint.
    #[arg(long)]
    resume: bool,
    /// Override runner.iterations (total, counting resumed ones).
    #[arg(long)]
    iterations: Option<usize>,
    #[arg(long)]
    assets: Option<PathBuf>,
}

#[derive(Args)]
pub struct EvalArgs {
    /// A run folder (with policy/) or a policy folder.
    #[arg(long)]
    checkpoint: PathBuf,
    #[arg(long, default_value = "flat")]
    target: String,
    #[arg(long, default_value_t = 100)]
    envs: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Override the command (vx,vy,yaw_rate), e.g. -0.5,0,0 to check walking backward.
    #[arg(long, allow_hyphen_values = true)]
    command: Option<String>,
    #[arg(long)]
    assets: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

pub fn run(cmd: ExpertCommand) -> Result<()> {
    match cmd {
        ExpertCommand::Train(a) => train(a),
        ExpertCommand::Eval(a) => eval(a),
        ExpertCommand::Plot { run } => {
            let png = crate::plot::expert_curves(&run)?;
            println!("{}", png.display());
            Ok(())
        }
    }
}

fn train(a: TrainArgs) -> Result<()> {
    let assets = a.assets.unwrap_or_else(default_assets_dir);
    let mut runner = if a.resume && a.out.join("checkpoint").join("state.json").exists() {
        eprintln!("resuming {}", a.out.display());
        Runner::resume(&a.out, &assets)?
    } else {
        if a.resume {
            eprintln!("no checkpoint in {} yet: starting fresh", a.out.display());
        }
        let cfg = match &a.config {
            Some(p) => ExpertConfig::from_file(p)?,
            None => ExpertConfig::default(),
        };
        Runner::new(cfg, &a.out, &assets)?
    };
    if let Some(n) = a.iterations {
        runner.cfg.runner.iterations = n;
    }
    let total = runner.cfg.runner.iterations as u64;
    let bar = ProgressBar::new(total).with_position(runner.iteration as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} it {elapsed_precise} eta {eta} {msg}")
            .expect("template"),
    );
    runner.run(|s| {
        bar.set_position(s.iteration as u64);
        bar.set_message(format!(
            "{:.0} steps/s  return {:.2}  ep {:.1}s  track {:.2} m/s  style {:.2}  disc acc {:.2}/{:.2}  std {:.2}",
            s.steps_per_s, s.mean_return, s.mean_episode_length_s, s.tracking_error, s.style_reward,
            s.update.disc_expert_accuracy, s.update.disc_policy_accuracy, s.update.action_std
        ));
    })?;
    bar.finish();
    eprintln!(
        "done: {} iterations, {} env steps; policy in {}",
        runner.iteration,
        runner.env_steps,
        a.out.join("policy").display()
    );
    Ok(())
}

fn eval(a: EvalArgs) -> Result<()> {
    let assets = a.assets.unwrap_or_else(default_assets_dir);
    let target = Target::parse(&a.target)?;
    let mut policy = ExpertPolicy::load(&a.checkpoint)
        .with_context(|| format!("loading the expert from {}", a.checkpoint.display()))?;
    let result = if let Some(c) = &a.command {
        let v: Vec<f64> = c
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .context("--command must be vx,vy,yaw_rate")?;
        anyhow::ensure!(v.len() == 3, "--command must be vx,vy,yaw_rate");
        let mut cfg = target.config()?;
        cfg.commands.lin_vel_x_mps = drdp_sim::config::Range::point(v[0]);
        cfg.commands.lin_vel_y_mps = drdp_sim::config::Range::point(v[1]);
        cfg.commands.ang_vel_yaw_radps = drdp_sim::config::Range::point(v[2]);
        drdp_eval::evaluate_with(&mut policy, target, cfg, a.envs, a.seed, a.threads, &assets)?
    } else {
        evaluate(&mut policy, target, a.envs, a.seed, a.threads, &assets)?
    };
    if a.json {
        println!("{}", serde_json::to_string(&result)?);
    } else {
        println!("{result}");
    }
    Ok(())
}
