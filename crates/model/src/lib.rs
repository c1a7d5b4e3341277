//! The spatial encoder of mmPlace, run with tract from ONNX bytes.
//!
//! The I/O contract every model must keep (checked at load, refused with the reason):
//! - one input `[N, 1, A, R]` float32: a range–azimuth heatmap `[angle, range]` divided by its
//!   maximum (the paper's loader), N symbolic (batched) or 1;
//! - one output `[N, D]` float32, each row L2-normalised (checked on a probe input).
//!
//! Any further scaling of the input belongs to the model's own graph (the shipped encoders take
//! `ln(1 + x / mean x)` inside it, [`onnx_writer::InputScale`]): every caller — CLI, browser,
//! gateway — feeds the same max-normalised heatmap, and a model's transform travels with its
//! bytes, so its SHA-256 (which keys every map) covers it.
//!
//! A, R and D are read from the model, so a user's own export (PyTorch, burn, …) with that
//! contract loads and runs unchanged. One optimised plan is built per model and reused: at
//! batch 1 (a batch runs frame by frame), with its max-pools (and the ReLUs before them)
//! replaced by the faster fused pool of [`pool`], and each conv fused into that pool as a direct
//! convolution ([`conv_pool`]): in wasm, and natively on CPUs with AVX2 + FMA or AVX-512.

#[cfg(target_arch = "x86_64")]
mod conv_fma;
pub mod conv_pool;
pub mod ensemble;
pub mod onnx_writer;
pub mod pool;
pub mod pooled;

use mmplace_core::heatmap::Heatmap;

use std::sync::Arc;

use thiserror::Error;
use tract_onnx::prelude::*;

/// Why a model cannot be used.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ModelError {
    /// The bytes are not an ONNX model tract can read.
    #[error("cannot read the ONNX model: {0}")]
    Load(String),
    /// The model does not keep the I/O contract.
    #[error("the model breaks the encoder contract: {0}")]
    Contract(String),
    /// Input of the wrong size, or not finite.
    #[error("input: {0}")]
    Input(String),
    /// tract failed while running.
    #[error("inference failed: {0}")]
    Run(String),
}

fn load_err(e: impl std::fmt::Display) -> ModelError {
    ModelError::Load(format!("{e:#}"))
}

/// Shapes the encoder takes and gives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Contract {
    /// Heatmap rows (angle bins) A.
    pub angle_bins: usize,
    /// Heatmap columns (range bins) R.
    pub range_bins: usize,
    /// Descriptor length D.
    pub descriptor_dim: usize,
    /// Whether the model declares a symbolic batch N (else N is 1). Either way the encoder runs
    /// a batch frame by frame on one batch-1 plan.
    pub batched: bool,
}

/// The input transform every encoder here is fed ([`prepare_input`]); part of an encoder's
/// identity, so a map made with another transform is never matched against.
pub const INPUT_TRANSFORM: &str = "linear heatmap, first R range bins, every k-th angle row, divided by the frame max";

/// What makes two encoders the same: the model bytes and the input transform. A map records the
/// identity of the encoder that made it, so queries with another encoder are refused.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct EncoderIdentity {
    /// SHA-256 of the ONNX bytes, lowercase hex.
    pub sha256: String,
    /// The input transform ([`INPUT_TRANSFORM`]).
    pub input_transform: String,
}

impl EncoderIdentity {
    /// The identity of ONNX `bytes` fed through [`prepare_input`].
    pub fn of_onnx(bytes: &[u8]) -> Self {
        use sha2::{Digest, Sha256};
        let digest = Sha256::digest(bytes);
        let sha256 = digest.iter().map(|b| format!("{b:02x}")).collect();
        EncoderIdentity { sha256, input_transform: INPUT_TRANSFORM.to_string() }
    }

    /// A short form for messages: the first 12 hex digits.
    pub fn short(&self) -> &str {
        &self.sha256[..self.sha256.len().min(12)]
    }
}

impl std::fmt::Display for EncoderIdentity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "sha256:{} ({})", self.short(), self.input_transform)
    }
}

