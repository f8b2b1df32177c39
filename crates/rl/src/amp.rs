//! Adversarial motion priors (Peng et al.; Escontrela et al.): the least-squares
//! discriminator loss with a gradient penalty on expert samples, the style reward, and the
//! replay buffer of policy transitions the discriminator trains on, and the layout of the
//! discriminator's input rows (`DiscInput`).
use crate::normalizer::Normalizer;
use drdp_motion::{motion_class, AMP_FEATURE_DIM, MOTION_CLASS_DIM};
use tch::{Kind, Tensor};

/// One discriminator input row: the (s, s′) AMP-feature pair, normalized, and with
/// `amp.condition_on_command` the motion class of the transition's command
/// (`drdp_motion::motion_class`; three numbers in {−1, 0, 1}, never normalized or noised).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DiscInput {
    pub conditioned: bool,
}

impl DiscInput {
    /// Width of the (s, s′) pair at the start of every row.
    pub const PAIR: usize = 2 * AMP_FEATURE_DIM;

    pub fn width(&self) -> usize {
        Self::PAIR + self.class_dim()
    }

    pub fn class_dim(&self) -> usize {
        if self.conditioned {
            MOTION_CLASS_DIM
        } else {
            0
        }
    }

    /// Rows of raw `pairs` (2 × `AMP_FEATURE_DIM` each) with the classes of `commands` (one
    /// per pair; unused unless conditioned), the pairs normalized with `norm`.
    pub fn rows(&self, pairs: &[f32], commands: &[[f64; 3]], norm: &Normalizer) -> Vec<f32> {
        let n = pairs.len() / Self::PAIR;
        let mut out = Vec::with_capacity(n * self.width());
        for (i, p) in pairs.chunks(Self::PAIR).enumerate() {
            let at = out.len();
            out.extend_from_slice(p);
            norm.apply(&mut out[at..]);
            if self.conditioned {
                out.extend_from_slice(&motion_class(commands[i]));
            }
        }
        out
    }

    /// Writes the class of `command` into `row`'s class columns (nothing unless conditioned).
    pub fn set_class(&self, row: &mut [f32], command: [f64; 3]) {
        if self.conditioned {
            row[Self::PAIR..].copy_from_slice(&motion_class(command));
        }
    }

    /// Normalizes the pair part of every row in place.
    pub fn normalize(&self, rows: &mut [f32], norm: &Normalizer) {
        for r in rows.chunks_mut(self.width()) {
            norm.apply(&mut r[..Self::PAIR]);
        }
    }

    /// Instance noise: `std` · z (z from `draw`) added to the pair part of every row.
    pub fn add_noise(&self, rows: &mut [f32], std: f32, mut draw: impl FnMut() -> f32) {
        for r in rows.chunks_mut(self.width()) {
            for v in &mut r[..Self::PAIR] {
                *v += std * draw();
            }
        }
    }
}

/// LSGAN loss: expert scores pushed to +1, policy scores to −1 (each a mean square).
pub fn lsgan_loss(d_expert: &Tensor, d_policy: &Tensor) -> Tensor {
    (d_expert - 1.0).square().mean(Kind::Float) + (d_policy + 1.0).square().mean(Kind::Float)
}

/// Gradient penalty ‖∇ₓ D(x)‖² on expert inputs, averaged; `expert` must require grad.
pub fn gradient_penalty(d_expert: &Tensor, expert: &Tensor) -> Tensor {
    let grads = Tensor::run_backward(&[d_expert.sum(Kind::Float)], &[expert], true, true);
    grads[0]
        .square()
        .sum_dim_intlist(-1, false, Kind::Float)
        .mean(Kind::Float)
}

/// r_s = max(0, 1 − ¼ (D − 1)²) (SPEC §3).
pub fn style_reward(d: f32) -> f32 {
    (1.0 - 0.25 * (d - 1.0) * (d - 1.0)).max(0.0)
}

