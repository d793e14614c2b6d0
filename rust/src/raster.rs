//! The one triangle rasterizer behind texture morphing, image warps and preview rendering.
//!
//! Vertices are snapped to a fixed-point grid of 1/256 pixel and edge functions are evaluated
//! exactly in `i64`, so a shared edge evaluates to exactly opposite values in its two triangles.
//! With the fill rule below, triangles that share an edge neither leave a gap between them nor
//! cover a pixel twice, and a pixel centre on a shared vertex belongs to exactly one triangle of
//! the fan around it.
//!
//! **Fill rule.** A pixel (centre at integer coordinates, see [`crate::image`]) belongs to a
//! triangle if the centre nudged by an infinitesimal `(+1, +η)` (right, and a little down) lies
//! strictly inside: the usual top-left rule. For an edge `a → b` of a positively oriented
//! triangle (x right, y down), a centre exactly on the edge is kept when `b.y < a.y`, or when the
//! edge is horizontal with `b.x > a.x`. As a consistent symbolic perturbation of the point, it
//! assigns every centre to exactly one triangle of any partition.
//!
//! Work is handed out row by row as [`Span`]s, so callers interpolate attributes linearly along a
//! row and can split the image into row bands for parallel work: a band touches only its rows.
//! Small triangles (at most [`BOX_LANES`] pixels a side) can instead be scanned over their
//! bounding box, a row of eight pixels at a time ([`BoxScan`]), for callers with vector code.

/// Sub-pixel precision of the snapped vertex coordinates, in bits.
pub const SUBPIXEL_BITS: u32 = 8;
const ONE: i64 = 1 << SUBPIXEL_BITS;

/// The rasterizer's range: vertices are snapped only within this distance of the origin along
/// each axis (in pixels); beyond it the exact `i64` edge functions could overflow. A triangle
/// with a vertex outside (but finite) is first clipped to the range by [`clip_to_range`], so it
/// is drawn where it crosses the image rather than dropped.
pub const MAX_COORD: f32 = (1u32 << 20) as f32;

/// A half-open rectangle of pixels `[x0, x1) × [y0, y1)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Clip {
    /// First column.
    pub x0: usize,
    /// First row.
    pub y0: usize,
    /// One past the last column.
    pub x1: usize,
    /// One past the last row.
    pub y1: usize,
}

impl Clip {
    /// The whole `width × height` image.
    pub fn image(width: usize, height: usize) -> Self {
        Clip {
            x0: 0,
            y0: 0,
            x1: width,
            y1: height,
        }
    }

    /// Rows `[y0, y1)` of a `width`-wide image.
    pub fn rows(width: usize, y0: usize, y1: usize) -> Self {
        Clip {
            x0: 0,
            y0,
            x1: width,
            y1,
        }
    }
}

/// The pixels of one row that a triangle covers: columns `[x_start, x_end)` of row `y`, with the
/// barycentric weights of the triangle's vertices (in the caller's order) at `x_start` and their
/// change per pixel. The weights at column `x` are `bary[k] + (x − x_start)·dbary_dx[k]`; they sum
/// to 1 up to rounding.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Span {
    /// Row.
    pub y: usize,
    /// First covered column.
    pub x_start: usize,
    /// One past the last covered column.
    pub x_end: usize,
    /// Barycentric weights at `x_start`.
    pub bary: [f32; 3],
    /// Change of the weights per pixel along the row.
    pub dbary_dx: [f32; 3],
}

impl Span {
    /// Barycentric weights at column `x` of the span.
    #[inline]
    pub fn bary_at(&self, x: usize) -> [f32; 3] {
        let k = (x - self.x_start) as f32;
        [
            self.bary[0] + k * self.dbary_dx[0],
            self.bary[1] + k * self.dbary_dx[1],
            self.bary[2] + k * self.dbary_dx[2],
        ]
    }
}

/// Width of the window of a [`BoxScan`], in pixels.
pub const BOX_LANES: usize = 8;

/// A small triangle's box scan ([`Triangle::box_scan`]): rows `y .. y + rows`, each a window of
/// [`BOX_LANES`] pixels from column `x0`, of which lanes `lanes[0] ..= lanes[1]` lie in the
/// triangle's box and `clip`.
///
/// The same exact edge functions and fill rule as [`Triangle::for_each_pixel_in_box`], in `i32`
/// lanes (exact: the vertices lie within a pixel of a box of at most eight pixels a side, so
/// over the window every `|E_k|` stays below 2^24): lane `l` of row `r` covers its pixel when
/// `E_k = edge[k] + l·step_x[k] + r·step_y[k] ≥ thresh[k]` for every `k`. There the
/// barycentric weight of the caller's vertex `k` is `E_k as f32 · inv_area` (one rounding of an
/// exact product). [`BoxScan::for_each_covered`] walks it lane by lane; vector code may use the
/// fields directly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxScan {
    /// First row.
    pub y: usize,
    /// Number of rows.
    pub rows: usize,
    /// Column of lane 0.
    pub x0: usize,
    /// First and last lane inside the box and the clip.
    pub lanes: [u32; 2],
    /// `edge[k]`: the edge function opposite the caller's vertex `k` at lane 0 of the first
    /// row, in fixed-point units squared.
    pub edge: [i32; 3],
    /// Its change per lane (one pixel to the right).
    pub step_x: [i32; 3],
    /// Its change per row.
    pub step_y: [i32; 3],
    /// 1 where the fill rule excludes a pixel centre on edge `k`, else 0.
    pub thresh: [i32; 3],
    /// `1 / (twice the area)`, rounded to `f32`.
    pub inv_area: f32,
}

