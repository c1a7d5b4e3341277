//! The place map: L2-normalised descriptors with their poses, searched by Euclidean distance.
//!
//! Two stores behind one API:
//! - **exact**: f32 descriptors, brute force done well (norms kept, 8-lane dot products the
//!   compiler vectorises, several queries per pass over the map);
//! - **compact**: learned on the map's own descriptors — PCA to `dims` components, each stored
//!   as an 8-bit code (per-component range), plus the squared norm of what PCA drops. The query
//!   stays in f32 (asymmetric distance), so `dims + 4` bytes per entry; 6144-d paper
//!   descriptors at 252 bytes instead of 24 KiB.
//!
//! Entries can be added at any time (a map grows while driving; compact entries are encoded
//! with the learned basis), searched for the top K, or only near a pose prior. The binary file
//! format is in [`mod@format`]. Pure: no files, threads or clocks.

pub mod format;
pub mod kernels;
pub mod pca;

use std::collections::HashMap;

use thiserror::Error;

pub use mmplace_core::Pose;
pub use pca::Pca;

/// What went wrong.
#[derive(Debug, Error, PartialEq)]
#[non_exhaustive]
pub enum IndexError {
    /// A descriptor of another length than the map's.
    #[error("descriptor of {got} values; this map holds {expected}-d descriptors")]
    DimensionMismatch {
        /// The map's descriptor length.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// A descriptor with a NaN or infinite value.
    #[error("descriptor value {index} is {value}")]
    NotFinite {
        /// Position of the first bad value.
        index: usize,
        /// The value.
        value: f32,
    },
    /// A batch of queries that does not divide into descriptors.
    #[error("descriptor: {0}")]
    Descriptor(String),
    /// A parameter that cannot be used.
    #[error("parameter: {0}")]
    Parameter(String),
    /// A map file that cannot be read.
    #[error("map file: {0}")]
    Format(String),
}

/// Where a map entry was recorded.
#[derive(Debug, Clone, PartialEq)]
pub struct Place {
    /// The radar's pose.
    pub pose: Pose,
    /// Frame number in its sequence.
    pub frame: u32,
    /// Sequence (or capture) name.
    pub sequence: String,
}

/// One search result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Match {
    /// Entry index in the map.
    pub entry: usize,
    /// Euclidean descriptor distance (approximate in compact mode).
    pub distance: f32,
}

/// How descriptors are stored.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Store {
    Exact { vectors: Vec<f32>, norms: Vec<f32> },
    Compact(Compact),
}

/// PCA + 8-bit codes + residual norms.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Compact {
    pub(crate) pca: Pca,
    /// Per component: the value of code 0 and the step between codes.
    pub(crate) low: Vec<f32>,
    pub(crate) step: Vec<f32>,
    pub(crate) codes: Vec<u8>,
    /// ‖x − mean − Pᵀ P (x − mean)‖² per entry: what the projection drops.
    pub(crate) residual: Vec<f32>,
    /// Per entry: Σ (step·code)² + residual, the query-independent part of its distance
    /// (derived from the fields above; not stored in map files).
    pub(crate) energy: Vec<f32>,
    /// The largest |energy|: the scan's rounding bound scales with it (kept, not rescanned per query).
    pub(crate) max_energy: f32,
}

impl Compact {
    /// Append the codes of projection `y` and its residual energy.
    fn push_codes(&mut self, y: &[f32], residual: f32) {
        let start = self.codes.len();
        self.codes.extend(
            y.iter()
                .zip(self.low.iter().zip(&self.step))
                .map(|(&v, (&lo, &st))| if st > 0.0 { ((v - lo) / st).round().clamp(0.0, 255.0) as u8 } else { 0 }),
        );
        self.residual.push(residual);
        let energy = kernels::entry_energy(&self.codes[start..], &self.step, residual);
        self.max_energy = self.max_energy.max(energy.abs());
        self.energy.push(energy);
    }

    /// The entry energies of stored codes (a map file keeps the codes and residuals only).
    pub(crate) fn energies(codes: &[u8], step: &[f32], residual: &[f32]) -> Vec<f32> {
        let dims = step.len().max(1);
        codes.chunks(dims).zip(residual).map(|(c, &r)| kernels::entry_energy(c, step, r)).collect()
    }

    /// Project `x` with the learned basis and append its codes.
    fn encode(&mut self, x: &[f32]) {
        let (y, residual) = self.pca.project_with_residual(x);
        self.push_codes(&y, residual);
    }
}

/// The encoder whose descriptors a map holds: descriptors of different encoders are not
/// comparable, so a map remembers which one made it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MapEncoder {
    /// What is compared (for example the hash of the model and its input transform).
    pub key: String,
    /// What people read (for example the model's file name).
    pub label: String,
}

