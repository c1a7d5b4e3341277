//! Heatmaps of 2-D scalar images with physical axes (e.g. radar range–azimuth).

use plotters::prelude::*;

use crate::VizError;
use crate::chart::{self, AxesSpec, Canvas, Frame, backend_err};
use crate::colour::viridis;
use crate::text::{HAlign, VAlign};
use crate::ticks::nice_ticks;

/// A 2-D scalar image with physical axes, e.g. a radar range–azimuth heatmap
/// laid out `[rows][cols]` row-major.
///
/// Columns map to the x axis and rows to the y axis (row coordinate
/// increasing upwards), so with `row_coords` in degrees "+ = left" the
/// picture reads like a map seen from above with the sensor looking along x.
#[derive(Debug, Clone, Copy)]
pub struct HeatmapImage<'a> {
    /// `rows * cols` values, row-major: `values[r * cols + c]`.
    pub values: &'a [f32],
    /// Number of rows (cells along the y axis).
    pub rows: usize,
    /// Number of columns (cells along the x axis).
    pub cols: usize,
    /// Physical value at the centre of each column (`len == cols`), e.g. range
    /// in metres; strictly monotonic (increasing or decreasing).
    pub col_coords: &'a [f64],
    /// Physical value at the centre of each row (`len == rows`), e.g. azimuth
    /// in degrees; strictly monotonic (increasing or decreasing). Need not be
    /// evenly spaced (e.g. bins uniform in sin θ): each row is drawn between
    /// the midpoints to its neighbours, so the picture stays geometrically true.
    pub row_coords: &'a [f64],
    /// X axis label, e.g. `"range (m)"`.
    pub col_label: &'a str,
    /// Y axis label, e.g. `"azimuth (deg, + = left)"`.
    pub row_label: &'a str,
    /// Title drawn above the plot.
    pub title: &'a str,
    /// How values map to colours.
    pub scale: ColourScale,
}

/// How heatmap values map onto the colour map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ColourScale {
    /// Linear from `min(0, smallest value)` (bottom colour) to the largest
    /// value (top colour). Zero-based so that "no return" looks dark and
    /// images of different scenes are comparable by eye.
    Linear,
    /// `20 * log10(v / max)` dB relative to the largest value, clipped at
    /// `floor_db` (bottom colour) up to 0 dB (top colour). Values must be
    /// non-negative magnitudes; zeros sit at the floor. Useful because radar
    /// returns span several orders of magnitude.
    Decibel {
        /// Lowest dB shown, a finite negative number such as `-40.0`.
        floor_db: f32,
    },
}

/// Renders a heatmap with labelled physical axes, a title and a colour bar,
/// returning PNG bytes of exactly `width_px` x `height_px`.
///
/// # Errors
///
/// [`VizError::Empty`] for zero rows or columns, [`VizError::LengthMismatch`]
/// when `values`, `col_coords` or `row_coords` disagree with `rows`/`cols`,
/// [`VizError::NonFinite`] naming the first NaN/infinite value or coordinate,
/// [`VizError::NotMonotonic`] for coordinates that are not strictly
/// monotonic, [`VizError::NegativeMagnitude`] / [`VizError::InvalidScale`] for
/// unusable dB input, [`VizError::ImageSize`] for unsupported sizes, and
/// [`VizError::Backend`] / [`VizError::Encode`] if drawing or encoding fails.
pub fn heatmap_png(img: &HeatmapImage, width_px: u32, height_px: u32) -> Result<Vec<u8>, VizError> {
    let (canvas, _) = render(img, width_px, height_px)?;
    canvas.finish_png()
}

