//! [`Readout`]: the fitted linear map `y = W_out x + b_out`.

use super::{FitDiagnostics, check_sizes};
use crate::error::{check_finite, check_len};
use crate::{Error, Result};
use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};

/// A fitted linear readout `y = W_out x + b_out`: `W_out` is n_outputs × n_features,
/// row-major; `b_out` has n_outputs entries.
///
/// Equality compares the map (sizes, weights, intercept), not the
/// [`diagnostics`](Self::diagnostics); serialization (feature `serde`) stores the map and
/// its checksum only, and validates shapes, finiteness and the checksum on load (see
/// [`io`](crate::io)).
///
/// ```
/// let r = resq::Readout::new(vec![1.0, 2.0], vec![0.5])?;
/// assert_eq!(r.predict(&[1.0, 1.0])?, vec![3.5]);
/// assert_eq!(r.score(0, &[1.0, 1.0]), 3.5);
/// # Ok::<(), resq::Error>(())
/// ```
#[derive(Debug, Clone)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(try_from = "ReadoutMirror"))]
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
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ReadoutMirror {
    n_features: usize,
    weights: Vec<f64>,
    intercept: Vec<f64>,
    /// FNV-1a hash of the three fields above ([`Readout::checksum`]); absent in files
    /// written before it existed, which load unchecked.
    #[serde(default)]
    checksum: Option<u64>,
}

/// The stored form, borrowed (saving copies nothing).
#[cfg(feature = "serde")]
#[derive(serde::Serialize)]
struct StoredReadout<'a> {
    n_features: usize,
    weights: &'a [f64],
    intercept: &'a [f64],
    /// Always `Some`: the loading side's type, so that formats that are not
    /// self-describing (postcard, bincode) read back what was written.
    checksum: Option<u64>,
}

#[cfg(feature = "serde")]
impl serde::Serialize for Readout {
    fn serialize<S: serde::Serializer>(
        &self,
        serializer: S,
    ) -> std::result::Result<S::Ok, S::Error> {
        StoredReadout {
            n_features: self.n_features,
            weights: &self.weights,
            intercept: &self.intercept,
            checksum: Some(self.checksum()),
        }
        .serialize(serializer)
    }
}

#[cfg(feature = "serde")]
impl ReadoutMirror {
    /// Whether the file stored a checksum (every file written since checksums exist).
    pub(crate) fn has_checksum(&self) -> bool {
        self.checksum.is_some()
    }
}

#[cfg(feature = "serde")]
impl TryFrom<ReadoutMirror> for Readout {
    type Error = Error;
    fn try_from(m: ReadoutMirror) -> Result<Self> {
        let n_o = m.intercept.len();
        let readout = Readout::from_parts(
            m.n_features,
            n_o,
            m.weights,
            m.intercept,
            FitDiagnostics::NOT_FITTED,
        )
        .map_err(|e| crate::io::rejected("readout", e))?;
        let covers = "the weights and intercept";
        crate::checksum::verify("readout", m.checksum, readout.checksum(), covers)?;
        Ok(readout)
    }
}

