//! TI DCA1000 raw ADC captures: the frame layout, a streaming reader and writer, multi-file
//! captures, and reassembly of recorded UDP packet streams.
//!
//! A frame is stored loop → chirp (TX) → RX → sample, as int16 little-endian words; within a
//! chirp the word order depends on the lane layout and I/Q order (see [`FrameLayout`]).

mod layout;
pub mod pcap;
mod reader;
mod segmented;
pub mod udp;

pub use layout::{FrameLayout, RawFrame};
pub use reader::{CaptureReader, CaptureWriter};
pub use segmented::SegmentedReader;

use thiserror::Error;

/// Why a capture cannot be read.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum CaptureError {
    /// The configuration does not describe a decodable capture.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    /// The underlying reader or writer failed.
    #[error("I/O error at byte {offset}: {source}")]
    Io {
        /// Byte offset in the capture stream where it happened.
        offset: u64,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The stream ended inside a frame.
    #[error(
        "frame {frame} is incomplete: the capture ends {present} bytes into it, a frame has {frame_bytes} bytes \
         (trailing partial frame, or a configuration that does not match the capture)"
    )]
    PartialFrame {
        /// Index of the incomplete frame.
        frame: u64,
        /// Bytes of it present.
        present: usize,
        /// Bytes a frame has.
        frame_bytes: usize,
    },
    /// The capture holds no complete frame.
    #[error("the capture has {bytes} bytes, less than one frame of {frame_bytes} bytes for this configuration")]
    NoCompleteFrame {
        /// Bytes in the capture.
        bytes: u64,
        /// Bytes a frame has.
        frame_bytes: usize,
    },
    /// A frame buffer does not belong to this layout.
    #[error("frame buffer has {got} words, the layout needs {expected}")]
    FrameSize {
        /// Words in the buffer.
        got: usize,
        /// Words the layout needs.
        expected: usize,
    },
    /// A UDP datagram could not be used.
    #[error("UDP packet {packet}: {reason}")]
    Packet {
        /// 0-based position of the datagram in the stream.
        packet: u64,
        /// What is wrong with it.
        reason: String,
    },
    /// A packet capture file could not be read.
    #[error("packet capture: {0}")]
    Pcap(String),
}
