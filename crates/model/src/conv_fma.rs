//! The conv + ReLU + block max-pool kernel for CPUs with 256- or 512-bit fused multiply-add
//! (x86-64 with AVX2 + FMA, or AVX-512), picked at run time: the same op as
//! [`crate::conv_pool::ConvReluPool`], which runs it where the CPU has those units.
//!
//! Why its own kernel: tract lowers a conv to im2col + a GEMM and then pools the stored conv
//! output; on the default encoder that is 40 % more time than onnxruntime's direct convolution
//! natively. Here the input is read straight from zero-padded planes (no im2col), each vector
//! holds the same position for 8 (or 16) output channels, and only the pooled output is
//! written. The vector code is written once over [`pulp::Simd`]; `pulp` detects the instruction
//! set and compiles the loop for each.
//!
//! Two tile kinds ([`Tile`]), each `NV` vectors of output channels by some columns of a conv
//! row, each multiply-add taking a weight vector and a broadcast input value:
//!
//! - **Columns**, for layers with more than 8 inputs: 12 accumulators with AVX2 (12, 16 or 24
//!   with AVX-512, whichever fits the row best) in a flat loop over the taps, as a GEMM kernel
//!   runs. 12, not 8, because on Zen 2 an FMA takes 5 cycles and two issue per cycle, so 8
//!   chains leave a fifth of the units idle (the paper encoder's blocks 2–4 went 20.0 → 18.6 ms
//!   there). Each row's maxima go to a row buffer in L1, pooled across after: any pool width.
//!   Up to 16 inputs the tile reads channel planes; past that it reads the input copied
//!   channels last (each column's channels side by side). A tile's input is then 3 runs of
//!   `(cols + 2)·cin` values, where over channel planes it is `3·cin` short pieces, one per
//!   plane and row, scattered over the whole input; the paper encoder's 64 → 128 block went
//!   10.9 → 9.4 ms, copy into the new layout included.
//! - **Blocks**, for the first layer (few inputs, so few taps per tile): whole pool blocks along
//!   a row, their rows folded in registers (8 accumulators, 16 with AVX-512), no row buffer.
//!
//! In wasm the same loop through `pulp`'s relaxed-SIMD build ran the paper encoder at 1.07× of
//! onnxruntime-web's time in chromium against 0.81× for the portable kernel of `conv_pool`,
//! which stays the browser's kernel.

use pulp::{Arch, Simd, WithSimd};

use crate::conv_pool::ConvPoolShape;

/// The instruction sets this kernel runs on; `None` where only the portable kernel does.
pub(crate) fn lanes() -> Option<usize> {
    #[allow(unreachable_patterns)]
    match Arch::new() {
        Arch::V3(_) => Some(8),
        Arch::V4(_) => Some(16),
        _ => None,
    }
}

/// One tile shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Tile {
    /// `nv` channel vectors × `pb` whole pool blocks of `pw` columns, each block's rows folded
    /// in registers: for few input channels, where a tile's taps are few and staging every
    /// conv row would cost as much as they do.
    Blocks { nv: usize, pb: usize, pw: usize },
    /// `nv` channel vectors × `cols` conv columns of one row, whatever the pool: each row's
    /// maxima are staged in L1 and pooled across after. Over channel planes, or over the input
    /// stored `channels_last` with the taps by kernel row (each kernel row then reads one run
    /// of memory per column).
    Columns { nv: usize, cols: usize, channels_last: bool },
}

impl Tile {
    fn nv(self) -> usize {
        match self {
            Tile::Blocks { nv, .. } | Tile::Columns { nv, .. } => nv,
        }
    }
}

/// Input channels up to which a layer takes [`Tile::Blocks`] (the first layer has one). On a
/// Zen 2 EPYC: the paper encoder's first block (1 input) 1.07 ms that way against 1.9 ms on 12
/// columns, a block of 8 inputs 0.035 against 0.044 ms, but with 16 inputs the columns win (the
/// default encoder's second block 0.247 → 0.232 ms).
const FEW_INPUTS: usize = 8;

