//! FittedQ behaviour: determinism, observers, errors, which decisions become samples and
//! when they leave the window.

mod common;

use std::ops::ControlFlow;

use common::{CuedTMaze, FixedLength};
use resq::fitted_q::{DecisionKind, DecisionReport, EpisodeReport, RefitReport, StopReason};
use resq::{
    EpsilonSchedule, Error, FittedQ, FittedQConfig, Observer, ReservoirConfig, WindowEviction,
};

fn small_config(inputs: usize) -> FittedQConfig {
    FittedQConfig {
        reservoir: ReservoirConfig {
            units: 40,
            inputs,
            ..ReservoirConfig::paper()
        },
        epsilon: EpsilonSchedule::constant(0.3).unwrap(),
        horizon: 8,
        retrain_every: 100,
        window: 1_000,
        seed: 11,
        ..FittedQConfig::paper()
    }
}

#[test]
fn same_seed_same_run_bit_for_bit() {
    let run = || {
        let mut env = CuedTMaze::new(4);
        let mut agent = FittedQ::new(small_config(4), &env).unwrap();
        let mut summary = agent.run(&mut env, 3_000, &mut ()).unwrap();
        summary.timings = Default::default();
        (summary, agent.readout().clone())
    };
    let (a, ra) = run();
    let (b, rb) = run();
    assert_eq!(a, b);
    let bits = |r: &resq::Readout| {
        r.weights()
            .iter()
            .chain(r.intercept())
            .map(|w| w.to_bits())
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&ra), bits(&rb));
    assert!(
        ra.weights().iter().any(|&w| w != 0.0),
        "the readout was fitted"
    );

    let mut env = CuedTMaze::new(4);
    let mut other = FittedQ::new(
        FittedQConfig {
            seed: 12,
            ..small_config(4)
        },
        &env,
    )
    .unwrap();
    let mut c = other.run(&mut env, 3_000, &mut ()).unwrap();
    c.timings = Default::default();
    assert_ne!(a, c, "a different seed gives a different run");
}

#[derive(Default)]
struct Recorder {
    decisions: Vec<DecisionReport>,
    episodes: Vec<EpisodeReport>,
    refits: Vec<RefitReport>,
    stop_after_episodes: Option<usize>,
}

impl Observer for Recorder {
    fn decision(&mut self, r: &DecisionReport) -> ControlFlow<()> {
        self.decisions.push(*r);
        ControlFlow::Continue(())
    }
    fn episode_ended(&mut self, r: &EpisodeReport) -> ControlFlow<()> {
        self.episodes.push(*r);
        match self.stop_after_episodes {
            Some(n) if self.episodes.len() >= n => ControlFlow::Break(()),
            _ => ControlFlow::Continue(()),
        }
    }
    fn refit_done(&mut self, r: &RefitReport) -> ControlFlow<()> {
        self.refits.push(*r);
        ControlFlow::Continue(())
    }
}

#[test]
fn observer_break_stops_the_run_cleanly_and_it_can_go_on() {
    let mut env = CuedTMaze::new(4);
    let mut agent = FittedQ::new(small_config(4), &env).unwrap();
    let mut rec = Recorder {
        stop_after_episodes: Some(3),
        ..Default::default()
    };
    let s = agent.run(&mut env, 10_000, &mut rec).unwrap();
    assert_eq!(s.stop, StopReason::Observer);
    assert_eq!(s.episodes, 3);
    let lengths: usize = rec.episodes.iter().map(|e| e.length).sum();
    assert_eq!(s.decisions as usize, lengths);
    assert_eq!(agent.decisions(), s.decisions);
    // Episode reports are consistent with the decision reports.
    assert_eq!(
        rec.episodes[1].start_decision as usize,
        rec.episodes[0].length
    );
    let again = agent.run(&mut env, 50, &mut ()).unwrap();
    assert_eq!(again.stop, StopReason::Completed);
    assert_eq!(again.decisions, 50);
}

#[test]
fn environment_errors_propagate_and_abandon_only_the_episode() {
    let mut env = FixedLength::new(5);
    env.fail_at = Some(7);
    let mut agent = FittedQ::new(small_config(3), &env).unwrap();
    let err = agent.run(&mut env, 100, &mut ()).unwrap_err();
    match &err {
        Error::Environment(source) => assert_eq!(source.to_string(), "sensor fault at step 7"),
        other => panic!("expected an environment error, got {other:?}"),
    }
    assert_eq!(agent.decisions(), 7, "the failed decision is not counted");
    assert_eq!(
        agent
            .state()
            .as_slice()
            .iter()
            .filter(|&&x| x != 0.0)
            .count(),
        0,
        "state reset"
    );
    // The agent goes on with a fresh episode.
    let s = agent.run(&mut env, 10, &mut ()).unwrap();
    assert_eq!(s.decisions, 10);
    assert_eq!(s.episodes, 2);
}

