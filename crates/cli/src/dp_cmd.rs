//! `drdp dp …`: train (around `drdp_diffusion::runner`), evaluate in the sim, replay against
//! a dataset, and benchmark the diffusion policy; argument parsing and printing only.
use anyhow::Result;
use clap::{Args, Subcommand};
use drdp_diffusion::inference::FrozenDenoiser;
use drdp_diffusion::model::{Denoiser, ModelConfig};
use drdp_diffusion::schedule::{BetaSchedule, Schedule};
use serde_json::json;
use std::time::Instant;
use tch::nn;
use tch::{Device, Kind, Tensor};

#[derive(Subcommand)]
pub enum DpCommand {
    /// Print a noise schedule (alphas_cumprod) and, with --ddim-steps, the DDIM timesteps.
    Schedule(ScheduleArgs),
    /// Action latency (batch 1, 1 thread, DDIM) and training throughput of the paper-size model.
    Bench(BenchArgs),
    /// Train a diffusion policy on one or more datasets.
    Train(TrainArgs),
    /// Evaluate a diffusion policy with the study's protocol (SPEC §5).
    Eval(EvalArgs),
    /// Open-loop check: feed a dataset's recorded observations to the policy and compare its
    /// actions with the recorded ones (imitation error without compounding drift).
    Replay(ReplayArgs),
}

