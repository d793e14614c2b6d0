//! The texels of a texture atlas as points of its mesh: for each texel the triangle of the uv
//! layout under its centre and the centre's barycentric weights in it (Python:
//! `facers.texture.raster.texel_raster`).
//!
//! **Coverage** is the renderer's ([`crate::render::triangle_ids`]): the uv triangles are drawn
//! as a mesh whose corner `k` of triangle `i` lies at the texel position of its uv
//! (`uv · (width, height) − 0.5`: texel centres at integers) at depth `i + 1`, through an
//! orthographic camera of the texture's size. So a texel belongs to exactly the triangle a
//! render of that mesh shows there (the rasterizer's top-left rule, as the warps that fill the
//! texture use; where triangles overlap, the earliest).
//!
//! **Weights** are computed in float64 from the texel centre and the uv triangle's corners
//! (`uv · size − 0.5`), as `l1 = (v2 × v1) / (v0 × v1)`, `l2 = (v0 × v2) / (v0 × v1)` with
//! `v0 = b − a`, `v1 = c − a`, `v2 = p − a` (a denominator below `1e-12` in magnitude taken as
//! `1e-12`), then `(1 − l1 − l2, l1, l2)` clamped to `[0, 1]`, divided by their sum (at least
//! `1e-12`) and rounded to float32: operation for operation what the numpy formulation does,
//! so both give the same bits.

use rayon::prelude::*;

use crate::error::{CoreError, Result, check_finite_f32, check_indices, rows_of};
use crate::image::check_output_size;
use crate::mem;
use crate::render::{self, Camera, Mesh, NO_TRIANGLE, Projection};

/// Most triangles a layout may have: three corners each are indexed by `u32`.
pub const MAX_LAYOUT_TRIANGLES: usize = (u32::MAX / 3) as usize;

/// The covered texels of a layout at one size, in row-major order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Texels {
    /// Each covered texel's flat index (`row · width + col`), ascending.
    pub flat: Vec<i64>,
    /// The uv triangle under it.
    pub triangle: Vec<i32>,
    /// That triangle's three rows of the uv table.
    pub rows: Vec<[i32; 3]>,
    /// The texel centre's barycentric weights in it.
    pub bary: Vec<[f32; 3]>,
}

/// The texels of the layout `uv` (`2·M` values, in `[0, 1]` typically; any finite value) with
/// per-corner rows `uv_triangles` (`3·T` values below `M`) in a `width × height` texture (see the
/// module docs).
///
/// Errors: `uv` not pairs or not finite, `uv_triangles` not triples, an index outside `uv` or
/// more than [`MAX_LAYOUT_TRIANGLES`]; `width`/`height` zero or beyond the output limit; and
/// allocation failures (`Size`).
pub fn texel_raster(uv: &[f32], uv_triangles: &[u32], width: usize, height: usize) -> Result<Texels> {
    if !uv.len().is_multiple_of(2) {
        return Err(CoreError::value("uv", "length is not a multiple of 2"));
    }
    if !uv_triangles.len().is_multiple_of(3) {
        return Err(CoreError::value("uv_triangles", "length is not a multiple of 3"));
    }
    if width == 0 || height == 0 {
        return Err(CoreError::value(
            "size",
            format!("expected a positive width and height, got {width} x {height}"),
        ));
    }
    check_output_size("size", "a texture", width, height, 4)?;
    check_finite_f32("uv", uv)?;
    let m = uv.len() / 2;
    check_indices("uv_triangles", uv_triangles, m, "texture coordinates")?;
    let t = uv_triangles.len() / 3;
    if t > MAX_LAYOUT_TRIANGLES {
        return Err(CoreError::value(
            "uv_triangles",
            format!("more than {MAX_LAYOUT_TRIANGLES} triangles"),
        ));
    }
    if t == 0 {
        return Ok(Texels::default());
    }
    let (fw, fh) = (width as f64, height as f64);
    let px: Vec<[f64; 2]> = mem::par_collect(
        "uv",
        "the texel positions",
        uv.par_chunks_exact(2)
            .map(|p| [f64::from(p[0]) * fw - 0.5, f64::from(p[1]) * fh - 0.5]),
    )?;
    // One vertex per corner at the triangle's depth (index + 1); the corners in order.
    let mut corners: Vec<f32> = mem::zeroed("uv_triangles", "the layout's corners", 9 * t)?;
    corners
        .par_chunks_exact_mut(9)
        .zip(uv_triangles.par_chunks_exact(3))
        .enumerate()
        .for_each(|(i, (out, tri))| {
            let depth = (i as f64 + 1.0) as f32;
            for (k, &r) in tri.iter().enumerate() {
                let p = px[r as usize];
                out[3 * k] = p[0] as f32;
                out[3 * k + 1] = p[1] as f32;
                out[3 * k + 2] = depth;
            }
        });
    let order: Vec<u32> = mem::par_collect(
        "uv_triangles",
        "the layout's corner indices",
        (0..3 * t as u32).into_par_iter(),
    )?;
    let camera = Camera {
        rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        translation: [0.0; 3],
        focal: 1.0,
        principal: [0.0; 2],
        width,
        height,
        projection: Projection::Orthographic,
    };
    let mesh = Mesh {
        vertices: &corners,
        triangles: &order,
        normals: None,
    };
    let ids = render::triangle_ids(&mesh, &camera)?;
    drop(corners);
    drop(order);
    let k = ids.par_iter().filter(|&&id| id != NO_TRIANGLE).count();
    let mut flat: Vec<i64> = mem::with_capacity("size", "the covered texels", k)?;
    flat.extend(
        ids.iter()
            .enumerate()
            .filter(|&(_, &id)| id != NO_TRIANGLE)
            .map(|(i, _)| i as i64),
    );
    let mut out = Texels {
        triangle: mem::filled("size", "the texels' triangles", k, 0)?,
        rows: mem::filled("size", "the texels' corners", k, [0; 3])?,
        bary: mem::filled("size", "the texels' weights", k, [0.0; 3])?,
        flat,
    };
    out.triangle
        .par_iter_mut()
        .zip(out.rows.par_iter_mut())
        .zip(out.bary.par_iter_mut())
        .zip(out.flat.par_iter())
        .for_each(|(((tri, rows), bary), &f)| {
            // Below `t` ≤ MAX_LAYOUT_TRIANGLES < i32::MAX, and rows below `m`, checked above.
            let i = ids[f as usize] as usize;
            let r = [
                uv_triangles[3 * i],
                uv_triangles[3 * i + 1],
                uv_triangles[3 * i + 2],
            ];
            let col = (f as usize % width) as f64;
            let row = (f as usize / width) as f64;
            *tri = i as i32;
            *rows = r.map(|x| x as i32);
            *bary = weights(
                px[r[0] as usize],
                px[r[1] as usize],
                px[r[2] as usize],
                [col, row],
            );
        });
    Ok(out)
}

