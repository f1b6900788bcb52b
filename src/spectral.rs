//! Spectral radius of a real square matrix: exact (dense eigenvalues, faer) for small
//! matrices, restarted Arnoldi (Krylov–Schur, real arithmetic) for large sparse ones —
//! the choice a [`SpectralMethod`] makes when a reservoir is built.
//!
//! Both compute the *shifted* radius `max |λ + shift|` over the eigenvalues λ: `shift = 0`
//! is the spectral radius ρ(W); the leaky map `(1−α)I + αW` has radius
//! `α · max |λ + (1−α)/α|`, which [`Reservoir`](crate::Reservoir) uses for its effective
//! radius.
//!
//! ```
//! use resq::spectral::dense_radius;
//! // A rotation by 90° scaled by 2: eigenvalues ±2i, a complex pair.
//! let a = [0.0, -2.0, 2.0, 0.0];
//! assert!((dense_radius(2, &a, 0.0).unwrap() - 2.0).abs() < 1e-12);
//! ```

use crate::simd::{axpy, dot};
use crate::{Error, Result};
use faer::c64;

/// How a reservoir measures the spectral radius of W when it is built.
///
/// | variant | cost | accuracy |
/// |---|---|---|
/// | `Auto` (default) | `Exact` for n ≤ 64, else `Iterative` with tolerance 1e-12 up to 1 000 units (a Krylov basis of 30, keeping 10 at a restart), 1e-8 above (a basis of 60, keeping 20) | as chosen |
/// | `Exact` | O(n³) dense eigenvalues (faer, single-threaded) | ≈ machine precision |
/// | `Iterative` | O(restarts · basis · (nnz + n · basis)), basis 60, keeping 20 | residual ≤ `tolerance` · ρ |
///
/// ```
/// use resq::spectral::SpectralMethod;
/// let m = SpectralMethod::Iterative { tolerance: 1e-10, max_restarts: 500 };
/// assert!(m.validate().is_ok());
/// assert_eq!(SpectralMethod::default(), SpectralMethod::Auto);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub enum SpectralMethod {
    /// Exact up to 64 units, iterative above.
    #[default]
    Auto,
    /// Dense eigenvalues.
    Exact,
    /// Restarted Arnoldi in Krylov–Schur form (real arithmetic).
    Iterative {
        /// Relative residual `‖W y − θ y‖ / |θ|` at which the dominant Ritz pair is accepted.
        tolerance: f64,
        /// Restarts before giving up with [`Error::NoConvergence`] (also returned once
        /// 100 restarts in a row have not lowered the residual: it has stalled, at
        /// rounding level or for want of a single dominant eigenvalue, above the
        /// tolerance).
        max_restarts: usize,
    },
}

/// Largest size for which [`SpectralMethod::Auto`] uses dense eigenvalues.
pub(crate) const EXACT_MAX_UNITS: usize = 64;

/// Up to this size [`SpectralMethod::Auto`]'s iterative runs use the default tolerance
/// (1e-12: ρ within ≈ 1e-13 relative in tests); above it [`AUTO_LARGE_TOLERANCE`].
pub(crate) const AUTO_TIGHT_MAX_UNITS: usize = 1000;

/// [`SpectralMethod::Auto`]'s Krylov basis up to [`AUTO_TIGHT_MAX_UNITS`] units: with cheap
/// products, the O(basis³) work on the projected matrix dominates there, and a basis of 30
/// built the paper's n = 400 reservoir ≈ 1.5× faster than the default 60 (measured; at
/// n ≥ 2000 the default is faster).
pub(crate) const AUTO_SMALL_BASIS: usize = 30;

/// Ritz vectors [`SpectralMethod::Auto`] keeps at a restart with [`AUTO_SMALL_BASIS`].
pub(crate) const AUTO_SMALL_KEPT: usize = 10;

/// [`SpectralMethod::Auto`]'s residual tolerance above [`AUTO_TIGHT_MAX_UNITS`] units:
/// about half the restarts of 1e-12 at n = 2000–10 000, and ρ still within ≈ 1e-9
/// relative there (measured against 1e-12 runs).
pub(crate) const AUTO_LARGE_TOLERANCE: f64 = 1e-8;

