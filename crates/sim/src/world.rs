//! Worlds the radar drives through: scatterers (what reflects), occluders (what blocks, with
//! a height), mirrors (flat walls for first-order multipath), and parking slots whose cars
//! change between passes. Everything is generated from a seed; the same seed gives the same
//! world bit for bit on the same platform.
//!
//! Reflection model (an assumption, chosen to behave like measured mmWave returns):
//! - surface samples (facades, walls, car sides, pillars) carry an outward normal; their RCS
//!   toward the radar is `σ·[(1−s)·cos α + s·G·exp(−α²/2α0²)]` with α the incidence angle,
//!   s the specular fraction, G = 25 and α0 = 4°: flat surfaces flash near normal incidence and
//!   return a weak diffuse echo elsewhere; the back face returns nothing;
//! - point objects (poles, trunks, bollards, corners, people) are isotropic;
//! - each scatterer keeps one random phase for its lifetime, so speckle changes with viewpoint
//!   through the exact path lengths, as on a real radar.

use std::collections::HashMap;

use glam::DVec2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The three kinds of place in the benchmark.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Area {
    /// Buildings, trees and light poles along paths.
    Campus,
    /// Long facades on both sides, parked and moving cars.
    City,
    /// Underground parking: pillar grid, walls, rows of cars, strong multipath.
    Parking,
}

impl std::str::FromStr for Area {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "campus" => Ok(Area::Campus),
            "city" => Ok(Area::City),
            "parking" => Ok(Area::Parking),
            other => Err(format!("unknown area `{other}` (campus, city, parking)")),
        }
    }
}

/// What a scatterer belongs to (for pictures and statistics).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[allow(missing_docs)]
pub enum Kind {
    Facade,
    Wall,
    Pole,
    Tree,
    ParkedCar,
    MovingCar,
    Pedestrian,
    Fence,
    Curb,
    Bush,
    Bollard,
    Pillar,
    Ground,
    Target,
}

/// A point that reflects.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Scatterer {
    /// Position, m.
    pub position: DVec2,
    /// Radar cross-section at normal incidence (surfaces) or in every direction (points), m².
    pub rcs_m2: f32,
    /// Persistent phase of the reflection, rad.
    pub phase_rad: f32,
    /// Outward normal for surface samples; `None` for isotropic points.
    pub normal: Option<DVec2>,
    /// Specular fraction of a surface sample's return.
    pub specular: f32,
    /// Top of the object, m (decides occlusion).
    pub height_m: f32,
    /// What it belongs to.
    pub kind: Kind,
}

const SPECULAR_GAIN: f64 = 25.0;
const SPECULAR_WIDTH_RAD: f64 = 4.0 * std::f64::consts::PI / 180.0;

impl Scatterer {
    /// RCS toward a radar in unit direction `to_radar` (from the scatterer), m².
    pub fn rcs_toward(&self, to_radar: DVec2) -> f64 {
        let sigma = f64::from(self.rcs_m2);
        match self.normal {
            None => sigma,
            Some(n) => {
                let cos_a = n.dot(to_radar);
                if cos_a <= 0.0 {
                    return 0.0;
                }
                let a = cos_a.min(1.0).acos();
                let s = f64::from(self.specular);
                sigma * ((1.0 - s) * cos_a + s * SPECULAR_GAIN * (-a * a / (2.0 * SPECULAR_WIDTH_RAD.powi(2))).exp())
            }
        }
    }
}

/// A vertical segment that blocks the line of sight to what is behind it and lower than it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Occluder {
    /// One end, m.
    pub a: DVec2,
    /// The other end, m.
    pub b: DVec2,
    /// Height, m.
    pub height_m: f32,
}

/// A flat, smooth wall that reflects like a mirror (image-method multipath).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Mirror {
    /// One end, m.
    pub a: DVec2,
    /// The other end, m.
    pub b: DVec2,
    /// Amplitude reflection coefficient.
    pub reflectivity: f32,
    /// Unit normal of the reflecting face (the other face is inside a building).
    pub normal: DVec2,
}

/// A place where a car may or may not be parked on a given pass.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ParkingSlot {
    /// Centre, m.
    pub centre: DVec2,
    /// Car heading, rad.
    pub yaw_rad: f64,
}

/// Scatterers, occluders and mirrors with a uniform grid for radius queries.
#[derive(Debug, Clone, Default)]
pub struct ObjectSet {
    /// Reflecting points.
    pub scatterers: Vec<Scatterer>,
    /// Blocking segments.
    pub occluders: Vec<Occluder>,
    /// Mirror walls.
    pub mirrors: Vec<Mirror>,
    scatter_grid: HashMap<(i32, i32), Vec<u32>>,
    occluder_grid: HashMap<(i32, i32), Vec<u32>>,
}

