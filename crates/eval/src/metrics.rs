//! The study's three metrics (SPEC §5) as pure per-episode accumulators, so their definitions
//! are tested on hand-made trajectories, apart from any simulation:
//! - success: the episode was not terminated (fall, base contact) before its end;
//! - tracking: mean over the episode's steps of ‖v_xy − v̂_xy‖ (m/s);
//! - smoothness: Σ_t ‖a_t − a_{t−1}‖² over the episode.
use serde::{Deserialize, Serialize};

/// One episode's running sums.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EpisodeMetrics {
    pub steps: u32,
    tracking_sum: f64,
    velocity_sum: [f64; 2],
    smooth_sum: f64,
    prev_action: Option<Vec<f32>>,
    pub terminated: bool,
    pub finished: bool,
}

impl EpisodeMetrics {
    /// Records one control step: the base velocity reached and the command it was asked for
    /// (xy, base frame), the action taken, and how the step ended. Steps after the episode
    /// ended are ignored.
    pub fn record(
        &mut self,
        velocity_xy: [f32; 2],
        command_xy: [f32; 2],
        action: &[f32],
        terminated: bool,
        timed_out: bool,
    ) {
        if self.finished {
            return;
        }
        let err = ((velocity_xy[0] - command_xy[0]) as f64)
            .hypot((velocity_xy[1] - command_xy[1]) as f64);
        self.tracking_sum += err;
        self.velocity_sum[0] += velocity_xy[0] as f64;
        self.velocity_sum[1] += velocity_xy[1] as f64;
        if let Some(prev) = &self.prev_action {
            self.smooth_sum += action
                .iter()
                .zip(prev)
                .map(|(a, b)| ((a - b) as f64).powi(2))
                .sum::<f64>();
        }
        self.prev_action = Some(action.to_vec());
        self.steps += 1;
        if terminated {
            self.terminated = true;
            self.finished = true;
        } else if timed_out {
            self.finished = true;
        }
    }

    pub fn success(&self) -> bool {
        !self.terminated
    }

    pub fn tracking(&self) -> f64 {
        self.tracking_sum / self.steps.max(1) as f64
    }

    pub fn smoothness(&self) -> f64 {
        self.smooth_sum
    }

    /// Mean base velocity (xy, base frame): with the command it splits the tracking error
    /// into a bias (walking slower, or crabwise) and the oscillation within each stride.
    pub fn mean_velocity(&self) -> [f64; 2] {
        let n = self.steps.max(1) as f64;
        [self.velocity_sum[0] / n, self.velocity_sum[1] / n]
    }
}

/// Mean and (population) standard deviation; (0, 0) for no values.
pub fn mean_std(xs: &[f64]) -> (f64, f64) {
    if xs.is_empty() {
        return (0.0, 0.0);
    }
    let n = xs.len() as f64;
    let m = xs.iter().sum::<f64>() / n;
    let v = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n;
    (m, v.sqrt())
}

/// The three metrics over a set of episodes (or of seeds), each with its spread.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub success_rate: f64,
    pub success_rate_std: f64,
    pub tracking: f64,
    pub tracking_std: f64,
    pub smoothness: f64,
    pub smoothness_std: f64,
}

impl Summary {
    /// Means and spreads of the three metrics over `items` (episodes, or seeds' summaries).
    fn over<T>(
        items: &[T],
        success: impl Fn(&T) -> f64,
        tracking: impl Fn(&T) -> f64,
        smoothness: impl Fn(&T) -> f64,
    ) -> Summary {
        let col = |f: &dyn Fn(&T) -> f64| mean_std(&items.iter().map(f).collect::<Vec<_>>());
        let ((sr, sr_std), (tr, tr_std), (sm, sm_std)) =
            (col(&success), col(&tracking), col(&smoothness));
        Summary {
            success_rate: sr,
            success_rate_std: sr_std,
            tracking: tr,
            tracking_std: tr_std,
            smoothness: sm,
            smoothness_std: sm_std,
        }
    }

    pub fn of_episodes(eps: &[EpisodeMetrics]) -> Summary {
        Summary::over(
            eps,
            |e| e.success() as u8 as f64,
            |e| e.tracking(),
            |e| e.smoothness(),
        )
    }

    /// Mean ± std over seeds of per-seed means (how the paper reports its tables).
    pub fn over_seeds(per_seed: &[Summary]) -> Summary {
        Summary::over(
            per_seed,
            |s| s.success_rate,
            |s| s.tracking,
            |s| s.smoothness,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_terminating_episode_is_a_failure_and_stops_counting() {
        let mut e = EpisodeMetrics::default();
        e.record([1.0, 0.0], [1.0, 0.0], &[0.0; 3], false, false);
        e.record([0.0, 0.0], [1.0, 0.0], &[0.0; 3], true, false);
        // After the fall nothing is recorded (the env was reset).
        e.record([5.0, 5.0], [1.0, 0.0], &[9.0; 3], false, false);
        assert!(!e.success());
        assert_eq!(e.steps, 2);
        assert!((e.tracking() - 0.5).abs() < 1e-12);
        assert_eq!(e.smoothness(), 0.0);
    }

    #[test]
    fn a_constant_action_episode_has_smoothness_zero_and_succeeds_at_time_out() {
        let mut e = EpisodeMetrics::default();
        for t in 0..10 {
            e.record([0.9, 0.0], [1.0, 0.0], &[0.3, -0.2], false, t == 9);
        }
        assert!(e.success());
        assert!(e.finished);
        assert_eq!(e.smoothness(), 0.0);
        assert!((e.tracking() - 0.1).abs() < 1e-6);
    }

    #[test]
    fn known_tracking_error_and_smoothness() {
        // Velocity (0.6, 0.8) against command (0, 0): error 1.0 every step.
        // Actions alternate ±1 on 2 joints: each change costs 2² · 2 = 8.
        let mut e = EpisodeMetrics::default();
        for t in 0..5 {
            let s = if t % 2 == 0 { 1.0 } else { -1.0 };
            e.record([0.6, 0.8], [0.0, 0.0], &[s, s], false, false);
        }
        assert!((e.tracking() - 1.0).abs() < 1e-6);
        assert!((e.mean_velocity()[0] - 0.6).abs() < 1e-6);
        assert!((e.mean_velocity()[1] - 0.8).abs() < 1e-6);
        assert!((e.smoothness() - 32.0).abs() < 1e-9);
    }

    #[test]
    fn summaries_over_episodes_and_seeds() {
        let mut ok = EpisodeMetrics::default();
        ok.record([1.0, 0.0], [1.0, 0.0], &[0.0], false, true);
        let mut bad = EpisodeMetrics::default();
        bad.record([0.0, 0.0], [1.0, 0.0], &[0.0], true, false);
        let s = Summary::of_episodes(&[ok, bad]);
        assert_eq!(s.success_rate, 0.5);
        assert_eq!(s.success_rate_std, 0.5);
        assert_eq!(s.tracking, 0.5);
        let o = Summary::over_seeds(&[
            s,
            Summary {
                success_rate: 1.0,
                ..s
            },
        ]);
        assert_eq!(o.success_rate, 0.75);
        assert_eq!(o.success_rate_std, 0.25);
        assert_eq!(mean_std(&[]), (0.0, 0.0));
    }
}
