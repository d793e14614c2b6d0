//! Piecewise-affine image warps, and the banded triangle driver they share with [`crate::morph`].
//!
//! A warp maps each destination triangle affinely onto its source triangle: every destination
//! pixel inside a triangle of `dst` is sampled (bilinearly) from the source image at the point
//! with the same barycentric coordinates in the corresponding triangle of `src`. Coordinates are
//! pixel coordinates `(col, row)` with pixel centres at integers (OpenCV / scikit-image), see
//! [`crate::image`]. Coverage follows the top-left rule of [`crate::raster`], so a pixel on an
//! edge shared by two triangles is written exactly once.
//!
//! **Parallelism.** The output is cut into bands of [`BAND_ROWS`] rows (a warp; a morph's are
//! [`crate::morph::MORPH_BAND_ROWS`]); each triangle is binned
//! into the bands its rows overlap, and rayon processes the bands independently. A band writes
//! only its own rows, so there are no write conflicts and the result does not depend on the
//! number of threads. Where triangles overlap (a folded mesh), the one listed last wins, in every
//! band alike.

use rayon::prelude::*;

use crate::error::{CoreError, Result, check_finite_f32, check_indices};
use crate::image::{ImageRef, MAX_CHANNELS, check_output_size, to_u8};
use crate::mem;
use crate::raster::{Clip, Snapped, Span, Triangle, clip_to_range};

/// Rows per parallel band of a warp.
pub const BAND_ROWS: usize = 16;

/// An image produced by a warp or morph, with its coverage mask.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rendered {
    /// `(height, width, channels)` pixels, row-major, interleaved.
    pub data: Vec<u8>,
    /// `(height, width)`: 1 where a pixel was covered by a triangle, 0 where it was filled.
    pub mask: Vec<u8>,
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Channels per pixel.
    pub channels: usize,
}

/// A destination triangle ready to raster, with the caller's per-triangle payload.
pub(crate) struct Prepared<P> {
    pub tri: Triangle,
    pub payload: P,
}

/// Rasterizes `tris` into a `width × height × channels` image, band by band in parallel.
///
/// `shade(span, payload, row, scratch)` writes the covered pixels of one span: `row` holds
/// exactly the span's `x_end − x_start` pixels (`channels` bytes each); `scratch` is a per-band
/// work area the shader may resize. Every run of pixels left uncovered in a row is then
/// written by `fill(x_start, y, run, scratch)` (`run` holds the run's pixels, from
/// `x_start`). `band_rows` (≥ 1) is the height of a parallel band.
///
/// The output is at most [`crate::image::MAX_OUTPUT_SIDE`] pixels a side (callers check, naming their
/// argument); its buffers and the bins are allocated fallibly, a failure naming `arg`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn raster_bands<P, S, F>(
    arg: &'static str,
    width: usize,
    height: usize,
    channels: usize,
    band_rows: usize,
    tris: &[Prepared<P>],
    shade: S,
    fill: F,
) -> Result<Rendered>
where
    P: Sync,
    S: Fn(&Span, &P, &mut [u8], &mut Scratch) + Sync,
    F: Fn(usize, usize, &mut [u8], &mut Scratch) + Sync,
{
    let n_bands = height.div_ceil(band_rows);
    // Bin every triangle into the bands its rows overlap (in triangle order, which fixes the
    // winner where a folded mesh overlaps itself).
    let mut bins: Vec<Vec<u32>> = mem::filled(arg, "the triangle bins", n_bands, Vec::new())?;
    for (i, p) in tris.iter().enumerate() {
        if let Some((first, last)) = p.tri.row_range() {
            if first >= height {
                continue;
            }
            let last = last.min(height - 1);
            for bin in &mut bins[first / band_rows..=last / band_rows] {
                mem::push(bin, arg, "the triangle bins", i as u32)?;
            }
        }
    }
    let row_bytes = width * channels;
    // The buffers are zeroed band by band inside the parallel loop (cache-hot, just before
    // the band is shaded) rather than by one serial memset of channels + 1 bytes a pixel.
    // At most MAX_OUTPUT_SIDE² pixels of 4 channels: no overflow.
    let (data_len, mask_len) = (height * row_bytes, height * width);
    let mut data: Vec<u8> = mem::with_capacity(arg, "the output image", data_len)?;
    let mut mask: Vec<u8> = mem::with_capacity(arg, "the output's coverage mask", mask_len)?;
    data.spare_capacity_mut()[..data_len]
        .par_chunks_mut(band_rows * row_bytes)
        .zip(mask.spare_capacity_mut()[..mask_len].par_chunks_mut(band_rows * width))
        .zip(bins.par_iter())
        .enumerate()
        .for_each(|(band, ((out, cover), bin))| {
            let (out, cover) = (zeroed(out), zeroed(cover));
            let y0 = band * band_rows;
            let y1 = (y0 + band_rows).min(height);
            let clip = Clip::rows(width, y0, y1);
            let mut scratch = Scratch::default();
            for &i in bin {
                let p = &tris[i as usize];
                p.tri.for_each_span(&clip, |span| {
                    let r = span.y - y0;
                    let row = &mut out
                        [r * row_bytes + span.x_start * channels..r * row_bytes + span.x_end * channels];
                    shade(&span, &p.payload, row, &mut scratch);
                    cover[r * width + span.x_start..r * width + span.x_end].fill(1);
                });
            }
            for (r, cover_row) in cover.chunks_exact(width).enumerate() {
                // Most rows are fully covered; this test vectorizes, the loop below does not.
                if !cover_row.contains(&0) {
                    continue;
                }
                // The uncovered runs, each filled at once (a span, not pixel by pixel).
                let mut x = 0;
                while let Some(off) = cover_row[x..].iter().position(|&c| c == 0) {
                    let start = x + off;
                    let end = cover_row[start..]
                        .iter()
                        .position(|&c| c != 0)
                        .map_or(width, |len| start + len);
                    let at = r * row_bytes;
                    let run = &mut out[at + start * channels..at + end * channels];
                    fill(start, y0 + r, run, &mut scratch);
                    x = end;
                }
            }
        });
    #[allow(unsafe_code)]
    // SAFETY: the bands partition `[0, data_len)` and `[0, mask_len)` (the chunks cover the
    // whole slices), and `zeroed` initialized every byte of each band; `for_each` returns only
    // after every band ran (a panic in one propagates before this line).
    unsafe {
        data.set_len(data_len);
        mask.set_len(mask_len);
    }
    Ok(Rendered {
        data,
        mask,
        width,
        height,
        channels,
    })
}

