//! Heat diffusion over a mesh's vertex graph: `iterations` products `x ← S · x` of a sparse
//! averaging operator `S` (CSR) with per-vertex values of a few channels. The texture's
//! Burt–Adelson spline blurs each photo's label mask this way (`facers.texture.fill.diffuse`,
//! up to 160 steps a texture).
//!
//! The sums are scipy's `csr_matvec` exactly: per row, starting from 0, the products
//! `data[k] · x[indices[k]]` added in the order the row stores them (each product rounded, no
//! fused multiply-add), so the result is the same, bit for bit, as repeating `S @ x` column by
//! column in scipy. The channels of a vertex are interleaved, so one pass over the matrix
//! serves all of them, and the rows of an iteration run in parallel (each row is written by
//! one task; the result does not depend on the number of threads).

use crate::error::{CoreError, Result};
use crate::mem;

/// A borrowed square CSR matrix, checked by [`Csr::new`].
#[derive(Debug, Clone, Copy)]
pub struct Csr<'a> {
    indptr: &'a [i32],
    indices: &'a [i32],
    data: &'a [f64],
}

impl<'a> Csr<'a> {
    /// The `n × n` matrix with `n = indptr.len() − 1`. Errors: `indptr` empty, not starting at
    /// 0, decreasing or not ending at `indices.len()`; `data` of another length than
    /// `indices`; a column index outside `0..n` ([`CoreError::Value`] naming `arg`).
    pub fn new(arg: &'static str, indptr: &'a [i32], indices: &'a [i32], data: &'a [f64]) -> Result<Self> {
        let bad = |why: String| Err(CoreError::value(arg, why));
        let Some((&first, _)) = indptr.split_first() else {
            return bad("indptr: expected n + 1 >= 1 row offsets, got none".into());
        };
        let n = indptr.len() - 1;
        if first != 0 {
            return bad(format!("indptr: must start at 0, got {first}"));
        }
        if indptr.windows(2).any(|w| w[1] < w[0]) {
            return bad("indptr: row offsets must not decrease".into());
        }
        if indptr[n] as usize != indices.len() || data.len() != indices.len() {
            return bad(format!(
                "indptr ends at {}, indices have {} entries and data {}: expected all equal",
                indptr[n],
                indices.len(),
                data.len()
            ));
        }
        if let Some(j) = indices.iter().find(|&&j| j < 0 || j as usize >= n) {
            return bad(format!("indices: column {j} outside 0..{n}"));
        }
        Ok(Csr {
            indptr,
            indices,
            data,
        })
    }

    /// The matrix's side `n`.
    pub fn n(&self) -> usize {
        self.indptr.len() - 1
    }
}

/// `values` (`n` rows of `channels` interleaved values) after `iterations` products with
/// `step`: the same floats as scipy's `step @ col`, repeated, for each channel's column.
/// Errors: `values` not `n · channels` long or `channels` 0 ([`CoreError::Shape`]).
pub fn diffuse(step: &Csr<'_>, values: &[f64], channels: usize, iterations: usize) -> Result<Vec<f64>> {
    let n = step.n();
    if channels == 0 || values.len() != n * channels {
        return Err(CoreError::shape(
            "values",
            format!("({n}, C) with C >= 1, one row per vertex of the graph"),
            &[values.len()],
        ));
    }
    let mut cur = mem::with_capacity::<f64>("values", "the diffused values", values.len())?;
    cur.extend_from_slice(values);
    if iterations == 0 {
        return Ok(cur);
    }
    let mut next = mem::zeroed::<f64>("values", "the diffused values", values.len())?;
    for _ in 0..iterations {
        match channels {
            1 => step_rows::<1>(step, &cur, &mut next),
            2 => step_rows::<2>(step, &cur, &mut next),
            3 => step_rows::<3>(step, &cur, &mut next),
            4 => step_rows::<4>(step, &cur, &mut next),
            c => step_rows_dyn(step, &cur, &mut next, c),
        }
        std::mem::swap(&mut cur, &mut next);
    }
    Ok(cur)
}

