//! The AVX2 + FMA kernel: an inline-assembly loop vectorized over centres.
//!
//! For one point p' (coordinates scaled by log2(e)/σ, so that the kernel value is 2^(−u) with
//! u = ‖p' − c'_i‖), a register holds 4 centres. One step of the loop, for a block of 4 centres:
//!
//! 1. u from the ring (computed [`RING`] blocks earlier), clamped at [`U_MAX`](super::U_MAX);
//! 2. the distances of the block `RING` ahead, with its square root, into the ring;
//! 3. 2^(−u) = 2^(−m) · 2^(−f), m = round(u), f = u − m ∈ [−1/2, 1/2], the degree-8 minimax
//!    polynomial [`EXP2_COEFFS`] evaluated by Estrin's scheme in two halves,
//!    (c0 + c1 f + c2 f² + c3 f³) + f⁴ (c4 + … + c8 f⁴), and 2^(−m) applied by subtracting m
//!    from the exponent field;
//! 4. the weighted sums: one FMA per component, the block's weights read as memory operands.
//!
//! The loop runs over a chunk of points: each point's last round computes the next point's
//! first distances, so the ring never drains. The 4 lanes of each sum are added once per
//! point, after the loop. The centres and weights are laid out as
//! [`Records`]: per block the x, y, z and weight rows, 32-byte aligned, so that every operand of
//! the loop is a plain 32-byte load folded into its instruction: no broadcasts, no shuffles.
//! Registers: ymm13–15 hold the point, ymm6/ymm7 the coefficients of f⁸ and f⁷, ymm8 the
//! clamp; the sums take 1–4 more; ymm0–5 are scratch.
//!
//! # Why assembly, and why over centres
//!
//! Measured on the 2-core AMD EPYC (Zen 3) this was developed on, 1 thread, 300 centres ×
//! 100k points, k = 3 (`eval_with` timed from Rust, minima of 15 calls, processes alternating):
//! 33.0 ms for the previous kernel, 29.0 ms for this one; with 2 threads 16.6 → 14.6 ms. (A
//! first version, one assembly call per point with its ring filled each time, took 29.4 and
//! 14.8 ms.)
//!
//! The previous kernel was generic Rust vectorized by LLVM over blocks of 8 points, with the
//! square roots computed 4 centres ahead in a ring. Its step for 8 pairs compiled to 69
//! instructions, 25.6 cycles when run alone in an assembly loop. Every point coordinate,
//! coefficient and weight had to be broadcast or kept in a spill slot, and LLVM stored the six
//! accumulators to memory on every step. Over centres, the same arithmetic needs 52
//! instructions per 8 pairs: the centres and weights are already vectors in memory, and the
//! point is held in three registers. That step ran at 23.3 cycles in the same loop. Estrin's
//! split, which shortens the exponential's dependency chain from 8 FMAs to 5, brought it to
//! 22.0. Written with intrinsics, the centre-major loop compiled worse than the old kernel
//! (40–48 ms): LLVM rematerialized the coefficient broadcasts from the constant pool or spilled
//! them. Hence the assembly.
//!
//! What bounds it: per 8 pairs, 2 `vsqrtpd` at ~8.5 cycles each on the divider (17 cycles)
//! and 32 operations on the 2 FMA pipes (16 cycles), against ~22 measured for the step alone
//! and ~24 in the kernel (29.0 ms at 3.2 GHz). Tried and rejected here:
//! - two points per step sharing the centre loads: 26.3 cycles per 8 pairs in the model (more
//!   instructions, as the point's coordinates no longer fit in registers);
//! - no clamp (legitimate when the bounding boxes rule out u > 1020): 0.5%;
//! - one pointer increment per step instead of two: within noise.
//!
//! Micro-benchmarks on this CPU: 2 FMAs, 1 store and ~3.4 vector instructions per cycle;
//! `vsqrtpd` one per 8.5 cycles, overlapping independent FMAs (1 root and 28 FMAs: 15.2
//! cycles); `vpsllq`/`vpsubq` compete with the FMAs (8 FMAs and 4 of each: 5.4 cycles). Earlier
//! measurements of the generic kernels (base 2 rather than e, a degree-8 rather than 9
//! polynomial, a ring of 4 rather than 2 or 8, two phases, gathers, `rsqrtps` or `vsqrtps`
//! with Newton steps) are summarized in the parent module's docs.

