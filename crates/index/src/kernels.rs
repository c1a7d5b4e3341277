//! The inner loops: squared norms and dot products in 8 independent lanes (so the compiler
//! emits SIMD, native and wasm `simd128` alike), blocked scans and a bounded top-K.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use wide::{i16x8, i32x4, u8x16};

use crate::Match;

const LANES: usize = 8;

/// Σ a·b.
#[inline]
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; LANES];
    let (ca, cb) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..LANES {
            acc[l] += x[l] * y[l];
        }
    }
    let tail: f32 = ra.iter().zip(rb).map(|(x, y)| x * y).sum();
    acc.iter().sum::<f32>() + tail
}

/// Σ a².
#[inline]
pub fn squared_norm(a: &[f32]) -> f32 {
    dot(a, a)
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Scored(f32, usize);

impl Eq for Scored {}

impl PartialOrd for Scored {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Scored {
    // Larger distance first (a max-heap of the current best K); ties by entry index.
    fn cmp(&self, other: &Self) -> Ordering {
        self.0.total_cmp(&other.0).then(self.1.cmp(&other.1))
    }
}

/// The K smallest squared distances seen.
#[derive(Debug, Clone)]
pub struct TopK {
    k: usize,
    heap: BinaryHeap<Scored>,
}

impl TopK {
    /// Keep the best `k`.
    pub fn new(k: usize) -> Self {
        TopK { k, heap: BinaryHeap::with_capacity(k + 1) }
    }

    /// Offer entry `i` at squared distance `d2`.
    #[inline]
    pub fn offer(&mut self, d2: f32, i: usize) {
        if self.heap.len() < self.k {
            self.heap.push(Scored(d2, i));
        } else if let Some(worst) = self.heap.peek()
            && Scored(d2, i) < *worst
        {
            self.heap.pop();
            self.heap.push(Scored(d2, i));
        }
    }

    /// The largest distance kept, once K are kept.
    fn worst(&self) -> Option<f32> {
        (self.heap.len() == self.k).then(|| self.heap.peek().map(|s| s.0)).flatten()
    }

    /// Matches nearest first, with Euclidean distances.
    pub fn into_sorted(self) -> Vec<Match> {
        self.heap
            .into_sorted_vec()
            .into_iter()
            .map(|Scored(d2, entry)| Match { entry, distance: d2.max(0.0).sqrt() })
            .collect()
    }
}

/// Brute-force scan of `vectors` (row-major, `dim` each, with squared `norms`): each entry is
/// loaded once and scored against every query of the batch while it is in cache; only the entries in `allowed` when given.
pub fn exact_scan(
    vectors: &[f32],
    norms: &[f32],
    dim: usize,
    queries: &[f32],
    query_norms: &[f32],
    allowed: Option<&[usize]>,
    tops: &mut [TopK],
) {
    let score = |i: usize, tops: &mut [TopK]| {
        let x = &vectors[i * dim..(i + 1) * dim];
        for ((q, &qn), top) in queries.chunks(dim).zip(query_norms).zip(tops.iter_mut()) {
            top.offer(qn + norms[i] - 2.0 * dot(q, x), i);
        }
    };
    match allowed {
        Some(list) => list.iter().for_each(|&i| score(i, tops)),
        None => (0..norms.len()).for_each(|i| score(i, tops)),
    }
}

/// A query prepared for scanning 8-bit codes. With t = y − low (the query's PCA projection
/// from code 0's values) and a = t·step, an entry's asymmetric distance expands into
/// ‖t − step·c‖² + r_e + r_q = (Σt² + r_q) + (Σ(step·c)² + r_e) − 2·Σ a·c: a constant of the
/// query, a constant of the entry ([`entry_energy`], kept with the codes) and one dot product
/// of the codes with `a`.
///
/// The scan computes that dot product in integers: `a` rounded to i16 steps of `scale`, then
/// eight u8 × i16 products summed pairwise per instruction (`pmaddwd` on x86, `i32x4.dot_i16x8_s`
/// in wasm). Rounding `a` moves a distance by at most `slack`, so every entry whose integer
/// distance lies within `slack` of the best is scored again in f32 (`dot_u8_f32`), and the
/// matches are those of the f32 distance exactly.
#[derive(Debug, Clone)]
pub struct CompactQuery {
    weights: Vec<f32>,
    base: f32,
    /// `weights / scale`, rounded, 16 per chunk as two vectors; the tail as plain values.
    chunks: Vec<[i16x8; 2]>,
    /// The first 8 values of the tail, when it has 8.
    half: Option<i16x8>,
    tail: Vec<i16>,
    scale: f32,
    /// The most the integer distance can differ from the f32 one, either way, twice over
    /// (two distances are compared).
    slack: f32,
}

/// Codes per integer chunk: one 16-byte load.
const CODE_CHUNK: usize = 16;

impl CompactQuery {
    /// Prepare projection `y` (with its dropped residual energy `query_residual`).
    pub fn new(y: &[f32], low: &[f32], step: &[f32], query_residual: f32) -> Self {
        let t: Vec<f64> = y.iter().zip(low).map(|(&v, &l)| f64::from(v) - f64::from(l)).collect();
        let weights: Vec<f32> = t.iter().zip(step).map(|(&t, &s)| (t * f64::from(s)) as f32).collect();
        let base = t.iter().map(|t| t * t).sum::<f64>() + f64::from(query_residual);

        // The scale: each weight within i16, and Σ 255·|q| within i32 (so no lane can overflow).
        let max_abs = weights.iter().fold(0.0f64, |m, &w| m.max(f64::from(w).abs()));
        let sum_abs: f64 = weights.iter().map(|&w| f64::from(w).abs()).sum();
        let scale = if max_abs > 0.0 {
            (max_abs / f64::from(i16::MAX)).max(sum_abs * 255.0 / f64::from(i32::MAX) * 1.01)
        } else {
            1.0
        };
        let q: Vec<i16> = weights.iter().map(|&w| (f64::from(w) / scale).round() as i16).collect();
        // |Σ c·(w − scale·q)| ≤ 255·Σ|w − scale·q|; the distance carries it twice (−2·dot).
        let rounding: f64 = weights.iter().zip(&q).map(|(&w, &qi)| (f64::from(w) - scale * f64::from(qi)).abs()).sum();
        // f32 sums of the two forms: a few ulps of the magnitudes involved, per summand.
        let magnitude = base.abs() + 2.0 * 255.0 * sum_abs;
        let float = magnitude * f64::from(f32::EPSILON) * (weights.len() as f64 / 8.0 + 16.0);
        let one_side = 2.0 * 255.0 * rounding + float;

        let mut chunks = Vec::with_capacity(q.len() / CODE_CHUNK);
        let mut it = q.chunks_exact(CODE_CHUNK);
        for c in &mut it {
            let lo: [i16; 8] = c[..8].try_into().expect("8 values");
            let hi: [i16; 8] = c[8..].try_into().expect("8 values");
            chunks.push([i16x8::from(lo), i16x8::from(hi)]);
        }
        let tail = it.remainder().to_vec();
        let half = (tail.len() >= 8).then(|| i16x8::from(<[i16; 8]>::try_from(&tail[..8]).expect("8 values")));
        // A query the bound cannot cover (never, for finite inputs) is scored in f32 throughout.
        let slack = if (2.0 * one_side).is_finite() { (2.0 * one_side) as f32 } else { f32::INFINITY };
        CompactQuery { weights, base: base as f32, chunks, half, tail, scale: scale as f32, slack }
    }

    /// Σ c·q in integers (one entry's codes), 4-lane (SSE2, wasm SIMD128).
    #[inline]
    fn int_dot(&self, codes: &[u8]) -> i32 {
        let (mut a, mut b) = (i32x4::ZERO, i32x4::ZERO);
        let (full, rest) = codes.split_at(self.chunks.len() * CODE_CHUNK);
        for (c, [lo, hi]) in full.chunks_exact(CODE_CHUNK).zip(&self.chunks) {
            let v = u8x16::new(c.try_into().expect("16 codes"));
            a += i16x8::from_u8x16_low(v).dot(*lo);
            b += i16x8::from_u8x16_high(v).dot(*hi);
        }
        (a + b).reduce_add().wrapping_add(self.rest_dot(rest))
    }

    /// [`Self::int_dot`] with AVX2: 16 codes widened to i16 and multiplied pairwise by one
    /// instruction (`vpmaddwd` on 256 bits), the same integers summed.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn int_dot_avx2(&self, simd: pulp::x86::V3, codes: &[u8]) -> i32 {
        use core::arch::x86_64::{__m128i, __m256i};
        let (full, rest) = codes.split_at(self.chunks.len() * CODE_CHUNK);
        let mut acc = simd.avx._mm256_setzero_si256();
        for (c, q) in full.chunks_exact(CODE_CHUNK).zip(&self.chunks) {
            let c: [u8; CODE_CHUNK] = c.try_into().expect("16 codes");
            let c = simd.avx2._mm256_cvtepu8_epi16(bytemuck::cast::<_, __m128i>(c));
            acc = simd.avx2._mm256_add_epi32(acc, simd.avx2._mm256_madd_epi16(c, bytemuck::cast::<_, __m256i>(*q)));
        }
        let lanes: [i32; 8] = bytemuck::cast(acc);
        lanes.iter().fold(self.rest_dot(rest), |s, &v| s.wrapping_add(v))
    }

    /// [`Self::int_dot`] of two entries (the portable scan's pair step).
    #[inline]
    fn int_dot2(&self, a: &[u8], b: &[u8]) -> [i32; 2] {
        [self.int_dot(a), self.int_dot(b)]
    }

    /// [`Self::int_dot_avx2`] of two entries at once: each chunk of the query is loaded once
    /// for both, and the two sums are independent chains.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn int_dot2_avx2(&self, simd: pulp::x86::V3, a: &[u8], b: &[u8]) -> [i32; 2] {
        use core::arch::x86_64::{__m128i, __m256i};
        let n = self.chunks.len() * CODE_CHUNK;
        let ((full_a, rest_a), (full_b, rest_b)) = (a.split_at(n), b.split_at(n));
        let (mut acc_a, mut acc_b) = (simd.avx._mm256_setzero_si256(), simd.avx._mm256_setzero_si256());
        for ((ca, cb), q) in full_a.chunks_exact(CODE_CHUNK).zip(full_b.chunks_exact(CODE_CHUNK)).zip(&self.chunks) {
            let q = bytemuck::cast::<_, __m256i>(*q);
            let ca: [u8; CODE_CHUNK] = ca.try_into().expect("16 codes");
            let cb: [u8; CODE_CHUNK] = cb.try_into().expect("16 codes");
            let ca = simd.avx2._mm256_cvtepu8_epi16(bytemuck::cast::<_, __m128i>(ca));
            let cb = simd.avx2._mm256_cvtepu8_epi16(bytemuck::cast::<_, __m128i>(cb));
            acc_a = simd.avx2._mm256_add_epi32(acc_a, simd.avx2._mm256_madd_epi16(ca, q));
            acc_b = simd.avx2._mm256_add_epi32(acc_b, simd.avx2._mm256_madd_epi16(cb, q));
        }
        let (lanes_a, lanes_b): ([i32; 8], [i32; 8]) = (bytemuck::cast(acc_a), bytemuck::cast(acc_b));
        [
            lanes_a.iter().fold(self.rest_dot(rest_a), |s, &v| s.wrapping_add(v)),
            lanes_b.iter().fold(self.rest_dot(rest_b), |s, &v| s.wrapping_add(v)),
        ]
    }

    /// Σ c·q over the codes past the last whole chunk: a half chunk (248 = 15·16 + 8 codes by
    /// default) in one vector, the rest one by one.
    #[inline(always)]
    fn rest_dot(&self, rest: &[u8]) -> i32 {
        let (half, rest, tail) = match (rest.len() >= 8, &self.half) {
            (true, Some(q)) => {
                let mut v = [0u8; 16];
                v[..8].copy_from_slice(&rest[..8]);
                (i16x8::from_u8x16_low(u8x16::new(v)).dot(*q).reduce_add(), &rest[8..], &self.tail[8..])
            }
            _ => (0, rest, &self.tail[..]),
        };
        rest.iter().zip(tail).fold(half, |s, (&c, &q)| s.wrapping_add(i32::from(c) * i32::from(q)))
    }

    /// The distance from the integer dot product.
    #[inline(always)]
    fn approx_distance(&self, energy: f32, int_dot: i32) -> f32 {
        self.base + energy - 2.0 * self.scale * int_dot as f32
    }

    /// The distance in f32, as the matches report it.
    #[inline]
    fn distance(&self, energy: f32, codes: &[u8]) -> f32 {
        self.base + energy - 2.0 * dot_u8_f32(codes, &self.weights)
    }
}

