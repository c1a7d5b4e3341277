//! The synthetic benchmark: ten sequences in the roles of milliSonic's (paper Tab. I) — a
//! training sequence; normal revisits overlapping the training area by ~30 % (campus) and in
//! new areas (city roads, parking); hard revisits without the turntable, with it, and with it
//! switched off half-way; hard parking sequences with it.
//!
//! Every sequence is a map pass followed by revisit passes over the same route. Sizes scale
//! with the preset: `mini` for tests, the demo and CI smoke runs (test passes of 48 m: long
//! enough that a descriptor that learns nothing no longer recognises every place, so the demo's
//! table tells methods apart); `standard` (160 m test passes, a 400 m training route) for
//! training and the paper's tables.

use std::collections::HashSet;

use glam::DVec2;
use mmplace_core::{HeatmapOptions, RadarConfig};
use serde::{Deserialize, Serialize};

use crate::SimError;
use crate::areas::{Route, parking_route, street_grid};
use crate::motion::{Path, Perturbation};
use crate::sequence::{SequenceSpec, TurntableUse};
use crate::world::{Area, cell_seed};

/// Version of the generator; datasets record it so results can be traced to the code.
pub const GENERATOR_VERSION: &str = concat!("mmplace-sim ", env!("CARGO_PKG_VERSION"), " (world model 1)");

/// The radar the benchmark simulates: the paper's 1024-sample, 30 MHz/µs chirp (64 × 768
/// heatmaps over 37 m) with two loops of TX1, TX2 per frame.
///
/// Why two loops: Eq. 3 sums chirps coherently, which keeps only the zero-Doppler bin. On a
/// platform moving at v, a static object at azimuth θ has radial speed v·cos θ; over L loops of
/// T_loop the sum attenuates it by |sin(L·x)/(L·sin x)| with x = 2π·v·cos θ·T_loop/λ. At
/// 1.5 m/s, boresight objects lose 1.5 dB with 2 loops, 9.5 dB with 4 and vanish with 64.
pub fn benchmark_radar() -> RadarConfig {
    RadarConfig { loops_per_frame: 2, ..RadarConfig::awr1642_paper() }
}

/// What a sequence is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Role {
    /// Training (map pass = database, then training and validation query passes).
    Train,
    /// Testing (map pass = database, then query passes).
    Test,
}

/// One sequence of the plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SequencePlan {
    /// milliSonic-style index (sequence0 … sequence9).
    pub index: usize,
    /// Role.
    pub role: Role,
    /// "normal" (0–1 m, 0–10°) or "hard" (0–3 m, 0–40°).
    pub difficulty: String,
    /// What it mirrors in the paper.
    pub description: String,
    /// The simulation spec.
    pub spec: SequenceSpec,
}

impl SequencePlan {
    /// Directory name, e.g. `sequence3`.
    pub fn name(&self) -> String {
        format!("sequence{}", self.index)
    }
    /// Platform as the dataset table states it.
    pub fn platform(&self) -> &'static str {
        match self.spec.turntable {
            TurntableUse::Off => "fixed",
            TurntableUse::On => "turntable",
            TurntableUse::FirstFrames(_) | TurntableUse::FirstHalfOfEachPass => "turntable-then-fixed",
        }
    }
}

/// A whole benchmark.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DatasetPlan {
    /// Preset name.
    pub preset: String,
    /// Dataset seed.
    pub seed: u64,
    /// Generator version.
    pub generator_version: String,
    /// Radar configuration of every sequence.
    pub radar: RadarConfig,
    /// Heatmaps written per frame.
    pub heatmap: HeatmapOptions,
    /// The one simulated device (channel mismatch, leakage).
    pub device_seed: u64,
    /// The sequences.
    pub sequences: Vec<SequencePlan>,
}

/// Preset names.
pub const PRESETS: [&str; 2] = ["mini", "standard"];

