//! The z-buffered preview renderer: a triangle mesh, optionally textured, seen by an
//! orthographic or perspective camera, shaded with ambient + two-sided Lambert light and an
//! optional Blinn–Phong highlight.
//!
//! **Camera frame.** A model point `p` goes to the camera frame by `q = R·p + t` (world→camera
//! rotation `R`, translation `t`). The camera frame is OpenCV's: `x` right, `y` down, `z`
//! forward, so the depth of a point is `q.z` (larger is farther). Pixels follow
//! [`crate::image`]: the centre of pixel `(col, row)` is at `(col, row)`.
//!
//! - Orthographic: `(col, row) = (f·q.x + cx, f·q.y + cy)`; every depth is visible (points behind
//!   the camera plane have a negative depth but are drawn like the others).
//! - Perspective: `(col, row) = (f·q.x / q.z + cx, f·q.y / q.z + cy)`; only `q.z ≥ near` is
//!   visible. Triangles crossing the near plane are **clipped** against it in camera space (one
//!   Sutherland–Hodgman pass, giving one or two triangles), so a mesh the camera is inside of
//!   still draws correctly; triangles entirely behind it are skipped.
//!
//! Python's `facers.Camera.project` applies the same formulas in float64; vertices are
//! transformed here in float64 too, so both agree to float32 rounding.
//!
//! **Interpolation.** The rasterizer ([`crate::raster`]) gives screen-space barycentric weights
//! `b_k`. Depth and attributes are interpolated perspective-correctly: with `w_k = b_k / z_k`,
//! the depth is `1 / Σ w_k` and the attribute weights are `w_k / Σ w_k` (orthographic: `b_k`
//! themselves). Clipped triangles carry the barycentric coordinates of their corners in the
//! original triangle, so attributes are always looked up on the original triangle.
//!
//! **Shading.** `shade = ambient + diffuse · max(0, n·l)` with `l` the (camera-frame) direction
//! towards the light and `n` the interpolated, normalized vertex normal. Lighting is two-sided:
//! on a triangle seen from its back (its corners turn clockwise on screen, against the
//! right-hand-rule normal `(b−a)×(c−a)`), `n` is flipped, so open meshes read correctly from
//! inside. Normals are those given (expected to agree with the winding) or area-weighted
//! averages of the face normals. The colour is the texture sample (bilinear; grey for 1–2
//! channels, RGB for 3–4, alpha ignored) or the base colour, times `shade`. With a second
//! texture ([`render_blend`]) both are sampled at the pixel, each at its own interpolated
//! texture coordinates, and blended `(1 − t)·A + t·B` before shading (one rounding at the end).
//! A highlight (`Light::specular` > 0) then adds `255 · specular · max(0, n·h)^shininess` to
//! every channel (white light, not tinted by the surface), `h` the unit half vector between `l`
//! and the direction towards the viewer, taken as the camera's axis `(0, 0, −1)` for both
//! projections (a distant viewer); `n` flips on back faces as for the Lambert term. The power is
//! evaluated by repeated squaring, the same multiplications in every code path. A tinted
//! highlight (`Light::tinted`) is part of `shade` instead: `c · (shade + specular · max(0, n·h)^k)`.
//!
//! **Parallelism.** Vertices, then triangle setup and binning into row bands (by chunks of
//! triangles), run in parallel; each band then rasterizes its triangles: a visibility pass keeps
//! per pixel the depth, the source triangle (tagged with its facing) and the perspective-correct
//! attribute weights, then a shading pass visits visible pixels only, without touching the
//! per-triangle setup again. The visibility pass draws the triangles facing the camera first,
//! then those seen from behind, skipping any that lies behind the farthest depth drawn in every
//! 8 × 8 tile its bounding box touches (the inside of a closed mesh: in the benchmark's sphere,
//! four in five back faces). Equal depths keep the triangle earliest in the mesh whatever the
//! order of drawing, so results depend neither on the thread count nor on that order.
//! Triangles at most 8 pixels a side are rasterized by testing each pixel of their bounding box
//! (cheaper than the spans' per-row bounds for the few pixels they cover), a row of eight
//! lanes at a time ([`crate::raster::BoxScan`]). Vertices are snapped to the rasterizer's grid
//! once each, not once per triangle corner. `Style::cull_backfaces` optionally drops triangles
//! seen from behind (exact for closed meshes, about twice as fast).
//!
//! **Vector paths.** Where the CPU has AVX2 (checked at run time), the box scan's depth test
//! and the shading pass run eight pixels at a time in 256-bit registers (the `x86` module: the
//! shading gathers each pixel's corners, normals, texture coordinates and texels, for the base
//! colour and for textures of 3 or 4 channels, one or two blended); elsewhere, and for 1- and
//! 2-channel textures, the same code runs lane by lane. Both do the same IEEE operations in the
//! same order, so every path gives the same image, bit for bit (tested with exact depth ties,
//! clamped texture coordinates, zero normals and blends). Left to LLVM, the lane loops stayed
//! scalar; and where a blend stored back what it had loaded, LLVM emitted masked stores
//! (`vmaskmovps`), which are microcoded on AMD Zen and made the pass slower than the scalar
//! one, hence the `black_box`es there.
//!
//! **Measured** with the benchmark's 50k-triangle sphere at 512² (2 threads, a Rust harness
//! calling [`render`], builds alternating):
//! - earlier: the front-first order with the tile test, the scalar box scan and a Lambert term
//!   without the normalized vector took it from 10.2 to 8.7 ms (orthographic, grey) and from
//!   10.8 to 9.6 ms (perspective, textured); by callgrind, about 10% fewer instructions; larger
//!   bands (32 rows) and larger boxes (12 px) changed the instruction count by under 1%;
//! - the AVX2 box scan: the visibility pass from 5.8 to 3.8 ms of CPU time (renders 5.7 → 5.25
//!   ms orthographic, 7.5 → 7.0 ms perspective textured);
//! - the AVX2 shading pass: shading from 3.5 to 1.6 ms of CPU time orthographic grey, 6.5 to
//!   3.2 ms perspective textured (renders 5.9 → 4.3 and 7.5 → 5.2 ms);
//! - a 56-byte `Triangle` (was 120), vertex normals in parallel and snapping per vertex:
//!   renders about 20% faster again (minima 4.4 → 3.4, 5.3 → 4.2, 3.6 → 2.9 ms culled);
//! - all of these together, 12 runs alternating with the scalar build before them: minima
//!   5.5 → 3.4 ms orthographic grey, 7.3 → 4.1 ms perspective textured, 4.8 → 2.7 ms culled
//!   (medians, in a busy phase of this shared VM: 8.8 → 5.3, 9.9 → 5.8, 5.9 → 4.0 ms);
//! - tried and dropped: binning the two facings apart (no measurable change, in two tries),
//!   binning while setting up (no change), and AVX2 spans for the larger triangles (a
//!   full-screen quad 25–35% faster, but a face at 2048², spans of 10–30 pixels, no faster).

use rayon::prelude::*;

use crate::error::{CoreError, Result, SizeReason, check_finite_f32, check_indices};
use crate::image::{ImageRef, MAX_CHANNELS, MAX_OUTPUT_SIDE, check_output_size, to_u8, uv_to_pixel};
use crate::mem;
use crate::raster::{BOX_LANES, BoxScan, Clip, Snapped, Triangle, clip_to_range};

/// Largest image side the renderer accepts, in pixels ([`MAX_OUTPUT_SIDE`]).
pub const MAX_SIDE: usize = MAX_OUTPUT_SIDE;

/// Rows per band of parallel work.
const BAND_ROWS: usize = 16;

/// How a camera maps camera-frame points to pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Projection {
    /// Parallel projection: `f` is in pixels per model unit.
    Orthographic,
    /// Pinhole projection: `f` is the focal length in pixels; points nearer than `near`
    /// (a camera-frame depth > 0) are clipped away.
    Perspective {
        /// The near clipping plane's depth.
        near: f64,
    },
}

/// A camera: world→camera rigid transform and projection to a `width × height` image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// World→camera rotation `R` (rows are the camera axes in model coordinates).
    pub rotation: [[f64; 3]; 3],
    /// World→camera translation `t`.
    pub translation: [f64; 3],
    /// Pixels per unit (orthographic) or focal length in pixels (perspective).
    pub focal: f64,
    /// Pixel coordinates `(cx, cy)` of the optical axis.
    pub principal: [f64; 2],
    /// Image width in pixels.
    pub width: usize,
    /// Image height in pixels.
    pub height: usize,
    /// The projection.
    pub projection: Projection,
}

impl Camera {
    /// Checks the camera's numbers: finite, `focal > 0`, `near > 0`, sizes in `1..=MAX_SIDE`.
    pub fn validate(&self) -> Result<()> {
        if self.width == 0 || self.height == 0 {
            return Err(CoreError::value(
                "size",
                format!(
                    "image size must be 1..={MAX_SIDE} pixels a side, got {} x {}",
                    self.height, self.width
                ),
            ));
        }
        // The image (3 bytes a pixel) and the depth map (4).
        check_output_size("size", "a render", self.width, self.height, 7)?;
        let numbers = self
            .rotation
            .iter()
            .flatten()
            .chain(&self.translation)
            .chain(&self.principal);
        if numbers.clone().any(|v| !v.is_finite()) {
            return Err(CoreError::value(
                "camera",
                "rotation, translation and principal point must be finite",
            ));
        }
        if !(self.focal.is_finite() && self.focal > 0.0) {
            return Err(CoreError::value(
                "camera",
                format!("focal must be finite and > 0, got {}", self.focal),
            ));
        }
        if let Projection::Perspective { near } = self.projection
            && !(near.is_finite() && near > 0.0)
        {
            return Err(CoreError::value(
                "camera",
                format!("near must be finite and > 0, got {near}"),
            ));
        }
        Ok(())
    }

    /// The camera-frame position `R·p + t`.
    #[inline]
    pub fn to_camera(&self, p: [f64; 3]) -> [f64; 3] {
        let r = &self.rotation;
        let t = &self.translation;
        [
            r[0][0] * p[0] + r[0][1] * p[1] + r[0][2] * p[2] + t[0],
            r[1][0] * p[0] + r[1][1] * p[1] + r[1][2] * p[2] + t[1],
            r[2][0] * p[0] + r[2][1] * p[1] + r[2][2] * p[2] + t[2],
        ]
    }

    /// Pixel coordinates `(col, row)` of a camera-frame point (perspective: meaningful only in
    /// front of the camera).
    #[inline]
    pub fn to_pixel(&self, q: [f64; 3]) -> [f64; 2] {
        match self.projection {
            Projection::Orthographic => [
                self.focal * q[0] + self.principal[0],
                self.focal * q[1] + self.principal[1],
            ],
            Projection::Perspective { .. } => [
                self.focal * q[0] / q[2] + self.principal[0],
                self.focal * q[1] / q[2] + self.principal[1],
            ],
        }
    }

    /// Pixel coordinates and depth of a model point.
    pub fn project(&self, p: [f64; 3]) -> ([f64; 2], f64) {
        let q = self.to_camera(p);
        (self.to_pixel(q), q[2])
    }

    fn rotate(&self, n: [f32; 3]) -> [f32; 3] {
        let r = &self.rotation;
        let n = [f64::from(n[0]), f64::from(n[1]), f64::from(n[2])];
        [
            (r[0][0] * n[0] + r[0][1] * n[1] + r[0][2] * n[2]) as f32,
            (r[1][0] * n[0] + r[1][1] * n[1] + r[1][2] * n[2]) as f32,
            (r[2][0] * n[0] + r[2][1] * n[1] + r[2][2] * n[2]) as f32,
        ]
    }
}

/// Ambient + directional light.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Light {
    /// Direction towards the light, in the camera frame (normalized here; zero means no
    /// directional light).
    pub direction: [f32; 3],
    /// Ambient term.
    pub ambient: f32,
    /// Weight of the Lambert term.
    pub diffuse: f32,
    /// Weight of the Blinn–Phong highlight, in units of 255 grey levels (0: none).
    pub specular: f32,
    /// Exponent of the highlight's `max(0, n·h)`.
    pub shininess: u32,
    /// The highlight takes the surface's colour: `c · (shade + specular · max(0, n·h)^k)`
    /// instead of adding white (a sheen fitted over a de-lit texture, or a metal's).
    pub tinted: bool,
}

/// `x^k` by repeated squaring: the same multiplications in the scalar and vector paths.
#[inline]
fn powi(x: f32, k: u32) -> f32 {
    let (mut r, mut b, mut e) = (1.0f32, x, k);
    while e > 0 {
        if e & 1 == 1 {
            r *= b;
        }
        e >>= 1;
        if e > 0 {
            b *= b;
        }
    }
    r
}

/// Colours and light.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Style {
    /// Colour of pixels no triangle covers.
    pub background: [u8; 3],
    /// Surface colour when there is no texture.
    pub base_color: [u8; 3],
    /// The light.
    pub light: Light,
    /// Skip triangles seen from behind (clockwise on screen). Exact, and about twice as fast,
    /// for closed consistently wound meshes; wrong for open ones seen from inside.
    pub cull_backfaces: bool,
}

/// A triangle mesh: flat `(N, 3)` vertices, `(T, 3)` corner indices, optional `(N, 3)` normals.
#[derive(Debug, Clone, Copy)]
pub struct Mesh<'a> {
    /// Vertex positions, `3·N` values.
    pub vertices: &'a [f32],
    /// Corner indices, `3·T` values below `N`.
    pub triangles: &'a [u32],
    /// Per-vertex normals, `3·N` values, or `None` to compute area-weighted ones.
    pub normals: Option<&'a [f32]>,
}

/// A texture and where the mesh's corners sample it.
#[derive(Debug, Clone, Copy)]
pub struct Texture<'a> {
    /// The image.
    pub image: ImageRef<'a>,
    /// Texture coordinates `(u, v)` (origin top-left, v down), `2·M` values.
    pub uv: &'a [f32],
    /// Per-corner indices into `uv` (`3·T` values, for seams), or `None` when `uv` is per vertex
    /// (`M = N`, indexed by the triangles).
    pub uv_triangles: Option<&'a [u32]>,
}

