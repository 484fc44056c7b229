//! A symmetric positive definite band matrix and its Cholesky solve, for the smoother's normal
//! equations (each part's H couples frames at most two apart: bandwidth 8 at 3 columns a frame).
//! Written here because nalgebra has no banded factorisation and going through
//! nalgebra-sparse's COO → CSC conversion and symbolic analysis on every solve cost 40 % of the
//! smoother's time.

/// The lower band of an n×n symmetric matrix: `a[i][i − k]` for k = 0..=bw.
#[derive(Debug, Clone)]
pub struct BandedSpd {
    n: usize,
    bw: usize,
    data: Vec<f64>,
}

impl BandedSpd {
    pub fn zeros(n: usize, bw: usize) -> Self {
        Self { n, bw, data: vec![0.0; n * (bw + 1)] }
    }

    pub fn n(&self) -> usize {
        self.n
    }

    /// Adds v at (i, j) and, by symmetry, (j, i); entries outside the band are a caller's error.
    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        let (r, c) = if i >= j { (i, j) } else { (j, i) };
        assert!(r - c <= self.bw, "entry ({i}, {j}) outside the band {}", self.bw);
        self.data[r * (self.bw + 1) + (r - c)] += v;
    }

    fn at(&self, r: usize, c: usize) -> f64 {
        self.data[r * (self.bw + 1) + (r - c)]
    }

    /// Solves A x = b by A = L Lᵀ in place; `None` when A is not positive definite.
    pub fn solve(mut self, b: &[f64]) -> Option<Vec<f64>> {
        let (n, bw) = (self.n, self.bw);
        let w = bw + 1;
        for i in 0..n {
            let lo = i.saturating_sub(bw);
            for k in lo..i {
                let mut s = self.at(i, k);
                for m in lo.max(k.saturating_sub(bw))..k {
                    s -= self.data[i * w + (i - m)] * self.data[k * w + (k - m)];
                }
                self.data[i * w + (i - k)] = s / self.data[k * w];
            }
            let mut d = self.at(i, i);
            for m in lo..i {
                d -= self.data[i * w + (i - m)].powi(2);
            }
            if !(d > 0.0 && d.is_finite()) {
                return None;
            }
            self.data[i * w] = d.sqrt();
        }
        // L y = b, then Lᵀ x = y
        let mut x = b.to_vec();
        for i in 0..n {
            let mut s = x[i];
            for m in i.saturating_sub(bw)..i {
                s -= self.data[i * w + (i - m)] * x[m];
            }
            x[i] = s / self.data[i * w];
        }
        for i in (0..n).rev() {
            let mut s = x[i];
            for r in (i + 1)..(i + bw + 1).min(n) {
                s -= self.data[r * w + (r - i)] * x[r];
            }
            x[i] = s / self.data[i * w];
        }
        Some(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};
    use rand::{Rng, SeedableRng, rngs::StdRng};

    #[test]
    fn a_random_band_system_is_solved_like_nalgebras_dense_cholesky() {
        let mut rng = StdRng::seed_from_u64(5);
        let (n, bw) = (40, 8);
        let mut dense = DMatrix::<f64>::zeros(n, n);
        let mut band = BandedSpd::zeros(n, bw);
        for i in 0..n {
            for j in i.saturating_sub(bw)..=i {
                let v: f64 = if i == j { 20.0 + rng.random_range(0.0..1.0) } else { rng.random_range(-1.0..1.0) };
                dense[(i, j)] = v;
                dense[(j, i)] = v;
                band.add(i, j, if i == j { v } else { v });
            }
        }
        let b: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let x = band.solve(&b).unwrap();
        let truth = dense.cholesky().unwrap().solve(&DVector::from_column_slice(&b));
        assert!((DVector::from_column_slice(&x) - truth).amax() < 1e-12);
    }

    #[test]
    fn an_indefinite_matrix_is_refused() {
        let mut band = BandedSpd::zeros(2, 1);
        band.add(0, 0, 1.0);
        band.add(1, 1, 1.0);
        band.add(1, 0, 2.0);
        assert!(band.solve(&[1.0, 1.0]).is_none());
    }
}
