//! [`Rls`]: recursive least squares with a forgetting factor.

use super::trainer::{Trainer, augment, check_range};
use super::{FitDiagnostics, Readout, SolverUsed, augmented_dim, check_sizes};
use crate::{Error, Result};

/// Hyperparameters of [`Rls`].
///
/// | field | default | range | meaning |
/// |---|---|---|---|
/// | `forgetting` | 1.0 | (0, 1] | λ: a sample `t` steps old weighs λᵗ (memory ≈ 1 / (1 − λ) samples); 1 = ordinary least squares |
/// | `delta` | 1e4 | finite, > 0 | δ: the inverse covariance starts at `P = δ I`, a ridge penalty 1/δ (decaying as λᵗ) |
/// | `fit_intercept` | `true` | bool | whether to learn `b_out` (as the weight of a constant input 1, penalized by 1/δ like the others) |
///
/// ```
/// let config = resq::readout::RlsConfig { forgetting: 0.99, ..Default::default() };
/// assert!(config.validate().is_ok());
/// assert!(resq::readout::RlsConfig { delta: 0.0, ..config }.validate().is_err());
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(remote = "Self"))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct RlsConfig {
    /// Forgetting factor λ ∈ (0, 1].
    pub forgetting: f64,
    /// Initial inverse-covariance scale δ > 0 (`P₀ = δ I`).
    pub delta: f64,
    /// Whether to fit an intercept.
    pub fit_intercept: bool,
}

#[cfg(feature = "serde")]
crate::io::validated_on_load!(RlsConfig, "rls config");

impl Default for RlsConfig {
    /// λ = 1, δ = 1e4, intercept (see the table on [`RlsConfig`]).
    ///
    /// ```
    /// assert_eq!(resq::readout::RlsConfig::default().forgetting, 1.0);
    /// ```
    fn default() -> Self {
        RlsConfig {
            forgetting: 1.0,
            delta: 1e4,
            fit_intercept: true,
        }
    }
}

impl RlsConfig {
    /// Checks the ranges of the table on [`RlsConfig`].
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `forgetting` or `delta`.
    ///
    /// ```
    /// let bad = resq::readout::RlsConfig { forgetting: 1.5, ..Default::default() };
    /// assert!(matches!(bad.validate(), Err(resq::Error::InvalidParameter { name: "forgetting", .. })));
    /// ```
    pub fn validate(&self) -> Result<()> {
        check_range("forgetting", self.forgetting, 0.0, 1.0, false, "in (0, 1]")?;
        check_range(
            "delta",
            self.delta,
            0.0,
            f64::INFINITY,
            true,
            "finite and > 0",
        )
    }
}

