//! A direct convolution for the encoder's conv blocks, with the ReLU and block max-pool that
//! follow each conv fused in: the encoder's kernel in the browser (the portable 4-lane loops
//! here) and natively (the AVX2 / AVX-512 kernel of `conv_fma`, where the CPU has it).
//!
//! Why: tract lowers a conv to im2col + its 8×8 GEMM tile. In wasm that tile needs 16
//! accumulators, more than x86's 16 vector registers hold beside its operands, and 85 % of the
//! paper encoder's time went to it; the first block (one input channel, a GEMM only 9 deep)
//! mostly stored a 12.6 MB conv output that the pool then read back. Here a vector holds 4
//! output channels at one column, and a tile is 8 columns of one conv row (8 accumulators): a
//! tap's weights are one load, each input value one broadcast shared by the taps that read it,
//! the input comes straight from zero-padded planes (no im2col), pool blocks inside a tile fold
//! in registers over the block's rows, and only the pooled output is written. Built with relaxed
//! SIMD, every multiply-add is one `f32x4.relaxed_madd`.
//!
//! The pooled value is max(floor, max over the block of (bias + Σ w·x)): the same as ReLU with
//! threshold `floor` and then the pool of [`crate::pool::BlockMaxPool`] (a NaN never wins).
//! [`fuse_conv_relu_pools`] rewrites a model in place after [`crate::pool::fuse_relu_max_pools`];
//! any conv that does not fit is left to tract. Which convs the encoder fuses is
//! [`FUSED_INPUT_CHANNELS`], by build.

use std::sync::Arc;

use tract_onnx::prelude::*;
use tract_onnx::tract_core::internal::*;
use tract_onnx::tract_core::ops::cnn::conv::KernelFormat;
use tract_onnx::tract_core::ops::cnn::{Conv, PaddingSpec};
use tract_onnx::tract_core::ops::nn::DataFormat;

use wide::f32x4;

use crate::pool::BlockMaxPool;

/// The convs the encoder fuses in wasm, by their input channels: all of them, in both builds.
/// Measured in headless chromium (`node tests/browser/bench.mjs`, paper encoder), this tile beats
/// tract's im2col + GEMM with relaxed SIMD (fused multiply-add) and with plain SIMD128 (a
/// multiply and an add per step) alike; see `docs/performance.md`.
///
/// Natively (`None` here) the encoder fuses exactly the convs that the CPU's 256- or 512-bit FMA
/// kernel of `conv_fma` runs (see [`ConvReluPool::uses_fma_kernel`]); on a CPU without AVX2 +
/// FMA, none: there tract's own kernels beat these 4-lane loops.
pub const FUSED_INPUT_CHANNELS: Option<usize> = if cfg!(target_arch = "wasm32") { Some(usize::MAX) } else { None };

/// Output channels per tile: one 4-lane vector, so a tap's weights for the tile are one load.
const MR: usize = 4;
/// Conv columns per tile: 8 accumulators, which with a step's 3 weight vectors and the
/// broadcast in use would fit the 15 vector registers that V8 allocates on x86-64; 12 columns
/// spill there (the paper encoder 2.6× slower in node's V8 14.6).
///
/// Even 8 spill some. In the code node 20's V8 compiles from this loop, one step (input
/// channel, kernel row) has all its loads first, so its 3 weight vectors and 10 broadcasts are
/// live beside the accumulators, and 4 accumulators are stored and reloaded every step. In
/// chromium 156 on a Zen 5 EPYC (paper encoder) every other step measured was slower: two input
/// channels per step (twice the loads) 1.22×; the broadcasts by shuffle from 3 vector loads
/// (fewer loads, 10 shuffles beside the 24 multiply-adds, 3 accumulators still spilled) 1.43×.
/// The input copied channels last, or in blocks of 4 channels, with one channel per step, ran
/// level with these planes: the layout does not limit this kernel, V8's registers do.
const NR: usize = 8;

