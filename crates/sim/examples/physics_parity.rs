//! Prints the H1 state after 1000 physics steps under a fixed torque sequence, on the model
//! drdp compiles (flat plane, scale 1). `bench/physics_parity.py` runs the same with the
//! Python `mujoco` package; the two outputs should agree to round-off.
//! `cargo run --release -p drdp-sim --example physics_parity`
use drdp_sim::model::{build_model, Ground};
use drdp_sim::*;
use mujoco_rs::prelude::*;

fn main() {
    let cfg = SimConfig::default();
    let h1 =
        build_model(&default_assets_dir(), 1.0, &Ground::Plane, &cfg).expect("run `make deps`");
    let mut data = MjData::new(&h1.model);
    data.qpos_mut()[2] = 1.0;
    for (j, q) in cfg.control.default_joint_pos_rad.iter().enumerate() {
        data.qpos_mut()[7 + j] = *q;
    }
    for step in 0..1000 {
        let t = step as f64 * 0.005;
        for j in 0..19 {
            data.ctrl_mut()[j] = 20.0 * (3.0 * t + j as f64).sin();
        }
        data.step();
    }
    let q: Vec<String> = data.qpos().iter().map(|v| format!("{v:.12e}")).collect();
    println!("{}", q.join(" "));
}
