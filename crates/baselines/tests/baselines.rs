//! ScanContext is blind to a rotation by whole sectors, M2DP to any rotation and translation,
//! and the point-cloud image puts a point where the heatmap grid has it.

use mmplace_baselines::BaselineError;
use mmplace_baselines::m2dp::{DIM, m2dp};
use mmplace_baselines::pc_image::PcImageGrid;
use mmplace_baselines::scancontext::{ScanContext, ScanContextIndex, ScanContextParams};
use mmplace_core::pointcloud::Point;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn point(x: f64, y: f64) -> Point {
    Point { x_m: x as f32, y_m: y as f32, velocity_m_per_s: 0.0, snr: 1.0 }
}

/// Points in polar coordinates (range m, azimuth °).
fn polar(r: f64, deg: f64) -> Point {
    let t = deg.to_radians();
    point(r * t.cos(), r * t.sin())
}

/// A scene: points at random ranges, each at a sector's centre ± 2° (6° sectors), so a turn by
/// whole sectors moves every point by whole sectors and no point sits on a bin edge.
fn sector_scene(seed: u64, n: usize) -> Vec<(f64, f64)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            (rng.random_range(1.3..49.0), rng.random_range(0..60) as f64 * 6.0 + 3.0 + rng.random_range(-2.0..2.0))
        })
        .collect()
}

#[test]
fn scancontext_distance_is_zero_under_a_rotation_by_whole_sectors() {
    let params = ScanContextParams::new(50.0);
    let scene = sector_scene(1, 150);
    let base: Vec<Point> = scene.iter().map(|&(r, d)| polar(r, d)).collect();
    let a = ScanContext::new(&base, &params).expect("sc");
    for k in [1usize, 7, 23, 59] {
        let turned: Vec<Point> = scene.iter().map(|&(r, d)| polar(r, d + 6.0 * k as f64)).collect();
        let b = ScanContext::new(&turned, &params).expect("sc");
        assert_ne!(a.matrix, b.matrix, "a turn by {k} sectors changes the matrix");
        let (d, shift) = b.distance(&a, params.search_ratio).expect("distance");
        assert!(d.abs() < 1e-6, "turned by {k} sectors: distance {d}");
        assert_eq!(shift, k, "the shift found is the turn");
        // The ring key does not see the turn at all.
        assert_eq!(a.ring_key, b.ring_key);
    }
    // Another scene is far.
    let other: Vec<Point> = sector_scene(2, 150).iter().map(|&(r, d)| polar(r, d)).collect();
    let c = ScanContext::new(&other, &params).expect("sc");
    assert!(c.distance(&a, params.search_ratio).expect("distance").0 > 0.2);
}

