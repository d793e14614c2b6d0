//! Evaluation of the exponential RBF plus affine interpolant of paper eq. 3:
//!
//! ```text
//! f(p) = Σ_i c_i · exp(−‖p − p_i‖ / σ) + [x, y, z, 1] · A
//! ```
//!
//! for `N` points, `n` centres `p_i`, `k` value components (`c_i` a row of the `(n, k)`
//! coefficients, `A` the `(4, k)` affine block whose rows multiply `[x, y, z, 1]`), all `f64`.
//! The fit (solving for `c` and `A`) lives in Python (`facers/rbf.py`).
//!
//! # How it is fast
//!
//! The cost is `N · n` kernel values, each a square root and an exponential. The exponential is
//! a branch-free range reduction and polynomial (see [`exp_neg`] and the notes in the source)
//! rather than libm's, which is a scalar call. Coordinates are pre-scaled by `1/σ` so that the
//! exponent is just `−‖p' − p'_i‖` (by `log2(e)/σ` in the AVX2 kernel, whose exponential is
//! 2^(−x)). [`Simd::detect`] picks the best of three kernels at run time; rayon spreads chunks
//! of points over the threads.
//!
//! - **AVX2 + FMA** (`avx2`, the kernel of most x86-64 machines): an inline-assembly loop
//!   vectorized over centres, 4 per register, a point at a time, with the square roots
//!   computed 4 blocks ahead of their exponentials. Its module docs give the design and the
//!   measurements that led to it.
//! - **AVX-512** (F, DQ, VL) and **portable**: generic Rust vectorized by LLVM over blocks of
//!   [`LANES`] points, structure of arrays `[f64; LANES]`, the same arithmetic on every lane
//!   for each centre with no reductions and no branches. For AVX-512 it is compiled with a
//!   16-entry table in registers that shortens the polynomial from degree 9 to 5; portably
//!   with separate multiply and add, so that no libm `fma` call appears. On Zen 4 the AVX-512
//!   inner step is 14 FMA-pipe instructions per 8 point–centre pairs, plus a square root and a
//!   permute.
//!
//! # History of the AVX2 kernel
//!
//! Measured on a 2-core AMD EPYC of family 25 (Zen 3, ~3.2 GHz by a timed chain of dependent
//! adds), which has no hardware counters: by ablation of scratch copies (1 thread, 300 centres ×
//! 100k points, k = 3) and by micro-benchmarks of instruction mixes in inline assembly. Until
//! December 2026 the AVX2 kernel was the generic one over blocks of 8 points, tuned in steps
//! (59 → 33 ms):
//! 1. the square roots computed 4 centres ahead of their exponentials, in a ring of blocks on
//!    the stack: about −25% (a ring of 4 measured ~6% faster than 2; 8 no better than 2);
//! 2. base 2: coordinates scaled by log2(e)/σ, so that the root is u = r·log2 e and exp(−r) =
//!    2^(−u) is reduced on the add pipes: m = round(u) (`vroundpd`), f = u − m exactly,
//!    t = m + 1.5·2^52 for the exponent's bits; ~3%;
//! 3. the polynomial's coefficients as rows in memory, folded into the FMAs as memory operands
//!    rather than re-broadcast from constants;
//! 4. degree 8 (a minimax fit, relative error 7.7e-13; degree 9 gave 1.8e-14): ~8%. Far
//!    inside the 1e-9 parity the Python tests require, but the error's sign pattern sums over
//!    the centres: the benchmark's parity line (max |diff| / max |f|) went from 3.8e-13 to
//!    2.0e-11;
//! 5. a 64-byte aligned stack frame, so that the 32-byte spill slots read every step did not
//!    straddle cache lines (straddling loads issue at about half the rate here): ~4%.
//!
//! Measured and rejected then: two phases per block (kernel values into a buffer, then the
//! sums); half or all of the roots from `rsqrtps` with Newton steps in `f64`, or from
//! `vsqrtps`; 16 lanes per block; skipping the clamp when the bounding boxes prove it idle
//! (~1%); building for `znver3`; a 64-entry table of 2^(−j/64) read by gathers (a
//! `vgatherqpd` of 4 doubles takes ~5.4 cycles here); the Horner chain split across two
//! centres; the kernel values kept one round in a second ring; coherent blocks (points sorted
//! along a Morton curve, 2^(−u) = 2^(−u₀)·2^(−(u − u₀)) with u₀ the first lane's distance: the
//! exponential of u₀ for every centre and block costs an eighth of a full evaluation, so ~8% at
//! best, and the prototype measured 48 ms).
//!
//! That kernel's step for 8 pairs compiled to 69 instructions, 25.6 cycles when run alone in an
//! assembly loop, against 14–17 for each resource alone (loads, FMA pipes, divider); taking out
//! one kind of instruction at a time saved 0.1–0.4 cycles per instruction, and nothing alone
//! bound it. The centre-major loop needs 52 instructions per 8 pairs; see `avx2`.

use rayon::prelude::*;

#[cfg(target_arch = "x86_64")]
#[clippy::msrv = "1.89"]
mod avx2;

use crate::error::{CoreError, Result, check_finite_f64};
use crate::mem;

/// Points per SIMD block: one AVX-512 register of `f64`, two AVX2 registers.
pub const LANES: usize = 8;

/// Points per rayon task (a multiple of [`LANES`]): large enough to amortize the scheduling,
/// small enough to balance 100k points over many threads.
const CHUNK_POINTS: usize = 64 * LANES;

/// Widest group of value components evaluated together (their accumulators stay in registers);
/// wider `k` is processed in groups of this many, recomputing the kernel values per group.
const MAX_GROUP: usize = 4;

/// An instruction set for the evaluation kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Simd {
    /// AVX-512 F + DQ + VL with FMA: 8 lanes of `f64` per register.
    Avx512,
    /// AVX2 with FMA: 4 lanes of `f64` per register.
    Avx2Fma,
    /// Whatever the build target offers by default (SSE2 on x86-64), separate multiply and add.
    Portable,
}

