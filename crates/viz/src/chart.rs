//! Shared chart scaffolding: sizes, margins, the plot frame, axes with ticks,
//! legends, and the render-then-encode pipeline.
//!
//! We lay charts out ourselves instead of using plotters' mesh and caption
//! because those go through plotters' text path (see crate docs). plotters is
//! still used for the coordinate mapping and for drawing all geometry.

use std::ops::Range;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::VizError;
use crate::text::{Font, HAlign, TextItem, VAlign};
use crate::ticks::Tick;

/// The plotters chart type every plot here uses: linear f64 axes.
pub(crate) type Chart<'a, 'b> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
/// A drawing area in plain pixel coordinates (for frames, ticks, legends).
pub(crate) type Root<'b> = DrawingArea<BitMapBackend<'b>, Shift>;

/// Maps any displayable plotters error to [`VizError::Backend`]; plotters'
/// error types are generic over the backend, so only the message survives.
pub(crate) fn backend_err<E: std::fmt::Display>(e: E) -> VizError {
    VizError::Backend(e.to_string())
}

/// Text and spacing sizes scaled to the image, so labels stay readable on
/// small thumbnails and do not look lost on large images.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Style {
    /// Axis labels, tick labels and legend text, in px.
    pub base: f32,
    /// Title text, in px.
    pub title: f32,
    /// Outer padding, in px.
    pub pad: u32,
    /// Small gap between neighbouring elements, in px.
    pub gap: u32,
    /// Length of tick marks, in px.
    pub tick_len: u32,
}

impl Style {
    pub(crate) fn for_size(width: u32, height: u32) -> Self {
        let base = (width.min(height) as f32 / 36.0).clamp(10.0, 26.0);
        Self {
            base,
            title: base * 1.3,
            pad: (base * 0.6).round() as u32,
            gap: (base * 0.35).round().max(2.0) as u32,
            tick_len: (base * 0.35).round().max(3.0) as u32,
        }
    }
}

/// Pixels reserved around the plot rectangle.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Margins {
    pub left: u32,
    pub right: u32,
    pub top: u32,
    pub bottom: u32,
}

/// Where the plot rectangle landed and which data range it shows.
///
/// `left..=right` and `top..=bottom` are the pixel columns and rows that data
/// coordinates map onto (plotters maps the range ends onto these pixels).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Frame {
    pub left: i32,
    pub right: i32,
    pub top: i32,
    pub bottom: i32,
    /// Data x at `left` and at `right`.
    pub x: (f64, f64),
    /// Data y at `bottom` and at `top`.
    pub y: (f64, f64),
}

impl Frame {
    fn from_margins(width: u32, height: u32, m: Margins, x: (f64, f64), y: (f64, f64)) -> Self {
        Self {
            left: m.left as i32,
            right: width as i32 - m.right as i32 - 1,
            top: m.top as i32,
            bottom: height as i32 - m.bottom as i32 - 1,
            x,
            y,
        }
    }

    /// Plot width and height in pixels, as mapped (`right - left`, `bottom - top`).
    pub(crate) fn span_px(&self) -> (f64, f64) {
        (f64::from(self.right - self.left), f64::from(self.bottom - self.top))
    }

    /// Pixel of a data point (nearest; plotters floors, which differs by at
    /// most one pixel).
    #[cfg(test)]
    pub(crate) fn px_of(&self, x: f64, y: f64) -> (i32, i32) {
        let (sw, sh) = self.span_px();
        let fx = (x - self.x.0) / (self.x.1 - self.x.0);
        let fy = (y - self.y.0) / (self.y.1 - self.y.0);
        (self.left + (fx * sw).round() as i32, self.bottom - (fy * sh).round() as i32)
    }
}

/// An RGB image being drawn, plus text to draw over it at the end.
pub(crate) struct Canvas {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
    pub texts: Vec<TextItem>,
    pub font: Font,
    pub style: Style,
}

impl Canvas {
    pub(crate) fn new(width: u32, height: u32) -> Result<Self, VizError> {
        crate::check_size(width, height)?;
        Ok(Self {
            width,
            height,
            // White background, so pixels plotters never touches are white.
            rgb: vec![255; width as usize * height as usize * 3],
            texts: Vec::new(),
            font: Font::load()?,
            style: Style::for_size(width, height),
        })
    }

