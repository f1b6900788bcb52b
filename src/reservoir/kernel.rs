//! The hot loops of a reservoir step: the recurrent product `W x` in one of three layouts,
//! and the activation.
//!
//! Numerics: the product reads an f32 copy of the state and sums in f32 (W's values are
//! stored as f32, or exactly as ±s for single-magnitude W); everything else — inputs,
//! bias, activation, leak and the state itself — is f64. Every loop has a fixed summation
//! order and uses no FMA, so the SIMD versions (picked at run time) give the same bits as
//! the portable code, on every platform.

use super::{Activation, WeightStorage};
use crate::init::Csr;

/// How the recurrent weights are laid out for the product `W x`.
///
/// ```
/// use resq::{ReservoirConfig, reservoir::WeightLayout};
/// let r = ReservoirConfig { units: 40, inputs: 1, ..ReservoirConfig::paper() }.build(&mut resq::seeded_rng(0)).unwrap();
/// assert_eq!(r.layout(), WeightLayout::SignedSparse);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WeightLayout {
    /// W = 0 (spectral radius 0): no product at all.
    Zero,
    /// All non-zeros share one magnitude s (the paper's ±1 before rescaling):
    /// `W x = s · (Σ_{P} x − Σ_{N} x)`, with u16 indices into the table `[x, −x]`.
    /// Used for n ≤ 32 768. O(nnz) loads, no multiplications.
    SignedSparse,
    /// Compressed sparse rows, f32 values, u32 columns. O(nnz).
    Sparse,
    /// Dense row-major f32. O(n²).
    Dense,
}

/// Above this density a single-magnitude W is faster dense (crossover ≈ 0.35, from a probe at n = 400).
const SIGNED_DENSE_THRESHOLD: f64 = 0.35;
/// Above this density a general W is faster dense (crossover ≈ 0.15, from a probe at n = 400).
const SPARSE_DENSE_THRESHOLD: f64 = 0.15;
/// `Auto` never picks dense above this size (the f32 copy would take n² · 4 bytes).
const AUTO_DENSE_MAX_UNITS: usize = 4096;

#[derive(Debug, Clone)]
pub(crate) enum Kernel {
    Zero,
    Signed {
        scale: f64,
        row_ptr: Vec<usize>,
        idx: Vec<u16>,
    },
    Sparse {
        row_ptr: Vec<usize>,
        col: Vec<u32>,
        val: Vec<f32>,
    },
    Dense {
        n: usize,
        val: Vec<f32>,
    },
}

impl Kernel {
    /// Lays out the (already rescaled) W for the requested storage.
    pub(crate) fn new(w: &Csr, storage: WeightStorage) -> Self {
        let n = w.rows;
        if w.nnz() == 0 {
            return Self::Zero;
        }
        let density = w.nnz() as f64 / (n as f64 * n as f64);
        let magnitude = single_magnitude(&w.values);
        let dense = match storage {
            WeightStorage::Dense => true,
            WeightStorage::Sparse => false,
            WeightStorage::Auto => {
                let threshold = if magnitude.is_some() {
                    SIGNED_DENSE_THRESHOLD
                } else {
                    SPARSE_DENSE_THRESHOLD
                };
                n <= AUTO_DENSE_MAX_UNITS && density > threshold
            }
        };
        if dense {
            let val = w.to_dense().iter().map(|&v| v as f32).collect();
            return Self::Dense { n, val };
        }
        match magnitude {
            Some(scale) if 2 * n <= 1 << 16 => {
                let idx = w
                    .col_idx
                    .iter()
                    .zip(&w.values)
                    .map(|(&c, &v)| {
                        if v > 0.0 {
                            c as u16
                        } else {
                            (c as usize + n) as u16
                        }
                    })
                    .collect();
                Self::Signed {
                    scale,
                    row_ptr: w.row_ptr.clone(),
                    idx,
                }
            }
            _ => Self::Sparse {
                row_ptr: w.row_ptr.clone(),
                col: w.col_idx.clone(),
                val: w.values.iter().map(|&v| v as f32).collect(),
            },
        }
    }

    pub(crate) fn layout(&self) -> WeightLayout {
        match self {
            Self::Zero => WeightLayout::Zero,
            Self::Signed { .. } => WeightLayout::SignedSparse,
            Self::Sparse { .. } => WeightLayout::Sparse,
            Self::Dense { .. } => WeightLayout::Dense,
        }
    }

