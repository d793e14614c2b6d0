//! Borrowed images and bilinear sampling.
//!
//! Images are row-major with interleaved channels, `u8` per channel (the numpy layout
//! `(H, W, C)`, C-contiguous). Continuous pixel coordinates follow OpenCV: the centre of pixel
//! `(col, row)` is at `(col, row)`, so the image spans `[-0.5, W - 0.5] × [-0.5, H - 0.5]`.
//! Texture coordinates `(u, v) ∈ [0, 1]²` (origin top-left, v down, as glTF) map to pixel
//! coordinates by [`uv_to_pixel`].

use crate::error::{CoreError, Result, SizeReason};

/// The most channels an image may have.
pub const MAX_CHANNELS: usize = 4;

/// Largest side, in pixels, of an image the kernels make (a render, a warp's output, a morphed
/// texture): 16384, so an output is at most 2^28 pixels (768 MiB of RGB, 1 GiB of RGBA).
/// Larger requests are refused with a [`CoreError::Size`] before anything is allocated.
pub const MAX_OUTPUT_SIDE: usize = 1 << 14;

/// Largest side, in pixels, of an image the kernels read: 2^24, the largest side whose every
/// pixel coordinate float32 holds exactly (the samplers clamp coordinates in float32; beyond it
/// a clamped coordinate could round past the last pixel).
pub const MAX_INPUT_SIDE: usize = 1 << 24;

/// Checks the size of an output image of `bytes_per_pixel` bytes a pixel (over all its buffers)
/// against [`MAX_OUTPUT_SIDE`]; `what` names it in the error ("the rendered image").
pub fn check_output_size(
    arg: &'static str,
    what: &str,
    width: usize,
    height: usize,
    bytes_per_pixel: usize,
) -> Result<()> {
    if width > MAX_OUTPUT_SIDE || height > MAX_OUTPUT_SIDE {
        let pixels = (width as u128).saturating_mul(height as u128);
        return Err(CoreError::size(
            arg,
            format!("{what} of {width} x {height} pixels"),
            pixels.saturating_mul(bytes_per_pixel as u128),
            1,
            SizeReason::Limit(format!("more than the limit of {MAX_OUTPUT_SIDE} pixels a side")),
        ));
    }
    Ok(())
}

/// A borrowed `(height, width, channels)` image of `u8`.
#[derive(Debug, Clone, Copy)]
pub struct ImageRef<'a> {
    data: &'a [u8],
    width: usize,
    height: usize,
    channels: usize,
}

impl<'a> ImageRef<'a> {
    /// Wraps `data` as an image, checking that the sizes agree and are non-zero.
    pub fn new(
        arg: &'static str,
        data: &'a [u8],
        height: usize,
        width: usize,
        channels: usize,
    ) -> Result<Self> {
        if height == 0 || width == 0 {
            return Err(CoreError::value(
                arg,
                format!("image is empty ({height} x {width} pixels)"),
            ));
        }
        if height > MAX_INPUT_SIDE || width > MAX_INPUT_SIDE {
            return Err(CoreError::value(
                arg,
                format!(
                    "image of {height} x {width} pixels: images may be at most {MAX_INPUT_SIDE} pixels a side"
                ),
            ));
        }
        if channels == 0 || channels > MAX_CHANNELS {
            return Err(CoreError::value(
                arg,
                format!("expected 1 to {MAX_CHANNELS} channels, got {channels}"),
            ));
        }
        let expected = height.checked_mul(width).and_then(|n| n.checked_mul(channels));
        if expected != Some(data.len()) {
            return Err(CoreError::value(
                arg,
                format!(
                    "buffer of {} bytes does not hold {height} x {width} x {channels}",
                    data.len()
                ),
            ));
        }
        Ok(ImageRef {
            data,
            width,
            height,
            channels,
        })
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Channels per pixel.
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// The raw bytes.
    pub fn data(&self) -> &'a [u8] {
        self.data
    }

