//! Texture metamorphosis between two faces of the same topology (paper §4, eq. 9).
//!
//! The intermediate texture has the linearly interpolated size and texture coordinates
//! `uv(t) = (1 − t)·uv_A + t·uv_B`. Every pixel P inside a triangle of the intermediate uv mesh
//! has barycentric weights (u, v, w) there; the points with the same weights in the triangle's
//! source and target texture triangles are sampled bilinearly and blended (eq. 9):
//!
//! `C(P) = (1 − t)·C_A(u·P1A + v·P2A + w·P3A) + t·C_B(u·P1B + v·P2B + w·P3B)`.
//!
//! Each triangle is an affine map, so along a span the two source points move linearly and the
//! inner loop is two bilinear samples and a blend. Coverage uses the shared top-left rule
//! ([`crate::raster`]): adjacent triangles neither leave gaps nor write a pixel twice.
//!
//! **Pixels covered by no triangle** (outside the uv charts) are a cross-dissolve of the two
//! textures at the same normalized position: the pixel centre's `(u, v)` in the output is
//! sampled in both textures and blended with the same weights. So t = 0 and t = 1 reproduce the
//! inputs everywhere when the sizes agree.

use crate::error::{CoreError, Result};
use crate::image::{ImageRef, MAX_CHANNELS, check_output_size, uv_to_pixel};
use crate::mem;
use crate::raster::{Span, Triangle};
use crate::warp::{
    Prepared, Rendered, Scratch, check_points, check_triangles, raster_bands, sample_span, span_is_interior,
    span_map,
};

/// Rows per parallel band of a morph: half a warp's. A morph's meshes are fine (a 1024² texture
/// over 2048 triangles has triangles of ~32 rows), so the extra triangle setup of thinner bands
/// costs little, and their smaller working set (two sources and the output) runs ~4 % faster.
pub const MORPH_BAND_ROWS: usize = 8;

/// The size of the intermediate texture: `round((1 − t)·a + t·b)` (halves away from zero),
/// at least 1.
pub fn morph_size(a: usize, b: usize, t: f32) -> usize {
    let t = f64::from(t);
    (((1.0 - t) * a as f64 + t * b as f64).round() as usize).max(1)
}

fn check_uv(arg: &'static str, uv: &[[f32; 2]]) -> Result<()> {
    check_points(arg, uv)?;
    match uv.as_flattened().iter().position(|c| !(0.0..=1.0).contains(c)) {
        None => Ok(()),
        Some(i) => Err(CoreError::value(
            arg,
            format!(
                "texture coordinates must lie in [0, 1]; element {i} is {}",
                uv.as_flattened()[i]
            ),
        )),
    }
}

/// Morphs texture `a` (with texture coordinates `uv_a`) into texture `b` (`uv_b`) at `t` (eq. 9).
///
/// - `a`, `b`: images with the same number of channels (sizes may differ).
/// - `uv_a`, `uv_b`: `(V, 2)` texture coordinates in [0, 1], origin top-left, v down (glTF).
/// - `tris`: `(T, 3)` vertex indices, shared by both meshes.
/// - `t`: in [0, 1]; 0 gives `a`, 1 gives `b`.
///
/// Returns the `round((1−t)·size_a + t·size_b)` texture and its coverage mask.
pub fn morph_texture(
    a: &ImageRef<'_>,
    uv_a: &[[f32; 2]],
    b: &ImageRef<'_>,
    uv_b: &[[f32; 2]],
    tris: &[[u32; 3]],
    t: f32,
) -> Result<Rendered> {
    if !(0.0..=1.0).contains(&t) {
        return Err(CoreError::value("t", format!("must lie in [0, 1], got {t}")));
    }
    if a.channels() != b.channels() {
        return Err(CoreError::value(
            "tex_b",
            format!("has {} channels but tex_a has {}", b.channels(), a.channels()),
        ));
    }
    if uv_a.len() != uv_b.len() {
        return Err(CoreError::value(
            "uv_b",
            format!("has {} vertices but uv_a has {}", uv_b.len(), uv_a.len()),
        ));
    }
    check_uv("uv_a", uv_a)?;
    check_uv("uv_b", uv_b)?;
    check_triangles("triangles", tris, uv_a.len())?;
    // The output has the interpolated size: refused before allocating when that is beyond the
    // limit on output images (naming the larger texture).
    let (width, height) = (
        morph_size(a.width(), b.width(), t),
        morph_size(a.height(), b.height(), t),
    );
    check_output_size(
        larger(a, b),
        "the morphed texture",
        width,
        height,
        a.channels() + 1,
    )?;
    morph_checked(a, uv_a, b, uv_b, tris, t, true)
}

/// The argument the output's size follows most: the texture with the longer side.
fn larger(a: &ImageRef<'_>, b: &ImageRef<'_>) -> &'static str {
    if a.width().max(a.height()) >= b.width().max(b.height()) {
        "tex_a"
    } else {
        "tex_b"
    }
}

