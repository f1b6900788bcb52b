//! Weight initializers: the distributions a reservoir's weights are drawn from, sparse
//! random patterns and the CSR matrix that holds them.
//!
//! Everything here is deterministic given the generator: the same seed gives the same
//! weights, bit for bit, on every platform (all draws go through [`rand_chacha`]'s
//! specified ChaCha8 stream and plain IEEE arithmetic).
//!
//! ```
//! use resq::init::WeightDistribution;
//! let signs = WeightDistribution::Discrete { values: vec![-1.0, 1.0], probabilities: vec![0.5, 0.5] };
//! signs.validate("weights").unwrap();
//! let w = signs.sample(&mut resq::seeded_rng(0));
//! assert!(w == -1.0 || w == 1.0);
//! ```
//!
//! [`rand_chacha`]: rand::rngs::ChaCha8Rng

use crate::{Error, Result, SeededRng};
use rand::{Rng, RngExt, SeedableRng};
use rand_distr::{Distribution, StandardNormal};

/// Tolerance on `Σ probabilities = 1` for [`WeightDistribution::Discrete`].
pub const PROBABILITY_SUM_TOLERANCE: f64 = 1e-9;

/// The distribution of a group of weights (W's non-zeros, the input weights, the bias).
///
/// | variant | parameters | valid when |
/// |---|---|---|
/// | `Discrete` | `values`, `probabilities` | same non-zero length, values finite, probabilities finite, ≥ 0, summing to 1 (± 1e-9) |
/// | `Uniform` | `low`, `high` | both finite, `low ≤ high`; draws from `[low, high)` |
/// | `Normal` | `mean`, `std_dev` | both finite, `std_dev ≥ 0` (the standard deviation, not the variance) |
///
/// ```
/// use resq::init::WeightDistribution;
/// let bias = WeightDistribution::Normal { mean: 0.0, std_dev: 0.2 };
/// assert_eq!(bias.std_dev(), 0.2);
/// assert!(WeightDistribution::Uniform { low: 1.0, high: 0.0 }.validate("bias").is_err());
/// ```
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub enum WeightDistribution {
    /// `values[i]` with probability `probabilities[i]` (the paper's ±1 and {−0.14, 0, 0.14}).
    Discrete {
        /// The possible values.
        values: Vec<f64>,
        /// Their probabilities, same length, summing to 1.
        probabilities: Vec<f64>,
    },
    /// Uniform on `[low, high)` (`low` itself when `low == high`).
    Uniform {
        /// Lower bound (inclusive).
        low: f64,
        /// Upper bound (exclusive).
        high: f64,
    },
    /// Gaussian with the given mean and standard deviation.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation (≥ 0).
        std_dev: f64,
    },
}

impl WeightDistribution {
    /// The paper's recurrent weights: −1 or +1 with probability ½ each.
    ///
    /// ```
    /// assert_eq!(resq::init::WeightDistribution::paper_recurrent().mean(), 0.0);
    /// ```
    pub fn paper_recurrent() -> Self {
        Self::Discrete {
            values: vec![-1.0, 1.0],
            probabilities: vec![0.5, 0.5],
        }
    }

    /// The paper's input weights: −0.14, 0, +0.14 with probabilities 0.25, 0.5, 0.25.
    ///
    /// ```
    /// let d = resq::init::WeightDistribution::paper_input();
    /// assert!((d.std_dev() - 0.14 / 2f64.sqrt()).abs() < 1e-15);
    /// ```
    pub fn paper_input() -> Self {
        Self::Discrete {
            values: vec![-0.14, 0.0, 0.14],
            probabilities: vec![0.25, 0.5, 0.25],
        }
    }

    /// The paper's bias: N(0, 0.2), 0.2 being the standard deviation.
    ///
    /// ```
    /// assert_eq!(resq::init::WeightDistribution::paper_bias().std_dev(), 0.2);
    /// ```
    pub fn paper_bias() -> Self {
        Self::Normal {
            mean: 0.0,
            std_dev: 0.2,
        }
    }

