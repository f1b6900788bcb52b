//! Time-series pipeline benchmarks: harvest + fit of 10 000 steps at 400 and 1 000 units,
//! and closed-loop generation per step at 400 units next to one reservoir step of the
//! same network (same W, W_in, b, one input).
//!
//! `esn_fit_overlap` measures what bounds a fit on the machine at hand: 256 reservoir
//! steps of the 400-unit network, the Gram product of 256 rows of 401 features (the
//! lower triangle, with faer's triangular product on one thread, as `Esn::fit` sums it),
//! and the two at once on two threads, as `Esn::fit` runs them. On two free
//! cores the pair would take about as long as the slower one; on cores that share their
//! execution units it takes up to their sum. `two_harvests_on_two_threads` tells the two
//! cases apart: two copies of the same harvest at once take as long as one on free
//! cores, and up to twice as long on vCPUs that take turns on one core.
//!
//! `cargo bench --bench esn -- --warm-up-time 1 --measurement-time 3`

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::{Accum, MatMut, MatRef, Par};
use resq::datasets::{MackeyGlass, mackey_glass};
use resq::{Esn, EsnConfig, ReservoirConfig, Ridge, Sequence, WeightDistribution, seeded_rng};
use std::hint::black_box;

const FIT_STEPS: usize = 10_000;

/// The Mackey–Glass example's network at `units` units, except leak rate 1 (the example:
/// 0.5) and λ = 10⁻⁹ (the example: 10⁻¹⁰).
fn config(units: usize) -> EsnConfig {
    EsnConfig {
        reservoir: ReservoirConfig {
            units,
            inputs: 1,
            leak_rate: 1.0,
            spectral_radius: 1.0,
            density: 0.05,
            input_weights: WeightDistribution::Uniform {
                low: -1.0,
                high: 1.0,
            },
            bias: WeightDistribution::Uniform {
                low: -0.2,
                high: 0.2,
            },
            ..ReservoirConfig::paper()
        },
        ridge: Ridge {
            lambda: 1e-9,
            ..Ridge::default()
        },
        ..EsnConfig::default()
    }
}

fn series(len: usize) -> Vec<f64> {
    let params = MackeyGlass {
        transient: 500,
        ..MackeyGlass::default()
    };
    let s = mackey_glass(&params, len, &mut seeded_rng(0)).unwrap();
    s.iter().map(|v| v - 0.9).collect()
}

fn fit(c: &mut Criterion) {
    let mut group = c.benchmark_group("esn_fit_10000_steps");
    group.sample_size(10);
    let s = series(FIT_STEPS + 1);
    for units in [400, 1000] {
        let mut esn = config(units).build(&mut seeded_rng(1)).unwrap();
        let sequence = [Sequence::new(&s[..FIT_STEPS], &s[1..])];
        group.bench_function(BenchmarkId::from_parameter(units), |b| {
            b.iter(|| esn.fit(black_box(&sequence)).unwrap())
        });
    }
    group.finish();
}

/// A trained 400-unit forecaster and its state after a teacher-forced warm-up.
fn trained() -> (Esn, resq::EsnState) {
    let s = series(3_001);
    let mut esn = config(400).build(&mut seeded_rng(1)).unwrap();
    esn.fit(&[Sequence::new(&s[..3_000], &s[1..])]).unwrap();
    let state = esn.warm_up(&s[..3_000], Some(&s[1..])).unwrap();
    (esn, state)
}

fn generation(c: &mut Criterion) {
    const STEPS: usize = 1_000;
    let mut group = c.benchmark_group("esn_per_step_400");
    group.throughput(Throughput::Elements(STEPS as u64));
    let (esn, mut state) = trained();
    group.bench_function("generate", |b| {
        b.iter(|| esn.generate(&mut state, black_box(STEPS)).unwrap())
    });
    let reservoir = esn.reservoir();
    let mut x = reservoir.zero_state();
    let mut u = 0.1;
    group.bench_function("reservoir_step", |b| {
        b.iter(|| {
            for _ in 0..STEPS {
                reservoir.step_unchecked(&mut x, black_box(&[u]));
                u = x.as_slice()[0];
            }
        })
    });
    group.finish();
}

fn overlap(c: &mut Criterion) {
    const ROWS: usize = 256;
    let mut group = c.benchmark_group("esn_fit_overlap");
    let esn = config(400).build(&mut seeded_rng(1)).unwrap();
    let reservoir = esn.reservoir();
    let features = esn.config().features();
    let s = series(ROWS);
    let harvest = |x: &mut resq::State| {
        for u in &s {
            reservoir.step_unchecked(x, black_box(&[*u]));
        }
    };
    let rows: Vec<f64> = (0..ROWS * features)
        .map(|i| ((i * 7919) % 1000) as f64 / 1000.0 - 0.5)
        .collect();
    let mut gram = vec![0.0; features * features];
    // Rows of features, one per step: a features × ROWS column-major matrix.
    let gram_product = |gram: &mut [f64]| {
        let x = MatRef::from_column_major_slice(&rows, features, ROWS);
        triangular::matmul(
            MatMut::from_column_major_slice_mut(gram, features, features),
            BlockStructure::TriangularLower,
            Accum::Add,
            x,
            BlockStructure::Rectangular,
            x.transpose(),
            BlockStructure::Rectangular,
            1.0,
            Par::Seq,
        )
    };
    let mut x = reservoir.zero_state();
    group.bench_function("harvest_256_steps", |b| b.iter(|| harvest(&mut x)));
    group.bench_function("gram_256_rows", |b| {
        b.iter(|| gram_product(black_box(&mut gram)))
    });
    group.bench_function("both_on_two_threads", |b| {
        // rayon's pool threads are already running: no thread start is timed.
        b.iter(|| rayon::join(|| harvest(&mut x), || gram_product(black_box(&mut gram))))
    });
    // The host's diagnosis: as long as `harvest_256_steps` on free cores, up to twice it
    // on vCPUs that take turns on one core (then no split of a fit can gain).
    let mut x2 = reservoir.zero_state();
    group.bench_function("two_harvests_on_two_threads", |b| {
        b.iter(|| rayon::join(|| harvest(&mut x), || harvest(&mut x2)))
    });
    group.finish();
}

criterion_group!(benches, fit, generation, overlap);
criterion_main!(benches);