    /// Queues a text item.
    #[allow(clippy::too_many_arguments)] // a plain positional record; a builder would add noise
    pub(crate) fn text(&mut self, text: &str, size: f32, x: i32, y: i32, h: HAlign, v: VAlign, vertical: bool) {
        self.texts.push(TextItem { text: text.to_string(), size, x, y, h, v, vertical, colour: (0, 0, 0) });
    }

    /// Width of the widest label at the base size.
    pub(crate) fn max_label_width(&self, labels: impl IntoIterator<Item = impl AsRef<str>>) -> u32 {
        labels.into_iter().map(|l| self.font.measure(l.as_ref(), self.style.base).0).max().unwrap_or(0)
    }

    /// Line height at the base size.
    pub(crate) fn line_h(&self) -> u32 {
        self.font.measure("Ag", self.style.base).1
    }

    /// Runs `draw` with a plotters drawing area over this canvas's pixels.
    ///
    /// The buffer is moved out for the duration so `draw` can still queue
    /// text on the canvas while plotters holds the pixels; `draw` must not
    /// touch `rgb` itself.
    pub(crate) fn paint<R>(
        &mut self,
        draw: impl FnOnce(&mut Canvas, &Root) -> Result<R, VizError>,
    ) -> Result<R, VizError> {
        let mut rgb = std::mem::take(&mut self.rgb);
        let result = {
            let root = BitMapBackend::with_buffer(&mut rgb, (self.width, self.height)).into_drawing_area();
            let drawn = draw(self, &root);
            let presented = root.present().map_err(backend_err);
            drawn.and_then(|v| presented.map(|()| v))
        };
        self.rgb = rgb;
        result
    }

    /// Draws the queued text and encodes the result as PNG.
    pub(crate) fn finish_png(mut self) -> Result<Vec<u8>, VizError> {
        self.draw_texts();
        crate::encode::rgb_to_png(&self.rgb, self.width, self.height)
    }

    /// Draws the queued text onto the RGB buffer.
    pub(crate) fn draw_texts(&mut self) {
        let texts = std::mem::take(&mut self.texts);
        self.font.draw(&mut self.rgb, self.width, self.height, &texts);
    }
}

/// The fixed parts of an x/y chart's layout.
pub(crate) struct AxesSpec<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    /// Pixels needed right of the plot for a colour bar or legend (0 if none).
    pub right_extra: u32,
}

/// Top and bottom margins: they do not depend on the data, and fixing them
/// first gives the plot height needed to choose y ticks.
pub(crate) fn vertical_margins(c: &Canvas, spec: &AxesSpec) -> (u32, u32) {
    let s = c.style;
    let title_h = if spec.title.is_empty() { 0 } else { c.font.measure(spec.title, s.title).1 + s.gap };
    let top = s.pad + title_h + s.gap;
    let label_h = if spec.x_label.is_empty() { 0 } else { c.line_h() + s.gap };
    let bottom = s.tick_len + s.gap + c.line_h() + s.gap + label_h + s.pad;
    (top, bottom)
}

/// About how many ticks fit along an axis of `len_px` pixels.
pub(crate) fn tick_target(len_px: f64, spacing_px: f64) -> usize {
    ((len_px / spacing_px).floor() as usize).clamp(2, 10)
}

/// Full margins, given the y tick labels (their width sets the left margin).
pub(crate) fn margins_for(c: &Canvas, spec: &AxesSpec, y_ticks: &[Tick]) -> Margins {
    let s = c.style;
    let (top, bottom) = vertical_margins(c, spec);
    let y_label_w = if spec.y_label.is_empty() { 0 } else { c.line_h() + s.gap };
    let tick_w = c.max_label_width(y_ticks.iter().map(|t| &t.label));
    let left = s.pad + y_label_w + tick_w + s.gap + s.tick_len;
    // Even without a legend, leave room for half of the last x tick label,
    // which is centred on the plot's right edge.
    let right = s.pad + spec.right_extra.max((s.base * 1.6) as u32);
    Margins { left, right, top, bottom }
}