/// Writes zeros over `buf` and returns it as initialized bytes.
fn zeroed(buf: &mut [std::mem::MaybeUninit<u8>]) -> &mut [u8] {
    for b in buf.iter_mut() {
        b.write(0);
    }
    #[allow(unsafe_code)]
    // SAFETY: every byte was just initialized, and `MaybeUninit<u8>` has the layout of `u8`.
    unsafe {
        &mut *(std::ptr::from_mut(buf) as *mut [u8])
    }
}

/// Per-band work buffers of the span shaders: one row of four-lane samples per source image.
#[derive(Default)]
pub(crate) struct Scratch {
    pub a: Vec<[f32; 4]>,
    pub b: Vec<[f32; 4]>,
}

/// Fixed point of the fast span paths: 32 fractional bits in `i64`, so stepping along a span
/// of any realistic length accumulates no visible error.
const FRAC: u32 = 32;

/// Whether the `n` points `start + k·step` all lie where bilinear sampling of a `C`-channel
/// image (`C` ≥ 3) needs no clamping and every texel can be read as 4 bytes. The points are
/// collinear, so the two end points decide. `x < W − 2` keeps the 4-byte read of the
/// bottom-right texel inside the buffer for `C` = 3.
#[inline(always)]
pub(crate) fn span_is_interior<const C: usize>(
    img: &ImageRef<'_>,
    start: [f32; 2],
    step: [f32; 2],
    n: usize,
) -> bool {
    let (w, h) = (img.width(), img.height());
    let last = n.saturating_sub(1) as f32;
    let end = [start[0] + last * step[0], start[1] + last * step[1]];
    C >= 3
        && w >= 3
        && h >= 2
        && w < (1 << 24)
        && h < (1 << 24)
        && start[0].min(end[0]) >= 0.0
        && start[1].min(end[1]) >= 0.0
        // The margin absorbs the difference between this f32 end point and the fixed-point
        // stepping, so an interior point never reaches the last column or row.
        && start[0].max(end[0]) < (w - 2) as f32 - MARGIN
        && start[1].max(end[1]) < (h - 1) as f32 - MARGIN
}

/// Safety margin of [`span_is_interior`], in pixels.
const MARGIN: f32 = 1.0 / 64.0;

