//! The inner loops: squared norms and dot products in 8 independent lanes (so the compiler
//! emits SIMD, native and wasm `simd128` alike), blocked scans and a bounded top-K.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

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
/// of the codes with `a` — a widening conversion and one multiply-add per code, where the
/// direct form needs a conversion, two multiplies, a subtraction and an add.
#[derive(Debug, Clone)]
pub struct CompactQuery {
    weights: Vec<f32>,
    base: f32,
}

impl CompactQuery {
    /// Prepare projection `y` (with its dropped residual energy `query_residual`).
    pub fn new(y: &[f32], low: &[f32], step: &[f32], query_residual: f32) -> Self {
        let t: Vec<f64> = y.iter().zip(low).map(|(&v, &l)| f64::from(v) - f64::from(l)).collect();
        let weights = t.iter().zip(step).map(|(&t, &s)| (t * f64::from(s)) as f32).collect();
        let base = t.iter().map(|t| t * t).sum::<f64>() + f64::from(query_residual);
        CompactQuery { weights, base: base as f32 }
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

/// Scan 8-bit PCA codes (`dims` per entry, with their [`entry_energy`]) for every query of the
/// batch: each entry's codes are read once and scored against all queries while in cache.
pub fn compact_scan(
    codes: &[u8],
    energy: &[f32],
    queries: &[CompactQuery],
    allowed: Option<&[usize]>,
    tops: &mut [TopK],
) {
    let Some(first) = queries.first() else { return };
    let dims = first.weights.len();
    let mut score = |i: usize| {
        let c = &codes[i * dims..(i + 1) * dims];
        for (q, top) in queries.iter().zip(tops.iter_mut()) {
            let d = q.base + energy[i] - 2.0 * dot_u8_f32(c, &q.weights);
            top.offer(d, i);
        }
    };
    match allowed {
        Some(list) => list.iter().for_each(|&i| score(i)),
        None => (0..energy.len()).for_each(&mut score),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn compact_distances_match_the_direct_formula_within_their_bound() {
        // Pseudo-random codes, steps and projections; the direct formula in f64 is the reference.
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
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
            compact_scan(&codes, &energy, std::slice::from_ref(&q), None, &mut tops);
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
    fn top_k_keeps_the_smallest_in_order() {
        let mut t = TopK::new(3);
        for (i, d) in [5.0, 1.0, 4.0, 0.5, 9.0, 1.0].iter().enumerate() {
            t.offer(*d, i);
        }
        let got: Vec<usize> = t.into_sorted().iter().map(|m| m.entry).collect();
        assert_eq!(got, vec![3, 1, 5]);
    }
}
