//! Batch updates: the chunked, optionally multithreaded Gram and `MᵀY` products of a
//! batch of rows, and the [`BatchSums`] kept to remove that batch later.

use super::Element;
#[cfg(doc)]
use super::NormalEquations;
use crate::{Error, Result};
use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::{Accum, MatMut, MatRef, Par};

/// Reusable buffers for batch updates (not part of the accumulator's value).
#[derive(Debug, Clone, Default)]
pub(super) struct Workspace {
    /// A chunk of f32 rows widened to f64: a column-major `n × k` matrix.
    pub(super) packed: Vec<f64>,
    /// The chunk with column `t` scaled by `w_t` (weighted updates only).
    pub(super) packed_weighted: Vec<f64>,
    /// `Xᵀ W [Y, 1]`, column-major `n × (n_outputs + 1)`, summed over the chunks.
    pub(super) cross: Vec<f64>,
    /// The batch's own Gram matrix (lower triangle), `(n+1) × (n+1)` column-major.
    pub(super) gram: Vec<f64>,
    /// The batch's `MᵀY`, `(n+1) × n_outputs` column-major.
    pub(super) rhs: Vec<f64>,
    /// `Σ w_t` over the batch (or part).
    pub(super) weight_sum: f64,
    /// `Σ w_t y_t` per output.
    pub(super) target_sums: Vec<f64>,
}

/// Rows per matmul chunk: bounds the packed buffer to ≈ 6.6 MB at n = 400 while keeping
/// each product large enough for full gemm efficiency.
pub(super) const CHUNK_ROWS: usize = 2048;

/// Fewest rows a thread of a multithreaded batch update takes (smaller batches use fewer
/// threads): below it, starting a thread costs more than it saves.
pub(super) const MIN_PART_ROWS: usize = 256;

/// The first entry for which a check fails, among the Gram diagonal (which bounds every
/// other Gram entry) and then every `MᵀY` entry: its index into the Gram matrix, then
/// past it into `MᵀY` (`m · m + i`).
pub(super) fn first_bad_sum(
    m: usize,
    rhs_len: usize,
    gram_ok: impl Fn(usize) -> bool,
    rhs_ok: impl Fn(usize) -> bool,
) -> Option<usize> {
    (0..m)
        .map(|j| j * m + j)
        .find(|&i| !gram_ok(i))
        .or_else(|| (0..rhs_len).find(|&i| !rhs_ok(i)).map(|i| m * m + i))
}

/// Completes augmented sums from a batch's cross products (`cross` = `XᵀW[Y, 1]`,
/// column-major n × (n_o + 1)): row n of the Gram matrix (`Σ w_t x_t`, then `Σ w_t`) and
/// `MᵀY` (`XᵀWY`, then `Σ w_t y_t`); then finds the first entry that overflowed, as
/// [`first_bad_sum`] (every input is finite, but finite values can still overflow: in a
/// square, a state × target product, or a sum).
pub(super) fn assemble_augmented(
    gram: &mut [f64],
    rhs: &mut [f64],
    cross: &[f64],
    (n, n_o): (usize, usize),
    weight_sum: f64,
    target_sums: &[f64],
) -> Option<usize> {
    let m = n + 1;
    for j in 0..n {
        gram[j * m + n] = cross[n_o * n + j];
    }
    gram[n * m + n] = weight_sum;
    for o in 0..n_o {
        rhs[o * m..o * m + n].copy_from_slice(&cross[o * n..(o + 1) * n]);
        rhs[o * m + n] = target_sums[o];
    }
    first_bad_sum(
        m,
        rhs.len(),
        |i| gram[i].is_finite(),
        |i| rhs[i].is_finite(),
    )
}

/// Widens row-major f32 (or other) rows to f64, in the same layout.
pub(super) fn widen<T: Element>(out: &mut Vec<f64>, xs: &[T]) {
    out.clear();
    out.extend(xs.iter().map(|v| v.to_f64()));
}

/// Rows of a batch summed by one thread.
pub(super) struct Part<'a, T> {
    /// Index of the part's first row in the batch (for error positions).
    pub(super) first_row: usize,
    pub(super) xs: &'a [T],
    pub(super) ys: &'a [f64],
    pub(super) weights: Option<&'a [f64]>,
}

