//! How the default PD gains were chosen: survival time (s, of 20) of a zero action on flat
//! ground for leg gain sets, at body scales 0.8 / 1.0 / 1.2 and with all gains × 0.8.
//! `cargo run --release -p drdp-sim --example gain_sweep`
use drdp_sim::config::Pd;
use drdp_sim::*;

fn survive(cfg: &SimConfig, scale: f64) -> f64 {
    let mut cfg = cfg.clone();
    cfg.randomization.scale.enabled = true;
    cfg.randomization.scale.values = vec![scale];
    let shared = EnvShared::new(cfg, &default_assets_dir()).expect("run `make deps`");
    let mut env = H1Env::new(shared, 0, 0);
    let a = [0.0f32; ACTION_DIM];
    for i in 0..1000 {
        if env.step(&a).terminated {
            return i as f64 * 0.02;
        }
    }
    20.0
}

fn main() {
    let mut cfg = SimConfig::default();
    cfg.randomization.only(&[]);
    cfg.episode.length_s = 21.0;
    let sets = [
        ((200.0, 5.0), (300.0, 6.0), (40.0, 2.0)), // SPEC's starting point
        ((200.0, 5.0), (300.0, 6.0), (300.0, 5.0)),
        ((300.0, 5.0), (500.0, 5.0), (500.0, 5.0)),
        ((500.0, 5.0), (500.0, 5.0), (500.0, 5.0)),
        ((400.0, 5.0), (600.0, 5.0), (500.0, 5.0)),
        ((600.0, 5.0), (600.0, 5.0), (600.0, 5.0)), // chosen
        ((800.0, 5.0), (800.0, 5.0), (800.0, 5.0)),
    ];
    println!("hip kp/kd  knee kp/kd  ankle kp/kd | k=1.0  k=0.8  k=1.2  gains×0.8");
    for (hip, knee, ankle) in sets {
        cfg.control.gains.hip = Pd {
            kp: hip.0,
            kd: hip.1,
        };
        cfg.control.gains.knee = Pd {
            kp: knee.0,
            kd: knee.1,
        };
        cfg.control.gains.ankle = Pd {
            kp: ankle.0,
            kd: ankle.1,
        };
        let mut weak = cfg.clone();
        let g = &mut weak.control.gains;
        for pd in [
            &mut g.hip,
            &mut g.knee,
            &mut g.ankle,
            &mut g.torso,
            &mut g.shoulder,
            &mut g.elbow,
        ] {
            pd.kp *= 0.8;
            pd.kd *= 0.8;
        }
        println!(
            "{:>5}/{:<4} {:>5}/{:<4} {:>5}/{:<4}  | {:>5.2}  {:>5.2}  {:>5.2}  {:>5.2}",
            hip.0,
            hip.1,
            knee.0,
            knee.1,
            ankle.0,
            ankle.1,
            survive(&cfg, 1.0),
            survive(&cfg, 0.8),
            survive(&cfg, 1.2),
            survive(&weak, 1.0)
        );
    }
}
