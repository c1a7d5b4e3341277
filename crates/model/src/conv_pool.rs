//! A direct convolution for the encoder's first block: one input channel → C channels, with the
//! ReLU and block max-pool that follow it fused in.
//!
//! Why: with a single input channel tract lowers the convolution to a GEMM only kh·kw = 9 deep,
//! so its 8×8 kernel spends its time storing the whole conv output (C × A × R floats: 12.6 MB on
//! the paper's 64 × 768 input with 64 channels) which the pool then reads back. Computing each
//! pooled cell straight from the (padded) input keeps everything in L1 and writes only the pooled
//! output, a 1/(ph·pw) of it. On the paper's first block in headless chromium this was the one
//! layer where tract lagged onnxruntime-web most (about 11 vs 7 ms).
//!
//! The pooled value is max(floor, max over the block of (bias + Σ w·x)): the same as ReLU with
//! threshold `floor` and then the pool of [`crate::pool::BlockMaxPool`] (a NaN never wins).
//! [`fuse_single_channel_conv_pools`] rewrites a model in place after
//! [`crate::pool::fuse_relu_max_pools`]; any conv that does not fit is left to tract.

use std::sync::Arc;

use tract_onnx::prelude::*;
use tract_onnx::tract_core::internal::*;
use tract_onnx::tract_core::ops::cnn::conv::KernelFormat;
use tract_onnx::tract_core::ops::cnn::{Conv, PaddingSpec};
use tract_onnx::tract_core::ops::nn::DataFormat;

use wide::f32x4;

use crate::pool::BlockMaxPool;

/// Columns computed together: two 4-lane vectors.
const LANES: usize = 8;

/// The geometry of a single-channel conv (stride 1, no dilation) followed by a block max-pool.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConvPoolShape {
    /// Input plane height and width.
    pub input: (usize, usize),
    /// Conv kernel height and width.
    pub kernel: (usize, usize),
    /// Zero padding: top, left, bottom, right.
    pub padding: [usize; 4],
    /// Pool block height and width (= strides).
    pub pool: (usize, usize),
}

impl ConvPoolShape {
    /// The conv output's height and width; `None` when the kernel does not fit the padded input
    /// or a kernel or pool side is 0.
    pub fn conv_output(&self) -> Option<(usize, usize)> {
        let [top, left, bottom, right] = self.padding;
        let (kh, kw) = self.kernel;
        if kh == 0 || kw == 0 || self.pool.0 == 0 || self.pool.1 == 0 {
            return None;
        }
        let h = (self.input.0 + top + bottom).checked_sub(kh)? + 1;
        let w = (self.input.1 + left + right).checked_sub(kw)? + 1;
        Some((h, w))
    }

    /// The pooled output's height and width (floor mode, as ONNX and tract pool).
    pub fn output(&self) -> Option<(usize, usize)> {
        self.conv_output().map(|(h, w)| (h / self.pool.0, w / self.pool.1))
    }
}

/// Conv (1 → C channels) + bias, then max(floor, ·) and block max-pool, in one op.
#[derive(Debug, Clone, PartialEq)]
pub struct SingleChannelConvPool {
    /// The geometry.
    pub shape: ConvPoolShape,
    /// Weights `[C, kh, kw]`, row-major.
    pub weights: Arc<[f32]>,
    /// One bias per output channel.
    pub bias: Arc<[f32]>,
    /// Lower clamp (the ReLU threshold; `f32::NEG_INFINITY` for none).
    pub floor: f32,
}

impl Eq for SingleChannelConvPool {}

impl Op for SingleChannelConvPool {
    fn name(&self) -> StaticName {
        "SingleChannelConvPool".into()
    }

    fn info(&self) -> TractResult<Vec<String>> {
        Ok(vec![format!(
            "1 → {} channels, kernel {:?}, padding {:?}, pool {:?}, floor {}",
            self.bias.len(),
            self.shape.kernel,
            self.shape.padding,
            self.shape.pool,
            self.floor
        )])
    }

    op_as_typed_op!();
}

impl EvalOp for SingleChannelConvPool {
    op_out_of_plan!();

    fn eval(&self, _ctx: &EvalContext, inputs: TVec<TValue>) -> TractResult<TVec<TValue>> {
        let input = args_1!(inputs);
        let dims = input.shape();
        ensure!(
            dims.len() == 4 && dims[1] == 1 && (dims[2], dims[3]) == self.shape.input,
            "SingleChannelConvPool wants [N, 1, {}, {}], got {dims:?}",
            self.shape.input.0,
            self.shape.input.1
        );
        let values = input.try_as_plain_ram()?.as_slice::<f32>()?;
        let out = conv_relu_pool(values, &self.shape, &self.weights, &self.bias, self.floor)
            .with_context(|| format!("SingleChannelConvPool: {} values for shape {dims:?}", values.len()))?;
        let (oh, ow) = self.shape.output().context("SingleChannelConvPool: empty geometry")?;
        Ok(tvec!(Tensor::from_shape(&[dims[0], self.bias.len(), oh, ow], &out)?.into_tvalue()))
    }
}