/// Texels per parallel task of [`interpolate`].
const INTERPOLATE_TEXELS: usize = 8192;

/// Per-row values of the uv table (`M` rows of `channels` float32) interpolated at texels whose
/// triangles' rows are `rows` (`K` triples below `M`) with weights `bary`: `(K, channels)`
/// float32, `v[r0]·b0 + v[r1]·b1 + v[r2]·b2` summed left to right in float32 (each product
/// rounded, no fused multiply-add): the same bits as numpy's corner-by-corner formulation
/// (`facers.texture.raster.TexelRaster.interpolate`), in one parallel pass.
///
/// Errors: `values` not a multiple of `channels` long or `channels` 0, `bary` of another
/// length than `rows`, a row outside the table ([`CoreError`] naming the argument).
pub fn interpolate(
    values: &[f32],
    channels: usize,
    rows: &[[i32; 3]],
    bary: &[[f32; 3]],
) -> Result<Vec<f32>> {
    let c = channels;
    let m = rows_of("values", values, c)?;
    if bary.len() != rows.len() {
        return Err(CoreError::shape(
            "bary",
            format!("({}, 3), one row per texel", rows.len()),
            &[bary.len(), 3],
        ));
    }
    check_indices("rows", rows.as_flattened(), m, "values")?;
    let mut out = mem::zeroed::<f32>("values", "the interpolated texels", rows.len() * c)?;
    out.par_chunks_mut(INTERPOLATE_TEXELS * c)
        .zip(rows.par_chunks(INTERPOLATE_TEXELS))
        .zip(bary.par_chunks(INTERPOLATE_TEXELS))
        .for_each(|((o, r), b)| match c {
            1 => interpolate_run::<1>(values, r, b, o),
            3 => interpolate_run::<3>(values, r, b, o),
            _ => {
                for ((o, r), b) in o.chunks_exact_mut(c).zip(r).zip(b) {
                    let (v0, v1, v2) = (r[0] as usize * c, r[1] as usize * c, r[2] as usize * c);
                    for (k, x) in o.iter_mut().enumerate() {
                        let mut acc = values[v0 + k] * b[0];
                        acc += values[v1 + k] * b[1];
                        acc += values[v2 + k] * b[2];
                        *x = acc;
                    }
                }
            }
        });
    Ok(out)
}

#[inline(always)]
fn interpolate_run<const C: usize>(values: &[f32], rows: &[[i32; 3]], bary: &[[f32; 3]], out: &mut [f32]) {
    for ((o, r), b) in out.chunks_exact_mut(C).zip(rows).zip(bary) {
        let (v0, v1, v2) = (r[0] as usize * C, r[1] as usize * C, r[2] as usize * C);
        for k in 0..C {
            let mut acc = values[v0 + k] * b[0];
            acc += values[v1 + k] * b[1];
            acc += values[v2 + k] * b[2];
            o[k] = acc;
        }
    }
}

