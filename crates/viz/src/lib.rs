//! Pictures people look at, rendered fully in memory.
//!
//! Every function here is pure: data in, PNG bytes out. Nothing touches the
//! file system or the system's fonts, so the crate also builds (and renders the
//! same pixels) on `wasm32-unknown-unknown`.
//!
//! Geometry (cells, lines, points, frames) is drawn with `plotters` on an
//! in-memory RGB buffer. Text is rasterised by this crate itself from the
//! DejaVu Sans bytes embedded by the `dejavu` crate, using `ab_glyph`. We do
//! not use plotters' own text path: in plotters 0.3.7 `register_font` and the
//! `ab_glyph` font backend are compiled out on `wasm32`, where plotters instead
//! measures text through the browser DOM and panics when asked to draw glyphs
//! into a bitmap. Drawing text ourselves keeps the output identical on every
//! target and keeps the library free of panics.
//!
//! Inputs are validated before anything is drawn: NaN or infinite values are
//! refused with an error naming the first bad index rather than being rendered
//! as some arbitrary colour.

mod chart;
mod colour;
mod encode;
mod heatmap;
mod line;
mod text;
mod ticks;
mod topdown;

pub use heatmap::{ColourScale, HeatmapImage, heatmap_grid_png, heatmap_png};
pub use line::{Series, line_plot_png};
pub use topdown::{Scatter, Segment, Segments, top_down_png};

/// Smallest accepted image side, in pixels. Below this the axes, labels and
/// colour bar leave no room for the data.
pub const MIN_SIDE_PX: u32 = 120;
/// Largest accepted image side, in pixels. Caps the RGB buffer (3 bytes per
/// pixel) at a size that cannot exhaust memory by accident, e.g. in a browser.
pub const MAX_SIDE_PX: u32 = 8192;

/// Everything that can go wrong while turning data into a picture.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum VizError {
    /// There is nothing to draw (no cells, no points, no series).
    #[error("nothing to plot: {what} is empty")]
    Empty {
        /// Which input was empty, e.g. `"values"` or `"series"`.
        what: &'static str,
    },
    /// Two inputs that must agree in length do not.
    #[error("{what} has length {actual}, expected {expected}")]
    LengthMismatch {
        /// Which input has the wrong length, e.g. `"col_coords"`.
        what: &'static str,
        /// The length implied by the other inputs.
        expected: usize,
        /// The length actually given.
        actual: usize,
    },
    /// A value is NaN or infinite. Rendering it would silently show a made-up
    /// colour or position, so it is refused instead.
    #[error("{what}[{index}] is not finite (NaN or infinite)")]
    NonFinite {
        /// Which input holds the bad value, e.g. `"values"` or `"series[1].points"`.
        what: String,
        /// Index of the first bad element within that input.
        index: usize,
    },
    /// Axis coordinates must be strictly increasing or strictly decreasing,
    /// otherwise cell boundaries are undefined.
    #[error("{what} is not strictly monotonic at index {index}")]
    NotMonotonic {
        /// Which coordinate array, e.g. `"row_coords"`.
        what: &'static str,
        /// First index where the direction changes or a value repeats.
        index: usize,
    },
    /// A decibel colour scale was asked for but a value is negative; dB of a
    /// magnitude is only defined for magnitudes >= 0.
    #[error("decibel scale needs non-negative magnitudes, values[{index}] is negative")]
    NegativeMagnitude {
        /// Index of the first negative value.
        index: usize,
    },
    /// The colour scale parameters are unusable (e.g. a floor that is not a
    /// finite negative number of dB).
    #[error("invalid colour scale: {0}")]
    InvalidScale(String),
    /// The requested image size is outside what we can lay out or allocate.
    #[error(
        "image size {width}x{height} px not supported (each side must be {MIN_SIDE_PX}..={MAX_SIDE_PX} px and leave room for the plot)"
    )]
    ImageSize {
        /// Requested width in pixels.
        width: u32,
        /// Requested height in pixels.
        height: u32,
    },
    /// The plotting backend reported an error; plotters' error types are
    /// generic over the backend, so they are carried as a message.
    #[error("plotting backend failed: {0}")]
    Backend(String),
    /// The PNG encoder reported an error.
    #[error("PNG encoding failed: {0}")]
    Encode(String),
}

/// Checks that a requested image size is within [`MIN_SIDE_PX`]..=[`MAX_SIDE_PX`].
fn check_size(width: u32, height: u32) -> Result<(), VizError> {
    let ok = |s: u32| (MIN_SIDE_PX..=MAX_SIDE_PX).contains(&s);
    if ok(width) && ok(height) { Ok(()) } else { Err(VizError::ImageSize { width, height }) }
}

#[cfg(test)]
mod test_util;
