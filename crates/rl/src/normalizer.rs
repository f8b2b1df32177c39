//! Running observation normalization (rsl_rl's EmpiricalNormalization): per-feature mean and
//! variance merged batch by batch, applied as (x − mean) / (std + ε), clipped. Kept in f64 on
//! the CPU and saved with the checkpoint so a loaded policy sees the same inputs.
#[derive(Debug, Clone, PartialEq)]
pub struct Normalizer {
    pub mean: Vec<f64>,
    pub var: Vec<f64>,
    pub count: f64,
    pub clip: f64,
}

impl Normalizer {
    pub fn new(dim: usize, clip: f64) -> Normalizer {
        Normalizer {
            mean: vec![0.0; dim],
            var: vec![1.0; dim],
            count: 0.0,
            clip,
        }
    }

    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Merges the statistics of `rows` (row-major, `dim` per row), Chan et al.'s parallel update.
    pub fn update(&mut self, rows: &[f32]) {
        let d = self.dim();
        let n = (rows.len() / d) as f64;
        if n == 0.0 {
            return;
        }
        let mut bmean = vec![0.0; d];
        for r in rows.chunks(d) {
            for (m, &x) in bmean.iter_mut().zip(r) {
                *m += x as f64;
            }
        }
        bmean.iter_mut().for_each(|m| *m /= n);
        let mut bvar = vec![0.0; d];
        for r in rows.chunks(d) {
            for ((v, &x), m) in bvar.iter_mut().zip(r).zip(&bmean) {
                *v += (x as f64 - m).powi(2);
            }
        }
        bvar.iter_mut().for_each(|v| *v /= n);
        let total = self.count + n;
        for i in 0..d {
            let delta = bmean[i] - self.mean[i];
            let m2 =
                self.var[i] * self.count + bvar[i] * n + delta * delta * self.count * n / total;
            self.mean[i] += delta * n / total;
            self.var[i] = m2 / total;
        }
        self.count = total;
    }

    /// Raises every feature's variance to at least `min_std²` (0 leaves them as they are).
    pub fn floor_std(&mut self, min_std: f64) {
        let floor = min_std * min_std;
        self.var.iter_mut().for_each(|v| *v = v.max(floor));
    }

    /// Normalizes the first `lead` values (whole observations) of each `width`-wide row in
    /// place and leaves the rest (the gait clock after an actor's stacked frames).
    pub fn apply_leading(&self, rows: &mut [f32], width: usize, lead: usize) {
        if lead == width {
            return self.apply(rows);
        }
        for r in rows.chunks_mut(width) {
            self.apply(&mut r[..lead]);
        }
    }

    /// Normalizes `rows` in place.
    pub fn apply(&self, rows: &mut [f32]) {
        let d = self.dim();
        let inv: Vec<f64> = self.var.iter().map(|v| 1.0 / (v.sqrt() + 1e-2)).collect();
        for r in rows.chunks_mut(d) {
            for i in 0..d {
                r[i] = ((r[i] as f64 - self.mean[i]) * inv[i]).clamp(-self.clip, self.clip) as f32;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn running_statistics_match_the_whole_batch() {
        let data: Vec<f32> = (0..200)
            .map(|i| ((i * 37 % 101) as f32) * 0.1 - 3.0)
            .collect();
        let mut n = Normalizer::new(2, 5.0);
        for chunk in data.chunks(6) {
            n.update(chunk);
        }
        for f in 0..2 {
            let xs: Vec<f64> = data.iter().skip(f).step_by(2).map(|&x| x as f64).collect();
            let mean = xs.iter().sum::<f64>() / xs.len() as f64;
            let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64;
            assert!((n.mean[f] - mean).abs() < 1e-9 && (n.var[f] - var).abs() < 1e-9);
        }
        assert_eq!(n.count, 100.0);
        let mut x = vec![n.mean[0] as f32, 1e6];
        n.apply(&mut x);
        assert!(x[0].abs() < 1e-6 && x[1] == 5.0);
    }

    #[test]
    fn a_std_floor_raises_only_the_narrow_features() {
        let mut n = Normalizer::new(2, 5.0);
        n.var = vec![1e-6, 4.0];
        n.floor_std(0.1);
        assert!((n.var[0] - 0.01).abs() < 1e-12 && n.var[1] == 4.0);
        n.floor_std(0.0);
        assert!((n.var[0] - 0.01).abs() < 1e-12);
    }
}
