//! mmplace: radar place recognition from raw single-chip mmWave radar data, as one streaming
//! pipeline that every adapter shares — the command line, the browser package and the WASI
//! gateway.
//!
//! ```text
//! bytes ──► source (CaptureStream | UdpStream) ──► RawFrame ──► HeatmapPlan ──► Heatmap
//!       ──► source (UartStream: TI demo TLV 4) ──► range spectra ──┘
//!       ──► Embedder (tract encoder) ──► descriptor ──► Matcher (map) ──► PlaceMatch
//! Heatmap (+ turntable angle) ──► Stitcher ──► Panorama per rotation cycle ──► descriptor
//! ```
//!
//! - [`load_radar_config`]: a TI `.cfg` (any encoding) or the JSON form, with overrides.
//! - [`Pipeline`]: built once; [`Pipeline::push`] takes bytes in chunks of any size and calls
//!   back per complete frame with the heatmap, the descriptor and the best matches.
//! - [`MapBuilder`] and [`Matcher`]: maps made, extended and queried only with the encoder
//!   that made them (the map file records it).
//! - [`Stitcher`]: turntable frames stitched into one panorama per rotation cycle (RP-HC or
//!   FS-HC), described by the same encoder run over the panorama ([`panorama_encoder`]).
//! - [`evaluate`]: the paper's metrics on descriptors; [`Event`]: progress for long work.
//!
//! No files, threads, clocks or JavaScript in its code: bytes in, values out (it uses
//! `mmplace-dataset` only for the pure odometry parser). Builds for native,
//! `wasm32-unknown-unknown` and `wasm32-wasip1`. Features: `default-model` (the shipped encoder
//! built in, `default_model()`), `parallel` (rayon for [`embed_all`]).
//!
//! # Example
//!
//! A capture pushed in two uneven chunks gives one heatmap per frame:
//!
//! ```
//! use mmplace::{ConfigFormat, ConfigOverrides, Pipeline, PipelineOptions, load_radar_config};
//!
//! let cfg = "channelCfg 15 3 0\nadcCfg 2 1\nadcbufCfg -1 0 1 1 1\n\
//!            profileCfg 0 77 7 6 60 0 0 60 1 64 2000 0 0 30\n\
//!            chirpCfg 0 0 0 0 0 0 0 1\nchirpCfg 1 1 0 0 0 0 0 2\nframeCfg 0 1 4 0 50 1 0\n";
//! let loaded = load_radar_config(cfg.as_bytes(), ConfigFormat::TiCfg, ConfigOverrides::default())?;
//! let frame_bytes = loaded.config.frame_bytes();
//! let mut pipeline = Pipeline::new(loaded.config, PipelineOptions::default(), None)?;
//! let capture = vec![1u8; 3 * frame_bytes + 100]; // three frames and a partial fourth
//! let mut frames = Vec::new();
//! for chunk in [&capture[..1000], &capture[1000..]] {
//!     pipeline.push(chunk, &mut |out| {
//!         frames.push((out.index, out.heatmap.values.len()));
//!         Ok(())
//!     })?;
//! }
//! assert_eq!(frames, [(0, 64 * 64), (1, 64 * 64), (2, 64 * 64)]);
//! assert_eq!(pipeline.counters().trailing_bytes, 100);
//! # Ok::<(), mmplace::Error>(())
//! ```

mod error;
mod eval;
mod map;
mod pipeline;
mod progress;
mod source;
mod stitch;

pub use error::Error;
pub use eval::{EvalInput, Evaluation, Hubness, RETRIEVED, RankedInput, evaluate, evaluate_ranked};
pub use map::{IndexKind, MapBuilder, Matcher, PlaceMatch, PosePrior, encoder_recorded, map_encoder};
pub use pipeline::{Clock, Embedder, FrameOutput, Pipeline, PipelineOptions, StageTimings};
pub use progress::{Event, quiet};
pub use source::{CaptureStream, GapPolicy, InputFormat, SourceCounters, UartStream, UdpStream};
pub use stitch::{
    Blend, CycleStep, Fallback, OffsetEstimate, Panorama, StitchCounters, StitchError, StitchMethod, StitchOptions,
    StitchedPlace, Stitcher, panorama_encoder, panorama_input,
};

pub use mmplace_core::config::{ConfigFormat, ConfigOverrides, LoadedConfig, load_radar_config};
pub use mmplace_core::turntable::{TurntableCounters, TurntableDecoder, TurntableSample};
pub use mmplace_core::uart::{DetectedPoint, UartCounters, UartDecoder, UartFrame, UartHeader, detected_points};
pub use mmplace_core::{Heatmap, HeatmapOptions, HeatmapPlan, IqOrder, LvdsLanes, Pose, RadarConfig, RawFrame};
pub use mmplace_dataset::parse_odometry;
pub use mmplace_index::{MapIndex, Place};
pub use mmplace_model::Encoder;

/// The shipped default encoder (`models/mmplace-default.onnx`): 32×512 heatmaps → 2048-d
/// descriptors. See `models/README.md` for how it was trained.
#[cfg(feature = "default-model")]
pub const DEFAULT_MODEL_ONNX: &[u8] = include_bytes!("../../../models/mmplace-default.onnx");

/// The label maps record for the shipped encoder.
pub const DEFAULT_MODEL_LABEL: &str = "mmplace-default.onnx (shipped)";

/// The shipped default encoder, loaded.
#[cfg(feature = "default-model")]
pub fn default_model() -> Result<Encoder, Error> {
    Ok(Encoder::from_onnx_bytes(DEFAULT_MODEL_ONNX)?)
}

/// Descriptors of many model inputs (`A·R` values each), `n·D` values in order, reporting
/// progress per input. With the `parallel` feature the inputs are spread over rayon's threads.
pub fn embed_all(
    encoder: &Encoder,
    inputs: &[Vec<f32>],
    on_event: &mut dyn FnMut(Event<'_>),
) -> Result<Vec<f32>, Error> {
    let d = encoder.contract().descriptor_dim;
    let mut out = vec![0.0; inputs.len() * d];
    on_event(Event::Started { stage: "descriptors", total: Some(inputs.len() as u64) });
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        // Batches run on rayon's threads; progress is reported between them, on this thread.
        const BATCH: usize = 64;
        for (inputs, out) in inputs.chunks(BATCH).zip(out.chunks_mut(BATCH * d)) {
            inputs.par_iter().zip(out.par_chunks_mut(d)).try_for_each(|(x, dst)| encoder.embed_into(x, dst))?;
            on_event(Event::Advanced { items: inputs.len() as u64 });
        }
        on_event(Event::Finished);
        Ok(out)
    }
    #[cfg(not(feature = "parallel"))]
    {
        for (x, dst) in inputs.iter().zip(out.chunks_exact_mut(d)) {
            encoder.embed_into(x, dst)?;
            on_event(Event::Advanced { items: 1 });
        }
        on_event(Event::Finished);
        Ok(out)
    }
}
