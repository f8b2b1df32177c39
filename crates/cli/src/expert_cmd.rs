//! `drdp expert …`: train the AMP expert (resumable) and evaluate it on the study's targets.
use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use drdp_eval::Target;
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
    /// Evaluate every snapshot a run kept (runner.keep_snapshots) and rank them; resumable
    /// (results cached in RUN/snapshots/ranking-TARGET-ENVS-SEED.jsonl).
    Rank(RankArgs),
    /// Why the AMP discriminator can tell the policy from the reference clips: per feature
    /// group, the policy's (s, s′) transitions against the clips', in the discriminator's
    /// normalized space (shift, spread, single-feature separability, Fréchet distance).
    Features(FeaturesArgs),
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

/// How many evaluation episodes, drawn how, on how many threads (SPEC §5 protocol).
#[derive(Args)]
pub struct Episodes {
    #[arg(long, default_value_t = 100)]
    envs: usize,
    /// Seeds the episodes' terrains, parameters and pushes.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[arg(long, default_value_t = 2)]
    threads: usize,
    #[arg(long)]
    assets: Option<PathBuf>,
}

impl Episodes {
    /// Evaluates `policy` on `target`, under `cfg` when given (else the target's preset);
    /// with `style`, also against the shipped clip nearest the command.
    fn evaluate(
        &self,
        policy: &mut ExpertPolicy,
        target: Target,
        cfg: Option<drdp_sim::SimConfig>,
        style: bool,
    ) -> Result<drdp_eval::EvalResult> {
        let assets = self.assets.clone().unwrap_or_else(default_assets_dir);
        let cfg = match cfg {
            Some(c) => c,
            None => target.config()?,
        };
        let reference = match style {
            true => Some(drdp_eval::Reference::shipped_for(&cfg, &assets)?),
            false => None,
        };
        Ok(drdp_eval::evaluate_against(
            policy,
            target,
            cfg,
            self.envs,
            self.seed,
            self.threads,
            &assets,
            reference.as_ref(),
        )?)
    }
}