/// Several heatmaps in one PNG, `columns` per row of panels, each `panel_w` × `panel_h`
/// pixels and drawn as [`heatmap_png`] draws it alone (own axes, title and colour bar).
///
/// # Errors
///
/// As [`heatmap_png`] for any panel, and [`VizError::Empty`] for no panels or no columns.
pub fn heatmap_grid_png(
    panels: &[HeatmapImage],
    columns: usize,
    panel_w: u32,
    panel_h: u32,
) -> Result<Vec<u8>, VizError> {
    if panels.is_empty() || columns == 0 {
        return Err(VizError::Empty { what: "panels" });
    }
    let cols = columns.min(panels.len());
    let rows = panels.len().div_ceil(cols);
    let (w, h) = (panel_w as usize * cols, panel_h as usize * rows);
    let mut rgb = vec![255u8; w * h * 3];
    for (k, img) in panels.iter().enumerate() {
        let (mut canvas, _) = render(img, panel_w, panel_h)?;
        canvas.draw_texts();
        let (x0, y0) = ((k % cols) * panel_w as usize, (k / cols) * panel_h as usize);
        for y in 0..panel_h as usize {
            let src = &canvas.rgb[y * panel_w as usize * 3..(y + 1) * panel_w as usize * 3];
            let start = ((y0 + y) * w + x0) * 3;
            rgb[start..start + src.len()].copy_from_slice(src);
        }
    }
    crate::encode::rgb_to_png(&rgb, w as u32, h as u32)
}

/// Colour-map positions in `[0, 1]` for every cell, plus the value range the
/// colour bar shows (`bottom`, `top`) and the colour bar's label.
struct Normalised {
    t: Vec<f64>,
    bar: (f64, f64),
    bar_label: &'static str,
}

fn validate(img: &HeatmapImage) -> Result<(), VizError> {
    if img.rows == 0 || img.cols == 0 {
        return Err(VizError::Empty { what: "values" });
    }
    let expected = img.rows.saturating_mul(img.cols);
    if img.values.len() != expected {
        return Err(VizError::LengthMismatch { what: "values", expected, actual: img.values.len() });
    }
    if img.col_coords.len() != img.cols {
        return Err(VizError::LengthMismatch { what: "col_coords", expected: img.cols, actual: img.col_coords.len() });
    }
    if img.row_coords.len() != img.rows {
        return Err(VizError::LengthMismatch { what: "row_coords", expected: img.rows, actual: img.row_coords.len() });
    }
    check_coords("col_coords", img.col_coords)?;
    check_coords("row_coords", img.row_coords)?;
    if let Some(index) = img.values.iter().position(|v| !v.is_finite()) {
        return Err(VizError::NonFinite { what: "values".into(), index });
    }
    if let ColourScale::Decibel { floor_db } = img.scale {
        if !(floor_db.is_finite() && floor_db < 0.0) {
            return Err(VizError::InvalidScale(format!("floor_db must be finite and negative, got {floor_db}")));
        }
        if let Some(index) = img.values.iter().position(|&v| v < 0.0) {
            return Err(VizError::NegativeMagnitude { index });
        }
    }
    Ok(())
}

/// Coordinates must be finite and strictly monotonic, or cell edges are undefined.
fn check_coords(what: &'static str, c: &[f64]) -> Result<(), VizError> {
    if let Some(index) = c.iter().position(|v| !v.is_finite()) {
        return Err(VizError::NonFinite { what: what.into(), index });
    }
    if c.len() >= 2 {
        let increasing = c[1] > c[0];
        for i in 1..c.len() {
            let ok = if increasing { c[i] > c[i - 1] } else { c[i] < c[i - 1] };
            if !ok {
                return Err(VizError::NotMonotonic { what, index: i });
            }
        }
    }
    Ok(())
}

/// Cell boundaries for cell centres `c` (len + 1 values, same direction as
/// `c`): midpoints between neighbours, and half a neighbouring spacing beyond
/// the ends. A single cell gets a width of 1 unit, as there is no spacing to
/// go by.
fn edges(c: &[f64]) -> Vec<f64> {
    match c {
        [] => Vec::new(),
        [only] => vec![only - 0.5, only + 0.5],
        _ => {
            let n = c.len();
            let mut e = Vec::with_capacity(n + 1);
            e.push(c[0] - (c[1] - c[0]) / 2.0);
            e.extend(c.windows(2).map(|w| (w[0] + w[1]) / 2.0));
            e.push(c[n - 1] + (c[n - 1] - c[n - 2]) / 2.0);
            e
        }
    }
}