/// Points `start + k·step` in fixed point ([`FRAC`] fractional bits): exact integer steps.
#[derive(Clone, Copy)]
pub(crate) struct Stepper {
    x0: i64,
    y0: i64,
    dx: i64,
    dy: i64,
}

impl Stepper {
    #[inline(always)]
    pub(crate) fn new(start: [f32; 2], step: [f32; 2]) -> Self {
        let one = (1i64 << FRAC) as f64;
        // Truncation (not `round`, a libm call on baseline x86-64): off by < 2⁻³² pixel.
        let fix = |v: f32| (f64::from(v) * one) as i64;
        Stepper {
            x0: fix(start[0]),
            y0: fix(start[1]),
            dx: fix(step[0]),
            dy: fix(step[1]),
        }
    }

    /// Point `k`, clamped at 0 against the last rounding (the caller checked the span with
    /// [`span_is_interior`]).
    #[inline(always)]
    pub(crate) fn at(&self, k: usize) -> (i64, i64) {
        (
            (self.x0 + k as i64 * self.dx).max(0),
            (self.y0 + k as i64 * self.dy).max(0),
        )
    }
}

/// Adds `scale ×` the bilinear sample at fixed-point `(x, y)` of an interior point (see
/// [`span_is_interior`]) to the four lanes of `acc`. Texels are read 4 bytes at a time (lane 3 is
/// junk for `C` = 3); a read past the buffer, impossible for interior points, would give zeros.
#[inline(always)]
pub(crate) fn accumulate_interior<const C: usize>(
    img: &ImageRef<'_>,
    x: i64,
    y: i64,
    scale: f32,
    acc: &mut [f32; 4],
) {
    let mask = (1i64 << FRAC) - 1;
    let to_unit = 1.0 / (1i64 << FRAC) as f32;
    let d = img.data();
    let w = img.width();
    let (xi, yi) = ((x >> FRAC) as usize, (y >> FRAC) as usize);
    let fx = (x & mask) as f32 * to_unit;
    let fy = (y & mask) as f32 * to_unit;
    let p00 = (yi * w + xi) * C;
    let texel = |p: usize| -> [f32; 4] {
        let mut b = [0u8; 4];
        if let Some(four) = d.get(p..p + 4) {
            b.copy_from_slice(four);
        }
        b.map(f32::from)
    };
    let row = w * C;
    let (t00, t01, t10, t11) = (texel(p00), texel(p00 + C), texel(p00 + row), texel(p00 + row + C));
    let (w00, w01) = ((1.0 - fx) * (1.0 - fy), fx * (1.0 - fy));
    let (w10, w11) = ((1.0 - fx) * fy, fx * fy);
    let (w00, w01, w10, w11) = (w00 * scale, w01 * scale, w10 * scale, w11 * scale);
    for c in 0..4 {
        acc[c] += w00 * t00[c] + w01 * t01[c] + w10 * t10[c] + w11 * t11[c];
    }
}

/// Samples `out.len()` points `start + k·step` (`k = 0, 1, ...`) of `img` bilinearly, as four
/// lanes per point (the first `C` meaningful). Same values as the clamped per-pixel sampler up
/// to float rounding. Interior spans (see [`span_is_interior`]) step in fixed point with no
/// clamps or float-to-int conversions; others go point by point through the clamped sampler.
#[inline(always)]
pub(crate) fn sample_span<const C: usize>(
    img: &ImageRef<'_>,
    start: [f32; 2],
    step: [f32; 2],
    out: &mut [[f32; 4]],
) {
    if !span_is_interior::<C>(img, start, step, out.len()) {
        for (k, o) in out.iter_mut().enumerate() {
            let kf = k as f32;
            *o = sample4::<C>(img, start[0] + kf * step[0], start[1] + kf * step[1]);
        }
        return;
    }
    let st = Stepper::new(start, step);
    for (k, o) in out.iter_mut().enumerate() {
        let (x, y) = st.at(k);
        *o = [0.0; 4];
        accumulate_interior::<C>(img, x, y, 1.0, o);
    }
}

/// SSE2 kernels of the fused interior paths (x86-64 only; SSE2 is part of its baseline).
///
/// Horizontal interpolation in 16-bit fixed point (`pmaddwd` of interleaved texel pairs with
/// 11-bit weights: at most 255/4096 off), vertical interpolation and eq. 9's blend in `f32`.
#[cfg(target_arch = "x86_64")]
pub(crate) mod sse2 {
    use std::arch::x86_64::*;

