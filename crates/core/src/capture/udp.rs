//! Reassembly of DCA1000 data packets (UDP port 4098) into frames.
//!
//! Each datagram is `u32 sequence` (LE, from 1) + `u48 byte count` (LE, payload bytes sent
//! before this packet) + payload. Payloads are placed by byte count, not by arrival order, so a
//! lost packet leaves a zero-filled gap of exactly its size instead of shifting every later byte
//! (the frame-boundary bug of several public readers).

use std::collections::VecDeque;

use super::CaptureError;

/// Bytes of the DCA1000 data-packet header.
pub const HEADER_BYTES: usize = 10;
/// UDP port the DCA1000 sends raw data to.
pub const DATA_PORT: u16 = 4098;

/// A run of stream bytes that no packet carried; zero-filled in the output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ByteGap {
    /// Absolute offset in the capture stream.
    pub offset: u64,
    /// Length in bytes.
    pub len: u64,
}

/// A frame put together from packets.
#[derive(Debug, Clone, PartialEq)]
pub struct AssembledFrame {
    /// Frame index in the stream.
    pub index: u64,
    /// The frame's bytes, gaps zero-filled.
    pub bytes: Vec<u8>,
    /// Gaps inside this frame.
    pub gaps: Vec<ByteGap>,
}

/// What reassembly saw.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReassemblyStats {
    /// Datagrams accepted.
    pub packets: u64,
    /// Payload bytes accepted.
    pub payload_bytes: u64,
    /// Packets missing according to the sequence numbers.
    pub lost_packets: u64,
    /// Packets that arrived after their frame had been emitted, or repeated the last sequence
    /// number (dropped).
    pub late_or_duplicate_packets: u64,
    /// Every zero-filled gap, in stream order.
    pub gaps: Vec<ByteGap>,
}

impl ReassemblyStats {
    /// Total zero-filled bytes.
    pub fn zero_filled_bytes(&self) -> u64 {
        self.gaps.iter().map(|g| g.len).sum()
    }
}

/// Puts datagrams together into frames of `frame_bytes`.
#[derive(Debug)]
pub struct DatagramReassembler {
    frame_bytes: usize,
    current: u64,
    buf: Vec<u8>,
    /// Sorted, disjoint byte ranges of `buf` that packets filled.
    covered: Vec<(usize, usize)>,
    ready: VecDeque<AssembledFrame>,
    stats: ReassemblyStats,
    last_seq: Option<u32>,
    max_jump_frames: u64,
}

impl DatagramReassembler {
    /// A reassembler for frames of `frame_bytes` bytes.
    ///
    /// A byte count that jumps more than 64 frames ahead is taken as a corrupt packet, not as
    /// 64 frames of loss.
    pub fn new(frame_bytes: usize) -> Self {
        DatagramReassembler {
            frame_bytes: frame_bytes.max(1),
            current: 0,
            buf: vec![0; frame_bytes.max(1)],
            covered: Vec::new(),
            ready: VecDeque::new(),
            stats: ReassemblyStats::default(),
            last_seq: None,
            max_jump_frames: 64,
        }
    }

    /// Statistics so far.
    pub fn stats(&self) -> &ReassemblyStats {
        &self.stats
    }