impl SpectralMethod {
    /// Checks the iterative parameters (`0 < tolerance < 1`, `max_restarts ≥ 1`).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `spectral.tolerance` or `spectral.max_restarts`.
    ///
    /// ```
    /// use resq::spectral::SpectralMethod;
    /// assert!(SpectralMethod::Iterative { tolerance: 0.0, max_restarts: 1 }.validate().is_err());
    /// ```
    pub fn validate(&self) -> Result<()> {
        if let Self::Iterative {
            tolerance,
            max_restarts,
        } = *self
        {
            if !(tolerance > 0.0 && tolerance < 1.0) {
                return Err(Error::InvalidParameter {
                    name: "spectral.tolerance",
                    value: tolerance.to_string(),
                    expected: "in (0, 1)",
                });
            }
            if max_restarts == 0 {
                return Err(Error::InvalidParameter {
                    name: "spectral.max_restarts",
                    value: "0".into(),
                    expected: ">= 1",
                });
            }
        }
        Ok(())
    }

    /// The options of the iterative method, if `units` would use it.
    pub(crate) fn iterative_options(&self, units: usize) -> Option<ArnoldiOptions> {
        match *self {
            Self::Exact => None,
            Self::Auto if units <= EXACT_MAX_UNITS => None,
            Self::Auto if units <= AUTO_TIGHT_MAX_UNITS => Some(ArnoldiOptions {
                basis: AUTO_SMALL_BASIS,
                kept: AUTO_SMALL_KEPT,
                ..ArnoldiOptions::default()
            }),
            Self::Auto => Some(ArnoldiOptions {
                tolerance: AUTO_LARGE_TOLERANCE,
                ..ArnoldiOptions::default()
            }),
            Self::Iterative {
                tolerance,
                max_restarts,
            } => Some(ArnoldiOptions {
                tolerance,
                max_restarts,
                ..ArnoldiOptions::default()
            }),
        }
    }
}

/// `max |λ + shift|` over the eigenvalues of the dense row-major `n × n` matrix `a`.
/// O(n³), single-threaded.
///
/// # Errors
/// [`Error::DimensionMismatch`] if `a.len() != n²`; [`Error::NotFinite`] naming `shift`
/// for a NaN or infinite shift; [`Error::OutOfRange`] if a diagonal entry plus the shift
/// overflows; [`Error::NotFinite`] for a NaN or
/// infinite entry; [`Error::NoConvergence`] if faer's QR algorithm fails;
/// [`Error::OutOfRange`] if the radius itself exceeds f64's range.
///
/// A matrix whose largest entry (shift included) lies outside [1e-100, 1e100] is scaled
/// by a power of two (exact) for the eigenvalue computation and the radius scaled back:
/// unscaled, faer's iteration under- or overflows there (1e-300 entries gave radii 2–12×
/// too large).
///
/// ```
/// let a = [0.5, 0.0, 0.0, -0.8];
/// assert!((resq::spectral::dense_radius(2, &a, 0.0).unwrap() - 0.8).abs() < 1e-15);
/// assert!((resq::spectral::dense_radius(2, &a, 1.0).unwrap() - 1.5).abs() < 1e-15);
/// let tiny = [1e-300; 4]; // eigenvalues 2e-300 and 0
/// assert!((resq::spectral::dense_radius(2, &tiny, 0.0).unwrap() / 2e-300 - 1.0).abs() < 1e-14);
/// ```
pub fn dense_radius(n: usize, a: &[f64], shift: f64) -> Result<f64> {
    // n² saturates: no slice has usize::MAX entries, so an overflowing n is a mismatch.
    crate::error::check_len("matrix", n.saturating_mul(n), a.len())?;
    crate::error::check_finite("matrix", a)?;
    crate::error::check_finite("shift", &[shift])?;
    if n == 0 {
        return Ok(0.0);
    }
    let m = faer::Mat::<f64>::from_fn(n, n, |i, j| a[i * n + j] + if i == j { shift } else { 0.0 });
    // A finite matrix and shift can still overflow when added (1e308 + 1e308).
    if let Some(i) = (0..n).find(|&i| !m[(i, i)].is_finite()) {
        return Err(Error::OutOfRange {
            what: "matrix diagonal plus shift",
            index: i * n + i,
            value: a[i * n + i],
            limit: f64::MAX - shift.abs(),
        });
    }
    let magnitude = (0..n)
        .flat_map(|j| (0..n).map(move |i| (i, j)))
        .fold(0.0f64, |largest, (i, j)| largest.max(m[(i, j)].abs()));
    let Some(power) = scaling_for(magnitude) else {
        return Ok(largest_modulus(&real_eigenvalues(m.as_ref())?));
    };
    let scaled = faer::Mat::<f64>::from_fn(n, n, |i, j| m[(i, j)] * power);
    unscaled_radius(
        largest_modulus(&real_eigenvalues(scaled.as_ref())?),
        power,
        magnitude,
    )
}