    use super::{FRAC, Stepper};
    use crate::image::ImageRef;

    const XBITS: u32 = 11;

    /// Texels `p` and `p + C` as interleaved 16-bit pairs `[a0, b0, a1, b1, a2, b2, a3, b3]`
    /// (lane 3 junk or zero for `C` = 3). Reads 8 bytes; interior points never reach past the
    /// buffer (a read that would gives zeros).
    #[inline]
    #[target_feature(enable = "sse2")]
    fn pair<const C: usize>(d: &[u8], p: usize) -> __m128i {
        let mut b = [0u8; 8];
        if let Some(eight) = d.get(p..p + 8) {
            b.copy_from_slice(eight);
        }
        let mut v = u64::from_le_bytes(b);
        if C == 3 {
            v = (v & 0xFF_FFFF) | (((v >> 24) & 0xFF_FFFF) << 32);
        }
        let zero = _mm_setzero_si128();
        let x16 = _mm_unpacklo_epi8(_mm_cvtsi64_si128(v as i64), zero);
        _mm_unpacklo_epi16(x16, _mm_srli_si128::<8>(x16))
    }

    /// `acc + scale × bilinear(img, x, y)` for an interior fixed-point point.
    #[inline]
    #[target_feature(enable = "sse2")]
    fn accumulate<const C: usize>(img: &ImageRef<'_>, x: i64, y: i64, scale: f32, acc: __m128) -> __m128 {
        let mask = (1i64 << FRAC) - 1;
        let w = img.width();
        let (xi, yi) = ((x >> FRAC) as usize, (y >> FRAC) as usize);
        // Rounded to 11 bits (0..=2048): at most 2⁻¹² of a pixel off, 255/4096 of a level.
        let fx = (((x & mask) + (1 << (FRAC - XBITS - 1))) >> (FRAC - XBITS)) as i32;
        let fy = (y & mask) as f32 * (1.0 / (1i64 << FRAC) as f32);
        let p00 = (yi * w + xi) * C;
        let wx = _mm_set1_epi32((fx << 16) | ((1 << XBITS) - fx));
        let d = img.data();
        let h0 = _mm_cvtepi32_ps(_mm_madd_epi16(pair::<C>(d, p00), wx));
        let h1 = _mm_cvtepi32_ps(_mm_madd_epi16(pair::<C>(d, p00 + w * C), wx));
        let k = scale / (1 << XBITS) as f32;
        let acc = _mm_add_ps(acc, _mm_mul_ps(h0, _mm_set1_ps(k * (1.0 - fy))));
        _mm_add_ps(acc, _mm_mul_ps(h1, _mm_set1_ps(k * fy)))
    }

    /// Rounds four lanes in [0, 255] to bytes and writes the first `C` into `px`.
    #[inline]
    #[target_feature(enable = "sse2")]
    fn store<const C: usize>(acc: __m128, px: &mut [u8]) {
        let i = _mm_cvttps_epi32(acc);
        let p16 = _mm_packs_epi32(i, i);
        let bytes = (_mm_cvtsi128_si32(_mm_packus_epi16(p16, p16)) as u32).to_le_bytes();
        px.copy_from_slice(&bytes[..C]);
    }

    /// The warp over an interior span: `row[k] = round(img(st[k]))`, `C` = 3 or 4.
    #[target_feature(enable = "sse2")]
    pub(crate) fn warp_span<const C: usize>(img: &ImageRef<'_>, st: Stepper, row: &mut [u8]) {
        for (k, px) in row.chunks_exact_mut(C).enumerate() {
            let (x, y) = st.at(k);
            store::<C>(accumulate::<C>(img, x, y, 1.0, _mm_set1_ps(0.5)), px);
        }
    }

    /// Eq. 9 over an interior span: `row[k] = round(s·A(sa[k]) + t·B(sb[k]))`, `C` = 3 or 4.
    #[target_feature(enable = "sse2")]
    pub(crate) fn morph_span<const C: usize>(
        a: &ImageRef<'_>,
        b: &ImageRef<'_>,
        sa: Stepper,
        sb: Stepper,
        s: f32,
        t: f32,
        row: &mut [u8],
    ) {
        for (k, px) in row.chunks_exact_mut(C).enumerate() {
            let (xa, ya) = sa.at(k);
            let (xb, yb) = sb.at(k);
            let acc = accumulate::<C>(a, xa, ya, s, _mm_set1_ps(0.5));
            let acc = accumulate::<C>(b, xb, yb, t, acc);
            store::<C>(acc, px);
        }
    }
}

