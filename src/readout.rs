//! Linear readouts fitted by ridge regression on streaming normal equations, paper
//! eq. (7)–(8).
//!
//! Three types, one per stage:
//!
//! - [`Ridge`] — the fitting configuration (λ, intercept, solver);
//! - [`NormalEquations`] — the O(n²)-memory accumulator of `MᵀM` and `MᵀY`, to which
//!   samples are added, from which they can be **removed** exactly (sliding windows), and
//!   which can be merged (parallel accumulation);
//! - [`Readout`] — the fitted map `y = W_out x + b_out` returned by
//!   [`NormalEquations::solve`].
//!
//! ```
//! use resq::{NormalEquations, Ridge};
//! // y = 2 x0 - x1 + 0.5, observed without noise.
//! let mut eq = NormalEquations::new(2, 1)?;
//! for (x0, x1) in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 2.0)] {
//!     eq.add(&[x0, x1], &[2.0 * x0 - x1 + 0.5])?;
//! }
//! let readout = eq.solve(&Ridge::least_squares())?;
//! assert!((readout.weights()[0] - 2.0).abs() < 1e-12);
//! assert!((readout.intercept()[0] - 0.5).abs() < 1e-12);
//! assert!((readout.predict_scalar(&[3.0, 1.0])? - 5.5).abs() < 1e-12);
//! # Ok::<(), resq::Error>(())
//! ```

use crate::Error;
use crate::Result;
use crate::error::{check_finite, check_len};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::{Accum, Mat, MatMut, MatRef, Par};

/// How the regularized normal equations `(MᵀM + λI) W = MᵀY` are solved.
///
/// ```
/// use resq::{Ridge, Solver};
/// let ridge = Ridge { solver: Solver::PseudoInverse { rcond: 1e-10 }, ..Ridge::default() };
/// assert!(ridge.validate().is_ok());
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Solver {
    /// Cholesky factorization (faer LLᵀ), O(n³/3). If the system is not numerically
    /// positive definite (a non-positive pivot, or pivots spanning more than `1/(n·ε)`),
    /// [`NormalEquations::solve`] returns [`Error::Singular`].
    Cholesky,
    /// Eigen-based pseudo-inverse of the symmetric system (the paper's eq. (8)), O(n³)
    /// with a larger constant (≈ 10× Cholesky): eigenvalues below `rcond · λ_max` are
    /// treated as zero, giving the minimum-norm solution of the normal equations.
    PseudoInverse {
        /// Relative eigenvalue cutoff, in (0, 1).
        rcond: f64,
    },
    /// Cholesky, falling back to [`Solver::PseudoInverse`] with this cutoff when the
    /// system is not positive definite. [`Readout::diagnostics`] tells which one ran.
    CholeskyOrPseudoInverse {
        /// Relative eigenvalue cutoff of the fallback, in (0, 1).
        rcond: f64,
    },
}

impl Solver {
    /// The default relative eigenvalue cutoff, `1e-12`: above the rounding noise of a
    /// Gram matrix built in f64 (≈ n·ε·λ_max), far below any eigenvalue that carries data.
    ///
    /// ```
    /// assert_eq!(resq::Solver::DEFAULT_RCOND, 1e-12);
    /// ```
    pub const DEFAULT_RCOND: f64 = 1e-12;

    /// The relative cutoff of the pseudo-inverse, if this solver can use one.
    ///
    /// ```
    /// use resq::Solver;
    /// assert_eq!(Solver::Cholesky.rcond(), None);
    /// assert_eq!(Solver::PseudoInverse { rcond: 1e-9 }.rcond(), Some(1e-9));
    /// ```
    pub fn rcond(&self) -> Option<f64> {
        match *self {
            Solver::Cholesky => None,
            Solver::PseudoInverse { rcond } | Solver::CholeskyOrPseudoInverse { rcond } => {
                Some(rcond)
            }
        }
    }
}

/// Ridge-regression configuration: minimizes `Σ w_t ‖y_t − W x_t − b‖² + λ ‖W‖²_F`.
///
/// | field | default | range | meaning |
/// |---|---|---|---|
/// | `lambda` | `1e-6` | `≥ 0`, finite | ridge penalty λ on the weights (absolute, not scaled by the sample count); `0` is plain least squares |
/// | `fit_intercept` | `true` | — | fit an unpenalized bias `b` (the paper's column of 1's in `M`) |
/// | `solver` | `CholeskyOrPseudoInverse { rcond: 1e-12 }` | `rcond ∈ (0, 1)` | how the system is solved, see [`Solver`] |
///
/// **The intercept is not penalized**: the accumulator keeps the augmented Gram matrix of
/// `[x, 1]`, and λ is added to the diagonal of the `x` block only — the intercept's
/// row/column is left out of `λI`. This is algebraically the same as centring the data.
///
/// Why this default: reservoir states are strongly collinear, so a tiny λ (negligible
/// next to Gram diagonals of O(samples · state²)) keeps the system positive definite
/// without measurably biasing the fit; the intercept is on because neither states nor
/// returns are centred; and a degenerate window (e.g. a unit that never varies) then
/// gives the minimum-norm answer instead of an error — reported in
/// [`Readout::diagnostics`].
///
/// ```
/// use resq::Ridge;
/// let ridge = Ridge { lambda: 1e-3, ..Ridge::default() };
/// ridge.validate()?;
/// assert!(Ridge { lambda: -1.0, ..ridge }.validate().is_err());
/// # Ok::<(), resq::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(try_from = "RidgeMirror"))]
pub struct Ridge {
    /// Ridge penalty λ ≥ 0 on the weights (not on the intercept).
    pub lambda: f64,
    /// Whether to fit an (unpenalized) intercept.
    pub fit_intercept: bool,
    /// How to solve the normal equations.
    pub solver: Solver,
}

impl Default for Ridge {
    /// `λ = 1e-6`, intercept, Cholesky with pseudo-inverse fallback (see the table on
    /// [`Ridge`]).
    ///
    /// ```
    /// let ridge = resq::Ridge::default();
    /// assert_eq!(ridge.lambda, 1e-6);
    /// assert!(ridge.fit_intercept);
    /// ```
    fn default() -> Self {
        Ridge {
            lambda: 1e-6,
            fit_intercept: true,
            solver: Solver::CholeskyOrPseudoInverse {
                rcond: Solver::DEFAULT_RCOND,
            },
        }
    }
}

impl Ridge {
    /// The paper's plain least squares, eq. (8): `λ = 0`, intercept (the column of 1's
    /// in `M`), Cholesky with the pseudo-inverse as fallback for a singular `MᵀM`.
    ///
    /// ```
    /// let ls = resq::Ridge::least_squares();
    /// assert_eq!(ls.lambda, 0.0);
    /// assert!(ls.fit_intercept);
    /// ```
    pub fn least_squares() -> Self {
        Ridge {
            lambda: 0.0,
            ..Ridge::default()
        }
    }

    /// Checks every field against the ranges of the table on [`Ridge`].
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `lambda` or `rcond`.
    ///
    /// ```
    /// use resq::{Ridge, Solver};
    /// assert!(Ridge::default().validate().is_ok());
    /// let bad = Ridge { solver: Solver::PseudoInverse { rcond: 0.0 }, ..Ridge::default() };
    /// assert!(bad.validate().is_err());
    /// ```
    pub fn validate(&self) -> Result<()> {
        if !(self.lambda.is_finite() && self.lambda >= 0.0) {
            return Err(Error::InvalidParameter {
                name: "lambda",
                value: self.lambda.to_string(),
                expected: "finite and >= 0",
            });
        }
        if let Some(rcond) = self.solver.rcond()
            && !(rcond > 0.0 && rcond < 1.0)
        {
            return Err(Error::InvalidParameter {
                name: "rcond",
                value: rcond.to_string(),
                expected: "in (0, 1)",
            });
        }
        Ok(())
    }
}

#[cfg(feature = "serde")]
#[derive(serde::Deserialize)]
struct RidgeMirror {
    lambda: f64,
    fit_intercept: bool,
    solver: Solver,
}

