//! Maps: built from descriptors and poses, extended, and queried — always with the encoder that
//! made them.

use mmplace_core::Pose;
use mmplace_index::{CompactParams, MapEncoder, MapIndex, Place};
use mmplace_model::Encoder;
use serde::Serialize;

use crate::Error;

/// How a map stores its descriptors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum IndexKind {
    /// f32 descriptors, searched exactly.
    Exact,
    /// PCA to `dims` components, 8 bits each, learned on the map itself.
    Compact {
        /// PCA components kept (bytes per entry − 4).
        dims: usize,
    },
}

/// The record a map keeps of the encoder that made it: the identity is compared, the label
/// (a file name, "shipped default") is for messages.
pub fn map_encoder(encoder: &Encoder, label: &str) -> MapEncoder {
    let id = encoder.identity();
    MapEncoder { key: format!("sha256:{}|{}", id.sha256, id.input_transform), label: label.to_string() }
}

/// Refuse a map whose recorded encoder is not `encoder`.
fn check_encoder(map: &MapIndex, encoder: &Encoder, label: &str) -> Result<(), Error> {
    let mine = map_encoder(encoder, label);
    if map.dim() != encoder.contract().descriptor_dim {
        return Err(Error::Index(mmplace_index::IndexError::DimensionMismatch {
            expected: map.dim(),
            got: encoder.contract().descriptor_dim,
        }));
    }
    match map.encoder() {
        Some(theirs) if theirs.key != mine.key => Err(Error::EncoderMismatch {
            map: format!("`{}` ({})", theirs.label, short_key(&theirs.key)),
            model: format!("`{}` ({})", mine.label, short_key(&mine.key)),
        }),
        _ => Ok(()),
    }
}

fn short_key(key: &str) -> &str {
    let end = key.find('|').unwrap_or(key.len()).min("sha256:".len() + 12);
    key.get(..end).unwrap_or(key)
}

/// Whether `map` records the encoder that made it. Maps written before maps recorded it do not:
/// they are accepted (they cannot be checked), and adapters should say so.
pub fn encoder_recorded(map: &MapIndex) -> bool {
    map.encoder().is_some()
}

/// Builds a map: a new one, or an existing one extended with more entries.
#[derive(Debug, Clone)]
pub struct MapBuilder {
    map: MapIndex,
    added: usize,
}

impl MapBuilder {
    /// A new, empty map for descriptors of `encoder` (labelled `label` in messages).
    pub fn new(encoder: &Encoder, label: &str) -> Result<Self, Error> {
        let mut map = MapIndex::new(encoder.contract().descriptor_dim)?;
        map.set_encoder(map_encoder(encoder, label));
        Ok(MapBuilder { map, added: 0 })
    }

    /// Extend `map`, refusing it if another encoder made it. A compact map keeps its learned
    /// basis for the new entries. A map that records no encoder (older files) cannot be checked:
    /// it is taken to be this encoder's, and from then on records it (see [`encoder_recorded`]).
    pub fn extend(mut map: MapIndex, encoder: &Encoder, label: &str) -> Result<Self, Error> {
        check_encoder(&map, encoder, label)?;
        if map.encoder().is_none() {
            map.set_encoder(map_encoder(encoder, label));
        }
        Ok(MapBuilder { map, added: 0 })
    }

    /// Add one entry.
    pub fn add(&mut self, descriptor: &[f32], place: Place) -> Result<(), Error> {
        self.map.add(descriptor, place)?;
        self.added += 1;
        Ok(())
    }

    /// Entries added through this builder.
    pub fn added(&self) -> usize {
        self.added
    }

    /// The map, in the store asked for (an exact map is compacted; a compact one stays so).
    pub fn finish(self, kind: IndexKind) -> Result<MapIndex, Error> {
        match kind {
            IndexKind::Compact { dims } if !self.map.is_compact() => {
                Ok(self.map.compact(CompactParams { dims, ..Default::default() })?)
            }
            _ => Ok(self.map),
        }
    }
}

/// One match: a map entry, how far its descriptor is, and where it was recorded.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlaceMatch {
    /// Entry index in the map.
    pub entry: usize,
    /// Descriptor distance (Euclidean; approximate for compact maps).
    pub distance: f32,
    /// Sequence (or capture) name of the entry.
    pub sequence: String,
    /// Frame number of the entry in its sequence.
    pub frame: u32,
    /// Where the entry was recorded (`x_m`, `y_m`, `yaw_deg` in JSON).
    #[serde(flatten)]
    pub pose: Pose,
}

/// Only entries recorded within `radius_m` of `pose` (heading ignored).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PosePrior {
    /// Where the radar probably is.
    pub pose: Pose,
    /// How far from it a match may be, m.
    pub radius_m: f64,
}

/// Queries a map with descriptors of the encoder that made it.
#[derive(Debug)]
pub struct Matcher {
    map: MapIndex,
}

impl Matcher {
    /// A matcher for `map`, refused if another encoder made it.
    pub fn new(map: MapIndex, encoder: &Encoder, label: &str) -> Result<Self, Error> {
        check_encoder(&map, encoder, label)?;
        Ok(Matcher { map })
    }

    /// The map.
    pub fn map(&self) -> &MapIndex {
        &self.map
    }

    /// The `k` best matches of `descriptor`, nearest first, optionally only near a prior.
    pub fn query(&self, descriptor: &[f32], k: usize, prior: Option<PosePrior>) -> Result<Vec<PlaceMatch>, Error> {
        let mut out = Vec::with_capacity(k.min(self.map.len()));
        self.query_into(descriptor, k, prior, &mut out)?;
        Ok(out)
    }

    /// [`Self::query`] into a reused buffer.
    pub fn query_into(
        &self,
        descriptor: &[f32],
        k: usize,
        prior: Option<PosePrior>,
        out: &mut Vec<PlaceMatch>,
    ) -> Result<(), Error> {
        // More matches than entries cannot be returned; a huge `k` (from JavaScript, say) must
        // not size the search's buffers.
        let k = k.min(self.map.len());
        let matches = match prior {
            Some(p) => self.map.search_near(descriptor, k, p.pose, p.radius_m)?,
            None => self.map.search(descriptor, k)?,
        };
        out.clear();
        out.extend(matches.iter().filter_map(|m| {
            let place = self.map.place(m.entry)?;
            Some(PlaceMatch {
                entry: m.entry,
                distance: m.distance,
                sequence: place.sequence.clone(),
                frame: place.frame,
                pose: place.pose,
            })
        }));
        Ok(())
    }
}
