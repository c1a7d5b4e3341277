//! Point-cloud place descriptors, the baselines of mmPlace's `table_compare_if`, on the 2-D
//! clouds of [`mmplace_core::pointcloud`]:
//!
//! - [`scancontext`]: ScanContext (Kim & Kim, IROS 2018) as AutoPlace adapted it to 2-D radar —
//!   occupancy bins, ring-key shortlist, column-shift distance;
//! - [`m2dp`]: M2DP (He et al., IROS 2016), the 192-d descriptor of the reference `M2DP.m`;
//! - [`pc_image`]: the point cloud drawn as an occupancy image on the heatmap's own grid, for
//!   the spatial encoder (the Kidnapped Radar / AutoPlace family without their extra stages).
//!
//! Pure: no files, threads or clocks; builds for the wasm targets.

pub mod m2dp;
pub mod pc_image;
pub mod scancontext;

use thiserror::Error;

/// Why a descriptor cannot be made or compared.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum BaselineError {
    /// Parameters out of range.
    #[error("{method} parameters: {message}")]
    Parameters {
        /// Which method.
        method: &'static str,
        /// What is wrong.
        message: String,
    },
    /// A point with a non-finite coordinate.
    #[error("point {index} is not finite ({x}, {y})")]
    NotFinite {
        /// Its index in the cloud.
        index: usize,
        /// x, m.
        x: f32,
        /// y, m.
        y: f32,
    },
    /// Descriptors that cannot be compared.
    #[error("{method}: {message}")]
    Mismatch {
        /// Which method.
        method: &'static str,
        /// What differs.
        message: String,
    },
}

/// The first non-finite point of a cloud, as an error.
pub(crate) fn check_finite(points: &[mmplace_core::pointcloud::Point]) -> Result<(), BaselineError> {
    match points.iter().position(|p| !(p.x_m.is_finite() && p.y_m.is_finite())) {
        Some(index) => Err(BaselineError::NotFinite { index, x: points[index].x_m, y: points[index].y_m }),
        None => Ok(()),
    }
}