#[derive(Args)]
pub struct ReplayArgs {
    #[arg(long)]
    checkpoint: std::path::PathBuf,
    #[arg(long)]
    dataset: std::path::PathBuf,
    /// Episodes replayed (the first N).
    #[arg(long, default_value_t = 4)]
    episodes: usize,
    /// Steps per episode at most.
    #[arg(long, default_value_t = 200)]
    steps: usize,
    #[arg(long, default_value_t = 10)]
    ddim_steps: usize,
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct TrainArgs {
    /// Dataset folders, comma-separated.
    #[arg(long, value_delimiter = ',')]
    dataset: Vec<std::path::PathBuf>,
    /// Training config (JSON or TOML of drdp_diffusion::trainer::TrainConfig); default: paper model.
    #[arg(long)]
    config: Option<std::path::PathBuf>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[arg(long)]
    out: std::path::PathBuf,
    /// Override the number of gradient steps.
    #[arg(long)]
    steps: Option<u64>,
    /// Save a checkpoint every N steps.
    #[arg(long, default_value_t = 1000)]
    checkpoint_every: u64,
    #[arg(long, default_value_t = 2)]
    threads: i32,
    /// cpu, cuda[:N] or auto (CUDA when usable; needs `make deps GPU=1`).
    #[arg(long, default_value = "cpu")]
    device: String,
    /// Continue the run in --out from its last checkpoint, exactly (same config and seed).
    #[arg(long)]
    resume: bool,
    /// Evaluate the EMA policy in the sim every N steps (at a checkpoint; 0: never). Results
    /// go to metrics.jsonl as `eval_*` lines and to the progress bar.
    #[arg(long, default_value_t = 0)]
    eval_every: u64,
    #[arg(long, default_value = "flat")]
    eval_target: String,
    #[arg(long, default_value_t = 10)]
    eval_envs: usize,
    #[arg(long, default_value_t = 5)]
    eval_ddim_steps: usize,
}

#[derive(Args)]
pub struct EvalArgs {
    #[arg(long)]
    checkpoint: std::path::PathBuf,
    #[arg(long, default_value = "flat")]
    target: String,
    #[arg(long, default_value_t = 100)]
    envs: usize,
    #[arg(long, default_value_t = 10)]
    ddim_steps: usize,
    /// Actions executed per plan (receding horizon; the paper: 1).
    #[arg(long, default_value_t = 1)]
    n_action: usize,
    /// DDIM step spacing, leading or trailing (default: what the checkpoint was trained with).
    #[arg(long)]
    ddim_spacing: Option<String>,
    /// Sample with the linear layers' weights in bf16 (faster at batch 1; f32 by default).
    #[arg(long)]
    bf16_weights: bool,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[arg(long, default_value_t = 2)]
    threads: usize,
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct ScheduleArgs {
    #[arg(long, default_value = "squaredcos_cap_v2")]
    beta: String,
    #[arg(long, default_value_t = 100)]
    train_steps: usize,
    #[arg(long)]
    ddim_steps: Option<usize>,
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct BenchArgs {
    #[arg(long, default_value_t = 10)]
    ddim_steps: usize,
    #[arg(long, default_value_t = 256)]
    batch: i64,
    /// Also save the benchmarked (random, paper-size) model as a checkpoint folder, so that
    /// `drdp export onnx --policy dp:DIR` can export the very network timed here.
    #[arg(long)]
    save: Option<std::path::PathBuf>,
    #[arg(long)]
    json: bool,
}

pub fn run(cmd: DpCommand) -> Result<()> {
    match cmd {
        DpCommand::Schedule(a) => {
            let kind = BetaSchedule::parse(&a.beta).ok_or_else(|| {
                anyhow::anyhow!("--beta `{}`: use squaredcos_cap_v2 or linear", a.beta)
            })?;
            anyhow::ensure!(a.train_steps >= 1, "--train-steps must be ≥ 1");
            let s = Schedule::new(kind, a.train_steps);
            let mut out = json!({ "beta": a.beta, "train_steps": a.train_steps, "alphas_cumprod": s.alphas_cumprod });
            if let Some(k) = a.ddim_steps {
                out["timesteps"] = json!(s.ddim_timesteps(k));
            }
            println!("{out}");
            Ok(())
        }
        DpCommand::Bench(a) => bench(a),
        DpCommand::Train(a) => train(a),
        DpCommand::Eval(a) => eval(a),
        DpCommand::Replay(a) => replay(a),
    }
}

fn train(a: TrainArgs) -> Result<()> {
    use drdp_diffusion::runner::{Event, Outcome, RunOptions, Runner};
    use drdp_diffusion::trainer::{TrainConfig, Trainer};
    anyhow::ensure!(
        !a.dataset.is_empty(),
        "--dataset: give at least one dataset folder"
    );
    let mut cfg = match &a.config {
        Some(p) => TrainConfig::from_file(p).map_err(anyhow::Error::msg)?,
        None => TrainConfig::default(),
    };
    cfg.seed = a.seed;
    if let Some(s) = a.steps {
        anyhow::ensure!(
            cfg.epochs == 0.0,
            "--steps {s}: the config sets `epochs = {}`, which decides the steps; drop one of the two",
            cfg.epochs
        );
        cfg.steps = s;
    }
    if let Err(m) = cfg.validate() {
        anyhow::bail!(
            "{}: {m}",
            a.config
                .as_ref()
                .map_or("the default config".into(), |p| p.display().to_string())
        );
    }
    tch::set_num_threads(a.threads);
    let data = drdp_data::reader::load(
        &a.dataset,
        &["observation.state", "action", "observation.command"],
    )?;
    eprintln!(
        "{} frames in {} episodes from {} dataset(s)",
        data.frames(),
        data.episode_ends.len(),
        a.dataset.len()
    );
    let device = drdp_nn::device::select(&a.device).map_err(anyhow::Error::msg)?;
    if device != tch::Device::Cpu {
        eprintln!("training on {device:?}");
    } else if cfg.bf16_matmul {
        crate::warn_if_bf16_is_emulated("bf16_matmul");
    }
    let trainer = Trainer::with_device(cfg, data, device)?;
    // With `epochs`, the trainer fixed the steps from the dataset's size.
    let cfg = trainer.cfg.clone();
    if cfg.epochs > 0.0 {
        eprintln!(
            "{} epochs of batch {}: {} steps",
            cfg.epochs, cfg.batch, cfg.steps
        );
    }
    let mut runner = Runner::open(
        trainer,
        RunOptions {
            out: a.out.clone(),
            resume: a.resume,
            checkpoint_every: a.checkpoint_every,
            eval_every: a.eval_every,
        },
    )?;
    if runner.trainer().step > 0 {
        eprintln!(
            "resuming {} at step {}",
            a.out.display(),
            runner.trainer().step
        );
    }
    let bar = indicatif::ProgressBar::new(cfg.steps);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:30} {pos}/{len} steps {elapsed_precise} eta {eta} {msg}",
        )
        .expect("template"),
    );
    bar.set_position(runner.trainer().step);
    let target = drdp_eval::Target::parse(&a.eval_target)?;
    let mut evaluate = |out: &std::path::Path, _step: u64| -> std::result::Result<_, String> {
        let mut policy = drdp_diffusion::policy::DpPolicy::load(out, a.eval_ddim_steps, 1, 0)
            .map_err(|e| e.to_string())?;
        let r = drdp_eval::evaluate(
            &mut policy,
            target,
            a.eval_envs,
            0,
            a.threads.max(1) as usize,
            &drdp_sim::default_assets_dir(),
        )
        .map_err(|e| e.to_string())?;
        tch::set_num_threads(a.threads);
        let fields = json!({"eval_target": target.name(), "eval_success_rate": r.metrics.success_rate, "eval_tracking": r.metrics.tracking, "eval_smoothness": r.metrics.smoothness});
        Ok(fields.as_object().expect("an object").clone())
    };
    crate::signals::catch_term();
    let outcome = runner.run(
        &mut evaluate,
        &crate::signals::terminated,
        &mut |ev| match ev {
            Event::Step { step, loss } => {
                bar.set_position(step);
                bar.set_message(format!("loss {loss:.4}"));
            }
            Event::Evaluated { step, fields } => bar.println(format!(
                "step {step}: {} success {:.2}, tracking {:.3} m/s, smoothness {:.1}",
                target.name(),
                fields["eval_success_rate"].as_f64().unwrap_or(f64::NAN),
                fields["eval_tracking"].as_f64().unwrap_or(f64::NAN),
                fields["eval_smoothness"].as_f64().unwrap_or(f64::NAN)
            )),
        },
    )?;
    if let Outcome::Stopped { step } = outcome {
        bar.abandon();
        anyhow::bail!(
            "stopped by SIGTERM after step {step}; checkpoint saved in {} (rerun with --resume to continue)",
            a.out.display()
        );
    }
    bar.finish();
    let panel = crate::plot::Panel {
        title: "diffusion loss (MSE on ε)".into(),
        x_label: "step".into(),
        series: vec![("loss".into(), runner.losses().to_vec())],
    };
    crate::plot::write_panels(&a.out.join("loss_curve"), &[panel], 1)?;
    eprintln!(
        "checkpoint in {}; loss curve in {}",
        a.out.display(),
        a.out.join("loss_curve.png").display()
    );
    Ok(())
}