#[cfg(feature = "serde")]
impl TryFrom<RidgeMirror> for Ridge {
    type Error = Error;
    fn try_from(m: RidgeMirror) -> Result<Self> {
        let ridge = Ridge {
            lambda: m.lambda,
            fit_intercept: m.fit_intercept,
            solver: m.solver,
        };
        ridge.validate()?;
        Ok(ridge)
    }
}

/// Element types whose rows [`NormalEquations`] accumulates: `f32` and `f64` (sealed).
/// Sums are always kept in f64.
///
/// ```
/// use resq::readout::Element;
/// assert_eq!(1.5f32.to_f64(), 1.5);
/// assert!(!f64::NAN.is_finite_value());
/// ```
pub trait Element: Copy + Send + Sync + 'static + private::Sealed {
    /// Widens to f64 (exact for f32).
    fn to_f64(self) -> f64;
    /// Whether the value is neither NaN nor infinite.
    fn is_finite_value(self) -> bool {
        self.to_f64().is_finite()
    }
    /// Index of the first NaN or infinite value (vectorized scan).
    #[doc(hidden)]
    fn first_non_finite(values: &[Self]) -> Option<usize>;
    /// The values themselves if they already are f64 (then no conversion copy is made).
    #[doc(hidden)]
    fn as_f64s(values: &[Self]) -> Option<&[f64]> {
        let _ = values;
        None
    }
}
impl Element for f32 {
    fn to_f64(self) -> f64 {
        self as f64
    }
    fn first_non_finite(values: &[Self]) -> Option<usize> {
        crate::simd::first_non_finite_f32(values)
    }
}
impl Element for f64 {
    fn to_f64(self) -> f64 {
        self
    }
    fn as_f64s(values: &[Self]) -> Option<&[f64]> {
        Some(values)
    }
    fn first_non_finite(values: &[Self]) -> Option<usize> {
        crate::simd::first_non_finite_f64(values)
    }
}
mod private {
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for f64 {}
}

/// [`Error::InvalidParameter`] unless both sizes are at least 1.
fn check_sizes(n_features: usize, n_outputs: usize) -> Result<()> {
    for (name, value) in [("n_features", n_features), ("n_outputs", n_outputs)] {
        if value == 0 {
            return Err(Error::InvalidParameter {
                name,
                value: value.to_string(),
                expected: ">= 1",
            });
        }
    }
    Ok(())
}

/// Error-free sum: `a + b = s + e` exactly (Knuth's TwoSum, no magnitude precondition).
#[inline(always)]
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

/// A vector of double-double running sums `hi + lo` (`|lo| ≤ ulp(hi)/2`).
///
/// Adding `t` costs two TwoSums; the value is exact up to ≈ ε²·|sum| per operation, so
/// removing exactly what was added returns to the same value (up to ε² residue).
#[derive(Debug, Clone, PartialEq)]
struct CompensatedSums {
    hi: Vec<f64>,
    lo: Vec<f64>,
}

impl CompensatedSums {
    fn zeros(len: usize) -> Self {
        CompensatedSums {
            hi: vec![0.0; len],
            lo: vec![0.0; len],
        }
    }

    fn clear(&mut self) {
        self.hi.fill(0.0);
        self.lo.fill(0.0);
    }

    /// Adds `sign · values` to the sums at `offset..offset + values.len()`.
    /// `sign` is ±1, so the negation is exact.
    #[inline]
    fn fold(&mut self, offset: usize, values: &[f64], sign: f64) {
        let hi = &mut self.hi[offset..offset + values.len()];
        let lo = &mut self.lo[offset..offset + values.len()];
        for ((h, l), &v) in hi.iter_mut().zip(lo.iter_mut()).zip(values) {
            let (s, e) = two_sum(*h, sign * v);
            let (s2, e2) = two_sum(s, *l + e);
            *h = s2;
            *l = e2;
        }
    }

    /// Adds `sign · values` to `kept` (plain f64) and the change of `kept` to the sums,
    /// exactly: the sums then still hold `kept`'s rounded entries, to ε².
    #[inline]
    fn fold_through(&mut self, offset: usize, kept: &mut [f64], values: &[f64], sign: f64) {
        let hi = &mut self.hi[offset..offset + values.len()];
        let lo = &mut self.lo[offset..offset + values.len()];
        for (((h, l), k), &v) in hi.iter_mut().zip(lo.iter_mut()).zip(kept).zip(values) {
            let old = *k;
            *k = old + sign * v;
            for t in [*k, -old] {
                let (s, e) = two_sum(*h, t);
                let (s2, e2) = two_sum(s, *l + e);
                *h = s2;
                *l = e2;
            }
        }
    }

    /// Adds another double-double vector's entries (`hi` and `lo` separately).
    fn fold_compensated(&mut self, offset: usize, other: &CompensatedSums, len: usize) {
        self.fold(offset, &other.hi[offset..offset + len], 1.0);
        self.fold(offset, &other.lo[offset..offset + len], 1.0);
    }

    #[inline]
    fn value(&self, i: usize) -> f64 {
        self.hi[i] + self.lo[i]
    }
}

/// Reusable buffers for batch updates (not part of the accumulator's value).
#[derive(Debug, Clone, Default)]
struct Workspace {
    /// A chunk of f32 rows widened to f64: a column-major `n × k` matrix.
    packed: Vec<f64>,
    /// The chunk with column `t` scaled by `w_t` (weighted updates only).
    packed_weighted: Vec<f64>,
    /// `Xᵀ W [Y, 1]`, column-major `n × (n_outputs + 1)`, summed over the chunks.
    cross: Vec<f64>,
    /// The batch's own Gram matrix (lower triangle), `(n+1) × (n+1)` column-major.
    gram: Vec<f64>,
    /// The batch's `MᵀY`, `(n+1) × n_outputs` column-major.
    rhs: Vec<f64>,
    /// `Σ w_t` over the batch (or part).
    weight_sum: f64,
    /// `Σ w_t y_t` per output.
    target_sums: Vec<f64>,
}

/// Rows per matmul chunk: bounds the packed buffer to ≈ 6.6 MB at n = 400 while keeping
/// each product large enough for full gemm efficiency.
const CHUNK_ROWS: usize = 2048;

/// Fewest rows a thread of a multithreaded batch update takes (smaller batches use fewer
/// threads): below it, starting a thread costs more than it saves.
const MIN_PART_ROWS: usize = 256;

/// Streaming normal equations of a linear least-squares problem: running sums of the
/// augmented Gram matrix `MᵀM` (lower triangle only) and of `MᵀY`, with
/// `M = [x_t, 1]` row-wise, in f64. Memory O((n+1)² + (n+1)·n_o) however many samples
/// stream through.
///
/// The `1` column means the sums the intercept needs (`Σ w_t`, `Σ w_t x_t`, `Σ w_t y_t`)
/// are always kept, so [`Ridge::fit_intercept`] is chosen at [`solve`](Self::solve) time.
///
/// **Costs.** A batch of k rows costs O(k·(n+1)²/2) flops, done by one triangular faer
/// matmul per chunk of ≤ 2048 rows (only the lower triangle is computed), plus O((n+1)²)
/// to fold the batch into the running sums. A single [`add`](Self::add) is O(n²).
/// [`solve`](Self::solve) is O(n³) (Cholesky: n³/3).
///
/// **Drift policy (add/remove for ever).** Each batch's own Gram matrix and `MᵀY` are
/// computed by matmul in plain f64 and then folded into the running sums with
/// compensated (double-double, TwoSum) summation, so the running sums carry no
/// accumulated rounding of their own: their error stays at ≈ ε² relative per
/// operation, i.e. it cannot grow over any practical run. The only other rounding is
/// each batch's matmul error (≈ k·ε relative to that batch); faer's sequential matmul is
/// deterministic, so removing a batch with the **same rows in the same grouping** as it
/// was added cancels that error exactly and the window's sums are those of a fresh
/// accumulation; keeping each batch's [`BatchSums`] guarantees that, and makes the
/// removal O((n+1)²). Removing in a different grouping leaves a per-batch residue that adds
/// up like a random walk (≈ √batches · k · ε). Finally, when the sample count returns to
/// zero the sums are reset to exact zeros.
///
/// **Bad input** (wrong lengths, NaN/∞, negative weights, removing more samples than
/// were added, finite values so large that the sums would overflow) returns a typed
/// [`Error`] and leaves the accumulator unchanged: every check runs before anything is
/// mutated.
///
/// ```
/// use resq::{NormalEquations, Ridge};
/// let mut eq = NormalEquations::new(3, 1)?;
/// // A batch of 2 rows, row-major, f32 states (sums are still f64).
/// let xs: [f32; 6] = [1.0, 0.0, 2.0, 0.5, 1.0, -1.0];
/// eq.add_batch(&xs, &[1.0, 2.0])?;
/// eq.remove_batch(&xs[3..], &[2.0])?; // the window slides
/// assert_eq!(eq.samples(), 1);
/// # Ok::<(), resq::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct NormalEquations {
    n_features: usize,
    n_outputs: usize,
    samples: usize,
    /// Augmented Gram matrix, `(n+1) × (n+1)` column-major, lower triangle used.
    gram: CompensatedSums,
    /// Augmented `MᵀY`, `(n+1) × n_outputs` column-major.
    rhs: CompensatedSums,
    work: Workspace,
    /// Workspaces of the extra threads of a multithreaded batch update.
    extra_work: Vec<Workspace>,
    /// Threads of each batch product (1 = sequential, the default).
    threads: usize,
}