impl TypedOp for SingleChannelConvPool {
    fn output_facts(&self, inputs: &[&TypedFact]) -> TractResult<TVec<TypedFact>> {
        let fact = inputs[0];
        ensure!(fact.datum_type == f32::datum_type() && fact.rank() == 4, "SingleChannelConvPool takes NCHW f32");
        let (oh, ow) = self.shape.output().context("SingleChannelConvPool: empty geometry")?;
        Ok(tvec!(f32::fact([fact.shape.dims()[0].clone(), self.bias.len().to_dim(), oh.to_dim(), ow.to_dim()])))
    }

    as_op!();
}

/// The fused op on `planes` single-channel input planes laid end to end: `C·oh·ow` values per
/// plane, channel-major. `None` when the sizes do not add up (input not a whole number of planes,
/// weights not `C·kh·kw`, empty geometry).
pub fn conv_relu_pool(
    input: &[f32],
    shape: &ConvPoolShape,
    weights: &[f32],
    bias: &[f32],
    floor: f32,
) -> Option<Vec<f32>> {
    let (h, w) = shape.input;
    let (kh, kw) = shape.kernel;
    let (ph, pw) = shape.pool;
    let (oh, ow) = shape.output()?;
    let channels = bias.len();
    let plane_len = h.checked_mul(w)?;
    if weights.len() != channels.checked_mul(kh * kw)? || plane_len == 0 || !input.len().is_multiple_of(plane_len) {
        return None;
    }
    let [top, left, ..] = shape.padding;
    // Columns the pool uses, rounded up to whole chunks; the padded copy is wide enough for every
    // chunk's loads (the extra columns are zeros and their results are never read).
    let chunks = (ow * pw).div_ceil(LANES);
    let padded_width = (chunks * LANES + kw - 1).max(w + left);
    let padded_height = oh * ph + kh - 1;
    let mut padded = vec![0f32; padded_height * padded_width];
    let mut pooled_row = vec![0f32; chunks * LANES];
    let mut out = Vec::with_capacity(input.len() / plane_len * channels * oh * ow);
    for plane in input.chunks_exact(plane_len) {
        // Rows below what the pool uses are never read; copy only those that are.
        for (y, row) in plane.chunks_exact(w).enumerate().take(padded_height.saturating_sub(top)) {
            padded[(top + y) * padded_width + left..][..w].copy_from_slice(row);
        }
        for (taps, &b) in weights.chunks_exact(kh * kw).zip(bias) {
            for i in 0..oh {
                // Fixed kernel sizes let the compiler unroll the taps.
                match (kh, kw) {
                    (3, 3) => pool_row(&padded, padded_width, taps, b, floor, i * ph, 3, 3, ph, &mut pooled_row),
                    _ => pool_row(&padded, padded_width, taps, b, floor, i * ph, kh, kw, ph, &mut pooled_row),
                }
                out.extend(
                    pooled_row[..ow * pw]
                        .chunks_exact(pw)
                        .map(|block| block.iter().fold(floor, |m, &v| if v > m { v } else { m })),
                );
            }
        }
    }
    Some(out)
}

/// One pooled row before the horizontal max: for every column, the max over the `ph` conv rows
/// from `first_row` of bias + Σ taps·input, clamped below at `floor`. Two explicit 4-lane
/// vectors per chunk: the compiler vectorised the plain loops only in part for wasm.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn pool_row(
    padded: &[f32],
    padded_width: usize,
    taps: &[f32],
    bias: f32,
    floor: f32,
    first_row: usize,
    kh: usize,
    kw: usize,
    ph: usize,
    pooled_row: &mut [f32],
) {
    let load = |row: &[f32], at: usize| f32x4::new(row[at..at + 4].try_into().unwrap_or_default());
    for (chunk, best) in pooled_row.chunks_exact_mut(LANES).enumerate() {
        let x0 = chunk * LANES;
        let mut m = [f32x4::splat(floor); 2];
        for r in first_row..first_row + ph {
            let mut acc = [f32x4::splat(bias); 2];
            for dy in 0..kh {
                let row = &padded[(r + dy) * padded_width + x0..][..LANES + kw - 1];
                for dx in 0..kw {
                    let t = f32x4::splat(taps[dy * kw + dx]);
                    acc[0] += load(row, dx) * t;
                    acc[1] += load(row, dx + 4) * t;
                }
            }
            // acc > m ? acc : m: a NaN never wins, as in the pool it replaces.
            for (m, acc) in m.iter_mut().zip(acc) {
                *m = acc.simd_gt(*m).select(acc, *m);
            }
        }
        best[..4].copy_from_slice(&m[0].to_array());
        best[4..].copy_from_slice(&m[1].to_array());
    }
}

