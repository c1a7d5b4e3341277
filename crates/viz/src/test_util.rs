//! Helpers shared by the unit tests.

/// Decodes 8-bit RGB PNG bytes into `(width, height, rgb)`, panicking (a test
/// failure) on anything else.
#[allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is the failure report
pub(crate) fn decode_png(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder.read_info().expect("PNG header");
    let mut buf = vec![0; reader.output_buffer_size().expect("buffer size")];
    let info = reader.next_frame(&mut buf).expect("PNG frame");
    assert_eq!(info.color_type, png::ColorType::Rgb);
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

/// RGB of pixel `(x, y)` in a `width`-wide RGB buffer.
pub(crate) fn pixel(rgb: &[u8], width: u32, x: i32, y: i32) -> (u8, u8, u8) {
    assert!(x >= 0 && y >= 0 && (x as u32) < width, "pixel ({x}, {y}) outside the image");
    let i = (y as usize * width as usize + x as usize) * 3;
    (rgb[i], rgb[i + 1], rgb[i + 2])
}

/// How many pixels inside the rectangle `x0..=x1, y0..=y1` have exactly `colour`.
pub(crate) fn count_colour(
    rgb: &[u8],
    width: u32,
    (x0, y0): (i32, i32),
    (x1, y1): (i32, i32),
    colour: (u8, u8, u8),
) -> usize {
    (y0..=y1).flat_map(|y| (x0..=x1).map(move |x| (x, y))).filter(|&(x, y)| pixel(rgb, width, x, y) == colour).count()
}