/// Which rows a batch update takes, validated.
struct Batch<'a, T> {
    xs: &'a [T],
    ys: &'a [f64],
    weights: Option<&'a [f64]>,
    rows: usize,
}

impl NormalEquations {
    /// An empty accumulator for `n_features` inputs and `n_outputs` outputs.
    /// Allocates O((n+1)²).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] if either size is 0.
    ///
    /// ```
    /// let eq = resq::NormalEquations::new(400, 1)?;
    /// assert_eq!((eq.n_features(), eq.n_outputs(), eq.samples()), (400, 1, 0));
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn new(n_features: usize, n_outputs: usize) -> Result<Self> {
        check_sizes(n_features, n_outputs)?;
        let m = n_features + 1;
        Ok(NormalEquations {
            n_features,
            n_outputs,
            samples: 0,
            gram: CompensatedSums::zeros(m * m),
            rhs: CompensatedSums::zeros(m * n_outputs),
            work: Workspace::default(),
            extra_work: Vec::new(),
            threads: 1,
        })
    }

    /// Sets how many threads each batch product may use (default 1). A batch of k rows is
    /// split into `min(threads, k / 256)` contiguous parts, each summed sequentially on
    /// rayon's global pool into its own buffers (≈ 1.3 MB at n = 400, plus ≈ 6.6 MB for
    /// f32 or weighted rows) and then added up:
    /// on 2 idle cores, 50 000 rows took 0.52× and a 1 500-row slide 0.62× the
    /// single-thread time. Keep 1 when the cores are busy with other work (e.g. several
    /// runs of an experiment in parallel). For a given thread count the results are the
    /// same bits every time; across thread counts they agree up to rounding (the parts
    /// are summed separately).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] if `threads` is 0.
    ///
    /// ```
    /// let eq = resq::NormalEquations::new(4, 1)?.with_threads(2)?;
    /// assert_eq!(eq.threads(), 2);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn with_threads(mut self, threads: usize) -> Result<Self> {
        if threads == 0 {
            return Err(Error::InvalidParameter {
                name: "threads",
                value: "0".into(),
                expected: "at least 1",
            });
        }
        self.threads = threads;
        Ok(self)
    }

    /// Threads each batch product may use.
    ///
    /// ```
    /// assert_eq!(resq::NormalEquations::new(4, 1)?.threads(), 1);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Number of features (inputs) n.
    ///
    /// ```
    /// assert_eq!(resq::NormalEquations::new(4, 2)?.n_features(), 4);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn n_features(&self) -> usize {
        self.n_features
    }

    /// Number of outputs n_o.
    ///
    /// ```
    /// assert_eq!(resq::NormalEquations::new(4, 2)?.n_outputs(), 2);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn n_outputs(&self) -> usize {
        self.n_outputs
    }

    /// Number of samples currently accumulated (added minus removed).
    ///
    /// ```
    /// let mut eq = resq::NormalEquations::new(1, 1)?;
    /// eq.add(&[1.0], &[2.0])?;
    /// assert_eq!(eq.samples(), 1);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// Sum of the sample weights currently accumulated (equals [`samples`](Self::samples)
    /// when no weights were given).
    ///
    /// ```
    /// let mut eq = resq::NormalEquations::new(1, 1)?;
    /// eq.add_weighted(&[1.0], &[2.0], 0.25)?;
    /// assert_eq!(eq.total_weight(), 0.25);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn total_weight(&self) -> f64 {
        let m = self.n_features + 1;
        self.gram.value(m * m - 1)
    }

    /// Adds one sample `(x, y)` with weight 1. O(n²).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] for wrong lengths, [`Error::NotFinite`] for NaN/∞;
    /// the accumulator is then unchanged.
    ///
    /// ```
    /// let mut eq = resq::NormalEquations::new(2, 1)?;
    /// eq.add(&[0.5, -1.0], &[3.0])?;
    /// assert!(eq.add(&[0.5], &[3.0]).is_err());
    /// assert_eq!(eq.samples(), 1);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn add(&mut self, x: &[f64], y: &[f64]) -> Result<()> {
        self.update(x, y, None, 1.0)
    }

    /// Adds one sample with weight `weight` (a weight of 2 counts like the sample twice,
    /// but [`samples`](Self::samples) grows by 1). O(n²).
    ///
    /// # Errors
    /// As [`add`](Self::add), plus [`Error::InvalidParameter`] if `weight` is not finite
    /// and > 0.
    ///
    /// ```
    /// let mut eq = resq::NormalEquations::new(1, 1)?;
    /// eq.add_weighted(&[1.0], &[1.0], 2.0)?;
    /// assert!(eq.add_weighted(&[1.0], &[1.0], -1.0).is_err());
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn add_weighted(&mut self, x: &[f64], y: &[f64], weight: f64) -> Result<()> {
        self.update(x, y, Some(&[weight]), 1.0)
    }

    /// Removes one sample previously added with [`add`](Self::add) (or in a batch).
    /// O(n²).
    ///
    /// # Errors
    /// As [`add`](Self::add), plus [`Error::NotEnoughSamples`] if the accumulator is
    /// empty; the accumulator is then unchanged.
    ///
    /// ```
    /// let mut eq = resq::NormalEquations::new(1, 1)?;
    /// eq.add(&[1.0], &[1.0])?;
    /// eq.remove(&[1.0], &[1.0])?;
    /// assert!(eq.remove(&[1.0], &[1.0]).is_err());
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn remove(&mut self, x: &[f64], y: &[f64]) -> Result<()> {
        self.update(x, y, None, -1.0)
    }

    /// Removes one sample previously added with weight `weight`. O(n²).
    ///
    /// # Errors
    /// As [`remove`](Self::remove), plus [`Error::InvalidParameter`] if `weight` is not
    /// finite and > 0, or exceeds the accumulated total weight.
    ///
    /// ```
    /// let mut eq = resq::NormalEquations::new(1, 1)?;
    /// eq.add_weighted(&[1.0], &[1.0], 0.5)?;
    /// eq.remove_weighted(&[1.0], &[1.0], 0.5)?;
    /// assert_eq!(eq.total_weight(), 0.0);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn remove_weighted(&mut self, x: &[f64], y: &[f64], weight: f64) -> Result<()> {
        self.update(x, y, Some(&[weight]), -1.0)
    }

    /// Adds k samples: `xs` row-major k × n_features (f32 or f64), `ys` row-major
    /// k × n_outputs. One rank-k triangular matmul per chunk of ≤ 2048 rows,
    /// O(k·(n+1)²/2) flops, sums in f64.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] if `xs.len()` is not a multiple of n_features or `ys`
    /// does not have k × n_outputs values; [`Error::NotFinite`] for NaN/∞ (index into
    /// the slice that holds it), or for finite values so large that the batch's sums
    /// overflow (`what` says so). The accumulator is then unchanged.
    ///
    /// ```
    /// let mut eq = resq::NormalEquations::new(2, 1)?;
    /// eq.add_batch(&[1.0f32, 2.0, 3.0, 4.0], &[1.0, 0.0])?;
    /// assert_eq!(eq.samples(), 2);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn add_batch<T: Element>(&mut self, xs: &[T], ys: &[f64]) -> Result<()> {
        self.change(xs, ys, None, 1.0)
    }

    /// Adds k weighted samples (`weights` has k finite values > 0). Cost as
    /// [`add_batch`](Self::add_batch).
    ///
    /// # Errors
    /// As [`add_batch`](Self::add_batch), plus [`Error::DimensionMismatch`] /
    /// [`Error::InvalidParameter`] for the weights.
    ///
    /// ```
    /// let mut eq = resq::NormalEquations::new(1, 1)?;
    /// eq.add_batch_weighted(&[1.0, 2.0], &[1.0, 2.0], &[0.5, 1.5])?;
    /// assert_eq!(eq.total_weight(), 2.0);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn add_batch_weighted<T: Element>(
        &mut self,
        xs: &[T],
        ys: &[f64],
        weights: &[f64],
    ) -> Result<()> {
        self.change(xs, ys, Some(weights), 1.0)
    }

    /// Removes k samples previously added (same layout as [`add_batch`](Self::add_batch)).
    /// Removing the same rows in the same batches as they were added cancels exactly
    /// (see the drift policy on [`NormalEquations`]). Cost as `add_batch`.
    ///
    /// # Errors
    /// As [`add_batch`](Self::add_batch), plus [`Error::NotEnoughSamples`] if k exceeds
    /// [`samples`](Self::samples); the accumulator is then unchanged.
    ///
    /// ```
    /// let mut eq = resq::NormalEquations::new(1, 1)?;
    /// eq.add_batch(&[1.0, 2.0], &[1.0, 2.0])?;
    /// eq.remove_batch(&[1.0, 2.0], &[1.0, 2.0])?;
    /// assert_eq!(eq.samples(), 0);
    /// assert!(eq.remove_batch(&[1.0], &[1.0]).is_err());
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn remove_batch<T: Element>(&mut self, xs: &[T], ys: &[f64]) -> Result<()> {
        self.change(xs, ys, None, -1.0)
    }

    /// Removes k weighted samples previously added with these weights.
    ///
    /// # Errors
    /// As [`remove_batch`](Self::remove_batch) and
    /// [`add_batch_weighted`](Self::add_batch_weighted).
    ///
    /// ```
    /// let mut eq = resq::NormalEquations::new(1, 1)?;
    /// eq.add_batch_weighted(&[1.0, 2.0], &[1.0, 2.0], &[0.5, 1.5])?;
    /// eq.remove_batch_weighted(&[2.0], &[2.0], &[1.5])?;
    /// assert_eq!(eq.total_weight(), 0.5);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn remove_batch_weighted<T: Element>(
        &mut self,
        xs: &[T],
        ys: &[f64],
        weights: &[f64],
    ) -> Result<()> {
        self.change(xs, ys, Some(weights), -1.0)
    }

    /// Adds everything accumulated in `other` (e.g. built on another thread). O(n²).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] if the sizes differ, [`Error::NotFinite`] if the sums
    /// would overflow; `self` is then unchanged.
    ///
    /// ```
    /// let mut a = resq::NormalEquations::new(1, 1)?;
    /// let mut b = resq::NormalEquations::new(1, 1)?;
    /// a.add(&[1.0], &[1.0])?;
    /// b.add(&[2.0], &[2.0])?;
    /// a.merge(&b)?;
    /// assert_eq!(a.samples(), 2);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn merge(&mut self, other: &NormalEquations) -> Result<()> {
        check_len("merged n_features", self.n_features, other.n_features)?;
        check_len("merged n_outputs", self.n_outputs, other.n_outputs)?;
        let m = self.n_features + 1;
        self.check_fold_is_finite(|i| other.gram.value(i), |i| other.rhs.value(i), 1.0)?;
        for j in 0..m {
            self.gram.fold_compensated(j * m + j, &other.gram, m - j);
        }
        let len = self.rhs.hi.len();
        self.rhs.fold_compensated(0, &other.rhs, len);
        self.samples += other.samples;
        Ok(())
    }

    /// Forgets every sample (the sizes are kept). O(n²).
    ///
    /// ```
    /// let mut eq = resq::NormalEquations::new(1, 1)?;
    /// eq.add(&[1.0], &[1.0])?;
    /// eq.clear();
    /// assert_eq!(eq.samples(), 0);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn clear(&mut self) {
        self.samples = 0;
        self.gram.clear();
        self.rhs.clear();
    }

    /// Entry `(i, j)` of the accumulated augmented Gram matrix `Σ w_t m_t m_tᵀ`,
    /// `m_t = [x_t, 1]`, so indices run to `n_features` inclusive (symmetric).
    ///
    /// # Panics
    /// If `i` or `j` exceeds `n_features`.
    ///
    /// ```
    /// let mut eq = resq::NormalEquations::new(1, 1)?;
    /// eq.add(&[3.0], &[1.0])?;
    /// assert_eq!(eq.gram(0, 0), 9.0);
    /// assert_eq!(eq.gram(0, 1), 3.0); // Σ x
    /// assert_eq!(eq.gram(1, 1), 1.0); // Σ w
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn gram(&self, i: usize, j: usize) -> f64 {
        let m = self.n_features + 1;
        assert!(
            i < m && j < m,
            "gram index ({i}, {j}) out of range for size {m}"
        );
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        self.gram.value(j * m + i)
    }

    /// Entry `(i, o)` of the accumulated augmented `MᵀY` (`i = n_features` is `Σ w y`).
    ///
    /// # Panics
    /// If `i > n_features` or `o ≥ n_outputs`.
    ///
    /// ```
    /// let mut eq = resq::NormalEquations::new(1, 1)?;
    /// eq.add(&[3.0], &[2.0])?;
    /// assert_eq!(eq.cross(0, 0), 6.0);
    /// assert_eq!(eq.cross(1, 0), 2.0);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn cross(&self, i: usize, o: usize) -> f64 {
        let m = self.n_features + 1;
        assert!(
            i < m && o < self.n_outputs,
            "cross index ({i}, {o}) out of range"
        );
        self.rhs.value(o * m + i)
    }

    fn update(&mut self, x: &[f64], y: &[f64], weight: Option<&[f64]>, sign: f64) -> Result<()> {
        check_len("state", self.n_features, x.len())?;
        check_len("target", self.n_outputs, y.len())?;
        self.change(x, y, weight, sign)
    }

    /// Validates, then adds (`sign` = +1) or removes (−1) the rows; the states are
    /// checked as they are computed, before the sums change.
    fn change<T: Element>(
        &mut self,
        xs: &[T],
        ys: &[f64],
        weights: Option<&[f64]>,
        sign: f64,
    ) -> Result<()> {
        let batch = self.check_batch(xs, ys, weights)?;
        if sign < 0.0 {
            self.check_removable(&batch)?;
        }
        self.apply(batch, sign)
    }

    fn check_batch<'a, T: Element>(
        &self,
        xs: &'a [T],
        ys: &'a [f64],
        weights: Option<&'a [f64]>,
    ) -> Result<Batch<'a, T>> {
        let rows = xs.len() / self.n_features;
        check_len("states", rows * self.n_features, xs.len())?;
        check_len("targets", rows * self.n_outputs, ys.len())?;
        // States are checked after the products, through the Gram diagonal (no extra
        // pass over memory); nothing is mutated before that.
        check_finite("targets", ys)?;
        if let Some(w) = weights {
            check_len("weights", rows, w.len())?;
            if let Some(&bad) = w.iter().find(|w| !(w.is_finite() && **w > 0.0)) {
                return Err(Error::InvalidParameter {
                    name: "weight",
                    value: bad.to_string(),
                    expected: "finite and > 0",
                });
            }
        }
        Ok(Batch {
            xs,
            ys,
            weights,
            rows,
        })
    }

    fn check_removable<T>(&self, batch: &Batch<'_, T>) -> Result<()> {
        if batch.rows > self.samples {
            return Err(Error::NotEnoughSamples {
                what: "remove",
                needed: batch.rows,
                available: self.samples,
            });
        }
        if let Some(w) = batch.weights {
            let removed: f64 = w.iter().sum();
            let total = self.total_weight();
            // Tolerance: the removed weights were added in some other order.
            if removed > total * (1.0 + 1e-12) + f64::MIN_POSITIVE {
                return Err(Error::InvalidParameter {
                    name: "weight",
                    value: removed.to_string(),
                    expected: "a removed total weight <= the accumulated total weight",
                });
            }
        }
        Ok(())
    }

    /// Folds a validated batch into the sums (`sign` = +1 add, −1 remove).
    ///
    /// # Errors
    /// [`Error::NotFinite`] for a NaN/∞ state; the sums are then unchanged.
    fn apply<T: Element>(&mut self, batch: Batch<'_, T>, sign: f64) -> Result<()> {
        if batch.rows == 0 {
            return Ok(());
        }
        self.compute_batch(&batch)?;
        self.check_fold_is_finite(|i| self.work.gram[i], |i| self.work.rhs[i], sign)?;
        let work = std::mem::take(&mut self.work);
        self.fold_sums(&work.gram, &work.rhs, batch.rows, sign);
        self.work = work;
        Ok(())
    }

    /// Computes a validated, non-empty batch's own Gram matrix (lower triangle) and
    /// `MᵀY` into `self.work.gram` / `self.work.rhs`.
    ///
    /// With `threads > 1` the rows are split into that many contiguous parts (of at least
    /// [`MIN_PART_ROWS`]), each summed sequentially by its own thread into its own
    /// workspace, then added up: no synchronization inside the products, and for a given
    /// thread count the same bits every time.
    fn compute_batch<T: Element>(&mut self, batch: &Batch<'_, T>) -> Result<()> {
        let (n, n_o) = (self.n_features, self.n_outputs);
        let m = n + 1;
        let parts = self.threads.min(batch.rows / MIN_PART_ROWS).max(1);
        let bounds = |p: usize| p * batch.rows / parts;
        let part = |p: usize| Part {
            first_row: bounds(p),
            xs: &batch.xs[bounds(p) * n..bounds(p + 1) * n],
            ys: &batch.ys[bounds(p) * n_o..bounds(p + 1) * n_o],
            weights: batch.weights.map(|w| &w[bounds(p)..bounds(p + 1)]),
        };
        if parts == 1 {
            sum_part(&mut self.work, n, n_o, &part(0))?;
        } else {
            use rayon::prelude::*;
            self.extra_work.resize_with(parts - 1, Workspace::default);
            let mut jobs: Vec<(&mut Workspace, Part<'_, T>)> = std::iter::once(&mut self.work)
                .chain(self.extra_work.iter_mut())
                .enumerate()
                .map(|(p, work)| (work, part(p)))
                .collect();
            // rayon's pool: its threads persist (and so do their faer scratch buffers);
            // a fresh thread per batch was measured up to 1.8× slower at 1 500 rows.
            let results: Vec<Result<()>> = jobs
                .par_iter_mut()
                .map(|(work, part)| sum_part(work, n, n_o, part))
                .collect();
            // The first bad row in batch order, whichever thread saw it.
            results.into_iter().collect::<Result<Vec<()>>>()?;
            for other in &self.extra_work {
                for j in 0..n {
                    let col = j * m + j..j * m + n;
                    for (dst, &src) in self.work.gram[col.clone()].iter_mut().zip(&other.gram[col])
                    {
                        *dst += src;
                    }
                }
                for (dst, &src) in self.work.cross.iter_mut().zip(&other.cross) {
                    *dst += src;
                }
                self.work.weight_sum += other.weight_sum;
                for (dst, &src) in self.work.target_sums.iter_mut().zip(&other.target_sums) {
                    *dst += src;
                }
            }
        }
        // Assemble the augmented sums: row n of the Gram matrix and of MᵀY.
        let work = &mut self.work;
        work.rhs.resize(m * n_o, 0.0);
        let (cross, gram, rhs) = (&work.cross, &mut work.gram, &mut work.rhs);
        for j in 0..n {
            gram[j * m + n] = cross[n_o * n + j];
        }
        gram[n * m + n] = work.weight_sum;
        for o in 0..n_o {
            rhs[o * m..o * m + n].copy_from_slice(&cross[o * n..(o + 1) * n]);
            rhs[o * m + n] = work.target_sums[o];
        }
        // Every state and target is finite here, but finite values can still overflow:
        // in a square, a state × target product, or the sum of the parts.
        if let Some(index) = first_bad_sum(
            m,
            rhs.len(),
            |i| gram[i].is_finite(),
            |i| rhs[i].is_finite(),
        ) {
            return Err(Error::NotFinite {
                what: "batch sums (finite values overflow; index into the Gram matrix, then MᵀY)",
                index,
            });
        }
        Ok(())
    }

    /// Folds a batch's Gram (lower triangle, column-major) and `MᵀY` into the running
    /// sums with compensation, and updates the sample count.
    fn fold_sums(&mut self, gram: &[f64], rhs: &[f64], rows: usize, sign: f64) {
        let m = self.n_features + 1;
        for j in 0..m {
            let col = j * m + j..(j + 1) * m;
            self.gram.fold(j * m + j, &gram[col], sign);
        }
        self.rhs.fold(0, rhs, sign);
        if sign > 0.0 {
            self.samples += rows;
        } else {
            self.samples -= rows;
            if self.samples == 0 {
                // Nothing left: drop any residue instead of carrying it.
                self.clear();
            }
        }
    }

    /// Computes the sums of a batch once (validated, O(k·(n+1)²/2)) without adding
    /// them, so a sliding window can keep them and later add or remove the batch in
    /// O((n+1)²) with [`add_sums`](Self::add_sums) / [`remove_sums`](Self::remove_sums).
    /// Removing the kept sums cancels the batch up to the double-double rounding of the
    /// running sums (≈ ε² relative), with no matmul error left over. Memory per batch:
    /// (n+1)² + (n+1)·n_o f64 (≈ 1.3 MB at n = 400).
    ///
    /// # Errors
    /// As [`add_batch`](Self::add_batch); the accumulator is unchanged either way.
    ///
    /// ```
    /// let mut eq = resq::NormalEquations::new(2, 1)?;
    /// let sums = eq.batch_sums(&[1.0f32, 2.0, 3.0, 4.0], &[1.0, 0.0])?;
    /// assert_eq!((sums.rows(), eq.samples()), (2, 0));
    /// eq.add_sums(&sums)?;
    /// eq.remove_sums(&sums)?;
    /// assert_eq!(eq.samples(), 0);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn batch_sums<T: Element>(&mut self, xs: &[T], ys: &[f64]) -> Result<BatchSums> {
        let batch = self.check_batch(xs, ys, None)?;
        let m = self.n_features + 1;
        let (gram, rhs) = if batch.rows == 0 {
            (vec![0.0; m * m], vec![0.0; m * self.n_outputs])
        } else {
            self.compute_batch(&batch)?;
            // Hand the buffers over instead of copying them.
            (
                std::mem::take(&mut self.work.gram),
                std::mem::take(&mut self.work.rhs),
            )
        };
        Ok(BatchSums {
            n_features: self.n_features,
            n_outputs: self.n_outputs,
            rows: batch.rows,
            gram,
            rhs,
        })
    }

    /// Adds a batch from its precomputed sums. O((n+1)²).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] if the sums were computed for other sizes,
    /// [`Error::NotFinite`] if the running sums would overflow; the accumulator is then
    /// unchanged.
    ///
    /// ```
    /// let mut eq = resq::NormalEquations::new(1, 1)?;
    /// let sums = eq.batch_sums(&[2.0], &[1.0])?;
    /// eq.add_sums(&sums)?;
    /// assert_eq!(eq.gram(0, 0), 4.0);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn add_sums(&mut self, sums: &BatchSums) -> Result<()> {
        self.check_sums(sums)?;
        self.check_fold_is_finite(|i| sums.gram[i], |i| sums.rhs[i], 1.0)?;
        self.fold_sums(&sums.gram, &sums.rhs, sums.rows, 1.0);
        Ok(())
    }

    /// Removes a batch from its precomputed sums (the same ones that were added).
    /// O((n+1)²).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] for other sizes, [`Error::NotEnoughSamples`] if the
    /// batch has more rows than are accumulated; the accumulator is then unchanged.
    ///
    /// ```
    /// let mut eq = resq::NormalEquations::new(1, 1)?;
    /// let sums = eq.batch_sums(&[2.0], &[1.0])?;
    /// assert!(eq.remove_sums(&sums).is_err()); // never added
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn remove_sums(&mut self, sums: &BatchSums) -> Result<()> {
        self.check_sums(sums)?;
        if sums.rows > self.samples {
            return Err(Error::NotEnoughSamples {
                what: "remove",
                needed: sums.rows,
                available: self.samples,
            });
        }
        self.check_fold_is_finite(|i| sums.gram[i], |i| sums.rhs[i], -1.0)?;
        self.fold_sums(&sums.gram, &sums.rhs, sums.rows, -1.0);
        Ok(())
    }

    /// Checks that folding `sign ·` (gram, rhs) keeps the running sums finite: their
    /// Gram diagonal (which bounds every other Gram entry) and `MᵀY`. O(n · n_o).
    ///
    /// # Errors
    /// [`Error::NotFinite`] naming the running sums (index into the Gram matrix, then
    /// `MᵀY`); nothing is changed.
    fn check_fold_is_finite(
        &self,
        gram: impl Fn(usize) -> f64,
        rhs: impl Fn(usize) -> f64,
        sign: f64,
    ) -> Result<()> {
        let m = self.n_features + 1;
        let bad = first_bad_sum(
            m,
            m * self.n_outputs,
            |i| (self.gram.value(i) + sign * gram(i)).is_finite(),
            |i| (self.rhs.value(i) + sign * rhs(i)).is_finite(),
        );
        match bad {
            Some(index) => Err(Error::NotFinite {
                what: "running sums (they would overflow; index into the Gram matrix, then MᵀY)",
                index,
            }),
            None => Ok(()),
        }
    }

    /// Adds (`sign = 1`) or removes (`sign = −1`) a batch both here and in `kept`, the
    /// kept sums of a group of batches that this accumulator holds: what is folded in is
    /// the change of `kept`'s rounded entries, so that removing `kept` later still cancels
    /// to ε². O((n+1)²).
    pub(crate) fn fold_through_kept(
        &mut self,
        kept: &mut BatchSums,
        sums: &BatchSums,
        sign: f64,
    ) -> Result<()> {
        self.check_sums(kept)?;
        self.check_sums(sums)?;
        if sign < 0.0 && sums.rows > kept.rows {
            return Err(Error::NotEnoughSamples {
                what: "remove",
                needed: sums.rows,
                available: kept.rows,
            });
        }
        self.check_fold_is_finite(|i| sums.gram[i], |i| sums.rhs[i], sign)?;
        let m = self.n_features + 1;
        for j in 0..m {
            let col = j * m + j..(j + 1) * m;
            self.gram.fold_through(
                j * m + j,
                &mut kept.gram[col.clone()],
                &sums.gram[col],
                sign,
            );
        }
        self.rhs.fold_through(0, &mut kept.rhs, &sums.rhs, sign);
        if sign > 0.0 {
            kept.rows += sums.rows;
            self.samples += sums.rows;
        } else {
            kept.rows -= sums.rows;
            self.samples -= sums.rows;
        }
        Ok(())
    }

    fn check_sums(&self, sums: &BatchSums) -> Result<()> {
        check_len("batch sums n_features", self.n_features, sums.n_features)?;
        check_len("batch sums n_outputs", self.n_outputs, sums.n_outputs)
    }

    /// Solves the (regularized) normal equations and returns the fitted readout.
    /// O((n+1)³): Cholesky ≈ (n+1)³/3 flops (≈ 1 ms at n = 400); the pseudo-inverse and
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
    /// let chol = Ridge { lambda: 0.0, fit_intercept: false, solver: Solver::Cholesky };
    /// assert!(matches!(eq.solve(&chol), Err(Error::Singular { rank: 1, .. })));
    /// let pinv = Ridge { solver: Solver::PseudoInverse { rcond: 1e-12 }, ..chol };
    /// let r = eq.solve(&pinv)?; // minimum norm: weight split evenly
    /// assert!((r.weights()[0] - 0.5).abs() < 1e-12 && (r.weights()[1] - 0.5).abs() < 1e-12);
    /// assert_eq!(r.diagnostics().rank, 1);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn solve(&self, ridge: &Ridge) -> Result<Readout> {
        ridge.validate()?;
        if self.samples == 0 {
            return Err(Error::NotEnoughSamples {
                what: "solve",
                needed: 1,
                available: 0,
            });
        }
        let (a, b) = self.system(ridge);
        let (x, rank, condition, used) = match ridge.solver {
            Solver::Cholesky => match cholesky_solve(&a, &b) {
                Some((x, cond)) => (x, a.nrows(), cond, SolverUsed::Cholesky),
                None => return Err(singular_error(&a, ridge.lambda)),
            },
            Solver::PseudoInverse { rcond } => {
                let (x, rank, cond) = pseudo_inverse_solve(&a, &b, rcond);
                (x, rank, cond, SolverUsed::PseudoInverse)
            }
            Solver::CholeskyOrPseudoInverse { rcond } => match cholesky_solve(&a, &b) {
                Some((x, cond)) => (x, a.nrows(), cond, SolverUsed::Cholesky),
                None => {
                    let (x, rank, cond) = pseudo_inverse_solve(&a, &b, rcond);
                    (x, rank, cond, SolverUsed::PseudoInverse)
                }
            },
        };
        let n = self.n_features;
        let n_o = self.n_outputs;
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
            total_weight: self.total_weight(),
            rank,
            condition_estimate: condition,
            solver_used: used,
        };
        Readout::from_parts(n, n_o, weights, intercept, diagnostics)
    }

    /// The system `(A, B)` to solve: the Gram block (with the intercept row/column when
    /// fitting one) plus λ on the diagonal of the feature block only.
    fn system(&self, ridge: &Ridge) -> (Mat<f64>, Mat<f64>) {
        let m = self.n_features + 1;
        let size = if ridge.fit_intercept {
            m
        } else {
            self.n_features
        };
        let mut a = Mat::<f64>::zeros(size, size);
        for j in 0..size {
            for i in j..size {
                a[(i, j)] = self.gram.value(j * m + i);
            }
        }
        for i in 0..self.n_features {
            a[(i, i)] += ridge.lambda;
        }
        let b = Mat::from_fn(size, self.n_outputs, |i, o| self.rhs.value(o * m + i));
        (a, b)
    }
}

