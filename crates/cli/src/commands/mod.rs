pub mod demo;
pub mod eval;
pub mod heatmap;
pub mod map;
pub mod preview;
pub mod radar_config;
pub mod simulate;
pub mod train;
