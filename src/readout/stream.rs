//! [`RowStream`]: rows pushed into the normal equations block by block, each block's Gram
//! product split into a fixed number of parts computed in parallel. It is what
//! [`Esn::fit`](crate::Esn::fit) sums its harvested features with: a block is summed
//! while the next one is harvested, and no T × F feature matrix is ever stored.

#[cfg(any(doc, test))]
use super::NormalEquations;
use super::batch::assemble_augmented;
use super::solve::Sums;
use super::{Readout, Ridge};
use crate::{Error, Result};
use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::{Accum, MatMut, MatRef, Par};
use rayon::prelude::*;

/// Plain f64 normal-equation sums of the rows pushed, for n features and n_o outputs.
///
/// Each [`push`](Self::push) adds one block's `XᵀX` (lower triangle) and `Xᵀ[Y, 1]`.
/// The Gram product is split by output rows into `parts` slabs of about equal work,
/// each one sequential faer product, run on rayon's pool: every entry is computed by
/// the same operations whichever thread runs its slab, so the sums depend on `parts`
/// and on the block boundaries, never on the thread count. The blocks are added up in
/// plain f64 (no compensation: a fit sums its rows once and never removes any).
#[derive(Debug)]
pub(crate) struct RowStream {
    n: usize,
    n_o: usize,
    /// Slab boundaries: slab s covers output rows `bounds[s]..bounds[s + 1]`.
    bounds: Vec<usize>,
    /// `(n+1) × (n+1)` column-major; the n × n lower triangle holds `XᵀX`.
    gram: Vec<f64>,
    /// `Xᵀ[Y, 1]`, column-major `n × (n_o + 1)`.
    cross: Vec<f64>,
    /// `Σ y_t` per output.
    target_sums: Vec<f64>,
    /// `(n+1) × n_o` column-major, assembled when solving.
    rhs: Vec<f64>,
    /// Rows pushed.
    rows: usize,
}

impl RowStream {
    /// Empty sums for `n` features and `n_o` outputs, the Gram product of every block split
    /// into `parts` slabs (fewer when n is smaller).
    pub(crate) fn new(n: usize, n_o: usize, parts: usize) -> Result<Self> {
        let m = n as u128 + 1;
        let gram_len = m.saturating_mul(m);
        Ok(RowStream {
            n,
            n_o,
            bounds: slab_bounds(n, parts),
            gram: crate::memory::try_filled("row stream", gram_len, 0.0)?,
            cross: crate::memory::try_filled(
                "row stream",
                (n as u128).saturating_mul(n_o as u128 + 1),
                0.0,
            )?,
            target_sums: vec![0.0; n_o],
            rhs: crate::memory::try_filled("row stream", m.saturating_mul(n_o as u128), 0.0)?,
            rows: 0,
        })
    }

    /// Adds a block of rows (`xs` row-major k × n, `ys` k × n_o, targets already checked
    /// finite) to the sums.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] for lengths that are not k whole rows;
    /// [`Error::NotFinite`] (what = `"states"`, index = flat index into `xs`) for a NaN or
    /// infinite state, or (what names the overflow) for finite values whose squares
    /// overflow. The sums are then unusable: the caller abandons the stream.
    pub(crate) fn push(&mut self, xs: &[f64], ys: &[f64]) -> Result<()> {
        let (n, n_o) = (self.n, self.n_o);
        let k = xs.len() / n;
        crate::error::check_len("states", k * n, xs.len())?;
        crate::error::check_len("targets", k * n_o, ys.len())?;
        if k == 0 {
            return Ok(());
        }
        let accum = if self.rows == 0 {
            Accum::Replace
        } else {
            Accum::Add
        };
        let x = MatRef::from_column_major_slice(xs, n, k);
        let m = n + 1;
        let gram =
            MatMut::from_column_major_slice_mut(&mut self.gram, m, m).submatrix_mut(0, 0, n, n);
        let slabs = split_rows(gram, &self.bounds);
        let bounds = &self.bounds;
        let (cross, target_sums) = (&mut self.cross, &mut self.target_sums);
        rayon::join(
            || {
                slabs
                    .into_par_iter()
                    .enumerate()
                    .for_each(|(s, slab)| gram_slab(slab, x, bounds[s], accum));
            },
            || {
                if accum == Accum::Replace {
                    cross.fill(0.0);
                    target_sums.fill(0.0);
                }
                // Xᵀ[Y, 1] row by row (as fast as a thin matmul here).
                for (row, y) in xs.chunks_exact(n).zip(ys.chunks_exact(n_o)) {
                    for (o, &v) in y.iter().enumerate() {
                        crate::simd::axpy(&mut cross[o * n..(o + 1) * n], v, row);
                        target_sums[o] += v;
                    }
                    crate::simd::axpy(&mut cross[n_o * n..], 1.0, row);
                }
            },
        );
        self.rows += k;
        // Σ x_ti² is finite exactly when every x_ti is (unless finite values overflow).
        if let Some(j) = (0..n).find(|&j| !self.gram[j * m + j].is_finite()) {
            return Err(match crate::simd::first_non_finite_f64(xs) {
                Some(index) => Error::NotFinite {
                    what: "states",
                    index,
                },
                None => Error::NotFinite {
                    what: "Gram matrix of the states (finite values overflow)",
                    index: j * m + j,
                },
            });
        }
        Ok(())
    }

