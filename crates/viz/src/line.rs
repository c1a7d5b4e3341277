//! Line plots, e.g. precision–recall curves.

use plotters::prelude::*;

use crate::VizError;
use crate::chart::{self, AxesSpec, Canvas, Frame, LegendEntry, Swatch, backend_err};
use crate::ticks::nice_ticks;

/// One line of a [`line_plot_png`]: points joined in the given order.
#[derive(Debug, Clone, Copy)]
pub struct Series<'a> {
    /// `(x, y)` points, joined in order (not sorted, so curves that double
    /// back, like precision–recall, draw correctly).
    pub points: &'a [(f64, f64)],
    /// Legend text; an empty label leaves the series out of the legend.
    pub label: &'a str,
    /// Line colour as `(r, g, b)`.
    pub colour: (u8, u8, u8),
}

/// Line plot, e.g. a precision–recall curve, returning PNG bytes of exactly
/// `width_px` x `height_px`.
///
/// Axes span the data with 5 % padding. A legend right of the plot lists the
/// labelled series. A series with no points is allowed (it is simply not
/// drawn) as long as some series has points; a series with one point is drawn
/// as a dot.
///
/// # Errors
///
/// [`VizError::Empty`] when there are no points at all,
/// [`VizError::NonFinite`] naming the first NaN/infinite point
/// (`"series[i].points"`, index), [`VizError::ImageSize`] for unsupported
/// sizes, [`VizError::Backend`] / [`VizError::Encode`] if drawing or encoding fails.
pub fn line_plot_png(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    width_px: u32,
    height_px: u32,
) -> Result<Vec<u8>, VizError> {
    let (canvas, _) = render(title, x_label, y_label, series, width_px, height_px)?;
    canvas.finish_png()
}

pub(crate) fn render(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    width: u32,
    height: u32,
) -> Result<(Canvas, Frame), VizError> {
    if series.is_empty() {
        return Err(VizError::Empty { what: "series" });
    }
    for (i, s) in series.iter().enumerate() {
        chart::check_points(|| format!("series[{i}].points"), s.points)?;
    }
    let Some((bx, by)) = chart::bbox(series.iter().flat_map(|s| s.points)) else {
        return Err(VizError::Empty { what: "series points" });
    };
    let x_range = chart::pad_range(bx, 0.05);
    let y_range = chart::pad_range(by, 0.05);

    let mut c = Canvas::new(width, height)?;
    let s = c.style;
    let entries: Vec<LegendEntry> =
        series.iter().map(|s| LegendEntry { label: s.label, colour: s.colour, swatch: Swatch::Line }).collect();
    let spec = AxesSpec { title, x_label, y_label, right_extra: chart::legend_width(&c, &entries) };
    let (top, bottom) = chart::vertical_margins(&c, &spec);
    let plot_h = f64::from(height.saturating_sub(top + bottom));
    let y_ticks = nice_ticks(y_range.0, y_range.1, chart::tick_target(plot_h, f64::from(c.line_h()) * 2.5));
    let m = chart::margins_for(&c, &spec, &y_ticks);
    chart::check_plot_area(&c, m)?;
    let frame = chart::frame_of(&c, m, x_range, y_range);
    let x_ticks = nice_ticks(x_range.0, x_range.1, chart::tick_target(frame.span_px().0, f64::from(s.base) * 6.0));

    c.paint(|c, root| {
        chart::draw_grid(root, &frame, &x_ticks, &y_ticks)?;
        let mut ch = chart::build_chart(root, m, x_range.0..x_range.1, y_range.0..y_range.1)?;
        for se in series {
            let col = RGBColor(se.colour.0, se.colour.1, se.colour.2);
            if let [only] = se.points {
                ch.draw_series(std::iter::once(Circle::new(*only, 3, col.filled()))).map_err(backend_err)?;
            } else {
                ch.draw_series(LineSeries::new(se.points.iter().copied(), col.stroke_width(2))).map_err(backend_err)?;
            }
        }
        chart::draw_axes(c, root, &frame, &spec, &x_ticks, &y_ticks)?;
        chart::draw_legend(c, root, &frame, &entries)
    })?;
    Ok((c, frame))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::{count_colour, decode_png, pixel};

    const RED: (u8, u8, u8) = (220, 30, 30);
    const BLUE: (u8, u8, u8) = (30, 60, 200);

    #[test]
    fn png_of_requested_size_with_series_colour_inside_plot() -> Result<(), VizError> {
        let pr = [(0.0, 1.0), (0.5, 0.9), (0.8, 0.7), (1.0, 0.2)];
        let other = [(0.0, 0.5), (1.0, 0.5)];
        let series = [
            Series { points: &pr, label: "method A", colour: RED },
            Series { points: &other, label: "chance", colour: BLUE },
        ];
        let (w, h) = (700, 450);
        let png = line_plot_png("precision–recall", "recall", "precision", &series, w, h)?;
        let (dw, dh, rgb) = decode_png(&png);
        assert_eq!((dw, dh), (w, h));
        // Inside the plot rectangle (the legend swatches are outside it).
        let (_, f) = render("precision–recall", "recall", "precision", &series, w, h)?;
        let inside = |col| count_colour(&rgb, w, (f.left + 1, f.top + 1), (f.right - 1, f.bottom - 1), col);
        assert!(inside(RED) > 100, "red pixels: {}", inside(RED));
        assert!(inside(BLUE) > 100, "blue pixels: {}", inside(BLUE));
        // And the line passes where its data says.
        let (px, py) = f.px_of(0.5, 0.5);
        let near_blue = (-2..=2).any(|d| pixel(&rgb, w, px, py + d) == BLUE);
        assert!(near_blue, "blue line not at y = 0.5");
        Ok(())
    }

    #[test]
    fn single_point_and_empty_series_are_drawn() -> Result<(), VizError> {
        let series = [
            Series { points: &[(2.0, 3.0)], label: "one", colour: RED },
            Series { points: &[], label: "none", colour: BLUE },
        ];
        let (c, f) = render("t", "x", "y", &series, 400, 300)?;
        let (px, py) = f.px_of(2.0, 3.0);
        assert_eq!(pixel(&c.rgb, 400, px, py), RED);
        Ok(())
    }

    #[test]
    fn bad_input_is_refused() {
        let r = |s: &[Series]| line_plot_png("t", "x", "y", s, 400, 300);
        assert_eq!(r(&[]), Err(VizError::Empty { what: "series" }));
        assert_eq!(
            r(&[Series { points: &[], label: "", colour: RED }]),
            Err(VizError::Empty { what: "series points" })
        );
        let good = [(0.0, 0.0), (1.0, 1.0)];
        let bad = [(0.0, 0.0), (1.0, 1.0), (f64::NAN, 2.0)];
        assert_eq!(
            r(&[Series { points: &good, label: "", colour: RED }, Series { points: &bad, label: "", colour: RED }]),
            Err(VizError::NonFinite { what: "series[1].points".into(), index: 2 })
        );
    }
}