#[test]
fn a_non_finite_observation_is_a_typed_error_and_abandons_only_the_episode() {
    let mut env = FixedLength::new(50);
    env.nan_at = Some(4);
    let mut agent = FittedQ::new(small_config(3), &env).unwrap();
    let err = agent.run(&mut env, 100, &mut ()).unwrap_err();
    assert!(
        matches!(
            err,
            Error::NotFinite {
                what: "observation",
                index: 0
            }
        ),
        "{err:?}"
    );
    assert_eq!(agent.decisions(), 4, "the NaN arrives after decision 4");
    assert!(
        agent.state().as_slice().iter().all(|&x| x == 0.0),
        "state reset"
    );
    let s = agent.run(&mut env, 60, &mut ()).unwrap();
    assert_eq!((s.decisions, s.episodes), (60, 1));
    assert!(agent.state().as_slice().iter().all(|x| x.is_finite()));
}

#[test]
fn a_failed_refit_keeps_the_decision_and_the_episode() {
    // Plain least squares with Cholesky only: 10 samples for 41 unknowns is singular.
    let cholesky_only = FittedQConfig {
        ridge: resq::Ridge {
            lambda: 0.0,
            fit_intercept: true,
            solver: resq::Solver::Cholesky,
            ..resq::Ridge::default()
        },
        epsilon: EpsilonSchedule::constant(0.0).unwrap(),
        retrain_every: 10,
        ..small_config(3)
    };
    let mut env = FixedLength::new(1_000);
    let mut agent = FittedQ::new(cholesky_only.clone(), &env).unwrap();
    agent.run(&mut env, 9, &mut ()).unwrap();
    // No episode has ended, so the window is empty and the refit at 10 is skipped.
    let (report, _) = agent.step(&mut env, &mut ()).unwrap();
    assert_eq!(report.decision, 9);

    let mut env = FixedLength::new(5);
    let mut agent = FittedQ::new(cholesky_only, &env).unwrap();
    agent.run(&mut env, 9, &mut ()).unwrap();
    let err = agent.step(&mut env, &mut ()).unwrap_err();
    assert!(matches!(err, Error::Singular { size: 41, .. }), "{err:?}");
    assert_eq!(agent.decisions(), 10, "the decision happened");
    assert_eq!(agent.window_samples(), 10);
    assert!(
        agent.readout().weights().iter().all(|&w| w == 0.0),
        "previous readout kept"
    );
    let (report, _) = agent.step(&mut env, &mut ()).unwrap();
    assert_eq!(report.decision, 10);
}

#[test]
fn forced_steps_never_become_samples() {
    let mut env = FixedLength::new(5);
    env.forced = true;
    let config = FittedQConfig {
        epsilon: EpsilonSchedule::constant(0.0).unwrap(),
        ..small_config(3)
    };
    let mut agent = FittedQ::new(config, &env).unwrap();
    let s = agent.run(&mut env, 500, &mut ()).unwrap();
    assert_eq!(s.forced, 500);
    assert_eq!(agent.window_samples(), 0);
    assert!(
        agent.readout().weights().iter().all(|&w| w == 0.0),
        "never refitted"
    );
}

#[test]
fn exploratory_decisions_are_samples_only_when_configured() {
    let always_explore = EpsilonSchedule::constant(1.0).unwrap();
    let mut env = FixedLength::new(5);
    let config = FittedQConfig {
        epsilon: always_explore.clone(),
        window: 20_000,
        ..small_config(3)
    };
    let mut agent = FittedQ::new(config.clone(), &env).unwrap();
    let s = agent.run(&mut env, 500, &mut ()).unwrap();
    assert_eq!(s.exploratory, 500);
    assert_eq!(agent.window_samples(), 0);

    let mut agent = FittedQ::new(
        FittedQConfig {
            learn_from_exploration: true,
            ..config
        },
        &env,
    )
    .unwrap();
    agent.run(&mut env, 500, &mut ()).unwrap();
    assert_eq!(
        agent.window_samples(),
        500,
        "100 finished episodes of 5 samples"
    );
}

