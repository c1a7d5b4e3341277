//! The map file, version 1 (all little-endian):
//!
//! ```text
//! "MMPMAP\r\n" (8 bytes: the CR-LF catches text-mode transfers) | u32 version | u32 section count
//! section: [u8; 4] tag | u64 length | payload
//!   META  u32 dim | u8 store (0 exact, 1 compact) | u64 entries | u32 PCA components (0 if exact)
//!   SEQS  u32 count, then per name u16 length + UTF-8
//!   PLCS  per entry: f64 x | f64 y | f64 yaw_deg | u32 frame | u32 sequence id
//!   VECS  (exact)   f32 × entries·dim
//!   PCAM  (compact) f32 mean × dim | f32 components × dims·dim | f32 low × dims | f32 step × dims
//!   CODE  (compact) u8 × entries·dims | f32 residual × entries
//!   ENCR  (optional) the encoder that made the descriptors: u16 length + UTF-8 key (what is
//!         compared), u16 length + UTF-8 label (what people read)
//! u32 CRC-32 (IEEE) of every byte before it
//! ```
//!
//! Unknown sections are skipped (newer writers may add some); a missing or mis-sized section,
//! a bad checksum, a foreign magic or a newer version is refused with the reason.

use crate::{Compact, IndexError, MapEncoder, MapIndex, Pca, Place, Pose, Store};

const MAGIC: &[u8; 8] = b"MMPMAP\r\n";
/// The format version this build writes and reads.
pub const VERSION: u32 = 1;

fn err(m: impl Into<String>) -> IndexError {
    IndexError::Format(m.into())
}

fn put_f32s(out: &mut Vec<u8>, v: &[f32]) {
    out.reserve(v.len() * 4);
    v.iter().for_each(|x| out.extend_from_slice(&x.to_le_bytes()));
}

/// The longest prefix of `s` of at most `max` bytes that ends on a character boundary.
fn utf8_prefix(s: &str, max: usize) -> &str {
    let mut end = s.len().min(max);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    &s[..end]
}

fn section(out: &mut Vec<u8>, tag: &[u8; 4], payload: &[u8]) {
    out.extend_from_slice(tag);
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(payload);
}

impl MapIndex {
    /// The map as bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let (names, ids) = self.sequence_table();
        let mut out = Vec::new();
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
        let sections: u32 = if self.is_compact() { 5 } else { 4 } + u32::from(self.encoder.is_some());
        out.extend_from_slice(&sections.to_le_bytes());

        let mut meta = Vec::new();
        meta.extend_from_slice(&(self.dim as u32).to_le_bytes());
        let (kind, dims) = match &self.store {
            Store::Exact { .. } => (0u8, 0u32),
            Store::Compact(c) => (1u8, c.pca.dims() as u32),
        };
        meta.push(kind);
        meta.extend_from_slice(&(self.len() as u64).to_le_bytes());
        meta.extend_from_slice(&dims.to_le_bytes());
        section(&mut out, b"META", &meta);

        let mut seqs = (names.len() as u32).to_le_bytes().to_vec();
        for n in &names {
            let b = utf8_prefix(n, u16::MAX as usize).as_bytes();
            seqs.extend_from_slice(&(b.len() as u16).to_le_bytes());
            seqs.extend_from_slice(b);
        }
        section(&mut out, b"SEQS", &seqs);

        let mut places = Vec::with_capacity(self.len() * 32);
        for (p, id) in self.places.iter().zip(&ids) {
            for v in [p.pose.x_m, p.pose.y_m, p.pose.yaw_deg] {
                places.extend_from_slice(&v.to_le_bytes());
            }
            places.extend_from_slice(&p.frame.to_le_bytes());
            places.extend_from_slice(&id.to_le_bytes());
        }
        section(&mut out, b"PLCS", &places);