/// Recursive least squares: the exact minimizer of
/// `Σ_t λ^(T−t) ‖y_t − W x_t‖² + λ^T / δ ‖W‖²` after every sample, in O(n²) per sample
/// (n = features + 1 with an intercept) and no allocation (Haykin, *Adaptive Filter
/// Theory*, ch. 10; ReservoirPy's `RLS` node, FORCE learning of Sussillo & Abbott 2009).
///
/// Per sample, with `k = P x`: gain `g = k / (λ + xᵀ k)`, `W += (y − W x) gᵀ`,
/// `P = (P − k kᵀ / (λ + xᵀ k)) / λ`.
///
/// With λ = 1 the weights after T samples are the ridge solution with penalty 1/δ on the
/// same samples (also on the intercept). Multi-output: all outputs share `P`, so extra
/// outputs cost O(n) each.
///
/// # Numerical guards
/// Only P's lower triangle is stored (packed), so P is exactly symmetric by
/// construction. Each update checks, before anything changes, that `xᵀ P x ≥ 0` and that
/// every new diagonal entry of P is positive and finite; if not, P has lost positive
/// definiteness (rounding after very many samples in few directions, or P overflowing
/// when λ < 1 and some direction is never excited) and the update is refused with
/// [`Error::NotPositiveDefinite`] — never NaN weights.
///
/// # Performance
/// One update is one pass over the packed triangle (n(n+1)/2 entries): the rank-1
/// downdate of the previous sample is applied lazily in the same pass that computes the
/// next `P x`, so P is read and written once per sample — the memory traffic of a single
/// symmetric rank-1 update.
///
/// ```
/// use resq::readout::{Rls, RlsConfig, Trainer};
/// // Two outputs, y0 = x0 + x1 and y1 = x0 − x1, learned sample by sample.
/// let mut rls = Rls::new(2, 2, RlsConfig { fit_intercept: false, ..Default::default() })?;
/// for (x0, x1) in [(1.0, 0.0), (0.0, 1.0), (1.0, 1.0), (2.0, -1.0)] {
///     rls.train(&[x0, x1], &[x0 + x1, x0 - x1])?;
/// }
/// let readout = rls.readout()?;
/// assert!((readout.predict(&[3.0, 2.0])?[0] - 5.0).abs() < 1e-3);
/// assert!((readout.predict(&[3.0, 2.0])?[1] - 1.0).abs() < 1e-3);
/// # Ok::<(), resq::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct Rls {
    config: RlsConfig,
    n_features: usize,
    n_outputs: usize,
    /// Features + intercept.
    dim: usize,
    /// Lower triangle of the stored P̃, packed by rows. The true inverse covariance is
    /// `P = (P̃ − u uᵀ) · scale` until the next update applies the pending downdate.
    p: Vec<f64>,
    /// Pending rank-1 downdate factor.
    u: Vec<f64>,
    /// Pending scale (1 / λ, or 1 when nothing is pending).
    scale: f64,
    /// Weights, n_outputs × dim row-major (the intercept last).
    w: Vec<f64>,
    /// Augmented input (scratch).
    x: Vec<f64>,
    /// `P x` (scratch).
    k: Vec<f64>,
    samples: u64,
}

impl Rls {
    /// A learner for `n_features` inputs and `n_outputs` targets, W = 0, `P = δ I`.
    /// Memory: (n+1)(n+2)/2 + O(n · outputs) f64s.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a zero size or an invalid `config`, or (`n_features`)
    /// if the triangle's size overflows; [`Error::TooLarge`] if the triangle and the
    /// weights cannot be allocated.
    ///
    /// ```
    /// let rls = resq::readout::Rls::new(3, 1, Default::default())?;
    /// assert_eq!(rls.inverse_covariance()?[0], 1e4); // δ
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn new(n_features: usize, n_outputs: usize, config: RlsConfig) -> Result<Self> {
        config.validate()?;
        check_sizes(n_features, n_outputs)?;
        let dim = augmented_dim(n_features, config.fit_intercept)?;
        let packed = dim
            .checked_add(1)
            .and_then(|d1| d1.checked_mul(dim))
            .map(|twice| twice / 2)
            .filter(|&len| len.checked_mul(8).is_some_and(|b| b <= isize::MAX as usize))
            .ok_or(Error::InvalidParameter {
                name: "n_features",
                value: n_features.to_string(),
                expected: "small enough for an (n+1)² / 2 f64 triangle",
            })?;
        use crate::memory::{check_obtainable, product, try_filled};
        // Everything at once first (one reservation, released), then each buffer.
        let values = (packed as u128)
            .saturating_add(product(n_outputs, dim))
            .saturating_add(3 * dim as u128);
        check_obtainable("RLS state", values.saturating_mul(8))?;
        let mut p = try_filled("RLS inverse covariance", packed as u128, 0.0)?;
        for i in 0..dim {
            p[diagonal_index(i)] = config.delta;
        }
        Ok(Rls {
            config,
            n_features,
            n_outputs,
            dim,
            p,
            u: try_filled("RLS state", dim as u128, 0.0)?,
            scale: 1.0,
            w: try_filled("RLS weights", product(n_outputs, dim), 0.0)?,
            x: try_filled("RLS state", dim as u128, 0.0)?,
            k: try_filled("RLS state", dim as u128, 0.0)?,
            samples: 0,
        })
    }

