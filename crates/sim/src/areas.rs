//! The three area types, generated block by block from a world seed, and the routes through
//! them. A block's content depends only on (world seed, block index), so sequences whose
//! routes share streets see the same buildings, poles and trees there.

use std::collections::HashSet;

use glam::DVec2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::world::{Area, Builder, StreetGrid, World, cell_seed};

/// Street-grid geometry of an area.
pub fn street_grid(area: Area) -> StreetGrid {
    match area {
        Area::Campus => StreetGrid { origin: DVec2::ZERO, block: DVec2::new(64.0, 56.0), nodes: (12, 12) },
        Area::City => StreetGrid { origin: DVec2::ZERO, block: DVec2::new(96.0, 48.0), nodes: (10, 14) },
        // Parking aisles: a ring and a middle aisle through the hall.
        Area::Parking => StreetGrid { origin: DVec2::new(7.5, 10.5), block: DVec2::new(26.0, 21.0), nodes: (3, 3) },
    }
}

/// An undirected street edge between two grid nodes.
pub type Edge = ((i32, i32), (i32, i32));

/// A route as street-grid nodes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Route {
    /// Nodes visited, in order.
    pub nodes: Vec<(i32, i32)>,
}

impl Route {
    /// The route's waypoints, m.
    pub fn waypoints(&self, grid: &StreetGrid) -> Vec<DVec2> {
        self.nodes.iter().map(|&(i, j)| grid.node(i, j)).collect()
    }

    /// Undirected street edges it uses.
    pub fn edges(&self) -> HashSet<Edge> {
        self.nodes.windows(2).map(|w| if w[0] < w[1] { (w[0], w[1]) } else { (w[1], w[0]) }).collect()
    }

    /// A closed loop of about `length_m` metres: a walk on the grid from `start`, arriving
    /// with `heading` (a unit grid step it will not reverse; (0, 0) for none), that prefers
    /// edges outside `avoid`, then returns to its start by the shortest grid path.
    pub fn random_loop(
        grid: &StreetGrid,
        start: (i32, i32),
        length_m: f64,
        avoid: &HashSet<Edge>,
        heading: (i32, i32),
        seed: u64,
    ) -> Route {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let edge_len = |a: (i32, i32), b: (i32, i32)| grid.node(a.0, a.1).distance(grid.node(b.0, b.1));
        let mut nodes: Vec<(i32, i32)> = vec![start];
        let mut used: HashSet<Edge> = HashSet::new();
        let mut length = 0.0;
        let origin = start;
        let mut heading = heading;
        while length < length_m * 0.6 {
            let here = *nodes.last().unwrap_or(&origin);
            let mut options: Vec<((i32, i32), f64)> = [(1, 0), (-1, 0), (0, 1), (0, -1)]
                .into_iter()
                .filter(|&(dx, dy)| (dx, dy) != (-heading.0, -heading.1))
                .map(|(dx, dy)| (here.0 + dx, here.1 + dy))
                .filter(|&(i, j)| grid.contains(i, j))
                .map(|next| {
                    let e = if here < next { (here, next) } else { (next, here) };
                    let mut w = 1.0;
                    if used.contains(&e) {
                        w *= 0.02;
                    }
                    if avoid.contains(&e) {
                        w *= 0.05;
                    }
                    if (next.0 - here.0, next.1 - here.1) == heading {
                        w *= 2.0;
                    }
                    (next, w)
                })
                .collect();
            if options.is_empty() {
                break;
            }
            let total: f64 = options.iter().map(|o| o.1).sum();
            let mut pick = rng.random_range(0.0..total);
            let mut next = options[0].0;
            for (n, w) in options.drain(..) {
                if pick < w {
                    next = n;
                    break;
                }
                pick -= w;
            }
            heading = (next.0 - here.0, next.1 - here.1);
            used.insert(if here < next { (here, next) } else { (next, here) });
            length += edge_len(here, next);
            nodes.push(next);
        }
        // Return to the start along the grid (x first, then y), closing the loop.
        let mut here = *nodes.last().unwrap_or(&origin);
        while here != origin {
            let step =
                if here.0 != origin.0 { ((origin.0 - here.0).signum(), 0) } else { (0, (origin.1 - here.1).signum()) };
            here = (here.0 + step.0, here.1 + step.1);
            nodes.push(here);
        }
        Route { nodes }
    }
}