/// Σ (step·c)² + residual of one entry: the query-independent part of its distance.
pub fn entry_energy(codes: &[u8], step: &[f32], residual: f32) -> f32 {
    (codes.iter().zip(step).map(|(&c, &s)| (f64::from(s) * f64::from(c)).powi(2)).sum::<f64>() + f64::from(residual))
        as f32
}

/// Σ c·w over bytes and f32 weights, in independent lanes (vectorised by the compiler).
#[inline]
fn dot_u8_f32(c: &[u8], w: &[f32]) -> f32 {
    const W: usize = 16;
    let mut acc = [0.0f32; W];
    let (cc, cw) = (c.chunks_exact(W), w.chunks_exact(W));
    let tail: f32 = cc.remainder().iter().zip(cw.remainder()).map(|(&x, &y)| f32::from(x) * y).sum();
    for (x, y) in cc.zip(cw) {
        for l in 0..W {
            acc[l] += f32::from(x[l]) * y[l];
        }
    }
    acc.iter().sum::<f32>() + tail
}

/// One query's scan state: the best K by integer distance (for the bound) and every entry
/// that may still be among the best K by f32 distance.
struct Shortlist {
    top: TopK,
    slack: f32,
    /// The integer distance above which an entry cannot be in the f32 top K: the K-th best
    /// integer distance plus the slack (infinite until K are kept).
    bound: f32,
    candidates: Vec<(f32, usize)>,
    /// Candidate count at which the list is pruned; it doubles when pruning frees too little,
    /// so many entries inside the slack (a radar standing still) cost linear time, not quadratic.
    prune_at: usize,
}