/// [`morph_texture`] after its checks; `simd` allows the AVX2 span kernel where the CPU has it
/// (the tests turn it off to compare with the portable path).
fn morph_checked(
    a: &ImageRef<'_>,
    uv_a: &[[f32; 2]],
    b: &ImageRef<'_>,
    uv_b: &[[f32; 2]],
    tris: &[[u32; 3]],
    t: f32,
    simd: bool,
) -> Result<Rendered> {
    let width = morph_size(a.width(), b.width(), t);
    let height = morph_size(a.height(), b.height(), t);
    let to_px = |uv: [f32; 2], w: usize, h: usize| {
        let (x, y) = uv_to_pixel(uv[0], uv[1], w, h);
        [x, y]
    };
    // Texture coordinates in [0, 1] of an image within the output limit: every vertex lies in
    // the rasterizer's range, so no triangle needs clipping.
    let prepared: Vec<Prepared<MorphTri>> = mem::collect(
        "triangles",
        "the triangle setup",
        tris.len(),
        tris.iter().filter_map(|tri| {
            let idx = tri.map(|i| i as usize);
            let mid = idx.map(|i| to_px(lerp2(uv_a[i], uv_b[i], t), width, height));
            let pa = idx.map(|i| to_px(uv_a[i], a.width(), a.height()));
            let pb = idx.map(|i| to_px(uv_b[i], b.width(), b.height()));
            Triangle::new(mid).map(|tri| Prepared {
                tri,
                payload: MorphTri { a: pa, b: pb },
            })
        }),
    )?;
    let k = Kernel {
        a,
        b,
        t,
        width,
        height,
        simd,
    };
    match a.channels() {
        1 => k.run::<1>(&prepared),
        2 => k.run::<2>(&prepared),
        3 => k.run::<3>(&prepared),
        _ => k.run::<MAX_CHANNELS>(&prepared),
    }
}

/// Eq. 9 on a row of samples: `row = round(s·a + t·b)`, four lanes at a time so the compiler
/// vectorizes it. Samples lie in [0, 255] and s + t = 1, so the rounded value is in 0..=255
/// (the `min` guards the last float rounding).
#[inline(always)]
fn blend_row<const C: usize>(row: &mut [u8], a: &[[f32; 4]], b: &[[f32; 4]], s: f32, t: f32) {
    for ((px, ca), cb) in row.chunks_exact_mut(C).zip(a).zip(b) {
        let v: [i32; 4] = std::array::from_fn(|c| ((s * ca[c] + t * cb[c] + 0.5) as i32).min(255));
        for (o, v) in px.iter_mut().zip(v) {
            *o = v as u8;
        }
    }
}

#[inline]
fn lerp2(p: [f32; 2], q: [f32; 2], t: f32) -> [f32; 2] {
    [(1.0 - t) * p[0] + t * q[0], (1.0 - t) * p[1] + t * q[1]]
}

/// A triangle's corners in the pixel coordinates of texture A and of texture B.
struct MorphTri {
    a: [[f32; 2]; 3],
    b: [[f32; 2]; 3],
}

struct Kernel<'a, 'b> {
    a: &'b ImageRef<'a>,
    b: &'b ImageRef<'a>,
    t: f32,
    width: usize,
    height: usize,
    /// Whether the AVX2 span kernel may be used (if the CPU and the images allow it).
    simd: bool,
}

impl Kernel<'_, '_> {
    fn run<const C: usize>(&self, prepared: &[Prepared<MorphTri>]) -> Result<Rendered> {
        let (a, b, t) = (self.a, self.b, self.t);
        let s = 1.0 - t;
        #[cfg(target_arch = "x86_64")]
        let wide = self.simd && C >= 3 && avx2::detected() && avx2::supported(a) && avx2::supported(b);
        // Eq. 9 on a run of pixels whose source points are `a0 + k·da` and `b0 + k·db`.
        let kernel = |(a0, da): ([f32; 2], [f32; 2]),
                      (b0, db): ([f32; 2], [f32; 2]),
                      row: &mut [u8],
                      scratch: &mut Scratch| {
            let n = row.len() / C;
            #[cfg(target_arch = "x86_64")]
            if wide {
                #[allow(unsafe_code)]
                // SAFETY: `wide` implies that AVX2 and FMA were detected on this CPU, the only
                // requirement of the `#[target_feature]` function (it checks the images itself).
                let done = unsafe { avx2::morph_span::<C>(a, b, (a0, da), (b0, db), s, t, row) };
                if done {
                    return;
                }
            }
            #[cfg(target_arch = "x86_64")]
            if span_is_interior::<C>(a, a0, da, n) && span_is_interior::<C>(b, b0, db, n) {
                let (sa, sb) = (
                    crate::warp::Stepper::new(a0, da),
                    crate::warp::Stepper::new(b0, db),
                );
                #[allow(unsafe_code)]
                // SAFETY: `morph_span` requires only SSE2, which every x86-64 CPU has.
                unsafe {
                    crate::warp::sse2::morph_span::<C>(a, b, sa, sb, s, t, row)
                };
                return;
            }
            scratch.a.resize(n, [0.0; 4]);
            scratch.b.resize(n, [0.0; 4]);
            sample_span::<C>(a, a0, da, &mut scratch.a);
            sample_span::<C>(b, b0, db, &mut scratch.b);
            blend_row::<C>(row, &scratch.a, &scratch.b, s, t);
        };
        let shade = |span: &Span, p: &MorphTri, row: &mut [u8], scratch: &mut Scratch| {
            kernel(span_map(span, &p.a), span_map(span, &p.b), row, scratch);
        };
        // Outside the charts: cross-dissolve at the same normalized position. Output pixel
        // centre `x` is `u = (x + ½)/W`, i.e. source pixel `u·W_A − ½`: affine in `x`, so a run
        // of uncovered pixels is one span of the same kernel (a step of `W_A / W` per pixel).
        let (w, h) = (self.width as f32, self.height as f32);
        let to_src = |img: &ImageRef<'_>, x: usize, y: usize| {
            let (sx, sy) = uv_to_pixel(
                (x as f32 + 0.5) / w,
                (y as f32 + 0.5) / h,
                img.width(),
                img.height(),
            );
            ([sx, sy], [img.width() as f32 / w, 0.0])
        };
        let fill = |x: usize, y: usize, run: &mut [u8], scratch: &mut Scratch| {
            kernel(to_src(a, x, y), to_src(b, x, y), run, scratch);
        };
        raster_bands(
            larger(a, b),
            self.width,
            self.height,
            C,
            MORPH_BAND_ROWS,
            prepared,
            shade,
            fill,
        )
    }
}