    /// The configuration.
    ///
    /// ```
    /// let rls = resq::readout::Rls::new(1, 1, Default::default())?;
    /// assert_eq!(rls.config().delta, 1e4);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn config(&self) -> &RlsConfig {
        &self.config
    }

    /// The current inverse covariance P, dense row-major (n+1)² with an intercept
    /// (the constant input last), n² without. O(n²), allocates (twice the packed
    /// triangle that [`new`](Self::new) reserved).
    ///
    /// # Errors
    /// [`Error::TooLarge`] if the dense matrix cannot be allocated.
    ///
    /// ```
    /// use resq::readout::{Rls, RlsConfig, Trainer};
    /// let mut rls = Rls::new(1, 1, RlsConfig { delta: 1.0, fit_intercept: false, ..Default::default() })?;
    /// rls.train(&[1.0], &[0.0])?;
    /// assert!((rls.inverse_covariance()?[0] - 0.5).abs() < 1e-15); // (1/δ + x²)⁻¹
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn inverse_covariance(&self) -> Result<Vec<f64>> {
        let d = self.dim;
        let mut dense =
            crate::memory::try_filled("RLS inverse covariance", crate::memory::product(d, d), 0.0)?;
        for i in 0..d {
            for j in 0..=i {
                let v = (self.p[diagonal_index(i) - i + j] - self.u[i] * self.u[j]) * self.scale;
                dense[i * d + j] = v;
                dense[j * d + i] = v;
            }
        }
        Ok(dense)
    }

    /// Applies the pending downdate to P̃ and computes `k = P x` (x = `self.x`), in one
    /// pass over the triangle. Afterwards nothing is pending.
    fn settle_and_multiply(&mut self) {
        settle_and_multiply(&mut self.p, &self.u, &self.x, &mut self.k, self.scale);
        self.u.fill(0.0);
        self.scale = 1.0;
    }
}

crate::simd::simd_dispatch! {
    /// `P̃ ← (P̃ − u uᵀ) · s` on the packed lower triangle and `k = P̃ x` with the new
    /// values, two rows at a time: entry (i, j < i) adds to k_i (a dot product) and k_j
    /// (an axpy shared by the two rows), so each entry is loaded and stored once. Multiply–adds fused through
    /// `f64::mul_add` (correctly rounded everywhere), in a fixed order: the same bits on
    /// every instruction set.
    fn settle_and_multiply(p: &mut [f64], u: &[f64], x: &[f64], k: &mut [f64], s: f64)
        => settle_and_multiply_portable;
}

