//! Per-feature statistics (LeRobot's stats.json: min, max, mean, std, count, quantiles) per
//! dimension. Moments are exact (streamed in f64); quantiles come from a deterministic
//! subsample (every k-th row), so a recomputation with the same rule gives the same numbers.
use serde::{Deserialize, Serialize};

pub const QUANTILES: [(&str, f64); 5] = [
    ("q01", 0.01),
    ("q10", 0.10),
    ("q50", 0.50),
    ("q90", 0.90),
    ("q99", 0.99),
];
/// At most this many rows are kept for quantiles.
pub const QUANTILE_ROWS: usize = 100_000;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeatureStats {
    pub min: Vec<f64>,
    pub max: Vec<f64>,
    pub mean: Vec<f64>,
    pub std: Vec<f64>,
    pub count: Vec<u64>,
    #[serde(flatten)]
    pub quantiles: std::collections::BTreeMap<String, Vec<f64>>,
}

/// Streaming accumulator for one feature of width `dim`.
pub struct StatsAccumulator {
    dim: usize,
    n: u64,
    sum: Vec<f64>,
    sum_sq: Vec<f64>,
    min: Vec<f64>,
    max: Vec<f64>,
    stride: u64,
    kept: Vec<f32>,
}

impl StatsAccumulator {
    /// `total_rows` fixes the quantile subsampling stride.
    pub fn new(dim: usize, total_rows: u64) -> StatsAccumulator {
        let stride = (total_rows / QUANTILE_ROWS as u64).max(1);
        StatsAccumulator {
            dim,
            n: 0,
            sum: vec![0.0; dim],
            sum_sq: vec![0.0; dim],
            min: vec![f64::MAX; dim],
            max: vec![f64::MIN; dim],
            stride,
            kept: Vec::new(),
        }
    }

    pub fn push_rows(&mut self, rows: &[f32]) {
        for r in rows.chunks(self.dim) {
            for (i, &x) in r.iter().enumerate() {
                let x = x as f64;
                self.sum[i] += x;
                self.sum_sq[i] += x * x;
                self.min[i] = self.min[i].min(x);
                self.max[i] = self.max[i].max(x);
            }
            if self.n % self.stride == 0 {
                self.kept.extend_from_slice(r);
            }
            self.n += 1;
        }
    }

    pub fn finish(&self) -> FeatureStats {
        let n = self.n.max(1) as f64;
        let mean: Vec<f64> = self.sum.iter().map(|s| s / n).collect();
        let std = self
            .sum_sq
            .iter()
            .zip(&mean)
            .map(|(s, m)| (s / n - m * m).max(0.0).sqrt())
            .collect();
        let rows = self.kept.len() / self.dim.max(1);
        let mut per_q = vec![Vec::with_capacity(self.dim); QUANTILES.len()];
        let mut col = vec![0.0f32; rows];
        for d in 0..self.dim {
            for (r, c) in col.iter_mut().enumerate() {
                *c = self.kept[r * self.dim + d];
            }
            for (v, out) in order_statistics(&mut col).into_iter().zip(per_q.iter_mut()) {
                out.push(v as f64);
            }
        }
        let quantiles: std::collections::BTreeMap<String, Vec<f64>> = QUANTILES
            .iter()
            .zip(per_q)
            .map(|((name, _), v)| (name.to_string(), v))
            .collect();
        let empty = self.n == 0;
        FeatureStats {
            min: if empty {
                vec![0.0; self.dim]
            } else {
                self.min.clone()
            },
            max: if empty {
                vec![0.0; self.dim]
            } else {
                self.max.clone()
            },
            mean,
            std,
            count: vec![self.n; 1],
            quantiles,
        }
    }
}

/// The QUANTILES of `col` as order statistics (element `round((n − 1)·q)` of the sorted
/// column; 0 for an empty one). Selection instead of a sort: each quantile is found in the
/// part above the previous one, O(n) in all, the same numbers as sorting (total order).
fn order_statistics(col: &mut [f32]) -> [f32; QUANTILES.len()] {
    let mut out = [0.0; QUANTILES.len()];
    if col.is_empty() {
        return out;
    }
    let last = col.len() - 1;
    // Elements before `from` are all ≤ every element from `from` on.
    let mut from = 0;
    let mut prev: Option<usize> = None;
    for (o, (_, q)) in out.iter_mut().zip(QUANTILES) {
        let at = (last as f64 * q).round() as usize;
        if prev != Some(at) {
            let (_, v, _) = col[from..].select_nth_unstable_by(at - from, f32::total_cmp);
            *o = *v;
            from = at + 1;
        } else {
            *o = col[at];
        }
        prev = Some(at);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moments_and_quantiles() {
        let mut a = StatsAccumulator::new(2, 101);
        let rows: Vec<f32> = (0..=100).flat_map(|i| [i as f32, -(i as f32)]).collect();
        a.push_rows(&rows);
        let s = a.finish();
        assert_eq!(s.min, vec![0.0, -100.0]);
        assert_eq!(s.max, vec![100.0, 0.0]);
        assert!((s.mean[0] - 50.0).abs() < 1e-9);
        assert!((s.std[0] - (850.0f64).sqrt()).abs() < 1e-9);
        assert_eq!(s.quantiles["q50"], vec![50.0, -50.0]);
        assert_eq!(s.quantiles["q10"][0], 10.0);
        assert_eq!(s.count, vec![101]);
    }

    #[test]
    fn selection_equals_sorting() {
        // Shuffled values with ties, lengths from 1 (all quantiles one element) upward.
        for n in [1usize, 2, 3, 7, 100, 1001] {
            let mut col: Vec<f32> = (0..n).map(|i| ((i * 7919) % 13) as f32 - 6.5).collect();
            let mut sorted = col.clone();
            sorted.sort_by(f32::total_cmp);
            let want: Vec<f32> = QUANTILES
                .iter()
                .map(|(_, q)| sorted[((n - 1) as f64 * q).round() as usize])
                .collect();
            assert_eq!(order_statistics(&mut col).to_vec(), want, "n = {n}");
        }
        assert_eq!(order_statistics(&mut []), [0.0; 5]);
    }
}
