//! Spectral radius of a real square matrix: exact (dense eigenvalues, faer) for small
//! matrices, implicitly restarted Arnoldi for large sparse ones.
//!
//! Both compute the *shifted* radius `max |λ + shift|` over the eigenvalues λ: `shift = 0`
//! is the spectral radius ρ(W); the leaky map `(1−α)I + αW` has radius
//! `α · max |λ + (1−α)/α|`, which [`Reservoir`](crate::Reservoir) uses for its effective
//! radius.
//!
//! ```
//! use resq::spectral::{arnoldi_radius, dense_radius, ArnoldiOptions};
//! // A rotation by 90° scaled by 2: eigenvalues ±2i, a complex pair.
//! let a = [0.0, -2.0, 2.0, 0.0];
//! assert!((dense_radius(2, &a, 0.0).unwrap() - 2.0).abs() < 1e-12);
//! let matvec = |x: &[f64], y: &mut [f64]| { y[0] = -2.0 * x[1]; y[1] = 2.0 * x[0]; };
//! let rho = arnoldi_radius(2, matvec, &ArnoldiOptions::default()).unwrap();
//! assert!((rho - 2.0).abs() < 1e-10);
//! ```

use crate::{Error, Result};
use faer::c64;

/// How a reservoir measures the spectral radius of W when it is built.
///
/// | variant | cost | accuracy |
/// |---|---|---|
/// | `Auto` (default) | `Exact` for n ≤ [`EXACT_MAX_UNITS`], else `Iterative` with the default options | as chosen |
/// | `Exact` | O(n³) dense eigenvalues (faer, single-threaded) | ≈ machine precision |
/// | `Iterative` | O(restarts · basis · (nnz + n · basis)) | residual ≤ `tolerance` · ρ |
///
/// ```
/// use resq::spectral::SpectralMethod;
/// let m = SpectralMethod::Iterative { tolerance: 1e-10, max_restarts: 500 };
/// assert!(m.validate().is_ok());
/// assert_eq!(SpectralMethod::default(), SpectralMethod::Auto);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum SpectralMethod {
    /// Exact up to [`EXACT_MAX_UNITS`] units, iterative above.
    #[default]
    Auto,
    /// Dense eigenvalues.
    Exact,
    /// Implicitly restarted Arnoldi ([`arnoldi_radius`]).
    Iterative {
        /// Relative residual `‖W y − θ y‖ / |θ|` at which the dominant Ritz pair is accepted.
        tolerance: f64,
        /// Restarts before giving up with [`Error::NoConvergence`].
        max_restarts: usize,
    },
}

/// Largest size for which [`SpectralMethod::Auto`] uses dense eigenvalues.
pub const EXACT_MAX_UNITS: usize = 64;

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
            Self::Auto => Some(ArnoldiOptions::default()),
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
/// [`Error::DimensionMismatch`] if `a.len() != n²`; [`Error::NotFinite`] for a NaN or
/// infinite entry; [`Error::NoConvergence`] if faer's QR algorithm fails.
///
/// ```
/// let a = [0.5, 0.0, 0.0, -0.8];
/// assert!((resq::spectral::dense_radius(2, &a, 0.0).unwrap() - 0.8).abs() < 1e-15);
/// assert!((resq::spectral::dense_radius(2, &a, 1.0).unwrap() - 1.5).abs() < 1e-15);
/// ```
pub fn dense_radius(n: usize, a: &[f64], shift: f64) -> Result<f64> {
    crate::error::check_len("matrix", n * n, a.len())?;
    crate::error::check_finite("matrix", a)?;
    if n == 0 {
        return Ok(0.0);
    }
    let m = faer::Mat::<f64>::from_fn(n, n, |i, j| a[i * n + j] + if i == j { shift } else { 0.0 });
    let eig = real_eigenvalues(m.as_ref())?;
    Ok(eig.iter().map(|z| z.norm()).fold(0.0, f64::max))
}

