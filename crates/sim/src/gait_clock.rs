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
//!
//! Or a clock for stepping in place only (`max_speed_mps`, `rewards.gait_clock_max_speed_mps`):
//! shown, and paid for, only while the commanded planar speed is at most that; faster commands
//! see (0, 0) and walk by what the actor senses. Why: the clockless experts walk and track
//! rough ground within item 3's goals but stand under turn-in-place and sideways commands,
//! while every clock run turns in place and tracks rough ground — inclines most (session 31's
//! per-family table) — 0.07–0.1 m/s worse, a penalty that stayed after the clock was faded
//! out late (run AY). A gated clock keeps the walking gait clockless from the start. Measured
//! (run BD, session 31): it sidesteps without turning, but turns in place weakly and its walk
//! came slower than the clockless run's (flat 0.208, randomized 0.247 m/s at 2100 iterations).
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
    /// When set: the clock is shown (and the contact term pays) only while the commanded
    /// planar speed ‖(vx, vy)‖ is at most this (m/s); faster commands see (0, 0). The phase
    /// runs on either way. Unset (the default, not written): always shown.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_speed_mps: Option<f64>,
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
            max_speed_mps: None,
        }
    }

    /// The actor's clock input at `phase` under the planar command (vx, vy) of the
    /// observation it goes with: `input_scale` · (sin 2πφ, cos 2πφ), or (0, 0) where the
    /// clock is not shown at that command.
    pub fn features(&self, phase: f64, command_xy: [f32; 2]) -> [f32; CLOCK_DIM] {
        if self.shown(command_xy) {
            scaled_features(phase, self.input_scale)
        } else {
            [0.0; CLOCK_DIM]
        }
    }

    /// Whether the actor sees the clock (and the contact term pays) under this planar
    /// command (f32 as the observation carries it): always, unless `max_speed_mps` is set
    /// and the commanded speed exceeds it.
    pub fn shown(&self, command_xy: [f32; 2]) -> bool {
        self.max_speed_mps
            .is_none_or(|max| planar_speed(command_xy) <= max)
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
        1.0 / self.period_s + self.hz_per_mps * planar_speed(command_xy)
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

/// ‖(vx, vy)‖ of a command as the observation carries it (f32), in f64: what the speed-driven
/// rate and the gate both read, so the env and a policy reading its observations agree.
fn planar_speed(command_xy: [f32; 2]) -> f64 {
    (command_xy[0] as f64).hypot(command_xy[1] as f64)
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
            max_speed_mps: None,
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
            let (f, g) = (
                full.features(phase, [1.0, 0.0]),
                faded.features(phase, [1.0, 0.0]),
            );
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
        assert_eq!(off.features(0.3, [0.0, 0.0]), [0.0, 0.0]);
        let json = serde_json::to_string(&faded).unwrap();
        assert!(json.contains("\"input_scale\":0.25"), "{json}");
        assert_eq!(serde_json::from_str::<GaitClock>(&json).unwrap(), faded);
    }

    #[test]
    fn a_gated_clock_shows_only_at_slow_commands() {
        let always = GaitClock::fixed(0.4, 0.02);
        let gated = GaitClock {
            max_speed_mps: Some(0.35),
            ..always
        };
        for cmd in [[0.0, 0.0], [0.0, 0.3], [-0.2, 0.2], [0.35, 0.0]] {
            assert!(gated.shown(cmd), "{cmd:?}");
            assert_eq!(gated.features(0.1, cmd), always.features(0.1, cmd));
        }
        for cmd in [[1.0, 0.0], [-0.5, 0.0], [0.3, 0.3]] {
            assert!(!gated.shown(cmd) && always.shown(cmd), "{cmd:?}");
            assert_eq!(gated.features(0.1, cmd), [0.0, 0.0]);
            assert_ne!(always.features(0.1, cmd), [0.0, 0.0]);
        }
        // The phase runs on whatever is shown.
        assert_eq!(
            gated.next_phase(0.3, 7, [1.0, 0.0]),
            always.next_phase(0.3, 7, [1.0, 0.0])
        );
        assert_eq!(gated.unscaled(), gated, "the gate is part of the clock");
        let json = serde_json::to_string(&gated).unwrap();
        assert!(json.contains("\"max_speed_mps\":0.35"), "{json}");
        assert_eq!(serde_json::from_str::<GaitClock>(&json).unwrap(), gated);
        assert!(!serde_json::to_string(&always)
            .unwrap()
            .contains("max_speed"));
    }
}
