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
//!
//! A fixed clock locks the cadence: run AL's feet stepped at its 0.36 s period under every
//! command, so its speed could come from the stride alone and capped at ~0.9 m/s (BENCHMARKS
//! "Session 25"). With `hz_per_mps` > 0 the cycle runs faster the faster the command, as a
//! walker's cadence rises with speed (Walk These Ways commands its gait frequency outright):
//! the phase is then integrated step by step, φ ← (φ + dt · f(‖v̂_xy‖)) mod 1, since commands
//! change within an episode.
//!
//! The clock can also be a scaffold that a run takes away (`input_scale`, staged by
//! `rewards.gait_clock_input_scale`): the actor sees s · (sin 2πφ, cos 2πφ), so at s = 0 it
//! times its steps from what it senses alone. Why: a clock gait keeps following the clock it
//! sees after the contact term is gone (runs ANc, AQ: cadence unchanged), and on uneven ground
//! clock runs track 0.07–0.1 m/s worse than clockless experts (BENCHMARKS "Session 27"), so
//! the feed-forward timing was the suspect. Run AY (session 30) faded it out from iteration
//! 1400: the actor kept its turn in place, found its own cadence and walked the command's
//! pace, but tracked both targets as before — the timing was not the cause.
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// Values the clock adds to an actor's (or critic's) input row.
pub const CLOCK_DIM: usize = 2;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaitClock {
    /// One full gait cycle (two steps) under a zero planar command, seconds.
    pub period_s: f64,
    /// The control step the phase advances by, seconds.
    pub dt_s: f64,
    /// How much the cycle frequency rises per m/s of commanded planar speed (Hz per m/s);
    /// 0 (the default, not written): a fixed clock.
    #[serde(default, skip_serializing_if = "crate::config::is_default")]
    pub hz_per_mps: f64,
    /// What the actor's clock input is multiplied by, in [0, 1]; 1 (the default, not
    /// written): the clock as it is. The phase, and what the rewards pay, do not change.
    #[serde(default = "unit", skip_serializing_if = "is_unit")]
    pub input_scale: f64,
}

fn unit() -> f64 {
    1.0
}

pub(crate) fn is_unit(x: &f64) -> bool {
    *x == 1.0
}

impl GaitClock {
    /// A clock whose cycle takes `period_s` whatever the command.
    pub fn fixed(period_s: f64, dt_s: f64) -> Self {
        GaitClock {
            period_s,
            dt_s,
            hz_per_mps: 0.0,
            input_scale: 1.0,
        }
    }

    /// The actor's clock input at `phase`: `input_scale` · (sin 2πφ, cos 2πφ).
    pub fn features(&self, phase: f64) -> [f32; CLOCK_DIM] {
        scaled_features(phase, self.input_scale)
    }

    /// The same clock with its full input: what the run's clock is, whatever a stage scales.
    pub fn unscaled(&self) -> Self {
        GaitClock {
            input_scale: 1.0,
            ..*self
        }
    }

    /// Whether the phase depends on the step count alone.
    pub fn is_fixed(&self) -> bool {
        self.hz_per_mps == 0.0
    }

    /// Cycles per second under a planar command (vx, vy) as the observation carries it
    /// (f32, so that the env and a policy reading its observations advance alike).
    pub fn frequency_hz(&self, command_xy: [f32; 2]) -> f64 {
        let speed = (command_xy[0] as f64).hypot(command_xy[1] as f64);
        1.0 / self.period_s + self.hz_per_mps * speed
    }

    /// The phase after `step` control steps at a zero planar command (any command, for a
    /// fixed clock).
    pub fn phase(&self, step: u32) -> f64 {
        (step as f64 * self.dt_s / self.period_s).fract()
    }

    /// The phase one control step on from `phase`, the phase after `step` steps of the
    /// episode, for a step run under `command_xy`. A fixed clock counts the steps (so its
    /// phase is the same number however it is reached).
    pub fn next_phase(&self, phase: f64, step: u32, command_xy: [f32; 2]) -> f64 {
        if self.is_fixed() {
            self.phase(step + 1)
        } else {
            (phase + self.dt_s * self.frequency_hz(command_xy)).fract()
        }
    }
}

/// Each leg's phase (left, right) at clock phase `phase`: the right leg half a cycle behind.
pub fn leg_phases(phase: f64) -> [f64; 2] {
    [phase, (phase + 0.5).fract()]
}

/// (sin 2πφ, cos 2πφ): what the actor sees of an unscaled clock.
pub fn features(phase: f64) -> [f32; CLOCK_DIM] {
    scaled_features(phase, 1.0)
}

/// s · (sin 2πφ, cos 2πφ), scaled before the cast to f32 (at s = 1 the plain clock, bit for
/// bit).
fn scaled_features(phase: f64, s: f64) -> [f32; CLOCK_DIM] {
    let a = TAU * phase;
    [(s * a.sin()) as f32, (s * a.cos()) as f32]
}

