//! The paper's evaluation on descriptors already computed: build the map from the map frames,
//! query it with the rest, score the rankings, and keep what the pictures need.

use mmplace_core::Pose;
use mmplace_eval::{QueryOutcome, Report, report};
use mmplace_index::{MapIndex, Place};
use serde::Serialize;

use crate::Error;
use crate::map::IndexKind;

/// Matches retrieved per query (recall is reported up to @20).
pub const RETRIEVED: usize = 20;

/// One evaluation's inputs: `n·D` descriptors laid end to end with their places or poses.
#[derive(Debug, Clone, Copy)]
pub struct EvalInput<'a> {
    /// Descriptor length D.
    pub dim: usize,
    /// The map frames' descriptors.
    pub map_descriptors: &'a [f32],
    /// Where each map frame was recorded.
    pub map_places: &'a [Place],
    /// The query frames' descriptors.
    pub query_descriptors: &'a [f32],
    /// Where each query frame was recorded (ground truth).
    pub query_poses: &'a [Pose],
    /// Per query, its (lateral m, rotational °) offset from the map pass, when known.
    pub query_offsets: Option<&'a [(f64, f64)]>,
    /// Descriptors per query (1 normally): with more, `query_descriptors` holds each query's
    /// variants end to end (a panorama at several azimuth shifts, say) and a map entry ranks by
    /// its nearest variant.
    pub query_variants: usize,
}

/// The result, with what the trajectory picture draws.
#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    /// The metrics.
    pub report: Report,
    /// Map entries.
    pub map_entries: usize,
    /// Bytes of descriptor storage per entry.
    pub bytes_per_entry: usize,
    /// Map positions (x, y), m.
    #[serde(skip)]
    pub map_xy: Vec<(f64, f64)>,
    /// Queries whose top-1 match is within the radius.
    #[serde(skip)]
    pub correct_xy: Vec<(f64, f64)>,
    /// Queries whose top-1 match is not.
    #[serde(skip)]
    pub wrong_xy: Vec<(f64, f64)>,
    /// From each wrong query to its top-1 match.
    #[serde(skip)]
    pub wrong_links: Vec<((f64, f64), (f64, f64))>,
    /// How concentrated the top-1 matches are on a few map entries.
    pub hubness: Hubness,
}

/// Hub descriptors: map entries that are the top-1 match of many queries (near-empty scenes at
/// a route's ends, say). Counted over all queries and over the wrong ones.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Hubness {
    /// The most queries any one entry is the top-1 match of.
    pub max_top1_in_degree: usize,
    /// Queries whose top-1 match is wrong.
    pub wrong: usize,
    /// Distinct map entries those wrong matches point at.
    pub wrong_distinct_entries: usize,
    /// Share of the wrong matches that point at the 5 entries most pointed at.
    pub wrong_top5_share: f64,
    /// Those entries, with how many wrong matches each took, most first.
    pub wrong_hubs: Vec<(usize, usize)>,
}

impl Hubness {
    /// From each query's top-1 entry and whether it was right.
    pub fn from_top1(top1: &[(usize, bool)]) -> Self {
        let counts = |wrong_only: bool| {
            let mut c = std::collections::BTreeMap::<usize, usize>::new();
            for &(entry, correct) in top1 {
                if !(wrong_only && correct) {
                    *c.entry(entry).or_default() += 1;
                }
            }
            let mut v: Vec<(usize, usize)> = c.into_iter().collect();
            v.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
            v
        };
        let all = counts(false);
        let wrong = counts(true);
        let n_wrong: usize = wrong.iter().map(|e| e.1).sum();
        let top5: usize = wrong.iter().take(5).map(|e| e.1).sum();
        Hubness {
            max_top1_in_degree: all.first().map_or(0, |e| e.1),
            wrong: n_wrong,
            wrong_distinct_entries: wrong.len(),
            wrong_top5_share: if n_wrong == 0 { 0.0 } else { top5 as f64 / n_wrong as f64 },
            wrong_hubs: wrong.into_iter().take(5).collect(),
        }
    }
}

