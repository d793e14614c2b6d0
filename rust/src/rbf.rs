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
//! The cost is `N · n` kernel values, each a square root and an exponential. Points are taken in
//! blocks of [`LANES`] as structure-of-arrays `[f64; LANES]`, and for each centre the same
//! arithmetic runs on every lane of the block with no reductions and no branches, so LLVM
//! vectorizes it over points. The exponential is a branch-free range reduction and polynomial
//! (see [`exp_neg`] and the notes in the source) rather than libm's, which is a scalar call.
//! Coordinates are pre-scaled by `1/σ` so that the exponent is just `−‖p' − p'_i‖` (by
//! `log2(e)/σ` in the AVX2 kernel, whose exponential is 2^(−x); see below).
//!
//! The generic kernel is compiled three times: for AVX-512 (F, DQ, VL; with a 16-entry table in
//! registers that shortens the polynomial from degree 9 to 5), for AVX2 + FMA (its own schedule,
//! below), and portably (whatever the build target allows, with separate multiply and add so
//! that no libm `fma` call appears). [`Simd::detect`] picks the best one at run time; rayon
//! spreads chunks of points over the threads. On Zen 4 the AVX-512 inner step is 14 FMA-pipe
//! instructions per 8 point–centre pairs, plus a square root and a permute.
//!
//! # The AVX2 kernel
//!
//! Measured on a 2-core AMD EPYC of family 25 (Zen 3, ~3 GHz by a timed chain of dependent
//! adds), which has no hardware counters: by ablation of a scratch copy of the kernel (1 thread,
//! 300 centres × 100k points) and by micro-benchmarks of instruction mixes in inline assembly.
//!
//! - The old kernel (Estrin, constants in the instruction stream) took ~59 ms; without the
//!   square root ~41, with the exponential replaced by the identity ~22, without both ~9.5. It
//!   ran equally fast with 4, 8 or 16 lanes per block and with Horner's scheme instead of
//!   Estrin's, so the dependency chain of one block was not what bound it (as had been
//!   supposed), nor the FMA pipes (~18 cycles of work in a ~45-cycle step).
//! - `vsqrtpd` issues one per ~8.5 cycles (`ymm` and `xmm` alike) and overlaps independent FMAs,
//!   but the instructions that wait for a root fill the scheduler: a root followed by a 4-deep
//!   FMA chain and 10 FMAs on its result took 13.4 cycles a round against max(8.5, 7). And
//!   256-bit loads or broadcasts issue at only ~1.5–2 per cycle; the old step re-broadcast most
//!   of its 14 constants for each register (LLVM rematerializes them rather than hold them:
//!   6 accumulators and 6 coordinate registers leave too few of the 16).
//!
//! So the AVX2 kernel (`block_sum_ring`) differs from the others in five ways:
//! 1. The distances are computed `RING` = 4 centres ahead of their exponentials, in a small
//!    ring of blocks on the stack: an exponential starts on a root finished long before, and
//!    the roots of later centres overlap it (centres padded to a multiple of 4 with
//!    zero-coefficient copies). About −25% alone; 4 measured ~6% faster than 2, 8 no better
//!    than 2, 1 slower.
//! 2. Base 2: the coordinates are scaled by log2(e)/σ, so the root is u = r·log2 e directly and
//!    exp(−r) = 2^(−u) is reduced on the add pipes instead of by two FMAs: m = round(u)
//!    (`vroundpd`), f = u − m (exact), and t = m + 1.5·2^52 for the exponent's bits. This
//!    gives the same m and f as the shifter alone (t = u + 1.5·2^52, f = u − (t − 1.5·2^52)),
//!    but the polynomial waits for two operations instead of three: ~3% faster.
//! 3. The polynomial in f is evaluated by Horner's scheme with its coefficients read as
//!    full-width rows from memory (`Exp2Rows`, data in `Prepared` rather than constants),
//!    which LLVM folds into the FMAs as memory operands instead of re-broadcasting them.
//!    Estrin's scheme measured slower here (more live values; 42 against 35 ms in the scratch
//!    copy), as did rows of 4 shared by the two halves of a block.
//! 4. Degree 8, a minimax fit with relative error 7.7e-13 (degree 9 gave 1.8e-14): ~8% faster.
//!    Still far inside the 1e-9 parity with numpy that the Python tests require, and every term
//!    stays within 1e-12 of its magnitude; but the error has a sign pattern that sums over the
//!    centres: the benchmark's parity line (max |diff| / max |f|) went from 3.8e-13 to 2.0e-11.
//! 5. Its stack frame is aligned to 64 bytes (an aligned local, the ring, and an `anchor` in
//!    `x86`'s entry point). LLVM keeps the coefficient rows and other invariants in spill
//!    slots and folds them into the FMAs as memory operands. In a frame aligned only to 16
//!    bytes, a quarter of those 32-byte loads straddle two cache lines, and straddling loads
//!    issue at about half the rate here: 8 FMAs and 8 adds with memory operands took 8 cycles
//!    with aligned operands, 13 with straddling ones. With the aligned frame: ~4% faster.
//!
//! Two details of the source matter to LLVM's output (k = 3): a centre's weights are copied into
//! an array before the lane loops (48 → 45 ms), and the output rows are written component by
//! component. Written point by point (the output's order), the copy instead made it 78 ms: LLVM
//! vectorized the accumulation across components, with shuffles in the hot loop.
//!
//! Measured and rejected: two phases per block, first every centre's kernel values into a
//! buffer (no accumulators live, so no ring needed), then the weighted sums: 106 against 40 ms
//! (1 thread); half of each block's roots from `rsqrtps` and two Newton steps in `f64`, the
//! other half by `vsqrtpd` (to share the work between the divider and the FMA pipes): 53
//! against 39 ms; a square root in `f32` (`vsqrtps`, `vdivps` for the reciprocal, one
//! Newton step in `f64`), slower for its conversions (75 against 46 ms, in the ring); earlier,
//! a `rsqrtps` estimate with two Newton steps in `f64` (1 thread ~65 → ~95 ms). Not attempted:
//! a table for 2^(−j/N) in registers, as AVX-512 has; in the micro-benchmarks `vpermps` took the
//! issue slots of 1.5–2 FMAs next to FMAs, `vpermilpd` and `vblendvpd` about half of one,
//! and a 4-entry table (two `vpermilpd`, a blend, two shifts and a multiply) saves only a degree
//! or two of the polynomial.
//!
//! For 300 centres × 100k points, k = 3, on the shared machine (load 3–4 on its 2 cores from
//! other work): timing `eval_with` from Rust, 5 alternating processes of 25 runs each, the median
//! of the processes' minima (and the best run): 1 thread 66 → 41 ms (60 → 39), 2 threads
//! 34 → 27 ms (32 → 23). `benches/bench_rbf.py` at a quieter moment (load ~2) gave 23.2 ms
//! against scipy's 406 ms, 17.5× (before: 35–46 ms, 11–13×); under load 3–4 its medians are
//! dominated by the contention (10 alternating pairs: before 39–74 ms, after 31–61 ms, faster
//! in 8) and its ratio to scipy ranged 17–21×. So ≥ 20× holds only while scipy takes ≥ ~460 ms.
//!
//! **Where the time goes now** (December 2026; 1 thread, the minimum of 15 calls, processes
//! alternating between builds): ~34 ms for 300 centres × 100k points, ~28 cycles per step of
//! 8 pairs at 3.2 GHz (by a chain of dependent adds), against ~36 ms before items 2 and 5.
//! Without the square roots the step is only ~6% faster, and with the exponential replaced by
//! the identity ~23 ms: the divider (~17 cycles for the two roots) no longer binds, the
//! exponential's share does. It is not the Horner chain's length either: a degree-4 polynomial
//! (16 cycles shorter) saved 9%, an Estrin-like split of the degree-8 one nothing. Each
//! resource alone would allow 14–17 cycles (loads: ~32 a step at 2 per cycle, 16; FMA pipes:
//! 28 operations, 14; the divider: 17), and an inline-assembly model of the step reproduced
//! the ~26–30 cycles without showing which limit binds; `llvm-mca`'s Zen 3 model mispredicts it
//! (it assumes one 256-bit FMA per cycle, this CPU does two). The machine is a KVM guest whose
//! cores' other hardware threads may run other work on the same FP units: the same binary's
//! times vary up to 2× over minutes, and part of that gap may not be this kernel's.
//!
//! Also measured and rejected in this round: the accumulators kept out of memory (no bounds
//! checks in the loop), no change;
//! the clamp skipped when the bounding boxes prove it idle, ~1%; two phases per block again
//! (now 35 against 34 ms); 16 lanes per block, 7% slower; `RING` = 2 or 8, 11% and 3% slower;
//! building for `znver3`, no faster. Not built, for the measured cost of a gather: a 64-entry
//! table of 2^(−j/64) in memory would shorten the polynomial from degree 8 to 4 (3.9e-14), but
//! a `vgatherqpd` of 4 doubles takes ~5.4 cycles here, two a step 11, and FMAs overlap them
//! poorly (2 gathers and 8 FMAs: 15 cycles).
//!
//! **A last round** (1 thread, ~33.5 ms before). I ran the compiled step (69 instructions, k = 3)
//! in an inline-assembly loop: 25.6 cycles. Taking out one kind of instruction at a time saved
//! 0.1–0.4 cycles per instruction removed: the 6 accumulator stores LLVM leaves in the loop
//! 0.4 in all, the broadcasts 1.8, the square roots 2.5. Nothing alone binds. Tried in the
//! source and rejected:
//! - the Horner chain split across two centres (half of it one centre later): 37 ms;
//! - the kernel values kept one round in a second ring, so that no accumulator waits for an
//!   exponential: 39 ms. In the model it saved 2%, but LLVM spilled;
//! - coherent blocks: points sorted along a Morton curve (90% of blocks then lie within 1/2 of
//!   their first point in scaled units), 2^(−u) = 2^(−u₀)·2^(−(u − u₀)) with u₀ the first
//!   lane's distance. That drops the range reduction and the scaling (12 instructions a step),
//!   but u₀'s exponential for every centre and block costs an eighth of a full evaluation, so
//!   ~8% at best; the prototype measured 48 ms.
//!
//! Micro-benchmarks on this CPU: 2 FMAs, 1 store (`ymm` or `xmm`) and ~3.4 vector instructions
//! per cycle; `vsqrtpd` one per 8.5 cycles, overlapping independent FMAs (1 root and 28 FMAs:
//! 15.2 cycles); `vpsllq`/`vpsubq` compete with the FMAs (8 FMAs and 4 of each: 5.4 cycles).

