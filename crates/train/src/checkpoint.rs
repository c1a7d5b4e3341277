//! The whole training state as bytes: a run stopped at any epoch boundary resumes exactly.
//!
//! Layout: magic `MMPTRAIN`, u32 version, u64 header length, JSON header (config, progress,
//! history, hard-negative cache, best epoch), then little-endian f32 blocks: weights, momentum
//! and, if any, the best weights — each in architecture order (kernel then bias per block) —
//! and finally a u32 FNV-1a checksum of everything before it.

use mmplace_model::onnx_writer::{Architecture, ConvWeights, random_weights};
use serde::{Deserialize, Serialize};

use crate::trainer::{EpochReport, TrainConfig};
use crate::{TrainError, network};

const MAGIC: &[u8; 8] = b"MMPTRAIN";
const VERSION: u32 = 1;

/// The best epoch so far.
#[derive(Debug, Clone, PartialEq)]
pub struct Best {
    /// 1-based epoch.
    pub epoch: usize,
    /// Its validation recall@1.
    pub validation_recall_at_1: f64,
    /// Its weights.
    pub weights: Vec<ConvWeights>,
}

/// Everything a training run needs to go on.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainState {
    /// Hyper-parameters (a resume must use the same, epochs aside).
    pub config: TrainConfig,
    /// Epochs finished.
    pub epochs_done: usize,
    /// Current weights.
    pub weights: Vec<ConvWeights>,
    /// SGD momentum buffers, shaped as the weights.
    pub momentum: Vec<ConvWeights>,
    /// Best epoch by validation recall@1.
    pub best: Option<Best>,
    /// Per-epoch reports.
    pub history: Vec<EpochReport>,
    /// Each training query's hard negatives of its last mining (database indices).
    pub hard_negatives: Vec<Vec<u32>>,
}

#[derive(Serialize, Deserialize)]
struct Header {
    config: TrainConfig,
    epochs_done: usize,
    history: Vec<EpochReport>,
    hard_negatives: Vec<Vec<u32>>,
    best_epoch: Option<usize>,
    best_recall: Option<f64>,
}

impl TrainState {
    /// A fresh run: He-normal weights from the config's seed, zero momentum.
    pub fn new(config: TrainConfig) -> Self {
        let arch = Architecture::from(&config.arch);
        let weights = random_weights(&arch, config.seed);
        let momentum = weights
            .iter()
            .map(|w| ConvWeights { weight: vec![0.0; w.weight.len()], bias: vec![0.0; w.bias.len()] })
            .collect();
        TrainState {
            config,
            epochs_done: 0,
            weights,
            momentum,
            best: None,
            history: Vec::new(),
            hard_negatives: vec![],
        }
    }

    /// The weights to ship: the best epoch's, else the current ones.
    pub fn best_weights(&self) -> &[ConvWeights] {
        self.best.as_ref().map_or(&self.weights, |b| &b.weights)
    }

    /// Serialise.
    pub fn to_bytes(&self) -> Result<Vec<u8>, TrainError> {
        let header = Header {
            config: self.config.clone(),
            epochs_done: self.epochs_done,
            history: self.history.clone(),
            hard_negatives: self.hard_negatives.clone(),
            best_epoch: self.best.as_ref().map(|b| b.epoch),
            best_recall: self.best.as_ref().map(|b| b.validation_recall_at_1),
        };
        let json = serde_json::to_vec(&header).map_err(|e| TrainError::Checkpoint(e.to_string()))?;
        let mut out = Vec::new();
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
        out.extend_from_slice(&(json.len() as u64).to_le_bytes());
        out.extend_from_slice(&json);
        let mut blocks = vec![&self.weights, &self.momentum];
        if let Some(b) = &self.best {
            blocks.push(&b.weights);
        }
        for set in blocks {
            for w in set {
                for v in w.weight.iter().chain(&w.bias) {
                    out.extend_from_slice(&v.to_le_bytes());
                }
            }
        }
        let sum = fnv1a(&out);
        out.extend_from_slice(&sum.to_le_bytes());
        Ok(out)
    }

    /// Read back what [`TrainState::to_bytes`] wrote; anything else is refused with the reason.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, TrainError> {
        let bad = |m: String| TrainError::Checkpoint(m);
        if bytes.len() < 24 || &bytes[..8] != MAGIC {
            return Err(bad("not an mmplace training checkpoint (bad magic)".into()));
        }
        let (body, tail) = bytes.split_at(bytes.len() - 4);
        let stored = u32::from_le_bytes([tail[0], tail[1], tail[2], tail[3]]);
        if fnv1a(body) != stored {
            return Err(bad("checksum mismatch: the file is truncated or corrupt".into()));
        }
        let version = u32::from_le_bytes([body[8], body[9], body[10], body[11]]);
        if version != VERSION {
            return Err(bad(format!("version {version}; this build reads version {VERSION}")));
        }
        let mut len8 = [0u8; 8];
        len8.copy_from_slice(&body[12..20]);
        let json_len = usize::try_from(u64::from_le_bytes(len8)).map_err(|_| bad("header length too large".into()))?;
        let json_end = 20usize
            .checked_add(json_len)
            .filter(|&e| e <= body.len())
            .ok_or_else(|| bad(format!("header of {json_len} bytes does not fit in {} bytes", body.len())))?;
        let header: Header = serde_json::from_slice(&body[20..json_end]).map_err(|e| bad(format!("header: {e}")))?;
        let arch = Architecture::from(&header.config.arch);
        let shapes: Vec<(usize, usize)> =
            (0..arch.channels.len()).map(|k| (arch.channels[k] * arch.in_channels(k) * 9, arch.channels[k])).collect();
        let per_set: usize = shapes.iter().map(|(w, b)| w + b).sum();
        let sets = if header.best_epoch.is_some() { 3 } else { 2 };
        let data = &body[json_end..];
        if data.len() != sets * per_set * 4 {
            return Err(bad(format!("{} bytes of weights; the architecture needs {}", data.len(), sets * per_set * 4)));
        }
        let mut floats = data.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]));
        let mut read_set = || -> Vec<ConvWeights> {
            shapes
                .iter()
                .map(|&(nw, nb)| ConvWeights {
                    weight: floats.by_ref().take(nw).collect(),
                    bias: floats.by_ref().take(nb).collect(),
                })
                .collect()
        };
        let weights = read_set();
        let momentum = read_set();
        let best = match (header.best_epoch, header.best_recall) {
            (Some(epoch), Some(validation_recall_at_1)) => {
                Some(Best { epoch, validation_recall_at_1, weights: read_set() })
            }
            _ => None,
        };
        network::check_weights(&arch, &weights)?;
        Ok(TrainState {
            config: header.config,
            epochs_done: header.epochs_done,
            weights,
            momentum,
            best,
            history: header.history,
            hard_negatives: header.hard_negatives,
        })
    }
}

/// 32-bit FNV-1a.
fn fnv1a(bytes: &[u8]) -> u32 {
    bytes.iter().fold(0x811C_9DC5u32, |h, &b| (h ^ u32::from(b)).wrapping_mul(0x0100_0193))
}
