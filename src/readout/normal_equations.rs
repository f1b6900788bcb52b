//! [`NormalEquations`]: the streaming accumulator of `MᵀM` and `MᵀY`, with exact removal
//! and merging.

#[cfg(doc)]
use super::Ridge;
use super::batch::{
    BatchSums, MIN_PART_ROWS, Part, Workspace, assemble_augmented, first_bad_sum, sum_part,
};
use super::compensated::CompensatedSums;
use super::{Element, check_sizes};
use crate::error::{check_finite, check_len};
use crate::{Error, Result};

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
    pub(super) n_features: usize,
    pub(super) n_outputs: usize,
    pub(super) samples: usize,
    /// Augmented Gram matrix, `(n+1) × (n+1)` column-major, lower triangle used.
    pub(super) gram: CompensatedSums,
    /// Augmented `MᵀY`, `(n+1) × n_outputs` column-major.
    pub(super) rhs: CompensatedSums,
    pub(super) work: Workspace,
    /// Workspaces of the extra threads of a multithreaded batch update.
    pub(super) extra_work: Vec<Workspace>,
    /// Threads of each batch product (1 = sequential, the default).
    pub(super) threads: usize,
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
    /// Allocates 16((n+1)² + (n+1)·n_outputs) bytes, reserved fallibly.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] if either size is 0; [`Error::TooLarge`] if the sums
    /// cannot be allocated (their size overflows, or the allocator refuses it).
    ///
    /// ```
    /// let eq = resq::NormalEquations::new(400, 1)?;
    /// assert_eq!((eq.n_features(), eq.n_outputs(), eq.samples()), (400, 1, 0));
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn new(n_features: usize, n_outputs: usize) -> Result<Self> {
        check_sizes(n_features, n_outputs)?;
        let m = n_features as u128 + 1;
        let (gram_len, rhs_len) = (m.saturating_mul(m), m.saturating_mul(n_outputs as u128));
        let bytes = crate::memory::bytes_of::<[f64; 2]>(gram_len.saturating_add(rhs_len));
        crate::memory::check_obtainable("normal equations", bytes)?;
        Ok(NormalEquations {
            n_features,
            n_outputs,
            samples: 0,
            gram: CompensatedSums::try_zeros("normal equations", gram_len)?,
            rhs: CompensatedSums::try_zeros("normal equations", rhs_len)?,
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
        if let Some(index) = assemble_augmented(
            &mut work.gram,
            &mut work.rhs,
            &work.cross,
            (n, n_o),
            work.weight_sum,
            &work.target_sums,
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
    /// `MᵀY`); for a removal, [`Error::RemovedMoreThanAdded`] if a diagonal entry would
    /// go negative beyond rounding. Nothing is changed.
    fn check_fold_is_finite(
        &self,
        gram: impl Fn(usize) -> f64,
        rhs: impl Fn(usize) -> f64,
        sign: f64,
    ) -> Result<()> {
        let m = self.n_features + 1;
        if sign < 0.0 {
            // Same rows removed in another grouping (or as f32) leave ≲ 1e-7 of rounding; samples
            // that were never added leave a deficit of their own size.
            const ROUNDING: f64 = 1e-6;
            for feature in 0..m {
                let (kept, removed) = (
                    self.gram.value(feature * m + feature),
                    gram(feature * m + feature),
                );
                let remaining = kept - removed;
                if remaining < -ROUNDING * kept.abs().max(removed.abs()) {
                    return Err(Error::RemovedMoreThanAdded { feature, remaining });
                }
            }
        }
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
}