fn eval(a: EvalArgs) -> Result<()> {
    let target = drdp_eval::Target::parse(&a.target)?;
    tch::set_num_threads(1);
    let mut policy =
        drdp_diffusion::policy::DpPolicy::load(&a.checkpoint, a.ddim_steps, a.n_action, a.seed)?;
    if let Some(sp) = &a.ddim_spacing {
        policy.meta.train.ddim_spacing = drdp_diffusion::schedule::Spacing::parse(sp)
            .ok_or_else(|| anyhow::anyhow!("--ddim-spacing {sp}: use leading or trailing"))?;
    }
    policy.use_bf16_weights(a.bf16_weights);
    let assets = drdp_sim::default_assets_dir();
    let cfg = target.config()?;
    let reference = drdp_eval::Reference::shipped_for(&cfg, &assets)?;
    let r = drdp_eval::evaluate_against(
        &mut policy,
        target,
        cfg,
        a.envs,
        a.seed,
        a.threads,
        &assets,
        Some(&reference),
    )?;
    if a.json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        println!("{r}");
    }
    Ok(())
}

fn replay(a: ReplayArgs) -> Result<()> {
    tch::set_num_threads(1);
    let data = drdp_data::reader::load(
        std::slice::from_ref(&a.dataset),
        &["observation.state", "action"],
    )?;
    let mut policy = drdp_diffusion::policy::DpPolicy::load(&a.checkpoint, a.ddim_steps, 1, 0)?;
    let r = drdp_diffusion::replay::replay(&mut policy, &data, a.episodes, a.steps)
        .ok_or_else(|| anyhow::anyhow!("{}: no frames to replay", a.dataset.display()))?;
    if a.json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        println!(
            "{} frames: normalized MSE {:.3} (predicting the mean: 1.0; repeating the last recorded action: {:.3})",
            r.frames, r.normalized_mse, r.hold_last_action_normalized_mse
        );
    }
    Ok(())
}