/// The map.
#[derive(Debug, Clone, PartialEq)]
pub struct MapIndex {
    pub(crate) dim: usize,
    pub(crate) places: Vec<Place>,
    pub(crate) store: Store,
    pub(crate) encoder: Option<MapEncoder>,
}

/// How a [`MapIndex::compact`] is learned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CompactParams {
    /// PCA components kept (one byte each per entry).
    pub dims: usize,
    /// Seed of the randomised PCA.
    pub seed: u64,
}

impl Default for CompactParams {
    fn default() -> Self {
        CompactParams { dims: 248, seed: 1 }
    }
}

fn check_descriptor(dim: usize, d: &[f32]) -> Result<(), IndexError> {
    if d.len() != dim {
        return Err(IndexError::DimensionMismatch { expected: dim, got: d.len() });
    }
    if let Some(i) = d.iter().position(|v| !v.is_finite()) {
        return Err(IndexError::NotFinite { index: i, value: d[i] });
    }
    Ok(())
}

impl MapIndex {
    /// An empty exact map of `dim`-d descriptors.
    pub fn new(dim: usize) -> Result<Self, IndexError> {
        if dim == 0 {
            return Err(IndexError::Parameter("descriptor length 0".into()));
        }
        Ok(MapIndex {
            dim,
            places: Vec::new(),
            store: Store::Exact { vectors: Vec::new(), norms: Vec::new() },
            encoder: None,
        })
    }

    /// The encoder that made the descriptors, if the map records it (maps written before this
    /// was recorded do not).
    pub fn encoder(&self) -> Option<&MapEncoder> {
        self.encoder.as_ref()
    }

    /// Record the encoder that makes this map's descriptors.
    pub fn set_encoder(&mut self, encoder: MapEncoder) {
        self.encoder = Some(encoder);
    }

    /// Descriptor length.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Entry `i`'s descriptor: as added for an exact map; for a compact map its decoded codes
    /// mapped back from the PCA subspace (the energy PCA dropped, kept as a residual norm for
    /// the map's own distances, is not in it).
    pub fn descriptor(&self, i: usize) -> Option<Vec<f32>> {
        if i >= self.len() {
            return None;
        }
        Some(match &self.store {
            Store::Exact { vectors, .. } => vectors[i * self.dim..(i + 1) * self.dim].to_vec(),
            Store::Compact(c) => {
                let dims = c.step.len();
                let y: Vec<f32> = c.codes[i * dims..(i + 1) * dims]
                    .iter()
                    .zip(c.low.iter().zip(&c.step))
                    .map(|(&code, (&lo, &st))| lo + st * f32::from(code))
                    .collect();
                c.pca.reconstruct(&y)
            }
        })
    }

    /// Entries.
    pub fn len(&self) -> usize {
        self.places.len()
    }

    /// Whether the map is empty.
    pub fn is_empty(&self) -> bool {
        self.places.is_empty()
    }

    /// The place of entry `i`.
    pub fn place(&self, i: usize) -> Option<&Place> {
        self.places.get(i)
    }

    /// All places, in entry order.
    pub fn places(&self) -> &[Place] {
        &self.places
    }

    /// Whether descriptors are stored compactly.
    pub fn is_compact(&self) -> bool {
        matches!(self.store, Store::Compact(_))
    }

    /// Bytes of descriptor storage per entry.
    pub fn bytes_per_entry(&self) -> usize {
        match &self.store {
            Store::Exact { .. } => self.dim * 4 + 4,
            Store::Compact(c) => c.pca.dims() + 4,
        }
    }

    /// Add one entry (compact maps encode it with their learned basis).
    pub fn add(&mut self, descriptor: &[f32], place: Place) -> Result<usize, IndexError> {
        check_descriptor(self.dim, descriptor)?;
        if !place.pose.is_finite() {
            return Err(IndexError::Parameter(format!("pose {:?} is not finite", place.pose)));
        }
        match &mut self.store {
            Store::Exact { vectors, norms } => {
                vectors.extend_from_slice(descriptor);
                norms.push(kernels::squared_norm(descriptor));
            }
            Store::Compact(c) => c.encode(descriptor),
        }
        self.places.push(place);
        Ok(self.places.len() - 1)
    }

