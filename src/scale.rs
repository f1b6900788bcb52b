//! Exact rescaling by powers of two, for computations that do not depend on their
//! inputs' scale but would under- or overflow at extreme ones (eigenvalues, correlations).

/// A power of two p that brings `magnitude · p` near 1: into [½, 4) for every normal
/// magnitude (log2's rounding and p ≥ 2⁻¹⁰²² widen [1, 2) a little), and to at least
/// 2⁻⁵² for subnormal ones (p ≤ 2¹⁰²²), so that p itself is a normal number.
/// Multiplying by it is exact unless a value drops below the normal range.
/// `magnitude` must be finite and > 0.
pub(crate) fn power_of_two_towards_one(magnitude: f64) -> f64 {
    debug_assert!(magnitude.is_finite() && magnitude > 0.0);
    let exponent = magnitude.log2().floor().clamp(-1022.0, 1022.0) as i64;
    // 2^(−exponent), a normal number for |exponent| ≤ 1022.
    f64::from_bits(((1023 - exponent) as u64) << 52)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_power_brings_the_magnitude_near_one() {
        for magnitude in [
            1.0,
            1.5,
            2.0 - f64::EPSILON,
            3.0,
            1e-300,
            1e300,
            f64::MAX,
            f64::MIN_POSITIVE,
            2f64.powi(-1000),
            2f64.powi(-1022),
        ] {
            let p = power_of_two_towards_one(magnitude);
            let scaled = magnitude * p;
            assert!((0.5..4.0).contains(&scaled), "{magnitude:e}: {scaled}");
            assert!(p.is_normal() && p.to_bits() & ((1 << 52) - 1) == 0, "{p:e}");
        }
        // Subnormals: as far as a normal p reaches.
        for magnitude in [4e-320, 5e-324] {
            let p = power_of_two_towards_one(magnitude);
            assert_eq!(p, 2f64.powi(1022));
            assert!(magnitude * p >= 2f64.powi(-52), "{magnitude:e}");
        }
    }
}
