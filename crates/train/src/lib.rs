//! Training the mmPlace spatial encoder on CPU with burn's `flex` backend (native only).
//!
//! Follows the paper and the authors' code: per query the positive nearest in feature space among
//! database frames within 3 m, 10 hard negatives beyond 18 m mined from a per-epoch feature cache,
//! a triplet margin loss (margin √0.05, Euclidean, summed and divided by the number of negatives),
//! SGD with momentum 0.9 (no dampening), weight decay, lr × 0.5 every 5 epochs, and the best
//! epoch kept by validation recall@1.
//!
//! The crate knows nothing of files: the caller hands in frames already in memory and stores the
//! [`TrainState`] bytes (a resumable checkpoint) wherever it likes.

pub mod checkpoint;
pub mod mining;
pub mod network;
pub mod trainer;

pub use checkpoint::TrainState;
pub use mining::MiningConfig;
pub use trainer::{
    Augment, EpochReport, Event, Frames, HeldOut, TrainConfig, TrainingSet, run_epoch, validation_recall_at_1,
};

use thiserror::Error;

/// What went wrong while training.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum TrainError {
    /// Weights that do not fit the architecture.
    #[error("weights: {0}")]
    Weights(String),
    /// Training data that cannot be used.
    #[error("training data: {0}")]
    Data(String),
    /// A checkpoint that cannot be read.
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    /// The tensor backend failed.
    #[error("backend: {0}")]
    Backend(String),
    /// The loss or the weights became NaN or infinite.
    #[error("training diverged: {0}")]
    Diverged(String),
}
