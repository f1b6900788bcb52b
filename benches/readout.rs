//! Readout benchmarks at the paper's size: n = 400 features (+ intercept), 1 output.
//!
//! Run: `cargo bench --bench readout -- --warm-up-time 1 --measurement-time 3`

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use rand::RngExt;
use resq::{NormalEquations, Ridge, Solver};
use std::hint::black_box;

const N: usize = 400;
const WINDOW: usize = 50_000;
const SLIDE: usize = 1_500;

fn random_rows(rows: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let mut rng = resq::seeded_rng(seed);
    let xs: Vec<f64> = (0..rows * N).map(|_| rng.random_range(-1.0..1.0)).collect();
    let ys: Vec<f64> = (0..rows).map(|_| rng.random_range(-40.0..0.0)).collect();
    (xs, ys)
}

fn accumulate(c: &mut Criterion) {
    let (xs, ys) = random_rows(WINDOW, 1);
    let xs32: Vec<f32> = xs.iter().map(|&v| v as f32).collect();
    let mut group = c.benchmark_group("readout/accumulate");
    group.sample_size(10);
    let id = format!("{WINDOW}x{N}/f64");
    group.bench_function(BenchmarkId::from_parameter(id), |b| {
        b.iter(|| {
            let mut eq = NormalEquations::new(N, 1).unwrap();
            eq.add_batch(black_box(&xs), &ys).unwrap();
            eq
        })
    });
    let id = format!("{WINDOW}x{N}/f32");
    group.bench_function(BenchmarkId::from_parameter(id), |b| {
        b.iter(|| {
            let mut eq = NormalEquations::new(N, 1).unwrap();
            eq.add_batch(black_box(&xs32), &ys).unwrap();
            eq
        })
    });
    let id = format!("{WINDOW}x{N}/f64/2_threads");
    group.bench_function(BenchmarkId::from_parameter(id), |b| {
        b.iter(|| {
            let mut eq = NormalEquations::new(N, 1).unwrap().with_threads(2).unwrap();
            eq.add_batch(black_box(&xs), &ys).unwrap();
            eq
        })
    });
    group.finish();
}

/// Batches in the ring pool the sliding benchmarks cycle through.
const POOL: usize = 40;
/// Batches in the window: 33 × 1 500 = 49 500 ≈ the paper's 50 000.
const WINDOW_BATCHES: usize = 33;

/// A pool of f32 batches used as a ring: the window holds `WINDOW_BATCHES` consecutive
/// batches; each refit adds the next one, removes the oldest and solves.
struct Ring {
    xs: Vec<f32>,
    ys: Vec<f64>,
}

impl Ring {
    fn new() -> Self {
        let (xs, ys) = random_rows(POOL * SLIDE, 2);
        Ring {
            xs: xs.iter().map(|&v| v as f32).collect(),
            ys,
        }
    }

    fn batch(&self, i: usize) -> (&[f32], &[f64]) {
        let i = i % POOL;
        (
            &self.xs[i * SLIDE * N..(i + 1) * SLIDE * N],
            &self.ys[i * SLIDE..(i + 1) * SLIDE],
        )
    }
}

fn sliding_window(c: &mut Criterion) {
    let ring = Ring::new();
    let ridge = Ridge::default();
    let mut group = c.benchmark_group("readout/sliding_refit");
    group.sample_size(20);
    for threads in [1, 2] {
        let mut eq = NormalEquations::new(N, 1)
            .unwrap()
            .with_threads(threads)
            .unwrap();
        for i in 0..WINDOW_BATCHES {
            let (x, y) = ring.batch(i);
            eq.add_batch(x, y).unwrap();
        }
        let mut oldest = 0;
        let suffix = if threads == 1 { "" } else { "/2_threads" };
        let id = format!(
            "window={}/slide={SLIDE}/n={N}/f32{suffix}",
            WINDOW_BATCHES * SLIDE
        );
        group.bench_function(BenchmarkId::from_parameter(id), |b| {
            b.iter(|| {
                let (x, y) = ring.batch(oldest + WINDOW_BATCHES);
                eq.add_batch(x, y).unwrap();
                let (x, y) = ring.batch(oldest);
                eq.remove_batch(x, y).unwrap();
                oldest += 1;
                eq.solve(&ridge).unwrap()
            })
        });
    }
    group.finish();
}

