//! Run-time choice of instruction set for the crate's element-wise loops, and the dot
//! product the readout scores candidates with.
//!
//! Each loop body is one `#[inline(always)]` function compiled three times: portable,
//! AVX2 + FMA and AVX-512 + FMA. Multiply–adds are fused only through `f64::mul_add`, which
//! is correctly rounded everywhere, so all three give the same bits.

/// Proof that this CPU has AVX2 and FMA: only [`Isa::detect`] makes one, after checking.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Avx2Fma(());

/// Proof that this CPU has AVX-512F, AVX-512DQ and FMA (and AVX2 and F16C, which rustc's
/// `avx512f` implies): only [`Isa::detect`] makes one, after checking.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Avx512(());

/// The widest instruction set the element-wise loops may use on this CPU, with the proof.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Isa {
    /// The build's baseline (also when `RESQ_FORCE_PORTABLE` is set).
    Portable,
    /// AVX2 + FMA.
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    Avx2(Avx2Fma),
    /// AVX-512F/DQ + FMA.
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    Avx512(Avx512),
}

/// The environment variable that, set to anything when the process first dispatches,
/// forces every loop onto the portable path: for valgrind or Miri, which must not see the
/// SIMD versions, and for checking that the portable code gives the same bits.
pub(crate) const FORCE_PORTABLE_VAR: &str = "RESQ_FORCE_PORTABLE";

