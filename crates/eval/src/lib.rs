//! drdp-eval: the study's evaluation protocol (SPEC §5), shared by the expert and the
//! diffusion policies.
//!
//! - `Target`: flat without randomization, or randomized (terrain + evaluation dynamics).
//! - `evaluate`: N environments, one episode each of 10 s at the target's command; success
//!   rate, velocity tracking and action smoothness with their spread over episodes.
use drdp_sim::{
    BatchPolicy, EnvShared, SimConfig, SimError, VecEnv, ACTION_DIM, OBS_DIM, PRIVILEGED_DIM,
};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Target {
    Flat,
    Randomized,
}

impl Target {
    pub fn parse(s: &str) -> Result<Target, SimError> {
        match s {
            "flat" => Ok(Target::Flat),
            "randomized" | "rough" => Ok(Target::Randomized),
            other => Err(SimError::Config {
                key: "target".into(),
                message: format!("unknown target `{other}`; choose flat or randomized"),
            }),
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Target::Flat => "flat",
            Target::Randomized => "randomized",
        }
    }
    /// The env preset of the target (`configs/env/eval-*.toml`).
    pub fn config(self) -> Result<SimConfig, SimError> {
        SimConfig::preset(match self {
            Target::Flat => "eval-flat",
            Target::Randomized => "eval-randomized",
        })
    }
}

/// Metrics of one policy on one target (means over episodes, with standard deviations).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct EvalResult {
    pub target: Target,
    pub policy: String,
    pub episodes: usize,
    pub steps: u32,
    pub success_rate: f64,
    pub success_rate_std: f64,
    /// Mean over steps of ‖v_xy − v̂_xy‖ (base frame, m/s), averaged over episodes.
    pub tracking: f64,
    pub tracking_std: f64,
    /// Σ_t ‖a_t − a_{t−1}‖² over the episode, averaged over episodes.
    pub smoothness: f64,
    pub smoothness_std: f64,
    pub mean_episode_length_s: f64,
}

fn mean_std(xs: &[f64]) -> (f64, f64) {
    let n = xs.len().max(1) as f64;
    let m = xs.iter().sum::<f64>() / n;
    let v = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n;
    (m, v.sqrt())
}

/// Per-episode accumulators.
#[derive(Clone, Default)]
struct Episode {
    alive_steps: u32,
    tracking_sum: f64,
    smooth_sum: f64,
    fell: bool,
    done: bool,
}

/// Runs `envs` environments of `target` for one episode each with `policy`.
pub fn evaluate(
    policy: &mut dyn BatchPolicy,
    target: Target,
    envs: usize,
    seed: u64,
    threads: usize,
    assets: &Path,
) -> Result<EvalResult, SimError> {
    let cfg = target.config()?;
    evaluate_with(policy, target, cfg, envs, seed, threads, assets)
}

