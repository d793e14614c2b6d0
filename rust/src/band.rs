//! Two of the texture stage's per-pixel passes, each one sweep in parallel (Python:
//! `facers.texture`): the detail band of a photo, `round(photo − blur + 128)` saturated to
//! bytes (the Burt–Adelson spline's finest band, `facers.texture.blend.photo_bands`), and the
//! texture image from its texels, rounded, saturated and spread into the gutters between the
//! islands (`facers.texture.compose._finish`).
//!
//! The arithmetic is numpy's, operation for operation: the difference and the offset in
//! float32 (two IEEE operations), then rounding half to even and saturation to 0..255, so both
//! give the same bytes; one pass instead of numpy's five over the image.

use rayon::prelude::*;

use crate::error::{CoreError, Result, check_indices, rows_of};
use crate::mem;

/// Values per parallel task.
const CHUNK: usize = 1 << 16;

/// `x` rounded half to even and saturated to `0..=255` (NaN gives 0): numpy's
/// `clip(round(x), 0, 255).astype(uint8)` for every finite `x`. Clamping first changes nothing
/// (a value below 0 rounds to at most 0, one above 255 to at least 255); then adding 2²³
/// rounds to an integer with ties to even (the default rounding mode), held in the low bits.
#[inline(always)]
#[allow(clippy::manual_clamp)] // `max` then `min`, not `clamp`: NaN becomes 0 here
fn round_u8(x: f32) -> u8 {
    const SHIFT: f32 = 8_388_608.0; // 2^23, whose bits are 0x4B00_0000
    let y = x.max(0.0).min(255.0);
    (y + SHIFT).to_bits().wrapping_sub(0x4B00_0000) as u8
}

/// The detail band of `image` less its low-pass `blur` (the same number of float32 values):
/// `round(image − blur + 128)` saturated to bytes. Errors: lengths that differ
/// ([`CoreError::Shape`] naming `blur`).
pub fn detail_band(image: &[f32], blur: &[f32]) -> Result<Vec<u8>> {
    if image.len() != blur.len() {
        return Err(CoreError::shape(
            "blur",
            format!("{} values, like the image", image.len()),
            &[blur.len()],
        ));
    }
    let mut out = mem::zeroed::<u8>("image", "the detail band", image.len())?;
    out.par_chunks_mut(CHUNK)
        .zip(image.par_chunks(CHUNK).zip(blur.par_chunks(CHUNK)))
        .for_each(|(o, (a, b))| {
            for ((o, &a), &b) in o.iter_mut().zip(a).zip(b) {
                let d = a - b;
                *o = round_u8(d + 128.0);
            }
        });
    Ok(out)
}

/// The texture image (`padding.len()` pixels of `channels` bytes) of per-texel `values` (`K`
/// rows of `channels` float32): pixel `i` is texel `padding[i]`'s value rounded half to even
/// and saturated. Errors: `values` not whole rows or `channels` 0, a padding index outside
/// `0..K` ([`CoreError::Value`], [`CoreError::Index`], naming the argument).
pub fn texel_image(values: &[f32], channels: usize, padding: &[i64]) -> Result<Vec<u8>> {
    let c = channels;
    let k = rows_of("values", values, c)?;
    check_indices("padding", padding, k, "texels")?;
    let mut out = mem::zeroed::<u8>("padding", "the texture image", padding.len() * c)?;
    out.par_chunks_mut(CHUNK * c)
        .zip(padding.par_chunks(CHUNK))
        .for_each(|(o, pad)| {
            for (px, &p) in o.chunks_exact_mut(c).zip(pad) {
                let v = &values[p as usize * c..(p as usize + 1) * c];
                for (o, &x) in px.iter_mut().zip(v) {
                    *o = round_u8(x);
                }
            }
        });
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounds_half_to_even_and_saturates() {
        let xs = [
            -3.0f32,
            -0.5,
            -0.4,
            0.5,
            1.5,
            2.5,
            254.5,
            255.4,
            255.5,
            300.0,
            127.49,
            f32::NAN,
        ];
        let want = [0u8, 0, 0, 0, 2, 2, 254, 255, 255, 255, 127, 0];
        let got: Vec<u8> = xs.iter().map(|&x| round_u8(x)).collect();
        assert_eq!(got, want);
    }

    #[test]
    fn the_detail_band_is_the_offset_difference() {
        let a = [10.0f32, 0.0, 255.0, 100.25, 3.5];
        let b = [10.0f32, 200.0, 0.0, 99.75, 4.0];
        assert_eq!(detail_band(&a, &b).unwrap(), vec![128, 0, 255, 128, 128]);
        assert!(detail_band(&a, &b[..4]).is_err());
    }

    #[test]
    fn the_texel_image_spreads_the_rounded_texels() {
        let values = [1.5f32, 2.5, -1.0, 300.0];
        let got = texel_image(&values, 2, &[1, 0, 0, 1]).unwrap();
        assert_eq!(got, vec![0, 255, 2, 2, 2, 2, 0, 255]);
        assert!(texel_image(&values, 2, &[2]).is_err());
        assert!(texel_image(&values, 2, &[-1]).is_err());
        assert!(texel_image(&values, 3, &[0]).is_err());
    }
}
