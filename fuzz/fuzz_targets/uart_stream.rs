//! Any byte stream, pushed in chunks whose size the first byte picks: the TI demo UART decoder
//! never panics, stays within its buffer bound, and every frame it delivers checks out (its
//! length a multiple of 32, its TLVs inside it); decoding TLV 4 and TLV 1 never panics either.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mmplace_core::uart::{MAX_FRAME_BYTES, UartDecoder, azimuth_heatmap_spectra, detected_points};

fuzz_target!(|data: &[u8]| {
    let Some((&chunk, stream)) = data.split_first() else { return };
    let chunk = usize::from(chunk).max(1);
    let mut decoder = UartDecoder::new();
    let mut spectra = Vec::new();
    let mut check = |f: &mmplace_core::uart::UartFrame<'_>| -> Result<(), ()> {
        assert_eq!(f.header.total_len % 32, 0);
        let tlv_bytes: usize = f.tlvs.iter().map(|t| 8 + t.payload.len()).sum();
        assert!(tlv_bytes <= f.header.total_len as usize);
        for t in &f.tlvs {
            match t.kind {
                4 => {
                    let _ = azimuth_heatmap_spectra(t.payload, 8, &mut spectra);
                }
                1 => {
                    let _ = detected_points(t.payload, 2);
                    let _ = detected_points(t.payload, 3);
                }
                _ => {}
            }
        }
        Ok(())
    };
    for piece in stream.chunks(chunk) {
        let _ = decoder.push(piece, &mut check);
        assert!(decoder.buffered() <= MAX_FRAME_BYTES + chunk);
    }
    let _ = decoder.finish(&mut check);
    let c = decoder.counters();
    assert_eq!(c.bytes, stream.len() as u64);
});