/// Checks the plot rectangle is big enough to show anything.
pub(crate) fn check_plot_area(c: &Canvas, m: Margins) -> Result<(), VizError> {
    const MIN_PLOT_PX: u32 = 24;
    let fits = |total: u32, a: u32, b: u32| total.saturating_sub(a + b) >= MIN_PLOT_PX;
    if fits(c.width, m.left, m.right) && fits(c.height, m.top, m.bottom) {
        Ok(())
    } else {
        Err(VizError::ImageSize { width: c.width, height: c.height })
    }
}

/// Builds the plotters chart on `root` with the given margins and ranges.
pub(crate) fn build_chart<'a, 'b>(
    root: &'a Root<'b>,
    m: Margins,
    x: Range<f64>,
    y: Range<f64>,
) -> Result<Chart<'a, 'b>, VizError> {
    ChartBuilder::on(root)
        .margin_left(m.left)
        .margin_right(m.right)
        .margin_top(m.top)
        .margin_bottom(m.bottom)
        .build_cartesian_2d(x, y)
        .map_err(backend_err)
}

/// Frame of a chart built by [`build_chart`] on a canvas of this size.
pub(crate) fn frame_of(c: &Canvas, m: Margins, x: (f64, f64), y: (f64, f64)) -> Frame {
    Frame::from_margins(c.width, c.height, m, x, y)
}

/// Pixel column of data `x` (same rounding as plotters).
fn px_x(f: &Frame, x: f64) -> i32 {
    let t = (x - f.x.0) / (f.x.1 - f.x.0);
    f.left + (f64::from(f.right - f.left) * t + 1e-3).floor() as i32
}

/// Pixel row of data `y` (same rounding as plotters).
fn px_y(f: &Frame, y: f64) -> i32 {
    let t = (y - f.y.0) / (f.y.1 - f.y.0);
    f.bottom + (f64::from(f.top - f.bottom) * t - 1e-3).ceil() as i32
}

const GRID: RGBColor = RGBColor(225, 225, 225);

/// Light grid lines at the ticks; drawn before the data so data stays on top.
pub(crate) fn draw_grid(root: &Root, f: &Frame, x_ticks: &[Tick], y_ticks: &[Tick]) -> Result<(), VizError> {
    for t in x_ticks {
        let x = px_x(f, t.value);
        root.draw(&PathElement::new(vec![(x, f.top), (x, f.bottom)], GRID)).map_err(backend_err)?;
    }
    for t in y_ticks {
        let y = px_y(f, t.value);
        root.draw(&PathElement::new(vec![(f.left, y), (f.right, y)], GRID)).map_err(backend_err)?;
    }
    Ok(())
}

/// Frame border, outward tick marks, tick labels, axis labels and title.
pub(crate) fn draw_axes(
    c: &mut Canvas,
    root: &Root,
    f: &Frame,
    spec: &AxesSpec,
    x_ticks: &[Tick],
    y_ticks: &[Tick],
) -> Result<(), VizError> {
    let s = c.style;
    let tl = s.tick_len as i32;
    let border = vec![(f.left, f.top), (f.right, f.top), (f.right, f.bottom), (f.left, f.bottom), (f.left, f.top)];
    root.draw(&PathElement::new(border, BLACK)).map_err(backend_err)?;
    for t in x_ticks {
        let x = px_x(f, t.value);
        root.draw(&PathElement::new(vec![(x, f.bottom), (x, f.bottom + tl)], BLACK)).map_err(backend_err)?;
        c.text(&t.label, s.base, x, f.bottom + tl + s.gap as i32, HAlign::Centre, VAlign::Top, false);
    }
    for t in y_ticks {
        let y = px_y(f, t.value);
        root.draw(&PathElement::new(vec![(f.left - tl, y), (f.left, y)], BLACK)).map_err(backend_err)?;
        c.text(&t.label, s.base, f.left - tl - s.gap as i32, y, HAlign::Right, VAlign::Centre, false);
    }
    let mid_x = (f.left + f.right) / 2;
    let mid_y = (f.top + f.bottom) / 2;
    c.text(spec.x_label, s.base, mid_x, c.height as i32 - s.pad as i32, HAlign::Centre, VAlign::Bottom, false);
    c.text(spec.y_label, s.base, s.pad as i32, mid_y, HAlign::Left, VAlign::Centre, true);
    // Title centred on the image, not the plot, so it looks balanced even
    // with a wide legend or colour bar on the right.
    c.text(spec.title, s.title, c.width as i32 / 2, s.pad as i32, HAlign::Centre, VAlign::Top, false);
    Ok(())
}