const CELL_M: f64 = 8.0;

fn cell(p: DVec2) -> (i32, i32) {
    ((p.x / CELL_M).floor() as i32, (p.y / CELL_M).floor() as i32)
}

impl ObjectSet {
    /// Build the query grids (call after the last object is added).
    pub fn index(&mut self) {
        self.scatter_grid.clear();
        self.occluder_grid.clear();
        for (i, s) in self.scatterers.iter().enumerate() {
            self.scatter_grid.entry(cell(s.position)).or_default().push(i as u32);
        }
        for (i, o) in self.occluders.iter().enumerate() {
            let (lo, hi) = (o.a.min(o.b), o.a.max(o.b));
            let (c0, c1) = (cell(lo), cell(hi));
            for cx in c0.0..=c1.0 {
                for cy in c0.1..=c1.1 {
                    self.occluder_grid.entry((cx, cy)).or_default().push(i as u32);
                }
            }
        }
    }

    fn cells_within(centre: DVec2, radius: f64) -> impl Iterator<Item = (i32, i32)> {
        let (c0, c1) = (cell(centre - DVec2::splat(radius)), cell(centre + DVec2::splat(radius)));
        (c0.0..=c1.0).flat_map(move |x| (c0.1..=c1.1).map(move |y| (x, y)))
    }

    /// Indices of scatterers within `radius` of `centre`, appended to `out`.
    pub fn scatterers_within(&self, centre: DVec2, radius: f64, out: &mut Vec<u32>) {
        let r2 = radius * radius;
        for c in Self::cells_within(centre, radius) {
            if let Some(ids) = self.scatter_grid.get(&c) {
                out.extend(
                    ids.iter()
                        .copied()
                        .filter(|&i| self.scatterers[i as usize].position.distance_squared(centre) <= r2),
                );
            }
        }
    }

    /// Indices of occluders that may lie within `radius` of `centre` (deduplicated), appended to `out`.
    pub fn occluders_near(&self, centre: DVec2, radius: f64, out: &mut Vec<u32>) {
        let start = out.len();
        for c in Self::cells_within(centre, radius) {
            if let Some(ids) = self.occluder_grid.get(&c) {
                out.extend_from_slice(ids);
            }
        }
        out[start..].sort_unstable();
        let mut tail = out.split_off(start);
        tail.dedup();
        out.extend(tail);
    }

    /// Add another set's objects.
    pub fn extend(&mut self, other: &ObjectSet) {
        self.scatterers.extend_from_slice(&other.scatterers);
        self.occluders.extend_from_slice(&other.occluders);
        self.mirrors.extend_from_slice(&other.mirrors);
    }
}

/// A generated world.
#[derive(Debug, Clone)]
pub struct World {
    /// Kind of place.
    pub area: Area,
    /// Seed it was generated from.
    pub seed: u64,
    /// Everything that does not move.
    pub objects: ObjectSet,
    /// Parking slots (filled per pass).
    pub slots: Vec<ParkingSlot>,
    /// Street centrelines the routes follow, as polylines.
    pub streets: StreetGrid,
}

/// Street network: a rectangular grid of centrelines.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StreetGrid {
    /// Grid origin, m.
    pub origin: DVec2,
    /// Block size along x and y, m.
    pub block: DVec2,
    /// Nodes along x and y.
    pub nodes: (i32, i32),
}

impl StreetGrid {
    /// Position of node (i, j).
    pub fn node(&self, i: i32, j: i32) -> DVec2 {
        self.origin + DVec2::new(i as f64 * self.block.x, j as f64 * self.block.y)
    }
    /// Whether (i, j) is a node of the grid.
    pub fn contains(&self, i: i32, j: i32) -> bool {
        (0..self.nodes.0).contains(&i) && (0..self.nodes.1).contains(&j)
    }
}

/// Adds objects with the project's reflection parameters.
pub(crate) struct Builder {
    pub set: ObjectSet,
    pub slots: Vec<ParkingSlot>,
    pub rng: ChaCha8Rng,
}

impl Builder {
    pub fn new(seed: u64) -> Self {
        Builder { set: ObjectSet::default(), slots: Vec::new(), rng: ChaCha8Rng::seed_from_u64(seed) }
    }

    fn phase(&mut self) -> f32 {
        self.rng.random_range(0.0..std::f32::consts::TAU)
    }

