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
    /// Packets that arrived after an older neighbour (placed by byte count all the same).
    pub reordered_packets: u64,
    /// Packets dropped because they repeated a sequence number, or arrived after their frame
    /// had been emitted.
    pub late_or_duplicate_packets: u64,
    /// Packets dropped because their byte count disagrees with their sequence number (a
    /// corrupt header would otherwise zero-fill or misplace whole frames).
    pub inconsistent_packets: u64,
    /// Bytes before the first frame boundary of a recording that started mid-frame (dropped).
    pub leading_bytes_dropped: u64,
    /// Frames of which no packet arrived at all (skipped, not emitted).
    pub skipped_frames: u64,
    /// Every gap, in stream order: zero-filled inside emitted frames, or whole skipped frames.
    pub gaps: Vec<ByteGap>,
}

impl ReassemblyStats {
    /// Total bytes never received (zero-filled or in skipped frames).
    pub fn missing_bytes(&self) -> u64 {
        self.gaps.iter().map(|g| g.len).sum()
    }
}

#[derive(Debug)]
struct PendingFrame {
    index: u64,
    bytes: Vec<u8>,
    /// Sorted, disjoint byte ranges that packets filled.
    covered: Vec<(usize, usize)>,
}

impl PendingFrame {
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

    fn is_complete(&self) -> bool {
        self.covered == [(0, self.bytes.len())]
    }

    fn into_frame(self) -> AssembledFrame {
        let base = self.index * self.bytes.len() as u64;
        let mut gaps = Vec::new();
        let mut cursor = 0usize;
        for &(s, e) in &self.covered {
            if s > cursor {
                gaps.push(ByteGap { offset: base + cursor as u64, len: (s - cursor) as u64 });
            }
            cursor = e;
        }
        if cursor < self.bytes.len() {
            gaps.push(ByteGap { offset: base + cursor as u64, len: (self.bytes.len() - cursor) as u64 });
        }
        AssembledFrame { index: self.index, bytes: self.bytes, gaps }
    }
}

/// Puts datagrams together into frames of `frame_bytes`.
///
/// Two frames stay open at a time, so a packet reordered across a frame boundary still lands;
/// a frame is emitted when it is complete or when a packet for two frames later arrives.
#[derive(Debug)]
pub struct DatagramReassembler {
    frame_bytes: usize,
    open: VecDeque<PendingFrame>,
    /// Index of the oldest frame not yet emitted; `None` before the first packet.
    next_index: Option<u64>,
    /// Index of the first frame of the recording.
    start_index: Option<u64>,
    ready: VecDeque<AssembledFrame>,
    stats: ReassemblyStats,
    /// Sequence number, end offset and payload length of the newest packet.
    last: Option<(u32, u64, u64)>,
    datagrams: u64,
}

/// Frames kept open for late packets.
const OPEN_FRAMES: usize = 2;

impl DatagramReassembler {
    /// A reassembler for frames of `frame_bytes` bytes.
    pub fn new(frame_bytes: usize) -> Self {
        DatagramReassembler {
            frame_bytes: frame_bytes.max(1),
            open: VecDeque::new(),
            next_index: None,
            start_index: None,
            ready: VecDeque::new(),
            stats: ReassemblyStats::default(),
            last: None,
            datagrams: 0,
        }
    }

    /// Statistics so far.
    pub fn stats(&self) -> &ReassemblyStats {
        &self.stats
    }