/// The barycentric weights of `p` in the triangle `a b c` (module docs), float32.
#[inline]
fn weights(a: [f64; 2], b: [f64; 2], c: [f64; 2], p: [f64; 2]) -> [f32; 3] {
    let v0 = [b[0] - a[0], b[1] - a[1]];
    let v1 = [c[0] - a[0], c[1] - a[1]];
    let v2 = [p[0] - a[0], p[1] - a[1]];
    let den = v0[0] * v1[1] - v1[0] * v0[1];
    let den = if den.abs() < 1e-12 { 1e-12 } else { den };
    let l1 = (v2[0] * v1[1] - v1[0] * v2[1]) / den;
    let l2 = (v0[0] * v2[1] - v2[0] * v0[1]) / den;
    let w = [1.0 - l1 - l2, l1, l2].map(|x: f64| x.clamp(0.0, 1.0));
    let sum = (w[0] + w[1] + w[2]).max(1e-12);
    w.map(|x| (x / sum) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The interpolation sums corner by corner, left to right, in float32.
    #[test]
    fn interpolate_sums_the_corners_in_order() {
        let values = [1.0f32, 10.0, 0.1, 20.0, 1e-3, 30.0, 7.0, 40.0];
        let rows = [[0, 1, 2], [3, 0, 1], [2, 2, 2]];
        let bary = [
            [0.2f32, 0.3, 0.5],
            [1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0],
            [0.7, 0.2, 0.1],
        ];
        let got = interpolate(&values, 2, &rows, &bary).unwrap();
        for (t, (r, b)) in rows.iter().zip(&bary).enumerate() {
            for k in 0..2 {
                let want = values[r[0] as usize * 2 + k] * b[0]
                    + values[r[1] as usize * 2 + k] * b[1]
                    + values[r[2] as usize * 2 + k] * b[2];
                assert_eq!(got[t * 2 + k].to_bits(), want.to_bits());
            }
        }
        let got3 = interpolate(&values[..6], 3, &[[0, 1, 1]], &[[0.5, 0.25, 0.25]]).unwrap();
        assert_eq!(
            got3,
            vec![
                0.5 * 1.0 + 0.25 * 20.0 + 0.25 * 20.0,
                5.0 + 0.25 * 1e-3 + 0.25 * 1e-3,
                0.05 + 7.5 + 7.5
            ]
        );
        assert!(interpolate(&values, 2, &[[0, 1, 4]], &[[1.0, 0.0, 0.0]]).is_err());
        assert!(interpolate(&values, 2, &[[0, -1, 1]], &[[1.0, 0.0, 0.0]]).is_err());
        assert!(interpolate(&values, 3, &rows, &bary).is_err());
        assert!(interpolate(&values, 2, &rows, &bary[..2]).is_err());
    }

    /// Two triangles tiling the unit square: every texel of a 4 × 4 texture is covered once,
    /// and its weights reproduce its centre.
    #[test]
    fn a_square_is_covered_once() {
        let uv = [0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0];
        let tris = [0, 1, 2, 0, 2, 3];
        let got = texel_raster(&uv, &tris, 4, 4).unwrap();
        assert!(got.flat.len() >= 9 && got.flat.len() <= 16);
        assert!(got.flat.windows(2).all(|w| w[0] < w[1]));
        for ((&f, &i), b) in got.flat.iter().zip(&got.triangle).zip(&got.bary) {
            let (col, row) = ((f % 4) as f64, (f / 4) as f64);
            let r = &tris[3 * i as usize..3 * i as usize + 3];
            let corner = |k: usize| {
                let j = r[k] as usize;
                [uv[2 * j] as f64 * 4.0 - 0.5, uv[2 * j + 1] as f64 * 4.0 - 0.5]
            };
            let x: f64 = (0..3).map(|k| f64::from(b[k]) * corner(k)[0]).sum();
            let y: f64 = (0..3).map(|k| f64::from(b[k]) * corner(k)[1]).sum();
            assert!(
                (x - col).abs() < 1e-5 && (y - row).abs() < 1e-5,
                "{x} {y} vs {col} {row}"
            );
        }
    }

    #[test]
    fn bad_input_is_an_error() {
        let uv = [0.0, 0.0, 1.0, 0.0, 1.0, 1.0];
        assert!(texel_raster(&uv, &[0, 1, 3], 4, 4).is_err());
        assert!(texel_raster(&uv[..5], &[0, 1, 2], 4, 4).is_err());
        assert!(texel_raster(&[0.0, f32::NAN, 1.0, 0.0, 1.0, 1.0], &[0, 1, 2], 4, 4).is_err());
        assert!(texel_raster(&uv, &[0, 1, 2], 0, 4).is_err());
        assert!(texel_raster(&uv, &[0, 1], 4, 4).is_err());
        assert!(texel_raster(&uv, &[0, 1, 2], 1 << 20, 4).is_err());
        assert_eq!(texel_raster(&uv, &[], 4, 4).unwrap(), Texels::default());
    }
}
