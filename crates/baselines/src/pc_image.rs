//! The point-cloud image baseline's input: the cloud drawn as an occupancy image on the grid
//! the spatial encoder reads from a heatmap — rows uniform in sin θ from +90° (row 0, left)
//! down, columns the heatmap's range bins. The same encoder and training then see the radar's
//! detections instead of its IF heatmap, and nothing else differs: the Kidnapped Radar /
//! AutoPlace family (a polar radar image, AutoPlace's occupancy feature) without their extra
//! stages (NetVLAD, circular padding, AutoPlace's temporal LSTM and RCS re-ranking).

use mmplace_core::pointcloud::Point;
use serde::{Deserialize, Serialize};

use crate::{BaselineError, check_finite};

/// The image grid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PcImageGrid {
    /// Rows: sin θ = 2·(rows/2 − i)/rows for row i (the heatmap's convention).
    pub angle_bins: usize,
    /// Columns: range k·spacing for column k.
    pub range_bins: usize,
    /// Metres per column.
    pub range_spacing_m: f64,
}

impl PcImageGrid {
    /// Render `points` into `out` (`angle_bins × range_bins`, zeroed first): 1 in every cell a
    /// point falls in (nearest row and column); points behind the radar or beyond the last
    /// column are not in the image.
    pub fn render(&self, points: &[Point], out: &mut Vec<f32>) -> Result<(), BaselineError> {
        let (a, r) = (self.angle_bins, self.range_bins);
        if a == 0
            || r == 0
            || !self.range_spacing_m.is_finite()
            || self.range_spacing_m <= 0.0
            || a.saturating_mul(r) > 1 << 24
        {
            return Err(BaselineError::Parameters {
                method: "pc-image",
                message: format!(
                    "a {a} × {r} grid of {} m per column: need 1 to 2^24 cells and a positive spacing",
                    self.range_spacing_m
                ),
            });
        }
        check_finite(points)?;
        out.clear();
        out.resize(a * r, 0.0);
        for p in points {
            if p.x_m < 0.0 {
                continue;
            }
            let range = f64::from(p.range_m());
            if range == 0.0 {
                continue;
            }
            let col = (range / self.range_spacing_m).round() as usize;
            let sin = f64::from(p.y_m) / range;
            let row = (a as f64 / 2.0 - sin * a as f64 / 2.0).round().max(0.0) as usize;
            if col < r && row < a {
                out[row * r + col] = 1.0;
            }
        }
        Ok(())
    }
}