    /// Feed one datagram (header + payload). A datagram shorter than the header is an error
    /// (the caller may skip it and go on); every other oddity is counted in the statistics.
    pub fn push(&mut self, datagram: &[u8]) -> Result<(), CaptureError> {
        let packet = self.datagrams;
        self.datagrams += 1;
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
        let end = offset + payload.len() as u64;

        // Sequence numbers only check the byte counts and count losses; placement is by byte
        // count, so a packet that arrives out of order still lands if its frame is open.
        match self.last {
            Some((last_seq, _, _)) if seq == last_seq => {
                self.stats.late_or_duplicate_packets += 1;
                return Ok(());
            }
            Some((last_seq, last_end, _)) if seq < last_seq => {
                if end > last_end {
                    self.stats.inconsistent_packets += 1;
                    return Ok(());
                }
                self.stats.reordered_packets += 1;
                self.stats.lost_packets = self.stats.lost_packets.saturating_sub(1);
            }
            Some((last_seq, last_end, last_len)) => {
                let missing = u64::from(seq - last_seq - 1);
                // Lost packets all carry the DCA1000's fixed payload size.
                if offset != last_end && offset != last_end + missing * last_len {
                    self.stats.inconsistent_packets += 1;
                    return Ok(());
                }
                if offset != last_end {
                    self.stats.lost_packets += missing;
                }
                self.last = Some((seq, end, payload.len() as u64));
            }
            None => self.last = Some((seq, end, payload.len() as u64)),
        }
        self.stats.packets += 1;
        self.stats.payload_bytes += payload.len() as u64;
        if payload.is_empty() {
            return Ok(());
        }

        let fb = self.frame_bytes as u64;
        // A recording that began mid-frame starts at the next frame boundary.
        let start = *self.start_index.get_or_insert(offset.div_ceil(fb));
        let next_index = *self.next_index.get_or_insert(start);
        let frame_start = next_index * fb;
        if offset < frame_start {
            if next_index == start {
                self.stats.leading_bytes_dropped += frame_start.min(end) - offset;
            } else {
                self.stats.late_or_duplicate_packets += 1;
            }
        }
        let mut pos = offset.max(frame_start);
        while pos < end {
            let frame = pos / fb;
            let slot = self.open_frame(frame);
            let within = (pos - frame * fb) as usize;
            let take = ((end - pos) as usize).min(self.frame_bytes - within);
            let src = (pos - offset) as usize;
            let pending = &mut self.open[slot];
            pending.bytes[within..within + take].copy_from_slice(&payload[src..src + take]);
            pending.cover(within, within + take);
            pos += take as u64;
        }
        while self.open.len() > OPEN_FRAMES || self.open.front().is_some_and(PendingFrame::is_complete) {
            self.emit_front();
        }
        Ok(())
    }

    /// Position in `open` of frame `index`, opening it (and any frames before it) if needed.
    fn open_frame(&mut self, index: u64) -> usize {
        // Whole frames without a single packet (a long outage) are skipped and counted, not
        // emitted as zeros: that would be invented data, and unbounded memory.
        let next_new = self.open.back().map_or(self.next_index.unwrap_or(index), |f| f.index + 1);
        if index > next_new + OPEN_FRAMES as u64 {
            while !self.open.is_empty() {
                self.emit_front();
            }
            let fb = self.frame_bytes as u64;
            self.stats.skipped_frames += index - next_new;
            self.stats.gaps.push(ByteGap { offset: next_new * fb, len: (index - next_new) * fb });
            self.next_index = Some(index);
        }
        let first = self.open.front().map_or(self.next_index.unwrap_or(index), |f| f.index);
        while self.open.back().map_or(first, |f| f.index + 1) <= index {
            let i = self.open.back().map_or(first, |f| f.index + 1);
            self.open.push_back(PendingFrame { index: i, bytes: vec![0; self.frame_bytes], covered: Vec::new() });
        }
        (index - first) as usize
    }

    fn emit_front(&mut self) {
        if let Some(pending) = self.open.pop_front() {
            let frame = pending.into_frame();
            self.stats.gaps.extend_from_slice(&frame.gaps);
            self.next_index = Some(frame.index + 1);
            self.ready.push_back(frame);
        }
    }

    /// The next frame put together, if any (its `gaps` say what was zero-filled).
    pub fn pop_frame(&mut self) -> Option<AssembledFrame> {
        self.ready.pop_front()
    }

