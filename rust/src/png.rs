//! PNG encoding of `u8` images (grey, grey + alpha, RGB, RGBA) with the `png` crate: the
//! photos, texture and overlays a fit writes.
//!
//! Rows are filtered adaptively (libpng's heuristic: per row the filter whose bytes sum the
//! least as signed values) and compressed with `fdeflate`'s fast DEFLATE, made for PNG's
//! filtered rows. Measured 2026-12-24 on a fit's 1350² photos, overlay and 1291 × 1509 texture
//! (`benches/bench_png.py`) against OpenCV's `imencode` at zlib level 1 with the "up" filter
//! (what facers wrote before): 3.6–4.7× less CPU, files 2 % smaller (the texture) to 21 %
//! larger (a profile photo). Any decoder reads them back to the same pixels.

use crate::error::{CoreError, Result};
use crate::image::ImageRef;

/// The PNG file of `image` (8 bits a channel; 1–4 channels: grey, grey + alpha, RGB, RGBA).
/// Errors: an image wider or taller than PNG's 2³¹ − 1 pixels ([`CoreError::Value`]).
pub fn encode_png(image: &ImageRef<'_>) -> Result<Vec<u8>> {
    let (w, h, c) = (image.width(), image.height(), image.channels());
    let too_large = || CoreError::value("image", format!("{w} x {h} pixels is too large for a PNG"));
    let w32 = u32::try_from(w)
        .ok()
        .filter(|&v| v < 1 << 31)
        .ok_or_else(too_large)?;
    let h32 = u32::try_from(h)
        .ok()
        .filter(|&v| v < 1 << 31)
        .ok_or_else(too_large)?;
    let color = match c {
        1 => png::ColorType::Grayscale,
        2 => png::ColorType::GrayscaleAlpha,
        3 => png::ColorType::Rgb,
        _ => png::ColorType::Rgba, // at most MAX_CHANNELS = 4
    };
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, w32, h32);
    enc.set_color(color);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_deflate_compression(png::DeflateCompression::FdeflateUltraFast);
    enc.set_filter(png::Filter::Adaptive);
    let failed = |e: png::EncodingError| CoreError::Internal {
        context: "encode_png",
        message: e.to_string(),
    };
    let mut writer = enc.write_header().map_err(failed)?;
    writer.write_image_data(image.data()).map_err(failed)?;
    writer.finish().map_err(failed)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decodes_to_the_same_pixels_for_every_channel_count() {
        for c in 1..=4 {
            let (w, h) = (37, 23);
            let data: Vec<u8> = (0..w * h * c).map(|i| ((i * 7919) % 251) as u8).collect();
            let image = ImageRef::new("image", &data, h, w, c).unwrap();
            let bytes = encode_png(&image).unwrap();
            let mut reader = png::Decoder::new(std::io::Cursor::new(bytes))
                .read_info()
                .unwrap();
            let mut buf = vec![0; reader.output_buffer_size().unwrap()];
            let info = reader.next_frame(&mut buf).unwrap();
            assert_eq!((info.width as usize, info.height as usize), (w, h));
            assert_eq!(&buf[..info.buffer_size()], &data[..], "{c} channels");
        }
    }
}
