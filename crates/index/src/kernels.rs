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

/// Scan 8-bit PCA codes with the query's f32 projection `y` (asymmetric distance), adding
/// the dropped residual energy of both sides.
#[allow(clippy::too_many_arguments)]
pub fn compact_scan(
    codes: &[u8],
    low: &[f32],
    step: &[f32],
    residual: &[f32],
    y: &[f32],
    query_residual: f32,
    allowed: Option<&[usize]>,
    top: &mut TopK,
) {
    let dims = y.len();
    // ‖y − (low + step·c)‖² = Σ (t − step·c)² with t = y − low.
    let t: Vec<f32> = y.iter().zip(low).map(|(a, b)| a - b).collect();
    let mut score = |i: usize| {
        let c = &codes[i * dims..(i + 1) * dims];
        let mut acc = [0.0f32; LANES];
        let (cc, ct, cs) = (c.chunks_exact(LANES), t.chunks_exact(LANES), step.chunks_exact(LANES));
        let tail: f32 = cc
            .remainder()
            .iter()
            .zip(ct.remainder())
            .zip(cs.remainder())
            .map(|((&ci, &ti), &si)| (ti - si * f32::from(ci)).powi(2))
            .sum();
        for ((c8, t8), s8) in cc.zip(ct).zip(cs) {
            for l in 0..LANES {
                let d = t8[l] - s8[l] * f32::from(c8[l]);
                acc[l] += d * d;
            }
        }
        top.offer(acc.iter().sum::<f32>() + tail + residual[i] + query_residual, i);
    };
    match allowed {
        Some(list) => list.iter().for_each(|&i| score(i)),
        None => (0..residual.len()).for_each(&mut score),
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
    fn top_k_keeps_the_smallest_in_order() {
        let mut t = TopK::new(3);
        for (i, d) in [5.0, 1.0, 4.0, 0.5, 9.0, 1.0].iter().enumerate() {
            t.offer(*d, i);
        }
        let got: Vec<usize> = t.into_sorted().iter().map(|m| m.entry).collect();
        assert_eq!(got, vec![3, 1, 5]);
    }
}
