//! A per-pixel gain on an image: `out = saturate(round(image · gain))`, one gain per pixel for
//! all its channels. The texture's de-lighting divides each photo by its light's shading this
//! way (`facers.texture.delight.delit_photo`: the gain is the reference shading over the
//! photo's).
//!
//! The arithmetic is OpenCV's chain `convertScaleAbs(multiply(float32(image), merge([g, g,
//! g])))` exactly: the product in float32 (one IEEE multiplication), rounded to the nearest
//! integer with ties to even, saturated to 0..255; one pass over the pixels, in parallel by
//! rows, with no float32 copy of the image nor the gain repeated per channel.

use rayon::prelude::*;

use crate::error::{CoreError, Result};
use crate::image::ImageRef;
use crate::mem;

/// Rows per parallel task.
const ROWS: usize = 16;

/// `image` with each pixel's channels multiplied by its `gain` (`height · width` values, row
/// major), rounded half to even and saturated to `u8`: the bytes of an image of `image`'s
/// shape. Errors: `gain` of another length than the image's pixels ([`CoreError::Shape`]), a
/// gain that is not finite ([`CoreError::NonFinite`]) or negative ([`CoreError::Value`]).
pub fn apply_gain(image: &ImageRef<'_>, gain: &[f32]) -> Result<Vec<u8>> {
    let (w, h, c) = (image.width(), image.height(), image.channels());
    if gain.len() != w * h {
        return Err(CoreError::shape(
            "gain",
            format!("({h}, {w}), one gain per pixel of the image"),
            &[gain.len()],
        ));
    }
    // one pass that vectorizes; the error path finds the value
    if !gain
        .iter()
        .fold(true, |ok, &g| ok & (0.0..=f32::MAX).contains(&g))
    {
        crate::error::check_finite_f32("gain", gain)?;
        let i = gain.iter().position(|&g| g < 0.0).unwrap_or(0);
        return Err(CoreError::value(
            "gain",
            format!(
                "must be >= 0, got {} at pixel (row {}, col {})",
                gain[i],
                i / w,
                i % w
            ),
        ));
    }
    let mut out = mem::zeroed::<u8>("image", "the image with its gain", w * h * c)?;
    out.par_chunks_mut(ROWS * w * c)
        .zip(image.data().par_chunks(ROWS * w * c))
        .zip(gain.par_chunks(ROWS * w))
        .for_each(|((dst, src), g)| scale_rows(dst, src, g, c));
    Ok(out)
}

/// One band of rows: `dst = saturate(round_ties_even(src · g))` per channel. Each run of
/// pixels' gains is first spread over its channels, so that the products run over flat slices
/// of equal length (both loops vectorize).
#[inline]
fn scale_rows(dst: &mut [u8], src: &[u8], gain: &[f32], channels: usize) {
    match channels {
        1 => scale_runs::<1>(dst, src, gain),
        2 => scale_runs::<2>(dst, src, gain),
        3 => scale_runs::<3>(dst, src, gain),
        _ => scale_runs::<4>(dst, src, gain), // at most MAX_CHANNELS = 4
    }
}

#[inline(always)]
fn scale_runs<const C: usize>(dst: &mut [u8], src: &[u8], gain: &[f32]) {
    let mut spread = [0f32; RUN * 4];
    for ((d, s), g) in dst
        .chunks_mut(RUN * C)
        .zip(src.chunks(RUN * C))
        .zip(gain.chunks(RUN))
    {
        for (to, &gj) in spread.chunks_exact_mut(C).zip(g) {
            to.fill(gj);
        }
        let n = d.len();
        let (s, sp) = (&s[..n], &spread[..n]);
        for i in 0..n {
            d[i] = to_u8(f32::from(s[i]) * sp[i]);
        }
    }
}

/// Pixels per run of [`scale_rows`] (their gains spread over the channels in a scratch buffer).
const RUN: usize = 512;

/// Rounded half to even and saturated (`x` is finite and >= 0). Adding 2²³ to a float32 in
/// [0, 2²³) rounds it to an integer with ties to even (the default rounding mode), which the
/// low bits of the sum then hold: integer operations that vectorize, where
/// `f32::round_ties_even` is a libm call on baseline x86-64 and `as u8` a scalar clamp.
#[inline(always)]
fn to_u8(x: f32) -> u8 {
    const SHIFT: f32 = 8_388_608.0; // 2^23, whose bits are 0x4B00_0000
    let y = if x < 256.0 { x } else { 256.0 };
    let k = (y + SHIFT).to_bits().wrapping_sub(0x4B00_0000); // 0..=256
    if k > 255 { 255 } else { k as u8 }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn img(data: &[u8], h: usize, w: usize, c: usize) -> ImageRef<'_> {
        ImageRef::new("image", data, h, w, c).unwrap()
    }

    #[test]
    fn rounds_half_to_even_and_saturates() {
        // 1·2.5 = 2.5 -> 2, 3·0.5 = 1.5 -> 2, 5·0.5 = 2.5 -> 2, 200·2 -> 255, 7·0 -> 0
        let data = [1u8, 3, 5, 200, 7, 255];
        let gains = [2.5f32, 0.5];
        let data2 = [1u8, 1, 1, 3, 5, 200];
        let out = apply_gain(&img(&data2, 1, 2, 3), &gains).unwrap();
        assert_eq!(out, vec![2, 2, 2, 2, 2, 100]);
        let out = apply_gain(&img(&data, 2, 1, 3), &[0.5, 2.0]).unwrap();
        assert_eq!(out, vec![0, 2, 2, 255, 14, 255]);
    }

    #[test]
    fn every_channel_count_gives_the_same_products() {
        let data: Vec<u8> = (0..=255u8).cycle().take(4 * 37 * 5).collect();
        let gains: Vec<f32> = (0..37 * 5).map(|i| i as f32 * 0.0137).collect();
        let four = apply_gain(&img(&data, 37, 5, 4), &gains).unwrap();
        for (i, &o) in four.iter().enumerate() {
            let want = (f32::from(data[i]) * gains[i / 4]).round_ties_even().min(255.0) as u8;
            assert_eq!(o, want, "at {i}");
        }
        let one = apply_gain(&img(&data[..37 * 5], 37, 5, 1), &gains).unwrap();
        for (i, &o) in one.iter().enumerate() {
            assert_eq!(
                o,
                (f32::from(data[i]) * gains[i]).round_ties_even().min(255.0) as u8
            );
        }
    }

    #[test]
    fn bad_gains_are_errors() {
        let data = [10u8; 12];
        let image = img(&data, 2, 2, 3);
        assert!(matches!(
            apply_gain(&image, &[1.0; 3]),
            Err(CoreError::Shape { .. })
        ));
        let err = apply_gain(&image, &[1.0, f32::NAN, 1.0, 1.0]).unwrap_err();
        assert!(matches!(err, CoreError::NonFinite { position: 1, .. }), "{err}");
        let err = apply_gain(&image, &[1.0, 1.0, -0.5, 1.0]).unwrap_err();
        assert!(err.to_string().contains("row 1, col 0"), "{err}");
    }
}
