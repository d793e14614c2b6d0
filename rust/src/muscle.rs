//! Waters-style linear muscles (paper §3, eqs. 5–7), their playback path, and the jaw (eq. 8).
//!
//! A muscle has a bone end `B` (Table 1's V2, the apex of its zone of influence) and a skin end
//! `S` (V1). For a vertex `P` let `D = ‖P − B‖` and `μ` be the angle between `S − B` and `P − B`.
//! `P` is affected only if `μ ≤ Ω` (the zone angle) and `D ≤ Rf` (SPEC §3).
//!
//! **Combination.** Every muscle acts on the *neutral* mesh and the displacements add up, so the
//! displaced mesh is `V0 + Σ c_m·B_m(V0)`, where `B_m` is muscle `m`'s displacement field at unit
//! contraction. Each muscle is exactly linear in its contraction, i.e. a morph target; this is what
//! makes the [`Player`] (precompute every `B_m` once, then a frame is a sparse sum) equal to the
//! direct path [`displace`]. SimpleFace instead applies its muscles in sequence, each to the mesh
//! the previous ones left, which is neither linear nor order-independent.
//!
//! **Midline.** A muscle's zone may reach across the face's midline (`x = 0`) into the zone of
//! its mirror: then a vertex there is pulled by both, and near the midline their pulls add up to
//! more than either (Table 2's sad Frontalis_Inner and angry/disgust Lateral_Corigator fold the
//! skin between the brows over itself). With `midline = δ > 0` a muscle of side `s` = ±1 (given
//! per muscle, or else the sign of its two ends' mean `x`; 0: on the midline, not split) acts on
//! its own half only, handing over to its mirror across `|x| < δ` with the weight
//! `w = q²(3 − 2q)`, `q = clamp((s·x + δ)/(2δ), 0, 1)`:
//! the two weights sum to 1, so at the midline the pair moves skin as far as one muscle does.
//! `δ = 0` (the default of the kernels) is the rule as SPEC §3 reads it. The weight multiplies
//! the unit field, so muscles stay linear in their contractions.
//!
//! Geometry is evaluated in `f64` (vertices arrive as `f32`); the result is rounded to `f32` once.
//!
//! **Speed.** The direct path splits the vertices into rayon tasks of `CHUNK`, copied to
//! structure-of-arrays form; muscles whose zone cannot reach a chunk's bounding box, then a
//! `GROUP`'s, are culled (vertex order in meshes is spatially coherent). Each tile of `LANES`
//! vertices then runs a branch-free zone test per remaining muscle and, if a lane is in the zone,
//! the displacement, with the fall-offs' `acos` and `cos` as inline polynomials, so it
//! vectorizes; on x86-64 CPUs the same code runs from `#[target_feature]` builds for AVX-512
//! (one register per tile) or AVX2 + FMA, chosen at run time (the `x86` module's `unsafe` calls).
//! The jaw works the same way, skipping tiles whose weights are all 0, with an inline sin/cos.

use std::f64::consts::FRAC_PI_2;

use rayon::prelude::*;

use crate::error::{CoreError, Result, check_finite_f32, check_finite_f64};
use crate::mem;

/// Values per muscle in the flat parameter layout: skin (3), bone (3), Rs, Rf, Ω in degrees, K.
pub const MUSCLE_FIELDS: usize = 10;

/// The largest zone angle Ω accepted, in degrees (exclusive). SimpleFace's angular factor divides
/// by cos Ω, which vanishes at 90° and flips sign beyond; a zone wider than a half-space has no
/// anatomical reading either. Table 1's widest zone is 65°.
pub const MAX_ZONE_DEG: f64 = 90.0;

/// SimpleFace's contraction unit: Table 2's factors are 0.02 × SimpleFace's expression values
/// (SPEC §3), so the SimpleFace rule uses `v = contraction / 0.02`.
pub const SIMPLEFACE_UNIT: f64 = 0.02;

/// Vertices per block of the playback layout (local indices fit in `u16`).
const BLOCK: usize = 2048;

/// Vertices per rayon task in the direct path and the jaw.
const CHUNK: usize = 1024;

/// Vertices per culling group of the direct path (see [`Prepared::reaches`]); divides `CHUNK`
/// and is a multiple of `LANES`.
const GROUP: usize = 64;

/// One muscle of Table 1, in the model frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MuscleParams {
    /// Skin insertion `S` (Table 1's V1).
    pub skin: [f64; 3],
    /// Bone attachment `B` (Table 1's V2): the apex of the zone, the point skin is pulled towards.
    pub bone: [f64; 3],
    /// Start of the radial fall-off `Rs` (> 0).
    pub rs: f64,
    /// End of the radial fall-off `Rf` (> `Rs`).
    pub rf: f64,
    /// Zone angle `Ω` in degrees, in (0, [`MAX_ZONE_DEG`]).
    pub zone_deg: f64,
    /// Spring constant `K` of eq. 5 (finite; used by the paper rule only).
    pub k: f64,
}

impl MuscleParams {
    /// Reads one muscle from `MUSCLE_FIELDS` values: skin, bone, Rs, Rf, Ω (degrees), K.
    /// Returns `None` if `row` is shorter than that.
    pub fn from_flat(row: &[f64]) -> Option<Self> {
        match *row {
            [sx, sy, sz, bx, by, bz, rs, rf, zone_deg, k, ..] => Some(MuscleParams {
                skin: [sx, sy, sz],
                bone: [bx, by, bz],
                rs,
                rf,
                zone_deg,
                k,
            }),
            _ => None,
        }
    }

    /// Checks the parameters; errors name `muscles` and the muscle's index.
    pub fn validate(&self, index: usize) -> Result<()> {
        let bad = |msg: String| Err(CoreError::value("muscles", format!("muscle {index}: {msg}")));
        let values = [self.skin, self.bone].concat();
        if values
            .iter()
            .chain([self.rs, self.rf, self.zone_deg, self.k].iter())
            .any(|v| !v.is_finite())
        {
            return bad("every parameter must be finite".into());
        }
        // Finite by now, so the plain comparisons are exact negations.
        if self.rs <= 0.0 {
            return bad(format!("rs must be > 0, got {}", self.rs));
        }
        if self.rf <= self.rs {
            return bad(format!(
                "rf must be > rs, got rf = {} and rs = {}",
                self.rf, self.rs
            ));
        }
        if !(self.zone_deg > 0.0 && self.zone_deg < MAX_ZONE_DEG) {
            return bad(format!(
                "zone_deg must lie in (0, {MAX_ZONE_DEG}), got {}",
                self.zone_deg
            ));
        }
        if norm(sub(self.skin, self.bone)) == 0.0 {
            return bad("skin and bone ends coincide".into());
        }
        Ok(())
    }
}

/// Parses and validates a flat `(M, MUSCLE_FIELDS)` parameter array.
pub fn muscles_from_flat(flat: &[f64]) -> Result<Vec<MuscleParams>> {
    if !flat.len().is_multiple_of(MUSCLE_FIELDS) {
        return Err(CoreError::value(
            "muscles",
            format!(
                "expected a multiple of {MUSCLE_FIELDS} values, got {}",
                flat.len()
            ),
        ));
    }
    let muscles: Vec<MuscleParams> = mem::collect(
        "muscles",
        "the muscle table",
        flat.len() / MUSCLE_FIELDS,
        flat.chunks_exact(MUSCLE_FIELDS)
            .filter_map(MuscleParams::from_flat),
    )?;
    for (i, m) in muscles.iter().enumerate() {
        m.validate(i)?;
    }
    Ok(muscles)
}

/// How a muscle moves a vertex in its zone.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rule {
    /// The paper's rule (eqs. 5–7 as SPEC §3 reads them): `P` moves towards `B`, along
    /// `(B − P)/D`, by the length `K·A·R·c`, with `A = cos(μ/Ω·π/2)` (eq. 6) and
    /// `R = cos((1 − D/Rs)·π/2)` for `D < Rs`, `cos((D − Rs)/(Rf − Rs)·π/2)` for
    /// `Rs ≤ D ≤ Rf` (eq. 7).
    Paper,
    /// Keith Waters' SimpleFace rule, which Table 2's factors were made for:
    /// `P += (P − B)·v·(1 − cos μ / cos Ω)·R′`, `v = c / 0.02`, `R′ = 1` for `D < Rs` and
    /// `cos((D − Rs)/(Rf − Rs)·π/2)` for `Rs ≤ D ≤ Rf`. `K` is not used.
    ///
    /// Checked against the public SimpleFace sources (`activate_muscle` in a port of Waters'
    /// code): the apex is the muscle's attachment end, a vertex is in the zone when
    /// `cos μ ≥ cos Ω` and `D ≤ fin` (= Rf), the angular factor is `val·(1 − cos μ / cos Ω)`
    /// (≤ 0, so the vertex moves towards the apex), the radial factor is 1 below `fstart`
    /// (= Rs) and `cos((D − fstart)/(fin − fstart)·90°)` from there to `fin`, and the
    /// displacement is `(P − apex)` times both. Decisions where facers differs on purpose:
    /// SimpleFace adds each muscle's displacement to the mesh the previous muscles left and
    /// visits a vertex once per incident polygon (so shared vertices move several times);
    /// facers moves each vertex once, from the neutral mesh, so muscles add up linearly.
    /// SimpleFace's per-muscle clamp (Table 1's K / 0.02) limits the user's input there, not
    /// the kernel, and is not applied here (it would break linearity).
    SimpleFace,
}