#[inline(always)]
fn settle_and_multiply_portable(p: &mut [f64], u: &[f64], x: &[f64], k: &mut [f64], s: f64) {
    const LANES: usize = 8;
    k.fill(0.0);
    let dim = x.len();
    let mut start = 0;
    let mut i = 0;
    // Rows i and i + 1 together: each k_j (j < i) is loaded and stored once for both.
    while i + 1 < dim {
        let (row_a, rest) = p[start..start + 2 * i + 3].split_at_mut(i + 1);
        start += 2 * i + 3;
        let (row_a, diagonal_a) = row_a.split_at_mut(i);
        let (row_b, corner_b) = rest.split_at_mut(i); // corner: entries (i+1, i), (i+1, i+1)
        let (ua, ub, xa, xb) = (u[i], u[i + 1], x[i], x[i + 1]);
        let (k_lower, k_rest) = k.split_at_mut(i);
        let (a_chunks, a_tail) = row_a.as_chunks_mut::<LANES>();
        let (b_chunks, b_tail) = row_b.as_chunks_mut::<LANES>();
        let (u_chunks, u_tail) = u[..i].as_chunks::<LANES>();
        let (x_chunks, x_tail) = x[..i].as_chunks::<LANES>();
        let (k_chunks, k_tail) = k_lower.as_chunks_mut::<LANES>();
        let (mut lanes_a, mut lanes_b) = ([0.0f64; LANES], [0.0f64; LANES]);
        for ((((a8, b8), u8), x8), k8) in a_chunks
            .iter_mut()
            .zip(b_chunks)
            .zip(u_chunks)
            .zip(x_chunks)
            .zip(k_chunks)
        {
            for l in 0..LANES {
                let va = (-ua).mul_add(u8[l], a8[l]) * s;
                let vb = (-ub).mul_add(u8[l], b8[l]) * s;
                a8[l] = va;
                b8[l] = vb;
                lanes_a[l] = va.mul_add(x8[l], lanes_a[l]);
                lanes_b[l] = vb.mul_add(x8[l], lanes_b[l]);
                k8[l] = vb.mul_add(xb, va.mul_add(xa, k8[l]));
            }
        }
        let (mut tail_a, mut tail_b) = (0.0, 0.0);
        for ((((a1, b1), &u1), &x1), k1) in a_tail
            .iter_mut()
            .zip(b_tail)
            .zip(u_tail)
            .zip(x_tail)
            .zip(k_tail)
        {
            let va = (-ua).mul_add(u1, *a1) * s;
            let vb = (-ub).mul_add(u1, *b1) * s;
            *a1 = va;
            *b1 = vb;
            tail_a = va.mul_add(x1, tail_a);
            tail_b = vb.mul_add(x1, tail_b);
            *k1 = vb.mul_add(xb, va.mul_add(xa, *k1));
        }
        let da = (-ua).mul_add(ua, diagonal_a[0]) * s;
        let c = (-ub).mul_add(ua, corner_b[0]) * s;
        let db = (-ub).mul_add(ub, corner_b[1]) * s;
        diagonal_a[0] = da;
        corner_b[0] = c;
        corner_b[1] = db;
        k_rest[0] += c.mul_add(xb, da.mul_add(xa, sum_lanes(&lanes_a) + tail_a));
        k_rest[1] += db.mul_add(xb, c.mul_add(xa, sum_lanes(&lanes_b) + tail_b));
        i += 2;
    }
    if i < dim {
        let row = &mut p[start..=start + i];
        let (row, diagonal) = row.split_at_mut(i);
        let (ui, xi) = (u[i], x[i]);
        let (k_lower, k_rest) = k.split_at_mut(i);
        let mut dot = 0.0;
        for (((pj, &uj), &xj), kj) in row.iter_mut().zip(&u[..i]).zip(&x[..i]).zip(k_lower) {
            let v = (-ui).mul_add(uj, *pj) * s;
            *pj = v;
            dot = v.mul_add(xj, dot);
            *kj = v.mul_add(xi, *kj);
        }
        let d = (-ui).mul_add(ui, diagonal[0]) * s;
        diagonal[0] = d;
        k_rest[0] += d.mul_add(xi, dot);
    }
}

/// The fixed-order sum of the running sums. Out of line, like `simd::combine`: inlined,
/// its cross-lane pattern stops LLVM from keeping the sums in vector registers.
#[inline(never)]
fn sum_lanes(lanes: &[f64; 8]) -> f64 {
    ((lanes[0] + lanes[4]) + (lanes[1] + lanes[5]))
        + ((lanes[2] + lanes[6]) + (lanes[3] + lanes[7]))
}

