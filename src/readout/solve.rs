//! Solving the regularized normal equations: Cholesky, the eigen-based pseudo-inverse,
//! and the diagnostics they report.

use super::{NormalEquations, Readout, Ridge, Solver};
use crate::{Error, Result};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatMut, MatRef, Par};

impl NormalEquations {
    /// Solves the (regularized) normal equations and returns the fitted readout.
    /// O((n+1)³): Cholesky ≈ (n+1)³/3 flops; the pseudo-inverse and
    /// the diagnostics of a failed Cholesky add an eigen decomposition.
    ///
    /// # Errors
    /// - [`Error::InvalidParameter`] if `ridge` is invalid;
    /// - [`Error::NotEnoughSamples`] if no samples are accumulated;
    /// - [`Error::Singular`] (with rank and condition estimate) if `ridge.solver` is
    ///   [`Solver::Cholesky`] and the system is not numerically positive definite.
    ///
    /// ```
    /// use resq::{NormalEquations, Ridge, Solver, Error};
    /// let mut eq = NormalEquations::new(2, 1)?;
    /// eq.add(&[1.0, 1.0], &[1.0])?; // the two features are identical: singular
    /// eq.add(&[2.0, 2.0], &[2.0])?;
    /// let chol = Ridge { lambda: 0.0, fit_intercept: false, solver: Solver::Cholesky, ..Ridge::default() };
    /// assert!(matches!(eq.solve(&chol), Err(Error::Singular { rank: 1, .. })));
    /// let pinv = Ridge { solver: Solver::PseudoInverse { rcond: 1e-12 }, ..chol };
    /// let r = eq.solve(&pinv)?; // minimum norm: weight split evenly
    /// assert!((r.weights()[0] - 0.5).abs() < 1e-12 && (r.weights()[1] - 0.5).abs() < 1e-12);
    /// assert_eq!(r.diagnostics().rank, 1);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn solve(&self, ridge: &Ridge) -> Result<Readout> {
        Sums {
            n_features: self.n_features,
            n_outputs: self.n_outputs,
            samples: self.samples,
            total_weight: self.total_weight(),
            gram: Gram::Read(&|i| self.gram.value(i)),
            rhs: &|i| self.rhs.value(i),
        }
        .solve(ridge)
    }
}

/// Augmented sums to solve, however they are stored: the Gram matrix `(n+1) × (n+1)`
/// column-major (lower triangle read) and `MᵀY` `(n+1) × n_o` column-major, read through
/// `rhs(index)`.
pub(super) struct Sums<'a> {
    pub(super) n_features: usize,
    pub(super) n_outputs: usize,
    pub(super) samples: usize,
    pub(super) total_weight: f64,
    pub(super) gram: Gram<'a>,
    pub(super) rhs: &'a dyn Fn(usize) -> f64,
}

