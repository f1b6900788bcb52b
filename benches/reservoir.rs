//! Reservoir benchmarks: one step at several sizes and densities, three candidates vs
//! three steps, and builds including the spectral radius.
//!
//! `cargo bench --bench reservoir -- --warm-up-time 1 --measurement-time 3`

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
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

criterion_group!(benches, step, candidates, build);
criterion_main!(benches);