fn largest_modulus(values: &[c64]) -> f64 {
    values.iter().map(|z| z.norm()).fold(0.0, f64::max)
}

/// The magnitudes within which eigenvalue computations run unscaled.
const UNSCALED_MAGNITUDES: std::ops::RangeInclusive<f64> = 1e-100..=1e100;

/// A power of two p that brings `magnitude · p` near 1, for a matrix whose largest
/// entry is `magnitude`, when that is outside [`UNSCALED_MAGNITUDES`]; `None` inside (or
/// for 0), where nothing is scaled and results keep their bits.
pub(crate) fn scaling_for(magnitude: f64) -> Option<f64> {
    (magnitude != 0.0 && !UNSCALED_MAGNITUDES.contains(&magnitude))
        .then(|| crate::scale::power_of_two_towards_one(magnitude))
}

/// The radius `radius` of a matrix scaled by `power`, back at the matrix's own scale:
/// an error if that exceeds f64's range.
pub(crate) fn unscaled_radius(radius: f64, power: f64, magnitude: f64) -> Result<f64> {
    let unscaled = radius / power;
    if unscaled.is_finite() {
        Ok(unscaled)
    } else {
        Err(Error::OutOfRange {
            what: "spectral radius (beyond f64's range; value = the largest entry)",
            index: 0,
            value: magnitude,
            limit: f64::MAX,
        })
    }
}

fn real_eigenvalues(a: faer::MatRef<'_, f64>) -> Result<Vec<c64>> {
    Ok(real_evd(a, false, "dense eigenvalues (faer)")?.0)
}

/// Eigenvalues of a real matrix through faer (sequential), with the right eigenvectors
/// if `vectors`; `what` names the computation in a convergence error.
fn real_evd(
    a: faer::MatRef<'_, f64>,
    vectors: bool,
    what: &'static str,
) -> Result<(Vec<c64>, faer::Mat<f64>)> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::evd::{self, ComputeEigenvectors};
    let n = a.nrows();
    let mut re = faer::diag::Diag::<f64>::zeros(n);
    let mut im = faer::diag::Diag::<f64>::zeros(n);
    let mut u = faer::Mat::<f64>::zeros(if vectors { n } else { 0 }, if vectors { n } else { 0 });
    let right = if vectors {
        ComputeEigenvectors::Yes
    } else {
        ComputeEigenvectors::No
    };
    let par = faer::Par::Seq;
    let scratch =
        evd::evd_scratch::<f64>(n, ComputeEigenvectors::No, right, par, Default::default());
    evd::evd_real(
        a,
        re.as_mut(),
        im.as_mut(),
        None,
        vectors.then_some(u.as_mut()),
        par,
        MemStack::new(&mut MemBuffer::new(scratch)),
        Default::default(),
    )
    .map_err(|_| Error::NoConvergence {
        what,
        iterations: 0,
        residual: f64::NAN,
    })?;
    Ok(((0..n).map(|i| c64::new(re[i], im[i])).collect(), u))
}

/// Eigenvalues of a small dense real matrix, with right eigenvectors in faer's real
/// convention (a complex pair at i, i + 1 has vector `u[:, i] ± i u[:, i + 1]`).
struct RitzPairs {
    values: Vec<c64>,
    vectors: faer::Mat<f64>,
}

fn real_eigen(h: faer::MatRef<'_, f64>) -> Result<RitzPairs> {
    let (values, vectors) = real_evd(h, true, "Ritz values (faer)")?;
    Ok(RitzPairs { values, vectors })
}

impl RitzPairs {
    /// The eigenvector columns of eigenvalue `i`: `(first, Some(second))` for a member of
    /// a complex pair, `(i, None)` for a real eigenvalue.
    fn columns(&self, i: usize) -> (usize, Option<usize>) {
        if self.values[i].im == 0.0 {
            return (i, None);
        }
        // Pairs are stored consecutively; find whether i opens or closes its pair.
        let mut j = 0;
        while j < self.values.len() {
            if self.values[j].im == 0.0 {
                j += 1;
                continue;
            }
            if j == i || j + 1 == i {
                return (j, Some(j + 1));
            }
            j += 2;
        }
        (i, None)
    }
}

