//! The streaming pipeline: raw bytes → frames → heatmap → descriptor → matches.

use mmplace_core::{Heatmap, HeatmapOptions, HeatmapPlan, RadarConfig, RawFrame};
use mmplace_model::{Encoder, prepare_input_into};

use crate::Error;
use crate::map::{Matcher, PlaceMatch, PosePrior};
use crate::source::{Delivered, GapPolicy, InputFormat, Source, SourceCounters};

/// Everything one frame gave, borrowed from the pipeline until the next frame.
#[derive(Debug)]
pub struct FrameOutput<'a> {
    /// Frame index in the capture.
    pub index: u64,
    /// The range–azimuth heatmap.
    pub heatmap: &'a Heatmap,
    /// The descriptor, when the pipeline has an encoder.
    pub descriptor: Option<&'a [f32]>,
    /// The best matches, nearest first, when a map is attached.
    pub matches: &'a [PlaceMatch],
    /// How long each stage took, when the pipeline has a clock ([`Pipeline::set_clock`]).
    pub timings: Option<StageTimings>,
}

/// Time spent per stage on one frame, in the clock's unit (milliseconds for the adapters).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct StageTimings {
    /// Raw frame (or UART range spectra) → range–azimuth heatmap.
    pub heatmap_ms: f64,
    /// Heatmap → model input → descriptor.
    pub encoder_ms: f64,
    /// Descriptor → matches against the attached map.
    pub match_ms: f64,
}

/// A monotonic clock the adapter supplies (the facade itself reads no clock): milliseconds.
pub type Clock = fn() -> f64;

/// Heatmaps to descriptors with one encoder, reusing its buffers frame after frame.
#[derive(Debug, Clone)]
pub struct Embedder {
    encoder: Encoder,
    label: String,
    input: Vec<f32>,
    descriptor: Vec<f32>,
}

impl Embedder {
    /// An embedder for `encoder`; `label` names it in messages and maps (a file name, say).
    pub fn new(encoder: Encoder, label: &str) -> Self {
        let c = encoder.contract();
        Embedder {
            input: Vec::with_capacity(c.angle_bins * c.range_bins),
            descriptor: vec![0.0; c.descriptor_dim],
            encoder,
            label: label.to_string(),
        }
    }

    /// The encoder.
    pub fn encoder(&self) -> &Encoder {
        &self.encoder
    }

    /// The encoder's label.
    pub fn label(&self) -> &str {
        &self.label
    }

    /// The descriptor of `heatmap` (cut and normalised as the encoder's input transform says).
    pub fn embed(&mut self, heatmap: &Heatmap) -> Result<&[f32], Error> {
        let c = self.encoder.contract();
        prepare_input_into(heatmap, c.angle_bins, c.range_bins, &mut self.input)?;
        self.encoder.embed_into(&self.input, &mut self.descriptor)?;
        Ok(&self.descriptor)
    }
}

/// How to build a [`Pipeline`]; everything but the configuration has a default.
#[derive(Debug, Clone)]
pub struct PipelineOptions {
    /// Heatmap options (default: the paper's, with the range crop fitted to the radar).
    pub heatmap: Option<HeatmapOptions>,
    /// What the pushed bytes are.
    pub input: InputFormat,
    /// Index of the first frame pushed (a capture read from the middle).
    pub first_frame: u64,
    /// What to do with UDP frames that lost packets.
    pub gaps: GapPolicy,
    /// Matches per frame when a map is attached.
    pub top_k: usize,
    /// Only match near this pose.
    pub prior: Option<PosePrior>,
}

impl Default for PipelineOptions {
    fn default() -> Self {
        PipelineOptions {
            heatmap: None,
            input: InputFormat::Capture,
            first_frame: 0,
            gaps: GapPolicy::default(),
            top_k: 5,
            prior: None,
        }
    }
}

/// The whole IF-to-match chain for one radar configuration, built once and fed bytes.
///
/// The same object serves a file, a socket, stdin or a serial port: [`Pipeline::push`] takes
/// bytes in any chunking and calls back once per complete frame. The pipeline's own buffers
/// (frame, heatmap, model input, descriptor, matches) are reused from frame to frame; what still
/// allocates per frame is tract's run, the index search's results, UDP reassembly and the UART
/// frame's TLV list.
#[derive(Debug)]
pub struct Pipeline {
    config: RadarConfig,
    plan: HeatmapPlan,
    source: Source,
    frame: RawFrame,
    heatmap: Heatmap,
    embedder: Option<Embedder>,
    matcher: Option<Matcher>,
    matches: Vec<PlaceMatch>,
    top_k: usize,
    prior: Option<PosePrior>,
    clock: Option<Clock>,
}

impl Pipeline {
    /// A pipeline for `config` with `options`, embedding with `embedder` when given (without one
    /// it computes heatmaps only).
    pub fn new(config: RadarConfig, options: PipelineOptions, embedder: Option<Embedder>) -> Result<Self, Error> {
        let heatmap_options = options.heatmap.unwrap_or_else(|| HeatmapOptions::for_config(&config));
        let plan = HeatmapPlan::new(&config, &heatmap_options)?;
        if let Some(e) = &embedder {
            if heatmap_options.scale != mmplace_core::heatmap::Scale::Linear {
                return Err(Error::Model(mmplace_model::ModelError::Input(
                    "the encoder takes linear heatmaps (its input transform); a dB heatmap would give wrong descriptors"
                        .into(),
                )));
            }
            let c = e.encoder().contract();
            let (a, r) = (heatmap_options.angle_bins, heatmap_options.range_bins);
            if !a.is_multiple_of(c.angle_bins) || c.range_bins > r {
                return Err(Error::Model(mmplace_model::ModelError::Input(format!(
                    "the encoder takes {}×{} inputs, which a {a}×{r} heatmap cannot give",
                    c.angle_bins, c.range_bins
                ))));
            }
        }
        let source =
            Source::new(&config, options.input, options.first_frame, options.gaps, heatmap_options.range_bins)?;
        let frame = RawFrame::zeroed(plan.layout());
        let heatmap = plan.new_heatmap();
        Ok(Pipeline {
            config,
            plan,
            source,
            frame,
            heatmap,
            embedder,
            matcher: None,
            matches: Vec::new(),
            top_k: options.top_k,
            prior: options.prior,
            clock: None,
        })
    }

