//! Any text: the `.cfg` reader returns a config or an error, and an accepted config can be planned.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mmplace_core::config::ti_cfg::{parse_ti_cfg, write_ti_cfg};
use mmplace_core::{HeatmapOptions, HeatmapPlan};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(parsed) = parse_ti_cfg(text) {
        // What is accepted must survive a write/read round trip.
        let again = parse_ti_cfg(&write_ti_cfg(&parsed.config).expect("an accepted config writes")).expect("a written config reads back");
        assert_eq!(again.config.chirp_tx, parsed.config.chirp_tx);
        let options = HeatmapOptions { range_bins: 8, angle_bins: 16, ..HeatmapOptions::default() };
        if parsed.config.frame_bytes() <= 1 << 20 {
            let _ = HeatmapPlan::new(&parsed.config, &options);
        }
    }
});
