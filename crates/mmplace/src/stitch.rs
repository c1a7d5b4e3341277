//! Turntable stitching for every adapter: heatmaps (and turntable readings) in, one panorama
//! and its descriptor out per rotation cycle. The stitching itself is the core's
//! ([`mmplace_core::stitch`]); this adds the encoder that describes panoramas.

pub use mmplace_core::stitch::{
    Blend, CycleStep, Fallback, OffsetEstimate, Panorama, StitchCounters, StitchError, StitchMethod, StitchOptions,
};

use mmplace_core::Heatmap;
use mmplace_model::{Encoder, ModelError};

use crate::Error;

/// The encoder for panoramas: the same ONNX model (its trained weights) run over a panorama's
/// rows instead of a frame's — every block is a convolution or a pool, so the weights apply
/// to any width and the descriptor grows with it (96 rows → 3 × the single-frame length).
/// The model must take as many range bins as the stitcher keeps.
pub fn panorama_encoder(onnx: &[u8], options: &StitchOptions) -> Result<Encoder, Error> {
    let encoder = Encoder::from_onnx_bytes_with_rows(onnx, options.panorama_rows)?;
    let c = encoder.contract();
    if c.range_bins != options.range_bins {
        return Err(ModelError::Contract(format!(
            "the model takes {} range bins and the stitcher keeps {}: set the stitcher's range_bins to the model's",
            c.range_bins, options.range_bins
        ))
        .into());
    }
    Ok(encoder)
}

/// The encoder input of a panorama: its values divided by their maximum (the contract every
/// encoder here keeps).
pub fn panorama_input(panorama: &Panorama) -> Result<Vec<f32>, Error> {
    let max = panorama.values.iter().copied().fold(0.0f32, f32::max);
    if !(max > 0.0 && max.is_finite()) {
        return Err(ModelError::Input(format!("the panorama's maximum is {max}: nothing to normalise by")).into());
    }
    Ok(panorama.values.iter().map(|v| v / max).collect())
}

/// A completed cycle: its panorama and, with an encoder, its descriptor.
#[derive(Debug, Clone)]
pub struct StitchedPlace {
    /// The panorama.
    pub panorama: Panorama,
    /// Its descriptor, when the stitcher has an encoder.
    pub descriptor: Option<Vec<f32>>,
}

/// The streaming stitcher every adapter shares: push each frame's heatmap (with the
/// turntable's angle when a turntable stream is connected); a [`StitchedPlace`] comes out when
/// a rotation cycle completes.
#[derive(Debug)]
pub struct Stitcher {
    inner: mmplace_core::stitch::Stitcher,
    encoder: Option<Encoder>,
}

impl Stitcher {
    /// A stitcher; `encoder` (from [`panorama_encoder`]) describes each panorama.
    pub fn new(options: StitchOptions, encoder: Option<Encoder>) -> Result<Self, Error> {
        if let Some(e) = &encoder {
            let c = e.contract();
            if (c.angle_bins, c.range_bins) != (options.panorama_rows, options.range_bins) {
                return Err(ModelError::Contract(format!(
                    "the encoder takes {}×{} and the panoramas are {}×{}; make it with panorama_encoder",
                    c.angle_bins, c.range_bins, options.panorama_rows, options.range_bins
                ))
                .into());
            }
        }
        Ok(Stitcher { inner: mmplace_core::stitch::Stitcher::new(options)?, encoder })
    }

    /// The options.
    pub fn options(&self) -> &StitchOptions {
        self.inner.options()
    }

    /// What it has done.
    pub fn counters(&self) -> &StitchCounters {
        self.inner.counters()
    }

    /// The descriptor length of its panoramas (0 without an encoder).
    pub fn descriptor_dim(&self) -> usize {
        self.encoder.as_ref().map_or(0, |e| e.contract().descriptor_dim)
    }

    /// The panorama encoder, if any.
    pub fn encoder(&self) -> Option<&Encoder> {
        self.encoder.as_ref()
    }

    /// Frames in the cycle under way.
    pub fn cycle_frames(&self) -> usize {
        self.inner.cycle_frames()
    }

    /// The cycle under way stitched so far (a display of the panorama as it grows).
    pub fn partial(&self) -> Option<Panorama> {
        self.inner.partial()
    }

    /// Push the next frame. A frame that is refused (wrong size, NaN) changes nothing: the
    /// cycle under way goes on with the next good frame.
    pub fn push(&mut self, heatmap: &Heatmap, turntable_deg: Option<f64>) -> Result<Option<StitchedPlace>, Error> {
        match self.inner.push(heatmap, turntable_deg)? {
            Some(p) => self.describe(p).map(Some),
            None => Ok(None),
        }
    }

    /// The end of the input: the cycle under way, if it spans enough.
    pub fn finish(&mut self) -> Result<Option<StitchedPlace>, Error> {
        match self.inner.finish() {
            Some(p) => self.describe(p).map(Some),
            None => Ok(None),
        }
    }

    fn describe(&self, panorama: Panorama) -> Result<StitchedPlace, Error> {
        let descriptor = match &self.encoder {
            Some(e) => Some(e.embed(&panorama_input(&panorama)?)?),
            None => None,
        };
        Ok(StitchedPlace { panorama, descriptor })
    }
}