/// The bench's model as a checkpoint: its schedule (squaredcos, 100 steps, ε, leading DDIM)
/// and identity normalization (limits ±1).
fn save_bench_model(vs: &nn::VarStore, cfg: &ModelConfig, dir: &std::path::Path) -> Result<()> {
    use drdp_diffusion::normalize::MinMax;
    use drdp_diffusion::policy::CheckpointMeta;
    use drdp_diffusion::trainer::{Normalizers, TrainConfig};
    let unit = |d: i64| MinMax {
        min: vec![-1.0; d as usize],
        max: vec![1.0; d as usize],
    };
    let meta = CheckpointMeta {
        train: TrainConfig {
            model: cfg.clone(),
            diffusion_steps: 100,
            beta_schedule: BetaSchedule::SquaredcosCapV2,
            clip_sample: true,
            prediction: Default::default(),
            ddim_spacing: Default::default(),
            ..TrainConfig::default()
        },
        normalizers: Normalizers {
            obs: unit(cfg.obs_dim),
            action: unit(cfg.act_dim),
            command: unit(cfg.cmd_dim),
        },
        step: 0,
        control: Some(drdp_sim::config::ControlConfig::default()),
    };
    let tensors: Vec<(String, Tensor)> = vs.variables().into_iter().collect();
    let mut commit = drdp_run::atomic::Commit::new(dir)?;
    drdp_diffusion::policy::add_policy_files(&mut commit, &tensors, &meta)?;
    commit.finish()?;
    eprintln!("saved the benchmarked model to {}", dir.display());
    Ok(())
}