impl Rule {
    /// `"paper"` or `"simpleface"`.
    pub fn parse(name: &str) -> Result<Rule> {
        match name {
            "paper" => Ok(Rule::Paper),
            "simpleface" => Ok(Rule::SimpleFace),
            other => Err(CoreError::value(
                "rule",
                format!("unknown rule {other:?}; expected \"paper\" or \"simpleface\""),
            )),
        }
    }
}

#[inline]
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

/// A muscle with everything per-muscle precomputed for the inner loop.
#[derive(Debug, Clone, Copy)]
struct Prepared {
    /// A box holding the zone, for culling (see [`Prepared::reaches`]).
    zone_box: Aabb,
    bone: [f64; 3],
    /// Unit vector from `B` towards `S`: the zone's axis.
    axis: [f64; 3],
    cos_zone: f64,
    sin_zone: f64,
    cos2_zone: f64,
    inv_cos_zone: f64,
    /// 1/Ω, 1/Rs and 1/(Rf − Rs): the inner loop multiplies instead of dividing.
    k_zone: f64,
    k_inner: f64,
    k_band: f64,
    rs: f64,
    rf2: f64,
    k: f64,
    rule: Rule,
    /// The midline weight's `q = clamp(mid_a·x + mid_b, 0, 1)`: `s/(2δ)` and ½, or 0 and 1
    /// (weight 1 everywhere) when the muscle is not split at the midline.
    mid_a: f64,
    mid_b: f64,
}

impl Prepared {
    fn new(m: &MuscleParams, rule: Rule, midline: f64, side: Option<f64>) -> Self {
        let a = sub(m.skin, m.bone);
        let len = norm(a);
        let zone = m.zone_deg.to_radians();
        let axis = [a[0] / len, a[1] / len, a[2] / len];
        // The zone's bounding box: the apex plus the cone's cap of radius Rf. Along coordinate k
        // the cap reaches Rf·max u_k over the unit vectors u within Ω of the axis, which is 1 if
        // e_k itself is within Ω, else cos(angle(axis, e_k) − Ω); the apex bounds it by 0.
        let cap_max = |along: f64| {
            let angle = along.clamp(-1.0, 1.0).acos();
            if angle <= zone { 1.0 } else { (angle - zone).cos() }
        };
        let mut zone_box = Aabb {
            lo: std::array::from_fn(|k| m.bone[k] - m.rf * cap_max(-axis[k]).max(0.0)),
            hi: std::array::from_fn(|k| m.bone[k] + m.rf * cap_max(axis[k]).max(0.0)),
        };
        // Split at the midline: the weight is 0 beyond x = −s·δ, so the box stops there too.
        let mean_x = m.skin[0] + m.bone[0];
        let side = match side {
            _ if midline <= 0.0 => 0.0,
            Some(s) => s,
            None if mean_x != 0.0 => mean_x.signum(),
            None => 0.0,
        };
        let (mid_a, mid_b) = if side == 0.0 {
            (0.0, 1.0)
        } else {
            (side / (2.0 * midline), 0.5)
        };
        if side > 0.0 {
            zone_box.lo[0] = zone_box.lo[0].max(-midline);
        } else if side < 0.0 {
            zone_box.hi[0] = zone_box.hi[0].min(midline);
        }
        Prepared {
            zone_box,
            bone: m.bone,
            axis,
            cos_zone: zone.cos(),
            sin_zone: zone.sin(),
            cos2_zone: zone.cos() * zone.cos(),
            inv_cos_zone: 1.0 / zone.cos(),
            k_zone: 1.0 / zone,
            k_inner: 1.0 / m.rs,
            k_band: 1.0 / (m.rf - m.rs),
            rs: m.rs,
            rf2: m.rf * m.rf,
            k: m.k,
            rule,
            mid_a,
            mid_b,
        }
    }

    /// The midline weight at `x` (see the module docs): 1 for a muscle not split there.
    #[inline(always)]
    fn midline_weight(&self, x: f64) -> f64 {
        let q = self.mid_a.mul_add(x, self.mid_b).clamp(0.0, 1.0);
        q * q * 2.0f64.mul_add(-q, 3.0)
    }

    /// Whether `tile` may hold vertices of the zone: its box must meet the zone's box and the
    /// sphere of radius `Rf` about `B`, and its bounding sphere must meet the zone's cone.
    /// A cheap, conservative cull: vertex order in meshes is spatially coherent, so most tiles
    /// of a few dozen vertices lie far from most muscles.
    #[inline]
    fn reaches(&self, tile: &Aabb) -> bool {
        self.reaches_sphere(tile) && self.reaches_cone(tile)
    }

    /// The first part of [`Prepared::reaches`]: `tile` meets the zone's box and the sphere of
    /// radius `Rf` about `B`. Branch-free and inline; used alone per group, where the tile
    /// kernel's zone test is cheaper than the cone test.
    #[inline(always)]
    fn reaches_sphere(&self, tile: &Aabb) -> bool {
        let mut d2 = 0.0;
        let mut overlap = true;
        for k in 0..3 {
            let b = self.bone[k];
            overlap &= (tile.hi[k] >= self.zone_box.lo[k]) & (tile.lo[k] <= self.zone_box.hi[k]);
            let gap = (tile.lo[k] - b).max(b - tile.hi[k]).max(0.0);
            d2 += gap * gap;
        }
        overlap & (d2 <= self.rf2)
    }

    /// The second part of [`Prepared::reaches`]: the bounding sphere of `tile` meets the cone.
    #[inline]
    fn reaches_cone(&self, tile: &Aabb) -> bool {
        // A ball of radius r at distance L > r from the apex meets the cone iff the angle
        // between its centre and the axis is at most Ω + δ, sin δ = r/L; Ω + δ < π, where cos
        // is decreasing, so compare cosines: cos(Ω + δ) = cos Ω cos δ − sin Ω sin δ.
        let centre: [f64; 3] = std::array::from_fn(|k| 0.5 * (tile.lo[k] + tile.hi[k]));
        let radius = 0.5 * norm(sub(tile.hi, tile.lo));
        let w = sub(centre, self.bone);
        let len = norm(w);
        if len <= radius {
            return true;
        }
        let sin_d = radius / len;
        let cos_d = (1.0 - sin_d * sin_d).sqrt();
        dot(w, self.axis) >= len * (self.cos_zone * cos_d - self.sin_zone * sin_d)
    }

    /// The displacement of `p` at unit contraction, or `None` outside the zone.
    // Inlined into the vertex loops: a call per (vertex, muscle) pair costs more than the test.
    #[inline(always)]
    fn unit_displacement(&self, p: [f64; 3]) -> Option<[f64; 3]> {
        let d = sub(p, self.bone);
        let d2 = dot(d, d);
        let along = dot(d, self.axis);
        let w = self.midline_weight(p[0]);
        if !self.in_zone(d2, along) || w == 0.0 {
            return None;
        }
        let s = self.scale(d2, along) * w;
        Some([d[0] * s, d[1] * s, d[2] * s])
    }

    /// Whether a vertex at `d = P − B` with `d2 = ‖d‖²` and `along = d·axis` is in the zone.
    #[inline(always)]
    fn in_zone(&self, d2: f64, along: f64) -> bool {
        // Outside the sphere of radius Rf, or at the apex itself, where the direction of pull
        // is undefined (the paper's R vanishes there; SimpleFace skips it too).
        // μ ≤ Ω ⇔ cos μ ≥ cos Ω ⇔ (as cos Ω > 0 for Ω < 90°) d·a ≥ 0 and (d·a)² ≥ cos²Ω·D²:
        // vertices outside the cone are rejected without a square root or a division.
        // Non-short-circuit `&`, so the test compiles to vector compares in the tile kernel.
        (d2 <= self.rf2) & (d2 > 0.0) & (along >= 0.0) & (along * along >= self.cos2_zone * d2)
    }