/// The renderer's output.
#[derive(Debug, Clone, PartialEq)]
pub struct Rendered {
    /// `(H, W, 3)` RGB.
    pub image: Vec<u8>,
    /// `(H, W)` camera-frame depth, `+inf` where no triangle is seen.
    pub depth: Vec<f32>,
    /// Image width.
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// How many triangles have an area on screen after snapping to the rasterizer's grid (seen
    /// or not, culled or not): 0 when every triangle is degenerate at this camera (a mesh
    /// smaller than the grid, or flat and seen edge-on), so nothing could be drawn.
    pub drawable: usize,
}

/// Area-weighted vertex normals: each vertex gets the sum of `(b−a)×(c−a)` over its triangles,
/// normalized (zero where that sum vanishes). Indices must be in range.
///
/// In parallel over ranges of vertices: each range scans all triangles and adds those with a
/// corner in it, in mesh order, so every vertex's sum is the serial one whatever the number of
/// threads.
pub fn vertex_normals(vertices: &[f32], triangles: &[u32]) -> Result<Vec<[f32; 3]>> {
    let n = vertices.len() / 3;
    let mut acc: Vec<[f32; 3]> = mem::zeroed("vertices", "the vertex normals", n)?;
    let v = |i: u32| {
        let i = i as usize * 3;
        [vertices[i], vertices[i + 1], vertices[i + 2]]
    };
    let range = n.div_ceil(rayon::current_num_threads()).max(4096);
    acc.par_chunks_mut(range).enumerate().for_each(|(r, part)| {
        let lo = (r * range) as u32;
        let hi = lo + part.len() as u32;
        for t in triangles.chunks_exact(3) {
            if !t.iter().any(|i| (lo..hi).contains(i)) {
                continue;
            }
            let (a, b, c) = (v(t[0]), v(t[1]), v(t[2]));
            let fc = cross(sub(b, a), sub(c, a));
            for &i in t {
                if (lo..hi).contains(&i) {
                    let s = &mut part[(i - lo) as usize];
                    s[0] += fc[0];
                    s[1] += fc[1];
                    s[2] += fc[2];
                }
            }
        }
        for s in part.iter_mut() {
            *s = normalize(*s);
        }
    });
    Ok(acc)
}

#[inline]
fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline]
fn normalize(a: [f32; 3]) -> [f32; 3] {
    let len2 = a[0] * a[0] + a[1] * a[1] + a[2] * a[2];
    if len2 > 0.0 && len2.is_finite() {
        let inv = 1.0 / len2.sqrt();
        [a[0] * inv, a[1] * inv, a[2] * inv]
    } else {
        [0.0; 3]
    }
}

/// A triangle ready for the bands: the raster setup, its source triangle, per-corner depth data
/// and, when clipped, its corners' barycentric coordinates in the source triangle.
struct Prim {
    tri: Triangle,
    src: u32,
    /// Perspective: `1 / z` per corner; orthographic: `z`.
    zk: [f32; 3],
    /// Row `k` holds corner `k`'s weights of the source triangle's vertices.
    corners: Option<Box<[[f32; 3]; 3]>>,
}

fn check_mesh(mesh: &Mesh<'_>) -> Result<usize> {
    if !mesh.vertices.len().is_multiple_of(3) {
        return Err(CoreError::value("vertices", "length is not a multiple of 3"));
    }
    if !mesh.triangles.len().is_multiple_of(3) {
        return Err(CoreError::value("triangles", "length is not a multiple of 3"));
    }
    let n = mesh.vertices.len() / 3;
    if n == 0 {
        return Err(CoreError::value("vertices", "array is empty"));
    }
    if mesh.triangles.is_empty() {
        return Err(CoreError::value("triangles", "array is empty"));
    }
    if mesh.triangles.len() / 3 > MAX_TRIANGLES {
        return Err(CoreError::value(
            "triangles",
            format!("more than {MAX_TRIANGLES} triangles"),
        ));
    }
    check_finite_f32("vertices", mesh.vertices)?;
    check_indices("triangles", mesh.triangles, n, "vertices")?;
    if let Some(normals) = mesh.normals {
        if normals.len() != mesh.vertices.len() {
            return Err(CoreError::value(
                "normals",
                format!("expected one normal per vertex ({n}), got {}", normals.len() / 3),
            ));
        }
        check_finite_f32("normals", normals)?;
    }
    Ok(n)
}

/// Checks a texture's coordinates against the mesh; `names` are the arguments' names for the
/// errors (`uv` and `uv_triangles`, or those of a blended second texture).
fn check_texture(
    tex: &Texture<'_>,
    n_vertices: usize,
    n_triangles: usize,
    names: [&'static str; 2],
) -> Result<()> {
    let [uv_name, ut_name] = names;
    if !tex.uv.len().is_multiple_of(2) {
        return Err(CoreError::value(uv_name, "length is not a multiple of 2"));
    }
    check_finite_f32(uv_name, tex.uv)?;
    let m = tex.uv.len() / 2;
    match tex.uv_triangles {
        None if m != n_vertices => Err(CoreError::value(
            uv_name,
            format!(
                "expected one texture coordinate per vertex ({n_vertices}), got {m} (or pass uv_triangles)"
            ),
        )),
        None => Ok(()),
        Some(ut) if ut.len() != 3 * n_triangles => Err(CoreError::value(
            ut_name,
            format!(
                "expected one row per triangle ({n_triangles}), got {}",
                ut.len() / 3
            ),
        )),
        Some(ut) => check_indices(ut_name, ut, m, "texture coordinates"),
    }
}

/// A second texture blended with the first one: the surface colour is `(1 − t)·A + t·B`, both
/// sampled at the pixel (each with its own texture coordinates) before shading.
#[derive(Debug, Clone, Copy)]
pub struct Blend<'a> {
    /// Texture B and where the mesh's corners sample it (same channel count as A).
    pub texture: Texture<'a>,
    /// Its weight `t ∈ [0, 1]`.
    pub t: f32,
}

/// Renders `mesh` (optionally textured) as seen by `camera`. See the module docs for the
/// conventions; errors name the offending argument.
pub fn render(
    mesh: &Mesh<'_>,
    texture: Option<&Texture<'_>>,
    camera: &Camera,
    style: &Style,
) -> Result<Rendered> {
    render_blend(mesh, texture, None, camera, style)
}

/// Renders `mesh` with the blend of two textures: per pixel both texture coordinates are
/// interpolated (perspective-correctly, with the same weights), both textures sampled
/// bilinearly and blended `(1 − t)·A + t·B`, then shaded and rounded once. For a morph frame
/// (the mesh at `t`, A's and B's uv) this is eq. 9 evaluated at the render's sample points.
/// With `blend = None` it is [`render`]. Errors: those of [`render`], plus `texture_b` (no
/// texture A, or channel counts differ), `uv_b`/`uv_triangles_b` and `t` (not in `[0, 1]`).
pub fn render_blend(
    mesh: &Mesh<'_>,
    texture: Option<&Texture<'_>>,
    blend: Option<&Blend<'_>>,
    camera: &Camera,
    style: &Style,
) -> Result<Rendered> {
    render_with(mesh, texture, blend, camera, style, Lanes::detect())
}

/// [`render_blend`] with the visibility and shading passes compiled for `lanes`.
fn render_with(
    mesh: &Mesh<'_>,
    texture: Option<&Texture<'_>>,
    blend: Option<&Blend<'_>>,
    camera: &Camera,
    style: &Style,
    lanes: Lanes,
) -> Result<Rendered> {
    camera.validate()?;
    let n = check_mesh(mesh)?;
    let n_tris = mesh.triangles.len() / 3;
    if let Some(tex) = texture {
        check_texture(tex, n, n_tris, ["uv", "uv_triangles"])?;
    }
    if let Some(b) = blend {
        let Some(a) = texture else {
            return Err(CoreError::value(
                "texture_b",
                "a second texture needs a first one (texture)",
            ));
        };
        if b.texture.image.channels() != a.image.channels() {
            return Err(CoreError::value(
                "texture_b",
                format!(
                    "has {} channels but texture has {}",
                    b.texture.image.channels(),
                    a.image.channels()
                ),
            ));
        }
        if !(b.t.is_finite() && (0.0..=1.0).contains(&b.t)) {
            return Err(CoreError::value("t", format!("must be in [0, 1], got {}", b.t)));
        }
        check_texture(&b.texture, n, n_tris, ["uv_b", "uv_triangles_b"])?;
    }
    if !(style.light.ambient.is_finite()
        && style.light.diffuse.is_finite()
        && style.light.specular.is_finite())
        || style.light.direction.iter().any(|v| !v.is_finite())
    {
        return Err(CoreError::value(
            "light",
            "ambient, diffuse, specular and direction must be finite",
        ));
    }

    let Prepared { chunks, drawable } = prepare(mesh, camera, style.cull_backfaces)?;
    let mut normals: Vec<[f32; 3]> = match mesh.normals {
        Some(given) => mem::par_collect(
            "normals",
            "the camera-frame normals",
            given
                .par_chunks_exact(3)
                .map(|n| normalize(camera.rotate([n[0], n[1], n[2]]))),
        )?,
        None => vertex_normals(mesh.vertices, mesh.triangles)?,
    };
    if mesh.normals.is_none() {
        normals.par_iter_mut().for_each(|n| *n = camera.rotate(*n));
    }

    let (w, h) = (camera.width, camera.height);

    // At most MAX_SIDE² pixels (`Camera::validate`): no overflow.
    let mut image = mem::zeroed::<u8>("size", "the rendered image", w * h * 3)?;
    let mut depth = mem::filled("size", "the depth map", w * h, f32::INFINITY)?;
    let direction = normalize(style.light.direction);
    let light = Light {
        direction,
        ..style.light
    };
    // towards the light plus towards the (distant) viewer, the camera frame's −z
    let half = normalize([direction[0], direction[1], direction[2] - 1.0]);
    let ctx = Shading {
        mesh,
        texture,
        blend,
        normals: &normals,
        style,
        light,
        half,
    };
    let pass = Visibility {
        chunks: &chunks,
        width: w,
        perspective: matches!(camera.projection, Projection::Perspective { .. }),
        lanes,
    };
    image
        .par_chunks_mut(BAND_ROWS * w * 3)
        .zip(depth.par_chunks_mut(BAND_ROWS * w))
        .enumerate()
        .try_for_each(|(band, (img, dep))| {
            let mut vis = Visible::new(dep.len())?;
            pass.run(band, dep, &mut vis);
            ctx.shade_band(lanes, &vis, img);
            Ok(())
        })?;
    Ok(Rendered {
        image,
        depth,
        width: w,
        height: h,
        drawable,
    })
}

/// What the visibility pass needs of a checked mesh seen by a validated camera: the triangles
/// set up and binned into row bands, and how many have an area on screen.
struct Prepared {
    chunks: Vec<Chunk>,
    drawable: usize,
}

/// The vertices to the camera frame and to pixels, then the triangles' setup and binning (the
/// first two steps of [`render_blend`]; module docs, *Parallelism*).
fn prepare(mesh: &Mesh<'_>, camera: &Camera, cull_backfaces: bool) -> Result<Prepared> {
    let n = mesh.vertices.len() / 3;
    let n_tris = mesh.triangles.len() / 3;
    // Vertices to the camera frame and to pixels (float64 arithmetic, as facers.Camera.project).
    // Pixels are snapped to the rasterizer's grid here, once per vertex.
    let mut cam: Vec<[f32; 3]> = mem::with_capacity("vertices", "the camera-frame vertices", n)?;
    let mut screen: Vec<Option<Snapped>> = mem::with_capacity("vertices", "the projected vertices", n)?;
    mesh.vertices
        .par_chunks_exact(3)
        .map(|p| {
            let q = camera.to_camera([f64::from(p[0]), f64::from(p[1]), f64::from(p[2])]);
            let s = camera.to_pixel(q);
            (
                [q[0] as f32, q[1] as f32, q[2] as f32],
                Snapped::new([s[0] as f32, s[1] as f32]),
            )
        })
        .unzip_into_vecs(&mut cam, &mut screen);
    // One vectorized pass; the error path finds the vertex.
    if !cam.iter().flatten().fold(true, |ok, v| ok & v.is_finite()) {
        return Err(camera_overflow(mesh.vertices, &cam, camera));
    }
    // Triangle setup and binning into row bands, by chunks of triangles in parallel; each
    // chunk keeps its own bins so that the bands can visit triangles in mesh order.
    let h = camera.height;
    let n_bands = h.div_ceil(BAND_ROWS);
    let chunks: Vec<Chunk> = mesh
        .triangles
        .par_chunks(3 * SETUP_CHUNK)
        .enumerate()
        .map(|(c, tris)| {
            let first = c * SETUP_CHUNK;
            let mut prims = mem::with_capacity("triangles", "the triangle setup", tris.len() / 3)?;
            let mut drawable = 0;
            for t in 0..tris.len() / 3 {
                let area = setup(
                    first + t,
                    mesh.triangles,
                    &cam,
                    &screen,
                    camera,
                    cull_backfaces,
                    &mut prims,
                )?;
                drawable += usize::from(area);
            }
            let mut bins: Vec<Vec<u32>> = mem::filled("triangles", "the triangle bins", n_bands, Vec::new())?;
            for (i, p) in prims.iter().enumerate() {
                if let Some((y0, y1)) = p.tri.row_range()
                    && y0 < h
                {
                    let last = (y1 / BAND_ROWS).min(n_bands - 1);
                    for bin in &mut bins[y0 / BAND_ROWS..=last] {
                        mem::push(bin, "triangles", "the triangle bins", i as u32)?;
                    }
                }
            }
            Ok(Chunk {
                prims,
                bins,
                drawable,
            })
        })
        .collect::<Result<_>>()
        .map_err(|e| setup_out_of_memory(e, n_tris))?;
    let drawable = chunks.iter().map(|c| c.drawable).sum();
    Ok(Prepared { chunks, drawable })
}

