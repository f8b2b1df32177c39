//! The motion class of a velocity command: which kind of reference clip answers it — standing,
//! walking forward, backward or sideways, turning in place, or a walking turn. With
//! `amp.condition_on_command` the discriminator sees it beside each (s, s′) pair: a clip frame
//! carries the class of the command it follows (`library::frame_command`), a policy transition
//! the class of the command the env gave it. The discriminator then judges a transition against
//! the clips of its own class, so standing still under a turn command no longer earns the style
//! reward the stand clip earns it (BENCHMARKS, session 21: the standing premium).
//!
//! A class is three numbers in {−1, 0, 1}: the signs of (vx, vy, yaw rate), each axis counted
//! only above its threshold, and at most the combinations the reference set holds — one
//! translation axis, or a turn, or forward walking with a turn. Other commands (a sidestep
//! while walking forward, a turn while walking backward) take the class of their dominant axis,
//! measured in thresholds, so every command class has clips to be judged against.

/// Width of a motion class.
pub const MOTION_CLASS_DIM: usize = 3;

/// Below these (m/s, m/s, rad/s) an axis counts as still. Set between the commanded ranges'
/// small values and the clips' speeds (forward 0.8, backward 0.48, sideways 0.32 m/s, turns
/// 0.5–1.26 rad/s).
pub const CLASS_THRESHOLDS: [f64; 3] = [0.2, 0.1, 0.2];

/// The motion class of command `c` = (vx, vy, yaw rate).
pub fn motion_class(c: [f64; 3]) -> [f32; MOTION_CLASS_DIM] {
    let n: [f64; 3] = std::array::from_fn(|k| c[k].abs() / CLASS_THRESHOLDS[k]);
    let sign = |k: usize| c[k].signum() as f32;
    let mut out = [0.0f32; MOTION_CLASS_DIM];
    let translation = match (n[0] > 1.0, n[1] > 1.0) {
        (true, true) => Some(if n[0] >= n[1] { 0 } else { 1 }),
        (true, false) => Some(0),
        (false, true) => Some(1),
        (false, false) => None,
    };
    let turning = n[2] > 1.0;
    match (translation, turning) {
        (None, false) => {}
        (None, true) => out[2] = sign(2),
        // A walking turn: the circle and figure-8 clips.
        (Some(0), true) if c[0] > 0.0 => {
            out[0] = 1.0;
            out[2] = sign(2);
        }
        (Some(k), true) if n[k] < n[2] => out[2] = sign(2),
        (Some(k), _) => out[k] = sign(k),
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classes_of_the_reference_kinds_and_of_mixed_commands() {
        let cases: [([f64; 3], [f32; 3]); 12] = [
            ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
            ([0.15, 0.05, 0.1], [0.0, 0.0, 0.0]),
            ([0.8, 0.0, 0.0], [1.0, 0.0, 0.0]),
            ([-0.48, 0.0, 0.0], [-1.0, 0.0, 0.0]),
            ([0.0, 0.32, 0.0], [0.0, 1.0, 0.0]),
            ([0.0, -0.32, 0.0], [0.0, -1.0, 0.0]),
            ([0.0, 0.0, -0.5], [0.0, 0.0, -1.0]),
            ([0.6, 0.0, 0.5], [1.0, 0.0, 1.0]),
            // Forward and sideways: the larger in thresholds (5 against 3).
            ([1.0, 0.3, 0.0], [1.0, 0.0, 0.0]),
            ([0.3, -0.25, 0.0], [0.0, -1.0, 0.0]),
            // Backward with a turn: no such clip; the dominant axis (2.5 against 2.25).
            ([-0.5, 0.0, 0.45], [-1.0, 0.0, 0.0]),
            // Sideways with a stronger turn: a turn in place.
            ([0.0, 0.15, -0.5], [0.0, 0.0, -1.0]),
        ];
        for (c, want) in cases {
            assert_eq!(motion_class(c), want, "command {c:?}");
        }
    }
}
