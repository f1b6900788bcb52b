//! [`RowStream`]: rows pushed into the normal equations block by block, each block's Gram
//! product split into a fixed number of parts computed in parallel. It is what
//! [`Esn::fit`](crate::Esn::fit) sums its harvested features with: a block is summed
//! while the next one is harvested, and no T × F feature matrix is ever stored.

#[cfg(any(doc, test))]
use super::NormalEquations;
use super::batch::assemble_augmented;
use super::solve::{Gram, Sums};
use super::{Readout, Ridge};
use crate::{Error, Result};
use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::{Accum, MatMut, MatRef, Par};
use rayon::prelude::*;

/// Plain f64 normal-equation sums of the rows pushed, for n features and n_o outputs.
///
/// Each block of rows adds its `XᵀX` (lower triangle) and `Xᵀ[Y, 1]`. The Gram product
/// is split by output rows into slabs, each one sequential faer product: every entry is
/// computed by the same operations whichever thread runs its slab, so the sums depend on
/// the slabs and the block boundaries (both fixed by the sizes), never on the thread
/// count. [`split`](Self::split) hands the rows to two parties that sum the same blocks
/// concurrently (the fit's harvesting thread takes the head slab). The blocks are added
/// up in plain f64 (no compensation: a fit sums its rows once and never removes any).
#[derive(Debug)]
pub(crate) struct RowStream {
    n: usize,
    n_o: usize,
    /// Slabs the tail's rows are split into, at most.
    parts: usize,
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

/// The Gram rows of a [`RowStream`] that one party sums, in slabs, and (for the tail)
/// the cross products and the row count.
pub(crate) struct GramPart<'a> {
    n: usize,
    n_o: usize,
    /// `(first Gram row, slab)` pairs, in order.
    slabs: Vec<(usize, MatMut<'a, f64>)>,
    /// The tail's `Xᵀ[Y, 1]`, `Σ y_t` and row count.
    totals: Option<(&'a mut [f64], &'a mut [f64], &'a mut usize)>,
    /// Blocks pushed (the first one replaces the zeros).
    blocks: usize,
}

impl RowStream {
    /// Empty sums for `n` features and `n_o` outputs, the tail's Gram rows split into at
    /// most `parts` slabs.
    pub(crate) fn new(n: usize, n_o: usize, parts: usize) -> Result<Self> {
        let m = n as u128 + 1;
        Ok(RowStream {
            n,
            n_o,
            parts: parts.max(1),
            gram: crate::memory::try_filled("row stream", m.saturating_mul(m), 0.0)?,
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

    /// The two parties of a stream not pushed to yet: the head sums Gram rows
    /// `0..head_rows` as one slab; the tail sums the other rows in up to `parts` slabs
    /// (on rayon's pool), the cross products, and counts the rows. Both must be given
    /// the same blocks in the same order.
    pub(crate) fn split(&mut self, head_rows: usize) -> (GramPart<'_>, GramPart<'_>) {
        let (n, n_o) = (self.n, self.n_o);
        let head_rows = head_rows.min(n);
        let gram = MatMut::from_column_major_slice_mut(&mut self.gram, n + 1, n + 1)
            .submatrix_mut(0, 0, n, n);
        let (head, tail) = gram.split_at_row_mut(head_rows);
        let head_slabs = if head_rows > 0 {
            vec![(0, head)]
        } else {
            Vec::new()
        };
        let tail_slabs = split_rows(tail, &slab_bounds(head_rows, n, self.parts), head_rows);
        let totals = (
            &mut self.cross[..],
            &mut self.target_sums[..],
            &mut self.rows,
        );
        (
            GramPart {
                n,
                n_o,
                slabs: head_slabs,
                totals: None,
                blocks: 0,
            },
            GramPart {
                n,
                n_o,
                slabs: tail_slabs,
                totals: Some(totals),
                blocks: 0,
            },
        )
    }

    /// Rows pushed so far.
    #[cfg(test)]
    pub(crate) fn rows(&self) -> usize {
        self.rows
    }

    /// Solves the normal equations of every row pushed, as
    /// [`NormalEquations::solve`] would, factoring the system in the stream's own buffer.
    ///
    /// # Errors
    /// [`Error::NotFinite`] if the sums overflowed; then as [`NormalEquations::solve`].
    pub(crate) fn solve(mut self, ridge: &Ridge) -> Result<Readout> {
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
        let rhs = &self.rhs;
        Sums {
            n_features: n,
            n_outputs: n_o,
            samples: self.rows,
            total_weight: self.rows as f64,
            gram: Gram::Buffer(&mut self.gram),
            rhs: &|i| rhs[i],
        }
        .solve(ridge)
    }
}

impl GramPart<'_> {
    /// Slabs this party sums (more than one run on rayon's pool).
    pub(crate) fn parts(&self) -> usize {
        self.slabs.len()
    }

    /// Adds a block of rows (`xs` row-major k × n, `ys` k × n_o, targets already checked
    /// finite) to this party's sums.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] for lengths that are not k whole rows;
    /// [`Error::NotFinite`] (what = `"states"`, index = flat index into `xs`) for a NaN or
    /// infinite state, or (what names the overflow) for finite values whose squares
    /// overflow (seen on this party's share of the diagonal). The sums are then
    /// unusable: the caller abandons the stream.
    pub(crate) fn push(&mut self, xs: &[f64], ys: &[f64]) -> Result<()> {
        let (n, n_o) = (self.n, self.n_o);
        let k = xs.len() / n;
        crate::error::check_len("states", k * n, xs.len())?;
        crate::error::check_len("targets", k * n_o, ys.len())?;
        if k == 0 {
            return Ok(());
        }
        let accum = if self.blocks == 0 {
            Accum::Replace
        } else {
            Accum::Add
        };
        let x = MatRef::from_column_major_slice(xs, n, k);
        let (slabs, totals) = (&mut self.slabs, &mut self.totals);
        let parallel = slabs.len() > 1;
        let mut grams = || {
            let one =
                |(r0, slab): &mut (usize, MatMut<'_, f64>)| gram_slab(slab.as_mut(), x, *r0, accum);
            if parallel {
                slabs.par_iter_mut().for_each(one);
            } else {
                slabs.iter_mut().for_each(one);
            }
        };
        let mut cross_products = || {
            if let Some((cross, target_sums, rows)) = totals {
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
                **rows += k;
            }
        };
        // One slab runs here: a caller outside rayon's pool would otherwise wait for a
        // pool thread to wake up, at every block.
        if parallel {
            rayon::join(grams, cross_products);
        } else {
            grams();
            cross_products();
        }
        self.blocks += 1;
        // Σ x_ti² is finite exactly when every x_ti is (unless finite values overflow).
        for (r0, slab) in &self.slabs {
            if let Some(i) = (0..slab.nrows()).find(|&i| !slab[(i, r0 + i)].is_finite()) {
                let j = r0 + i;
                return Err(match crate::simd::first_non_finite_f64(xs) {
                    Some(index) => Error::NotFinite {
                        what: "states",
                        index,
                    },
                    None => Error::NotFinite {
                        what: "Gram matrix of the states (finite values overflow)",
                        index: j * (n + 1) + j,
                    },
                });
            }
        }
        Ok(())
    }
}

/// Boundaries of up to `parts` slabs over the Gram rows `first..n`, the lower-triangle
/// work of each about equal (rows a..b hold (b² − a²)/2 entries), none empty.
fn slab_bounds(first: usize, n: usize, parts: usize) -> Vec<usize> {
    let parts = parts.clamp(1, (n - first).max(1));
    let (a2, total) = ((first * first) as f64, (n * n - first * first) as f64);
    let mut bounds = vec![first];
    for s in 1..parts {
        let end = (a2 + total * s as f64 / parts as f64).sqrt().round() as usize;
        let last = *bounds.last().expect("starts with `first`");
        bounds.push(end.clamp(last + 1, n - (parts - s)));
    }
    bounds.push(n);
    bounds
}

/// The slabs `bounds[s]..bounds[s + 1]` of `rows` (Gram rows `first..`), as disjoint
/// views tagged with their first Gram row.
fn split_rows<'a>(
    mut rows: MatMut<'a, f64>,
    bounds: &[usize],
    first: usize,
) -> Vec<(usize, MatMut<'a, f64>)> {
    let mut slabs = Vec::with_capacity(bounds.len() - 1);
    if rows.nrows() == 0 {
        return slabs;
    }
    for w in bounds.windows(2).rev() {
        let (top, bottom) = rows.split_at_row_mut(w[0] - first);
        slabs.push((w[0], bottom));
        rows = top;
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
    use crate::Solver;

    #[test]
    fn slabs_cover_the_rows_once_with_about_equal_work() {
        for (first, n, parts) in [
            (0, 1, 1),
            (0, 1, 4),
            (0, 5, 8),
            (3, 5, 8),
            (0, 401, 1),
            (0, 401, 4),
            (172, 401, 3),
            (0, 1000, 7),
        ] {
            let b = slab_bounds(first, n, parts);
            assert_eq!((b[0], *b.last().unwrap()), (first, n));
            assert!(b.windows(2).all(|w| w[0] < w[1]), "{b:?}");
            assert_eq!(b.len() - 1, parts.min(n - first));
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

    /// Pushes `blocks` of rows through both parties of a split at `head_rows`.
    fn push_split(
        stream: &mut RowStream,
        head_rows: usize,
        xs: &[f64],
        ys: &[f64],
        block: usize,
    ) -> Result<()> {
        let (n, n_o) = (stream.n, stream.n_o);
        let (mut head, mut tail) = stream.split(head_rows);
        for (x, y) in xs.chunks(block * n).zip(ys.chunks(block * n_o)) {
            head.push(x, y)?;
            tail.push(x, y)?;
        }
        Ok(())
    }

    /// The stream's solution equals the accumulator's (rows added one by one), for any
    /// split into blocks, parties and slabs, and the same split gives the same bits.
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
        let all = |r: &Readout| {
            r.weights()
                .iter()
                .chain(r.intercept())
                .copied()
                .collect::<Vec<f64>>()
        };
        let mut previous: Option<Vec<u64>> = None;
        for (block, parts, head_rows) in [
            (300, 1, 0),
            (64, 3, 0),
            (1, 5, 20),
            (64, 3, 12),
            (64, 3, 12),
            (7, 2, 37),
        ] {
            let mut stream = RowStream::new(n, n_o, parts).unwrap();
            // The repeated split runs its parts on one thread: the same bits.
            let repeated = previous.is_some() && head_rows == 12;
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(if repeated { 1 } else { 3 })
                .build()
                .unwrap();
            pool.install(|| push_split(&mut stream, head_rows, &xs, &ys, block))
                .unwrap();
            assert_eq!(stream.rows(), k);
            let readout = stream.solve(&ridge).unwrap();
            assert_eq!(readout.diagnostics().samples, k);
            for (a, b) in all(&readout).iter().zip(all(&expected)) {
                assert!((a - b).abs() <= 1e-9 * b.abs().max(1.0), "{a} vs {b}");
            }
            let bits: Vec<u64> = all(&readout).iter().map(|v| v.to_bits()).collect();
            if head_rows == 12 {
                match &previous {
                    Some(p) => assert_eq!(p, &bits),
                    None => previous = Some(bits),
                }
            }
        }
    }

    /// A failed in-place Cholesky restores the system from its copy: the singular
    /// diagnosis and the pseudo-inverse fallback are the accumulator's.
    #[test]
    fn a_singular_system_is_diagnosed_and_solved_like_the_accumulator() {
        let (n, k) = (6, 40);
        // Feature 4 is never excited: rank 6 of 7 (with the intercept) without λ.
        let xs: Vec<f64> = (0..k * n)
            .map(|i| match i % n {
                4 => 0.0,
                _ => ((i * 7919) % 211) as f64 / 105.0 - 1.0,
            })
            .collect();
        let ys: Vec<f64> = (0..k).map(|t| (t % 7) as f64 - 3.0).collect();
        let mut direct = NormalEquations::new(n, 1).unwrap();
        direct.add_batch(&xs, &ys).unwrap();
        for solver in [
            Solver::Cholesky,
            Solver::CholeskyOrPseudoInverse { rcond: 1e-10 },
        ] {
            let ridge = Ridge {
                lambda: 0.0,
                solver,
                ..Ridge::default()
            };
            let mut stream = RowStream::new(n, 1, 2).unwrap();
            push_split(&mut stream, 3, &xs, &ys, 16).unwrap();
            match (stream.solve(&ridge), direct.solve(&ridge)) {
                (
                    Err(Error::Singular {
                        rank: a, size: s, ..
                    }),
                    Err(Error::Singular {
                        rank: b, size: t, ..
                    }),
                ) => {
                    assert_eq!((a, s), (b, t));
                    assert_eq!(a, 6);
                }
                (Ok(a), Ok(b)) => {
                    assert_eq!(
                        a.diagnostics().solver_used,
                        crate::readout::SolverUsed::PseudoInverse
                    );
                    assert_eq!(a.diagnostics().rank, b.diagnostics().rank);
                    for (x, y) in a.weights().iter().zip(b.weights()) {
                        assert!((x - y).abs() < 1e-9, "{x} vs {y}");
                    }
                }
                other => panic!("{solver:?}: {other:?}"),
            }
        }
    }

    #[test]
    fn a_non_finite_state_is_named_and_overflow_is_caught_before_solving() {
        for head_rows in [0, 1, 2, 3] {
            let mut stream = RowStream::new(3, 1, 2).unwrap();
            let mut xs = vec![0.5; 12];
            xs[7] = f64::INFINITY; // feature 1: in the head for head_rows ≥ 2
            let (mut head, mut tail) = stream.split(head_rows);
            let errors = [head.push(&xs, &[0.0; 4]), tail.push(&xs, &[0.0; 4])];
            let seen = errors
                .iter()
                .filter(|e| {
                    matches!(
                        e,
                        Err(Error::NotFinite {
                            what: "states",
                            index: 7
                        })
                    )
                })
                .count();
            assert_eq!(seen, 1, "head_rows {head_rows}: {errors:?}");
        }
        let mut stream = RowStream::new(3, 1, 2).unwrap();
        assert!(push_split(&mut stream, 0, &[1e200; 3], &[1e200], 1).is_err()); // x² overflows
        let mut stream = RowStream::new(3, 1, 2).unwrap();
        push_split(&mut stream, 1, &[1e150; 3], &[1e200], 1).unwrap(); // x² fits, x·y overflows
        assert!(matches!(
            stream.solve(&Ridge::default()),
            Err(Error::NotFinite { what, .. }) if what.contains("overflow")
        ));
        let mut stream = RowStream::new(3, 1, 2).unwrap();
        let (_, mut tail) = stream.split(0);
        assert!(matches!(
            tail.push(&[1.0; 4], &[0.0]),
            Err(Error::DimensionMismatch { what: "states", .. })
        ));
    }
}
