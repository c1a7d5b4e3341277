//! `.npy` files: heatmaps read (2-D `[angle, range]`, float32 or float64, C or Fortran order) and
//! float32 arrays written (what the simulator and the CLI store).

use std::path::Path;

use mmplace_core::Heatmap;
use npyz::{DType, NpyFile, Order, TypeChar};

use crate::DatasetError;

/// Write a float32 array of `shape` (C order) as a `.npy` file into `w`.
pub fn write_npy_f32(w: &mut dyn std::io::Write, shape: &[u64], values: &[f32]) -> std::io::Result<()> {
    use npyz::WriterBuilder;
    let mut npy = npyz::WriteOptions::<f32>::new().default_dtype().shape(shape).writer(w).begin_nd()?;
    npy.extend(values.iter().copied())?;
    npy.finish()
}

/// Write a float32 array of `shape` as NumPy `.npy` (C order) from values produced one by one
/// (an array too big to hold twice).
pub fn write_npy_f32_iter(
    w: &mut dyn std::io::Write,
    shape: &[u64],
    values: impl IntoIterator<Item = f32>,
) -> std::io::Result<()> {
    use npyz::WriterBuilder;
    let mut npy = npyz::WriteOptions::<f32>::new().default_dtype().shape(shape).writer(w).begin_nd()?;
    npy.extend(values)?;
    npy.finish()
}

/// Write a float64 array of `shape` as NumPy `.npy` (C order).
pub fn write_npy_f64(w: &mut dyn std::io::Write, shape: &[u64], values: &[f64]) -> std::io::Result<()> {
    use npyz::WriterBuilder;
    let mut npy = npyz::WriteOptions::<f64>::new().default_dtype().shape(shape).writer(w).begin_nd()?;
    npy.extend(values.iter().copied())?;
    npy.finish()
}

/// Parse a heatmap from the bytes of a `.npy` file; `source` names it in errors.
pub fn heatmap_from_npy_bytes(bytes: &[u8], source: &Path) -> Result<Heatmap, DatasetError> {
    let bad = |message: String| DatasetError::Format { path: source.into(), message };
    let npy = NpyFile::new(bytes).map_err(|e| bad(format!("not a readable .npy file: {e}")))?;
    let shape = npy.shape().to_vec();
    // A leading or trailing unit axis (e.g. [1, A, R]) is accepted: some exporters keep one.
    let dims: Vec<u64> = shape.iter().copied().filter(|&d| d != 1).collect();
    let (rows, cols) = match (shape.len(), dims.as_slice()) {
        (2, _) => (shape[0] as usize, shape[1] as usize),
        (3 | 4, [a, r]) => (*a as usize, *r as usize),
        _ => return Err(bad(format!("shape {shape:?}; a heatmap is 2-D [angle, range]"))),
    };
    let fortran = npy.order() == Order::Fortran;
    let values: Vec<f32> = match npy.dtype() {
        DType::Plain(t) if t.type_char() == TypeChar::Float && t.size_field() == 4 => {
            npy.into_vec::<f32>().map_err(|e| bad(format!("float32 data: {e}")))?
        }
        DType::Plain(t) if t.type_char() == TypeChar::Float && t.size_field() == 8 => npy
            .into_vec::<f64>()
            .map_err(|e| bad(format!("float64 data: {e}")))?
            .into_iter()
            .map(|v| v as f32)
            .collect(),
        other => return Err(bad(format!("dtype {}; heatmaps are float32 or float64", other.descr()))),
    };
    if values.len() != rows * cols {
        return Err(bad(format!("{} values for shape {shape:?}", values.len())));
    }
    let values = if fortran && rows > 1 && cols > 1 {
        (0..rows).flat_map(|i| (0..cols).map(move |j| (i, j))).map(|(i, j)| values[j * rows + i]).collect()
    } else {
        values
    };
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(bad(format!("cell (angle {}, range {}) is {}", i / cols, i % cols, values[i])));
    }
    Ok(Heatmap { angle_bins: rows, range_bins: cols, values })
}

/// Read a heatmap file.
pub fn read_heatmap(path: &Path) -> Result<Heatmap, DatasetError> {
    let bytes = std::fs::read(path).map_err(|source| DatasetError::Io { path: path.into(), source })?;
    heatmap_from_npy_bytes(&bytes, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `.npy` file written by hand from the format spec (version 1.0).
    fn npy(descr: &str, fortran: bool, shape: &str, data: &[u8]) -> Vec<u8> {
        let mut header = format!(
            "{{'descr': '{descr}', 'fortran_order': {}, 'shape': {shape}, }}",
            if fortran { "True" } else { "False" }
        );
        while (10 + header.len() + 1) % 64 != 0 {
            header.push(' ');
        }
        header.push('\n');
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend_from_slice(&(header.len() as u16).to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        out.extend_from_slice(data);
        out
    }

    fn f32s(v: &[f32]) -> Vec<u8> {
        v.iter().flat_map(|x| x.to_le_bytes()).collect()
    }

    #[test]
    fn reads_c_and_fortran_order_and_float64() {
        let p = Path::new("h.npy");
        let c = heatmap_from_npy_bytes(&npy("<f4", false, "(2, 3)", &f32s(&[1., 2., 3., 4., 5., 6.])), p).unwrap();
        assert_eq!((c.angle_bins, c.range_bins), (2, 3));
        assert_eq!(c.values, vec![1., 2., 3., 4., 5., 6.]);
        // Fortran order stores columns: [[1,2,3],[4,5,6]] is 1,4,2,5,3,6.
        let f = heatmap_from_npy_bytes(&npy("<f4", true, "(2, 3)", &f32s(&[1., 4., 2., 5., 3., 6.])), p).unwrap();
        assert_eq!(f.values, c.values);
        let d: Vec<u8> = [1f64, 2., 3., 4., 5., 6.].iter().flat_map(|x| x.to_le_bytes()).collect();
        assert_eq!(heatmap_from_npy_bytes(&npy("<f8", false, "(1, 2, 3)", &d), p).unwrap().values, c.values);
    }

    #[test]
    fn refuses_bad_files_with_the_reason() {
        let p = Path::new("bad.npy");
        let msg = |b: &[u8]| heatmap_from_npy_bytes(b, p).unwrap_err().to_string();
        assert!(msg(b"garbage").starts_with("bad.npy: not a readable .npy file"));
        assert_eq!(
            msg(&npy("<i4", false, "(2, 3)", &[0; 24])),
            "bad.npy: dtype '<i4'; heatmaps are float32 or float64"
        );
        assert!(msg(&npy("<f4", false, "(2, 3, 4)", &[0; 96])).contains("shape [2, 3, 4]"));
        let truncated = npy("<f4", false, "(2, 3)", &f32s(&[1., 2., 3.]));
        assert!(msg(&truncated).contains("float32 data"), "{}", msg(&truncated));
        let nan = npy("<f4", false, "(2, 3)", &f32s(&[1., 2., 3., 4., f32::NAN, 6.]));
        assert_eq!(msg(&nan), "bad.npy: cell (angle 1, range 1) is NaN");
    }
}
