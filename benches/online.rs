//! Online readouts at the paper's size: one update at n = 400 features (+ intercept),
//! 1 output, against the cost of one symmetric rank-1 update of a 401 × 401 matrix by
//! faer (the floor for any O(n²) RLS update) and a whole-matrix rank-1 update.
//! ReservoirPy's RLS update is measured by `scripts/rls_reservoirpy.py` in the same
//! session. Also one reservoir step per [`Topology`](resq::Topology) at n = 400.
//!
//! Run: `cargo bench --bench online -- --warm-up-time 1 --measurement-time 3`

use criterion::{Criterion, criterion_group, criterion_main};
use faer::linalg::matmul::{matmul, triangular};
use faer::{Accum, Mat, Par};
use rand::RngExt;
use resq::readout::{Lms, LmsConfig, Rls, RlsConfig, Trainer};
use std::hint::black_box;

const N: usize = 400;
/// Distinct input rows cycled through (so the inputs do not repeat within a cache line of
/// iterations, and P stays well conditioned).
const ROWS: usize = 1_024;

fn rows(seed: u64) -> (Vec<f64>, Vec<f64>) {
    let mut rng = resq::seeded_rng(seed);
    let xs = (0..ROWS * N).map(|_| rng.random_range(-1.0..1.0)).collect();
    let ys = (0..ROWS).map(|_| rng.random_range(-1.0..1.0)).collect();
    (xs, ys)
}

fn updates(c: &mut Criterion) {
    let (xs, ys) = rows(1);
    let mut group = c.benchmark_group("online");

    let config = RlsConfig {
        forgetting: 0.999,
        ..RlsConfig::default()
    };
    let mut rls = Rls::new(N, 1, config).unwrap();
    let mut t = 0;
    group.bench_function("rls_update/n400_1out", |b| {
        b.iter(|| {
            let i = t % ROWS;
            t += 1;
            rls.train(black_box(&xs[i * N..(i + 1) * N]), &ys[i..=i])
                .unwrap();
        })
    });

    let mut lms = Lms::new(N, 1, LmsConfig::default()).unwrap();
    let mut t = 0;
    group.bench_function("nlms_update/n400_1out", |b| {
        b.iter(|| {
            let i = t % ROWS;
            t += 1;
            lms.train(black_box(&xs[i * N..(i + 1) * N]), &ys[i..=i])
                .unwrap();
        })
    });

    let m = N + 1;
    let mut p = Mat::<f64>::identity(m, m);
    let u = Mat::<f64>::from_fn(m, 1, |i, _| xs[i % N] * 1e-3);
    group.bench_function("faer_symmetric_rank1/401", |b| {
        b.iter(|| {
            triangular::matmul(
                p.as_mut(),
                triangular::BlockStructure::TriangularLower,
                Accum::Add,
                black_box(u.as_ref()),
                triangular::BlockStructure::Rectangular,
                u.transpose(),
                triangular::BlockStructure::Rectangular,
                -1e-6,
                Par::Seq,
            );
        })
    });
    group.bench_function("faer_full_rank1/401", |b| {
        b.iter(|| {
            matmul(
                p.as_mut(),
                Accum::Add,
                black_box(u.as_ref()),
                u.transpose(),
                -1e-6,
                Par::Seq,
            );
        })
    });
    group.finish();
}

/// One reservoir step at n = 400 per topology: the cycle and the delay line (one
/// non-zero per row) against the paper's random 10 % W on the same kernels; tanh, and
/// the linear units memory-capacity studies use on the cycle and the random W.
fn topology_steps(c: &mut Criterion) {
    use resq::{Activation, ReservoirConfig, Topology};
    let mut group = c.benchmark_group("topology_step");
    let cycle = Topology::SimpleCycle { weight: 0.9 };
    let topologies = [
        ("random_10pct", Topology::RandomSparse, Activation::Tanh),
        ("simple_cycle", cycle.clone(), Activation::Tanh),
        (
            "delay_line",
            Topology::DelayLine { weight: 0.9 },
            Activation::Tanh,
        ),
        (
            "cycle_jumps_l10",
            Topology::CycleWithJumps {
                cycle_weight: 0.9,
                jump_weight: 0.1,
                jump: 10,
            },
            Activation::Tanh,
        ),
        ("orthogonal", Topology::Orthogonal, Activation::Tanh),
        (
            "random_10pct_linear",
            Topology::RandomSparse,
            Activation::Identity,
        ),
        ("simple_cycle_linear", cycle, Activation::Identity),
    ];
    for (name, topology, activation) in topologies {
        let reservoir = ReservoirConfig {
            units: N,
            inputs: 1,
            topology,
            activation,
            ..ReservoirConfig::paper()
        }
        .build(&mut resq::seeded_rng(0))
        .unwrap();
        let mut state = reservoir.zero_state();
        let id = format!("n400/{name}/{:?}", reservoir.layout());
        group.bench_function(id, |b| {
            b.iter(|| reservoir.step(&mut state, black_box(&[0.5])).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, updates, topology_steps);
criterion_main!(benches);
