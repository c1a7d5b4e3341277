//! A faster max-pool for the encoder's pattern: ReLU → MaxPool with kernel = stride, no padding.
//!
//! In tract's plan the ReLU is a separate pass over the whole conv output and the max-pool a
//! general strided-window op; per frame the two cost several times the pool's data movement
//! (`examples/profile_encoder.rs`, batch 1: 0.41 of 1.60 ms on the default encoder, 6.7 of
//! 48 ms on the paper's; this op takes about 0.1 and 2.3 ms). Pooling before clamping is exact —
//! the max over a block of max(x, c) is max(c, max over the block of x) — so the ReLU folds into
//! the pool's starting value, and the pool itself is a vertical max over the block's rows
//! followed by a max within each block: two streaming passes the compiler vectorises. Like
//! tract's pool, a NaN never wins a comparison.
//!
//! [`fuse_relu_max_pools`] rewrites a decluttered tract model in place; any pool that does not
//! fit the pattern is left to tract.

use tract_onnx::prelude::*;
use tract_onnx::tract_core::internal::*;
use tract_onnx::tract_core::ops::binary::TypedBinOp;
use tract_onnx::tract_core::ops::cnn::{MaxPool, PaddingSpec};
use tract_onnx::tract_core::ops::math::Max;
use tract_onnx::tract_core::ops::nn::DataFormat;

/// Max over non-overlapping `kernel` blocks of an NCHW f32 tensor, clamped below at `floor`
/// (`f32::NEG_INFINITY` for a plain pool, the ReLU threshold when one was fused in).
#[derive(Debug, Clone, PartialEq)]
pub struct BlockMaxPool {
    /// Block height and width (= strides).
    pub kernel: (usize, usize),
    /// Lower clamp applied with the max.
    pub floor: f32,
}

impl Eq for BlockMaxPool {}

impl Op for BlockMaxPool {
    fn name(&self) -> StaticName {
        "BlockMaxPool".into()
    }

    fn info(&self) -> TractResult<Vec<String>> {
        Ok(vec![format!("kernel = stride {:?}, floor {}", self.kernel, self.floor)])
    }

    op_as_typed_op!();
}

impl EvalOp for BlockMaxPool {
    op_out_of_plan!();

    fn eval(&self, _ctx: &EvalContext, inputs: TVec<TValue>) -> TractResult<TVec<TValue>> {
        let input = args_1!(inputs);
        let shape = input.shape();
        ensure!(shape.len() == 4, "BlockMaxPool wants NCHW input, got shape {shape:?}");
        let (n, c, h, w) = (shape[0], shape[1], shape[2], shape[3]);
        let values = input.try_as_plain_ram()?.as_slice::<f32>()?;
        let out = block_max_pool(values, h, w, self.kernel, self.floor)
            .with_context(|| format!("BlockMaxPool: {} values for shape {shape:?}", values.len()))?;
        let (oh, ow) = (h / self.kernel.0, w / self.kernel.1);
        Ok(tvec!(Tensor::from_shape(&[n, c, oh, ow], &out)?.into_tvalue()))
    }
}

impl TypedOp for BlockMaxPool {
    fn output_facts(&self, inputs: &[&TypedFact]) -> TractResult<TVec<TypedFact>> {
        let fact = inputs[0];
        ensure!(fact.datum_type == f32::datum_type() && fact.rank() == 4, "BlockMaxPool takes NCHW f32");
        let dims = fact.shape.dims();
        let h = dims[2].to_usize()? / self.kernel.0;
        let w = dims[3].to_usize()? / self.kernel.1;
        Ok(tvec!(f32::fact([dims[0].clone(), dims[1].clone(), h.to_dim(), w.to_dim()])))
    }

    as_op!();
}

/// The pool itself over planes of `h × w` values laid end to end: output `⌊h/kh⌋ × ⌊w/kw⌋` per
/// plane. Trailing rows and columns that do not fill a block are dropped, as ONNX's floor mode
/// does. `None` when `input` is not a whole number of planes or a kernel side is 0.
pub fn block_max_pool(input: &[f32], h: usize, w: usize, kernel: (usize, usize), floor: f32) -> Option<Vec<f32>> {
    let (kh, kw) = kernel;
    if kh == 0 || kw == 0 {
        return None;
    }
    let plane_len = h * w;
    if plane_len == 0 {
        return input.is_empty().then(Vec::new);
    }
    if !input.len().is_multiple_of(plane_len) {
        return None;
    }
    let (oh, ow) = (h / kh, w / kw);
    let used = ow * kw;
    let mut out = Vec::with_capacity(input.len() / plane_len * oh * ow);
    let mut rows = vec![0f32; used];
    for plane in input.chunks_exact(plane_len) {
        for i in 0..oh {
            // Vertical max of the block's rows (contiguous, vectorised), starting from the floor
            // so that a NaN in the first row cannot shadow the rows below it…
            let first = &plane[i * kh * w..][..used];
            for (a, &b) in rows.iter_mut().zip(first) {
                *a = if b > floor { b } else { floor };
            }
            for r in 1..kh {
                let next = &plane[(i * kh + r) * w..][..used];
                for (a, &b) in rows.iter_mut().zip(next) {
                    *a = if b > *a { b } else { *a };
                }
            }
            // …then the max within each block; fixed block widths let the compiler unroll and
            // vectorise it.
            match kw {
                2 => out.extend(rows.as_chunks::<2>().0.iter().map(|b| block_max(b, floor))),
                4 => out.extend(rows.as_chunks::<4>().0.iter().map(|b| block_max(b, floor))),
                _ => out.extend(rows.chunks_exact(kw).map(|b| block_max(b, floor))),
            }
        }
    }
    Some(out)
}

