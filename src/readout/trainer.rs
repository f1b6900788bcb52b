//! [`Trainer`]: what every readout learner does (consume samples, produce a [`Readout`]),
//! and [`RidgeTrainer`], the batch ridge path behind it.

use super::{NormalEquations, Readout, Ridge};
use crate::error::{check_finite, check_len};
use crate::{Error, Result};

/// A learner of a linear readout `y = W_out x + b_out` from `(x, y)` samples: the batch
/// ridge path ([`RidgeTrainer`]), recursive least squares ([`Rls`](super::Rls)) and
/// least mean squares ([`Lms`](super::Lms)) all implement it, so code that feeds samples
/// and reads the fitted map works with any of them.
///
/// The trait is deliberately small: removing samples is not part of it, because only the
/// ridge path can do it exactly ([`RidgeTrainer::remove`]); the online learners forget
/// through their own mechanism (RLS's forgetting factor, LMS's finite step).
///
/// ```
/// use resq::readout::{Lms, LmsConfig, Rls, RlsConfig, RidgeTrainer, Trainer};
/// use resq::Ridge;
///
/// // y = 2 x0 − x1 + 0.5, learned by three trainers through one function.
/// fn fit(trainer: &mut dyn Trainer) -> resq::Result<f64> {
///     for t in 0..2_000 {
///         let (x0, x1) = ((t % 7) as f64 / 7.0, (t % 11) as f64 / 11.0);
///         trainer.train(&[x0, x1], &[2.0 * x0 - x1 + 0.5])?;
///     }
///     trainer.readout()?.predict_scalar(&[1.0, 1.0])
/// }
/// let ridge = fit(&mut RidgeTrainer::new(2, 1, Ridge::least_squares())?)?;
/// let rls = fit(&mut Rls::new(2, 1, RlsConfig::default())?)?;
/// let lms = fit(&mut Lms::new(2, 1, LmsConfig::default())?)?;
/// for y in [ridge, rls, lms] {
///     assert!((y - 1.5).abs() < 1e-3, "{y}");
/// }
/// # Ok::<(), resq::Error>(())
/// ```
pub trait Trainer {
    /// Length of the inputs `x`.
    fn n_features(&self) -> usize;

    /// Length of the targets `y`.
    fn n_outputs(&self) -> usize;

    /// Samples absorbed so far.
    fn samples(&self) -> u64;

    /// Absorbs one sample.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] or [`Error::NotFinite`] for bad input (nothing is
    /// changed); the learner's own numerical failures (e.g.
    /// [`Error::NotPositiveDefinite`] for RLS), also before anything is changed.
    fn train(&mut self, x: &[f64], y: &[f64]) -> Result<()>;

    /// Absorbs samples given as row-major blocks (`xs`: k × n_features, `ys`:
    /// k × n_outputs), in order. The shapes and finiteness of the whole block are checked
    /// first; a numerical failure at sample i leaves samples 0..i absorbed.
    ///
    /// # Errors
    /// As [`train`](Self::train); a block whose lengths are not a whole number of rows is
    /// [`Error::DimensionMismatch`].
    fn train_batch(&mut self, xs: &[f64], ys: &[f64]) -> Result<()> {
        let rows = check_rows(self.n_features(), self.n_outputs(), xs, ys)?;
        for (x, y) in xs
            .chunks_exact(self.n_features())
            .zip(ys.chunks_exact(self.n_outputs()))
            .take(rows)
        {
            self.train(x, y)?;
        }
        Ok(())
    }

    /// The readout fitted on the samples so far.
    ///
    /// # Errors
    /// Whatever fitting needs and lacks ([`RidgeTrainer`]: the errors of
    /// [`NormalEquations::solve`]; the online learners cannot fail here).
    fn readout(&self) -> Result<Readout>;
}

/// Checks a block of samples (shapes, then finiteness) and returns its row count.
/// Checks one sample of an online learner and writes its input, with a trailing 1 when
/// it fits an intercept, into `augmented` (`x.len()` or `x.len() + 1` entries). Nothing
/// is written on error.
pub(crate) fn augment(
    augmented: &mut [f64],
    x: &[f64],
    y: &[f64],
    n_outputs: usize,
    fit_intercept: bool,
) -> Result<()> {
    let n_features = augmented.len() - usize::from(fit_intercept);
    check_len("x", n_features, x.len())?;
    check_len("y", n_outputs, y.len())?;
    check_finite("x", x)?;
    check_finite("y", y)?;
    augmented[..n_features].copy_from_slice(x);
    if fit_intercept {
        augmented[n_features] = 1.0;
    }
    Ok(())
}

