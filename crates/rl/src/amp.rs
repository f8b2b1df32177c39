//! Adversarial motion priors (Peng et al.; Escontrela et al.): the least-squares
//! discriminator loss with a gradient penalty on expert samples, the style reward, and the
//! replay buffer of policy transitions the discriminator trains on.
use tch::{Kind, Tensor};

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
    fn replay_buffer_wraps() {
        let mut b = ReplayBuffer::new(2, 3);
        b.push_rows(&[1.0, 1.0, 2.0, 2.0, 3.0, 3.0, 4.0, 4.0]);
        assert_eq!(b.len, 3);
        let mut out = vec![];
        b.gather(&[0, 1, 2], &mut out);
        assert_eq!(out, vec![4.0, 4.0, 2.0, 2.0, 3.0, 3.0]);
    }
}
