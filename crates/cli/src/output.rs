//! Writing results so that a crash or a full disk never leaves a half-written file behind:
//! everything goes to a temporary file in the same directory, then is renamed into place.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use anyhow::{Context, Result};

/// Write `path` atomically with the bytes `fill` produces.
pub fn write_atomic(path: &Path, fill: impl FnOnce(&mut dyn Write) -> Result<()>) -> Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = dir.join(format!(".{name}.partial"));
    let result = (|| {
        let mut w = BufWriter::new(File::create(&tmp).with_context(|| format!("cannot create {}", tmp.display()))?);
        fill(&mut w)?;
        let file =
            w.into_inner().map_err(|e| e.into_error()).with_context(|| format!("cannot write {}", tmp.display()))?;
        file.sync_all().with_context(|| format!("cannot flush {}", tmp.display()))?;
        std::fs::rename(&tmp, path).with_context(|| format!("cannot move {} into place", path.display()))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// A float32 array of `shape` as NumPy `.npy` (C order).
pub fn write_npy_f32(path: &Path, shape: &[u64], values: &[f32]) -> Result<()> {
    write_atomic(path, |w| Ok(mmplace_dataset::write_npy_f32(w, shape, values)?))
        .with_context(|| format!("writing {}", path.display()))
}

/// A float64 array of `shape` as NumPy `.npy` (C order).
pub fn write_npy_f64(path: &Path, shape: &[u64], values: &[f64]) -> Result<()> {
    write_atomic(path, |w| Ok(mmplace_dataset::write_npy_f64(w, shape, values)?))
        .with_context(|| format!("writing {}", path.display()))
}

/// Bytes already encoded (a PNG, a JSON document).
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic(path, |w| Ok(w.write_all(bytes)?)).with_context(|| format!("writing {}", path.display()))
}