/// The point with barycentric weights `bary` in triangle `pts`.
#[inline]
pub(crate) fn bary_point(bary: &[f32; 3], pts: &[[f32; 2]; 3]) -> [f32; 2] {
    [
        bary[0] * pts[0][0] + bary[1] * pts[1][0] + bary[2] * pts[2][0],
        bary[0] * pts[0][1] + bary[1] * pts[1][1] + bary[2] * pts[2][1],
    ]
}

/// The affine map of a span onto a source triangle: the source point at `x_start` and its step
/// per destination pixel. The inner loops evaluate `start + k·step` (no accumulated error).
#[inline]
pub(crate) fn span_map(span: &Span, pts: &[[f32; 2]; 3]) -> ([f32; 2], [f32; 2]) {
    (bary_point(&span.bary, pts), bary_point(&span.dbary_dx, pts))
}

/// Bilinear sample with `C` channels as four lanes (the first `C` meaningful): the 3- and
/// 4-channel cases take the vectorizing four-lane sampler.
#[inline(always)]
pub(crate) fn sample4<const C: usize>(img: &ImageRef<'_>, x: f32, y: f32) -> [f32; 4] {
    if C >= 3 {
        img.sample_bilinear4::<C>(x, y)
    } else {
        let v = img.sample_bilinear_n::<C>(x, y);
        let mut out = [0.0; 4];
        out[..C].copy_from_slice(&v);
        out
    }
}

/// Checks a `(T, 3)` triangle list against `n` vertices.
pub(crate) fn check_triangles(arg: &'static str, tris: &[[u32; 3]], n: usize) -> Result<()> {
    check_indices(arg, tris.as_flattened(), n, "vertices")
}

/// Checks a list of 2D points for finite coordinates.
pub(crate) fn check_points(arg: &'static str, pts: &[[f32; 2]]) -> Result<()> {
    check_finite_f32(arg, pts.as_flattened())
}

/// Warps `image` piecewise-affinely: the destination triangle `dst[t]` receives the source
/// triangle `src[t]` for each `t` in `tris`.
///
/// - `src`, `dst`: `(P, 2)` pixel coordinates `(col, row)`, pixel centres at integers.
/// - `tris`: `(T, 3)` indices into both point lists; degenerate destination triangles are skipped.
/// - `out_width × out_height`: the destination size (> 0).
/// - `fill`: the `channels` values of pixels covered by no triangle.
///
/// Source samples outside the image clamp to its border.
pub fn warp_piecewise_affine(
    image: &ImageRef<'_>,
    src: &[[f32; 2]],
    dst: &[[f32; 2]],
    tris: &[[u32; 3]],
    out_width: usize,
    out_height: usize,
    fill: &[u8],
) -> Result<Rendered> {
    if src.len() != dst.len() {
        return Err(CoreError::value(
            "dst_points",
            format!("has {} points but src_points has {}", dst.len(), src.len()),
        ));
    }
    check_points("src_points", src)?;
    check_points("dst_points", dst)?;
    check_triangles("triangles", tris, src.len())?;
    if out_width == 0 || out_height == 0 {
        return Err(CoreError::value(
            "out_size",
            format!("must be positive, got ({out_width}, {out_height})"),
        ));
    }
    // Refused before anything is allocated: the image and its mask, channels + 1 bytes a pixel.
    check_output_size(
        "out_size",
        "the warped image",
        out_width,
        out_height,
        image.channels() + 1,
    )?;
    let c = image.channels();
    if fill.len() != c {
        return Err(CoreError::value(
            "fill",
            format!("expected {c} values (one per channel), got {}", fill.len()),
        ));
    }
    let mut prepared: Vec<Prepared<[[f32; 2]; 3]>> =
        mem::with_capacity("triangles", "the triangle setup", tris.len())?;
    for t in tris {
        let d = [dst[t[0] as usize], dst[t[1] as usize], dst[t[2] as usize]];
        let s = [src[t[0] as usize], src[t[1] as usize], src[t[2] as usize]];
        if let Some(tri) = Triangle::new(d) {
            mem::push(
                &mut prepared,
                "triangles",
                "the triangle setup",
                Prepared { tri, payload: s },
            )?;
        } else if d.iter().any(|p| Snapped::new(*p).is_none()) {
            push_clipped(&mut prepared, d, s)?;
        }
    }
    let fill_px = |_x: usize, _y: usize, run: &mut [u8], _: &mut Scratch| {
        for px in run.chunks_exact_mut(c) {
            px.copy_from_slice(fill);
        }
    };
    match c {
        1 => raster_bands(
            "out_size",
            out_width,
            out_height,
            1,
            BAND_ROWS,
            &prepared,
            shade_warp::<1>(image),
            fill_px,
        ),
        2 => raster_bands(
            "out_size",
            out_width,
            out_height,
            2,
            BAND_ROWS,
            &prepared,
            shade_warp::<2>(image),
            fill_px,
        ),
        3 => raster_bands(
            "out_size",
            out_width,
            out_height,
            3,
            BAND_ROWS,
            &prepared,
            shade_warp::<3>(image),
            fill_px,
        ),
        _ => raster_bands(
            "out_size",
            out_width,
            out_height,
            MAX_CHANNELS,
            BAND_ROWS,
            &prepared,
            shade_warp::<MAX_CHANNELS>(image),
            fill_px,
        ),
    }
}

