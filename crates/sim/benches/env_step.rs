//! Criterion benchmarks of the hot paths: one policy step of one env (4 physics steps plus
//! observations and rewards), a reset with full randomization, and terrain generation.
use criterion::{criterion_group, criterion_main, Criterion};
use drdp_sim::terrain::{Heightmap, TerrainParams};
use drdp_sim::*;
use rand::SeedableRng;

/// The zero action on the legacy stiff legs, so the robot stands through the bench (on the
/// H1's own gains it falls within 1.3 s; the PD law costs the same whatever its gains).
fn shared(families: &[Family]) -> std::sync::Arc<EnvShared> {
    let mut cfg = SimConfig::default();
    cfg.randomization.only(families);
    cfg.control = drdp_sim::config::ControlConfig::legacy();
    EnvShared::new(cfg, &default_assets_dir()).expect("run `make deps`")
}

fn benches(c: &mut Criterion) {
    let a = [0.0f32; ACTION_DIM];
    let mut env = H1Env::new(shared(&[]), 0, 0);
    let (mut obs, mut privileged) = ([0.0f32; OBS_DIM], [0.0f32; PRIVILEGED_DIM]);
    c.bench_function("policy_step_flat", |b| {
        b.iter(|| {
            if env.step(&a).done() {
                env.reset();
            }
            env.write_observations(&mut obs, &mut privileged);
        })
    });
    let mut env = H1Env::new(shared(&[]), 0, 0);
    c.bench_function("physics_only_4_steps_flat", |b| {
        b.iter(|| env.step_physics_only(4))
    });
    let mut env = H1Env::new(shared(&Family::ALL), 0, 0);
    c.bench_function("reset_all_families", |b| b.iter(|| env.reset()));
    let cfg = SimConfig::default().randomization.terrain;
    let mut map = Heightmap::flat(&cfg);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let params = TerrainParams::sample(&cfg, &mut rng);
    c.bench_function("terrain_generate_401x401", |b| {
        b.iter(|| map.generate(&cfg, &params))
    });
}

criterion_group! {
    name = env_benches;
    config = Criterion::default().sample_size(20);
    targets = benches
}
criterion_main!(env_benches);