/// Input channels up to which a layer reads channel planes, past which channels-last cells
/// (`Tile::Columns { channels_last: true, .. }`). On a Zen 2 EPYC, 16 → 32 channels at 16 × 128: 0.229 ms on planes,
/// 0.238 on cells; 32 → 64 at 8 × 32: 0.120 against 0.117; 64 → 128 at 32 × 192: 10.9
/// against 9.4.
const PLANAR_INPUTS: usize = 16;

/// The tile for `cin → channels` at `lanes` f32 per vector, pool width `pw`, and `width` conv
/// columns per row to compute (the pooled width × `pw`).
///
/// A multiply-add waits on its accumulator's previous one, so a tile runs at peak only with at
/// least (FMA latency × FMA units) accumulators: 8 on CPUs with a 4-cycle FMA (Zen 3–5, Intel
/// since Skylake), 10 on Zen 2 (5 cycles). In AVX2's 16 registers, 12 (2 channel vectors × 6
/// columns) leave room for the weights and the broadcast input. AVX-512 CPUs have 32 registers
/// and a 4-cycle FMA, so there a tile holds 12, 16 or 24 accumulators, whichever computes the
/// fewest columns past the row's end (ties to the larger): on a Zen 5 EPYC the paper encoder's
/// last block (12 columns) took 1.26 ms in tiles of 12 columns against 1.67 in tiles of 8, 4 of
/// them wasted; where both fit a row exactly they ran level. A [`Tile::Blocks`] holds 8 (16),
/// since the block maxima need registers beside them.
fn tile_for(lanes: usize, cin: usize, channels: usize, pw: usize, width: usize) -> Tile {
    let nv = if channels > lanes { 2 } else { 1 };
    let blocks = match (lanes, nv, pw) {
        (8 | 16, _, 1 | 2 | 4) => Some(lanes / (nv * pw)),
        _ => None,
    };
    let accumulators: &[usize] = if lanes == 16 { &[24, 16, 12] } else { &[12] };
    let computed = |cols: usize| width.div_ceil(cols) * cols;
    // Largest first: on a tie `min_by_key` keeps the first.
    let cols = accumulators.iter().map(|a| a / nv).min_by_key(|&cols| computed(cols)).unwrap_or(12 / nv);
    match blocks {
        Some(pb) if cin <= FEW_INPUTS => Tile::Blocks { nv, pb, pw },
        _ => Tile::Columns { nv, cols, channels_last: cin > PLANAR_INPUTS },
    }
}

/// The conv weights packed for one instruction set, and how to run them.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct FmaConv {
    lanes: usize,
    tile: Tile,
    /// `[C / (nv·lanes)][Cin][3][3][nv·lanes]`, zero-filled past C; `[..][3][3][Cin][..]` for
    /// channels-last column tiles, whose taps run by kernel row, each row's over all inputs.
    packed: Vec<f32>,
    /// One per output channel, zero-filled like the weights.
    bias: Vec<f32>,
}

impl FmaConv {
    /// The packed kernel for OIHW `weights`, where this CPU and `shape` allow it: 3 × 3
    /// kernels, any pool.
    pub(crate) fn new(shape: &ConvPoolShape, weights: &[f32], bias: &[f32]) -> Option<Self> {
        let lanes = lanes()?;
        if shape.kernel != (3, 3) {
            return None;
        }
        let (_, ow) = shape.output()?;
        let tile = tile_for(lanes, shape.input_channels, bias.len(), shape.pool.1, ow * shape.pool.1);
        Some(Self::with_tile(lanes, tile, shape, weights, bias))
    }

    /// What runs, for profiles: the instruction set and the tile.
    pub(crate) fn describe(&self) -> String {
        let set = if self.lanes == 16 { "AVX-512" } else { "AVX2 + FMA" };
        let channels = self.tile.nv() * self.lanes;
        match self.tile {
            Tile::Blocks { pb, pw, .. } => {
                format!("{set} kernel, tiles of {channels} channels × {pb} pool blocks of {pw}")
            }
            Tile::Columns { cols, channels_last, .. } => {
                let layout = if channels_last { ", channels last" } else { "" };
                format!("{set} kernel, tiles of {channels} channels × {cols} columns{layout}")
            }
        }
    }