fn normalise(img: &HeatmapImage) -> Normalised {
    let max = img.values.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    match img.scale {
        ColourScale::Linear => {
            let min = img.values.iter().copied().fold(f32::INFINITY, f32::min);
            let lo = f64::from(min.min(0.0));
            let mut hi = f64::from(max);
            if hi <= lo {
                // All values equal (e.g. all zero): any span works, keep it 1.
                hi = lo + 1.0;
            }
            let t = img.values.iter().map(|&v| (f64::from(v) - lo) / (hi - lo)).collect();
            Normalised { t, bar: (lo, hi), bar_label: "linear" }
        }
        ColourScale::Decibel { floor_db } => {
            let floor = f64::from(floor_db);
            let max = f64::from(max);
            let t = img
                .values
                .iter()
                .map(|&v| {
                    let v = f64::from(v);
                    // Zero (or an all-zero image) is "no return": the floor.
                    let db = if v > 0.0 && max > 0.0 { 20.0 * (v / max).log10() } else { floor };
                    (db.clamp(floor, 0.0) - floor) / -floor
                })
                .collect();
            Normalised { t, bar: (floor, 0.0), bar_label: "dB re max" }
        }
    }
}

fn sorted((a, b): (f64, f64)) -> (f64, f64) {
    if a <= b { (a, b) } else { (b, a) }
}

