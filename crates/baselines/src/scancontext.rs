//! ScanContext (Kim & Kim, IROS 2018), adapted to 2-D radar as AutoPlace did: the plane around
//! the sensor cut into rings × sectors, each bin 1 when a point falls in it (a pseudo-height of
//! 1 over z = 0, so the max-height encoding becomes occupancy); the ring key (each ring's mean,
//! = its occupied share) shortlists candidates, which are re-ranked by the column-shift
//! distance of the reference code:
//!
//! 1. the shift that best aligns the two sector keys (column means), over every shift;
//! 2. shifts within ±round(0.5 · 0.1 · sectors) of it;
//! 3. for each, 1 − the mean cosine similarity over the columns non-empty in **both**; the least.

use mmplace_core::pointcloud::Point;
use serde::{Deserialize, Serialize};

use crate::{BaselineError, check_finite};

/// ScanContext's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ScanContextParams {
    /// Rings (radial bins).
    pub rings: usize,
    /// Sectors (azimuth bins over 360°).
    pub sectors: usize,
    /// Outer radius; farther points are skipped, m.
    pub max_radius_m: f32,
    /// Share of the sectors searched around the sector-key alignment (the reference's
    /// SEARCH_RATIO).
    pub search_ratio: f32,
    /// Candidates shortlisted by ring key before the full distance (AutoPlace's 20).
    pub candidates: usize,
}

impl ScanContextParams {
    /// The reference's 20 rings × 60 sectors over `max_radius_m`, search ratio 0.1, 20 candidates.
    pub fn new(max_radius_m: f32) -> Self {
        ScanContextParams { rings: 20, sectors: 60, max_radius_m, search_ratio: 0.1, candidates: 20 }
    }

    fn check(&self) -> Result<(), BaselineError> {
        let problem = if self.rings == 0 || self.sectors == 0 || self.rings.saturating_mul(self.sectors) > 1 << 20 {
            Some(format!("{} rings × {} sectors: need 1 to 2^20 bins", self.rings, self.sectors))
        } else if !(self.max_radius_m.is_finite() && self.max_radius_m > 0.0) {
            Some(format!("max radius {} m: need a positive number", self.max_radius_m))
        } else if !(0.0..=1.0).contains(&self.search_ratio) {
            Some(format!("search ratio {}: need 0 to 1", self.search_ratio))
        } else if self.candidates == 0 {
            Some("0 candidates: need at least 1".into())
        } else {
            None
        };
        match problem {
            Some(message) => Err(BaselineError::Parameters { method: "ScanContext", message }),
            None => Ok(()),
        }
    }
}

/// One cloud's ScanContext: the `rings × sectors` occupancy matrix and its ring key.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanContext {
    rings: usize,
    sectors: usize,
    /// `[ring][sector]`, 1 where a point fell.
    pub matrix: Vec<f32>,
    /// Mean of each ring (its occupied share).
    pub ring_key: Vec<f32>,
    /// Mean of each sector column.
    pub sector_key: Vec<f32>,
}

impl ScanContext {
    /// The ScanContext of `points` (x forward, y left, m).
    pub fn new(points: &[Point], params: &ScanContextParams) -> Result<Self, BaselineError> {
        params.check()?;
        check_finite(points)?;
        let (nr, ns) = (params.rings, params.sectors);
        let mut matrix = vec![0.0f32; nr * ns];
        let ring_gap = f64::from(params.max_radius_m) / nr as f64;
        let sector_gap = 360.0 / ns as f64;
        for p in points {
            // The reference moves points off the axes before its quadrant formula.
            let x = if p.x_m == 0.0 { 0.001 } else { f64::from(p.x_m) };
            let y = if p.y_m == 0.0 { 0.001 } else { f64::from(p.y_m) };
            let r = x.hypot(y);
            if r > f64::from(params.max_radius_m) {
                continue;
            }
            let mut theta = y.atan2(x).to_degrees();
            if theta < 0.0 {
                theta += 360.0;
            }
            let ring = ((r / ring_gap) as usize).min(nr - 1);
            let sector = ((theta / sector_gap) as usize).min(ns - 1);
            matrix[ring * ns + sector] = 1.0;
        }
        let ring_key = matrix.chunks(ns).map(|row| row.iter().sum::<f32>() / ns as f32).collect();
        let sector_key = (0..ns).map(|s| (0..nr).map(|r| matrix[r * ns + s]).sum::<f32>() / nr as f32).collect();
        Ok(ScanContext { rings: nr, sectors: ns, matrix, ring_key, sector_key })
    }