    /// `out = W x`. `table` is scratch (resized on first use, then reused).
    pub(crate) fn product(&self, x: &[f64], table: &mut Vec<f32>, out: &mut [f64]) {
        let n = x.len();
        match self {
            Self::Zero => out.fill(0.0),
            Self::Signed {
                scale,
                row_ptr,
                idx,
            } => {
                table.resize(2 * n, 0.0);
                let (pos, neg) = table.split_at_mut(n);
                for ((p, m), &v) in pos.iter_mut().zip(neg.iter_mut()).zip(x) {
                    *p = v as f32;
                    *m = -(v as f32);
                }
                for (r, o) in out.iter_mut().enumerate() {
                    let row = &idx[row_ptr[r]..row_ptr[r + 1]];
                    // SAFETY: Kernel::new builds every index < 2n = table.len().
                    *o = scale * f64::from(unsafe { gather_sum(row, table) });
                }
            }
            Self::Sparse { row_ptr, col, val } => {
                fill_f32(table, x);
                for (r, o) in out.iter_mut().enumerate() {
                    let range = row_ptr[r]..row_ptr[r + 1];
                    // SAFETY: columns come from a validated Csr, all < n = table.len().
                    *o = f64::from(unsafe { gather_dot(&col[range.clone()], &val[range], table) });
                }
            }
            Self::Dense { n, val } => {
                fill_f32(table, x);
                dense_product(val, *n, table, out);
            }
        }
    }
}

fn fill_f32(table: &mut Vec<f32>, x: &[f64]) {
    table.clear();
    table.extend(x.iter().map(|&v| v as f32));
}

/// The common magnitude of all values, if there is one.
pub(crate) fn single_magnitude(values: &[f64]) -> Option<f64> {
    let s = values.first()?.abs();
    (s > 0.0 && values.iter().all(|v| v.abs() == s)).then_some(s)
}

/// `Σ table[idx[k]]`, eight independent f32 accumulators, fixed order.
///
/// # Safety
/// Every index must be `< table.len()`.
#[inline]
unsafe fn gather_sum(idx: &[u16], table: &[f32]) -> f32 {
    debug_assert!(idx.iter().all(|&i| (i as usize) < table.len()));
    let mut acc = [0.0f32; 8];
    let mut chunks = idx.chunks_exact(8);
    for c in &mut chunks {
        for l in 0..8 {
            // SAFETY: caller guarantees the index is in bounds.
            acc[l] += unsafe { *table.get_unchecked(c[l] as usize) };
        }
    }
    let mut tail = 0.0f32;
    for &i in chunks.remainder() {
        // SAFETY: as above.
        tail += unsafe { *table.get_unchecked(i as usize) };
    }
    ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7])) + tail
}

/// `Σ val[k] · table[col[k]]`, four f32 accumulators, fixed order.
///
/// # Safety
/// Every column must be `< table.len()`.
#[inline]
unsafe fn gather_dot(col: &[u32], val: &[f32], table: &[f32]) -> f32 {
    debug_assert!(col.iter().all(|&i| (i as usize) < table.len()));
    let mut acc = [0.0f32; 4];
    let mut cols = col.chunks_exact(4);
    let mut vals = val.chunks_exact(4);
    for (c, v) in (&mut cols).zip(&mut vals) {
        for l in 0..4 {
            // SAFETY: caller guarantees the column is in bounds.
            acc[l] += v[l] * unsafe { *table.get_unchecked(c[l] as usize) };
        }
    }
    let mut tail = 0.0f32;
    for (&c, &v) in cols.remainder().iter().zip(vals.remainder()) {
        // SAFETY: as above.
        tail += v * unsafe { *table.get_unchecked(c as usize) };
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// Picks the widest available instruction set for an element-wise or dense loop, whose
/// body is the same `#[inline(always)]` function in every version.
macro_rules! dispatch {
    ($portable:ident, $avx2:ident, $avx512:ident, ($($arg:expr),*)) => {{
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU supports AVX-512F (checked just above).
                return unsafe { $avx512($($arg),*) };
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                return unsafe { $avx2($($arg),*) };
            }
        }
        $portable($($arg),*)
    }};
}

/// `out = W x` for a dense row-major f32 W: 16 f32 lanes per row, summed in a fixed order.
fn dense_product(w: &[f32], n: usize, x: &[f32], out: &mut [f64]) {
    dispatch!(dense_portable, dense_avx2, dense_avx512, (w, n, x, out))
}