    /// Match every frame against `map` from now on (refused if another encoder made it).
    pub fn attach_map(&mut self, map: mmplace_index::MapIndex) -> Result<(), Error> {
        let embedder = self.embedder.as_ref().ok_or(Error::NoEncoder)?;
        self.matcher = Some(Matcher::new(map, embedder.encoder(), embedder.label())?);
        Ok(())
    }

    /// The radar configuration.
    pub fn config(&self) -> &RadarConfig {
        &self.config
    }

    /// The heatmap plan (axes, options, layout).
    pub fn plan(&self) -> &HeatmapPlan {
        &self.plan
    }

    /// The embedder, if any.
    pub fn embedder(&self) -> Option<&Embedder> {
        self.embedder.as_ref()
    }

    /// The attached map, if any.
    pub fn matcher(&self) -> Option<&Matcher> {
        self.matcher.as_ref()
    }

    /// What the source has seen so far.
    pub fn counters(&self) -> &SourceCounters {
        self.source.counters()
    }

    /// Push bytes (one datagram per call for [`InputFormat::Udp`]; any chunking otherwise);
    /// `on_frame` is called for every frame they complete. An error from `on_frame` stops the
    /// push and is returned. For [`InputFormat::Uart`] a frame is handed out once the first
    /// bytes of the next have arrived (see [`mmplace_core::uart::UartDecoder::push`]).
    pub fn push(
        &mut self,
        bytes: &[u8],
        on_frame: &mut dyn FnMut(FrameOutput<'_>) -> Result<(), Error>,
    ) -> Result<(), Error> {
        let (source, frame, mut stage) = self.split();
        source.push(bytes, frame, &mut |d| stage.run(d, on_frame))
    }

    /// End of input: frames still being assembled are delivered; a trailing partial frame is
    /// counted (capture and UDP: [`SourceCounters::trailing_bytes`]; UART: in `dropped_bytes`).
    pub fn finish(&mut self, on_frame: &mut dyn FnMut(FrameOutput<'_>) -> Result<(), Error>) -> Result<(), Error> {
        let (source, frame, mut stage) = self.split();
        source.finish(frame, &mut |d| stage.run(d, on_frame))
    }

    /// Run one already decoded frame through the chain (frames from the simulator, say).
    pub fn process(
        &mut self,
        raw: &RawFrame,
        on_frame: &mut dyn FnMut(FrameOutput<'_>) -> Result<(), Error>,
    ) -> Result<(), Error> {
        self.split().2.run(Delivered::Raw(raw), on_frame)
    }

    /// The source and frame buffer apart from the per-frame stages, so a source can call the
    /// stages while it is borrowed.
    fn split(&mut self) -> (&mut Source, &mut RawFrame, Stages<'_>) {
        let Pipeline { plan, source, frame, heatmap, embedder, matcher, matches, top_k, prior, clock, .. } = self;
        (
            source,
            frame,
            Stages { plan, heatmap, embedder, matcher, matches, top_k: *top_k, prior: *prior, clock: *clock },
        )
    }

    /// Time every stage of every frame with `clock` from now on (`FrameOutput::timings`);
    /// `None` stops timing.
    pub fn set_clock(&mut self, clock: Option<Clock>) {
        self.clock = clock;
    }
}

/// The per-frame stages, borrowing the pipeline's parts apart from its source.
struct Stages<'p> {
    plan: &'p mut HeatmapPlan,
    heatmap: &'p mut Heatmap,
    embedder: &'p mut Option<Embedder>,
    matcher: &'p Option<Matcher>,
    matches: &'p mut Vec<PlaceMatch>,
    top_k: usize,
    prior: Option<PosePrior>,
    clock: Option<Clock>,
}

impl Stages<'_> {
    fn run(
        &mut self,
        delivered: Delivered<'_>,
        on_frame: &mut dyn FnMut(FrameOutput<'_>) -> Result<(), Error>,
    ) -> Result<(), Error> {
        let clock = self.clock;
        let now = || clock.map_or(0.0, |c| c());
        let t0 = now();
        let index = match delivered {
            Delivered::Raw(raw) => {
                self.plan.compute(raw, self.heatmap)?;
                raw.index
            }
            Delivered::Spectra { index, spectra } => {
                self.plan.compute_from_range_spectra(spectra, self.heatmap)?;
                index
            }
        };
        self.matches.clear();
        let (t1, mut t2, mut t3) = (now(), None, None);
        let descriptor = match self.embedder.as_mut() {
            Some(e) => {
                let d = e.embed(self.heatmap)?;
                t2 = Some(now());
                if let Some(m) = self.matcher {
                    m.query_into(d, self.top_k, self.prior, self.matches)?;
                    t3 = Some(now());
                }
                Some(d)
            }
            None => None,
        };
        // A stage that did not run took no time.
        let timings = clock.map(|_| {
            let encoded = t2.unwrap_or(t1);
            StageTimings { heatmap_ms: t1 - t0, encoder_ms: encoded - t1, match_ms: t3.unwrap_or(encoded) - encoded }
        });
        on_frame(FrameOutput { index, heatmap: self.heatmap, descriptor, matches: self.matches, timings })
    }
}