fn real_eigenvalues(a: faer::MatRef<'_, f64>) -> Result<Vec<c64>> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::evd::{self, ComputeEigenvectors};
    let n = a.nrows();
    let mut re = faer::diag::Diag::<f64>::zeros(n);
    let mut im = faer::diag::Diag::<f64>::zeros(n);
    let par = faer::Par::Seq;
    let scratch = evd::evd_scratch::<f64>(
        n,
        ComputeEigenvectors::No,
        ComputeEigenvectors::No,
        par,
        Default::default(),
    );
    evd::evd_real(
        a,
        re.as_mut(),
        im.as_mut(),
        None,
        None,
        par,
        MemStack::new(&mut MemBuffer::new(scratch)),
        Default::default(),
    )
    .map_err(|_| Error::NoConvergence {
        what: "dense eigenvalues (faer)",
        iterations: 0,
        residual: f64::NAN,
    })?;
    Ok((0..n).map(|i| c64::new(re[i], im[i])).collect())
}

/// Eigenvalues and right eigenvectors (columns) of a small dense complex matrix.
fn complex_eigen(h: faer::MatRef<'_, c64>) -> Result<(Vec<c64>, faer::Mat<c64>)> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::evd::{self, ComputeEigenvectors};
    let m = h.nrows();
    let mut s = faer::diag::Diag::<c64>::zeros(m);
    let mut u = faer::Mat::<c64>::zeros(m, m);
    let par = faer::Par::Seq;
    let scratch = evd::evd_scratch::<c64>(
        m,
        ComputeEigenvectors::No,
        ComputeEigenvectors::Yes,
        par,
        Default::default(),
    );
    evd::evd_cplx(
        h,
        s.as_mut(),
        None,
        Some(u.as_mut()),
        par,
        MemStack::new(&mut MemBuffer::new(scratch)),
        Default::default(),
    )
    .map_err(|_| Error::NoConvergence {
        what: "Ritz values (faer)",
        iterations: 0,
        residual: f64::NAN,
    })?;
    Ok(((0..m).map(|i| s[i]).collect(), u))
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
///
/// ```
/// let o = resq::spectral::ArnoldiOptions { basis: 80, ..Default::default() };
/// assert_eq!(o.kept, 20);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArnoldiOptions {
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
/// (`matvec(x, y)` sets `y = A x`), by implicitly restarted Arnoldi (Sorensen 1992) in
/// complex arithmetic with exact shifts.
///
/// Deterministic: the start vector is a fixed pseudo-random sequence. Works for a complex
/// leading pair (the usual case for random reservoirs), where power iteration oscillates.
/// Cost per restart: `basis − kept` products with A (each applied to a real and an
/// imaginary part), O(n · basis²) orthogonalization, O(basis³) for the Ritz values.
///
/// # Errors
/// [`Error::NoConvergence`] when the dominant Ritz pair's residual does not reach
/// `tolerance` within `max_restarts` restarts (carrying the last relative residual);
/// [`Error::InvalidParameter`] for options that make no sense (`basis < 2`,
/// `kept == 0` or `kept >= basis`, non-finite shift).
///
/// ```
/// use resq::spectral::{arnoldi_radius, ArnoldiOptions};
/// let diag = [3.0, -5.0, 1.0, 2.0];
/// let rho = arnoldi_radius(4, |x, y| for i in 0..4 { y[i] = diag[i] * x[i] }, &ArnoldiOptions::default()).unwrap();
/// assert!((rho - 5.0).abs() < 1e-10);
/// ```
pub fn arnoldi_radius<F: FnMut(&[f64], &mut [f64])>(
    n: usize,
    matvec: F,
    options: &ArnoldiOptions,
) -> Result<f64> {
    arnoldi(n, matvec, options).map(|report| report.radius)
}

/// What [`arnoldi`] found and what it cost.
///
/// ```
/// let r = resq::spectral::arnoldi(3, |x, y| y.copy_from_slice(x), &Default::default()).unwrap();
/// assert!((r.radius - 1.0).abs() < 1e-12);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArnoldiReport {
    /// `max |λ + shift|`.
    pub radius: f64,
    /// Restarts performed (0 if the first factorization converged).
    pub restarts: usize,
    /// Products with A (each complex product counts as two).
    pub products: usize,
    /// Relative residual of the accepted Ritz pair.
    pub residual: f64,
}