    /// Feed one datagram (header + payload).
    pub fn push(&mut self, datagram: &[u8]) -> Result<(), CaptureError> {
        let packet = self.stats.packets + self.stats.late_or_duplicate_packets;
        if datagram.len() < HEADER_BYTES {
            return Err(CaptureError::Packet {
                packet,
                reason: format!("{} bytes is shorter than the {HEADER_BYTES}-byte DCA1000 header", datagram.len()),
            });
        }
        let seq = u32::from_le_bytes([datagram[0], datagram[1], datagram[2], datagram[3]]);
        let mut count = [0u8; 8];
        count[..6].copy_from_slice(&datagram[4..10]);
        let offset = u64::from_le_bytes(count);
        let payload = &datagram[HEADER_BYTES..];

        // Sequence numbers only feed the loss count; placement is by byte count, so a packet
        // that arrives out of order still lands in its frame if that frame is open.
        match self.last_seq {
            Some(last) if seq == last => {
                self.stats.late_or_duplicate_packets += 1;
                return Ok(());
            }
            Some(last) if seq < last => self.stats.lost_packets = self.stats.lost_packets.saturating_sub(1),
            Some(last) => {
                self.stats.lost_packets += u64::from(seq - last - 1);
                self.last_seq = Some(seq);
            }
            None => self.last_seq = Some(seq),
        }
        if payload.is_empty() {
            self.stats.packets += 1;
            return Ok(());
        }

        let fb = self.frame_bytes as u64;
        let end = offset + payload.len() as u64;
        let frame_start = self.current * fb;
        if end <= frame_start {
            self.stats.late_or_duplicate_packets += 1;
            return Ok(());
        }
        let last_frame = (end - 1) / fb;
        if last_frame > self.current + self.max_jump_frames {
            return Err(CaptureError::Packet {
                packet,
                reason: format!(
                    "byte count {offset} jumps to frame {last_frame} from frame {}: corrupt header",
                    self.current
                ),
            });
        }
        self.stats.packets += 1;
        self.stats.payload_bytes += payload.len() as u64;

        // Bytes of this payload before the current frame belong to an emitted frame: drop them.
        let mut pos = offset.max(frame_start);
        while pos < end {
            let frame = pos / fb;
            while self.current < frame {
                self.finish_current();
            }
            let within = (pos - frame * fb) as usize;
            let take = ((end - pos) as usize).min(self.frame_bytes - within);
            let src = (pos - offset) as usize;
            self.buf[within..within + take].copy_from_slice(&payload[src..src + take]);
            self.cover(within, within + take);
            pos += take as u64;
            if self.covered == [(0, self.frame_bytes)] {
                self.finish_current();
            }
        }
        Ok(())
    }

    /// The next complete frame, if any.
    pub fn pop_frame(&mut self) -> Option<AssembledFrame> {
        self.ready.pop_front()
    }

    /// End of stream: the statistics, and the frame in progress if packets reached it. That
    /// frame is incomplete (its tail was never sent) and is returned separately so the caller
    /// can report it rather than treat it as data.
    pub fn finish(mut self) -> (Vec<AssembledFrame>, Option<AssembledFrame>, ReassemblyStats) {
        let trailing = if self.covered.is_empty() {
            None
        } else {
            let gaps = self.gaps_of_current();
            Some(AssembledFrame { index: self.current, bytes: std::mem::take(&mut self.buf), gaps })
        };
        (self.ready.into_iter().collect(), trailing, self.stats)
    }

    fn cover(&mut self, start: usize, end: usize) {
        self.covered.push((start, end));
        self.covered.sort_unstable();
        let mut merged: Vec<(usize, usize)> = Vec::with_capacity(self.covered.len());
        for &(s, e) in &self.covered {
            match merged.last_mut() {
                Some(last) if s <= last.1 => last.1 = last.1.max(e),
                _ => merged.push((s, e)),
            }
        }
        self.covered = merged;
    }

    fn gaps_of_current(&self) -> Vec<ByteGap> {
        let base = self.current * self.frame_bytes as u64;
        let mut gaps = Vec::new();
        let mut cursor = 0usize;
        for &(s, e) in &self.covered {
            if s > cursor {
                gaps.push(ByteGap { offset: base + cursor as u64, len: (s - cursor) as u64 });
            }
            cursor = e;
        }
        if cursor < self.frame_bytes {
            gaps.push(ByteGap { offset: base + cursor as u64, len: (self.frame_bytes - cursor) as u64 });
        }
        gaps
    }