/// Evaluate: map from `input.map_*` in the store `index`, every query ranked, correct within
/// `radius_m` (x–y).
pub fn evaluate(input: EvalInput<'_>, index: IndexKind, radius_m: f64) -> Result<Evaluation, Error> {
    let d = input.dim;
    let v = input.query_variants;
    let sizes_fit = v > 0
        && input.map_descriptors.len() == input.map_places.len() * d
        && input.query_descriptors.len() == input.query_poses.len() * v * d
        && input.query_offsets.is_none_or(|o| o.len() == input.query_poses.len());
    if !sizes_fit {
        return Err(Error::Index(mmplace_index::IndexError::Descriptor(format!(
            "{} map values for {} places and {} query values for {} poses × {v} variants of {d}-d descriptors (offsets: {:?})",
            input.map_descriptors.len(),
            input.map_places.len(),
            input.query_descriptors.len(),
            input.query_poses.len(),
            input.query_offsets.map(<[_]>::len)
        ))));
    }
    let mut map = MapIndex::new(d)?;
    for (descriptor, place) in input.map_descriptors.chunks(d).zip(input.map_places) {
        map.add(descriptor, place.clone())?;
    }
    if let IndexKind::Compact { dims } = index {
        map = map.compact(mmplace_index::CompactParams { dims, ..Default::default() })?;
    }
    let n = input.query_poses.len();
    let all = map.search_batch(input.query_descriptors, n * v, if v == 1 { RETRIEVED } else { RETRIEVED * 2 })?;
    // Each query's variants merged: every entry at its smallest distance, nearest first.
    let results: Vec<Vec<mmplace_index::Match>> = all
        .chunks(v)
        .map(|variants| {
            let mut best = std::collections::BTreeMap::<usize, f32>::new();
            for m in variants.iter().flatten() {
                let e = best.entry(m.entry).or_insert(f32::INFINITY);
                *e = e.min(m.distance);
            }
            let mut merged: Vec<mmplace_index::Match> =
                best.into_iter().map(|(entry, distance)| mmplace_index::Match { entry, distance }).collect();
            merged.sort_by(|a, b| a.distance.total_cmp(&b.distance).then(a.entry.cmp(&b.entry)));
            merged.truncate(RETRIEVED);
            merged
        })
        .collect();
    let rankings: Vec<Vec<(usize, f32)>> =
        results.iter().map(|ms| ms.iter().map(|m| (m.entry, m.distance)).collect()).collect();
    let ranked = RankedInput {
        map_places: map.places(),
        query_poses: input.query_poses,
        query_offsets: input.query_offsets,
        rankings: &rankings,
        bytes_per_entry: map.bytes_per_entry(),
    };
    evaluate_ranked(ranked, radius_m)
}

/// Rankings made elsewhere (a method that is not a distance between vectors, as ScanContext's
/// shortlist and column-shift distance): per query, map entries nearest first with their
/// distances.
#[derive(Debug, Clone, Copy)]
pub struct RankedInput<'a> {
    /// The map's places, by entry.
    pub map_places: &'a [Place],
    /// Where each query frame was recorded (ground truth).
    pub query_poses: &'a [Pose],
    /// Per query, its (lateral m, rotational °) offset from the map pass, when known.
    pub query_offsets: Option<&'a [(f64, f64)]>,
    /// Per query, (entry, distance), nearest first (up to [`RETRIEVED`] are scored).
    pub rankings: &'a [Vec<(usize, f32)>],
    /// Bytes of storage per map entry, for the report.
    pub bytes_per_entry: usize,
}

/// Score rankings as [`evaluate`] does: correct within `radius_m` (x–y).
pub fn evaluate_ranked(input: RankedInput<'_>, radius_m: f64) -> Result<Evaluation, Error> {
    let places = input.map_places;
    let refuse = |m: String| Err(Error::Index(mmplace_index::IndexError::Descriptor(m)));
    let n = input.query_poses.len();
    if input.rankings.len() != n || input.query_offsets.is_some_and(|o| o.len() != n) {
        return refuse(format!(
            "{} rankings and {:?} offsets for {n} queries",
            input.rankings.len(),
            input.query_offsets.map(<[_]>::len)
        ));
    }
    for (q, ranking) in input.rankings.iter().enumerate() {
        if let Some(&(e, d)) = ranking.iter().find(|&&(e, d)| e >= places.len() || d.is_nan()) {
            return refuse(format!(
                "query {q} ranks entry {e} at distance {d}: the map has {} entries and distances must be numbers",
                places.len()
            ));
        }
    }
    let mut outcomes = Vec::with_capacity(n);
    let mut without_positive = 0;
    let (mut correct_xy, mut wrong_xy, mut wrong_links) = (Vec::new(), Vec::new(), Vec::new());
    let mut top1 = Vec::with_capacity(n);
    for (k, (query, matches)) in input.query_poses.iter().zip(input.rankings).enumerate() {
        let q = [query.x_m, query.y_m];
        let ranked: Vec<([f64; 2], f32)> =
            matches.iter().take(RETRIEVED).map(|&(e, d)| ([places[e].pose.x_m, places[e].pose.y_m], d)).collect();
        let mut o = QueryOutcome::from_ranking(q, &ranked, radius_m);
        if let Some(off) = input.query_offsets {
            o.lateral_m = off.get(k).map(|o| o.0);
            o.rotation_deg = off.get(k).map(|o| o.1);
        }
        without_positive += usize::from(!places.iter().any(|p| p.pose.distance_m(query) <= radius_m));
        if let Some(&(entry, _)) = matches.first() {
            top1.push((entry, o.top1_correct()));
        }
        if o.top1_correct() {
            correct_xy.push((q[0], q[1]));
        } else {
            wrong_xy.push((q[0], q[1]));
            if let Some(r) = ranked.first() {
                wrong_links.push(((q[0], q[1]), (r.0[0], r.0[1])));
            }
        }
        outcomes.push(o);
    }
    Ok(Evaluation {
        report: report(&outcomes, without_positive),
        map_entries: places.len(),
        bytes_per_entry: input.bytes_per_entry,
        map_xy: places.iter().map(|p| (p.pose.x_m, p.pose.y_m)).collect(),
        correct_xy,
        wrong_xy,
        wrong_links,
        hubness: Hubness::from_top1(&top1),
    })
}