impl BoxScan {
    /// Calls `f(r, l, bary)` for each pixel the triangle covers, row `r` (from `y`) and lane
    /// `l` (from `x0`), with the weights of the caller's vertices there: the scan lane by lane,
    /// computing the weights only where covered (what vector code computes for all lanes).
    #[inline(always)]
    pub fn for_each_covered(&self, mut f: impl FnMut(usize, usize, [f32; 3])) {
        let [lo, hi] = self.lanes.map(|l| l as usize);
        let mut row: [i32; 3] = std::array::from_fn(|k| self.edge[k] + lo as i32 * self.step_x[k]);
        for r in 0..self.rows {
            let mut e = row;
            for l in lo..=hi {
                if e[0] >= self.thresh[0] && e[1] >= self.thresh[1] && e[2] >= self.thresh[2] {
                    f(r, l, e.map(|v| v as f32 * self.inv_area));
                }
                for (v, s) in e.iter_mut().zip(self.step_x) {
                    *v += s;
                }
            }
            for (v, s) in row.iter_mut().zip(self.step_y) {
                *v += s;
            }
        }
    }
}

/// A point snapped to the fixed-point grid of [`SUBPIXEL_BITS`], as [`Triangle::new`] snaps
/// its vertices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Snapped([i32; 2]);

impl Snapped {
    /// Snaps pixel coordinates `p`; `None` if one is non-finite or beyond [`MAX_COORD`].
    #[inline]
    pub fn new(p: [f32; 2]) -> Option<Snapped> {
        Self::new_f64([f64::from(p[0]), f64::from(p[1])])
    }

    /// [`Snapped::new`] of float64 coordinates (the same rounding).
    #[inline]
    pub fn new_f64(p: [f64; 2]) -> Option<Snapped> {
        let mut v = [0i32; 2];
        for (d, &c) in v.iter_mut().zip(&p) {
            if !c.is_finite() || c.abs() > f64::from(MAX_COORD) {
                return None;
            }
            // Round half away from zero, as `f64::round`, without its libm call on baseline
            // x86-64: for an f32 `c`, `c·256` and `± 0.5` are exact in f64 for |c| ≤ MAX_COORD;
            // the result fits in i32 (|c·256| ≤ 2^28).
            let scaled = c * ONE as f64;
            *d = (scaled + 0.5f64.copysign(scaled)) as i32;
        }
        Some(Snapped(v))
    }
}

/// A vertex of a triangle clipped by [`clip_to_range`]: its pixel coordinates, its barycentric
/// weights in the triangle (in the caller's vertex order), and which of the triangle's own
/// vertices it is, if it is one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClipVertex {
    /// Pixel coordinates, within [`MAX_COORD`] on both axes.
    pub p: [f64; 2],
    /// Barycentric weights of the triangle's vertices (they sum to 1).
    pub bary: [f64; 3],
    /// `Some(k)` for the triangle's vertex `k` itself, `None` for a point on an edge.
    pub corner: Option<usize>,
}

/// The convex polygon (at most 7 vertices, in the triangle's order) of a triangle clipped to
/// the rasterizer's range, `|x|, |y| ≤ MAX_COORD`.
#[derive(Debug, Clone, Copy)]
pub struct Clipped {
    verts: [ClipVertex; 9],
    len: usize,
}

impl Clipped {
    /// The polygon's vertices.
    pub fn vertices(&self) -> &[ClipVertex] {
        &self.verts[..self.len]
    }

    /// The polygon as a fan of triangles from its first vertex.
    pub fn fan(&self) -> impl Iterator<Item = [ClipVertex; 3]> + '_ {
        let v = self.vertices();
        (1..v.len().saturating_sub(1)).map(move |i| [v[0], v[i], v[i + 1]])
    }
}