/// The geometry of a conv (stride 1, no dilation, one group) followed by a block max-pool.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConvPoolShape {
    /// Input channels.
    pub input_channels: usize,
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

/// Conv (Cin → C channels) + bias, then max(floor, ·) and block max-pool, in one op.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvReluPool {
    /// The geometry.
    pub shape: ConvPoolShape,
    /// One bias per output channel.
    pub bias: Arc<[f32]>,
    /// Lower clamp (the ReLU threshold; `f32::NEG_INFINITY` for none).
    pub floor: f32,
    /// The weights per tile of MR output channels: `[C/MR][Cin][kh][kw][MR]`, zero-filled past C.
    packed: Arc<[f32]>,
    /// The same weights packed for this CPU's FMA kernel, where it has one that fits.
    #[cfg(target_arch = "x86_64")]
    fma: Option<Arc<crate::conv_fma::FmaConv>>,
}

impl Eq for ConvReluPool {}

impl ConvReluPool {
    /// The op for OIHW `weights` (`[C, Cin, kh, kw]`) and one bias per output channel; `None`
    /// when the sizes do not add up or the geometry is empty.
    pub fn new(shape: ConvPoolShape, weights: &[f32], bias: &[f32], floor: f32) -> Option<Self> {
        let (kh, kw) = shape.kernel;
        let (oh, ow) = shape.output()?;
        let per_channel = shape.input_channels.checked_mul(kh)?.checked_mul(kw)?;
        if bias.is_empty() || per_channel == 0 || oh == 0 || ow == 0 || weights.len() != bias.len() * per_channel {
            return None;
        }
        let packed = pack_channel_blocks(weights, per_channel, MR);
        Some(ConvReluPool {
            shape,
            bias: bias.into(),
            floor,
            packed: packed.into(),
            #[cfg(target_arch = "x86_64")]
            fma: crate::conv_fma::FmaConv::new(&shape, weights, bias).map(Arc::new),
        })
    }

    /// Whether this op runs on the CPU's AVX2 / AVX-512 FMA kernel (else the portable one).
    pub fn uses_fma_kernel(&self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            self.fma.is_some()
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    }

    /// This op on the portable 4-lane kernel alone, whatever the CPU: for tests that compare
    /// the two kernels.
    pub fn portable(self) -> Self {
        #[cfg(target_arch = "x86_64")]
        let portable = ConvReluPool { fma: None, ..self };
        #[cfg(not(target_arch = "x86_64"))]
        let portable = self;
        portable
    }

    /// Run on `n` samples laid end to end (`Cin·h·w` values each): `C·oh·ow` values per sample,
    /// channel-major. `None` when `input` is not a whole number of samples.
    pub fn run(&self, input: &[f32]) -> Option<Vec<f32>> {
        let s = &self.shape;
        let sample_len = s.input_channels.checked_mul(s.input.0)?.checked_mul(s.input.1)?;
        let (oh, ow) = s.output()?;
        if sample_len == 0 || !input.len().is_multiple_of(sample_len) {
            return None;
        }
        let mut out = vec![0f32; input.len() / sample_len * self.bias.len() * oh * ow];
        self.run_into(input, &mut out)?;
        Some(out)
    }