/// The AVX2 + FMA span kernel of eq. 9: eight pixels at a time, software-pipelined (the next
/// group's texel offsets are computed before the current group's reads), a tail of at most four
/// pixels reading only its own texels.
///
/// The arithmetic of the portable path ([`ImageRef::sample_bilinear_n`], then the blend of
/// [`blend_row`]), lane-parallel: the source points `start + k·step` in `f32`, clamped to the
/// border; integer corners clamped to `[0, W − 2] × [0, H − 2]` (so the right and lower
/// neighbours always exist: at `x = W − 1` the corner is `W − 2` with weight 1, the value of the
/// clamped sampler); texels loaded as 8-byte pairs of horizontal neighbours (AVX2 gathers are
/// slower here); horizontal interpolation in 16-bit fixed point with 14-bit weights (`pmaddwd`,
/// at most 255/16384 of a level off), vertical interpolation and the blend in `f32`; rounded and
/// packed with saturating packs. So it differs from the portable path by at most 1 level, and
/// only where the exact value is within 0.02 of a rounding tie.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::*;

    use crate::image::ImageRef;

    /// Pixels per step.
    const LANES: usize = 8;

    /// Whether this CPU has the kernel's instructions (cached by the standard library).
    pub(super) fn detected() -> bool {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }

    /// Whether the kernel handles `img`: 3 or 4 channels, at least 2 × 2 pixels (the corner
    /// clamp needs a right and a lower neighbour), and byte offsets that fit the lanes' `i32`.
    pub(super) fn supported(img: &ImageRef<'_>) -> bool {
        matches!(img.channels(), 3 | 4)
            && img.width() >= 2
            && img.height() >= 2
            && img.data().len() <= i32::MAX as usize
    }

    /// The 8 bytes of `d` at `p` as a little-endian word: two horizontally adjacent texels.
    ///
    /// # Safety
    ///
    /// `p + 8 ≤ d.len()`.
    #[allow(unsafe_code)]
    #[inline(always)]
    unsafe fn pair(d: &[u8], p: usize) -> i64 {
        debug_assert!(p + 8 <= d.len());
        // SAFETY: the caller keeps the 8 bytes inside `d`; `read_unaligned` has no alignment
        // requirement. (A bounds-checked read costs a sixth of the kernel's time.)
        unsafe { d.as_ptr().add(p).cast::<i64>().read_unaligned() }
    }

    /// `a + f·(b − a)`.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn lerp(a: __m256, b: __m256, f: __m256) -> __m256 {
        _mm256_fmadd_ps(f, _mm256_sub_ps(b, a), a)
    }

    /// Four texel pairs as one register, 64-bit lanes in this order (no round trip through
    /// memory, which would stall store forwarding).
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn quad(q0: i64, q1: i64, q2: i64, q3: i64) -> __m256i {
        let lo = _mm_insert_epi64::<1>(_mm_cvtsi64_si128(q0), q1);
        let hi = _mm_insert_epi64::<1>(_mm_cvtsi64_si128(q2), q3);
        _mm256_set_m128i(hi, lo)
    }

    /// Two texel pairs in the low 128 bits, the high ones zero (the first half of [`quad`]).
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn pairs(q0: i64, q1: i64) -> __m256i {
        _mm256_zextsi128_si256(_mm_insert_epi64::<1>(_mm_cvtsi64_si128(q0), q1))
    }

    /// Bilinear sampling of `$img` (`C` = 3 or 4 channels, [`supported`]) at the eight points
    /// `($x, $y)`, clamped to the border, first half: the offsets of the upper-left texels and
    /// the fractions `(fx, fy)`, for `sample!`. Two halves so that the kernel can compute the
    /// next group's offsets before this group's reads (software pipelining): the address chain
    /// (clamps, conversions, multiplies, a store and reloads) then runs under the reads' latency.
    /// Macros, not functions: `#[target_feature]` functions cannot be forced inline, and a call
    /// passes the eight vectors through memory.
    macro_rules! locate {
        ($img:expr, $x:expr, $y:expr) => {{
            let img: &ImageRef<'_> = $img;
            let (x, y): (__m256, __m256) = ($x, $y);
            let (w, h) = (img.width(), img.height());
            let zero = _mm256_setzero_si256();
            // `max` first: a NaN coordinate becomes 0 (vmaxps returns its second operand).
            let x = _mm256_min_ps(
                _mm256_max_ps(x, _mm256_setzero_ps()),
                _mm256_set1_ps((w - 1) as f32),
            );
            let y = _mm256_min_ps(
                _mm256_max_ps(y, _mm256_setzero_ps()),
                _mm256_set1_ps((h - 1) as f32),
            );
            // Truncation is `floor` for x ≥ 0; the integer clamp keeps the offsets in bounds
            // whatever the float clamp let through.
            let xi = _mm256_min_epi32(
                _mm256_max_epi32(_mm256_cvttps_epi32(x), zero),
                _mm256_set1_epi32(w as i32 - 2),
            );
            let yi = _mm256_min_epi32(
                _mm256_max_epi32(_mm256_cvttps_epi32(y), zero),
                _mm256_set1_epi32(h as i32 - 2),
            );
            let fx = _mm256_sub_ps(x, _mm256_cvtepi32_ps(xi));
            let fy = _mm256_sub_ps(y, _mm256_cvtepi32_ps(yi));
            let row = (w * C) as i32;
            let p00 = _mm256_add_epi32(
                _mm256_mullo_epi32(yi, _mm256_set1_epi32(row)),
                _mm256_mullo_epi32(xi, _mm256_set1_epi32(C as i32)),
            );
            let mut off = [0i32; 8];
            #[allow(unsafe_code)]
            // SAFETY: `off` holds 32 bytes, an unaligned store of 32 bytes.
            unsafe {
                _mm256_storeu_si256(off.as_mut_ptr().cast(), p00)
            };
            (off, fx, fy)
        }};
    }

    /// Bilinear sampling, second half: the samples of `$img` at the points `locate!` located
    /// (`$at`), times 2¹⁴: one vector per channel (the fourth zero for `C` = 3). With `$half`
    /// (a literal `true`) only pixels 0..4 are wanted, a span's short tail: the texels of pixels
    /// 4..8 are not read (their lanes hold zeros, and their results go unused).
    macro_rules! sample {
        ($img:expr, $at:expr, $half:expr) => {{
            let img: &ImageRef<'_> = $img;
            let (off, fx, fy): ([i32; 8], __m256, __m256) = $at;
            let row = img.width() * C;
            // Texel pairs, two per pixel: (xi, yi) with its right neighbour, and the same one row
            // down. AVX2 gathers are slow on some CPUs (microcoded on AMD); eight-byte loads and
            // shuffles are not. With 0 ≤ xi ≤ W − 2, 0 ≤ yi ≤ H − 2 and rows of W·C ≥ 2C bytes,
            // every read below ends inside the image: for C = 4 the pairs are exactly 8 bytes; for
            // C = 3 the upper pair's two extra bytes end before the lower pair does, and the lower
            // pair is read two bytes early (its end would pass the end of the image at the last
            // texel).
            let d = img.data();
            let early = if C == 3 { 2 } else { 0 };
            #[allow(unsafe_code)]
            // SAFETY: the reads stay inside the image, as just shown.
            let up = |k: usize| unsafe { pair(d, off[k] as usize) };
            #[allow(unsafe_code)]
            // SAFETY: as above.
            let down = |k: usize| unsafe { pair(d, off[k] as usize + row - early) };
            // Pixels [0, 1, 4, 5] in one register and [2, 3, 6, 7] in the other: after `pmaddwd`,
            // the 64-bit unpacks in `row_h` put the channels in pixel order.
            let (u0, u1, l0, l1) = if $half {
                (
                    pairs(up(0), up(1)),
                    pairs(up(2), up(3)),
                    pairs(down(0), down(1)),
                    pairs(down(2), down(3)),
                )
            } else {
                (
                    quad(up(0), up(1), up(4), up(5)),
                    quad(up(2), up(3), up(6), up(7)),
                    quad(down(0), down(1), down(4), down(5)),
                    quad(down(2), down(3), down(6), down(7)),
                )
            };
            // Horizontal interpolation in 16-bit fixed point: `pmaddwd` of (left, right) texel
            // pairs with 14-bit weights (1 − fx, fx), at most 255/16384 of a level off; then the
            // vertical one in `f32`. The results carry a factor 2¹⁴, divided out in the blend.
            // The weight is quantized towards the nearer texel (truncating min(fx, 1 − fx)), so the
            // fixed-point value is never farther from that texel than the exact one: where the
            // portable path rounds a near-copy of a texel to the texel (t = 0 and t = 1, whose sample
            // points sit within the vertex snapping of texel centres), so does this one.
            let one = _mm256_set1_ps(1.0);
            let near = _mm256_cvttps_epi32(_mm256_mul_ps(
                _mm256_min_ps(fx, _mm256_sub_ps(one, fx)),
                _mm256_set1_ps(16384.0),
            ));
            let far = _mm256_sub_epi32(_mm256_set1_epi32(16384), near);
            let right = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_GT_OQ>(fx, _mm256_set1_ps(0.5)));
            let fx14 = _mm256_blendv_epi8(near, far, right);
            let wx = _mm256_or_si256(
                _mm256_slli_epi32::<16>(fx14),
                _mm256_sub_epi32(_mm256_set1_epi32(16384), fx14),
            );
            // Weights in the lanes of `u0`/`l0` (pixels 0, 1, 0, 1 | 4, 5, 4, 5) and `u1`/`l1`.
            let (w0, w1) = (
                _mm256_shuffle_epi32::<0b01_00_01_00>(wx),
                _mm256_shuffle_epi32::<0b11_10_11_10>(wx),
            );
            // Per 128-bit lane (two pixels, q0 and q1), 16-bit words: channels 0 and 1 of
            // [q0 left, q0 right, q1 left, q1 right] (`first`), then channels 2 and 3 (`second`).
            let words = |o: i8, ch: [i8; 2]| {
                let mut b = [-1i8; 16];
                for (half, c) in ch.into_iter().enumerate() {
                    if c >= 0 {
                        let (l, r) = (o + c, o + C as i8 + c);
                        for (k, at) in [l, r, 8 + l, 8 + r].into_iter().enumerate() {
                            b[half * 8 + k * 2] = at;
                        }
                    }
                }
                let x = u128::from_le_bytes(b.map(|v| v as u8));
                _mm256_set_epi64x((x >> 64) as i64, x as i64, (x >> 64) as i64, x as i64)
            };
            let early = early as i8;
            let c3 = if C == 4 { 3 } else { -1 };
            let (first_up, second_up) = (words(0, [0, 1]), words(0, [2, c3]));
            let (first_down, second_down) = (words(early, [0, 1]), words(early, [2, c3]));
            // One row of pixel pairs to its channels in pixel order, interpolated horizontally.
            let row_h = |q0: __m256i, q1: __m256i, first: __m256i, second: __m256i| {
                let f0 = _mm256_madd_epi16(_mm256_shuffle_epi8(q0, first), w0);
                let f1 = _mm256_madd_epi16(_mm256_shuffle_epi8(q1, first), w1);
                let s0 = _mm256_madd_epi16(_mm256_shuffle_epi8(q0, second), w0);
                let s1 = _mm256_madd_epi16(_mm256_shuffle_epi8(q1, second), w1);
                [
                    _mm256_cvtepi32_ps(_mm256_unpacklo_epi64(f0, f1)),
                    _mm256_cvtepi32_ps(_mm256_unpackhi_epi64(f0, f1)),
                    _mm256_cvtepi32_ps(_mm256_unpacklo_epi64(s0, s1)),
                    _mm256_cvtepi32_ps(_mm256_unpackhi_epi64(s0, s1)),
                ]
            };
            let top = row_h(u0, u1, first_up, second_up);
            let bottom = row_h(l0, l1, first_down, second_down);
            [0, 1, 2, 3].map(|c| lerp(top[c], bottom[c], fy))
        }};
    }

    /// Copies the first `dst.len()` (< 32) bytes of `src` in fixed-size pieces: a call to
    /// `memcpy` for the short tail of every span costs more than the copy.
    #[inline(always)]
    fn copy_short(dst: &mut [u8], src: &[u8; 32]) {
        let mut at = 0;
        for piece in [16, 8, 4, 2, 1] {
            if dst.len() - at >= piece {
                dst[at..at + piece].copy_from_slice(&src[at..at + piece]);
                at += piece;
            }
        }
    }

    /// Eq. 9 over one span: `row[k] = round(s·A(pa + k·da) + t·B(pb + k·db))` for the
    /// `row.len() / C` pixels, where `(pa, da)` and `(pb, db)` are the span's source points in
    /// `a` and `b` and their steps. Returns false (and writes nothing) if an image is not
    /// [`supported`] or `C` is not 3 or 4.
    #[target_feature(enable = "avx2,fma")]
    pub(super) fn morph_span<const C: usize>(
        a: &ImageRef<'_>,
        b: &ImageRef<'_>,
        (pa, da): ([f32; 2], [f32; 2]),
        (pb, db): ([f32; 2], [f32; 2]),
        s: f32,
        t: f32,
        row: &mut [u8],
    ) -> bool {
        if !(C == 3 || C == 4) || a.channels() != C || b.channels() != C || !supported(a) || !supported(b) {
            return false;
        }
        let iota = _mm256_setr_ps(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0);
        // The samples carry a factor 2¹⁴ (see `sample!`).
        let (vs, vt) = (_mm256_set1_ps(s / 16384.0), _mm256_set1_ps(t / 16384.0));
        let half = _mm256_set1_ps(0.5);
        // Bytes of a 128-bit lane after the packs, [r0..r3 g0..g3 b0..b3 a0..a3], reordered to
        // pixels: RGB in the lane's first 12 bytes (C = 3) or RGBA in all 16.
        let order = if C == 3 {
            _mm256_setr_epi8(
                0, 4, 8, 1, 5, 9, 2, 6, 10, 3, 7, 11, -1, -1, -1, -1, 0, 4, 8, 1, 5, 9, 2, 6, 10, 3, 7, 11,
                -1, -1, -1, -1,
            )
        } else {
            _mm256_setr_epi8(
                0, 4, 8, 12, 1, 5, 9, 13, 2, 6, 10, 14, 3, 7, 11, 15, 0, 4, 8, 12, 1, 5, 9, 13, 2, 6, 10, 14,
                3, 7, 11, 15,
            )
        };
        let squeeze = _mm256_setr_epi32(0, 1, 2, 4, 5, 6, 7, 7);
        let mut buf = [0u8; 32];
        // The offsets of both images for the group starting at pixel `k0`.
        let locate_group = |k0: usize| {
            let k = _mm256_add_ps(iota, _mm256_set1_ps(k0 as f32));
            let at = |p: [f32; 2], d: [f32; 2]| {
                (
                    _mm256_fmadd_ps(k, _mm256_set1_ps(d[0]), _mm256_set1_ps(p[0])),
                    _mm256_fmadd_ps(k, _mm256_set1_ps(d[1]), _mm256_set1_ps(p[1])),
                )
            };
            let (xa, ya) = at(pa, da);
            let (xb, yb) = at(pb, db);
            (locate!(a, xa, ya), locate!(b, xb, yb))
        };
        let n = row.len() / C;
        let mut next = locate_group(0);
        for (k0, out) in (0..).step_by(LANES).zip(row.chunks_mut(LANES * C)) {
            // Software pipelining: the next group's offsets are computed before this group's
            // reads, so its address chain runs under their latency.
            let (at_a, at_b) = next;
            if k0 + LANES < n {
                next = locate_group(k0 + LANES);
            }
            // A tail of at most four pixels reads only their texels.
            let (ca, cb) = if out.len() <= LANES / 2 * C {
                (sample!(a, at_a, true), sample!(b, at_b, true))
            } else {
                (sample!(a, at_a, false), sample!(b, at_b, false))
            };
            let v: [__m256i; 4] = [0, 1, 2, 3].map(|c| {
                if c < C {
                    _mm256_cvttps_epi32(_mm256_fmadd_ps(vs, ca[c], _mm256_fmadd_ps(vt, cb[c], half)))
                } else {
                    _mm256_setzero_si256()
                }
            });
            // Saturating packs clamp to 0..=255: [r0..3 g0..3 | r4..7 g4..7] words, then bytes.
            let rg = _mm256_packus_epi32(v[0], v[1]);
            let ba = _mm256_packus_epi32(v[2], v[3]);
            let px = _mm256_shuffle_epi8(_mm256_packus_epi16(rg, ba), order);
            let px = if C == 3 {
                _mm256_permutevar8x32_epi32(px, squeeze)
            } else {
                px
            };
            #[allow(unsafe_code)]
            // SAFETY: `buf` holds 32 bytes, an unaligned store of 32 bytes.
            unsafe {
                _mm256_storeu_si256(buf.as_mut_ptr().cast(), px)
            };
            if out.len() == LANES * C {
                out.copy_from_slice(&buf[..LANES * C]);
            } else {
                copy_short(out, &buf);
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::to_u8;
    use proptest::prelude::*;

    fn texture(w: usize, h: usize, c: usize, seed: usize) -> Vec<u8> {
        (0..w * h * c)
            .map(|i| ((i * 7919 + seed * 104_729) % 253) as u8)
            .collect()
    }

    /// A jittered `n × n` grid over the unit square, as uv, with its triangles. Interior
    /// vertices move by at most 0.2 of a cell per axis, which cannot fold a cell (a vertex is
    /// 0.71 cells from the opposite diagonal; three moving vertices close at most 0.57).
    fn uv_grid(n: usize, jitter: &[f32]) -> (Vec<[f32; 2]>, Vec<[u32; 3]>) {
        let mut uv = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                let interior = i > 0 && j > 0 && i < n && j < n;
                let k = (j * (n + 1) + i) % jitter.len().max(1);
                let (jx, jy) = if interior && !jitter.is_empty() {
                    (
                        jitter[k] * 0.2 / n as f32,
                        jitter[(k + 3) % jitter.len()] * 0.2 / n as f32,
                    )
                } else {
                    (0.0, 0.0)
                };
                uv.push([i as f32 / n as f32 + jx, j as f32 / n as f32 + jy]);
            }
        }
        let mut tris = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let a = (j * (n + 1) + i) as u32;
                let (b, c) = (a + 1, a + n as u32 + 1);
                tris.push([a, b, c + 1]);
                tris.push([a, c + 1, c]);
            }
        }
        (uv, tris)
    }

    #[test]
    fn sizes_interpolate_and_round() {
        assert_eq!(morph_size(100, 200, 0.0), 100);
        assert_eq!(morph_size(100, 200, 1.0), 200);
        assert_eq!(morph_size(100, 201, 0.5), 151); // 150.5 rounds away from zero
        assert_eq!(morph_size(1, 1, 0.3), 1);
    }

    #[test]
    fn endpoints_reproduce_the_inputs() {
        let (ta, tb) = (texture(20, 16, 3, 1), texture(31, 12, 3, 2));
        let a = ImageRef::new("tex_a", &ta, 16, 20, 3).unwrap();
        let b = ImageRef::new("tex_b", &tb, 12, 31, 3).unwrap();
        let (uv_a, tris) = uv_grid(4, &[0.3, -0.8, 0.5, 0.9, -0.2]);
        let (uv_b, _) = uv_grid(4, &[-0.6, 0.1, 0.7, -0.4]);
        let m0 = morph_texture(&a, &uv_a, &b, &uv_b, &tris, 0.0).unwrap();
        assert_eq!((m0.width, m0.height), (20, 16));
        assert_eq!(m0.data, ta);
        let m1 = morph_texture(&a, &uv_a, &b, &uv_b, &tris, 1.0).unwrap();
        assert_eq!((m1.width, m1.height), (31, 12));
        assert_eq!(m1.data, tb);
    }

    #[test]
    fn uncovered_pixels_cross_dissolve() {
        let (ta, tb) = (vec![0u8; 8 * 8], vec![200u8; 8 * 8]);
        let a = ImageRef::new("tex_a", &ta, 8, 8, 1).unwrap();
        let b = ImageRef::new("tex_b", &tb, 8, 8, 1).unwrap();
        let uv = [[0.0, 0.0], [0.5, 0.0], [0.0, 0.5]];
        let m = morph_texture(&a, &uv, &b, &uv, &[[0, 1, 2]], 0.25).unwrap();
        assert!(m.data.iter().all(|&v| v == 50));
        assert!(m.mask.contains(&0) && m.mask.contains(&1));
    }

    #[test]
    fn bad_inputs_are_errors() {
        let ta = vec![0u8; 4 * 4 * 3];
        let tg = vec![0u8; 4 * 4];
        let a = ImageRef::new("tex_a", &ta, 4, 4, 3).unwrap();
        let g = ImageRef::new("tex_b", &tg, 4, 4, 1).unwrap();
        let uv = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
        let tris = [[0, 1, 2]];
        let arg = |r: Result<Rendered>| match r {
            Err(CoreError::Value { arg, .. })
            | Err(CoreError::NonFinite { arg, .. })
            | Err(CoreError::Index { arg, .. }) => arg,
            other => panic!("expected an error, got {other:?}"),
        };
        assert_eq!(arg(morph_texture(&a, &uv, &a, &uv, &tris, 1.5)), "t");
        assert_eq!(arg(morph_texture(&a, &uv, &a, &uv, &tris, f32::NAN)), "t");
        assert_eq!(arg(morph_texture(&a, &uv, &g, &uv, &tris, 0.5)), "tex_b");
        assert_eq!(arg(morph_texture(&a, &uv, &a, &uv[..2], &tris, 0.5)), "uv_b");
        let out = [[0.0, 0.0], [1.2, 0.0], [0.0, 1.0]];
        assert_eq!(arg(morph_texture(&a, &out, &a, &uv, &tris, 0.5)), "uv_a");
        let nan = [[0.0, 0.0], [f32::NAN, 0.0], [0.0, 1.0]];
        assert_eq!(arg(morph_texture(&a, &uv, &a, &nan, &tris, 0.5)), "uv_b");
        assert_eq!(
            arg(morph_texture(&a, &uv, &a, &uv, &[[0, 1, 3]], 0.5)),
            "triangles"
        );
    }

    /// The AVX2 kernel against the portable path (`sample_span` + `blend_row`) on one span,
    /// for `C` channels: at most 1 level apart (a rounding tie), and rarely that.
    #[cfg(target_arch = "x86_64")]
    fn avx2_span_matches<const C: usize>(
        size_a: (usize, usize),
        size_b: (usize, usize),
        (pa, da): ([f32; 2], [f32; 2]),
        (pb, db): ([f32; 2], [f32; 2]),
        n: usize,
        t: f32,
    ) -> usize {
        let (ta, tb) = (
            texture(size_a.0, size_a.1, C, 3),
            texture(size_b.0, size_b.1, C, 4),
        );
        let a = ImageRef::new("tex_a", &ta, size_a.1, size_a.0, C).unwrap();
        let b = ImageRef::new("tex_b", &tb, size_b.1, size_b.0, C).unwrap();
        let s = 1.0 - t;
        let (mut sa, mut sb) = (vec![[0.0; 4]; n], vec![[0.0; 4]; n]);
        sample_span::<C>(&a, pa, da, &mut sa);
        sample_span::<C>(&b, pb, db, &mut sb);
        let mut want = vec![0u8; n * C];
        blend_row::<C>(&mut want, &sa, &sb, s, t);
        // Guard bytes after the span: the kernel must write exactly `n` pixels.
        let mut got = vec![7u8; n * C + 40];
        #[allow(unsafe_code)]
        // SAFETY: the caller checked `avx2::detected()`.
        let done = unsafe { avx2::morph_span::<C>(&a, &b, (pa, da), (pb, db), s, t, &mut got[..n * C]) };
        assert!(done);
        assert!(got[n * C..].iter().all(|&g| g == 7), "wrote past the span");
        let mut off = 0;
        for (k, (g, w)) in got.iter().zip(&want).enumerate() {
            assert!(
                g.abs_diff(*w) <= 1,
                "pixel {}, channel {}: {g} vs {w}",
                k / C,
                k % C
            );
            off += usize::from(g != w);
        }
        off
    }

    /// Any span, inside, across or outside the borders (the clamp), with 3 and 4 channels,
    /// including images of 2 pixels per side.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_spans_match_the_portable_path() {
        if !avx2::detected() {
            return;
        }
        let mut off = 0;
        let mut total = 0;
        let mut rng = 12345u64;
        let mut next = move || {
            rng = rng
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (rng >> 40) as f32 / (1u64 << 24) as f32
        };
        for case in 0..3000 {
            let size_a = (2 + (next() * 40.0) as usize, 2 + (next() * 30.0) as usize);
            let size_b = (2 + (next() * 40.0) as usize, 2 + (next() * 30.0) as usize);
            let mut pt = |w: usize, h: usize| {
                (
                    [next() * (w as f32 + 6.0) - 3.0, next() * (h as f32 + 6.0) - 3.0],
                    [next() * 3.0 - 1.5, next() * 3.0 - 1.5],
                )
            };
            let (ma, mb) = (pt(size_a.0, size_a.1), pt(size_b.0, size_b.1));
            let n = 1 + (next() * 40.0) as usize;
            let t = [0.0, 1.0, next()][case % 3];
            off += if case % 2 == 0 {
                avx2_span_matches::<3>(size_a, size_b, ma, mb, n, t)
            } else {
                avx2_span_matches::<4>(size_a, size_b, ma, mb, n, t)
            };
            total += n * (3 + case % 2);
        }
        assert!(off * 1000 < total, "{off} of {total} values differ by 1");
    }

    /// Every span length from 1 to 27 pixels (so every tail, of the short-tail path's one to
    /// four pixels and of full groups, after zero to three groups of the pipelined loop), with 3
    /// and 4 channels, inside and across the borders: the AVX2 kernel against the portable path.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_tails_match_the_portable_path() {
        if !avx2::detected() {
            return;
        }
        let maps = [
            (([3.3, 2.7], [0.9, 0.2]), ([5.1, 1.4], [1.1, -0.15])),
            (([-2.0, 7.5], [1.3, 0.4]), ([30.2, 20.9], [-0.7, 0.6])),
            (([12.6, -1.2], [-0.45, 1.05]), ([0.4, 0.6], [0.05, 0.02])),
        ];
        for n in 1..=27 {
            for (k, &(ma, mb)) in maps.iter().enumerate() {
                let t = [0.0, 0.37, 1.0][k];
                avx2_span_matches::<3>((34, 23), (29, 31), ma, mb, n, t);
                avx2_span_matches::<4>((34, 23), (29, 31), ma, mb, n, t);
            }
        }
    }

    /// Whole morphs with and without the AVX2 kernel: within 1 level and the same coverage;
    /// exact at t = 0 and t = 1 on smooth textures.
    #[test]
    fn simd_and_portable_morphs_agree() {
        let (ta, tb) = (texture(61, 47, 3, 5), texture(38, 52, 3, 6));
        let a = ImageRef::new("tex_a", &ta, 47, 61, 3).unwrap();
        let b = ImageRef::new("tex_b", &tb, 52, 38, 3).unwrap();
        let (uv_a, tris) = uv_grid(6, &[0.3, -0.8, 0.5, 0.9, -0.2, 0.7, -0.1]);
        let (uv_b, _) = uv_grid(6, &[-0.6, 0.1, 0.7, -0.4, 0.95]);
        // A chart over part of the texture only, so the fill runs too.
        let uv_b: Vec<[f32; 2]> = uv_b
            .iter()
            .map(|p| [0.1 + 0.8 * p[0], 0.05 + 0.9 * p[1]])
            .collect();
        for t in [0.0, 0.25, 0.5, 0.8, 1.0] {
            let fast = morph_checked(&a, &uv_a, &b, &uv_b, &tris, t, true).unwrap();
            let slow = morph_checked(&a, &uv_a, &b, &uv_b, &tris, t, false).unwrap();
            assert_eq!(fast.mask, slow.mask);
            assert!(fast.data.iter().zip(&slow.data).all(|(f, s)| f.abs_diff(*s) <= 1));
        }
        // The end points reproduce the inputs exactly, on smooth textures (as the Python tests
        // check; on this high-contrast one, the ~1/512-pixel vertex snapping can tip a rounding
        // either way, in the portable path too).
        let smooth = |w: usize, h: usize, seed: f32| -> Vec<u8> {
            (0..w * h * 3)
                .map(|i| {
                    let (x, y, c) = ((i / 3 % w) as f32, (i / 3 / w) as f32, (i % 3) as f32);
                    let v = (0.37 * x * (c + 1.0) + 0.23 * y + seed).sin() * (0.11 * y * (c + 2.0)).cos();
                    (127.0 + 120.0 * v) as u8
                })
                .collect()
        };
        let (sa, sb) = (smooth(61, 47, 0.0), smooth(38, 52, 5.0));
        let a = ImageRef::new("tex_a", &sa, 47, 61, 3).unwrap();
        let b = ImageRef::new("tex_b", &sb, 52, 38, 3).unwrap();
        assert_eq!(
            morph_checked(&a, &uv_a, &b, &uv_b, &tris, 0.0, true)
                .unwrap()
                .data,
            sa
        );
        assert_eq!(
            morph_checked(&a, &uv_a, &b, &uv_b, &tris, 1.0, true)
                .unwrap()
                .data,
            sb
        );
    }

    proptest! {
        /// Constant textures over random meshes: every pixel covered exactly once and constant.
        #[test]
        fn random_meshes_leave_no_seams(
            ja in proptest::collection::vec(-1.0f32..1.0, 12),
            jb in proptest::collection::vec(-1.0f32..1.0, 12),
            n in 2usize..7,
            t in 0.0f32..1.0,
        ) {
            let (uv_a, tris) = uv_grid(n, &ja);
            let (uv_b, _) = uv_grid(n, &jb);
            let (ta, tb) = (vec![40u8; 17 * 23 * 2], vec![240u8; 29 * 11 * 2]);
            let a = ImageRef::new("tex_a", &ta, 17, 23, 2).unwrap();
            let b = ImageRef::new("tex_b", &tb, 11, 29, 2).unwrap();
            let m = morph_texture(&a, &uv_a, &b, &uv_b, &tris, t).unwrap();
            let exact = (1.0 - t) * 40.0 + t * 240.0;
            prop_assert!(m.mask.iter().all(|&c| c == 1));
            // The blend rounds once, to nearest; where the exact value is a hair from a tie
            // (t = 0.6325: 166.5), the AVX2 path's fused multiply-add may round the other way
            // (its documented one level: see `avx2`), so a tie allows either neighbour.
            let tie = (exact.fract() - 0.5).abs() < 1e-3;
            let ok = |v: u8| v == to_u8(exact) || (tie && (f32::from(v) - exact).abs() <= 0.5 + 1e-3);
            prop_assert!(m.data.iter().all(|&v| ok(v)), "{:?} vs {}", &m.data[..4], exact);
            let mut count = vec![0u32; m.width * m.height];
            for tri in &tris {
                let pts = tri.map(|i| {
                    let uv = lerp2(uv_a[i as usize], uv_b[i as usize], t);
                    let (x, y) = uv_to_pixel(uv[0], uv[1], m.width, m.height);
                    [x, y]
                });
                if let Some(tri) = Triangle::new(pts) {
                    tri.for_each_pixel(&crate::raster::Clip::image(m.width, m.height), |x, y, _| count[y * m.width + x] += 1);
                }
            }
            prop_assert!(count.iter().all(|&c| c == 1));
        }

        /// Barycentric parity: a linear-ramp texture morphs to the ramp at the eq. 9 point.
        #[test]
        fn matches_the_same_barycentric_points(j in proptest::collection::vec(-1.0f32..1.0, 12), t in 0.0f32..1.0) {
            let (uv_a, tris) = uv_grid(3, &[]);
            let (uv_b, _) = uv_grid(3, &j);
            // Texture value = 10 + 8·column: bilinear reproduces it exactly inside the image.
            let (w, h) = (24, 20);
            let ramp: Vec<u8> = (0..w * h).map(|i| (10 + 8 * (i % w)) as u8).collect();
            let a = ImageRef::new("tex_a", &ramp, h, w, 1).unwrap();
            let m = morph_texture(&a, &uv_a, &a, &uv_b, &tris, t).unwrap();
            prop_assert_eq!((m.width, m.height), (w, h));
            for tri in &tris {
                let idx = tri.map(|i| i as usize);
                let mid = idx.map(|i| { let uv = lerp2(uv_a[i], uv_b[i], t); let (x, y) = uv_to_pixel(uv[0], uv[1], w, h); [x, y] });
                let xa = idx.map(|i| uv_a[i][0] * w as f32 - 0.5);
                let xb = idx.map(|i| uv_b[i][0] * w as f32 - 0.5);
                if let Some(rt) = Triangle::new(mid) {
                    rt.for_each_pixel(&crate::raster::Clip::image(w, h), |x, y, bary| {
                        let col = |xs: [f32; 3]| (bary[0] * xs[0] + bary[1] * xs[1] + bary[2] * xs[2]).clamp(0.0, (w - 1) as f32);
                        let want = (1.0 - t) * (10.0 + 8.0 * col(xa)) + t * (10.0 + 8.0 * col(xb));
                        let got = f32::from(m.data[y * w + x]);
                        assert!((got - want).abs() <= 0.6, "({x}, {y}): {got} vs {want}");
                    });
                }
            }
        }
    }
}