    /// A compact copy of this exact map, learned on its own descriptors.
    pub fn compact(&self, params: CompactParams) -> Result<MapIndex, IndexError> {
        let Store::Exact { vectors, .. } = &self.store else {
            return Err(IndexError::Parameter("the map is already compact".into()));
        };
        let n = self.len();
        if n < 2 {
            return Err(IndexError::Parameter(format!("{n} entries: a compact map is learned from at least 2")));
        }
        let dims = params.dims.min(self.dim).min(n);
        if dims == 0 {
            return Err(IndexError::Parameter(format!("{} PCA components", params.dims)));
        }
        let pca = Pca::learn(vectors, self.dim, dims, params.seed)?;
        // Code range per component from the map's own projections (each entry projected once).
        let projected: Vec<(Vec<f32>, f32)> = vectors.chunks(self.dim).map(|x| pca.project_with_residual(x)).collect();
        let (mut low, mut high) = (vec![f32::INFINITY; dims], vec![f32::NEG_INFINITY; dims]);
        for (y, _) in &projected {
            for j in 0..dims {
                low[j] = low[j].min(y[j]);
                high[j] = high[j].max(y[j]);
            }
        }
        let step: Vec<f32> = low.iter().zip(&high).map(|(l, h)| (h - l) / 255.0).collect();
        let mut c = Compact {
            pca,
            low,
            step,
            codes: Vec::with_capacity(n * dims),
            residual: Vec::with_capacity(n),
            energy: Vec::with_capacity(n),
            max_energy: 0.0,
        };
        for (y, residual) in &projected {
            c.push_codes(y, *residual);
        }
        Ok(MapIndex {
            dim: self.dim,
            places: self.places.clone(),
            store: Store::Compact(c),
            encoder: self.encoder.clone(),
        })
    }

    /// The `k` nearest entries to `query`, nearest first.
    pub fn search(&self, query: &[f32], k: usize) -> Result<Vec<Match>, IndexError> {
        Ok(self.search_batch(query, 1, k)?.pop().unwrap_or_default())
    }

    /// The `k` nearest entries to each of `n` queries laid end to end.
    pub fn search_batch(&self, queries: &[f32], n: usize, k: usize) -> Result<Vec<Vec<Match>>, IndexError> {
        self.search_filtered(queries, n, k, None)
    }

    /// The `k` nearest entries among those recorded within `radius_m` of `prior` (a pose prior;
    /// its heading is not used).
    pub fn search_near(&self, query: &[f32], k: usize, prior: Pose, radius_m: f64) -> Result<Vec<Match>, IndexError> {
        if !(radius_m >= 0.0 && prior.x_m.is_finite() && prior.y_m.is_finite()) {
            return Err(IndexError::Parameter(format!("prior ({}, {}) m, radius {radius_m} m", prior.x_m, prior.y_m)));
        }
        let allowed: Vec<usize> =
            (0..self.len()).filter(|&i| self.places[i].pose.distance_m(&prior) <= radius_m).collect();
        Ok(self.search_filtered(query, 1, k, Some(&allowed))?.pop().unwrap_or_default())
    }

    fn search_filtered(
        &self,
        queries: &[f32],
        n: usize,
        k: usize,
        allowed: Option<&[usize]>,
    ) -> Result<Vec<Vec<Match>>, IndexError> {
        if queries.len() != n * self.dim {
            return Err(IndexError::Descriptor(format!("{} values for {n} queries of {}", queries.len(), self.dim)));
        }
        for q in queries.chunks(self.dim) {
            check_descriptor(self.dim, q)?;
        }
        let k = k.min(self.len());
        if k == 0 || n == 0 {
            return Ok(vec![Vec::new(); n]);
        }
        let mut tops: Vec<kernels::TopK> = (0..n).map(|_| kernels::TopK::new(k)).collect();
        match &self.store {
            Store::Exact { vectors, norms } => {
                let qnorms: Vec<f32> = queries.chunks(self.dim).map(kernels::squared_norm).collect();
                kernels::exact_scan(vectors, norms, self.dim, queries, &qnorms, allowed, &mut tops);
            }
            Store::Compact(c) => {
                let prepared: Vec<kernels::CompactQuery> = queries
                    .chunks(self.dim)
                    .map(|q| {
                        let (y, rq) = c.pca.project_with_residual(q);
                        kernels::CompactQuery::new(&y, &c.low, &c.step, rq)
                    })
                    .collect();
                kernels::compact_scan(&c.codes, &c.energy, c.max_energy, &prepared, allowed, &mut tops);
            }
        }
        Ok(tops.into_iter().map(|t| t.into_sorted()).collect())
    }

    /// Sequence names in first-seen order, and each entry's position in that list.
    pub(crate) fn sequence_table(&self) -> (Vec<String>, Vec<u32>) {
        let mut names = Vec::new();
        let mut ids = HashMap::new();
        let per_entry = self
            .places
            .iter()
            .map(|p| {
                *ids.entry(p.sequence.clone()).or_insert_with(|| {
                    names.push(p.sequence.clone());
                    names.len() as u32 - 1
                })
            })
            .collect();
        (names, per_entry)
    }
}
