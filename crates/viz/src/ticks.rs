//! "Nice" axis ticks (steps of 1, 2 or 5 times a power of ten).

/// A tick: its value in data units and the text shown next to it.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Tick {
    pub value: f64,
    pub label: String,
}

/// Ticks inside `[lo, hi]` (either order), aiming for about `target` of them.
///
/// The step is rounded to 1, 2 or 5 x 10^k so labels are easy to read, and
/// every label uses the same number of decimals so they line up.
pub(crate) fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<Tick> {
    let (lo, hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
    let span = hi - lo;
    if !span.is_finite() || span <= 0.0 {
        return vec![Tick { value: lo, label: format_value(lo, 0) }];
    }
    let target = target.max(2) as f64;
    let raw = span / target;
    let mag = 10f64.powf(raw.log10().floor());
    let norm = raw / mag;
    // Nearest nice factor (not the next larger one), so the tick count stays
    // close to the target instead of dropping to about half of it.
    let factor = if norm < 1.5 {
        1.0
    } else if norm < 3.0 {
        2.0
    } else if norm < 7.0 {
        5.0
    } else {
        10.0
    };
    let step = factor * mag;
    // Decimals needed to show the step exactly; capped so tiny ranges cannot
    // produce absurdly long labels.
    let decimals = (-(step.log10().floor())).clamp(0.0, 12.0) as usize;
    let eps = step * 1e-9;
    let first = ((lo - eps) / step).ceil() as i64;
    let last = ((hi + eps) / step).floor() as i64;
    (first..=last)
        .map(|k| {
            let value = k as f64 * step;
            Tick { value, label: format_value(value, decimals) }
        })
        .collect()
}

/// Formats with a fixed number of decimals, never printing "-0".
fn format_value(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') { s[1..].to_string() } else { s }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn labels(t: &[Tick]) -> Vec<&str> {
        t.iter().map(|t| t.label.as_str()).collect()
    }

    #[test]
    fn unit_interval() {
        let t = nice_ticks(-0.05, 1.05, 5);
        assert_eq!(labels(&t), ["0.0", "0.2", "0.4", "0.6", "0.8", "1.0"]);
    }

    #[test]
    fn decibels_and_reversed_order() {
        let t = nice_ticks(0.0, -40.0, 4);
        assert_eq!(labels(&t), ["-40", "-30", "-20", "-10", "0"]);
    }

    #[test]
    fn no_negative_zero() {
        let t = nice_ticks(-1.0, 1.0, 4);
        assert!(labels(&t).contains(&"0.0"), "{:?}", labels(&t));
        assert!(!labels(&t).iter().any(|l| l.starts_with("-0.0")));
    }

    #[test]
    fn degenerate_range() {
        assert_eq!(nice_ticks(3.0, 3.0, 5).len(), 1);
    }
}
