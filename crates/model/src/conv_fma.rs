//! The conv + ReLU + block max-pool kernel for CPUs with 256- or 512-bit fused multiply-add
//! (x86-64 with AVX2 + FMA, or AVX-512), picked at run time: the same op as
//! [`crate::conv_pool::ConvReluPool`], which runs it where the CPU has those units.
//!
//! Why its own kernel: tract lowers a conv to im2col + a GEMM and then pools the stored conv
//! output; on the default encoder that is 40 % more time than onnxruntime's direct convolution
//! natively. Here the input is read straight from zero-padded planes, each vector holds the
//! same position for 8 (or 16) output channels, and the positions of a tile are whole pool blocks
//! along a row, so the pool is an element-wise max of accumulators, folded over the block's rows
//! in registers: only the pooled output is written. The vector code is written once over
//! [`pulp::Simd`]; `pulp` detects the instruction set and compiles the loop for each.
//!
//! A tile is `NV` vectors of output channels × `PB` pool blocks of `PW` positions: `NV·PB·PW`
//! accumulators, each multiply-add taking a weight vector and a broadcast input value. With
//! AVX2's 16 registers that is 8 (12 measured slower in every arrangement tried: the loop
//! spills), with AVX-512's 32 it is 16 (not measured: no AVX-512 machine was at hand).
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

/// One tile shape: `nv` channel vectors × `pb` pool blocks of `pw` positions along a row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Tile {
    nv: usize,
    pb: usize,
    pw: usize,
}

/// The tile for `channels` outputs and pool width `pw` at `lanes` f32 per vector, or `None`
/// where this kernel has none (then tract's conv runs).
fn tile_for(lanes: usize, channels: usize, pw: usize) -> Option<Tile> {
    let nv = if channels > lanes { 2 } else { 1 };
    // Accumulators: 8 of AVX2's 16 registers (12 spill: measured 2–10× slower in every
    // arrangement tried), 16 of AVX-512's 32 (the same share of the register file).
    let pb = match (lanes, nv, pw) {
        (8, 2, 4) => 1,
        (8, 2, 2) => 2,
        (8, 2, 1) => 4,
        (8, 1, 4) => 2,
        (8, 1, 2) => 4,
        (8, 1, 1) => 8,
        (16, 2, 4) => 2,
        (16, 2, 2) => 4,
        (16, 2, 1) => 8,
        (16, 1, 4) => 4,
        (16, 1, 2) => 8,
        (16, 1, 1) => 16,
        _ => return None,
    };
    Some(Tile { nv, pb, pw })
}

/// The conv weights packed for one instruction set, and how to run them.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct FmaConv {
    lanes: usize,
    tile: Tile,
    /// `[C / (nv·lanes)][Cin][3][3][nv·lanes]`, zero-filled past C.
    packed: Vec<f32>,
    /// One per output channel, zero-filled like the weights.
    bias: Vec<f32>,
}

impl FmaConv {
    /// The packed kernel for OIHW `weights`, where this CPU and `shape` allow it: 3 × 3
    /// kernels and pool widths 1, 2 and 4.
    pub(crate) fn new(shape: &ConvPoolShape, weights: &[f32], bias: &[f32]) -> Option<Self> {
        let lanes = lanes()?;
        if shape.kernel != (3, 3) {
            return None;
        }
        let tile = tile_for(lanes, bias.len(), shape.pool.1)?;
        Some(Self::with_tile(lanes, tile, shape, weights, bias))
    }

    /// What runs, for profiles: the instruction set and the tile.
    pub(crate) fn describe(&self) -> String {
        let set = if self.lanes == 16 { "AVX-512" } else { "AVX2 + FMA" };
        let Tile { nv, pb, pw } = self.tile;
        format!("{set} kernel, tiles of {} channels × {pb} pool blocks of {pw}", nv * self.lanes)
    }