/// The same slide, keeping each batch's sums ([`resq::readout::BatchSums`]) so the oldest batch
/// is removed in O(n²) instead of recomputed.
fn sliding_window_cached(c: &mut Criterion) {
    let ring = Ring::new();
    let ridge = Ridge::default();
    let mut eq = NormalEquations::new(N, 1).unwrap();
    let mut window: std::collections::VecDeque<_> = (0..WINDOW_BATCHES)
        .map(|i| {
            let (x, y) = ring.batch(i);
            let sums = eq.batch_sums(x, y).unwrap();
            eq.add_sums(&sums).unwrap();
            sums
        })
        .collect();
    let mut next = WINDOW_BATCHES;
    let mut group = c.benchmark_group("readout/sliding_refit_cached");
    group.sample_size(20);
    let id = format!("window={}/slide={SLIDE}/n={N}/f32", WINDOW_BATCHES * SLIDE);
    group.bench_function(BenchmarkId::from_parameter(id), |b| {
        b.iter(|| {
            let (x, y) = ring.batch(next);
            next += 1;
            let sums = eq.batch_sums(x, y).unwrap();
            eq.add_sums(&sums).unwrap();
            window.push_back(sums);
            eq.remove_sums(&window.pop_front().unwrap()).unwrap();
            eq.solve(&ridge).unwrap()
        })
    });
    group.finish();
}

fn solve(c: &mut Criterion) {
    let (xs, ys) = random_rows(4 * N, 3);
    let mut eq = NormalEquations::new(N, 1).unwrap();
    eq.add_batch(&xs, &ys).unwrap();
    let mut group = c.benchmark_group("readout/solve");
    group.sample_size(30);
    let cases = [
        ("cholesky", Solver::Cholesky),
        (
            "pseudo_inverse",
            Solver::PseudoInverse {
                rcond: Solver::DEFAULT_RCOND,
            },
        ),
    ];
    for (name, solver) in cases {
        let ridge = Ridge {
            solver,
            ..Ridge::default()
        };
        let id = format!("{}x{}/{name}", N + 1, N + 1);
        group.bench_function(BenchmarkId::from_parameter(id), |b| {
            b.iter(|| eq.solve(black_box(&ridge)).unwrap())
        });
    }
    group.finish();
}

fn predict(c: &mut Criterion) {
    let (xs, ys) = random_rows(2 * N, 4);
    let mut eq = NormalEquations::new(N, 1).unwrap();
    eq.add_batch(&xs, &ys).unwrap();
    let readout = eq.solve(&Ridge::default()).unwrap();
    let x = &xs[..N];
    let mut group = c.benchmark_group("readout/score");
    group.bench_function(BenchmarkId::from_parameter(format!("n={N}")), |b| {
        b.iter(|| readout.score(0, black_box(x)))
    });
    group.finish();
}

/// The sliding-window refit, as a one-off: the incremental update vs rebuilding XᵀX
/// from the whole window, to show what removal buys.
fn rebuild_refit(c: &mut Criterion) {
    let (xs, ys) = random_rows(WINDOW, 5);
    let xs32: Vec<f32> = xs.iter().map(|&v| v as f32).collect();
    let ridge = Ridge::default();
    let mut group = c.benchmark_group("readout/rebuild_refit");
    group.sample_size(10);
    let id = format!("window={WINDOW}/n={N}/f32");
    group.bench_function(BenchmarkId::from_parameter(id), |b| {
        b.iter(|| {
            let mut eq = NormalEquations::new(N, 1).unwrap();
            eq.add_batch(black_box(&xs32), &ys).unwrap();
            eq.solve(&ridge).unwrap()
        })
    });
    group.finish();
}

criterion_group!(
    benches,
    accumulate,
    sliding_window,
    sliding_window_cached,
    solve,
    predict,
    rebuild_refit
);
criterion_main!(benches);
