//! One error type for every adapter, with a stable kind for the browser and the gateway.

use mmplace_core::stitch::StitchError;
use mmplace_core::{CaptureError, ConfigError, HeatmapError};
use mmplace_dataset::OdometryError;
use mmplace_index::IndexError;
use mmplace_model::ModelError;
use thiserror::Error;

/// Why the pipeline cannot go on.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum Error {
    /// The radar configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Decoding raw capture bytes.
    #[error(transparent)]
    Capture(#[from] CaptureError),
    /// Planning or computing a heatmap.
    #[error(transparent)]
    Heatmap(#[from] HeatmapError),
    /// Loading or running the encoder.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// Turntable stitching.
    #[error("stitching: {0}")]
    Stitch(#[from] StitchError),
    /// The map.
    #[error(transparent)]
    Index(#[from] IndexError),
    /// An odometry (poses) file.
    #[error("poses: {0}")]
    Odometry(#[from] OdometryError),
    /// A map made by another encoder than the one asked to query or extend it.
    #[error(
        "the map was made by encoder {map}, not by {model}: descriptors of different encoders cannot be compared; \
         use the map's encoder or build a new map"
    )]
    EncoderMismatch {
        /// The map's encoder (label and identity).
        map: String,
        /// The encoder given (label and identity).
        model: String,
    },
    /// The adapter's own output failed inside a frame callback (writing a file, a socket).
    #[error("output: {0}")]
    Io(String),
    /// Bytes pushed after the end of the input.
    #[error("the input was already finished")]
    Finished,
    /// The pipeline has no encoder (built for heatmaps only) but was asked for descriptors.
    #[error("this pipeline computes heatmaps only; give it an encoder for descriptors and matches")]
    NoEncoder,
}

impl Error {
    /// A short stable name of what went wrong (`config`, `capture`, `heatmap`, `model`, `stitch`, `index`,
    /// `odometry`, `encoder-mismatch`, `io`, `finished`, `no-encoder`), for JavaScript and JSON.
    pub fn kind(&self) -> &'static str {
        match self {
            Error::Config(_) => "config",
            Error::Capture(_) => "capture",
            Error::Heatmap(_) => "heatmap",
            Error::Model(_) => "model",
            Error::Stitch(_) => "stitch",
            Error::Index(_) => "index",
            Error::Odometry(_) => "odometry",
            Error::EncoderMismatch { .. } => "encoder-mismatch",
            Error::Io(_) => "io",
            Error::Finished => "finished",
            Error::NoEncoder => "no-encoder",
        }
    }
}
