//! Place descriptors that learn nothing: the heatmap averaged on a coarse grid. They are the
//! yardstick a trained encoder has to beat: on the simulated benchmark the log-scaled one already
//! recognises most places, so an encoder that does not beat it has learned nothing useful.
//!
//! Input: the model input [`crate::prepare_input`] makes (`angle × range`, divided by the
//! frame's maximum). Output: the pooled grid, its mean removed, L2-normalised.

use crate::ModelError;

/// How cells are scaled before pooling.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PooledScale {
    /// `ln(1 + h / median(h))`: the dynamic range compressed, the noise floor at ≈ ln 2, and the
    /// frame's overall gain gone (so it does not matter that the input was divided by its max).
    LogOverMedian,
    /// `ln(1 + h / mean(h))`: as above with the mean, which a graph computes without a sort
    /// (ONNX ReduceMean) but strong targets pull up.
    LogOverMean,
    /// The input as it is (linear, ÷ max): the encoder's own input representation.
    Linear,
}

/// A heatmap averaged over `angle_pool × range_pool` blocks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PooledDescriptor {
    /// Cell scaling.
    pub scale: PooledScale,
    /// Angle bins of the input.
    pub angle_bins: usize,
    /// Range bins of the input (the first ones of the heatmap).
    pub range_bins: usize,
    /// Angle bins per block.
    pub angle_pool: usize,
    /// Range bins per block.
    pub range_pool: usize,
}

impl PooledDescriptor {
    /// 64 angle × the first 512 range bins in 4 × 8 blocks: a 16 × 64 = 1024-value descriptor.
    pub const fn new(scale: PooledScale) -> Self {
        Self { scale, angle_bins: 64, range_bins: 512, angle_pool: 4, range_pool: 8 }
    }

    /// Descriptor length.
    pub const fn dim(&self) -> usize {
        (self.angle_bins / self.angle_pool) * (self.range_bins / self.range_pool)
    }

    /// The descriptor of one model input (`angle_bins × range_bins`, row-major by angle).
    pub fn describe(&self, input: &[f32]) -> Result<Vec<f32>, ModelError> {
        let (a, r) = (self.angle_bins, self.range_bins);
        if self.angle_pool == 0 || self.range_pool == 0 || a % self.angle_pool != 0 || r % self.range_pool != 0 {
            return Err(ModelError::Input(format!(
                "{a} × {r} cells do not split into {} × {} blocks",
                self.angle_pool, self.range_pool
            )));
        }
        if input.len() != a * r {
            return Err(ModelError::Input(format!("{} values for a {a} × {r} input", input.len())));
        }
        if let Some(i) = input.iter().position(|v| !v.is_finite() || *v < 0.0) {
            return Err(ModelError::Input(format!("cell {i} is {} (want finite, ≥ 0)", input[i])));
        }
        let scaled: Vec<f32> = match self.scale {
            PooledScale::Linear => input.to_vec(),
            PooledScale::LogOverMedian => {
                let median = positive_median(input)
                    .ok_or_else(|| ModelError::Input("the heatmap is all zero: nothing to scale by".into()))?;
                input.iter().map(|&v| (v / median).ln_1p()).collect()
            }
            PooledScale::LogOverMean => {
                let mean = (input.iter().map(|&v| f64::from(v)).sum::<f64>() / input.len() as f64) as f32;
                if mean <= 0.0 {
                    return Err(ModelError::Input("the heatmap is all zero: nothing to scale by".into()));
                }
                input.iter().map(|&v| (v / mean).ln_1p()).collect()
            }
        };
        let (pa, pr) = (a / self.angle_pool, r / self.range_pool);
        let mut out = vec![0.0f32; pa * pr];
        for (row, cells) in scaled.chunks_exact(r).enumerate() {
            let block_row = &mut out[row / self.angle_pool * pr..][..pr];
            for (block, chunk) in block_row.iter_mut().zip(cells.chunks_exact(self.range_pool)) {
                *block += chunk.iter().sum::<f32>();
            }
        }
        // In f64: a flat heatmap must come out flat, not as rounding noise blown up to unit length.
        let n = out.len() as f64;
        let mean = out.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
        let level = (out.iter().map(|&v| f64::from(v).powi(2)).sum::<f64>() / n).sqrt();
        let norm = out.iter().map(|&v| (f64::from(v) - mean).powi(2)).sum::<f64>().sqrt();
        if norm / n.sqrt() <= 1e-6 * level {
            return Err(ModelError::Input("the pooled heatmap is flat: no place to describe".into()));
        }
        out.iter_mut().for_each(|v| *v = ((f64::from(*v) - mean) / norm) as f32);
        Ok(out)
    }
}

/// The median of the cells, or of the positive ones where most are zero (zeroed near-range
/// bins, say); `None` if none is positive.
fn positive_median(values: &[f32]) -> Option<f32> {
    let mut v = values.to_vec();
    let mid = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(mid, f32::total_cmp);
    if *m > 0.0 {
        return Some(*m);
    }
    let mut positive: Vec<f32> = values.iter().copied().filter(|&x| x > 0.0).collect();
    if positive.is_empty() {
        return None;
    }
    let mid = positive.len() / 2;
    Some(*positive.select_nth_unstable_by(mid, f32::total_cmp).1)
}