    /// Packed for `lanes` f32 per vector and a given tile (the weights must fit `shape`).
    fn with_tile(lanes: usize, tile: Tile, shape: &ConvPoolShape, weights: &[f32], bias: &[f32]) -> Self {
        let per_channel = shape.input_channels * 9;
        let width = tile.nv() * lanes;
        let blocks = bias.len().div_ceil(width);
        let packed = if let Tile::Columns { channels_last: true, .. } = tile {
            let cin = shape.input_channels;
            let by_position: Vec<f32> = weights
                .chunks_exact(per_channel)
                .flat_map(|filter| (0..9).flat_map(move |k| (0..cin).map(move |ci| filter[ci * 9 + k])))
                .collect();
            crate::conv_pool::pack_channel_blocks(&by_position, per_channel, width)
        } else {
            crate::conv_pool::pack_channel_blocks(weights, per_channel, width)
        };
        let mut padded_bias = bias.to_vec();
        padded_bias.resize(blocks * width, 0.0);
        FmaConv { lanes, tile, packed, bias: padded_bias }
    }

    /// Conv + bias + max(floor, ·) + pool of one sample (`Cin·h·w` values) into `out`
    /// (`C·oh·ow`, channel-major). `false` when the CPU no longer offers the instruction set the
    /// weights were packed for (never on one machine).
    pub(crate) fn run(
        &self,
        shape: &ConvPoolShape,
        channels: usize,
        floor: f32,
        input: &[f32],
        out: &mut [f32],
    ) -> bool {
        let job = Job { conv: self, shape, channels, floor, input, out };
        #[allow(unreachable_patterns)]
        match (Arch::new(), self.lanes) {
            (Arch::V3(simd), 8) => Simd::vectorize(simd, job),
            (Arch::V4(simd), 16) => Simd::vectorize(simd, job),
            _ => return false,
        }
        true
    }
}

struct Job<'a> {
    conv: &'a FmaConv,
    shape: &'a ConvPoolShape,
    channels: usize,
    floor: f32,
    input: &'a [f32],
    out: &'a mut [f32],
}

/// The zero-padded input a tile reads, as channel planes or channels last; the strides say
/// which.
struct Planes {
    padded: Vec<f32>,
    cin: usize,
    /// Values from one input channel to the next.
    plane: usize,
    /// Values from one padded row to the next.
    row: usize,
    /// Values from one padded column to the next.
    column: usize,
}

impl Planes {
    /// The input zero-padded to `width` columns, as tall as `conv_rows` conv rows need: as
    /// channel planes, or stored channels last, `(y, x, ci)`.
    fn new(shape: &ConvPoolShape, input: &[f32], width: usize, conv_rows: usize, channels_last: bool) -> Self {
        let (cin, (h, w)) = (shape.input_channels, shape.input);
        let [top, left, ..] = shape.padding;
        let width = width.max(w + left);
        let height = conv_rows + 2;
        let plane = height * width;
        let mut padded = vec![0f32; cin * plane];
        let rows = h.min(height.saturating_sub(top));
        if !channels_last {
            for (src, dst) in input.chunks_exact(h * w).zip(padded.chunks_exact_mut(plane)) {
                for (y, row) in src.chunks_exact(w).enumerate().take(rows) {
                    dst[(top + y) * width + left..][..w].copy_from_slice(row);
                }
            }
            return Planes { padded, cin, plane, row: width, column: 1 };
        }
        // In blocks of 8 columns, so the cells written (8·cin values) stay in L1 while each
        // channel's 8 values go in.
        for y in 0..rows {
            let cells = &mut padded[((top + y) * width + left) * cin..][..w * cin];
            for (x0, block) in cells.chunks_mut(8 * cin).enumerate() {
                for (ci, src) in input.chunks_exact(h * w).enumerate() {
                    for (cell, &v) in block.chunks_exact_mut(cin).zip(&src[y * w + x0 * 8..(y + 1) * w]) {
                        cell[ci] = v;
                    }
                }
            }
        }
        Planes { padded, cin, plane: 1, row: width * cin, column: cin }
    }

    /// Each tap's offset from a tile's origin, in the packed weights' order (Cin, dy, dx).
    fn steps(&self) -> Vec<usize> {
        let (plane, row, column) = (self.plane, self.row, self.column);
        (0..self.cin)
            .flat_map(|ci| (0..3).flat_map(move |dy| (0..3).map(move |dx| ci * plane + dy * row + dx * column)))
            .collect()
    }
}