/// `k` conditioned discriminator rows of clip transitions under another clip frame's class
/// (`amp.mismatched_class_fraction`), pairs normalized with `norm`. Each takes the class of a
/// second drawn transition, redrawn up to 8 times until it differs; a transition whose draws
/// all share its class is left out, so fewer than `k` rows come back only when nearly every
/// clip frame has one class.
pub fn mismatched_class_rows(
    lib: &drdp_motion::MotionLibrary,
    k: usize,
    norm: &Normalizer,
    rng: &mut impl rand::Rng,
) -> Vec<f32> {
    let input = DiscInput { conditioned: true };
    let mut pair = vec![0.0f32; DiscInput::PAIR];
    let mut out = Vec::with_capacity(k * input.width());
    for _ in 0..k {
        let own = lib.sample_transitions(rng, &mut pair)[0];
        let class = motion_class(own);
        // A donor needs only its command: drawn as a transition is, without its features.
        let other = (0..8)
            .map(|_| {
                let (c, f) = lib.sample_transition_start(rng);
                lib.frame_command_of(c, f)
            })
            .find(|c| motion_class(*c) != class);
        if let Some(c) = other {
            out.extend(input.rows(&pair, &[c], norm));
        }
    }
    out
}

/// Each env's low-passed AMP features (`amp.feature_filter_s`): the policy side of the
/// discriminator's (s, s′) pairs when the features are filtered. An episode's filter starts at
/// its first state's features, as `MotionLibrary::low_pass_features` starts a clip's.
pub struct EnvFeatureLowPass {
    alpha: f32,
    state: Vec<f32>,
    /// The last step's s′ (it differs from `state` for envs whose episode ended).
    next: Vec<f32>,
}

impl EnvFeatureLowPass {
    /// A filter with factor `alpha` (`drdp_motion::amp::low_pass_alpha`) started at every
    /// env's `features` (`[env][AMP_FEATURE_DIM]`).
    pub fn new(alpha: f32, features: &[f32]) -> EnvFeatureLowPass {
        EnvFeatureLowPass {
            alpha,
            state: features.to_vec(),
            next: features.to_vec(),
        }
    }

    /// Starts every env's filter again at `features` (after the envs restart).
    pub fn restart(&mut self, features: &[f32]) {
        self.state.copy_from_slice(features);
    }

    /// The filtered features of every env's current state: s.
    pub fn current(&self) -> &[f32] {
        &self.state
    }

    /// After a step: filters each env's `reached` features (the state its step reached) into
    /// s′, returned, and moves the filter there; an env whose episode `ended` starts again at
    /// its new state's `features`.
    pub fn step(&mut self, reached: &[f32], features: &[f32], ended: &[bool]) -> &[f32] {
        let d = AMP_FEATURE_DIM;
        for (e, &end) in ended.iter().enumerate() {
            let r = e * d..(e + 1) * d;
            drdp_motion::amp::low_pass_step(
                &mut self.state[r.clone()],
                &reached[r.clone()],
                self.alpha,
            );
            self.next[r.clone()].copy_from_slice(&self.state[r.clone()]);
            if end {
                self.state[r.clone()].copy_from_slice(&features[r]);
            }
        }
        &self.next
    }
}

/// A ring buffer of flat rows (policy (s, s′) pairs).
pub struct ReplayBuffer {
    pub dim: usize,
    pub capacity: usize,
    pub data: Vec<f32>,
    /// Next write position and number of valid rows.
    pub head: usize,
    pub len: usize,
}

impl ReplayBuffer {
    pub fn new(dim: usize, capacity: usize) -> ReplayBuffer {
        ReplayBuffer {
            dim,
            capacity,
            data: vec![0.0; dim * capacity],
            head: 0,
            len: 0,
        }
    }

    pub fn push_rows(&mut self, rows: &[f32]) {
        for r in rows.chunks(self.dim) {
            let at = self.head * self.dim;
            self.data[at..at + self.dim].copy_from_slice(r);
            self.head = (self.head + 1) % self.capacity;
            self.len = (self.len + 1).min(self.capacity);
        }
    }