/// Carriageway half-width: the route's corridor (hard revisits stray up to 3 m) plus a lane of
/// moving traffic beside it.
const ROAD_HALF_WIDTH_M: f64 = 6.0;
/// Kerb line: a kerbside parking lane lies between the carriageway and the kerb.
const KERB_M: f64 = ROAD_HALF_WIDTH_M + 2.0;

/// Generate the world of `area` around `routes` (polylines, m): every block a route passes
/// (and the blocks beside it) is built.
pub fn generate(area: Area, seed: u64, routes: &[Vec<DVec2>]) -> World {
    let grid = street_grid(area);
    let mut b = Builder::new(cell_seed(seed, -7, -7, 0x0A11));
    match area {
        Area::Parking => parking_hall(&mut b, &grid, seed),
        Area::Campus | Area::City => {
            let mut blocks: HashSet<(i32, i32)> = HashSet::new();
            for r in routes {
                for w in r.windows(2) {
                    let steps = (w[0].distance(w[1]) / 5.0).ceil().max(1.0) as usize;
                    for k in 0..=steps {
                        let p = w[0].lerp(w[1], k as f64 / steps as f64) - grid.origin;
                        let (i, j) = ((p.x / grid.block.x).floor() as i32, (p.y / grid.block.y).floor() as i32);
                        for di in -1..=1 {
                            for dj in -1..=1 {
                                blocks.insert((i + di, j + dj));
                            }
                        }
                    }
                }
            }
            let mut blocks: Vec<_> = blocks.into_iter().collect();
            blocks.sort_unstable();
            for (i, j) in blocks {
                let mut block = Builder::new(cell_seed(seed, i, j, area as u64));
                let lo = grid.node(i, j);
                let hi = grid.node(i + 1, j + 1);
                match area {
                    Area::Campus => campus_block(&mut block, lo, hi),
                    _ => city_block(&mut block, lo, hi),
                }
                b.set.extend(&block.set);
                b.slots.extend(block.slots);
            }
        }
    }
    let mut objects = b.set;
    objects.index();
    World { area, seed, objects, slots: b.slots, streets: grid }
}

/// Poles, trees, bushes, bollards, fences, kerbs and parking slots along one block edge from
/// `a` to `b`, on the side `inward` (unit, pointing into the block).
fn street_edge(b: &mut Builder, a: DVec2, e: DVec2, inward: DVec2, city: bool) {
    let d = (e - a).normalize_or_zero();
    let len = a.distance(e);
    let (start, end) = (KERB_M + 3.0, len - KERB_M - 3.0);
    if end <= start {
        return;
    }
    let at = |s: f64, off: f64| a + d * s + inward * off;
    b.curb(at(start - 3.0, KERB_M), at(end + 3.0, KERB_M), -inward);
    // Light poles at regular spacing with a random phase.
    let spacing = b.rng.random_range(22.0..34.0);
    let mut s = start + b.rng.random_range(0.0..spacing);
    while s < end {
        b.pole(at(s, KERB_M + 0.6));
        s += spacing * b.rng.random_range(0.9..1.1);
    }
    if b.rng.random_bool(if city { 0.25 } else { 0.5 }) {
        let spacing = b.rng.random_range(6.0..9.0);
        let mut s = start + b.rng.random_range(0.0..spacing);
        while s < end {
            b.tree(at(s, KERB_M + 1.8));
            s += spacing * b.rng.random_range(0.85..1.15);
        }
    }
    if b.rng.random_bool(0.3) {
        for _ in 0..b.rng.random_range(2..6) {
            let s = b.rng.random_range(start..end);
            let r = b.rng.random_range(0.6..1.2);
            b.bush(at(s, KERB_M + 2.8), r);
        }
    }
    if b.rng.random_bool(0.25) {
        let s0 = b.rng.random_range(start..end);
        for k in 0..b.rng.random_range(3..7) {
            b.bollard(at((s0 + k as f64 * 1.5).min(end), KERB_M + 0.4));
        }
    }
    if b.rng.random_bool(0.2) {
        let s0 = b.rng.random_range(start..(start + end) / 2.0);
        let s1 = (s0 + b.rng.random_range(10.0..30.0)).min(end);
        b.fence(at(s0, KERB_M + 4.0), at(s1, KERB_M + 4.0));
    }
    // Kerbside parking: slots every 5.5 m along part of the edge.
    if b.rng.random_bool(if city { 0.8 } else { 0.3 }) {
        let s0 = b.rng.random_range(start..(start + end) / 2.0);
        let s1 = if city { end } else { (s0 + b.rng.random_range(15.0..40.0)).min(end) };
        let mut s = s0;
        let yaw = d.to_angle();
        while s + 5.5 < s1 {
            b.slots.push(crate::world::ParkingSlot { centre: at(s + 2.75, ROAD_HALF_WIDTH_M + 1.0), yaw_rad: yaw });
            s += 5.5;
        }
    }
}