    /// The displacement of an in-zone vertex at unit contraction is `d·scale`.
    #[inline(always)]
    fn scale(&self, d2: f64, along: f64) -> f64 {
        match self.rule {
            Rule::Paper => self.scale_paper(d2, along),
            Rule::SimpleFace => self.scale_simpleface(d2, along),
        }
    }

    /// [`Prepared::scale`] for [`Rule::Paper`]. Branch-free (both pieces of R are evaluated
    /// and one selected) so that it vectorizes.
    #[inline(always)]
    fn scale_paper(&self, d2: f64, along: f64) -> f64 {
        let dist = d2.sqrt();
        let inv_dist = 1.0 / dist;
        let cos_mu = (along * inv_dist).min(1.0);
        // eq. 6: A = cos(μ/Ω · π/2), 1 on the axis, 0 on the zone's boundary.
        let a = cos_half_pi(acos_unit(cos_mu) * self.k_zone);
        // eq. 7: R rises from 0 at the apex to 1 at Rs, then falls back to 0 at Rf.
        // Both pieces are cos(x·π/2) of a different x: select x (from two plain values, so
        // the select stays a blend), evaluate once.
        let x_inner = (self.rs - dist) * self.k_inner;
        let x_outer = (dist - self.rs) * self.k_band;
        let x = if dist < self.rs { x_inner } else { x_outer };
        let r = cos_half_pi(x);
        // eq. 5: a pull of length K·A·R towards B, i.e. along −d/D.
        -self.k * a * r * inv_dist
    }

    /// [`Prepared::scale`] for [`Rule::SimpleFace`], branch-free.
    #[inline(always)]
    fn scale_simpleface(&self, d2: f64, along: f64) -> f64 {
        let dist = d2.sqrt();
        let cos_mu = (along / dist).min(1.0);
        // cos μ ≥ cos Ω > 0 in the zone, so this factor is ≤ 0: P moves towards B by a
        // fraction of its distance, largest on the axis and 0 on the boundary.
        let angular = 1.0 - cos_mu * self.inv_cos_zone;
        let outer = cos_half_pi((dist - self.rs) * self.k_band);
        let r = if dist < self.rs { 1.0 } else { outer };
        angular * r * (1.0 / SIMPLEFACE_UNIT)
    }
}

/// `cos(x·π/2)` for `x` in [0, 1] (clamped), the shape of every fall-off in eqs. 6–7.
///
/// Its Taylor series to the `x¹⁶` term, evaluated inline: on [0, 1] the series alternates with
/// decreasing terms, so the error is below the first omitted term, `(π/2)¹⁸/18! < 6e-13`. A
/// polynomial lets the inner loop overlap independent vertices, where a call to `cos` would
/// serialize them (it was a third of the kernel's time).
#[inline(always)]
fn cos_half_pi(x: f64) -> f64 {
    // (−1)ⁿ (π/2)²ⁿ / (2n)!, n = 0..=8.
    const C: [f64; 9] = [
        1.0,
        -1.2337005501361697,
        0.253669507901048,
        -0.020863480763352957,
        0.0009192602748394263,
        -2.5202042373060596e-05,
        4.710874778818169e-07,
        -6.386603083791849e-09,
        6.565963114979468e-11,
    ];
    let x = x.clamp(0.0, 1.0);
    let y = x * x;
    // `mul_add` is one instruction in the AVX2 + FMA build of the tile kernel, and a correctly
    // rounded libm call elsewhere, so every path computes the same bits.
    C.iter().rev().fold(0.0f64, |acc, &c| acc.mul_add(y, c))
}

/// `acos(x)` for `x` in [0, 1] (clamped): the angle μ of a vertex in a zone, where
/// `cos μ ≥ cos Ω > 0`. Error below 1e-14 rad.
///
/// Both halves reduce to `asin(z)` with `z ≤ 1/2`: `acos x = 2·asin(√((1 − x)/2))` for
/// `x ≥ 1/2` (well conditioned near the axis, where `1 − x` is exact) and `π/2 − asin x`
/// below. `asin(z) = z·F(z²)` with `F` a degree-10 polynomial fitted on [0, 1/4]
/// (Chebyshev least squares, max error 1.3e-14). Inline, so the vertex loop does not wait on
/// a libm call per vertex.
#[inline(always)]
fn acos_unit(x: f64) -> f64 {
    const F: [f64; 11] = [
        1.0000000000000124,
        0.1666666666605196,
        0.07500000075479715,
        0.044642816926488076,
        0.030383098752001764,
        0.02235233117966837,
        0.01756756435722004,
        0.012470014735964107,
        0.018148133842989817,
        -0.0076540322773453705,
        0.03172540891765376,
    ];
    let x = x.clamp(0.0, 1.0);
    let near_axis = x >= 0.5;
    let z = if near_axis { ((1.0 - x) * 0.5).sqrt() } else { x };
    let z2 = z * z;
    let asin = z * F.iter().rev().fold(0.0f64, |acc, &c| acc.mul_add(z2, c));
    if near_axis { 2.0 * asin } else { FRAC_PI_2 - asin }
}

fn check_vertices(vertices: &[f32]) -> Result<usize> {
    if vertices.is_empty() {
        return Err(CoreError::value("vertices", "array is empty"));
    }
    if !vertices.len().is_multiple_of(3) {
        return Err(CoreError::value(
            "vertices",
            format!(
                "expected (N, 3) values, got {} (not a multiple of 3)",
                vertices.len()
            ),
        ));
    }
    // A branch-free scan first (it vectorizes); the error path finds the position.
    if !vertices.iter().fold(true, |ok, v| ok & v.is_finite()) {
        check_finite_f32("vertices", vertices)?;
    }
    Ok(vertices.len() / 3)
}

fn check_contractions(contractions: &[f64], n_muscles: usize) -> Result<()> {
    if contractions.len() != n_muscles {
        return Err(CoreError::shape(
            "contractions",
            format!("({n_muscles},)"),
            &[contractions.len()],
        ));
    }
    check_finite_f64("contractions", contractions)
}

/// The midline hand-over's half-width δ: finite and ≥ 0 (0: muscles are not split); `sides`:
/// empty (each muscle's side from its geometry) or one of −1, 0, 1 per muscle.
fn check_midline(midline: f64, sides: &[f64], n_muscles: usize) -> Result<()> {
    if !(midline.is_finite() && midline >= 0.0) {
        return Err(CoreError::value(
            "midline",
            format!("must be a finite number ≥ 0, got {midline}"),
        ));
    }
    if !sides.is_empty() && sides.len() != n_muscles {
        return Err(CoreError::value(
            "sides",
            format!("expected one side per muscle ({n_muscles}), got {}", sides.len()),
        ));
    }
    if let Some(i) = sides.iter().position(|&s| !(s == -1.0 || s == 0.0 || s == 1.0)) {
        return Err(CoreError::value(
            "sides",
            format!("element {i} must be -1, 0 or 1, got {}", sides[i]),
        ));
    }
    Ok(())
}

fn validate_all(muscles: &[MuscleParams]) -> Result<()> {
    muscles.iter().enumerate().try_for_each(|(i, m)| m.validate(i))
}

#[inline]
fn load(v: &[f32]) -> [f64; 3] {
    [f64::from(v[0]), f64::from(v[1]), f64::from(v[2])]
}

/// The muscles prepared for `rule` and the midline split, each with its contraction: with
/// `contractions`, only those whose contraction is not zero; without, all, at 1.
fn prepare(
    muscles: &[MuscleParams],
    rule: Rule,
    midline: f64,
    sides: &[f64],
    contractions: Option<&[f64]>,
) -> Result<Vec<(Prepared, f64)>> {
    let c = |i: usize| contractions.map_or(1.0, |c| c[i]);
    mem::collect(
        "muscles",
        "the prepared muscles",
        muscles.len(),
        muscles
            .iter()
            .enumerate()
            .filter(|&(i, _)| c(i) != 0.0)
            .map(|(i, m)| (Prepared::new(m, rule, midline, sides.get(i).copied()), c(i))),
    )
}