impl WithSimd for Job<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) {
        match self.conv.tile {
            Tile::Blocks { nv: 2, pb: 1, pw: 4 } => self.blocks::<S, 2, 1, 4>(simd),
            Tile::Blocks { nv: 2, pb: 2, pw: 2 } => self.blocks::<S, 2, 2, 2>(simd),
            Tile::Blocks { nv: 2, pb: 4, pw: 1 } => self.blocks::<S, 2, 4, 1>(simd),
            Tile::Blocks { nv: 1, pb: 2, pw: 4 } => self.blocks::<S, 1, 2, 4>(simd),
            Tile::Blocks { nv: 1, pb: 4, pw: 2 } => self.blocks::<S, 1, 4, 2>(simd),
            Tile::Blocks { nv: 1, pb: 8, pw: 1 } => self.blocks::<S, 1, 8, 1>(simd),
            Tile::Blocks { nv: 2, pb: 2, pw: 4 } => self.blocks::<S, 2, 2, 4>(simd),
            Tile::Blocks { nv: 2, pb: 4, pw: 2 } => self.blocks::<S, 2, 4, 2>(simd),
            Tile::Blocks { nv: 2, pb: 8, pw: 1 } => self.blocks::<S, 2, 8, 1>(simd),
            Tile::Blocks { nv: 1, pb: 4, pw: 4 } => self.blocks::<S, 1, 4, 4>(simd),
            Tile::Blocks { nv: 1, pb: 8, pw: 2 } => self.blocks::<S, 1, 8, 2>(simd),
            Tile::Blocks { nv: 1, pb: 16, pw: 1 } => self.blocks::<S, 1, 16, 1>(simd),
            Tile::Columns { nv: 2, cols: 6, channels_last } => self.columns::<S, 2, 6>(simd, channels_last),
            Tile::Columns { nv: 1, cols: 12, channels_last } => self.columns::<S, 1, 12>(simd, channels_last),
            Tile::Columns { nv: 2, cols: 8, channels_last } => self.columns::<S, 2, 8>(simd, channels_last),
            Tile::Columns { nv: 1, cols: 16, channels_last } => self.columns::<S, 1, 16>(simd, channels_last),
            Tile::Columns { nv: 2, cols: 12, channels_last } => self.columns::<S, 2, 12>(simd, channels_last),
            Tile::Columns { nv: 1, cols: 24, channels_last } => self.columns::<S, 1, 24>(simd, channels_last),
            // tile_for returns only the shapes above.
            _ => debug_assert!(false, "a tile shape without a kernel"),
        }
    }
}