fn block_edges(lo: DVec2, hi: DVec2) -> [(DVec2, DVec2, DVec2); 4] {
    [
        (DVec2::new(lo.x, lo.y), DVec2::new(hi.x, lo.y), DVec2::Y),
        (DVec2::new(hi.x, lo.y), DVec2::new(hi.x, hi.y), -DVec2::X),
        (DVec2::new(hi.x, hi.y), DVec2::new(lo.x, hi.y), -DVec2::Y),
        (DVec2::new(lo.x, hi.y), DVec2::new(lo.x, lo.y), DVec2::X),
    ]
}

fn campus_block(b: &mut Builder, lo: DVec2, hi: DVec2) {
    for (a, e, inward) in block_edges(lo, hi) {
        street_edge(b, a, e, inward, false);
    }
    let inset = |b: &mut Builder| b.rng.random_range(14.0..20.0);
    if b.rng.random_bool(0.75) {
        let (x0, y0) = (lo.x + inset(b), lo.y + inset(b));
        let (x1, y1) = (hi.x - inset(b), hi.y - inset(b));
        let height = b.rng.random_range(6.0..20.0);
        if b.rng.random_bool(0.4) {
            // An L-shaped building.
            let (cx, cy) = (b.rng.random_range(x0 + 8.0..x1 - 8.0), b.rng.random_range(y0 + 8.0..y1 - 8.0));
            let corners = [
                DVec2::new(x0, y0),
                DVec2::new(x1, y0),
                DVec2::new(x1, cy),
                DVec2::new(cx, cy),
                DVec2::new(cx, y1),
                DVec2::new(x0, y1),
            ];
            b.building(&corners, height, true);
        } else {
            let corners = [DVec2::new(x0, y0), DVec2::new(x1, y0), DVec2::new(x1, y1), DVec2::new(x0, y1)];
            b.building(&corners, height, true);
        }
    } else {
        // A lawn with scattered trees.
        for _ in 0..b.rng.random_range(5..12) {
            let p =
                DVec2::new(b.rng.random_range(lo.x + 14.0..hi.x - 14.0), b.rng.random_range(lo.y + 14.0..hi.y - 14.0));
            b.tree(p);
        }
    }
    b.ground(lo + DVec2::splat(2.0), hi - DVec2::splat(2.0), 0.08);
}

fn city_block(b: &mut Builder, lo: DVec2, hi: DVec2) {
    for (a, e, inward) in block_edges(lo, hi) {
        street_edge(b, a, e, inward, true);
        // A nearly continuous street wall of facades 9–11 m from the centreline, with gaps.
        let d = (e - a).normalize_or_zero();
        let len = a.distance(e);
        let setback = b.rng.random_range(12.0..14.0);
        // Stop short of the corners so facades of neighbouring edges do not cross.
        let corner = setback + 10.0;
        let mut s = corner;
        while s < len - corner - 4.0 {
            let w = b.rng.random_range(8.0f64..25.0).min(len - corner - s);
            if w < 4.0 {
                break;
            }
            let depth = b.rng.random_range(6.0..10.0);
            let p0 = a + d * s + inward * setback;
            let p1 = p0 + d * w;
            let height = b.rng.random_range(8.0..30.0);
            // Counter-clockwise footprint: front edge p0→p1 faces the street (−inward).
            let front_out = DVec2::new(d.y, -d.x);
            let corners = if front_out.dot(-inward) > 0.0 {
                [p0, p1, p1 + inward * depth, p0 + inward * depth]
            } else {
                [p1, p0, p0 + inward * depth, p1 + inward * depth]
            };
            b.building(&corners, height, true);
            s += w + if b.rng.random_bool(0.15) { b.rng.random_range(3.0..8.0) } else { 0.3 };
        }
    }
    b.ground(lo + DVec2::splat(2.0), hi - DVec2::splat(2.0), 0.05);
}