    /// Checks the parameters; `role` names the config field in the error (`"bias"`).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a bad parameter (negative probability, probabilities
    /// not summing to 1, `low > high`, negative or non-finite `std_dev`, an empty value
    /// list); [`Error::DimensionMismatch`] when `values` and `probabilities` differ in
    /// length; [`Error::NotFinite`] for a NaN or infinite value.
    ///
    /// ```
    /// use resq::{Error, init::WeightDistribution};
    /// let bad = WeightDistribution::Normal { mean: 0.0, std_dev: -1.0 };
    /// assert!(matches!(bad.validate("bias"), Err(Error::InvalidParameter { name: "bias", .. })));
    /// ```
    pub fn validate(&self, role: &'static str) -> Result<()> {
        let invalid = |value: String, expected| Error::InvalidParameter {
            name: role,
            value,
            expected,
        };
        match self {
            Self::Discrete {
                values,
                probabilities,
            } => {
                if values.is_empty() {
                    return Err(invalid("[]".into(), "at least one value"));
                }
                crate::error::check_len(role, values.len(), probabilities.len())?;
                crate::error::check_finite(role, values)?;
                if let Some(p) = probabilities
                    .iter()
                    .find(|p| !(p.is_finite() && **p >= 0.0))
                {
                    return Err(invalid(
                        format!("probability {p}"),
                        "finite, non-negative probabilities",
                    ));
                }
                let sum: f64 = probabilities.iter().sum();
                if (sum - 1.0).abs() > PROBABILITY_SUM_TOLERANCE {
                    return Err(invalid(
                        format!("probabilities summing to {sum}"),
                        "probabilities summing to 1",
                    ));
                }
            }
            Self::Uniform { low, high } => {
                if !(low.is_finite() && high.is_finite() && low <= high) {
                    return Err(invalid(format!("[{low}, {high})"), "finite low <= high"));
                }
            }
            Self::Normal { mean, std_dev } => {
                if !(mean.is_finite() && std_dev.is_finite() && *std_dev >= 0.0) {
                    return Err(invalid(
                        format!("N({mean}, {std_dev})"),
                        "finite mean and std_dev >= 0",
                    ));
                }
            }
        }
        Ok(())
    }

    /// Draws one value. Cost: one or two draws from `rng` (Discrete: one uniform and a
    /// linear scan of the values).
    ///
    /// The distribution is assumed valid (see [`validate`](Self::validate)); an invalid one
    /// gives unspecified (but not undefined) values.
    ///
    /// ```
    /// use resq::init::WeightDistribution;
    /// let u = WeightDistribution::Uniform { low: 2.0, high: 3.0 }.sample(&mut resq::seeded_rng(1));
    /// assert!((2.0..3.0).contains(&u));
    /// ```
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        match self {
            Self::Discrete {
                values,
                probabilities,
            } => {
                let u: f64 = rng.random();
                let mut cumulative = 0.0;
                for (v, p) in values.iter().zip(probabilities) {
                    cumulative += p;
                    if u < cumulative {
                        return *v;
                    }
                }
                // Rounding left the sum just below 1: the last value with p > 0.
                let last = probabilities
                    .iter()
                    .rposition(|p| *p > 0.0)
                    .unwrap_or(values.len() - 1);
                values[last]
            }
            Self::Uniform { low, high } => low + (high - low) * rng.random::<f64>(),
            Self::Normal { mean, std_dev } => {
                let z: f64 = StandardNormal.sample(rng);
                mean + std_dev * z
            }
        }
    }

    /// The distribution's mean.
    ///
    /// ```
    /// use resq::init::WeightDistribution;
    /// assert_eq!(WeightDistribution::Uniform { low: 0.0, high: 2.0 }.mean(), 1.0);
    /// ```
    pub fn mean(&self) -> f64 {
        match self {
            Self::Discrete {
                values,
                probabilities,
            } => values.iter().zip(probabilities).map(|(v, p)| v * p).sum(),
            Self::Uniform { low, high } => 0.5 * (low + high),
            Self::Normal { mean, .. } => *mean,
        }
    }

    /// The distribution's standard deviation.
    ///
    /// ```
    /// use resq::init::WeightDistribution;
    /// assert_eq!(WeightDistribution::paper_recurrent().std_dev(), 1.0);
    /// ```
    pub fn std_dev(&self) -> f64 {
        match self {
            Self::Discrete {
                values,
                probabilities,
            } => {
                let mean = self.mean();
                let var: f64 = values
                    .iter()
                    .zip(probabilities)
                    .map(|(v, p)| p * (v - mean).powi(2))
                    .sum();
                var.sqrt()
            }
            Self::Uniform { low, high } => (high - low) / 12f64.sqrt(),
            Self::Normal { std_dev, .. } => *std_dev,
        }
    }
}

