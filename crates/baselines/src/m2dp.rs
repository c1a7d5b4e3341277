//! M2DP (He, Wang & Zhang, IROS 2016), as the reference `M2DP.m`:
//!
//! 1. PCA: the cloud centred and rotated onto its principal axes (for a 2-D radar cloud at
//!    z = 0 the third axis is z);
//! 2. 4 azimuths linspace(−π/2, π/2, 4) × 16 elevations linspace(0, π/2, 16) give 64 planes,
//!    azimuth in the outer loop; each plane's normal n = (cos e·cos a, cos e·sin a, sin e), its
//!    axes px = e_x − (e_x·n)·n and py = n × px, **not normalised** (as the reference);
//! 3. each projected point (p·px, p·py) in polar coordinates, binned into 16 equal θ bins over
//!    [−π, π] and 8 ρ bins with edges (k/8·√ρmax)², ρmax the largest point norm (the last
//!    edge raised by 0.001): a bin is the first edge above the value, else the last; cell
//!    ρ·16 + θ; counts ÷ points;
//! 4. the 64 × 128 matrix's first singular vectors, [u₁ (64); v₁ (128)]: 192-d, compared by L2.
//!
//! The reference leaves two signs to its libraries: each principal axis's (MATLAB's `pca`
//! makes the largest coefficient positive, which depends on the cloud's orientation) and the
//! singular pair's. Here the first axis points where the cloud's third moment along it is
//! positive, the second is the first turned by +90° (a rotation, never a mirror), and u₁ sums to
//! a positive value (A ≥ 0, so u₁ and v₁ have one sign each): the descriptor of a rotated or
//! moved cloud is then the same, which the reference's is not for every rotation.

use mmplace_core::pointcloud::Point;
use nalgebra::{DMatrix, Matrix2, SymmetricEigen, Vector2, Vector3};

use crate::{BaselineError, check_finite};

/// θ bins.
pub const THETA_BINS: usize = 16;
/// ρ bins.
pub const RHO_BINS: usize = 8;
/// Plane azimuths.
pub const AZIMUTHS: usize = 4;
/// Plane elevations.
pub const ELEVATIONS: usize = 16;
/// Descriptor length: 64 + 128.
pub const DIM: usize = AZIMUTHS * ELEVATIONS + THETA_BINS * RHO_BINS;

/// `(start, end, n)` evenly spaced, both ends included (MATLAB's `linspace`).
fn linspace(start: f64, end: f64, n: usize) -> Vec<f64> {
    if n == 1 {
        return vec![end];
    }
    (0..n).map(|i| start + (end - start) * i as f64 / (n - 1) as f64).collect()
}

/// Index of the first edge above `value` minus one, else the last bin (the reference's
/// `CountVote2D` rule).
fn bin_of(value: f64, edges: &[f64]) -> usize {
    let bins = edges.len() - 1;
    edges[1..].iter().position(|&e| value < e).unwrap_or(bins - 1)
}

/// The cloud centred on its mean and rotated onto its principal axes (see the module's text).
/// The cloud is planar, so the analysis is in the plane: the first axis points where the third
/// moment along it is positive, the second is the first turned by +90° (a rotation, never a
/// mirror), the third is z and every point's third coordinate is exactly 0. `None` for an
/// empty cloud.
fn principal_coordinates(points: &[Point]) -> Option<Vec<Vector3<f64>>> {
    if points.is_empty() {
        return None;
    }
    let n = points.len() as f64;
    let raw: Vec<Vector2<f64>> = points.iter().map(|p| Vector2::new(f64::from(p.x_m), f64::from(p.y_m))).collect();
    let mean = raw.iter().sum::<Vector2<f64>>() / n;
    let centred: Vec<Vector2<f64>> = raw.iter().map(|p| p - mean).collect();
    let mut cov = Matrix2::<f64>::zeros();
    for p in &centred {
        cov += p * p.transpose();
    }
    cov /= (n - 1.0).max(1.0);
    let eigen = SymmetricEigen::new(cov);
    let k = if eigen.eigenvalues[0] >= eigen.eigenvalues[1] { 0 } else { 1 };
    let mut a1: Vector2<f64> = eigen.eigenvectors.column(k).into_owned();
    if centred.iter().map(|p| p.dot(&a1).powi(3)).sum::<f64>() < 0.0 {
        a1 = -a1;
    }
    let a2 = Vector2::new(-a1.y, a1.x);
    Some(centred.iter().map(|p| Vector3::new(p.dot(&a1), p.dot(&a2), 0.0)).collect())
}

/// The 64 × 128 signature matrix of principal coordinates `data`.
fn signature_matrix(data: &[Vector3<f64>]) -> DMatrix<f64> {
    let max_rho = data.iter().map(|p| p.norm_squared()).fold(0.0f64, f64::max).sqrt();
    let theta_edges = linspace(-std::f64::consts::PI, std::f64::consts::PI, THETA_BINS + 1);
    let mut rho_edges: Vec<f64> = linspace(0.0, max_rho.sqrt(), RHO_BINS + 1).iter().map(|r| r * r).collect();
    if let Some(last) = rho_edges.last_mut() {
        *last += 0.001;
    }
    let azimuths = linspace(-std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2, AZIMUTHS);
    let elevations = linspace(0.0, std::f64::consts::FRAC_PI_2, ELEVATIONS);
    let mut a = DMatrix::<f64>::zeros(AZIMUTHS * ELEVATIONS, THETA_BINS * RHO_BINS);
    let inv_n = 1.0 / data.len() as f64;
    let ex = Vector3::new(1.0, 0.0, 0.0);
    for (i, &az) in azimuths.iter().enumerate() {
        for (j, &el) in elevations.iter().enumerate() {
            let normal = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
            let px = ex - ex.dot(&normal) * normal;
            let py = normal.cross(&px);
            let row = i * ELEVATIONS + j;
            for p in data {
                // + 0.0 turns −0 into +0: on the planes whose py is z the projection is a signed
                // zero, and atan2 would put it at −π or +π by the sign of a product of zeros.
                let (u, v) = (p.dot(&px) + 0.0, p.dot(&py) + 0.0);
                let (theta, rho) = (v.atan2(u), u.hypot(v));
                let cell = bin_of(rho, &rho_edges) * THETA_BINS + bin_of(theta, &theta_edges);
                a[(row, cell)] += inv_n;
            }
        }
    }
    a
}

/// The 192-d M2DP descriptor of `points` (x forward, y left, m; z = 0).
pub fn m2dp(points: &[Point]) -> Result<Vec<f32>, BaselineError> {
    check_finite(points)?;
    let Some(data) = principal_coordinates(points) else {
        return Err(BaselineError::Parameters { method: "M2DP", message: "an empty cloud has no descriptor".into() });
    };
    let a = signature_matrix(&data);
    let svd = a.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(BaselineError::Parameters { method: "M2DP", message: "the SVD did not converge".into() });
    };
    let k = svd.singular_values.iter().enumerate().max_by(|x, y| x.1.total_cmp(y.1)).map_or(0, |(k, _)| k);
    let mut u1: Vec<f64> = u.column(k).iter().copied().collect();
    let mut v1: Vec<f64> = v_t.row(k).iter().copied().collect();
    if u1.iter().sum::<f64>() < 0.0 {
        u1.iter_mut().for_each(|x| *x = -*x);
        v1.iter_mut().for_each(|x| *x = -*x);
    }
    Ok(u1.into_iter().chain(v1).map(|x| x as f32).collect())
}