impl Job<'_> {
    /// For each channel block of `NV` vectors and each pooled row `i`: `fill(weights, bias, i,
    /// stage)` puts the row into `stage` (`cells` cells of `NV` vectors, channel-minor as the
    /// vectors hold them), which is then written to the block's channel planes. A row (a few
    /// KiB) stays in L1 for the transposing copy.
    #[inline(always)]
    fn each_pooled_row<S: Simd, const NV: usize>(
        mut self,
        cells: usize,
        mut fill: impl FnMut(&[S::f32s], [S::f32s; NV], usize, &mut [S::f32s]),
    ) {
        let Some((oh, ow)) = self.shape.output() else { return };
        let conv = self.conv;
        let block_width = NV * S::F32_LANES;
        let (weights, _) = S::as_simd_f32s(&conv.packed);
        let (biases, _) = S::as_simd_f32s(&conv.bias);
        let per_block = self.shape.input_channels * 9 * NV;
        let mut stage = vec![0f32; cells * block_width];
        for (block, (weights, bias)) in weights.chunks_exact(per_block).zip(biases.chunks_exact(NV)).enumerate() {
            let bias: [S::f32s; NV] = core::array::from_fn(|v| bias[v]);
            for i in 0..oh {
                fill(weights, bias, i, S::as_mut_simd_f32s(&mut stage).0);
                self.write_row(block * block_width, block_width, i, (oh, ow), &stage);
            }
        }
    }

    /// [`Tile::Blocks`]: a tile's pool blocks over all their rows, folded in registers.
    #[inline(always)]
    fn blocks<S: Simd, const NV: usize, const PB: usize, const PW: usize>(self, simd: S) {
        let s = self.shape;
        let ph = s.pool.0;
        let Some((oh, ow)) = s.output() else { return };
        // Wide enough for every tile's reads (extra columns are zeros, their results never stored).
        let tiles = ow.div_ceil(PB);
        let planes = Planes::new(s, self.input, tiles * PB * PW + 2, oh * ph, false);
        let floor = simd.splat_f32s(self.floor);
        self.each_pooled_row::<S, NV>(
            tiles * PB,
            #[inline(always)]
            |weights, bias, i, staged| {
                let mut cells = staged.chunks_exact_mut(NV);
                for t in 0..tiles {
                    let origin = i * ph * planes.row + t * PB * PW;
                    let best = pooled_tile::<S, NV, PB, PW>(simd, &planes, origin, ph, weights, bias, floor);
                    for column in 0..PB {
                        let Some(cell) = cells.next() else { return };
                        for (cell, best) in cell.iter_mut().zip(&best) {
                            *cell = best[column];
                        }
                    }
                }
            },
        );
    }

    /// [`Tile::Columns`], over channel planes or channels-last cells: each conv row of a tile,
    /// its maxima staged, then pooled across.
    #[inline(always)]
    fn columns<S: Simd, const NV: usize, const COLS: usize>(self, simd: S, channels_last: bool) {
        let s = self.shape;
        let (ph, pw) = s.pool;
        let Some((oh, ow)) = s.output() else { return };
        // Only the conv columns a pool block covers are computed, in tiles of COLS.
        let tiles = (ow * pw).div_ceil(COLS);
        let planes = Planes::new(s, self.input, tiles * COLS + 2, oh * ph, channels_last);
        // The cells' kernel walks its runs itself; the planes' reads a table of tap offsets.
        let steps = if channels_last { Vec::new() } else { planes.steps() };
        let floor = simd.splat_f32s(self.floor);
        // First each conv column's maximum over the block's rows, then the maximum over each
        // pool block's columns in place.
        self.each_pooled_row::<S, NV>(
            tiles * COLS,
            #[inline(always)]
            |weights, bias, i, staged| {
                // A tile's rows one after the other: the second reads two of the first's three
                // input rows, still in L1.
                for (t, tile) in staged.chunks_exact_mut(COLS * NV).enumerate() {
                    for r in 0..ph {
                        let origin = (i * ph + r) * planes.row + t * COLS * planes.column;
                        let acc = if channels_last {
                            conv_cells::<S, NV, COLS>(simd, &planes, origin, weights, bias)
                        } else {
                            conv_tile::<S, NV, COLS>(simd, &planes.padded, &steps, origin, weights, bias)
                        };
                        for (u, cell) in tile.chunks_exact_mut(NV).enumerate() {
                            for (cell, acc) in cell.iter_mut().zip(&acc) {
                                let best = if r == 0 { floor } else { *cell };
                                *cell = max_keep(simd, acc[u], best);
                            }
                        }
                    }
                }
                for x in 0..ow {
                    for v in 0..NV {
                        let mut best = staged[x * pw * NV + v];
                        for u in 1..pw {
                            best = max_keep(simd, staged[(x * pw + u) * NV + v], best);
                        }
                        // Cell x is at or before every cell still to read (x ≤ x·pw).
                        staged[x * NV + v] = best;
                    }
                }
            },
        );
    }

    /// Pooled row `i` of the channels from `first` (`stage`: `ow` cells of `block_width`
    /// channels) into the output's channel planes.
    #[inline(always)]
    fn write_row(&mut self, first: usize, block_width: usize, i: usize, (oh, ow): (usize, usize), stage: &[f32]) {
        for (lane, c) in (first..(first + block_width).min(self.channels)).enumerate() {
            let row = &mut self.out[(c * oh + i) * ow..][..ow];
            for (x, cell) in row.iter_mut().zip(stage.chunks_exact(block_width)) {
                *x = cell[lane];
            }
        }
    }
}