#[cfg(feature = "serde")]
impl Readout {
    /// FNV-1a over n_features, n_outputs, the weights' and the intercept's bits, in that
    /// order: what a saved file stores to tell an edited or corrupted readout from the
    /// one that was saved. O(n · outputs).
    pub(crate) fn checksum(&self) -> u64 {
        let mut hash = crate::checksum::Fnv1a::new();
        hash.words([self.n_features as u64, self.intercept.len() as u64]);
        hash.floats(&self.weights);
        hash.floats(&self.intercept);
        hash.finish()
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

    pub(super) fn from_parts(
        n_features: usize,
        n_outputs: usize,
        weights: Vec<f64>,
        intercept: Vec<f64>,
        diagnostics: FitDiagnostics,
    ) -> Result<Self> {
        check_sizes(n_features, n_outputs)?;
        check_len("intercept", n_outputs, intercept.len())?;
        // A product that wraps cannot equal a real length: the sizes are inconsistent.
        let expected = n_outputs.checked_mul(n_features).ok_or(Error::TooLarge {
            what: "readout weights",
            requested_bytes: crate::memory::bytes_of::<f64>(crate::memory::product(
                n_outputs, n_features,
            )),
        })?;
        check_len("weights", expected, weights.len())?;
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
    /// If either size is 0, or if the weights (`n_features · n_outputs` values) cannot be
    /// allocated.
    ///
    /// ```
    /// let r = resq::Readout::zeros(3, 2);
    /// assert_eq!(r.predict(&[1.0, 2.0, 3.0]).unwrap(), vec![0.0, 0.0]);
    /// ```
    pub fn zeros(n_features: usize, n_outputs: usize) -> Self {
        Self::try_zeros(n_features, n_outputs)
            .unwrap_or_else(|e| panic!("Readout::zeros({n_features}, {n_outputs}): {e}"))
    }

    /// [`zeros`](Self::zeros), with [`Error::TooLarge`] for weights that cannot be
    /// allocated (and [`Error::InvalidParameter`] for a zero size) instead of a panic.
    pub(crate) fn try_zeros(n_features: usize, n_outputs: usize) -> Result<Self> {
        check_sizes(n_features, n_outputs)?;
        let count = crate::memory::product(n_features, n_outputs);
        Ok(Readout {
            n_features,
            weights: crate::memory::try_filled("readout weights", count, 0.0)?,
            intercept: crate::memory::try_filled("readout intercept", n_outputs as u128, 0.0)?,
            diagnostics: FitDiagnostics::NOT_FITTED,
        })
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
    /// NaN/∞ in `x`, or naming the prediction if finite inputs overflow it (never a
    /// silent ∞).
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
    /// `out.len() != n_outputs`; `out` is then untouched (after an overflowing prediction
    /// it holds the non-finite values).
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
        check_finite(
            "prediction (finite inputs, but the weighted sum overflows f64)",
            out,
        )
    }

    /// The single output of a one-output readout (the Q-value fast path). O(n).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] if `n_outputs != 1` (what = `"outputs"`) or
    /// `x.len() != n_features`; [`Error::NotFinite`] for NaN/∞ in `x`, or for an
    /// overflowing prediction.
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
        let y = self.score(0, x);
        check_finite(
            "prediction (finite inputs, but the weighted sum overflows f64)",
            &[y],
        )?;
        Ok(y)
    }

    /// Predictions for T states, `xs` row-major T × n_features; returns T × n_outputs
    /// row-major. One faer matmul, O(T·n·n_o).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] if `xs.len()` is not a multiple of n_features,
    /// [`Error::NotFinite`] for NaN/∞ in `xs`, or for an overflowing prediction (index
    /// into the returned T × n_outputs values); [`Error::TooLarge`] if the T × n_outputs
    /// predictions cannot be allocated.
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
        let mut out =
            crate::memory::try_filled("predictions", crate::memory::product(rows, n_o), 0.0)?;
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
        check_finite(
            "prediction (finite inputs, but the weighted sum overflows f64)",
            &out,
        )?;
        Ok(out)
    }

    /// Output `output` for state `x`: `W_out[output] · x + b_out[output]`, unchecked and
    /// allocation-free for the hot path (FittedQ scores candidate states with it). O(n).
    ///
    /// Unlike [`predict`](Self::predict) it does not check `x` for NaN/∞ nor the result
    /// for overflow: finite inputs can give ±∞ (the caller's contract).
    ///
    /// # Panics
    /// If `output ≥ n_outputs` or `x.len() != n_features`.
    ///
    /// ```
    /// let r = resq::Readout::new(vec![1.0, 2.0, 3.0], vec![1.0])?;
    /// assert_eq!(r.score(0, &[1.0, 1.0, 1.0]), 7.0);
    /// # Ok::<(), resq::Error>(())
    /// ```
    #[inline]
    pub fn score(&self, output: usize, x: &[f64]) -> f64 {
        assert_eq!(x.len(), self.n_features, "Readout::score: state length");
        let n = self.n_features;
        let w = &self.weights[output * n..(output + 1) * n];
        crate::simd::dot(w, x) + self.intercept[output]
    }
}