use std::arch::x86_64::{
    __m256d, _mm256_fmadd_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_set1_pd, _mm256_setzero_pd,
    _mm256_sqrt_pd, _mm256_sub_pd,
};

use super::{EXP2_COEFFS, EXP2_DEGREE, MAX_GROUP, Prepared, SHIFTER, U_MAX};
use crate::error::Result;

/// Blocks of 4 centres between a block's square roots and its exponentials (the ring's size,
/// and the loop's unrolling).
const RING: usize = 4;

/// The centres and one group of at most [`MAX_GROUP`] coefficient columns: per block of 4
/// centres a record of `3 + width` rows of 4 lanes (x, y, z scaled, then one weight row per
/// component). Centres are padded with zero-weight copies of the last one to a whole number of
/// rounds of [`RING`] blocks.
pub(super) struct Records {
    /// The first component of the group.
    j0: usize,
    /// Components in the group, 1 to [`MAX_GROUP`].
    width: usize,
    /// Blocks of 4 centres, a multiple of [`RING`].
    blocks: usize,
    data: Vec<f64>,
    /// Index in `data` of the first record, 32-byte aligned.
    start: usize,
}

impl Records {
    /// The records for components `j0 .. j0 + width` of the `(n, k)` coefficients, centres
    /// scaled by `scale`.
    fn new(centers: &[f64], coeffs: &[f64], k: usize, j0: usize, width: usize, scale: f64) -> Result<Self> {
        let n = centers.len() / 3;
        let blocks = n.div_ceil(4).next_multiple_of(RING);
        let stride = 4 * (3 + width);
        let what = "the kernel's records of the centres and coefficients";
        let len = crate::mem::elements("coeffs", what, &[blocks, stride], 8)?;
        let mut data = crate::mem::zeroed("coeffs", what, len + 3)?;
        // A Vec<f64> is 8-byte aligned: skip up to 3 values to reach a 32-byte boundary.
        let start = (data.as_ptr() as usize).wrapping_neg() % 32 / 8;
        for (b, rec) in data[start..].chunks_exact_mut(stride).take(blocks).enumerate() {
            for l in 0..4 {
                let i = 4 * b + l;
                let c = i.min(n - 1);
                for axis in 0..3 {
                    rec[4 * axis + l] = centers[3 * c + axis] * scale;
                }
                for j in 0..width {
                    rec[4 * (3 + j) + l] = if i < n { coeffs[i * k + j0 + j] } else { 0.0 };
                }
            }
        }
        Ok(Records {
            j0,
            width,
            blocks,
            data,
            start,
        })
    }

    /// The groups of at most [`MAX_GROUP`] components covering all `k`.
    pub(super) fn groups(centers: &[f64], coeffs: &[f64], k: usize, scale: f64) -> Result<Vec<Records>> {
        let mut groups =
            crate::mem::with_capacity("coeffs", "the coefficient groups", k.div_ceil(MAX_GROUP))?;
        for j0 in (0..k).step_by(MAX_GROUP) {
            groups.push(Records::new(
                centers,
                coeffs,
                k,
                j0,
                MAX_GROUP.min(k - j0),
                scale,
            )?);
        }
        Ok(groups)
    }

    /// Values per record.
    fn stride(&self) -> usize {
        4 * (3 + self.width)
    }

    /// The records, from the aligned start.
    fn records(&self) -> &[f64] {
        &self.data[self.start..]
    }
}

/// The exponential's constants as rows of 4 lanes, 32-byte aligned: the coefficients of f^0 …
/// f^8 at byte offsets 0, 32, …, 256, then the clamp (288) and the shifter 1.5·2^52 (320).
#[repr(C, align(64))]
struct Rows([[f64; 4]; EXP2_DEGREE + 3]);

static ROWS: Rows = {
    let mut rows = [[0.0; 4]; EXP2_DEGREE + 3];
    let mut i = 0;
    while i <= EXP2_DEGREE {
        rows[i] = [EXP2_COEFFS[i]; 4];
        i += 1;
    }
    rows[EXP2_DEGREE + 1] = [U_MAX; 4];
    rows[EXP2_DEGREE + 2] = [SHIFTER; 4];
    Rows(rows)
};

