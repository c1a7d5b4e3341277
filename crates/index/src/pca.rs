//! PCA learned on a map's descriptors by a randomised range finder (Halko, Martinsson & Tropp
//! 2011, with two power iterations): it needs only products with the N × D data, never the
//! D × D covariance — 6144-d descriptors would make that 150 MB and an O(D³) eigenproblem.

use nalgebra::{DMatrix, SymmetricEigen};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::IndexError;
use crate::kernels::dot;

/// A learned projection: `y = P (x − mean)`, P with orthonormal rows.
#[derive(Debug, Clone, PartialEq)]
pub struct Pca {
    pub(crate) dim: usize,
    pub(crate) mean: Vec<f32>,
    /// `dims × dim`, row-major.
    pub(crate) components: Vec<f32>,
}

impl Pca {
    /// Learn `dims` components from `data` (`n × dim`, row-major).
    pub fn learn(data: &[f32], dim: usize, dims: usize, seed: u64) -> Result<Pca, IndexError> {
        let n = data.len() / dim.max(1);
        if dim == 0 || n * dim != data.len() || dims == 0 || dims > dim.min(n) {
            return Err(IndexError::Parameter(format!("PCA of {dims} components from {n} × {dim} data")));
        }
        let mut mean = vec![0.0f64; dim];
        for row in data.chunks(dim) {
            mean.iter_mut().zip(row).for_each(|(m, &v)| *m += f64::from(v));
        }
        let mean: Vec<f32> = mean.iter().map(|m| (m / n as f64) as f32).collect();
        let x = DMatrix::<f32>::from_fn(n, dim, |i, j| data[i * dim + j] - mean[j]);
        let l = (dims + 10).min(dim.min(n));
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let omega = DMatrix::<f32>::from_fn(dim, l, |_, _| StandardNormal.sample(&mut rng));
        let mut q = (&x * omega).qr().q();
        for _ in 0..2 {
            let z = (x.transpose() * &q).qr().q();
            q = (&x * z).qr().q();
        }
        // B = Qᵀ X (l × dim); its top right singular vectors are the components.
        let b = q.transpose() * &x;
        let gram = &b * b.transpose();
        let eig = SymmetricEigen::new(gram.map(f64::from));
        let mut order: Vec<usize> = (0..l).collect();
        order.sort_by(|&i, &j| eig.eigenvalues[j].total_cmp(&eig.eigenvalues[i]));
        let mut components = Vec::with_capacity(dims * dim);
        for &k in order.iter().take(dims) {
            let u = eig.eigenvectors.column(k).map(|v| v as f32);
            let v = b.transpose() * u; // dim-vector ∝ the k-th right singular vector
            let norm = v.norm();
            if !(norm.is_finite() && norm > 0.0) {
                // A direction with no variance (rank-deficient map): any unit vector orthogonal
                // to the rest would do; zero keeps its code at a constant and costs nothing.
                components.extend(std::iter::repeat_n(0.0, dim));
            } else {
                components.extend(v.iter().map(|c| c / norm));
            }
        }
        Ok(Pca { dim, mean, components })
    }

    /// Components kept.
    pub fn dims(&self) -> usize {
        self.components.len() / self.dim.max(1)
    }

    /// Input length.
    pub fn input_dim(&self) -> usize {
        self.dim
    }

    /// `P (x − mean)`.
    pub fn project(&self, x: &[f32]) -> Vec<f32> {
        self.project_with_residual(x).0
    }

    /// `mean + Pᵀ y`: the point of the kept subspace whose projection is `y`.
    pub fn reconstruct(&self, y: &[f32]) -> Vec<f32> {
        let mut x = self.mean.clone();
        for (&c, p) in y.iter().zip(self.components.chunks(self.dim)) {
            for (xi, &pi) in x.iter_mut().zip(p) {
                *xi += c * pi;
            }
        }
        x
    }

    /// The projection and ‖(x − mean) − Pᵀ P (x − mean)‖² (the energy PCA drops).
    pub fn project_with_residual(&self, x: &[f32]) -> (Vec<f32>, f32) {
        let centred: Vec<f32> = x.iter().zip(&self.mean).map(|(a, m)| a - m).collect();
        let y: Vec<f32> = self.components.chunks(self.dim).map(|p| dot(p, &centred)).collect();
        let total = dot(&centred, &centred);
        let kept = dot(&y, &y);
        (y, (total - kept).max(0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gauss(rng: &mut ChaCha8Rng) -> f32 {
        StandardNormal.sample(rng)
    }

    #[test]
    fn recovers_a_planted_subspace() {
        // Points on a 3-d subspace of R^40 plus tiny noise: 3 components keep ~all energy.
        let (n, dim) = (200, 40);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let basis: Vec<Vec<f32>> =
            (0..3).map(|_| (0..dim).map(|_| StandardNormal.sample(&mut rng)).collect()).collect();
        let basis = &basis;
        let data: Vec<f32> = (0..n)
            .flat_map(|_| {
                let c: Vec<f32> = (0..3).map(|_| StandardNormal.sample(&mut rng)).collect();
                let noise: Vec<f32> = (0..dim).map(|_| 1e-3 * gauss(&mut rng)).collect();
                (0..dim).map(move |j| c[0] * basis[0][j] + c[1] * basis[1][j] + c[2] * basis[2][j] + noise[j] + 2.0)
            })
            .collect();
        let pca = Pca::learn(&data, dim, 3, 1).unwrap();
        // Orthonormal rows.
        for a in 0..3 {
            for b in 0..3 {
                let d = dot(&pca.components[a * dim..(a + 1) * dim], &pca.components[b * dim..(b + 1) * dim]);
                assert!((d - if a == b { 1.0 } else { 0.0 }).abs() < 1e-4, "{a},{b}: {d}");
            }
        }
        for row in data.chunks(dim).take(20) {
            let (_, residual) = pca.project_with_residual(row);
            assert!(residual < 1e-3, "residual {residual}");
        }
    }

    #[test]
    fn refuses_impossible_shapes() {
        assert!(Pca::learn(&[1.0; 10], 5, 3, 1).is_err()); // 2 rows, 3 components
        assert!(Pca::learn(&[1.0; 10], 3, 1, 1).is_err()); // 10 is not a multiple of 3
    }
}