    /// Packed for `lanes` f32 per vector and a given tile (the weights must fit `shape`).
    fn with_tile(lanes: usize, tile: Tile, shape: &ConvPoolShape, weights: &[f32], bias: &[f32]) -> Self {
        let per_channel = shape.input_channels * 9;
        let width = tile.nv * lanes;
        let blocks = bias.len().div_ceil(width);
        let packed = crate::conv_pool::pack_channel_blocks(weights, per_channel, width);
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

/// The zero-padded input planes a tile reads.
struct Planes<'a> {
    padded: &'a [f32],
    plane: usize,
    width: usize,
    cin: usize,
}

impl WithSimd for Job<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) {
        let Tile { nv, pb, pw } = self.conv.tile;
        match (nv, pb, pw) {
            (2, 1, 4) => self.go::<S, 2, 1, 4>(simd),
            (2, 2, 2) => self.go::<S, 2, 2, 2>(simd),
            (2, 4, 1) => self.go::<S, 2, 4, 1>(simd),
            (1, 2, 4) => self.go::<S, 1, 2, 4>(simd),
            (1, 4, 2) => self.go::<S, 1, 4, 2>(simd),
            (1, 8, 1) => self.go::<S, 1, 8, 1>(simd),
            (2, 2, 4) => self.go::<S, 2, 2, 4>(simd),
            (2, 4, 2) => self.go::<S, 2, 4, 2>(simd),
            (2, 8, 1) => self.go::<S, 2, 8, 1>(simd),
            (1, 4, 4) => self.go::<S, 1, 4, 4>(simd),
            (1, 8, 2) => self.go::<S, 1, 8, 2>(simd),
            (1, 16, 1) => self.go::<S, 1, 16, 1>(simd),
            // tile_for returns only the shapes above.
            _ => debug_assert!(false, "a tile shape without a kernel"),
        }
    }
}

impl Job<'_> {
    #[inline(always)]
    fn go<S: Simd, const NV: usize, const PB: usize, const PW: usize>(self, simd: S) {
        let s = self.shape;
        let lanes = S::F32_LANES;
        let (cin, (h, w)) = (s.input_channels, s.input);
        let ph = s.pool.0;
        let Some((oh, ow)) = s.output() else { return };
        let [top, left, ..] = s.padding;
        // The padded copy is wide enough for every tile's reads (extra columns are zeros, their
        // results never stored), and only as tall as the pooled rows need.
        let tiles = ow.div_ceil(PB);
        let width = (tiles * PB * PW + 2).max(w + left);
        let height = oh * ph + 2;
        let plane = height * width;
        let mut padded = vec![0f32; cin * plane];
        for (src, dst) in self.input.chunks_exact(h * w).zip(padded.chunks_exact_mut(plane)) {
            for (y, row) in src.chunks_exact(w).enumerate().take(height.saturating_sub(top)) {
                dst[(top + y) * width + left..][..w].copy_from_slice(row);
            }
        }
        let planes = Planes { padded: &padded, plane, width, cin };
        let block_width = NV * lanes;
        let (weights, _) = S::as_simd_f32s(&self.conv.packed);
        let (biases, _) = S::as_simd_f32s(&self.conv.bias);
        let floor = simd.splat_f32s(self.floor);
        // One pooled row of a block, channel-minor (as the vectors hold them), then written to
        // the block's channel planes: a row (a few KiB) stays in L1 for the transposing copy,
        // where a whole block's output went through L2 once per channel.
        let cells = tiles * PB;
        let mut stage = vec![0f32; cells * block_width];
        for (block, (weights, bias)) in weights.chunks_exact(cin * 9 * NV).zip(biases.chunks_exact(NV)).enumerate() {
            let bias: [S::f32s; NV] = core::array::from_fn(|v| bias[v]);
            let first = block * block_width;
            let channels = first..(first + block_width).min(self.channels);
            for i in 0..oh {
                {
                    let (staged, _) = S::as_mut_simd_f32s(&mut stage);
                    let mut staged = staged.chunks_exact_mut(NV);
                    for t in 0..tiles {
                        let origin = i * ph * width + t * PB * PW;
                        let best = pooled_tile::<S, NV, PB, PW>(simd, &planes, origin, ph, weights, bias, floor);
                        for column in 0..PB {
                            let Some(cell) = staged.next() else { return };
                            for (cell, best) in cell.iter_mut().zip(&best) {
                                *cell = best[column];
                            }
                        }
                    }
                }
                for (lane, c) in channels.clone().enumerate() {
                    let row = &mut self.out[(c * oh + i) * ow..][..ow];
                    for (x, cell) in row.iter_mut().zip(stage.chunks_exact(block_width)) {
                        *x = cell[lane];
                    }
                }
            }
        }
    }
}