#[test]
fn scancontext_bins_and_distance_by_hand() {
    // 2 rings × 4 sectors over 10 m: (3 m, 45°) → ring 0 sector 0; (7 m, 100°) → ring 1, sector 1;
    // (12 m) is beyond the radius.
    let params = ScanContextParams { rings: 2, sectors: 4, max_radius_m: 10.0, search_ratio: 0.0, candidates: 5 };
    let sc = ScanContext::new(&[polar(3.0, 45.0), polar(7.0, 100.0), polar(12.0, 200.0)], &params).expect("sc");
    assert_eq!(sc.matrix, vec![1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
    assert_eq!(sc.ring_key, vec![0.25, 0.25]);
    // Against a cloud with only the first point: the one shared column is identical → 0; the
    // second column is empty in it and does not count.
    let one = ScanContext::new(&[polar(3.0, 45.0)], &params).expect("sc");
    assert_eq!(sc.distance(&one, 0.0).expect("d").0, 0.0);
    // Nothing in common at any searched shift: distance 1, no division by zero.
    let empty = ScanContext::new(&[], &params).expect("sc");
    assert_eq!(sc.distance(&empty, 0.0).expect("d").0, 1.0);
}

#[test]
fn scancontext_index_finds_the_turned_scene_among_others() {
    let params = ScanContextParams::new(50.0);
    let mut index = ScanContextIndex::new();
    for seed in 10..40 {
        let pts: Vec<Point> = sector_scene(seed, 120).iter().map(|&(r, d)| polar(r, d)).collect();
        index.add(ScanContext::new(&pts, &params).expect("sc")).expect("add");
    }
    let query: Vec<Point> = sector_scene(25, 120).iter().map(|&(r, d)| polar(r, d + 18.0)).collect();
    let ranked = index.search(&ScanContext::new(&query, &params).expect("sc"), &params).expect("search");
    assert_eq!(ranked.len(), 20);
    assert_eq!(ranked[0].0, 15);
    assert!(ranked[0].1 < 1e-6 && ranked[1].1 > 0.1, "{:?}", &ranked[..2]);
}

fn random_cloud(seed: u64, n: usize) -> Vec<(f64, f64)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // A wedge in front of a radar: skewed along both axes, as real clouds are.
    (0..n)
        .map(|_| {
            let r: f64 = 2.0 + 40.0 * rng.random::<f64>().powi(2);
            let t: f64 = rng.random_range(-70f64..50.0).to_radians();
            (r * t.cos(), r * t.sin())
        })
        .collect()
}

fn l2(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f32>().sqrt()
}

#[test]
fn m2dp_is_unchanged_by_rotation_and_translation() {
    let cloud = random_cloud(3, 400);
    let base: Vec<Point> = cloud.iter().map(|&(x, y)| point(x, y)).collect();
    let d0 = m2dp(&base).expect("m2dp");
    assert_eq!(d0.len(), DIM);
    assert_eq!(DIM, 192);
    assert!((d0.iter().map(|x| x * x).sum::<f32>() - 2.0).abs() < 1e-4, "two unit singular vectors");
    for (deg, tx, ty) in [(37.0f64, 5.0, -3.0), (180.0, 0.0, 0.0), (-121.0, -40.0, 12.5), (90.0, 1e3, 1e3)] {
        let (s, c) = deg.to_radians().sin_cos();
        let moved: Vec<Point> = cloud.iter().map(|&(x, y)| point(x * c - y * s + tx, x * s + y * c + ty)).collect();
        let d = m2dp(&moved).expect("m2dp");
        assert!(l2(&d0, &d) < 2e-3, "rotated {deg}°, moved ({tx}, {ty}): L2 {}", l2(&d0, &d));
    }
    // A mirror image is a different place: M2DP is not blind to it.
    let mirrored: Vec<Point> = cloud.iter().map(|&(x, y)| point(x, -y)).collect();
    assert!(l2(&d0, &m2dp(&mirrored).expect("m2dp")) > 0.02);
    let other: Vec<Point> = random_cloud(4, 400).iter().map(|&(x, y)| point(x, y)).collect();
    assert!(l2(&d0, &m2dp(&other).expect("m2dp")) > 0.02);
}

#[test]
fn m2dp_refuses_empty_and_non_finite_clouds() {
    assert!(matches!(m2dp(&[]), Err(BaselineError::Parameters { method: "M2DP", .. })));
    assert!(matches!(m2dp(&[point(1.0, 2.0), point(f64::NAN, 0.0)]), Err(BaselineError::NotFinite { index: 1, .. })));
    let bad = ScanContextParams { rings: 0, ..ScanContextParams::new(50.0) };
    assert!(matches!(
        ScanContext::new(&[point(1.0, 1.0)], &bad),
        Err(BaselineError::Parameters { method: "ScanContext", .. })
    ));
}

#[test]
fn pc_image_puts_a_point_in_its_heatmap_cell() {
    let grid = PcImageGrid { angle_bins: 32, range_bins: 512, range_spacing_m: 0.05 };
    let mut img = Vec::new();
    // sin θ = 0.25 → row 16 − 0.25·16 = 12; 10 m → column 200. Behind the radar: dropped.
    grid.render(&[polar(10.0, 0.25f64.asin().to_degrees()), point(-3.0, 1.0), polar(40.0, 0.0)], &mut img)
        .expect("render");
    let hot: Vec<usize> = img.iter().enumerate().filter(|p| *p.1 > 0.0).map(|p| p.0).collect();
    assert_eq!(hot, vec![12 * 512 + 200]);
}
