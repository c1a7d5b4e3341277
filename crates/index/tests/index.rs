//! The map against a naive reference search, the compact store against the exact one, and the
//! file format against truncation, corruption and foreign files.

#![allow(clippy::unwrap_used)]

mod support;

use mmplace_index::{CompactParams, IndexError, MapIndex, Place, Pose};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use support::{gauss, normalise, trajectory};

fn place(i: usize) -> Place {
    Place {
        pose: Pose::new(i as f64 * 0.5, (i % 7) as f64, (i * 3 % 360) as f64),
        frame: i as u32,
        sequence: format!("sequence{}", i % 3),
    }
}

fn noisy(v: &[f32], dim: usize, sigma: f32, seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    v.chunks(dim)
        .flat_map(|row| {
            let mut r: Vec<f32> = row.iter().map(|x| (x + sigma * gauss(&mut rng)).max(0.0)).collect();
            normalise(&mut r);
            r
        })
        .collect()
}

fn build(data: &[f32], dim: usize) -> MapIndex {
    let mut m = MapIndex::new(dim).unwrap();
    for (i, d) in data.chunks(dim).enumerate() {
        m.add(d, place(i)).unwrap();
    }
    m
}

fn naive(data: &[f32], dim: usize, q: &[f32], k: usize) -> Vec<usize> {
    let mut d: Vec<(f64, usize)> = data
        .chunks(dim)
        .enumerate()
        .map(|(i, x)| (x.iter().zip(q).map(|(a, b)| f64::from(a - b).powi(2)).sum::<f64>(), i))
        .collect();
    d.sort_by(|a, b| a.0.total_cmp(&b.0));
    d.into_iter().take(k).map(|p| p.1).collect()
}

#[test]
fn exact_search_matches_a_naive_scan() {
    let dim = 37; // not a multiple of the SIMD lane count
    let data = trajectory(300, dim, 1);
    let map = build(&data, dim);
    let queries = noisy(&data[..20 * dim], dim, 0.05, 2);
    let batch = map.search_batch(&queries, 20, 5).unwrap();
    for (qi, q) in queries.chunks(dim).enumerate() {
        let want = naive(&data, dim, q, 5);
        let got: Vec<usize> = map.search(q, 5).unwrap().iter().map(|m| m.entry).collect();
        assert_eq!(got, want, "query {qi}");
        assert_eq!(batch[qi].iter().map(|m| m.entry).collect::<Vec<_>>(), want);
        let d0 = q.iter().zip(&data[want[0] * dim..]).map(|(a, b)| (a - b).powi(2)).sum::<f32>().sqrt();
        assert!((batch[qi][0].distance - d0).abs() < 1e-4);
    }
}

#[test]
fn search_near_only_returns_entries_within_the_radius() {
    let dim = 16;
    let data = trajectory(200, dim, 3);
    let map = build(&data, dim);
    let q = &data[150 * dim..151 * dim];
    let hits = map.search_near(q, 10, Pose::new(20.0, 3.0, 0.0), 5.0).unwrap();
    assert!(!hits.is_empty());
    for h in &hits {
        let p = map.place(h.entry).unwrap();
        assert!(((p.pose.x_m - 20.0).powi(2) + (p.pose.y_m - 3.0).powi(2)).sqrt() <= 5.0);
    }
    // Entry 150 lies at x = 75: outside the prior, so it is not returned even though it is exact.
    assert!(hits.iter().all(|h| h.entry != 150));
    assert_eq!(map.search_near(q, 1, Pose::new(75.0, 150.0 % 7.0, 0.0), 0.1).unwrap()[0].entry, 150);
}

#[test]
fn compact_store_keeps_exact_recall_on_trajectory_descriptors() {
    let dim = 1024;
    let n = 1500;
    let data = trajectory(n, dim, 4);
    let map = build(&data, dim);
    let compact = map.compact(CompactParams { dims: 248, seed: 1 }).unwrap();
    assert_eq!(compact.bytes_per_entry(), 252);
    let queries = noisy(&data, dim, 0.02, 5);
    let (mut exact_hits, mut compact_hits) = (0, 0);
    for (i, q) in queries.chunks(dim).enumerate().step_by(5) {
        let e = map.search(q, 1).unwrap()[0].entry;
        let c = compact.search(q, 1).unwrap()[0].entry;
        // Place recall: the top match within 2 frames of the query's own.
        exact_hits += usize::from(e.abs_diff(i) <= 2);
        compact_hits += usize::from(c.abs_diff(i) <= 2);
    }
    let total = n / 5;
    assert!(exact_hits as f64 / total as f64 > 0.9, "exact {exact_hits}/{total}");
    assert!(compact_hits + total / 100 >= exact_hits, "compact {compact_hits} vs exact {exact_hits} of {total}");
    // Distances approximate the exact ones (the residual term assumes uncorrelated residuals,
    // so near neighbours come out somewhat far).
    let q = &queries[..dim];
    let (e, c) = (map.search(q, 1).unwrap()[0], compact.search(q, 1).unwrap()[0]);
    assert!((e.distance - c.distance).abs() < 0.15 * e.distance.max(0.1), "{e:?} vs {c:?}");
}

#[test]
fn compact_maps_grow_with_the_learned_basis() {
    let dim = 64;
    let data = trajectory(400, dim, 6);
    let mut compact = build(&data[..200 * dim], dim).compact(CompactParams { dims: 32, seed: 2 }).unwrap();
    for (i, d) in data[200 * dim..].chunks(dim).enumerate() {
        compact.add(d, place(200 + i)).unwrap();
    }
    assert_eq!(compact.len(), 400);
    let hit = compact.search(&data[350 * dim..351 * dim], 1).unwrap()[0].entry;
    assert!(hit.abs_diff(350) <= 2, "{hit}");
}

