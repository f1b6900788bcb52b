//! Double-double running sums: what lets the sliding window remove samples exactly.

/// Error-free sum: `a + b = s + e` exactly (Knuth's TwoSum, no magnitude precondition).
#[inline(always)]
pub(super) fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

/// A vector of double-double running sums `hi + lo` (`|lo| ≤ ulp(hi)/2`).
///
/// Adding `t` costs two TwoSums; the value is exact up to ≈ ε²·|sum| per operation, so
/// removing exactly what was added returns to the same value (up to ε² residue).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct CompensatedSums {
    pub(super) hi: Vec<f64>,
    pub(super) lo: Vec<f64>,
}

impl CompensatedSums {
    /// `len` zero sums (u128: a size that wraps is rejected), reserved fallibly.
    pub(super) fn try_zeros(what: &'static str, len: u128) -> crate::Result<Self> {
        Ok(CompensatedSums {
            hi: crate::memory::try_filled(what, len, 0.0)?,
            lo: crate::memory::try_filled(what, len, 0.0)?,
        })
    }

    pub(super) fn clear(&mut self) {
        self.hi.fill(0.0);
        self.lo.fill(0.0);
    }

    /// Adds `sign · values` to the sums at `offset..offset + values.len()`.
    /// `sign` is ±1, so the negation is exact.
    #[inline]
    pub(super) fn fold(&mut self, offset: usize, values: &[f64], sign: f64) {
        let hi = &mut self.hi[offset..offset + values.len()];
        let lo = &mut self.lo[offset..offset + values.len()];
        for ((h, l), &v) in hi.iter_mut().zip(lo.iter_mut()).zip(values) {
            let (s, e) = two_sum(*h, sign * v);
            let (s2, e2) = two_sum(s, *l + e);
            *h = s2;
            *l = e2;
        }
    }

    /// Adds `sign · values` to `kept` (plain f64) and the change of `kept` to the sums,
    /// exactly: the sums then still hold `kept`'s rounded entries, to ε².
    #[inline]
    pub(super) fn fold_through(
        &mut self,
        offset: usize,
        kept: &mut [f64],
        values: &[f64],
        sign: f64,
    ) {
        let hi = &mut self.hi[offset..offset + values.len()];
        let lo = &mut self.lo[offset..offset + values.len()];
        for (((h, l), k), &v) in hi.iter_mut().zip(lo.iter_mut()).zip(kept).zip(values) {
            let old = *k;
            *k = old + sign * v;
            for t in [*k, -old] {
                let (s, e) = two_sum(*h, t);
                let (s2, e2) = two_sum(s, *l + e);
                *h = s2;
                *l = e2;
            }
        }
    }

    /// Adds another double-double vector's entries (`hi` and `lo` separately).
    pub(super) fn fold_compensated(&mut self, offset: usize, other: &CompensatedSums, len: usize) {
        self.fold(offset, &other.hi[offset..offset + len], 1.0);
        self.fold(offset, &other.lo[offset..offset + len], 1.0);
    }

    #[inline]
    pub(super) fn value(&self, i: usize) -> f64 {
        self.hi[i] + self.lo[i]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_sum_is_exact() {
        let (s, e) = two_sum(1.0, 1e-20);
        assert_eq!((s, e), (1.0, 1e-20));
    }

    #[test]
    fn compensated_sums_cancel_exactly() {
        let mut c = CompensatedSums::try_zeros("test", 1).unwrap();
        let vals = [1e16, 1.0, -1e16, 3.5e-7, 123.456];
        for v in vals {
            c.fold(0, &[v], 1.0);
        }
        for v in vals.iter().rev() {
            c.fold(0, &[*v], -1.0);
        }
        assert_eq!(c.value(0), 0.0);
    }
}
