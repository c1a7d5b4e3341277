//! Perceptual colour map.
//!
//! plotters' `colormaps` feature is not enabled (it drags in more than we
//! need), so viridis is reproduced here from 11 evenly spaced anchors with
//! linear interpolation in between. That is visually indistinguishable from
//! the 256-entry table for heatmaps and keeps the map perceptually uniform and
//! colour-blind friendly.

/// Viridis sampled at t = 0, 0.1, ..., 1.0 (matplotlib / R `viridis(11)`).
const VIRIDIS: [(u8, u8, u8); 11] = [
    (0x44, 0x01, 0x54),
    (0x48, 0x25, 0x76),
    (0x41, 0x44, 0x87),
    (0x35, 0x60, 0x8d),
    (0x2a, 0x78, 0x8e),
    (0x21, 0x90, 0x8c),
    (0x22, 0xa8, 0x84),
    (0x43, 0xbf, 0x71),
    (0x7a, 0xd1, 0x51),
    (0xbb, 0xdf, 0x27),
    (0xfd, 0xe7, 0x25),
];

/// Colour for `t` in `[0, 1]` (clamped; NaN maps to the bottom colour, though
/// callers validate data so NaN never reaches here).
pub(crate) fn viridis(t: f64) -> (u8, u8, u8) {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let last = VIRIDIS.len() - 1;
    let pos = t * last as f64;
    // `pos` is in [0, last], so the floor is a valid index.
    let i = (pos.floor() as usize).min(last);
    if i == last {
        return VIRIDIS[last];
    }
    let f = pos - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let mix = |x: u8, y: u8| (f64::from(x) + (f64::from(y) - f64::from(x)) * f).round() as u8;
    (mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Top of the colour map (bright yellow), for tests and documentation.
#[cfg(test)]
pub(crate) const TOP: (u8, u8, u8) = VIRIDIS[10];
/// Bottom of the colour map (dark purple), for tests and documentation.
#[cfg(test)]
pub(crate) const BOTTOM: (u8, u8, u8) = VIRIDIS[0];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_and_interpolation() {
        assert_eq!(viridis(0.0), BOTTOM);
        assert_eq!(viridis(1.0), TOP);
        assert_eq!(viridis(-3.0), BOTTOM);
        assert_eq!(viridis(7.0), TOP);
        assert_eq!(viridis(0.5), VIRIDIS[5]);
        // Half-way between the first two anchors.
        assert_eq!(viridis(0.05), (70, 19, 101));
    }

    #[test]
    fn brightness_increases() {
        // Viridis is monotonic in lightness; a crude luma must never drop.
        let luma = |(r, g, b): (u8, u8, u8)| 0.3 * f64::from(r) + 0.59 * f64::from(g) + 0.11 * f64::from(b);
        let mut prev = -1.0;
        for k in 0..=100 {
            let l = luma(viridis(f64::from(k) / 100.0));
            assert!(l >= prev - 0.5, "luma dropped at t={}", k);
            prev = l;
        }
    }
}