#[test]
fn samples_leave_the_window_at_the_right_decision() {
    // ε = 0: every decision of a 5-decision episode is a sample; episodes end at decisions
    // 5, 10, 15, 20, and the refit at 20 keeps the samples of decisions ≥ 20 − window.
    for (window, expected) in [(12, 12), (7, 7), (20, 20), (100, 20), (1, 1)] {
        let mut env = FixedLength::new(5);
        let config = FittedQConfig {
            epsilon: EpsilonSchedule::constant(0.0).unwrap(),
            retrain_every: 20,
            window,
            eviction: WindowEviction::Sample,
            ..small_config(3)
        };
        let mut agent = FittedQ::new(config, &env).unwrap();
        let mut rec = Recorder::default();
        agent.run(&mut env, 20, &mut rec).unwrap();
        assert_eq!(agent.window_samples(), expected, "window {window}");
        assert_eq!(rec.refits.len(), 1);
        assert_eq!(rec.refits[0].samples, expected);
        assert_eq!(rec.refits[0].added, 20);
        assert_eq!(
            rec.refits[0].removed,
            20 - expected,
            "expired before they were ever fitted"
        );
    }
    // A second refit removes what the first one had added.
    let mut env = FixedLength::new(5);
    let config = FittedQConfig {
        epsilon: EpsilonSchedule::constant(0.0).unwrap(),
        retrain_every: 20,
        window: 15,
        eviction: WindowEviction::Sample,
        ..small_config(3)
    };
    let mut agent = FittedQ::new(config, &env).unwrap();
    let mut rec = Recorder::default();
    agent.run(&mut env, 40, &mut rec).unwrap();
    assert_eq!(rec.refits[1].samples, 15);
    assert_eq!(rec.refits[1].added, 20);
    // At 40 the window starts at decision 25: the 15 fitted samples of decisions 5..20
    // and the 5 new ones of decisions 20..25 fall out.
    assert_eq!(rec.refits[1].removed, 20);
}

#[test]
fn eviction_bins_fit_the_same_window_as_product_removal() {
    // ε = 1 and exploratory samples kept: the decisions do not depend on the readout, so
    // both agents see the same samples. `Sample` keeps eviction bins here (22 bins of
    // 8·41² bytes, less than the 2 000 samples' 4·40 bytes each); `SampleLowMemory`
    // removes by products. An off-schedule refit in the middle cuts a bin.
    let run = |eviction| {
        let mut env = FixedLength::new(7);
        let config = FittedQConfig {
            epsilon: EpsilonSchedule::constant(1.0).unwrap(),
            learn_from_exploration: true,
            retrain_every: 100,
            window: 2_000,
            eviction,
            ..small_config(3)
        };
        let mut agent = FittedQ::new(config, &env).unwrap();
        let mut rec = Recorder::default();
        agent.run(&mut env, 3_050, &mut rec).unwrap();
        let _ = agent.refit(&mut rec).unwrap();
        agent.run(&mut env, 3_000, &mut rec).unwrap();
        let windows: Vec<_> = rec
            .refits
            .iter()
            .map(|r| (r.decision, r.samples, r.added, r.removed))
            .collect();
        (windows, agent.readout().clone(), agent.kept_sums_bytes())
    };
    let (bins, with_bins, kept) = run(WindowEviction::Sample);
    let (rows, with_products, none) = run(WindowEviction::SampleLowMemory);
    // 2 000 / 100 bins of 8·41·42 bytes (+1 cut by the off-schedule refit, possibly).
    assert!((20..=21).contains(&(kept / (8 * 41 * 42))), "{kept} bytes");
    assert_eq!(none, 0);
    assert_eq!(bins, rows, "the same samples at every refit");
    assert_eq!(bins.len(), 61);
    assert!(bins.iter().any(|&(_, _, _, removed)| removed > 0));
    let scale = with_products
        .weights()
        .iter()
        .fold(0.0f64, |m, w| m.max(w.abs()));
    for (a, b) in with_bins.weights().iter().zip(with_products.weights()) {
        assert!((a - b).abs() <= 1e-9 * scale, "{a} vs {b}");
    }
    let (a, b) = (with_bins.intercept()[0], with_products.intercept()[0]);
    assert!((a - b).abs() <= 1e-9 * a.abs().max(1.0), "{a} vs {b}");
}

