//! Synthetic descriptors shared by the index tests and the search benchmark.
#![allow(dead_code)]

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// Scale `v` to unit length.
pub fn normalise(v: &mut [f32]) {
    let n = v.iter().map(|x| x * x).sum::<f32>().sqrt();
    v.iter_mut().for_each(|x| *x /= n);
}

/// One standard normal sample.
pub fn gauss(rng: &mut ChaCha8Rng) -> f32 {
    StandardNormal.sample(rng)
}

/// Descriptors along a trajectory: a slowly drifting random walk (neighbouring frames look
/// alike, as encoder outputs of consecutive radar frames do), L2-normalised.
pub fn trajectory(n: usize, dim: usize, seed: u64) -> Vec<f32> {
    Walk::new(dim, seed).take(n).flatten().collect()
}

/// [`trajectory`] one descriptor at a time, for maps too big to hold as f32.
pub struct Walk {
    rng: ChaCha8Rng,
    state: Vec<f32>,
}

impl Walk {
    pub fn new(dim: usize, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let state = (0..dim).map(|_| StandardNormal.sample(&mut rng)).collect();
        Walk { rng, state }
    }
}

impl Iterator for Walk {
    type Item = Vec<f32>;

    fn next(&mut self) -> Option<Vec<f32>> {
        for s in self.state.iter_mut() {
            *s = 0.97 * *s + 0.25 * gauss(&mut self.rng);
        }
        let mut v: Vec<f32> = self.state.iter().map(|s| s.max(0.0)).collect(); // ReLU features
        normalise(&mut v);
        Some(v)
    }
}
