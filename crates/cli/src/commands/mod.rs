pub mod heatmap;
pub mod radar_config;