/// The displaced vertices `V0 + Σ c_m·B_m(V0)` (flat `(N, 3)` `f32`), computed directly.
///
/// Muscles with zero contraction are skipped. Errors name `vertices`, `muscles`,
/// `contractions`.
pub fn displace(
    vertices: &[f32],
    muscles: &[MuscleParams],
    contractions: &[f64],
    rule: Rule,
    midline: f64,
    sides: &[f64],
) -> Result<Vec<f32>> {
    check_vertices(vertices)?;
    validate_all(muscles)?;
    check_contractions(contractions, muscles.len())?;
    check_midline(midline, sides, muscles.len())?;
    let active = prepare(muscles, rule, midline, sides, Some(contractions))?;
    // A copy, not a zeroed buffer filled in parallel: the allocator hands back the pages of the
    // previous call's result, where a zeroed one costs a page fault per 4 KiB.
    let mut out = mem::copied("vertices", "the displaced vertices", vertices)?;
    if active.is_empty() {
        return Ok(out);
    }
    let kernel = chunk_kernel();
    out.par_chunks_mut(3 * CHUNK)
        .for_each(|chunk| kernel(chunk, &active));
    Ok(out)
}

/// A chunk kernel: displaces the (at most `CHUNK`) vertices of `chunk` in place by `active`.
type ChunkKernel = fn(&mut [f32], &[(Prepared, f64)]);

/// The direct path's kernel for this CPU: the generic one compiled for AVX-512 (8 f64 lanes,
/// one register per [`Lanes`]) or AVX2 + FMA (two registers) where the CPU has them, else the
/// baseline build of the same code.
fn chunk_kernel() -> ChunkKernel {
    #[cfg(target_arch = "x86_64")]
    {
        if x86::has_avx512() {
            return x86::chunk_avx512;
        }
        if x86::has_avx2() {
            return x86::chunk_avx2;
        }
    }
    chunk_generic
}

/// Every build of the direct path's kernel this CPU can run (the tests compare them).
#[cfg(test)]
fn chunk_kernels() -> Vec<ChunkKernel> {
    let mut kernels: Vec<ChunkKernel> = vec![chunk_generic];
    #[cfg(target_arch = "x86_64")]
    {
        if x86::has_avx2() {
            kernels.push(x86::chunk_avx2);
        }
        if x86::has_avx512() {
            kernels.push(x86::chunk_avx512);
        }
    }
    kernels
}

fn chunk_generic(chunk: &mut [f32], active: &[(Prepared, f64)]) {
    chunk_body(chunk, active);
}

/// A jaw kernel: turns the (at most `CHUNK`) vertices of `chunk` in place by `weights·angle`
/// (radians) about the x-parallel axis through `pivot`.
type JawKernel = fn(&mut [f32], &[f32], [f64; 3], f64);

/// The jaw's kernel for this CPU (as [`chunk_kernel`]).
fn jaw_kernel() -> JawKernel {
    #[cfg(target_arch = "x86_64")]
    {
        if x86::has_avx512() {
            return x86::jaw_avx512;
        }
        if x86::has_avx2() {
            return x86::jaw_avx2;
        }
    }
    jaw_generic
}

/// Every build of the jaw's kernel this CPU can run (the tests compare them).
#[cfg(test)]
fn jaw_kernels() -> Vec<JawKernel> {
    let mut kernels: Vec<JawKernel> = vec![jaw_generic];
    #[cfg(target_arch = "x86_64")]
    {
        if x86::has_avx2() {
            kernels.push(x86::jaw_avx2);
        }
        if x86::has_avx512() {
            kernels.push(x86::jaw_avx512);
        }
    }
    kernels
}

fn jaw_generic(chunk: &mut [f32], weights: &[f32], pivot: [f64; 3], angle: f64) {
    jaw_body(chunk, weights, pivot, angle);
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    //! The generic kernels compiled with x86 target features. Each safe wrapper here is handed
    //! out only by a `*_kernel` chooser (or the tests' `*_kernels`) after `has_*` detected its
    //! features at run time, which is what makes the `unsafe` calls sound; the module is private
    //! so nothing else can reach them.

    use super::{Prepared, chunk_body, jaw_body};

    /// AVX-512 F/DQ/VL, AVX2 and FMA (the AVX-512 build also uses the AVX2 and FMA forms).
    pub(super) fn has_avx512() -> bool {
        std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512dq")
            && std::arch::is_x86_feature_detected!("avx512vl")
            && has_avx2()
    }

    /// AVX2 and FMA.
    pub(super) fn has_avx2() -> bool {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }

    #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
    fn chunk_avx512_inner(chunk: &mut [f32], active: &[(Prepared, f64)]) {
        chunk_body(chunk, active);
    }

    #[target_feature(enable = "avx2,fma")]
    fn chunk_avx2_inner(chunk: &mut [f32], active: &[(Prepared, f64)]) {
        chunk_body(chunk, active);
    }

    #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
    fn jaw_avx512_inner(chunk: &mut [f32], w: &[f32], pivot: [f64; 3], angle: f64) {
        jaw_body(chunk, w, pivot, angle);
    }

    #[target_feature(enable = "avx2,fma")]
    fn jaw_avx2_inner(chunk: &mut [f32], w: &[f32], pivot: [f64; 3], angle: f64) {
        jaw_body(chunk, w, pivot, angle);
    }

    pub(super) fn chunk_avx512(chunk: &mut [f32], active: &[(Prepared, f64)]) {
        #[allow(unsafe_code)]
        // SAFETY: handed out only after `has_avx512` detected every feature `chunk_avx512_inner`
        // enables (see the module docs); that is its only requirement.
        unsafe {
            chunk_avx512_inner(chunk, active)
        }
    }

    pub(super) fn chunk_avx2(chunk: &mut [f32], active: &[(Prepared, f64)]) {
        #[allow(unsafe_code)]
        // SAFETY: handed out only after `has_avx2` detected AVX2 and FMA (see the module docs),
        // the only requirement of `chunk_avx2_inner`.
        unsafe {
            chunk_avx2_inner(chunk, active)
        }
    }

    pub(super) fn jaw_avx512(chunk: &mut [f32], w: &[f32], pivot: [f64; 3], angle: f64) {
        #[allow(unsafe_code)]
        // SAFETY: handed out only after `has_avx512` detected every feature `jaw_avx512_inner`
        // enables (see the module docs); that is its only requirement.
        unsafe {
            jaw_avx512_inner(chunk, w, pivot, angle)
        }
    }

    pub(super) fn jaw_avx2(chunk: &mut [f32], w: &[f32], pivot: [f64; 3], angle: f64) {
        #[allow(unsafe_code)]
        // SAFETY: handed out only after `has_avx2` detected AVX2 and FMA (see the module docs),
        // the only requirement of `jaw_avx2_inner`.
        unsafe {
            jaw_avx2_inner(chunk, w, pivot, angle)
        }
    }
}

/// f64 lanes per step of the direct path's tile kernel: one AVX-512 register.
const LANES: usize = 8;

/// One value per lane of a tile.
type Lanes = [f64; LANES];

/// The direct path on one chunk of at most `CHUNK` vertices.
///
/// The chunk is copied to structure-of-arrays form; muscles whose zone cannot reach the chunk's
/// bounding box, then a `GROUP`'s, are culled (vertex order in meshes is spatially coherent);
/// each tile of `LANES` vertices of a group then runs [`tile_body`] for the muscles that reach
/// the group. Only tiles that some muscle moved are written back, so every other vertex comes
/// back bit for bit. Plain indexed loops throughout: an iterator adapter may be left out of
/// line and compiled without the caller's target features.
#[inline(always)]
fn chunk_body(chunk: &mut [f32], active: &[(Prepared, f64)]) {
    let n = (chunk.len() / 3).min(CHUNK);
    let n_tiles = n.div_ceil(LANES);
    let n_groups = n.div_ceil(GROUP);
    // Lanes past `n` repeat vertex 0: they widen no box, and they are never written back.
    let mut soa = [[0.0f32; CHUNK]; 3];
    {
        let [xs, ys, zs] = &mut soa;
        let lanes = xs.iter_mut().zip(ys.iter_mut()).zip(zs.iter_mut());
        for (v, ((x, y), z)) in chunk.chunks_exact(3).zip(lanes) {
            (*x, *y, *z) = (v[0], v[1], v[2]);
        }
    }
    for row in &mut soa {
        let first = row[0];
        for x in &mut row[n..n_groups * GROUP] {
            *x = first;
        }
    }
    let mut boxes = [Aabb::EMPTY; CHUNK / GROUP];
    let mut chunk_box = Aabb::EMPTY;
    for (g, group_box) in boxes.iter_mut().enumerate().take(n_groups) {
        *group_box = Aabb::of(&chunk[3 * g * GROUP..(3 * (g + 1) * GROUP).min(3 * n)]);
        for k in 0..3 {
            chunk_box.lo[k] = chunk_box.lo[k].min(group_box.lo[k]);
            chunk_box.hi[k] = chunk_box.hi[k].max(group_box.hi[k]);
        }
    }
    let mut candidates: Vec<&(Prepared, f64)> = Vec::with_capacity(active.len());
    for a in active {
        if a.0.reaches(&chunk_box) {
            candidates.push(a);
        }
    }
    if candidates.is_empty() {
        return;
    }
    let mut near: Vec<&(Prepared, f64)> = Vec::with_capacity(candidates.len());
    for (g, group_box) in boxes.iter().enumerate().take(n_groups) {
        near.clear();
        for &a in &candidates {
            if a.0.reaches_sphere(group_box) {
                near.push(a);
            }
        }
        if near.is_empty() {
            continue;
        }
        for t in g * (GROUP / LANES)..((g + 1) * (GROUP / LANES)).min(n_tiles) {
            let base = t * LANES;
            let mut p = [[0.0f64; LANES]; 3];
            for k in 0..3 {
                for j in 0..LANES {
                    p[k][j] = f64::from(soa[k][base + j]);
                }
            }
            let mut acc = [[0.0f64; LANES]; 3];
            let mut touched = [false; LANES];
            for &&(ref m, c) in &near {
                tile_body(&p, &mut acc, &mut touched, m, c);
            }
            // Rounding once to f32, and only where a muscle reached.
            for j in 0..LANES.min(n - base) {
                if touched[j] {
                    for k in 0..3 {
                        chunk[3 * (base + j) + k] = (p[k][j] + acc[k][j]) as f32;
                    }
                }
            }
        }
    }
}