fn bench(a: BenchArgs) -> Result<()> {
    let cfg = ModelConfig::default();
    tch::manual_seed(0);
    let vs = nn::VarStore::new(Device::Cpu);
    let model = Denoiser::new(&vs.root(), &cfg);
    let sched = Schedule::new(BetaSchedule::SquaredcosCapV2, 100);
    let opts = (Kind::Float, Device::Cpu);
    // Latency: one action = one full DDIM sampling at batch 1, one thread.
    tch::set_num_threads(1);
    let obs = Tensor::randn([1, cfg.n_obs, cfg.obs_dim], opts);
    let cmd = Tensor::randn([1, cfg.cmd_dim], opts);
    let sampler = drdp_diffusion::policy::Sampler {
        ddim_steps: a.ddim_steps,
        clip: true,
        prediction: Default::default(),
        spacing: Default::default(),
    };
    // The policy samples with the frozen copy (`drdp_diffusion::inference`); the training
    // module's own forward is timed beside it.
    let frozen = FrozenDenoiser::of(&model);
    if let Some(dir) = &a.save {
        save_bench_model(&vs, &cfg, dir)?;
    }
    let reps = 30;
    let time_ms = |f: &dyn Fn() -> Tensor| {
        for _ in 0..3 {
            let _ = f();
        }
        let t0 = Instant::now();
        for _ in 0..reps {
            let _ = f();
        }
        t0.elapsed().as_secs_f64() * 1000.0 / reps as f64
    };
    let noise = || Tensor::randn([1, cfg.horizon, cfg.act_dim], opts);
    let latency_ms = time_ms(&|| {
        drdp_diffusion::policy::ddim_sample(&frozen, &sched, noise(), &obs, &cmd, &sampler)
    });
    let frozen16 = FrozenDenoiser::of_bf16(&model);
    let latency_bf16_weights_ms = time_ms(&|| {
        drdp_diffusion::policy::ddim_sample(&frozen16, &sched, noise(), &obs, &cmd, &sampler)
    });
    let latency_module_ms = time_ms(&|| {
        drdp_diffusion::policy::ddim_sample(&model, &sched, noise(), &obs, &cmd, &sampler)
    });
    // The same sampler in bf16 (oneDNN uses the AMX tiles where the CPU has them), and its
    // error against fp32 from the same noise, in normalized action units ([−1, 1]).
    let mut vs16 = nn::VarStore::new(Device::Cpu);
    let model16 = Denoiser::new(&vs16.root(), &cfg);
    vs16.copy(&vs)?;
    vs16.bfloat16();
    let bf = Kind::BFloat16;
    let (obs16, cmd16) = (obs.to_kind(bf), cmd.to_kind(bf));
    let x0 = Tensor::randn([1, cfg.horizon, cfg.act_dim], opts);
    let ref32 =
        drdp_diffusion::policy::ddim_sample(&model, &sched, x0.copy(), &obs, &cmd, &sampler);
    let got16 = drdp_diffusion::policy::ddim_sample(
        &model16,
        &sched,
        x0.to_kind(bf),
        &obs16,
        &cmd16,
        &sampler,
    );
    let bf16_err = (got16.to_kind(Kind::Float) - &ref32)
        .abs()
        .max()
        .double_value(&[]);
    let latency_bf16_ms = time_ms(&|| {
        let x = noise().to_kind(bf);
        drdp_diffusion::policy::ddim_sample(&model16, &sched, x, &obs16, &cmd16, &sampler)
    });
    // Training: the optimizer training uses (drdp_nn's AdamW with the default config's betas,
    // weight decay and gradient clip), at batch `batch`, two threads.
    tch::set_num_threads(2);
    let tc = drdp_diffusion::trainer::TrainConfig::default();
    let mut opt = drdp_nn::Adam::adamw(
        vs.variables().into_iter().collect(),
        tc.beta1,
        tc.beta2,
        tc.weight_decay,
    );
    let b = a.batch;
    let mut model = model;
    // Training throughput with f32 products, then with the decoder's products in bf16
    // (`bf16_matmul`, the AMX path), same model and optimizer.
    let throughput = |model: &Denoiser, opt: &mut drdp_nn::Adam| {
        let step = |opt: &mut drdp_nn::Adam| {
            let obs = Tensor::randn([b, cfg.n_obs, cfg.obs_dim], opts);
            let cmd = Tensor::randn([b, cfg.cmd_dim], opts);
            let noise = Tensor::randn([b, cfg.horizon, cfg.act_dim], opts);
            let x = Tensor::randn([b, cfg.horizon, cfg.act_dim], opts);
            let t = Tensor::randint(100, [b], (Kind::Int64, Device::Cpu));
            let loss = (model.forward(&x, &t, &obs, &cmd, true) - noise)
                .square()
                .mean(Kind::Float);
            opt.zero_grad();
            loss.backward();
            opt.clip_grad_norm(tc.grad_clip);
            opt.step(tc.learning_rate);
        };
        step(opt);
        let n = 5;
        let t0 = Instant::now();
        for _ in 0..n {
            step(opt);
        }
        (n as f64 * b as f64) / t0.elapsed().as_secs_f64()
    };
    let train_samples_per_s = throughput(&model, &mut opt);
    model.bf16_matmul = true;
    let train_bf16_samples_per_s = throughput(&model, &mut opt);
    let params: i64 = vs.variables().values().map(|t| t.numel() as i64).sum();
    let out = json!({
        "action_latency_ms": latency_ms, "action_latency_module_ms": latency_module_ms, "action_latency_bf16_weights_ms": latency_bf16_weights_ms, "action_latency_bf16_ms": latency_bf16_ms, "bf16_max_abs_error": bf16_err, "ddim_steps": a.ddim_steps, "train_samples_per_s": train_samples_per_s,
        "train_samples_per_s_bf16_matmul": train_bf16_samples_per_s,
        "batch": b, "parameters": params, "note": "fp32; batch 1; DDIM with x0 prediction samples well in 1 step (see BENCHMARKS.md)",
    });
    if a.json {
        println!("{out}");
    } else {
        println!("action latency {latency_ms:.2} ms fp32 ({latency_module_ms:.2} ms with the training module's forward, {latency_bf16_weights_ms:.2} ms with bf16 weights), {latency_bf16_ms:.2} ms bf16 (max error {bf16_err:.3}) (DDIM-{}, batch 1, 1 thread); training {train_samples_per_s:.0} samples/s f32, {train_bf16_samples_per_s:.0} with bf16 products (batch {b}); {params} parameters", a.ddim_steps);
    }
    Ok(())
}
