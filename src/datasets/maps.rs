//! Chaotic maps: Hénon and logistic.

use crate::{Error, Result};

/// `len` iterates (row-major len × 2) of the Hénon map `x' = 1 − a x² + y`, `y' = b x`
/// from (x₀, y₀), the first being the image of (x₀, y₀); the classical chaotic map has
/// a = 1.4, b = 0.3. O(len).
///
/// # Errors
/// [`Error::NotFinite`] for a non-finite parameter, or (what = `"henon orbit (escapes from
/// iterate)"`) for an orbit that escapes to infinity, from the first iterate at which it
/// provably does: |x| > R and |y| ≤ |x|, with R = ((1 + β) + √((1 + β)² + 4|a|)) / (2|a|)
/// and β = max(1, |b|) (1.82 for the classical map, whose attractor has |x| < 1.3); from
/// there |x| grows at every iterate. [`Error::TooLarge`] if `len` iterates cannot be
/// allocated.
///
/// ```
/// let xy = resq::datasets::henon(1.4, 0.3, [0.0, 0.0], 2)?;
/// assert_eq!(xy, vec![1.0, 0.0, 1.0 - 1.4, 0.3]);
/// # Ok::<(), resq::Error>(())
/// ```
pub fn henon(a: f64, b: f64, start: [f64; 2], len: usize) -> Result<Vec<f64>> {
    crate::error::check_finite("henon parameters", &[a, b, start[0], start[1]])?;
    // |x| > R with |y| ≤ |x| gives |x'| ≥ |a|x² − 1 − |x| > β|x| ≥ |x| and
    // |y'| = |b||x| ≤ β|x| < |x'|: the same holds again, and |x| only grows.
    let beta = b.abs().max(1.0);
    let escape = if a == 0.0 {
        f64::INFINITY // linear: no such bound (an overflow is still caught)
    } else {
        ((1.0 + beta) + ((1.0 + beta).powi(2) + 4.0 * a.abs()).sqrt()) / (2.0 * a.abs())
    };
    let (mut x, mut y) = (start[0], start[1]);
    let mut out =
        crate::memory::try_with_capacity::<f64>("henon orbit", crate::memory::product(len, 2))?;
    for k in 0..len {
        (x, y) = (1.0 - a * x * x + y, b * x);
        let escapes = x.abs() > escape && y.abs() <= x.abs();
        if escapes || !(x.is_finite() && y.is_finite()) {
            return Err(Error::NotFinite {
                what: "henon orbit (escapes from iterate)",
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
/// [`Error::InvalidParameter`] unless r ∈ [0, 4] and x₀ ∈ [0, 1] (the invariant interval);
/// [`Error::TooLarge`] if `len` values cannot be allocated.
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
    let mut out = crate::memory::try_with_capacity::<f64>("logistic series", len as u128)?;
    let mut x = x0;
    out.extend((0..len).map(|_| {
        x = r * x * (1.0 - x);
        x
    }));
    Ok(out)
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

    /// The map iterated without any check.
    fn henon_unchecked(a: f64, b: f64, start: [f64; 2], len: usize) -> Vec<[f64; 2]> {
        let (mut x, mut y) = (start[0], start[1]);
        (0..len)
            .map(|_| {
                (x, y) = (1.0 - a * x * x + y, b * x);
                [x, y]
            })
            .collect()
    }

    #[test]
    fn henon_escape_is_reported_where_it_becomes_certain() {
        // (0.88, 1.06) is outside the attractor's basin, but its first ten iterates stay
        // within |x| < 1.8 (found by scanning a grid of starts); x overflows at iterate 19.
        let start = [0.88, 1.06];
        let orbit = henon_unchecked(1.4, 0.3, start, 25);
        let err = henon(1.4, 0.3, start, 25).unwrap_err();
        let Error::NotFinite { index, .. } = err else {
            panic!("{err:?}")
        };
        let r = (2.0 + (4.0f64 + 5.6).sqrt()) / 2.8;
        assert!((r - 1.8209).abs() < 1e-4);
        // The first iterate past the bound with |y| ≤ |x|, and |x| grows from there to
        // overflow: the values before the overflow were finite, and used to be returned
        // for a short enough `len`.
        let certain = |p: &[f64; 2]| p[0].abs() > r && p[1].abs() <= p[0].abs();
        assert_eq!(orbit.iter().position(certain), Some(index));
        assert!(orbit[index][0].is_finite() && orbit[index][0].abs() < 1e3);
        let overflow = orbit.iter().position(|p| !p[0].is_finite()).unwrap();
        assert!(
            orbit[index..overflow]
                .windows(2)
                .all(|w| w[1][0].abs() > w[0][0].abs())
        );
        assert_eq!((index, overflow), (10, 19));
        assert!(henon(1.4, 0.3, start, index + 1).is_err());
        assert!(henon(1.4, 0.3, start, index).is_ok());
    }

    #[test]
    fn henon_attractor_orbit_is_unchanged_by_the_escape_check() {
        let checked = henon(1.4, 0.3, [0.0, 0.0], 10_000).unwrap();
        let plain = henon_unchecked(1.4, 0.3, [0.0, 0.0], 10_000);
        assert_eq!(checked, plain.concat());
        assert!(plain.iter().all(|p| p[0].abs() < 1.3));
    }

    #[test]
    fn lengths_beyond_any_allocation_are_too_large() {
        let too_large = |r: Result<Vec<f64>>| matches!(r, Err(Error::TooLarge { .. }));
        assert!(too_large(henon(1.4, 0.3, [0.0, 0.0], usize::MAX)));
        assert!(too_large(henon(1.4, 0.3, [0.0, 0.0], 1 << 58)));
        assert!(too_large(logistic(4.0, 0.3, usize::MAX)));
        assert!(too_large(logistic(4.0, 0.3, 1 << 59)));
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
