//! Min–max normalization of each feature dimension to [−1, 1] (diffusion_policy's
//! "limits" mode), kept in the checkpoint. Constant dimensions map to 0.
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
}
