//! Top-down plots of 2-D points and segments with equal aspect (metres).

use plotters::prelude::*;

use crate::VizError;
use crate::chart::{self, AxesSpec, Canvas, Frame, LegendEntry, Margins, Swatch, backend_err};
use crate::ticks::nice_ticks;

/// A set of points drawn as filled dots, e.g. a trajectory's poses or landmarks.
#[derive(Debug, Clone, Copy)]
pub struct Scatter<'a> {
    /// `(x, y)` positions in metres.
    pub points: &'a [(f64, f64)],
    /// Dot colour as `(r, g, b)`.
    pub colour: (u8, u8, u8),
    /// Dot radius in pixels (0 is drawn as 1), independent of the zoom.
    pub radius_px: u32,
    /// Legend text; an empty label leaves the set out of the legend.
    pub label: &'a str,
}

/// One line segment, `((x0, y0), (x1, y1))` in metres.
pub type Segment = ((f64, f64), (f64, f64));

/// A set of line segments, e.g. walls of a world or match lines between maps.
#[derive(Debug, Clone, Copy)]
pub struct Segments<'a> {
    /// `((x0, y0), (x1, y1))` endpoints in metres.
    pub segments: &'a [Segment],
    /// Line colour as `(r, g, b)`.
    pub colour: (u8, u8, u8),
    /// Legend text; an empty label leaves the set out of the legend.
    pub label: &'a str,
}

/// Top-down plot of 2-D points and segments with equal aspect: one metre
/// covers the same number of pixels on both axes, so shapes and angles are
/// true. Returns PNG bytes of exactly `width_px` x `height_px`.
///
/// The view is the bounding box of all data, padded by 5 % of its larger
/// side, with the shorter side widened to match the plot's aspect. Segments
/// are drawn under points. A legend right of the plot lists labelled sets.
///
/// # Errors
///
/// [`VizError::Empty`] when there is no point or segment at all,
/// [`VizError::NonFinite`] naming the first NaN/infinite coordinate
/// (`"scatters[i].points"` or `"segments[i].segments"`, index),
/// [`VizError::ImageSize`] for unsupported sizes, [`VizError::Backend`] /
/// [`VizError::Encode`] if drawing or encoding fails.
pub fn top_down_png(
    title: &str,
    scatters: &[Scatter],
    segments: &[Segments],
    width_px: u32,
    height_px: u32,
) -> Result<Vec<u8>, VizError> {
    let (canvas, _) = render(title, scatters, segments, width_px, height_px)?;
    canvas.finish_png()
}

/// Ranges centred on the given ones, widened on one axis so that both map
/// to the same pixels per metre in a plot of `(sw, sh)` mapped pixels.
fn equal_aspect(x: (f64, f64), y: (f64, f64), (sw, sh): (f64, f64)) -> ((f64, f64), (f64, f64)) {
    let (dx, dy) = (x.1 - x.0, y.1 - y.0);
    // The axis that needs more metres per pixel sets the scale.
    let m_per_px = (dx / sw).max(dy / sh);
    let widen = |(lo, hi): (f64, f64), px: f64| {
        let (mid, half) = ((lo + hi) / 2.0, m_per_px * px / 2.0);
        (mid - half, mid + half)
    };
    (widen(x, sw), widen(y, sh))
}