    /// Copies the rows at `indices` (each < len) into `out`.
    pub fn gather(&self, indices: &[usize], out: &mut Vec<f32>) {
        out.clear();
        for &i in indices {
            out.extend_from_slice(&self.data[i * self.dim..(i + 1) * self.dim]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lsgan_and_penalty_match_hand_computed_values() {
        let de = Tensor::from_slice(&[1.0f32, 0.0]);
        let dp = Tensor::from_slice(&[-1.0f32, 1.0]);
        // Expert: ((0)² + (−1)²)/2 = 0.5; policy: ((0)² + (2)²)/2 = 2.
        assert!((lsgan_loss(&de, &dp).double_value(&[]) - 2.5).abs() < 1e-6);
        // D(x) = 3·x₀ − 4·x₁ has ‖∇D‖² = 25 everywhere.
        let x = Tensor::from_slice(&[0.1f32, 0.2, -0.3, 0.4])
            .view([2, 2])
            .set_requires_grad(true);
        let w = Tensor::from_slice(&[3.0f32, -4.0]);
        let d = x.matmul(&w);
        assert!((gradient_penalty(&d, &x).double_value(&[]) - 25.0).abs() < 1e-5);
    }

    #[test]
    fn style_reward_peaks_at_expert_score() {
        assert_eq!(style_reward(1.0), 1.0);
        assert_eq!(style_reward(-1.0), 0.0);
        assert!((style_reward(0.0) - 0.75).abs() < 1e-7);
        assert_eq!(style_reward(-5.0), 0.0);
    }

    #[test]
    fn disc_input_rows_normalize_the_pair_and_append_the_class_untouched() {
        let mut norm = Normalizer::new(AMP_FEATURE_DIM, 5.0);
        norm.update(&[0.0; AMP_FEATURE_DIM]);
        norm.update(&[2.0; AMP_FEATURE_DIM]);
        let pairs = vec![3.0f32; 2 * DiscInput::PAIR];
        let commands = [[0.0, 0.0, 0.5], [0.8, 0.0, 0.0]];
        let plain = DiscInput { conditioned: false }.rows(&pairs, &commands, &norm);
        assert_eq!(plain.len(), 2 * DiscInput::PAIR);
        let cond = DiscInput { conditioned: true };
        let mut rows = cond.rows(&pairs, &commands, &norm);
        assert_eq!(rows.len(), 2 * cond.width());
        assert_eq!(&rows[DiscInput::PAIR..cond.width()], &[0.0, 0.0, 1.0]);
        assert_eq!(&rows[cond.width() + DiscInput::PAIR..], &[1.0, 0.0, 0.0]);
        // The pair part is what the unconditioned layout holds, and noise leaves the class.
        assert_eq!(&rows[..DiscInput::PAIR], &plain[..DiscInput::PAIR]);
        assert_ne!(rows[0], 3.0);
        cond.add_noise(&mut rows, 1.0, || 0.25);
        assert_eq!(&rows[DiscInput::PAIR..cond.width()], &[0.0, 0.0, 1.0]);
        assert_eq!(rows[0], plain[0] + 0.25);
    }

    #[test]
    fn env_low_pass_filters_each_episode_from_its_first_state() {
        let d = AMP_FEATURE_DIM;
        let mut f = EnvFeatureLowPass::new(0.5, &[vec![0.0; d], vec![4.0; d]].concat());
        // Both reach 2: env 0 filters to 1, env 1 to 3; env 1's episode ends and its new
        // state's features are 10.
        let after = [vec![9.0; d], vec![10.0; d]].concat();
        let next = f.step(&vec![2.0; 2 * d], &after, &[false, true]).to_vec();
        assert_eq!((next[0], next[d]), (1.0, 3.0));
        assert_eq!((f.current()[0], f.current()[d]), (1.0, 10.0));
        let next = f.step(&vec![3.0; 2 * d], &after, &[false, false]).to_vec();
        assert_eq!((next[0], next[d]), (2.0, 6.5));
        // α = 1: no filtering, s′ is the reached state.
        let mut raw = EnvFeatureLowPass::new(1.0, &vec![0.0; d]);
        let n1 = raw.step(&vec![7.0; d], &vec![7.0; d], &[false]).to_vec();
        assert_eq!(n1[0], 7.0);
    }

    #[test]
    fn replay_buffer_wraps() {
        let mut b = ReplayBuffer::new(2, 3);
        b.push_rows(&[1.0, 1.0, 2.0, 2.0, 3.0, 3.0, 4.0, 4.0]);
        assert_eq!(b.len, 3);
        let mut out = vec![];
        b.gather(&[0, 1, 2], &mut out);
        assert_eq!(out, vec![4.0, 4.0, 2.0, 2.0, 3.0, 3.0]);
    }
}