/// A value aligned to a cache line.
#[repr(C, align(64))]
struct Aligned<T>(T);

/// The constants the loop keeps in registers: ymm6 = c8, ymm7 = c7, ymm8 = the clamp.
macro_rules! load_constants {
    () => {
        concat!(
            "vmovapd ymm6, ymmword ptr [{rows} + 256]\n",
            "vmovapd ymm7, ymmword ptr [{rows} + 224]\n",
            "vmovapd ymm8, ymmword ptr [{rows} + 288]\n",
        )
    };
}

/// 2^(−u) for u in ymm0 (already clamped) into ymm3; uses ymm1, ymm2, ymm4, ymm5.
macro_rules! exp2 {
    () => {
        concat!(
            // m = round(u) (nearest, ties to even), f = u − m exactly, t = m + 1.5·2^52.
            "vroundpd ymm1, ymm0, 8\n",
            "vsubpd ymm2, ymm0, ymm1\n",
            "vaddpd ymm1, ymm1, ymmword ptr [{rows} + 320]\n",
            // f², and the two halves: ymm3 = c4 + … + c8 f⁴, ymm5 = c0 + … + c3 f³.
            "vmulpd ymm4, ymm2, ymm2\n",
            "vmovapd ymm3, ymm6\n",
            "vfmadd213pd ymm3, ymm2, ymm7\n",
            "vmovapd ymm5, ymmword ptr [{rows} + 96]\n",
            "vfmadd213pd ymm5, ymm2, ymmword ptr [{rows} + 64]\n",
            "vfmadd213pd ymm3, ymm2, ymmword ptr [{rows} + 192]\n",
            "vfmadd213pd ymm5, ymm2, ymmword ptr [{rows} + 32]\n",
            "vfmadd213pd ymm3, ymm2, ymmword ptr [{rows} + 160]\n",
            "vfmadd213pd ymm5, ymm2, ymmword ptr [{rows}]\n",
            "vmulpd ymm4, ymm4, ymm4\n",
            "vfmadd213pd ymm3, ymm2, ymmword ptr [{rows} + 128]\n",
            "vfmadd213pd ymm3, ymm4, ymm5\n",
            // The polynomial, in [0.7, 1.5], divided by 2^m exactly: m subtracted from its
            // exponent field (t's low bits hold m; shifted, the rest falls out).
            "vpsllq ymm1, ymm1, 52\n",
            "vpsubq ymm3, ymm3, ymm1\n",
        )
    };
}

/// One step: the block whose distances are in ring slot `$j`, with the distances of the block
/// `RING` ahead (at byte offset `{ahead}` from the current record) written into that slot;
/// `$acc` accumulates the kernel values (ymm3) into the sums.
macro_rules! step {
    ($j:literal, $acc:expr) => {
        concat!(
            "vminpd ymm0, ymm8, ymmword ptr [{ring} + ",
            $j,
            "*32]\n",
            "vsubpd ymm4, ymm13, ymmword ptr [{cur} + {ahead}]\n",
            "vmulpd ymm5, ymm4, ymm4\n",
            "vsubpd ymm4, ymm14, ymmword ptr [{cur} + {ahead} + 32]\n",
            "vfmadd231pd ymm5, ymm4, ymm4\n",
            "vsubpd ymm4, ymm15, ymmword ptr [{cur} + {ahead} + 64]\n",
            "vfmadd231pd ymm5, ymm4, ymm4\n",
            root_exp_sum!($j, $acc),
        )
    };
}

/// A step of a point's last round: the distances written into ring slot `$j` are those of the
/// next point (at `{pts} + 24`) to block `$j` (at byte offset `$rec` of the first record).
macro_rules! last_step {
    ($j:literal, $rec:literal, $acc:expr) => {
        concat!(
            "vminpd ymm0, ymm8, ymmword ptr [{ring} + ",
            $j,
            "*32]\n",
            "vbroadcastsd ymm4, qword ptr [{pts} + 24]\n",
            "vsubpd ymm4, ymm4, ymmword ptr [{base} + ",
            $rec,
            "]\n",
            "vmulpd ymm5, ymm4, ymm4\n",
            "vbroadcastsd ymm4, qword ptr [{pts} + 32]\n",
            "vsubpd ymm4, ymm4, ymmword ptr [{base} + ",
            $rec,
            " + 32]\n",
            "vfmadd231pd ymm5, ymm4, ymm4\n",
            "vbroadcastsd ymm4, qword ptr [{pts} + 40]\n",
            "vsubpd ymm4, ymm4, ymmword ptr [{base} + ",
            $rec,
            " + 64]\n",
            "vfmadd231pd ymm5, ymm4, ymm4\n",
            root_exp_sum!($j, $acc),
        )
    };
}