/// A loaded encoder: heatmaps in, L2-normalised descriptors out.
#[derive(Debug, Clone)]
pub struct Encoder {
    plan: Arc<TypedRunnableModel>,
    contract: Contract,
    identity: EncoderIdentity,
}

impl Encoder {
    /// Load an ONNX model from bytes and check its contract.
    pub fn from_onnx_bytes(bytes: &[u8]) -> Result<Self, ModelError> {
        Self::load(bytes, None)
    }

    /// The same model run over inputs of `angle_bins` rows instead of its own: a fully
    /// convolutional encoder (convolutions, pools, flatten) applied to a wider heatmap, such as
    /// a turntable panorama; its descriptor grows with the rows. Refused when the graph cannot
    /// take the new shape (a fixed reshape, say). The identity names the rows, so a map made
    /// this way is never queried with single frames.
    pub fn from_onnx_bytes_with_rows(bytes: &[u8], angle_bins: usize) -> Result<Self, ModelError> {
        if angle_bins == 0 {
            return Err(ModelError::Input("an input needs at least one row".into()));
        }
        Self::load(bytes, Some(angle_bins))
    }

    fn load(bytes: &[u8], rows: Option<usize>) -> Result<Self, ModelError> {
        let mut model = tract_onnx::onnx().model_for_read(&mut std::io::Cursor::new(bytes)).map_err(load_err)?;
        if let Some(rows) = rows {
            let typed = model.clone().into_typed().map_err(load_err)?;
            let own = Self::check_facts(&typed)?;
            let fact = f32::fact([1, 1, rows, own.range_bins]);
            model = model
                .with_input_fact(0, fact.into())
                .and_then(|m| m.with_output_fact(0, InferenceFact::default()))
                .map_err(|e| ModelError::Contract(format!("cannot run the model over {rows} rows: {e:#}")))?;
        }
        if model.inputs.len() != 1 || model.outputs.len() != 1 {
            return Err(ModelError::Contract(format!(
                "{} inputs and {} outputs; an encoder has one of each",
                model.inputs.len(),
                model.outputs.len()
            )));
        }
        let typed = model.clone().into_typed().map_err(|e| match rows {
            Some(rows) => ModelError::Contract(format!("the model cannot take {rows} input rows ({e})")),
            None => ModelError::Contract(format!("the input shape must be [N, 1, A, R] with A and R fixed ({e})")),
        })?;
        let contract = Self::check_facts(&typed)?;
        // The plan runs one heatmap at a time: tract optimises a fixed shape much further than a
        // symbolic batch (direct convolution, pre-resolved pooling geometry), and on CPU a batch
        // of 8 is slower per frame than 8 runs at batch 1 (see examples/profile_encoder.rs).
        let single = if contract.batched {
            let fact = f32::fact([1, 1, contract.angle_bins, contract.range_bins]);
            model.with_input_fact(0, fact.into()).map_err(load_err)?.into_typed().map_err(load_err)?
        } else {
            typed
        };
        let decluttered = single.into_decluttered().map_err(load_err)?;
        // The rewrites are speed-ups only: should one fail on some unusual graph, run the model
        // as tract planned it (or with the pools alone).
        let mut rewritten = decluttered.clone();
        let single = if pool::fuse_relu_max_pools(&mut rewritten).is_ok() {
            let mut fused = rewritten.clone();
            if conv_pool::fuse_for_this_cpu(&mut fused).is_ok() { fused } else { rewritten }
        } else {
            decluttered
        };
        let plan = single.into_optimized().map_err(load_err)?.into_runnable().map_err(load_err)?;
        let mut identity = EncoderIdentity::of_onnx(bytes);
        if let Some(rows) = rows {
            identity.input_transform = format!("{}, over {rows} rows", identity.input_transform);
        }
        let encoder = Encoder { plan, contract, identity };
        encoder.check_normalised()?;
        Ok(encoder)
    }