/// Parameters of [`arnoldi_radius`].
///
/// | field | default | meaning |
/// |---|---|---|
/// | `basis` | 60 | Krylov basis size m (capped at n) |
/// | `kept` | 20 | Ritz vectors kept at each implicit restart (k < m) |
/// | `tolerance` | 1e-12 | accept when `‖A y − θ y‖ ≤ tolerance · |θ|` for the dominant Ritz pair |
/// | `max_restarts` | 1000 | then [`Error::NoConvergence`] |
/// | `shift` | 0 | compute `max |λ + shift|` instead of `max |λ|` |
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ArnoldiOptions {
    /// Krylov basis size m.
    pub basis: usize,
    /// Ritz vectors kept at a restart.
    pub kept: usize,
    /// Relative residual tolerance.
    pub tolerance: f64,
    /// Maximum number of restarts.
    pub max_restarts: usize,
    /// Spectral shift σ: the result is `max |λ + σ|`.
    pub shift: f64,
}

impl Default for ArnoldiOptions {
    fn default() -> Self {
        Self {
            basis: 60,
            kept: 20,
            tolerance: 1e-12,
            max_restarts: 1000,
            shift: 0.0,
        }
    }
}

/// `max |λ + shift|` over the eigenvalues of the real `n × n` operator `matvec`
/// (`matvec(x, y)` sets `y = A x`), by the Krylov–Schur restarted Arnoldi method
/// (Stewart 2001) in real arithmetic: at each restart the `kept` Ritz vectors of largest
/// `|θ|` (complex pairs kept whole, as a real two-dimensional invariant subspace) are
/// kept, which is equivalent to implicit restarts with exact shifts (Sorensen 1992).
///
/// Deterministic: the start vector is a fixed pseudo-random sequence. Works for a complex
/// leading pair (the usual case for random reservoirs), where power iteration oscillates.
/// Cost per restart: about `basis − kept` real products with A, O(n · basis²)
/// orthogonalization, O(basis³) for the Ritz values and vectors of the small projection.
///
/// # Errors
/// [`Error::NoConvergence`] when the dominant Ritz pair's residual does not reach
/// `tolerance` within `max_restarts` restarts (carrying the last relative residual), or
/// has not decreased in 100 restarts in a row (carrying the smallest);
/// [`Error::InvalidParameter`] for options that make no sense (`basis < 2`,
/// `kept == 0` or `kept >= basis`, non-finite shift).
pub(crate) fn arnoldi_radius<F: FnMut(&[f64], &mut [f64])>(
    n: usize,
    matvec: F,
    options: &ArnoldiOptions,
) -> Result<f64> {
    arnoldi(n, matvec, options).map(|report| report.radius)
}

/// What [`arnoldi`] found and what it cost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ArnoldiReport {
    /// `max |λ + shift|`.
    pub radius: f64,
    /// Restarts performed (0 if the first factorization converged).
    pub restarts: usize,
    /// Products with A (real vectors).
    pub products: usize,
    /// Relative residual of the accepted Ritz pair.
    pub residual: f64,
}

/// [`arnoldi_radius`] with its cost: same arguments, same errors.
///
/// # Errors
/// As [`arnoldi_radius`].
pub(crate) fn arnoldi<F: FnMut(&[f64], &mut [f64])>(
    n: usize,
    mut matvec: F,
    options: &ArnoldiOptions,
) -> Result<ArnoldiReport> {
    validate_options(options)?;
    if n == 0 {
        return Ok(ArnoldiReport {
            radius: 0.0,
            restarts: 0,
            products: 0,
            residual: 0.0,
        });
    }
    let m = options.basis.min(n);
    if m < 2 {
        // n == 1: the matrix is its own eigenvalue.
        let mut y = [0.0];
        matvec(&[1.0], &mut y);
        let radius = (y[0] + options.shift).abs();
        return Ok(ArnoldiReport {
            radius,
            restarts: 0,
            products: 1,
            residual: 0.0,
        });
    }
    let k = options.kept.min(m - 1);
    let mut ks = KrylovSchur::new(n, m, options.shift);
    ks.start();
    let mut residual = f64::INFINITY;
    let (mut best_residual, mut best_restart) = (f64::INFINITY, 0);
    let mut filled = 0;
    let mut products = 0;
    for restart in 0..options.max_restarts {
        ks.extend(filled, &mut matvec);
        products += m - filled;
        let ritz = real_eigen(ks.h.as_ref())?;
        let order = order_by_modulus(&ritz.values);
        let best = order[0];
        let theta = ritz.values[best].norm();
        residual = ks.ritz_residual(&ritz, best) / theta.max(f64::MIN_POSITIVE);
        if residual <= options.tolerance {
            return Ok(ArnoldiReport {
                radius: theta,
                restarts: restart,
                products,
                residual,
            });
        }
        if residual < best_residual {
            (best_residual, best_restart) = (residual, restart);
        } else if restart - best_restart >= STALLED_RESTARTS {
            // Stalled (rounding, or no single dominant eigenvalue): never reached.
            return Err(Error::NoConvergence {
                what: "spectral radius (restarted Arnoldi; the residual stopped decreasing)",
                iterations: restart + 1,
                residual: best_residual,
            });
        }
        filled = ks.restart(&ritz, &order, k);
    }
    Err(Error::NoConvergence {
        what: "spectral radius (restarted Arnoldi)",
        iterations: options.max_restarts,
        residual,
    })
}