/// The end of a step: the square root of the squared distances in ymm5 into ring slot `$j`,
/// the exponential of u (ymm0), the accumulation `$acc`, and on to the next record.
macro_rules! root_exp_sum {
    ($j:literal, $acc:expr) => {
        concat!(
            "vsqrtpd ymm5, ymm5\n",
            "vmovapd ymmword ptr [{ring} + ",
            $j,
            "*32], ymm5\n",
            exp2!(),
            $acc,
            "add {cur}, {stride}\n",
        )
    };
}

/// Defines `$name(records, points, ring, partial)`: for each scaled point of `points` (3 values
/// each, one more point after the last, read ahead), the sums Σ_i w_ij · 2^(−‖p' − c'_i‖) of the
/// `$k` components as 4 partial sums each (one per lane), into `partial` (`4·$k` per point).
/// `ring` holds the first point's distances to the first `RING` blocks; the last round of each
/// point computes the next one's. `$acc` are the accumulating FMAs, `$zero` and `$store` clear
/// and store the sums, all naming them `$a`; `$r1`–`$r3` are the byte offsets of records 1–3.
macro_rules! sums {
    ($name:ident, $k:literal, [$($a:ident),*], $acc:expr, $zero:expr, $store:expr,
     $r1:literal, $r2:literal, $r3:literal) => {
        #[target_feature(enable = "avx2,fma")]
        fn $name(rec: &Records, points: &[f64], ring: &mut Aligned<[__m256d; RING]>, partial: &mut [f64]) {
            let data = rec.records();
            let stride = rec.stride();
            let n_points = points.len() / 3 - 1;
            let valid = rec.width == $k
                && rec.blocks >= RING
                && rec.blocks.is_multiple_of(RING)
                && data.len() >= rec.blocks * stride
                && stride * 8 == (3 + $k) * 32
                && n_points >= 1
                && partial.len() >= n_points * 4 * $k;
            // `Records::new` and `eval_chunk` guarantee all of this; the assembly relies on it.
            assert!(valid, "malformed RBF records or points");
            // SAFETY: for each of the `n_points` points the loop reads its 3 coordinates and
            // the next point's (`points` has `n_points + 1`), the `rec.blocks` records of
            // `stride` values at `data` (`rounds` + 1 rounds of `RING` records: each step reads
            // its own record and, but in the last round, the one `RING` ahead; the last round
            // reads the first `RING` records), and the rows of `ROWS`; it reads and writes the
            // `RING` slots of `ring` and writes `4·$k` values of `partial` (checked above). The
            // operands of `vmovapd` are 32-byte aligned (`Aligned`, `Rows`); the others need no
            // alignment. It writes no other memory and no registers but those declared, and
            // does not touch the stack.
            #[allow(unsafe_code)]
            unsafe {
                std::arch::asm!(
                    load_constants!(),
                    "4:",
                    "vbroadcastsd ymm13, qword ptr [{pts}]",
                    "vbroadcastsd ymm14, qword ptr [{pts} + 8]",
                    "vbroadcastsd ymm15, qword ptr [{pts} + 16]",
                    $zero,
                    "mov {cur}, {base}",
                    "mov {rounds}, {full_rounds}",
                    "test {rounds}, {rounds}",
                    "jz 3f",
                    "2:",
                    step!(0, $acc),
                    step!(1, $acc),
                    step!(2, $acc),
                    step!(3, $acc),
                    "dec {rounds}",
                    "jnz 2b",
                    "3:",
                    last_step!(0, "0", $acc),
                    last_step!(1, $r1, $acc),
                    last_step!(2, $r2, $acc),
                    last_step!(3, $r3, $acc),
                    $store,
                    "add {pts}, 24",
                    concat!("add {out}, ", $k, "*32"),
                    "dec {n}",
                    "jnz 4b",
                    rows = in(reg) &ROWS,
                    ring = in(reg) ring.0.as_mut_ptr(),
                    base = in(reg) data.as_ptr(),
                    cur = out(reg) _,
                    ahead = const RING * (3 + $k) * 32,
                    stride = in(reg) stride * 8,
                    full_rounds = in(reg) rec.blocks / RING - 1,
                    rounds = out(reg) _,
                    pts = inout(reg) points.as_ptr() => _,
                    out = inout(reg) partial.as_mut_ptr() => _,
                    n = inout(reg) n_points => _,
                    $($a = out(ymm_reg) _,)*
                    out("ymm0") _, out("ymm1") _, out("ymm2") _, out("ymm3") _, out("ymm4") _,
                    out("ymm5") _, out("ymm6") _, out("ymm7") _, out("ymm8") _,
                    out("ymm13") _, out("ymm14") _, out("ymm15") _,
                    options(nostack),
                );
            }
        }
    };
}