#[inline(always)]
fn block_max(block: &[f32], floor: f32) -> f32 {
    block.iter().fold(floor, |m, &v| if v > m { v } else { m })
}

/// What [`fuse_relu_max_pools`] changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Rewrite {
    /// tract max-pools replaced by [`BlockMaxPool`].
    pub pools: usize,
    /// ReLUs folded into those pools (a ReLU that feeds anything else stays).
    pub relus_folded: usize,
}

/// Replace every MaxPool of the encoder's pattern with [`BlockMaxPool`], folding in the ReLU
/// that feeds it when nothing else reads that ReLU.
pub fn fuse_relu_max_pools(model: &mut TypedModel) -> TractResult<Rewrite> {
    let mut done = Rewrite::default();
    // Patches only append nodes (replaced ones become unreachable), so these ids stay valid.
    for id in model.eval_order()? {
        let node = model.node(id);
        let Some(pool) = node.op_as::<MaxPool>() else { continue };
        let Some(kernel) = block_kernel(model, node, pool)? else { continue };
        let mut source = node.inputs[0];
        let mut floor = f32::NEG_INFINITY;
        if let Some(threshold) = relu_threshold(model, source)? {
            floor = threshold;
            source = model.node(source.node).inputs[0];
            done.relus_folded += 1;
        }
        let mut patch = TypedModelPatch::default();
        let wire = patch.tap_model(model, source)?;
        let out = patch.wire_node(&node.name, BlockMaxPool { kernel, floor }, &[wire])?[0];
        patch.shunt_outside(model, id.into(), out)?;
        patch.apply(model)?;
        done.pools += 1;
    }
    if done.pools > 0 {
        *model = std::mem::take(model).into_compact()?;
    }
    Ok(done)
}

/// The kernel of a pool this module handles: 2-D NCHW f32, kernel = stride, no padding, no
/// dilation, no index output, concrete spatial size.
fn block_kernel(model: &TypedModel, node: &TypedNode, pool: &MaxPool) -> TractResult<Option<(usize, usize)>> {
    let spec = &pool.pool_spec;
    let fact = model.outlet_fact(node.inputs[0])?;
    let kernel = spec.kernel_shape.as_slice();
    let fits = pool.with_index_outputs.is_none()
        && spec.data_format == DataFormat::NCHW
        && kernel.len() == 2
        && kernel.iter().all(|&k| k > 0)
        && spec.strides.as_deref() == Some(kernel)
        && spec.dilations.as_ref().is_none_or(|d| d.iter().all(|&x| x == 1))
        && matches!(spec.padding, PaddingSpec::Valid)
        && fact.datum_type == f32::datum_type()
        && fact.rank() == 4
        && fact.shape.dims()[2..].iter().all(|d| d.to_usize().is_ok());
    Ok(fits.then(|| (kernel[0], kernel[1])))
}

/// `Some(c)` when `outlet` is max(x, c) for a scalar constant c and feeds nothing else.
fn relu_threshold(model: &TypedModel, outlet: OutletId) -> TractResult<Option<f32>> {
    let node = model.node(outlet.node);
    let Some(bin) = node.op_as::<TypedBinOp>() else { return Ok(None) };
    if !bin.0.is::<Max>() || node.outputs[0].successors.len() != 1 || model.output_outlets()?.contains(&outlet) {
        return Ok(None);
    }
    let [a, b] = node.inputs.as_slice() else { return Ok(None) };
    let (fa, fb) = (model.outlet_fact(*a)?, model.outlet_fact(*b)?);
    // Only the form max(x, constant) with x first, so the rewired input is x.
    let Some(konst) = fb.konst.as_ref().filter(|_| fa.konst.is_none()) else { return Ok(None) };
    if konst.len() != 1 || konst.datum_type() != f32::datum_type() || fa.shape != node.outputs[0].fact.shape {
        return Ok(None);
    }
    let threshold = konst.cast_to_scalar::<f32>()?;
    Ok((!threshold.is_nan()).then_some(threshold))
}
