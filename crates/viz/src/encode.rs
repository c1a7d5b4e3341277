//! RGB buffer to PNG bytes.

use crate::VizError;

/// Encodes a tightly packed 8-bit RGB buffer (`width * height * 3` bytes) as PNG.
pub(crate) fn rgb_to_png(rgb: &[u8], width: u32, height: u32) -> Result<Vec<u8>, VizError> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width, height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let e = |e: png::EncodingError| VizError::Encode(e.to_string());
        let mut writer = enc.write_header().map_err(e)?;
        writer.write_image_data(rgb).map_err(e)?;
        writer.finish().map_err(e)?;
    }
    Ok(out)
}