/// `a > best ? a : best`: a NaN never wins, as in the pool this replaces. x86's `maxps a, best`
/// is exactly that (with a NaN or equal values it returns its second operand). Written as a
/// compare and a select, the compiler turned each update of a staged cell into a masked store
/// (`vmaskmovps`, slow on Zen 2): the default encoder's 16 → 32 block took 0.229 ms that way
/// against 0.211, its first block 0.085 against 0.073.
#[inline(always)]
fn max_keep<S: Simd>(simd: S, a: S::f32s, best: S::f32s) -> S::f32s {
    simd.max_f32s(a, best)
}

/// One [`Tile::Blocks`] tile of pooled output: for `NV·lanes` channels and `PB` pool blocks of
/// `PW` columns starting at `origin` (conv row and column in the padded planes),
/// max(floor, conv + bias) over the block's `ph` rows, the rows' accumulators folded in registers.
#[inline(always)]
fn pooled_tile<S: Simd, const NV: usize, const PB: usize, const PW: usize>(
    simd: S,
    planes: &Planes,
    origin: usize,
    ph: usize,
    weights: &[S::f32s],
    bias: [S::f32s; NV],
    floor: S::f32s,
) -> [[S::f32s; PB]; NV] {
    let mut best = [[floor; PB]; NV];
    for r in 0..ph {
        let mut acc: [[[S::f32s; PW]; PB]; NV] = core::array::from_fn(|v| [[bias[v]; PW]; PB]);
        let mut taps = weights.chunks_exact(NV);
        for ci in 0..planes.cin {
            for dy in 0..3 {
                let start = ci * planes.plane + origin + (r + dy) * planes.row;
                let Some(row) = planes.padded.get(start..start + PB * PW + 2) else { return best };
                for dx in 0..3 {
                    let Some(tap) = taps.next() else { return best };
                    let w: [S::f32s; NV] = core::array::from_fn(|v| tap[v]);
                    for b in 0..PB {
                        for u in 0..PW {
                            let x = simd.splat_f32s(row[b * PW + u + dx]);
                            for v in 0..NV {
                                acc[v][b][u] = simd.mul_add_e_f32s(w[v], x, acc[v][b][u]);
                            }
                        }
                    }
                }
            }
        }
        for (best, acc) in best.iter_mut().zip(&acc) {
            for (best, acc) in best.iter_mut().zip(acc) {
                for &a in acc {
                    *best = max_keep(simd, a, *best);
                }
            }
        }
    }
    best
}

/// One [`Tile::Columns`] tile: bias + conv for `NV·lanes` channels at `COLS` columns of one
/// conv row, starting at `origin` (conv row and column in the padded planes).
///
/// The taps run as one flat loop over `steps` (each tap's offset), the loop of a GEMM kernel.
/// Unrolled over the three columns of a kernel row instead, the compiler keeps the broadcast
/// inputs that neighbouring taps share in registers, and beside more than 8 accumulators they
/// spill.
#[inline(always)]
fn conv_tile<S: Simd, const NV: usize, const COLS: usize>(
    simd: S,
    padded: &[f32],
    steps: &[usize],
    origin: usize,
    weights: &[S::f32s],
    bias: [S::f32s; NV],
) -> [[S::f32s; COLS]; NV] {
    let mut acc: [[S::f32s; COLS]; NV] = core::array::from_fn(|v| [bias[v]; COLS]);
    let Some(window) = padded.get(origin..) else { return acc };
    for (&step, tap) in steps.iter().zip(weights.chunks_exact(NV)) {
        let Some(row) = window.get(step..step + COLS) else { return acc };
        let w: [S::f32s; NV] = core::array::from_fn(|v| tap[v]);
        for (u, &x) in row.iter().enumerate() {
            let x = simd.splat_f32s(x);
            for v in 0..NV {
                acc[v][u] = simd.mul_add_e_f32s(w[v], x, acc[v][u]);
            }
        }
    }
    acc
}