    /// [`Self::run`] into `out`, which must hold exactly `C·oh·ow` values per sample (the op
    /// writes straight into its output tensor). `None` when the sizes do not fit.
    pub fn run_into(&self, input: &[f32], out: &mut [f32]) -> Option<()> {
        let s = &self.shape;
        let (cin, (h, w), (kh, kw), (ph, pw)) = (s.input_channels, s.input, s.kernel, s.pool);
        let (oh, ow) = s.output()?;
        let channels = self.bias.len();
        let sample_len = cin.checked_mul(h)?.checked_mul(w)?;
        if sample_len == 0 || !input.len().is_multiple_of(sample_len) {
            return None;
        }
        let [top, left, ..] = s.padding;
        // Columns the pool uses, rounded up to whole tiles; the padded copy is wide enough for
        // every tile's loads (the extra columns are zeros and their results are never read), and
        // only as tall as the pooled rows need.
        let tiles = (ow * pw).div_ceil(NR);
        let padded_width = (tiles * NR + kw - 1).max(w + left);
        let padded_height = oh * ph + kh - 1;
        let padded_plane = padded_height * padded_width;
        let per_block = cin * kh * kw * MR;
        if out.len() != input.len() / sample_len * channels * oh * ow {
            return None;
        }
        #[cfg(target_arch = "x86_64")]
        if let Some(fma) = &self.fma {
            let done = input
                .chunks_exact(sample_len)
                .zip(out.chunks_exact_mut(channels * oh * ow))
                .all(|(sample, out)| fma.run(s, channels, self.floor, sample, out));
            if done {
                return Some(());
            }
        }
        let mut padded = vec![0f32; cin * padded_plane];
        // Pool widths that divide a tile fold in registers; others keep a conv row's running
        // maximum here, one vector of MR channels per column.
        let mut row_max = if NR.is_multiple_of(pw) { Vec::new() } else { vec![f32x4::ZERO; tiles * NR] };
        let floor = f32x4::splat(self.floor);
        for (sample, out) in input.chunks_exact(sample_len).zip(out.chunks_exact_mut(channels * oh * ow)) {
            for (plane, padded) in sample.chunks_exact(h * w).zip(padded.chunks_exact_mut(padded_plane)) {
                for (y, row) in plane.chunks_exact(w).enumerate().take(padded_height.saturating_sub(top)) {
                    padded[(top + y) * padded_width + left..][..w].copy_from_slice(row);
                }
            }
            for (block, weights) in self.packed.chunks_exact(per_block).enumerate() {
                let mut bias = [0f32; MR];
                for (j, b) in bias.iter_mut().enumerate() {
                    *b = self.bias.get(block * MR + j).copied().unwrap_or(0.0);
                }
                let bias = f32x4::new(bias);
                let lanes = MR.min(channels - block * MR);
                // Lane j of a pooled vector is channel block·MR + j.
                let mut store = |i: usize, col: usize, v: f32x4| {
                    for (j, &v) in v.to_array().iter().enumerate().take(lanes) {
                        out[((block * MR + j) * oh + i) * ow + col] = v;
                    }
                };
                let conv = |r: usize, t: usize| {
                    let origin = r * padded_width + t * NR;
                    // Fixed kernel sizes let the compiler unroll the taps.
                    match (kh, kw) {
                        (3, 3) => tile::<3, 3>(&padded, padded_plane, padded_width, origin, weights, bias),
                        _ => tile_any_width(&padded, padded_plane, padded_width, origin, weights, kh, kw, bias),
                    }
                };
                for i in 0..oh {
                    let rows = i * ph..(i + 1) * ph;
                    if row_max.is_empty() {
                        let per_tile = NR / pw;
                        for t in 0..tiles {
                            let mut best = [floor; NR];
                            for r in rows.clone() {
                                let acc = conv(r, t);
                                match pw {
                                    1 => fold::<1>(&mut best, &acc),
                                    2 => fold::<2>(&mut best, &acc),
                                    4 => fold::<4>(&mut best, &acc),
                                    _ => fold::<NR>(&mut best, &acc),
                                }
                            }
                            for (b, &v) in best.iter().enumerate().take(per_tile) {
                                let col = t * per_tile + b;
                                if col < ow {
                                    store(i, col, v);
                                }
                            }
                        }
                    } else {
                        for r in rows.clone() {
                            for t in 0..tiles {
                                let acc = conv(r, t);
                                for (slot, &a) in row_max[t * NR..][..NR].iter_mut().zip(&acc) {
                                    *slot = keep_max(if r == i * ph { floor } else { *slot }, a);
                                }
                            }
                        }
                        for (col, cells) in row_max.chunks_exact(pw).take(ow).enumerate() {
                            store(i, col, cells.iter().fold(floor, |m, &a| keep_max(m, a)));
                        }
                    }
                }
            }
        }
        Some(())
    }
}