/// Clips the triangle with pixel-coordinate vertices `pts` (finite, any magnitude) to the
/// rasterizer's range (Sutherland–Hodgman against the four lines `x, y = ±MAX_COORD`), for
/// triangles with a vertex [`Snapped::new`] refuses. The range lies far outside every image
/// ([`crate::image::MAX_OUTPUT_SIDE`]), so the clipped polygon covers the same pixels.
///
/// Watertight: a point where an edge crosses a line is computed from the edge's inside end
/// towards its outside end, so the two triangles sharing an edge compute it bit for bit alike;
/// vertices inside the range are kept as they are (`corner`), so callers can reuse their
/// snapped positions; edges between them are never cut.
pub fn clip_to_range(pts: [[f64; 2]; 3]) -> Clipped {
    const E: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let limit = f64::from(MAX_COORD);
    let empty = ClipVertex {
        p: [0.0; 2],
        bary: [0.0; 3],
        corner: None,
    };
    let mut poly = Clipped {
        verts: [empty; 9],
        len: 3,
    };
    for k in 0..3 {
        poly.verts[k] = ClipVertex {
            p: pts[k],
            bary: E[k],
            corner: Some(k),
        };
    }
    // The four half-planes `sign·p[axis] ≤ limit`.
    for (axis, sign) in [(0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0)] {
        let inside = |v: &ClipVertex| sign * v.p[axis] <= limit;
        let mut out = Clipped {
            verts: [empty; 9],
            len: 0,
        };
        let n = poly.len;
        for i in 0..n {
            let (a, b) = (poly.verts[i], poly.verts[(i + 1) % n]);
            if inside(&a) {
                out.verts[out.len] = a;
                out.len += 1;
            }
            if inside(&a) != inside(&b) {
                let (from, to) = if inside(&a) { (a, b) } else { (b, a) };
                let s = (sign * limit - from.p[axis]) / (to.p[axis] - from.p[axis]);
                let mut p = [0.0; 2];
                for (d, c) in p.iter_mut().enumerate() {
                    *c = from.p[d] + s * (to.p[d] - from.p[d]);
                }
                p[axis] = sign * limit;
                let bary = std::array::from_fn(|k| from.bary[k] + s * (to.bary[k] - from.bary[k]));
                out.verts[out.len] = ClipVertex {
                    p,
                    bary,
                    corner: None,
                };
                out.len += 1;
            }
        }
        poly = out;
        if poly.len < 3 {
            poly.len = 0;
            return poly;
        }
    }
    // An intersection's other coordinate can round past the range by an ulp.
    for v in &mut poly.verts[..poly.len] {
        if v.corner.is_none() {
            v.p = v.p.map(|c| c.clamp(-limit, limit));
        }
    }
    poly
}

/// A triangle prepared for rasterization.
#[derive(Debug, Clone)]
pub struct Triangle {
    /// Snapped vertices (|coordinate| ≤ 2^28 units), reordered so that the orientation is
    /// positive: the caller's order, or with vertices 1 and 2 swapped.
    v: [[i32; 2]; 3],
    /// Twice the area, in fixed-point units squared (> 0).
    area2: i64,
    /// Whether the caller's order had positive orientation (x right, y down: clockwise on screen).
    positive: bool,
    /// Inclusive bounding box of the pixel centres the triangle may cover.
    px_min: i32,
    px_max: i32,
    py_min: i32,
    py_max: i32,
}

#[inline]
fn floor_div(a: i64, b: i64) -> i64 {
    a.div_euclid(b)
}

#[inline]
fn ceil_div(a: i64, b: i64) -> i64 {
    -(-a).div_euclid(b)
}

/// `max(0, ceil(a / b))` for `b > 0`, exact, given `recip` ≈ 1/b; any value above `n` is
/// returned as `n + 1` (the callers need the bound only within a row of `n + 1` pixels).
#[inline(always)]
fn ceil_quotient(a: i64, b: i64, recip: f64, n: i64) -> i64 {
    if a <= 0 {
        return 0;
    }
    // The estimate's relative error is a few ulps, so below n + 2 it is off by at most one.
    let est = a as f64 * recip;
    if est > (n + 2) as f64 {
        return n + 1;
    }
    let mut q = est as i64;
    if q * b < a {
        q += 1;
    } else if q > 0 && (q - 1) * b >= a {
        q -= 1;
    }
    q.min(n + 1)
}

/// `min(n, floor(a / b))` for `b > 0`, exact, given `recip` ≈ 1/b; any negative value is
/// returned as −1 (the row is then empty).
#[inline(always)]
fn floor_quotient(a: i64, b: i64, recip: f64, n: i64) -> i64 {
    if a < 0 {
        return -1;
    }
    let est = a as f64 * recip;
    if est > (n + 2) as f64 {
        return n;
    }
    let mut q = est as i64;
    if q * b > a {
        q -= 1;
    } else if (q + 1) * b <= a {
        q += 1;
    }
    q.min(n)
}

impl Triangle {
    /// Prepares the triangle with pixel-coordinate vertices `pts`. Returns `None` for a triangle
    /// that covers no area after snapping, or that has a non-finite vertex or one beyond
    /// [`MAX_COORD`].
    pub fn new(pts: [[f32; 2]; 3]) -> Option<Self> {
        Self::from_snapped([
            Snapped::new(pts[0])?,
            Snapped::new(pts[1])?,
            Snapped::new(pts[2])?,
        ])
    }

    /// [`Triangle::new`] from vertices already snapped (the same triangle): for meshes, whose
    /// vertices are shared by several triangles.
    pub fn from_snapped(pts: [Snapped; 3]) -> Option<Self> {
        let v = pts.map(|p| p.0.map(i64::from));
        let cross = (v[1][0] - v[0][0]) * (v[2][1] - v[0][1]) - (v[1][1] - v[0][1]) * (v[2][0] - v[0][0]);
        if cross == 0 {
            return None;
        }
        let positive = cross > 0;
        // Normalized order: the caller's, or with vertices 1 and 2 swapped (`caller_index`).
        let v = if positive { v } else { [v[0], v[2], v[1]] };
        let min_x = v.iter().map(|p| p[0]).min().unwrap_or(0);
        let max_x = v.iter().map(|p| p[0]).max().unwrap_or(0);
        let min_y = v.iter().map(|p| p[1]).min().unwrap_or(0);
        let max_y = v.iter().map(|p| p[1]).max().unwrap_or(0);
        Some(Triangle {
            v: v.map(|p| p.map(|c| c as i32)),
            area2: cross.abs(),
            positive,
            px_min: ceil_div(min_x, ONE) as i32,
            px_max: floor_div(max_x, ONE) as i32,
            py_min: ceil_div(min_y, ONE) as i32,
            py_max: floor_div(max_y, ONE) as i32,
        })
    }