impl Isa {
    /// Checks the CPU (std caches the answer; the environment is read once).
    #[inline]
    pub(crate) fn detect() -> Self {
        static FORCE_PORTABLE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
        if *FORCE_PORTABLE.get_or_init(|| std::env::var_os(FORCE_PORTABLE_VAR).is_some()) {
            return Self::Portable;
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("fma") {
            // rustc's `avx512f` target feature implies AVX2, FMA and F16C: the proof
            // checks them too, for a virtual CPU that reports AVX-512 without them.
            if std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx512dq")
                && std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("f16c")
            {
                return Self::Avx512(Avx512(()));
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return Self::Avx2(Avx2Fma(()));
            }
        }
        Self::Portable
    }
}

/// Defines `fn $name` that runs `$portable` (an `#[inline(always)]` function with the
/// same signature) compiled for the widest instruction set [`Isa::detect`] finds: AVX-512
/// + FMA, AVX2 + FMA, or the build's baseline. One body, three compilations, the same bits.
macro_rules! simd_dispatch {
    ($(#[$attr:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? => $portable:ident;) => {
        $(#[$attr])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                use $crate::simd::{Avx2Fma, Avx512, Isa};
                #[target_feature(enable = "avx2,fma")]
                fn avx2(_proof: Avx2Fma, $($arg: $ty),*) $(-> $ret)? {
                    $portable($($arg),*)
                }
                #[target_feature(enable = "avx512f,avx512dq,fma")]
                fn avx512(_proof: Avx512, $($arg: $ty),*) $(-> $ret)? {
                    $portable($($arg),*)
                }
                match Isa::detect() {
                    // SAFETY: an `Avx512` exists only if the CPU has AVX-512F/DQ and FMA
                    // (`Isa::detect` checked), which is all `avx512` enables.
                    Isa::Avx512(proof) => return unsafe { avx512(proof, $($arg),*) },
                    // SAFETY: an `Avx2Fma` exists only if the CPU has AVX2 and FMA
                    // (`Isa::detect` checked), which is all `avx2` enables.
                    Isa::Avx2(proof) => return unsafe { avx2(proof, $($arg),*) },
                    Isa::Portable => {}
                }
            }
            $portable($($arg),*)
        }
    };
}
pub(crate) use simd_dispatch;

simd_dispatch! {
    /// `Σ a_i b_i` over the common length: 32 running sums (four 8-lane registers) fused with
    /// `mul_add`, the remainder in one more, all combined in a fixed order.
    pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 => dot_portable;
}

#[inline(always)]
fn dot_portable(a: &[f64], b: &[f64]) -> f64 {
    let len = a.len().min(b.len());
    let (a, b) = (&a[..len], &b[..len]);
    let mut acc = [[0.0f64; 8]; 4];
    let (a_chunks, a_rest) = a.as_chunks::<32>();
    let (b_chunks, b_rest) = b.as_chunks::<32>();
    for (ca, cb) in a_chunks.iter().zip(b_chunks) {
        for (v, acc) in acc.iter_mut().enumerate() {
            for l in 0..8 {
                acc[l] = ca[8 * v + l].mul_add(cb[8 * v + l], acc[l]);
            }
        }
    }
    let mut tail = 0.0;
    for (x, y) in a_rest.iter().zip(b_rest) {
        tail = x.mul_add(*y, tail);
    }
    combine(&acc) + tail
}

/// The fixed-order sum of the dot product's running sums. Out of line: inlined, its
/// cross-lane pattern stops LLVM from keeping the sums in vector registers.
#[inline(never)]
fn combine(acc: &[[f64; 8]; 4]) -> f64 {
    let mut s = [0.0; 8];
    for l in 0..8 {
        s[l] = (acc[0][l] + acc[1][l]) + (acc[2][l] + acc[3][l]);
    }
    ((s[0] + s[4]) + (s[1] + s[5])) + ((s[2] + s[6]) + (s[3] + s[7]))
}

simd_dispatch! {
    /// `y += a · x`, element-wise, fused.
    pub(crate) fn axpy(y: &mut [f64], a: f64, x: &[f64]) => axpy_portable;
}

#[inline(always)]
fn axpy_portable(y: &mut [f64], a: f64, x: &[f64]) {
    for (yi, &xi) in y.iter_mut().zip(x) {
        *yi = xi.mul_add(a, *yi);
    }
}

/// Index of the first NaN or infinite value, checked a block at a time without branches
/// (`v − v` is 0 exactly for finite v) so the scan vectorizes.
#[inline(always)]
fn first_non_finite_portable<T: Copy + Into<f64>>(values: &[T]) -> Option<usize> {
    const BLOCK: usize = 512;
    #[allow(clippy::eq_op, reason = "v − v is NaN exactly for NaN and ±∞")]
    let finite = |v: T| {
        let v: f64 = v.into();
        v - v == 0.0
    };
    let block = values
        .chunks(BLOCK)
        .position(|b| !b.iter().fold(true, |ok, &v| ok & finite(v)))?;
    let start = block * BLOCK;
    values[start..]
        .iter()
        .position(|&v| !finite(v))
        .map(|i| start + i)
}

#[inline(always)]
fn first_non_finite_f64_portable(values: &[f64]) -> Option<usize> {
    first_non_finite_portable(values)
}

#[inline(always)]
fn first_non_finite_f32_portable(values: &[f32]) -> Option<usize> {
    first_non_finite_portable(values)
}

/// Index of the first value that is NaN or beyond `±limit` (blocks folded without
/// branches, as in [`first_non_finite_portable`]).
#[inline(always)]
fn first_beyond_portable(values: &[f64], limit: f64) -> Option<usize> {
    const BLOCK: usize = 512;
    let inside = |v: f64| v.abs() <= limit;
    let block = values
        .chunks(BLOCK)
        .position(|b| !b.iter().fold(true, |ok, &v| ok & inside(v)))?;
    let start = block * BLOCK;
    values[start..]
        .iter()
        .position(|&v| !inside(v))
        .map(|i| start + i)
}

simd_dispatch! {
    /// Index of the first value of `values` that is NaN or beyond `±limit`.
    pub(crate) fn first_beyond_f64(values: &[f64], limit: f64) -> Option<usize> => first_beyond_portable;
}

simd_dispatch! {
    /// Index of the first NaN or ±∞ in `values`.
    pub(crate) fn first_non_finite_f64(values: &[f64]) -> Option<usize> => first_non_finite_f64_portable;
}

simd_dispatch! {
    /// Index of the first NaN or ±∞ in `values`.
    pub(crate) fn first_non_finite_f32(values: &[f32]) -> Option<usize> => first_non_finite_f32_portable;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dot_matches_a_naive_sum_for_all_lengths_and_the_portable_bits() {
        for n in 0..100 {
            let a: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
            let b: Vec<f64> = (0..n).map(|i| 1.0 - i as f64 * 0.01).collect();
            let naive: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
            assert!((dot(&a, &b) - naive).abs() < 1e-12, "n = {n}");
            assert_eq!(dot(&a, &b).to_bits(), dot_portable(&a, &b).to_bits());
        }
        assert_eq!(dot(&[2.0, 3.0], &[4.0, 5.0, 6.0]), 23.0);
    }

    #[test]
    fn non_finite_values_are_found_at_their_index() {
        for len in [0, 1, 511, 512, 513, 5000] {
            let clean = vec![1.5f64; len];
            assert_eq!(first_non_finite_f64(&clean), None);
            for bad_at in [0, len / 2, len.saturating_sub(1)] {
                if len == 0 {
                    continue;
                }
                for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                    let mut v = clean.clone();
                    v[bad_at] = bad;
                    if bad_at + 1 < len {
                        v[len - 1] = f64::NAN; // a later one must not win
                    }
                    assert_eq!(first_non_finite_f64(&v), Some(bad_at));
                    let v32: Vec<f32> = v.iter().map(|&x| x as f32).collect();
                    assert_eq!(first_non_finite_f32(&v32), Some(bad_at));
                }
            }
        }
        assert_eq!(first_non_finite_f64(&[f64::MAX, -f64::MAX, 1e-310]), None);
    }

    #[test]
    fn axpy_is_fused_and_gives_the_portable_bits() {
        let x: Vec<f64> = (0..1001).map(|i| (i as f64 * 0.3).sin()).collect();
        let (mut a, mut b) = (x.clone(), x.clone());
        axpy(&mut a, 0.37, &x);
        axpy_portable(&mut b, 0.37, &x);
        assert_eq!(a, b);
        for (yi, xi) in a.iter().zip(&x) {
            assert_eq!(*yi, xi.mul_add(0.37, *xi));
        }
    }
}