impl Shortlist {
    fn new(k: usize, slack: f32) -> Self {
        Shortlist { top: TopK::new(k), slack, bound: f32::INFINITY, candidates: Vec::new(), prune_at: 4 * k + 64 }
    }

    #[inline]
    fn offer(&mut self, approx: f32, i: usize) {
        // Most entries stop here: beyond the bound they can change neither list.
        if approx > self.bound {
            return;
        }
        self.top.offer(approx, i);
        self.bound = self.top.worst().map_or(f32::INFINITY, |w| w + self.slack);
        if approx <= self.bound {
            self.candidates.push((approx, i));
            if self.candidates.len() >= self.prune_at {
                let bound = self.bound;
                self.candidates.retain(|&(d, _)| d <= bound);
                self.prune_at = self.prune_at.max(2 * self.candidates.len());
            }
        }
    }
}

/// Scan 8-bit PCA codes (`dims` per entry, with their [`entry_energy`], the largest |energy|
/// being `max_energy`) for every query of the batch: each entry's codes are read once and scored
/// against all queries while in cache, in integers; the shortlist is then scored in f32.
pub fn compact_scan(
    codes: &[u8],
    energy: &[f32],
    max_energy: f32,
    queries: &[CompactQuery],
    allowed: Option<&[usize]>,
    tops: &mut [TopK],
) {
    // With AVX2 (picked at run time: the build targets plain x86-64) the whole scan is compiled
    // for it, with the 256-bit integer dot product.
    #[cfg(target_arch = "x86_64")]
    if let Some(simd) = pulp::x86::V3::try_new() {
        return simd.vectorize(Avx2Scan { simd, codes, energy, max_energy, queries, allowed, tops });
    }
    scan_codes(codes, energy, max_energy, queries, allowed, tops, CompactQuery::int_dot, CompactQuery::int_dot2);
}