    /// Bilinear sample at continuous pixel coordinates `(x, y)` (pixel centres at integers),
    /// clamping to the border. Writes `channels()` values (0..=255, unrounded) into `out`.
    #[inline]
    pub fn sample_bilinear(&self, x: f32, y: f32, out: &mut [f32; MAX_CHANNELS]) {
        let max_x = (self.width - 1) as f32;
        let max_y = (self.height - 1) as f32;
        let x = x.clamp(0.0, max_x);
        let y = y.clamp(0.0, max_y);
        let x0 = x.floor();
        let y0 = y.floor();
        let fx = x - x0;
        let fy = y - y0;
        let x0 = x0 as usize;
        let y0 = y0 as usize;
        let x1 = (x0 + 1).min(self.width - 1);
        let y1 = (y0 + 1).min(self.height - 1);
        let c = self.channels;
        let row0 = y0 * self.width;
        let row1 = y1 * self.width;
        let p00 = (row0 + x0) * c;
        let p01 = (row0 + x1) * c;
        let p10 = (row1 + x0) * c;
        let p11 = (row1 + x1) * c;
        let w00 = (1.0 - fx) * (1.0 - fy);
        let w01 = fx * (1.0 - fy);
        let w10 = (1.0 - fx) * fy;
        let w11 = fx * fy;
        for (k, o) in out.iter_mut().enumerate().take(c) {
            *o = w00 * f32::from(self.data[p00 + k])
                + w01 * f32::from(self.data[p01 + k])
                + w10 * f32::from(self.data[p10 + k])
                + w11 * f32::from(self.data[p11 + k]);
        }
    }
}

/// Maps texture coordinates `(u, v) ∈ [0, 1]²` to continuous pixel coordinates of a
/// `width × height` image: `x = u·W − ½`, `y = v·H − ½` (u = 0 is the left edge of the image,
/// not the centre of its first column).
#[inline]
pub fn uv_to_pixel(u: f32, v: f32, width: usize, height: usize) -> (f32, f32) {
    (u * width as f32 - 0.5, v * height as f32 - 0.5)
}

/// Rounds a sample in 0..=255 to the nearest `u8`.
#[inline]
pub fn to_u8(v: f32) -> u8 {
    (v + 0.5).clamp(0.0, 255.0) as u8
}