/// Pushes the pieces of a destination triangle `d` with a vertex beyond the rasterizer's range
/// (a point far outside the output), clipped to that range ([`clip_to_range`]); each piece
/// keeps the affine map, its source corners being the same barycentric mix of `s`. The
/// vertices within the range snap where they do for the neighbouring triangles.
fn push_clipped(
    prepared: &mut Vec<Prepared<[[f32; 2]; 3]>>,
    d: [[f32; 2]; 3],
    s: [[f32; 2]; 3],
) -> Result<()> {
    let pts = d.map(|p| p.map(f64::from));
    for piece in clip_to_range(pts).fan() {
        let corners = piece.map(|v| match v.corner {
            Some(k) => Snapped::new(d[k]),
            None => Snapped::new_f64(v.p),
        });
        let [Some(a), Some(b), Some(c)] = corners else {
            continue;
        };
        let Some(tri) = Triangle::from_snapped([a, b, c]) else {
            continue;
        };
        let payload = piece.map(|v| {
            std::array::from_fn(|axis| (0..3).map(|k| v.bary[k] * f64::from(s[k][axis])).sum::<f64>() as f32)
        });
        mem::push(
            prepared,
            "triangles",
            "the triangle setup",
            Prepared { tri, payload },
        )?;
    }
    Ok(())
}