/// [`triangle_ids`]' value of a pixel no triangle covers.
pub const NO_TRIANGLE: u32 = EMPTY;

/// Which triangle [`render`] draws at each pixel of `camera`'s image (row-major, `width ·
/// height` values): the index of the nearest one covering the pixel's centre (equal depths:
/// the earliest in the mesh), or [`NO_TRIANGLE`]. The same visibility pass as a render's, so
/// exactly the pixels a render's depth map has finite (nothing is culled), without the
/// shading. Errors: those of [`render`] for the mesh and camera.
pub fn triangle_ids(mesh: &Mesh<'_>, camera: &Camera) -> Result<Vec<u32>> {
    camera.validate()?;
    check_mesh(mesh)?;
    let prepared = prepare(mesh, camera, false)?;
    let w = camera.width;
    let mut ids = mem::filled("size", "the triangle map", w * camera.height, EMPTY)?;
    let pass = Visibility {
        chunks: &prepared.chunks,
        width: w,
        perspective: matches!(camera.projection, Projection::Perspective { .. }),
        lanes: Lanes::detect(),
    };
    ids.par_chunks_mut(BAND_ROWS * w)
        .enumerate()
        .try_for_each(|(band, out)| {
            let mut dep = mem::filled("size", "a band's depth rows", out.len(), f32::INFINITY)?;
            let mut vis = Visible::new(out.len())?;
            pass.run(band, &mut dep, &mut vis);
            for (o, &tag) in out.iter_mut().zip(&vis.tag) {
                *o = if tag == EMPTY { EMPTY } else { tag & !BACK };
            }
            Ok(())
        })?;
    Ok(ids)
}

/// The depth map of [`render`] through `camera` (row-major, `width · height` values): per pixel
/// the camera-frame depth of the nearest surface, `+inf` where none is seen. The same
/// visibility pass as a render's (nothing culled), so the same values bit for bit, without the
/// normals, the image and the shading pass: what a visibility test (is a point behind the
/// surface the camera sees?) needs. Errors: those of [`render`] for the mesh and camera.
pub fn depth_map(mesh: &Mesh<'_>, camera: &Camera) -> Result<Vec<f32>> {
    camera.validate()?;
    check_mesh(mesh)?;
    let prepared = prepare(mesh, camera, false)?;
    let w = camera.width;
    let mut depth = mem::filled("size", "the depth map", w * camera.height, f32::INFINITY)?;
    let pass = Visibility {
        chunks: &prepared.chunks,
        width: w,
        perspective: matches!(camera.projection, Projection::Perspective { .. }),
        lanes: Lanes::detect(),
    };
    depth
        .par_chunks_mut(BAND_ROWS * w)
        .enumerate()
        .try_for_each(|(band, dep)| {
            let mut vis = Visible::new(dep.len())?;
            pass.run(band, dep, &mut vis);
            Ok(())
        })?;
    Ok(depth)
}

/// A chunk's failed allocation as the whole setup's: what all `n_tris` triangles need (at
/// least one prim each), which is what the caller can act on.
#[cold]
fn setup_out_of_memory(err: CoreError, n_tris: usize) -> CoreError {
    match err {
        CoreError::Size {
            reason: SizeReason::OutOfMemory,
            ..
        } => CoreError::size(
            "triangles",
            format!("the setup of {n_tris} triangles"),
            n_tris as u128,
            std::mem::size_of::<Prim>(),
            SizeReason::OutOfMemory,
        ),
        other => other,
    }
}

/// The error for a vertex whose camera-frame coordinates overflow float32 (the renderer's
/// per-pixel arithmetic), naming the first such vertex.
#[cold]
fn camera_overflow(vertices: &[f32], cam: &[[f32; 3]], camera: &Camera) -> CoreError {
    let i = cam
        .iter()
        .position(|q| q.iter().any(|v| !v.is_finite()))
        .unwrap_or(0);
    let p = &vertices[3 * i..3 * i + 3];
    let q = camera.to_camera([f64::from(p[0]), f64::from(p[1]), f64::from(p[2])]);
    CoreError::value(
        "vertices",
        format!(
            "vertex {i} at ({}, {}, {}) lies at ({:e}, {:e}, {:e}) in the camera frame, beyond float32's range",
            p[0], p[1], p[2], q[0], q[1], q[2]
        ),
    )
}

/// The visibility buffer of one band: per pixel the tag of the nearest triangle ([`EMPTY`] for
/// none; the source index, with [`BACK`] when seen from behind) and its first two attribute
/// weights (the third is `1 − w0 − w1`), in planes so that rows of lanes load and store whole.
struct Visible {
    tag: Vec<u32>,
    w0: Vec<f32>,
    w1: Vec<f32>,
}

impl Visible {
    fn new(pixels: usize) -> Result<Self> {
        let what = "a band's visibility buffer";
        Ok(Visible {
            tag: mem::filled("size", what, pixels, EMPTY)?,
            w0: mem::zeroed("size", what, pixels)?,
            w1: mem::zeroed("size", what, pixels)?,
        })
    }
}

/// The instructions the visibility and shading passes are compiled for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Lanes {
    /// The build's baseline.
    Portable,
    /// x86-64 with AVX2: the box scan's depth test and the shading in 256-bit registers.
    #[cfg(target_arch = "x86_64")]
    Avx2,
}

impl Lanes {
    fn detect() -> Lanes {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            return Lanes::Avx2;
        }
        Lanes::Portable
    }
}

/// The visibility pass over the bands (see the module docs): the same IEEE operations in the
/// same order whatever [`Lanes`], so every instruction set gives the same image.
struct Visibility<'a> {
    chunks: &'a [Chunk],
    width: usize,
    perspective: bool,
    lanes: Lanes,
}

