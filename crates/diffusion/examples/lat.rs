use drdp_diffusion::inference::FrozenDenoiser;
use drdp_diffusion::model::{Denoiser, ModelConfig};
use drdp_diffusion::policy::{ddim_sample, Sampler};
use drdp_diffusion::schedule::{BetaSchedule, Schedule};
use std::time::Instant;
use tch::{nn, Device, Kind, Tensor};
fn main() {
    let which = std::env::args().nth(1).unwrap_or("frozen".into());
    let n: usize = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(300);
    tch::set_num_threads(1);
    let cfg = ModelConfig::default();
    let vs = nn::VarStore::new(Device::Cpu);
    let model = Denoiser::new(&vs.root(), &cfg);
    let frozen = if which == "bf16" {
        FrozenDenoiser::of_bf16(&model)
    } else {
        FrozenDenoiser::of(&model)
    };
    let sched = Schedule::new(BetaSchedule::SquaredcosCapV2, 100);
    let o = (Kind::Float, Device::Cpu);
    let obs = Tensor::randn([1, cfg.n_obs, cfg.obs_dim], o);
    let cmd = Tensor::randn([1, cfg.cmd_dim], o);
    let s = Sampler {
        ddim_steps: 1,
        clip: true,
        prediction: Default::default(),
        spacing: Default::default(),
    };
    let run = || {
        let x = Tensor::randn([1, cfg.horizon, cfg.act_dim], o);
        if which != "module" {
            ddim_sample(&frozen, &sched, x, &obs, &cmd, &s)
        } else {
            ddim_sample(&model, &sched, x, &obs, &cmd, &s)
        }
    };
    for _ in 0..20 {
        run();
    }
    let t = Instant::now();
    for _ in 0..n {
        run();
    }
    println!(
        "{which}: {:.3} ms",
        t.elapsed().as_secs_f64() * 1e3 / n as f64
    );
}