/// [`compact_scan`] compiled for AVX2, run by pulp's target-feature function. A struct, not a
/// closure: pulp calls a closure through its `FnOnce::call_once` shim, which the compiler may
/// leave out of line and so compile without AVX2 — then every intrinsic in the scan is a call
/// (100k entries, 2048-d: 32 ms per query instead of 2).
#[cfg(target_arch = "x86_64")]
struct Avx2Scan<'a> {
    simd: pulp::x86::V3,
    codes: &'a [u8],
    energy: &'a [f32],
    max_energy: f32,
    queries: &'a [CompactQuery],
    allowed: Option<&'a [usize]>,
    tops: &'a mut [TopK],
}

#[cfg(target_arch = "x86_64")]
impl pulp::NullaryFnOnce for Avx2Scan<'_> {
    type Output = ();

    #[inline(always)]
    fn call(self) {
        let simd = self.simd;
        // The dot products are inlined into the scan too (as everything in it must be), so that
        // the intrinsics compile for AVX2 rather than as calls.
        scan_codes(
            self.codes,
            self.energy,
            self.max_energy,
            self.queries,
            self.allowed,
            self.tops,
            #[inline(always)]
            |q: &CompactQuery, c: &[u8]| q.int_dot_avx2(simd, c),
            #[inline(always)]
            |q: &CompactQuery, a: &[u8], b: &[u8]| q.int_dot2_avx2(simd, a, b),
        );
    }
}