/// OIHW `weights` (`per_channel` values per output channel) packed for tiles of `width` output
/// channels: `[C/width][Cin][kh][kw][width]`, zero-filled past C, so that one tap of a tile is
/// `width` consecutive values.
pub(crate) fn pack_channel_blocks(weights: &[f32], per_channel: usize, width: usize) -> Vec<f32> {
    let blocks = (weights.len() / per_channel).div_ceil(width);
    let mut packed = vec![0f32; blocks * per_channel * width];
    for (c, filter) in weights.chunks_exact(per_channel).enumerate() {
        let (block, lane) = (c / width, c % width);
        for (k, &v) in filter.iter().enumerate() {
            packed[(block * per_channel + k) * width + lane] = v;
        }
    }
    packed
}

impl Op for ConvReluPool {
    fn name(&self) -> StaticName {
        "ConvReluPool".into()
    }

    fn info(&self) -> TractResult<Vec<String>> {
        let s = &self.shape;
        // Which kernel runs, so a profile on another CPU says what it measured.
        let portable = || format!("portable kernel, tiles of {MR} channels × {NR} columns");
        #[cfg(target_arch = "x86_64")]
        let kernel = self.fma.as_ref().map_or_else(portable, |fma| fma.describe());
        #[cfg(not(target_arch = "x86_64"))]
        let kernel = portable();
        Ok(vec![format!(
            "{} → {} channels, kernel {:?}, padding {:?}, pool {:?}, floor {}; {kernel}",
            s.input_channels,
            self.bias.len(),
            s.kernel,
            s.padding,
            s.pool,
            self.floor
        )])
    }

    op_as_typed_op!();
}

impl EvalOp for ConvReluPool {
    op_out_of_plan!();

    fn eval(&self, _ctx: &EvalContext, inputs: TVec<TValue>) -> TractResult<TVec<TValue>> {
        let input = args_1!(inputs);
        let dims = input.shape();
        let s = &self.shape;
        ensure!(
            dims.len() == 4 && dims[1] == s.input_channels && (dims[2], dims[3]) == s.input,
            "ConvReluPool wants [N, {}, {}, {}], got {dims:?}",
            s.input_channels,
            s.input.0,
            s.input.1
        );
        let values = input.try_as_plain_ram()?.as_slice::<f32>()?;
        let (oh, ow) = s.output().context("ConvReluPool: empty geometry")?;
        let mut out = Tensor::zero::<f32>(&[dims[0], self.bias.len(), oh, ow])?;
        self.run_into(values, out.try_as_plain_ram_mut()?.as_slice_mut::<f32>()?)
            .with_context(|| format!("ConvReluPool: {} values for shape {dims:?}", values.len()))?;
        Ok(tvec!(out.into_tvalue()))
    }
}

impl TypedOp for ConvReluPool {
    fn output_facts(&self, inputs: &[&TypedFact]) -> TractResult<TVec<TypedFact>> {
        let fact = inputs[0];
        ensure!(fact.datum_type == f32::datum_type() && fact.rank() == 4, "ConvReluPool takes NCHW f32");
        let (oh, ow) = self.shape.output().context("ConvReluPool: empty geometry")?;
        Ok(tvec!(f32::fact([fact.shape.dims()[0].clone(), self.bias.len().to_dim(), oh.to_dim(), ow.to_dim()])))
    }

    as_op!();
}

#[inline(always)]
fn load(values: &[f32], at: usize) -> f32x4 {
    f32x4::new(values[at..at + 4].try_into().unwrap_or_default())
}

