//! `drdp expert …`: train the AMP expert (resumable) and evaluate it on the study's targets.
use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use drdp_eval::Target;
use drdp_rl::config::{Bf16Matmul, ExpertConfig};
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
    pub(crate) envs: usize,
    /// Seeds the episodes' terrains, parameters and pushes.
    #[arg(long, default_value_t = 0)]
    pub(crate) seed: u64,
    #[arg(long, default_value_t = 2)]
    pub(crate) threads: usize,
    #[arg(long)]
    pub(crate) assets: Option<PathBuf>,
}

impl Episodes {
    /// Evaluates `policy` on `target`, under `cfg` when given (else the target's preset);
    /// with `style`, also against the shipped clip nearest the command.
    pub(crate) fn evaluate(
        &self,
        policy: &mut dyn drdp_sim::BatchPolicy,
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
    #[arg(long, allow_hyphen_values = true, value_parser = parse_command)]
    command: Option<[f64; 3]>,
    /// Change one setting of the target's env config, KEY=VALUE with KEY a TOML path, e.g.
    /// physics.terrain_contacts=feet (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    settings: Vec<String>,
    /// Act with N(0, σ²) added to every action, as PPO's training rollouts do (0: the mean
    /// actions, the study's protocol).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    action_noise: f32,
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct FeaturesArgs {
    /// A run folder (policy/ and config.toml: its clip weights and feature clip), or one of
    /// its snapshots (RUN/snapshots/it-NNNNN: the run's config.toml two levels up).
    #[arg(long)]
    checkpoint: PathBuf,
    #[arg(long, default_value = "flat")]
    target: String,
    /// Hold this command (vx,vy,yaw_rate) for the whole rollout, e.g. 0,0,0.5.
    #[arg(long, allow_hyphen_values = true, value_parser = parse_command)]
    command: Option<[f64; 3]>,
    /// Seconds of rollout per env.
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// Add N(0, σ²) to every action, as PPO's exploration does in training rollouts (the
    /// run's action std is in metrics.jsonl: `update.action_std`); 0: the policy's mean.
    #[arg(long, default_value_t = 0.0)]
    action_noise: f32,
    /// ρ of that noise in time (AR(1), as `ppo.noise_correlation`); 0: white.
    #[arg(long, default_value_t = 0.0)]
    noise_correlation: f64,
    /// Low-pass the AMP features (policy and clips) with this time constant in seconds
    /// instead of the run's `amp.feature_filter_s`, to see what a filter hides; the run's
    /// own discriminator is then not shown (it was trained on its own features).
    #[arg(long)]
    feature_filter_s: Option<f64>,
    /// Also train fresh discriminators (the run's architecture and gradient penalty) on these
    /// pairs — on every feature, on each group alone, on all but each group — and report
    /// their held-out accuracy: which features let it separate policy from reference.
    #[arg(long)]
    probe: bool,
    /// Training batches per probe.
    #[arg(long, default_value_t = 400)]
    probe_steps: usize,
    /// List this many single features, the most separable first (a threshold's accuracy),
    /// with their means and spreads in their own units (`--json` lists all 114).
    #[arg(long, default_value_t = 8)]
    top_features: usize,
    #[command(flatten)]
    episodes: Episodes,
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct RankArgs {
    /// The run folder (holding snapshots/it-NNNNN/).
    pub(crate) run: PathBuf,
    #[arg(long, default_value = "randomized")]
    pub(crate) target: String,
    /// Hold this command (vx,vy,yaw_rate) for the whole episode, e.g. 0,0,0.5.
    #[arg(long, allow_hyphen_values = true, value_parser = parse_command)]
    pub(crate) command: Option<[f64; 3]>,
    #[command(flatten)]
    pub(crate) episodes: Episodes,
    /// The best snapshot is the best-tracking one among those with at least this success
    /// rate (the most successful one when none reaches it).
    #[arg(long, default_value_t = 0.95)]
    pub(crate) min_success: f64,
    /// Print the ranking as JSON lines instead of a table.
    #[arg(long)]
    pub(crate) json: bool,
    /// Instead of one target: the whole end-of-training ranking — every target and command
    /// of a `[rank]` section (the run's own `config.toml`, or --config's), the best written
    /// as RUN/best/ — e.g. to rank a finished run on held commands it was not ranked on.
    #[arg(long, conflicts_with_all = ["target", "command", "min_success", "json"])]
    pub(crate) best: bool,
    /// The expert config whose `[rank]` --best uses (default: RUN/config.toml).
    #[arg(long, requires = "best")]
    pub(crate) config: Option<PathBuf>,
    /// Rank only the snapshots from this iteration on (default: all; with --best, the
    /// config's `rank.from_iteration`).
    #[arg(long)]
    pub(crate) from_iteration: Option<usize>,
}

pub fn run(cmd: ExpertCommand) -> Result<()> {
    match cmd {
        ExpertCommand::Train(a) => train(a),
        ExpertCommand::Eval(a) => eval(a),
        ExpertCommand::Rank(a) => crate::expert_rank::rank(a),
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
    match runner.cfg.ppo.bf16_matmul {
        Bf16Matmul::On => crate::warn_if_bf16_is_emulated("ppo.bf16_matmul"),
        Bf16Matmul::Auto => eprintln!(
            "ppo.bf16_matmul = \"auto\": {}",
            if Bf16Matmul::Auto.active() {
                "bf16 matrix products (this CPU has AVX-512-BF16)"
            } else {
                "f32 matrix products (this CPU has no AVX-512-BF16; bf16 would be emulated, ~20x slower)"
            }
        ),
        Bf16Matmul::Off => {}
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
    if runner.cfg.rank.enabled && !a.out.join("snapshots").is_dir() {
        eprintln!(
            "no snapshots yet (the first is at iteration {}): nothing to rank",
            runner.cfg.runner.checkpoint_every
        );
    } else if runner.cfg.rank.enabled {
        eprintln!(
            "ranking the snapshots from iteration {} on ({} on {}, validation seed {})",
            runner.cfg.rank.from_iteration,
            runner.cfg.rank.envs,
            runner.cfg.rank.targets.join(" and "),
            runner.cfg.rank.seed
        );
        let table = crate::expert_rank::rank_run(
            &a.out,
            &runner.cfg,
            runner.cfg.runner.env_threads,
            Some(&assets),
        )?;
        println!("{table}");
        eprintln!("best policy in {}", a.out.join("best").display());
    }
    Ok(())
}

/// "vx,vy,yaw_rate" as three numbers.
fn parse_command(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("`{s}`: use vx,vy,yaw_rate, e.g. -0.5,0,0"))?;
    match v[..] {
        [vx, vy, w] if v.iter().all(|x| x.is_finite()) => Ok([vx, vy, w]),
        _ => Err(format!("`{s}`: use three finite numbers vx,vy,yaw_rate")),
    }
}

/// The env config of `target` with its command held at `command` (vx, vy, yaw rate) for the
/// whole episode.
pub(crate) fn command_config(target: Target, command: [f64; 3]) -> Result<drdp_sim::SimConfig> {
    let mut cfg = target.config()?;
    let point = drdp_sim::config::Range::point;
    cfg.commands.lin_vel_x_mps = point(command[0]);
    cfg.commands.lin_vel_y_mps = point(command[1]);
    cfg.commands.ang_vel_yaw_radps = point(command[2]);
    Ok(cfg)
}

/// `--action-noise` of `expert eval` and `expert features`: a finite σ ≥ 0.
fn check_action_noise(sigma: f32) -> Result<()> {
    anyhow::ensure!(
        sigma >= 0.0 && sigma.is_finite(),
        "--action-noise must be ≥ 0"
    );
    Ok(())
}

fn eval(a: EvalArgs) -> Result<()> {
    let target = Target::parse(&a.target)?;
    let mut policy = ExpertPolicy::load(&a.checkpoint)
        .with_context(|| format!("loading the expert from {}", a.checkpoint.display()))?;
    let cfg = a.command.map(|c| command_config(target, c)).transpose()?;
    let cfg = match a.settings.is_empty() {
        true => cfg,
        false => {
            let mut c = match cfg {
                Some(c) => c,
                None => target.config()?,
            };
            for s in &a.settings {
                let (k, v) = s
                    .split_once('=')
                    .with_context(|| format!("--set {s}: use KEY=VALUE"))?;
                anyhow::ensure!(
                    !k.trim().starts_with("control."),
                    "--set {s}: the expert runs on the control block it was trained with \
                     (its policy/env.toml); a target sets terrain, randomization, commands \
                     and episodes"
                );
                c = c.with_setting(k.trim(), v.trim())?;
            }
            Some(c)
        }
    };
    check_action_noise(a.action_noise)?;
    let result = match a.action_noise {
        0.0 => a.episodes.evaluate(&mut policy, target, cfg, true)?,
        sigma => {
            let mut noisy = drdp_rl::exploration::NoisyPolicy::new(policy, sigma, a.episodes.seed);
            a.episodes.evaluate(&mut noisy, target, cfg, true)?
        }
    };
    if a.json {
        println!("{}", serde_json::to_string(&result)?);
    } else {
        println!("{result}");
    }
    Ok(())
}

fn features(a: FeaturesArgs) -> Result<()> {
    use drdp_rl::amp_diagnostics as diag;
    let target = Target::parse(&a.target)?;
    let own = a.checkpoint.join("config.toml");
    let cfg_file = match own.is_file() {
        true => own,
        false => a.checkpoint.join("../../config.toml"),
    };
    anyhow::ensure!(
        cfg_file.is_file(),
        "{}: no config.toml here or two levels up — give a run folder or one of its snapshots \
         (RUN/best holds the policy only; its ranking.md names the snapshot it came from)",
        a.checkpoint.display()
    );
    let mut cfg = ExpertConfig::from_file(&cfg_file)
        .with_context(|| format!("{} (the run's config)", cfg_file.display()))?;
    let own_filter = a
        .feature_filter_s
        .is_none_or(|t| t == cfg.amp.feature_filter_s);
    if let Some(t) = a.feature_filter_s {
        anyhow::ensure!(
            (0.0..=1.0).contains(&t),
            "--feature-filter-s must lie in [0, 1] s (0: raw features)"
        );
        cfg.amp.feature_filter_s = t;
    }
    let assets = a.episodes.assets.clone().unwrap_or_else(default_assets_dir);
    let lib = drdp_rl::runner::motion_library(&cfg.amp, &assets)?;
    let mut policy = ExpertPolicy::load(&a.checkpoint)
        .with_context(|| format!("loading the expert from {}", a.checkpoint.display()))?;
    let env = match a.command {
        Some(c) => command_config(target, c)?,
        None => target.config()?,
    };
    let steps = (a.seconds / env.control.policy_dt_s()).round() as usize;
    let e = &a.episodes;
    check_action_noise(a.action_noise)?;
    anyhow::ensure!(
        (0.0..1.0).contains(&a.noise_correlation),
        "--noise-correlation must lie in [0, 1)"
    );
    let pol = diag::policy_transitions(
        &mut policy,
        env,
        e.envs,
        steps,
        e.seed,
        e.threads,
        a.action_noise,
        a.noise_correlation,
        cfg.amp.feature_filter_s,
        &assets,
    )?;
    let n = pol.len();
    let norm = drdp_rl::runner::amp_feature_normalizer(Some(&lib), &cfg.amp, cfg.ppo.obs_clip);
    let reference = diag::reference_transitions(&lib, n, e.seed);
    // The floor: a second reference sample against the first (sampling noise only).
    let reference2 = diag::reference_transitions(&lib, n, e.seed + 1);
    let stats = diag::compare(&pol.pairs, &reference.pairs, &norm);
    let mut per_feature = diag::feature_stats(&pol.pairs, &reference.pairs, &norm);
    let floor = diag::compare(&reference2.pairs, &reference.pairs, &norm);
    // The run's own discriminator (its checkpoint's): the style reward it pays these
    // transitions, against what it pays the clips'.
    let trained = match cfg.amp.enabled && own_filter {
        true => {
            let d = diag::TrainedDiscriminator::load(&a.checkpoint.join("checkpoint"), &cfg.amp)?;
            Some(d.verdict(&pol, &reference, &norm))
        }
        false => None,
    };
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
                &pol.pairs,
                &reference.pairs,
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
            serde_json::json!({"pairs": n, "target": target.name(), "command": a.command, "action_noise": a.action_noise, "policy_vs_reference": stats, "reference_vs_reference": floor, "probes": probes,
                "trained_discriminator": trained, "features": per_feature.iter().map(|f| {
                    let mut v = serde_json::to_value(f).expect("plain numbers");
                    v["name"] = feature_name(f.feature).into();
                    v
                }).collect::<Vec<_>>()})
        );
        return Ok(());
    }
    println!(
        "{n} policy (s, s') pairs on the {} target vs as many reference pairs (clip weights of {}), normalized as the discriminator sees them",
        target.name(),
        cfg_file.display()
    );
    println!(
        "{:<13} {:>10} {:>9} {:>17} {:>34} {:>10} | reference vs reference: {:>8} {:>8}",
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
            "{:<13} {:>10.3} {:>9.3} {:>17.3} {:>34} {:>10.3} | {:>32.3} {:>8.3}",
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
    if a.top_features > 0 {
        per_feature.sort_by(|x, y| y.threshold_accuracy.total_cmp(&x.threshold_accuracy));
        println!(
            "most separable single features (own units; normalized shift):\n  {:<40} {:>8} {:>17} {:>17} {:>7}",
            "feature", "1-D acc", "policy mean ± std", "clips mean ± std", "shift"
        );
        for f in per_feature.iter().take(a.top_features) {
            println!(
                "  {:<40} {:>8.3} {:>8.3} ± {:<6.3} {:>8.3} ± {:<6.3} {:>7.2}",
                feature_name(f.feature),
                f.threshold_accuracy,
                f.policy_mean,
                f.policy_std,
                f.reference_mean,
                f.reference_std,
                f.shift
            );
        }
    }
    if let Some(diag::Verdict {
        policy: p,
        reference: r,
    }) = trained
    {
        println!(
            "the run's discriminator: policy style reward {:.3} (score {:.2}, judged reference {:.3}); clips {:.3} (score {:.2}, {:.3})",
            p.style_reward, p.score, p.judged_reference, r.style_reward, r.score, r.judged_reference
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

/// `s.joint_pos[3]`-style names for the 2 × 57 pair layout, with the joint's name for the
/// joint groups (`s'.joint_pos[13] left_shoulder_yaw`).
fn feature_name(i: usize) -> String {
    let d = drdp_motion::AMP_FEATURE_DIM;
    let (frame, k) = if i >= d { ("s'", i - d) } else { ("s", i) };
    let (g, r) = drdp_rl::amp_diagnostics::GROUPS
        .iter()
        .find(|(_, r)| r.contains(&k))
        .expect("every feature is in a group");
    let j = k - r.start;
    match *g {
        "joint_pos" | "joint_vel" => format!("{frame}.{g}[{j}] {}", drdp_sim::JOINT_NAMES[j]),
        _ => format!("{frame}.{g}[{j}]"),
    }
}