impl Simd {
    /// Every variant, best first.
    pub const ALL: [Simd; 3] = [Simd::Avx512, Simd::Avx2Fma, Simd::Portable];

    /// The best instruction set this CPU supports.
    pub fn detect() -> Simd {
        Simd::ALL
            .into_iter()
            .find(|s| s.is_available())
            .unwrap_or(Simd::Portable)
    }

    /// Whether this CPU can run the variant.
    pub fn is_available(self) -> bool {
        match self {
            Simd::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => {
                std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx512dq")
                    && std::arch::is_x86_feature_detected!("avx512vl")
                    && std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2Fma => {
                std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// A short lower-case name (`"avx512"`, `"avx2-fma"`, `"portable"`).
    pub fn name(self) -> &'static str {
        match self {
            Simd::Avx512 => "avx512",
            Simd::Avx2Fma => "avx2-fma",
            Simd::Portable => "portable",
        }
    }

    /// The variant named by [`Simd::name`], if any.
    pub fn from_name(name: &str) -> Option<Simd> {
        Simd::ALL.into_iter().find(|s| s.name() == name)
    }

    /// Whether the kernel works in base 2: its coordinates are scaled by log2(e)/σ rather than
    /// 1/σ, so that its exponential is x ↦ 2^(−x) (the AVX2 kernel) rather than x ↦ exp(−x).
    /// [`exp_in_place`] evaluates the kernel's own one.
    pub fn exp_base_two(self) -> bool {
        self == Simd::Avx2Fma
    }
}

// ---------------------------------------------------------------------------------------------
// The exponential.
//
// The kernel needs exp(−r) for r = ‖p − p_i‖/σ ≥ 0, computed as 2^−m · exp(−s) with an
// integer m and a small remainder s. Two flavours share the steps (the third, base 2, is a
// variant of the first):
// - m is rounded by adding 1.5·2^52 (in [2^52, 2^53) a double's ulp is 1, so the addition rounds
//   to nearest and m sits in the low mantissa bits of the sum t);
// - s is reduced in one FMA when FUSED (the error m·(ln2 − fl(ln2)) stays below 6e-14 relative
//   for r ≤ 707), in two Cody–Waite steps otherwise (the high part of ln 2 has 32 significant
//   bits, so its product with m is exact without FMA);
// - the polynomials of the first two are least-squares Chebyshev fits of exp(−s)
//   (mpmath.chebyfit, 50 digits);
// - the power of two is applied by subtracting from the exponent field with integer operations
//   (no multiply: on Zen 4 the multiply/FMA pipes bound this kernel).
//
// **Polynomial flavour** (portable, AVX2): m = round(r / ln 2), s ∈ [−ln2/2, ln2/2], degree 9
// evaluated by Estrin's scheme, relative error 1.9e-14 on [0, 50] (4.2e-14 up to 707 with FMA;
// the same as with Horner's scheme).
// **Table flavour** (AVX-512): m = round(16·r / ln 2) = 16·q + j, s ∈ [−ln2/32, ln2/32],
// exp(−r) = 2^−q · 2^(−j/16) · exp(−s) with 2^(−j/16) from a 16-entry table read by one
// `vpermt2pd` (a register permute, not a gather, which measured slower than the FMAs it
// saves), degree 5, relative error 4.6e-15. It trades four FMAs for one permute.
// **Base-2 flavour** (AVX2): the argument is u = r·log2 e (the kernel scales its coordinates
// so), m = round(u) (`vroundpd`; the shifter then gives its bits), f = u − m ∈ [−1/2, 1/2]
// exactly by subtraction (Sterbenz), 2^(−u) = 2^−m · 2^(−f) with 2^(−f) by a degree-8
// minimax polynomial (Remez exchange on the relative error, mpmath), relative error 7.7e-13,
// evaluated by Estrin's scheme in the assembly of `avx2`; clamped at u = 1020.
//
// The first two are arithmetic, selects and bit casts on `[f64; LANES]`, so the lane loops
// vectorize.

/// ln 2 as the nearest double.
const LN2: f64 = std::f64::consts::LN_2;
/// ln 2 rounded to 32 significant bits.
const LN2_HI: f64 = 0.693_147_180_601_954_5;
/// ln 2 − LN2_HI.
const LN2_LO: f64 = -4.200_915_072_681_084_6e-11;
/// 1.5 · 2^52: adding it rounds a double of magnitude < 2^51 to the nearest integer.
const SHIFTER: f64 = 6_755_399_441_055_744.0;
/// Arguments above this are clamped to it: exp(−707) ≈ 9e-308 is the smallest value returned
/// (the result stays a normal double). For r > 707 the true value is smaller still, so the
/// absolute error there is below 1e-307.
const R_MAX: f64 = 707.0;

/// Degree of the polynomial for exp(−s) on [−ln2/2, ln2/2] (the portable kernel; AVX2 uses the
/// base-2 flavour, [`EXP2_DEGREE`], and AVX-512 the table flavour).
pub const EXP_DEGREE: usize = 9;

/// Coefficients of s^0 … s^9 of the polynomial flavour.
const EXP_COEFFS: [f64; EXP_DEGREE + 1] = [
    1.000_000_000_000_013_5,
    -1.000_000_000_000_001_3,
    0.499_999_999_994_385_9,
    -0.166_666_666_666_156_48,
    0.041_666_667_040_551_91,
    -0.008_333_333_367_311_603,
    0.001_388_880_174_965_654_3,
    -0.000_198_411_906_475_442_4,
    2.488_445_975_175_111_6e-5,
    -2.763_264_067_543_023_6e-6,
];

/// Degree of the polynomial for exp(−s) on [−ln2/32, ln2/32] (AVX-512 kernel, with the table).
pub const EXP_TABLE_DEGREE: usize = 5;

/// Coefficients of s^0 … s^5 of the table flavour.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
const EXP_TABLE_COEFFS: [f64; EXP_TABLE_DEGREE + 1] = [
    1.000_000_000_000_004_4,
    -1.000_000_000_000_000_7,
    0.499_999_999_828_012_35,
    -0.166_666_666_642_097_06,
    0.041_667_644_160_039_4,
    -0.008_333_472_974_951_229,
];

/// 2^(−j/16) for j = 0..16 (nearest doubles).
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
const EXP_TABLE: [f64; 16] = [
    1.0,
    0.957_603_280_698_573_7,
    0.917_004_043_204_671_2,
    0.878_126_080_186_649_7,
    0.840_896_415_253_714_5,
    0.805_245_165_974_627_1,
    0.771_105_412_703_970_4,
    0.738_413_072_969_749_7,
    std::f64::consts::FRAC_1_SQRT_2,
    0.677_127_773_468_446_3,
    0.648_419_777_325_504_8,
    0.620_928_906_036_742,
    0.594_603_557_501_360_5,
    0.569_394_317_378_345_8,
    0.545_253_866_332_628_8,
    0.522_136_891_213_706_9,
];

/// Degree of the polynomial for 2^(−f) on [−1/2, 1/2] (the base-2 flavour, AVX2 kernel).
pub const EXP2_DEGREE: usize = 8;

/// Coefficients of f^0 … f^8 of the base-2 flavour: the minimax fit of the relative error
/// (Remez exchange in mpmath, 40 digits), 7.7e-13, rounded to doubles.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
const EXP2_COEFFS: [f64; EXP2_DEGREE + 1] = [
    0.999_999_999_999_762_3,
    -0.693_147_180_546_514_1,
    0.240_226_506_988_803_68,
    -0.055_504_109_393_417_09,
    0.009_618_128_542_862_732,
    -0.001_333_345_206_224_541_7,
    0.000_154_038_517_484_505_07,
    -1.530_973_742_356_987e-5,
    1.317_585_817_618_649_8e-6,
];

/// Base-2 arguments above this are clamped to it: 2^−1020 ≈ 9e-308 (the result stays a normal
/// double), about the floor of [`R_MAX`] (707 · log2 e = 1019.985…).
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
const U_MAX: f64 = 1020.0;

/// `a·b + c`, fused where the instruction exists (`FUSED`), else a separate multiply and add:
/// without the `fma` target feature `f64::mul_add` is a slow scalar libm call.
#[inline(always)]
fn madd<const FUSED: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FUSED { a.mul_add(b, c) } else { a * b + c }
}

/// The shared first steps for one lane: clamp r, round m = round(r·scale) (held in the low bits
/// of the returned t) and reduce s = r − m·ln2/scale. `scale` is 1 or 16.
#[inline(always)]
fn reduce<const FUSED: bool>(r: f64, scale: f64) -> (f64, f64) {
    // A comparison, not f64::min, so that it stays a plain select; inputs are finite.
    let r = if r > R_MAX { R_MAX } else { r };
    let t = madd::<FUSED>(r, scale * std::f64::consts::LOG2_E, SHIFTER);
    let m = t - SHIFTER;
    let s = if FUSED {
        m.mul_add(-LN2 / scale, r)
    } else {
        let s = r - m * (LN2_HI / scale);
        s - m * (LN2_LO / scale)
    };
    (t, s)
}

#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
#[inline(always)]
fn horner<const FUSED: bool, const N: usize>(coeffs: &[f64; N], s: f64) -> f64 {
    let mut p = coeffs[N - 1];
    for &c in coeffs[..N - 1].iter().rev() {
        p = madd::<FUSED>(p, s, c);
    }
    p
}

/// The degree-9 polynomial by Estrin's scheme: a dependency chain four operations deep (s², s⁴
/// and two multiply-adds; Horner's is nine multiply-adds deep) for two more operations in all
/// (the portable kernel's; on AVX2 the chain turned out not to bind, see the module docs).
#[inline(always)]
fn estrin10<const FUSED: bool>(c: &[f64; EXP_DEGREE + 1], s: f64) -> f64 {
    let s2 = s * s;
    let s4 = s2 * s2;
    let p01 = madd::<FUSED>(c[1], s, c[0]);
    let p23 = madd::<FUSED>(c[3], s, c[2]);
    let p45 = madd::<FUSED>(c[5], s, c[4]);
    let p67 = madd::<FUSED>(c[7], s, c[6]);
    let p89 = madd::<FUSED>(c[9], s, c[8]);
    let lo = madd::<FUSED>(p23, s2, p01);
    let hi = madd::<FUSED>(s4, p89, madd::<FUSED>(p67, s2, p45));
    madd::<FUSED>(s4, hi, lo)
}

/// Branch-free exp(−r) for one lane, r ≥ 0, polynomial flavour.
#[inline(always)]
fn exp_neg_lane<const FUSED: bool>(r: f64) -> f64 {
    let (t, s) = reduce::<FUSED>(r, 1.0);
    let p = estrin10::<FUSED>(&EXP_COEFFS, s);
    // t's low mantissa bits hold 2^51 + m, so t << 52 is m << 52 (mod 2^64); subtracting it from
    // p's bits divides p ∈ [0.7, 1.5] by 2^m exactly, and stays normal for m ≤ 1020.
    f64::from_bits(p.to_bits().wrapping_sub(t.to_bits() << 52))
}

/// exp(−r) on a block of lanes, with the table flavour when `TABLE` (only instantiated inside
/// the AVX-512 kernels), else the polynomial flavour.
#[inline(always)]
fn exp_neg_block<const FUSED: bool, const TABLE: bool>(r: &[f64; LANES]) -> [f64; LANES] {
    #[cfg(target_arch = "x86_64")]
    if TABLE {
        // SAFETY: TABLE is true only in the instantiations reached from `x86::chunk_avx512` and
        // `x86::exp_avx512`, which are compiled with AVX-512 F/DQ/VL and called only after
        // runtime detection of those features.
        #[allow(unsafe_code)]
        return unsafe { x86::exp_neg_block_table(r) };
    }
    let mut e = [0.0; LANES];
    for (e, &r) in e.iter_mut().zip(r) {
        *e = exp_neg_lane::<FUSED>(r);
    }
    e
}

/// exp(−r) as the kernel computes it, for one value (portable instructions).
///
/// Polynomial flavour. Relative error below 1e-13 against `f64::exp` for r ∈ [0, 707] (tested
/// for every kernel with [`exp_in_place`]); r > 707 returns exp(−707) ≈ 9e-308. NaN is not supported (the kernel's
/// inputs are validated finite).
pub fn exp_neg(r: f64) -> f64 {
    exp_neg_lane::<false>(r)
}

/// The exponential of the given instruction set's compiled kernel applied in place, for testing
/// each dispatch path: x ↦ 2^(−x) if [`Simd::exp_base_two`] (relative error 7.7e-13 against
/// `f64::exp2` for x ∈ [0, 1020], clamped above), else x ↦ exp(−x) as [`exp_neg`]. Returns an
/// error if this CPU lacks `simd`.
pub fn exp_in_place(simd: Simd, values: &mut [f64]) -> Result<()> {
    if !simd.is_available() {
        return Err(CoreError::value(
            "simd",
            format!("{} is not supported by this CPU", simd.name()),
        ));
    }
    match simd {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `is_available` confirmed AVX-512 F/DQ/VL, AVX2 and FMA at run time.
        Simd::Avx512 => {
            #[allow(unsafe_code)]
            unsafe {
                x86::exp_avx512(values)
            }
        }
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `is_available` confirmed AVX2 and FMA at run time.
        Simd::Avx2Fma => {
            #[allow(unsafe_code)]
            unsafe {
                avx2::exp_in_place(values)
            }
        }
        _ => exp_slice::<false, false>(values),
    }
    Ok(())
}

#[inline(always)]
fn exp_slice<const FUSED: bool, const TABLE: bool>(values: &mut [f64]) {
    for chunk in values.chunks_mut(LANES) {
        let mut block = [0.0; LANES];
        block[..chunk.len()].copy_from_slice(chunk);
        let e = exp_neg_block::<FUSED, TABLE>(&block);
        chunk.copy_from_slice(&e[..chunk.len()]);
    }
}

// ---------------------------------------------------------------------------------------------
// The interpolant.

/// Centres and coefficients rearranged for the kernel: scaled, and for the generic kernels as
/// structure of arrays with coefficient columns packed in groups of at most [`MAX_GROUP`], for
/// the AVX2 kernel as its [`avx2::Records`].
struct Prepared<'a> {
    /// Centre coordinates times `scale` (generic kernels).
    cx: Vec<f64>,
    cy: Vec<f64>,
    cz: Vec<f64>,
    /// For each group: first column, width, and the `(n, width)` coefficients, row-major
    /// (generic kernels).
    groups: Vec<(usize, usize, Vec<f64>)>,
    /// The AVX2 kernel's centres and coefficients.
    #[cfg(target_arch = "x86_64")]
    records: Vec<avx2::Records>,
    affine: &'a [f64],
    k: usize,
    /// 1/σ, or log2(e)/σ for a base-2 kernel ([`Simd::exp_base_two`]).
    scale: f64,
}

impl<'a> Prepared<'a> {
    /// Copies of the centres and coefficients are about their size again: allocated fallibly,
    /// naming `coeffs` (the larger of the two).
    fn new(
        simd: Simd,
        centers: &[f64],
        coeffs: &[f64],
        affine: &'a [f64],
        k: usize,
        sigma: f64,
    ) -> Result<Self> {
        let scale = if simd.exp_base_two() {
            std::f64::consts::LOG2_E / sigma
        } else {
            1.0 / sigma
        };
        let mut prep = Prepared {
            cx: Vec::new(),
            cy: Vec::new(),
            cz: Vec::new(),
            groups: Vec::new(),
            #[cfg(target_arch = "x86_64")]
            records: Vec::new(),
            affine,
            k,
            scale,
        };
        #[cfg(target_arch = "x86_64")]
        if simd == Simd::Avx2Fma {
            prep.records = avx2::Records::groups(centers, coeffs, k, scale)?;
            return Ok(prep);
        }
        let what = "the kernel's copy of the centres";
        let n = centers.len() / 3;
        let coord = |axis: usize| {
            mem::collect(
                "centers",
                what,
                n,
                centers.chunks_exact(3).map(|c| c[axis] * scale),
            )
        };
        prep.cx = coord(0)?;
        prep.cy = coord(1)?;
        prep.cz = coord(2)?;
        prep.groups = mem::with_capacity("coeffs", "the coefficient groups", k.div_ceil(MAX_GROUP))?;
        for j0 in (0..k).step_by(MAX_GROUP) {
            let width = MAX_GROUP.min(k - j0);
            let packed = mem::collect(
                "coeffs",
                "the kernel's copy of the coefficients",
                n * width,
                coeffs
                    .chunks_exact(k)
                    .flat_map(|row| &row[j0..j0 + width])
                    .copied(),
            )?;
            prep.groups.push((j0, width, packed));
        }
        Ok(prep)
    }
}

/// Σ_i w_i · exp(−‖p' − c'_i‖) for one block of points (already scaled by 1/σ) and `K`
/// components, accumulated into `acc[j][lane]`.
#[inline(always)]
fn block_sum<const FUSED: bool, const TABLE: bool, const K: usize>(
    prep: &Prepared<'_>,
    weights: &[f64],
    px: &[f64; LANES],
    py: &[f64; LANES],
    pz: &[f64; LANES],
    acc: &mut [[f64; LANES]; K],
) {
    let centres = prep.cx.iter().zip(&prep.cy).zip(&prep.cz);
    for (((&cx, &cy), &cz), w) in centres.zip(weights.chunks_exact(K)) {
        let mut r = [0.0; LANES];
        for l in 0..LANES {
            let dx = px[l] - cx;
            let dy = py[l] - cy;
            let dz = pz[l] - cz;
            r[l] = madd::<FUSED>(dx, dx, madd::<FUSED>(dy, dy, dz * dz)).sqrt();
        }
        let e = exp_neg_block::<FUSED, TABLE>(&r);
        for j in 0..K {
            for l in 0..LANES {
                acc[j][l] = madd::<FUSED>(w[j], e[l], acc[j][l]);
            }
        }
    }
}

/// One group of `K` components for one block, written into the block's output rows.
#[inline(always)]
fn block_group<const FUSED: bool, const TABLE: bool, const K: usize>(
    prep: &Prepared<'_>,
    j0: usize,
    weights: &[f64],
    raw: &[f64],
    scaled: [&[f64; LANES]; 3],
    out: &mut [f64],
) {
    let mut acc = [[0.0; LANES]; K];
    let [px, py, pz] = scaled;
    block_sum::<FUSED, TABLE, K>(prep, weights, px, py, pz, &mut acc);
    let (k, a) = (prep.k, prep.affine);
    // Component-major, in the order `acc` is laid out. Written point-major (the output's order),
    // LLVM vectorized an earlier kernel's accumulation across components, with shuffles in the
    // hot loop (see the module docs).
    for (j, acc_j) in acc.iter().enumerate() {
        let c = j0 + j;
        for (l, (p, o)) in raw.chunks_exact(3).zip(out.chunks_exact_mut(k)).enumerate() {
            // The affine part in the caller's (unscaled) coordinates: [x, y, z, 1] · A.
            let lin = madd::<FUSED>(p[0], a[c], madd::<FUSED>(p[1], a[k + c], p[2] * a[2 * k + c]));
            o[c] = acc_j[l] + lin + a[3 * k + c];
        }
    }
}

/// Evaluates a chunk of points (`points.len() / 3` of them) into `out` (`k` per point), with the
/// table flavour of the exponential when `TABLE`, else the polynomial flavour.
#[inline(always)]
fn eval_chunk<const FUSED: bool, const TABLE: bool>(prep: &Prepared<'_>, points: &[f64], out: &mut [f64]) {
    let k = prep.k;
    for (raw, o) in points.chunks(3 * LANES).zip(out.chunks_mut(k * LANES)) {
        // Structure of arrays, scaled; a short last block repeats its last point.
        let (mut px, mut py, mut pz) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
        let count = raw.len() / 3;
        for l in 0..LANES {
            let p = &raw[3 * l.min(count - 1)..];
            px[l] = p[0] * prep.scale;
            py[l] = p[1] * prep.scale;
            pz[l] = p[2] * prep.scale;
        }
        let scaled = [&px, &py, &pz];
        for (j0, width, weights) in &prep.groups {
            match width {
                1 => block_group::<FUSED, TABLE, 1>(prep, *j0, weights, raw, scaled, o),
                2 => block_group::<FUSED, TABLE, 2>(prep, *j0, weights, raw, scaled, o),
                3 => block_group::<FUSED, TABLE, 3>(prep, *j0, weights, raw, scaled, o),
                _ => block_group::<FUSED, TABLE, MAX_GROUP>(prep, *j0, weights, raw, scaled, o),
            }
        }
    }
}

// The AVX-512 intrinsics are stable since Rust 1.89 (and safe `#[target_feature]` functions
// since 1.86): this module needs a newer toolchain than the workspace's declared 1.85.
#[cfg(target_arch = "x86_64")]
#[clippy::msrv = "1.89"]
mod x86 {
    //! The generic kernels compiled with x86 target features. Calling these is `unsafe`
    //! because the CPU must support the features; callers check with [`super::Simd`].

