//! The hot loops of a reservoir step: the recurrent product `W x` in one of four layouts,
//! and the activation.
//!
//! Numerics: by default ([`ProductPrecision::F32`]) the product reads an f32 copy of the
//! state and sums in f32 (W's values are stored as f32, or exactly as ±s for
//! single-magnitude W); [`ProductPrecision::F64`] sums in f64 from the f64 state and W.
//! Everything else — inputs, bias, activation, leak and the state itself — is f64. Every
//! loop has a fixed summation order, and the element-wise f64 loops fuse multiply–adds
//! only through `f64::mul_add`, which is correctly rounded on every platform. So the SIMD
//! versions (picked at run time, with hardware FMA) give the same bits as the portable
//! code, everywhere; only speed differs (without hardware FMA, `mul_add` is a slower
//! software routine).
//!
//! Memory safety: each layout's constructor checks every index it stores against n (it
//! panics on a malformed W, which the callers have validated), and each product asserts
//! that x and the output have n entries before any unchecked read.

use super::windows::SignedWindows;
use super::{Activation, ProductPrecision, WeightStorage};
use crate::init::Csr;
use crate::simd::simd_dispatch;

/// How the recurrent weights are laid out for the product `W x` (a diagnostic: see
/// [`Reservoir::layout`](crate::Reservoir::layout)).
///
/// ```
/// use resq::{ReservoirConfig, reservoir::WeightLayout};
/// let r = ReservoirConfig { units: 40, inputs: 1, ..ReservoirConfig::paper() }.build(&mut resq::seeded_rng(0)).unwrap();
/// assert_eq!(r.layout(), WeightLayout::SignedSparse);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum WeightLayout {
    /// W = 0 (spectral radius 0): no product at all.
    Zero,
    /// All non-zeros share one magnitude s (the paper's ±1 before rescaling): only the
    /// signs are stored, `W x = s · (Σ_{P} x − Σ_{N} x)`. O(nnz), no multiplications.
    SignedSparse,
    /// Compressed sparse rows. O(nnz).
    Sparse,
    /// Dense row-major. O(n²).
    Dense,
}

/// Above this density a single-magnitude W is faster dense (crossover ≈ 0.35, from a probe at n = 400).
const SIGNED_DENSE_THRESHOLD: f64 = 0.35;
/// Above this density a general W is faster dense (crossover ≈ 0.15, from a probe at n = 400).
const SPARSE_DENSE_THRESHOLD: f64 = 0.15;
/// `Auto` never picks dense above this size (the copy would take n² · 4 or 8 bytes).
const AUTO_DENSE_MAX_UNITS: usize = 4096;

/// W laid out for `out = W x`, for one reservoir size n.
#[derive(Debug, Clone)]
pub(crate) struct Kernel {
    n: usize,
    product: Product,
}

/// The products; each line says which case it wins.
#[derive(Debug, Clone)]
enum Product {
    /// W = 0: nothing to compute.
    Zero,
    /// Single magnitude, f32, scalar adds from a `[x, −x, 0]` table: the fastest without
    /// AVX-512, and with it on rows too sparse to fill its windows (2 000 units at 1 %).
    Signed { scale: f64, slices: SignedSlices },
    /// Single magnitude, f32, AVX-512 permutes: 1.6 µs against 2.9 µs for `Signed` at the
    /// paper's n = 400 (same bits).
    SignedWindows { scale: f64, windows: SignedWindows },
    /// Single magnitude, f64: the spectral run's f64 slices, from a per-thread f64 table
    /// (1.0–1.6× the f32 step in the `precision` bench; the windows have no f64 form).
    SignedF64 { scale: f64, slices: SignedSlices },
    /// Single magnitude, f64, above 32 767 units (too many for u16 table indices): 4 bytes
    /// per non-zero, no table (also the spectral run's product there).
    SignedPatternF64(SignedPattern),
    /// General values, sparse: below the dense crossover.
    Sparse32(SparseRows<f32>),
    /// General values, sparse, f64: the f64 product below the dense crossover.
    Sparse64(SparseRows<f64>),
    /// Dense, f32: above the crossover density.
    Dense32(DenseRows<f32>),
    /// Dense, f64: the f64 product above the crossover density.
    Dense64(DenseRows<f64>),
}

impl Kernel {
    /// Lays out the (already rescaled, square) W for the requested storage and precision.
    ///
    /// # Panics
    /// If W is not a valid square CSR matrix (the callers validate it first).
    pub(crate) fn new(w: &Csr, storage: WeightStorage, precision: ProductPrecision) -> Self {
        let n = w.rows;
        assert_eq!(w.cols, n, "W must be square");
        let product = Self::layout_for(w, storage, precision);
        Self { n, product }
    }

