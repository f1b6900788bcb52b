//! Reservoir benchmarks: one step at several sizes and densities, the f64 product against
//! the default f32 one, three candidates vs three steps, and builds including the spectral
//! radius.
//!
//! `cargo bench --bench reservoir -- --warm-up-time 1 --measurement-time 3`
//!
//! The eigen-solver behind the builds: resq's own restarted Arnoldi (Krylov–Schur, real
//! arithmetic) was timed against faer 0.24's `matrix_free::eigen::partial_eigen` on the W
//! of the three build benches, with the same operator (`Csr::mul_vec`), the same search
//! space (the basis and kept vectors `SpectralMethod::Auto` uses) and the same relative
//! residual tolerance (faer's absolute one set to tolerance · ρ), two eigenvalues asked of
//! faer (the leading complex pair); medians of 5 runs on a loaded 2-core machine:
//!
//! | W | Krylov–Schur | faer `partial_eigen` | ratio |
//! |---|---|---|---|
//! | n = 400, 10 %, tol 1e-12 | 35.3 ms | 189 ms | 5.4× |
//! | n = 2 000, 10 %, tol 1e-8 | 237 ms | 1 451 ms | 6.1× |
//! | n = 10 000, 1 %, tol 1e-8 | 5.13 s | 19.1 s | 3.7× |
//!
//! Both found the same ρ (to 3e-13, 4e-10 and 1e-11 relative). faer's solver works
//! through dense complex Schur forms of its whole search space and locks several
//! eigenvalues; resq's tracks only the dominant Ritz pair. So resq keeps its own, and ρ
//! values are unchanged. (The timing test is in the history: commit 1c6d5d6,
//! `spectral::tests::krylov_schur_against_faer`.)

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use resq::reservoir::ProductPrecision;
use resq::{Candidates, ReservoirConfig, seeded_rng};
use std::hint::black_box;

fn config(units: usize, density: f64) -> ReservoirConfig {
    ReservoirConfig {
        units,
        density,
        ..ReservoirConfig::paper()
    }
}

fn input(step: usize) -> [f64; 10] {
    let mut u = [0.0; 10];
    for (i, v) in u.iter_mut().enumerate() {
        *v = ((step * 7 + i * 3) % 11) as f64 / 11.0;
    }
    u[8] = [-1.0, 0.0, 1.0][step % 3];
    u
}

fn step(c: &mut Criterion) {
    let mut group = c.benchmark_group("step");
    for density in [0.1, 0.01] {
        for units in [100, 400, 1000, 2000] {
            let r = config(units, density).build(&mut seeded_rng(0)).unwrap();
            let mut x = r.zero_state();
            let mut t = 0;
            let id = BenchmarkId::new(format!("density_{}pct", density * 100.0), units);
            group.bench_function(id, |b| {
                b.iter(|| {
                    t += 1;
                    r.step_unchecked(&mut x, black_box(&input(t)));
                })
            });
        }
    }
    group.finish();
}

/// The step with the f64 product against the default f32 one, on the paper's weights.
fn precision(c: &mut Criterion) {
    let mut group = c.benchmark_group("precision");
    for (units, density) in [(400, 0.1), (2000, 0.01), (2000, 0.1)] {
        for precision in [ProductPrecision::F32, ProductPrecision::F64] {
            let r = ReservoirConfig {
                precision,
                ..config(units, density)
            }
            .build(&mut seeded_rng(0))
            .unwrap();
            let mut x = r.zero_state();
            let mut t = 0;
            let name = format!("{precision:?}_density_{}pct", density * 100.0);
            group.bench_function(BenchmarkId::new(name, units), |b| {
                b.iter(|| {
                    t += 1;
                    r.step_unchecked(&mut x, black_box(&input(t)));
                })
            });
        }
    }
    group.finish();
}

fn candidates(c: &mut Criterion) {
    let mut group = c.benchmark_group("candidates");
    let r = config(400, 0.1).build(&mut seeded_rng(0)).unwrap();
    let mut x = r.zero_state();
    for t in 0..50 {
        r.step(&mut x, &input(t)).unwrap();
    }
    let base = input(1);
    let mut out = Candidates::new();
    group.bench_function("3_actions_n400", |b| {
        b.iter(|| r.candidates_unchecked(&x, black_box(&base), &[8], &[-1.0, 0.0, 1.0], &mut out))
    });
    // Units the action input does not reach first (as FittedQ arranges): the candidates
    // share them.
    let grouped = r.with_unreached_units_first(&[8]).unwrap();
    let mut gx = grouped.zero_state();
    for t in 0..50 {
        grouped.step(&mut gx, &input(t)).unwrap();
    }
    group.bench_function("3_actions_n400_unreached_first", |b| {
        b.iter(|| {
            grouped.candidates_unchecked(&gx, black_box(&base), &[8], &[-1.0, 0.0, 1.0], &mut out)
        })
    });
    let mut copies = [x.clone(), x.clone(), x.clone()];
    group.bench_function("3_steps_n400", |b| {
        b.iter(|| {
            for (a, s) in [-1.0, 0.0, 1.0].into_iter().zip(copies.iter_mut()) {
                s.as_mut_slice().copy_from_slice(x.as_slice());
                let mut u = base;
                u[8] = a;
                r.step_unchecked(s, black_box(&u));
            }
        })
    });
    group.finish();
}

fn build(c: &mut Criterion) {
    let mut group = c.benchmark_group("build");
    group.sample_size(10);
    for (units, density) in [(400, 0.1), (2000, 0.1), (10_000, 0.01)] {
        let id = BenchmarkId::new(format!("density_{}pct", density * 100.0), units);
        let cfg = config(units, density);
        group.bench_function(id, |b| {
            b.iter(|| cfg.build(&mut seeded_rng(black_box(1))).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, step, precision, candidates, build);
criterion_main!(benches);