#[test]
fn batch_eviction_drops_whole_refit_batches() {
    // ε = 0, 5-decision episodes, refits every 20 decisions, window 30. Exact eviction
    // keeps decisions ≥ now − 30; batch eviction drops a refit's batch once its oldest
    // sample is older than that.
    let samples_at_each_refit = |eviction| {
        let mut env = FixedLength::new(5);
        let config = FittedQConfig {
            epsilon: EpsilonSchedule::constant(0.0).unwrap(),
            retrain_every: 20,
            window: 30,
            eviction,
            ..small_config(3)
        };
        let mut agent = FittedQ::new(config, &env).unwrap();
        let mut rec = Recorder::default();
        agent.run(&mut env, 80, &mut rec).unwrap();
        rec.refits
            .iter()
            .map(|r| (r.samples, r.removed))
            .collect::<Vec<_>>()
    };
    assert_eq!(
        samples_at_each_refit(WindowEviction::Sample),
        vec![(20, 0), (30, 10), (30, 20), (30, 20)]
    );
    assert_eq!(
        samples_at_each_refit(WindowEviction::Batch),
        vec![(20, 0), (20, 20), (20, 20), (20, 20)]
    );
}

#[test]
fn greedy_decisions_score_through_the_readout_and_ties_are_random() {
    // Before the first refit every action scores 0: greedy choices are uniform ties.
    let mut env = FixedLength::new(1000);
    let config = FittedQConfig {
        epsilon: EpsilonSchedule::constant(0.0).unwrap(),
        retrain_every: 100_000,
        ..small_config(3)
    };
    let mut agent = FittedQ::new(config, &env).unwrap();
    let mut rec = Recorder::default();
    agent.run(&mut env, 900, &mut rec).unwrap();
    assert!(rec.decisions.iter().all(|d| d.kind == DecisionKind::Greedy));
    let mut counts = [0usize; 3];
    for d in &rec.decisions {
        counts[d.action] += 1;
    }
    for c in counts {
        assert!((250..=350).contains(&c), "uniform ties: {counts:?}");
    }
}

#[test]
fn the_agent_reservoir_puts_the_units_the_action_does_not_reach_first() {
    let env = CuedTMaze::new(4);
    let config = small_config(4);
    let agent = FittedQ::new(config.clone(), &env).unwrap();
    let r = agent.reservoir();
    // The action is the last input (after the observation).
    let m = r.inputs();
    let reached: Vec<bool> = r
        .input_weights()
        .chunks(m)
        .map(|row| row[m - 1] != 0.0)
        .collect();
    let unreached = reached.iter().take_while(|&&x| !x).count();
    assert!(unreached > 0 && unreached < r.units());
    assert!(reached[unreached..].iter().all(|&x| x));
    // A relabelling keeps the configured radius.
    assert!((r.spectral_radius() - config.reservoir.spectral_radius).abs() < 1e-9);
}

#[test]
fn inputs_come_from_the_environment_and_mismatched_actions_are_rejected() {
    let env = CuedTMaze::new(4);
    // A wrong input count in the config is replaced by observation dim + action width,
    // and the agent then builds the same reservoir as a correct config would.
    let derived = FittedQ::new(small_config(5), &env).unwrap();
    let correct = FittedQ::new(small_config(4), &env).unwrap();
    assert_eq!(derived.reservoir().inputs(), 4);
    assert_eq!(derived.config().reservoir.inputs, 4);
    assert_eq!(derived.config(), correct.config());
    assert_eq!(
        derived.reservoir().input_weights(),
        correct.reservoir().input_weights()
    );
    let config = FittedQConfig {
        actions: resq::ActionEncoding::Scalar(vec![-1.0, 1.0]),
        ..small_config(4)
    };
    let err = FittedQ::new(config, &env).unwrap_err();
    assert!(
        matches!(
            err,
            Error::DimensionMismatch {
                expected: 3,
                found: 2,
                ..
            }
        ),
        "{err:?}"
    );
}

#[test]
fn stepping_an_agent_in_an_environment_of_another_shape_is_refused() {
    // Built for FixedLength (2 observations) and run in CuedTMaze (3): the maze would
    // write its third observation past the agent's buffer.
    let mut fixed = FixedLength::new(10);
    let mut agent = FittedQ::new(small_config(3), &fixed).unwrap();
    agent.run(&mut fixed, 25, &mut ()).unwrap();
    let mut maze = CuedTMaze::new(4);
    for outcome in [
        agent.step(&mut maze, &mut ()).map(|_| ()),
        agent.run(&mut maze, 10, &mut ()).map(|_| ()),
    ] {
        match outcome {
            Err(Error::DimensionMismatch {
                expected: 4,
                found: 3,
                ..
            }) => {}
            other => panic!("{other:?}"),
        }
    }
    assert_eq!(agent.decisions(), 25);
    // The agent still runs in its own environment.
    agent.run(&mut fixed, 5, &mut ()).unwrap();
    assert_eq!(agent.decisions(), 30);
}

