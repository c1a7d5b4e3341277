//! Any byte stream in chunks the first byte picks: the turntable line parser never panics, never
//! delivers a non-finite sample, and gives the same samples however the stream is cut.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mmplace_core::turntable::{TurntableDecoder, TurntableSample};

fn decode(stream: &[u8], chunk: usize) -> Vec<TurntableSample> {
    let mut decoder = TurntableDecoder::new();
    let mut out = Vec::new();
    for piece in stream.chunks(chunk) {
        decoder.push(piece, &mut |s| out.push(s));
    }
    decoder.finish(&mut |s| out.push(s));
    out
}

fuzz_target!(|data: &[u8]| {
    let Some((&chunk, stream)) = data.split_first() else { return };
    let cut = decode(stream, usize::from(chunk).max(1));
    assert!(cut.iter().all(|s| s.time_s.is_finite() && s.angle_deg.is_finite()));
    assert_eq!(cut, decode(stream, stream.len().max(1)));
});