/// `a·b + c`: one fused multiply-add where the build has relaxed SIMD, else a multiply and an add.
#[inline(always)]
fn madd(a: f32x4, b: f32x4, c: f32x4) -> f32x4 {
    #[cfg(all(target_arch = "wasm32", target_feature = "relaxed-simd"))]
    {
        use core::arch::wasm32::{f32x4_relaxed_madd, v128};
        bytemuck::cast(f32x4_relaxed_madd(bytemuck::cast::<f32x4, v128>(a), bytemuck::cast(b), bytemuck::cast(c)))
    }
    #[cfg(not(all(target_arch = "wasm32", target_feature = "relaxed-simd")))]
    {
        a * b + c
    }
}

/// `best` keeps, in slot b, the running maximum of the accumulators of pool block b (`PW`
/// columns each); a NaN never wins.
#[inline(always)]
fn fold<const PW: usize>(best: &mut [f32x4; NR], acc: &[f32x4; NR]) {
    for (p, &a) in acc.iter().enumerate() {
        best[p / PW] = keep_max(best[p / PW], a);
    }
}

/// `a > best ? a : best` per lane: a NaN `a` never replaces `best` (as in the pool this fuses).
#[inline(always)]
fn keep_max(best: f32x4, a: f32x4) -> f32x4 {
    #[cfg(target_arch = "wasm32")]
    {
        // pmax(best, a) = best < a ? a : best: one instruction.
        use core::arch::wasm32::{f32x4_pmax, v128};
        bytemuck::cast(f32x4_pmax(bytemuck::cast::<f32x4, v128>(best), bytemuck::cast(a)))
    }
    #[cfg(not(target_arch = "wasm32"))]
    {
        a.simd_gt(best).select(a, best)
    }
}

/// One tile: MR output channels (one vector) at NR consecutive columns of conv row
/// `origin / padded_width`, bias included, for a `KH` × `KW` kernel. Per input channel and
/// kernel row, the row's KW weight vectors are loaded once, and each input value is broadcast
/// once and used by every tap that reads it: in input-column order only one broadcast is live.
/// Every index is a constant once unrolled, so the accumulators stay in registers.
#[inline(always)]
fn tile<const KH: usize, const KW: usize>(
    padded: &[f32],
    padded_plane: usize,
    padded_width: usize,
    origin: usize,
    weights: &[f32],
    bias: f32x4,
) -> [f32x4; NR] {
    let mut acc = [bias; NR];
    for (ci, filter) in weights.chunks_exact(KH * KW * MR).enumerate() {
        for (dy, taps) in filter.chunks_exact(KW * MR).enumerate() {
            let row = &padded[ci * padded_plane + origin + dy * padded_width..][..NR + KW - 1];
            for (q, &x) in row.iter().enumerate() {
                let x = f32x4::splat(x);
                for dx in 0..KW {
                    // Tap dx of column p = q − dx reads input column q.
                    if let Some(p) = q.checked_sub(dx).filter(|&p| p < NR) {
                        acc[p] = madd(load(taps, dx * MR), x, acc[p]);
                    }
                }
            }
        }
    }
    acc
}

/// [`tile`] for any kernel width: the taps in a loop, each over the tile's columns (unrolled).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn tile_any_width(
    padded: &[f32],
    padded_plane: usize,
    padded_width: usize,
    origin: usize,
    weights: &[f32],
    kh: usize,
    kw: usize,
    bias: f32x4,
) -> [f32x4; NR] {
    let mut acc = [bias; NR];
    for (ci, filter) in weights.chunks_exact(kh * kw * MR).enumerate() {
        for (dy, taps) in filter.chunks_exact(kw * MR).enumerate() {
            let row = &padded[ci * padded_plane + origin + dy * padded_width..][..NR + kw - 1];
            for (dx, tap) in taps.chunks_exact(MR).enumerate() {
                let weight = load(tap, 0);
                let inputs = &row[dx..][..NR];
                for (acc, &x) in acc.iter_mut().zip(inputs) {
                    *acc = madd(weight, f32x4::splat(x), *acc);
                }
            }
        }
    }
    acc
}

