//! Text rendering with the embedded DejaVu Sans font.
//!
//! Why not plotters' text: see the crate docs (it is unavailable or panics on
//! wasm32). Text is collected as [`TextItem`]s while a chart is laid out and
//! drawn onto the finished RGB buffer in a final pass, alpha-blended so glyph
//! edges are anti-aliased.

use ab_glyph::{Font as _, FontRef, PxScale, ScaleFont as _, point};

use crate::VizError;

/// Horizontal anchor of a text box relative to its reference point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum HAlign {
    Left,
    Centre,
    Right,
}

/// Vertical anchor of a text box relative to its reference point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum VAlign {
    Top,
    Centre,
    Bottom,
}

/// One piece of text to draw, positioned by an anchor point in pixels.
#[derive(Debug, Clone)]
pub(crate) struct TextItem {
    pub text: String,
    /// Font size in pixels (ascent to descent).
    pub size: f32,
    pub x: i32,
    pub y: i32,
    pub h: HAlign,
    pub v: VAlign,
    /// Rotated 90 degrees anticlockwise (reads bottom to top), for y-axis labels.
    pub vertical: bool,
    pub colour: (u8, u8, u8),
}

/// The embedded font. Parsed per call (cheap: table lookup only) rather than
/// cached globally, so rendering stays free of shared state.
pub(crate) struct Font {
    font: FontRef<'static>,
}

/// Anti-aliased coverage of a rendered string, `w * h` values in `[0, 1]`.
struct Mask {
    w: usize,
    h: usize,
    cov: Vec<f32>,
}

impl Font {
    /// Loads DejaVu Sans from the bytes compiled into the `dejavu` crate.
    pub(crate) fn load() -> Result<Self, VizError> {
        let font = FontRef::try_from_slice(dejavu::sans::regular())
            .map_err(|e| VizError::Backend(format!("embedded font: {e}")))?;
        Ok(Self { font })
    }

    /// Width and height in pixels of `text` laid out horizontally. The height
    /// is the font's line height, independent of which glyphs are present, so
    /// labels of one size line up.
    pub(crate) fn measure(&self, text: &str, size: f32) -> (u32, u32) {
        let sf = self.font.as_scaled(PxScale::from(size));
        let mut caret = 0.0f32;
        let mut prev = None;
        for c in text.chars() {
            let id = sf.glyph_id(c);
            if let Some(p) = prev {
                caret += sf.kern(p, id);
            }
            caret += sf.h_advance(id);
            prev = Some(id);
        }
        let h = sf.ascent() - sf.descent();
        (caret.ceil().max(0.0) as u32, h.ceil().max(0.0) as u32)
    }

    fn rasterise(&self, text: &str, size: f32) -> Mask {
        let scale = PxScale::from(size);
        let sf = self.font.as_scaled(scale);
        let (w, h) = self.measure(text, size);
        let (w, h) = (w as usize + 1, h as usize + 1);
        let mut cov = vec![0.0f32; w * h];
        let ascent = sf.ascent();
        let mut caret = 0.0f32;
        let mut prev = None;
        for c in text.chars() {
            let id = sf.glyph_id(c);
            if let Some(p) = prev {
                caret += sf.kern(p, id);
            }
            let glyph = id.with_scale_and_position(scale, point(caret, ascent));
            caret += sf.h_advance(id);
            prev = Some(id);
            let Some(outlined) = self.font.outline_glyph(glyph) else {
                continue; // e.g. a space: nothing to draw
            };
            let b = outlined.px_bounds();
            outlined.draw(|gx, gy, c| {
                let x = b.min.x as i64 + i64::from(gx);
                let y = b.min.y as i64 + i64::from(gy);
                if x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h {
                    let cell = &mut cov[y as usize * w + x as usize];
                    *cell = (*cell + c).min(1.0);
                }
            });
        }
        Mask { w, h, cov }
    }