    /// Whether the caller's vertex order is positively oriented in image coordinates (x right,
    /// y down), i.e. clockwise as seen on screen.
    pub fn is_positive(&self) -> bool {
        self.positive
    }

    /// Twice the (unsigned) area in square pixels, after snapping.
    pub fn area2_pixels(&self) -> f64 {
        self.area2 as f64 / (ONE * ONE) as f64
    }

    /// The rows `[first, last]` (inclusive) the triangle may cover, or `None` if it lies above
    /// row 0 entirely.
    pub fn row_range(&self) -> Option<(usize, usize)> {
        if self.py_max < 0 || self.py_min > self.py_max {
            return None;
        }
        Some((self.py_min.max(0) as usize, self.py_max as usize))
    }

    /// The columns `[first, last]` (inclusive) the triangle may cover, clamped below at 0, or
    /// `None` if it lies left of column 0 entirely.
    pub fn col_range(&self) -> Option<(usize, usize)> {
        if self.px_max < 0 || self.px_min > self.px_max {
            return None;
        }
        Some((self.px_min.max(0) as usize, self.px_max as usize))
    }

    /// Normalized vertex `k`, in fixed-point units.
    #[inline(always)]
    fn vertex(&self, k: usize) -> [i64; 2] {
        self.v[k].map(i64::from)
    }

    /// The caller's index of normalized vertex `k`.
    #[inline(always)]
    fn caller_index(&self, k: usize) -> usize {
        if self.positive || k == 0 { k } else { 3 - k }
    }

    /// Per-vertex values in normalized order to the caller's order: `out[caller_index(k)] =
    /// e[k]`.
    #[inline(always)]
    fn unpermute(&self, e: [f32; 3]) -> [f32; 3] {
        if self.positive { e } else { [e[0], e[2], e[1]] }
    }

    /// Calls `f` once for each row of `clip` that the triangle covers, top to bottom.
    pub fn for_each_span(&self, clip: &Clip, mut f: impl FnMut(Span)) {
        let x_lo = i64::from(self.px_min).max(clip.x0 as i64);
        let x_hi = i64::from(self.px_max).min(clip.x1 as i64 - 1);
        let y_lo = i64::from(self.py_min).max(clip.y0 as i64);
        let y_hi = i64::from(self.py_max).min(clip.y1 as i64 - 1);
        if x_lo > x_hi || y_lo > y_hi {
            return;
        }
        let n = x_hi - x_lo; // last pixel offset in the row
        // Edge k runs from v[k+1] to v[k+2] and is opposite vertex k.
        let mut dx = [0i64; 3];
        let mut dy = [0i64; 3];
        let mut thresh = [0i64; 3];
        let mut e_row = [0i64; 3];
        let px = x_lo * ONE;
        let py = y_lo * ONE;
        for k in 0..3 {
            let a = self.vertex((k + 1) % 3);
            let b = self.vertex((k + 2) % 3);
            dx[k] = b[0] - a[0];
            dy[k] = b[1] - a[1];
            let owned = dy[k] < 0 || (dy[k] == 0 && dx[k] > 0);
            thresh[k] = if owned { 0 } else { 1 };
            e_row[k] = dx[k] * (py - a[1]) - dy[k] * (px - a[0]);
        }
        let inv_area = 1.0 / self.area2 as f64;
        let mut dbary_dx = [0f32; 3];
        for k in 0..3 {
            dbary_dx[self.caller_index(k)] = (-dy[k] * ONE) as f64 as f32 * inv_area as f32;
        }
        // Per edge, the reciprocal of |change of E_k per pixel|: each row's bounds are then a
        // multiply and an exact correction instead of an i64 division (which took most of the
        // time of small triangles, a few pixels a row).
        let recip: [f64; 3] = std::array::from_fn(|k| 1.0 / (dy[k] * ONE).abs().max(1) as f64);
        for y in y_lo..=y_hi {
            let mut lo = 0i64;
            let mut hi = n;
            for k in 0..3 {
                let s = -dy[k] * ONE; // change of E_k per pixel to the right
                let e0 = e_row[k];
                if s > 0 {
                    // First i with e0 + s·i ≥ thresh.
                    lo = lo.max(ceil_quotient(thresh[k] - e0, s, recip[k], n));
                } else if s < 0 {
                    // Last i with e0 + s·i ≥ thresh.
                    hi = hi.min(floor_quotient(e0 - thresh[k], -s, recip[k], n));
                } else if e0 < thresh[k] {
                    hi = -1;
                }
            }
            if lo <= hi {
                let e: [f32; 3] =
                    std::array::from_fn(|k| ((e_row[k] - dy[k] * ONE * lo) as f64 * inv_area) as f32);
                // `bary[caller_index(k)] = e[k]`, written as a select: stores of single lanes
                // followed by the span's wider reads stalled store forwarding on every span.
                let bary = self.unpermute(e);
                f(Span {
                    y: y as usize,
                    x_start: (x_lo + lo) as usize,
                    x_end: (x_lo + hi + 1) as usize,
                    bary,
                    dbary_dx,
                });
            }
            for k in 0..3 {
                e_row[k] += dx[k] * ONE;
            }
        }
    }