/// Sums one part of a batch into `work`: its Gram matrix (the `n × n` lower triangle of
/// the `(n+1) × (n+1)` `work.gram`), `XᵀW[Y, 1]` into `work.cross`, `Σ w_t` and
/// `Σ w_t y_t`.
///
/// Per chunk of rows X (k × n, row-major — which is X as an n × k column-major matrix,
/// so f64 rows are used in place): `XᵀWX` by one sequential triangular matmul; the rest
/// by fused row updates.
///
/// States are checked for NaN/∞ through the Gram diagonal (`Σ w_t x_ti²` is finite
/// exactly when every `x_ti` is, unless finite values overflow): the data are scanned
/// only when it is not, to name the first bad value.
pub(super) fn sum_part<T: Element>(
    work: &mut Workspace,
    n: usize,
    n_o: usize,
    part: &Part<'_, T>,
) -> Result<()> {
    let m = n + 1;
    let rows = part.xs.len() / n;
    work.gram.resize(m * m, 0.0);
    work.cross.clear();
    work.cross.resize(n * (n_o + 1), 0.0);
    work.weight_sum = 0.0;
    work.target_sums.clear();
    work.target_sums.resize(n_o, 0.0);
    for (c, start) in (0..rows).step_by(CHUNK_ROWS).enumerate() {
        let k = CHUNK_ROWS.min(rows - start);
        let accum = if c == 0 { Accum::Replace } else { Accum::Add };
        let xs = &part.xs[start * n..(start + k) * n];
        let ys = &part.ys[start * n_o..(start + k) * n_o];
        let weights = part.weights.map(|w| &w[start..start + k]);
        let rows: &[f64] = match T::as_f64s(xs) {
            Some(values) => values,
            None => {
                widen(&mut work.packed, xs);
                &work.packed
            }
        };
        let x = MatRef::from_column_major_slice(rows, n, k);
        let lhs = match weights {
            Some(w) => {
                scale_rows(&mut work.packed_weighted, rows, n, w);
                MatRef::from_column_major_slice(&work.packed_weighted, n, k)
            }
            None => x,
        };
        let gram = MatMut::from_column_major_slice_mut(&mut work.gram, m, m);
        triangular::matmul(
            gram.submatrix_mut(0, 0, n, n),
            BlockStructure::TriangularLower,
            accum,
            lhs,
            BlockStructure::Rectangular,
            x.transpose(),
            BlockStructure::Rectangular,
            1.0,
            Par::Seq,
        );
        // XᵀW[Y, 1] row by row: as fast here as a thin faer matmul, and it gives
        // Σ w_t and Σ w_t y_t in the same pass.
        for ((t, y), row) in ys.chunks_exact(n_o).enumerate().zip(rows.chunks_exact(n)) {
            let w = weights.map_or(1.0, |w| w[t]);
            for (o, &v) in y.iter().enumerate() {
                crate::simd::axpy(&mut work.cross[o * n..(o + 1) * n], w * v, row);
                work.target_sums[o] += w * v;
            }
            crate::simd::axpy(&mut work.cross[n_o * n..], w, row);
            work.weight_sum += w;
        }
    }
    if let Some(j) = (0..n).find(|&j| !work.gram[j * m + j].is_finite()) {
        return Err(match T::first_non_finite(part.xs) {
            Some(i) => Error::NotFinite {
                what: "states",
                index: part.first_row * n + i,
            },
            None => Error::NotFinite {
                what: "Gram matrix of the states (finite values overflow)",
                index: j * m + j,
            },
        });
    }
    Ok(())
}

/// `out[t] = rows[t] · w[t]` for row-major `rows` of length `n`.
pub(super) fn scale_rows(out: &mut Vec<f64>, rows: &[f64], n: usize, w: &[f64]) {
    out.clear();
    for (row, &wt) in rows.chunks_exact(n).zip(w) {
        out.extend(row.iter().map(|&v| v * wt));
    }
}

/// The sums of one batch of samples (its Gram matrix and `MᵀY`), computed by
/// [`NormalEquations::batch_sums`] and kept so the batch can later be removed in
/// O((n+1)²) instead of O(k·(n+1)²) — the sliding window's oldest batch.
///
/// ```
/// let mut eq = resq::NormalEquations::new(3, 1)?;
/// let sums = eq.batch_sums(&[0.0f32; 6], &[0.0; 2])?;
/// assert_eq!(sums.rows(), 2);
/// # Ok::<(), resq::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct BatchSums {
    pub(super) n_features: usize,
    pub(super) n_outputs: usize,
    pub(super) rows: usize,
    /// `(n+1) × (n+1)` column-major, lower triangle used.
    pub(super) gram: Vec<f64>,
    /// `(n+1) × n_outputs` column-major.
    pub(super) rhs: Vec<f64>,
}

impl BatchSums {
    /// Number of samples in the batch.
    ///
    /// ```
    /// let mut eq = resq::NormalEquations::new(1, 1)?;
    /// assert_eq!(eq.batch_sums(&[1.0, 2.0], &[0.0, 0.0])?.rows(), 2);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Heap memory of the sums, in bytes.
    pub(crate) fn bytes(&self) -> usize {
        8 * (self.gram.len() + self.rhs.len())
    }
}