/// The benchmark `preset` generated from `seed`.
pub fn plan(preset: &str, seed: u64) -> Result<DatasetPlan, SimError> {
    // Metres per pass: the training sequence, and every test sequence.
    let (train_m, test_m) = match preset {
        // mini's test passes were 16 m until every method reached 100 % on most of them.
        "mini" => (40.0, 48.0),
        "standard" => (400.0, 160.0),
        other => return Err(SimError::Spec(format!("unknown preset `{other}` (mini, standard)"))),
    };
    let campus_seed = cell_seed(seed, 1, 0, 0xCA);
    let city_seed = cell_seed(seed, 2, 0, 0xC1);
    let hall_a = cell_seed(seed, 3, 0, 0x9A);
    let hall_b = cell_seed(seed, 4, 0, 0x9B);
    let campus = street_grid(Area::Campus);

    let walk = |start: (i32, i32), len: f64, avoid: &HashSet<_>, s: u64| {
        Route::random_loop(&campus, start, len / 0.55, avoid, (1, 0), s)
    };
    let route0 = walk((2, 2), train_m, &HashSet::new(), cell_seed(seed, 0, 1, 0));
    let path0 = Path::rounded(&route0.waypoints(&campus), 4.0);
    let route0_wp = path0.waypoints_between(0.0, train_m);
    let avoid = route0.edges();

    // A route that drives the last `share` of training path up to `at`, then new streets.
    let overlapping = |at: f64, s: u64| -> Vec<DVec2> {
        let overlap = 0.3 * test_m;
        let mut wp = path0.waypoints_between(at - overlap, at);
        // Leave along new streets from the next grid node of the training route.
        let i =
            route0.nodes.iter().position(|&n| path0_distance(&path0, campus.node(n.0, n.1)) >= at).unwrap_or(1).max(1);
        let (prev, next) = (route0.nodes[i - 1], route0.nodes[i]);
        // Carry on in the direction of travel: no U-turn back over the shared part.
        let heading = ((next.0 - prev.0).signum(), (next.1 - prev.1).signum());
        let onward = Route::random_loop(&campus, next, test_m / 0.55, &avoid, heading, s);
        wp.extend(onward.waypoints(&campus));
        let p = Path::rounded(&wp, 4.0);
        p.waypoints_between(0.0, test_m)
    };
    let campus_new = |start: (i32, i32), s: u64| {
        let r = walk(start, test_m, &avoid, s);
        Path::rounded(&r.waypoints(&campus), 4.0).waypoints_between(0.0, test_m)
    };
    let city = street_grid(Area::City);
    let city_route =
        Route::random_loop(&city, (3, 3), test_m / 0.55, &HashSet::new(), (1, 0), cell_seed(seed, 3, 1, 0));
    let city_wp = Path::rounded(&city_route.waypoints(&city), 4.0).waypoints_between(0.0, test_m);
    let hall = street_grid(Area::Parking);
    let hall_wp =
        |variant: u64| Path::rounded(&parking_route(variant).waypoints(&hall), 4.0).waypoints_between(0.0, test_m);

    let normal = vec![Perturbation::NONE, Perturbation::NORMAL];
    let hard = vec![Perturbation::NONE, Perturbation::HARD];
    let spec = |area, world_seed, route: Vec<DVec2>, passes: &Vec<Perturbation>, turntable, k: u64| SequenceSpec {
        area,
        world_seed,
        route,
        passes: passes.clone(),
        turntable,
        seed: cell_seed(seed, k as i32, 9, 0x5E9),
    };
    use Role::{Test, Train};
    use TurntableUse::{FirstHalfOfEachPass, Off, On};
    let rows: Vec<(Role, &str, &str, SequenceSpec)> = vec![
        (
            Train,
            "normal",
            "training: campus; map pass, a training-query pass and a validation-query pass",
            spec(
                Area::Campus,
                campus_seed,
                route0_wp,
                &vec![Perturbation::NONE, Perturbation::NORMAL, Perturbation::NORMAL],
                Off,
                0,
            ),
        ),
        (
            Test,
            "normal",
            "campus, 30% overlap with the training route",
            spec(Area::Campus, campus_seed, overlapping(train_m * 0.5, cell_seed(seed, 1, 2, 0)), &normal, Off, 1),
        ),
        (
            Test,
            "normal",
            "campus, 30% overlap with the training route (another part)",
            spec(Area::Campus, campus_seed, overlapping(train_m, cell_seed(seed, 2, 2, 0)), &normal, Off, 2),
        ),
        (Test, "normal", "city roads (new area)", spec(Area::City, city_seed, city_wp, &normal, Off, 3)),
        (Test, "normal", "underground parking (new area)", spec(Area::Parking, hall_a, hall_wp(0), &normal, Off, 4)),
        (
            Test,
            "hard",
            "campus, new area, no turntable",
            spec(Area::Campus, campus_seed, campus_new((9, 9), cell_seed(seed, 5, 2, 0)), &hard, Off, 5),
        ),
        (
            Test,
            "hard",
            "campus, new area, turntable",
            spec(Area::Campus, campus_seed, campus_new((10, 4), cell_seed(seed, 6, 2, 0)), &hard, On, 6),
        ),
        (
            Test,
            "hard",
            "campus, new area, turntable for the first half of each pass, then fixed",
            spec(
                Area::Campus,
                campus_seed,
                campus_new((4, 10), cell_seed(seed, 7, 2, 0)),
                &hard,
                FirstHalfOfEachPass,
                7,
            ),
        ),
        (Test, "hard", "parking, turntable", spec(Area::Parking, hall_a, hall_wp(1), &hard, On, 8)),
        (Test, "hard", "parking (another hall), turntable", spec(Area::Parking, hall_b, hall_wp(0), &hard, On, 9)),
    ];
    let sequences = rows
        .into_iter()
        .enumerate()
        .map(|(index, (role, difficulty, description, spec))| SequencePlan {
            index,
            role,
            difficulty: difficulty.into(),
            description: description.into(),
            spec,
        })
        .collect();
    Ok(DatasetPlan {
        preset: preset.into(),
        seed,
        generator_version: GENERATOR_VERSION.into(),
        radar: benchmark_radar(),
        heatmap: HeatmapOptions::default(),
        device_seed: cell_seed(seed, 0, 0, 0xDE),
        sequences,
    })
}