#[cfg(test)]
mod tests {
    use super::{EvalInput, Hubness, evaluate};
    use crate::map::IndexKind;
    use mmplace_core::Pose;
    use mmplace_index::Place;

    #[test]
    fn a_query_ranks_entries_by_its_nearest_variant() {
        // Three unit descriptors 20 m apart; the query stands at the third place, its first
        // variant looks like the first place, its second like the third.
        let map = [1.0f32, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        let places: Vec<Place> = (0..3)
            .map(|i| Place { pose: Pose::new(20.0 * i as f64, 0.0, 0.0), frame: i, sequence: "s".into() })
            .collect();
        let query = [0.9f32, 0.436, 0.0, 0.0, 0.1, 0.995];
        let poses = [Pose::new(40.0, 0.0, 0.0)];
        let run = |variants: usize, q: &[f32]| {
            let input = EvalInput {
                dim: 3,
                map_descriptors: &map,
                map_places: &places,
                query_descriptors: q,
                query_poses: &poses,
                query_offsets: None,
                query_variants: variants,
            };
            evaluate(input, IndexKind::Exact, 3.0)
        };
        // The first variant alone matches the wrong place; with both, the right one wins.
        assert_eq!(run(1, &query[..3]).unwrap().report.recall[0].1, 0.0);
        assert_eq!(run(2, &query).unwrap().report.recall[0].1, 1.0);
        // Sizes that do not fit the variant count are refused.
        assert!(run(2, &query[..3]).is_err());
        assert!(run(0, &[]).is_err());
    }

    #[test]
    fn rankings_made_elsewhere_are_scored_and_checked() {
        use super::{RankedInput, evaluate_ranked};
        let places: Vec<Place> = (0..3)
            .map(|i| Place { pose: Pose::new(20.0 * i as f64, 0.0, 0.0), frame: i, sequence: "s".into() })
            .collect();
        // Query 0 at place 1: right at rank 2; query 1 at place 2: right at rank 1.
        let poses = [Pose::new(21.0, 0.0, 0.0), Pose::new(40.0, 1.0, 0.0)];
        let rankings = vec![vec![(0, 0.1), (1, 0.2)], vec![(2, 0.05), (0, 0.3)]];
        fn input<'a>(places: &'a [Place], poses: &'a [Pose], r: &'a [Vec<(usize, f32)>]) -> RankedInput<'a> {
            RankedInput {
                map_places: places,
                query_poses: poses,
                query_offsets: None,
                rankings: r,
                bytes_per_entry: 4800,
            }
        }
        let ev = evaluate_ranked(input(&places, &poses, &rankings), 3.0).unwrap();
        assert_eq!(ev.report.recall[0].1, 0.5);
        assert_eq!(ev.report.recall[1].1, 1.0);
        assert_eq!(ev.bytes_per_entry, 4800);
        assert!(
            evaluate_ranked(input(&places, &poses, &[vec![(3, 0.1)], vec![]]), 3.0).is_err(),
            "entry out of the map"
        );
        assert!(evaluate_ranked(input(&places, &poses, &[vec![(0, f32::NAN)], vec![]]), 3.0).is_err(), "NaN distance");
        assert!(evaluate_ranked(input(&places, &poses, &rankings[..1]), 3.0).is_err(), "one ranking for two queries");
    }

    #[test]
    fn hubs_are_counted_from_the_wrong_matches() {
        // Entry 9 takes 4 wrong matches, 3 takes 2, 1..=5 one each; entry 0 is right 6 times.
        let mut top1 = vec![(0, true); 6];
        top1.extend([(9, false); 4]);
        top1.extend([(3, false); 2]);
        top1.extend((1..=5).filter(|&e| e != 3).map(|e| (e, false)));
        let h = Hubness::from_top1(&top1);
        assert_eq!(h.max_top1_in_degree, 6);
        assert_eq!((h.wrong, h.wrong_distinct_entries), (10, 6));
        assert_eq!(h.wrong_hubs, vec![(9, 4), (3, 2), (1, 1), (2, 1), (4, 1)]);
        assert!((h.wrong_top5_share - 9.0 / 10.0).abs() < 1e-12);
        assert_eq!(Hubness::from_top1(&[(0, true)]).wrong_top5_share, 0.0);
    }
}