/// Renders into a canvas (text still queued) and reports where the plot
/// landed, so tests can look up the pixel of a given cell.
pub(crate) fn render(img: &HeatmapImage, width: u32, height: u32) -> Result<(Canvas, Frame), VizError> {
    validate(img)?;
    let mut c = Canvas::new(width, height)?;
    let s = c.style;
    let norm = normalise(img);
    let xe = edges(img.col_coords);
    let ye = edges(img.row_coords);
    let x_range = sorted((xe[0], xe[xe.len() - 1]));
    let y_range = sorted((ye[0], ye[ye.len() - 1]));

    let mut spec = AxesSpec { title: img.title, x_label: img.col_label, y_label: img.row_label, right_extra: 0 };
    let (top, bottom) = chart::vertical_margins(&c, &spec);
    let plot_h = f64::from(height.saturating_sub(top + bottom));
    let row_spacing = f64::from(c.line_h()) * 3.0;
    let y_ticks = nice_ticks(y_range.0, y_range.1, chart::tick_target(plot_h, row_spacing));
    let bar_ticks = nice_ticks(norm.bar.0, norm.bar.1, chart::tick_target(plot_h, row_spacing));

    // Colour bar to the right: gap, bar, ticks, tick labels, rotated label.
    let bar_w = (s.base * 1.2) as u32;
    let bar_gap = s.pad * 2;
    spec.right_extra = bar_gap
        + bar_w
        + s.tick_len
        + s.gap
        + c.max_label_width(bar_ticks.iter().map(|t| &t.label))
        + s.gap * 2
        + c.line_h();
    let m = chart::margins_for(&c, &spec, &y_ticks);
    chart::check_plot_area(&c, m)?;
    let frame = chart::frame_of(&c, m, x_range, y_range);
    let x_ticks = nice_ticks(x_range.0, x_range.1, chart::tick_target(frame.span_px().0, f64::from(s.base) * 6.0));

    c.paint(|c, root| {
        let mut ch = chart::build_chart(root, m, x_range.0..x_range.1, y_range.0..y_range.1)?;
        let cells = (0..img.rows).flat_map(|r| (0..img.cols).map(move |col| (r, col)));
        ch.draw_series(cells.map(|(r, col)| {
            let (cr, cg, cb) = viridis(norm.t[r * img.cols + col]);
            Rectangle::new([(xe[col], ye[r]), (xe[col + 1], ye[r + 1])], RGBColor(cr, cg, cb).filled())
        }))
        .map_err(backend_err)?;
        chart::draw_axes(c, root, &frame, &spec, &x_ticks, &y_ticks)?;

        // Colour bar, one pixel row per colour so the gradient is smooth.
        let x0 = frame.right + bar_gap as i32;
        let x1 = x0 + bar_w as i32;
        let (bar_top, bar_bot) = (frame.top, frame.bottom);
        // Gradient inside the outline, so neither end colour is hidden by it.
        let (in_top, in_bot) = (bar_top + 1, bar_bot - 1);
        let span = f64::from(in_bot - in_top);
        for y in in_top..=in_bot {
            let (cr, cg, cb) = viridis(f64::from(in_bot - y) / span);
            root.draw(&Rectangle::new([(x0, y), (x1, y + 1)], RGBColor(cr, cg, cb).filled())).map_err(backend_err)?;
        }
        let outline = vec![(x0, bar_top), (x1, bar_top), (x1, bar_bot), (x0, bar_bot), (x0, bar_top)];
        root.draw(&PathElement::new(outline, BLACK)).map_err(backend_err)?;
        let tl = s.tick_len as i32;
        for t in &bar_ticks {
            let f = (t.value - norm.bar.0) / (norm.bar.1 - norm.bar.0);
            let y = in_bot - (f * span).round() as i32;
            root.draw(&PathElement::new(vec![(x1, y), (x1 + tl, y)], BLACK)).map_err(backend_err)?;
            c.text(&t.label, s.base, x1 + tl + s.gap as i32, y, HAlign::Left, VAlign::Centre, false);
        }
        let label_x = c.width as i32 - s.pad as i32;
        c.text(norm.bar_label, s.base, label_x, (bar_top + bar_bot) / 2, HAlign::Right, VAlign::Centre, true);
        Ok(())
    })?;
    Ok((c, frame))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::colour::{BOTTOM, TOP};
    use crate::test_util::{decode_png, pixel};

    fn image<'a>(values: &'a [f32], rows: usize, cols: usize, cc: &'a [f64], rc: &'a [f64]) -> HeatmapImage<'a> {
        HeatmapImage {
            values,
            rows,
            cols,
            col_coords: cc,
            row_coords: rc,
            col_label: "range (m)",
            row_label: "azimuth (deg, + = left)",
            title: "test",
            scale: ColourScale::Linear,
        }
    }

    #[test]
    fn a_grid_holds_each_panel_as_drawn_alone_and_blank_slots_white() {
        let (cc, rc) = ([0.0, 1.0, 2.0], [-1.0, 1.0]);
        let a = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0];
        let b = [5.0, 4.0, 3.0, 2.0, 1.0, 0.0];
        let panels = [image(&a, 2, 3, &cc, &rc), image(&b, 2, 3, &cc, &rc), image(&a, 2, 3, &cc, &rc)];
        let (pw, ph) = (320, 240);
        let grid = heatmap_grid_png(&panels, 2, pw, ph).unwrap();
        let (w, h, rgb) = decode_png(&grid);
        assert_eq!((w, h), (2 * pw, 2 * ph));
        for (k, img) in panels.iter().enumerate() {
            let (_, _, alone) = decode_png(&heatmap_png(img, pw, ph).unwrap());
            let (x0, y0) = ((k % 2) as u32 * pw, (k / 2) as u32 * ph);
            for (x, y) in [(pw / 2, ph / 2), (10, 10), (pw - 5, ph - 5), (pw / 3, 2 * ph / 3)] {
                let at = |v: u32| v as i32;
                assert_eq!(
                    pixel(&rgb, w, at(x0 + x), at(y0 + y)),
                    pixel(&alone, pw, at(x), at(y)),
                    "panel {k} at ({x}, {y})"
                );
            }
        }
        assert_eq!(pixel(&rgb, w, (pw + pw / 2) as i32, (ph + ph / 2) as i32), (255, 255, 255));
        assert!(heatmap_grid_png(&[], 2, pw, ph).is_err());
    }

    #[test]
    fn png_has_requested_size() -> Result<(), VizError> {
        let v = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0];
        let img = image(&v, 2, 3, &[1.0, 2.0, 3.0], &[-10.0, 10.0]);
        let png = heatmap_png(&img, 640, 360)?;
        let (w, h, rgb) = decode_png(&png);
        assert_eq!((w, h), (640, 360));
        // The title was rasterised into the band above the plot.
        let (_, f) = render(&img, 640, 360)?;
        let dark = (0..f.top).flat_map(|y| (0..640).map(move |x| (x, y)));
        let dark = dark.filter(|&(x, y)| pixel(&rgb, w, x, y).0 < 80).count();
        assert!(dark > 30, "title missing: {dark} dark pixels above the plot");
        Ok(())
    }

    /// Hottest cell is the top colour, zero cells the bottom colour, each at
    /// the pixel where its physical coordinates say it is. The hot cell is in
    /// the last row and first column, so a flipped or transposed picture fails.
    #[test]
    fn hottest_and_zero_cells_land_where_their_coordinates_say() -> Result<(), VizError> {
        let (rows, cols) = (3, 4);
        let mut v = vec![0.3f32; rows * cols];
        v[(rows - 1) * cols] = 9.0; // hottest: last row (largest azimuth, top), first column
        v[cols - 1] = 0.0; // zero: first row (bottom), last column
        let cc = [5.0, 10.0, 15.0, 20.0];
        let rc = [-30.0, 0.0, 30.0];
        for (w, h) in [(800, 600), (300, 500)] {
            let (canvas, f) = render(&image(&v, rows, cols, &cc, &rc), w, h)?;
            let at = |x, y| {
                let (px, py) = f.px_of(x, y);
                pixel(&canvas.rgb, w, px, py)
            };
            assert_eq!(at(5.0, 30.0), TOP, "hot cell at {w}x{h}");
            assert_eq!(at(20.0, -30.0), BOTTOM, "zero cell at {w}x{h}");
            assert_eq!(at(20.0, 30.0), viridis(0.3 / 9.0));
            assert_ne!(at(5.0, -30.0), TOP);
        }
        Ok(())
    }

    /// Decreasing coordinates are drawn in physical order too.
    #[test]
    fn decreasing_row_coords() -> Result<(), VizError> {
        let v = [1.0f32, 0.0, 0.0, 0.0];
        // Row 0 has the larger azimuth, so the hot cell belongs at the top.
        let (canvas, f) = render(&image(&v, 2, 2, &[1.0, 2.0], &[45.0, -45.0]), 400, 400)?;
        let (px, py) = f.px_of(1.0, 45.0);
        assert!(py < (f.top + f.bottom) / 2);
        assert_eq!(pixel(&canvas.rgb, 400, px, py), TOP);
        Ok(())
    }

    /// Rows uniform in sin θ: each row spans the midpoints to its neighbours,
    /// so a point just inside a boundary gets that row's colour.
    #[test]
    fn non_uniform_rows_use_midpoint_edges() -> Result<(), VizError> {
        let rc: Vec<f64> = [-0.9f64, -0.3, 0.3, 0.9].iter().map(|s| s.asin().to_degrees()).collect();
        assert_eq!(edges(&[0.0, 1.0, 3.0]), vec![-0.5, 0.5, 2.0, 4.0]);
        let v = [0.0f32, 1.0, 0.0, 1.0];
        let (w, h) = (500, 800);
        let (canvas, f) = render(&image(&v, 4, 1, &[10.0], &rc), w, h)?;
        let e = edges(&rc);
        // Row 1 is hot; probe just inside both of its edges.
        let (_, span_y) = f.span_px();
        let du = 3.0 * (f.y.1 - f.y.0) / span_y; // 3 px in data units
        for y in [e[1] + du, e[2] - du] {
            let (px, py) = f.px_of(10.0, y);
            assert_eq!(pixel(&canvas.rgb, w, px, py), TOP, "y = {y}");
        }
        for y in [e[1] - du, e[2] + du] {
            let (px, py) = f.px_of(10.0, y);
            assert_eq!(pixel(&canvas.rgb, w, px, py), BOTTOM, "y = {y}");
        }
        Ok(())
    }

    #[test]
    fn decibel_scale() -> Result<(), VizError> {
        // 1.0 = 0 dB (top), 0.1 = -20 dB (middle of a -40 dB floor), 1e-5 below floor.
        let v = [1.0f32, 0.1, 1e-5, 0.0];
        let mut img = image(&v, 1, 4, &[1.0, 2.0, 3.0, 4.0], &[0.0]);
        img.scale = ColourScale::Decibel { floor_db: -40.0 };
        let (canvas, f) = render(&img, 600, 300)?;
        let at = |x| {
            let (px, py) = f.px_of(x, 0.0);
            pixel(&canvas.rgb, 600, px, py)
        };
        assert_eq!(at(1.0), TOP);
        assert_eq!(at(2.0), viridis(0.5));
        assert_eq!(at(3.0), BOTTOM);
        assert_eq!(at(4.0), BOTTOM);
        Ok(())
    }

    /// The colour bar holds the whole map: both end colours appear right of the plot.
    #[test]
    fn colour_bar_present() -> Result<(), VizError> {
        let v = [0.5f32; 4];
        let (canvas, f) = render(&image(&v, 2, 2, &[1.0, 2.0], &[1.0, 2.0]), 600, 400)?;
        let right_of_plot = |col: (u8, u8, u8)| {
            (f.top..=f.bottom).any(|y| (f.right + 1..600).any(|x| pixel(&canvas.rgb, 600, x, y) == col))
        };
        assert!(right_of_plot(TOP));
        assert!(right_of_plot(BOTTOM));
        Ok(())
    }

    #[test]
    fn nan_is_refused_with_its_index() {
        let v = [0.0, 1.0, f32::NAN, f32::INFINITY];
        let err = heatmap_png(&image(&v, 2, 2, &[1.0, 2.0], &[1.0, 2.0]), 400, 300);
        assert_eq!(err, Err(VizError::NonFinite { what: "values".into(), index: 2 }));
        let msg = err.err().map(|e| e.to_string()).unwrap_or_default();
        assert!(msg.contains("values[2]"), "{msg}");
        let all_nan = [f32::NAN; 4];
        let err = heatmap_png(&image(&all_nan, 2, 2, &[1.0, 2.0], &[1.0, 2.0]), 400, 300);
        assert_eq!(err, Err(VizError::NonFinite { what: "values".into(), index: 0 }));
    }

    #[test]
    fn mismatched_and_bad_inputs() {
        let v = [0.0f32; 6];
        let r = |img: HeatmapImage| heatmap_png(&img, 400, 300);
        assert_eq!(
            r(image(&v[..5], 2, 3, &[1.0, 2.0, 3.0], &[1.0, 2.0])),
            Err(VizError::LengthMismatch { what: "values", expected: 6, actual: 5 })
        );
        assert_eq!(
            r(image(&v, 2, 3, &[1.0, 2.0], &[1.0, 2.0])),
            Err(VizError::LengthMismatch { what: "col_coords", expected: 3, actual: 2 })
        );
        assert_eq!(
            r(image(&v, 2, 3, &[1.0, 2.0, 3.0], &[1.0])),
            Err(VizError::LengthMismatch { what: "row_coords", expected: 2, actual: 1 })
        );
        assert_eq!(r(image(&[], 0, 3, &[1.0, 2.0, 3.0], &[])), Err(VizError::Empty { what: "values" }));
        assert_eq!(
            r(image(&v, 2, 3, &[1.0, 3.0, 2.0], &[1.0, 2.0])),
            Err(VizError::NotMonotonic { what: "col_coords", index: 2 })
        );
        assert_eq!(
            r(image(&v, 2, 3, &[1.0, 2.0, 3.0], &[1.0, f64::NAN])),
            Err(VizError::NonFinite { what: "row_coords".into(), index: 1 })
        );
        let neg = [0.0f32, -1.0, 0.0, 0.0, 0.0, 0.0];
        let mut img = image(&neg, 2, 3, &[1.0, 2.0, 3.0], &[1.0, 2.0]);
        img.scale = ColourScale::Decibel { floor_db: -40.0 };
        assert_eq!(r(img), Err(VizError::NegativeMagnitude { index: 1 }));
        img.values = &v;
        img.scale = ColourScale::Decibel { floor_db: 3.0 };
        assert!(matches!(r(img), Err(VizError::InvalidScale(_))));
        let ok = image(&v, 2, 3, &[1.0, 2.0, 3.0], &[1.0, 2.0]);
        assert_eq!(heatmap_png(&ok, 10, 300), Err(VizError::ImageSize { width: 10, height: 300 }));
        assert!(heatmap_png(&ok, 400, 300).is_ok());
    }
}
