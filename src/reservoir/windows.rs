//! The single-magnitude product `W x` with AVX-512 permutes, for CPUs that have them.
//!
//! [`SignedSlices`](super::kernel::SignedSlices) adds one table entry per scalar
//! instruction, and two loads per non-zero bound it. Here the columns are cut into windows
//! of 31; a window's x values (as f32, then a 0) fit in two registers, and one
//! `vpermt2ps` looks up sixteen rows' entries at once, one row per lane. Per row the
//! entries are still added one at a time in column order, with padding adding +0 — the
//! same f32 operations as the scalar loop, so the same bits (a running sum starts at +0
//! and is never −0, so adding +0 changes nothing).

use super::kernel::{assert_well_formed, rows_by_decreasing_length};
use crate::init::Csr;
use crate::simd::{Avx512, Isa};

/// Columns per window: lanes index 32 table entries, the last of which is the padding 0.
const WINDOW: usize = 31;
/// Rows per slice: one per f32 lane of a 512-bit register.
const LANES: usize = 16;
/// The entry byte of a padding lane: the table's 0.
const PAD: i8 = WINDOW as i8;

/// Cost model, in cycles: a k-step of 16 lanes, a (window, slice) block's overhead, and a
/// k-step of the scalar slices (from standalone probes at n = 400, density 0.1: 1.6 µs
/// here against 2.9 µs for the scalar slices). Padding makes windows lose on sparse rows
/// (few entries per window): the layout is kept only where the model says it is faster.
const STEP_COST: usize = 2;
const BLOCK_COST: usize = 4;
const SCALAR_STEP_COST: usize = 10;

/// W in windows of 31 columns × slices of 16 rows (rows grouped by [`grouped_rows`] so
/// that a slice's rows fill the same windows alike). For each window and slice, `steps`
/// k-steps of 16 entry bytes: the column within the window in bits 0–4 (`vpermt2ps`
/// reads only those), the sign bit set for a negative entry (sign-extended, it becomes
/// the f32 sign bit to flip), or [`PAD`].
#[derive(Debug, Clone)]
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
pub(crate) struct SignedWindows {
    /// Original row of each sorted position.
    rows: Vec<u32>,
    /// k-steps of each (window, slice), window-major.
    steps: Vec<u8>,
    /// `LANES` entry bytes per k-step.
    entries: Vec<i8>,
    /// Proof that this CPU runs the AVX-512 product.
    cpu: Avx512,
}

#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
impl SignedWindows {
    /// Lays out W (single magnitude: only the signs are kept) if this CPU has AVX-512F
    /// and the cost model expects it to beat the scalar slices.
    pub(crate) fn for_this_cpu(w: &Csr) -> Option<Self> {
        match Isa::detect() {
            Isa::Avx512(cpu) => Self::new(w, cpu),
            _ => None,
        }
    }

    /// The layout, or `None` as soon as its modelled cost reaches the scalar slices'.
    fn new(w: &Csr, cpu: Avx512) -> Option<Self> {
        let order = rows_by_decreasing_length(w);
        // The scalar slices take as many k-steps as each slice's longest (first) row.
        let budget = SCALAR_STEP_COST
            * order
                .iter()
                .step_by(LANES)
                .map(|&r| w.row_ptr[r + 1] - w.row_ptr[r])
                .sum::<usize>();
        let order = grouped_rows(w, order);
        Self::within(w, order, budget, cpu)
    }