/// The clock features of the mirrored state: swapping the legs shifts the phase by half a
/// cycle, which negates both. (The mirrored command has the same planar speed, so a
/// speed-driven clock mirrors alike.)
pub fn mirrored(features: &[f32]) -> [f32; CLOCK_DIM] {
    [-features[0], -features[1]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn advances_with_the_steps_and_wraps_each_period() {
        let c = GaitClock::fixed(0.8, 0.02);
        assert_eq!(c.phase(0), 0.0);
        assert!((c.phase(10) - 0.25).abs() < 1e-12);
        assert!((c.phase(50) - 0.25).abs() < 1e-9, "40 steps are one period");
        let [l, r] = leg_phases(c.phase(10));
        assert!((l - 0.25).abs() < 1e-12 && (r - 0.75).abs() < 1e-12);
        assert_eq!(
            c.next_phase(0.123, 9, [1.0, 0.0]),
            c.phase(10),
            "a fixed clock counts"
        );
        let f = features(c.phase(10));
        assert!((f[0] - 1.0).abs() < 1e-6 && f[1].abs() < 1e-6, "{f:?}");
    }

    #[test]
    fn the_mirrored_clock_is_the_other_legs_phase() {
        let c = GaitClock::fixed(0.8, 0.02);
        for step in [0, 3, 17, 33] {
            // Half a period later (20 steps) the left leg is where the right one was.
            let m = mirrored(&features(c.phase(step)));
            let later = features(c.phase(step + 20));
            assert!((m[0] - later[0]).abs() < 1e-5 && (m[1] - later[1]).abs() < 1e-5);
        }
    }

    #[test]
    fn a_speed_driven_clock_runs_faster_under_faster_commands() {
        let c = GaitClock {
            period_s: 0.5,
            dt_s: 0.02,
            hz_per_mps: 1.0,
            input_scale: 1.0,
        };
        assert!(!c.is_fixed());
        assert!((c.frequency_hz([0.0, 0.0]) - 2.0).abs() < 1e-12);
        // 0.6² + 0.8² = 1 (m/s)²: one more cycle per second, sideways or not.
        assert!((c.frequency_hz([0.6, -0.8]) - 3.0).abs() < 1e-6);
        // 25 steps of 0.02 s at 2 Hz: one cycle; at 3 Hz, 1.5 cycles.
        let run = |cmd: [f32; 2]| (0..25).fold(0.0, |p, k| c.next_phase(p, k, cmd));
        let stand = run([0.0, 0.0]);
        assert!(stand < 1e-9 || 1.0 - stand < 1e-9, "{stand}");
        assert!((run([1.0, 0.0]) - 0.5).abs() < 1e-9);
        // The phase stays in [0, 1).
        let p = (0..1000).fold(0.0, |p, k| c.next_phase(p, k, [1.5, 0.0]));
        assert!((0.0..1.0).contains(&p), "{p}");
    }

    #[test]
    fn a_fixed_clock_reads_as_before_and_a_speed_driven_one_writes_its_rate() {
        let fixed: GaitClock = serde_json::from_str(r#"{"period_s":0.36,"dt_s":0.02}"#).unwrap();
        assert_eq!(fixed, GaitClock::fixed(0.36, 0.02));
        assert_eq!(
            serde_json::to_string(&fixed).unwrap(),
            r#"{"period_s":0.36,"dt_s":0.02}"#
        );
        let fast = GaitClock {
            hz_per_mps: 0.8,
            ..fixed
        };
        let back: GaitClock = serde_json::from_str(&serde_json::to_string(&fast).unwrap()).unwrap();
        assert_eq!(back, fast);
    }

    #[test]
    fn a_scaled_clock_shrinks_the_input_only() {
        let full = GaitClock::fixed(0.4, 0.02);
        let faded = GaitClock {
            input_scale: 0.25,
            ..full
        };
        for phase in [0.0, 0.1, 0.375, 0.9] {
            let (f, g) = (full.features(phase), faded.features(phase));
            assert_eq!(
                f,
                features(phase),
                "scale 1 is the plain clock, bit for bit"
            );
            assert!((g[0] - 0.25 * f[0]).abs() < 1e-7 && (g[1] - 0.25 * f[1]).abs() < 1e-7);
        }
        assert_eq!(
            faded.next_phase(0.3, 7, [1.0, 0.0]),
            full.next_phase(0.3, 7, [1.0, 0.0])
        );
        assert_eq!(faded.unscaled(), full);
        let off = GaitClock {
            input_scale: 0.0,
            ..full
        };
        assert_eq!(off.features(0.3), [0.0, 0.0]);
        let json = serde_json::to_string(&faded).unwrap();
        assert!(json.contains("\"input_scale\":0.25"), "{json}");
        assert_eq!(serde_json::from_str::<GaitClock>(&json).unwrap(), faded);
    }
}