/// One muscle on one tile: a branch-free zone test over all lanes, then (if any lane is in the
/// zone) the displacement over all lanes, added to `acc` in the lanes in the zone only.
/// Each vertex accumulates its muscles in table order, in f64.
#[inline(always)]
fn tile_body(p: &[Lanes; 3], acc: &mut [Lanes; 3], touched: &mut [bool; LANES], m: &Prepared, c: f64) {
    let [bx, by, bz] = m.bone;
    let [ax, ay, az] = m.axis;
    let mut d = [[0.0f64; LANES]; 3];
    let mut d2 = [0.0f64; LANES];
    let mut along = [0.0f64; LANES];
    let mut hit = [false; LANES];
    let mut any = false;
    for j in 0..LANES {
        let (dx, dy, dz) = (p[0][j] - bx, p[1][j] - by, p[2][j] - bz);
        d[0][j] = dx;
        d[1][j] = dy;
        d[2][j] = dz;
        d2[j] = dx * dx + dy * dy + dz * dz;
        along[j] = dx * ax + dy * ay + dz * az;
        hit[j] = m.in_zone(d2[j], along[j]);
        any |= hit[j];
    }
    if !any {
        return;
    }
    // The rule is matched outside the loops, so each loop body is straight-line arithmetic.
    let mut s = [0.0f64; LANES];
    match m.rule {
        Rule::Paper => {
            for j in 0..LANES {
                s[j] = m.scale_paper(d2[j], along[j]);
            }
        }
        Rule::SimpleFace => {
            for j in 0..LANES {
                s[j] = m.scale_simpleface(d2[j], along[j]);
            }
        }
    }
    // The weight is 1 for a muscle not split at the midline: skip it (one test per tile).
    if m.mid_a != 0.0 {
        for j in 0..LANES {
            s[j] *= m.midline_weight(p[0][j]);
        }
    }
    for j in 0..LANES {
        // A select, not a branch; lanes outside the zone may hold any value in `s`.
        let cs = if hit[j] { c * s[j] } else { 0.0 };
        for k in 0..3 {
            acc[k][j] += cs * d[k][j];
        }
        touched[j] |= hit[j];
    }
}

/// A box, for culling muscles per chunk and per group of vertices.
#[derive(Debug, Clone, Copy)]
struct Aabb {
    lo: [f64; 3],
    hi: [f64; 3],
}

impl Aabb {
    /// The empty box (the identity of the union).
    const EMPTY: Aabb = Aabb {
        lo: [f64::INFINITY; 3],
        hi: [f64::NEG_INFINITY; 3],
    };

    /// The box of a run of vertices (flat `(n, 3)`, finite). Out of line on purpose: inlined
    /// into the chunk loop, LLVM vectorized it across the groups instead, with gathers.
    #[inline(never)]
    fn of(vertices: &[f32]) -> Aabb {
        // Twelve running bounds (four vertices' worth), so the compares are independent and
        // vectorize; plain compares rather than `f32::min`, whose NaN rule keeps it from
        // compiling to `minps` (the vertices are finite by now).
        let mut lo = [f32::INFINITY; 12];
        let mut hi = [f32::NEG_INFINITY; 12];
        let mut blocks = vertices.chunks_exact(12);
        for block in &mut blocks {
            for i in 0..12 {
                lo[i] = if block[i] < lo[i] { block[i] } else { lo[i] };
                hi[i] = if block[i] > hi[i] { block[i] } else { hi[i] };
            }
        }
        for (i, &x) in blocks.remainder().iter().enumerate() {
            lo[i] = if x < lo[i] { x } else { lo[i] };
            hi[i] = if x > hi[i] { x } else { hi[i] };
        }
        let mut bounds = Aabb {
            lo: [f64::INFINITY; 3],
            hi: [f64::NEG_INFINITY; 3],
        };
        for i in 0..12 {
            let k = i % 3;
            bounds.lo[k] = bounds.lo[k].min(f64::from(lo[i]));
            bounds.hi[k] = bounds.hi[k].max(f64::from(hi[i]));
        }
        bounds
    }
}

/// `(sin x, cos x)` for `|x| ≤ π`: their Taylor series to the `x²⁵` and `x²⁶` terms, inline so
/// the jaw's lanes vectorize (a libm call per vertex serialized them). On [−π, π] the error is
/// below 4e-15, far under the f32 rounding of the result.
#[inline(always)]
fn sin_cos_pi(x: f64) -> (f64, f64) {
    // (−1)ⁿ/(2n + 1)!, n = 0..=12, and (−1)ⁿ/(2n)!, n = 0..=13.
    const S: [f64; 13] = [
        1.0,
        -0.16666666666666666,
        0.008333333333333333,
        -0.0001984126984126984,
        2.7557319223985893e-06,
        -2.505210838544172e-08,
        1.6059043836821613e-10,
        -7.647163731819816e-13,
        2.8114572543455206e-15,
        -8.22063524662433e-18,
        1.9572941063391263e-20,
        -3.868170170630684e-23,
        6.446950284384474e-26,
    ];
    const C: [f64; 14] = [
        1.0,
        -0.5,
        0.041666666666666664,
        -0.001388888888888889,
        2.48015873015873e-05,
        -2.755731922398589e-07,
        2.08767569878681e-09,
        -1.1470745597729725e-11,
        4.779477332387385e-14,
        -1.5619206968586225e-16,
        4.110317623312165e-19,
        -8.896791392450574e-22,
        1.6117375710961184e-24,
        -2.4795962632247976e-27,
    ];
    let y = x * x;
    let mut s = 0.0f64;
    for &c in S.iter().rev() {
        s = s.mul_add(y, c);
    }
    let mut c = 0.0f64;
    for &k in C.iter().rev() {
        c = c.mul_add(y, k);
    }
    (x * s, c)
}

/// The jaw on one chunk: blocks of `LANES` vertices whose weights are all 0 are skipped (most
/// of a face), the others are turned lane by lane (see [`jaw_block`]).
#[inline(always)]
fn jaw_body(chunk: &mut [f32], weights: &[f32], pivot: [f64; 3], angle: f64) {
    // The series holds for |θ| ≤ π, and |w·θ| ≤ |θ| as w ∈ [0, 1]; wider angles use libm.
    let series = angle.abs() <= std::f64::consts::PI;
    let mut blocks = chunk.chunks_exact_mut(3 * LANES);
    let mut block_weights = weights.chunks_exact(LANES);
    for (v, w) in (&mut blocks).zip(&mut block_weights) {
        if let (Ok(v), Ok(w)) = (<&mut [f32; 3 * LANES]>::try_from(v), <&[f32; LANES]>::try_from(w)) {
            jaw_block(v, w, pivot, angle, series);
        }
    }
    // The last, partial block through a padded copy (weight 0 in the padding).
    let (rest, rest_weights) = (blocks.into_remainder(), block_weights.remainder());
    if !rest_weights.is_empty() {
        let mut v = [0.0f32; 3 * LANES];
        let mut w = [0.0f32; LANES];
        v[..rest.len()].copy_from_slice(rest);
        w[..rest_weights.len()].copy_from_slice(rest_weights);
        jaw_block(&mut v, &w, pivot, angle, series);
        rest.copy_from_slice(&v[..rest.len()]);
    }
}