    /// End of stream: the frames still held, the statistics, and — separately — the last
    /// frame if packets reached it but it is incomplete (its tail was never sent), so the
    /// caller can report it rather than treat it as data.
    pub fn finish(mut self) -> (Vec<AssembledFrame>, Option<AssembledFrame>, ReassemblyStats) {
        let trailing = match self.open.back() {
            Some(last) if !last.is_complete() => self.open.pop_back().map(PendingFrame::into_frame),
            _ => None,
        };
        while !self.open.is_empty() {
            self.emit_front();
        }
        (self.ready.into_iter().collect(), trailing, self.stats)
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
        let mut got = Vec::new();
        for p in packets(&stream, 1456) {
            r.push(&p).unwrap();
            while let Some(f) = r.pop_frame() {
                assert!(f.gaps.is_empty());
                got.extend(f.bytes);
            }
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
        let (frames, trailing, stats) = r.finish();
        assert!(trailing.is_none());
        let f0 = &frames[0];
        assert_eq!(f0.gaps, vec![ByteGap { offset: 1500, len: 500 }]);
        assert!(f0.bytes[1500..].iter().all(|&b| b == 0));
        assert!(f0.bytes[..1500].iter().all(|&b| b == 9));
        let f1 = &frames[1];
        assert!(f1.gaps.is_empty() && f1.bytes.iter().all(|&b| b == 9));
        assert_eq!(stats.lost_packets, 1);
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
        assert_eq!((r.stats().lost_packets, r.stats().reordered_packets), (0, 1));
    }

    #[test]
    fn trailing_partial_frame_is_reported_not_emitted() {
        let stream = vec![1u8; 2500];
        let mut r = DatagramReassembler::new(1000);
        for p in packets(&stream, 1456) {
            r.push(&p).unwrap();
        }
        let (frames, trailing, _) = r.finish();
        assert_eq!(frames.iter().map(|f| f.index).collect::<Vec<_>>(), vec![0, 1]);
        let t = trailing.unwrap();
        assert_eq!((t.index, t.gaps[0].len), (2, 500));
    }

    #[test]
    fn garbage_is_an_error() {
        let mut r = DatagramReassembler::new(1000);
        assert!(r.push(&[1, 2, 3]).is_err());
        r.push(&encode_datagram(1, 0, &[1; 100])).unwrap();
        // A corrupt byte count (not what the sequence number implies) is dropped, not obeyed.
        r.push(&encode_datagram(2, 1 << 40, &[2; 100])).unwrap();
        r.push(&encode_datagram(3, 100, &[3; 100])).unwrap();
        assert_eq!(r.stats().inconsistent_packets, 1);
        let (frames, trailing, _) = r.finish();
        assert!(frames.is_empty());
        assert_eq!(trailing.unwrap().gaps, vec![ByteGap { offset: 200, len: 800 }]);
    }

    #[test]
    fn long_outage_skips_frames_instead_of_inventing_them() {
        let mut r = DatagramReassembler::new(100);
        r.push(&encode_datagram(1, 0, &[1; 100])).unwrap();
        // 10^6 packets of 100 bytes lost: consistent with the sequence numbers.
        r.push(&encode_datagram(1_000_002, 100_000_100, &[2; 100])).unwrap();
        let (frames, trailing, stats) = r.finish();
        assert!(trailing.is_none());
        assert_eq!(frames.iter().map(|f| f.index).collect::<Vec<_>>(), vec![0, 1_000_001]);
        assert_eq!((stats.skipped_frames, stats.lost_packets), (1_000_000, 1_000_000));
    }

    #[test]
    fn header_fields_are_read_as_the_dca1000_writes_them() {
        // Packet 2 of a stream, written out by hand: seq 2 (u32 LE), byte count 1456 (u48 LE).
        let mut p2 = vec![0x02, 0x00, 0x00, 0x00, 0xB0, 0x05, 0x00, 0x00, 0x00, 0x00];
        p2.extend([7u8; 1456]);
        let mut p1 = vec![0x01, 0, 0, 0, 0, 0, 0, 0, 0, 0];
        p1.extend([5u8; 1456]);
        let mut r = DatagramReassembler::new(2912);
        r.push(&p1).unwrap();
        r.push(&p2).unwrap();
        let f = r.pop_frame().unwrap();
        assert!(f.bytes[..1456].iter().all(|&b| b == 5) && f.bytes[1456..].iter().all(|&b| b == 7));
    }

    #[test]
    fn reordering_across_a_frame_boundary_is_not_lost() {
        let stream: Vec<u8> = (0..4000u32).map(|i| (i % 241) as u8).collect();
        let mut ps = packets(&stream, 500);
        ps.swap(3, 4); // bytes 1500..2000 (frame 0) arrive after 2000..2500 (frame 1)
        let mut r = DatagramReassembler::new(2000);
        for p in &ps {
            r.push(p).unwrap();
        }
        let (mut frames, trailing, stats) = r.finish();
        while let Some(f) = frames.first() {
            if f.index == 0 {
                break;
            }
            frames.remove(0);
        }
        assert!(trailing.is_none());
        assert_eq!(stats.reordered_packets, 1);
        assert_eq!(stats.lost_packets, 0);
        let joined: Vec<u8> = frames.iter().flat_map(|f| f.bytes.clone()).collect();
        assert_eq!(joined, stream);
    }

    #[test]
    fn recording_that_starts_mid_frame_begins_at_the_next_frame() {
        let stream: Vec<u8> = (0..5000u32).map(|i| (i % 199) as u8).collect();
        let mut r = DatagramReassembler::new(1000);
        // The capture started at byte 1300: packets from there on, numbered from 1.
        for (i, c) in stream[1300..].chunks(400).enumerate() {
            r.push(&encode_datagram(i as u32 + 1, 1300 + (i * 400) as u64, c)).unwrap();
        }
        let (frames, trailing, stats) = r.finish();
        assert!(trailing.is_none());
        assert_eq!(stats.leading_bytes_dropped, 700);
        assert_eq!(frames.iter().map(|f| f.index).collect::<Vec<_>>(), vec![2, 3, 4]);
        assert_eq!(frames[0].bytes, &stream[2000..3000]);
        assert!(frames.iter().all(|f| f.gaps.is_empty()));
    }
}