    fn check_facts(model: &TypedModel) -> Result<Contract, ModelError> {
        let bad = |m: String| Err(ModelError::Contract(m));
        let input = model.input_fact(0).map_err(load_err)?;
        let output = model.output_fact(0).map_err(load_err)?;
        if input.datum_type != f32::datum_type() || output.datum_type != f32::datum_type() {
            return bad(format!(
                "input is {:?} and output {:?}; both must be float32",
                input.datum_type, output.datum_type
            ));
        }
        let dims = input.shape.dims();
        let fixed = |d: &TDim| d.to_i64().ok().map(|v| v as usize);
        if dims.len() != 4 || fixed(&dims[1]) != Some(1) {
            return bad(format!("input shape {:?}, expected [N, 1, A, R]", input.shape));
        }
        let (Some(angle_bins), Some(range_bins)) = (fixed(&dims[2]), fixed(&dims[3])) else {
            return bad(format!("input shape {:?}: A and R must be fixed numbers", input.shape));
        };
        if angle_bins == 0 || range_bins == 0 {
            return bad(format!("input shape {:?}: A and R must be positive", input.shape));
        }
        // A heatmap has at most 2^24 cells (the heatmap plan's bound); so does an encoder input.
        if angle_bins.checked_mul(range_bins).is_none_or(|cells| cells > 1 << 24) {
            return bad(format!("input shape {:?}: A × R is more than the 2^24 cells a heatmap may have", input.shape));
        }
        let batched = match fixed(&dims[0]) {
            None => true,
            Some(1) => false,
            Some(n) => return bad(format!("input batch is fixed at {n}; use 1 or a symbolic batch")),
        };
        let out = output.shape.dims();
        let Some(descriptor_dim) = (out.len() == 2).then(|| fixed(&out[1])).flatten() else {
            return bad(format!("output shape {:?}, expected [N, D] with D fixed", output.shape));
        };
        if out[0] != dims[0] {
            return bad(format!("output batch {} differs from input batch {}", out[0], dims[0]));
        }
        Ok(Contract { angle_bins, range_bins, descriptor_dim, batched })
    }

    /// Run a probe heatmap and refuse a model whose descriptors are not unit length.
    fn check_normalised(&self) -> Result<(), ModelError> {
        let c = self.contract;
        let probe: Vec<f32> = (0..c.angle_bins * c.range_bins).map(|i| ((i * 7919) % 1000) as f32 / 1000.0).collect();
        let d = self.embed(&probe)?;
        let norm = d.iter().map(|x| x * x).sum::<f32>().sqrt();
        if (norm - 1.0).abs() > 1e-3 {
            return Err(ModelError::Contract(format!(
                "descriptors must be L2-normalised; a probe input gave norm {norm}"
            )));
        }
        Ok(())
    }

    /// The model's shapes.
    pub fn contract(&self) -> Contract {
        self.contract
    }

    /// What identifies this encoder (the hash of its ONNX bytes and the input transform).
    pub fn identity(&self) -> &EncoderIdentity {
        &self.identity
    }

    /// The operators of the optimised plan, in evaluation order (what tract will run).
    pub fn plan_ops(&self) -> Vec<String> {
        let model = self.plan.model();
        model.eval_order().unwrap_or_default().into_iter().map(|id| model.node(id).op().name().to_string()).collect()
    }

    /// Descriptor of one heatmap (`A·R` values, row-major `[angle, range]`, max-normalised).
    pub fn embed(&self, heatmap: &[f32]) -> Result<Vec<f32>, ModelError> {
        self.embed_batch(heatmap, 1)
    }

    /// Descriptor of one model input written into `out` (`D` values): the pipeline's per-frame
    /// call, with no allocation of its own (tract allocates its tensors per run).
    pub fn embed_into(&self, input: &[f32], out: &mut [f32]) -> Result<(), ModelError> {
        let c = self.contract;
        if out.len() != c.descriptor_dim {
            return Err(ModelError::Input(format!(
                "output buffer of {}, descriptors have {}",
                out.len(),
                c.descriptor_dim
            )));
        }
        self.check_inputs(input, 1)?;
        self.run_one(input, out)
    }

