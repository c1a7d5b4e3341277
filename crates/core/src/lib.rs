//! The pure core of mmplace: bytes in, values out.
//!
//! - [`config`]: the radar configuration, from TI mmWave `.cfg` files or JSON.
//! - [`capture`]: DCA1000 raw captures (frame layout, streaming reader and writer, split files,
//!   recorded UDP packet streams).
//! - [`heatmap`]: the range–azimuth heatmap of mmPlace, planned once and computed per frame.
//! - [`pointcloud`]: IF → 2-D point cloud by CFAR (the point-cloud baselines' input).
//! - [`pose`]: the pose type of odometry, maps and matches.
//! - [`uart`]: the TI demo's UART data stream (frames, TLVs, the azimuth heatmap, points).
//! - [`stitch`]: turntable heatmap stitching (RP-HC / FS-HC panoramas of a rotation cycle).
//! - [`turntable`]: the turntable's serial line protocol (`docs/turntable-protocol.md`).
//!
//! Nothing here opens files, spawns threads, reads clocks or knows about JavaScript, so the
//! crate builds for `wasm32-unknown-unknown` and `wasm32-wasip1` as well as native targets.

pub mod capture;
pub mod config;
pub mod heatmap;
pub mod pointcloud;
pub mod pose;
pub mod stitch;
pub mod turntable;
pub mod uart;

pub use capture::{CaptureError, CaptureReader, CaptureWriter, FrameLayout, RawFrame};
pub use config::{AdcFormat, ConfigError, IqOrder, LvdsLanes, LvdsStream, RadarConfig};
pub use heatmap::{Heatmap, HeatmapAxes, HeatmapError, HeatmapOptions, HeatmapPlan};
pub use num_complex::{Complex, Complex32};
pub use pose::Pose;