    fn point(&mut self, position: DVec2, rcs_m2: f32, height_m: f32, kind: Kind) {
        let phase_rad = self.phase();
        self.set.scatterers.push(Scatterer {
            position,
            rcs_m2,
            phase_rad,
            normal: None,
            specular: 0.0,
            height_m,
            kind,
        });
    }

    /// A flat surface from `a` to `b` facing `normal` (unit), sampled every ~`step` m.
    #[allow(clippy::too_many_arguments)]
    fn surface(
        &mut self,
        a: DVec2,
        b: DVec2,
        normal: DVec2,
        step: f64,
        rcs_per_sample: f32,
        specular: f32,
        height_m: f32,
        kind: Kind,
    ) {
        let len = a.distance(b);
        let n = (len / step).ceil().max(1.0) as usize;
        for k in 0..n {
            let t = (k as f64 + self.rng.random_range(0.1..0.9)) / n as f64;
            // Samples sit 2 cm in front of the surface so the surface's own occluder does not hide them.
            let p = a.lerp(b, t) + normal * 0.02;
            let rcs = rcs_per_sample * self.rng.random_range(0.5..1.5);
            let phase_rad = self.phase();
            self.set.scatterers.push(Scatterer {
                position: p,
                rcs_m2: rcs,
                phase_rad,
                normal: Some(normal),
                specular,
                height_m,
                kind,
            });
        }
    }

    /// A closed polygon (counter-clockwise) of facades with strong corners.
    pub fn building(&mut self, corners: &[DVec2], height_m: f32, mirror: bool) {
        for k in 0..corners.len() {
            let (a, b) = (corners[k], corners[(k + 1) % corners.len()]);
            let d = (b - a).normalize_or_zero();
            let outward = DVec2::new(d.y, -d.x);
            self.surface(a, b, outward, 0.15, 0.05, 0.4, height_m, Kind::Facade);
            // Window frames, drainpipes, door recesses: strong vertical edges every few metres.
            let len = a.distance(b);
            let mut s = self.rng.random_range(1.0..3.0);
            while s < len - 0.5 {
                let rcs = self.rng.random_range(0.2..1.2);
                self.point(a + d * s + outward * 0.05, rcs, height_m, Kind::Facade);
                s += self.rng.random_range(2.0..5.0);
            }
            let rcs = self.rng.random_range(3.0..8.0);
            self.point(a + outward * 0.05, rcs, height_m, Kind::Facade);
            self.set.occluders.push(Occluder { a, b, height_m });
            if mirror && len > 8.0 {
                self.set.mirrors.push(Mirror { a, b, reflectivity: 0.5, normal: outward });
            }
        }
    }

    /// A straight wall facing `normal`, reflecting like a mirror.
    pub fn wall(&mut self, a: DVec2, b: DVec2, normal: DVec2, height_m: f32, reflectivity: f32) {
        self.surface(a, b, normal, 0.15, 0.04, 0.5, height_m, Kind::Wall);
        self.set.occluders.push(Occluder { a, b, height_m });
        self.set.mirrors.push(Mirror { a, b, reflectivity, normal });
    }

    pub fn pole(&mut self, p: DVec2) {
        let rcs = self.rng.random_range(0.8..3.0);
        self.point(p, rcs, 6.0, Kind::Pole);
    }

    pub fn tree(&mut self, p: DVec2) {
        let trunk = self.rng.random_range(0.2..0.6);
        self.point(p, trunk, 5.0, Kind::Tree);
        let leaves = self.rng.random_range(15..35);
        let radius = self.rng.random_range(1.2..2.5);
        for _ in 0..leaves {
            let r = radius * self.rng.random_range(0.0f64..1.0).sqrt();
            let a = self.rng.random_range(0.0..std::f64::consts::TAU);
            let rcs = self.rng.random_range(0.005..0.04);
            self.point(p + DVec2::from_angle(a) * r, rcs, 5.0, Kind::Tree);
        }
    }

    pub fn bush(&mut self, p: DVec2, radius: f64) {
        for _ in 0..self.rng.random_range(10..25) {
            let r = radius * self.rng.random_range(0.0f64..1.0).sqrt();
            let a = self.rng.random_range(0.0..std::f64::consts::TAU);
            let rcs = self.rng.random_range(0.003..0.02);
            self.point(p + DVec2::from_angle(a) * r, rcs, 1.0, Kind::Bush);
        }
        let h = radius * 0.8;
        self.set.occluders.push(Occluder { a: p + DVec2::new(-h, 0.0), b: p + DVec2::new(h, 0.0), height_m: 1.0 });
        self.set.occluders.push(Occluder { a: p + DVec2::new(0.0, -h), b: p + DVec2::new(0.0, h), height_m: 1.0 });
    }