#[inline(always)]
fn dense_portable(w: &[f32], n: usize, x: &[f32], out: &mut [f64]) {
    for (row, o) in w.chunks_exact(n).zip(out.iter_mut()) {
        let mut acc = [0.0f32; 16];
        let mut ws = row.chunks_exact(16);
        let mut xs = x.chunks_exact(16);
        for (wc, xc) in (&mut ws).zip(&mut xs) {
            for l in 0..16 {
                acc[l] += wc[l] * xc[l];
            }
        }
        let mut tail = 0.0f32;
        for (a, b) in ws.remainder().iter().zip(xs.remainder()) {
            tail += a * b;
        }
        *o = f64::from(reduce16(&acc) + tail);
    }
}

#[inline(always)]
fn reduce16(a: &[f32; 16]) -> f32 {
    let mut h = [0.0f32; 8];
    for l in 0..8 {
        h[l] = a[l] + a[l + 8];
    }
    ((h[0] + h[4]) + (h[2] + h[6])) + ((h[1] + h[5]) + (h[3] + h[7]))
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn dense_avx2(w: &[f32], n: usize, x: &[f32], out: &mut [f64]) {
    dense_portable(w, n, x, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn dense_avx512(w: &[f32], n: usize, x: &[f32], out: &mut [f64]) {
    dense_portable(w, n, x, out)
}

/// Applies the activation in place.
pub(crate) fn activate(values: &mut [f64], activation: Activation) {
    match activation {
        Activation::Tanh => tanh_slice(values),
        Activation::TanhExact => values.iter_mut().for_each(|v| *v = v.tanh()),
        Activation::Identity => {}
    }
}

/// `out = (1 − α) x + α a`, element-wise (the leak of eq. (5)).
pub(crate) fn leak(x: &[f64], activated: &[f64], alpha: f64, out: &mut [f64]) {
    dispatch!(
        leak_portable,
        leak_avx2,
        leak_avx512,
        (x, activated, alpha, out)
    )
}

#[inline(always)]
fn leak_portable(x: &[f64], activated: &[f64], alpha: f64, out: &mut [f64]) {
    let keep = 1.0 - alpha;
    for ((o, &xi), &ai) in out.iter_mut().zip(x).zip(activated) {
        *o = keep * xi + alpha * ai;
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn leak_avx2(x: &[f64], activated: &[f64], alpha: f64, out: &mut [f64]) {
    leak_portable(x, activated, alpha, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn leak_avx512(x: &[f64], activated: &[f64], alpha: f64, out: &mut [f64]) {
    leak_portable(x, activated, alpha, out)
}

/// `x = (1 − α) x + α a` in place.
pub(crate) fn leak_in_place(x: &mut [f64], activated: &[f64], alpha: f64) {
    dispatch!(
        leak_in_place_portable,
        leak_in_place_avx2,
        leak_in_place_avx512,
        (x, activated, alpha)
    )
}

#[inline(always)]
fn leak_in_place_portable(x: &mut [f64], activated: &[f64], alpha: f64) {
    let keep = 1.0 - alpha;
    for (xi, &ai) in x.iter_mut().zip(activated) {
        *xi = keep * *xi + alpha * ai;
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn leak_in_place_avx2(x: &mut [f64], activated: &[f64], alpha: f64) {
    leak_in_place_portable(x, activated, alpha)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn leak_in_place_avx512(x: &mut [f64], activated: &[f64], alpha: f64) {
    leak_in_place_portable(x, activated, alpha)
}

/// `y += a · x` (an input column times its input value), element-wise, no FMA.
pub(crate) fn axpy(y: &mut [f64], a: f64, x: &[f64]) {
    dispatch!(axpy_portable, axpy_avx2, axpy_avx512, (y, a, x))
}

#[inline(always)]
fn axpy_portable(y: &mut [f64], a: f64, x: &[f64]) {
    for (yi, &xi) in y.iter_mut().zip(x) {
        *yi += xi * a;
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn axpy_avx2(y: &mut [f64], a: f64, x: &[f64]) {
    axpy_portable(y, a, x)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn axpy_avx512(y: &mut [f64], a: f64, x: &[f64]) {
    axpy_portable(y, a, x)
}

/// [`fast_tanh`] over a slice, vectorized with the widest instruction set available.
pub(crate) fn tanh_slice(values: &mut [f64]) {
    dispatch!(tanh_portable, tanh_avx2, tanh_avx512, (values))
}

#[inline(always)]
fn tanh_portable(values: &mut [f64]) {
    for v in values {
        *v = fast_tanh(*v);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn tanh_avx2(values: &mut [f64]) {
    tanh_portable(values)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq")]
unsafe fn tanh_avx512(values: &mut [f64]) {
    tanh_portable(values)
}

/// Maximum absolute error of [`fast_tanh`] against `f64::tanh`, measured over a dense grid
/// of [−25, 25] (and asserted by a test).
pub const FAST_TANH_MAX_ABS_ERROR: f64 = 4.5e-16;

/// Maximum error of [`fast_tanh`] relative to |tanh x|, measured as above.
pub const FAST_TANH_MAX_REL_ERROR: f64 = 1.2e-15;

/// Below this |x|, [`fast_tanh`] uses its Taylor polynomial.
const TANH_SMALL: f64 = 0.125;
/// tanh(x) rounds to ±1 in f64 from |x| ≈ 19.06: clamping there changes nothing.
const TANH_CLAMP: f64 = 20.0;

/// A branch-free, vectorizable `tanh` in pure Rust (what [`Activation::Tanh`] uses).
///
/// For |x| < 0.125 an odd Taylor polynomial of degree 17; above,
/// `(1 − e^{−2|x|}) / (1 + e^{−2|x|})` with `exp` by Cody–Waite reduction and a degree-13
/// polynomial, and |x| clamped at 20. Both branches are computed and one is selected, so a
/// loop over it vectorizes. No FMA, so every platform gives the same bits.
///
/// Error against `f64::tanh`: at most [`FAST_TANH_MAX_ABS_ERROR`] absolute and
/// [`FAST_TANH_MAX_REL_ERROR`] relative (≈ 5 ulp), tested over a dense grid of [−25, 25].
/// NaN gives NaN; ±∞ give ±1; −0 gives −0.
///
/// ```
/// use resq::reservoir::{fast_tanh, FAST_TANH_MAX_ABS_ERROR};
/// assert!((fast_tanh(0.5) - 0.5f64.tanh()).abs() <= FAST_TANH_MAX_ABS_ERROR);
/// assert_eq!(fast_tanh(40.0), 1.0);
/// ```
#[inline(always)]
pub fn fast_tanh(x: f64) -> f64 {
    let a = x.abs();
    // Written so that NaN stays NaN (a comparison with NaN is false).
    let a = if a > TANH_CLAMP { TANH_CLAMP } else { a };
    let t = exp_negative(-2.0 * a);
    let large = (1.0 - t) / (1.0 + t);
    let small = tanh_taylor(a);
    let r = if a < TANH_SMALL { small } else { large };
    r.copysign(x)
}

/// Odd Taylor series of tanh through x¹⁷ (|x| < 0.125: next term < 3e-18 relative).
#[inline(always)]
fn tanh_taylor(x: f64) -> f64 {
    const C: [f64; 8] = [
        -1.0 / 3.0,
        2.0 / 15.0,
        -17.0 / 315.0,
        62.0 / 2835.0,
        -1382.0 / 155_925.0,
        21_844.0 / 6_081_075.0,
        -929_569.0 / 638_512_875.0,
        6_404_582.0 / 10_854_718_875.0,
    ];
    let x2 = x * x;
    let mut p = C[7];
    for c in C[..7].iter().rev() {
        p = p * x2 + c;
    }
    x + x * x2 * p
}

/// `e^y` for y in [−40, 0]: y = k ln 2 + r, |r| ≤ ln2/2, e^r by Taylor degree 13, 2^k by
/// building the exponent bits.
#[inline(always)]
fn exp_negative(y: f64) -> f64 {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    // fdlibm's split of ln 2: k · LN2_HI is exact for |k| < 2^11.
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
    // Adding 1.5·2^52 rounds to an integer and leaves it in the low mantissa bits.
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    let shifted = y * LOG2E + MAGIC;
    let k = shifted - MAGIC;
    let r = (y - k * LN2_HI) - k * LN2_LO;
    // 1/j! for j = 13 down to 1.
    const INV_FACTORIAL: [f64; 13] = [
        1.0 / 6_227_020_800.0,
        1.0 / 479_001_600.0,
        1.0 / 39_916_800.0,
        1.0 / 3_628_800.0,
        1.0 / 362_880.0,
        1.0 / 40_320.0,
        1.0 / 5_040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        1.0 / 2.0,
        1.0,
    ];
    let mut p = INV_FACTORIAL[0];
    for c in &INV_FACTORIAL[1..] {
        p = p * r + c;
    }
    let e_r = p * r + 1.0;
    let k_int = (shifted.to_bits() as i64).wrapping_sub(MAGIC.to_bits() as i64);
    let two_k = f64::from_bits(((k_int + 1023) as u64) << 52);
    e_r * two_k
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_tanh_error_bound_holds_on_a_dense_grid() {
        let (mut max_abs, mut max_rel) = (0.0f64, 0.0f64);
        let steps = 2_000_000;
        for i in 0..=steps {
            let x = -25.0 + 50.0 * i as f64 / steps as f64;
            for x in [x, x * 1e-3, x * 1e-9] {
                let (f, e) = (fast_tanh(x), x.tanh());
                max_abs = max_abs.max((f - e).abs());
                if e != 0.0 {
                    max_rel = max_rel.max(((f - e) / e).abs());
                }
            }
        }
        assert!(
            max_abs <= FAST_TANH_MAX_ABS_ERROR,
            "max abs error {max_abs:e}"
        );
        assert!(
            max_rel <= FAST_TANH_MAX_REL_ERROR,
            "max rel error {max_rel:e}"
        );
    }

    #[test]
    fn fast_tanh_special_values() {
        assert!(fast_tanh(f64::NAN).is_nan());
        assert_eq!(fast_tanh(f64::INFINITY), 1.0);
        assert_eq!(fast_tanh(f64::NEG_INFINITY), -1.0);
        assert_eq!(fast_tanh(0.0), 0.0);
        assert!(fast_tanh(-0.0).is_sign_negative());
        assert_eq!(fast_tanh(-1e-300), -1e-300);
    }

    #[test]
    fn simd_versions_give_the_portable_bits() {
        let base: Vec<f64> = (0..1001).map(|i| (i as f64 - 500.0) * 0.037).collect();
        let mut portable = base.clone();
        tanh_portable(&mut portable);
        let mut dispatched = base.clone();
        tanh_slice(&mut dispatched);
        assert_eq!(portable, dispatched);

        let other: Vec<f64> = base.iter().map(|v| v.sin()).collect();
        let (mut a1, mut a2) = (base.clone(), base.clone());
        axpy_portable(&mut a1, 0.37, &other);
        axpy(&mut a2, 0.37, &other);
        assert_eq!(a1, a2);
        let (mut l1, mut l2) = (vec![0.0; base.len()], vec![0.0; base.len()]);
        leak_portable(&base, &other, 0.1, &mut l1);
        leak(&base, &other, 0.1, &mut l2);
        assert_eq!(l1, l2);
        leak_in_place(&mut a1, &other, 0.1);
        leak_in_place_portable(&mut a2, &other, 0.1);
        assert_eq!(a1, a2);

        let n = 37;
        let w: Vec<f32> = (0..n * n).map(|i| ((i * 7919) % 13) as f32 - 6.0).collect();
        let x: Vec<f32> = (0..n).map(|i| (i as f32 * 0.1).sin()).collect();
        let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
        dense_portable(&w, n, &x, &mut a);
        dense_product(&w, n, &x, &mut b);
        assert_eq!(a, b);
    }

    #[test]
    fn layouts_compute_the_same_product() {
        use crate::init::{WeightDistribution, random_sparse};
        let n = 64;
        for dist in [
            WeightDistribution::paper_recurrent(),
            WeightDistribution::paper_bias(),
        ] {
            let w = random_sparse(
                n,
                n,
                0.2,
                &dist,
                &mut crate::seeded_rng(1),
                &mut crate::seeded_rng(2),
            );
            let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.3).cos()).collect();
            let mut exact = vec![0.0; n];
            w.mul_vec(&x, &mut exact);
            for storage in [
                WeightStorage::Sparse,
                WeightStorage::Dense,
                WeightStorage::Auto,
            ] {
                let kernel = Kernel::new(&w, storage);
                let (mut out, mut table) = (vec![0.0; n], Vec::new());
                kernel.product(&x, &mut table, &mut out);
                for (o, e) in out.iter().zip(&exact) {
                    assert!((o - e).abs() < 1e-5, "{:?}: {o} vs {e}", kernel.layout());
                }
            }
        }
    }
}