pub(crate) fn check_rows(n: usize, m: usize, xs: &[f64], ys: &[f64]) -> Result<usize> {
    let rows = xs.len() / n;
    check_len("xs (a whole number of rows)", rows * n, xs.len())?;
    check_len("ys (one row per row of xs)", rows * m, ys.len())?;
    check_finite("xs", xs)?;
    check_finite("ys", ys)?;
    Ok(rows)
}

/// The batch ridge path as a [`Trainer`]: a [`NormalEquations`] accumulator and the
/// [`Ridge`] it is solved with. Training is O(n²) per sample (O(k n²) as one product for
/// [`train_batch`](Trainer::train_batch)); [`readout`](Trainer::readout) solves, O(n³).
/// It is the only trainer that can [`remove`](Self::remove) samples exactly, which is
/// what sliding windows need.
///
/// ```
/// use resq::readout::{RidgeTrainer, Trainer};
/// let mut trainer = RidgeTrainer::new(1, 1, resq::Ridge::least_squares())?;
/// trainer.train_batch(&[0.0, 1.0, 2.0], &[1.0, 3.0, 5.0])?; // y = 2x + 1
/// trainer.train(&[9.0], &[0.0])?; // an outlier...
/// trainer.remove(&[9.0], &[0.0])?; // ...removed exactly
/// let readout = trainer.readout()?;
/// assert!((readout.weights()[0] - 2.0).abs() < 1e-12);
/// assert_eq!(trainer.samples(), 3);
/// # Ok::<(), resq::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct RidgeTrainer {
    equations: NormalEquations,
    ridge: Ridge,
}

impl RidgeTrainer {
    /// An empty accumulator for `n_features` inputs and `n_outputs` targets, solved with
    /// `ridge`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a zero size or an invalid `ridge`.
    ///
    /// ```
    /// assert!(resq::readout::RidgeTrainer::new(0, 1, resq::Ridge::default()).is_err());
    /// ```
    pub fn new(n_features: usize, n_outputs: usize, ridge: Ridge) -> Result<Self> {
        ridge.validate()?;
        Ok(RidgeTrainer {
            equations: NormalEquations::new(n_features, n_outputs)?,
            ridge,
        })
    }

    /// Removes one previously added sample exactly (O(n²)).
    ///
    /// # Errors
    /// As [`NormalEquations::remove`].
    ///
    /// ```
    /// let mut t = resq::readout::RidgeTrainer::new(1, 1, resq::Ridge::default())?;
    /// assert!(t.remove(&[1.0], &[1.0]).is_err()); // nothing to remove
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn remove(&mut self, x: &[f64], y: &[f64]) -> Result<()> {
        self.equations.remove(x, y)
    }

    /// The accumulator (for merging, batch sums and the other [`NormalEquations`]
    /// operations).
    ///
    /// ```
    /// let t = resq::readout::RidgeTrainer::new(3, 1, resq::Ridge::default())?;
    /// assert_eq!(t.equations().n_features(), 3);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn equations(&self) -> &NormalEquations {
        &self.equations
    }

    /// The accumulator, mutably.
    ///
    /// ```
    /// let mut t = resq::readout::RidgeTrainer::new(1, 1, resq::Ridge::default())?;
    /// t.equations_mut().add_weighted(&[1.0], &[2.0], 3.0)?;
    /// assert_eq!(t.equations().total_weight(), 3.0);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn equations_mut(&mut self) -> &mut NormalEquations {
        &mut self.equations
    }

    /// The ridge configuration.
    ///
    /// ```
    /// let t = resq::readout::RidgeTrainer::new(1, 1, resq::Ridge::least_squares())?;
    /// assert_eq!(t.ridge().lambda, 0.0);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn ridge(&self) -> &Ridge {
        &self.ridge
    }
}

impl Trainer for RidgeTrainer {
    fn n_features(&self) -> usize {
        self.equations.n_features()
    }
    fn n_outputs(&self) -> usize {
        self.equations.n_outputs()
    }
    fn samples(&self) -> u64 {
        self.equations.samples() as u64
    }
    fn train(&mut self, x: &[f64], y: &[f64]) -> Result<()> {
        self.equations.add(x, y)
    }
    fn train_batch(&mut self, xs: &[f64], ys: &[f64]) -> Result<()> {
        self.equations.add_batch(xs, ys)
    }
    fn readout(&self) -> Result<Readout> {
        self.equations.solve(&self.ridge)
    }
}

/// [`Error::InvalidParameter`] unless `value` is finite and in `(low, high]` (or
/// `(low, high)` when `high_open`).
pub(crate) fn check_range(
    name: &'static str,
    value: f64,
    low: f64,
    high: f64,
    high_open: bool,
    expected: &'static str,
) -> Result<()> {
    let below_high = if high_open {
        value < high
    } else {
        value <= high
    };
    if value.is_finite() && value > low && below_high {
        Ok(())
    } else {
        Err(Error::InvalidParameter {
            name,
            value: value.to_string(),
            expected,
        })
    }
}