/// Arc length along `path` of the point nearest `p` (coarse, 1 m steps).
fn path0_distance(path: &Path, p: DVec2) -> f64 {
    let n = path.length().ceil() as usize;
    (0..=n)
        .map(|k| k as f64)
        .min_by(|&a, &b| path.at(a).0.distance(p).total_cmp(&path.at(b).0.distance(p)))
        .unwrap_or(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plans_are_deterministic_and_shaped_like_millisonic() {
        let a = plan("mini", 1).unwrap();
        assert_eq!(a, plan("mini", 1).unwrap());
        assert_ne!(a, plan("mini", 2).unwrap());
        assert_eq!(a.sequences.len(), 10);
        assert_eq!(a.sequences[0].role, Role::Train);
        assert!(a.sequences[1..].iter().all(|s| s.role == Role::Test));
        assert_eq!(a.sequences[3].spec.area, Area::City);
        assert_eq!(a.sequences[4].spec.area, Area::Parking);
        assert_eq!(a.sequences[6].platform(), "turntable");
        assert_eq!(a.sequences[7].platform(), "turntable-then-fixed");
        for s in &a.sequences {
            let len = Path::rounded(&s.spec.route, 4.0).length();
            let want = if s.index == 0 { 40.0 } else { 48.0 };
            assert!((len - want).abs() < 0.15 * want, "{}: route {len} m", s.name());
        }
        assert!(plan("huge", 1).is_err());
    }
}