    /// Rows pushed so far.
    #[cfg(test)]
    pub(crate) fn rows(&self) -> usize {
        self.rows
    }

    /// Solves the normal equations of every row pushed, as
    /// [`NormalEquations::solve`] would.
    ///
    /// # Errors
    /// [`Error::NotFinite`] if the sums overflowed; then as [`NormalEquations::solve`].
    pub(crate) fn solve(&mut self, ridge: &Ridge) -> Result<Readout> {
        let (n, n_o) = (self.n, self.n_o);
        if let Some(index) = assemble_augmented(
            &mut self.gram,
            &mut self.rhs,
            &self.cross,
            (n, n_o),
            self.rows as f64,
            &self.target_sums,
        ) {
            return Err(Error::NotFinite {
                what: "sums of the states (finite values overflow; index into the Gram matrix, then MᵀY)",
                index,
            });
        }
        let (gram, rhs) = (&self.gram, &self.rhs);
        Sums {
            n_features: n,
            n_outputs: n_o,
            samples: self.rows,
            total_weight: self.rows as f64,
            gram: &|i| gram[i],
            rhs: &|i| rhs[i],
        }
        .solve(ridge)
    }
}

/// `parts` slab boundaries over n output rows, the lower-triangle work of each about
/// equal (slab s ends at ≈ n·√((s+1)/parts)), no slab empty.
fn slab_bounds(n: usize, parts: usize) -> Vec<usize> {
    let parts = parts.clamp(1, n.max(1));
    let mut bounds = vec![0];
    for s in 1..parts {
        let end = (n as f64 * (s as f64 / parts as f64).sqrt()).round() as usize;
        let last = *bounds.last().expect("starts with 0");
        bounds.push(end.clamp(last + 1, n - (parts - s)));
    }
    bounds.push(n);
    bounds
}

/// The row slabs `bounds[s]..bounds[s + 1]` of `gram`, as disjoint views.
fn split_rows<'a>(mut gram: MatMut<'a, f64>, bounds: &[usize]) -> Vec<MatMut<'a, f64>> {
    let mut slabs = Vec::with_capacity(bounds.len() - 1);
    for w in bounds.windows(2).rev() {
        let (top, bottom) = gram.split_at_row_mut(w[0]);
        slabs.push(bottom);
        gram = top;
    }
    slabs.reverse();
    slabs
}