    /// The number of columns and rows of the triangle's bounding box of pixel centres.
    pub fn box_size(&self) -> (i64, i64) {
        (
            i64::from(self.px_max) - i64::from(self.px_min) + 1,
            i64::from(self.py_max) - i64::from(self.py_min) + 1,
        )
    }

    /// Calls `f(x, y, bary)` for every pixel of `clip` the triangle covers, like
    /// [`Triangle::for_each_pixel`], by testing every pixel centre of its bounding box: for small
    /// triangles (a few pixels a row) cheaper than the spans' per-row bounds. The same exact
    /// edge functions and fill rule; the weights are computed at each pixel rather than stepped
    /// along a span, so they may differ from the spans' in the last bits.
    pub fn for_each_pixel_in_box(&self, clip: &Clip, mut f: impl FnMut(usize, usize, [f32; 3])) {
        let x_lo = i64::from(self.px_min).max(clip.x0 as i64);
        let x_hi = i64::from(self.px_max).min(clip.x1 as i64 - 1);
        let y_lo = i64::from(self.py_min).max(clip.y0 as i64);
        let y_hi = i64::from(self.py_max).min(clip.y1 as i64 - 1);
        if x_lo > x_hi || y_lo > y_hi {
            return;
        }
        let (px, py) = (x_lo * ONE, y_lo * ONE);
        let mut step_x = [0i64; 3];
        let mut step_y = [0i64; 3];
        let mut thresh = [0i64; 3];
        let mut e_row = [0i64; 3];
        for k in 0..3 {
            let a = self.vertex((k + 1) % 3);
            let b = self.vertex((k + 2) % 3);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            thresh[k] = i64::from(!(dy < 0 || (dy == 0 && dx > 0)));
            e_row[k] = dx * (py - a[1]) - dy * (px - a[0]);
            step_x[k] = -dy * ONE;
            step_y[k] = dx * ONE;
        }
        let inv_area = 1.0 / self.area2 as f64;
        for y in y_lo..=y_hi {
            let mut e = e_row;
            for x in x_lo..=x_hi {
                if e[0] >= thresh[0] && e[1] >= thresh[1] && e[2] >= thresh[2] {
                    let b = e.map(|v| (v as f64 * inv_area) as f32);
                    f(x as usize, y as usize, self.unpermute(b));
                }
                for k in 0..3 {
                    e[k] += step_x[k];
                }
            }
            for k in 0..3 {
                e_row[k] += step_y[k];
            }
        }
    }

    /// The box scan of a small triangle by rows of [`BOX_LANES`] pixels, or `None` when the
    /// triangle's bounding box is more than [`BOX_LANES`] pixels a side, `clip` is narrower than
    /// [`BOX_LANES`] columns, or the box misses `clip`.
    pub fn box_scan(&self, clip: &Clip) -> Option<BoxScan> {
        let lanes = BOX_LANES as i64;
        let (bw, bh) = self.box_size();
        if bw > lanes || bh > lanes || clip.x1 < clip.x0 + BOX_LANES {
            return None;
        }
        let x_lo = i64::from(self.px_min).max(clip.x0 as i64);
        let x_hi = i64::from(self.px_max).min(clip.x1 as i64 - 1);
        let y_lo = i64::from(self.py_min).max(clip.y0 as i64);
        let y_hi = i64::from(self.py_max).min(clip.y1 as i64 - 1);
        if x_lo > x_hi || y_lo > y_hi {
            return None;
        }
        // The window starts at the box's first column, moved left where it would leave `clip`.
        let x0 = x_lo.min(clip.x1 as i64 - lanes);
        let (px, py) = (x0 * ONE, y_lo * ONE);
        let mut edge = [0i32; 3];
        let mut step_x = [0i32; 3];
        let mut step_y = [0i32; 3];
        let mut thresh = [0i32; 3];
        for k in 0..3 {
            let a = self.vertex((k + 1) % 3);
            let b = self.vertex((k + 2) % 3);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            // Stored in the caller's vertex order, so that E_k / area is weight k.
            let c = self.caller_index(k);
            thresh[c] = i32::from(!(dy < 0 || (dy == 0 && dx > 0)));
            edge[c] = (dx * (py - a[1]) - dy * (px - a[0])) as i32;
            step_x[c] = (-dy * ONE) as i32;
            step_y[c] = (dx * ONE) as i32;
        }
        Some(BoxScan {
            y: y_lo as usize,
            rows: (y_hi - y_lo + 1) as usize,
            x0: x0 as usize,
            lanes: [(x_lo - x0) as u32, (x_hi - x0) as u32],
            edge,
            step_x,
            step_y,
            thresh,
            inv_area: (1.0 / self.area2 as f64) as f32,
        })
    }

    /// Calls `f(x, y, bary)` for every pixel of `clip` the triangle covers.
    pub fn for_each_pixel(&self, clip: &Clip, mut f: impl FnMut(usize, usize, [f32; 3])) {
        self.for_each_span(clip, |span| {
            for x in span.x_start..span.x_end {
                f(x, span.y, span.bary_at(x));
            }
        });
    }