/// Restarts in a row without a new smallest residual after which [`arnoldi`] stops: a
/// converging run lowers it at nearly every restart; this many without means it has
/// stalled, at rounding level or because several eigenvalues share the largest modulus
/// (a plain cycle), and a tolerance below the stall could otherwise run for ever.
const STALLED_RESTARTS: usize = 100;

fn validate_options(o: &ArnoldiOptions) -> Result<()> {
    let invalid = |name, value: String, expected| {
        Err(Error::InvalidParameter {
            name,
            value,
            expected,
        })
    };
    if o.basis < 2 {
        return invalid("basis", o.basis.to_string(), ">= 2");
    }
    if o.kept == 0 || o.kept >= o.basis {
        return invalid("kept", o.kept.to_string(), "in [1, basis)");
    }
    if !(o.tolerance > 0.0 && o.tolerance < 1.0) {
        return invalid("tolerance", o.tolerance.to_string(), "in (0, 1)");
    }
    if o.max_restarts == 0 {
        return invalid("max_restarts", "0".into(), ">= 1");
    }
    if !o.shift.is_finite() {
        return invalid("shift", o.shift.to_string(), "finite");
    }
    Ok(())
}

/// Indices sorted by decreasing modulus, ties by index (deterministic).
fn order_by_modulus(values: &[c64]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| {
        values[b]
            .norm()
            .total_cmp(&values[a].norm())
            .then(a.cmp(&b))
    });
    order
}

/// Krylov–Schur factorization `A V_m = V_m H_m + f e_mᵀ` in real arithmetic (Stewart
/// 2001): after a restart the leading block of H is the Rayleigh quotient of the kept
/// invariant subspace and row `k` carries the coupling to f, so H is not Hessenberg.
struct KrylovSchur {
    n: usize,
    m: usize,
    shift: f64,
    /// `m + 1` orthonormal basis vectors, each of length n (the last is `f / ‖f‖`).
    v: Vec<f64>,
    /// `m × m` Rayleigh quotient.
    h: faer::Mat<f64>,
    /// `‖f‖`.
    beta: f64,
    /// Largest |H| entry seen (scale for the breakdown test).
    scale: f64,
    work: Vec<f64>,
    coeffs: Vec<f64>,
    /// One Gram–Schmidt pass's coefficients.
    pass: Vec<f64>,
}

impl KrylovSchur {
    fn new(n: usize, m: usize, shift: f64) -> Self {
        Self {
            n,
            m,
            shift,
            v: vec![0.0; (m + 1) * n],
            h: faer::Mat::zeros(m, m),
            beta: 0.0,
            scale: f64::MIN_POSITIVE,
            work: vec![0.0; n],
            coeffs: vec![0.0; m + 1],
            pass: vec![0.0; m + 1],
        }
    }

    /// Fixed, non-special start vector (splitmix64 hashes mapped to [−1, 1)).
    fn start(&mut self) {
        fill_pseudo_random(&mut self.work, 0x5eed);
        let norm = self.orthogonalize(0);
        self.store(0, norm);
    }

    /// Grows the factorization from `j0` columns to `m`.
    fn extend<F: FnMut(&[f64], &mut [f64])>(&mut self, j0: usize, matvec: &mut F) {
        let n = self.n;
        for j in j0..self.m {
            let vj = j * n..(j + 1) * n;
            matvec(&self.v[vj.clone()], &mut self.work);
            if self.shift != 0.0 {
                for (w, &x) in self.work.iter_mut().zip(&self.v[vj]) {
                    *w += self.shift * x;
                }
            }
            let mut norm = self.orthogonalize(j + 1);
            for i in 0..=j {
                self.h[(i, j)] = self.coeffs[i];
                self.scale = self.scale.max(self.coeffs[i].abs());
            }
            let mut coupling = norm;
            if norm <= 1e-12 * self.scale.max(norm) {
                // Invariant subspace: its Ritz values are exact; continue with a fresh
                // direction orthogonal to V (no coupling: a zero entry below the block).
                coupling = 0.0;
                norm = self.fresh_direction(j + 1);
            }
            self.scale = self.scale.max(coupling);
            self.beta = coupling;
            if j + 1 < self.m {
                self.h[(j + 1, j)] = coupling;
            }
            self.store(j + 1, norm);
        }
    }