/// Where the Gram matrix of [`Sums`] is.
pub(super) enum Gram<'a> {
    /// Read through `gram(index)`; the system is built in a matrix of its own.
    Read(&'a dyn Fn(usize) -> f64),
    /// This buffer, which the solve overwrites: the system is factored in place (a packed
    /// copy of its lower triangle kept in case the factorization fails).
    Buffer(&'a mut [f64]),
}

impl Sums<'_> {
    /// [`NormalEquations::solve`] of these sums.
    pub(super) fn solve(self, ridge: &Ridge) -> Result<Readout> {
        ridge.validate()?;
        if self.samples == 0 {
            return Err(Error::NotEnoughSamples {
                what: "solve",
                needed: 1,
                available: 0,
            });
        }
        let (n, n_o, m) = (self.n_features, self.n_outputs, self.n_features + 1);
        let size = if ridge.fit_intercept { m } else { n };
        let b = Mat::from_fn(size, n_o, |i, o| (self.rhs)(o * m + i));
        // A failed Cholesky leaves the system overwritten: it is rebuilt from the sums,
        // or from a packed copy of its lower triangle (half the memory of a new matrix).
        let factors = !matches!(ridge.solver, Solver::PseudoInverse { .. });
        let mut copy = Vec::new();
        let mut built;
        let (mut a, read) = match self.gram {
            Gram::Read(gram) => {
                built = Mat::<f64>::zeros(size, size);
                fill_lower(built.as_mut(), |i, j| gram(j * m + i), n, ridge.lambda);
                (built.as_mut(), Some(gram))
            }
            Gram::Buffer(buffer) => {
                for i in 0..n {
                    buffer[i * m + i] += ridge.lambda;
                }
                // Column j's rows j.. are contiguous in the column-major buffer. (The
                // pseudo-inverse leaves the system as it is: no copy then.)
                if factors {
                    copy.reserve_exact(size * (size + 1) / 2);
                    for j in 0..size {
                        copy.extend_from_slice(&buffer[j * m + j..j * m + size]);
                    }
                }
                let view = MatMut::from_column_major_slice_mut(buffer, m, m)
                    .submatrix_mut(0, 0, size, size);
                (view, None)
            }
        };
        if (0..size).any(|i| !a[(i, i)].is_finite()) {
            return Err(Error::InvalidParameter {
                name: "lambda",
                value: ridge.lambda.to_string(),
                expected: "small enough that λ plus the Gram diagonal stays finite",
            });
        }
        let restore = |mut a: MatMut<'_, f64>| match read {
            Some(gram) => fill_lower(a, |i, j| gram(j * m + i), n, ridge.lambda),
            None => {
                let lower = (0..size).flat_map(|j| (j..size).map(move |i| (i, j)));
                for ((i, j), &v) in lower.zip(&copy) {
                    a[(i, j)] = v;
                }
            }
        };
        let (x, rank, condition, used) = match ridge.solver {
            Solver::Cholesky => match cholesky_solve(a.as_mut(), &b) {
                Some((x, cond)) => (x, size, cond, SolverUsed::Cholesky),
                None => {
                    restore(a.as_mut());
                    return Err(singular_error(a.as_ref(), ridge.lambda));
                }
            },
            Solver::PseudoInverse { rcond } => {
                let (x, rank, cond) = pseudo_inverse_solve(a.as_ref(), &b, rcond);
                (x, rank, cond, SolverUsed::PseudoInverse)
            }
            Solver::CholeskyOrPseudoInverse { rcond } => match cholesky_solve(a.as_mut(), &b) {
                Some((x, cond)) => (x, size, cond, SolverUsed::Cholesky),
                None => {
                    restore(a.as_mut());
                    let (x, rank, cond) = pseudo_inverse_solve(a.as_ref(), &b, rcond);
                    (x, rank, cond, SolverUsed::PseudoInverse)
                }
            },
        };
        if let Some(index) = (0..x.ncols())
            .flat_map(|o| (0..x.nrows()).map(move |i| (i, o)))
            .position(|(i, o)| !x[(i, o)].is_finite())
        {
            return Err(Error::NotFinite {
                what: "solution of the normal equations (the solve overflowed: change lambda or rescale the data; index = output · size + row)",
                index,
            });
        }
        let mut weights = vec![0.0; n_o * n];
        let mut intercept = vec![0.0; n_o];
        for o in 0..n_o {
            for i in 0..n {
                weights[o * n + i] = x[(i, o)];
            }
            if ridge.fit_intercept {
                intercept[o] = x[(n, o)];
            }
        }
        let diagnostics = FitDiagnostics {
            samples: self.samples,
            total_weight: self.total_weight,
            rank,
            condition_estimate: condition,
            solver_used: used,
        };
        Readout::from_parts(n, n_o, weights, intercept, diagnostics)
    }
}

/// Writes the system's lower triangle, `gram(i, j)` plus λ on the first `n` diagonal
/// entries (the intercept's is not penalized).
fn fill_lower(mut a: MatMut<'_, f64>, gram: impl Fn(usize, usize) -> f64, n: usize, lambda: f64) {
    for j in 0..a.ncols() {
        for i in j..a.nrows() {
            a[(i, j)] = gram(i, j);
        }
    }
    for i in 0..n {
        a[(i, i)] += lambda;
    }
}

