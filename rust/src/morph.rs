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
use crate::image::{ImageRef, MAX_CHANNELS, to_u8, uv_to_pixel};
use crate::raster::{Span, Triangle};
use crate::warp::{
    Prepared, Rendered, Scratch, check_points, check_triangles, raster_bands, sample_span, span_is_interior,
    span_map,
};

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

    let width = morph_size(a.width(), b.width(), t);
    let height = morph_size(a.height(), b.height(), t);
    let to_px = |uv: [f32; 2], w: usize, h: usize| {
        let (x, y) = uv_to_pixel(uv[0], uv[1], w, h);
        [x, y]
    };
    let prepared: Vec<Prepared<MorphTri>> = tris
        .iter()
        .filter_map(|tri| {
            let idx = tri.map(|i| i as usize);
            let mid = idx.map(|i| to_px(lerp2(uv_a[i], uv_b[i], t), width, height));
            let pa = idx.map(|i| to_px(uv_a[i], a.width(), a.height()));
            let pb = idx.map(|i| to_px(uv_b[i], b.width(), b.height()));
            Triangle::new(mid).map(|tri| Prepared {
                tri,
                payload: MorphTri { a: pa, b: pb },
            })
        })
        .collect();
    let k = Kernel {
        a,
        b,
        t,
        width,
        height,
    };
    Ok(match a.channels() {
        1 => k.run::<1>(&prepared),
        2 => k.run::<2>(&prepared),
        3 => k.run::<3>(&prepared),
        _ => k.run::<MAX_CHANNELS>(&prepared),
    })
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
}

impl Kernel<'_, '_> {
    fn run<const C: usize>(&self, prepared: &[Prepared<MorphTri>]) -> Rendered {
        let (a, b, t) = (self.a, self.b, self.t);
        let s = 1.0 - t;
        let shade = |span: &Span, p: &MorphTri, row: &mut [u8], scratch: &mut Scratch| {
            let (a0, da) = span_map(span, &p.a);
            let (b0, db) = span_map(span, &p.b);
            let n = span.x_end - span.x_start;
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
        // Outside the charts: cross-dissolve at the same normalized position.
        let (w, h) = (self.width as f32, self.height as f32);
        let fill = |x: usize, y: usize, px: &mut [u8]| {
            let u = (x as f32 + 0.5) / w;
            let v = (y as f32 + 0.5) / h;
            let (xa, ya) = uv_to_pixel(u, v, a.width(), a.height());
            let (xb, yb) = uv_to_pixel(u, v, b.width(), b.height());
            let ca = a.sample_bilinear_n::<C>(xa, ya);
            let cb = b.sample_bilinear_n::<C>(xb, yb);
            for ((o, va), vb) in px.iter_mut().zip(ca).zip(cb) {
                *o = to_u8(s * va + t * vb);
            }
        };
        raster_bands(self.width, self.height, C, prepared, shade, fill)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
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
            let want = to_u8((1.0 - t) * 40.0 + t * 240.0);
            prop_assert!(m.mask.iter().all(|&c| c == 1));
            prop_assert!(m.data.iter().all(|&v| v == want));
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