/// `a > best ? a : best`: a NaN never wins, as in the pool this replaces.
#[inline(always)]
fn max_keep<S: Simd>(simd: S, a: S::f32s, best: S::f32s) -> S::f32s {
    simd.select_f32s(simd.greater_than_f32s(a, best), a, best)
}

/// One tile of pooled output: for `NV·lanes` channels and `PB` pool blocks of `PW` columns
/// starting at `origin` (conv row and column in the padded planes), max(floor, conv + bias)
/// over the block's `ph` rows, the rows' accumulators folded in registers.
#[inline(always)]
fn pooled_tile<S: Simd, const NV: usize, const PB: usize, const PW: usize>(
    simd: S,
    planes: &Planes<'_>,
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
                let start = ci * planes.plane + origin + (r + dy) * planes.width;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conv_pool::ConvReluPool;

    #[test]
    fn every_tile_shape_matches_the_portable_kernel() {
        // Every tile of both instruction sets, run here with this CPU's vectors: a 512-bit tile
        // is the same code at 16 lanes, so its shapes (16 accumulators) are checked on AVX2 too.
        let Some(lanes) = lanes() else { return };
        let tiles = [(2, 1, 4), (2, 2, 2), (2, 4, 1), (1, 2, 4), (1, 4, 2), (1, 8, 1)].into_iter().chain([
            (2, 2, 4),
            (2, 4, 2),
            (2, 8, 1),
            (1, 4, 4),
            (1, 8, 2),
            (1, 16, 1),
        ]);
        let value = |i: usize, seed: usize| ((((i + seed) * 7919) % 211) as f32 - 105.0) / 50.0;
        let mut checked = 0;
        for (k, (nv, pb, pw)) in tiles.enumerate() {
            for (cin, input, padding, ph, channels) in
                [(3, (7, 29), [1, 1, 1, 1], 2, 5), (2, (6, 61), [0, 1, 1, 0], 3, 2 * lanes + 3)]
            {
                let shape = ConvPoolShape { input_channels: cin, input, kernel: (3, 3), padding, pool: (ph, pw) };
                let weights: Vec<f32> = (0..channels * cin * 9).map(|i| value(i, k)).collect();
                let bias: Vec<f32> = (0..channels).map(|i| value(i, 50 + k)).collect();
                let x: Vec<f32> = (0..cin * input.0 * input.1).map(|i| value(i, 99 + k)).collect();
                let want = ConvReluPool::new(shape, &weights, &bias, 0.0).unwrap().portable().run(&x).unwrap();
                let conv = FmaConv::with_tile(lanes, Tile { nv, pb, pw }, &shape, &weights, &bias);
                let mut got = vec![f32::NAN; want.len()];
                assert!(conv.run(&shape, channels, 0.0, &x, &mut got));
                let worst = got.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
                assert!(worst < 1e-5, "tile {nv}×{pb}×{pw}, {shape:?}: max |Δ| = {worst}");
                checked += want.iter().filter(|v| **v > 0.0).count();
            }
        }
        assert!(checked > 1000, "{checked} positive outputs compared");
    }

    #[test]
    fn every_supported_pool_width_has_a_tile_that_fits_the_registers() {
        for lanes in [8, 16] {
            for channels in [1, 8, 9, 16, 17, 64] {
                for pw in [1, 2, 4] {
                    let t = tile_for(lanes, channels, pw).unwrap();
                    assert_eq!(t.pw, pw);
                    assert_eq!(t.nv, if channels > lanes { 2 } else { 1 });
                    assert_eq!(t.nv * t.pb * t.pw, lanes, "{t:?}: half the register file");
                }
                assert_eq!(tile_for(lanes, channels, 3), None);
            }
        }
    }
}