/// Turns the vertices `v` of one block by `w·angle` (eq. 8, about the pivot), in f64, and
/// rounds once; lanes of weight 0 keep their bits (a select, so the block stays branch-free).
#[inline(always)]
fn jaw_block(v: &mut [f32; 3 * LANES], w: &[f32; LANES], pivot: [f64; 3], angle: f64, series: bool) {
    let mut any = false;
    for &x in w {
        any |= x != 0.0;
    }
    if !any {
        return;
    }
    let mut theta = [0.0f64; LANES];
    let mut y = [0.0f64; LANES];
    let mut z = [0.0f64; LANES];
    for j in 0..LANES {
        theta[j] = f64::from(w[j]) * angle;
        y[j] = f64::from(v[3 * j + 1]) - pivot[1];
        z[j] = f64::from(v[3 * j + 2]) - pivot[2];
    }
    let mut sin = [0.0f64; LANES];
    let mut cos = [1.0f64; LANES];
    if series {
        for j in 0..LANES {
            (sin[j], cos[j]) = sin_cos_pi(theta[j]);
        }
    } else {
        for j in 0..LANES {
            (sin[j], cos[j]) = theta[j].sin_cos();
        }
    }
    for j in 0..LANES {
        let turned_y = (pivot[1] + y[j] * cos[j] - z[j] * sin[j]) as f32;
        let turned_z = (pivot[2] + y[j] * sin[j] + z[j] * cos[j]) as f32;
        let fixed = w[j] == 0.0;
        v[3 * j + 1] = if fixed { v[3 * j + 1] } else { turned_y };
        v[3 * j + 2] = if fixed { v[3 * j + 2] } else { turned_z };
    }
}

/// The playback path: every muscle's unit-contraction field precomputed once, sparse.
///
/// Layout: the vertices are cut into blocks of `BLOCK`; within a block, the non-zero entries are
/// grouped by muscle (a local `u16` vertex index and an `f32` displacement each). A frame is a
/// parallel pass over blocks — each writes only its own vertices, so there are no write
/// conflicts — and within a block only the muscles with a non-zero contraction are read at all.
/// A vertex-major CSR would read every entry of every frame, zero contraction or not.
#[derive(Debug, Clone)]
pub struct Player {
    n_muscles: usize,
    base: Vec<f32>,
    /// Entries of block `b`, muscle `m`: `offsets[b·M + m] .. offsets[b·M + m + 1]`.
    offsets: Vec<usize>,
    local: Vec<u16>,
    disp: Vec<[f32; 3]>,
}

impl Player {
    /// Precomputes the unit fields of `muscles` on the neutral `vertices` (flat `(N, 3)`).
    pub fn new(
        vertices: &[f32],
        muscles: &[MuscleParams],
        rule: Rule,
        midline: f64,
        sides: &[f64],
    ) -> Result<Player> {
        check_vertices(vertices)?;
        validate_all(muscles)?;
        check_midline(midline, sides, muscles.len())?;
        let prepared = prepare(muscles, rule, midline, sides, None)?;
        let n_muscles = muscles.len();
        // The unit fields: up to N·M entries, grown fallibly.
        let what = "the unit-contraction fields";
        // Per block: the entry count of each muscle, then the entries in muscle order.
        type BlockEntries = (Vec<usize>, Vec<u16>, Vec<[f32; 3]>);
        let blocks: Vec<BlockEntries> = vertices
            .par_chunks(3 * BLOCK)
            .map(|chunk| {
                let mut counts = mem::with_capacity("muscles", what, n_muscles)?;
                let mut local = Vec::new();
                let mut disp = Vec::new();
                for (m, _) in &prepared {
                    let before = local.len();
                    for (j, v) in chunk.chunks_exact(3).enumerate() {
                        if let Some(u) = m.unit_displacement(load(v)) {
                            // j < BLOCK ≤ u16::MAX + 1, so the index fits.
                            mem::push(&mut local, "vertices", what, j as u16)?;
                            mem::push(
                                &mut disp,
                                "vertices",
                                what,
                                [u[0] as f32, u[1] as f32, u[2] as f32],
                            )?;
                        }
                    }
                    counts.push(local.len() - before);
                }
                Ok((counts, local, disp))
            })
            .collect::<Result<_>>()?;
        let n_offsets = mem::elements("vertices", what, &[blocks.len(), n_muscles], 8)?;
        let mut offsets = mem::with_capacity("vertices", what, n_offsets + 1)?;
        offsets.push(0);
        let total: usize = blocks.iter().map(|b| b.1.len()).sum();
        let mut local = mem::with_capacity("vertices", what, total)?;
        let mut disp = mem::with_capacity("vertices", what, total)?;
        for (counts, l, d) in blocks {
            for c in counts {
                offsets.push(offsets.last().copied().unwrap_or(0) + c);
            }
            local.extend_from_slice(&l);
            disp.extend_from_slice(&d);
        }
        Ok(Player {
            n_muscles,
            base: mem::copied("vertices", "the neutral vertices", vertices)?,
            offsets,
            local,
            disp,
        })
    }

    /// Number of vertices.
    pub fn n_vertices(&self) -> usize {
        self.base.len() / 3
    }

    /// Number of muscles.
    pub fn n_muscles(&self) -> usize {
        self.n_muscles
    }

    /// Number of stored (vertex, muscle) displacements.
    pub fn nnz(&self) -> usize {
        self.disp.len()
    }

    /// The neutral vertices (flat `(N, 3)`).
    pub fn base(&self) -> &[f32] {
        &self.base
    }

    /// Writes the frame `V0 + Σ c_m·B_m` into `out` (flat `(N, 3)`).
    pub fn frame_into(&self, contractions: &[f64], out: &mut [f32]) -> Result<()> {
        check_contractions(contractions, self.n_muscles)?;
        if out.len() != self.base.len() {
            return Err(CoreError::shape(
                "out",
                format!("({}, 3)", self.n_vertices()),
                &[out.len() / 3, 3],
            ));
        }
        let active: Vec<(usize, f32)> = contractions
            .iter()
            .enumerate()
            .filter(|&(_, &c)| c != 0.0)
            .map(|(m, &c)| (m, c as f32))
            .collect();
        let m_count = self.n_muscles;
        out.par_chunks_mut(3 * BLOCK)
            .zip(self.base.par_chunks(3 * BLOCK))
            .enumerate()
            .for_each(|(b, (dst, src))| {
                dst.copy_from_slice(src);
                for &(m, c) in &active {
                    let range = self.offsets[b * m_count + m]..self.offsets[b * m_count + m + 1];
                    for (&j, u) in self.local[range.clone()].iter().zip(&self.disp[range]) {
                        let v = &mut dst[3 * usize::from(j)..3 * usize::from(j) + 3];
                        v[0] += c * u[0];
                        v[1] += c * u[1];
                        v[2] += c * u[2];
                    }
                }
            });
        Ok(())
    }

    /// The frame `V0 + Σ c_m·B_m` as a new flat `(N, 3)` array.
    pub fn frame(&self, contractions: &[f64]) -> Result<Vec<f32>> {
        let mut out = mem::zeroed("out", "a new frame (pass out= to reuse one)", self.base.len())?;
        self.frame_into(contractions, &mut out)?;
        Ok(out)
    }

    /// The dense displacement field of muscle `index` at contraction 1 (flat `(N, 3)`), as a
    /// morph target for export.
    pub fn unit_field(&self, index: usize) -> Result<Vec<f32>> {
        if index >= self.n_muscles {
            return Err(CoreError::Index {
                arg: "index",
                index: index as i64,
                position: 0,
                len: self.n_muscles,
                what: "muscles",
            });
        }
        let mut out: Vec<f32> = mem::zeroed("index", "the unit field", self.base.len())?;
        let n_blocks = self.offsets.len().saturating_sub(1) / self.n_muscles.max(1);
        for b in 0..n_blocks {
            let range =
                self.offsets[b * self.n_muscles + index]..self.offsets[b * self.n_muscles + index + 1];
            for (&j, u) in self.local[range.clone()].iter().zip(&self.disp[range]) {
                let v = 3 * (b * BLOCK + usize::from(j));
                out[v..v + 3].copy_from_slice(u);
            }
        }
        Ok(out)
    }

    /// Number of vertices that muscle `index` moves (0 for an index out of range).
    pub fn muscle_nnz(&self, index: usize) -> usize {
        if index >= self.n_muscles {
            return 0;
        }
        let n_blocks = self.offsets.len().saturating_sub(1) / self.n_muscles;
        (0..n_blocks)
            .map(|b| self.offsets[b * self.n_muscles + index + 1] - self.offsets[b * self.n_muscles + index])
            .sum()
    }
}

