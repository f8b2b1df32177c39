//! Distribution statistics of AMP features (or any rows of numbers): per-column
//! standardization and the Fréchet distance between the Gaussians fitted to two samples —
//! how far a policy's (s, s′) transitions lie from a clip's, in one number. Plain f64 maths
//! (a cyclic Jacobi eigensolver), so the evaluation needs no tensor library.

/// Per-column mean and standard deviation of a sample, the std floored at `min_std` so a
/// column the sample holds constant does not turn any departure into an infinite distance.
#[derive(Debug, Clone, PartialEq)]
pub struct Standardizer {
    pub mean: Vec<f64>,
    pub std: Vec<f64>,
}

impl Standardizer {
    /// Fits on the rows of `rows` (`dim` wide; at least one row).
    pub fn fit(rows: &[f32], dim: usize, min_std: f64) -> Standardizer {
        let (mean, cov) = mean_cov(rows, dim);
        let std = (0..dim)
            .map(|i| cov[i * dim + i].max(0.0).sqrt().max(min_std))
            .collect();
        Standardizer { mean, std }
    }

    /// (x − mean) / std per column.
    pub fn apply(&self, rows: &[f32]) -> Vec<f32> {
        let dim = self.mean.len();
        rows.chunks(dim)
            .flat_map(|r| {
                r.iter()
                    .enumerate()
                    .map(|(i, &x)| ((x as f64 - self.mean[i]) / self.std[i]) as f32)
            })
            .collect()
    }
}

/// The columns `cols` of every row of `rows` (`width` wide), as rows of `cols.len()`.
pub fn select_columns(rows: &[f32], width: usize, cols: &[usize]) -> Vec<f32> {
    rows.chunks(width)
        .flat_map(|r| cols.iter().map(move |&c| r[c]))
        .collect()
}

/// The mean and the (population) covariance, row-major `dim × dim`, of `rows`.
fn mean_cov(rows: &[f32], dim: usize) -> (Vec<f64>, Vec<f64>) {
    let n = rows.len() / dim;
    assert!(
        n > 0 && rows.len() == n * dim,
        "{} values are not rows of {dim}",
        rows.len()
    );
    let mut mean = vec![0.0; dim];
    for r in rows.chunks(dim) {
        for (m, &x) in mean.iter_mut().zip(r) {
            *m += x as f64;
        }
    }
    mean.iter_mut().for_each(|m| *m /= n as f64);
    let mut cov = vec![0.0; dim * dim];
    let mut c = vec![0.0; dim];
    for r in rows.chunks(dim) {
        for i in 0..dim {
            c[i] = r[i] as f64 - mean[i];
        }
        for i in 0..dim {
            for j in i..dim {
                cov[i * dim + j] += c[i] * c[j];
            }
        }
    }
    for i in 0..dim {
        for j in i..dim {
            let v = cov[i * dim + j] / n as f64;
            cov[i * dim + j] = v;
            cov[j * dim + i] = v;
        }
    }
    (mean, cov)
}

/// Eigenvalues and eigenvectors (columns of the returned row-major matrix) of the symmetric
/// `n × n` matrix `a`, by cyclic Jacobi rotations until the off-diagonal is negligible.
fn symmetric_eigen(mut a: Vec<f64>, n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut v = vec![0.0; n * n];
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    let scale: f64 = a.iter().map(|x| x * x).sum::<f64>().max(f64::MIN_POSITIVE);
    for _sweep in 0..100 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i * n + j] * a[i * n + j])
            .sum();
        if off <= 1e-24 * scale {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p * n + q];
                if apq.abs() <= 1e-300 {
                    continue;
                }
                let theta = (a[q * n + q] - a[p * n + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (akp, akq) = (a[k * n + p], a[k * n + q]);
                    a[k * n + p] = c * akp - s * akq;
                    a[k * n + q] = s * akp + c * akq;
                }
                for k in 0..n {
                    let (apk, aqk) = (a[p * n + k], a[q * n + k]);
                    a[p * n + k] = c * apk - s * aqk;
                    a[q * n + k] = s * apk + c * aqk;
                }
                for k in 0..n {
                    let (vkp, vkq) = (v[k * n + p], v[k * n + q]);
                    v[k * n + p] = c * vkp - s * vkq;
                    v[k * n + q] = s * vkp + c * vkq;
                }
            }
        }
    }
    ((0..n).map(|i| a[i * n + i]).collect(), v)
}

/// The square root of a symmetric positive semi-definite matrix (negative eigenvalues, from
/// rounding, count as 0).
fn sqrt_psd(m: &[f64], n: usize) -> Vec<f64> {
    let (w, v) = symmetric_eigen(m.to_vec(), n);
    let s: Vec<f64> = w.iter().map(|x| x.max(0.0).sqrt()).collect();
    let mut out = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            out[i * n + j] = (0..n).map(|k| v[i * n + k] * s[k] * v[j * n + k]).sum();
        }
    }
    out
}

