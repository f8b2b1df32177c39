//! `evaluate`: N environments of a target, one episode each of 10 s at the target's command,
//! with any `BatchPolicy` (the expert, a diffusion policy, the zero policy).
use crate::gait::{GaitSummary, GaitTracker};
use crate::metrics::{mean_std, EpisodeMetrics, Summary};
use crate::reference::{Reference, StyleDistance};
use crate::target::Target;
use drdp_sim::{
    BatchPolicy, EnvShared, PrivilegedLayout, SimConfig, SimError, VecEnv, ACTION_DIM,
    PRIVILEGED_DIM,
};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;

/// Metrics of one policy on one target (means over episodes, with standard deviations).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct EvalResult {
    pub target: Target,
    pub policy: String,
    pub episodes: usize,
    pub steps: u32,
    /// Success rate, tracking (mean over steps of ‖v_xy − v̂_xy‖, base frame, m/s) and
    /// smoothness (Σ_t ‖a_t − a_{t−1}‖²), each averaged over episodes with its std.
    #[serde(flatten)]
    pub metrics: Summary,
    pub mean_episode_length_s: f64,
    /// Mean base velocity (xy, base frame, m/s) over steps and episodes: against the command
    /// it tells a tracking bias (slow, crabwise) from the stride's oscillation.
    #[serde(default)]
    pub mean_velocity_xy: [f64; 2],
    /// Mean over steps and episodes of |ω_z − ω̂_z| (rad/s), and the mean yaw rate reached:
    /// the tracking error counts linear velocity only. Absent (0) from older results.
    #[serde(default)]
    pub yaw_rate_error: f64,
    #[serde(default)]
    pub mean_yaw_rate: f64,
    /// Mean over episodes of |mean over steps of (ω_z − ω̂_z)| (rad/s): the heading's drift
    /// from the commanded one, blind to the stride's twist that `yaw_rate_error` counts.
    /// Absent (0) from older results.
    #[serde(default)]
    pub turn_rate_error: f64,
    /// How it walks (`gait`): none when no episode stepped. Absent from results written
    /// before it existed.
    #[serde(default)]
    pub gait: Option<GaitSummary>,
    /// How far its AMP-feature transitions lie from the reference clip's, with that clip's
    /// own gait (`evaluate_against` with a reference; absent otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub style: Option<StyleDistance>,
}

impl std::fmt::Display for EvalResult {
    /// One line: "POLICY on TARGET: success …, tracking … m/s, smoothness … (N episodes)".
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let m = &self.metrics;
        write!(
            f,
            "{} on {}: success {:.3} ± {:.3}, tracking {:.3} ± {:.3} m/s, smoothness {:.2} ± {:.2} ({} episodes; mean velocity ({:.3}, {:.3}) m/s; yaw rate {:.3} rad/s, error {:.3}, turn-rate error {:.3})",
            self.policy,
            self.target.name(),
            m.success_rate,
            m.success_rate_std,
            m.tracking,
            m.tracking_std,
            m.smoothness,
            m.smoothness_std,
            self.episodes,
            self.mean_velocity_xy[0],
            self.mean_velocity_xy[1],
            self.mean_yaw_rate,
            self.yaw_rate_error,
            self.turn_rate_error
        )?;
        match &self.gait {
            Some(g) => write!(f, "; {g}")?,
            None => write!(f, "; no episode stepped")?,
        }
        match &self.style {
            Some(s) => write!(f, "; {s}"),
            None => Ok(()),
        }
    }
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
    evaluate_against(policy, target, cfg, envs, seed, threads, assets, None)
}