/// One slab's share of `XᵀX`: the rows r0.. of the lower triangle, i.e. the rectangle
/// left of the diagonal block and the diagonal block's lower triangle.
fn gram_slab(mut slab: MatMut<'_, f64>, x: MatRef<'_, f64>, r0: usize, accum: Accum) {
    let h = slab.nrows();
    let rows = x.subrows(r0, h);
    if r0 > 0 {
        matmul(
            slab.as_mut().submatrix_mut(0, 0, h, r0),
            accum,
            rows,
            x.subrows(0, r0).transpose(),
            1.0,
            Par::Seq,
        );
    }
    triangular::matmul(
        slab.submatrix_mut(0, r0, h, h),
        BlockStructure::TriangularLower,
        accum,
        rows,
        BlockStructure::Rectangular,
        rows.transpose(),
        BlockStructure::Rectangular,
        1.0,
        Par::Seq,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slabs_cover_the_rows_once_with_about_equal_work() {
        for (n, parts) in [(1, 1), (1, 4), (5, 8), (401, 1), (401, 4), (1000, 7)] {
            let b = slab_bounds(n, parts);
            assert_eq!((b[0], *b.last().unwrap()), (0, n));
            assert!(b.windows(2).all(|w| w[0] < w[1]), "{b:?}");
            assert_eq!(b.len() - 1, parts.min(n));
            if n >= 100 {
                let work = |w: &[usize]| (w[1] * w[1] - w[0] * w[0]) as f64;
                let (lo, hi) = b
                    .windows(2)
                    .map(work)
                    .fold((f64::MAX, 0.0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
                assert!(hi / lo < 1.1, "{b:?}");
            }
        }
    }

    /// The stream's solution equals the accumulator's (rows added one by one), for any
    /// split into blocks and slabs, and the same split gives the same bits.
    #[test]
    fn blocks_and_slabs_solve_like_the_accumulator() {
        let (n, n_o, k) = (37, 2, 300);
        let xs: Vec<f64> = (0..k * n)
            .map(|i| ((i * 7919) % 211) as f64 / 105.0 - 1.0)
            .collect();
        let ys: Vec<f64> = (0..k * n_o)
            .map(|i| ((i * 31) % 17) as f64 / 8.0 - 1.0)
            .collect();
        let ridge = Ridge {
            lambda: 1e-3,
            ..Ridge::default()
        };
        let mut direct = NormalEquations::new(n, n_o).unwrap();
        for (x, y) in xs.chunks_exact(n).zip(ys.chunks_exact(n_o)) {
            direct.add(x, y).unwrap();
        }
        let expected = direct.solve(&ridge).unwrap();
        let mut previous: Option<Vec<u64>> = None;
        for (block, parts) in [(300, 1), (64, 3), (1, 5), (64, 3)] {
            let mut stream = RowStream::new(n, n_o, parts).unwrap();
            for (x, y) in xs.chunks(block * n).zip(ys.chunks(block * n_o)) {
                stream.push(x, y).unwrap();
            }
            assert_eq!(stream.rows(), k);
            let readout = stream.solve(&ridge).unwrap();
            assert_eq!(readout.diagnostics().samples, k);
            let all = |r: &Readout| {
                r.weights()
                    .iter()
                    .chain(r.intercept())
                    .copied()
                    .collect::<Vec<f64>>()
            };
            for (a, b) in all(&readout).iter().zip(all(&expected)) {
                assert!((a - b).abs() <= 1e-9 * b.abs().max(1.0), "{a} vs {b}");
            }
            let bits: Vec<u64> = all(&readout).iter().map(|v| v.to_bits()).collect();
            if block == 64 {
                match &previous {
                    Some(p) => assert_eq!(p, &bits),
                    None => previous = Some(bits),
                }
            }
        }
    }

    #[test]
    fn a_non_finite_state_is_named_and_overflow_is_caught_before_solving() {
        let mut stream = RowStream::new(3, 1, 2).unwrap();
        let mut xs = vec![0.5; 12];
        xs[7] = f64::INFINITY;
        assert!(matches!(
            stream.push(&xs, &[0.0; 4]),
            Err(Error::NotFinite {
                what: "states",
                index: 7
            })
        ));
        let mut stream = RowStream::new(3, 1, 2).unwrap();
        assert!(stream.push(&[1e200; 3], &[1e200]).is_err()); // x² overflows
        let mut stream = RowStream::new(3, 1, 2).unwrap();
        stream.push(&[1e150; 3], &[1e200]).unwrap(); // x² fits, x·y overflows
        assert!(matches!(
            stream.solve(&Ridge::default()),
            Err(Error::NotFinite { what, .. }) if what.contains("overflow")
        ));
        assert!(stream.push(&[1.0; 4], &[0.0]).is_err());
    }
}
