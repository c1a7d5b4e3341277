//! Any sequence of datagrams (length-prefixed in the input): reassembly never panics and every
//! emitted frame has the frame size.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mmplace_core::capture::udp::DatagramReassembler;

fuzz_target!(|data: &[u8]| {
    let mut r = DatagramReassembler::new(300);
    let mut rest = data;
    while let Some((&len, tail)) = rest.split_first() {
        let take = (len as usize).min(tail.len());
        let _ = r.push(&tail[..take]);
        while let Some(f) = r.pop_frame() {
            assert_eq!(f.bytes.len(), 300);
        }
        rest = &tail[take..];
    }
    let _ = r.finish();
});