#[derive(Args)]
pub struct EvalArgs {
    /// A run folder (with policy/) or a policy folder.
    #[arg(long)]
    checkpoint: PathBuf,
    #[arg(long, default_value = "flat")]
    target: String,
    #[command(flatten)]
    episodes: Episodes,
    /// Override the command (vx,vy,yaw_rate), e.g. -0.5,0,0 to check walking backward.
    #[arg(long, allow_hyphen_values = true)]
    command: Option<String>,
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct FeaturesArgs {
    /// A run folder (policy/ and config.toml: its clip weights and feature clip).
    #[arg(long)]
    checkpoint: PathBuf,
    #[arg(long, default_value = "flat")]
    target: String,
    /// Seconds of rollout per env.
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// Add N(0, σ²) to every action, as PPO's exploration does in training rollouts (the
    /// run's action std is in metrics.jsonl: `update.action_std`); 0: the policy's mean.
    #[arg(long, default_value_t = 0.0)]
    action_noise: f32,
    /// Also train fresh discriminators (the run's architecture and gradient penalty) on these
    /// pairs — on every feature, on each group alone, on all but each group — and report
    /// their held-out accuracy: which features let it separate policy from reference.
    #[arg(long)]
    probe: bool,
    /// Training batches per probe.
    #[arg(long, default_value_t = 400)]
    probe_steps: usize,
    #[command(flatten)]
    episodes: Episodes,
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct RankArgs {
    /// The run folder (holding snapshots/it-NNNNN/).
    run: PathBuf,
    #[arg(long, default_value = "randomized")]
    target: String,
    #[command(flatten)]
    episodes: Episodes,
    /// The best snapshot is the best-tracking one among those with at least this success
    /// rate (the most successful one when none reaches it).
    #[arg(long, default_value_t = 0.95)]
    min_success: f64,
    /// Print the ranking as JSON lines instead of a table.
    #[arg(long)]
    json: bool,
}

pub fn run(cmd: ExpertCommand) -> Result<()> {
    match cmd {
        ExpertCommand::Train(a) => train(a),
        ExpertCommand::Eval(a) => eval(a),
        ExpertCommand::Rank(a) => rank(a),
        ExpertCommand::Features(a) => features(a),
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
        let mirror = if s.update.symmetry_loss > 0.0 {
            format!("  mirror {:.3}", s.update.symmetry_loss)
        } else {
            String::new()
        };
        bar.set_message(format!(
            "{:.0} steps/s  return {:.2}  ep {:.1}s  track {:.2} m/s  style {:.2}  disc acc {:.2}/{:.2}  std {:.2}{mirror}",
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
    let target = Target::parse(&a.target)?;
    let mut policy = ExpertPolicy::load(&a.checkpoint)
        .with_context(|| format!("loading the expert from {}", a.checkpoint.display()))?;
    let cfg = match &a.command {
        Some(c) => {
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
            Some(cfg)
        }
        None => None,
    };
    let result = a.episodes.evaluate(&mut policy, target, cfg, true)?;
    if a.json {
        println!("{}", serde_json::to_string(&result)?);
    } else {
        println!("{result}");
    }
    Ok(())
}

#[derive(serde::Serialize, serde::Deserialize)]
struct Ranked {
    snapshot: String,
    result: drdp_eval::EvalResult,
}

/// The index of the best entry: lowest tracking error among those with success ≥
/// `min_success`, else the highest success (ties: lower tracking).
fn best_snapshot(results: &[&drdp_eval::EvalResult], min_success: f64) -> Option<usize> {
    let (success, tracking) = (
        |i: &usize| results[*i].metrics.success_rate,
        |i: &usize| results[*i].metrics.tracking,
    );
    let reaching = |i: &usize| success(i) >= min_success;
    if (0..results.len()).any(|i| reaching(&i)) {
        (0..results.len())
            .filter(reaching)
            .min_by(|a, b| tracking(a).total_cmp(&tracking(b)))
    } else {
        (0..results.len()).min_by(|a, b| {
            success(b)
                .total_cmp(&success(a))
                .then(tracking(a).total_cmp(&tracking(b)))
        })
    }
}

fn rank(a: RankArgs) -> Result<()> {
    let target = Target::parse(&a.target)?;
    let dir = a.run.join("snapshots");
    let mut snaps: Vec<String> = std::fs::read_dir(&dir)
        .with_context(|| {
            format!(
                "{}: no snapshots (train with `runner.keep_snapshots = true`)",
                dir.display()
            )
        })?
        .filter_map(|e| e.ok())
        .filter(|e| e.path().join("policy").is_dir())
        .filter_map(|e| e.file_name().into_string().ok())
        .filter(|n| n.starts_with("it-"))
        .collect();
    snaps.sort();
    anyhow::ensure!(
        !snaps.is_empty(),
        "{}: no snapshot folders (it-NNNNN/policy)",
        dir.display()
    );
    let cache = dir.join(format!(
        "ranking-{}-{}-{}.jsonl",
        target.name(),
        a.episodes.envs,
        a.episodes.seed
    ));
    // Earlier results; an unreadable line (a killed write) is dropped and redone.
    let mut done: Vec<Ranked> = std::fs::read_to_string(&cache)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    done.retain(|r| snaps.contains(&r.snapshot));
    let todo: Vec<&String> = snaps
        .iter()
        .filter(|s| !done.iter().any(|r| &r.snapshot == *s))
        .collect();
    let text: String = done
        .iter()
        .map(|r| serde_json::to_string(r).expect("serializes") + "\n")
        .collect();
    drdp_run::atomic::write_file(&cache, text.as_bytes())?;
    let bar = ProgressBar::new(todo.len() as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:30} {pos}/{len} snapshots {elapsed_precise} eta {eta} {msg}",
        )
        .expect("template"),
    );
    for s in todo {
        bar.set_message(s.clone());
        let path = dir.join(s);
        let mut policy = ExpertPolicy::load(&path)
            .with_context(|| format!("loading the expert from {}", path.display()))?;
        let result = a.episodes.evaluate(&mut policy, target, None, false)?;
        let r = Ranked {
            snapshot: s.clone(),
            result,
        };
        drdp_run::metrics::append_to(&cache, &r)?;
        done.push(r);
        bar.inc(1);
    }
    bar.finish_and_clear();
    done.sort_by(|x, y| x.snapshot.cmp(&y.snapshot));
    let results: Vec<&drdp_eval::EvalResult> = done.iter().map(|r| &r.result).collect();
    let best = best_snapshot(&results, a.min_success);
    if a.json {
        for r in &done {
            println!("{}", serde_json::to_string(r)?);
        }
    } else {
        println!(
            "{} on {} ({} envs, seed {}):",
            a.run.display(),
            target.name(),
            a.episodes.envs,
            a.episodes.seed
        );
        println!("  snapshot   success  tracking m/s  smoothness  mean velocity m/s");
        for (i, r) in done.iter().enumerate() {
            let m = &r.result.metrics;
            let v = r.result.mean_velocity_xy;
            println!(
                "{} {:<10} {:>7.3}  {:>12.3}  {:>10.1}  ({:.3}, {:.3})",
                if Some(i) == best { "*" } else { " " },
                r.snapshot,
                m.success_rate,
                m.tracking,
                m.smoothness,
                v[0],
                v[1]
            );
        }
    }
    if let Some(i) = best {
        eprintln!("best: {}", dir.join(&done[i].snapshot).display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn result(success: f64, tracking: f64) -> drdp_eval::EvalResult {
        serde_json::from_value(serde_json::json!({
            "target": "randomized", "policy": "x", "episodes": 1, "steps": 500,
            "success_rate": success, "success_rate_std": 0.0, "tracking": tracking,
            "tracking_std": 0.0, "smoothness": 0.0, "smoothness_std": 0.0,
            "mean_episode_length_s": 10.0
        }))
        .unwrap()
    }

    #[test]
    fn best_snapshot_tracks_best_among_the_successful_ones() {
        let rs = [result(0.97, 0.21), result(0.90, 0.15), result(0.99, 0.23)];
        let refs: Vec<_> = rs.iter().collect();
        assert_eq!(best_snapshot(&refs, 0.95), Some(0));
        // None reaches the bar: the most successful one.
        assert_eq!(best_snapshot(&refs, 0.995), Some(2));
        assert_eq!(best_snapshot(&[], 0.95), None);
    }
}

fn features(a: FeaturesArgs) -> Result<()> {
    use drdp_rl::amp_diagnostics as diag;
    let target = Target::parse(&a.target)?;
    let cfg_file = a.checkpoint.join("config.toml");
    let cfg = ExpertConfig::from_file(&cfg_file)
        .with_context(|| format!("{} (the run's config)", cfg_file.display()))?;
    let assets = a.episodes.assets.clone().unwrap_or_else(default_assets_dir);
    let lib = drdp_rl::runner::motion_library(&cfg.amp, &assets)?;
    let mut policy = ExpertPolicy::load(&a.checkpoint)
        .with_context(|| format!("loading the expert from {}", a.checkpoint.display()))?;
    let env = target.config()?;
    let steps = (a.seconds / env.control.policy_dt_s()).round() as usize;
    let e = &a.episodes;
    anyhow::ensure!(
        a.action_noise >= 0.0 && a.action_noise.is_finite(),
        "--action-noise must be ≥ 0"
    );
    let pol = diag::policy_transitions(
        &mut policy,
        env,
        e.envs,
        steps,
        e.seed,
        e.threads,
        a.action_noise,
        &assets,
    )?;
    let n = pol.len() / (2 * drdp_motion::AMP_FEATURE_DIM);
    let norm = drdp_rl::runner::amp_feature_normalizer(Some(&lib), &cfg.amp, cfg.ppo.obs_clip);
    let reference = diag::reference_transitions(&lib, n, e.seed);
    // The floor: a second reference sample against the first (sampling noise only).
    let reference2 = diag::reference_transitions(&lib, n, e.seed + 1);
    let stats = diag::compare(&pol, &reference, &norm);
    let floor = diag::compare(&reference2, &reference, &norm);
    // Probes: (label, visible features) → held-out accuracy.
    let mut probes: Vec<(String, f64)> = Vec::new();
    if a.probe {
        tch::set_num_threads(e.threads.max(1) as i32);
        let d = drdp_motion::AMP_FEATURE_DIM;
        let both = |r: &std::ops::Range<usize>| -> Vec<usize> {
            r.clone().chain(r.start + d..r.end + d).collect()
        };
        let mut sets: Vec<(String, Vec<usize>)> =
            vec![("all features".into(), (0..2 * d).collect())];
        for (g, r) in diag::GROUPS {
            sets.push((format!("{g} alone"), both(r)));
        }
        for (g, r) in diag::GROUPS {
            let drop = both(r);
            sets.push((
                format!("all but {g}"),
                (0..2 * d).filter(|c| !drop.contains(c)).collect(),
            ));
        }
        for (label, feats) in sets {
            let acc = diag::probe_accuracy(
                &pol,
                &reference,
                &norm,
                &feats,
                &cfg.amp.disc_hidden,
                cfg.amp.grad_penalty,
                a.probe_steps,
                e.seed,
            );
            eprintln!("probe {label}: held-out accuracy {acc:.3}");
            probes.push((label, acc));
        }
    }
    if a.json {
        let probes: serde_json::Map<String, serde_json::Value> = probes
            .iter()
            .map(|(l, v)| (l.clone(), (*v).into()))
            .collect();
        println!(
            "{}",
            serde_json::json!({"pairs": n, "target": target.name(), "action_noise": a.action_noise, "policy_vs_reference": stats, "reference_vs_reference": floor, "probes": probes})
        );
        return Ok(());
    }
    println!(
        "{n} policy (s, s') pairs on the {} target vs as many reference pairs (clip weights of {}), normalized as the discriminator sees them",
        target.name(),
        cfg_file.display()
    );
    println!(
        "{:<13} {:>10} {:>9} {:>17} {:>12} {:>10} | reference vs reference: {:>8} {:>8}",
        "group",
        "mean shift",
        "std ratio",
        "best 1-D accuracy",
        "(feature)",
        "Fréchet²",
        "1-D acc",
        "Fréchet²"
    );
    for (s, f) in stats.iter().zip(&floor) {
        println!(
            "{:<13} {:>10.3} {:>9.3} {:>17.3} {:>12} {:>10.3} | {:>32.3} {:>8.3}",
            s.group,
            s.mean_shift,
            s.std_ratio,
            s.best_threshold_accuracy,
            feature_name(s.best_feature),
            s.frechet,
            f.best_threshold_accuracy,
            f.frechet
        );
    }
    if !probes.is_empty() {
        println!(
            "fresh discriminators ({:?}, gradient penalty {}, {} batches), held-out accuracy:",
            cfg.amp.disc_hidden, cfg.amp.grad_penalty, a.probe_steps
        );
        for (label, acc) in &probes {
            println!("  {label:<22} {acc:.3}");
        }
    }
    Ok(())
}

/// `s.joint_pos[3]`-style names for the 2 × 57 pair layout.
fn feature_name(i: usize) -> String {
    let d = drdp_motion::AMP_FEATURE_DIM;
    let (frame, k) = if i >= d { ("s'", i - d) } else { ("s", i) };
    let (g, r) = drdp_rl::amp_diagnostics::GROUPS
        .iter()
        .find(|(_, r)| r.contains(&k))
        .expect("every feature is in a group");
    format!("{frame}.{g}[{}]", k - r.start)
}