pub(crate) fn render(
    title: &str,
    scatters: &[Scatter],
    segments: &[Segments],
    width: u32,
    height: u32,
) -> Result<(Canvas, Frame), VizError> {
    for (i, s) in scatters.iter().enumerate() {
        chart::check_points(|| format!("scatters[{i}].points"), s.points)?;
    }
    for (i, s) in segments.iter().enumerate() {
        let bad = s.segments.iter().position(|((a, b), (c, d))| ![a, b, c, d].iter().all(|v| v.is_finite()));
        if let Some(index) = bad {
            return Err(VizError::NonFinite { what: format!("segments[{i}].segments"), index });
        }
    }
    let seg_points = segments.iter().flat_map(|s| s.segments.iter().flat_map(|(a, b)| [a, b]));
    let all = scatters.iter().flat_map(|s| s.points).chain(seg_points);
    let Some((bx, by)) = chart::bbox(all) else {
        return Err(VizError::Empty { what: "scatters and segments" });
    };
    // Pad by a fraction of the larger side so a thin trajectory (e.g. a
    // straight drive) does not get zero padding across it.
    let extent = (bx.1 - bx.0).max(by.1 - by.0);
    let pad = if extent > 0.0 { extent * 0.05 } else { 1.0 };
    let (bx, by) = ((bx.0 - pad, bx.1 + pad), (by.0 - pad, by.1 + pad));

    let mut c = Canvas::new(width, height)?;
    let s = c.style;
    let mut entries: Vec<LegendEntry> =
        scatters.iter().map(|s| LegendEntry { label: s.label, colour: s.colour, swatch: Swatch::Dot }).collect();
    entries.extend(segments.iter().map(|s| LegendEntry { label: s.label, colour: s.colour, swatch: Swatch::Line }));
    let spec = AxesSpec { title, x_label: "x (m)", y_label: "y (m)", right_extra: chart::legend_width(&c, &entries) };
    let y_spacing = f64::from(c.line_h()) * 2.5;
    let x_spacing = f64::from(s.base) * 6.0;

    // The left margin depends on the y tick labels, which depend on the
    // aspect-corrected y range, which depends on the left margin. Two or
    // three rounds settle it; keep whichever margin is widest so labels fit.
    let (top, bottom) = chart::vertical_margins(&c, &spec);
    let plot_h = f64::from(height.saturating_sub(top + bottom));
    let first_ticks = nice_ticks(by.0, by.1, chart::tick_target(plot_h, y_spacing));
    let mut m: Margins = chart::margins_for(&c, &spec, &first_ticks);
    for _ in 0..3 {
        chart::check_plot_area(&c, m)?;
        let (_, ry) = equal_aspect(bx, by, chart::frame_of(&c, m, bx, by).span_px());
        let ticks = nice_ticks(ry.0, ry.1, chart::tick_target(plot_h, y_spacing));
        let next = chart::margins_for(&c, &spec, &ticks);
        if next.left <= m.left {
            break;
        }
        m = next;
    }
    // Final ranges from the final margins, so the aspect is exact.
    chart::check_plot_area(&c, m)?;
    let ranges = equal_aspect(bx, by, chart::frame_of(&c, m, bx, by).span_px());
    let y_ticks = nice_ticks(ranges.1.0, ranges.1.1, chart::tick_target(plot_h, y_spacing));
    let (x_range, y_range) = ranges;
    let frame = chart::frame_of(&c, m, x_range, y_range);
    let x_ticks = nice_ticks(x_range.0, x_range.1, chart::tick_target(frame.span_px().0, x_spacing));

    c.paint(|c, root| {
        chart::draw_grid(root, &frame, &x_ticks, &y_ticks)?;
        let mut ch = chart::build_chart(root, m, x_range.0..x_range.1, y_range.0..y_range.1)?;
        for set in segments {
            let style = RGBColor(set.colour.0, set.colour.1, set.colour.2).stroke_width(2);
            ch.draw_series(set.segments.iter().map(|&(a, b)| PathElement::new(vec![a, b], style)))
                .map_err(backend_err)?;
        }
        for set in scatters {
            let style = RGBColor(set.colour.0, set.colour.1, set.colour.2).filled();
            let r = set.radius_px.clamp(1, 1000) as i32;
            ch.draw_series(set.points.iter().map(|&p| Circle::new(p, r, style))).map_err(backend_err)?;
        }
        chart::draw_axes(c, root, &frame, &spec, &x_ticks, &y_ticks)?;
        chart::draw_legend(c, root, &frame, &entries)
    })?;
    Ok((c, frame))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::{decode_png, pixel};

    const GREEN: (u8, u8, u8) = (20, 160, 60);
    const ORANGE: (u8, u8, u8) = (240, 140, 0);

    fn square(side: f64) -> Vec<Segment> {
        let c = [(0.0, 0.0), (side, 0.0), (side, side), (0.0, side)];
        (0..4).map(|i| (c[i], c[(i + 1) % 4])).collect()
    }

    /// A square in metres must come out square in pixels, on wide and tall
    /// images and for wide and tall data.
    #[test]
    fn equal_aspect_in_pixels() -> Result<(), VizError> {
        let sq = square(10.0);
        for (w, h, far) in [(900, 400, (40.0, 5.0)), (400, 900, (5.0, 40.0)), (600, 600, (3.0, 3.0))] {
            let segs = [Segments { segments: &sq, colour: ORANGE, label: "square" }];
            let pts = [far];
            let sc = [Scatter { points: &pts, colour: GREEN, radius_px: 2, label: "" }];
            let (c, f) = render("t", &sc, &segs, w, h)?;
            let (sw, sh) = f.span_px();
            let (ppm_x, ppm_y) = (sw / (f.x.1 - f.x.0), sh / (f.y.1 - f.y.0));
            assert!((ppm_x / ppm_y - 1.0).abs() < 1e-9, "{w}x{h}: {ppm_x} vs {ppm_y} px/m");
            // Measure the drawn square itself.
            let (mut xs, mut ys) = (Vec::new(), Vec::new());
            for y in f.top..=f.bottom {
                for x in f.left..=f.right {
                    if pixel(&c.rgb, w, x, y) == ORANGE {
                        xs.push(x);
                        ys.push(y);
                    }
                }
            }
            let span = |v: &[i32]| v.iter().max().copied().unwrap_or(0) - v.iter().min().copied().unwrap_or(0);
            let (pw, ph) = (span(&xs), span(&ys));
            assert!(pw > 20 && (pw - ph).abs() <= 2, "{w}x{h}: square drawn {pw}x{ph} px");
        }
        Ok(())
    }

    #[test]
    fn png_of_requested_size_with_colours_where_the_data_is() -> Result<(), VizError> {
        let traj: Vec<(f64, f64)> = (0..20).map(|i| (f64::from(i), (f64::from(i) / 3.0).sin() * 4.0)).collect();
        let matches = [((0.0, 4.0), (10.0, -4.0))];
        let sc = [Scatter { points: &traj, colour: GREEN, radius_px: 4, label: "poses" }];
        let sg = [Segments { segments: &matches, colour: ORANGE, label: "match" }];
        let (w, h) = (640, 480);
        let png = top_down_png("trajectory", &sc, &sg, w, h)?;
        let (dw, dh, rgb) = decode_png(&png);
        assert_eq!((dw, dh), (w, h));
        let (_, f) = render("trajectory", &sc, &sg, w, h)?;
        for &(x, y) in &traj {
            let (px, py) = f.px_of(x, y);
            assert_eq!(pixel(&rgb, w, px, py), GREEN, "pose ({x}, {y})");
        }
        let (px, py) = f.px_of(5.0, 0.0); // midpoint of the match line, clear of the poses
        let near = (-2..=2).any(|d| pixel(&rgb, w, px + d, py) == ORANGE);
        assert!(near, "match line not drawn through its midpoint");
        Ok(())
    }

    #[test]
    fn single_point_is_centred() -> Result<(), VizError> {
        let sc = [Scatter { points: &[(3.0, -2.0)], colour: GREEN, radius_px: 0, label: "" }];
        let (c, f) = render("", &sc, &[], 300, 300)?;
        let (px, py) = f.px_of(3.0, -2.0);
        assert!((px - (f.left + f.right) / 2).abs() <= 1 && (py - (f.top + f.bottom) / 2).abs() <= 1);
        assert_eq!(pixel(&c.rgb, 300, px, py), GREEN);
        Ok(())
    }

    #[test]
    fn bad_input_is_refused() {
        assert_eq!(top_down_png("t", &[], &[], 400, 300), Err(VizError::Empty { what: "scatters and segments" }));
        let sg = [Segments { segments: &[((0.0, 0.0), (1.0, f64::INFINITY))], colour: ORANGE, label: "" }];
        assert_eq!(
            top_down_png("t", &[], &sg, 400, 300),
            Err(VizError::NonFinite { what: "segments[0].segments".into(), index: 0 })
        );
        let sc = [
            Scatter { points: &[(0.0, 0.0)], colour: GREEN, radius_px: 2, label: "" },
            Scatter { points: &[(0.0, 0.0), (f64::NAN, 1.0)], colour: GREEN, radius_px: 2, label: "" },
        ];
        assert_eq!(
            top_down_png("t", &sc, &[], 400, 300),
            Err(VizError::NonFinite { what: "scatters[1].points".into(), index: 1 })
        );
    }
}