/// One product `next = S · cur` for `C` interleaved channels.
fn step_rows<const C: usize>(step: &Csr<'_>, cur: &[f64], next: &mut [f64]) {
    for (i, o) in next.chunks_exact_mut(C).enumerate() {
        let (s, e) = (step.indptr[i] as usize, step.indptr[i + 1] as usize);
        let mut sum = [0.0f64; C];
        for (&a, &j) in step.data[s..e].iter().zip(&step.indices[s..e]) {
            let x = &cur[j as usize * C..j as usize * C + C];
            for c in 0..C {
                sum[c] += a * x[c];
            }
        }
        o.copy_from_slice(&sum);
    }
}

/// [`step_rows`] for any number of channels.
fn step_rows_dyn(step: &Csr<'_>, cur: &[f64], next: &mut [f64], channels: usize) {
    for (i, o) in next.chunks_exact_mut(channels).enumerate() {
        let (s, e) = (step.indptr[i] as usize, step.indptr[i + 1] as usize);
        o.fill(0.0);
        for (&a, &j) in step.data[s..e].iter().zip(&step.indices[s..e]) {
            let x = &cur[j as usize * channels..(j as usize + 1) * channels];
            for (oc, &xc) in o.iter_mut().zip(x) {
                *oc += a * xc;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The path graph 0 - 1 - 2 - 3 as the averaging operator (I + A) / (1 + degree).
    fn path() -> (Vec<i32>, Vec<i32>, Vec<f64>) {
        let indptr = vec![0, 2, 5, 8, 10];
        let indices = vec![0, 1, 0, 1, 2, 1, 2, 3, 2, 3];
        let data = vec![
            0.5,
            0.5,
            1.0 / 3.0,
            1.0 / 3.0,
            1.0 / 3.0,
            1.0 / 3.0,
            1.0 / 3.0,
            1.0 / 3.0,
            0.5,
            0.5,
        ];
        (indptr, indices, data)
    }

    /// Column by column, in row order: the reference sums.
    fn reference(step: &Csr<'_>, values: &[f64], c: usize, iterations: usize) -> Vec<f64> {
        let n = step.n();
        let mut out = values.to_vec();
        for col in 0..c {
            let mut x: Vec<f64> = (0..n).map(|i| values[i * c + col]).collect();
            for _ in 0..iterations {
                x = (0..n)
                    .map(|i| {
                        let mut s = 0.0;
                        for k in step.indptr[i] as usize..step.indptr[i + 1] as usize {
                            s += step.data[k] * x[step.indices[k] as usize];
                        }
                        s
                    })
                    .collect();
            }
            for i in 0..n {
                out[i * c + col] = x[i];
            }
        }
        out
    }

    #[test]
    fn zero_iterations_is_the_identity_and_constants_stay() {
        let (p, i, d) = path();
        let s = Csr::new("step", &p, &i, &d).unwrap();
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(diffuse(&s, &v, 1, 0).unwrap(), v);
        let ones = diffuse(&s, &[1.0; 8], 2, 25).unwrap();
        assert!(ones.iter().all(|&x| (x - 1.0).abs() < 1e-12));
    }

    #[test]
    fn matches_the_column_by_column_sums_bit_for_bit() {
        let (p, i, d) = path();
        let s = Csr::new("step", &p, &i, &d).unwrap();
        for c in 1..=5 {
            let v: Vec<f64> = (0..4 * c)
                .map(|k| ((k * 7919) % 13) as f64 * 0.37 - 1.1)
                .collect();
            for it in [1, 3, 17] {
                let got = diffuse(&s, &v, c, it).unwrap();
                let want = reference(&s, &v, c, it);
                assert_eq!(
                    got.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                    want.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
                );
            }
        }
    }

    #[test]
    fn bad_matrices_and_values_are_errors() {
        let (p, i, d) = path();
        assert!(Csr::new("step", &[], &[], &[]).is_err());
        assert!(Csr::new("step", &[1, 2], &[0], &[1.0]).is_err());
        assert!(Csr::new("step", &p, &i, &d[..9]).is_err());
        let mut far = i.clone();
        far[3] = 4;
        assert!(Csr::new("step", &p, &far, &d).is_err());
        let mut down = p.clone();
        down[2] = 1;
        assert!(Csr::new("step", &down, &i, &d).is_err());
        let s = Csr::new("step", &p, &i, &d).unwrap();
        assert!(diffuse(&s, &[1.0; 5], 1, 1).is_err());
        assert!(diffuse(&s, &[], 0, 1).is_err());
    }
}
