//! The study's three metrics (SPEC §5) as pure per-episode accumulators, so their definitions
//! are tested on hand-made trajectories, apart from any simulation:
//! - success: the episode was not terminated (fall, base contact) before its end;
//! - tracking: mean over the episode's steps of ‖v_xy − v̂_xy‖ (m/s);
//!   beside it, not in the study's tables: the yaw-rate error, mean of |ω_z − ω̂_z| (rad/s) —
//!   a policy that stands still under a pure turning command tracks its zero linear velocity;
//!   this is what catches it; and the turn-rate error, |mean of (ω_z − ω̂_z)| over the
//!   episode (rad/s): how far the heading drifts from the commanded one per second, blind to
//!   the pelvis twisting to and fro within each stride, which the yaw-rate error counts;
//! - smoothness: Σ_t ‖a_t − a_{t−1}‖² over the episode.
use serde::{Deserialize, Serialize};

/// One episode's running sums.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EpisodeMetrics {
    pub steps: u32,
    tracking_sum: f64,
    yaw_error_sum: f64,
    yaw_signed_error_sum: f64,
    velocity_sum: [f64; 3],
    smooth_sum: f64,
    prev_action: Option<Vec<f32>>,
    pub terminated: bool,
    pub finished: bool,
}

impl EpisodeMetrics {
    /// Records one control step: the base velocity reached and the command it was asked for
    /// (vx, vy in the base frame, yaw rate ω_z), the action taken, and how the step ended.
    /// Steps after the episode ended are ignored.
    pub fn record(
        &mut self,
        velocity: [f32; 3],
        command: [f32; 3],
        action: &[f32],
        terminated: bool,
        timed_out: bool,
    ) {
        if self.finished {
            return;
        }
        let err = ((velocity[0] - command[0]) as f64).hypot((velocity[1] - command[1]) as f64);
        self.tracking_sum += err;
        let yaw_err = (velocity[2] - command[2]) as f64;
        self.yaw_error_sum += yaw_err.abs();
        self.yaw_signed_error_sum += yaw_err;
        for (sum, v) in self.velocity_sum.iter_mut().zip(velocity) {
            *sum += v as f64;
        }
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

    /// Mean over steps of |ω_z − ω̂_z| (rad/s).
    pub fn yaw_rate_error(&self) -> f64 {
        self.yaw_error_sum / self.steps.max(1) as f64
    }

    /// |Mean over steps of (ω_z − ω̂_z)| (rad/s): the heading's drift from the commanded
    /// heading per second. A twist that averages out over the stride costs nothing here.
    pub fn turn_rate_error(&self) -> f64 {
        (self.yaw_signed_error_sum / self.steps.max(1) as f64).abs()
    }

    pub fn smoothness(&self) -> f64 {
        self.smooth_sum
    }

    /// Mean base velocity (vx, vy in the base frame, m/s; yaw rate, rad/s): with the command
    /// it splits the tracking error into a bias (walking slower, or crabwise) and the
    /// oscillation within each stride.
    pub fn mean_velocity(&self) -> [f64; 3] {
        let n = self.steps.max(1) as f64;
        self.velocity_sum.map(|v| v / n)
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
        e.record([1.0, 0.0, 0.0], [1.0, 0.0, 0.0], &[0.0; 3], false, false);
        e.record([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], &[0.0; 3], true, false);
        // After the fall nothing is recorded (the env was reset).
        e.record([5.0, 5.0, 0.0], [1.0, 0.0, 0.0], &[9.0; 3], false, false);
        assert!(!e.success());
        assert_eq!(e.steps, 2);
        assert!((e.tracking() - 0.5).abs() < 1e-12);
        assert_eq!(e.smoothness(), 0.0);
    }

    #[test]
    fn a_constant_action_episode_has_smoothness_zero_and_succeeds_at_time_out() {
        let mut e = EpisodeMetrics::default();
        for t in 0..10 {
            e.record(
                [0.9, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                &[0.3, -0.2],
                false,
                t == 9,
            );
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
            e.record([0.6, 0.8, 0.0], [0.0, 0.0, 0.0], &[s, s], false, false);
        }
        assert!((e.tracking() - 1.0).abs() < 1e-6);
        assert!((e.mean_velocity()[0] - 0.6).abs() < 1e-6);
        assert!((e.mean_velocity()[1] - 0.8).abs() < 1e-6);
        assert!((e.smoothness() - 32.0).abs() < 1e-9);
        assert_eq!(e.yaw_rate_error(), 0.0);
    }

    #[test]
    fn standing_under_a_turning_command_tracks_but_misses_the_yaw_rate() {
        // Told to turn at 0.5 rad/s in place: standing still has zero linear error, and the
        // yaw-rate error is the whole command; turning at 0.3 leaves 0.2.
        let mut stand = EpisodeMetrics::default();
        let mut turn = EpisodeMetrics::default();
        for _ in 0..4 {
            stand.record([0.0, 0.0, 0.0], [0.0, 0.0, 0.5], &[0.0], false, false);
            turn.record([0.0, 0.0, 0.3], [0.0, 0.0, 0.5], &[0.0], false, false);
        }
        assert_eq!(stand.tracking(), 0.0);
        assert!((stand.yaw_rate_error() - 0.5).abs() < 1e-9);
        assert!((turn.yaw_rate_error() - 0.2).abs() < 1e-6);
        assert!((turn.mean_velocity()[2] - 0.3).abs() < 1e-6);
        // Turning the other way is as wrong as its distance.
        let mut wrong = EpisodeMetrics::default();
        wrong.record([0.0, 0.0, -0.5], [0.0, 0.0, 0.5], &[0.0], false, false);
        assert!((wrong.yaw_rate_error() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn the_turn_rate_error_ignores_a_twist_that_averages_out() {
        // Turning at the commanded 0.5 rad/s on average with a ±0.6 rad/s twist each step:
        // the yaw-rate error is the twist's 0.6, the turn-rate error 0. Standing still misses
        // the turn by the whole command on both; turning at 0.3 with the twist drifts 0.2.
        let mut twist = EpisodeMetrics::default();
        let mut stand = EpisodeMetrics::default();
        let mut slow = EpisodeMetrics::default();
        for t in 0..6 {
            let a = if t % 2 == 0 { 0.6 } else { -0.6 };
            twist.record([0.0, 0.0, 0.5 + a], [0.0, 0.0, 0.5], &[0.0], false, false);
            stand.record([0.0, 0.0, 0.0], [0.0, 0.0, 0.5], &[0.0], false, false);
            slow.record([0.0, 0.0, 0.3 + a], [0.0, 0.0, 0.5], &[0.0], false, false);
        }
        assert!((twist.yaw_rate_error() - 0.6).abs() < 1e-6);
        assert!(twist.turn_rate_error() < 1e-6);
        assert!((stand.turn_rate_error() - 0.5).abs() < 1e-9);
        assert!((slow.turn_rate_error() - 0.2).abs() < 1e-6);
        // Turning the wrong way drifts by the distance between the two rates.
        let mut wrong = EpisodeMetrics::default();
        wrong.record([0.0, 0.0, -0.5], [0.0, 0.0, 0.5], &[0.0], false, false);
        assert!((wrong.turn_rate_error() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn summaries_over_episodes_and_seeds() {
        let mut ok = EpisodeMetrics::default();
        ok.record([1.0, 0.0, 0.0], [1.0, 0.0, 0.0], &[0.0], false, true);
        let mut bad = EpisodeMetrics::default();
        bad.record([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], &[0.0], true, false);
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
