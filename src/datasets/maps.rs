//! Chaotic maps: Hénon and logistic.

use crate::{Error, Result};

/// `len` iterates (row-major len × 2) of the Hénon map `x' = 1 − a x² + y`, `y' = b x`
/// from (x₀, y₀), the first being the image of (x₀, y₀); the classical chaotic map has
/// a = 1.4, b = 0.3. O(len).
///
/// # Errors
/// [`Error::NotFinite`] for a non-finite parameter or an orbit that escapes to infinity
/// (with the iterate).
///
/// ```
/// let xy = resq::datasets::henon(1.4, 0.3, [0.0, 0.0], 2)?;
/// assert_eq!(xy, vec![1.0, 0.0, 1.0 - 1.4, 0.3]);
/// # Ok::<(), resq::Error>(())
/// ```
pub fn henon(a: f64, b: f64, start: [f64; 2], len: usize) -> Result<Vec<f64>> {
    crate::error::check_finite("henon parameters", &[a, b, start[0], start[1]])?;
    let (mut x, mut y) = (start[0], start[1]);
    let mut out = Vec::with_capacity(2 * len);
    for k in 0..len {
        (x, y) = (1.0 - a * x * x + y, b * x);
        if !(x.is_finite() && y.is_finite()) {
            return Err(Error::NotFinite {
                what: "henon orbit (iterate)",
                index: k,
            });
        }
        out.extend_from_slice(&[x, y]);
    }
    Ok(out)
}

/// `len` iterates of the logistic map `x' = r x (1 − x)` from x₀, the first being the
/// image of x₀ (r = 4 is fully chaotic). O(len).
///
/// # Errors
/// [`Error::InvalidParameter`] unless r ∈ [0, 4] and x₀ ∈ [0, 1] (the invariant interval).
///
/// ```
/// let x = resq::datasets::logistic(4.0, 0.25, 2)?;
/// assert_eq!(x, vec![0.75, 0.75]); // 0.75 is a fixed point at r = 4
/// # Ok::<(), resq::Error>(())
/// ```
pub fn logistic(r: f64, x0: f64, len: usize) -> Result<Vec<f64>> {
    if !(0.0..=4.0).contains(&r) {
        return Err(Error::InvalidParameter {
            name: "r",
            value: r.to_string(),
            expected: "in [0, 4]",
        });
    }
    if !(0.0..=1.0).contains(&x0) {
        return Err(Error::InvalidParameter {
            name: "x0",
            value: x0.to_string(),
            expected: "in [0, 1]",
        });
    }
    let mut x = x0;
    Ok((0..len)
        .map(|_| {
            x = r * x * (1.0 - x);
            x
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn henon_by_hand() {
        let xy = henon(1.4, 0.3, [0.0, 0.0], 3).unwrap();
        // (0,0) → (1, 0) → (−0.4, 0.3) → (1 − 1.4·0.16 + 0.3, −0.12) = (1.076, −0.12).
        let want = [1.0, 0.0, -0.4, 0.3, 1.076, -0.12];
        for (g, w) in xy.iter().zip(want) {
            assert!((g - w).abs() < 1e-15, "{g} vs {w}");
        }
        assert!(henon(1.4, 0.3, [10.0, 0.0], 20).is_err()); // escapes
    }

    #[test]
    fn logistic_at_four_is_the_doubling_map_in_angle() {
        // x₀ = sin²θ gives x_k = sin²(2ᵏ θ).
        let theta: f64 = 0.3;
        let x = logistic(4.0, theta.sin().powi(2), 20).unwrap();
        for (k, &v) in x.iter().enumerate() {
            let exact = (2f64.powi(k as i32 + 1) * theta).sin().powi(2);
            // Rounding grows like 2ᵏ·ε.
            assert!(
                (v - exact).abs() < 1e-15 * 2f64.powi(k as i32 + 2),
                "k = {k}"
            );
        }
        assert!(logistic(4.5, 0.5, 1).is_err());
    }
}
