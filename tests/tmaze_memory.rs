//! The memory test: a discrete cued T-maze that a reservoir critic solves and
//! a memoryless one (W = 0) cannot. With W = 0 the history term (1 − α)x is the same for
//! every candidate action, so the greedy choice depends only on the current observation,
//! which is identical at the junction for both cues.

mod common;

use common::CuedTMaze;
use resq::fitted_q::Critic;
use resq::readout::RlsConfig;
use resq::{EpsilonSchedule, FittedQ, FittedQConfig, ReservoirConfig};

const LENGTH: usize = 6;

fn config(spectral_radius: f64, seed: u64) -> FittedQConfig {
    FittedQConfig {
        reservoir: ReservoirConfig {
            units: 200,
            inputs: 4,
            spectral_radius,
            input_weights: resq::WeightDistribution::Discrete {
                values: vec![-0.5, 0.0, 0.5],
                probabilities: vec![0.25, 0.5, 0.25],
            },
            ..ReservoirConfig::paper()
        },
        epsilon: EpsilonSchedule::new(
            vec![0.5, 0.3, 0.1, 0.02],
            vec![4_000, 8_000, 12_000, 16_000],
        )
        .unwrap(),
        horizon: 2 * LENGTH,
        retrain_every: 500,
        window: 6_000,
        seed,
        // The junction is a single binary choice: with greedy-only samples (the paper's
        // rule) a turn the greedy policy never takes is never sampled, and about one seed
        // in five locks into the same turn for both cues. Learning from exploratory
        // decisions too gives every (cue, turn) pair samples. 200 units: with 100, one seed
        // in eight still failed one cue (12 of 12 seeds pass at 200).
        learn_from_exploration: true,
        ..FittedQConfig::paper()
    }
}

/// Greedy success rate for each cue (+1, −1) after training.
fn train_and_evaluate(spectral_radius: f64, seed: u64) -> (f64, f64) {
    let mut env = CuedTMaze::new(LENGTH);
    let mut agent = FittedQ::new(config(spectral_radius, seed), &env).unwrap();
    agent.run(&mut env, 16_000, &mut ()).unwrap();
    let mut rate = |cue| {
        env.forced_cue = Some(cue);
        let eval = agent
            .policy()
            .evaluate(&mut env, 50, &mut resq::seeded_rng(1000 + seed))
            .unwrap();
        eval.success_rate()
    };
    (rate(1), rate(-1))
}

#[test]
fn reservoir_critic_remembers_the_cue_and_memoryless_does_not() {
    let seeds = 0..4;
    let esn: Vec<_> = seeds.clone().map(|s| train_and_evaluate(0.9, s)).collect();
    let memoryless: Vec<_> = seeds.map(|s| train_and_evaluate(0.0, s)).collect();
    let mean =
        |v: &[(f64, f64)], f: fn(&(f64, f64)) -> f64| v.iter().map(f).sum::<f64>() / v.len() as f64;
    let (esn_left, esn_right) = (mean(&esn, |r| r.0), mean(&esn, |r| r.1));
    let memoryless_both = (mean(&memoryless, |r| r.0) + mean(&memoryless, |r| r.1)) / 2.0;
    eprintln!("esn per seed {esn:?}; memoryless per seed {memoryless:?}");
    assert!(
        esn_left >= 0.9 && esn_right >= 0.9,
        "ESN greedy success left {esn_left}, right {esn_right}"
    );
    assert!(
        memoryless_both <= 0.6,
        "memoryless greedy success {memoryless_both}"
    );
}

/// The same task with a recursive-least-squares critic: every labelled sample is absorbed
/// once at the next refit, and forgetting (memory ≈ 1 / (1 − λ) = 5 000 samples, about
/// the batch critic's 6 000-decision window) replaces the window.
#[test]
fn rls_critic_remembers_the_cue() {
    let rls = |seed| {
        let mut env = CuedTMaze::new(LENGTH);
        let config = FittedQConfig {
            critic: Critic::Rls(RlsConfig {
                forgetting: 1.0 - 1.0 / 5_000.0,
                delta: 1e4,
                fit_intercept: true,
            }),
            ..config(0.9, seed)
        };
        let mut agent = FittedQ::new(config, &env).unwrap();
        agent.run(&mut env, 16_000, &mut ()).unwrap();
        let mut rate = |cue| {
            env.forced_cue = Some(cue);
            let eval = agent
                .policy()
                .evaluate(&mut env, 50, &mut resq::seeded_rng(1000 + seed))
                .unwrap();
            eval.success_rate()
        };
        (rate(1), rate(-1))
    };
    let per_seed: Vec<_> = (0..4).map(rls).collect();
    let mean = per_seed.iter().map(|r| r.0 + r.1).sum::<f64>() / (2.0 * per_seed.len() as f64);
    eprintln!("rls per seed {per_seed:?}, mean {mean}");
    assert!(
        per_seed.iter().all(|&(l, r)| l >= 0.9 && r >= 0.9),
        "RLS critic greedy success per seed {per_seed:?}"
    );
}