sums!(
    sums_1,
    1,
    [a0],
    "vfmadd231pd {a0}, ymm3, ymmword ptr [{cur} + 96]\n",
    "vxorpd {a0}, {a0}, {a0}\n",
    "vmovupd ymmword ptr [{out}], {a0}\n",
    "128",
    "256",
    "384"
);
sums!(
    sums_2,
    2,
    [a0, a1],
    concat!(
        "vfmadd231pd {a0}, ymm3, ymmword ptr [{cur} + 96]\n",
        "vfmadd231pd {a1}, ymm3, ymmword ptr [{cur} + 128]\n",
    ),
    "vxorpd {a0}, {a0}, {a0}\nvxorpd {a1}, {a1}, {a1}\n",
    "vmovupd ymmword ptr [{out}], {a0}\nvmovupd ymmword ptr [{out} + 32], {a1}\n",
    "160",
    "320",
    "480"
);
sums!(
    sums_3,
    3,
    [a0, a1, a2],
    concat!(
        "vfmadd231pd {a0}, ymm3, ymmword ptr [{cur} + 96]\n",
        "vfmadd231pd {a1}, ymm3, ymmword ptr [{cur} + 128]\n",
        "vfmadd231pd {a2}, ymm3, ymmword ptr [{cur} + 160]\n",
    ),
    "vxorpd {a0}, {a0}, {a0}\nvxorpd {a1}, {a1}, {a1}\nvxorpd {a2}, {a2}, {a2}\n",
    concat!(
        "vmovupd ymmword ptr [{out}], {a0}\n",
        "vmovupd ymmword ptr [{out} + 32], {a1}\n",
        "vmovupd ymmword ptr [{out} + 64], {a2}\n",
    ),
    "192",
    "384",
    "576"
);
sums!(
    sums_4,
    4,
    [a0, a1, a2, a3],
    concat!(
        "vfmadd231pd {a0}, ymm3, ymmword ptr [{cur} + 96]\n",
        "vfmadd231pd {a1}, ymm3, ymmword ptr [{cur} + 128]\n",
        "vfmadd231pd {a2}, ymm3, ymmword ptr [{cur} + 160]\n",
        "vfmadd231pd {a3}, ymm3, ymmword ptr [{cur} + 192]\n",
    ),
    "vxorpd {a0}, {a0}, {a0}\nvxorpd {a1}, {a1}, {a1}\nvxorpd {a2}, {a2}, {a2}\nvxorpd {a3}, {a3}, {a3}\n",
    concat!(
        "vmovupd ymmword ptr [{out}], {a0}\n",
        "vmovupd ymmword ptr [{out} + 32], {a1}\n",
        "vmovupd ymmword ptr [{out} + 64], {a2}\n",
        "vmovupd ymmword ptr [{out} + 96], {a3}\n",
    ),
    "224",
    "448",
    "672"
);

/// u = ‖p' − c'‖ for the 4 centres of one record (the ring's first round).
#[target_feature(enable = "avx2,fma")]
#[inline]
fn distances(rec: &[f64], p: [__m256d; 3]) -> __m256d {
    let row = |i: usize| match rec[4 * i..].first_chunk::<4>() {
        // SAFETY: four f64 behind a reference; an unaligned load.
        #[allow(unsafe_code)]
        Some(r) => unsafe { _mm256_loadu_pd(r.as_ptr()) },
        None => _mm256_setzero_pd(),
    };
    let dx = _mm256_sub_pd(p[0], row(0));
    let dy = _mm256_sub_pd(p[1], row(1));
    let dz = _mm256_sub_pd(p[2], row(2));
    _mm256_sqrt_pd(_mm256_fmadd_pd(
        dx,
        dx,
        _mm256_fmadd_pd(dy, dy, _mm256_mul_pd(dz, dz)),
    ))
}