/// Cholesky factor (in place of the system) and solve, with `Par::Seq`. `None` if the matrix is not numerically
/// positive definite: a non-positive pivot, or squared pivots spanning more than
/// `1/(size·ε)` (the smallest is then indistinguishable from rounding noise) both as
/// they are and relative to their diagonal entries. The second measure is the pivots
/// of the Jacobi-scaled system D A D (D = diag(a_ii)^−½), on whose condition Cholesky's
/// accuracy depends (van der Sluis): a system that is only badly scaled, such as a huge
/// λ beside the unpenalized intercept's entry, is solved, not sent to the
/// pseudo-inverse, which would drop the intercept's direction as negligible.
/// Returns the solution and the condition estimate of the measure that passed (the
/// unscaled one if both did; a lower bound on the 2-norm condition number).
fn cholesky_solve(mut l: MatMut<'_, f64>, b: &Mat<f64>) -> Option<(Mat<f64>, f64)> {
    use faer::linalg::cholesky::llt;
    let size = l.nrows();
    let diagonal: Vec<f64> = (0..size).map(|i| l[(i, i)]).collect();
    let scratch = llt::factor::cholesky_in_place_scratch::<f64>(size, Par::Seq, Default::default());
    let mut mem = MemBuffer::new(scratch);
    llt::factor::cholesky_in_place(
        l.as_mut(),
        Default::default(),
        Par::Seq,
        MemStack::new(&mut mem),
        Default::default(),
    )
    .ok()?;
    let spread = |pivot: &dyn Fn(usize) -> f64| {
        let (lo, hi) = (0..size).fold((f64::INFINITY, 0.0f64), |(lo, hi), i| {
            let d = pivot(i);
            (lo.min(d), hi.max(d))
        });
        hi / lo
    };
    let acceptable =
        |condition: f64| condition.is_finite() && condition * (size as f64) * f64::EPSILON < 1.0;
    let condition = spread(&|i| l[(i, i)] * l[(i, i)]);
    let condition = if acceptable(condition) {
        condition
    } else {
        let scaled = spread(&|i| l[(i, i)] * l[(i, i)] / diagonal[i]);
        if !acceptable(scaled) {
            return None;
        }
        scaled
    };
    let mut x = b.clone();
    llt::solve::solve_in_place(l.as_ref(), x.as_mut(), Par::Seq, MemStack::new(&mut []));
    Some((x, condition))
}

/// Eigenvalues (ascending) and, if asked, eigenvectors of the symmetric `a` (lower
/// triangle read), `Par::Seq`.
fn symmetric_eigen(a: MatRef<'_, f64>, vectors: bool) -> (Vec<f64>, Option<Mat<f64>>) {
    use faer::linalg::evd::{self, ComputeEigenvectors};
    let size = a.nrows();
    let mut s = faer::diag::Diag::<f64>::zeros(size);
    let mut u = vectors.then(|| Mat::<f64>::zeros(size, size));
    let compute = if vectors {
        ComputeEigenvectors::Yes
    } else {
        ComputeEigenvectors::No
    };
    let scratch = evd::self_adjoint_evd_scratch::<f64>(size, compute, Par::Seq, Default::default());
    let mut mem = MemBuffer::new(scratch);
    let result = evd::self_adjoint_evd(
        a.as_ref(),
        s.as_mut(),
        u.as_mut().map(|u| u.as_mut()),
        Par::Seq,
        MemStack::new(&mut mem),
        Default::default(),
    );
    match result {
        Ok(()) => ((0..size).map(|i| s[i]).collect(), u),
        // The QR iteration failing to converge is not expected for a finite symmetric
        // matrix; report "no usable eigenvalues" rather than garbage.
        Err(_) => (vec![f64::NAN; size], u),
    }
}

/// Numerical rank (eigenvalues above `rcond · λ_max`) and 2-norm condition number
/// (infinite when the smallest eigenvalue is not positive).
fn rank_and_condition(eigenvalues: &[f64], rcond: f64) -> (usize, f64) {
    let max = eigenvalues.iter().fold(0.0f64, |m, &s| m.max(s.abs()));
    let min = eigenvalues.iter().fold(f64::INFINITY, |m, &s| m.min(s));
    let rank = eigenvalues.iter().filter(|&&s| s > rcond * max).count();
    let condition = if min > 0.0 { max / min } else { f64::INFINITY };
    (rank, condition)
}

fn singular_error(a: MatRef<'_, f64>, lambda: f64) -> Error {
    let (eigenvalues, _) = symmetric_eigen(a, false);
    let size = a.nrows();
    let (rank, condition) = rank_and_condition(&eigenvalues, size as f64 * f64::EPSILON);
    Error::Singular {
        size,
        lambda,
        rank,
        condition,
    }
}

