//! A physically based FMCW radar and world simulator for the TI AWR1642, writing data in the
//! formats real captures come in (DCA1000 `.bin`, TI `.cfg`, milliSonic-style sequences).
//!
//! - [`world`] and [`areas`]: seeded worlds (campus, city roads, underground parking) made of
//!   scatterers, occluders and mirror walls;
//! - [`motion`]: routes driven in passes with controlled lateral and heading offsets, and a
//!   turntable;
//! - [`radar`]: the front end (array, beat signals, radar equation, pattern, multipath,
//!   leakage, noise, ADC);
//! - [`sequence`]: a world + drive + radar, simulated frame by frame;
//! - [`dataset`]: the benchmark presets laid out like milliSonic.
//!
//! Pure like the core: no files, threads or clocks; callers parallelise over frames.

pub mod areas;
pub mod dataset;
pub mod geometry;
pub mod motion;
pub mod radar;
pub mod sequence;
pub mod world;

pub use geometry::Pose2;
pub use radar::{FrontEndSpec, RadarSim};
pub use sequence::{FrameTruth, Sequence, SequenceSpec, TurntableUse};
pub use world::{Area, World};

/// Why a simulation cannot be set up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// The radar configuration cannot be simulated.
    #[error("radar configuration: {0}")]
    Config(String),
    /// The sequence or dataset description is unusable.
    #[error("simulation spec: {0}")]
    Spec(String),
}