impl Visibility<'_> {
    /// Fills `vis` for `band`, whose depth rows are `dep` (`+inf` on entry).
    fn run(&self, band: usize, dep: &mut [f32], vis: &mut Visible) {
        match (self.lanes, self.perspective) {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Lanes::Avx2` is only chosen after runtime detection of AVX2.
            (Lanes::Avx2, p) => {
                #[allow(unsafe_code)]
                unsafe {
                    x86::visibility_avx2(self, band, dep, vis, p);
                }
            }
            (_, true) => self.band::<true, false>(band, dep, vis),
            (_, false) => self.band::<false, false>(band, dep, vis),
        }
    }

    /// Triangles facing the camera first; then those seen from behind, each skipped when it
    /// lies entirely behind everything already drawn in the tiles it overlaps (the inside of a
    /// closed mesh). Equal depths keep the triangle earliest in the mesh, whatever the order.
    #[inline(always)]
    fn band<const PERSPECTIVE: bool, const AVX2: bool>(
        &self,
        band: usize,
        dep: &mut [f32],
        vis: &mut Visible,
    ) {
        let w = self.width;
        let y0 = band * BAND_ROWS;
        let rows = dep.len() / w;
        let clip = Clip::rows(w, y0, y0 + rows);
        for chunk in self.chunks {
            for &pi in &chunk.bins[band] {
                let p = &chunk.prims[pi as usize];
                if !p.tri.is_positive() {
                    p.draw::<PERSPECTIVE, AVX2>(&clip, dep, vis);
                }
            }
        }
        let far = tile_far_depths(dep, w);
        for chunk in self.chunks {
            for &pi in &chunk.bins[band] {
                let p = &chunk.prims[pi as usize];
                if p.tri.is_positive() && !p.is_hidden(&far, w, y0, rows, PERSPECTIVE) {
                    p.draw::<PERSPECTIVE, AVX2>(&clip, dep, vis);
                }
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    //! The visibility pass compiled with AVX2, its box scan's depth test and the shading pass
    //! in 256-bit registers. Calling these is `unsafe` because the CPU must support AVX2 (the
    //! callers check at run time) and, for the gathers, the indices must be in range (see each
    //! function's safety note).

    use std::arch::x86_64::{
        __m256, __m256i, _CMP_EQ_OQ, _CMP_LT_OQ, _mm256_add_epi32, _mm256_add_ps, _mm256_and_ps,
        _mm256_and_si256, _mm256_andnot_si256, _mm256_blendv_ps, _mm256_castps_si256, _mm256_castsi256_ps,
        _mm256_cmp_ps, _mm256_cmpgt_epi32, _mm256_cvtepi32_ps, _mm256_div_ps, _mm256_loadu_ps,
        _mm256_loadu_si256, _mm256_movemask_ps, _mm256_mul_ps, _mm256_or_ps, _mm256_or_si256,
        _mm256_set1_epi32, _mm256_set1_ps, _mm256_setr_epi32, _mm256_storeu_ps, _mm256_storeu_si256,
        _mm256_sub_epi32,
    };
    use std::arch::x86_64::{
        _mm_storeu_si128, _mm256_blendv_epi8, _mm256_castsi256_si128, _mm256_cmpeq_epi32,
        _mm256_cvttps_epi32, _mm256_extracti128_si256, _mm256_i32gather_epi32, _mm256_i32gather_ps,
        _mm256_max_ps, _mm256_min_ps, _mm256_mullo_epi32, _mm256_setr_epi8, _mm256_setzero_ps,
        _mm256_setzero_si256, _mm256_shuffle_epi8, _mm256_slli_epi32, _mm256_sllv_epi32, _mm256_sqrt_ps,
        _mm256_srli_epi32, _mm256_srlv_epi32, _mm256_sub_ps, _mm256_xor_ps,
    };

    use super::{BACK, BOX_LANES, BoxScan, EMPTY, Shading, Texture, Visibility, Visible};

    #[target_feature(enable = "avx2")]
    pub(super) fn visibility_avx2(
        pass: &Visibility<'_>,
        band: usize,
        dep: &mut [f32],
        vis: &mut Visible,
        perspective: bool,
    ) {
        if perspective {
            pass.band::<true, true>(band, dep, vis);
        } else {
            pass.band::<false, true>(band, dep, vis);
        }
    }

    /// The weights of the three corners of eight pixels and their corners' indices.
    struct Corners {
        w: [__m256; 3],
        /// The source triangle's vertex indices, per corner.
        v: [__m256i; 3],
        /// The source triangle's index (0 where empty).
        t: __m256i,
    }

    /// `Σ_k w_k · a[stride·idx_k + off]`, summed from 0 in corner order as the scalar code.
    ///
    /// Safety: every `stride·idx_k + off` must index `a`'s array.
    #[target_feature(enable = "avx2")]
    #[inline]
    #[allow(unsafe_code)]
    unsafe fn interpolate(c: &Corners, idx: &[__m256i; 3], a: *const f32, stride: i32, off: i32) -> __m256 {
        let s = _mm256_set1_epi32(stride);
        let o = _mm256_set1_epi32(off);
        let mut acc = _mm256_setzero_ps();
        for (&i, &w) in idx.iter().zip(&c.w) {
            let at = _mm256_add_epi32(_mm256_mullo_epi32(i, s), o);
            // SAFETY: in bounds by the function's contract.
            let x = unsafe { _mm256_i32gather_ps::<4>(a, at) };
            acc = _mm256_add_ps(acc, _mm256_mul_ps(w, x));
        }
        acc
    }

    /// One texel per lane at byte offsets `p` of an image of `ch` (3 or 4) channels: its
    /// first three bytes as `f32`. One 32-bit gather: at the texel's own byte for 4 channels;
    /// for 3, from the byte before it (or the image's first byte), shifted, so that no read
    /// leaves the image.
    ///
    /// Safety: every `p` must be a texel's offset in `data`, of at least 4 bytes.
    #[target_feature(enable = "avx2")]
    #[inline]
    #[allow(unsafe_code)]
    unsafe fn texel(data: *const i32, ch: i32, p: __m256i) -> [__m256; 3] {
        let word = if ch == 3 {
            // From byte q = max(p − 1, 0), shifted right by 8·(p − q) bits.
            let back = _mm256_and_si256(
                _mm256_cmpgt_epi32(p, _mm256_setzero_si256()),
                _mm256_set1_epi32(1),
            );
            // SAFETY: q + 4 ≤ len, as p + 3 ≤ len for a texel and len ≥ 4.
            let w = unsafe { _mm256_i32gather_epi32::<1>(data, _mm256_sub_epi32(p, back)) };
            _mm256_srlv_epi32(w, _mm256_slli_epi32::<3>(back))
        } else {
            // SAFETY: p + 4 ≤ len for a texel of 4 channels.
            unsafe { _mm256_i32gather_epi32::<1>(data, p) }
        };
        let byte = _mm256_set1_epi32(0xff);
        [
            _mm256_cvtepi32_ps(_mm256_and_si256(word, byte)),
            _mm256_cvtepi32_ps(_mm256_and_si256(_mm256_srli_epi32::<8>(word), byte)),
            _mm256_cvtepi32_ps(_mm256_and_si256(_mm256_srli_epi32::<16>(word), byte)),
        ]
    }

    /// `ImageRef::sample_bilinear4` of `tex` at the pixels' texture coordinates (3 or 4
    /// channels): the same operations per lane.
    ///
    /// Safety: `c` must hold source triangles and their vertices (empty lanes: triangle 0),
    /// with `tex` checked against the mesh and by `Shading::fits_lanes`.
    #[target_feature(enable = "avx2")]
    #[inline]
    #[allow(unsafe_code)]
    unsafe fn sample(tex: &Texture<'_>, c: &Corners) -> [__m256; 3] {
        let ut = match tex.uv_triangles {
            None => c.v,
            Some(ut) => {
                let at = _mm256_mullo_epi32(c.t, _mm256_set1_epi32(3));
                let p = ut.as_ptr().cast::<i32>();
                // SAFETY: 3·t + k < ut.len() for a source triangle t (checked with the mesh).
                unsafe {
                    [
                        _mm256_i32gather_epi32::<4>(p, at),
                        _mm256_i32gather_epi32::<4>(p, _mm256_add_epi32(at, _mm256_set1_epi32(1))),
                        _mm256_i32gather_epi32::<4>(p, _mm256_add_epi32(at, _mm256_set1_epi32(2))),
                    ]
                }
            }
        };
        // SAFETY: texture coordinate indices were checked against `uv` with the mesh.
        let (u, v) = unsafe {
            (
                interpolate(c, &ut, tex.uv.as_ptr(), 2, 0),
                interpolate(c, &ut, tex.uv.as_ptr(), 2, 1),
            )
        };
        let img = &tex.image;
        let (wd, ht, ch) = (img.width() as i32, img.height() as i32, img.channels() as i32);
        let half = _mm256_set1_ps(0.5);
        let x = _mm256_sub_ps(_mm256_mul_ps(u, _mm256_set1_ps(img.width() as f32)), half);
        let y = _mm256_sub_ps(_mm256_mul_ps(v, _mm256_set1_ps(img.height() as f32)), half);
        let zero = _mm256_setzero_ps();
        let (mx, my) = (
            _mm256_set1_ps((img.width() - 1) as f32),
            _mm256_set1_ps((img.height() - 1) as f32),
        );
        // f32::clamp(0, max), NaN kept (the sample is then NaN, as in the scalar code); the
        // indices come from a clamp that maps NaN into the image.
        let lo = |x: __m256| _mm256_blendv_ps(x, zero, _mm256_cmp_ps::<_CMP_LT_OQ>(x, zero));
        let hi = |x: __m256, m: __m256| _mm256_blendv_ps(x, m, _mm256_cmp_ps::<_CMP_LT_OQ>(m, x));
        let (x, y) = (hi(lo(x), mx), hi(lo(y), my));
        let x0 = _mm256_cvttps_epi32(_mm256_max_ps(_mm256_min_ps(x, mx), zero));
        let y0 = _mm256_cvttps_epi32(_mm256_max_ps(_mm256_min_ps(y, my), zero));
        let fx = _mm256_sub_ps(x, _mm256_cvtepi32_ps(x0));
        let fy = _mm256_sub_ps(y, _mm256_cvtepi32_ps(y0));
        let chv = _mm256_set1_epi32(ch);
        // dx = C where x0 + 1 < W, else 0; dy likewise, a row of W·C bytes.
        let dx = _mm256_and_si256(_mm256_cmpgt_epi32(_mm256_set1_epi32(wd - 1), x0), chv);
        let dy = _mm256_and_si256(
            _mm256_cmpgt_epi32(_mm256_set1_epi32(ht - 1), y0),
            _mm256_set1_epi32(wd * ch),
        );
        let p00 = _mm256_mullo_epi32(
            _mm256_add_epi32(_mm256_mullo_epi32(y0, _mm256_set1_epi32(wd)), x0),
            chv,
        );
        let data = img.data().as_ptr().cast::<i32>();
        // SAFETY: x0, y0 (and x0 + dx, y0 + dy) are in the image, which `fits_lanes` checked.
        let (t00, t01, t10, t11) = unsafe {
            (
                texel(data, ch, p00),
                texel(data, ch, _mm256_add_epi32(p00, dx)),
                texel(data, ch, _mm256_add_epi32(p00, dy)),
                texel(data, ch, _mm256_add_epi32(_mm256_add_epi32(p00, dy), dx)),
            )
        };
        let onef = _mm256_set1_ps(1.0);
        let (gx, gy) = (_mm256_sub_ps(onef, fx), _mm256_sub_ps(onef, fy));
        let (w00, w01) = (_mm256_mul_ps(gx, gy), _mm256_mul_ps(fx, gy));
        let (w10, w11) = (_mm256_mul_ps(gx, fy), _mm256_mul_ps(fx, fy));
        let mut out = [zero; 3];
        for k in 0..3 {
            out[k] = _mm256_add_ps(
                _mm256_add_ps(
                    _mm256_add_ps(_mm256_mul_ps(w00, t00[k]), _mm256_mul_ps(w01, t01[k])),
                    _mm256_mul_ps(w10, t10[k]),
                ),
                _mm256_mul_ps(w11, t11[k]),
            );
        }
        out
    }

    /// `Shading::shade_band` eight pixels at a time: `Shading::shade`'s operations per lane
    /// in its order, so the same bytes; the band's last pixels (fewer than eight) go to the
    /// scalar code. The caller checked `Shading::fits_lanes`.
    #[target_feature(enable = "avx2")]
    pub(super) fn shade_avx2(ctx: &Shading<'_>, vis: &Visible, img: &mut [u8]) {
        let n = vis.tag.len().min(img.len() / 3);
        let groups = n / 8;
        let l = ctx.light.direction;
        let ambient = _mm256_set1_ps(ctx.light.ambient);
        let diffuse = _mm256_set1_ps(ctx.light.diffuse);
        let highlight_on = ctx.light.specular != 0.0;
        let tinted = ctx.light.tinted;
        let specular = _mm256_set1_ps(if tinted {
            ctx.light.specular
        } else {
            ctx.light.specular * 255.0
        });
        let zero = _mm256_setzero_ps();
        let onef = _mm256_set1_ps(1.0);
        let sign = _mm256_set1_ps(-0.0);
        let bg = ctx.style.background.map(i32::from);
        let bg = _mm256_set1_epi32(bg[0] | bg[1] << 8 | bg[2] << 16);
        // Keeps bytes 0–2 of each 32-bit lane, packed into the low 12 bytes of each half.
        let pack = _mm256_setr_epi8(
            0, 1, 2, 4, 5, 6, 8, 9, 10, 12, 13, 14, -1, -1, -1, -1, 0, 1, 2, 4, 5, 6, 8, 9, 10, 12, 13, 14,
            -1, -1, -1, -1,
        );
        let tris = ctx.mesh.triangles.as_ptr().cast::<i32>();
        let normals = ctx.normals.as_ptr().cast::<f32>();
        for g in 0..groups {
            let i = 8 * g;
            let (Some(tag), Some(w0), Some(w1), Some(px)) = (
                vis.tag[i..].first_chunk::<8>(),
                vis.w0[i..].first_chunk::<8>(),
                vis.w1[i..].first_chunk::<8>(),
                img[3 * i..].first_chunk_mut::<24>(),
            ) else {
                return;
            };
            // SAFETY: arrays of 8 lanes of 32 bits: unaligned 256-bit loads.
            #[allow(unsafe_code)]
            let (tag, w0, w1) = unsafe {
                (
                    _mm256_loadu_si256(tag.as_ptr().cast()),
                    _mm256_loadu_ps(w0.as_ptr()),
                    _mm256_loadu_ps(w1.as_ptr()),
                )
            };
            let empty = _mm256_cmpeq_epi32(tag, _mm256_set1_epi32(EMPTY as i32));
            let rgb = if _mm256_movemask_ps(_mm256_castsi256_ps(empty)) == 0xff {
                bg
            } else {
                let t = _mm256_andnot_si256(empty, _mm256_and_si256(tag, _mm256_set1_epi32(!BACK as i32)));
                // The facing bit is the sign bit.
                let back = _mm256_castsi256_ps(_mm256_cmpgt_epi32(_mm256_setzero_si256(), tag));
                let at = _mm256_mullo_epi32(t, _mm256_set1_epi32(3));
                // SAFETY: 3·t + k < triangles.len() for a source triangle t (empty lanes: 0).
                #[allow(unsafe_code)]
                let v = unsafe {
                    [
                        _mm256_i32gather_epi32::<4>(tris, at),
                        _mm256_i32gather_epi32::<4>(tris, _mm256_add_epi32(at, _mm256_set1_epi32(1))),
                        _mm256_i32gather_epi32::<4>(tris, _mm256_add_epi32(at, _mm256_set1_epi32(2))),
                    ]
                };
                let c = Corners {
                    w: [w0, w1, _mm256_sub_ps(_mm256_sub_ps(onef, w0), w1)],
                    v,
                    t,
                };
                // SAFETY: vertex indices were checked against the vertices, one normal each.
                #[allow(unsafe_code)]
                let (nx, ny, nz) = unsafe {
                    (
                        interpolate(&c, &c.v, normals, 3, 0),
                        interpolate(&c, &c.v, normals, 3, 1),
                        interpolate(&c, &c.v, normals, 3, 2),
                    )
                };
                let len2 = _mm256_add_ps(
                    _mm256_add_ps(_mm256_mul_ps(nx, nx), _mm256_mul_ps(ny, ny)),
                    _mm256_mul_ps(nz, nz),
                );
                let usable = _mm256_and_ps(
                    _mm256_cmp_ps::<_CMP_LT_OQ>(zero, len2),
                    _mm256_cmp_ps::<_CMP_LT_OQ>(len2, _mm256_set1_ps(f32::INFINITY)),
                );
                let dot = _mm256_add_ps(
                    _mm256_add_ps(
                        _mm256_mul_ps(nx, _mm256_set1_ps(l[0])),
                        _mm256_mul_ps(ny, _mm256_set1_ps(l[1])),
                    ),
                    _mm256_mul_ps(nz, _mm256_set1_ps(l[2])),
                );
                let d = _mm256_div_ps(dot, _mm256_sqrt_ps(len2));
                let d = _mm256_xor_ps(d, _mm256_and_ps(back, sign));
                let cos = _mm256_blendv_ps(_mm256_set1_ps(-l[2]), d, usable);
                let lambert = _mm256_max_ps(cos, zero);
                let shade = _mm256_add_ps(ambient, _mm256_mul_ps(diffuse, lambert));
                // the highlight: `Shading::shade`'s operations, lane by lane
                let highlight = highlight_on.then(|| {
                    let h = ctx.half;
                    let dot = _mm256_add_ps(
                        _mm256_add_ps(
                            _mm256_mul_ps(nx, _mm256_set1_ps(h[0])),
                            _mm256_mul_ps(ny, _mm256_set1_ps(h[1])),
                        ),
                        _mm256_mul_ps(nz, _mm256_set1_ps(h[2])),
                    );
                    let d = _mm256_div_ps(dot, _mm256_sqrt_ps(len2));
                    let d = _mm256_xor_ps(d, _mm256_and_ps(back, sign));
                    let cos = _mm256_max_ps(_mm256_blendv_ps(_mm256_set1_ps(-h[2]), d, usable), zero);
                    let (mut r, mut b, mut e) = (onef, cos, ctx.light.shininess);
                    while e > 0 {
                        if e & 1 == 1 {
                            r = _mm256_mul_ps(r, b);
                        }
                        e >>= 1;
                        if e > 0 {
                            b = _mm256_mul_ps(b, b);
                        }
                    }
                    _mm256_mul_ps(specular, r)
                });
                let (shade, highlight) = match highlight {
                    Some(s) if tinted => (_mm256_add_ps(shade, s), None),
                    other => (shade, other),
                };
                // SAFETY: `c` holds source triangles and their vertices; the textures were
                // checked against the mesh and by `fits_lanes`.
                #[allow(unsafe_code)]
                let color = unsafe {
                    match (ctx.texture, ctx.blend) {
                        (None, _) => ctx.style.base_color.map(|b| _mm256_set1_ps(f32::from(b))),
                        (Some(tex), None) => sample(tex, &c),
                        (Some(a), Some(b)) if b.t <= 0.0 => sample(a, &c),
                        (Some(_), Some(b)) if b.t >= 1.0 => sample(&b.texture, &c),
                        (Some(a), Some(b)) => {
                            let (ca, cb) = (sample(a, &c), sample(&b.texture, &c));
                            let (s, t) = (_mm256_set1_ps(1.0 - b.t), _mm256_set1_ps(b.t));
                            let mut out = [zero; 3];
                            for k in 0..3 {
                                out[k] = _mm256_add_ps(_mm256_mul_ps(s, ca[k]), _mm256_mul_ps(t, cb[k]));
                            }
                            out
                        }
                    }
                };
                // to_u8(c·shade): v + ½ clamped to [0, 255] (NaN to 0), truncated.
                let max = _mm256_set1_ps(255.0);
                let mut rgb = _mm256_setzero_si256();
                for (k, ck) in color.into_iter().enumerate() {
                    let lit = _mm256_mul_ps(ck, shade);
                    let lit = highlight.map_or(lit, |s| _mm256_add_ps(lit, s));
                    let v = _mm256_add_ps(lit, _mm256_set1_ps(0.5));
                    let v = _mm256_min_ps(_mm256_max_ps(v, zero), max);
                    let byte = _mm256_cvttps_epi32(v);
                    rgb = _mm256_or_si256(rgb, _mm256_sllv_epi32(byte, _mm256_set1_epi32(8 * k as i32)));
                }
                _mm256_blendv_epi8(rgb, bg, empty)
            };
            let packed = _mm256_shuffle_epi8(rgb, pack);
            let mut out = [0u8; 28];
            // SAFETY: 16-byte stores at offsets 0 and 12 of a 28-byte array.
            #[allow(unsafe_code)]
            unsafe {
                _mm_storeu_si128(out.as_mut_ptr().cast(), _mm256_castsi256_si128(packed));
                _mm_storeu_si128(
                    out[12..].as_mut_ptr().cast(),
                    _mm256_extracti128_si256::<1>(packed),
                );
            }
            px.copy_from_slice(&out[..24]);
        }
        ctx.shade_pixels(vis, img, 8 * groups);
    }

    /// The portable box scan's per-lane depth test and writes (`Prim::draw`), eight lanes at
    /// a time: the same IEEE operations in the same order, so the same results. `at` is the
    /// index of the scan's first row's lane 0 in the band's buffers (rows of `w`).
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) fn box_scan_avx2<const PERSPECTIVE: bool>(
        scan: &BoxScan,
        zk: [f32; 3],
        tag: u32,
        at: usize,
        w: usize,
        dep: &mut [f32],
        vis: &mut Visible,
    ) {
        let lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        let (lo, hi) = (scan.lanes[0] as i32, scan.lanes[1] as i32);
        // Lanes lo..=hi: l > lo − 1 and hi + 1 > l.
        let inside = _mm256_and_si256(
            _mm256_cmpgt_epi32(lane, _mm256_set1_epi32(lo - 1)),
            _mm256_cmpgt_epi32(_mm256_set1_epi32(hi + 1), lane),
        );
        let lane_edge = |k: usize| {
            _mm256_add_epi32(
                _mm256_set1_epi32(scan.edge[k]),
                _mm256_mullo_epi32(lane, _mm256_set1_epi32(scan.step_x[k])),
            )
        };
        let mut e = [lane_edge(0), lane_edge(1), lane_edge(2)];
        let [s0, s1, s2] = scan.step_y;
        let step = [
            _mm256_set1_epi32(s0),
            _mm256_set1_epi32(s1),
            _mm256_set1_epi32(s2),
        ];
        let [t0, t1, t2] = scan.thresh;
        let thresh = [
            _mm256_set1_epi32(t0),
            _mm256_set1_epi32(t1),
            _mm256_set1_epi32(t2),
        ];
        let inv = _mm256_set1_ps(scan.inv_area);
        let z3 = [
            _mm256_set1_ps(zk[0]),
            _mm256_set1_ps(zk[1]),
            _mm256_set1_ps(zk[2]),
        ];
        let one = _mm256_set1_ps(1.0);
        let tag_v = _mm256_set1_epi32(tag as i32);
        let key = _mm256_set1_epi32((tag & !BACK) as i32);
        let low = _mm256_set1_epi32(!BACK as i32);
        for r in 0..scan.rows {
            let i = at + r * w;
            // E_k − thresh_k ≥ 0 for all k ⇔ the sign bit of their OR is clear.
            let m = _mm256_or_si256(
                _mm256_or_si256(
                    _mm256_sub_epi32(e[0], thresh[0]),
                    _mm256_sub_epi32(e[1], thresh[1]),
                ),
                _mm256_sub_epi32(e[2], thresh[2]),
            );
            let covered = _mm256_castsi256_ps(_mm256_andnot_si256(
                _mm256_cmpgt_epi32(_mm256_set1_epi32(0), m),
                inside,
            ));
            if _mm256_movemask_ps(covered) != 0 {
                let (Some(d), Some(t), Some(w0), Some(w1)) = (
                    dep[i..].first_chunk_mut::<BOX_LANES>(),
                    vis.tag[i..].first_chunk_mut::<BOX_LANES>(),
                    vis.w0[i..].first_chunk_mut::<BOX_LANES>(),
                    vis.w1[i..].first_chunk_mut::<BOX_LANES>(),
                ) else {
                    return;
                };
                let b = [
                    _mm256_mul_ps(_mm256_cvtepi32_ps(e[0]), inv),
                    _mm256_mul_ps(_mm256_cvtepi32_ps(e[1]), inv),
                    _mm256_mul_ps(_mm256_cvtepi32_ps(e[2]), inv),
                ];
                let s = _mm256_add_ps(
                    _mm256_add_ps(_mm256_mul_ps(b[0], z3[0]), _mm256_mul_ps(b[1], z3[1])),
                    _mm256_mul_ps(b[2], z3[2]),
                );
                let z = if PERSPECTIVE { _mm256_div_ps(one, s) } else { s };
                // SAFETY: `d`, `t`, `w0`, `w1` are arrays of 8 lanes of 32 bits: unaligned
                // 256-bit loads and stores within them.
                #[allow(unsafe_code)]
                unsafe {
                    // `black_box` hides that the blends below store back what was loaded, so
                    // LLVM keeps load + blend + store: it would otherwise emit masked stores
                    // (`vmaskmovps`), microcoded and several times slower on AMD Zen.
                    let dv = std::hint::black_box(_mm256_loadu_ps(d.as_ptr()));
                    let tv = std::hint::black_box(_mm256_loadu_si256(t.as_ptr().cast()));
                    // keep_nearer: nearer, or as near and earlier in the mesh (tags below 2^31
                    // once the facing bit is cleared, so the signed compare is exact).
                    let earlier = _mm256_cmpgt_epi32(_mm256_and_si256(tv, low), key);
                    let keep: __m256 = _mm256_and_ps(
                        covered,
                        _mm256_or_ps(
                            _mm256_cmp_ps::<_CMP_LT_OQ>(z, dv),
                            _mm256_and_ps(_mm256_cmp_ps::<_CMP_EQ_OQ>(z, dv), _mm256_castsi256_ps(earlier)),
                        ),
                    );
                    let (a0, a1) = if PERSPECTIVE {
                        (
                            _mm256_mul_ps(_mm256_mul_ps(b[0], z3[0]), z),
                            _mm256_mul_ps(_mm256_mul_ps(b[1], z3[1]), z),
                        )
                    } else {
                        (b[0], b[1])
                    };
                    _mm256_storeu_ps(d.as_mut_ptr(), _mm256_blendv_ps(dv, z, keep));
                    let tv = _mm256_castsi256_ps(tv);
                    let tn = _mm256_blendv_ps(tv, _mm256_castsi256_ps(tag_v), keep);
                    _mm256_storeu_si256(t.as_mut_ptr().cast(), _mm256_castps_si256(tn));
                    let w0v = std::hint::black_box(_mm256_loadu_ps(w0.as_ptr()));
                    _mm256_storeu_ps(w0.as_mut_ptr(), _mm256_blendv_ps(w0v, a0, keep));
                    let w1v = std::hint::black_box(_mm256_loadu_ps(w1.as_ptr()));
                    _mm256_storeu_ps(w1.as_mut_ptr(), _mm256_blendv_ps(w1v, a1, keep));
                }
            }
            for k in 0..3 {
                e[k] = _mm256_add_epi32(e[k], step[k]);
            }
        }
    }
}

/// Triangles whose bounding box is at most this many pixels a side are rasterized by testing
/// every pixel of the box rather than by spans.
const SMALL_BOX: i64 = BOX_LANES as i64;

/// Side of a square tile of the coarse depth test, in pixels (divides [`BAND_ROWS`]).
const TILE: usize = 8;

/// The farthest depth drawn per `TILE × TILE` tile of a band (`dep`, rows of `w`; `+inf` where
/// any pixel is still empty), row-major with `w.div_ceil(TILE)` tiles a row.
fn tile_far_depths(dep: &[f32], w: usize) -> Vec<f32> {
    let cols = w.div_ceil(TILE);
    let mut far = vec![f32::NEG_INFINITY; cols * dep.len().div_ceil(w * TILE)];
    for (r, row) in dep.chunks_exact(w).enumerate() {
        let tiles = &mut far[(r / TILE) * cols..][..cols];
        for (f, run) in tiles.iter_mut().zip(row.chunks(TILE)) {
            *f = run.iter().fold(*f, |m, &z| m.max(z));
        }
    }
    far
}

/// The depth test of the visibility pass: whether the fragment at depth `z` of the triangle
/// tagged `tag` is kept at pixel `i`, and if so records it. Nearer wins; on equal depths the
/// triangle earlier in the mesh (the smaller source index) wins, whatever the drawing order.
#[inline(always)]
fn keep_nearer(i: usize, z: f32, tag: u32, dep: &mut [f32], seen: &mut [u32]) -> bool {
    let keep = z < dep[i] || (z == dep[i] && tag & !BACK < seen[i] & !BACK);
    if keep {
        dep[i] = z;
        seen[i] = tag;
    }
    keep
}

/// The visibility buffer's tag for "no triangle".
const EMPTY: u32 = u32::MAX;
/// Tag bit of triangles seen from behind.
const BACK: u32 = 1 << 31;
/// Most triangles a mesh may have (tags keep the top bit for the facing).
pub const MAX_TRIANGLES: usize = (BACK - 1) as usize;

impl Prim {
    /// Draws the prim into the band's visibility buffer (`clip` is the band; `dep` and `vis`
    /// hold its rows): per pixel, keeps the fragment if [nearer](keep_nearer).
    #[inline(always)]
    fn draw<const PERSPECTIVE: bool, const AVX2: bool>(
        &self,
        clip: &Clip,
        dep: &mut [f32],
        vis: &mut Visible,
    ) {
        let tag = self.src | if self.tri.is_positive() { BACK } else { 0 };
        let zk = self.zk;
        let (w, y0) = (clip.x1, clip.y0);
        if self.corners.is_none()
            && let Some(scan) = self.tri.box_scan(clip)
        {
            let at = (scan.y - y0) * w + scan.x0;
            #[cfg(target_arch = "x86_64")]
            if AVX2 {
                // SAFETY: AVX2 is `true` only in the instantiation reached from
                // `x86::visibility_avx2`, called after runtime detection of AVX2.
                #[allow(unsafe_code)]
                unsafe {
                    x86::box_scan_avx2::<PERSPECTIVE>(&scan, zk, tag, at, w, dep, vis);
                }
                return;
            }
            scan.for_each_covered(|r, l, b| {
                let i = at + r * w + l;
                let s = b[0] * zk[0] + b[1] * zk[1] + b[2] * zk[2];
                let z = if PERSPECTIVE { 1.0 / s } else { s };
                if keep_nearer(i, z, tag, dep, &mut vis.tag) {
                    let a = self.attribute_weights(b, z, PERSPECTIVE);
                    vis.w0[i] = a[0];
                    vis.w1[i] = a[1];
                }
            });
            return;
        }
        let mut put = |i: usize, z: f32, b: [f32; 3]| {
            if keep_nearer(i, z, tag, dep, &mut vis.tag) {
                let a = self.attribute_weights(b, z, PERSPECTIVE);
                vis.w0[i] = a[0];
                vis.w1[i] = a[1];
            }
        };
        let (bw, bh) = self.tri.box_size();
        if bw <= SMALL_BOX && bh <= SMALL_BOX {
            self.tri.for_each_pixel_in_box(clip, |x, y, b| {
                let s = b[0] * zk[0] + b[1] * zk[1] + b[2] * zk[2];
                let z = if PERSPECTIVE { 1.0 / s } else { s };
                put((y - y0) * w + x, z, b);
            });
            return;
        }
        self.tri.for_each_span(clip, |span| {
            let row = (span.y - y0) * w;
            let (b, d) = (span.bary, span.dbary_dx);
            // Σ b_k·zk_k is affine along the row.
            let s0 = b[0] * zk[0] + b[1] * zk[1] + b[2] * zk[2];
            let ds = d[0] * zk[0] + d[1] * zk[1] + d[2] * zk[2];
            for x in span.x_start..span.x_end {
                let k = (x - span.x_start) as f32;
                let s = s0 + k * ds;
                let z = if PERSPECTIVE { 1.0 / s } else { s };
                put(row + x, z, [b[0] + k * d[0], b[1] + k * d[1], b[2] + k * d[2]]);
            }
        });
    }

    /// Whether the prim lies behind the farthest depth of every tile its bounding box overlaps
    /// in the band of `rows` rows from `y0` (`far` from [`tile_far_depths`]), with a margin
    /// above the rounding of the per-pixel depth, so that drawing it could change no pixel.
    fn is_hidden(&self, far: &[f32], w: usize, y0: usize, rows: usize, perspective: bool) -> bool {
        let (Some((c0, c1)), Some((r0, r1))) = (self.tri.col_range(), self.tri.row_range()) else {
            return true;
        };
        let cols = w.div_ceil(TILE);
        let (t0, t1) = (c0 / TILE, (c1 / TILE).min(cols - 1));
        let r0 = r0.max(y0) - y0;
        let r1 = (r1.min(y0 + rows - 1)).saturating_sub(y0);
        if t0 > t1 || r0 > r1 {
            return true;
        }
        let zk = self.zk;
        let near = if perspective {
            // Depth is 1 / Σ b_k·zk_k with zk = 1/z > 0: no nearer than 1 / max zk.
            let s = zk[0].max(zk[1]).max(zk[2]);
            1.0 / (s * (1.0 + DEPTH_MARGIN))
        } else {
            let lo = zk[0].min(zk[1]).min(zk[2]);
            let hi = zk[0].abs().max(zk[1].abs()).max(zk[2].abs());
            lo - hi * DEPTH_MARGIN
        };
        (r0 / TILE..=r1 / TILE).all(|tr| far[tr * cols + t0..=tr * cols + t1].iter().all(|&f| near > f))
    }

    /// Weights of the source triangle's corners at screen-space weights `b` and depth `z`:
    /// perspective-correct (`b_k / z_k`, normalized, i.e. `b_k·zk_k·z`), then composed with the
    /// corners of a clipped prim.
    #[inline]
    fn attribute_weights(&self, b: [f32; 3], z: f32, perspective: bool) -> [f32; 2] {
        let mut w = if perspective {
            [
                b[0] * self.zk[0] * z,
                b[1] * self.zk[1] * z,
                b[2] * self.zk[2] * z,
            ]
        } else {
            b
        };
        if let Some(c) = &self.corners {
            w = [
                w[0] * c[0][0] + w[1] * c[1][0] + w[2] * c[2][0],
                w[0] * c[0][1] + w[1] * c[1][1] + w[2] * c[2][1],
                w[0] * c[0][2] + w[1] * c[1][2] + w[2] * c[2][2],
            ];
        }
        [w[0], w[1]]
    }
}

/// Relative bound on the rounding of a pixel's interpolated depth below its triangle's nearest
/// corner (f32 weights that sum to 1 within a few ulps), with a wide safety factor.
const DEPTH_MARGIN: f32 = 1e-5;

/// Triangles per unit of parallel setup.
const SETUP_CHUNK: usize = 4096;

/// The prims of a run of triangles, and for each band the indices of those that touch it.
struct Chunk {
    prims: Vec<Prim>,
    bins: Vec<Vec<u32>>,
    /// How many of its triangles have an area on screen.
    drawable: usize,
}

/// Prepares triangle `t`: pushes its prims (one; two when the near plane cuts off a corner;
/// up to five a piece when a vertex lies beyond the rasterizer's range and the triangle is
/// clipped to it). With `cull`, triangles seen from behind are dropped. Returns whether the
/// triangle has an area on screen (culled or not), for [`Rendered::drawable`].
fn setup(
    t: usize,
    triangles: &[u32],
    cam: &[[f32; 3]],
    screen: &[Option<Snapped>],
    camera: &Camera,
    cull: bool,
    out: &mut Vec<Prim>,
) -> Result<bool> {
    let idx = [
        triangles[3 * t] as usize,
        triangles[3 * t + 1] as usize,
        triangles[3 * t + 2] as usize,
    ];
    let q = [cam[idx[0]], cam[idx[1]], cam[idx[2]]];
    let snapped = [screen[idx[0]], screen[idx[1]], screen[idx[2]]];
    let near = match camera.projection {
        Projection::Orthographic => None,
        Projection::Perspective { near } => Some(near as f32),
    };
    let inside = near.map_or([true; 3], |near| q.map(|p| p[2] >= near));
    if inside.iter().all(|&b| b) {
        if let [Some(a), Some(b), Some(c)] = snapped {
            // The common case: the whole triangle, its vertices snapped once for the mesh.
            let Some(tri) = Triangle::from_snapped([a, b, c]) else {
                return Ok(false);
            };
            let zk = if near.is_some() {
                q.map(|p| 1.0 / p[2])
            } else {
                q.map(|p| p[2])
            };
            push_prim(out, cull, tri, t, zk, None)?;
            return Ok(true);
        }
        let corners = std::array::from_fn(|k| Corner {
            q: q[k],
            bary: E[k],
            snapped: snapped[k],
        });
        return emit(t, corners, camera, cull, out);
    }
    let Some(near) = near else {
        return Ok(false);
    };
    if !inside.iter().any(|&b| b) {
        return Ok(false);
    }
    // Sutherland–Hodgman against z = near, carrying barycentric coordinates in the source. An
    // edge's crossing is computed from its inside end, so the two triangles sharing the edge
    // find the same point.
    let mut poly = [Corner {
        q: [0.0; 3],
        bary: [0.0; 3],
        snapped: None,
    }; 4];
    let mut len = 0;
    for k in 0..3 {
        let j = (k + 1) % 3;
        if inside[k] {
            poly[len] = Corner {
                q: q[k],
                bary: E[k],
                snapped: snapped[k],
            };
            len += 1;
        }
        if inside[k] != inside[j] {
            let (a, b) = if inside[k] { (k, j) } else { (j, k) };
            let s = (near - q[a][2]) / (q[b][2] - q[a][2]);
            let lerp = |u: [f32; 3], v: [f32; 3]| std::array::from_fn(|d| u[d] + s * (v[d] - u[d]));
            let mut p: [f32; 3] = lerp(q[a], q[b]);
            p[2] = near;
            poly[len] = Corner {
                q: p,
                bary: lerp(E[a], E[b]),
                snapped: None,
            };
            len += 1;
        }
    }
    let mut area = false;
    for fan in 1..len - 1 {
        area |= emit(t, [poly[0], poly[fan], poly[fan + 1]], camera, cull, out)?;
    }
    Ok(area)
}

/// The rows of the identity: a triangle's own vertices as barycentric weights.
const E: [[f32; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// A corner of a piece of a triangle: its camera-frame point, its weights of the source
/// triangle's vertices, and its snapped pixel when it is a mesh vertex within the raster range.
#[derive(Debug, Clone, Copy)]
struct Corner {
    q: [f32; 3],
    bary: [f32; 3],
    snapped: Option<Snapped>,
}

/// Pushes the prim(s) of a piece of triangle `t` (all in front of the near plane), clipping it
/// to the rasterizer's range where a corner lies beyond it ([`clip_to_range`], in pixels; the
/// new corners' depths and weights are the perspective-correct ones of the piece). Returns
/// whether it has an area on screen.
fn emit(t: usize, c: [Corner; 3], camera: &Camera, cull: bool, out: &mut Vec<Prim>) -> Result<bool> {
    let perspective = matches!(camera.projection, Projection::Perspective { .. });
    let pixel = |q: [f32; 3]| camera.to_pixel(q.map(f64::from));
    let snapped = c.map(|k| k.snapped.or_else(|| Snapped::new_f64(pixel(k.q))));
    if let [Some(a), Some(b), Some(d)] = snapped {
        let Some(tri) = Triangle::from_snapped([a, b, d]) else {
            return Ok(false);
        };
        let zk = c.map(|k| if perspective { 1.0 / k.q[2] } else { k.q[2] });
        push_prim(out, cull, tri, t, zk, Some(c.map(|k| k.bary)))?;
        return Ok(true);
    }
    let pts = c.map(|k| pixel(k.q));
    if pts.iter().flatten().any(|v| !v.is_finite()) {
        // Only an absurd camera (a focal length near f64's range) gets here: nothing to clip.
        return Ok(false);
    }
    // Depth data of the corners: perspective 1/z (interpolates linearly on screen), else z.
    let zk = c.map(|k| {
        if perspective {
            1.0 / f64::from(k.q[2])
        } else {
            f64::from(k.q[2])
        }
    });
    let clipped = clip_to_range(pts);
    let mut area = false;
    for piece in clipped.fan() {
        let mut tri_pts = [None; 3];
        let mut piece_zk = [0f32; 3];
        let mut piece_bary = [[0f32; 3]; 3];
        for (v, vert) in piece.iter().enumerate() {
            tri_pts[v] = match vert.corner {
                Some(k) => snapped[k],
                None => Snapped::new_f64(vert.p),
            };
            // Screen weights β to the piece's corners' weights λ: perspective-correct.
            let key: f64 = (0..3).map(|k| vert.bary[k] * zk[k]).sum();
            let lambda: [f64; 3] = if perspective {
                std::array::from_fn(|k| vert.bary[k] * zk[k] / key)
            } else {
                vert.bary
            };
            piece_zk[v] = key as f32;
            piece_bary[v] = std::array::from_fn(|j| {
                (0..3).map(|k| lambda[k] * f64::from(c[k].bary[j])).sum::<f64>() as f32
            });
        }
        let [Some(a), Some(b), Some(d)] = tri_pts else {
            continue;
        };
        let Some(tri) = Triangle::from_snapped([a, b, d]) else {
            continue;
        };
        area = true;
        push_prim(out, cull, tri, t, piece_zk, Some(piece_bary))?;
    }
    Ok(area)
}

/// Pushes the prim of (a piece of) source triangle `t` unless `cull` drops it (seen from
/// behind), growing the chunk's list fallibly. `corners`: the piece's corners' weights of the
/// source triangle's vertices, `None` for the whole triangle.
#[inline]
fn push_prim(
    out: &mut Vec<Prim>,
    cull: bool,
    tri: Triangle,
    t: usize,
    zk: [f32; 3],
    corners: Option<[[f32; 3]; 3]>,
) -> Result<()> {
    if cull && tri.is_positive() {
        return Ok(());
    }
    let prim = Prim {
        tri,
        src: t as u32,
        zk,
        corners: corners.map(Box::new),
    };
    mem::push(out, "triangles", "the triangle setup", prim)
}

struct Shading<'a> {
    mesh: &'a Mesh<'a>,
    texture: Option<&'a Texture<'a>>,
    blend: Option<&'a Blend<'a>>,
    normals: &'a [[f32; 3]],
    style: &'a Style,
    light: Light,
    /// The highlight's unit half vector (camera frame).
    half: [f32; 3],
}

impl Shading<'_> {
    /// The shading pass of a band: `img` gets the colour of each pixel of `vis` (the
    /// background where it is empty).
    fn shade_band(&self, lanes: Lanes, vis: &Visible, img: &mut [u8]) {
        #[cfg(target_arch = "x86_64")]
        if lanes == Lanes::Avx2 && self.fits_lanes() {
            // SAFETY: `Lanes::Avx2` is only chosen after runtime detection of AVX2, and
            // `fits_lanes` checked what `shade_avx2` requires of the arrays.
            #[allow(unsafe_code)]
            unsafe {
                x86::shade_avx2(self, vis, img);
            }
            return;
        }
        let _ = lanes;
        self.shade_pixels(vis, img, 0);
    }

    /// The scalar shading of pixels `first..` of a band (see [`Shading::shade_band`]).
    fn shade_pixels(&self, vis: &Visible, img: &mut [u8], first: usize) {
        for (i, px) in img.chunks_exact_mut(3).enumerate().skip(first) {
            let tag = vis.tag[i];
            let rgb = if tag == EMPTY {
                self.style.background
            } else {
                self.shade(tag, [vis.w0[i], vis.w1[i]])
            };
            px.copy_from_slice(&rgb);
        }
    }

    /// Whether the vector shading pass takes this render: textures of 3 or 4 channels (a
    /// 3-channel one of at least two pixels, so that a texel's 4-byte read around it stays in
    /// the image), and every array small enough for 32-bit gather offsets.
    #[cfg(target_arch = "x86_64")]
    fn fits_lanes(&self) -> bool {
        const LIMIT: usize = i32::MAX as usize;
        let texture_fits = |t: &Texture<'_>| {
            let img = &t.image;
            matches!(img.channels(), 3 | 4)
                && img.data().len() >= 4
                && img.data().len() <= LIMIT
                && t.uv.len() <= LIMIT
        };
        self.mesh.triangles.len() <= LIMIT
            && 3 * self.normals.len() <= LIMIT
            && self.texture.is_none_or(texture_fits)
            && self.blend.is_none_or(|b| texture_fits(&b.texture))
    }

    /// The colour of a visible pixel of the tagged source triangle, at attribute weights
    /// `(w0, w1, 1 − w0 − w1)` of its corners.
    #[inline]
    fn shade(&self, tag: u32, w: [f32; 2]) -> [u8; 3] {
        let w = [w[0], w[1], 1.0 - w[0] - w[1]];
        let t = (tag & !BACK) as usize;
        let tri = &self.mesh.triangles[3 * t..3 * t + 3];
        let mut n = [0f32; 3];
        for k in 0..3 {
            let nk = self.normals[tri[k] as usize];
            n[0] += w[k] * nk[0];
            n[1] += w[k] * nk[1];
            n[2] += w[k] * nk[2];
        }
        // max(0, n̂·l) with n̂ = ±n/|n| (flipped when seen from behind: clockwise on screen in
        // y-down pixels = the winding normal points away from the camera, so light the side we
        // see); with no usable normal, n̂ faces the camera.
        let len2 = n[0] * n[0] + n[1] * n[1] + n[2] * n[2];
        let facing = |l: [f32; 3]| {
            if len2 > 0.0 && len2.is_finite() {
                let d = (n[0] * l[0] + n[1] * l[1] + n[2] * l[2]) / len2.sqrt();
                if tag & BACK != 0 { -d } else { d }
            } else {
                -l[2]
            }
        };
        let lambert = facing(self.light.direction).max(0.0);
        let shade = self.light.ambient + self.light.diffuse * lambert;
        let lobe =
            (self.light.specular != 0.0).then(|| powi(facing(self.half).max(0.0), self.light.shininess));
        let (shade, highlight) = match lobe {
            None => (shade, None),
            Some(p) if self.light.tinted => (shade + self.light.specular * p, None),
            Some(p) => (shade, Some(self.light.specular * 255.0 * p)),
        };
        let color = match (self.texture, self.blend) {
            (None, _) => self.style.base_color.map(f32::from),
            (Some(tex), None) => sample(tex, tri, t, w),
            (Some(a), Some(b)) => {
                // Skipping the zero-weight side keeps t = 0 and t = 1 exactly single renders.
                if b.t <= 0.0 {
                    sample(a, tri, t, w)
                } else if b.t >= 1.0 {
                    sample(&b.texture, tri, t, w)
                } else {
                    let (ca, cb) = (sample(a, tri, t, w), sample(&b.texture, tri, t, w));
                    let s = 1.0 - b.t;
                    [
                        s * ca[0] + b.t * cb[0],
                        s * ca[1] + b.t * cb[1],
                        s * ca[2] + b.t * cb[2],
                    ]
                }
            }
        };
        match highlight {
            None => color.map(|c| to_u8(c * shade)),
            Some(s) => color.map(|c| to_u8(c * shade + s)),
        }
    }
}

/// Texture `tex` at attribute weights `w` of triangle `t` (mesh corners `tri`): bilinear, grey
/// for 1–2 channels, RGB for 3–4.
#[inline]
fn sample(tex: &Texture<'_>, tri: &[u32], t: usize, w: [f32; 3]) -> [f32; 3] {
    let ut = tex.uv_triangles.map_or(tri, |ut| &ut[3 * t..3 * t + 3]);
    let (mut u, mut v) = (0f32, 0f32);
    for k in 0..3 {
        let j = ut[k] as usize * 2;
        u += w[k] * tex.uv[j];
        v += w[k] * tex.uv[j + 1];
    }
    let img = &tex.image;
    let (x, y) = uv_to_pixel(u, v, img.width(), img.height());
    // The samplers with the channel count known at compile time: the values of
    // `ImageRef::sample_bilinear`, without its per-channel loop and `floor` call.
    match img.channels() {
        1 => [img.sample_bilinear_n::<1>(x, y)[0]; 3],
        2 => [img.sample_bilinear_n::<2>(x, y)[0]; 3],
        3 => {
            let c = img.sample_bilinear4::<3>(x, y);
            [c[0], c[1], c[2]]
        }
        _ => {
            let c = img.sample_bilinear4::<MAX_CHANNELS>(x, y);
            [c[0], c[1], c[2]]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn front_camera(size: usize, projection: Projection, distance: f64) -> Camera {
        // Model +z towards the camera: R = diag(1, -1, -1).
        Camera {
            rotation: [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]],
            translation: [0.0, 0.0, distance],
            focal: match projection {
                Projection::Orthographic => size as f64 / 2.5,
                Projection::Perspective { .. } => size as f64 * distance / 2.5,
            },
            principal: [(size as f64 - 1.0) / 2.0; 2],
            width: size,
            height: size,
            projection,
        }
    }

    fn style() -> Style {
        Style {
            background: [0, 0, 0],
            base_color: [200, 200, 200],
            light: Light {
                direction: [0.0, 0.0, -1.0],
                ambient: 0.2,
                diffuse: 0.8,
                specular: 0.0,
                shininess: 1,
                tinted: false,
            },
            cull_backfaces: false,
        }
    }

    /// [`style`] with a highlight, from the upper left (an odd exponent: every squaring step).
    fn shiny() -> Style {
        Style {
            light: Light {
                direction: [-0.3, -0.4, -1.0],
                ambient: 0.2,
                diffuse: 0.6,
                specular: 0.35,
                shininess: 13,
                tinted: false,
            },
            ..style()
        }
    }

    #[test]
    fn the_highlight_adds_white_where_normals_face_the_half_vector() {
        let (v, t) = uv_sphere(48);
        let mesh = Mesh {
            vertices: &v,
            triangles: &t,
            normals: None,
        };
        let cam = front_camera(65, Projection::Orthographic, 3.0);
        let mut dull = style();
        dull.light.direction = [0.0, 0.0, -1.0];
        let mut shiny = dull;
        shiny.light.specular = 0.5;
        shiny.light.shininess = 20;
        let a = render_blend(&mesh, None, None, &cam, &dull).unwrap();
        let b = render_blend(&mesh, None, None, &cam, &shiny).unwrap();
        // light at the viewer: h = (0, 0, −1), the highlight at the sphere's centre
        let at = |img: &[u8], col: usize, row: usize| img[3 * (row * 65 + col)];
        let (c, r) = (32, 32);
        assert_eq!(at(&b.image, c, r), 255, "200·1 + 127.5 saturates");
        assert!(at(&b.image, c, r) > at(&a.image, c, r));
        // far from the centre (n·h small) the lobe has faded: the same pixel within rounding
        let (c2, r2) = (32, 32 + 24);
        assert!(a.depth[r2 * 65 + c2].is_finite());
        assert!(i32::from(at(&b.image, c2, r2)) - i32::from(at(&a.image, c2, r2)) <= 1);
        // a zero weight renders exactly the image without a highlight
        let mut zero = shiny;
        zero.light.specular = 0.0;
        assert_eq!(
            render_blend(&mesh, None, None, &cam, &zero).unwrap().image,
            a.image
        );
        // tinted: part of the shading, so a black surface stays black and a grey one gains
        // its own share
        let mut tinted = shiny;
        tinted.light.tinted = true;
        tinted.base_color = [0, 0, 0];
        let black = render_blend(&mesh, None, None, &cam, &tinted).unwrap();
        assert!(black.image.iter().all(|&b| b == 0));
        tinted.base_color = [100, 100, 100];
        let grey = render_blend(&mesh, None, None, &cam, &tinted).unwrap();
        assert_eq!(at(&grey.image, c, r), 150, "100 · (0.2 + 0.8 + 0.5)");
        assert_eq!(powi(0.5, 13), 0.5f32.powi(13));
        assert_eq!(powi(0.7, 0), 1.0);
    }

    /// [`style`] with the texture's colours unshaded.
    fn unlit() -> Style {
        Style {
            light: Light {
                direction: [0.0, 0.0, -1.0],
                ambient: 1.0,
                diffuse: 0.0,
                specular: 0.0,
                shininess: 1,
                tinted: false,
            },
            ..style()
        }
    }

    /// A closed octahedron of radius 1, wound counter-clockwise seen from outside.
    fn octahedron() -> (Vec<f32>, Vec<u32>) {
        let v = vec![
            1., 0., 0., -1., 0., 0., 0., 1., 0., 0., -1., 0., 0., 0., 1., 0., 0., -1.,
        ];
        let t = vec![
            0, 2, 4, 2, 1, 4, 1, 3, 4, 3, 0, 4, 2, 0, 5, 1, 2, 5, 3, 1, 5, 0, 3, 5,
        ];
        (v, t)
    }

    #[test]
    fn octahedron_depth_and_silhouette() {
        let (v, t) = octahedron();
        let mesh = Mesh {
            vertices: &v,
            triangles: &t,
            normals: None,
        };
        for projection in [Projection::Orthographic, Projection::Perspective { near: 0.1 }] {
            let cam = front_camera(33, projection, 5.0);
            let out = render(&mesh, None, &cam, &style()).unwrap();
            // The centre pixel sees the +z tip at depth 4.
            let c = 16 * 33 + 16;
            assert!(
                (out.depth[c] - 4.0).abs() < 1e-3,
                "{projection:?}: {}",
                out.depth[c]
            );
            assert!(out.depth[0].is_infinite());
            assert_eq!(&out.image[0..3], &[0, 0, 0]);
            // Lit from the camera: bright facets.
            assert!(out.image[3 * c] > 100);
        }
    }

    #[test]
    fn depth_map_is_the_renders_depth_bit_for_bit() {
        let (v, t) = uv_sphere(24);
        // a second, nearer sphere overlapping the first: occlusion and exact ties at the seam
        let mut v2 = v.clone();
        v2.extend(
            v.chunks_exact(3)
                .flat_map(|p| [0.5 * p[0] + 0.4, 0.5 * p[1], 0.5 * p[2] - 0.6]),
        );
        let n = (v.len() / 3) as u32;
        let mut t2 = t.clone();
        t2.extend(t.iter().map(|i| i + n));
        let mesh = Mesh {
            vertices: &v2,
            triangles: &t2,
            normals: None,
        };
        for projection in [Projection::Orthographic, Projection::Perspective { near: 0.1 }] {
            for size in [1, 7, 64, 129] {
                let cam = front_camera(size, projection, 5.0);
                let want = render(&mesh, None, &cam, &style()).unwrap().depth;
                let got = depth_map(&mesh, &cam).unwrap();
                assert_eq!(want.len(), got.len());
                for (a, b) in want.iter().zip(&got) {
                    assert_eq!(a.to_bits(), b.to_bits(), "{projection:?} at {size}");
                }
            }
        }
        // bad input: the same errors as a render's
        let bad = Mesh {
            vertices: &v2,
            triangles: &[0, 1, u32::MAX],
            normals: None,
        };
        let cam = front_camera(16, Projection::Orthographic, 5.0);
        assert!(depth_map(&bad, &cam).is_err());
    }

    /// A closed UV sphere of radius 1, `n` rings of `2n` quads, wound counter-clockwise seen
    /// from outside.
    fn uv_sphere(n: usize) -> (Vec<f32>, Vec<u32>) {
        let mut v = Vec::new();
        for i in 0..=n {
            let th = std::f32::consts::PI * i as f32 / n as f32;
            for j in 0..2 * n {
                let ph = std::f32::consts::PI * j as f32 / n as f32;
                v.extend([th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin()]);
            }
        }
        let m = 2 * n as u32;
        let mut t = Vec::new();
        for i in 0..n as u32 {
            for j in 0..m {
                let (a, b) = (i * m + j, i * m + (j + 1) % m);
                let (c, d) = (a + m, b + m);
                t.extend([a, b, c, b, d, c]);
            }
        }
        (v, t)
    }

    #[test]
    fn skipping_hidden_back_faces_changes_no_pixel() {
        // A sphere with a cap cut away towards the camera: through the hole, its inside (seen
        // from behind) is visible. Depth by brute force: every triangle at every pixel it
        // covers, nearest kept.
        let (v, t) = uv_sphere(24);
        let t: Vec<u32> = t
            .chunks_exact(3)
            .filter(|c| c.iter().map(|&i| v[3 * i as usize + 2]).sum::<f32>() < 3.0 * 0.6)
            .flatten()
            .copied()
            .collect();
        // And a wall facing the camera behind a small square seen from behind, just in front
        // of it: every tile is full after the front-facing pass, yet the square shows.
        let (mut v2, mut t2) = (v.clone(), t.clone());
        let base = (v2.len() / 3) as u32;
        v2.extend([-3f32, -3., -1.2, 3., -3., -1.2, 3., 3., -1.2, -3., 3., -1.2]);
        v2.extend([
            -0.5f32, -0.5, -1.15, 0.5, -0.5, -1.15, 0.5, 0.5, -1.15, -0.5, 0.5, -1.15,
        ]);
        t2.extend([0u32, 1, 2, 0, 2, 3].map(|i| base + i));
        t2.extend([0u32, 2, 1, 0, 3, 2].map(|i| base + 4 + i));
        let wall: Vec<u32> = t2[t.len()..].to_vec();
        for (v, t) in [(&v, &t), (&v2, &wall)] {
            let mesh = Mesh {
                vertices: v,
                triangles: t,
                normals: None,
            };
            for projection in [Projection::Orthographic, Projection::Perspective { near: 0.1 }] {
                let cam = front_camera(96, projection, 4.0);
                let out = render(&mesh, None, &cam, &style()).unwrap();
                let mut want = vec![f32::INFINITY; 96 * 96];
                for tri in t.chunks_exact(3) {
                    let q = [tri[0], tri[1], tri[2]].map(|i| {
                        let i = 3 * i as usize;
                        let p = [f64::from(v[i]), f64::from(v[i + 1]), f64::from(v[i + 2])];
                        let c = cam.to_camera(p);
                        let s = cam.to_pixel(c);
                        ([s[0] as f32, s[1] as f32], c[2] as f32)
                    });
                    if let Some(r) = Triangle::new([q[0].0, q[1].0, q[2].0]) {
                        r.for_each_pixel(&Clip::image(96, 96), |x, y, b| {
                            let z = match projection {
                                Projection::Orthographic => b[0] * q[0].1 + b[1] * q[1].1 + b[2] * q[2].1,
                                Projection::Perspective { .. } => {
                                    1.0 / (b[0] / q[0].1 + b[1] / q[1].1 + b[2] / q[2].1)
                                }
                            };
                            want[y * 96 + x] = want[y * 96 + x].min(z);
                        });
                    }
                }
                for (i, (&got, &want)) in out.depth.iter().zip(&want).enumerate() {
                    assert_eq!(got.is_finite(), want.is_finite(), "{projection:?} pixel {i}");
                    if want.is_finite() {
                        assert!(
                            (got - want).abs() < 1e-4,
                            "{projection:?} pixel {i}: {got} vs {want}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn vertex_normals_are_the_serial_sums_whatever_the_threads() {
        let (v, t) = uv_sphere(60); // 7320 vertices: two ranges or more
        let mut want = vec![[0f32; 3]; v.len() / 3];
        for c in t.chunks_exact(3) {
            let p = |i: u32| [v[3 * i as usize], v[3 * i as usize + 1], v[3 * i as usize + 2]];
            let fc = cross(sub(p(c[1]), p(c[0])), sub(p(c[2]), p(c[0])));
            for &i in c {
                for k in 0..3 {
                    want[i as usize][k] += fc[k];
                }
            }
        }
        let want: Vec<[f32; 3]> = want.into_iter().map(normalize).collect();
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            assert_eq!(
                pool.install(|| vertex_normals(&v, &t).unwrap()),
                want,
                "{threads} threads"
            );
        }
    }

    #[test]
    fn every_instruction_set_gives_the_same_image() {
        // A bumpy sphere small enough that most triangles take the box scan, some the spans,
        // with the camera inside it (clipped prims, back faces) and at the image's border
        // (shifted windows); images narrower than the lanes take the scalar box scan, and
        // widths not a multiple of 8 end their bands' shading in scalar code.
        // Every triangle comes twice, the copy sampling another texel: exact ties in depth,
        // which the earlier triangle must win.
        let (mut v, mut t) = uv_sphere(40);
        for p in v.chunks_exact_mut(3) {
            let r = 1.0 + 0.05 * (7.0 * p[0]).sin() * (5.0 * p[1]).cos();
            p.iter_mut().for_each(|c| *c *= r);
        }
        let n_vertices = v.len() / 3;
        let n_tris = t.len() / 3;
        t.extend_from_within(..);
        let uv = [0.25f32, 0.5, 0.75, 0.5];
        let uv_triangles: Vec<u32> = (0..2 * n_tris)
            .flat_map(|i| [u32::from(i >= n_tris); 3])
            .collect();
        let texels = [40u8, 90, 140, 250, 200, 150];
        let ties = Texture {
            image: ImageRef::new("texture", &texels, 1, 2, 3).unwrap(),
            uv: &uv,
            uv_triangles: Some(&uv_triangles),
        };
        // Per-vertex uv reaching past [0, 1] (clamped sampling) on small noisy textures of 3
        // and 4 channels; normals given, zero on the top cap (the camera-facing fallback).
        let uv_vertex: Vec<f32> = v
            .chunks_exact(3)
            .flat_map(|p| [0.8 * p[0] + 0.5, 0.7 * p[1] + 0.5])
            .collect();
        let noise = |n: usize, seed: u32| -> Vec<u8> {
            (0..n as u32)
                .map(|i| (i.wrapping_mul(2_654_435_761) ^ seed).rotate_left(7) as u8)
                .collect()
        };
        let (rgb, rgba) = (noise(7 * 5 * 3, 1), noise(6 * 9 * 4, 2));
        let tex3 = Texture {
            image: ImageRef::new("texture", &rgb, 7, 5, 3).unwrap(),
            uv: &uv_vertex,
            uv_triangles: None,
        };
        let tex4 = Texture {
            image: ImageRef::new("texture", &rgba, 6, 9, 4).unwrap(),
            uv: &uv_vertex,
            uv_triangles: None,
        };
        let normals: Vec<f32> = (0..n_vertices)
            .flat_map(|i| {
                let p = &v[3 * i..3 * i + 3];
                if p[1] > 0.6 { [0.0; 3] } else { [p[0], p[1], p[2]] }
            })
            .collect();
        let mut lanes = vec![Lanes::Portable];
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            lanes.push(Lanes::Avx2);
        }
        for (size, projection, distance) in [
            (97, Projection::Orthographic, 3.0),
            (64, Projection::Perspective { near: 0.1 }, 2.2),
            (80, Projection::Perspective { near: 0.05 }, 0.5),
            (7, Projection::Orthographic, 3.0),
        ] {
            let mut cam = front_camera(size, projection, distance);
            cam.principal[0] += size as f64 * 0.3;
            let unlit = render_with(
                &Mesh {
                    vertices: &v,
                    triangles: &t,
                    normals: None,
                },
                Some(&ties),
                None,
                &cam,
                &unlit(),
                Lanes::Portable,
            )
            .unwrap();
            assert!(unlit.depth.iter().any(|d| d.is_finite()));
            assert!(
                unlit
                    .image
                    .chunks_exact(3)
                    .all(|p| p == [0, 0, 0] || p == [40, 90, 140]),
                "{size} {projection:?}: a later copy won a tie"
            );
            type Case<'a> = (Option<&'a [f32]>, Option<&'a Texture<'a>>, Option<Blend<'a>>);
            let cases: [Case<'_>; 7] = [
                (None, None, None),
                (None, Some(&ties), None),
                (None, Some(&tex3), None),
                (Some(&normals), Some(&tex4), None),
                (
                    None,
                    Some(&tex3),
                    Some(Blend {
                        texture: ties,
                        t: 0.3,
                    }),
                ),
                (
                    Some(&normals),
                    Some(&tex3),
                    Some(Blend {
                        texture: tex3,
                        t: 1.0,
                    }),
                ),
                (
                    None,
                    Some(&tex4),
                    Some(Blend {
                        texture: tex4,
                        t: 0.0,
                    }),
                ),
            ];
            for (case, (normals, texture, blend)) in cases.iter().enumerate() {
                let mesh = Mesh {
                    vertices: &v,
                    triangles: &t,
                    normals: *normals,
                };
                let mut tinted = shiny();
                tinted.light.tinted = true;
                for (k, st) in [style(), shiny(), tinted].iter().enumerate() {
                    let renders: Vec<Rendered> = lanes
                        .iter()
                        .map(|&l| render_with(&mesh, *texture, blend.as_ref(), &cam, st, l).unwrap())
                        .collect();
                    for r in &renders[1..] {
                        let at = format!("{size} {projection:?}, case {case}, style {k}");
                        assert_eq!(r.image, renders[0].image, "{at}");
                        let bits = |d: &[f32]| d.iter().map(|z| z.to_bits()).collect::<Vec<u32>>();
                        assert_eq!(bits(&r.depth), bits(&renders[0].depth), "{at}");
                    }
                }
            }
        }
    }

    #[test]
    fn equal_depths_keep_the_earliest_triangle_whatever_its_facing() {
        // Two coincident quads with their own vertices: one seen from behind (black texel),
        // one from the front (white texel). Whichever comes first in the mesh is drawn,
        // although the renderer draws front-facing triangles first.
        let quad = [-1f32, -1., 0., 1., -1., 0., 1., 1., 0., -1., 1., 0.];
        let v: Vec<f32> = quad.iter().chain(&quad).copied().collect();
        let back = [0u32, 2, 1, 0, 3, 2]; // clockwise seen from the camera (model +z)
        let front = [4u32, 5, 6, 4, 6, 7];
        let texels = [0u8, 0, 0, 255, 255, 255];
        let image = ImageRef::new("texture", &texels, 1, 2, 3).unwrap();
        let uv = [[0.25f32, 0.5]; 4]
            .iter()
            .chain(&[[0.75f32, 0.5]; 4])
            .flatten()
            .copied()
            .collect::<Vec<f32>>();
        let texture = Texture {
            image,
            uv: &uv,
            uv_triangles: None,
        };
        let cam = front_camera(16, Projection::Orthographic, 3.0);
        for (first, second, want) in [(back, front, 0u8), (front, back, 255)] {
            let t: Vec<u32> = first.iter().chain(&second).copied().collect();
            let mesh = Mesh {
                vertices: &v,
                triangles: &t,
                normals: None,
            };
            let mut st = style();
            st.light = Light {
                direction: [0.0, 0.0, -1.0],
                ambient: 1.0,
                diffuse: 0.0,
                specular: 0.0,
                shininess: 1,
                tinted: false,
            };
            let out = render_blend(&mesh, Some(&texture), None, &cam, &st).unwrap();
            let c = 3 * (8 * 16 + 8);
            assert_eq!(out.image[c], want, "first quad {first:?}");
        }
    }

    #[test]
    fn near_plane_clips_instead_of_dropping() {
        // A big quad at z from -10 to +10 (model), camera at z = 5 looking down -z in
        // perspective: the quad crosses the near plane; the part in front must be drawn.
        let v = vec![-1., -1., 10., 1., -1., 10., 1., 1., -10., -1., 1., -10.];
        let t = vec![0, 1, 2, 0, 2, 3];
        let mesh = Mesh {
            vertices: &v,
            triangles: &t,
            normals: None,
        };
        let cam = front_camera(64, Projection::Perspective { near: 0.5 }, 5.0);
        let out = render(&mesh, None, &cam, &style()).unwrap();
        let covered = out.depth.iter().filter(|d| d.is_finite()).count();
        assert!(covered > 100);
        assert!(
            out.depth
                .iter()
                .filter(|d| d.is_finite())
                .all(|&d| d >= 0.5 - 1e-4)
        );
    }

    #[test]
    fn shared_edges_leave_no_holes() {
        // A quad split in two, filling the frame: every pixel is covered.
        let v = vec![-2., -2., 0., 2., -2., 0., 2., 2., 0., -2., 2., 0.];
        let t = vec![0, 1, 2, 0, 2, 3];
        let mesh = Mesh {
            vertices: &v,
            triangles: &t,
            normals: None,
        };
        let cam = front_camera(40, Projection::Orthographic, 3.0);
        let out = render(&mesh, None, &cam, &style()).unwrap();
        assert!(out.depth.iter().all(|&d| (d - 3.0).abs() < 1e-5));
    }

    #[test]
    fn far_vertices_are_clipped_to_the_same_image() {
        // A tilted, textured plane, once as a quad within the rasterizer's range and once as a
        // fan around an image point whose other vertices lie 10^9 model units away (10^10
        // pixels): clipped, not dropped, with the same depths, texture and shading. Over the
        // image the far vertices weigh ~1e-9, so the fan samples the centre's texel: the quad
        // does so everywhere.
        let plane = |x: f32, y: f32| [x, y, 0.1 * x + 0.05 * y];
        let near: Vec<[f32; 3]> = [[-10.0, -10.0], [10.0, -10.0], [10.0, 10.0], [-10.0, 10.0]]
            .map(|[x, y]| plane(x, y))
            .to_vec();
        let mut far = vec![plane(0.1, -0.2)];
        for deg in [0.0f32, 100.0, 200.0, 290.0] {
            let a = deg.to_radians();
            far.push(plane(1e9 * a.cos(), 1e9 * a.sin()));
        }
        let centre = [0.3, 0.6];
        let near_uv = [centre; 4];
        let far_uv = [centre, [0.9, 0.1], [0.1, 0.9], [0.95, 0.95], [0.05, 0.05]];
        let texels: Vec<u8> = (0..32 * 32 * 3).map(|i| ((i * 37) % 251) as u8).collect();
        let image = ImageRef::new("texture", &texels, 32, 32, 3).unwrap();
        let render_plane = |v: &[[f32; 3]], uv: &[[f32; 2]], t: &[u32], cam: &Camera| {
            let flat: Vec<f32> = v.iter().flatten().copied().collect();
            let uv: Vec<f32> = uv.iter().flatten().copied().collect();
            let tex = Texture {
                image,
                uv: &uv,
                uv_triangles: None,
            };
            let mesh = Mesh {
                vertices: &flat,
                triangles: t,
                normals: None,
            };
            render(&mesh, Some(&tex), cam, &style()).unwrap()
        };
        for projection in [Projection::Orthographic, Projection::Perspective { near: 0.1 }] {
            let cam = front_camera(40, projection, 6.0);
            let want = render_plane(&near, &near_uv, &[0, 1, 2, 0, 2, 3], &cam);
            let got = render_plane(&far, &far_uv, &[0, 1, 2, 0, 2, 3, 0, 3, 4, 0, 4, 1], &cam);
            assert_eq!((want.drawable, got.drawable), (2, 4));
            for (i, (g, w)) in got.depth.iter().zip(&want.depth).enumerate() {
                assert!(
                    w.is_finite() && (g - w).abs() <= 1e-4 * w,
                    "{projection:?} pixel {i}: {g} vs {w}"
                );
            }
            let off = got
                .image
                .iter()
                .zip(&want.image)
                .filter(|(g, w)| g.abs_diff(**w) > 1)
                .count();
            assert_eq!(off, 0, "{projection:?}");
        }
    }

    #[test]
    fn camera_frame_overflow_is_an_error_naming_vertices() {
        let v = vec![-2., -2., 0., 2., -2., 0., 3e38, 2., -3e38];
        let t = vec![0, 1, 2];
        let mesh = Mesh {
            vertices: &v,
            triangles: &t,
            normals: None,
        };
        let mut cam = front_camera(16, Projection::Orthographic, 3.0);
        let (c, s) = (0.6f64, 0.8f64); // about y: x' = c·x − s·z overflows for vertex 2
        cam.rotation = [[c, 0.0, -s], [0.0, -1.0, 0.0], [-s, 0.0, -c]];
        let err = render(&mesh, None, &cam, &style()).unwrap_err().to_string();
        assert!(err.starts_with("vertices: vertex 2 at (300000000000000000000000000000000000000, 2, -300000000000000000000000000000000000000)"), "{err}");
        assert!(err.contains("beyond float32's range"), "{err}");
    }

    #[test]
    fn bad_input_is_reported() {
        let (v, t) = octahedron();
        let cam = front_camera(8, Projection::Orthographic, 5.0);
        let bad_t = vec![0, 1, 9];
        let mesh = Mesh {
            vertices: &v,
            triangles: &bad_t,
            normals: None,
        };
        assert!(matches!(
            render(&mesh, None, &cam, &style()),
            Err(CoreError::Index { arg: "triangles", .. })
        ));
        let mut nan_v = v.clone();
        nan_v[4] = f32::NAN;
        let mesh = Mesh {
            vertices: &nan_v,
            triangles: &t,
            normals: None,
        };
        assert!(matches!(
            render(&mesh, None, &cam, &style()),
            Err(CoreError::NonFinite { arg: "vertices", .. })
        ));
        let mesh = Mesh {
            vertices: &v,
            triangles: &t,
            normals: None,
        };
        let zero = Camera { width: 0, ..cam };
        assert!(render(&mesh, None, &zero, &style()).is_err());
        let tex_data = [0u8; 12];
        let image = ImageRef::new("texture", &tex_data, 2, 2, 3).unwrap();
        let short_uv = [0.0f32; 4];
        let tex = Texture {
            image,
            uv: &short_uv,
            uv_triangles: None,
        };
        assert!(matches!(
            render(&mesh, Some(&tex), &cam, &style()),
            Err(CoreError::Value { arg: "uv", .. })
        ));
    }

    #[test]
    fn blend_is_the_mix_of_the_two_renders() {
        // A quad filling the frame, two 4x4 textures with different gradients and uv.
        let v = vec![-2., -2., 0., 2., -2., 0., 2., 2., 0., -2., 2., 0.];
        let t = vec![0, 1, 2, 0, 2, 3];
        let mesh = Mesh {
            vertices: &v,
            triangles: &t,
            normals: None,
        };
        let da: Vec<u8> = (0..48).map(|i| (i * 5) as u8).collect();
        let db: Vec<u8> = (0..48).map(|i| 255 - (i * 3) as u8).collect();
        let uva = [0.0f32, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0];
        let uvb = [0.1f32, 0.9, 0.8, 1.0, 1.0, 0.2, 0.0, 0.1];
        let a = Texture {
            image: ImageRef::new("texture", &da, 4, 4, 3).unwrap(),
            uv: &uva,
            uv_triangles: None,
        };
        let b = Texture {
            image: ImageRef::new("texture", &db, 4, 4, 3).unwrap(),
            uv: &uvb,
            uv_triangles: None,
        };
        for projection in [Projection::Orthographic, Projection::Perspective { near: 0.1 }] {
            let cam = front_camera(24, projection, 3.0);
            let ra = render(&mesh, Some(&a), &cam, &style()).unwrap();
            let rb = render(&mesh, Some(&b), &cam, &style()).unwrap();
            let at = |t: f32| {
                let blend = Blend { texture: b, t };
                render_blend(&mesh, Some(&a), Some(&blend), &cam, &style()).unwrap()
            };
            assert_eq!(at(0.0), ra);
            assert_eq!(at(1.0), rb);
            let half = at(0.25);
            assert_eq!(half.depth, ra.depth);
            for ((&h, &x), &y) in half.image.iter().zip(&ra.image).zip(&rb.image) {
                let mix = 0.75 * f32::from(x) + 0.25 * f32::from(y);
                assert!((f32::from(h) - mix).abs() <= 1.0, "{h} vs {mix}");
            }
        }
        // Bad blends are reported.
        let cam = front_camera(8, Projection::Orthographic, 3.0);
        let bad_t = Blend { texture: b, t: 1.5 };
        assert!(matches!(
            render_blend(&mesh, Some(&a), Some(&bad_t), &cam, &style()),
            Err(CoreError::Value { arg: "t", .. })
        ));
        let grey = [0u8; 16];
        let g = Texture {
            image: ImageRef::new("texture_b", &grey, 4, 4, 1).unwrap(),
            ..b
        };
        let bad_c = Blend { texture: g, t: 0.5 };
        assert!(matches!(
            render_blend(&mesh, Some(&a), Some(&bad_c), &cam, &style()),
            Err(CoreError::Value { arg: "texture_b", .. })
        ));
        let short = [0.0f32; 4];
        let bad_uv = Blend {
            texture: Texture { uv: &short, ..b },
            t: 0.5,
        };
        assert!(matches!(
            render_blend(&mesh, Some(&a), Some(&bad_uv), &cam, &style()),
            Err(CoreError::Value { arg: "uv_b", .. })
        ));
        let ok = Blend { texture: b, t: 0.5 };
        assert!(matches!(
            render_blend(&mesh, None, Some(&ok), &cam, &style()),
            Err(CoreError::Value { arg: "texture_b", .. })
        ));
    }
}
