//! Min–max normalization of each feature dimension to [−1, 1] (diffusion_policy's
//! "limits" mode), kept in the checkpoint. Constant dimensions map to 0.
//!
//! The limits are the extremes (SPEC §6) or, with `fit_quantile`, the q and 1 − q quantiles:
//! demonstrations under randomization hold falls and kicks, whose actions reach ±5 while the
//! walking actions have a std of ~0.3, so the extremes squeeze the walking into ±0.1 of the
//! [−1, 1] range the diffusion model samples in.
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MinMax {
    pub min: Vec<f32>,
    pub max: Vec<f32>,
}

impl MinMax {
    pub fn fit(rows: &[f32], dim: usize) -> MinMax {
        let mut min = vec![f32::MAX; dim];
        let mut max = vec![f32::MIN; dim];
        for r in rows.chunks(dim) {
            for i in 0..dim {
                min[i] = min[i].min(r[i]);
                max[i] = max[i].max(r[i]);
            }
        }
        MinMax { min, max }
    }
    /// Limits at the `q` and `1 − q` quantiles of each dimension (`q` in [0, 0.5); 0 gives
    /// `fit`'s extremes). Values beyond them normalize to beyond ±1.
    pub fn fit_quantile(rows: &[f32], dim: usize, q: f64) -> MinMax {
        assert!((0.0..0.5).contains(&q), "quantile {q} outside [0, 0.5)");
        let n = rows.len() / dim;
        if n == 0 || q == 0.0 {
            return MinMax::fit(rows, dim);
        }
        let mut col = vec![0.0f32; n];
        let (lo_k, hi_k) = (
            ((n - 1) as f64 * q).round() as usize,
            ((n - 1) as f64 * (1.0 - q)).round() as usize,
        );
        let (mut min, mut max) = (vec![0.0; dim], vec![0.0; dim]);
        for i in 0..dim {
            for (c, r) in col.iter_mut().zip(rows.chunks(dim)) {
                *c = r[i];
            }
            min[i] = *col.select_nth_unstable_by(lo_k, f32::total_cmp).1;
            max[i] = *col.select_nth_unstable_by(hi_k, f32::total_cmp).1;
        }
        MinMax { min, max }
    }
    pub fn dim(&self) -> usize {
        self.min.len()
    }
    pub fn normalize(&self, rows: &mut [f32]) {
        let d = self.dim();
        for r in rows.chunks_mut(d) {
            for i in 0..d {
                let span = self.max[i] - self.min[i];
                r[i] = if span > 1e-6 {
                    2.0 * (r[i] - self.min[i]) / span - 1.0
                } else {
                    0.0
                };
            }
        }
    }
    pub fn denormalize(&self, rows: &mut [f32]) {
        let d = self.dim();
        for r in rows.chunks_mut(d) {
            for i in 0..d {
                let span = self.max[i] - self.min[i];
                r[i] = if span > 1e-6 {
                    (r[i] + 1.0) * 0.5 * span + self.min[i]
                } else {
                    self.min[i]
                };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_range() {
        let rows = vec![0.0, 5.0, 2.0, 5.0, 1.0, 5.0];
        let m = MinMax::fit(&rows, 2);
        let mut x = rows.clone();
        m.normalize(&mut x);
        assert_eq!(x, vec![-1.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
        m.denormalize(&mut x);
        assert_eq!(x, rows);
    }

    #[test]
    fn quantile_limits_ignore_outliers() {
        // 0..=100 plus one outlier at 1e4: the 1 % / 99 % limits stay near 1 and 100.
        let mut rows: Vec<f32> = (0..=100).map(|v| v as f32).collect();
        rows.push(1e4);
        let m = MinMax::fit_quantile(&rows, 1, 0.01);
        assert_eq!((m.min[0], m.max[0]), (1.0, 100.0));
        assert_eq!(MinMax::fit_quantile(&rows, 1, 0.0), MinMax::fit(&rows, 1));
        let mut x = vec![1e4];
        m.normalize(&mut x);
        assert!(
            x[0] > 100.0,
            "outliers map beyond ±1, not clipped: {}",
            x[0]
        );
    }
}