    /// The exact per-pixel test, without spans: whether the centre of pixel `(x, y)` is covered.
    /// Used to check [`Triangle::for_each_span`]; slow.
    pub fn covers(&self, x: i64, y: i64) -> bool {
        let p = [x * ONE, y * ONE];
        (0..3).all(|k| {
            let a = self.vertex((k + 1) % 3);
            let b = self.vertex((k + 2) % 3);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let e = dx * (p[1] - a[1]) - dy * (p[0] - a[0]);
            let owned = dy < 0 || (dy == 0 && dx > 0);
            e > 0 || (e == 0 && owned)
        })
    }
}

/// Splits `height` rows into bands of about `rows_per_band` rows for parallel work; returns the
/// band boundaries `[0, b1, ..., height]`.
pub fn row_bands(height: usize, rows_per_band: usize) -> Vec<usize> {
    let step = rows_per_band.max(1);
    let mut bounds: Vec<usize> = (0..height).step_by(step).collect();
    bounds.push(height);
    bounds
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A jittered grid of `n × n` quads, each split into two triangles, with the given diagonal
    /// pattern; covers [0, size]² exactly.
    fn grid_mesh(n: usize, size: f32, jitter: &[f32]) -> (Vec<[f32; 2]>, Vec<[usize; 3]>) {
        let mut pts = Vec::new();
        let step = size / n as f32;
        for j in 0..=n {
            for i in 0..=n {
                let interior = i > 0 && j > 0 && i < n && j < n;
                let k = (j * (n + 1) + i) % jitter.len().max(1);
                // At most 0.2 of a cell per axis: larger jitter can fold a cell over, and a
                // folded mesh covers pixels twice legitimately.
                let (jx, jy) = if interior && !jitter.is_empty() {
                    (
                        jitter[k] * step * 0.2,
                        jitter[(k + 1) % jitter.len()] * step * 0.2,
                    )
                } else {
                    (0.0, 0.0)
                };
                pts.push([i as f32 * step + jx - 0.5, j as f32 * step + jy - 0.5]);
            }
        }
        let mut tris = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let a = j * (n + 1) + i;
                let b = a + 1;
                let c = a + n + 1;
                let d = c + 1;
                if (i + j) % 2 == 0 {
                    tris.push([a, b, d]);
                    tris.push([a, d, c]);
                } else {
                    tris.push([a, b, c]);
                    tris.push([b, d, c]);
                }
            }
        }
        (pts, tris)
    }

    fn coverage(pts: &[[f32; 2]], tris: &[[usize; 3]], w: usize, h: usize) -> Vec<u32> {
        let mut count = vec![0u32; w * h];
        let clip = Clip::image(w, h);
        for t in tris {
            if let Some(tri) = Triangle::new([pts[t[0]], pts[t[1]], pts[t[2]]]) {
                tri.for_each_pixel(&clip, |x, y, _| count[y * w + x] += 1);
            }
        }
        count
    }

    #[test]
    fn shared_edges_cover_every_pixel_once() {
        let jitter = [0.3, -0.7, 0.9, 0.1, -0.4, 0.6, -0.95, 0.25];
        let (pts, tris) = grid_mesh(7, 32.0, &jitter);
        let count = coverage(&pts, &tris, 32, 32);
        assert!(count.iter().all(|&c| c == 1), "{count:?}");
    }

    #[test]
    fn vertices_on_pixel_centres_are_claimed_once() {
        // Integer grid: every vertex and many edges pass exactly through pixel centres.
        let (pts, tris) = grid_mesh(8, 16.0, &[]);
        let pts: Vec<[f32; 2]> = pts.iter().map(|p| [p[0] + 0.5, p[1] + 0.5]).collect();
        let count = coverage(&pts, &tris, 17, 17);
        // Centres on the mesh's right and bottom border are not claimed (top-left rule).
        for y in 0..17 {
            for x in 0..17 {
                let want = u32::from(x < 16 && y < 16);
                assert_eq!(count[y * 17 + x], want, "pixel ({x}, {y})");
            }
        }
    }

    #[test]
    fn degenerate_and_far_triangles_are_skipped() {
        assert!(Triangle::new([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]).is_none());
        assert!(Triangle::new([[0.0, 0.0], [1e-4, 0.0], [0.0, 1e-4]]).is_none());
        assert!(Triangle::new([[0.0, 0.0], [f32::NAN, 0.0], [0.0, 1.0]]).is_none());
        assert!(Triangle::new([[0.0, 0.0], [2e6, 0.0], [0.0, 1.0]]).is_none());
    }

    /// Coverage of triangles given in float64 pixels (any magnitude): snapped as they are
    /// when in range, else through [`clip_to_range`] with the in-range vertices snapped alike.
    fn clipped_coverage(pts: &[[f64; 2]], tris: &[[usize; 3]], w: usize, h: usize) -> Vec<u32> {
        let mut count = vec![0u32; w * h];
        let clip = Clip::image(w, h);
        for t in tris {
            let p = t.map(|i| pts[i]);
            let snapped = p.map(Snapped::new_f64);
            let mut draw = |s: [Option<Snapped>; 3]| {
                if let [Some(a), Some(b), Some(c)] = s
                    && let Some(tri) = Triangle::from_snapped([a, b, c])
                {
                    tri.for_each_pixel(&clip, |x, y, _| count[y * w + x] += 1);
                }
            };
            if snapped.iter().all(Option::is_some) {
                draw(snapped);
                continue;
            }
            for piece in clip_to_range(p).fan() {
                draw(piece.map(|v| match v.corner {
                    Some(k) => snapped[k],
                    None => Snapped::new_f64(v.p),
                }));
            }
        }
        count
    }

    /// Whether the pixel centre `(x, y)` lies inside the triangle `p` by more than `margin`
    /// pixels from every edge (exactly, in f64), or outside by more than it; `None` near an edge.
    fn inside_far_from_edges(p: [[f64; 2]; 3], x: f64, y: f64, margin: f64) -> Option<bool> {
        // With unit directions, so that coordinates near f64's range do not overflow.
        let unit = |a: [f64; 2], b: [f64; 2]| {
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let len = dx.hypot(dy);
            [dx / len, dy / len]
        };
        let (u, v) = (unit(p[0], p[1]), unit(p[0], p[2]));
        let orient = u[0] * v[1] - u[1] * v[0];
        let mut inside = true;
        for k in 0..3 {
            // Measured from the edge's nearer end (from the far one, the difference of two huge
            // products would cancel).
            let (mut a, mut b, mut side) = (p[k], p[(k + 1) % 3], orient.signum());
            if b[0].hypot(b[1]) < a[0].hypot(a[1]) {
                (a, b, side) = (b, a, -side);
            }
            let d = unit(a, b);
            let dist = (d[0] * (y - a[1]) - d[1] * (x - a[0])) * side;
            if dist.abs() <= margin {
                return None;
            }
            inside &= dist > 0.0;
        }
        Some(inside)
    }

    #[test]
    fn far_vertices_are_clipped_not_dropped() {
        // Triangles reaching far beyond the rasterizer's range cover what the exact triangle
        // covers (pixels more than 0.01 px from an edge), and a fan of them around a shared far
        // vertex covers every pixel once.
        let (w, h) = (48, 40);
        for far in [2e6, 1e9, 1e15, 1e30, 1e300] {
            // A fan around an image point whose other vertices all lie far away, in directions
            // less than 180° apart: the four triangles cover the plane around it.
            let mut pts = vec![[20.3, 17.7]];
            for deg in [0.0f64, 100.0, 200.0, 290.0] {
                let a = deg.to_radians();
                pts.push([20.3 + far * a.cos(), 17.7 + far * a.sin()]);
            }
            let tris = [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]];
            let count = clipped_coverage(&pts, &tris, w, h);
            assert!(count.iter().all(|&c| c == 1), "far {far}: {count:?}");
            // And each covers what the exact triangle does (pixels 0.01 px from an edge aside),
            // also with a second image vertex.
            pts.push([40.2, 36.9]);
            for (t, tri) in tris.iter().chain(&[[0, 5, 1], [5, 2, 0]]).enumerate() {
                let p = tri.map(|i| pts[i]);
                let alone = clipped_coverage(&pts, &[*tri], w, h);
                for y in 0..h {
                    for x in 0..w {
                        if let Some(want) = inside_far_from_edges(p, x as f64, y as f64, 0.01) {
                            assert_eq!(
                                alone[y * w + x] == 1,
                                want,
                                "far {far}, triangle {t}, pixel ({x}, {y})"
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn clipping_keeps_in_range_vertices_and_weights() {
        let poly = clip_to_range([[1.0, 2.0], [3.0, 4.0], [1e12, 5.0]]);
        let v = poly.vertices();
        assert_eq!(v.len(), 4);
        assert_eq!((v[0].corner, v[1].corner), (Some(0), Some(1)));
        for vert in v {
            assert!(vert.p.iter().all(|c| c.abs() <= f64::from(MAX_COORD)));
            assert!((vert.bary.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            // The weights reproduce the point on the original triangle.
            let x = vert.bary[0] * 1.0 + vert.bary[1] * 3.0 + vert.bary[2] * 1e12;
            assert!(
                (x - vert.p[0]).abs() < 1e-6 * vert.p[0].abs().max(1.0),
                "{vert:?}"
            );
        }
        // Entirely beyond the range: nothing.
        assert!(
            clip_to_range([[2e6, 0.0], [3e6, 0.0], [2e6, 1.0]])
                .vertices()
                .is_empty()
        );
    }

    #[test]
    fn orientation_is_reported_in_image_coordinates() {
        // x right, y down: (0,0) -> (1,0) -> (0,1) turns clockwise on screen, positive here.
        assert!(
            Triangle::new([[0.0, 0.0], [4.0, 0.0], [0.0, 4.0]])
                .unwrap()
                .is_positive()
        );
        assert!(
            !Triangle::new([[0.0, 0.0], [0.0, 4.0], [4.0, 0.0]])
                .unwrap()
                .is_positive()
        );
    }

    proptest! {
        #[test]
        fn spans_match_the_per_pixel_test(
            coords in proptest::array::uniform6(-20.0f32..60.0),
            clip_x0 in 0usize..10, clip_y0 in 0usize..10,
        ) {
            let pts = [[coords[0], coords[1]], [coords[2], coords[3]], [coords[4], coords[5]]];
            if let Some(tri) = Triangle::new(pts) {
                let clip = Clip { x0: clip_x0, y0: clip_y0, x1: 40, y1: 36 };
                let mut got = vec![false; 40 * 36];
                tri.for_each_pixel(&clip, |x, y, _| {
                    assert!(!got[y * 40 + x]);
                    got[y * 40 + x] = true;
                });
                for y in 0..36 {
                    for x in 0..40 {
                        let inside_clip = x >= clip_x0 && y >= clip_y0;
                        let want = inside_clip && tri.covers(x as i64, y as i64);
                        prop_assert_eq!(got[y * 40 + x], want, "pixel ({}, {})", x, y);
                    }
                }
            }
        }

        #[test]
        fn box_scan_matches_the_spans(
            coords in proptest::array::uniform6(-4.0f32..24.0),
            clip_x0 in 0usize..6, clip_y0 in 0usize..6,
        ) {
            let pts = [[coords[0], coords[1]], [coords[2], coords[3]], [coords[4], coords[5]]];
            if let Some(tri) = Triangle::new(pts) {
                let clip = Clip { x0: clip_x0, y0: clip_y0, x1: 20, y1: 18 };
                let mut spans = vec![None; 20 * 18];
                tri.for_each_pixel(&clip, |x, y, b| spans[y * 20 + x] = Some(b));
                let mut scan = vec![None; 20 * 18];
                tri.for_each_pixel_in_box(&clip, |x, y, b| {
                    assert!(scan[y * 20 + x].is_none());
                    scan[y * 20 + x] = Some(b);
                });
                for (i, (a, b)) in spans.iter().zip(&scan).enumerate() {
                    prop_assert_eq!(a.is_some(), b.is_some(), "pixel {}", i);
                    if let (Some(a), Some(b)) = (a, b) {
                        for k in 0..3 {
                            prop_assert!((a[k] - b[k]).abs() < 1e-4, "pixel {}: {:?} vs {:?}", i, a, b);
                        }
                    }
                }
            }
        }

        #[test]
        fn lane_box_scan_matches_the_box_scan(
            coords in proptest::array::uniform6(-4.0f32..24.0),
            clip_x0 in 0usize..6, clip_y0 in 0usize..6, clip_x1 in 14usize..21,
        ) {
            let pts = [[coords[0], coords[1]], [coords[2], coords[3]], [coords[4], coords[5]]];
            if let Some(tri) = Triangle::new(pts) {
                let clip = Clip { x0: clip_x0, y0: clip_y0, x1: clip_x1, y1: 18 };
                let mut box_scan = vec![None; 20 * 18];
                tri.for_each_pixel_in_box(&clip, |x, y, b| box_scan[y * 20 + x] = Some(b));
                let Some(scan) = tri.box_scan(&clip) else {
                    let (bw, bh) = tri.box_size();
                    prop_assert!(bw > 8 || bh > 8 || box_scan.iter().all(Option::is_none));
                    return Ok(());
                };
                prop_assert!(scan.x0 >= clip.x0 && scan.x0 + BOX_LANES <= clip.x1);
                let mut lanes = vec![None; 20 * 18];
                scan.for_each_covered(|r, l, b| {
                    let i = (scan.y + r) * 20 + scan.x0 + l;
                    assert!(lanes[i].is_none());
                    lanes[i] = Some(b);
                });
                for (i, (a, b)) in box_scan.iter().zip(&lanes).enumerate() {
                    prop_assert_eq!(a.is_some(), b.is_some(), "pixel {}", i);
                    if let (Some(a), Some(b)) = (a, b) {
                        for k in 0..3 {
                            prop_assert!((a[k] - b[k]).abs() < 1e-5, "pixel {}: {:?} vs {:?}", i, a, b);
                        }
                    }
                }
            }
        }

        #[test]
        fn barycentric_weights_sum_to_one_and_reproduce_the_pixel(
            coords in proptest::array::uniform6(-5.0f32..50.0),
        ) {
            let pts = [[coords[0], coords[1]], [coords[2], coords[3]], [coords[4], coords[5]]];
            if let Some(tri) = Triangle::new(pts)
                && tri.area2_pixels() > 1.0 {
                    tri.for_each_pixel(&Clip::image(64, 64), |x, y, w| {
                        assert!((w[0] + w[1] + w[2] - 1.0).abs() < 1e-4);
                        assert!(w.iter().all(|&wk| wk > -1e-4));
                        let px: f32 = (0..3).map(|k| w[k] * pts[k][0]).sum();
                        let py: f32 = (0..3).map(|k| w[k] * pts[k][1]).sum();
                        // Snapping moves vertices by up to 1/512 px.
                        assert!((px - x as f32).abs() < 0.02 && (py - y as f32).abs() < 0.02);
                    });
                }
        }

        #[test]
        fn random_meshes_have_no_holes_or_double_writes(
            jitter in proptest::collection::vec(-1.0f32..1.0, 16),
            n in 2usize..9,
        ) {
            let (pts, tris) = grid_mesh(n, 24.0, &jitter);
            let count = coverage(&pts, &tris, 24, 24);
            prop_assert!(count.iter().all(|&c| c == 1));
        }
    }

    #[test]
    fn row_bands_cover_all_rows() {
        assert_eq!(row_bands(10, 4), vec![0, 4, 8, 10]);
        assert_eq!(row_bands(0, 4), vec![0]);
    }
}