    fn layout_for(w: &Csr, storage: WeightStorage, precision: ProductPrecision) -> Product {
        let n = w.rows;
        if w.nnz() == 0 {
            return Product::Zero;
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
        let f64_product = precision == ProductPrecision::F64;
        if dense {
            return if f64_product {
                Product::Dense64(DenseRows::new(w))
            } else {
                Product::Dense32(DenseRows::new(w))
            };
        }
        if f64_product {
            return match magnitude {
                Some(scale) if SignedSlices::fits(n) => Product::SignedF64 {
                    scale,
                    slices: SignedSlices::new(w),
                },
                _ => match SignedPattern::new(w) {
                    Some(pattern) => Product::SignedPatternF64(pattern),
                    None => Product::Sparse64(SparseRows::new(w)),
                },
            };
        }
        match magnitude {
            Some(scale) if SignedSlices::fits(n) => match SignedWindows::for_this_cpu(w) {
                Some(windows) => Product::SignedWindows { scale, windows },
                None => Product::Signed {
                    scale,
                    slices: SignedSlices::new(w),
                },
            },
            _ => Product::Sparse32(SparseRows::new(w)),
        }
    }

    pub(crate) fn layout(&self) -> WeightLayout {
        match self.product {
            Product::Zero => WeightLayout::Zero,
            Product::Signed { .. }
            | Product::SignedWindows { .. }
            | Product::SignedF64 { .. }
            | Product::SignedPatternF64(_) => WeightLayout::SignedSparse,
            Product::Sparse32(_) | Product::Sparse64(_) => WeightLayout::Sparse,
            Product::Dense32(_) | Product::Dense64(_) => WeightLayout::Dense,
        }
    }

    /// `out = W x`. `table` is scratch for the f32 layouts (resized on first use, then
    /// reused).
    ///
    /// # Panics
    /// If `x` or `out` does not have n entries.
    pub(crate) fn product(&self, x: &[f64], table: &mut Vec<f32>, out: &mut [f64]) {
        let n = self.n;
        assert!(
            x.len() == n && out.len() == n,
            "W x with a {n}-unit W needs x and out of length {n} (got {} and {})",
            x.len(),
            out.len()
        );
        match &self.product {
            Product::Zero => out.fill(0.0),
            Product::Signed { scale, slices } => slices.mul_vec(*scale, x, table, out),
            Product::SignedWindows { scale, windows } => windows.product(*scale, x, table, out),
            Product::SignedF64 { scale, slices } => {
                // A per-thread table: the state's scratch is f32, and the reservoir is
                // shared between threads.
                thread_local! {
                    static TABLE: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
                }
                TABLE.with_borrow_mut(|table| slices.mul_vec(*scale, x, table, out));
            }
            Product::SignedPatternF64(pattern) => pattern.mul_vec(x, out),
            Product::Sparse32(rows) => {
                fill_f32(table, x);
                rows.product(table, out);
            }
            Product::Sparse64(rows) => rows.product(x, out),
            Product::Dense32(rows) => {
                fill_f32(table, x);
                rows.product(table, out);
            }
            Product::Dense64(rows) => rows.product(x, out),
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

/// Panics unless `w` is square with `row_ptr` running monotonically from 0 to nnz, as
/// many columns as values, and every column `< n`: what the unchecked reads of the
/// layouts built from it rely on.
pub(super) fn assert_well_formed(w: &Csr) {
    let n = w.rows;
    assert!(
        w.cols == n
            && w.row_ptr.len() == n + 1
            && w.row_ptr[0] == 0
            && w.row_ptr[n] == w.col_idx.len()
            && w.col_idx.len() == w.values.len()
            && w.row_ptr.windows(2).all(|p| p[0] <= p[1]),
        "malformed CSR W (its validation must run first)"
    );
    assert!(
        w.col_idx.iter().all(|&c| (c as usize) < n),
        "CSR W has a column index out of range (its validation must run first)"
    );
}

/// Rows per slice of [`SignedSlices`].
const SLICE_ROWS: usize = 16;

/// A float type the products compute in: f32 for the step, f64 for the f64 product and the
/// spectral run.
pub(crate) trait TableEntry:
    Copy
    + Into<f64>
    + std::ops::Neg<Output = Self>
    + std::ops::Add<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::AddAssign
{
    const ZERO: Self;
    fn from_f64(v: f64) -> Self;

    /// `acc + table[i]`.
    ///
    /// On x86_64 one scalar add with a memory operand: written plainly, LLVM packs the
    /// sixteen running sums of a slice into vectors and assembles each vector from scalar
    /// loads, which measured 40 % slower than sixteen scalar adds. Same IEEE operation,
    /// same bits.
    ///
    /// # Safety
    /// `i < table.len()`.
    unsafe fn add_entry(acc: Self, table: &[Self], i: usize) -> Self;
}

/// Implements [`TableEntry`] for a float type whose x86_64 scalar add is `$add`.
macro_rules! table_entry {
    ($t:ty, $add:literal, $width:literal, $bytes:literal) => {
        impl TableEntry for $t {
            const ZERO: Self = 0.0;

            fn from_f64(v: f64) -> Self {
                v as $t
            }

            #[inline(always)]
            unsafe fn add_entry(acc: Self, table: &[Self], i: usize) -> Self {
                debug_assert!(i < table.len());
                // Miri cannot run inline assembly: it takes the plain add below.
                #[cfg(all(target_arch = "x86_64", not(miri)))]
                {
                    let mut acc = acc;
                    // SAFETY: this function's contract is i < table.len(); the asm reads
                    // only that element and writes only `acc`. No `preserves_flags`: the
                    // add sets MXCSR's exception flags.
                    unsafe {
                        std::arch::asm!(
                            concat!($add, " {acc}, ", $width, " ptr [{table} + {i} * ", $bytes, "]"),
                            acc = inout(xmm_reg) acc,
                            table = in(reg) table.as_ptr(),
                            i = in(reg) i,
                            options(pure, readonly, nostack),
                        );
                    }
                    acc
                }
                #[cfg(not(all(target_arch = "x86_64", not(miri))))]
                {
                    // SAFETY: this function's contract is i < table.len().
                    acc + unsafe { *table.get_unchecked(i) }
                }
            }
        }
    };
}

table_entry!(f32, "addss", "dword", 4);
table_entry!(f64, "addsd", "qword", 8);

/// A single-magnitude W in sliced-ELLPACK order (SELL-16): rows sorted by decreasing
/// length, cut into slices of 16; slice `s` stores, for k = 0, 1, … up to its longest row,
/// the k-th table index of each of its 16 rows, padded with the index of the table's 0.
/// Two u16 indices share a u32 (one load for two lookups). Each row is still summed
/// serially in its CSR order, so the result does not depend on the platform.
#[derive(Debug, Clone)]
pub(crate) struct SignedSlices {
    /// Number of rows and columns: every stored index is ≤ 2n.
    n: usize,
    /// Original row of each sorted position.
    rows: Vec<u32>,
    /// Start of each slice in `pairs`, plus the end.
    slice_ptr: Vec<usize>,
    /// Index pairs `lo | hi << 16` for lanes (2q, 2q + 1), SLICE_ROWS / 2 per k.
    pairs: Vec<u32>,
}

/// W's rows by decreasing length (stable): the order the scalar single-magnitude layout
/// slices them in, so that the rows of a slice have similar lengths (little padding), and
/// the one the windows layout starts regrouping from.
pub(crate) fn rows_by_decreasing_length(w: &Csr) -> Vec<usize> {
    let mut order: Vec<usize> = (0..w.rows).collect();
    order.sort_by_key(|&r| std::cmp::Reverse(w.row_ptr[r + 1] - w.row_ptr[r]));
    order
}

impl SignedSlices {
    /// Whether an n-unit W fits the u16 indices (2n < 2¹⁶).
    pub(crate) fn fits(n: usize) -> bool {
        2 * n < 1 << 16
    }

    /// Lays out W: index c for a positive entry in column c, n + c for a negative one, 2n
    /// for padding (the table is `[x, −x, 0]`).
    ///
    /// # Panics
    /// If W is malformed or too large for u16 indices (see [`fits`](Self::fits)). Its
    /// values' magnitudes are not read (the caller passes the common one as `scale`).
    pub(crate) fn new(w: &Csr) -> Self {
        assert_well_formed(w);
        let n = w.rows;
        assert!(
            Self::fits(n),
            "{n} units are too many for u16 table indices"
        );
        let pad = 2 * n as u32;
        let row_len = |r: usize| w.row_ptr[r + 1] - w.row_ptr[r];
        let order = rows_by_decreasing_length(w);
        let mut slice_ptr = vec![0];
        let mut pairs = Vec::with_capacity(w.nnz() / 2 + n);
        for slice in order.chunks(SLICE_ROWS) {
            let longest = slice.iter().map(|&r| row_len(r)).max().unwrap_or(0);
            // Every index is ≤ 2n < 2¹⁶: columns are < n (checked above).
            let index = |lane: usize, k: usize| match slice.get(lane) {
                Some(&r) if k < row_len(r) => {
                    let e = w.row_ptr[r] + k;
                    let c = w.col_idx[e];
                    if w.values[e] > 0.0 { c } else { c + n as u32 }
                }
                _ => pad,
            };
            for k in 0..longest {
                for q in 0..SLICE_ROWS / 2 {
                    pairs.push(index(2 * q, k) | index(2 * q + 1, k) << 16);
                }
            }
            slice_ptr.push(pairs.len());
        }
        let rows = order.iter().map(|&r| r as u32).collect();
        Self {
            n,
            rows,
            slice_ptr,
            pairs,
        }
    }

    /// `out = scale · Σ table[indices]` for every row; `table` is `[x, −x, 0]`.
    fn product<T: TableEntry>(&self, scale: f64, table: &[T], out: &mut [f64]) {
        let limit = 2 * self.n;
        assert!(
            table.len() > limit && out.len() == self.n,
            "table holds [x, -x, 0] and out one entry per row"
        );
        for (s, rows) in self.rows.chunks(SLICE_ROWS).enumerate() {
            let block = &self.pairs[self.slice_ptr[s]..self.slice_ptr[s + 1]];
            let mut acc = [T::ZERO; SLICE_ROWS];
            let mut add_k = |k: &[u32]| {
                for q in 0..SLICE_ROWS / 2 {
                    let (lo, hi) = ((k[q] & 0xffff) as usize, (k[q] >> 16) as usize);
                    debug_assert!(lo <= limit && hi <= limit);
                    // SAFETY: `new` stores only indices ≤ 2n (its columns are checked
                    // < n), and table.len() > 2n is asserted at the top of this function.
                    unsafe {
                        acc[2 * q] = T::add_entry(acc[2 * q], table, lo);
                        acc[2 * q + 1] = T::add_entry(acc[2 * q + 1], table, hi);
                    }
                }
            };
            let two_ks = block.chunks_exact(SLICE_ROWS);
            let last = two_ks.remainder();
            for k2 in two_ks {
                add_k(&k2[..SLICE_ROWS / 2]);
                add_k(&k2[SLICE_ROWS / 2..]);
            }
            if !last.is_empty() {
                add_k(last);
            }
            for (&r, &a) in rows.iter().zip(&acc) {
                out[r as usize] = scale * a.into();
            }
        }
    }

    /// `out = scale · P x` with the table `[x, −x, 0]` built in `table` (reused).
    ///
    /// # Panics
    /// If `x` or `out` does not have n entries.
    pub(crate) fn mul_vec<T: TableEntry>(
        &self,
        scale: f64,
        x: &[f64],
        table: &mut Vec<T>,
        out: &mut [f64],
    ) {
        let n = self.n;
        assert_eq!(x.len(), n, "x must have the layout's {n} entries");
        // One zipped pass: three `extend`s measured ≈ 1.5 µs slower per step at n = 400.
        table.resize(2 * n + 1, T::ZERO);
        let (pos, rest) = table.split_at_mut(n);
        let (neg, zero) = rest.split_at_mut(n);
        for ((p, m), &v) in pos.iter_mut().zip(neg.iter_mut()).zip(x) {
            *p = T::from_f64(v);
            *m = -*p;
        }
        zero[0] = T::ZERO;
        self.product(scale, table, out);
    }
}

/// A single-magnitude W as `s · P` with P's ±1 entries packed as u32 columns with the sign
/// in the top bit: 4 bytes per non-zero instead of 12, f64 throughout, no table. The f64
/// product's single-magnitude layout, and the spectral run's product when n is too large
/// for [`SignedSlices`] (memory-bound there).
#[derive(Debug, Clone)]
pub(crate) struct SignedPattern {
    n: usize,
    scale: f64,
    row_ptr: Vec<usize>,
    entries: Vec<u32>,
}

impl SignedPattern {
    /// The pattern of a single-magnitude W with fewer than 2³¹ columns, else `None`.
    ///
    /// # Panics
    /// If W is malformed.
    pub(crate) fn new(w: &Csr) -> Option<Self> {
        let scale = single_magnitude(&w.values)?;
        if w.cols > (1 << 31) {
            return None;
        }
        assert_well_formed(w);
        let entries = w
            .col_idx
            .iter()
            .zip(&w.values)
            .map(|(&c, &v)| c | (u32::from(v < 0.0) << 31))
            .collect();
        Some(Self {
            n: w.rows,
            scale,
            row_ptr: w.row_ptr.clone(),
            entries,
        })
    }

    /// `y = W x`: per row, four accumulators of `±x[c]` (sign flipped by a bit), then × s.
    ///
    /// # Panics
    /// If `x` or `y` does not have n entries.
    pub(crate) fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        let n = self.n;
        assert!(
            x.len() == n && y.len() == n,
            "x and y must have {n} entries"
        );
        let signed = |e: u32| {
            let v = x[(e & 0x7fff_ffff) as usize];
            f64::from_bits(v.to_bits() ^ (u64::from(e >> 31) << 63))
        };
        for (r, out) in y.iter_mut().enumerate() {
            let row = &self.entries[self.row_ptr[r]..self.row_ptr[r + 1]];
            let mut acc = [0.0f64; 4];
            let chunks = row.chunks_exact(4);
            let mut tail = 0.0;
            for &e in chunks.remainder() {
                tail += signed(e);
            }
            for c in chunks {
                for l in 0..4 {
                    acc[l] += signed(c[l]);
                }
            }
            *out = self.scale * ((acc[0] + acc[1]) + (acc[2] + acc[3]) + tail);
        }
    }
}

/// General W in compressed sparse rows with values of type `T`.
#[derive(Debug, Clone)]
pub(crate) struct SparseRows<T> {
    row_ptr: Vec<usize>,
    col: Vec<u32>,
    val: Vec<T>,
}

impl<T: TableEntry> SparseRows<T> {
    /// # Panics
    /// If W is malformed.
    fn new(w: &Csr) -> Self {
        assert_well_formed(w);
        Self {
            row_ptr: w.row_ptr.clone(),
            col: w.col_idx.clone(),
            val: w.values.iter().map(|&v| T::from_f64(v)).collect(),
        }
    }

    /// `out = W x` with x given in `T`.
    fn product(&self, x: &[T], out: &mut [f64]) {
        let n = self.row_ptr.len() - 1;
        assert!(
            x.len() == n && out.len() == n,
            "x and out must have {n} entries"
        );
        for (r, o) in out.iter_mut().enumerate() {
            let range = self.row_ptr[r]..self.row_ptr[r + 1];
            let (col, val) = (&self.col[range.clone()], &self.val[range]);
            // SAFETY: `new` checked every column < n (`assert_well_formed`), and
            // x.len() == n is asserted above.
            *o = unsafe { gather_dot(col, val, x) }.into();
        }
    }
}

/// `Σ val[k] · x[col[k]]`, four accumulators, fixed order.
///
/// # Safety
/// Every column must be `< x.len()`.
#[inline]
unsafe fn gather_dot<T: TableEntry>(col: &[u32], val: &[T], x: &[T]) -> T {
    debug_assert!(col.iter().all(|&i| (i as usize) < x.len()));
    let mut acc = [T::ZERO; 4];
    let mut cols = col.chunks_exact(4);
    let mut vals = val.chunks_exact(4);
    for (c, v) in (&mut cols).zip(&mut vals) {
        for l in 0..4 {
            // SAFETY: this function's contract: every column < x.len().
            acc[l] += v[l] * unsafe { *x.get_unchecked(c[l] as usize) };
        }
    }
    let mut tail = T::ZERO;
    for (&c, &v) in cols.remainder().iter().zip(vals.remainder()) {
        // SAFETY: as above.
        tail += v * unsafe { *x.get_unchecked(c as usize) };
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// Dense row-major W with values of type `T`.
#[derive(Debug, Clone)]
pub(crate) struct DenseRows<T> {
    n: usize,
    val: Vec<T>,
}

impl<T: TableEntry> DenseRows<T> {
    fn new(w: &Csr) -> Self {
        assert_well_formed(w);
        let val = w
            .to_dense_budgeted()
            .iter()
            .map(|&v| T::from_f64(v))
            .collect();
        Self { n: w.rows, val }
    }
}

impl DenseRows<f32> {
    fn product(&self, x: &[f32], out: &mut [f64]) {
        assert!(
            x.len() == self.n && out.len() == self.n,
            "x and out must have n entries"
        );
        dense_product_f32(&self.val, self.n, x, out);
    }
}

impl DenseRows<f64> {
    fn product(&self, x: &[f64], out: &mut [f64]) {
        assert!(
            x.len() == self.n && out.len() == self.n,
            "x and out must have n entries"
        );
        dense_product_f64(&self.val, self.n, x, out);
    }
}

simd_dispatch! {
    /// `out = W x` for a dense row-major f32 W: 16 f32 lanes per row, summed in a fixed order.
    fn dense_product_f32(w: &[f32], n: usize, x: &[f32], out: &mut [f64]) => dense_portable_f32;
}

simd_dispatch! {
    /// `out = W x` for a dense row-major f64 W: 16 lanes per row, summed in a fixed order.
    fn dense_product_f64(w: &[f64], n: usize, x: &[f64], out: &mut [f64]) => dense_portable_f64;
}

#[inline(always)]
fn dense_portable_f32(w: &[f32], n: usize, x: &[f32], out: &mut [f64]) {
    dense_portable(w, n, x, out)
}

#[inline(always)]
fn dense_portable_f64(w: &[f64], n: usize, x: &[f64], out: &mut [f64]) {
    dense_portable(w, n, x, out)
}

#[inline(always)]
fn dense_portable<T: TableEntry>(w: &[T], n: usize, x: &[T], out: &mut [f64]) {
    for (row, o) in w.chunks_exact(n).zip(out.iter_mut()) {
        let mut acc = [T::ZERO; 16];
        let mut ws = row.chunks_exact(16);
        let mut xs = x.chunks_exact(16);
        for (wc, xc) in (&mut ws).zip(&mut xs) {
            for l in 0..16 {
                acc[l] += wc[l] * xc[l];
            }
        }
        let mut tail = T::ZERO;
        for (&a, &b) in ws.remainder().iter().zip(xs.remainder()) {
            tail += a * b;
        }
        *o = (reduce16(&acc) + tail).into();
    }
}

#[inline(always)]
fn reduce16<T: TableEntry>(a: &[T; 16]) -> T {
    let mut h = [T::ZERO; 8];
    for l in 0..8 {
        h[l] = a[l] + a[l + 8];
    }
    ((h[0] + h[4]) + (h[2] + h[6])) + ((h[1] + h[5]) + (h[3] + h[7]))
}

simd_dispatch! {
    /// `pre ← pre + b + Σ_{c ∉ skip, u_c ≠ 0} u_c · W_in[:, c]`, summed in that order (bias
    /// first, then the columns by index), in blocks of rows whose partial sums stay in
    /// registers. `columns` is W_in column-major (n per column).
    pub(crate) fn add_bias_and_inputs(
        pre: &mut [f64],
        bias: &[f64],
        columns: &[f64],
        input: &[f64],
        skip: &[usize],
    ) => affine_portable;
}

#[inline(always)]
fn affine_portable(pre: &mut [f64], bias: &[f64], columns: &[f64], input: &[f64], skip: &[usize]) {
    // Up to GROUP active columns per pass over `pre`, so the pass needs no allocation.
    const GROUP: usize = 16;
    let n = pre.len();
    let mut group: [(&[f64], f64); GROUP] = [(&[], 0.0); GROUP];
    let (mut len, mut bias) = (0, Some(bias));
    for (c, &u) in input.iter().enumerate() {
        if u != 0.0 && !skip.contains(&c) {
            group[len] = (&columns[c * n..(c + 1) * n], u);
            len += 1;
            if len == GROUP {
                add_columns(pre, bias.take(), &group[..len]);
                len = 0;
            }
        }
    }
    if len > 0 || bias.is_some() {
        add_columns(pre, bias, &group[..len]);
    }
}

/// `pre ← (pre + bias) + Σ_j u_j · column_j`, row by row in that order. Blocks of
/// `BLOCK_ROWS` rows stay in registers while every column is added, so the column loop
/// runs once per block and the block's independent sums hide the multiply–add latency;
/// the remaining rows go eight at a time, then one by one, with the same operations.
#[inline(always)]
fn add_columns(pre: &mut [f64], bias: Option<&[f64]>, group: &[(&[f64], f64)]) {
    let blocked = add_column_blocks::<BLOCK_ROWS>(pre, 0, bias, group);
    let chunked = add_column_blocks::<8>(&mut pre[blocked..], blocked, bias, group);
    let done = blocked + chunked;
    for (i, p) in pre[done..].iter_mut().enumerate() {
        let row = done + i;
        let mut a = *p;
        if let Some(b) = bias {
            a += b[row];
        }
        for &(column, u) in group {
            a = column[row].mul_add(u, a);
        }
        *p = a;
    }
}

/// Rows per register block of [`add_columns`]: four AVX-512 (eight AVX2) registers.
const BLOCK_ROWS: usize = 32;

/// [`add_columns`] on the whole `L`-row blocks of `pre`, whose first row is row `offset`
/// of `bias` and the columns; returns how many rows it did.
#[inline(always)]
fn add_column_blocks<const L: usize>(
    pre: &mut [f64],
    offset: usize,
    bias: Option<&[f64]>,
    group: &[(&[f64], f64)],
) -> usize {
    let (blocks, _) = pre.as_chunks_mut::<L>();
    for (k, rows) in blocks.iter_mut().enumerate() {
        let start = offset + k * L;
        let mut acc = *rows;
        if let Some(b) = bias {
            let b: &[f64; L] = b[start..start + L].try_into().unwrap();
            for l in 0..L {
                acc[l] += b[l];
            }
        }
        for &(column, u) in group {
            let c: &[f64; L] = column[start..start + L].try_into().unwrap();
            for l in 0..L {
                acc[l] = c[l].mul_add(u, acc[l]);
            }
        }
        *rows = acc;
    }
    blocks.len() * L
}

/// `x ← (1 − α) x + α f(pre)`: the activation and the leak of a step in one pass.
pub(crate) fn activate_leak_in_place(
    x: &mut [f64],
    pre: &[f64],
    alpha: f64,
    activation: Activation,
) {
    match activation {
        Activation::Tanh => tanh_leak(x, pre, alpha),
        Activation::TanhExact => exact_tanh_leak(x, pre, alpha),
        Activation::Identity => identity_leak(x, pre, alpha),
    }
}

/// Values per unrolled chunk of the activation loops: unrolled by 16, the tanh step at
/// 400 units measured ≈ 5 % faster on AVX2 (Zen 3) than a value at a time; chunks of 8 or
/// 32, or the tanh written operation by operation across a chunk, were not. Each value
/// gets the same operations: the same bits.
const ACTIVATION_CHUNK: usize = 16;

#[inline(always)]
fn leak_activated(x: &mut [f64], pre: &[f64], alpha: f64, f: impl Fn(f64) -> f64) {
    let keep = 1.0 - alpha;
    let n = x.len().min(pre.len());
    let one = |xi: f64, p: f64| alpha.mul_add(f(p), keep * xi);
    let (x_chunks, x_rest) = x[..n].as_chunks_mut::<ACTIVATION_CHUNK>();
    let (pre_chunks, pre_rest) = pre[..n].as_chunks::<ACTIVATION_CHUNK>();
    for (xs, ps) in x_chunks.iter_mut().zip(pre_chunks) {
        for l in 0..ACTIVATION_CHUNK {
            xs[l] = one(xs[l], ps[l]);
        }
    }
    for (xi, &p) in x_rest.iter_mut().zip(pre_rest) {
        *xi = one(*xi, p);
    }
}

/// `out ← (1 − α) x + α f(shared + u · column)`: one candidate whose single varied input
/// has value `u`, in one pass (the same bits as adding the column, activating and leaking).
pub(crate) fn candidate_with_column(
    x: &[f64],
    shared: &[f64],
    column: &[f64],
    u: f64,
    alpha: f64,
    activation: Activation,
    out: &mut [f64],
) {
    match activation {
        Activation::Tanh => tanh_candidate(x, shared, column, u, alpha, out),
        Activation::TanhExact => exact_tanh_candidate(x, shared, column, u, alpha, out),
        Activation::Identity => identity_candidate(x, shared, column, u, alpha, out),
    }
}

#[inline(always)]
fn candidate_activated(
    x: &[f64],
    shared: &[f64],
    column: &[f64],
    u: f64,
    alpha: f64,
    out: &mut [f64],
    f: impl Fn(f64) -> f64,
) {
    let keep = 1.0 - alpha;
    let n = out.len().min(x.len()).min(shared.len()).min(column.len());
    let one = |xi: f64, s: f64, w: f64| alpha.mul_add(f(w.mul_add(u, s)), keep * xi);
    let (out_chunks, out_rest) = out[..n].as_chunks_mut::<ACTIVATION_CHUNK>();
    let (x_chunks, x_rest) = x[..n].as_chunks::<ACTIVATION_CHUNK>();
    let (s_chunks, s_rest) = shared[..n].as_chunks::<ACTIVATION_CHUNK>();
    let (w_chunks, w_rest) = column[..n].as_chunks::<ACTIVATION_CHUNK>();
    let chunks = out_chunks
        .iter_mut()
        .zip(x_chunks)
        .zip(s_chunks)
        .zip(w_chunks);
    for (((os, xs), ss), ws) in chunks {
        for l in 0..ACTIVATION_CHUNK {
            os[l] = one(xs[l], ss[l], ws[l]);
        }
    }
    let rest = out_rest.iter_mut().zip(x_rest).zip(s_rest).zip(w_rest);
    for (((o, &xi), &s), &w) in rest {
        *o = one(xi, s, w);
    }
}

/// For one activation `f`: the leak and the candidate loops (`$leak_portable`,
/// `$candidate_portable`) and their dispatched versions (`$leak`, `$candidate`). Every
/// activation is dispatched: on the baseline target `mul_add` is a software routine
/// (a linear step used to cost twice a tanh one).
macro_rules! activation_kernels {
    ($f:expr => $leak:ident, $leak_portable:ident, $candidate:ident, $candidate_portable:ident) => {
        #[inline(always)]
        fn $leak_portable(x: &mut [f64], pre: &[f64], alpha: f64) {
            leak_activated(x, pre, alpha, $f)
        }

        simd_dispatch! {
            fn $leak(x: &mut [f64], pre: &[f64], alpha: f64) => $leak_portable;
        }

        #[inline(always)]
        fn $candidate_portable(
            x: &[f64],
            shared: &[f64],
            column: &[f64],
            u: f64,
            alpha: f64,
            out: &mut [f64],
        ) {
            candidate_activated(x, shared, column, u, alpha, out, $f)
        }

        simd_dispatch! {
            fn $candidate(
                x: &[f64],
                shared: &[f64],
                column: &[f64],
                u: f64,
                alpha: f64,
                out: &mut [f64],
            ) => $candidate_portable;
        }
    };
}

activation_kernels!(fast_tanh => tanh_leak, tanh_leak_portable, tanh_candidate, tanh_candidate_portable);
activation_kernels!(f64::tanh => exact_tanh_leak, exact_tanh_leak_portable, exact_tanh_candidate, exact_tanh_candidate_portable);
activation_kernels!(|v| v => identity_leak, identity_leak_portable, identity_candidate, identity_candidate_portable);

/// tanh(x) rounds to ±1 in f64 from |x| ≈ 19.06: clamping there changes nothing.
const TANH_CLAMP: f64 = 20.0;

/// A branch-free, vectorizable `tanh` in pure Rust (what [`Activation::Tanh`] uses).
///
/// `tanh |x| = −m / (2 + m)` with `m = e^{−2|x|} − 1`, exact algebra that keeps full
/// relative accuracy near 0 (no cancellation, no small-argument branch); `m` by Cody–Waite
/// reduction `−2|x| = k ln 2 + r`, |r| ≤ ln2/2, `e^r − 1` by its Taylor polynomial through
/// r¹³, and `m = 2^k (e^r − 1) + (2^k − 1)`. |x| is clamped at 20. Multiply–adds are fused
/// with `f64::mul_add` (correctly rounded everywhere), so every platform gives the same bits.
///
/// Error against `f64::tanh`: at most 3.4e-16 absolute and 5e-16 relative (≈ 2 ulp),
/// asserted by a test over a dense grid of [−25, 25].
/// NaN gives NaN; ±∞ give ±1; −0 gives −0; subnormals keep their value.
#[inline(always)]
pub(crate) fn fast_tanh(x: f64) -> f64 {
    let a = x.abs();
    // Written so that NaN stays NaN (a comparison with NaN is false).
    let a = if a > TANH_CLAMP { TANH_CLAMP } else { a };
    let m = exp_m1_negative(-2.0 * a);
    (-m / (2.0 + m)).copysign(x)
}

/// `e^y − 1` for y in [−40, 0], to a few ulp relative (also as y → 0).
#[inline(always)]
fn exp_m1_negative(y: f64) -> f64 {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    // fdlibm's split of ln 2: k · LN2_HI is exact for |k| < 2^11.
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
    // Adding 1.5·2^52 rounds to an integer and leaves it in the low mantissa bits.
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    let shifted = y.mul_add(LOG2E, MAGIC);
    let k = shifted - MAGIC;
    let r = (-k).mul_add(LN2_LO, (-k).mul_add(LN2_HI, y));
    // e^r − 1 = r + r² Σ_{j=0}^{11} r^j / (j + 2)!  (next term < 2e-17 relative).
    const INV_FACTORIAL: [f64; 12] = [
        1.0 / 2.0,
        1.0 / 6.0,
        1.0 / 24.0,
        1.0 / 120.0,
        1.0 / 720.0,
        1.0 / 5_040.0,
        1.0 / 40_320.0,
        1.0 / 362_880.0,
        1.0 / 3_628_800.0,
        1.0 / 39_916_800.0,
        1.0 / 479_001_600.0,
        1.0 / 6_227_020_800.0,
    ];
    let mut p = INV_FACTORIAL[11];
    for c in INV_FACTORIAL[..11].iter().rev() {
        p = p.mul_add(r, *c);
    }
    let e_r_m1 = (r * r).mul_add(p, r);
    let k_int = (shifted.to_bits() as i64).wrapping_sub(MAGIC.to_bits() as i64);
    let two_k = f64::from_bits(((k_int + 1023) as u64) << 52);
    two_k.mul_add(e_r_m1, two_k - 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simd::axpy;

    /// A one-value activation the kernels are checked against.
    type Reference = fn(f64) -> f64;

    /// Maximum absolute error of [`fast_tanh`] against `f64::tanh` over [−25, 25].
    const FAST_TANH_MAX_ABS_ERROR: f64 = 3.4e-16;

    /// Maximum error of [`fast_tanh`] relative to |tanh x| over [−25, 25].
    const FAST_TANH_MAX_REL_ERROR: f64 = 5.0e-16;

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
        let other: Vec<f64> = base.iter().map(|v| v.sin()).collect();
        let column: Vec<f64> = base.iter().map(|v| v.cos()).collect();
        let (mut l1, mut l2) = (base.clone(), base.clone());
        tanh_leak_portable(&mut l1, &other, 0.1);
        activate_leak_in_place(&mut l2, &other, 0.1, Activation::Tanh);
        assert_eq!(l1, l2);
        let (mut c1, mut c2) = (vec![0.0; base.len()], vec![0.0; base.len()]);
        tanh_candidate_portable(&base, &other, &column, -0.7, 0.1, &mut c1);
        candidate_with_column(&base, &other, &column, -0.7, 0.1, Activation::Tanh, &mut c2);
        assert_eq!(c1, c2);
        let others: [(Activation, Reference); 2] = [
            (Activation::TanhExact, f64::tanh),
            (Activation::Identity, |v| v),
        ];
        for (activation, f) in others {
            let (mut l1, mut l2) = (base.clone(), base.clone());
            leak_activated(&mut l1, &other, 0.1, f);
            activate_leak_in_place(&mut l2, &other, 0.1, activation);
            assert_eq!(l1, l2, "{activation:?}");
            let (mut c1, mut c2) = (vec![0.0; base.len()], vec![0.0; base.len()]);
            candidate_activated(&base, &other, &column, -0.7, 0.1, &mut c1, f);
            candidate_with_column(&base, &other, &column, -0.7, 0.1, activation, &mut c2);
            assert_eq!(c1, c2, "{activation:?}");
        }
        // The fused candidate equals adding the column, activating, then leaking.
        let mut pre = other.clone();
        axpy(&mut pre, -0.7, &column);
        let mut stepped = base.clone();
        tanh_leak_portable(&mut stepped, &pre, 0.1);
        assert_eq!(stepped, c1);
        let columns: Vec<f64> = (0..3 * base.len())
            .map(|i| (i as f64 * 0.01).sin())
            .collect();
        let input = [0.5, 0.0, -2.0];
        let (mut p1, mut p2) = (other.clone(), other.clone());
        affine_portable(&mut p1, &base, &columns, &input, &[2]);
        add_bias_and_inputs(&mut p2, &base, &columns, &input, &[2]);
        assert_eq!(p1, p2);
        let mut by_passes = other.clone();
        for (p, b) in by_passes.iter_mut().zip(&base) {
            *p += b;
        }
        axpy(&mut by_passes, 0.5, &columns[..base.len()]);
        assert_eq!(p1, by_passes);

        let n = 37;
        let w: Vec<f32> = (0..n * n).map(|i| ((i * 7919) % 13) as f32 - 6.0).collect();
        let x: Vec<f32> = (0..n).map(|i| (i as f32 * 0.1).sin()).collect();
        let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
        dense_portable_f32(&w, n, &x, &mut a);
        dense_product_f32(&w, n, &x, &mut b);
        assert_eq!(a, b);
        let (w, x): (Vec<f64>, Vec<f64>) = (
            w.iter().map(|&v| v.into()).collect(),
            x.iter().map(|&v| v.into()).collect(),
        );
        dense_portable_f64(&w, n, &x, &mut a);
        dense_product_f64(&w, n, &x, &mut b);
        assert_eq!(a, b);
    }

    /// The chunked loops give, value by value, the bits of the one-value formulas, for
    /// lengths below, at and around multiples of the chunk (the rest loop included).
    #[test]
    fn chunked_activation_loops_give_the_one_value_bits() {
        let alpha: f64 = 0.3;
        let leaked = |f: Reference, p: f64, xi: f64| alpha.mul_add(f(p), (1.0 - alpha) * xi);
        let activations: [(Activation, Reference); 3] = [
            (Activation::Tanh, fast_tanh),
            (Activation::TanhExact, f64::tanh),
            (Activation::Identity, |v| v),
        ];
        for len in [0, 1, 15, 16, 17, 33, 400, 401] {
            let x: Vec<f64> = (0..len).map(|i| (i as f64 * 0.71).sin()).collect();
            let pre: Vec<f64> = (0..len).map(|i| (i as f64 - 20.0) * 0.43).collect();
            let column: Vec<f64> = (0..len).map(|i| (i as f64 * 0.29).cos()).collect();
            for (activation, f) in activations {
                let mut stepped = x.clone();
                activate_leak_in_place(&mut stepped, &pre, alpha, activation);
                let mut candidate = vec![f64::NAN; len];
                candidate_with_column(&x, &pre, &column, -0.7, alpha, activation, &mut candidate);
                for i in 0..len {
                    let expected = leaked(f, pre[i], x[i]);
                    assert_eq!(
                        stepped[i].to_bits(),
                        expected.to_bits(),
                        "{activation:?} {len} {i}"
                    );
                    let expected = leaked(f, column[i].mul_add(-0.7, pre[i]), x[i]);
                    assert_eq!(
                        candidate[i].to_bits(),
                        expected.to_bits(),
                        "{activation:?} {len} {i}"
                    );
                }
            }
        }
    }

    /// The AVX-512 proof, or `None` with a line saying why the calling test checks
    /// nothing here: without AVX-512 the windows layout is never built (and its product
    /// would not run).
    fn avx512_or_say_why() -> Option<crate::simd::Avx512> {
        match crate::simd::Isa::detect() {
            crate::simd::Isa::Avx512(cpu) => Some(cpu),
            _ => {
                eprintln!(
                    "no AVX-512 on this CPU (or portable forced): the windows layout is never built"
                );
                None
            }
        }
    }

    #[test]
    fn the_avx512_windows_give_the_scalar_slices_bits() {
        use crate::init::{WeightDistribution, random_sparse};
        let Some(cpu) = avx512_or_say_why() else {
            return;
        };
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        // Sizes around the window (31) and slice (16) widths; full density (31 entries of
        // a row in one window) down to 1 % (empty rows, blocks without a step).
        for (n, density) in [
            (1, 1.0),
            (17, 0.5),
            (31, 1.0),
            (64, 0.2),
            (400, 0.1),
            (1000, 0.1),
            (300, 0.01),
        ] {
            let w = random_sparse(
                n,
                n,
                density,
                &WeightDistribution::paper_recurrent(),
                &mut crate::seeded_rng(n as u64),
                &mut crate::seeded_rng(7),
            );
            // x with −0, subnormals and large values among ordinary ones.
            let special = [-0.0, 0.0, 1e-310, -1e-310, 3e38, -2.5e38];
            let x: Vec<f64> = (0..n)
                .map(|i| {
                    special
                        .get(i % 13)
                        .copied()
                        .unwrap_or((i as f64 * 0.77).sin() * 0.9)
                })
                .collect();
            let (mut scalar, mut permuted) = (vec![0.0; n], vec![0.0; n]);
            SignedSlices::new(&w).mul_vec::<f32>(0.3, &x, &mut Vec::new(), &mut scalar);
            let windows = SignedWindows::without_cost_model(&w, cpu);
            windows.product(0.3, &x, &mut Vec::new(), &mut permuted);
            assert_eq!(bits(&scalar), bits(&permuted), "n = {n}, density {density}");
            // The cost model picks the windows for rows with several entries per window.
            if density >= 0.1 && n >= 64 {
                assert!(SignedWindows::for_this_cpu(&w).is_some(), "n = {n}");
            }
        }
    }

    #[test]
    fn sparse_rows_keep_the_scalar_slices() {
        use crate::init::{WeightDistribution, random_sparse};
        // 1 % of 2 000: under one entry per row and window, mostly padding.
        let w = random_sparse(
            2000,
            2000,
            0.01,
            &WeightDistribution::paper_recurrent(),
            &mut crate::seeded_rng(1),
            &mut crate::seeded_rng(2),
        );
        assert!(SignedWindows::for_this_cpu(&w).is_none());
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
                let kernel = Kernel::new(&w, storage, ProductPrecision::F32);
                let (mut out, mut table) = (vec![0.0; n], Vec::new());
                kernel.product(&x, &mut table, &mut out);
                for (o, e) in out.iter().zip(&exact) {
                    assert!((o - e).abs() < 1e-5, "{:?}: {o} vs {e}", kernel.layout());
                }
                // The f64 products: within f64 rounding of the f64 CSR product (the
                // summation orders differ only for the dense layout).
                let kernel = Kernel::new(&w, storage, ProductPrecision::F64);
                kernel.product(&x, &mut table, &mut out);
                for (o, e) in out.iter().zip(&exact) {
                    assert!((o - e).abs() < 1e-14, "{:?}: {o} vs {e}", kernel.layout());
                }
            }
        }
    }

    #[test]
    fn the_signed_pattern_matches_the_f64_csr_product() {
        use crate::init::{WeightDistribution, random_sparse};
        let n = 300;
        let w = random_sparse(
            n,
            n,
            0.05,
            &WeightDistribution::paper_recurrent(),
            &mut crate::seeded_rng(3),
            &mut crate::seeded_rng(4),
        );
        let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.7).sin()).collect();
        let (mut exact, mut signed) = (vec![0.0; n], vec![0.0; n]);
        w.mul_vec(&x, &mut exact);
        SignedPattern::new(&w).unwrap().mul_vec(&x, &mut signed);
        // Same four-accumulator order as the CSR product, on exact ±1 · x terms.
        assert_eq!(exact, signed);
    }

    #[test]
    #[should_panic(expected = "needs x and out of length 64")]
    fn a_product_with_a_short_x_panics_before_reading() {
        use crate::init::{WeightDistribution, random_sparse};
        let dist = WeightDistribution::paper_recurrent();
        let (mut a, mut b) = (crate::seeded_rng(1), crate::seeded_rng(2));
        let w = random_sparse(64, 64, 0.2, &dist, &mut a, &mut b);
        let kernel = Kernel::new(&w, WeightStorage::Sparse, ProductPrecision::F32);
        kernel.product(&[1.0; 3], &mut Vec::new(), &mut [0.0; 3]);
    }

    #[test]
    #[should_panic(expected = "column index out of range")]
    fn a_layout_of_a_csr_with_a_column_out_of_range_panics() {
        let w = Csr {
            rows: 2,
            cols: 2,
            row_ptr: vec![0, 1, 1],
            col_idx: vec![7],
            values: vec![0.5],
        };
        SignedSlices::new(&w);
    }

    #[test]
    fn the_windows_layout_refuses_rows_whose_columns_do_not_ascend() {
        let Some(cpu) = avx512_or_say_why() else {
            return;
        };
        // Row 0 holds column 1 twice: 32 such entries in one window would overflow its
        // k-step count.
        let w = Csr {
            rows: 2,
            cols: 2,
            row_ptr: vec![0, 2, 2],
            col_idx: vec![1, 1],
            values: vec![0.5, 0.5],
        };
        let built = std::panic::catch_unwind(|| SignedWindows::without_cost_model(&w, cpu));
        assert!(built.is_err());
    }
}