/// One channels-last [`Tile::Columns`] tile: as [`conv_tile`], over channels-last `planes`, the taps by kernel
/// row. A kernel row's taps (its 3 columns, each over all input channels) then read, for each
/// of the tile's `COLS` columns, one run of `3·cin` values, the runs side by side `cin` apart.
#[inline(always)]
fn conv_cells<S: Simd, const NV: usize, const COLS: usize>(
    simd: S,
    planes: &Planes,
    origin: usize,
    weights: &[S::f32s],
    bias: [S::f32s; NV],
) -> [[S::f32s; COLS]; NV] {
    let mut acc: [[S::f32s; COLS]; NV] = core::array::from_fn(|v| [bias[v]; COLS]);
    let run = 3 * planes.cin;
    if run == 0 {
        return acc;
    }
    for (dy, taps) in weights.chunks_exact(run * NV).take(3).enumerate() {
        let start = origin + dy * planes.row;
        let Some(window) = planes.padded.get(start..start + (COLS - 1) * planes.cin + run) else { return acc };
        // Each column's run is exactly `run` long, so the compiler drops the checks in the loop.
        let columns: [&[f32]; COLS] = core::array::from_fn(|u| &window[u * planes.cin..][..run]);
        for (tap, j) in taps.chunks_exact(NV).zip(0..run) {
            let w: [S::f32s; NV] = core::array::from_fn(|v| tap[v]);
            for (u, column) in columns.iter().enumerate() {
                let x = simd.splat_f32s(column[j]);
                for v in 0..NV {
                    acc[v][u] = simd.mul_add_e_f32s(w[v], x, acc[v][u]);
                }
            }
        }
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conv_pool::ConvReluPool;

    #[test]
    fn every_tile_shape_matches_the_portable_kernel() {
        // Every tile of both instruction sets, run here with this CPU's vectors: a 512-bit tile
        // is the same code at 16 lanes, so its shapes (16 accumulators) are checked on AVX2 too.
        let Some(lanes) = lanes() else { return };
        let blocks = [(2, 1, 4), (2, 2, 2), (2, 4, 1), (1, 2, 4), (1, 4, 2), (1, 8, 1)]
            .into_iter()
            .chain([(2, 2, 4), (2, 4, 2), (2, 8, 1), (1, 4, 4), (1, 8, 2), (1, 16, 1)])
            .map(|(nv, pb, pw)| Tile::Blocks { nv, pb, pw });
        let shapes = [(2, 6), (1, 12), (2, 8), (1, 16), (2, 12), (1, 24)];
        let columns = shapes.into_iter().map(|(nv, cols)| Tile::Columns { nv, cols, channels_last: false });
        let cells = shapes.into_iter().map(|(nv, cols)| Tile::Columns { nv, cols, channels_last: true });
        let value = |i: usize, seed: usize| ((((i + seed) * 7919) % 211) as f32 - 105.0) / 50.0;
        let mut checked = 0;
        for (k, tile) in blocks.chain(columns).chain(cells).enumerate() {
            // Pools whose blocks straddle column tiles (4 and 3 against 6, 8, 12 and 16
            // columns), pooled widths that leave a part tile, channels that leave a part vector.
            for (cin, input, padding, pool, channels) in [
                (3, (7, 29), [1, 1, 1, 1], (2, 4), 5),
                (2, (6, 61), [0, 1, 1, 0], (3, 1), 2 * lanes + 3),
                (4, (9, 40), [1, 1, 1, 1], (2, 3), lanes + 1),
                (1, (5, 17), [1, 0, 0, 1], (1, 2), 2 * lanes),
                (PLANAR_INPUTS + 3, (4, 27), [1, 1, 0, 1], (2, 2), lanes + 5),
            ] {
                let pool = match tile {
                    Tile::Blocks { pw, .. } => (pool.0, pw),
                    Tile::Columns { .. } => pool,
                };
                let shape = ConvPoolShape { input_channels: cin, input, kernel: (3, 3), padding, pool };
                let weights: Vec<f32> = (0..channels * cin * 9).map(|i| value(i, k)).collect();
                let bias: Vec<f32> = (0..channels).map(|i| value(i, 50 + k)).collect();
                let x: Vec<f32> = (0..cin * input.0 * input.1).map(|i| value(i, 99 + k)).collect();
                let want = ConvReluPool::new(shape, &weights, &bias, 0.0).unwrap().portable().run(&x).unwrap();
                let conv = FmaConv::with_tile(lanes, tile, &shape, &weights, &bias);
                let mut got = vec![f32::NAN; want.len()];
                assert!(conv.run(&shape, channels, 0.0, &x, &mut got));
                let worst = got.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
                // Both sum in f32, in different orders: rounding grows with the terms summed.
                let tolerance = 1e-5 * cin.max(1) as f32;
                assert!(worst < tolerance, "{tile:?}, {shape:?}: max |Δ| = {worst}");
                checked += want.iter().filter(|v| **v > 0.0).count();
            }
        }
        assert!(checked > 2000, "{checked} positive outputs compared");
    }

    #[test]
    fn max_keep_never_lets_a_nan_win_and_keeps_the_best_on_ties() {
        const PAIRS: [(f32, f32); 6] =
            [(f32::NAN, 1.0), (1.0, f32::NAN), (2.0, 1.0), (1.0, 2.0), (0.0, -0.0), (-0.0, 0.0)];
        struct Check;
        impl WithSimd for Check {
            type Output = Vec<f32>;
            #[inline(always)]
            fn with_simd<S: Simd>(self, simd: S) -> Vec<f32> {
                let mut lanes = [0f32; 16];
                PAIRS
                    .iter()
                    .map(|&(a, best)| {
                        S::as_mut_simd_f32s(&mut lanes).0[0] =
                            max_keep(simd, simd.splat_f32s(a), simd.splat_f32s(best));
                        lanes[0]
                    })
                    .collect()
            }
        }
        #[allow(unreachable_patterns)]
        let got = match Arch::new() {
            Arch::V3(simd) => Simd::vectorize(simd, Check),
            Arch::V4(simd) => Simd::vectorize(simd, Check),
            _ => return,
        };
        for (&(a, best), got) in PAIRS.iter().zip(got) {
            // The comparison of the pool this kernel replaces, bit for bit.
            let want = if a > best { a } else { best };
            assert_eq!(got.to_bits(), want.to_bits(), "max_keep({a}, {best}) = {got}");
        }
    }

    #[test]
    fn the_tiles_hide_the_fma_latency_inside_the_register_file() {
        for lanes in [8, 16] {
            let registers = if lanes == 8 { 16 } else { 32 };
            for channels in [1, 8, 9, 16, 17, 64] {
                let nv = if channels > lanes { 2 } else { 1 };
                for pw in 1..=5 {
                    for (cin, width) in [1, FEW_INPUTS, FEW_INPUTS + 1, PLANAR_INPUTS, PLANAR_INPUTS + 1, 64]
                        .into_iter()
                        .flat_map(|cin| [1, 4, 12, 16, 30, 32, 48, 128, 192].map(|width| (cin, width)))
                    {
                        match tile_for(lanes, cin, channels, pw, width) {
                            Tile::Blocks { nv: n, pb, pw: p } => {
                                assert!(cin <= FEW_INPUTS && [1, 2, 4].contains(&pw));
                                assert_eq!((n, p), (nv, pw));
                                // Accumulators and block maxima: half the register file.
                                assert_eq!(nv * pb * pw, lanes);
                            }
                            Tile::Columns { nv: n, cols, channels_last } => {
                                assert!(cin > FEW_INPUTS || ![1, 2, 4].contains(&pw));
                                assert_eq!(channels_last, cin > PLANAR_INPUTS, "{cin} inputs");
                                assert_eq!(n, nv);
                                // 10 hide Zen 2's 5-cycle latency on its two FMA units; the
                                // weights and one broadcast still fit beside them.
                                assert!(nv * cols >= 10, "{nv}×{cols}");
                                assert!(nv * cols + nv < registers, "{nv}×{cols}");
                                // AVX2 has room for one shape only; AVX-512 takes the one
                                // that computes the fewest columns past the row's end, worked
                                // out by hand for nv = 2 (tiles of 12, 8 or 6 columns) and
                                // nv = 1 (24, 16 or 12), ties to the larger.
                                let want = match (lanes, nv, width) {
                                    (8, _, _) => 12 / nv,
                                    (16, 2, 1 | 4 | 30) => 6,
                                    (16, 2, 16 | 32 | 128) => 8,
                                    (16, 2, 12 | 48 | 192) => 12,
                                    (16, 1, 1 | 4 | 12) => 12,
                                    (16, 1, 16 | 30 | 32 | 128) => 16,
                                    (16, 1, 48 | 192) => 24,
                                    _ => unreachable!("{width} columns"),
                                };
                                assert_eq!(cols, want, "{lanes} lanes, {nv} vectors, {width} columns");
                            }
                        }
                    }
                }
            }
        }
    }
}