    /// Rings and sectors.
    pub fn shape(&self) -> (usize, usize) {
        (self.rings, self.sectors)
    }

    /// The reference's distance to `other`, with the column shift of `other` that gives it:
    /// shifting `other`'s columns right by that many sectors aligns it with `self`.
    pub fn distance(&self, other: &ScanContext, search_ratio: f32) -> Result<(f32, usize), BaselineError> {
        if self.shape() != other.shape() {
            return Err(BaselineError::Mismatch {
                method: "ScanContext",
                message: format!("{:?} against {:?} bins", self.shape(), other.shape()),
            });
        }
        let ns = self.sectors;
        // 1. Sector-key alignment over every shift.
        let key_distance = |shift: usize| -> f32 {
            (0..ns).map(|s| (self.sector_key[(s + shift) % ns] - other.sector_key[s]).powi(2)).sum::<f32>()
        };
        let mut best_shift = 0;
        let mut best_key = f32::INFINITY;
        for shift in 0..ns {
            let d = key_distance(shift);
            if d < best_key {
                (best_key, best_shift) = (d, shift);
            }
        }
        // 2–3. The full distance around it.
        let radius = (0.5 * search_ratio * ns as f32).round() as usize;
        let mut best = (f32::INFINITY, best_shift);
        for delta in 0..=radius.min(ns / 2) {
            for shift in [(best_shift + delta) % ns, (best_shift + ns - delta % ns) % ns] {
                let d = self.direct_distance(other, shift);
                if d < best.0 || (d == best.0 && shift < best.1) {
                    best = (d, shift);
                }
            }
        }
        Ok(best)
    }

    /// 1 − mean cosine similarity of the columns non-empty in both, `other` shifted right by
    /// `shift` sectors; 1 when no column is non-empty in both (the reference divides by zero).
    fn direct_distance(&self, other: &ScanContext, shift: usize) -> f32 {
        let (nr, ns) = (self.rings, self.sectors);
        let mut sum = 0.0f64;
        let mut columns = 0usize;
        for s in 0..ns {
            let a = |r: usize| self.matrix[r * ns + (s + shift) % ns];
            let b = |r: usize| other.matrix[r * ns + s];
            let (mut dot, mut na, mut nb) = (0.0f64, 0.0f64, 0.0f64);
            for r in 0..nr {
                let (x, y) = (f64::from(a(r)), f64::from(b(r)));
                dot += x * y;
                na += x * x;
                nb += y * y;
            }
            if na > 0.0 && nb > 0.0 {
                sum += dot / (na.sqrt() * nb.sqrt());
                columns += 1;
            }
        }
        if columns == 0 { 1.0 } else { (1.0 - sum / columns as f64) as f32 }
    }
}

/// A map of ScanContexts, searched as the reference does: the nearest ring keys (exact, by
/// brute force — what the reference's KD tree returns), re-ranked by the full distance.
#[derive(Debug, Clone, Default)]
pub struct ScanContextIndex {
    entries: Vec<ScanContext>,
}

impl ScanContextIndex {
    /// An empty map.
    pub fn new() -> Self {
        ScanContextIndex::default()
    }
    /// Add an entry; its index is the number of entries before it.
    pub fn add(&mut self, entry: ScanContext) -> Result<(), BaselineError> {
        if let Some(first) = self.entries.first()
            && first.shape() != entry.shape()
        {
            return Err(BaselineError::Mismatch {
                method: "ScanContext",
                message: format!("entry of {:?} bins in a map of {:?}", entry.shape(), first.shape()),
            });
        }
        self.entries.push(entry);
        Ok(())
    }
    /// Entries.
    pub fn len(&self) -> usize {
        self.entries.len()
    }
    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The `params.candidates` entries nearest by ring key, ranked by the full distance (nearest
    /// first; ties by entry): (entry, distance).
    pub fn search(&self, query: &ScanContext, params: &ScanContextParams) -> Result<Vec<(usize, f32)>, BaselineError> {
        let mut by_key: Vec<(usize, f32)> = self
            .entries
            .iter()
            .enumerate()
            .map(|(i, e)| {
                let d: f32 = e.ring_key.iter().zip(&query.ring_key).map(|(a, b)| (a - b).powi(2)).sum();
                (i, d)
            })
            .collect();
        by_key.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        by_key.truncate(params.candidates);
        let mut ranked = by_key
            .into_iter()
            .map(|(i, _)| Ok((i, query.distance(&self.entries[i], params.search_ratio)?.0)))
            .collect::<Result<Vec<_>, BaselineError>>()?;
        ranked.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        Ok(ranked)
    }
}