use rayon::prelude::*;

use crate::error::{CoreError, Result, check_finite_f64};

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
// minimax polynomial (Remez exchange on the relative error, mpmath), relative error 7.7e-13;
// clamped at u = 1020.
//
// Everything is arithmetic, selects and bit casts on `[f64; LANES]`, so the lane loops vectorize.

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
const U_MAX: f64 = 1020.0;

/// The base-2 flavour's constants as full-width rows (every lane the same value), read from
/// memory by the kernel: see the module docs (AVX2) for why they are data, not constants.
struct Exp2Rows {
    /// Row k holds the coefficient of f^k.
    coeffs: [[f64; LANES]; EXP2_DEGREE + 1],
    max: [f64; LANES],
    shifter: [f64; LANES],
}

impl Exp2Rows {
    fn new() -> Self {
        Exp2Rows {
            coeffs: EXP2_COEFFS.map(|c| [c; LANES]),
            max: [U_MAX; LANES],
            shifter: [SHIFTER; LANES],
        }
    }
}

/// 2^(−u) on a block of lanes, u ≥ 0: the base-2 flavour (see the notes on the exponential).
#[inline(always)]
fn exp2_neg_block<const FUSED: bool>(u: &[f64; LANES], c: &Exp2Rows) -> [f64; LANES] {
    let mut e = [0.0; LANES];
    for l in 0..LANES {
        // A comparison, not f64::min, so that it stays a plain select; inputs are finite.
        let u = if u[l] > c.max[l] { c.max[l] } else { u[l] };
        // t = 1.5·2^52 + m with m = round(u); f = u − m is exact (m = 0, or u and m within a
        // factor of two of each other), in [−1/2, 1/2].
        let m = u.round_ties_even();
        let t = m + c.shifter[l];
        let f = u - m;
        let mut p = c.coeffs[EXP2_DEGREE][l];
        for k in (0..EXP2_DEGREE).rev() {
            p = madd::<FUSED>(p, f, c.coeffs[k][l]);
        }
        // As in `exp_neg_lane`: p ∈ [0.7, 1.5] divided by 2^m exactly, normal for m ≤ 1020.
        e[l] = f64::from_bits(p.to_bits().wrapping_sub(t.to_bits() << 52));
    }
    e
}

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
            let rows = Exp2Rows::new();
            #[allow(unsafe_code)]
            unsafe {
                x86::exp_avx2(values, &rows)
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

#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
#[inline(always)]
fn exp2_slice<const FUSED: bool>(values: &mut [f64], rows: &Exp2Rows) {
    for chunk in values.chunks_mut(LANES) {
        let mut block = [0.0; LANES];
        block[..chunk.len()].copy_from_slice(chunk);
        let e = exp2_neg_block::<FUSED>(&block, rows);
        chunk.copy_from_slice(&e[..chunk.len()]);
    }
}

// ---------------------------------------------------------------------------------------------
// The interpolant.

/// Centres and coefficients rearranged for the kernel: scaled, structure of arrays, coefficient
/// columns packed in groups of at most [`MAX_GROUP`].
struct Prepared<'a> {
    /// Centre coordinates times `scale`; the base-2 kernel's are padded to a multiple of
    /// [`RING`] with copies of the last centre (whose coefficients are zero).
    cx: Vec<f64>,
    cy: Vec<f64>,
    cz: Vec<f64>,
    /// For each group: first column, width, and the `(n, width)` coefficients, row-major (`n`
    /// counting the padding).
    groups: Vec<(usize, usize, Vec<f64>)>,
    affine: &'a [f64],
    k: usize,
    /// 1/σ, or log2(e)/σ for a base-2 kernel ([`Simd::exp_base_two`]).
    scale: f64,
    /// The base-2 flavour's constants (read by the AVX2 kernel only).
    exp2: Exp2Rows,
}