/// Index of entry (i, i) in the row-packed lower triangle.
fn diagonal_index(i: usize) -> usize {
    i * (i + 1) / 2 + i
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl Trainer for Rls {
    fn n_features(&self) -> usize {
        self.n_features
    }
    fn n_outputs(&self) -> usize {
        self.n_outputs
    }
    fn samples(&self) -> u64 {
        self.samples
    }

    /// One RLS update: O(n²) time, no allocation.
    fn train(&mut self, x: &[f64], y: &[f64]) -> Result<()> {
        augment(&mut self.x, x, y, self.n_outputs, self.config.fit_intercept)?;
        // Settling the previous downdate changes P̃'s representation, not P.
        self.settle_and_multiply();
        let lambda = self.config.forgetting;
        let quadratic = dot(&self.x, &self.k);
        let lost = |value| Error::NotPositiveDefinite {
            what: "RLS inverse covariance",
            samples: self.samples,
            value,
        };
        if !(quadratic >= 0.0 && quadratic.is_finite()) {
            return Err(lost(quadratic));
        }
        let denominator = lambda + quadratic;
        let (inverse, inverse_lambda) = (1.0 / denominator, 1.0 / lambda);
        for (i, &ki) in self.k.iter().enumerate() {
            let next = (self.p[diagonal_index(i)] - ki * ki * inverse) * inverse_lambda;
            if !(next > 0.0 && next.is_finite()) {
                return Err(lost(next));
            }
        }
        for (w, &target) in self.w.chunks_exact_mut(self.dim).zip(y) {
            let step = (target - dot(w, &self.x)) / denominator;
            for (wj, &kj) in w.iter_mut().zip(&self.k) {
                *wj += step * kj;
            }
        }
        let inverse_root = inverse.sqrt();
        for (u, &k) in self.u.iter_mut().zip(&self.k) {
            *u = k * inverse_root;
        }
        self.scale = inverse_lambda;
        self.samples += 1;
        Ok(())
    }

    /// The current weights, O(n · outputs).
    /// Its diagnostics: the samples, their total weight Σ λᵏ (k = 0 … T−1: each sample
    /// weighs λ^age), [`SolverUsed::Rls`].
    fn readout(&self) -> Result<Readout> {
        let lambda = self.config.forgetting;
        let t = self.samples as f64;
        let total_weight = if lambda == 1.0 {
            t
        } else {
            // (1 − λᵀ) / (1 − λ): λᵀ near 1 would cancel in 1 − λᵀ, so through exp_m1
            // (1 − λ itself is exact for λ ≥ 1/2, by Sterbenz's lemma).
            -(t * lambda.ln()).exp_m1() / (1.0 - lambda)
        };
        let diagnostics = FitDiagnostics::online(self.samples, total_weight, SolverUsed::Rls);
        split_weights(&self.w, self.n_features, self.dim, diagnostics)
    }
}

/// A [`Readout`] from augmented weights (n_outputs × dim, the intercept last if
/// `dim > n_features`).
pub(crate) fn split_weights(
    w: &[f64],
    n_features: usize,
    dim: usize,
    diagnostics: FitDiagnostics,
) -> Result<Readout> {
    let mut weights = Vec::with_capacity(w.len());
    let mut intercept = Vec::with_capacity(w.len() / dim);
    for row in w.chunks_exact(dim) {
        weights.extend_from_slice(&row[..n_features]);
        intercept.push(row.get(n_features).copied().unwrap_or(0.0));
    }
    Readout::from_parts(n_features, intercept.len(), weights, intercept, diagnostics)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::readout::{NormalEquations, Ridge, Solver};
    use rand::RngExt;

    fn random_rows(rows: usize, n: usize, seed: u64) -> Vec<f64> {
        let mut rng = crate::seeded_rng(seed);
        (0..rows * n)
            .map(|_| rng.random::<f64>() * 2.0 - 1.0)
            .collect()
    }

    #[test]
    fn forgetting_one_is_the_ridge_solution_with_penalty_one_over_delta() {
        // An even and an odd size: the kernel pairs rows, the odd one has a last single.
        for n in [12, 13] {
            matches_ridge(n);
        }
    }

    fn matches_ridge(n: usize) {
        let (m, rows, delta) = (3, 400, 0.5);
        let xs = random_rows(rows, n, 1);
        let ys: Vec<f64> = xs
            .chunks_exact(n)
            .enumerate()
            .flat_map(|(t, x)| {
                let s: f64 = x.iter().enumerate().map(|(j, v)| v * j as f64).sum();
                [s, x[0] - x[3], (t % 5) as f64]
            })
            .collect();
        let config = RlsConfig {
            forgetting: 1.0,
            delta,
            fit_intercept: false,
        };
        let mut rls = Rls::new(n, m, config).unwrap();
        rls.train_batch(&xs, &ys).unwrap();
        let mut eq = NormalEquations::new(n, m).unwrap();
        eq.add_batch(&xs, &ys).unwrap();
        let ridge = Ridge {
            lambda: 1.0 / delta,
            fit_intercept: false,
            solver: Solver::Cholesky,
            ..Ridge::default()
        };
        let batch = eq.solve(&ridge).unwrap();
        let online = rls.readout().unwrap();
        for (a, b) in online.weights().iter().zip(batch.weights()) {
            assert!((a - b).abs() < 1e-10 * (1.0 + b.abs()), "{a} vs {b}");
        }
        // And P is the inverse of the regularized Gram matrix.
        let p = rls.inverse_covariance().unwrap();
        for i in 0..n {
            for j in 0..n {
                let gram: f64 = (0..n)
                    .map(|l| {
                        let g = eq.gram(i, l) + if i == l { 1.0 / delta } else { 0.0 };
                        g * p[l * n + j]
                    })
                    .sum();
                let identity = if i == j { 1.0 } else { 0.0 };
                assert!((gram - identity).abs() < 1e-10, "({i},{j}) {gram}");
            }
        }
    }

    #[test]
    fn intercept_is_the_weight_of_a_constant_input() {
        let (n, rows) = (4, 300);
        let xs = random_rows(rows, n, 2);
        let ys: Vec<f64> = xs
            .chunks_exact(n)
            .map(|x| x[1] - 2.0 * x[2] + 3.0)
            .collect();
        // δ = 1e8: a negligible ridge, so the noise-free fit recovers the intercept.
        let config = RlsConfig {
            delta: 1e8,
            ..RlsConfig::default()
        };
        let mut with = Rls::new(n, 1, config).unwrap();
        with.train_batch(&xs, &ys).unwrap();
        let augmented: Vec<f64> = xs
            .chunks_exact(n)
            .flat_map(|x| x.iter().copied().chain([1.0]))
            .collect();
        let config = RlsConfig {
            fit_intercept: false,
            ..config
        };
        let mut without = Rls::new(n + 1, 1, config).unwrap();
        without.train_batch(&augmented, &ys).unwrap();
        let (a, b) = (with.readout().unwrap(), without.readout().unwrap());
        assert_eq!(a.weights(), &b.weights()[..n]);
        assert_eq!(a.intercept()[0], b.weights()[n]);
        assert!((a.intercept()[0] - 3.0).abs() < 1e-6);
    }

    #[test]
    fn forgetting_tracks_weights_that_change_midway() {
        let (n, rows) = (5, 2_000);
        let xs = random_rows(rows, n, 3);
        let before = [1.0, -1.0, 0.5, 0.0, 2.0];
        let after = [-1.0, 0.5, 0.0, 3.0, -2.0];
        let ys: Vec<f64> = xs
            .chunks_exact(n)
            .enumerate()
            .map(|(t, x)| {
                let w = if t < rows / 2 { &before } else { &after };
                dot(w, x)
            })
            .collect();
        let forgetting = |lambda| {
            let config = RlsConfig {
                forgetting: lambda,
                delta: 100.0,
                fit_intercept: false,
            };
            let mut rls = Rls::new(n, 1, config).unwrap();
            rls.train_batch(&xs, &ys).unwrap();
            rls.readout().unwrap().weights().to_vec()
        };
        let tracking = forgetting(0.98);
        for (w, target) in tracking.iter().zip(after) {
            assert!((w - target).abs() < 1e-6, "{w} vs {target}");
        }
        // Without forgetting, the first half still pulls the fit away (a control that
        // shows the data do need forgetting).
        let remembering = forgetting(1.0);
        let miss = remembering
            .iter()
            .zip(after)
            .map(|(w, t)| (w - t).abs())
            .fold(0.0, f64::max);
        assert!(miss > 0.5, "{miss}");
    }

    #[test]
    fn bad_input_and_bad_config_are_typed_errors_and_change_nothing() {
        let mut rls = Rls::new(2, 1, RlsConfig::default()).unwrap();
        rls.train(&[0.5, 0.25], &[1.0]).unwrap();
        let before = (rls.inverse_covariance().unwrap(), rls.readout().unwrap());
        assert!(matches!(
            rls.train(&[1.0], &[1.0]),
            Err(Error::DimensionMismatch { what: "x", .. })
        ));
        assert!(matches!(
            rls.train(&[1.0, f64::NAN], &[1.0]),
            Err(Error::NotFinite {
                what: "x",
                index: 1
            })
        ));
        assert!(matches!(
            rls.train_batch(&[1.0, 2.0, 3.0], &[1.0]),
            Err(Error::DimensionMismatch { .. })
        ));
        assert_eq!(
            before,
            (rls.inverse_covariance().unwrap(), rls.readout().unwrap())
        );
        for (forgetting, delta, name) in [
            (0.0, 1.0, "forgetting"),
            (1.01, 1.0, "forgetting"),
            (f64::NAN, 1.0, "forgetting"),
            (1.0, -1.0, "delta"),
            (1.0, f64::INFINITY, "delta"),
        ] {
            let config = RlsConfig {
                forgetting,
                delta,
                fit_intercept: true,
            };
            assert!(matches!(
                Rls::new(1, 1, config),
                Err(Error::InvalidParameter { name: got, .. }) if got == name
            ));
        }
    }

    #[test]
    fn overflowing_inverse_covariance_is_reported_not_nan() {
        // λ < 1 and the second feature never excited: P's (1,1) entry grows as λ⁻ᵗ
        // until it would overflow; the update that would make it infinite is refused.
        let config = RlsConfig {
            forgetting: 0.5,
            delta: 1.0,
            fit_intercept: false,
        };
        let mut rls = Rls::new(2, 1, config).unwrap();
        let mut failure = None;
        for t in 0..2_000 {
            if let Err(e) = rls.train(&[1.0, 0.0], &[1.0]) {
                failure = Some((t, e));
                break;
            }
        }
        let (t, e) = failure.expect("P must overflow within 1 100 halvings");
        assert!(matches!(e, Error::NotPositiveDefinite { samples, .. } if samples == t as u64));
        assert!(t > 1_000, "2^t overflows f64 near t = 1024, failed at {t}");
        let readout = rls.readout().unwrap();
        assert!(readout.weights().iter().all(|w| w.is_finite()));
        assert!((readout.weights()[0] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn total_weight_is_the_sum_of_the_forgetting_powers_and_zero_before_any_sample() {
        let config = RlsConfig {
            forgetting: 0.9,
            ..RlsConfig::default()
        };
        let mut rls = Rls::new(3, 1, config).unwrap();
        let weight = |rls: &Rls| rls.readout().unwrap().diagnostics().total_weight;
        assert_eq!(weight(&rls).to_bits(), 0.0f64.to_bits()); // +0: −(−0).exp_m1() / (1 − λ)
        let x = random_rows(5, 3, 4);
        for row in x.chunks_exact(3) {
            rls.train(row, &[row[0]]).unwrap();
        }
        let by_hand: f64 = (0..5).map(|k| 0.9f64.powi(k)).sum();
        assert!((weight(&rls) - by_hand).abs() < 1e-14 * by_hand);
    }
}
