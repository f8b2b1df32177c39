use drdp_rl::policy::ExpertPolicy;
use drdp_sim::*;
fn main() {
    let dir = std::env::args().nth(1).unwrap();
    let mut p = ExpertPolicy::load(std::path::Path::new(&dir)).unwrap();
    let cfg = SimConfig::preset("eval-flat").unwrap();
    let shared = EnvShared::new(cfg, &default_assets_dir()).unwrap();
    let mut venv = VecEnv::new(shared, 1, 0, 1).unwrap();
    let mut a = vec![0.0f32; ACTION_DIM];
    let (mut sx, mut sy, mut sxx, mut syy, mut err, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let mut wsx = 0.0; let mut wsy = 0.0;
    for t in 0..500 {
        p.act(&venv.obs, &venv.privileged, &mut a);
        venv.step(&a).unwrap();
        let vx = venv.privileged[0] as f64; let vy = venv.privileged[1] as f64;
        let qv = venv.env(0).data().qvel();
        let (wx, wy) = (qv[0], qv[1]);
        if t >= 100 { sx += vx; sy += vy; sxx += vx*vx; syy += vy*vy; err += ((vx-1.0).powi(2)+vy*vy).sqrt(); n += 1.0; wsx += ((wx-1.0).powi(2)+wy*wy).sqrt(); wsy += wy; }
        if t % 5 == 0 && t >= 400 { println!("{t} local {vx:.3} {vy:.3} world {wx:.3} {wy:.3}"); }
    }
    let (mx, my) = (sx/n, sy/n);
    println!("mean vx {mx:.3} std {:.3}; mean vy {my:.3} std {:.3}; err {:.3}; world-frame err {:.3}, world vy mean {:.3}", (sxx/n-mx*mx).sqrt(), (syy/n-my*my).sqrt(), err/n, wsx/n, wsy/n);
}
