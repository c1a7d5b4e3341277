//! The training queries' shifts move the grid as stated, edges repeated.
#![allow(clippy::unwrap_used, missing_docs)]

use mmplace_train::trainer::Augment;

#[test]
fn a_shift_moves_rows_and_columns_and_repeats_the_edges() {
    // 3 angle rows × 4 range bins, cell = 10·angle + range.
    let input: Vec<f32> = (0..3).flat_map(|a| (0..4).map(move |r| (10 * a + r) as f32)).collect();
    // One row down (row 0 repeats), one bin towards near range (the last bin repeats).
    let got = Augment::shifted(&input, 3, 4, 1, -1);
    let want = [1.0, 2.0, 3.0, 3.0, 1.0, 2.0, 3.0, 3.0, 11.0, 12.0, 13.0, 13.0];
    assert_eq!(got, want);
    // No shift is the identity; shifts beyond the grid give the edge everywhere.
    assert_eq!(Augment::shifted(&input, 3, 4, 0, 0), input);
    assert!(Augment::shifted(&input, 3, 4, -7, 9).iter().all(|&v| v == 20.0));
    assert!(Augment { angle_rows: 0, range_bins: 0 }.is_none());
    assert!(!Augment { angle_rows: 2, range_bins: 0 }.is_none());
}