    /// The layout for rows in `order`, or `None` once its modelled cost reaches `budget`.
    ///
    /// # Panics
    /// If W is malformed or a row's columns do not strictly ascend (a window's k-steps
    /// count on at most one entry per column; the callers validate W first).
    fn within(w: &Csr, order: Vec<usize>, budget: usize, cpu: Avx512) -> Option<Self> {
        assert_well_formed(w);
        assert!(
            w.row_ptr
                .windows(2)
                .all(|p| w.col_idx[p[0]..p[1]].windows(2).all(|c| c[0] < c[1])),
            "the windows layout needs strictly ascending columns in each row"
        );
        let n = w.rows;
        let blocks = w.cols.div_ceil(WINDOW) * n.div_ceil(LANES);
        let mut cost = BLOCK_COST * blocks + STEP_COST * w.nnz().div_ceil(LANES);
        if cost >= budget {
            return None;
        }
        cost = BLOCK_COST * blocks;
        // Per sorted row, the next CSR entry not yet laid out (columns ascend).
        let mut next: Vec<usize> = order.iter().map(|&r| w.row_ptr[r]).collect();
        let (mut steps, mut entries) = (Vec::new(), Vec::new());
        for window in 0..w.cols.div_ceil(WINDOW) {
            let end_col = ((window + 1) * WINDOW) as u32;
            for slice in 0..n.div_ceil(LANES) {
                let lanes = slice * LANES..((slice + 1) * LANES).min(n);
                // Each lane's entries in this window.
                let ranges: Vec<std::ops::Range<usize>> = lanes
                    .clone()
                    .map(|p| {
                        let end = w.row_ptr[order[p] + 1];
                        let inside = w.col_idx[next[p]..end].partition_point(|&c| c < end_col);
                        next[p]..next[p] + inside
                    })
                    .collect();
                let k = ranges.iter().map(|r| r.len()).max().unwrap_or(0);
                cost += STEP_COST * k;
                if cost >= budget {
                    return None;
                }
                steps.push(k as u8); // ≤ 31: a row has at most one entry per column
                for step in 0..k {
                    for lane in 0..LANES {
                        let entry = match ranges.get(lane) {
                            Some(range) if step < range.len() => {
                                let e = range.start + step;
                                let column = (w.col_idx[e] as usize % WINDOW) as i8;
                                if w.values[e] < 0.0 {
                                    column | i8::MIN
                                } else {
                                    column
                                }
                            }
                            _ => PAD,
                        };
                        entries.push(entry);
                    }
                }
                for (p, range) in lanes.zip(ranges) {
                    next[p] = range.end;
                }
            }
        }
        Some(SignedWindows {
            rows: order.iter().map(|&r| r as u32).collect(),
            steps,
            entries,
            cpu,
        })
    }

    /// The layout whatever the cost model says (tests compare it on every shape).
    #[cfg(test)]
    pub(crate) fn without_cost_model(w: &Csr, cpu: Avx512) -> Self {
        Self::within(
            w,
            grouped_rows(w, rows_by_decreasing_length(w)),
            usize::MAX,
            cpu,
        )
        .expect("no budget")
    }

