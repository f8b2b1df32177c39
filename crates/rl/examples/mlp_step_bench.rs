//! Times one PPO-shaped training step of the actor-critic MLPs (forward, backward) at the
//! update's minibatch size, with the matrix products in f32 and in bf16 (inputs and weights
//! cast down, f32 accumulation), on libtorch's CPU kernels: `cargo run --release -p drdp-rl
//! --example mlp_step_bench -- [batch] [threads]`.
use std::time::Instant;
use tch::{nn, Device, Kind, Tensor};

fn lin(x: &Tensor, w: &Tensor, b: &Tensor, bf16: bool) -> Tensor {
    if bf16 {
        x.to_kind(Kind::BFloat16)
            .linear(&w.to_kind(Kind::BFloat16), Some(&b.to_kind(Kind::BFloat16)))
            .to_kind(Kind::Float)
    } else {
        x.linear(w, Some(b))
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let batch: i64 = args.get(1).map_or(3072, |a| a.parse().unwrap());
    let threads: i32 = args.get(2).map_or(2, |a| a.parse().unwrap());
    tch::set_num_threads(threads);
    let vs = nn::VarStore::new(Device::Cpu);
    let dims = [[65i64, 512, 256, 128, 19], [71, 512, 256, 128, 1]];
    let mut layers = Vec::new();
    for (n, d) in dims.iter().enumerate() {
        let mut v = Vec::new();
        for i in 0..4 {
            let l = nn::linear(
                vs.root() / format!("m{n}") / i,
                d[i],
                d[i + 1],
                Default::default(),
            );
            v.push(l);
        }
        layers.push(v);
    }
    let obs = Tensor::randn([batch, 65], (Kind::Float, Device::Cpu));
    let obs_m = Tensor::randn([batch, 65], (Kind::Float, Device::Cpu));
    let cobs = Tensor::randn([batch, 71], (Kind::Float, Device::Cpu));
    for bf16 in [false, true] {
        let run = |x: &Tensor, ls: &Vec<nn::Linear>| -> Tensor {
            let mut h = x.shallow_clone();
            for (i, l) in ls.iter().enumerate() {
                h = lin(&h, &l.ws, l.bs.as_ref().unwrap(), bf16);
                if i < 3 {
                    h = h.elu();
                }
            }
            h
        };
        let mut times = Vec::new();
        for rep in 0..12 {
            let t = Instant::now();
            let a = run(&obs, &layers[0]);
            let am = run(&obs_m, &layers[0]);
            let v = run(&cobs, &layers[1]);
            let loss = a.square().mean(Kind::Float)
                + am.square().mean(Kind::Float)
                + v.square().mean(Kind::Float);
            for l in layers.iter().flatten() {
                for p in [&l.ws, l.bs.as_ref().unwrap()] {
                    let mut g = p.grad();
                    if g.defined() {
                        let _ = g.zero_();
                    }
                }
            }
            loss.backward();
            if rep >= 2 {
                times.push(t.elapsed().as_secs_f64() * 1e3);
            }
        }
        times.sort_by(|a, b| a.partial_cmp(b).unwrap());
        println!(
            "batch {batch}, {threads} threads, {}: median {:.1} ms, min {:.1} ms per step",
            if bf16 { "bf16 products" } else { "f32" },
            times[times.len() / 2],
            times[0]
        );
    }
}