    pub fn bollard(&mut self, p: DVec2) {
        let rcs = self.rng.random_range(0.2..0.6);
        self.point(p, rcs, 1.0, Kind::Bollard);
    }

    /// A fence of metal mesh along a→b: weak mesh returns and stronger posts; not opaque.
    pub fn fence(&mut self, a: DVec2, b: DVec2) {
        let len = a.distance(b);
        let d = (b - a).normalize_or_zero();
        let mut s = 0.0;
        while s <= len {
            self.point(a + d * s, 0.3, 1.5, Kind::Fence);
            s += 2.5;
        }
        let n = (len / 0.3) as usize;
        for k in 0..n {
            let rcs = self.rng.random_range(0.002..0.01);
            self.point(a + d * (k as f64 * 0.3 + 0.15), rcs, 1.5, Kind::Fence);
        }
    }

    /// A kerb along a→b: weak, low, rough.
    pub fn curb(&mut self, a: DVec2, b: DVec2, normal: DVec2) {
        self.surface(a, b, normal, 0.5, 0.004, 0.1, 0.15, Kind::Curb);
    }

    /// A car-shaped box (4.5 × 1.8 m) at `centre` heading `yaw`, into `set`.
    pub fn car(&mut self, centre: DVec2, yaw: f64, kind: Kind) {
        let f = DVec2::from_angle(yaw);
        let l = DVec2::new(-f.y, f.x);
        let (hl, hw) = (2.25, 0.9);
        let corners =
            [centre + f * hl + l * hw, centre - f * hl + l * hw, centre - f * hl - l * hw, centre + f * hl - l * hw];
        for k in 0..4 {
            let (a, b) = (corners[k], corners[(k + 1) % 4]);
            let d = (b - a).normalize_or_zero();
            let outward = DVec2::new(d.y, -d.x);
            self.surface(a, b, outward, 0.25, 0.08, 0.6, 1.5, kind);
            let rcs = self.rng.random_range(2.0..6.0);
            self.point(a, rcs, 1.5, kind);
            self.set.occluders.push(Occluder { a, b, height_m: 1.5 });
        }
        for wheel in [f * 1.4 + l * 0.9, f * 1.4 - l * 0.9, -f * 1.4 + l * 0.9, -f * 1.4 - l * 0.9] {
            self.point(centre + wheel, 0.5, 0.7, kind);
        }
    }

    /// A square pillar of side `side` at `centre`.
    pub fn pillar(&mut self, centre: DVec2, side: f64) {
        let h = side / 2.0;
        let corners = [
            centre + DVec2::new(h, -h),
            centre + DVec2::new(h, h),
            centre + DVec2::new(-h, h),
            centre + DVec2::new(-h, -h),
        ];
        for k in 0..4 {
            let (a, b) = (corners[k], corners[(k + 1) % 4]);
            let d = (b - a).normalize_or_zero();
            let outward = DVec2::new(d.y, -d.x);
            self.surface(a, b, outward, 0.12, 0.06, 0.5, 3.0, Kind::Pillar);
            let rcs = self.rng.random_range(1.0..3.0);
            self.point(a, rcs, 3.0, Kind::Pillar);
            self.set.occluders.push(Occluder { a, b, height_m: 3.0 });
        }
    }

    /// Ground clutter: weak rough-surface returns scattered over a rectangle at `density` per m².
    pub fn ground(&mut self, lo: DVec2, hi: DVec2, density: f64) {
        let area = (hi.x - lo.x) * (hi.y - lo.y);
        let n = (area * density) as usize;
        for _ in 0..n {
            let p = DVec2::new(self.rng.random_range(lo.x..hi.x), self.rng.random_range(lo.y..hi.y));
            // Log-normal-ish spread of tiny returns (gravel, cracks, drain covers).
            let rcs = 1e-4 * 10f32.powf(self.rng.random_range(0.0..2.0));
            self.point(p, rcs, 0.05, Kind::Ground);
        }
    }
}

/// Stable per-cell seeds: the same world seed and cell always give the same content, so
/// sequences that share streets see the same objects there.
pub(crate) fn cell_seed(seed: u64, i: i32, j: i32, salt: u64) -> u64 {
    let mut z =
        seed ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (j as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F) ^ salt;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