    /// A deterministic pseudo-random vector orthogonal to the first `columns` basis
    /// vectors, left in `work`; returns its norm (0 if V already spans everything).
    fn fresh_direction(&mut self, columns: usize) -> f64 {
        for attempt in 0..3u64 {
            fill_pseudo_random(&mut self.work, 0xf00d + attempt);
            let norm = self.orthogonalize(columns);
            if norm > 1e-8 {
                return norm;
            }
        }
        0.0
    }

    /// Classical Gram–Schmidt of `work` against the first `columns` basis vectors, with a
    /// second pass only when the first lost more than 30 % of the norm (DGKS criterion);
    /// the coefficients go to `self.coeffs`. Returns `‖work‖`.
    fn orthogonalize(&mut self, columns: usize) -> f64 {
        self.coeffs[..columns].fill(0.0);
        let mut before = dot(&self.work, &self.work).sqrt();
        for _pass in 0..2 {
            self.project_out(columns);
            let after = dot(&self.work, &self.work).sqrt();
            if after > 0.7 * before {
                return after;
            }
            before = after;
        }
        before
    }

    /// `work −= V h` with `h = Vᵀ work` (one classical Gram–Schmidt pass).
    fn project_out(&mut self, columns: usize) {
        let n = self.n;
        for c in 0..columns {
            self.pass[c] = dot(&self.v[c * n..(c + 1) * n], &self.work);
        }
        for c in 0..columns {
            let h = self.pass[c];
            axpy(&mut self.work, -h, &self.v[c * n..(c + 1) * n]);
            self.coeffs[c] += h;
        }
    }

    /// Stores `work / norm` as basis vector `j` (zero if `norm == 0`).
    fn store(&mut self, j: usize, norm: f64) {
        let n = self.n;
        let scale = if norm > 0.0 { 1.0 / norm } else { 0.0 };
        for (o, &w) in self.v[j * n..(j + 1) * n].iter_mut().zip(&self.work) {
            *o = w * scale;
        }
    }

    /// `‖A V y − θ V y‖ / ‖y‖ = β |y_m| / ‖y‖` for Ritz pair `i` of H.
    fn ritz_residual(&self, ritz: &RitzPairs, i: usize) -> f64 {
        let m = self.m;
        let u = &ritz.vectors;
        let (a, b) = ritz.columns(i);
        let col_norm2 = |c: usize| (0..m).map(|r| u[(r, c)] * u[(r, c)]).sum::<f64>();
        let (last, norm) = match b {
            None => (u[(m - 1, a)].abs(), col_norm2(a).sqrt()),
            Some(b) => (
                u[(m - 1, a)].hypot(u[(m - 1, b)]),
                (col_norm2(a) + col_norm2(b)).sqrt(),
            ),
        };
        self.beta * last / norm.max(f64::MIN_POSITIVE)
    }