/// The independent random sub-streams of one reservoir build.
///
/// A build draws one 256-bit key from the caller's generator and derives a ChaCha8 stream
/// per weight group from it, so changing, say, the density of W leaves the input weights
/// and the bias unchanged.
#[derive(Debug, Clone)]
pub(crate) struct SubStreams {
    key: [u8; 32],
}

/// The weight groups that get their own random stream (see [`SubStreams`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Stream {
    /// Positions of W's non-zeros.
    Pattern = 0,
    /// Values of W's non-zeros.
    Values = 1,
    /// Positions of the input weights that are drawn.
    Input = 2,
    /// Bias.
    Bias = 3,
    /// Values of the input weights.
    InputValues = 4,
}

impl SubStreams {
    /// Draws the key from `rng` (32 bytes).
    pub(crate) fn new<R: Rng + ?Sized>(rng: &mut R) -> Self {
        let mut key = [0u8; 32];
        rng.fill_bytes(&mut key);
        Self { key }
    }

    /// A fresh generator for `which`; calling it twice gives the same sequence.
    pub(crate) fn stream(&self, which: Stream) -> SeededRng {
        let mut rng = SeededRng::from_seed(self.key);
        rng.set_stream(which as u64);
        rng
    }
}

/// A sparse matrix in compressed sparse row form, f64 values, sorted column indices.
///
/// Built only through [`Csr::new`], which checks every invariant, so a `Csr` is always
/// well formed (row pointers monotone from 0 to nnz, columns in bounds and strictly
/// increasing within a row, values finite).
///
/// ```
/// use resq::init::Csr;
/// let m = Csr::new(2, 2, vec![0, 1, 2], vec![1, 0], vec![2.0, 3.0])?;
/// assert_eq!(m.to_dense()?, vec![0.0, 2.0, 3.0, 0.0]);
/// assert_eq!((m.rows(), m.cols(), m.row_ptr(), m.col_idx()), (2, 2, &[0, 1, 2][..], &[1, 0][..]));
/// # Ok::<(), resq::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Csr {
    /// Number of rows.
    pub(crate) rows: usize,
    /// Number of columns.
    pub(crate) cols: usize,
    /// `row_ptr[i]..row_ptr[i + 1]` indexes row `i`'s entries; length `rows + 1`.
    pub(crate) row_ptr: Vec<usize>,
    /// Column of each entry, strictly increasing within a row.
    pub(crate) col_idx: Vec<u32>,
    /// Value of each entry.
    pub(crate) values: Vec<f64>,
}

impl Csr {
    /// A `rows × cols` matrix from its CSR arrays, checked (see [`validate`](Self::validate)).
    ///
    /// # Errors
    /// [`Error::InvalidModel`] naming the first broken invariant.
    ///
    /// ```
    /// let m = resq::init::Csr::new(1, 3, vec![0, 2], vec![0, 2], vec![1.0, -1.0])?;
    /// assert_eq!(m.nnz(), 2);
    /// assert!(resq::init::Csr::new(2, 2, vec![0, 5, 1], vec![0], vec![0.9]).is_err());
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn new(
        rows: usize,
        cols: usize,
        row_ptr: Vec<usize>,
        col_idx: Vec<u32>,
        values: Vec<f64>,
    ) -> Result<Self> {
        let m = Csr {
            rows,
            cols,
            row_ptr,
            col_idx,
            values,
        };
        m.validate()?;
        Ok(m)
    }