/// As `evaluate`, with an explicit env config (tests use shorter episodes).
pub fn evaluate_with(
    policy: &mut dyn BatchPolicy,
    target: Target,
    cfg: SimConfig,
    envs: usize,
    seed: u64,
    threads: usize,
    assets: &Path,
) -> Result<EvalResult, SimError> {
    let steps = cfg.episode_steps();
    let dt = cfg.control.policy_dt_s();
    let shared: Arc<EnvShared> = EnvShared::new(cfg, assets)?;
    let mut venv = VecEnv::new(shared, envs, seed, threads)?;
    let mut actions = vec![0.0f32; envs * ACTION_DIM];
    let mut prev = vec![0.0f32; envs * ACTION_DIM];
    let mut eps = vec![Episode::default(); envs];
    for e in 0..envs {
        policy.reset_env(e);
    }
    for t in 0..steps {
        policy.act(&venv.obs, &venv.privileged, &mut actions);
        // Command and velocity before the step are what the policy was asked and did.
        venv.step(&actions)?;
        for (e, ep) in eps.iter_mut().enumerate() {
            if ep.done {
                continue;
            }
            // The env that just ended was reset: read its last state from the terminal buffer.
            let ended = venv.terminated[e] == 1 || venv.timed_out[e] == 1;
            let p = if ended {
                &venv.terminal_privileged[e * PRIVILEGED_DIM..(e + 1) * PRIVILEGED_DIM]
            } else {
                &venv.privileged[e * PRIVILEGED_DIM..(e + 1) * PRIVILEGED_DIM]
            };
            let cmd = &p[6 + OBS_DIM - 22..6 + OBS_DIM - 19];
            let err = ((p[0] - cmd[0]) as f64).hypot((p[1] - cmd[1]) as f64);
            ep.tracking_sum += err;
            if t > 0 {
                let a = &actions[e * ACTION_DIM..(e + 1) * ACTION_DIM];
                let b = &prev[e * ACTION_DIM..(e + 1) * ACTION_DIM];
                ep.smooth_sum += a
                    .iter()
                    .zip(b)
                    .map(|(x, y)| ((x - y) as f64).powi(2))
                    .sum::<f64>();
            }
            ep.alive_steps += 1;
            if venv.terminated[e] == 1 {
                ep.fell = true;
                ep.done = true;
            } else if venv.timed_out[e] == 1 {
                ep.done = true;
            }
        }
        prev.copy_from_slice(&actions);
    }
    let success: Vec<f64> = eps.iter().map(|e| if e.fell { 0.0 } else { 1.0 }).collect();
    let tracking: Vec<f64> = eps
        .iter()
        .map(|e| e.tracking_sum / e.alive_steps.max(1) as f64)
        .collect();
    let smooth: Vec<f64> = eps.iter().map(|e| e.smooth_sum).collect();
    let lengths: Vec<f64> = eps.iter().map(|e| e.alive_steps as f64 * dt).collect();
    let (sr, sr_std) = mean_std(&success);
    let (tr, tr_std) = mean_std(&tracking);
    let (sm, sm_std) = mean_std(&smooth);
    Ok(EvalResult {
        target,
        policy: policy.name(),
        episodes: envs,
        steps,
        success_rate: sr,
        success_rate_std: sr_std,
        tracking: tr,
        tracking_std: tr_std,
        smoothness: sm,
        smoothness_std: sm_std,
        mean_episode_length_s: mean_std(&lengths).0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use drdp_sim::{default_assets_dir, ZeroPolicy};

    #[test]
    fn zero_policy_on_flat_stands_but_does_not_track() {
        let mut cfg = Target::Flat.config().unwrap();
        cfg.episode.length_s = 2.0;
        let r = evaluate_with(
            &mut ZeroPolicy,
            Target::Flat,
            cfg,
            4,
            0,
            1,
            &default_assets_dir(),
        )
        .unwrap();
        assert_eq!(r.success_rate, 1.0);
        assert_eq!(r.steps, 100);
        // Standing still against a 1 m/s command: tracking error ≈ 1 m/s.
        assert!((r.tracking - 1.0).abs() < 0.1, "{r:?}");
        assert_eq!(r.smoothness, 0.0);
        assert!((r.mean_episode_length_s - 2.0).abs() < 1e-9);
    }

    #[test]
    fn a_wild_policy_falls_and_is_not_smooth() {
        struct Wild(u32);
        impl BatchPolicy for Wild {
            fn act(&mut self, _o: &[f32], _p: &[f32], a: &mut [f32]) {
                self.0 += 1;
                let s = if self.0 % 2 == 0 { 3.0 } else { -3.0 };
                a.iter_mut().for_each(|x| *x = s);
            }
            fn name(&self) -> String {
                "wild".into()
            }
        }
        let mut cfg = Target::Flat.config().unwrap();
        cfg.episode.length_s = 4.0;
        let r = evaluate_with(
            &mut Wild(0),
            Target::Flat,
            cfg,
            3,
            0,
            1,
            &default_assets_dir(),
        )
        .unwrap();
        assert!(r.success_rate < 1.0, "{r:?}");
        assert!(r.smoothness > 100.0, "{r:?}");
    }
}