        match &self.store {
            Store::Exact { vectors, .. } => {
                let mut v = Vec::new();
                put_f32s(&mut v, vectors);
                section(&mut out, b"VECS", &v);
            }
            Store::Compact(c) => {
                let mut p = Vec::new();
                put_f32s(&mut p, &c.pca.mean);
                put_f32s(&mut p, &c.pca.components);
                put_f32s(&mut p, &c.low);
                put_f32s(&mut p, &c.step);
                section(&mut out, b"PCAM", &p);
                let mut codes = c.codes.clone();
                put_f32s(&mut codes, &c.residual);
                section(&mut out, b"CODE", &codes);
            }
        }
        if let Some(e) = &self.encoder {
            let mut p = Vec::new();
            for text in [&e.key, &e.label] {
                let b = utf8_prefix(text, u16::MAX as usize).as_bytes();
                p.extend_from_slice(&(b.len() as u16).to_le_bytes());
                p.extend_from_slice(b);
            }
            section(&mut out, b"ENCR", &p);
        }
        let crc = crc32fast::hash(&out);
        out.extend_from_slice(&crc.to_le_bytes());
        out
    }

    /// Read a map from bytes (a file's content, or an upload in the browser).
    pub fn from_bytes(bytes: &[u8]) -> Result<MapIndex, IndexError> {
        if bytes.len() < 8 || &bytes[..8] != MAGIC {
            return Err(err("not an mmplace map (bad magic)"));
        }
        if bytes.len() < 20 {
            return Err(err(format!("{} bytes: truncated header", bytes.len())));
        }
        let (body, tail) = bytes.split_at(bytes.len() - 4);
        let crc = u32::from_le_bytes([tail[0], tail[1], tail[2], tail[3]]);
        if crc32fast::hash(body) != crc {
            return Err(err("checksum mismatch: the file is truncated or corrupt"));
        }
        let mut r = Reader { b: body, at: 8 };
        let version = r.u32()?;
        if version != VERSION {
            return Err(err(format!("format version {version}; this build reads version {VERSION}")));
        }
        let count = r.u32()?;
        let mut sections: Vec<([u8; 4], &[u8])> = Vec::new();
        for _ in 0..count {
            let tag: [u8; 4] = r.take(4)?.try_into().map_err(|_| err("tag"))?;
            let len = usize::try_from(r.u64()?).map_err(|_| err("section length overflows"))?;
            sections.push((tag, r.take(len)?));
        }
        if r.at != body.len() {
            return Err(err(format!("{} stray bytes after the sections", body.len() - r.at)));
        }
        let get = |tag: &[u8; 4]| {
            sections
                .iter()
                .find(|(t, _)| t == tag)
                .map(|(_, p)| *p)
                .ok_or_else(|| err(format!("missing section {}", String::from_utf8_lossy(tag))))
        };

        let mut m = Reader { b: get(b"META")?, at: 0 };
        let dim = m.u32()? as usize;
        let kind = m.take(1)?[0];
        let n = usize::try_from(m.u64()?).map_err(|_| err("entry count overflows"))?;
        let dims = m.u32()? as usize;
        if dim == 0 {
            return Err(err("descriptor length 0"));
        }

        let mut s = Reader { b: get(b"SEQS")?, at: 0 };
        let names: Vec<String> = (0..s.u32()?)
            .map(|_| {
                let len = s.u16()? as usize;
                String::from_utf8(s.take(len)?.to_vec()).map_err(|_| err("a sequence name is not UTF-8"))
            })
            .collect::<Result<_, _>>()?;

        let plcs = get(b"PLCS")?;
        if n.checked_mul(32) != Some(plcs.len()) {
            return Err(err(format!("PLCS holds {} bytes for {n} entries (32 each)", plcs.len())));
        }
        let mut p = Reader { b: plcs, at: 0 };
        let mut places = Vec::with_capacity(n);
        for i in 0..n {
            let (x, y, yaw_deg) = (p.f64()?, p.f64()?, p.f64()?);
            let frame = p.u32()?;
            let id = p.u32()? as usize;
            let sequence = names
                .get(id)
                .cloned()
                .ok_or_else(|| err(format!("entry {i} names sequence {id} of {}", names.len())))?;
            if !(x.is_finite() && y.is_finite() && yaw_deg.is_finite()) {
                return Err(err(format!("entry {i} has a non-finite pose")));
            }
            places.push(Place { pose: Pose::new(x, y, yaw_deg), frame, sequence });
        }

        let store = match kind {
            0 => {
                let vectors = f32s(get(b"VECS")?, n.checked_mul(dim), "VECS")?;
                let norms = vectors.chunks(dim).map(crate::kernels::squared_norm).collect();
                Store::Exact { vectors, norms }
            }
            1 => {
                if dims == 0 || dims > dim {
                    return Err(err(format!("{dims} PCA components for {dim}-d descriptors")));
                }
                let want = dim.checked_mul(dims + 1).and_then(|v| v.checked_add(2 * dims));
                let all = f32s(get(b"PCAM")?, want, "PCAM")?;
                let (mean, rest) = all.split_at(dim);
                let (components, rest) = rest.split_at(dims * dim);
                let (low, step) = rest.split_at(dims);
                let code = get(b"CODE")?;
                if n.checked_mul(dims + 4) != Some(code.len()) {
                    return Err(err(format!("CODE holds {} bytes for {n} entries of {} bytes", code.len(), dims + 4)));
                }
                let (codes, residual) = code.split_at(n * dims);
                let residual = f32s(residual, Some(n), "CODE residuals")?;
                let energy = Compact::energies(codes, step, &residual);
                Store::Compact(Compact {
                    pca: Pca { dim, mean: mean.to_vec(), components: components.to_vec() },
                    low: low.to_vec(),
                    step: step.to_vec(),
                    max_energy: energy.iter().fold(0.0f32, |m, &e| m.max(e.abs())),
                    energy,
                    codes: codes.to_vec(),
                    residual,
                })
            }
            other => return Err(err(format!("unknown store kind {other}"))),
        };
        let encoder = match sections.iter().find(|(t, _)| t == b"ENCR") {
            Some((_, payload)) => {
                let mut e = Reader { b: payload, at: 0 };
                let mut text = || -> Result<String, IndexError> {
                    let len = e.u16()? as usize;
                    String::from_utf8(e.take(len)?.to_vec()).map_err(|_| err("the encoder section is not UTF-8"))
                };
                Some(MapEncoder { key: text()?, label: text()? })
            }
            None => None,
        };
        Ok(MapIndex { dim, places, store, encoder })
    }
}