    use std::arch::x86_64::{
        __m128d, _mm_cvtsd_f64, _mm_unpackhi_pd, _mm256_castpd256_pd128, _mm256_extractf128_pd,
        _mm512_castpd512_pd256, _mm512_extractf64x4_pd, _mm512_permutex2var_pd, _mm512_set_epi64,
        _mm512_set_pd,
    };

    use super::{
        EXP_TABLE, EXP_TABLE_COEFFS, EXP_TABLE_DEGREE, LANES, Prepared, eval_chunk, exp_slice, horner, reduce,
    };

    const AVX512: () = assert!(LANES == 8, "the AVX-512 table lookup permutes 8 lanes");

    #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
    pub(super) fn chunk_avx512(prep: &Prepared<'_>, points: &[f64], out: &mut [f64]) {
        eval_chunk::<true, true>(prep, points, out);
    }

    #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
    pub(super) fn exp_avx512(values: &mut [f64]) {
        exp_slice::<true, true>(values);
    }

    /// exp(−r) on 8 lanes, table flavour (see the module's notes on the exponential). The
    /// lane loops are plain code that LLVM vectorizes; only the table read is an intrinsic,
    /// built and taken apart with value-only intrinsics (no pointers, no `unsafe`), which LLVM
    /// folds into the surrounding registers.
    #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
    #[inline]
    pub(super) fn exp_neg_block_table(r: &[f64; LANES]) -> [f64; LANES] {
        let () = AVX512;
        let mut t = [0.0; LANES];
        let mut p = [0.0; LANES];
        for l in 0..LANES {
            let (tl, s) = reduce::<true>(r[l], 16.0);
            t[l] = tl;
            p[l] = horner::<true, { EXP_TABLE_DEGREE + 1 }>(&EXP_TABLE_COEFFS, s);
        }
        // t's low mantissa bits hold 2^51 + m, m = 16·q + j: the low 4 bits are j (vpermt2pd reads
        // only those), and (t >> 4) << 52 is q << 52 (mod 2^64).
        let b = t.map(|x| x.to_bits() as i64);
        let index = _mm512_set_epi64(b[7], b[6], b[5], b[4], b[3], b[2], b[1], b[0]);
        let tb = &EXP_TABLE;
        let lo = _mm512_set_pd(tb[7], tb[6], tb[5], tb[4], tb[3], tb[2], tb[1], tb[0]);
        let hi = _mm512_set_pd(tb[15], tb[14], tb[13], tb[12], tb[11], tb[10], tb[9], tb[8]);
        let v = _mm512_permutex2var_pd(lo, index, hi);
        let half = |x: __m128d| [_mm_cvtsd_f64(x), _mm_cvtsd_f64(_mm_unpackhi_pd(x, x))];
        let (v0, v1) = (_mm512_castpd512_pd256(v), _mm512_extractf64x4_pd::<1>(v));
        let quarters = [
            half(_mm256_castpd256_pd128(v0)),
            half(_mm256_extractf128_pd::<1>(v0)),
            half(_mm256_castpd256_pd128(v1)),
            half(_mm256_extractf128_pd::<1>(v1)),
        ];
        let mut e = [0.0; LANES];
        for l in 0..LANES {
            // p·2^(−j/16) ∈ [0.48, 1.03]; subtracting q from its exponent field divides it by 2^q
            // exactly and keeps it normal for q ≤ 1020.
            let y = p[l] * quarters[l / 2][l % 2];
            e[l] = f64::from_bits(y.to_bits().wrapping_sub((t[l].to_bits() >> 4) << 52));
        }
        e
    }
}

/// Runs one chunk with the chosen kernel. `simd` must be available (checked by the callers).
fn run_chunk(simd: Simd, prep: &Prepared<'_>, points: &[f64], out: &mut [f64]) {
    match simd {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: every public entry point checks `simd.is_available()` (runtime CPU feature
        // detection of AVX-512 F/DQ/VL, AVX2 and FMA) before reaching here.
        Simd::Avx512 => {
            #[allow(unsafe_code)]
            unsafe {
                x86::chunk_avx512(prep, points, out)
            }
        }
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as above, AVX2 and FMA were detected at run time.
        Simd::Avx2Fma => {
            #[allow(unsafe_code)]
            unsafe {
                avx2::eval_chunk(prep, points, out)
            }
        }
        _ => eval_chunk::<false, false>(prep, points, out),
    }
}

fn check_len(arg: &'static str, values: &[f64], width: usize, expected: &str) -> Result<usize> {
    if !values.len().is_multiple_of(width) {
        return Err(CoreError::value(
            arg,
            format!(
                "expected shape {expected} as a flat array, got {} values",
                values.len()
            ),
        ));
    }
    Ok(values.len() / width)
}

/// Checks the inputs of [`eval`]; returns (number of points, number of centres).
fn validate(
    points: &[f64],
    centers: &[f64],
    coeffs: &[f64],
    affine: &[f64],
    k: usize,
    sigma: f64,
) -> Result<(usize, usize)> {
    if !(sigma > 0.0 && sigma.is_finite()) {
        return Err(CoreError::value(
            "sigma",
            format!("must be a finite number > 0, got {sigma}"),
        ));
    }
    if k == 0 {
        return Err(CoreError::value(
            "coeffs",
            "needs at least one value component (k ≥ 1)",
        ));
    }
    let n_points = check_len("points", points, 3, "(N, 3)")?;
    let n = check_len("centers", centers, 3, "(n, 3)")?;
    if n_points == 0 {
        return Err(CoreError::value("points", "array is empty"));
    }
    if n == 0 {
        return Err(CoreError::value("centers", "array is empty"));
    }
    if coeffs.len() != n * k {
        return Err(CoreError::value(
            "coeffs",
            format!(
                "expected shape ({n}, {k}) ({} values), got {} values",
                n * k,
                coeffs.len()
            ),
        ));
    }
    if affine.len() != 4 * k {
        return Err(CoreError::value(
            "affine",
            format!(
                "expected shape (4, {k}) ({} values), got {} values",
                4 * k,
                affine.len()
            ),
        ));
    }
    check_finite_f64("points", points)?;
    check_finite_f64("centers", centers)?;
    check_finite_f64("coeffs", coeffs)?;
    check_finite_f64("affine", affine)?;
    // The kernels scale the coordinates by at most log2(e)/σ. A coordinate that overflows would
    // make a difference of two infinities, and the sum NaN.
    let largest = points.iter().chain(centers).fold(0.0f64, |m, v| m.max(v.abs()));
    if !(largest * (std::f64::consts::LOG2_E / sigma)).is_finite() {
        return Err(CoreError::value(
            "sigma",
            format!("{sigma:e} is too small for coordinates as large as {largest:e}: |x|/σ overflows"),
        ));
    }
    Ok((n_points, n))
}

/// Evaluates eq. 3 at every point with the best instruction set of this CPU.
///
/// - `points`: `(N, 3)` row-major, `N ≥ 1`;
/// - `centers`: `(n, 3)` row-major, `n ≥ 1`;
/// - `coeffs`: `(n, k)` row-major;
/// - `affine`: `(4, k)` row-major, rows multiplying `[x, y, z, 1]`;
/// - `sigma`: the kernel width σ > 0.
///
/// Returns the `(N, k)` values, row-major. All inputs must be finite.
pub fn eval(
    points: &[f64],
    centers: &[f64],
    coeffs: &[f64],
    affine: &[f64],
    k: usize,
    sigma: f64,
) -> Result<Vec<f64>> {
    eval_with(Simd::detect(), points, centers, coeffs, affine, k, sigma)
}

/// [`eval`] with a chosen instruction set; an error if this CPU lacks it.
pub fn eval_with(
    simd: Simd,
    points: &[f64],
    centers: &[f64],
    coeffs: &[f64],
    affine: &[f64],
    k: usize,
    sigma: f64,
) -> Result<Vec<f64>> {
    if !simd.is_available() {
        return Err(CoreError::value(
            "simd",
            format!("{} is not supported by this CPU", simd.name()),
        ));
    }
    let (n_points, _) = validate(points, centers, coeffs, affine, k, sigma)?;
    let prep = Prepared::new(simd, centers, coeffs, affine, k, sigma)?;
    let what = format!("the ({n_points}, {k}) float64 values");
    let len = mem::elements("points", &what, &[n_points, k], 8)?;
    let mut out = mem::zeroed("points", &what, len)?;
    out.par_chunks_mut(CHUNK_POINTS * k)
        .zip(points.par_chunks(CHUNK_POINTS * 3))
        .for_each(|(o, p)| run_chunk(simd, &prep, p, o));
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Straightforward eq. 3 with libm's exp.
    fn naive(
        points: &[f64],
        centers: &[f64],
        coeffs: &[f64],
        affine: &[f64],
        k: usize,
        sigma: f64,
    ) -> Vec<f64> {
        let mut out = Vec::new();
        for p in points.chunks_exact(3) {
            for j in 0..k {
                let mut f =
                    affine[j] * p[0] + affine[k + j] * p[1] + affine[2 * k + j] * p[2] + affine[3 * k + j];
                for (i, c) in centers.chunks_exact(3).enumerate() {
                    let r = ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt();
                    f += coeffs[i * k + j] * (-r / sigma).exp();
                }
                out.push(f);
            }
        }
        out
    }

    /// A small deterministic generator (xorshift), values in [−1, 1).
    fn noise(seed: u64, len: usize) -> Vec<f64> {
        let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        (0..len)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s >> 11) as f64 / (1u64 << 52) as f64 - 1.0
            })
            .collect()
    }

    /// The largest relative error of the kernel's exponential (x ↦ 2^(−x) or exp(−x)).
    fn max_rel_err(simd: Simd, xs: &[f64]) -> f64 {
        let mut ys = xs.to_vec();
        exp_in_place(simd, &mut ys).unwrap();
        let want = |x: f64| {
            if simd.exp_base_two() {
                (-x).exp2()
            } else {
                (-x).exp()
            }
        };
        xs.iter()
            .zip(&ys)
            .map(|(&x, &y)| ((y - want(x)) / want(x)).abs())
            .fold(0.0, f64::max)
    }

    /// Arguments over the kernel's whole range: a dense grid up to the clamp (707 for exp(−r),
    /// 1020 for 2^(−u)), a finer one near 0 and the rounding boundaries where the reductions
    /// switch m: (m ± 1/2)·ln2/16 for exp(−r) (every 16th is also the polynomial flavour's),
    /// m ± 1/2 for 2^(−u).
    fn exp_arguments(base_two: bool) -> Vec<f64> {
        let top = if base_two { U_MAX } else { R_MAX };
        let mut xs: Vec<f64> = (0..=400_000).map(|i| top * f64::from(i) / 400_000.0).collect();
        xs.extend((0..=20_000).map(|i| f64::from(i) / 20_000.0));
        let (count, step) = if base_two {
            (1021, 1.0)
        } else {
            (16 * 1021, LN2 / 16.0)
        };
        for m in 0..count {
            let b = (f64::from(m) + 0.5) * step;
            xs.extend([b - 1e-12, b, b + 1e-12]);
        }
        xs.retain(|x| (0.0..=top).contains(x));
        xs
    }

    #[test]
    fn exp_matches_std_over_the_whole_range() {
        for simd in Simd::ALL.into_iter().filter(|s| s.is_available()) {
            // The base-2 flavour trades accuracy for a shorter polynomial (7.7e-13 by design);
            // the others are within a few ulps.
            let (bound, near_bound) = if simd.exp_base_two() {
                (1e-12, 1e-12)
            } else {
                (1e-13, 3e-14)
            };
            let xs = exp_arguments(simd.exp_base_two());
            let err = max_rel_err(simd, &xs);
            println!("{}: max relative error of exp {err:.2e}", simd.name());
            assert!(err < bound, "{}: max relative error {err:e}", simd.name());
            // The range the interpolant meets in practice (r = distance / σ up to 50, which is
            // u = r·log2(e) up to 72.1 in base 2).
            let near_top = if simd.exp_base_two() {
                50.0 * std::f64::consts::LOG2_E
            } else {
                50.0
            };
            let near: Vec<f64> = xs
                .iter()
                .copied()
                .filter(|x| (0.0..=near_top).contains(x))
                .collect();
            let err = max_rel_err(simd, &near);
            println!("{}: max relative error of exp on [0, 50] {err:.2e}", simd.name());
            assert!(
                err < near_bound,
                "{}: max relative error {err:e} on [0, 50]",
                simd.name()
            );
        }
        assert_eq!(exp_neg(0.0), EXP_COEFFS[0]);
        if Simd::Avx2Fma.is_available() {
            let mut one = [0.0];
            exp_in_place(Simd::Avx2Fma, &mut one).unwrap();
            assert_eq!(one[0], EXP2_COEFFS[0]);
        }
    }

    #[test]
    fn exp_clamps_far_arguments() {
        for simd in Simd::ALL.into_iter().filter(|s| s.is_available()) {
            let first = if simd.exp_base_two() { 1021.0 } else { 708.0 };
            let mut ys = vec![first, 1e6, 1e300, f64::MAX];
            exp_in_place(simd, &mut ys).unwrap();
            assert!(ys.iter().all(|&y| (0.0..=1e-307).contains(&y)), "{ys:?}");
        }
    }

    fn check_against_naive(simd: Simd, n_points: usize, n: usize, k: usize, sigma: f64) {
        let points = noise(1 + n_points as u64, 3 * n_points);
        let centers = noise(2 + n as u64, 3 * n);
        let coeffs = noise(3 + k as u64, n * k);
        let affine = noise(4, 4 * k);
        let got = eval_with(simd, &points, &centers, &coeffs, &affine, k, sigma).unwrap();
        let want = naive(&points, &centers, &coeffs, &affine, k, sigma);
        assert_eq!(got.len(), want.len());
        // Relative to the sum of magnitudes of the terms, which bounds the rounding of both.
        let scale: f64 =
            coeffs.iter().map(|c| c.abs()).sum::<f64>() + affine.iter().map(|a| a.abs()).sum::<f64>();
        for (g, w) in got.iter().zip(&want) {
            assert!((g - w).abs() <= 1e-12 * scale, "{}: {g} vs {w}", simd.name());
        }
    }

    #[test]
    fn every_path_matches_a_naive_loop() {
        for simd in Simd::ALL.into_iter().filter(|s| s.is_available()) {
            // Sizes that are and are not multiples of the block and chunk sizes; k across the
            // group widths, including a second group.
            for (n_points, n, k) in [
                (1, 1, 1),
                (7, 5, 2),
                (8, 13, 3),
                (1000, 40, 3),
                (37, 9, 4),
                (19, 6, 7),
            ] {
                check_against_naive(simd, n_points, n, k, 0.7);
            }
            check_against_naive(simd, 100, 20, 3, 1e-3);
            check_against_naive(simd, 100, 20, 3, 1e3);
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]

        /// Every available kernel agrees with the naive loop for any sizes, σ and spread, and
        /// is linear in the coefficients: f(c + c') = f(c) + f(c').
        #[test]
        fn kernels_agree_with_the_naive_loop_and_are_linear(
            seed in 0u64..1_000_000,
            n_points in 1usize..70,
            n in 1usize..40,
            k in 1usize..7,
            sigma in 1e-3f64..1e3,
            spread in 1e-3f64..1e3,
        ) {
            let points: Vec<f64> = noise(seed, 3 * n_points).iter().map(|v| v * spread).collect();
            let centers: Vec<f64> = noise(seed + 1, 3 * n).iter().map(|v| v * spread).collect();
            let coeffs = noise(seed + 2, n * k);
            let other = noise(seed + 3, n * k);
            let affine = noise(seed + 4, 4 * k);
            let want = naive(&points, &centers, &coeffs, &affine, k, sigma);
            let scale: f64 = coeffs.iter().chain(&other).map(|c| c.abs()).sum::<f64>()
                + affine.iter().map(|a| a.abs()).sum::<f64>() * (1.0 + spread);
            for simd in Simd::ALL.into_iter().filter(|s| s.is_available()) {
                let got = eval_with(simd, &points, &centers, &coeffs, &affine, k, sigma).unwrap();
                for (g, w) in got.iter().zip(&want) {
                    proptest::prop_assert!((g - w).abs() <= 1e-12 * scale, "{}: {} vs {}", simd.name(), g, w);
                }
                let sum: Vec<f64> = coeffs.iter().zip(&other).map(|(a, b)| a + b).collect();
                let zero = vec![0.0; 4 * k];
                let f_sum = eval_with(simd, &points, &centers, &sum, &affine, k, sigma).unwrap();
                let f_other = eval_with(simd, &points, &centers, &other, &zero, k, sigma).unwrap();
                for ((s, g), o) in f_sum.iter().zip(&got).zip(&f_other) {
                    proptest::prop_assert!((s - g - o).abs() <= 1e-12 * scale);
                }
            }
        }
    }

    #[test]
    fn detection_names_round_trip() {
        assert!(Simd::detect().is_available());
        for simd in Simd::ALL {
            assert_eq!(Simd::from_name(simd.name()), Some(simd));
        }
        assert_eq!(Simd::from_name("sse9"), None);
    }

    #[test]
    fn a_sigma_too_small_for_the_coordinates_is_an_error() {
        let centers = [1e9, 0.0, 0.0, 0.0, 0.0, 0.0];
        let points = [1e9, 0.0, 0.0];
        let (coeffs, affine) = ([1.0, 1.0], [0.0; 4]);
        for simd in Simd::ALL.into_iter().filter(|s| s.is_available()) {
            let err = eval_with(simd, &points, &centers, &coeffs, &affine, 1, 1e-300).unwrap_err();
            assert!(err.to_string().contains("sigma"), "{err}");
            let err = eval_with(simd, &points, &[0.0; 6], &coeffs, &affine, 1, 5e-324).unwrap_err();
            assert!(err.to_string().contains("sigma"), "{err}");
            // Small but representable: the kernel values underflow to the clamp, no NaN.
            let near = [1.0, 0.0, 0.0, 0.0, 2.0, 0.0];
            let got = eval_with(simd, &[1.0, 0.0, 0.5], &near, &coeffs, &affine, 1, 1e-300).unwrap();
            assert!(got.iter().all(|v| v.is_finite()), "{got:?}");
        }
    }

    #[test]
    fn bad_input_is_an_error_naming_the_argument() {
        let p = [0.0; 6];
        let c = [0.0, 0.0, 0.0];
        let arg = |r: Result<Vec<f64>>| match r {
            Err(CoreError::Value { arg, .. } | CoreError::NonFinite { arg, .. }) => arg,
            other => panic!("expected an error, got {other:?}"),
        };
        assert_eq!(arg(eval(&p, &c, &[1.0], &[0.0; 4], 1, 0.0)), "sigma");
        assert_eq!(arg(eval(&p, &c, &[1.0], &[0.0; 4], 1, -1.0)), "sigma");
        assert_eq!(arg(eval(&p, &c, &[1.0], &[0.0; 4], 1, f64::NAN)), "sigma");
        assert_eq!(arg(eval(&p, &c, &[1.0], &[0.0; 4], 1, f64::INFINITY)), "sigma");
        assert_eq!(arg(eval(&p[..5], &c, &[1.0], &[0.0; 4], 1, 1.0)), "points");
        assert_eq!(arg(eval(&[], &c, &[1.0], &[0.0; 4], 1, 1.0)), "points");
        assert_eq!(arg(eval(&p, &[], &[], &[0.0; 4], 1, 1.0)), "centers");
        assert_eq!(arg(eval(&p, &c, &[1.0, 2.0], &[0.0; 4], 1, 1.0)), "coeffs");
        assert_eq!(arg(eval(&p, &c, &[], &[], 0, 1.0)), "coeffs");
        assert_eq!(arg(eval(&p, &c, &[1.0], &[0.0; 3], 1, 1.0)), "affine");
        assert_eq!(arg(eval(&[f64::NAN; 3], &c, &[1.0], &[0.0; 4], 1, 1.0)), "points");
        assert_eq!(
            arg(eval(&p, &[f64::INFINITY; 3], &[1.0], &[0.0; 4], 1, 1.0)),
            "centers"
        );
        assert_eq!(arg(eval(&p, &c, &[f64::NAN], &[0.0; 4], 1, 1.0)), "coeffs");
        assert_eq!(
            arg(eval(&p, &c, &[1.0], &[0.0, 0.0, f64::NAN, 0.0], 1, 1.0)),
            "affine"
        );
    }
}