    /// Krylov–Schur restart: keeps the real invariant subspace of H spanned by the Ritz
    /// vectors `order[..k]` (a complex pair is kept whole), orthonormalized to Z, so that
    /// `A (V Z) = (V Z) (Zᵀ H Z) + f (Zᵀ e_m)ᵀ`. Returns the new number of columns.
    fn restart(&mut self, ritz: &RitzPairs, order: &[usize], k: usize) -> usize {
        let (n, m) = (self.n, self.m);
        let u = &ritz.vectors;
        // Columns of U spanning the wanted subspace, in order, pairs together.
        let mut cols: Vec<usize> = Vec::with_capacity(k + 1);
        for &i in &order[..k] {
            let (a, b) = ritz.columns(i);
            if cols.contains(&a) {
                continue;
            }
            let width = 1 + usize::from(b.is_some());
            if cols.len() + width >= m {
                break;
            }
            cols.push(a);
            if let Some(b) = b {
                cols.push(b);
            }
        }
        // Modified Gram–Schmidt, twice, dropping columns that collapse.
        let mut z: Vec<Vec<f64>> = Vec::with_capacity(cols.len());
        for &c in &cols {
            let mut col: Vec<f64> = (0..m).map(|r| u[(r, c)]).collect();
            let start = dot(&col, &col).sqrt();
            for _ in 0..2 {
                for q in &z {
                    let h = dot(q, &col);
                    axpy(&mut col, -h, q);
                }
            }
            let norm = dot(&col, &col).sqrt();
            if norm > 1e-10 * start.max(f64::MIN_POSITIVE) {
                col.iter_mut().for_each(|x| *x /= norm);
                z.push(col);
            }
        }
        let kk = z.len().max(1);
        if z.is_empty() {
            // Degenerate: keep the first basis vector.
            let mut e = vec![0.0; m];
            e[0] = 1.0;
            z.push(e);
        }
        // T = Zᵀ H Z, b = Zᵀ e_m.
        let hz: Vec<Vec<f64>> = z
            .iter()
            .map(|q| {
                (0..m)
                    .map(|r| (0..m).map(|l| self.h[(r, l)] * q[l]).sum())
                    .collect()
            })
            .collect();
        let mut t = vec![0.0; kk * kk];
        for i in 0..kk {
            for j in 0..kk {
                t[i * kk + j] = dot(&z[i], &hz[j]);
            }
        }
        // New basis V Z, then f's direction moves to column kk.
        let mut new_v = vec![0.0; kk * n];
        for (c, q) in z.iter().enumerate() {
            let out = &mut new_v[c * n..(c + 1) * n];
            for (l, &ql) in q.iter().enumerate() {
                if ql != 0.0 {
                    axpy(out, ql, &self.v[l * n..(l + 1) * n]);
                }
            }
        }
        self.v.copy_within(m * n..(m + 1) * n, kk * n);
        self.v[..kk * n].copy_from_slice(&new_v);
        for j in 0..m {
            for i in 0..m {
                self.h[(i, j)] = 0.0;
            }
        }
        for i in 0..kk {
            for j in 0..kk {
                self.h[(i, j)] = t[i * kk + j];
            }
        }
        for (j, q) in z.iter().enumerate() {
            self.h[(kk, j)] = self.beta * q[m - 1];
        }
        kk
    }
}

