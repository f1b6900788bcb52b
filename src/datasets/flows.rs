//! Chaotic flows integrated by RK4: Lorenz and Rössler.

use crate::{Error, Result};

/// The largest Lyapunov exponent of the Lorenz system at the classical parameters
/// (σ, ρ, β) = (10, 28, 8/3), per unit time: one Lyapunov time is 1 / 0.906 ≈ 1.10.
///
/// ```
/// assert_eq!(resq::datasets::LORENZ_LYAPUNOV_EXPONENT, 0.906);
/// ```
pub const LORENZ_LYAPUNOV_EXPONENT: f64 = 0.906;

/// Integration settings shared by the flows: classical RK4 with step `dt`, keeping every
/// `subsample`-th state, so samples are `dt · subsample` apart in time.
///
/// ```
/// let s = resq::datasets::FlowSampling::default();
/// assert_eq!((s.dt, s.subsample), (0.01, 1));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowSampling {
    /// RK4 step, finite and > 0.
    pub dt: f64,
    /// Integration steps per returned sample, ≥ 1.
    pub subsample: usize,
    /// Samples integrated and dropped first.
    pub transient: usize,
}

impl Default for FlowSampling {
    /// dt = 0.01, every step kept, no transient.
    fn default() -> Self {
        FlowSampling {
            dt: 0.01,
            subsample: 1,
            transient: 0,
        }
    }
}

/// The Lorenz system `ẋ = σ(y − x)`, `ẏ = x(ρ − z) − y`, `ż = xy − βz`.
///
/// ```
/// let l = resq::datasets::Lorenz::default();
/// assert_eq!((l.sigma, l.rho, l.initial), (10.0, 28.0, [1.0, 1.0, 1.0]));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lorenz {
    /// σ (10).
    pub sigma: f64,
    /// ρ (28).
    pub rho: f64,
    /// β (8/3).
    pub beta: f64,
    /// The state at t = 0 ((1, 1, 1)).
    pub initial: [f64; 3],
}

impl Default for Lorenz {
    fn default() -> Self {
        Lorenz {
            sigma: 10.0,
            rho: 28.0,
            beta: 8.0 / 3.0,
            initial: [1.0, 1.0, 1.0],
        }
    }
}

/// The Rössler system `ẋ = −y − z`, `ẏ = x + a y`, `ż = b + z (x − c)`.
///
/// ```
/// let r = resq::datasets::Rossler::default();
/// assert_eq!((r.a, r.b, r.c), (0.2, 0.2, 5.7));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rossler {
    /// a (0.2).
    pub a: f64,
    /// b (0.2).
    pub b: f64,
    /// c (5.7).
    pub c: f64,
    /// The state at t = 0 ((1, 1, 1)).
    pub initial: [f64; 3],
}

impl Default for Rossler {
    fn default() -> Self {
        Rossler {
            a: 0.2,
            b: 0.2,
            c: 5.7,
            initial: [1.0, 1.0, 1.0],
        }
    }
}

/// `len` samples (row-major len × 3) of the Lorenz system, the first at
/// t = (transient + 1) · dt · subsample. O((transient + len) · subsample).
///
/// # Errors
/// [`Error::InvalidParameter`] for a bad `dt` or `subsample`, or (`len`) if transient +
/// len overflows; [`Error::TooLarge`] if `len` samples cannot be allocated;
/// [`Error::NotFinite`] if the integration overflows (e.g. a far too large dt).
///
/// ```
/// use resq::datasets::{FlowSampling, Lorenz, lorenz};
/// let xyz = lorenz(&Lorenz::default(), &FlowSampling::default(), 1_000)?;
/// assert_eq!(xyz.len(), 3_000);
/// assert!(xyz.iter().all(|v| v.abs() < 60.0)); // bounded attractor
/// # Ok::<(), resq::Error>(())
/// ```
pub fn lorenz(system: &Lorenz, sampling: &FlowSampling, len: usize) -> Result<Vec<f64>> {
    let Lorenz {
        sigma, rho, beta, ..
    } = *system;
    integrate(
        |[x, y, z]| [sigma * (y - x), x * (rho - z) - y, x * y - beta * z],
        system.initial,
        sampling,
        len,
    )
}

/// `len` samples (row-major len × 3) of the Rössler system; sampling as [`lorenz`].
///
/// # Errors
/// As [`lorenz`].
///
/// ```
/// use resq::datasets::{FlowSampling, Rossler, rossler};
/// let xyz = rossler(&Rossler::default(), &FlowSampling { dt: 0.05, ..FlowSampling::default() }, 500)?;
/// assert_eq!(xyz.len(), 1_500);
/// # Ok::<(), resq::Error>(())
/// ```
pub fn rossler(system: &Rossler, sampling: &FlowSampling, len: usize) -> Result<Vec<f64>> {
    let Rossler { a, b, c, .. } = *system;
    integrate(
        |[x, y, z]| [-y - z, x + a * y, b + z * (x - c)],
        system.initial,
        sampling,
        len,
    )
}