impl<'a> Prepared<'a> {
    fn new(centers: &[f64], coeffs: &[f64], affine: &'a [f64], k: usize, sigma: f64, base_two: bool) -> Self {
        let scale = if base_two {
            std::f64::consts::LOG2_E / sigma
        } else {
            1.0 / sigma
        };
        let n = centers.len() / 3;
        let padded = if base_two { n.next_multiple_of(RING) } else { n };
        let coord = |axis: usize| {
            let mut c: Vec<f64> = centers.chunks_exact(3).map(|c| c[axis] * scale).collect();
            c.resize(padded, c[n - 1]);
            c
        };
        let groups = (0..k)
            .step_by(MAX_GROUP)
            .map(|j0| {
                let width = MAX_GROUP.min(k - j0);
                let mut packed = Vec::with_capacity(padded * width);
                for row in coeffs.chunks_exact(k) {
                    packed.extend_from_slice(&row[j0..j0 + width]);
                }
                packed.resize(padded * width, 0.0);
                (j0, width, packed)
            })
            .collect();
        Prepared {
            cx: coord(0),
            cy: coord(1),
            cz: coord(2),
            groups,
            affine,
            k,
            scale,
            exp2: Exp2Rows::new(),
        }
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

/// A value aligned to a cache line.
#[repr(C, align(64))]
struct Aligned<T>(T);

/// How many centres ahead the base-2 kernel computes its square roots (see the module docs).
const RING: usize = 4;

/// ‖p' − c'‖ for one block of points and one centre `c'`.
#[inline(always)]
fn distances<const FUSED: bool>(
    c: [f64; 3],
    px: &[f64; LANES],
    py: &[f64; LANES],
    pz: &[f64; LANES],
) -> [f64; LANES] {
    let mut r = [0.0; LANES];
    for l in 0..LANES {
        let dx = c[0] - px[l];
        let dy = c[1] - py[l];
        let dz = c[2] - pz[l];
        r[l] = madd::<FUSED>(dx, dx, madd::<FUSED>(dy, dy, dz * dz)).sqrt();
    }
    r
}

/// [`block_sum`] for the base-2 kernel: Σ_i w_i · 2^(−‖p' − c'_i‖) with coordinates scaled by
/// log2(e)/σ, the distances (square roots) computed [`RING`] centres ahead of their
/// exponentials. The number of centres is a multiple of `RING` (padded by [`Prepared`]).
#[inline(always)]
fn block_sum_ring<const FUSED: bool, const K: usize>(
    prep: &Prepared<'_>,
    weights: &[f64],
    px: &[f64; LANES],
    py: &[f64; LANES],
    pz: &[f64; LANES],
    acc: &mut [[f64; LANES]; K],
) {
    let (cx, _) = prep.cx.as_chunks::<RING>();
    let (cy, _) = prep.cy.as_chunks::<RING>();
    let (cz, _) = prep.cz.as_chunks::<RING>();
    let rounds = cx.iter().zip(cy).zip(cz);
    // Each round's successor; the last round's is itself (its distances recomputed, unused,
    // rather than a branch per centre).
    let ahead = rounds.clone().skip(1).chain(rounds.clone().next_back());
    // Aligned: its blocks are read as whole 32-byte halves (see the module docs, item 5).
    let mut ring = Aligned([[0.0; LANES]; RING]);
    let ring = &mut ring.0;
    if let Some(((x, y), z)) = rounds.clone().next() {
        for (j, r) in ring.iter_mut().enumerate() {
            *r = distances::<FUSED>([x[j], y[j], z[j]], px, py, pz);
        }
    }
    for (((x, y), z), w) in ahead.zip(weights.chunks_exact(K * RING)) {
        for (j, r) in ring.iter_mut().enumerate() {
            let u = *r;
            *r = distances::<FUSED>([x[j], y[j], z[j]], px, py, pz);
            let e = exp2_neg_block::<FUSED>(&u, &prep.exp2);
            let wj: [f64; K] = std::array::from_fn(|c| w[K * j + c]);
            for (acc, &w) in acc.iter_mut().zip(&wj) {
                for (a, &e) in acc.iter_mut().zip(&e) {
                    *a = madd::<FUSED>(w, e, *a);
                }
            }
        }
    }
}

/// One group of `K` components for one block, written into the block's output rows.
#[inline(always)]
fn block_group<const FUSED: bool, const TABLE: bool, const BASE2: bool, const K: usize>(
    prep: &Prepared<'_>,
    j0: usize,
    weights: &[f64],
    raw: &[f64],
    scaled: [&[f64; LANES]; 3],
    out: &mut [f64],
) {
    let mut acc = [[0.0; LANES]; K];
    let [px, py, pz] = scaled;
    if BASE2 {
        block_sum_ring::<FUSED, K>(prep, weights, px, py, pz, &mut acc);
    } else {
        block_sum::<FUSED, TABLE, K>(prep, weights, px, py, pz, &mut acc);
    }
    let (k, a) = (prep.k, prep.affine);
    // Component-major, in the order `acc` is laid out. Written point-major (the output's order),
    // the AVX2 kernel measured 1.7× slower: LLVM then rearranges the hot loop's accumulators
    // (see the module docs).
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
/// table flavour of the exponential when `TABLE`, the base-2 kernel when `BASE2` (`prep` built
/// for it), else the polynomial flavour.
#[inline(always)]
fn eval_chunk<const FUSED: bool, const TABLE: bool, const BASE2: bool>(
    prep: &Prepared<'_>,
    points: &[f64],
    out: &mut [f64],
) {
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
                1 => block_group::<FUSED, TABLE, BASE2, 1>(prep, *j0, weights, raw, scaled, o),
                2 => block_group::<FUSED, TABLE, BASE2, 2>(prep, *j0, weights, raw, scaled, o),
                3 => block_group::<FUSED, TABLE, BASE2, 3>(prep, *j0, weights, raw, scaled, o),
                _ => block_group::<FUSED, TABLE, BASE2, MAX_GROUP>(prep, *j0, weights, raw, scaled, o),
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
        EXP_TABLE, EXP_TABLE_COEFFS, EXP_TABLE_DEGREE, Exp2Rows, LANES, Prepared, eval_chunk, exp_slice,
        exp2_slice, horner, reduce,
    };

    const AVX512: () = assert!(LANES == 8, "the AVX-512 table lookup permutes 8 lanes");

    #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
    pub(super) fn chunk_avx512(prep: &Prepared<'_>, points: &[f64], out: &mut [f64]) {
        eval_chunk::<true, true, false>(prep, points, out);
    }

    #[target_feature(enable = "avx2,fma")]
    pub(super) fn chunk_avx2(prep: &Prepared<'_>, points: &[f64], out: &mut [f64]) {
        // A cache-line-aligned local that must live in memory makes LLVM align this frame, so
        // that the 32-byte spill slots the kernel reads every step never straddle two cache
        // lines (item 5 of the module docs).
        let anchor = super::Aligned([0.0f64; super::LANES]);
        std::hint::black_box(&anchor);
        eval_chunk::<true, false, true>(prep, points, out);
    }

    #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
    pub(super) fn exp_avx512(values: &mut [f64]) {
        exp_slice::<true, true>(values);
    }

    #[target_feature(enable = "avx2,fma")]
    pub(super) fn exp_avx2(values: &mut [f64], rows: &Exp2Rows) {
        exp2_slice::<true>(values, rows);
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
                x86::chunk_avx2(prep, points, out)
            }
        }
        _ => eval_chunk::<false, false, false>(prep, points, out),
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
    let prep = Prepared::new(centers, coeffs, affine, k, sigma, simd.exp_base_two());
    let mut out = vec![0.0; n_points * k];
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
        assert_eq!(
            exp2_neg_block::<false>(&[0.0; LANES], &Exp2Rows::new())[0],
            EXP2_COEFFS[0]
        );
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