    /// The `rows × cols` zero matrix (no stored entries). O(rows).
    ///
    /// # Errors
    /// [`Error::TooLarge`] if `rows + 1` row pointers cannot be allocated.
    ///
    /// ```
    /// assert_eq!(resq::init::Csr::zeros(3, 3)?.nnz(), 0);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn zeros(rows: usize, cols: usize) -> Result<Self> {
        Ok(Csr {
            rows,
            cols,
            row_ptr: crate::memory::try_filled("row pointers", rows as u128 + 1, 0)?,
            col_idx: Vec::new(),
            values: Vec::new(),
        })
    }

    /// Number of rows.
    ///
    /// ```
    /// assert_eq!(resq::init::Csr::zeros(3, 2)?.rows(), 3);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns.
    ///
    /// ```
    /// assert_eq!(resq::init::Csr::zeros(3, 2)?.cols(), 2);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Row pointers: row `i`'s entries are `row_ptr()[i]..row_ptr()[i + 1]`; `rows + 1`
    /// of them.
    ///
    /// ```
    /// assert_eq!(resq::init::Csr::zeros(2, 2)?.row_ptr(), &[0, 0, 0]);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn row_ptr(&self) -> &[usize] {
        &self.row_ptr
    }

    /// Column of each entry, strictly increasing within a row.
    ///
    /// ```
    /// let m = resq::init::Csr::new(1, 4, vec![0, 2], vec![1, 3], vec![1.0, 2.0])?;
    /// assert_eq!(m.col_idx(), &[1, 3]);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn col_idx(&self) -> &[u32] {
        &self.col_idx
    }

    /// Value of each entry, in row-major order.
    ///
    /// ```
    /// let m = resq::init::Csr::new(1, 4, vec![0, 2], vec![1, 3], vec![1.0, 2.0])?;
    /// assert_eq!(m.values(), &[1.0, 2.0]);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// Number of stored entries.
    ///
    /// ```
    /// assert_eq!(resq::init::Csr::zeros(1, 1)?.nnz(), 0);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn nnz(&self) -> usize {
        self.values.len()
    }

    /// `y = A x`, O(nnz).
    ///
    /// # Panics
    /// If `x.len() != cols` or `y.len() != rows`.
    ///
    /// ```
    /// use resq::init::Csr;
    /// let m = Csr::new(1, 2, vec![0, 2], vec![0, 1], vec![1.0, 2.0])?;
    /// let mut y = [0.0];
    /// m.mul_vec(&[3.0, 4.0], &mut y);
    /// assert_eq!(y, [11.0]);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        assert_eq!(x.len(), self.cols, "x length");
        assert_eq!(y.len(), self.rows, "y length");
        for (r, out) in y.iter_mut().enumerate() {
            let range = self.row_ptr[r]..self.row_ptr[r + 1];
            *out = sparse_dot(&self.col_idx[range.clone()], &self.values[range], x);
        }
    }

    /// The matrix as a dense row-major `rows × cols` vector. O(rows·cols).
    ///
    /// # Errors
    /// [`Error::TooLarge`] if the `rows × cols` values cannot be allocated.
    ///
    /// ```
    /// let m = resq::init::Csr::new(1, 2, vec![0, 1], vec![1], vec![5.0])?;
    /// assert_eq!(m.to_dense()?, vec![0.0, 5.0]);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn to_dense(&self) -> Result<Vec<f64>> {
        let mut dense = crate::memory::try_filled(
            "dense matrix",
            crate::memory::product(self.rows, self.cols),
            0.0,
        )?;
        self.fill_dense(&mut dense);
        Ok(dense)
    }

    /// [`to_dense`](Self::to_dense) where the memory was accounted for up front (a build's
    /// budget): an allocation failure aborts, as any `Vec`'s.
    pub(crate) fn to_dense_budgeted(&self) -> Vec<f64> {
        let mut dense = vec![0.0; self.rows * self.cols];
        self.fill_dense(&mut dense);
        dense
    }

    fn fill_dense(&self, dense: &mut [f64]) {
        for r in 0..self.rows {
            for k in self.row_ptr[r]..self.row_ptr[r + 1] {
                dense[r * self.cols + self.col_idx[k] as usize] = self.values[k];
            }
        }
    }

    /// Checks the structure: lengths, `row_ptr` monotone from 0 to nnz, columns in bounds
    /// and strictly increasing in each row, values finite. O(rows + nnz); never indexes
    /// out of bounds, whatever the arrays hold.
    ///
    /// # Errors
    /// [`Error::InvalidModel`] naming the first broken invariant.
    ///
    /// ```
    /// let m = resq::init::Csr::zeros(1, 1)?;
    /// assert!(m.validate().is_ok());
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn validate(&self) -> Result<()> {
        let fail = |field: &str, expected: String, found: String| {
            Err(crate::error::invalid_model(
                "sparse matrix",
                field,
                expected,
                found,
            ))
        };
        let nnz = self.values.len();
        if self.cols as u128 > 1 << 32 {
            return fail(
                "cols",
                "at most 2^32 (u32 column indices)".into(),
                self.cols.to_string(),
            );
        }
        if self.row_ptr.len() != self.rows.wrapping_add(1) || self.rows == usize::MAX {
            return fail(
                "row_ptr",
                format!("rows + 1 = {} entries", self.rows as u128 + 1),
                format!("{} entries", self.row_ptr.len()),
            );
        }
        if self.col_idx.len() != nnz {
            return fail(
                "col_idx",
                format!("one column index per value ({nnz})"),
                format!("{} indices", self.col_idx.len()),
            );
        }
        if self.row_ptr[0] != 0 {
            return fail("row_ptr[0]", "0".into(), self.row_ptr[0].to_string());
        }
        if self.row_ptr[self.rows] != nnz {
            return fail(
                &format!("row_ptr[{}]", self.rows),
                format!("the number of entries, {nnz}"),
                self.row_ptr[self.rows].to_string(),
            );
        }
        for r in 0..self.rows {
            let (start, end) = (self.row_ptr[r], self.row_ptr[r + 1]);
            if start > end || end > nnz {
                return fail(
                    &format!("row_ptr[{}]", r + 1),
                    format!("in [{start}, {nnz}] (non-decreasing, at most nnz)"),
                    end.to_string(),
                );
            }
            let cols = &self.col_idx[start..end];
            if let Some(&c) = cols.iter().find(|&&c| c as usize >= self.cols) {
                return fail(
                    &format!("col_idx (row {r})"),
                    format!("< cols = {}", self.cols),
                    format!("{c}, out of bounds"),
                );
            }
            if let Some(w) = cols.windows(2).find(|w| w[0] >= w[1]) {
                return fail(
                    &format!("col_idx (row {r})"),
                    "strictly increasing within a row".into(),
                    format!("{} then {}", w[0], w[1]),
                );
            }
        }
        if let Some(k) = crate::simd::first_non_finite_f64(&self.values) {
            return fail(
                &format!("values[{k}]"),
                "finite".into(),
                self.values[k].to_string(),
            );
        }
        Ok(())
    }
}