/// Fold every Conv with at most `max_input_channels` input channels that only feeds a
/// [`BlockMaxPool`] into a [`ConvReluPool`]; returns how many were. Run after
/// [`crate::pool::fuse_relu_max_pools`].
pub fn fuse_conv_relu_pools(model: &mut TypedModel, max_input_channels: usize) -> TractResult<usize> {
    fuse_where(model, |op| op.shape.input_channels <= max_input_channels)
}

/// The rewrite the encoder makes on this build and CPU: in wasm the convs of
/// [`FUSED_INPUT_CHANNELS`]; natively those the CPU's FMA kernel runs.
pub fn fuse_for_this_cpu(model: &mut TypedModel) -> TractResult<usize> {
    match FUSED_INPUT_CHANNELS {
        Some(max) => fuse_conv_relu_pools(model, max),
        None => fuse_where(model, ConvReluPool::uses_fma_kernel),
    }
}

fn fuse_where(model: &mut TypedModel, wanted: impl Fn(&ConvReluPool) -> bool) -> TractResult<usize> {
    let mut done = 0;
    // Patches only append nodes (replaced ones become unreachable), so these ids stay valid.
    for id in model.eval_order()? {
        let node = model.node(id);
        let Some(pool) = node.op_as::<BlockMaxPool>() else { continue };
        let source = node.inputs[0];
        let Some(fused) = fusable(model, source, pool)? else { continue };
        if !wanted(&fused) {
            continue;
        }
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

/// The fused op for `pool` over the conv at `outlet`, when that conv is f32 NCHW, one group,
/// stride and dilation 1, explicit or no padding, constant OIHW weights (or OHWI with one input
/// channel: the same layout then) and bias, a concrete input, and feeds nothing but the pool.
fn fusable(model: &TypedModel, outlet: OutletId, pool: &BlockMaxPool) -> TractResult<Option<ConvReluPool>> {
    let node = model.node(outlet.node);
    let Some(conv) = node.op_as::<Conv>() else { return Ok(None) };
    let spec = &conv.pool_spec;
    let ones = |v: &Option<TVec<usize>>| v.as_ref().is_none_or(|v| v.iter().all(|&x| x == 1));
    let layout =
        conv.kernel_fmt == KernelFormat::OIHW || (conv.kernel_fmt == KernelFormat::OHWI && spec.input_channels == 1);
    let plain = conv.group == 1
        && conv.q_params.is_none()
        && layout
        && spec.data_format == DataFormat::NCHW
        && spec.kernel_shape.len() == 2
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
    let (Ok(cin), Ok(h), Ok(w)) = (dims[1].to_usize(), dims[2].to_usize(), dims[3].to_usize()) else { return Ok(None) };
    if cin != spec.input_channels {
        return Ok(None);
    }
    let (kh, kw) = (spec.kernel_shape[0], spec.kernel_shape[1]);
    let channels = spec.output_channels;
    let (weights, bias) = (model.outlet_fact(node.inputs[1])?, model.outlet_fact(node.inputs[2])?);
    let (Some(weights), Some(bias)) = (weights.konst.as_ref(), bias.konst.as_ref()) else { return Ok(None) };
    if weights.datum_type() != f32::datum_type() || weights.len() != channels * cin * kh * kw {
        return Ok(None);
    }
    let bias: Vec<f32> = match (bias.datum_type() == f32::datum_type(), bias.len()) {
        (true, 1) => vec![bias.cast_to_scalar::<f32>()?; channels],
        (true, n) if n == channels => bias.try_as_plain_ram()?.as_slice::<f32>()?.to_vec(),
        _ => return Ok(None),
    };
    let shape = ConvPoolShape { input_channels: cin, input: (h, w), kernel: (kh, kw), padding, pool: pool.kernel };
    Ok(ConvReluPool::new(shape, weights.try_as_plain_ram()?.as_slice::<f32>()?, &bias, pool.floor))
}