/// The first entry for which a check fails, among the Gram diagonal (which bounds every
/// other Gram entry) and then every `MᵀY` entry: its index into the Gram matrix, then
/// past it into `MᵀY` (`m · m + i`).
fn first_bad_sum(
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

/// Widens row-major f32 (or other) rows to f64, in the same layout.
fn widen<T: Element>(out: &mut Vec<f64>, xs: &[T]) {
    out.clear();
    out.extend(xs.iter().map(|v| v.to_f64()));
}

/// Rows of a batch summed by one thread.
struct Part<'a, T> {
    /// Index of the part's first row in the batch (for error positions).
    first_row: usize,
    xs: &'a [T],
    ys: &'a [f64],
    weights: Option<&'a [f64]>,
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
fn sum_part<T: Element>(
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
fn scale_rows(out: &mut Vec<f64>, rows: &[f64], n: usize, w: &[f64]) {
    out.clear();
    for (row, &wt) in rows.chunks_exact(n).zip(w) {
        out.extend(row.iter().map(|&v| v * wt));
    }
}

/// Cholesky factor-and-solve with `Par::Seq`. `None` if the matrix is not numerically
/// positive definite: a non-positive pivot, or squared pivots spanning more than
/// `1/(size·ε)` (the smallest is then indistinguishable from rounding noise).
/// Returns the solution and the pivot-based condition estimate (a lower bound).
fn cholesky_solve(a: &Mat<f64>, b: &Mat<f64>) -> Option<(Mat<f64>, f64)> {
    use faer::linalg::cholesky::llt;
    let size = a.nrows();
    let mut l = a.clone();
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
    let (lo, hi) = (0..size).fold((f64::INFINITY, 0.0f64), |(lo, hi), i| {
        let d = l[(i, i)] * l[(i, i)];
        (lo.min(d), hi.max(d))
    });
    let condition = hi / lo;
    if !(condition.is_finite() && condition * (size as f64) * f64::EPSILON < 1.0) {
        return None;
    }
    let mut x = b.clone();
    llt::solve::solve_in_place(l.as_ref(), x.as_mut(), Par::Seq, MemStack::new(&mut []));
    Some((x, condition))
}

/// Eigenvalues (ascending) and, if asked, eigenvectors of the symmetric `a` (lower
/// triangle read), `Par::Seq`.
fn symmetric_eigen(a: &Mat<f64>, vectors: bool) -> (Vec<f64>, Option<Mat<f64>>) {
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

fn singular_error(a: &Mat<f64>, lambda: f64) -> Error {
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
fn pseudo_inverse_solve(a: &Mat<f64>, b: &Mat<f64>, rcond: f64) -> (Mat<f64>, usize, f64) {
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
    n_features: usize,
    n_outputs: usize,
    rows: usize,
    /// `(n+1) × (n+1)` column-major, lower triangle used.
    gram: Vec<f64>,
    /// `(n+1) × n_outputs` column-major.
    rhs: Vec<f64>,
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
pub struct FitDiagnostics {
    /// Samples accumulated at solve time.
    pub samples: usize,
    /// Their total weight.
    pub total_weight: f64,
    /// Numerical rank of the solved system (its full size after a successful Cholesky).
    pub rank: usize,
    /// Condition estimate of the solved system: the squared ratio of the extreme
    /// Cholesky pivots (a lower bound on the 2-norm condition number) after Cholesky,
    /// the exact eigenvalue ratio (∞ if singular) after the pseudo-inverse; 0 if not
    /// fitted.
    pub condition_estimate: f64,
    /// The algorithm that ran.
    pub solver_used: SolverUsed,
}

impl FitDiagnostics {
    const NOT_FITTED: FitDiagnostics = FitDiagnostics {
        samples: 0,
        total_weight: 0.0,
        rank: 0,
        condition_estimate: 0.0,
        solver_used: SolverUsed::NotFitted,
    };
}

/// A fitted linear readout `y = W_out x + b_out`: `W_out` is n_outputs × n_features,
/// row-major; `b_out` has n_outputs entries.
///
/// Equality compares the map (sizes, weights, intercept), not the
/// [`diagnostics`](Self::diagnostics); serialization (feature `serde`) stores the map only
/// and validates shapes and finiteness on load.
///
/// ```
/// let r = resq::Readout::new(vec![1.0, 2.0], vec![0.5])?;
/// assert_eq!(r.predict(&[1.0, 1.0])?, vec![3.5]);
/// assert_eq!(r.score(0, &[1.0, 1.0]), 3.5);
/// # Ok::<(), resq::Error>(())
/// ```
#[derive(Debug, Clone)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(try_from = "ReadoutMirror", into = "ReadoutMirror")
)]
pub struct Readout {
    n_features: usize,
    weights: Vec<f64>,
    intercept: Vec<f64>,
    diagnostics: FitDiagnostics,
}

impl PartialEq for Readout {
    fn eq(&self, other: &Self) -> bool {
        self.n_features == other.n_features
            && self.weights == other.weights
            && self.intercept == other.intercept
    }
}

#[cfg(feature = "serde")]
#[derive(serde::Serialize, serde::Deserialize)]
struct ReadoutMirror {
    n_features: usize,
    weights: Vec<f64>,
    intercept: Vec<f64>,
}

#[cfg(feature = "serde")]
impl From<Readout> for ReadoutMirror {
    fn from(r: Readout) -> Self {
        ReadoutMirror {
            n_features: r.n_features,
            weights: r.weights,
            intercept: r.intercept,
        }
    }
}

#[cfg(feature = "serde")]
impl TryFrom<ReadoutMirror> for Readout {
    type Error = Error;
    fn try_from(m: ReadoutMirror) -> Result<Self> {
        let n_o = m.intercept.len();
        Readout::from_parts(
            m.n_features,
            n_o,
            m.weights,
            m.intercept,
            FitDiagnostics::NOT_FITTED,
        )
        .map_err(|e| Error::InvalidModel {
            what: "readout",
            reason: e.to_string(),
        })
    }
}

impl Readout {
    /// A readout from its weights (n_outputs × n_features row-major) and intercept
    /// (n_outputs values; n_features = `weights.len() / intercept.len()`).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] if `intercept` is empty or there would be no features,
    /// [`Error::DimensionMismatch`] if `weights.len()` is not a multiple of
    /// `intercept.len()`, [`Error::NotFinite`] for NaN/∞.
    ///
    /// ```
    /// let r = resq::Readout::new(vec![1.0, 0.0, 0.0, 1.0], vec![0.0, 1.0])?;
    /// assert_eq!((r.n_features(), r.n_outputs()), (2, 2));
    /// assert!(resq::Readout::new(vec![1.0, 2.0, 3.0], vec![0.0, 0.0]).is_err());
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn new(weights: Vec<f64>, intercept: Vec<f64>) -> Result<Self> {
        let n_o = intercept.len();
        let n = weights.len().checked_div(n_o).unwrap_or(0);
        Readout::from_parts(n, n_o, weights, intercept, FitDiagnostics::NOT_FITTED)
    }

    fn from_parts(
        n_features: usize,
        n_outputs: usize,
        weights: Vec<f64>,
        intercept: Vec<f64>,
        diagnostics: FitDiagnostics,
    ) -> Result<Self> {
        check_sizes(n_features, n_outputs)?;
        check_len("intercept", n_outputs, intercept.len())?;
        check_len("weights", n_outputs * n_features, weights.len())?;
        check_finite("weights", &weights)?;
        check_finite("intercept", &intercept)?;
        Ok(Readout {
            n_features,
            weights,
            intercept,
            diagnostics,
        })
    }

    /// The all-zero readout (what an untrained agent uses: every Q is 0).
    ///
    /// # Panics
    /// If either size is 0.
    ///
    /// ```
    /// let r = resq::Readout::zeros(3, 2);
    /// assert_eq!(r.predict(&[1.0, 2.0, 3.0]).unwrap(), vec![0.0, 0.0]);
    /// ```
    pub fn zeros(n_features: usize, n_outputs: usize) -> Self {
        assert!(
            n_features > 0 && n_outputs > 0,
            "Readout::zeros needs sizes >= 1"
        );
        Readout {
            n_features,
            weights: vec![0.0; n_features * n_outputs],
            intercept: vec![0.0; n_outputs],
            diagnostics: FitDiagnostics::NOT_FITTED,
        }
    }

    /// Number of features (the state length a prediction takes).
    ///
    /// ```
    /// assert_eq!(resq::Readout::zeros(3, 2).n_features(), 3);
    /// ```
    pub fn n_features(&self) -> usize {
        self.n_features
    }

    /// Number of outputs.
    ///
    /// ```
    /// assert_eq!(resq::Readout::zeros(3, 2).n_outputs(), 2);
    /// ```
    pub fn n_outputs(&self) -> usize {
        self.intercept.len()
    }

    /// `W_out`, n_outputs × n_features row-major.
    ///
    /// ```
    /// let r = resq::Readout::new(vec![1.0, 2.0], vec![0.0])?;
    /// assert_eq!(r.weights(), &[1.0, 2.0]);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// The intercept `b_out` (zeros if it was not fitted).
    ///
    /// ```
    /// let r = resq::Readout::new(vec![1.0, 2.0], vec![0.5])?;
    /// assert_eq!(r.intercept(), &[0.5]);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn intercept(&self) -> &[f64] {
        &self.intercept
    }

    /// What the fit found (samples, rank, conditioning, solver); "not fitted" for readouts
    /// built by hand or deserialized.
    ///
    /// ```
    /// assert_eq!(resq::Readout::zeros(1, 1).diagnostics().samples, 0);
    /// ```
    pub fn diagnostics(&self) -> &FitDiagnostics {
        &self.diagnostics
    }

    /// `W_out x + b_out` as a new vector. O(n·n_o).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] if `x.len() != n_features`, [`Error::NotFinite`] for
    /// NaN/∞ in `x`.
    ///
    /// ```
    /// let r = resq::Readout::new(vec![1.0, -1.0], vec![2.0])?;
    /// assert_eq!(r.predict(&[3.0, 1.0])?, vec![4.0]);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn predict(&self, x: &[f64]) -> Result<Vec<f64>> {
        let mut out = vec![0.0; self.n_outputs()];
        self.predict_into(x, &mut out)?;
        Ok(out)
    }

    /// `W_out x + b_out` written into `out` (no allocation). O(n·n_o).
    ///
    /// # Errors
    /// As [`predict`](Self::predict), plus [`Error::DimensionMismatch`] if
    /// `out.len() != n_outputs`; `out` is then untouched.
    ///
    /// ```
    /// let r = resq::Readout::new(vec![1.0, 0.0, 0.0, 1.0], vec![0.0, 1.0])?;
    /// let mut out = [0.0; 2];
    /// r.predict_into(&[5.0, 6.0], &mut out)?;
    /// assert_eq!(out, [5.0, 7.0]);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn predict_into(&self, x: &[f64], out: &mut [f64]) -> Result<()> {
        check_len("state", self.n_features, x.len())?;
        check_len("output", self.n_outputs(), out.len())?;
        check_finite("state", x)?;
        for (o, y) in out.iter_mut().enumerate() {
            *y = self.score(o, x);
        }
        Ok(())
    }

    /// The single output of a one-output readout (the Q-value fast path). O(n).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] if `n_outputs != 1` (what = `"outputs"`) or
    /// `x.len() != n_features`; [`Error::NotFinite`] for NaN/∞.
    ///
    /// ```
    /// let r = resq::Readout::new(vec![2.0], vec![1.0])?;
    /// assert_eq!(r.predict_scalar(&[3.0])?, 7.0);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn predict_scalar(&self, x: &[f64]) -> Result<f64> {
        check_len("outputs", 1, self.n_outputs())?;
        check_len("state", self.n_features, x.len())?;
        check_finite("state", x)?;
        Ok(self.score(0, x))
    }

    /// Predictions for T states, `xs` row-major T × n_features; returns T × n_outputs
    /// row-major. One faer matmul, O(T·n·n_o).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] if `xs.len()` is not a multiple of n_features,
    /// [`Error::NotFinite`] for NaN/∞.
    ///
    /// ```
    /// let r = resq::Readout::new(vec![1.0, 1.0], vec![0.0])?;
    /// assert_eq!(r.predict_batch(&[1.0, 2.0, 3.0, 4.0])?, vec![3.0, 7.0]);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn predict_batch(&self, xs: &[f64]) -> Result<Vec<f64>> {
        let n = self.n_features;
        let n_o = self.n_outputs();
        let rows = xs.len() / n;
        check_len("states", rows * n, xs.len())?;
        check_finite("states", xs)?;
        let mut out = vec![0.0; rows * n_o];
        for row in out.chunks_exact_mut(n_o) {
            row.copy_from_slice(&self.intercept);
        }
        matmul(
            MatMut::from_row_major_slice_mut(&mut out, rows, n_o),
            Accum::Add,
            MatRef::from_row_major_slice(xs, rows, n),
            MatRef::from_row_major_slice(&self.weights, n_o, n).transpose(),
            1.0,
            Par::Seq,
        );
        Ok(out)
    }

    /// Output `output` for state `x`: `W_out[output] · x + b_out[output]`, unchecked and
    /// allocation-free for the hot path (FittedQ scores candidate states with it). O(n).
    ///
    /// # Panics
    /// If `output ≥ n_outputs`. A wrong `x.len()` is caught by a `debug_assert!` only
    /// (release builds then use the shorter length).
    ///
    /// ```
    /// let r = resq::Readout::new(vec![1.0, 2.0, 3.0], vec![1.0])?;
    /// assert_eq!(r.score(0, &[1.0, 1.0, 1.0]), 7.0);
    /// # Ok::<(), resq::Error>(())
    /// ```
    #[inline]
    pub fn score(&self, output: usize, x: &[f64]) -> f64 {
        debug_assert_eq!(x.len(), self.n_features, "state length");
        let n = self.n_features;
        let w = &self.weights[output * n..(output + 1) * n];
        crate::simd::dot(w, x) + self.intercept[output]
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Asserts that every Gram entry (lower triangle) and the first output's `MᵀY` of `a`
    /// are within `tol` of `b`'s, relative to `max(|b|, 1)`.
    pub(crate) fn assert_sums_close(a: &NormalEquations, b: &NormalEquations, tol: f64) {
        for i in 0..=b.n_features {
            for j in 0..=i {
                let (x, y) = (a.gram(i, j), b.gram(i, j));
                assert!(
                    (x - y).abs() <= tol * y.abs().max(1.0),
                    "gram({i},{j}) {x} vs {y}"
                );
            }
            let (x, y) = (a.cross(i, 0), b.cross(i, 0));
            assert!(
                (x - y).abs() <= tol * y.abs().max(1.0),
                "cross({i}) {x} vs {y}"
            );
        }
    }

    #[test]
    fn two_sum_is_exact() {
        let (s, e) = two_sum(1.0, 1e-20);
        assert_eq!((s, e), (1.0, 1e-20));
    }

    #[test]
    fn kept_group_sums_leave_no_residue() {
        // Base samples of order 1, then a group kept as one BatchSums: a huge batch
        // (entries 1e4, squares 1e8) and a tiny one folded through it. Removing the group
        // must give back the base to ε², although the kept sums rounded the tiny batch
        // away (a plain `add_sums(tiny)` then `remove_sums(kept)` leaves ≈ 1e-8).
        let mut eq = NormalEquations::new(2, 1).unwrap();
        let base_x = [0.3, -0.7, 1.1, 0.4, -0.2, 0.9];
        let base_y = [0.5, -1.0, 2.0];
        eq.add_batch(&base_x, &base_y).unwrap();
        let mut base = NormalEquations::new(2, 1).unwrap();
        base.add_batch(&base_x, &base_y).unwrap();
        let huge = eq.batch_sums(&[1e4, -1e4, 2e4, 1e4], &[3e4, 1e4]).unwrap();
        let tiny = eq
            .batch_sums(&[1.3e-4, 2.9e-4, -0.7e-4, 1.9e-4], &[1e-4, 5e-4])
            .unwrap();
        eq.add_sums(&huge).unwrap();
        let mut kept = huge.clone();
        eq.fold_through_kept(&mut kept, &tiny, 1.0).unwrap();
        assert_eq!((kept.rows(), eq.samples()), (4, 7));
        // Part of the group can leave alone, too.
        eq.fold_through_kept(&mut kept, &tiny, -1.0).unwrap();
        eq.fold_through_kept(&mut kept, &tiny, 1.0).unwrap();
        eq.remove_sums(&kept).unwrap();
        assert_eq!(eq.samples(), 3);
        assert_sums_close(&eq, &base, 1e-14);
        // Removing more rows than the group holds is refused, and changes nothing.
        let mut one_row = eq.batch_sums(&[1.0, 1.0], &[1.0]).unwrap();
        let before = (eq.samples(), eq.gram(0, 0));
        assert!(matches!(
            eq.fold_through_kept(&mut one_row, &huge, -1.0),
            Err(Error::NotEnoughSamples {
                needed: 2,
                available: 1,
                ..
            })
        ));
        assert_eq!((eq.samples(), eq.gram(0, 0)), before);
        assert_eq!((one_row.rows(), one_row.gram[0]), (1, 1.0));
    }

    #[test]
    fn compensated_sums_cancel_exactly() {
        let mut c = CompensatedSums::zeros(1);
        let vals = [1e16, 1.0, -1e16, 3.5e-7, 123.456];
        for v in vals {
            c.fold(0, &[v], 1.0);
        }
        for v in vals.iter().rev() {
            c.fold(0, &[*v], -1.0);
        }
        assert_eq!(c.value(0), 0.0);
    }

    #[test]
    fn rank_and_condition_of_known_spectrum() {
        assert_eq!(
            rank_and_condition(&[0.0, 1.0, 4.0], 1e-12),
            (2, f64::INFINITY)
        );
        assert_eq!(rank_and_condition(&[1.0, 4.0], 1e-12), (2, 4.0));
    }
}
