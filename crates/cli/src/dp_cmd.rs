//! `drdp dp …`: diffusion-policy tools. So far: the noise schedule and the speed benchmark.
use anyhow::Result;
use clap::{Args, Subcommand};
use drdp_diffusion::model::{Denoiser, ModelConfig};
use drdp_diffusion::schedule::{ddim_step, BetaSchedule, Schedule};
use serde_json::json;
use std::time::Instant;
use tch::nn::{self, OptimizerConfig};
use tch::{Device, Kind, Tensor};

#[derive(Subcommand)]
pub enum DpCommand {
    /// Print a noise schedule (alphas_cumprod) and, with --ddim-steps, the DDIM timesteps.
    Schedule(ScheduleArgs),
    /// Action latency (batch 1, 1 thread, DDIM) and training throughput of the paper-size model.
    Bench(BenchArgs),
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
    }
}

fn bench(a: BenchArgs) -> Result<()> {
    let cfg = ModelConfig::default();
    tch::manual_seed(0);
    let vs = nn::VarStore::new(Device::Cpu);
    let model = Denoiser::new(&vs.root(), &cfg);
    let sched = Schedule::new(BetaSchedule::SquaredcosCapV2, 100);
    let steps = sched.ddim_timesteps(a.ddim_steps);
    let opts = (Kind::Float, Device::Cpu);
    // Latency: one action = one full DDIM sampling at batch 1, one thread.
    tch::set_num_threads(1);
    let obs = Tensor::randn([1, cfg.n_obs, cfg.obs_dim], opts);
    let cmd = Tensor::randn([1, cfg.cmd_dim], opts);
    let sample = || {
        tch::no_grad(|| {
            let mut x = Tensor::randn([1, cfg.horizon, cfg.act_dim], opts);
            for (i, &t) in steps.iter().enumerate() {
                let tt = Tensor::full([1], t as i64, (Kind::Int64, Device::Cpu));
                let eps = model.forward(&x, &tt, &obs, &cmd, false);
                x = ddim_step(
                    &sched,
                    &x,
                    &eps,
                    t,
                    steps.get(i + 1).copied(),
                    0.0,
                    None,
                    true,
                );
            }
            x
        })
    };
    for _ in 0..3 {
        let _ = sample();
    }
    let reps = 30;
    let t0 = Instant::now();
    for _ in 0..reps {
        let _ = sample();
    }
    let latency_ms = t0.elapsed().as_secs_f64() * 1000.0 / reps as f64;
    // Training: AdamW steps at batch `batch`, two threads.
    tch::set_num_threads(2);
    let mut opt = nn::AdamW::default().build(&vs, 1e-4)?;
    let b = a.batch;
    let step = |opt: &mut nn::Optimizer| {
        let obs = Tensor::randn([b, cfg.n_obs, cfg.obs_dim], opts);
        let cmd = Tensor::randn([b, cfg.cmd_dim], opts);
        let noise = Tensor::randn([b, cfg.horizon, cfg.act_dim], opts);
        let x = Tensor::randn([b, cfg.horizon, cfg.act_dim], opts);
        let t = Tensor::randint(100, [b], (Kind::Int64, Device::Cpu));
        let loss = (model.forward(&x, &t, &obs, &cmd, true) - noise)
            .square()
            .mean(Kind::Float);
        opt.backward_step(&loss);
    };
    step(&mut opt);
    let n = 5;
    let t0 = Instant::now();
    for _ in 0..n {
        step(&mut opt);
    }
    let train_samples_per_s = (n as f64 * b as f64) / t0.elapsed().as_secs_f64();
    let params: i64 = vs.variables().values().map(|t| t.numel() as i64).sum();
    let out = json!({
        "action_latency_ms": latency_ms, "ddim_steps": a.ddim_steps, "train_samples_per_s": train_samples_per_s,
        "batch": b, "parameters": params, "note": "naive sampler: memory re-encoded every step, no K/V cache, fp32",
    });
    if a.json {
        println!("{out}");
    } else {
        println!("action latency {latency_ms:.2} ms (DDIM-{}, batch 1, 1 thread); training {train_samples_per_s:.0} samples/s (batch {b}); {params} parameters", a.ddim_steps);
    }
    Ok(())
}