/// Entry `i` (`codes`, `energy`) offered to every query's shortlist.
#[inline(always)]
fn score_entry(
    i: usize,
    codes: &[u8],
    energy: f32,
    queries: &[CompactQuery],
    lists: &mut [Shortlist],
    int_dot: &impl Fn(&CompactQuery, &[u8]) -> i32,
) {
    for (q, list) in queries.iter().zip(lists.iter_mut()) {
        list.offer(q.approx_distance(energy, int_dot(q, codes)), i);
    }
}

/// Entries `i` and `j` offered to every query's shortlist, their dot products taken together.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn score_pair(
    (i, j): (usize, usize),
    (a, b): (&[u8], &[u8]),
    (energy_a, energy_b): (f32, f32),
    queries: &[CompactQuery],
    lists: &mut [Shortlist],
    int_dot2: &impl Fn(&CompactQuery, &[u8], &[u8]) -> [i32; 2],
) {
    for (q, list) in queries.iter().zip(lists.iter_mut()) {
        let [dot_a, dot_b] = int_dot2(q, a, b);
        list.offer(q.approx_distance(energy_a, dot_a), i);
        list.offer(q.approx_distance(energy_b, dot_b), j);
    }
}

/// [`compact_scan`] with the integer dot product `int_dot` (and `int_dot2`, of two entries).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn scan_codes(
    codes: &[u8],
    energy: &[f32],
    max_energy: f32,
    queries: &[CompactQuery],
    allowed: Option<&[usize]>,
    tops: &mut [TopK],
    int_dot: impl Fn(&CompactQuery, &[u8]) -> i32,
    int_dot2: impl Fn(&CompactQuery, &[u8], &[u8]) -> [i32; 2],
) {
    let Some(first) = queries.first() else { return };
    let dims = first.weights.len();
    debug_assert!(energy.iter().all(|e| e.abs() <= max_energy), "max_energy must bound every energy");
    // Both forms end with (base + energy) − 2·dot, whose rounding scales with the energy too.
    let energy_slack = 4.0 * f32::EPSILON * max_energy;
    let mut lists: Vec<Shortlist> =
        tops.iter().zip(queries).map(|(t, q)| Shortlist::new(t.k, q.slack + energy_slack)).collect();
    // Plain loops (no closure the compiler might outline): the AVX2 build needs all of it inline.
    match allowed {
        Some(list) => {
            for &i in list {
                score_entry(i, &codes[i * dims..(i + 1) * dims], energy[i], queries, &mut lists, &int_dot);
            }
        }
        // One query: four streams, one from each quarter of the store, scored two at a time.
        // A single stream leaves the scan waiting on memory where the store is larger than the
        // cache (100k entries on a 16 MiB-L3 CPU: 3.1 ms, 2.6 with two streams, 2.0 with four),
        // and the shortlists do not depend on the order entries come in. A batch does 16× the
        // arithmetic per byte and keeps the one stream, which measured faster there.
        None if queries.len() == 1 => {
            let n = energy.len().min(codes.len() / dims.max(1));
            let quarter = n / 4;
            let entry = |i: usize| &codes[i * dims..(i + 1) * dims];
            for j in 0..quarter {
                for (a, b) in [(j, 2 * quarter + j), (quarter + j, 3 * quarter + j)] {
                    score_pair((a, b), (entry(a), entry(b)), (energy[a], energy[b]), queries, &mut lists, &int_dot2);
                }
            }
            for (i, &e) in energy.iter().enumerate().take(n).skip(4 * quarter) {
                score_entry(i, entry(i), e, queries, &mut lists, &int_dot);
            }
        }
        None => {
            for (i, (c, &e)) in codes.chunks_exact(dims).zip(energy).enumerate() {
                score_entry(i, c, e, queries, &mut lists, &int_dot);
            }
        }
    }
    for ((q, list), top) in queries.iter().zip(lists).zip(tops.iter_mut()) {
        let bound = list.bound;
        for (_, i) in list.candidates.into_iter().filter(|&(d, _)| d <= bound) {
            top.offer(q.distance(energy[i], &codes[i * dims..(i + 1) * dims]), i);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Uniform [0, 1) from a xorshift64 stream: pseudo-random test data without a dependency.
    fn uniform(mut x: u64) -> impl FnMut() -> f64 {
        move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    fn max_abs(v: &[f32]) -> f32 {
        v.iter().fold(0.0f32, |m, &e| m.max(e.abs()))
    }

    #[test]
    fn dot_matches_a_plain_sum_for_every_length() {
        for n in 0..40 {
            let a: Vec<f32> = (0..n).map(|i| i as f32 * 0.5 - 3.0).collect();
            let b: Vec<f32> = (0..n).map(|i| (i * i) as f32 * 0.01).collect();
            let want: f64 = a.iter().zip(&b).map(|(x, y)| f64::from(*x) * f64::from(*y)).sum();
            assert!((f64::from(dot(&a, &b)) - want).abs() < 1e-3, "n = {n}");
        }
    }

    #[test]
    fn integer_dot_products_equal_a_plain_sum_on_every_instruction_set() {
        // Lengths around one chunk of 16, the half chunk of 8 and the default 248; codes up to 255.
        let mut next = uniform(0x0123_4567_89ab_cdef);
        for dims in [1usize, 7, 8, 9, 15, 16, 17, 24, 31, 248, 250, 600] {
            let y: Vec<f32> = (0..dims).map(|_| (-1.0 + 2.0 * next()) as f32).collect();
            let (low, step) = (vec![0.0f32; dims], vec![0.01f32; dims]);
            let q = CompactQuery::new(&y, &low, &step, 0.0);
            let weights: Vec<i64> = q
                .chunks
                .iter()
                .flat_map(|[lo, hi]| lo.to_array().into_iter().chain(hi.to_array()))
                .chain(q.tail.iter().copied())
                .map(i64::from)
                .collect();
            assert_eq!(weights.len(), dims);
            for k in 0..20 {
                let codes: Vec<u8> =
                    (0..dims).map(|d| if k == 0 { 255 } else { (256.0 * next()) as u8 ^ (d as u8 & 1) }).collect();
                let want: i64 = codes.iter().zip(&weights).map(|(&c, &w)| i64::from(c) * w).sum();
                assert_eq!(i64::from(q.int_dot(&codes)), want, "dims {dims}");
                #[cfg(target_arch = "x86_64")]
                if let Some(simd) = pulp::x86::V3::try_new() {
                    assert_eq!(i64::from(q.int_dot_avx2(simd, &codes)), want, "dims {dims}, AVX2");
                    let other: Vec<u8> = codes.iter().rev().copied().collect();
                    let want_other: i64 = other.iter().zip(&weights).map(|(&c, &w)| i64::from(c) * w).sum();
                    let pair = q.int_dot2_avx2(simd, &codes, &other).map(i64::from);
                    assert_eq!(pair, [want, want_other], "dims {dims}, AVX2, two entries");
                }
            }
        }
    }

    #[test]
    fn compact_distances_match_the_direct_formula_within_their_bound() {
        // Pseudo-random codes, steps and projections; the direct formula in f64 is the reference.
        let mut next = uniform(0x2545_f491_4f6c_dd1d);
        for dims in [1usize, 7, 16, 31, 248, 600] {
            let n = 50;
            let step: Vec<f32> = (0..dims).map(|_| (0.001 + 0.01 * next()) as f32).collect();
            let low: Vec<f32> = (0..dims).map(|_| (-1.0 + 0.2 * next()) as f32).collect();
            let codes: Vec<u8> = (0..n * dims).map(|_| (256.0 * next()) as u8).collect();
            let residual: Vec<f32> = (0..n).map(|_| (0.1 * next()) as f32).collect();
            let energy: Vec<f32> =
                (0..n).map(|i| entry_energy(&codes[i * dims..(i + 1) * dims], &step, residual[i])).collect();
            let y: Vec<f32> = (0..dims).map(|_| (-1.0 + 2.0 * next()) as f32).collect();
            let q = CompactQuery::new(&y, &low, &step, 0.05);
            let mut tops = [TopK::new(n)];
            compact_scan(&codes, &energy, max_abs(&energy), std::slice::from_ref(&q), None, &mut tops);
            let [top] = tops;
            for m in top.into_sorted() {
                let i = m.entry;
                let direct: f64 = (0..dims)
                    .map(|d| {
                        let v =
                            f64::from(y[d]) - f64::from(low[d]) - f64::from(step[d]) * f64::from(codes[i * dims + d]);
                        v * v
                    })
                    .sum::<f64>()
                    + f64::from(residual[i])
                    + 0.05;
                let got = f64::from(m.distance).powi(2);
                // f32 sums of up to 600 terms of size ≲ base: relative error well under 1e-4.
                let bound = 1e-4 * (direct + f64::from(q.base) + f64::from(energy[i]));
                assert!((got - direct).abs() <= bound, "dims {dims}, entry {i}: {got} vs {direct} (bound {bound})");
            }
        }
    }

    #[test]
    fn integer_scan_returns_exactly_the_f32_top_k() {
        // The reference: every entry scored with the f32 formula, sorted by (distance, index).
        let mut next = uniform(0x9e37_79b9_7f4a_7c15);
        // The last case has one weight 10³ times the others, which then round to almost nothing:
        // the integer distances barely see them and only the f32 pass can order those entries.
        for (dims, spread, dominant) in [
            (1usize, 1.0, false),
            (7, 1.0, false),
            (16, 1.0, false),
            (31, 0.5, false),
            (248, 1.0, false),
            (600, 40.0, false),
            (40, 1.0, true),
        ] {
            // Counts that leave entries over: the scan pairs entries from the four quarters.
            let n = 400 + dims % 4;
            let step: Vec<f32> = (0..dims).map(|_| (0.001 + 0.01 * next()) as f32).collect();
            let low: Vec<f32> = (0..dims).map(|_| (-1.0 + 0.2 * next()) as f32).collect();
            // Half the entries are near-copies of a few others: ties and near-ties at the cut.
            let mut codes: Vec<u8> = (0..n * dims).map(|_| (256.0 * next()) as u8).collect();
            for i in n / 2..n {
                let from = (i % 5) * dims;
                for d in 0..dims {
                    codes[i * dims + d] = codes[from + d];
                }
                let d = (i * 7) % dims;
                codes[i * dims + d] = codes[i * dims + d].saturating_add((i % 3) as u8);
            }
            let energy: Vec<f32> =
                (0..n).map(|i| entry_energy(&codes[i * dims..(i + 1) * dims], &step, 0.01)).collect();
            // Queries far from everything, and queries at entries 0–2 (whose near-copies then
            // tie with them to within a code step).
            let mut queries: Vec<CompactQuery> = (0..3)
                .map(|_| {
                    let mut y: Vec<f32> = (0..dims).map(|_| (spread * (-1.0 + 2.0 * next())) as f32).collect();
                    if dominant {
                        y[0] = 1e3;
                    }
                    CompactQuery::new(&y, &low, &step, 0.0)
                })
                .collect();
            // A query at code 0 of every component: no weight, all of the distance in the energies.
            queries.push(CompactQuery::new(&low, &low, &step, 0.0));
            for e in 0..3 {
                let y: Vec<f32> = (0..dims)
                    .map(|d| low[d] + step[d] * (f32::from(codes[e * dims + d]) + (0.3 * next()) as f32))
                    .collect();
                queries.push(CompactQuery::new(&y, &low, &step, 0.0));
            }
            let allowed: Vec<usize> = (0..n).filter(|i| i % 3 != 1).collect();
            for subset in [None, Some(allowed.as_slice())] {
                for k in [1usize, 10, 37] {
                    // The scan this CPU takes, and the portable one (SSE2, wasm) on any CPU.
                    let mut tops: Vec<TopK> = queries.iter().map(|_| TopK::new(k)).collect();
                    compact_scan(&codes, &energy, max_abs(&energy), &queries, subset, &mut tops);
                    let mut portable: Vec<TopK> = queries.iter().map(|_| TopK::new(k)).collect();
                    let max_energy = max_abs(&energy);
                    scan_codes(
                        &codes,
                        &energy,
                        max_energy,
                        &queries,
                        subset,
                        &mut portable,
                        CompactQuery::int_dot,
                        CompactQuery::int_dot2,
                    );
                    // And each query alone, which takes the single-query scan (four streams).
                    for (q, (fast, slow)) in queries.iter().zip(tops.iter_mut().zip(portable.iter_mut())) {
                        for (top, portable) in [(fast, false), (slow, true)] {
                            let mut alone = [TopK::new(k)];
                            let one = core::slice::from_ref(q);
                            if portable {
                                scan_codes(
                                    &codes,
                                    &energy,
                                    max_energy,
                                    one,
                                    subset,
                                    &mut alone,
                                    CompactQuery::int_dot,
                                    CompactQuery::int_dot2,
                                );
                            } else {
                                compact_scan(&codes, &energy, max_energy, one, subset, &mut alone);
                            }
                            let [alone] = alone;
                            let (got, batch) = (alone.into_sorted(), top.clone().into_sorted());
                            assert_eq!(got, batch, "dims {dims}, k {k}: alone and in a batch");
                        }
                    }
                    for (q, top) in queries.iter().chain(&queries).zip(tops.into_iter().chain(portable)) {
                        let mut want: Vec<(f32, usize)> = subset
                            .map_or_else(|| (0..n).collect(), |s| s.to_vec())
                            .into_iter()
                            .map(|i| (q.distance(energy[i], &codes[i * dims..(i + 1) * dims]), i))
                            .collect();
                        want.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                        let want: Vec<usize> = want.iter().take(k).map(|w| w.1).collect();
                        let got: Vec<usize> = top.into_sorted().iter().map(|m| m.entry).collect();
                        assert_eq!(got, want, "dims {dims}, k {k}, subset {}", subset.is_some());
                    }
                }
            }
        }
    }

    #[test]
    fn integer_dot_never_overflows_and_stays_within_its_slack() {
        // Every code 255 and every weight at the same sign and size: the largest sums possible.
        for dims in [16usize, 600, 4096] {
            let step = vec![1.0f32; dims];
            let low = vec![0.0f32; dims];
            let y = vec![3.0f32; dims];
            let q = CompactQuery::new(&y, &low, &step, 0.0);
            let codes = vec![255u8; dims];
            let exact = 255.0 * 3.0 * dims as f64;
            let got = f64::from(q.scale) * f64::from(q.int_dot(&codes));
            assert!((got - exact).abs() <= f64::from(q.slack), "dims {dims}: {got} vs {exact}");
        }
    }

    #[test]
    fn top_k_keeps_the_smallest_in_order() {
        let mut t = TopK::new(3);
        for (i, d) in [5.0, 1.0, 4.0, 0.5, 9.0, 1.0].iter().enumerate() {
            t.offer(*d, i);
        }
        let got: Vec<usize> = t.into_sorted().iter().map(|m| m.entry).collect();
        assert_eq!(got, vec![3, 1, 5]);
    }
}
