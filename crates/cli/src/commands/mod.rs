pub mod heatmap;
pub mod preview;
pub mod radar_config;
pub mod simulate;
