//! Quick timing of frame simulation: cargo run --release -p mmplace-sim --example speed
use mmplace_core::{RadarConfig, RawFrame};
use mmplace_sim::areas::{Route, street_grid};
use mmplace_sim::motion::Perturbation;
use mmplace_sim::{Area, FrontEndSpec, Sequence, SequenceSpec, TurntableUse};
use std::collections::HashSet;
use std::time::Instant;

fn main() {
    let area: Area = std::env::args().nth(1).unwrap_or("campus".into()).parse().expect("area");
    let loops: usize = std::env::args().nth(2).map(|s| s.parse().expect("loops")).unwrap_or(4);
    let grid = street_grid(area);
    let route = if area == Area::Parking {
        mmplace_sim::areas::parking_route(0)
    } else {
        Route::random_loop(&grid, (3, 3), 400.0, &HashSet::new(), (1, 0), 1)
    };
    let path = mmplace_sim::motion::Path::rounded(&route.waypoints(&grid), 4.0);
    let spec = SequenceSpec {
        area,
        world_seed: 7,
        route: path.waypoints_between(0.0, 60.0),
        passes: vec![Perturbation::NONE],
        turntable: TurntableUse::Off,
        seed: 3,
    };
    let config = RadarConfig { loops_per_frame: loops, ..RadarConfig::awr1642_paper() };
    let t = Instant::now();
    let seq = Sequence::new(&spec, &config, FrontEndSpec::default(), 1).expect("sequence");
    println!(
        "setup {:.2} s, {} frames, {} scatterers",
        t.elapsed().as_secs_f64(),
        seq.frame_count(),
        seq.world().objects.scatterers.len()
    );
    let mut frame = RawFrame::zeroed(seq.radar().layout());
    let t = Instant::now();
    let n = 20.min(seq.frame_count());
    let mut echoes = 0;
    for k in 0..n {
        echoes += seq.echoes(k * 5).0.len();
        seq.simulate_frame(k * 5, &mut frame);
    }
    println!("{:.1} ms per frame, {} echoes per frame", t.elapsed().as_secs_f64() * 1e3 / n as f64, echoes / n);
}