/// As `evaluate_with`, and with a `reference` clip also the style distance: every (s, s′)
/// AMP-feature transition of an episode still running, against the clip's. The features
/// are computed after the step's gait and metrics are read (their kinematics refresh does
/// not change the physics), so every other number equals `evaluate_with`'s.
#[allow(clippy::too_many_arguments)]
pub fn evaluate_against(
    policy: &mut dyn BatchPolicy,
    target: Target,
    cfg: SimConfig,
    envs: usize,
    seed: u64,
    threads: usize,
    assets: &Path,
    reference: Option<&Reference>,
) -> Result<EvalResult, SimError> {
    // The target sets terrain and randomization; the robot runs the PD law it learned on.
    let cfg = drdp_sim::run_on_own_control(cfg, policy);
    let steps = cfg.episode_steps();
    let dt = cfg.control.policy_dt_s();
    let shared: Arc<EnvShared> = EnvShared::new(cfg, assets)?;
    let mut venv = VecEnv::new(shared, envs, seed, threads)?;
    let mut actions = vec![0.0f32; envs * ACTION_DIM];
    let mut eps = vec![EpisodeMetrics::default(); envs];
    let mut gaits = vec![GaitTracker::default(); envs];
    for e in 0..envs {
        policy.reset_env(e);
    }
    let mut active = vec![true; envs];
    let features =
        reference.map(|_| drdp_motion::amp::feature_hook(venv.env(0).shared().layout.clone()));
    let fd = drdp_motion::AMP_FEATURE_DIM;
    let mut state_features = vec![0.0f32; envs * fd];
    let mut pairs: Vec<f32> = Vec::new();
    if let Some(hook) = &features {
        for e in 0..envs {
            hook(venv.env_mut(e), &mut state_features[e * fd..(e + 1) * fd]);
        }
    }
    for _ in 0..steps {
        // One episode per env: an env whose episode ended is no longer stepped (its reset
        // copy would be discarded), and the evaluation stops once every episode is over. The
        // policy still acts on the whole batch, so its random draws do not depend on it.
        for (a, ep) in active.iter_mut().zip(&eps) {
            *a = !ep.finished;
        }
        if !active.iter().any(|a| *a) {
            break;
        }
        policy.act(&venv.obs, &venv.privileged, &mut actions);
        venv.step_active(&actions, Some(&active))?;
        for (e, ep) in eps.iter_mut().enumerate() {
            // An env that just ended was reset: read its last state from the terminal buffer.
            let ended = venv.terminated[e] == 1 || venv.timed_out[e] == 1;
            let p = if ended {
                &venv.terminal_privileged[e * PRIVILEGED_DIM..(e + 1) * PRIVILEGED_DIM]
            } else {
                &venv.privileged[e * PRIVILEGED_DIM..(e + 1) * PRIVILEGED_DIM]
            };
            let (vel, ang, cmd) = (
                &p[PrivilegedLayout::BASE_LIN_VEL],
                &p[PrivilegedLayout::BASE_ANG_VEL],
                &p[PrivilegedLayout::COMMAND],
            );
            let stepped = active[e] && !ended;
            if stepped {
                let env = venv.env(e);
                gaits[e].record(
                    dt,
                    env.feet_touching_ground(),
                    env.feet_position(),
                    env.terrain_under_feet(),
                );
            }
            ep.record(
                [vel[0], vel[1], ang[2]],
                [cmd[0], cmd[1], cmd[2]],
                &actions[e * ACTION_DIM..(e + 1) * ACTION_DIM],
                venv.terminated[e] == 1,
                venv.timed_out[e] == 1,
            );
            if let (Some(hook), true) = (&features, stepped) {
                let s = &mut state_features[e * fd..(e + 1) * fd];
                pairs.extend_from_slice(s);
                hook(venv.env_mut(e), s);
                pairs.extend_from_slice(s);
            }
        }
    }
    let s = Summary::of_episodes(&eps);
    let lengths: Vec<f64> = eps.iter().map(|e| e.steps as f64 * dt).collect();
    let mean_of =
        |f: &dyn Fn(&EpisodeMetrics) -> f64| mean_std(&eps.iter().map(f).collect::<Vec<_>>()).0;
    Ok(EvalResult {
        target,
        policy: policy.name(),
        episodes: envs,
        steps,
        metrics: s,
        mean_episode_length_s: mean_std(&lengths).0,
        mean_velocity_xy: [0, 1].map(|i| mean_of(&|e| e.mean_velocity()[i])),
        yaw_rate_error: mean_of(&|e| e.yaw_rate_error()),
        mean_yaw_rate: mean_of(&|e| e.mean_velocity()[2]),
        turn_rate_error: mean_of(&|e| e.turn_rate_error()),
        gait: GaitSummary::of(&gaits),
        style: reference.and_then(|r| r.distance(&pairs)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use drdp_sim::{default_assets_dir, ZeroPolicy};

    /// The zero action of a policy trained on the legacy stiff legs: its own control block.
    struct StiffZero;
    impl BatchPolicy for StiffZero {
        fn act(&mut self, o: &[f32], p: &[f32], a: &mut [f32]) {
            ZeroPolicy.act(o, p, a)
        }
        fn name(&self) -> String {
            "zero on stiff legs".into()
        }
        fn control(&self) -> Option<drdp_sim::config::ControlConfig> {
            Some(drdp_sim::config::ControlConfig::legacy())
        }
    }

    #[test]
    fn a_policy_runs_on_its_own_control_block() {
        // On the target's H1 gains a zero action falls (after ~1.3 s); the same action of a
        // policy that brings the stiff legs it was trained on stands.
        let mut cfg = Target::Flat.config().unwrap();
        cfg.episode.length_s = 3.0;
        let run = |p: &mut dyn BatchPolicy| {
            evaluate_with(p, Target::Flat, cfg.clone(), 2, 0, 1, &default_assets_dir()).unwrap()
        };
        assert_eq!(run(&mut ZeroPolicy).metrics.success_rate, 0.0);
        assert_eq!(run(&mut StiffZero).metrics.success_rate, 1.0);
    }

    #[test]
    fn zero_policy_on_flat_stands_but_does_not_track() {
        let mut cfg = Target::Flat.config().unwrap();
        cfg.episode.length_s = 2.0;
        let r = evaluate_with(
            &mut StiffZero,
            Target::Flat,
            cfg,
            4,
            0,
            1,
            &default_assets_dir(),
        )
        .unwrap();
        assert_eq!(r.metrics.success_rate, 1.0);
        assert_eq!(r.steps, 100);
        // Standing still against a 1 m/s command: tracking error ≈ 1 m/s.
        assert!((r.metrics.tracking - 1.0).abs() < 0.1, "{r:?}");
        assert!(r.mean_velocity_xy.iter().all(|v| v.abs() < 0.1), "{r:?}");
        assert_eq!(r.metrics.smoothness, 0.0);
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
        assert!(r.metrics.success_rate < 1.0, "{r:?}");
        assert!(r.metrics.smoothness > 100.0, "{r:?}");
    }
}