/// Deterministic values in [−1, 1) from splitmix64.
fn fill_pseudo_random(out: &mut [f64], seed: u64) {
    let mut state = seed;
    for v in out {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        *v = (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn random_dense(n: usize, seed: u64) -> Vec<f64> {
        let mut a = vec![0.0; n * n];
        fill_pseudo_random(&mut a, seed);
        a
    }

    #[test]
    fn arnoldi_matches_dense_on_random_matrices() {
        for (n, seed) in [(10, 1), (57, 2), (150, 3)] {
            let a = random_dense(n, seed);
            let exact = dense_radius(n, &a, 0.0).unwrap();
            let mv = |x: &[f64], y: &mut [f64]| {
                for i in 0..n {
                    y[i] = (0..n).map(|j| a[i * n + j] * x[j]).sum();
                }
            };
            let it = arnoldi_radius(n, mv, &ArnoldiOptions::default()).unwrap();
            assert!((it - exact).abs() <= 1e-9 * exact, "n={n}: {it} vs {exact}");
            let shifted = arnoldi_radius(
                n,
                mv,
                &ArnoldiOptions {
                    shift: 3.0,
                    ..Default::default()
                },
            )
            .unwrap();
            let exact_shifted = dense_radius(n, &a, 3.0).unwrap();
            assert!(
                (shifted - exact_shifted).abs() <= 1e-9 * exact_shifted,
                "n={n} shifted: {shifted} vs {exact_shifted}"
            );
        }
    }

    #[test]
    fn extreme_magnitudes_give_the_radius_of_the_shape_times_the_scale() {
        // The same shape at scale 1 (unscaled path) is the reference; each scale is a
        // power of ten, so the scaled entries are rounded and the radii agree to a few ulp
        // of the shape's conditioning, not exactly.
        for (n, seed) in [(3, 4), (30, 5)] {
            let shape = random_dense(n, seed);
            let reference = dense_radius(n, &shape, 0.0).unwrap();
            for scale in [1e-300, 1e-305, 1e-150, 1e-120, 1e120, 1e200, 1e300] {
                let a: Vec<f64> = shape.iter().map(|v| v * scale).collect();
                let radius = dense_radius(n, &a, 0.0).unwrap();
                let relative = (radius / (reference * scale) - 1.0).abs();
                assert!(
                    relative < 1e-12,
                    "n={n} scale {scale:e}: {radius:e} vs {:e}",
                    reference * scale
                );
                // And with a shift of the same magnitude.
                let shifted = dense_radius(n, &a, 0.5 * scale).unwrap();
                let expected = dense_radius(n, &shape, 0.5).unwrap() * scale;
                assert!(
                    (shifted / expected - 1.0).abs() < 1e-12,
                    "n={n} scale {scale:e} shifted"
                );
            }
        }
        // Subnormal entries: [[s, s], [s, s]] has eigenvalues 2s and 0.
        let s = 4e-320;
        let radius = dense_radius(2, &[s; 4], 0.0).unwrap();
        assert!((radius / (2.0 * s) - 1.0).abs() < 1e-3, "{radius:e}"); // s has ~13 bits
        // A radius near the top of f64's range (eigenvalues ±2^1020), and one beyond it.
        let big = 2f64.powi(1020);
        let edge = dense_radius(2, &[0.0, big, big, 0.0], 0.0).unwrap();
        assert!((edge / big - 1.0).abs() < 1e-15, "{edge:e}");
        let beyond = dense_radius(2, &[1e308; 4], 0.0).unwrap_err();
        assert!(
            matches!(beyond, Error::OutOfRange { value, .. } if value == 1e308),
            "{beyond:?}"
        );
    }

    #[test]
    fn nilpotent_and_zero_matrices_have_radius_zero() {
        let zero = arnoldi_radius(5, |_, y| y.fill(0.0), &ArnoldiOptions::default()).unwrap();
        assert_eq!(zero, 0.0);
    }

    #[test]
    fn non_convergence_is_an_error() {
        let a = random_dense(200, 9);
        let mv = |x: &[f64], y: &mut [f64]| {
            for i in 0..200 {
                y[i] = (0..200).map(|j| a[i * 200 + j] * x[j]).sum();
            }
        };
        let opts = ArnoldiOptions {
            max_restarts: 1,
            basis: 4,
            kept: 2,
            tolerance: 1e-15,
            shift: 0.0,
        };
        assert!(matches!(
            arnoldi_radius(200, mv, &opts),
            Err(Error::NoConvergence { iterations: 1, .. })
        ));
    }

    #[test]
    fn an_unreachable_tolerance_stops_when_the_residual_stalls() {
        // A cycle scaled by 0.9: all 100 eigenvalues on |λ| = 0.9, none dominant, so the
        // residual stalls far above 1e-300. Without the stall check this ran for ever.
        let cycle = |x: &[f64], y: &mut [f64]| {
            for (i, yi) in y.iter_mut().enumerate() {
                *yi = 0.9 * x[(i + 1) % 100];
            }
        };
        let opts = ArnoldiOptions {
            max_restarts: usize::MAX,
            tolerance: 1e-300,
            ..Default::default()
        };
        match arnoldi_radius(100, cycle, &opts) {
            Err(Error::NoConvergence {
                iterations,
                residual,
                what,
            }) => {
                assert!(what.contains("stopped decreasing"), "{what}");
                assert!(
                    iterations > STALLED_RESTARTS && iterations < 10_000,
                    "{iterations}"
                );
                assert!(residual.is_finite() && residual > 1e-300, "{residual}");
            }
            other => panic!("expected NoConvergence, got {other:?}"),
        }
        // A matrix with a dominant eigenvalue still converges to a tight tolerance.
        let a = random_dense(100, 4);
        let mv = |x: &[f64], y: &mut [f64]| {
            for i in 0..100 {
                y[i] = (0..100).map(|j| a[i * 100 + j] * x[j]).sum();
            }
        };
        let tight = ArnoldiOptions {
            tolerance: 1e-14,
            ..Default::default()
        };
        let radius = arnoldi_radius(100, mv, &tight).unwrap();
        let exact = dense_radius(100, &a, 0.0).unwrap();
        assert!(
            (radius - exact).abs() <= 1e-10 * exact,
            "{radius} vs {exact}"
        );
    }

    #[test]
    fn bad_options_are_rejected() {
        let mv = |x: &[f64], y: &mut [f64]| y.copy_from_slice(x);
        for o in [
            ArnoldiOptions {
                basis: 1,
                ..Default::default()
            },
            ArnoldiOptions {
                kept: 0,
                ..Default::default()
            },
            ArnoldiOptions {
                kept: 60,
                ..Default::default()
            },
            ArnoldiOptions {
                tolerance: 0.0,
                ..Default::default()
            },
            ArnoldiOptions {
                max_restarts: 0,
                ..Default::default()
            },
            ArnoldiOptions {
                shift: f64::NAN,
                ..Default::default()
            },
        ] {
            assert!(
                matches!(
                    arnoldi_radius(3, mv, &o),
                    Err(Error::InvalidParameter { .. })
                ),
                "{o:?}"
            );
        }
    }
}