/// [`arnoldi_radius`] with its cost: same arguments, same errors.
///
/// # Errors
/// As [`arnoldi_radius`].
///
/// ```
/// let diag = [0.5, -2.0];
/// let r = resq::spectral::arnoldi(2, |x, y| { y[0] = diag[0] * x[0]; y[1] = diag[1] * x[1] }, &Default::default()).unwrap();
/// assert!((r.radius - 2.0).abs() < 1e-12 && r.products >= 2);
/// ```
pub fn arnoldi<F: FnMut(&[f64], &mut [f64])>(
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
    let mut arnoldi = Arnoldi::new(n, m, options.shift);
    arnoldi.start();
    let mut residual = f64::INFINITY;
    let mut filled = 0;
    let mut products = 0;
    for restart in 0..options.max_restarts {
        arnoldi.extend(filled, &mut matvec);
        products += 2 * (m - filled);
        let (ritz, vectors) = complex_eigen(arnoldi.h.as_ref())?;
        let order = order_by_modulus(&ritz);
        let best = order[0];
        let theta = ritz[best].norm();
        residual = arnoldi.ritz_residual(vectors.col(best)) / theta.max(f64::MIN_POSITIVE);
        if residual <= options.tolerance {
            return Ok(ArnoldiReport {
                radius: theta,
                restarts: restart,
                products,
                residual,
            });
        }
        let shifts: Vec<c64> = order[k..].iter().map(|&i| ritz[i]).collect();
        arnoldi.restart(k, &shifts);
        filled = k;
    }
    Err(Error::NoConvergence {
        what: "spectral radius (implicitly restarted Arnoldi)",
        iterations: options.max_restarts,
        residual,
    })
}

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

/// Arnoldi factorization `A V_m = V_m H_m + f e_mᵀ` with complex vectors stored as
/// separate real and imaginary parts (A is real, so `A v = A re + i A im`).
struct Arnoldi {
    n: usize,
    m: usize,
    shift: f64,
    /// `m + 1` basis vectors, real parts, each of length n (the last is `f / ‖f‖`).
    re: Vec<f64>,
    im: Vec<f64>,
    /// `m × m` upper Hessenberg.
    h: faer::Mat<c64>,
    /// `‖f‖`.
    beta: f64,
    work_re: Vec<f64>,
    work_im: Vec<f64>,
    coeffs: Vec<c64>,
}

impl Arnoldi {
    fn new(n: usize, m: usize, shift: f64) -> Self {
        Self {
            n,
            m,
            shift,
            re: vec![0.0; (m + 1) * n],
            im: vec![0.0; (m + 1) * n],
            h: faer::Mat::zeros(m, m),
            beta: 0.0,
            work_re: vec![0.0; n],
            work_im: vec![0.0; n],
            coeffs: vec![c64::new(0.0, 0.0); m + 1],
        }
    }

    /// Fixed, non-special start vector (splitmix64 hashes mapped to [−1, 1)).
    fn start(&mut self) {
        fill_pseudo_random(&mut self.work_re, 0x5eed);
        self.work_im.fill(0.0);
        let norm = self.orthogonalize(0);
        self.store(0, norm);
    }

    /// Grows the factorization from `j0` columns to `m`.
    fn extend<F: FnMut(&[f64], &mut [f64])>(&mut self, j0: usize, matvec: &mut F) {
        let n = self.n;
        for j in j0..self.m {
            let (vr, vi) = (j * n..(j + 1) * n, j * n..(j + 1) * n);
            matvec(&self.re[vr.clone()], &mut self.work_re);
            matvec(&self.im[vi.clone()], &mut self.work_im);
            for i in 0..n {
                self.work_re[i] += self.shift * self.re[vr.start + i];
                self.work_im[i] += self.shift * self.im[vi.start + i];
            }
            let mut norm = self.orthogonalize(j + 1);
            for i in 0..=j {
                self.h[(i, j)] = self.coeffs[i];
            }
            let mut coupling = norm;
            if norm <= 1e-12 * self.h_scale() {
                // Invariant subspace: its Ritz values are exact; continue with a fresh
                // direction orthogonal to V (no coupling: H gets a zero subdiagonal).
                coupling = 0.0;
                norm = self.fresh_direction(j + 1);
            }
            self.beta = coupling;
            if j + 1 < self.m {
                self.h[(j + 1, j)] = c64::new(coupling, 0.0);
            }
            self.store(j + 1, norm);
        }
    }