/// Fold every single-channel Conv that only feeds a [`BlockMaxPool`] into a
/// [`SingleChannelConvPool`]; returns how many were. Run after
/// [`crate::pool::fuse_relu_max_pools`].
pub fn fuse_single_channel_conv_pools(model: &mut TypedModel) -> TractResult<usize> {
    let mut done = 0;
    // Patches only append nodes (replaced ones become unreachable), so these ids stay valid.
    for id in model.eval_order()? {
        let node = model.node(id);
        let Some(pool) = node.op_as::<BlockMaxPool>() else { continue };
        let source = node.inputs[0];
        let Some(fused) = fusable(model, source, pool)? else { continue };
        let conv_input = model.node(source.node).inputs[0];
        let mut patch = TypedModelPatch::default();
        let wire = patch.tap_model(model, conv_input)?;
        let out = patch.wire_node(&node.name, fused, &[wire])?[0];
        patch.shunt_outside(model, id.into(), out)?;
        patch.apply(model)?;
        done += 1;
    }
    if done > 0 {
        *model = std::mem::take(model).into_compact()?;
    }
    Ok(done)
}

/// The fused op for `pool` over the conv at `outlet`, when that conv is f32 NCHW, one input
/// channel, one group, stride and dilation 1, explicit or no padding, constant OIHW/OHWI weights
/// and bias, a concrete input plane, and feeds nothing but the pool.
fn fusable(model: &TypedModel, outlet: OutletId, pool: &BlockMaxPool) -> TractResult<Option<SingleChannelConvPool>> {
    let node = model.node(outlet.node);
    let Some(conv) = node.op_as::<Conv>() else { return Ok(None) };
    let spec = &conv.pool_spec;
    let ones = |v: &Option<TVec<usize>>| v.as_ref().is_none_or(|v| v.iter().all(|&x| x == 1));
    let plain = conv.group == 1
        && conv.q_params.is_none()
        && spec.input_channels == 1
        && spec.data_format == DataFormat::NCHW
        && spec.kernel_shape.len() == 2
        && matches!(conv.kernel_fmt, KernelFormat::OIHW | KernelFormat::OHWI)
        && ones(&spec.strides)
        && ones(&spec.dilations)
        && node.inputs.len() == 3
        && node.outputs[0].successors.len() == 1
        && !model.output_outlets()?.contains(&outlet);
    if !plain {
        return Ok(None);
    }
    let padding = match &spec.padding {
        PaddingSpec::Valid => [0; 4],
        PaddingSpec::Explicit(before, after) if before.len() == 2 && after.len() == 2 => {
            [before[0], before[1], after[0], after[1]]
        }
        _ => return Ok(None),
    };
    let input = model.outlet_fact(node.inputs[0])?;
    let dims = input.shape.dims();
    if input.datum_type != f32::datum_type() || input.rank() != 4 {
        return Ok(None);
    }
    let (Ok(h), Ok(w)) = (dims[2].to_usize(), dims[3].to_usize()) else { return Ok(None) };
    let (kh, kw) = (spec.kernel_shape[0], spec.kernel_shape[1]);
    let channels = spec.output_channels;
    let (weights, bias) = (model.outlet_fact(node.inputs[1])?, model.outlet_fact(node.inputs[2])?);
    let (Some(weights), Some(bias)) = (weights.konst.as_ref(), bias.konst.as_ref()) else { return Ok(None) };
    // With one input channel OIHW [C, 1, kh, kw] and OHWI [C, kh, kw, 1] lay the weights out alike.
    if weights.datum_type() != f32::datum_type() || weights.len() != channels * kh * kw {
        return Ok(None);
    }
    let bias: Vec<f32> = match (bias.datum_type() == f32::datum_type(), bias.len()) {
        (true, 1) => vec![bias.cast_to_scalar::<f32>()?; channels],
        (true, n) if n == channels => bias.try_as_plain_ram()?.as_slice::<f32>()?.to_vec(),
        _ => return Ok(None),
    };
    let shape = ConvPoolShape { input: (h, w), kernel: (kh, kw), padding, pool: pool.kernel };
    if shape.output().is_none_or(|(oh, ow)| oh == 0 || ow == 0) {
        return Ok(None);
    }
    Ok(Some(SingleChannelConvPool {
        shape,
        weights: weights.try_as_plain_ram()?.as_slice::<f32>()?.into(),
        bias: bias.into(),
        floor: pool.floor,
    }))
}
