pub mod bench;
pub mod compare;
pub mod demo;
pub mod eval;
pub mod heatmap;
pub mod map;
pub mod model;
pub mod pointcloud;
pub mod preview;
pub mod radar_config;
pub mod simulate;
pub mod stitched;
pub mod stream;
#[cfg(feature = "train")]
pub mod train;

/// A `--sequences 1,2,3` list as sequence indices.
pub fn parse_indices(list: &str) -> anyhow::Result<Vec<usize>> {
    use anyhow::Context;
    list.split(',')
        .map(|x| x.trim().parse::<usize>().with_context(|| format!("`{x}` in --sequences is not an index")))
        .collect()
}
