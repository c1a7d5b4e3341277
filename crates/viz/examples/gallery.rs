//! Renders one picture of each kind, for looking at by eye.
//!
//! `cargo run -p mmplace-viz --example gallery [OUT_DIR]` writes
//! `viz-example.png` (heatmap), `viz-line.png` and `viz-top-down.png` into
//! `OUT_DIR` (default `/tmp`).

use std::error::Error;
use std::path::PathBuf;

use mmplace_viz::{
    ColourScale, HeatmapImage, Scatter, Segment, Segments, Series, heatmap_png, line_plot_png, top_down_png,
};

fn main() -> Result<(), Box<dyn Error>> {
    let out = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "/tmp".into()));

    // Range–azimuth heatmap: 64 azimuth bins uniform in sin θ, 128 range bins,
    // two point targets and a noise floor, shown in dB.
    let (rows, cols) = (64usize, 128usize);
    let az: Vec<f64> = (0..rows).map(|i| (-0.95 + 1.9 * i as f64 / (rows - 1) as f64).asin().to_degrees()).collect();
    let range: Vec<f64> = (0..cols).map(|j| 0.25 + 0.1 * j as f64).collect();
    let targets = [(4.0, 20.0, 1.0), (9.0, -35.0, 0.3)];
    let mut values = vec![0f32; rows * cols];
    for (r, &a) in az.iter().enumerate() {
        for (c, &rg) in range.iter().enumerate() {
            let mut v = 0.01 * (1.0 + ((r * 7 + c * 13) % 11) as f64 / 11.0);
            for &(tr, ta, amp) in &targets {
                let d2 = ((rg - tr) / 0.3).powi(2) + ((a - ta) / 6.0).powi(2);
                v += amp * (-d2).exp();
            }
            values[r * cols + c] = v as f32;
        }
    }
    let img = HeatmapImage {
        values: &values,
        rows,
        cols,
        col_coords: &range,
        row_coords: &az,
        col_label: "range (m)",
        row_label: "azimuth (deg, + = left)",
        title: "range–azimuth power",
        scale: ColourScale::Decibel { floor_db: -40.0 },
    };
    std::fs::write(out.join("viz-example.png"), heatmap_png(&img, 900, 600)?)?;

    let pr_a: Vec<(f64, f64)> = (0..=50).map(|i| i as f64 / 50.0).map(|r| (r, 1.0 - 0.6 * r.powi(3))).collect();
    let pr_b: Vec<(f64, f64)> = (0..=50).map(|i| i as f64 / 50.0).map(|r| (r, 0.9 - 0.5 * r)).collect();
    let series = [
        Series { points: &pr_a, label: "ours", colour: (31, 119, 180) },
        Series { points: &pr_b, label: "baseline", colour: (214, 39, 40) },
    ];
    std::fs::write(
        out.join("viz-line.png"),
        line_plot_png("precision–recall", "recall", "precision", &series, 700, 500)?,
    )?;

    let traj: Vec<(f64, f64)> = (0..80).map(|i| i as f64 * 0.1).map(|t| (t * 3.0, (t * 0.8).sin() * 4.0)).collect();
    let walls = [((-2.0, -6.0), (26.0, -6.0)), ((-2.0, 6.0), (26.0, 6.0))];
    let matches: Vec<Segment> = traj.iter().step_by(10).map(|&(x, y)| ((x, y), (x + 0.5, y + 1.5))).collect();
    let scatters = [Scatter { points: &traj, colour: (31, 119, 180), radius_px: 3, label: "poses" }];
    let segments = [
        Segments { segments: &walls, colour: (60, 60, 60), label: "walls" },
        Segments { segments: &matches, colour: (255, 127, 14), label: "matches" },
    ];
    std::fs::write(out.join("viz-top-down.png"), top_down_png("trajectory", &scatters, &segments, 800, 500)?)?;
    Ok(())
}
