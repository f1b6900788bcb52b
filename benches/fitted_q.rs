//! FittedQ hot paths: one decision of the paper agent (n = 400, 3 actions) against one
//! reservoir step, and one sliding-window refit of the paper's window.

use std::convert::Infallible;
use std::hint::black_box;
use std::ops::ControlFlow;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use rand::Rng;
use resq::fitted_q::RefitReport;
use resq::{
    Environment, EpsilonSchedule, FittedQ, FittedQConfig, Observer, Status, Step, WindowEviction,
};

/// An environment that costs nothing: the paper's 9 observations, constant, never ending
/// before 60 decisions. Isolates the agent's own cost per decision.
struct NullEnv {
    t: usize,
}

impl Environment for NullEnv {
    type Error = Infallible;
    fn observation_dim(&self) -> usize {
        9
    }
    fn num_actions(&self) -> usize {
        3
    }
    fn reset(&mut self, _rng: &mut dyn Rng, obs: &mut [f64]) -> Result<(), Infallible> {
        self.t = 0;
        obs.fill(0.5);
        Ok(())
    }
    fn step(
        &mut self,
        action: usize,
        _rng: &mut dyn Rng,
        obs: &mut [f64],
    ) -> Result<Step, Infallible> {
        self.t += 1;
        obs.fill(0.25 + 0.25 * action as f64);
        let status = if self.t >= 60 {
            Status::Truncated
        } else {
            Status::Running
        };
        Ok(Step {
            reward: -1.0,
            status,
        })
    }
}

fn paper_agent(
    epsilon: f64,
    retrain_every: u64,
    eviction: WindowEviction,
    refit_threads: usize,
) -> (FittedQ, NullEnv) {
    let env = NullEnv { t: 0 };
    let config = FittedQConfig {
        epsilon: EpsilonSchedule::constant(epsilon).unwrap(),
        retrain_every,
        eviction,
        refit_threads,
        ..FittedQConfig::paper()
    };
    (FittedQ::new(config, &env).unwrap(), env)
}

fn decision(c: &mut Criterion) {
    let mut group = c.benchmark_group("decision");
    // A fitted readout so that greedy scoring is real work; no automatic refits after.
    // Decisions are timed in blocks of at most 1 500 (the paper's retrain interval) with
    // an untimed refit in between, so the sample window stays bounded as in a real run
    // (otherwise its storage would grow without end and the bench would time page faults).
    let (mut agent, mut env) = paper_agent(0.0, u64::MAX, WindowEviction::Batch, 1);
    agent.run(&mut env, 3_000, &mut ()).unwrap();
    let _ = agent.refit(&mut ()).unwrap();
    group.bench_function("greedy_3_actions/n400", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            let mut left = iters;
            while left > 0 {
                let block = left.min(1_500);
                let started = Instant::now();
                for _ in 0..block {
                    let _ = black_box(agent.step(&mut env, &mut ()).unwrap());
                }
                total += started.elapsed();
                left -= block;
                let _ = agent.refit(&mut ()).unwrap();
            }
            total
        })
    });
    let reservoir = agent.reservoir().clone();
    let mut state = reservoir.zero_state();
    let input = [0.5, 0.1, 0.9, 0.3, 0.7, 0.2, 0.4, 0.6, 0.0, 1.0];
    group.bench_function("reservoir_step/n400", |b| {
        b.iter(|| reservoir.step(&mut state, black_box(&input)).unwrap())
    });
    group.finish();
}

/// Sums the time of the refits the agent runs on its schedule (each refit measures itself,
/// from the window update to the solved readout).
#[derive(Default)]
struct RefitTimer {
    total: Duration,
    refits: u64,
}

impl Observer for RefitTimer {
    fn refit_done(&mut self, report: &RefitReport) -> ControlFlow<()> {
        self.total += report.elapsed;
        self.refits += 1;
        ControlFlow::Continue(())
    }
}

fn refit(c: &mut Criterion) {
    let mut group = c.benchmark_group("refit");
    group.sample_size(20);
    for (name, eviction, threads) in [
        ("batch_eviction", WindowEviction::Batch, 1),
        ("sample_eviction", WindowEviction::Sample, 1),
        ("sample_low_memory", WindowEviction::SampleLowMemory, 1),
        ("sample_eviction/2_threads", WindowEviction::Sample, 2),
    ] {
        // Fill the paper's 50 000-decision window (ε = 0: every decision a sample), with
        // the paper's refit every 1 500 decisions.
        let (mut agent, mut env) = paper_agent(0.0, 1_500, eviction, threads);
        agent.run(&mut env, 51_000, &mut ()).unwrap();
        group.bench_function(
            format!("paper_window/add1500_remove1500_solve/{name}/n400"),
            |b| {
                b.iter_custom(|iters| {
                    let mut timer = RefitTimer::default();
                    for _ in 0..iters {
                        // 1 500 decisions end with exactly one scheduled refit.
                        agent.run(&mut env, 1_500, &mut timer).unwrap();
                    }
                    assert_eq!(timer.refits, iters);
                    timer.total
                })
            },
        );
    }
    group.finish();
}

criterion_group!(benches, decision, refit);
criterion_main!(benches);