    /// `out = scale · W x`. `scratch` holds the window tables and the running sums.
    ///
    /// # Panics
    /// If `x` or `out` does not have the layout's number of rows.
    pub(crate) fn product(&self, scale: f64, x: &[f64], scratch: &mut Vec<f32>, out: &mut [f64]) {
        assert!(
            x.len() == self.rows.len() && out.len() == x.len(),
            "x and out must have the layout's {} rows",
            self.rows.len()
        );
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY: `self.cpu` is an `Avx512`, which exists only if the CPU has
            // AVX-512F/DQ and FMA (`Isa::detect` checked); `product_avx512` needs AVX-512F.
            unsafe { self.product_avx512(self.cpu, scale, x, scratch, out) }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = (scale, x, scratch, out);
            unreachable!("SignedWindows is built only on x86_64 with AVX-512F");
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn product_avx512(
        &self,
        _proof: Avx512,
        scale: f64,
        x: &[f64],
        scratch: &mut Vec<f32>,
        out: &mut [f64],
    ) {
        use std::arch::x86_64::{
            __m128i, _mm_loadu_si128, _mm512_castps_si512, _mm512_castsi512_ps,
            _mm512_cvtepi8_epi32, _mm512_loadu_ps, _mm512_permutex2var_ps, _mm512_set1_epi32,
            _mm512_storeu_ps, _mm512_ternarylogic_epi32,
        };
        let n = x.len();
        let (windows, slices) = (n.div_ceil(WINDOW), n.div_ceil(LANES));
        assert_eq!(self.steps.len(), windows * slices, "layout of another size");
        scratch.clear();
        scratch.resize(windows * 2 * LANES + slices * LANES, 0.0);
        let (tables, sums) = scratch.split_at_mut(windows * 2 * LANES);
        for (table, xs) in tables.chunks_exact_mut(2 * LANES).zip(x.chunks(WINDOW)) {
            for (t, &v) in table.iter_mut().zip(xs) {
                *t = v as f32;
            }
        }
        let sign_bit = _mm512_set1_epi32(i32::MIN);
        let mut entries = self.entries.chunks_exact(LANES);
        let mut steps = self.steps.iter();
        for table in tables.chunks_exact(2 * LANES) {
            // SAFETY: `table` holds 32 f32.
            let (lo, hi) = unsafe {
                (
                    _mm512_loadu_ps(table.as_ptr()),
                    _mm512_loadu_ps(table[LANES..].as_ptr()),
                )
            };
            for sum in sums.chunks_exact_mut(LANES) {
                // SAFETY: `sum` holds 16 f32.
                let mut acc = unsafe { _mm512_loadu_ps(sum.as_ptr()) };
                for _ in 0..*steps.next().expect("a step count per window and slice") {
                    let bytes = entries.next().expect("16 entries per step");
                    // SAFETY: `bytes` holds 16 i8.
                    let idx = _mm512_cvtepi8_epi32(unsafe {
                        _mm_loadu_si128(bytes.as_ptr().cast::<__m128i>())
                    });
                    let v = _mm512_permutex2var_ps(lo, idx, hi);
                    // v ^ (idx & sign bit): the entry's sign (0x78 = a ^ (b & c)).
                    let v =
                        _mm512_ternarylogic_epi32::<0x78>(_mm512_castps_si512(v), idx, sign_bit);
                    // acc + v with acc first, as the scalar loop's `addss`: the same
                    // operand order, so even NaN results keep the same bits.
                    // SAFETY: one register add (no `preserves_flags`: it sets MXCSR's
                    // exception flags).
                    unsafe {
                        std::arch::asm!(
                            "vaddps {acc}, {acc}, {v}",
                            acc = inout(zmm_reg) acc,
                            v = in(zmm_reg) _mm512_castsi512_ps(v),
                            options(pure, nomem, nostack),
                        );
                    }
                }
                // SAFETY: as above.
                unsafe { _mm512_storeu_ps(sum.as_mut_ptr(), acc) };
            }
        }
        for (&r, &a) in self.rows.iter().zip(sums.iter()) {
            out[r as usize] = scale * f64::from(a);
        }
    }
}

/// Rows (from `by_length`, W's rows by decreasing length) regrouped so that each slice's
/// 16 rows have about the same number of entries in each window: a slice takes as many
/// k-steps in a window as its fullest row there, so rows alike waste fewer padding lanes.
/// Greedy: a slice starts with the longest row left and adds, 15 times, the row among
/// the next few longest that adds the fewest k-steps (ties: the longer). Each row's
/// entries are still added in column order, so the product has the same bits.
/// Kept only if it pads less than the length order (greedy can lose on a few rows).
/// Above 4 096 rows (where the count table would grow large) rows keep their order.
fn grouped_rows(w: &Csr, by_length: Vec<usize>) -> Vec<usize> {
    const MAX_ROWS: usize = 4096;
    /// Candidate rows × windows looked at per pick, at most.
    const SEARCH: usize = 4096;
    let windows = w.cols.div_ceil(WINDOW);
    if w.rows > MAX_ROWS || windows == 0 {
        return by_length;
    }
    // counts[r · windows + k]: row r's entries in window k (≤ 31).
    let mut counts = vec![0u8; w.rows * windows];
    for r in 0..w.rows {
        for &c in &w.col_idx[w.row_ptr[r]..w.row_ptr[r + 1]] {
            counts[r * windows + c as usize / WINDOW] += 1;
        }
    }
    let row_counts = |r: usize| &counts[r * windows..(r + 1) * windows];
    let candidates = (SEARCH / windows).clamp(1, 64);
    let mut pool = std::collections::VecDeque::from(by_length.clone());
    let mut order = Vec::with_capacity(w.rows);
    let mut fullest = vec![0u8; windows];
    while let Some(seed) = pool.pop_front() {
        fullest.copy_from_slice(row_counts(seed));
        order.push(seed);
        for _ in 1..LANES {
            let added = |r: usize| -> u32 {
                row_counts(r)
                    .iter()
                    .zip(&fullest)
                    .map(|(&c, &m)| u32::from(c.saturating_sub(m)))
                    .sum()
            };
            let Some((_, best)) = pool
                .iter()
                .take(candidates)
                .enumerate()
                .map(|(i, &r)| (added(r), i))
                .min()
            else {
                break;
            };
            let row = pool.remove(best).expect("an index from the pool");
            for (m, &c) in fullest.iter_mut().zip(row_counts(row)) {
                *m = (*m).max(c);
            }
            order.push(row);
        }
    }
    // Greedy can lose to the length order (on a few rows): keep whichever pads less.
    let steps = |order: &[usize]| -> usize {
        order
            .chunks(LANES)
            .map(|slice| {
                (0..windows)
                    .map(|k| {
                        slice
                            .iter()
                            .map(|&r| counts[r * windows + k])
                            .max()
                            .unwrap_or(0) as usize
                    })
                    .sum::<usize>()
            })
            .sum()
    };
    if steps(&order) <= steps(&by_length) {
        order
    } else {
        by_length
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::init::{WeightDistribution, random_sparse};

    /// k-steps of the windows layout with rows in `order`: per slice of 16 and window of
    /// 31 columns, the most entries any of its rows has there (counted from the CSR).
    fn padded_steps(w: &Csr, order: &[usize]) -> usize {
        order
            .chunks(LANES)
            .map(|slice| {
                (0..w.cols.div_ceil(WINDOW))
                    .map(|window| {
                        let inside = |c: &&u32| **c as usize / WINDOW == window;
                        slice
                            .iter()
                            .map(|&r| {
                                w.col_idx[w.row_ptr[r]..w.row_ptr[r + 1]]
                                    .iter()
                                    .filter(inside)
                                    .count()
                            })
                            .max()
                            .unwrap_or(0)
                    })
                    .sum::<usize>()
            })
            .sum()
    }

    #[test]
    fn grouping_permutes_the_rows_and_saves_padding() {
        for (n, density, least_saving) in [
            (400, 0.05, 0.10),
            (400, 0.1, 0.05),
            (100, 0.1, 0.0),
            (37, 0.3, 0.0),
            (1000, 0.02, 0.0),
        ] {
            let w = random_sparse(
                n,
                n,
                density,
                &WeightDistribution::paper_recurrent(),
                &mut crate::seeded_rng(n as u64),
                &mut crate::seeded_rng(3),
            );
            let by_length = rows_by_decreasing_length(&w);
            let grouped = grouped_rows(&w, by_length.clone());
            let mut sorted = grouped.clone();
            sorted.sort_unstable();
            assert_eq!(
                sorted,
                (0..n).collect::<Vec<_>>(),
                "a permutation of the rows"
            );
            let (before, after) = (padded_steps(&w, &by_length), padded_steps(&w, &grouped));
            assert!(
                after as f64 <= (1.0 - least_saving) * before as f64,
                "n = {n}, density {density}: {after} k-steps against {before}"
            );
        }
    }

    #[test]
    fn large_matrices_keep_the_length_order() {
        let w = random_sparse(
            5000,
            5000,
            0.001,
            &WeightDistribution::paper_recurrent(),
            &mut crate::seeded_rng(1),
            &mut crate::seeded_rng(2),
        );
        let by_length = rows_by_decreasing_length(&w);
        assert_eq!(grouped_rows(&w, by_length.clone()), by_length);
    }
}