/// Minimum-norm solution `A⁺ B` through `A = U S Uᵀ`, dropping eigenvalues below
/// `rcond · λ_max`. Returns the solution, the rank and the condition number.
fn pseudo_inverse_solve(a: MatRef<'_, f64>, b: &Mat<f64>, rcond: f64) -> (Mat<f64>, usize, f64) {
    let (s, u) = symmetric_eigen(a, true);
    let u = u.expect("eigenvectors were requested");
    let (rank, condition) = rank_and_condition(&s, rcond);
    let max = s.iter().fold(0.0f64, |m, &v| m.max(v.abs()));
    let mut t = Mat::<f64>::zeros(a.nrows(), b.ncols());
    matmul(
        t.as_mut(),
        Accum::Replace,
        u.transpose(),
        b.as_ref(),
        1.0,
        Par::Seq,
    );
    for (i, &si) in s.iter().enumerate() {
        let inv = if si > rcond * max { 1.0 / si } else { 0.0 };
        for o in 0..t.ncols() {
            t[(i, o)] *= inv;
        }
    }
    let mut x = Mat::<f64>::zeros(a.nrows(), b.ncols());
    matmul(
        x.as_mut(),
        Accum::Replace,
        u.as_ref(),
        t.as_ref(),
        1.0,
        Par::Seq,
    );
    (x, rank, condition)
}

/// Which algorithm produced a [`Readout`].
///
/// ```
/// let r = resq::Readout::zeros(3, 1);
/// assert_eq!(r.diagnostics().solver_used, resq::readout::SolverUsed::NotFitted);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum SolverUsed {
    /// Built by [`Readout::new`] / [`Readout::zeros`] or deserialized, not fitted.
    NotFitted,
    /// Cholesky (LLᵀ).
    Cholesky,
    /// Eigen-based pseudo-inverse.
    PseudoInverse,
    /// Recursive least squares ([`Rls`](super::Rls)), sample by sample.
    Rls,
    /// Least mean squares ([`Lms`](super::Lms)), sample by sample.
    Lms,
}

/// What the fit that produced a [`Readout`] found out about its system.
///
/// ```
/// use resq::{NormalEquations, Ridge};
/// let mut eq = NormalEquations::new(1, 1)?;
/// eq.add(&[1.0], &[1.0])?;
/// eq.add(&[2.0], &[3.0])?;
/// let d = *eq.solve(&Ridge::least_squares())?.diagnostics();
/// assert_eq!((d.samples, d.rank), (2, 2));
/// assert!(d.condition_estimate >= 1.0);
/// # Ok::<(), resq::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct FitDiagnostics {
    /// Samples accumulated at solve time.
    pub samples: usize,
    /// Their total weight.
    pub total_weight: f64,
    /// Numerical rank of the solved system (its full size after a successful Cholesky;
    /// 0 where nothing was solved: not fitted, or an online learner).
    pub rank: usize,
    /// Condition estimate of the solved system: the squared ratio of the extreme
    /// Cholesky pivots (a lower bound on the 2-norm condition number) after Cholesky
    /// (of the Jacobi-scaled system when only that one is well conditioned: a badly
    /// scaled but well-posed system, such as a huge λ beside the intercept),
    /// the exact eigenvalue ratio (∞ if singular) after the pseudo-inverse; 0 if not
    /// fitted or learned online (RLS and LMS solve no system).
    pub condition_estimate: f64,
    /// The algorithm that ran.
    pub solver_used: SolverUsed,
}

impl FitDiagnostics {
    pub(super) const NOT_FITTED: FitDiagnostics = FitDiagnostics {
        samples: 0,
        total_weight: 0.0,
        rank: 0,
        condition_estimate: 0.0,
        solver_used: SolverUsed::NotFitted,
    };

    /// What an online learner knows after `samples` samples of total weight
    /// `total_weight`: no system was solved (rank and condition 0).
    pub(super) fn online(samples: u64, total_weight: f64, solver_used: SolverUsed) -> Self {
        FitDiagnostics {
            samples: usize::try_from(samples).unwrap_or(usize::MAX),
            total_weight,
            rank: 0,
            condition_estimate: 0.0,
            solver_used,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rank_and_condition_of_known_spectrum() {
        assert_eq!(
            rank_and_condition(&[0.0, 1.0, 4.0], 1e-12),
            (2, f64::INFINITY)
        );
        assert_eq!(rank_and_condition(&[1.0, 4.0], 1e-12), (2, 4.0));
    }
}