    /// Draws `items` onto a `width * height` RGB buffer. Pixels falling
    /// outside the image are skipped, never wrapped.
    pub(crate) fn draw(&self, rgb: &mut [u8], width: u32, height: u32, items: &[TextItem]) {
        for item in items {
            if item.text.is_empty() {
                continue;
            }
            let mask = self.rasterise(&item.text, item.size);
            let (bw, bh) = if item.vertical { (mask.h, mask.w) } else { (mask.w, mask.h) };
            let (bw, bh) = (bw as i64, bh as i64);
            let x0 = i64::from(item.x)
                - match item.h {
                    HAlign::Left => 0,
                    HAlign::Centre => bw / 2,
                    HAlign::Right => bw,
                };
            let y0 = i64::from(item.y)
                - match item.v {
                    VAlign::Top => 0,
                    VAlign::Centre => bh / 2,
                    VAlign::Bottom => bh,
                };
            for my in 0..mask.h {
                for mx in 0..mask.w {
                    let a = mask.cov[my * mask.w + mx];
                    if a <= 0.0 {
                        continue;
                    }
                    // Anticlockwise rotation: the start of the string ends up
                    // at the bottom of the box, its top edge on the left.
                    let (dx, dy) =
                        if item.vertical { (my as i64, (mask.w - 1 - mx) as i64) } else { (mx as i64, my as i64) };
                    let (px, py) = (x0 + dx, y0 + dy);
                    if px < 0 || py < 0 || px >= i64::from(width) || py >= i64::from(height) {
                        continue;
                    }
                    let i = (py as usize * width as usize + px as usize) * 3;
                    let c = [item.colour.0, item.colour.1, item.colour.2];
                    for k in 0..3 {
                        let d = f32::from(rgb[i + k]);
                        rgb[i + k] = (d + (f32::from(c[k]) - d) * a).round() as u8;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn measures_and_draws_dark_pixels() -> Result<(), VizError> {
        let font = Font::load()?;
        let (w, h) = font.measure("range (m)", 20.0);
        assert!(w > 50 && w < 200, "width {w}");
        assert!((18..=26).contains(&h), "height {h}");
        assert!(font.measure("ab", 20.0).0 < font.measure("abcd", 20.0).0);

        let (iw, ih) = (300u32, 100u32);
        let mut rgb = vec![255u8; (iw * ih * 3) as usize];
        let item = |vertical| TextItem {
            text: "Hello".into(),
            size: 20.0,
            x: 150,
            y: 50,
            h: HAlign::Centre,
            v: VAlign::Centre,
            vertical,
            colour: (0, 0, 0),
        };
        font.draw(&mut rgb, iw, ih, &[item(false)]);
        let dark = |rgb: &[u8]| rgb.chunks(3).filter(|p| p[0] < 100).count();
        let n = dark(&rgb);
        assert!(n > 50, "only {n} dark pixels");
        // Text stays near its anchor.
        for (i, p) in rgb.chunks(3).enumerate() {
            if p[0] < 128 {
                let (x, y) = ((i as u32 % iw) as i32, (i as u32 / iw) as i32);
                assert!((x - 150).abs() < 40 && (y - 50).abs() < 15, "stray pixel at {x},{y}");
            }
        }
        // Vertical text is taller than wide.
        let mut rgb2 = vec![255u8; (iw * ih * 3) as usize];
        font.draw(&mut rgb2, iw, ih, &[item(true)]);
        let (mut xs, mut ys) = (Vec::new(), Vec::new());
        for (i, p) in rgb2.chunks(3).enumerate() {
            if p[0] < 128 {
                xs.push(i as u32 % iw);
                ys.push(i as u32 / iw);
            }
        }
        let span = |v: &[u32]| v.iter().max().copied().unwrap_or(0) - v.iter().min().copied().unwrap_or(0);
        assert!(span(&ys) > span(&xs) * 2, "x span {} y span {}", span(&xs), span(&ys));
        Ok(())
    }
}
