use std::io::{self, Read, Seek, SeekFrom};

/// One continuous stream over a capture split into several parts (the DCA1000 tools cut long
/// recordings into ~1 GB files that may end in the middle of a chirp).
#[derive(Debug)]
pub struct SegmentedReader<R> {
    parts: Vec<(R, u64)>,
    /// Start offset of each part in the joined stream.
    starts: Vec<u64>,
    total: u64,
    position: u64,
    current: usize,
    /// Whether `parts[current]` is positioned at `position`.
    aligned: bool,
}

impl<R: Read + Seek> SegmentedReader<R> {
    /// Join `parts`, each given with its length in bytes, in order.
    pub fn new(parts: Vec<(R, u64)>) -> Self {
        let mut starts = Vec::with_capacity(parts.len());
        let mut total = 0u64;
        for (_, len) in &parts {
            starts.push(total);
            total += len;
        }
        SegmentedReader { parts, starts, total, position: 0, current: 0, aligned: false }
    }

    /// Total length of the joined stream.
    pub fn len(&self) -> u64 {
        self.total
    }

    /// True when every part is empty.
    pub fn is_empty(&self) -> bool {
        self.total == 0
    }

    /// Index of the part holding `position` (the last part at the end).
    fn part_at(&self, position: u64) -> usize {
        match self.starts.binary_search(&position) {
            Ok(mut i) => {
                // Skip empty parts that start at the same offset.
                while i + 1 < self.parts.len() && self.parts[i].1 == 0 {
                    i += 1;
                }
                i
            }
            Err(i) => i.saturating_sub(1),
        }
    }
}

impl<R: Read + Seek> Read for SegmentedReader<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        while self.position < self.total && !buf.is_empty() {
            if !self.aligned {
                self.current = self.part_at(self.position);
                let within = self.position - self.starts[self.current];
                self.parts[self.current].0.seek(SeekFrom::Start(within))?;
                self.aligned = true;
            }
            let (part, len) = &mut self.parts[self.current];
            let remaining = self.starts[self.current] + *len - self.position;
            if remaining == 0 {
                self.aligned = false;
                self.position = self.starts[self.current] + *len;
                if self.current + 1 >= self.parts.len() {
                    return Ok(0);
                }
                continue;
            }
            let want = buf.len().min(usize::try_from(remaining).unwrap_or(usize::MAX));
            let n = part.read(&mut buf[..want])?;
            if n == 0 {
                return Err(io::Error::new(
                    io::ErrorKind::UnexpectedEof,
                    format!("capture part {} ended {remaining} bytes before its stated length", self.current),
                ));
            }
            self.position += n as u64;
            if n as u64 == remaining {
                self.aligned = false;
            }
            return Ok(n);
        }
        Ok(0)
    }
}

impl<R: Read + Seek> Seek for SegmentedReader<R> {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        let target = match pos {
            SeekFrom::Start(p) => Some(p),
            SeekFrom::End(d) => self.total.checked_add_signed(d),
            SeekFrom::Current(d) => self.position.checked_add_signed(d),
        }
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "seek before the start of the capture"))?;
        self.position = target;
        self.aligned = false;
        Ok(target)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    #[test]
    fn joins_parts_and_seeks_across_boundaries() {
        let data: Vec<u8> = (0..=255).collect();
        let parts = vec![
            (Cursor::new(data[..10].to_vec()), 10),
            (Cursor::new(Vec::new()), 0),
            (Cursor::new(data[10..101].to_vec()), 91),
            (Cursor::new(data[101..].to_vec()), 155),
        ];
        let mut r = SegmentedReader::new(parts);
        let mut all = Vec::new();
        r.read_to_end(&mut all).unwrap();
        assert_eq!(all, data);
        r.seek(SeekFrom::Start(95)).unwrap();
        let mut chunk = [0u8; 20];
        r.read_exact(&mut chunk).unwrap();
        assert_eq!(&chunk[..], &data[95..115]);
        r.seek(SeekFrom::Start(10)).unwrap();
        r.read_exact(&mut chunk[..1]).unwrap();
        assert_eq!(chunk[0], 10);
    }

    #[test]
    fn short_part_is_an_error_not_silent() {
        let parts = vec![(Cursor::new(vec![1u8; 5]), 8)];
        let mut r = SegmentedReader::new(parts);
        let mut buf = Vec::new();
        assert!(r.read_to_end(&mut buf).is_err());
    }
}