/// A random `rows × cols` sparsity pattern: each entry present independently with
/// probability `density`, values from `values` drawn in row-major order of the pattern.
///
/// Positions come from `pattern_rng` by geometric skipping (O(nnz) draws, not O(rows·cols)),
/// values from `value_rng`, so the value distribution does not move the pattern.
///
/// # Panics
/// If `rows × cols` positions cannot be indexed or the buffers cannot be allocated
/// (a reservoir build reports that as [`Error::TooLarge`] instead).
///
/// ```
/// use resq::init::{random_sparse, WeightDistribution};
/// let m = random_sparse(50, 50, 0.1, &WeightDistribution::paper_recurrent(),
///     &mut resq::seeded_rng(0), &mut resq::seeded_rng(1));
/// assert!(m.validate().is_ok());
/// assert!(m.nnz() > 150 && m.nnz() < 350);
/// ```
pub fn random_sparse<R1: Rng + ?Sized, R2: Rng + ?Sized>(
    rows: usize,
    cols: usize,
    density: f64,
    values: &WeightDistribution,
    pattern_rng: &mut R1,
    value_rng: &mut R2,
) -> Csr {
    match try_random_sparse(rows, cols, density, values, pattern_rng, value_rng) {
        Ok(m) => m,
        Err(e) => panic!("random_sparse: {e}"),
    }
}