/// How a legend entry's swatch is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Swatch {
    /// A short thick line, for lines and segments.
    Line,
    /// A filled dot, for scatter points.
    Dot,
}

/// One legend row.
pub(crate) struct LegendEntry<'a> {
    pub label: &'a str,
    pub colour: (u8, u8, u8),
    pub swatch: Swatch,
}

fn swatch_len(c: &Canvas) -> u32 {
    (c.style.base * 1.5) as u32
}

/// Width the legend needs right of the plot (0 when no entry has a label).
/// The legend sits outside the plot so it can never hide data.
pub(crate) fn legend_width(c: &Canvas, entries: &[LegendEntry]) -> u32 {
    let w = c.max_label_width(entries.iter().filter(|e| !e.label.is_empty()).map(|e| e.label));
    if w == 0 { 0 } else { c.style.pad + swatch_len(c) + c.style.gap + w }
}

/// Draws the legend right of the frame, top-aligned with it.
pub(crate) fn draw_legend(c: &mut Canvas, root: &Root, f: &Frame, entries: &[LegendEntry]) -> Result<(), VizError> {
    let s = c.style;
    let x0 = f.right + s.pad as i32;
    let sl = swatch_len(c) as i32;
    let row_h = (c.line_h() + s.gap) as i32;
    let mut y = f.top + row_h / 2;
    for e in entries.iter().filter(|e| !e.label.is_empty()) {
        let col = RGBColor(e.colour.0, e.colour.1, e.colour.2);
        match e.swatch {
            Swatch::Line => {
                root.draw(&Rectangle::new([(x0, y - 1), (x0 + sl, y + 2)], col.filled())).map_err(backend_err)?;
            }
            Swatch::Dot => {
                root.draw(&Circle::new((x0 + sl / 2, y), (s.base / 3.0) as i32, col.filled())).map_err(backend_err)?;
            }
        }
        c.text(e.label, s.base, x0 + sl + s.gap as i32, y, HAlign::Left, VAlign::Centre, false);
        y += row_h;
    }
    Ok(())
}

/// Checks every coordinate of every point is finite, naming the first bad one.
pub(crate) fn check_points(what: impl Fn() -> String, pts: &[(f64, f64)]) -> Result<(), VizError> {
    match pts.iter().position(|(x, y)| !x.is_finite() || !y.is_finite()) {
        Some(index) => Err(VizError::NonFinite { what: what(), index }),
        None => Ok(()),
    }
}

/// Bounding box `((xmin, xmax), (ymin, ymax))` of all points, or `None` if there are none.
pub(crate) fn bbox<'a>(pts: impl IntoIterator<Item = &'a (f64, f64)>) -> Option<((f64, f64), (f64, f64))> {
    pts.into_iter().fold(None, |acc, &(x, y)| match acc {
        None => Some(((x, x), (y, y))),
        Some(((x0, x1), (y0, y1))) => Some(((x0.min(x), x1.max(x)), (y0.min(y), y1.max(y)))),
    })
}

/// Widens `(lo, hi)` by `frac` of its span on each side; a zero span gets a
/// span of its own so a single value still shows up mid-axis.
pub(crate) fn pad_range((lo, hi): (f64, f64), frac: f64) -> (f64, f64) {
    let span = hi - lo;
    if span > 0.0 {
        (lo - span * frac, hi + span * frac)
    } else {
        let half = if lo == 0.0 { 1.0 } else { lo.abs() * 0.1 };
        (lo - half, hi + half)
    }
}
