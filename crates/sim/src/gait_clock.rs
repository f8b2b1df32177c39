//! The gait clock: a phase φ ∈ [0, 1) that advances with the episode's control steps and that
//! each leg steps to (left at φ, right half a period later), after unitree_rl_gym's H1 and
//! G1 velocity tasks (period 0.8 s, stance while a leg's phase < 0.55).
//!
//! Why: the AMP experts turn in place only with PPO's exploration noise on (BENCHMARKS
//! "Session 23": the noise lifts the feet, the mean action steers); their mean-action actor
//! has no stepping cycle at zero forward speed and stands. A clock the actor sees, and a
//! reward for feet that follow it (`rewards.gait_contact`), give it one. The clock is not
//! part of SPEC §2's 63-value observation (nor of the datasets): the trainer appends its
//! (sin 2πφ, cos 2πφ) to the actor's input, and the saved policy counts its own steps.
//!
//! The period has to suit the gait PPO finds (BENCHMARKS "Session 24"): the runs' feet never
//! followed unitree_rl_gym's 0.8 s cycle (their shuffle stays at 5–7 steps/s), while a 0.36 s
//! clock — the cadence they reach by themselves — was followed within 300 iterations and gave
//! the first mean-action turn in place (turn probe TP-fast).
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// Values the clock adds to an actor's (or critic's) input row.
pub const CLOCK_DIM: usize = 2;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaitClock {
    /// One full gait cycle (two steps), seconds.
    pub period_s: f64,
    /// The control step the phase advances by, seconds.
    pub dt_s: f64,
}

impl GaitClock {
    /// The phase after `step` control steps of the episode.
    pub fn phase(&self, step: u32) -> f64 {
        (step as f64 * self.dt_s / self.period_s).fract()
    }

    /// Each leg's phase (left, right): the right leg half a cycle behind.
    pub fn leg_phases(&self, step: u32) -> [f64; 2] {
        let p = self.phase(step);
        [p, (p + 0.5).fract()]
    }

    /// (sin 2πφ, cos 2πφ): what the actor sees.
    pub fn features(&self, step: u32) -> [f32; CLOCK_DIM] {
        let a = TAU * self.phase(step);
        [a.sin() as f32, a.cos() as f32]
    }
}

/// The clock features of the mirrored state: swapping the legs shifts the phase by half a
/// cycle, which negates both.
pub fn mirrored(features: &[f32]) -> [f32; CLOCK_DIM] {
    [-features[0], -features[1]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn advances_with_the_steps_and_wraps_each_period() {
        let c = GaitClock {
            period_s: 0.8,
            dt_s: 0.02,
        };
        assert_eq!(c.phase(0), 0.0);
        assert!((c.phase(10) - 0.25).abs() < 1e-12);
        assert!((c.phase(50) - 0.25).abs() < 1e-9, "40 steps are one period");
        let [l, r] = c.leg_phases(10);
        assert!((l - 0.25).abs() < 1e-12 && (r - 0.75).abs() < 1e-12);
        let f = c.features(10);
        assert!((f[0] - 1.0).abs() < 1e-6 && f[1].abs() < 1e-6, "{f:?}");
    }

    #[test]
    fn the_mirrored_clock_is_the_other_legs_phase() {
        let c = GaitClock {
            period_s: 0.8,
            dt_s: 0.02,
        };
        for step in [0, 3, 17, 33] {
            // Half a period later (20 steps) the left leg is where the right one was.
            let m = mirrored(&c.features(step));
            let later = c.features(step + 20);
            assert!((m[0] - later[0]).abs() < 1e-5 && (m[1] - later[1]).abs() < 1e-5);
        }
    }
}