fn f32s(b: &[u8], count: Option<usize>, what: &str) -> Result<Vec<f32>, IndexError> {
    let count = count.ok_or_else(|| err(format!("{what}: size overflows")))?;
    if count.checked_mul(4) != Some(b.len()) {
        return Err(err(format!("{what} holds {} bytes, expected {} values", b.len(), count)));
    }
    let v: Vec<f32> = b.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(err(format!("{what}: value {i} is not finite")));
    }
    Ok(v)
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], IndexError> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.b.len()).ok_or_else(|| {
            err(format!("truncated: {n} bytes wanted at offset {}, {} left", self.at, self.b.len() - self.at))
        })?;
        let s = &self.b[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u16(&mut self) -> Result<u16, IndexError> {
        let s = self.take(2)?;
        Ok(u16::from_le_bytes([s[0], s[1]]))
    }
    fn u32(&mut self) -> Result<u32, IndexError> {
        let s = self.take(4)?;
        Ok(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }
    fn u64(&mut self) -> Result<u64, IndexError> {
        let mut a = [0u8; 8];
        a.copy_from_slice(self.take(8)?);
        Ok(u64::from_le_bytes(a))
    }
    fn f64(&mut self) -> Result<f64, IndexError> {
        Ok(f64::from_bits(self.u64()?))
    }
}