fn parking_hall(b: &mut Builder, grid: &StreetGrid, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(cell_seed(seed, 0, 0, 0x9A4C));
    // 4.5 m half-aisles (hard revisits stray 3 m) with 5 m bays on both sides.
    let (w, h) = (grid.block.x * 2.0 + 2.0 * grid.origin.x, grid.block.y * 2.0 + 2.0 * grid.origin.y);
    let corners = [DVec2::new(0.0, 0.0), DVec2::new(w, 0.0), DVec2::new(w, h), DVec2::new(0.0, h)];
    // Walls face inward; smooth concrete reflects strongly (the multipath the area is known for).
    for k in 0..4 {
        let (a, e) = (corners[k], corners[(k + 1) % 4]);
        let d = (e - a).normalize_or_zero();
        b.wall(a, e, DVec2::new(-d.y, d.x), 3.0, 0.6);
    }
    const HALF_AISLE: f64 = 4.5;
    let aisle = |x: f64, y: f64| {
        (0..3).any(|j| (y - grid.node(0, j).y).abs() < HALF_AISLE)
            || (0..3).any(|i| (x - grid.node(i, 0).x).abs() < HALF_AISLE)
    };
    let near_cross_aisle = |x: f64| (0..3).any(|i| (x - grid.node(i, 0).x).abs() < HALF_AISLE + 1.0);
    // Bays 2.6 m wide along both sides of each aisle, noses 0.2 m from the aisle; a pillar at
    // every third bay boundary, just inside the bay line.
    for j in 0..3 {
        let y_aisle = grid.node(0, j).y;
        for side in [-1.0, 1.0] {
            let y_car = y_aisle + side * (HALF_AISLE + 0.2 + 2.25);
            let y_pillar = y_aisle + side * (HALF_AISLE + 0.3);
            if y_car < 2.5 || y_car > h - 2.5 {
                continue;
            }
            let mut bay = 0;
            let mut x = 3.0;
            while x + 2.6 < w - 2.0 {
                let centre = x + 1.3;
                if !near_cross_aisle(centre) {
                    b.slots.push(crate::world::ParkingSlot {
                        centre: DVec2::new(centre, y_car),
                        yaw_rad: side * std::f64::consts::FRAC_PI_2,
                    });
                    if bay % 3 == 0 {
                        b.pillar(DVec2::new(x, y_pillar), 0.6);
                    }
                    bay += 1;
                }
                x += 2.6;
            }
        }
    }
    // Pipes, signs and ventilation boxes: scattered strong-ish returns near the walls.
    for _ in 0..40 {
        let p = DVec2::new(rng.random_range(1.0..w - 1.0), rng.random_range(1.0..h - 1.0));
        if !aisle(p.x, p.y) {
            b.bollard(p);
        }
    }
    b.ground(DVec2::splat(0.5), DVec2::new(w - 0.5, h - 0.5), 0.04);
}

/// The fixed loop through the parking hall (ring of aisles plus the middle aisle).
pub fn parking_route(variant: u64) -> Route {
    let ring = vec![(0, 0), (1, 0), (2, 0), (2, 1), (2, 2), (1, 2), (0, 2), (0, 1), (0, 0)];
    let figure_eight =
        vec![(0, 0), (1, 0), (2, 0), (2, 1), (1, 1), (0, 1), (0, 2), (1, 2), (2, 2), (2, 1), (1, 1), (1, 0), (0, 0)];
    Route { nodes: if variant.is_multiple_of(2) { ring } else { figure_eight } }
}