fn matmul(a: &[f64], b: &[f64], n: usize) -> Vec<f64> {
    let mut out = vec![0.0; n * n];
    for i in 0..n {
        for k in 0..n {
            let aik = a[i * n + k];
            if aik != 0.0 {
                for j in 0..n {
                    out[i * n + j] += aik * b[k * n + j];
                }
            }
        }
    }
    out
}

/// Fréchet distance² between the Gaussians fitted to the rows of `a` and `b` (`dim` wide):
/// |μa − μb|² + tr(Σa + Σb − 2 (Σa^½ Σb Σa^½)^½). Identical samples give 0; a sample and its
/// copy shifted by δ give |δ|².
pub fn frechet_distance(a: &[f32], b: &[f32], dim: usize) -> f64 {
    let (ma, ca) = mean_cov(a, dim);
    let (mb, cb) = mean_cov(b, dim);
    let sa = sqrt_psd(&ca, dim);
    let mut inner = matmul(&matmul(&sa, &cb, dim), &sa, dim);
    // Symmetrize away the products' rounding before the eigensolver.
    for i in 0..dim {
        for j in i + 1..dim {
            let m = 0.5 * (inner[i * dim + j] + inner[j * dim + i]);
            inner[i * dim + j] = m;
            inner[j * dim + i] = m;
        }
    }
    let (w, _) = symmetric_eigen(inner, dim);
    let tr_sqrt: f64 = w.iter().map(|x| x.max(0.0).sqrt()).sum();
    let d_mu: f64 = ma.iter().zip(&mb).map(|(x, y)| (x - y) * (x - y)).sum();
    let tr: f64 = (0..dim).map(|i| ca[i * dim + i] + cb[i * dim + i]).sum();
    (d_mu + tr - 2.0 * tr_sqrt).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};

    fn gaussian_rows(n: usize, dim: usize, seed: u64) -> Vec<f32> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        (0..n * dim)
            .map(|_| StandardNormal.sample(&mut rng))
            .collect()
    }

    #[test]
    fn frechet_is_zero_for_one_distribution_and_the_squared_shift_for_a_shifted_one() {
        let a = gaussian_rows(4000, 3, 3);
        assert!(frechet_distance(&a, &a, 3) < 1e-9);
        let shifted: Vec<f32> = a
            .chunks(3)
            .flat_map(|r| [r[0] + 2.0, r[1], r[2] - 1.0])
            .collect();
        let d = frechet_distance(&a, &shifted, 3);
        assert!((d - 5.0).abs() < 1e-6, "{d}");
    }

    #[test]
    fn frechet_of_two_scaled_gaussians_matches_the_closed_form() {
        // N(0, I) against N(0, 4I) in 5 dims: tr(I + 4I − 2·2I) = 5 (up to sampling noise),
        // and the correlated case exercises the off-diagonal rotations.
        let a = gaussian_rows(20_000, 5, 1);
        let b: Vec<f32> = gaussian_rows(20_000, 5, 2)
            .iter()
            .map(|x| 2.0 * x)
            .collect();
        let d = frechet_distance(&a, &b, 5);
        assert!((d - 5.0).abs() < 0.15, "{d}");
        let mixed: Vec<f32> = a
            .chunks(5)
            .flat_map(|r| [r[0], r[0] + r[1], r[2], r[3] - r[0], r[4]])
            .collect();
        assert!(frechet_distance(&mixed, &mixed, 5) < 1e-9);
        assert!(frechet_distance(&a, &mixed, 5) > 0.5);
    }

    #[test]
    fn eigen_decomposes_a_known_matrix() {
        // [[2, 1], [1, 2]]: eigenvalues 1 and 3.
        let (mut w, _) = symmetric_eigen(vec![2.0, 1.0, 1.0, 2.0], 2);
        w.sort_by(f64::total_cmp);
        assert!(
            (w[0] - 1.0).abs() < 1e-12 && (w[1] - 3.0).abs() < 1e-12,
            "{w:?}"
        );
        let r = sqrt_psd(&[4.0, 0.0, 0.0, 9.0], 2);
        assert!((r[0] - 2.0).abs() < 1e-12 && (r[3] - 3.0).abs() < 1e-12 && r[1].abs() < 1e-12);
    }

    #[test]
    fn standardizer_floors_a_constant_column() {
        let rows = [1.0f32, 5.0, 3.0, 5.0];
        let s = Standardizer::fit(&rows, 2, 0.1);
        assert_eq!(s.mean, vec![2.0, 5.0]);
        assert_eq!(s.std, vec![1.0, 0.1]);
        assert_eq!(s.apply(&[2.0, 5.5]), vec![0.0, 5.0]);
    }
}