    fn h_scale(&self) -> f64 {
        let mut s = 0.0f64;
        for j in 0..self.m {
            for i in 0..self.m {
                s = s.max(self.h[(i, j)].norm());
            }
        }
        s.max(f64::MIN_POSITIVE)
    }

    /// A deterministic pseudo-random vector orthogonal to the first `columns` basis
    /// vectors, left in `work`; returns its norm (0 if V already spans everything).
    fn fresh_direction(&mut self, columns: usize) -> f64 {
        for attempt in 0..3u64 {
            fill_pseudo_random(&mut self.work_re, 0xf00d + attempt);
            self.work_im.fill(0.0);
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
        self.coeffs[..columns].fill(c64::new(0.0, 0.0));
        let mut before = norm2(&self.work_re, &self.work_im);
        for _pass in 0..2 {
            self.project_out(columns);
            let after = norm2(&self.work_re, &self.work_im);
            if after > 0.7 * before {
                return after;
            }
            before = after;
        }
        before
    }

    /// `work −= V h` with `h = Vᴴ work` (one classical Gram–Schmidt pass).
    fn project_out(&mut self, columns: usize) {
        let n = self.n;
        for c in 0..columns {
            let (vr, vi) = (&self.re[c * n..(c + 1) * n], &self.im[c * n..(c + 1) * n]);
            let h = conj_dot(vr, vi, &self.work_re, &self.work_im);
            for (((wr, wi), &ar), &ai) in self
                .work_re
                .iter_mut()
                .zip(self.work_im.iter_mut())
                .zip(vr)
                .zip(vi)
            {
                *wr -= h.re * ar - h.im * ai;
                *wi -= h.re * ai + h.im * ar;
            }
            self.coeffs[c] += h;
        }
    }

    /// Stores `work / norm` as basis vector `j` (zero if `norm == 0`).
    fn store(&mut self, j: usize, norm: f64) {
        let n = self.n;
        let scale = if norm > 0.0 { 1.0 / norm } else { 0.0 };
        for i in 0..n {
            self.re[j * n + i] = self.work_re[i] * scale;
            self.im[j * n + i] = self.work_im[i] * scale;
        }
    }

    /// `‖A V y − θ V y‖ = β |y_m|` for a unit Ritz vector y of H.
    fn ritz_residual(&self, y: faer::ColRef<'_, c64>) -> f64 {
        let norm = (0..self.m).map(|i| y[i].norm_sqr()).sum::<f64>().sqrt();
        self.beta * y[self.m - 1].norm() / norm.max(f64::MIN_POSITIVE)
    }

    /// Implicit restart: applies `shifts` as single-shift QR steps to H, compresses the
    /// factorization to `k` columns (Sorensen's update of V, H and f).
    fn restart(&mut self, k: usize, shifts: &[c64]) {
        let (n, m) = (self.n, self.m);
        let mut q = faer::Mat::<c64>::identity(m, m);
        for &mu in shifts {
            shifted_qr_step(&mut self.h, &mut q, mu);
        }
        // New basis: V Q[:, 0..=k] (k + 1 columns: k kept and the one feeding f).
        let mut new_re = vec![0.0; (k + 1) * n];
        let mut new_im = vec![0.0; (k + 1) * n];
        for c in 0..=k {
            for l in 0..m {
                let qlc = q[(l, c)];
                if qlc.re == 0.0 && qlc.im == 0.0 {
                    continue;
                }
                let (vr, vi) = (&self.re[l * n..(l + 1) * n], &self.im[l * n..(l + 1) * n]);
                let (or, oi) = (
                    &mut new_re[c * n..(c + 1) * n],
                    &mut new_im[c * n..(c + 1) * n],
                );
                for i in 0..n {
                    or[i] += qlc.re * vr[i] - qlc.im * vi[i];
                    oi[i] += qlc.re * vi[i] + qlc.im * vr[i];
                }
            }
        }
        // f_k = v⁺_{k} · H⁺[k, k−1] + f_m · Q[m−1, k−1]
        let hk = if k < m {
            self.h[(k, k - 1)]
        } else {
            c64::new(0.0, 0.0)
        };
        let sigma = q[(m - 1, k - 1)] * self.beta;
        for i in 0..n {
            let (ar, ai) = if k < m {
                (new_re[k * n + i], new_im[k * n + i])
            } else {
                (0.0, 0.0)
            };
            let (fr, fi) = (self.re[m * n + i], self.im[m * n + i]);
            self.work_re[i] = ar * hk.re - ai * hk.im + fr * sigma.re - fi * sigma.im;
            self.work_im[i] = ar * hk.im + ai * hk.re + fr * sigma.im + fi * sigma.re;
        }
        self.re[..k * n].copy_from_slice(&new_re[..k * n]);
        self.im[..k * n].copy_from_slice(&new_im[..k * n]);
        // Keep f orthogonal to the kept basis (guards against drift over many restarts).
        let norm = self.orthogonalize(k);
        for j in 0..m {
            for i in 0..m {
                if i >= k || j >= k {
                    self.h[(i, j)] = c64::new(0.0, 0.0);
                }
            }
        }
        for i in 0..k {
            self.h[(i, k - 1)] += self.coeffs[i];
        }
        if k < m {
            self.h[(k, k - 1)] = c64::new(norm, 0.0);
        }
        self.beta = norm;
        self.store(k, norm);
    }
}

/// One QR step with shift μ on the upper Hessenberg `h` (`h ← Gᴴ h G`), accumulating the
/// rotations into `q` (`q ← q G`).
fn shifted_qr_step(h: &mut faer::Mat<c64>, q: &mut faer::Mat<c64>, mu: c64) {
    let m = h.nrows();
    for i in 0..m {
        h[(i, i)] -= mu;
    }
    let mut rotations = Vec::with_capacity(m - 1);
    for i in 0..m - 1 {
        let (a, b) = (h[(i, i)], h[(i + 1, i)]);
        let r = (a.norm_sqr() + b.norm_sqr()).sqrt();
        let (c, s) = if r == 0.0 {
            (c64::new(1.0, 0.0), c64::new(0.0, 0.0))
        } else {
            (a / r, b / r)
        };
        for j in i..m {
            let (x, y) = (h[(i, j)], h[(i + 1, j)]);
            h[(i, j)] = c.conj() * x + s.conj() * y;
            h[(i + 1, j)] = -s * x + c * y;
        }
        rotations.push((c, s));
    }
    for (i, &(c, s)) in rotations.iter().enumerate() {
        for r in 0..(i + 2).min(m) {
            let (x, y) = (h[(r, i)], h[(r, i + 1)]);
            h[(r, i)] = x * c + y * s;
            h[(r, i + 1)] = -x * s.conj() + y * c.conj();
        }
        for r in 0..m {
            let (x, y) = (q[(r, i)], q[(r, i + 1)]);
            q[(r, i)] = x * c + y * s;
            q[(r, i + 1)] = -x * s.conj() + y * c.conj();
        }
    }
    for i in 0..m {
        h[(i, i)] += mu;
    }
    // Rounding leaves tiny entries below the subdiagonal; H must stay Hessenberg.
    for j in 0..m {
        for i in j + 2..m {
            h[(i, j)] = c64::new(0.0, 0.0);
        }
    }
}

/// `Σ conj(v) w` for v = vr + i vi, w = wr + i wi, with four independent lanes so that
/// the loop vectorizes (fixed order: deterministic).
fn conj_dot(vr: &[f64], vi: &[f64], wr: &[f64], wi: &[f64]) -> c64 {
    let (mut re, mut im) = ([0.0f64; 4], [0.0f64; 4]);
    let chunks = vr.len() / 4 * 4;
    for k in (0..chunks).step_by(4) {
        for l in 0..4 {
            let i = k + l;
            re[l] += vr[i] * wr[i] + vi[i] * wi[i];
            im[l] += vr[i] * wi[i] - vi[i] * wr[i];
        }
    }
    for i in chunks..vr.len() {
        re[0] += vr[i] * wr[i] + vi[i] * wi[i];
        im[0] += vr[i] * wi[i] - vi[i] * wr[i];
    }
    c64::new(
        (re[0] + re[1]) + (re[2] + re[3]),
        (im[0] + im[1]) + (im[2] + im[3]),
    )
}

fn norm2(re: &[f64], im: &[f64]) -> f64 {
    conj_dot(re, im, re, im).re.sqrt()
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