/// Evaluates a chunk of points (`points.len() / 3`) into `out` (`k` per point); `prep` was
/// built for [`super::Simd::Avx2Fma`].
#[target_feature(enable = "avx2,fma")]
pub(super) fn eval_chunk(prep: &Prepared<'_>, points: &[f64], out: &mut [f64]) {
    let (k, a, s) = (prep.k, prep.affine, prep.scale);
    let n_points = points.len() / 3;
    if n_points == 0 {
        return;
    }
    // Scaled, with the last point repeated once: the assembly reads one point ahead.
    let mut scaled: Vec<f64> = points.iter().map(|&v| v * s).collect();
    scaled.extend_from_within(3 * (n_points - 1)..);
    let first = [
        _mm256_set1_pd(scaled[0]),
        _mm256_set1_pd(scaled[1]),
        _mm256_set1_pd(scaled[2]),
    ];
    let mut partial = vec![0.0; n_points * 4 * MAX_GROUP];
    for rec in &prep.records {
        let mut ring = Aligned([_mm256_setzero_pd(); RING]);
        let stride = rec.stride();
        for (r, block) in ring.0.iter_mut().zip(rec.records().chunks_exact(stride)) {
            *r = distances(block, first);
        }
        let width = rec.width;
        match width {
            1 => sums_1(rec, &scaled, &mut ring, &mut partial),
            2 => sums_2(rec, &scaled, &mut ring, &mut partial),
            3 => sums_3(rec, &scaled, &mut ring, &mut partial),
            _ => sums_4(rec, &scaled, &mut ring, &mut partial),
        }
        for ((p, o), lanes) in points
            .chunks_exact(3)
            .zip(out.chunks_exact_mut(k))
            .zip(partial.chunks_exact(4 * width))
        {
            for (j, l) in lanes.chunks_exact(4).enumerate() {
                // The lanes' partial sums, then the affine part in the caller's (unscaled)
                // coordinates: [x, y, z, 1] · A.
                let sum = (l[0] + l[2]) + (l[1] + l[3]);
                let c = rec.j0 + j;
                let lin = p[0].mul_add(a[c], p[1].mul_add(a[k + c], p[2] * a[2 * k + c]));
                o[c] = sum + lin + a[3 * k + c];
            }
        }
    }
}

/// The kernel's exponential, x ↦ 2^(−x) clamped at [`U_MAX`], applied in place (for testing).
#[target_feature(enable = "avx2,fma")]
pub(super) fn exp_in_place(values: &mut [f64]) {
    for chunk in values.chunks_mut(4) {
        let mut block = [0.0; 4];
        block[..chunk.len()].copy_from_slice(chunk);
        // SAFETY: four f64 behind a reference; an unaligned load.
        #[allow(unsafe_code)]
        let u = unsafe { _mm256_loadu_pd(block.as_ptr()) };
        let e: __m256d;
        // SAFETY: reads only the rows of `ROWS` (32-byte aligned for `vmovapd`); writes only
        // the registers declared; does not touch the stack.
        #[allow(unsafe_code)]
        unsafe {
            std::arch::asm!(
                load_constants!(),
                "vminpd ymm0, ymm8, ymm0",
                exp2!(),
                rows = in(reg) &ROWS,
                inout("ymm0") u => _,
                out("ymm3") e,
                out("ymm1") _, out("ymm2") _, out("ymm4") _, out("ymm5") _,
                out("ymm6") _, out("ymm7") _, out("ymm8") _,
                options(nostack, readonly),
            );
        }
        let mut lanes = [0.0; 4];
        // SAFETY: four f64 behind a mutable reference; an unaligned store.
        #[allow(unsafe_code)]
        unsafe {
            std::arch::x86_64::_mm256_storeu_pd(lanes.as_mut_ptr(), e)
        };
        chunk.copy_from_slice(&lanes[..chunk.len()]);
    }
}
