//! Triplet mining as in the authors' code: the positive nearest in feature space among database
//! frames within 3 m, and up to 10 hard negatives beyond 18 m taken from 1000 random candidates
//! plus the query's earlier hard negatives; a query with no violating negative is skipped.

use rand::Rng;
use rand::seq::index::sample;
use serde::{Deserialize, Serialize};

/// Mining parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MiningConfig {
    /// Database frames within this distance (m, x–y) are positives.
    pub positive_radius_m: f64,
    /// Database frames beyond this distance (m) may be negatives.
    pub negative_radius_m: f64,
    /// Random negative candidates per query and epoch.
    pub candidates: usize,
    /// Hard negatives kept per triplet.
    pub negatives: usize,
    /// Triplet margin on Euclidean feature distance.
    pub margin: f32,
}

impl Default for MiningConfig {
    fn default() -> Self {
        MiningConfig {
            positive_radius_m: 3.0,
            negative_radius_m: 18.0,
            candidates: 1000,
            negatives: 10,
            margin: 0.05f32.sqrt(),
        }
    }
}

/// A mined triplet, as indices into the database.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Triplet {
    /// The query (index into the query set).
    pub query: usize,
    /// The positive.
    pub positive: usize,
    /// The hard negatives, hardest first.
    pub negatives: Vec<usize>,
}

/// Frames of `database` within `radius` of `at` (x–y only).
pub fn within(database: &[[f64; 2]], at: [f64; 2], radius: f64) -> Vec<usize> {
    let r2 = radius * radius;
    (0..database.len()).filter(|&i| dist2(database[i], at) <= r2).collect()
}

/// Frames of `database` farther than `radius` from `at`.
pub fn beyond(database: &[[f64; 2]], at: [f64; 2], radius: f64) -> Vec<usize> {
    let r2 = radius * radius;
    (0..database.len()).filter(|&i| dist2(database[i], at) > r2).collect()
}

fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}

/// Euclidean distance between two descriptors.
pub fn feature_distance(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f32>().sqrt()
}

/// Mine one triplet for `query` from the feature cache.
///
/// `positives` and `pool` are the database frames within the positive radius and beyond the
/// negative radius; `previous` the query's hard negatives of the last epoch. Returns `None`
/// when there is no positive or no negative violates the margin.
#[allow(clippy::too_many_arguments)]
pub fn mine(
    config: &MiningConfig,
    query: usize,
    query_feature: &[f32],
    database_features: &[f32],
    dim: usize,
    positives: &[usize],
    pool: &[usize],
    previous: &[usize],
    rng: &mut impl Rng,
) -> Option<Triplet> {
    let feature = |i: usize| &database_features[i * dim..(i + 1) * dim];
    let (positive, d_pos) = positives
        .iter()
        .map(|&p| (p, feature_distance(query_feature, feature(p))))
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    if pool.is_empty() {
        return None;
    }
    let mut candidates: Vec<usize> = if pool.len() <= config.candidates {
        pool.to_vec()
    } else {
        sample(rng, pool.len(), config.candidates).into_iter().map(|k| pool[k]).collect()
    };
    candidates.extend_from_slice(previous);
    candidates.sort_unstable();
    candidates.dedup();
    let mut scored: Vec<(usize, f32)> = candidates
        .into_iter()
        .map(|n| (n, feature_distance(query_feature, feature(n))))
        .filter(|&(_, d)| d < d_pos + config.margin)
        .collect();
    if scored.is_empty() {
        return None;
    }
    scored.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    scored.truncate(config.negatives);
    Some(Triplet { query, positive, negatives: scored.into_iter().map(|(n, _)| n).collect() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn radii_split_the_database() {
        let db: Vec<[f64; 2]> = (0..40).map(|i| [i as f64, 0.0]).collect();
        assert_eq!(within(&db, [10.0, 0.0], 3.0), vec![7, 8, 9, 10, 11, 12, 13]);
        let far = beyond(&db, [10.0, 0.0], 18.0);
        assert_eq!(far, (29..40).collect::<Vec<_>>());
    }

    #[test]
    fn mining_keeps_the_nearest_positive_and_the_hardest_violating_negatives() {
        // 1-d "features": value = index / 10; query feature 0.5.
        let db: Vec<f32> = (0..30).map(|i| i as f32 / 10.0).collect();
        let config = MiningConfig { negatives: 3, candidates: 1000, margin: 0.25, ..Default::default() };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let positives = [2, 4, 9]; // distances 0.3, 0.1, 0.4 → positive 4 at 0.1
        // The far pool (features 1.0 … 2.9) has no negative with d < 0.1 + 0.25: skipped.
        let far: Vec<usize> = (10..30).collect();
        assert!(mine(&config, 7, &[0.5], &db, 1, &positives, &far, &[], &mut rng).is_none());
        let pool: Vec<usize> = vec![0, 1, 3, 5, 6, 20]; // distances 0.5, 0.4, 0.2, 0.0, 0.1, 1.5
        let t = mine(&config, 7, &[0.5], &db, 1, &positives, &pool, &[], &mut rng).unwrap();
        assert_eq!(t.positive, 4);
        assert_eq!(t.negatives, vec![5, 6, 3]);
    }

    #[test]
    fn queries_without_violation_or_positive_are_skipped() {
        let db: Vec<f32> = (0..30).map(|i| i as f32).collect();
        let config = MiningConfig::default();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        assert!(mine(&config, 0, &[0.0], &db, 1, &[0], &[20, 25], &[], &mut rng).is_none());
        assert!(mine(&config, 0, &[0.0], &db, 1, &[], &[1, 2], &[], &mut rng).is_none());
    }

    #[test]
    fn previous_hard_negatives_join_the_candidates() {
        let db: Vec<f32> = (0..2000).map(|i| if i == 1500 { 0.05 } else { 5.0 + i as f32 }).collect();
        let config = MiningConfig { candidates: 5, ..Default::default() };
        let pool: Vec<usize> = (10..2000).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        // Only the cached negative 1500 is close enough to violate; random candidates are not.
        let t = mine(&config, 0, &[0.0], &db, 1, &[0], &pool, &[1500], &mut rng).unwrap();
        assert_eq!(t.negatives, vec![1500]);
    }
}