/// Classical RK4 of a 3-dimensional autonomous flow.
fn integrate(
    field: impl Fn([f64; 3]) -> [f64; 3],
    initial: [f64; 3],
    sampling: &FlowSampling,
    len: usize,
) -> Result<Vec<f64>> {
    let FlowSampling {
        dt,
        subsample,
        transient,
    } = *sampling;
    if !(dt.is_finite() && dt > 0.0) {
        return Err(Error::InvalidParameter {
            name: "dt",
            value: dt.to_string(),
            expected: "finite and > 0",
        });
    }
    if subsample == 0 {
        return Err(Error::InvalidParameter {
            name: "subsample",
            value: "0".into(),
            expected: ">= 1",
        });
    }
    crate::error::check_finite("initial", &initial)?;
    let axpy =
        |s: [f64; 3], h: f64, k: [f64; 3]| [s[0] + h * k[0], s[1] + h * k[1], s[2] + h * k[2]];
    let samples = transient.checked_add(len).ok_or(Error::InvalidParameter {
        name: "len",
        value: len.to_string(),
        expected: "transient + len to fit in usize",
    })?;
    let mut out =
        crate::memory::try_with_capacity::<f64>("flow series", crate::memory::product(len, 3))?;
    let mut s = initial;
    for sample in 0..samples {
        for _ in 0..subsample {
            let k1 = field(s);
            let k2 = field(axpy(s, 0.5 * dt, k1));
            let k3 = field(axpy(s, 0.5 * dt, k2));
            let k4 = field(axpy(s, dt, k3));
            for i in 0..3 {
                s[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        if s.iter().any(|v| !v.is_finite()) {
            return Err(Error::NotFinite {
                what: "flow integration (sample)",
                index: sample,
            });
        }
        if sample >= transient {
            out.extend_from_slice(&s);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// State at t = 0.5 with steps dt.
    fn lorenz_at_half(dt: f64) -> [f64; 3] {
        let steps = (0.5 / dt).round() as usize;
        let s = FlowSampling {
            dt,
            subsample: steps,
            transient: 0,
        };
        let v = lorenz(&Lorenz::default(), &s, 1).unwrap();
        [v[0], v[1], v[2]]
    }

    #[test]
    fn rk4_converges_at_fourth_order() {
        let (a, b, c) = (
            lorenz_at_half(0.004),
            lorenz_at_half(0.002),
            lorenz_at_half(0.001),
        );
        let dist = |p: [f64; 3], q: [f64; 3]| {
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        };
        let ratio = dist(a, b) / dist(b, c);
        assert!(
            (12.0..20.0).contains(&ratio),
            "error ratio {ratio}, 16 for order 4"
        );
    }

    #[test]
    fn fixed_points_stay_fixed() {
        let l = Lorenz::default();
        let r = (l.beta * (l.rho - 1.0)).sqrt();
        let at_fixed = Lorenz {
            initial: [r, r, l.rho - 1.0],
            ..l
        };
        let v = lorenz(&at_fixed, &FlowSampling::default(), 100).unwrap();
        for row in v.chunks(3) {
            assert!((row[0] - r).abs() < 1e-9 && (row[2] - 27.0).abs() < 1e-9);
        }
        // Rössler: x = a·z₀ − … ; the fixed point with z = (c − √(c² − 4ab)) / (2a).
        let ro = Rossler::default();
        let z = (ro.c - (ro.c * ro.c - 4.0 * ro.a * ro.b).sqrt()) / (2.0 * ro.a);
        let fixed = Rossler {
            initial: [ro.a * z, -z, z],
            ..ro
        };
        let v = rossler(&fixed, &FlowSampling::default(), 50).unwrap();
        for row in v.chunks(3) {
            assert!((row[0] - ro.a * z).abs() < 1e-9 && (row[2] - z).abs() < 1e-9);
        }
    }

    #[test]
    fn lengths_beyond_any_allocation_are_typed_errors() {
        let once = FlowSampling {
            transient: 0,
            ..FlowSampling::default()
        };
        for len in [usize::MAX, 1 << 58] {
            let r = lorenz(&Lorenz::default(), &once, len);
            assert!(
                matches!(
                    r,
                    Err(Error::TooLarge {
                        what: "flow series",
                        ..
                    })
                ),
                "{r:?}"
            );
        }
        let with_transient = FlowSampling {
            transient: 10,
            ..once
        };
        let r = rossler(&Rossler::default(), &with_transient, usize::MAX);
        assert!(
            matches!(r, Err(Error::InvalidParameter { name: "len", .. })),
            "{r:?}"
        );
    }

    #[test]
    fn bad_sampling_is_a_typed_error() {
        let s = FlowSampling {
            dt: 0.0,
            ..FlowSampling::default()
        };
        assert!(matches!(
            lorenz(&Lorenz::default(), &s, 3),
            Err(Error::InvalidParameter { name: "dt", .. })
        ));
        let huge = FlowSampling {
            dt: 10.0,
            ..FlowSampling::default()
        };
        assert!(matches!(
            lorenz(&Lorenz::default(), &huge, 50),
            Err(Error::NotFinite { .. })
        ));
    }
}