    /// Descriptors of `n` heatmaps laid end to end: `n·D` values, row-major.
    pub fn embed_batch(&self, heatmaps: &[f32], n: usize) -> Result<Vec<f32>, ModelError> {
        self.check_inputs(heatmaps, n)?;
        let c = self.contract;
        let per = c.angle_bins * c.range_bins;
        let mut out = vec![0.0; n * c.descriptor_dim];
        for (heatmap, d) in heatmaps.chunks_exact(per).zip(out.chunks_exact_mut(c.descriptor_dim)) {
            self.run_one(heatmap, d)?;
        }
        Ok(out)
    }

    fn check_inputs(&self, heatmaps: &[f32], n: usize) -> Result<(), ModelError> {
        let c = self.contract;
        let per = c.angle_bins * c.range_bins;
        if heatmaps.len() != n * per {
            return Err(ModelError::Input(format!(
                "{} values for {n} heatmaps of {}×{} (expected {})",
                heatmaps.len(),
                c.angle_bins,
                c.range_bins,
                n * per
            )));
        }
        if let Some(i) = heatmaps.iter().position(|v| !v.is_finite()) {
            return Err(ModelError::Input(format!(
                "value {} (heatmap {}, cell {}) is not finite",
                i,
                i / per,
                i % per
            )));
        }
        Ok(())
    }

    fn run_one(&self, heatmap: &[f32], out: &mut [f32]) -> Result<(), ModelError> {
        let c = self.contract;
        let input = Tensor::from_shape(&[1, 1, c.angle_bins, c.range_bins], heatmap)
            .map_err(|e| ModelError::Input(format!("{e:#}")))?;
        let result = self.plan.run(tvec!(input.into())).map_err(|e| ModelError::Run(format!("{e:#}")))?;
        let view = result[0].to_plain_array_view::<f32>().map_err(|e| ModelError::Run(format!("{e:#}")))?;
        if view.shape() != [1, c.descriptor_dim] {
            return Err(ModelError::Run(format!(
                "output shape {:?}, expected [1, {}]",
                view.shape(),
                c.descriptor_dim
            )));
        }
        for (o, v) in out.iter_mut().zip(view.iter()) {
            *o = *v;
        }
        Ok(())
    }
}

/// The model input for `heatmap`, as the paper's loader makes it: the first `range_bins`
/// columns and every k-th angle row (see [`Heatmap::resampled`]), divided by the frame maximum.
///
/// Refused: sizes the heatmap cannot give, non-finite cells, and an all-zero heatmap (nothing
/// to normalise by — a dead capture, not a place).
pub fn prepare_input(heatmap: &Heatmap, angle_bins: usize, range_bins: usize) -> Result<Vec<f32>, ModelError> {
    let mut values = Vec::with_capacity(angle_bins * range_bins);
    prepare_input_into(heatmap, angle_bins, range_bins, &mut values)?;
    Ok(values)
}

/// [`prepare_input`] into a buffer that is reused from frame to frame (no allocation once its
/// capacity is reached).
pub fn prepare_input_into(
    heatmap: &Heatmap,
    angle_bins: usize,
    range_bins: usize,
    out: &mut Vec<f32>,
) -> Result<(), ModelError> {
    heatmap.resample_into(angle_bins, range_bins, out).map_err(|e| ModelError::Input(e.to_string()))?;
    let k = heatmap.angle_bins / angle_bins;
    if let Some(i) = out.iter().position(|v| !v.is_finite()) {
        return Err(ModelError::Input(format!(
            "heatmap cell (angle {}, range {}) is not finite",
            i / range_bins * k,
            i % range_bins
        )));
    }
    let max = out.iter().fold(0.0f32, |m, &v| m.max(v));
    if max <= 0.0 {
        return Err(ModelError::Input("the heatmap is all zero (or negative): nothing to normalise by".into()));
    }
    out.iter_mut().for_each(|v| *v /= max);
    Ok(())
}
