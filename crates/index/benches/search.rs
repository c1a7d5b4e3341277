//! Query time per descriptor, one thread, for 10k and 100k entries, exact and compact, with
//! trajectory-like synthetic descriptors (2048-d default encoder, 6144-d paper encoder; 512-d
//! the earlier default).
//!
//! `cargo bench -p mmplace-index --bench search` (set `MMPLACE_BENCH_QUICK=1` to skip 100k,
//! `MMPLACE_BENCH_1M=1` to add 1M entries: compact only, since the exact store of 1M 2048-d
//! descriptors is 8 GB; its rows give the memory it would take).
//! Prints the median of 5 runs of 64 queries and the spread, one query at a time and 16 at
//! once (each entry read once per batch), with the store's bytes per query over the time.

use std::hint::black_box;
use std::time::Instant;

use mmplace_index::{CompactParams, MapIndex, Place, Pose};

#[path = "../tests/support/mod.rs"]
mod support;
use support::{Walk, trajectory};

/// ms per query (median, min, max of 5 runs), one query at a time or `batch` at once.
fn time_queries(map: &MapIndex, queries: &[f32], dim: usize, batch: usize) -> (f64, f64, f64) {
    let mut runs = Vec::new();
    let n = queries.len() / dim;
    for _ in 0..5 {
        let t = Instant::now();
        for q in queries.chunks(dim * batch) {
            black_box(map.search_batch(q, q.len() / dim, 10).expect("search"));
        }
        runs.push(t.elapsed().as_secs_f64() * 1e3 / n as f64);
    }
    runs.sort_by(f64::total_cmp);
    (runs[2], runs[0], runs[4])
}

fn main() {
    let quick = std::env::var("MMPLACE_BENCH_QUICK").is_ok();
    let million = std::env::var("MMPLACE_BENCH_1M").is_ok();
    let sizes: &[usize] = match (quick, million) {
        (true, _) => &[10_000],
        (false, false) => &[10_000, 100_000],
        (false, true) => &[10_000, 100_000, 1_000_000],
    };
    println!(
        "| dim | entries | store | bytes/entry | store MB | queries at once | ms/query (median) | spread | GB/s scanned |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    // MMPLACE_BENCH_DIMS=2048 (comma-separated) times those only.
    let dims: Vec<usize> = std::env::var("MMPLACE_BENCH_DIMS")
        .ok()
        .map(|v| v.split(',').filter_map(|d| d.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![512, 2048, 6144]);
    for &dim in &dims {
        for &n in sizes {
            // The compact basis is learned on the first 10k entries; the rest are added to it,
            // as a map that grows while driving.
            let learn = n.min(10_000);
            // Past 100k only the compact store is built (the f32 one would not fit in memory).
            let keep_exact = n <= 100_000;
            let mut walk = Walk::new(dim, 1);
            let mut exact = MapIndex::new(dim).expect("map");
            for (i, d) in walk.by_ref().take(learn).enumerate() {
                exact
                    .add(&d, Place { pose: Pose::new(i as f64, 0.0, 0.0), frame: i as u32, sequence: "s".into() })
                    .expect("add");
            }
            let t = Instant::now();
            let mut compact = exact.compact(CompactParams::default()).expect("compact");
            let learn_s = t.elapsed().as_secs_f64();
            for (i, d) in walk.take(n - learn).enumerate().map(|(i, d)| (i + learn, d)) {
                let p = Place { pose: Pose::new(i as f64, 0.0, 0.0), frame: i as u32, sequence: "s".into() };
                if keep_exact {
                    exact.add(&d, p.clone()).expect("add");
                }
                compact.add(&d, p).expect("add");
            }
            let queries = trajectory(64, dim, 2);
            let stores: Vec<(&str, &MapIndex)> =
                if keep_exact { vec![("exact", &exact), ("compact", &compact)] } else { vec![("compact", &compact)] };
            if !keep_exact {
                println!(
                    "| {dim} | {n} | exact | {} | {:.0} | | not run (memory) | | |",
                    4 * dim + 4,
                    (n * (4 * dim + 4)) as f64 / 1e6
                );
            }
            for (name, map) in stores {
                for batch in [1usize, 16] {
                    let (median, lo, hi) = time_queries(map, &queries, dim, batch);
                    // The store's bytes read once per batch.
                    let bytes = n * map.bytes_per_entry();
                    let gbs = bytes as f64 / batch as f64 / (median * 1e-3) / 1e9;
                    println!(
                        "| {dim} | {n} | {name} | {} | {:.0} | {batch} | {median:.3} | {lo:.3}–{hi:.3} | {gbs:.1} |",
                        map.bytes_per_entry(),
                        bytes as f64 / 1e6
                    );
                }
            }
            eprintln!("(learning the compact basis on {learn} × {dim}: {learn_s:.1} s)");
        }
    }
}