#[test]
fn bad_descriptors_are_refused() {
    let mut map = MapIndex::new(4).unwrap();
    assert_eq!(map.add(&[1.0, 2.0], place(0)).unwrap_err(), IndexError::DimensionMismatch { expected: 4, got: 2 });
    assert!(matches!(
        map.add(&[1.0, f32::NAN, 0.0, 0.0], place(0)).unwrap_err(),
        IndexError::NotFinite { index: 1, value } if value.is_nan()
    ));
    map.add(&[1.0, 0.0, 0.0, 0.0], place(0)).unwrap();
    assert!(map.search(&[1.0, 0.0, f32::INFINITY, 0.0], 1).is_err());
    assert!(map.compact(CompactParams::default()).is_err()); // one entry
    assert!(MapIndex::new(0).is_err());
}

#[test]
fn files_round_trip_and_damage_is_refused() {
    let dim = 24;
    let data = trajectory(60, dim, 7);
    let exact = build(&data, dim);
    let compact = exact.compact(CompactParams { dims: 8, seed: 3 }).unwrap();
    for map in [&exact, &compact] {
        let bytes = map.to_bytes();
        let back = MapIndex::from_bytes(&bytes).unwrap();
        assert_eq!(&back, map);
        let q = &data[10 * dim..11 * dim];
        assert_eq!(back.search(q, 3).unwrap(), map.search(q, 3).unwrap());
        for cut in [0, 7, 8, 19, 20, 40, bytes.len() / 2, bytes.len() - 5, bytes.len() - 1] {
            assert!(MapIndex::from_bytes(&bytes[..cut]).is_err(), "cut at {cut}");
        }
        for at in [9, 30, bytes.len() / 3, bytes.len() - 2] {
            let mut bad = bytes.clone();
            bad[at] ^= 0x41;
            let e = MapIndex::from_bytes(&bad).unwrap_err().to_string();
            assert!(e.contains("checksum") || e.contains("magic"), "{e}");
        }
    }
    assert_eq!(
        MapIndex::from_bytes(b"\x89PNG\r\n\x1a\n0000000000000").unwrap_err(),
        IndexError::Format("not an mmplace map (bad magic)".into())
    );
}

#[test]
fn a_newer_version_is_refused_by_name() {
    let map = build(&trajectory(5, 8, 8), 8);
    let mut bytes = map.to_bytes();
    bytes[8] = 2;
    let body = bytes.len() - 4;
    let crc = crc32(&bytes[..body]);
    bytes[body..].copy_from_slice(&crc.to_le_bytes());
    assert_eq!(
        MapIndex::from_bytes(&bytes).unwrap_err(),
        IndexError::Format("format version 2; this build reads version 1".into())
    );
}

/// Bitwise CRC-32 (IEEE), written from the definition.
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in bytes {
        c ^= u32::from(b);
        for _ in 0..8 {
            c = if c & 1 != 0 { (c >> 1) ^ 0xEDB8_8320 } else { c >> 1 };
        }
    }
    !c
}

proptest! {
    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let _ = MapIndex::from_bytes(&bytes);
        let mut framed = b"MMPMAP\r\n".to_vec();
        framed.extend_from_slice(&bytes);
        let _ = MapIndex::from_bytes(&framed);
    }
}

#[test]
fn descriptors_come_back_as_added_or_decoded_within_half_a_code() {
    // Points on a planted 5-d subspace of R^48: a 5-component compact map loses only the
    // rounding of each code, at most half a step, and a step is a component's range / 255.
    let (n, dim) = (300, 48);
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let basis: Vec<Vec<f32>> = (0..5).map(|_| (0..dim).map(|_| gauss(&mut rng)).collect()).collect();
    let data: Vec<f32> = (0..n)
        .flat_map(|_| {
            let c: Vec<f32> = (0..5).map(|_| gauss(&mut rng)).collect();
            (0..dim).map(|j| 0.5 + (0..5).map(|k| c[k] * basis[k][j]).sum::<f32>()).collect::<Vec<_>>()
        })
        .collect();
    let exact = build(&data, dim);
    for (i, row) in data.chunks(dim).enumerate() {
        assert_eq!(exact.descriptor(i).unwrap(), row, "entry {i}");
    }
    assert_eq!(exact.descriptor(n), None);
    let compact = exact.compact(CompactParams { dims: 5, seed: 3 }).unwrap();
    let mean: Vec<f64> = (0..dim).map(|j| data.chunks(dim).map(|r| f64::from(r[j])).sum::<f64>() / n as f64).collect();
    // Every component's range is at most twice the largest distance from the mean.
    let radius = data
        .chunks(dim)
        .map(|r| r.iter().zip(&mean).map(|(&x, m)| (f64::from(x) - m).powi(2)).sum::<f64>().sqrt())
        .fold(0.0, f64::max);
    let bound = (5.0f64).sqrt() * 2.0 * radius / 255.0 / 2.0 + 1e-3;
    for (i, row) in data.chunks(dim).enumerate() {
        let back = compact.descriptor(i).unwrap();
        let err = row.iter().zip(&back).map(|(&a, &b)| f64::from(a - b).powi(2)).sum::<f64>().sqrt();
        assert!(err <= bound, "entry {i}: {err} from the original (bound {bound})");
    }
}