    fn finish_current(&mut self) {
        let gaps = self.gaps_of_current();
        self.stats.gaps.extend_from_slice(&gaps);
        let bytes = std::mem::replace(&mut self.buf, vec![0; self.frame_bytes]);
        self.ready.push_back(AssembledFrame { index: self.current, bytes, gaps });
        self.covered.clear();
        self.current += 1;
    }
}

/// Build one DCA1000 data datagram (for tests and simulators).
pub fn encode_datagram(seq: u32, byte_count: u64, payload: &[u8]) -> Vec<u8> {
    let mut d = Vec::with_capacity(HEADER_BYTES + payload.len());
    d.extend_from_slice(&seq.to_le_bytes());
    d.extend_from_slice(&byte_count.to_le_bytes()[..6]);
    d.extend_from_slice(payload);
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    fn packets(stream: &[u8], size: usize) -> Vec<Vec<u8>> {
        stream.chunks(size).enumerate().map(|(i, c)| encode_datagram(i as u32 + 1, (i * size) as u64, c)).collect()
    }

    #[test]
    fn in_order_stream_reassembles_exactly() {
        let stream: Vec<u8> = (0..10_000u32).map(|i| (i * 7) as u8).collect();
        let mut r = DatagramReassembler::new(1000);
        for p in packets(&stream, 1456) {
            r.push(&p).unwrap();
        }
        let mut got = Vec::new();
        while let Some(f) = r.pop_frame() {
            assert!(f.gaps.is_empty());
            got.extend(f.bytes);
        }
        let (rest, trailing, stats) = r.finish();
        assert!(rest.is_empty() && trailing.is_none());
        assert_eq!(got, stream);
        assert_eq!(stats.lost_packets, 0);
    }

    #[test]
    fn lost_packet_is_zero_filled_at_its_place_and_reported() {
        let stream: Vec<u8> = vec![9; 4000];
        let mut ps = packets(&stream, 500);
        ps.remove(3); // bytes 1500..2000
        let mut r = DatagramReassembler::new(2000);
        for p in &ps {
            r.push(p).unwrap();
        }
        let f0 = r.pop_frame().unwrap();
        assert_eq!(f0.gaps, vec![ByteGap { offset: 1500, len: 500 }]);
        assert!(f0.bytes[1500..].iter().all(|&b| b == 0));
        assert!(f0.bytes[..1500].iter().all(|&b| b == 9));
        let f1 = r.pop_frame().unwrap();
        assert!(f1.gaps.is_empty() && f1.bytes.iter().all(|&b| b == 9));
        assert_eq!(r.stats().lost_packets, 1);
    }

    #[test]
    fn reordered_packets_within_a_frame_land_correctly() {
        let stream: Vec<u8> = (0..3000u32).map(|i| (i % 251) as u8).collect();
        let mut ps = packets(&stream, 300);
        ps.swap(1, 2);
        let mut r = DatagramReassembler::new(3000);
        for p in &ps {
            r.push(p).unwrap();
        }
        let f = r.pop_frame().unwrap();
        assert!(f.gaps.is_empty());
        assert_eq!(f.bytes, stream);
        assert_eq!(r.stats().lost_packets, 0);
    }

    #[test]
    fn trailing_partial_frame_is_reported_not_emitted() {
        let stream = vec![1u8; 2500];
        let mut r = DatagramReassembler::new(1000);
        for p in packets(&stream, 1456) {
            r.push(&p).unwrap();
        }
        assert_eq!(r.pop_frame().unwrap().index, 0);
        assert_eq!(r.pop_frame().unwrap().index, 1);
        assert!(r.pop_frame().is_none());
        let (_, trailing, _) = r.finish();
        let t = trailing.unwrap();
        assert_eq!((t.index, t.gaps[0].len), (2, 500));
    }

    #[test]
    fn garbage_is_an_error() {
        let mut r = DatagramReassembler::new(1000);
        assert!(r.push(&[1, 2, 3]).is_err());
        assert!(r.push(&encode_datagram(1, 1 << 40, &[0; 10])).is_err());
    }
}