/// The warp's span shader for `C` channels.
fn shade_warp<'a, const C: usize>(
    image: &'a ImageRef<'a>,
) -> impl Fn(&Span, &[[f32; 2]; 3], &mut [u8], &mut Scratch) + Sync + 'a {
    move |span, src, row, scratch| {
        let (start, step) = span_map(span, src);
        let n = span.x_end - span.x_start;
        #[cfg(target_arch = "x86_64")]
        if span_is_interior::<C>(image, start, step, n) {
            #[allow(unsafe_code)]
            // SAFETY: `warp_span` requires only SSE2, which every x86-64 CPU has.
            unsafe {
                sse2::warp_span::<C>(image, Stepper::new(start, step), row)
            };
            return;
        }
        scratch.a.resize(n, [0.0; 4]);
        sample_span::<C>(image, start, step, &mut scratch.a);
        for (px, v) in row.chunks_exact_mut(C).zip(&scratch.a) {
            for (o, s) in px.iter_mut().zip(v) {
                *o = to_u8(*s);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn image(w: usize, h: usize, c: usize) -> Vec<u8> {
        (0..w * h * c).map(|i| ((i * 7919) % 251) as u8).collect()
    }

    #[test]
    fn identity_warp_reproduces_the_image() {
        let (w, h) = (13, 9);
        let data = image(w, h, 3);
        let img = ImageRef::new("image", &data, h, w, 3).unwrap();
        let pts = [
            [-0.5, -0.5],
            [w as f32 - 0.5, -0.5],
            [w as f32 - 0.5, h as f32 - 0.5],
            [-0.5, h as f32 - 0.5],
        ];
        let tris = [[0, 1, 2], [0, 2, 3]];
        let out = warp_piecewise_affine(&img, &pts, &pts, &tris, w, h, &[0, 0, 0]).unwrap();
        assert_eq!(out.data, data);
        assert!(out.mask.iter().all(|&m| m == 1));
    }

    #[test]
    fn far_destination_points_are_clipped_not_dropped() {
        // The identity as a fan around an image point whose other points lie far outside
        // (beyond the rasterizer's range): every pixel covered once, the image reproduced.
        let (w, h) = (13, 9);
        let data = image(w, h, 3);
        let img = ImageRef::new("image", &data, h, w, 3).unwrap();
        for far in [3e6f32, 1e12, 1e30] {
            let mut pts = vec![[5.3, 4.1]];
            for deg in [0.0f32, 100.0, 200.0, 290.0] {
                let a = deg.to_radians();
                pts.push([5.3 + far * a.cos(), 4.1 + far * a.sin()]);
            }
            let tris = [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]];
            let out = warp_piecewise_affine(&img, &pts, &pts, &tris, w, h, &[0, 0, 0]).unwrap();
            assert!(out.mask.iter().all(|&m| m == 1), "far {far}");
            let off = out
                .data
                .iter()
                .zip(&data)
                .filter(|(a, b)| a.abs_diff(**b) > 1)
                .count();
            assert_eq!(off, 0, "far {far}");
        }
    }

    #[test]
    fn oversized_outputs_are_refused_before_allocating() {
        let data = image(4, 4, 3);
        let img = ImageRef::new("image", &data, 4, 4, 3).unwrap();
        let p = [[0.0, 0.0], [3.0, 0.0], [0.0, 3.0]];
        for (w, h) in [(40_000, 40_000), (16_385, 1), (1, usize::MAX)] {
            let err = warp_piecewise_affine(&img, &p, &p, &[[0, 1, 2]], w, h, &[0, 0, 0]).unwrap_err();
            assert!(matches!(err, CoreError::Size { arg: "out_size", .. }), "{err}");
        }
        let err = warp_piecewise_affine(&img, &p, &p, &[[0, 1, 2]], 40_000, 40_000, &[0; 3]).unwrap_err();
        assert_eq!(
            err.to_string(),
            "out_size: the warped image of 40000 x 40000 pixels would need 6400000000 bytes (6.0 GiB, \
             6400000000 elements): more than the limit of 16384 pixels a side"
        );
    }

    #[test]
    fn translation_by_whole_pixels_shifts_and_fills() {
        let (w, h) = (8, 6);
        let data = image(w, h, 1);
        let img = ImageRef::new("image", &data, h, w, 1).unwrap();
        let src = [[-0.5, -0.5], [7.5, -0.5], [7.5, 5.5], [-0.5, 5.5]];
        let dst: Vec<[f32; 2]> = src.iter().map(|p| [p[0] + 2.0, p[1] + 1.0]).collect();
        let out = warp_piecewise_affine(&img, &src, &dst, &[[0, 1, 2], [0, 2, 3]], w, h, &[9]).unwrap();
        for y in 0..h {
            for x in 0..w {
                let want = if x >= 2 && y >= 1 {
                    data[(y - 1) * w + x - 2]
                } else {
                    9
                };
                assert_eq!(out.data[y * w + x], want, "({x}, {y})");
            }
        }
    }

    #[test]
    fn bad_inputs_are_errors() {
        let data = image(4, 4, 1);
        let img = ImageRef::new("image", &data, 4, 4, 1).unwrap();
        let p = [[0.0, 0.0], [3.0, 0.0], [0.0, 3.0]];
        assert!(warp_piecewise_affine(&img, &p, &p[..2], &[[0, 1, 2]], 4, 4, &[0]).is_err());
        assert!(warp_piecewise_affine(&img, &p, &p, &[[0, 1, 3]], 4, 4, &[0]).is_err());
        assert!(warp_piecewise_affine(&img, &p, &p, &[[0, 1, 2]], 0, 4, &[0]).is_err());
        assert!(warp_piecewise_affine(&img, &p, &p, &[[0, 1, 2]], 4, 4, &[0, 0]).is_err());
        let nan = [[0.0, f32::NAN], [3.0, 0.0], [0.0, 3.0]];
        assert!(matches!(
            warp_piecewise_affine(&img, &p, &nan, &[[0, 1, 2]], 4, 4, &[0]),
            Err(CoreError::NonFinite {
                arg: "dst_points",
                ..
            })
        ));
    }

    proptest! {
        /// The SSE2 interior kernel agrees with the portable sampler within rounding: ½ for
        /// the rounding to u8 plus 255/4096 for the 11-bit horizontal weights.
        #[cfg(target_arch = "x86_64")]
        #[test]
        fn sse2_interior_spans_match_the_portable_sampler(
            start in proptest::array::uniform2(0.0f32..20.0),
            step in proptest::array::uniform2(-0.5f32..0.5),
            n in 1usize..20,
            four in proptest::bool::ANY,
        ) {
            let (w, h) = (31, 27);
            let c = if four { 4 } else { 3 };
            let data = image(w, h, c);
            let img = ImageRef::new("image", &data, h, w, c).unwrap();
            if c == 3 && span_is_interior::<3>(&img, start, step, n) {
                let mut want = vec![[0.0; 4]; n];
                sample_span::<3>(&img, start, step, &mut want);
                let mut got = vec![0u8; n * 3];
                #[allow(unsafe_code)]
                // SAFETY: SSE2 is part of the x86-64 baseline.
                unsafe { sse2::warp_span::<3>(&img, Stepper::new(start, step), &mut got) };
                for (g, w) in got.chunks_exact(3).zip(&want) {
                    for k in 0..3 {
                        prop_assert!((f32::from(g[k]) - w[k]).abs() <= 0.5 + 255.0 / 4096.0 + 1e-3, "{} vs {}", g[k], w[k]);
                    }
                }
            }
            if c == 4 && span_is_interior::<4>(&img, start, step, n) {
                let mut want = vec![[0.0; 4]; n];
                sample_span::<4>(&img, start, step, &mut want);
                let mut got = vec![0u8; n * 4];
                #[allow(unsafe_code)]
                // SAFETY: SSE2 is part of the x86-64 baseline.
                unsafe { sse2::warp_span::<4>(&img, Stepper::new(start, step), &mut got) };
                for (g, w) in got.chunks_exact(4).zip(&want) {
                    for k in 0..4 {
                        prop_assert!((f32::from(g[k]) - w[k]).abs() <= 0.5 + 255.0 / 4096.0 + 1e-3, "{} vs {}", g[k], w[k]);
                    }
                }
            }
        }

        /// A constant image warped over a random partition of the output leaves no holes and
        /// writes no pixel twice: every pixel is covered once and has the constant colour.
        /// (Jitter of at most 0.2 cell per axis cannot fold a cell.)
        #[test]
        fn random_meshes_leave_no_seams(
            jitter in proptest::collection::vec(-0.2f32..0.2, 50),
            n in 2usize..6,
            h in 17usize..40,
        ) {
            let w = 23;
            let step_x = w as f32 / n as f32;
            let step_y = h as f32 / n as f32;
            let mut pts = Vec::new();
            for j in 0..=n {
                for i in 0..=n {
                    let interior = i > 0 && j > 0 && i < n && j < n;
                    let k = (j * (n + 1) + i) % jitter.len();
                    let (jx, jy) = if interior { (jitter[k] * step_x, jitter[(k + 7) % jitter.len()] * step_y) } else { (0.0, 0.0) };
                    pts.push([i as f32 * step_x + jx - 0.5, j as f32 * step_y + jy - 0.5]);
                }
            }
            let mut tris = Vec::new();
            for j in 0..n {
                for i in 0..n {
                    let a = (j * (n + 1) + i) as u32;
                    let (b, c) = (a + 1, a + n as u32 + 1);
                    let d = c + 1;
                    if (i * 3 + j) % 2 == 0 { tris.push([a, b, d]); tris.push([a, d, c]); }
                    else { tris.push([a, c, b]); tris.push([b, c, d]); }
                }
            }
            let data = vec![77u8; 5 * 5 * 2];
            let img = ImageRef::new("image", &data, 5, 5, 2).unwrap();
            let src: Vec<[f32; 2]> = pts.iter().map(|p| [p[0] * 0.1, p[1] * 0.1]).collect();
            let out = warp_piecewise_affine(&img, &src, &pts, &tris, w, h, &[0, 0]).unwrap();
            prop_assert!(out.mask.iter().all(|&m| m == 1));
            prop_assert!(out.data.iter().all(|&v| v == 77));
            // Exactly once: count coverage directly through the rasterizer.
            let mut count = vec![0u32; w * h];
            for t in &tris {
                let tri = Triangle::new([pts[t[0] as usize], pts[t[1] as usize], pts[t[2] as usize]]).unwrap();
                tri.for_each_pixel(&Clip::image(w, h), |x, y, _| count[y * w + x] += 1);
            }
            prop_assert!(count.iter().all(|&c| c == 1));
        }
    }
}