/// [`random_sparse`] with its sizes checked and its buffers reserved fallibly, up front.
pub(crate) fn try_random_sparse<R1: Rng + ?Sized, R2: Rng + ?Sized>(
    rows: usize,
    cols: usize,
    density: f64,
    values: &WeightDistribution,
    pattern_rng: &mut R1,
    value_rng: &mut R2,
) -> Result<Csr> {
    let total = crate::memory::product(rows, cols);
    // Flat positions are usize: the whole matrix must be indexable.
    crate::memory::checked_len::<u8>("sparse matrix positions", total)?;
    let expected = (total as f64 * density * 1.05) as u128 + 16;
    let mut row_ptr = crate::memory::try_with_capacity("row pointers", rows as u128 + 1)?;
    let mut col_idx = crate::memory::try_with_capacity("column indices", expected)?;
    let mut drawn: Vec<f64> = crate::memory::try_with_capacity("weights", expected)?;
    row_ptr.push(0);
    let mut flat = next_present(0, density, pattern_rng);
    for r in 0..rows {
        let row_end = (r + 1) * cols;
        while flat < row_end {
            col_idx.push((flat - r * cols) as u32);
            flat = next_present(flat + 1, density, pattern_rng);
        }
        row_ptr.push(col_idx.len());
    }
    drawn.extend((0..col_idx.len()).map(|_| values.sample(value_rng)));
    Ok(Csr {
        rows,
        cols,
        row_ptr,
        col_idx,
        values: drawn,
    })
}

/// `Σ values[k] · x[cols[k]]` with four independent accumulators (a fixed order, so the
/// result is deterministic; the sum is not latency-bound on one chain).
#[inline]
fn sparse_dot(cols: &[u32], values: &[f64], x: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let (cc, vc) = (cols.chunks_exact(4), values.chunks_exact(4));
    let (cr, vr) = (cc.remainder(), vc.remainder());
    for (c, v) in cc.zip(vc) {
        for l in 0..4 {
            acc[l] += v[l] * x[c[l] as usize];
        }
    }
    let mut tail = 0.0;
    for (&c, &v) in cr.iter().zip(vr) {
        tail += v * x[c as usize];
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// The first flat position `≥ from` that is present, with geometric gaps.
fn next_present<R: Rng + ?Sized>(from: usize, density: f64, rng: &mut R) -> usize {
    if density >= 1.0 {
        return from;
    }
    // P(gap = g) = (1-p)^g p: g = floor(ln U / ln(1-p)), U uniform in (0, 1].
    let u: f64 = 1.0 - rng.random::<f64>();
    let gap = (u.ln() / (-density).ln_1p()).floor();
    from.saturating_add(if gap < usize::MAX as f64 {
        gap as usize
    } else {
        usize::MAX
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn geometric_skipping_has_the_right_density() {
        let (rows, cols, p) = (300, 300, 0.05);
        let m = random_sparse(
            rows,
            cols,
            p,
            &WeightDistribution::paper_recurrent(),
            &mut crate::seeded_rng(3),
            &mut crate::seeded_rng(4),
        );
        let total = (rows * cols) as f64;
        let sd = (total * p * (1.0 - p)).sqrt();
        assert!(
            (m.nnz() as f64 - total * p).abs() < 5.0 * sd,
            "nnz {}",
            m.nnz()
        );
        m.validate().unwrap();
    }

    #[test]
    fn full_density_fills_everything() {
        let m = random_sparse(
            7,
            5,
            1.0,
            &WeightDistribution::paper_bias(),
            &mut crate::seeded_rng(0),
            &mut crate::seeded_rng(0),
        );
        assert_eq!(m.nnz(), 35);
    }
}