#[test]
fn trained_agent_round_trips_through_json_and_rejects_tampering() {
    let mut env = CuedTMaze::new(4);
    let mut agent = FittedQ::new(small_config(4), &env).unwrap();
    agent.run(&mut env, 2_000, &mut ()).unwrap();
    let trained = agent.trained();
    let json = serde_json::to_string(&trained).unwrap();
    let loaded: resq::TrainedAgent = serde_json::from_str(&json).unwrap();
    let a = trained
        .policy()
        .evaluate(&mut env, 20, &mut resq::seeded_rng(5))
        .unwrap();
    let b = loaded
        .policy()
        .evaluate(&mut env, 20, &mut resq::seeded_rng(5))
        .unwrap();
    assert_eq!(a, b);

    let mut value: serde_json::Value = serde_json::from_str(&json).unwrap();
    value["config"]["horizon"] = serde_json::json!(3);
    value["config"]["discount"] = serde_json::json!(2.0);
    assert!(
        serde_json::from_value::<resq::TrainedAgent>(value).is_err(),
        "invalid discount"
    );
    let mut value: serde_json::Value = serde_json::from_str(&json).unwrap();
    value["config"]["reservoir"]["units"] = serde_json::json!(41);
    assert!(
        serde_json::from_value::<resq::TrainedAgent>(value).is_err(),
        "config and reservoir disagree"
    );
}

#[test]
fn overflowing_returns_name_the_returns_and_drop_the_episode() {
    // Each reward is finite, but 8 of them summed over the horizon overflow f64.
    let mut env = FixedLength::new(20);
    env.step_cost = 1e308;
    let mut agent = FittedQ::new(small_config(3), &env).unwrap();
    let err = agent.run(&mut env, 50, &mut ()).unwrap_err();
    match err {
        Error::NotFinite { what, index } => {
            assert!(what.starts_with("h-step returns"), "{what}");
            assert!(index < 20);
        }
        other => panic!("expected NotFinite for the returns, got {other:?}"),
    }
    // The episode's samples were dropped: nothing non-finite reached the window.
    assert_eq!(agent.window_samples(), 0);
}

#[test]
fn a_diverging_linear_critic_is_an_error_in_greedy_episodes_too() {
    // A linear reservoir with ρ = 3 grows without bound over a 1 000-step episode.
    let config = FittedQConfig {
        reservoir: ReservoirConfig {
            activation: resq::Activation::Identity,
            leak_rate: 1.0,
            spectral_radius: 3.0,
            ..small_config(3).reservoir
        },
        ..small_config(3)
    };
    let mut env = FixedLength::new(1_000);
    let agent = FittedQ::new(config, &env).unwrap();
    let mut states = Vec::new();
    let err = agent
        .policy()
        .episode(&mut env, &mut resq::seeded_rng(1), Some(&mut states))
        .unwrap_err();
    assert!(
        matches!(err, Error::OutOfRange { what: "state", .. }),
        "{err:?}"
    );
    // It used to return Ok with most states non-finite; every state recorded before the
    // error is finite but one at most (the one the next decision rejected): at most one
    // state's 40 unit values.
    let non_finite = states.iter().filter(|v| !v.is_finite()).count();
    assert!(
        non_finite <= 40,
        "{non_finite} non-finite of {}",
        states.len()
    );
}

#[test]
fn q_scores_that_overflow_are_an_error_not_a_random_choice() {
    let env = FixedLength::new(20);
    let agent = FittedQ::new(small_config(3), &env).unwrap();
    let trained = agent.trained();
    let units = trained.reservoir().units();
    let huge = resq::Readout::new(
        (0..units)
            .map(|i| if i % 2 == 0 { f64::MAX } else { -f64::MAX })
            .collect(),
        vec![f64::MAX],
    )
    .unwrap();
    let overflowing =
        resq::TrainedAgent::new(trained.config().clone(), trained.reservoir().clone(), huge)
            .unwrap();
    let err = overflowing
        .policy()
        .evaluate(&mut env.clone(), 3, &mut resq::seeded_rng(2))
        .unwrap_err();
    assert!(
        matches!(err, Error::NotFinite { what, .. } if what.starts_with("Q score")),
        "{err:?}"
    );
}