/// Jaw rotation (eq. 8) about the axis parallel to x through `pivot`: vertex `v` turns by
/// `weights[v]·angle_deg`. With `(y, z)` relative to the pivot,
/// `y' = y cos θ − z sin θ`, `z' = y sin θ + z cos θ`; a positive angle moves a point in front
/// of the pivot (`z > 0`) down, i.e. opens the mouth. `x` is unchanged.
///
/// Weights must lie in [0, 1]; weight-0 vertices come back bit for bit.
pub fn jaw_rotate(vertices: &[f32], weights: &[f32], pivot: [f64; 3], angle_deg: f64) -> Result<Vec<f32>> {
    let n = check_vertices(vertices)?;
    if weights.len() != n {
        return Err(CoreError::shape("weights", format!("({n},)"), &[weights.len()]));
    }
    // One branch-free pass (it vectorizes; NaN fails it too); the error paths find the position.
    if !weights.iter().fold(true, |ok, &w| ok & (0.0..=1.0).contains(&w)) {
        check_finite_f32("weights", weights)?;
        if let Some(position) = weights.iter().position(|w| !(0.0..=1.0).contains(w)) {
            return Err(CoreError::value(
                "weights",
                format!("element {position} is {}, outside [0, 1]", weights[position]),
            ));
        }
    }
    check_finite_f64("pivot", &pivot)?;
    check_finite_f64("angle_deg", &[angle_deg])?;
    let angle = angle_deg.to_radians();
    let mut out = mem::copied("vertices", "the turned vertices", vertices)?;
    if angle == 0.0 {
        return Ok(out);
    }
    let kernel = jaw_kernel();
    out.par_chunks_mut(3 * CHUNK)
        .zip(weights.par_chunks(CHUNK))
        .for_each(|(chunk, w)| kernel(chunk, w, pivot, angle));
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn zygomatic() -> MuscleParams {
        MuscleParams {
            skin: [-0.2027, -0.1772, 0.6053],
            bone: [-0.4125, 0.1491, 0.5301],
            rs: 0.0098,
            rf: 0.4738,
            zone_deg: 45.0,
            k: 0.02,
        }
    }

    /// Table 1's Frontalis_Inner (right side): its zone reaches across the midline.
    fn frontalis_inner() -> MuscleParams {
        MuscleParams {
            skin: [-0.0727, 0.38283, 0.60029],
            bone: [-0.06316, 0.65168, 0.6783],
            rs: 0.01,
            rf: 0.36,
            zone_deg: 35.0,
            k: 0.08,
        }
    }

    fn mirrored(m: MuscleParams) -> MuscleParams {
        let mut other = m;
        other.skin[0] = -other.skin[0];
        other.bone[0] = -other.bone[0];
        other
    }

    #[test]
    fn a_pair_split_at_the_midline_hands_over_with_weights_summing_to_one() {
        let delta = 0.04;
        let right = Prepared::new(&frontalis_inner(), Rule::SimpleFace, delta, None);
        let left = Prepared::new(&mirrored(frontalis_inner()), Rule::SimpleFace, delta, None);
        for i in 0..=200 {
            let x = -0.1 + 0.2 * f64::from(i) / 200.0;
            let (wr, wl) = (right.midline_weight(x), left.midline_weight(x));
            assert!((wr + wl - 1.0).abs() < 1e-12, "x = {x}: {wr} + {wl}");
            if x >= delta {
                assert_eq!((wl, wr), (1.0, 0.0));
            }
            if x <= -delta {
                assert_eq!((wl, wr), (0.0, 1.0));
            }
        }
        assert_eq!(left.midline_weight(0.0), 0.5);
        // Not split: δ = 0, or a muscle on the midline (its ends' mean x is 0). One end on it
        // is not enough (the rig's Lateral_Corigator pulls from x = 0 towards ±0.0024).
        let whole = Prepared::new(&frontalis_inner(), Rule::SimpleFace, 0.0, None);
        let mut centre = frontalis_inner();
        centre.skin[0] = 0.0;
        assert_eq!(
            Prepared::new(&centre, Rule::SimpleFace, delta, None).midline_weight(-0.2),
            1.0
        );
        assert_eq!(
            Prepared::new(&centre, Rule::SimpleFace, delta, None).midline_weight(0.2),
            0.0
        );
        centre.bone[0] = 0.0;
        let centred = Prepared::new(&centre, Rule::SimpleFace, delta, None);
        for x in [-0.3, -0.01, 0.0, 0.02, 0.3] {
            assert_eq!(whole.midline_weight(x), 1.0);
            assert_eq!(centred.midline_weight(x), 1.0);
        }
        // Beyond the hand-over the muscle moves nothing; on its own side, as before.
        let v = grid(41);
        let split = displace(&v, &[frontalis_inner()], &[0.05], Rule::SimpleFace, delta, &[]).unwrap();
        let plain = displace(&v, &[frontalis_inner()], &[0.05], Rule::SimpleFace, 0.0, &[]).unwrap();
        let (mut same, mut reached) = (0, 0);
        for ((a, s), p) in v
            .chunks_exact(3)
            .zip(split.chunks_exact(3))
            .zip(plain.chunks_exact(3))
        {
            if f64::from(a[0]) >= delta {
                assert_eq!(a, s);
                reached += usize::from(a != p);
            } else if f64::from(a[0]) <= -delta {
                assert_eq!(s, p);
                same += usize::from(a != p);
            }
        }
        assert!(
            same > 20 && reached > 5,
            "{same} {reached}: the grid should reach both sides"
        );
        // A side given overrides the geometry's (a fitted face's near-midline muscle may have
        // its ends' mean x on the wrong side of 0).
        let forced = Prepared::new(&frontalis_inner(), Rule::SimpleFace, delta, Some(1.0));
        assert_eq!(
            (forced.midline_weight(-0.2), forced.midline_weight(0.2)),
            (0.0, 1.0)
        );
        let one = [frontalis_inner()];
        assert!(displace(&v, &one, &[0.05], Rule::Paper, delta, &[1.0, -1.0]).is_err());
        assert!(displace(&v, &one, &[0.05], Rule::Paper, delta, &[0.5]).is_err());
        assert!(Player::new(&v, &one, Rule::Paper, delta, &[f64::NAN]).is_err());
        assert!(displace(&v, &[frontalis_inner()], &[0.05], Rule::Paper, -0.1, &[]).is_err());
        assert!(Player::new(&v, &[frontalis_inner()], Rule::Paper, f64::NAN, &[]).is_err());
    }

    fn grid(n: usize) -> Vec<f32> {
        let mut v = Vec::new();
        for i in 0..n {
            for j in 0..n {
                let x = -0.6 + 1.2 * i as f32 / (n - 1) as f32;
                let y = -0.6 + 1.4 * j as f32 / (n - 1) as f32;
                v.extend_from_slice(&[x, y, 0.6 - 0.5 * x * x]);
            }
        }
        v
    }

    #[test]
    fn zero_contraction_is_the_identity() {
        let v = grid(40);
        for rule in [Rule::Paper, Rule::SimpleFace] {
            let out = displace(&v, &[zygomatic(), zygomatic()], &[0.0, 0.0], rule, 0.0, &[]).unwrap();
            assert_eq!(out, v);
            let player = Player::new(&v, &[zygomatic()], rule, 0.0, &[]).unwrap();
            assert_eq!(player.frame(&[0.0]).unwrap(), v);
        }
    }

    #[test]
    fn vertices_outside_the_zone_do_not_move() {
        let m = zygomatic();
        let p = Prepared::new(&m, Rule::Paper, 0.0, None);
        let v = grid(60);
        let out = displace(&v, &[m], &[0.05], Rule::SimpleFace, 0.0, &[]).unwrap();
        let mut moved = 0;
        for (a, b) in v.chunks_exact(3).zip(out.chunks_exact(3)) {
            let d = sub(load(a), m.bone);
            let dist = norm(d);
            let inside = dist > 0.0 && dist <= m.rf && dot(d, p.axis) / dist >= m.zone_deg.to_radians().cos();
            if inside {
                moved += 1;
            } else {
                assert_eq!(a, b);
            }
        }
        assert!(moved > 50, "the test grid should reach into the zone");
    }

    #[test]
    fn paper_rule_pulls_towards_the_bone() {
        let m = zygomatic();
        let p = Prepared::new(&m, Rule::Paper, 0.0, None);
        // A point on the axis between Rs and Rf.
        let t = 0.2;
        let q = [
            m.bone[0] + t * p.axis[0],
            m.bone[1] + t * p.axis[1],
            m.bone[2] + t * p.axis[2],
        ];
        let u = p.unit_displacement(q).unwrap();
        let r = ((t - m.rs) / (m.rf - m.rs) * FRAC_PI_2).cos();
        // On the axis A = 1, so the pull has length K·R and points at B.
        assert!((norm(u) - m.k * r).abs() < 1e-8);
        assert!(dot(u, p.axis) < 0.0);
    }

    #[test]
    fn every_chunk_kernel_matches_the_scalar_path() {
        let mut other = zygomatic();
        other.skin[0] = -other.skin[0];
        other.bone[0] = -other.bone[0];
        // 1681 vertices: a full chunk, then 657 = 10 groups of 64, 2 tiles of 8 and 1 vertex.
        let v = grid(41);
        for (rule, midline) in [
            (Rule::Paper, 0.0),
            (Rule::SimpleFace, 0.0),
            (Rule::SimpleFace, 0.05),
        ] {
            let active = [
                (Prepared::new(&zygomatic(), rule, midline, None), 0.03),
                (Prepared::new(&other, rule, midline, None), -0.02),
                (Prepared::new(&frontalis_inner(), rule, midline, None), 0.02),
                (
                    Prepared::new(&mirrored(frontalis_inner()), rule, midline, None),
                    0.03,
                ),
            ];
            let kernels = chunk_kernels();
            assert!(!kernels.is_empty());
            let mut first: Option<Vec<f32>> = None;
            for kernel in kernels {
                let mut out = v.clone();
                for chunk in out.chunks_mut(3 * CHUNK) {
                    kernel(chunk, &active);
                }
                let mut moved = 0;
                for (a, b) in v.chunks_exact(3).zip(out.chunks_exact(3)) {
                    let mut want = load(a);
                    let mut inside = false;
                    for (m, c) in &active {
                        if let Some(u) = m.unit_displacement(load(a)) {
                            inside = true;
                            (0..3).for_each(|k| want[k] += c * u[k]);
                        }
                    }
                    if inside {
                        moved += 1;
                        for k in 0..3 {
                            assert!((f64::from(b[k]) - want[k]).abs() < 1e-6);
                        }
                    } else {
                        assert_eq!(
                            a.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                            b.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
                        );
                    }
                }
                assert!(moved > 50);
                // Every build computes the same f64 arithmetic (`mul_add` is fused in all).
                match &first {
                    None => first = Some(out),
                    Some(f) => assert_eq!(f, &out),
                }
            }
        }
    }

    #[test]
    fn every_jaw_kernel_matches_libm() {
        // 1681 vertices: the second chunk ends in a partial block.
        let v = grid(41);
        let n = v.len() / 3;
        // Runs of zero weights (skipped blocks), partial blocks and a partial chunk.
        let w: Vec<f32> = (0..n)
            .map(|i| {
                if (i / 11) % 3 == 0 {
                    0.0
                } else {
                    (i % 17) as f32 / 16.0
                }
            })
            .collect();
        let pivot = [0.0, -0.05, 0.1];
        for angle_deg in [12.0f64, -35.0, 180.0, 250.0, -721.0] {
            let angle = angle_deg.to_radians();
            for kernel in jaw_kernels() {
                let mut out = v.clone();
                for (chunk, wc) in out.chunks_mut(3 * CHUNK).zip(w.chunks(CHUNK)) {
                    kernel(chunk, wc, pivot, angle);
                }
                for ((a, b), &wv) in v.chunks_exact(3).zip(out.chunks_exact(3)).zip(&w) {
                    if wv == 0.0 {
                        assert_eq!(
                            a.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                            b.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
                        );
                        continue;
                    }
                    let (sin, cos) = (f64::from(wv) * angle).sin_cos();
                    let y = f64::from(a[1]) - pivot[1];
                    let z = f64::from(a[2]) - pivot[2];
                    assert_eq!(a[0].to_bits(), b[0].to_bits());
                    assert!((f64::from(b[1]) - (pivot[1] + y * cos - z * sin)).abs() < 1e-6);
                    assert!((f64::from(b[2]) - (pivot[2] + y * sin + z * cos)).abs() < 1e-6);
                }
            }
        }
    }

    #[test]
    fn the_sine_and_cosine_series_hold_on_minus_pi_to_pi() {
        for i in -100_000..=100_000 {
            let x = std::f64::consts::PI * f64::from(i) / 100_000.0;
            let (s, c) = sin_cos_pi(x);
            assert!((s - x.sin()).abs() < 5e-15, "x = {x}");
            assert!((c - x.cos()).abs() < 5e-15, "x = {x}");
        }
        assert_eq!(sin_cos_pi(0.0), (0.0, 1.0));
    }

    #[test]
    fn the_fall_off_polynomial_is_the_cosine() {
        for i in 0..=10_000 {
            let x = f64::from(i) / 10_000.0;
            assert!((cos_half_pi(x) - (x * FRAC_PI_2).cos()).abs() < 1e-12, "x = {x}");
        }
        assert_eq!(cos_half_pi(0.0), 1.0);
        for i in 0..=100_000 {
            let x = f64::from(i) / 100_000.0;
            assert!((acos_unit(x) - x.acos()).abs() < 2e-14, "x = {x}");
        }
        assert!(cos_half_pi(1.0 + 1e-12).abs() < 1e-12);
    }

    #[test]
    fn bad_parameters_are_rejected() {
        let mut m = zygomatic();
        m.rf = m.rs;
        assert!(m.validate(0).is_err());
        let mut m = zygomatic();
        m.zone_deg = 90.0;
        assert!(m.validate(0).is_err());
        let mut m = zygomatic();
        m.skin = m.bone;
        assert!(m.validate(0).is_err());
        let mut m = zygomatic();
        m.k = f64::NAN;
        assert!(m.validate(0).is_err());
        assert!(Rule::parse("waters").is_err());
        assert!(displace(&[0.0, 0.0], &[zygomatic()], &[1.0], Rule::Paper, 0.0, &[]).is_err());
        assert!(
            displace(
                &[0.0, 0.0, f32::NAN],
                &[zygomatic()],
                &[1.0],
                Rule::Paper,
                0.0,
                &[]
            )
            .is_err()
        );
        assert!(
            displace(
                &[0.0, 0.0, 0.0],
                &[zygomatic()],
                &[1.0, 2.0],
                Rule::Paper,
                0.0,
                &[]
            )
            .is_err()
        );
        assert!(jaw_rotate(&[0.0, 0.0, 0.0], &[1.5], [0.0; 3], 10.0).is_err());
    }

    #[test]
    fn unit_field_matches_a_frame_at_unit_contraction() {
        let v = grid(50);
        let player = Player::new(&v, &[zygomatic()], Rule::Paper, 0.0, &[]).unwrap();
        let field = player.unit_field(0).unwrap();
        let frame = player.frame(&[1.0]).unwrap();
        for ((f, b), u) in frame.iter().zip(&v).zip(&field) {
            assert!((f - (b + u)).abs() < 1e-6);
        }
        assert_eq!(player.muscle_nnz(0), player.nnz());
        assert!(player.unit_field(1).is_err());
    }

    proptest! {
        #[test]
        fn playback_equals_the_direct_path(c0 in -2.0f64..2.0, c1 in -2.0f64..2.0, simple in any::<bool>(),
                                           midline in prop_oneof![Just(0.0), 0.001f64..0.1]) {
            let rule = if simple { Rule::SimpleFace } else { Rule::Paper };
            let muscles = [zygomatic(), mirrored(zygomatic()), frontalis_inner(), mirrored(frontalis_inner())];
            let c = [c0 * 0.02, c1 * 0.02, c1 * 0.01, c0 * 0.03];
            let v = grid(30);
            let direct = displace(&v, &muscles, &c, rule, midline, &[]).unwrap();
            let player = Player::new(&v, &muscles, rule, midline, &[]).unwrap();
            let played = player.frame(&c).unwrap();
            for (a, b) in direct.iter().zip(&played) {
                prop_assert!((a - b).abs() < 1e-6);
            }
        }

        #[test]
        fn jaw_preserves_distance_to_the_axis(w in 0.0f32..=1.0, angle in -60.0f64..60.0,
                                              y in -1.0f32..1.0, z in -1.0f32..1.0) {
            let pivot = [0.0, -0.1, 0.2];
            let out = jaw_rotate(&[0.3, y, z], &[w], pivot, angle).unwrap();
            let r0 = (f64::from(y) - pivot[1]).hypot(f64::from(z) - pivot[2]);
            let r1 = (f64::from(out[1]) - pivot[1]).hypot(f64::from(out[2]) - pivot[2]);
            prop_assert!((r0 - r1).abs() < 1e-6);
            prop_assert_eq!(out[0], 0.3);
        }
    }
}
