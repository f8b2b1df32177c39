//! A real generative model: on a toy task whose action sequences are bimodal given the
//! observation (+0.6 with probability 0.7, −0.6 with 0.3), DDIM samples reproduce both modes
//! in the right proportions — a mean regressor would put everything near +0.24.
use drdp_diffusion::model::{Denoiser, ModelConfig};
use drdp_diffusion::schedule::{BetaSchedule, Schedule};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tch::nn::{self, OptimizerConfig};
use tch::{Device, Kind, Tensor};

#[test]
fn samples_reproduce_both_modes() {
    let _rng = drdp_nn::rng::hold(0);
    tch::set_num_threads(2);
    let cfg = ModelConfig {
        obs_dim: 4,
        act_dim: 2,
        cmd_dim: 3,
        n_obs: 2,
        horizon: 4,
        d_model: 32,
        heads: 4,
        layers: 2,
        ff_dim: 64,
        dropout: 0.0,
    };
    let vs = nn::VarStore::new(Device::Cpu);
    let model = Denoiser::new(&vs.root(), &cfg);
    let sched = Schedule::new(BetaSchedule::SquaredcosCapV2, 100);
    let mut opt = nn::Adam::default().build(&vs, 1e-3).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let b = 256;
    for _ in 0..700 {
        let obs = Tensor::randn([b, 2, 4], (Kind::Float, Device::Cpu));
        let cmd = Tensor::zeros([b, 3], (Kind::Float, Device::Cpu));
        let modes: Vec<f32> = (0..b)
            .map(|_| if rng.random::<f64>() < 0.7 { 0.6 } else { -0.6 })
            .collect();
        let x0 = Tensor::from_slice(&modes)
            .view([b, 1, 1])
            .expand([b, 4, 2], false);
        let noise = Tensor::randn([b, 4, 2], (Kind::Float, Device::Cpu));
        let t: Vec<usize> = (0..b).map(|_| rng.random_range(0..100)).collect();
        let xt = sched.add_noise(&x0, &noise, &t);
        let tt = Tensor::from_slice(&t.iter().map(|&v| v as i64).collect::<Vec<_>>());
        let pred = model.forward(&xt, &tt, &obs, &cmd, true);
        let loss = (pred - noise).square().mean(Kind::Float);
        opt.backward_step(&loss);
    }
    // Sample 400 sequences with DDIM-10.
    let n = 400;
    let obs = Tensor::randn([n, 2, 4], (Kind::Float, Device::Cpu));
    let cmd = Tensor::zeros([n, 3], (Kind::Float, Device::Cpu));
    let noise = Tensor::randn([n, 4, 2], (Kind::Float, Device::Cpu));
    let sampler = drdp_diffusion::policy::Sampler {
        ddim_steps: 10,
        clip: true,
        prediction: Default::default(),
        spacing: Default::default(),
    };
    let x = drdp_diffusion::policy::ddim_sample(&model, &sched, noise, &obs, &cmd, &sampler);
    let m: Vec<f32> = Vec::try_from(&x.mean_dim(&[1i64, 2][..], false, Kind::Float)).unwrap();
    let pos = m.iter().filter(|&&v| (v - 0.6).abs() < 0.2).count() as f64 / n as f64;
    let neg = m.iter().filter(|&&v| (v + 0.6).abs() < 0.2).count() as f64 / n as f64;
    assert!(
        (pos - 0.7).abs() < 0.1 && (neg - 0.3).abs() < 0.1,
        "modes: +0.6 {pos}, −0.6 {neg} (want 0.7 / 0.3)"
    );
}
