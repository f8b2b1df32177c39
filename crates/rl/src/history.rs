//! The actor's observation history: per env, the last `frames` policy observations, oldest
//! first, stacked into one input row of `frames · dim` values.
//!
//! Why: SPEC §2's policy observation carries no base velocities (paper §3, after DiffuseLoco);
//! a few past frames let the actor infer how it moves from how gravity and the joints change,
//! while the observation itself (and the datasets' `observation.state`) stays SPEC's 63
//! values. Measured (BENCHMARKS "Session 16"): one frame already holds the yaw rate on flat
//! ground (held-out R² 0.91), not on rough terrain (0.36), and 5 or 10 frames add ≤ 0.1; a
//! 5-frame actor (run R) tracked worse than the 1-frame one and turned no better.
//!
//! A fresh episode's history is its first observation repeated (rsl_rl-style history
//! buffers do the same), so the actor never sees another episode's frames or zeros it was
//! not trained on. With `frames = 1` the stacked row is the observation itself.

/// The longest history an actor may take (`ppo.obs_history`): 16 frames are 0.32 s at 50 Hz,
/// beyond which the first layer only grows.
pub const MAX_FRAMES: usize = 16;

/// Why `frames` is not a valid history length, if it is not.
pub fn check_frames(frames: usize) -> Result<(), String> {
    if (1..=MAX_FRAMES).contains(&frames) {
        Ok(())
    } else {
        Err(format!(
            "is {frames}, must lie in 1..={MAX_FRAMES} (1: the current observation only)"
        ))
    }
}

/// The default history (serde): the current observation only, the paper's actor.
pub(crate) fn one_frame() -> usize {
    1
}

/// Skips writing a one-frame history, so configs and policies read back unchanged.
pub(crate) fn is_one_frame(frames: &usize) -> bool {
    *frames == 1
}

/// Input rows with each env's gait-clock values (`clock`, `[envs][CLOCK_DIM]`) after its
/// `width`-wide row of observations: how an actor or critic trained with a clock sees it.
/// Without a clock (`clock` empty) the rows themselves.
pub fn append_clock(rows: Vec<f32>, width: usize, clock: &[f32]) -> Vec<f32> {
    if clock.is_empty() {
        return rows;
    }
    let mut out = Vec::with_capacity(rows.len() + clock.len());
    extend_with_clock(&mut out, &rows, width, clock);
    out
}

/// As `append_clock`, onto the end of `out` (no copy of `rows` beyond the one into `out`).
pub fn extend_with_clock(out: &mut Vec<f32>, rows: &[f32], width: usize, clock: &[f32]) {
    if clock.is_empty() {
        return out.extend_from_slice(rows);
    }
    let k = drdp_sim::gait_clock::CLOCK_DIM;
    for (r, c) in rows.chunks(width).zip(clock.chunks(k)) {
        out.extend_from_slice(r);
        out.extend_from_slice(c);
    }
}

#[derive(Debug, Clone)]
pub struct ObsHistory {
    frames: usize,
    dim: usize,
    /// `[env][frames][dim]`, oldest frame first.
    buf: Vec<f32>,
    /// Per env: the next `push` starts a new episode (fills every frame).
    fresh: Vec<bool>,
}

impl ObsHistory {
    pub fn new(envs: usize, frames: usize, dim: usize) -> ObsHistory {
        assert!(
            frames >= 1,
            "an observation history holds at least one frame"
        );
        ObsHistory {
            frames,
            dim,
            buf: vec![0.0; envs * frames * dim],
            fresh: vec![true; envs],
        }
    }

    pub fn envs(&self) -> usize {
        self.fresh.len()
    }

    /// Width of one stacked row.
    pub fn width(&self) -> usize {
        self.frames * self.dim
    }

    /// Adds every env's newest observation (`obs` is `[envs][dim]`).
    pub fn push(&mut self, obs: &[f32]) {
        let (d, w) = (self.dim, self.width());
        assert_eq!(obs.len(), self.envs() * d, "one observation per env");
        for ((row, o), fresh) in self
            .buf
            .chunks_mut(w)
            .zip(obs.chunks(d))
            .zip(self.fresh.iter_mut())
        {
            if *fresh {
                row.chunks_mut(d).for_each(|f| f.copy_from_slice(o));
                *fresh = false;
            } else {
                row.copy_within(d.., 0);
                row[w - d..].copy_from_slice(o);
            }
        }
    }

    /// Env `env` started a new episode: its next `push` fills its whole history.
    pub fn reset(&mut self, env: usize) {
        self.fresh[env] = true;
    }

    pub fn reset_all(&mut self) {
        self.fresh.iter_mut().for_each(|f| *f = true);
    }

    /// The stacked rows, `[envs][frames · dim]`.
    pub fn stacked(&self) -> &[f32] {
        &self.buf
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_last_frames_oldest_first_and_refills_after_a_reset() {
        let mut h = ObsHistory::new(2, 3, 2);
        h.push(&[1.0, 1.5, 10.0, 10.5]);
        // A fresh episode repeats its first observation.
        assert_eq!(&h.stacked()[..6], &[1.0, 1.5, 1.0, 1.5, 1.0, 1.5]);
        h.push(&[2.0, 2.5, 20.0, 20.5]);
        h.push(&[3.0, 3.5, 30.0, 30.5]);
        h.push(&[4.0, 4.5, 40.0, 40.5]);
        assert_eq!(&h.stacked()[..6], &[2.0, 2.5, 3.0, 3.5, 4.0, 4.5]);
        assert_eq!(&h.stacked()[6..], &[20.0, 20.5, 30.0, 30.5, 40.0, 40.5]);
        h.reset(1);
        h.push(&[5.0, 5.5, 50.0, 50.5]);
        assert_eq!(&h.stacked()[..6], &[3.0, 3.5, 4.0, 4.5, 5.0, 5.5]);
        assert_eq!(&h.stacked()[6..], &[50.0, 50.5, 50.0, 50.5, 50.0, 50.5]);
    }

    #[test]
    fn the_clock_follows_each_row() {
        let rows = vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let got = append_clock(rows.clone(), 3, &[0.5, -0.5, 0.25, 0.75]);
        assert_eq!(got, [1.0, 2.0, 3.0, 0.5, -0.5, 4.0, 5.0, 6.0, 0.25, 0.75]);
        assert_eq!(append_clock(rows.clone(), 3, &[]), rows);
    }

    #[test]
    fn one_frame_is_the_observation_itself() {
        let mut h = ObsHistory::new(2, 1, 3);
        for t in 0..4 {
            let o: Vec<f32> = (0..6).map(|i| (t * 10 + i) as f32).collect();
            h.push(&o);
            assert_eq!(h.stacked(), &o[..]);
        }
    }
}