// ---- Addition (wt/raster): a const-generic sampler for the morph and warp inner loops. ----
// Same arithmetic and clamping as `sample_bilinear`, with the channel count known at compile
// time so the per-channel loop unrolls; existing behaviour is unchanged.
impl ImageRef<'_> {
    /// Bilinear sample at continuous pixel coordinates `(x, y)`, like
    /// [`ImageRef::sample_bilinear`], for an image of exactly `C` channels (the caller checks
    /// `channels() == C`). Returns the `C` unrounded values in 0..=255.
    #[inline(always)]
    pub fn sample_bilinear_n<const C: usize>(&self, x: f32, y: f32) -> [f32; C] {
        let max_x = (self.width - 1) as f32;
        let max_y = (self.height - 1) as f32;
        let x = x.clamp(0.0, max_x);
        let y = y.clamp(0.0, max_y);
        // After clamping to ≥ 0, truncation is `floor` (and avoids a libm call on baseline
        // x86-64, which has no rounding instruction).
        let x0 = x as usize;
        let y0 = y as usize;
        let fx = x - x0 as f32;
        let fy = y - y0 as f32;
        let x1 = (x0 + 1).min(self.width - 1);
        let y1 = (y0 + 1).min(self.height - 1);
        let row0 = y0 * self.width;
        let row1 = y1 * self.width;
        let p00 = (row0 + x0) * C;
        let p01 = (row0 + x1) * C;
        let p10 = (row1 + x0) * C;
        let p11 = (row1 + x1) * C;
        let w00 = (1.0 - fx) * (1.0 - fy);
        let w01 = fx * (1.0 - fy);
        let w10 = (1.0 - fx) * fy;
        let w11 = fx * fy;
        let d = self.data;
        let mut out = [0.0f32; C];
        for (k, o) in out.iter_mut().enumerate() {
            *o = w00 * f32::from(d[p00 + k])
                + w01 * f32::from(d[p01 + k])
                + w10 * f32::from(d[p10 + k])
                + w11 * f32::from(d[p11 + k]);
        }
        out
    }

    /// Bilinear sample of a 3- or 4-channel image (`C` = 3 or 4) as four lanes, for the
    /// vectorizing inner loops: same values as [`ImageRef::sample_bilinear_n`] in the first `C`
    /// lanes (lane 3 is junk for `C` = 3). Each texel is read as 4 bytes at once, which the
    /// compiler turns into one widening load; the last texel of a 3-channel image, whose fourth
    /// byte lies past the buffer, is read byte by byte.
    #[inline(always)]
    pub fn sample_bilinear4<const C: usize>(&self, x: f32, y: f32) -> [f32; 4] {
        let max_x = (self.width - 1) as f32;
        let max_y = (self.height - 1) as f32;
        let x = x.clamp(0.0, max_x);
        let y = y.clamp(0.0, max_y);
        let x0 = x as usize;
        let y0 = y as usize;
        let fx = x - x0 as f32;
        let fy = y - y0 as f32;
        let dx = usize::from(x0 + 1 < self.width) * C;
        let dy = usize::from(y0 + 1 < self.height) * self.width * C;
        let p00 = (y0 * self.width + x0) * C;
        let d = self.data;
        let texel = |p: usize| -> [f32; 4] {
            let b: [u8; 4] = match d.get(p..p + 4) {
                Some(four) => {
                    let mut b = [0u8; 4];
                    b.copy_from_slice(four);
                    b
                }
                None => {
                    let mut b = [0u8; 4];
                    for (k, v) in b.iter_mut().enumerate().take(C) {
                        *v = d.get(p + k).copied().unwrap_or(0);
                    }
                    b
                }
            };
            b.map(f32::from)
        };
        let (t00, t01, t10, t11) = (texel(p00), texel(p00 + dx), texel(p00 + dy), texel(p00 + dy + dx));
        let w00 = (1.0 - fx) * (1.0 - fy);
        let w01 = fx * (1.0 - fy);
        let w10 = (1.0 - fx) * fy;
        let w11 = fx * fy;
        let mut out = [0.0f32; 4];
        for k in 0..4 {
            out[k] = w00 * t00[k] + w01 * t01[k] + w10 * t10[k] + w11 * t11[k];
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_sizes() {
        let data = [0u8; 12];
        assert!(ImageRef::new("img", &data, 2, 2, 3).is_ok());
        assert!(ImageRef::new("img", &data, 2, 3, 3).is_err());
        assert!(ImageRef::new("img", &data, 0, 2, 3).is_err());
        assert!(ImageRef::new("img", &data, 2, 2, 0).is_err());
        assert!(ImageRef::new("img", &data, 1, 1, 12).is_err());
        // The widest image: clamping to its last pixel in float32 stays on it.
        let wide = vec![7u8; MAX_INPUT_SIDE];
        let img = ImageRef::new("img", &wide, 1, MAX_INPUT_SIDE, 1).unwrap();
        let mut out = [0.0; MAX_CHANNELS];
        img.sample_bilinear(f32::MAX, 0.0, &mut out);
        assert_eq!(out[0], 7.0);
        assert_eq!(img.sample_bilinear_n::<1>(1e30, 0.0)[0], 7.0);
        let wider = vec![7u8; MAX_INPUT_SIDE + 4];
        let err = ImageRef::new("texture", &wider, 1, MAX_INPUT_SIDE + 4, 1).unwrap_err();
        assert!(
            err.to_string()
                .starts_with("texture: image of 1 x 16777220 pixels"),
            "{err}"
        );
        assert!(check_output_size("size", "the image", MAX_OUTPUT_SIDE, 1, 7).is_ok());
        let err = check_output_size("out_size", "the output", 40000, 40000, 4).unwrap_err();
        assert_eq!(
            err.to_string(),
            "out_size: the output of 40000 x 40000 pixels would need 6400000000 bytes (6.0 GiB, \
             6400000000 elements): more than the limit of 16384 pixels a side"
        );
    }

    #[test]
    fn bilinear_hits_pixel_centres_and_midpoints() {
        let data = [0u8, 100, 200, 50];
        let img = ImageRef::new("img", &data, 2, 2, 1).unwrap();
        let mut out = [0.0; MAX_CHANNELS];
        img.sample_bilinear(1.0, 0.0, &mut out);
        assert_eq!(out[0], 100.0);
        img.sample_bilinear(0.5, 0.5, &mut out);
        assert!((out[0] - 87.5).abs() < 1e-4);
        img.sample_bilinear(-3.0, 7.0, &mut out);
        assert_eq!(out[0], 200.0);
    }

    #[test]
    fn uv_maps_to_pixel_centres() {
        assert_eq!(uv_to_pixel(0.5 / 4.0, 1.5 / 2.0, 4, 2), (0.0, 1.0));
    }

    #[test]
    fn const_generic_sampler_matches_the_general_one() {
        let data: Vec<u8> = (0..5 * 4 * 3).map(|i| (i * 37 % 256) as u8).collect();
        let img = ImageRef::new("img", &data, 4, 5, 3).unwrap();
        let mut out = [0.0; MAX_CHANNELS];
        for &(x, y) in &[(0.3, 0.7), (3.9, 2.2), (-1.0, 5.0), (4.0, 3.0), (2.5, 0.0)] {
            img.sample_bilinear(x, y, &mut out);
            assert_eq!(img.sample_bilinear_n::<3>(x, y), [out[0], out[1], out[2]]);
            let four = img.sample_bilinear4::<3>(x, y);
            assert_eq!([four[0], four[1], four[2]], [out[0], out[1], out[2]]);
        }
    }
}
