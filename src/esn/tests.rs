//! Tests of the pipeline against hand-written loops and a dense ridge solve.

use super::*;
use crate::readout::{Lms, LmsConfig, RlsConfig, Trainer};
use crate::{EsnConfig, NormalEquations, ReservoirConfig, Ridge, Sequence, seeded_rng};

fn small_config() -> EsnConfig {
    EsnConfig {
        reservoir: ReservoirConfig {
            units: 12,
            inputs: 2,
            density: 0.5,
            leak_rate: 0.7,
            ..EsnConfig::default().reservoir
        },
        outputs: 2,
        washout: 3,
        ridge: Ridge {
            lambda: 1e-3,
            ..Ridge::default()
        },
        feedback_scaling: Some(0.4),
        ..EsnConfig::default()
    }
}

/// A deterministic pseudo-random series, row-major len × dim.
fn signal(len: usize, dim: usize, phase: usize) -> Vec<f64> {
    (0..len * dim)
        .map(|k| (((k + phase) * 7919) % 113) as f64 / 56.0 - 1.0)
        .collect()
}

/// Solves the symmetric system `a x = b` (dense, row-major) by Gaussian elimination with
/// partial pivoting.
fn dense_solve(mut a: Vec<f64>, mut b: Vec<f64>, n: usize) -> Vec<f64> {
    for col in 0..n {
        let pivot = (col..n)
            .max_by(|&i, &j| a[i * n + col].abs().total_cmp(&a[j * n + col].abs()))
            .unwrap();
        for k in 0..n {
            a.swap(col * n + k, pivot * n + k);
        }
        b.swap(col, pivot);
        for row in col + 1..n {
            let f = a[row * n + col] / a[col * n + col];
            for k in col..n {
                a[row * n + k] -= f * a[col * n + k];
            }
            b[row] -= f * b[col];
        }
    }
    let mut x = vec![0.0; n];
    for row in (0..n).rev() {
        let s: f64 = (row + 1..n).map(|k| a[row * n + k] * x[k]).sum();
        x[row] = (b[row] - s) / a[row * n + row];
    }
    x
}

/// The kept feature rows `[x, u]` (and a constant 1 if `constant`) and targets of
/// `small_config`-shaped sequences, harvested with a hand-written loop: reset per
/// sequence, input `[u, 0.4·y(t−1)]`, washout 3.
fn hand_harvest(
    esn: &Esn,
    sequences: &[(&Vec<f64>, &Vec<f64>)],
    constant: bool,
) -> (Vec<Vec<f64>>, Vec<[f64; 2]>) {
    let reservoir = esn.reservoir();
    let (mut rows, mut targets) = (Vec::new(), Vec::new());
    for &(u, y) in sequences {
        let mut x = reservoir.zero_state();
        for t in 0..u.len() / 2 {
            let fed = if t == 0 {
                [0.0, 0.0]
            } else {
                [y[2 * t - 2], y[2 * t - 1]]
            };
            let drive = [u[2 * t], u[2 * t + 1], 0.4 * fed[0], 0.4 * fed[1]];
            reservoir.step(&mut x, &drive).unwrap();
            if t >= 3 {
                let mut z = x.as_slice().to_vec();
                z.extend_from_slice(&u[2 * t..2 * t + 2]);
                if constant {
                    z.push(1.0);
                }
                rows.push(z);
                targets.push([y[2 * t], y[2 * t + 1]]);
            }
        }
    }
    (rows, targets)
}

#[test]
fn fit_equals_a_dense_ridge_solve_on_hand_harvested_features() {
    // λ = 0.1 keeps the system well conditioned, so that the comparison is sharp.
    let config = EsnConfig {
        ridge: Ridge {
            lambda: 0.1,
            ..Ridge::default()
        },
        ..small_config()
    };
    let mut esn = config.build(&mut seeded_rng(4)).unwrap();
    // More sequences than lanes; one too short to keep a step, two of several blocks.
    let lengths = [40, 25, 2, 600, 259, 30, 31, 32, 33, 34, 35, 36];
    let data: Vec<(Vec<f64>, Vec<f64>)> = lengths
        .iter()
        .enumerate()
        .map(|(i, &len)| (signal(len, 2, 11 * i), signal(len, 2, 11 * i + 5)))
        .collect();
    let sequences: Vec<Sequence<'_>> = data.iter().map(|(u, y)| Sequence::new(u, y)).collect();
    esn.fit(&sequences).unwrap();
    // Harvest by hand: reset per sequence, input [u, 0.4·y(t−1)], features [x, u, 1].
    let pairs: Vec<(&Vec<f64>, &Vec<f64>)> = data.iter().map(|(u, y)| (u, y)).collect();
    let (rows, targets) = hand_harvest(&esn, &pairs, true);
    let kept: usize = lengths.iter().map(|&len| len.saturating_sub(3)).sum();
    assert_eq!(rows.len(), kept);
    assert_eq!(esn.readout().diagnostics().samples, kept);
    let f = 15; // 12 units + 2 inputs + constant
    for o in 0..2 {
        let mut a = vec![0.0; f * f];
        let mut b = vec![0.0; f];
        for (z, y) in rows.iter().zip(&targets) {
            for i in 0..f {
                b[i] += z[i] * y[o];
                for j in 0..f {
                    a[i * f + j] += z[i] * z[j];
                }
            }
        }
        for i in 0..f - 1 {
            a[i * f + i] += 0.1; // the constant is not penalized
        }
        let w = dense_solve(a, b, f);
        let got = &esn.readout().weights()[o * 14..(o + 1) * 14];
        for (g, e) in got.iter().zip(&w[..14]) {
            assert!((g - e).abs() < 1e-9 * e.abs().max(1.0), "{g} vs {e}");
        }
        assert!((esn.readout().intercept()[o] - w[14]).abs() < 1e-9);
    }
}

#[test]
fn a_diverging_harvest_names_the_step_and_keeps_the_readout() {
    // 12 units: the second thread sees the divergence; 200: the harvesting thread's share
    // of the Gram matrix sees it first.
    for units in [12, 200] {
        let config = EsnConfig {
            reservoir: ReservoirConfig {
                units,
                density: if units > 100 { 0.05 } else { 0.5 },
                activation: crate::Activation::Identity,
                spectral_radius: 3.0,
                ..small_config().reservoir
            },
            feedback_scaling: None,
            ..small_config()
        };
        let mut esn = config.build(&mut seeded_rng(2)).unwrap();
        assert_eq!(esn.head_rows() > 0, units == 200);
        let (u, y) = (signal(600, 2, 0), signal(600, 1, 3));
        let before = esn.readout().clone();
        // The first kept step whose state is no longer finite, stepping by hand.
        let reservoir = esn.reservoir();
        let mut x = reservoir.zero_state();
        let first_bad = (0..600)
            .find(|&t| {
                reservoir.step_unchecked(&mut x, &u[2 * t..2 * t + 2]);
                t >= 3 && x.as_slice().iter().any(|v| !v.is_finite())
            })
            .expect("a linear reservoir with radius 3 overflows");
        let y2: Vec<f64> = y.iter().flat_map(|&v| [v, -v]).collect();
        for second_thread in [true, false] {
            match esn.fit_on(&[Sequence::new(&u, &y2)], second_thread) {
                Err(Error::NotFinite { what, index }) => {
                    assert!(what.contains("diverged"), "{what}");
                    assert_eq!(index, first_bad, "{units} units");
                }
                other => panic!("expected NotFinite, got {other:?}"),
            }
        }
        assert_eq!(esn.readout(), &before);
    }
}

#[test]
fn harvest_is_bit_identical_whatever_the_thread_count() {
    let config = EsnConfig {
        state_noise: 1e-3,
        noise_seed: 9,
        ..small_config()
    };
    let esn = config.build(&mut seeded_rng(1)).unwrap();
    // Seven short episodes and one of 600 steps (five blocks).
    let data: Vec<(Vec<f64>, Vec<f64>)> = (0..8)
        .map(|i| {
            let len = if i == 7 { 600 } else { 30 + 3 * i };
            (signal(len, 2, i), signal(len, 2, 50 + i))
        })
        .collect();
    let sequences: Vec<Sequence<'_>> = data.iter().map(|(u, y)| Sequence::new(u, y)).collect();
    let fit_with = |threads: usize, config: &EsnConfig| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut esn = Esn::assemble(
            config.clone(),
            esn.reservoir().clone(),
            esn.readout().clone(),
        );
        pool.install(|| esn.fit(&sequences)).unwrap();
        esn.readout()
            .weights()
            .iter()
            .map(|w| w.to_bits())
            .collect::<Vec<_>>()
    };
    let one = fit_with(1, &config);
    assert_eq!(one, fit_with(3, &config));
    assert_eq!(one, fit_with(8, &config));
    // The noise is there and seeded: another seed changes the fit.
    let other = EsnConfig {
        noise_seed: 10,
        ..config.clone()
    };
    assert_ne!(one, fit_with(2, &other));
    // The part count decides the rounding: three parts give their own bits (the pool
    // varied here is the lanes'; the parts run on the global pool), and agree closely.
    let three = EsnConfig {
        sum_parts: 3,
        ..config.clone()
    };
    let three_bits = fit_with(3, &three);
    assert_eq!(three_bits, fit_with(1, &three));
    for (a, b) in one.iter().zip(&three_bits) {
        let (a, b) = (f64::from_bits(*a), f64::from_bits(*b));
        assert!((a - b).abs() <= 1e-6 * b.abs().max(1.0), "{a} vs {b}");
    }
}

/// Fits whose Gram parts run on rayon's global pool, started from every thread of that
/// pool at once: the producers help the pool while their queues are full and while they
/// wait for their consumers, instead of blocking it (each wait hung before: the second
/// one in 2 of 6 runs on two cores, always on one), and every fit equals one run alone.
/// `tests/fit_in_a_busy_pool.rs` makes the deadlock certain with a one-thread pool.
#[test]
fn parallel_fits_with_pooled_parts_finish_and_agree() {
    use rayon::prelude::*;
    let config = EsnConfig {
        sum_parts: 3,
        ..small_config()
    };
    let esn = config.build(&mut seeded_rng(5)).unwrap();
    let (u, y) = (signal(2_000, 2, 1), signal(2_000, 2, 2));
    let alone = {
        let mut e = esn.clone();
        e.fit(&[Sequence::new(&u, &y)]).unwrap();
        e.readout().clone()
    };
    let threads = rayon::current_num_threads();
    let readouts: Vec<crate::Readout> = (0..2 * threads)
        .into_par_iter()
        .map(|_| {
            let mut e = esn.clone();
            e.fit(&[Sequence::new(&u, &y)]).unwrap();
            e.readout().clone()
        })
        .collect();
    assert!(readouts.iter().all(|r| r == &alone));
}

/// A network large enough that the harvesting thread sums part of each block's Gram
/// matrix itself: the fit still equals the sums of hand-harvested rows, whatever the
/// thread count.
#[test]
fn a_fit_whose_gram_is_split_between_threads_equals_the_hand_harvest() {
    let config = EsnConfig {
        reservoir: ReservoirConfig {
            units: 300,
            inputs: 1,
            density: 0.05,
            ..EsnConfig::default().reservoir
        },
        washout: 10,
        // λ = 1 keeps the system well conditioned, so that the comparison is sharp.
        ridge: Ridge {
            lambda: 1.0,
            ..Ridge::default()
        },
        ..EsnConfig::default()
    };
    let esn = config.build(&mut seeded_rng(6)).unwrap();
    let head = esn.head_rows();
    assert!(head > 0 && head < 301, "{head}");
    let data: Vec<(Vec<f64>, Vec<f64>)> = [700, 90, 300]
        .iter()
        .enumerate()
        .map(|(i, &len)| (signal(len, 1, 7 * i), signal(len, 1, 7 * i + 3)))
        .collect();
    let sequences: Vec<Sequence<'_>> = data.iter().map(|(u, y)| Sequence::new(u, y)).collect();
    let mut expected = NormalEquations::new(301, 1).unwrap();
    for (u, y) in &data {
        let states = esn.reservoir().run(u).unwrap();
        for (t, x) in states.chunks_exact(300).enumerate().skip(10) {
            let mut z = x.to_vec();
            z.push(u[t]);
            expected.add(&z, &y[t..=t]).unwrap();
        }
    }
    let expected = expected.solve(&config.ridge).unwrap();
    let fit_with = |threads: usize| {
        let mut esn = esn.clone();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| esn.fit(&sequences)).unwrap();
        esn.readout().clone()
    };
    let got = fit_with(1);
    assert_eq!(got.diagnostics().samples, 690 + 80 + 290);
    // Without a second thread (as when none can be started) the same bits.
    let mut alone = esn.clone();
    alone.fit_on(&sequences, false).unwrap();
    assert_eq!(alone.readout(), &got);
    for (g, e) in got
        .weights()
        .iter()
        .chain(got.intercept())
        .zip(expected.weights().iter().chain(expected.intercept()))
    {
        assert!((g - e).abs() < 1e-9 * e.abs().max(1.0), "{g} vs {e}");
    }
    assert_eq!(got, fit_with(4));
}

#[test]
fn predict_and_generate_equal_hand_written_loops() {
    let config = EsnConfig {
        outputs: 2,
        ..small_config()
    };
    let mut esn = config.build(&mut seeded_rng(2)).unwrap();
    let (u, y) = (signal(60, 2, 3), signal(60, 2, 8));
    esn.fit(&[Sequence::new(&u, &y)]).unwrap();
    let (r, readout) = (esn.reservoir(), esn.readout());
    let features = |x: &crate::State, u: &[f64]| {
        let mut z = x.as_slice().to_vec();
        z.extend_from_slice(u);
        z
    };
    // Open loop: the previous output is fed back.
    let test_u = signal(10, 2, 40);
    let mut state = esn.zero_state();
    let got = esn.predict(&mut state, &test_u).unwrap();
    let mut x = r.zero_state();
    let mut last = vec![0.0, 0.0];
    for t in 0..10 {
        let uu = &test_u[2 * t..2 * t + 2];
        r.step(&mut x, &[uu[0], uu[1], 0.4 * last[0], 0.4 * last[1]])
            .unwrap();
        last = readout.predict(&features(&x, uu)).unwrap();
        for o in 0..2 {
            assert!((got[2 * t + o] - last[o]).abs() < 1e-12);
        }
    }
    assert_eq!(state.last_output(), &got[18..]);
    // Closed loop from a teacher-forced warm-up: the carried value is the teacher's last.
    let mut state = esn.warm_up(&u[..20], Some(&y[..20])).unwrap();
    assert_eq!(state.last_output(), &y[18..20]);
    let generated = esn.generate(&mut state, 15).unwrap();
    let mut x = esn
        .warm_up(&u[..20], Some(&y[..20]))
        .unwrap()
        .reservoir()
        .clone();
    let mut v = y[18..20].to_vec();
    for t in 0..15 {
        r.step(&mut x, &[v[0], v[1], 0.4 * v[0], 0.4 * v[1]])
            .unwrap();
        v = readout.predict(&features(&x, &v)).unwrap();
        for o in 0..2 {
            assert!((generated[2 * t + o] - v[o]).abs() < 1e-9 * v[o].abs().max(1.0));
        }
    }
}

#[test]
fn warm_up_without_teacher_is_open_loop_prediction() {
    let mut esn = small_config().build(&mut seeded_rng(5)).unwrap();
    let (u, y) = (signal(50, 2, 1), signal(50, 2, 2));
    esn.fit(&[Sequence::new(&u, &y)]).unwrap();
    let warm = esn.warm_up(&u[..30], None).unwrap();
    let mut state = esn.zero_state();
    let predicted = esn.predict(&mut state, &u[..30]).unwrap();
    assert_eq!(warm.last_output(), &predicted[28..]);
    assert_eq!(warm.reservoir(), state.reservoir());
}

#[test]
fn bad_input_is_rejected_before_anything_changes() {
    let mut esn = small_config().build(&mut seeded_rng(0)).unwrap();
    let (u, y) = (signal(20, 2, 0), signal(20, 2, 1));
    esn.fit(&[Sequence::new(&u, &y)]).unwrap();
    let before = esn.readout().clone();
    let mut bad_y = y.clone();
    bad_y[7] = f64::NAN;
    assert!(matches!(
        esn.fit(&[Sequence::new(&u, &y), Sequence::new(&u, &bad_y)]),
        Err(Error::NotFinite {
            what: "targets",
            index: 7
        })
    ));
    assert!(matches!(
        esn.fit(&[Sequence::new(&u[..39], &y)]),
        Err(Error::DimensionMismatch { what: "inputs", .. })
    ));
    assert!(matches!(
        esn.fit(&[Sequence::new(&u[..6], &y[..6])]),
        Err(Error::NotEnoughSamples { .. })
    ));
    assert!(matches!(esn.fit(&[]), Err(Error::NotEnoughSamples { .. })));
    assert_eq!(esn.readout(), &before);
    // Generation needs inputs matching outputs.
    let one_output = EsnConfig {
        outputs: 1,
        ..small_config()
    }
    .build(&mut seeded_rng(0))
    .unwrap();
    let mut state = one_output.zero_state();
    assert!(matches!(
        one_output.generate(&mut state, 3),
        Err(Error::DimensionMismatch {
            what: "generated inputs",
            ..
        })
    ));
    // A state of another network.
    let mut foreign = one_output.zero_state();
    assert!(esn.predict(&mut foreign, &u).is_err());
    assert!(
        EsnConfig {
            feedback_scaling: Some(f64::NAN),
            ..small_config()
        }
        .validate()
        .is_err()
    );
    let no_inputs = EsnConfig {
        reservoir: ReservoirConfig {
            inputs: 0,
            ..small_config().reservoir
        },
        feedback_scaling: None,
        ..small_config()
    };
    assert!(matches!(
        no_inputs.validate(),
        Err(Error::InvalidParameter { name: "inputs", .. })
    ));
}

#[test]
fn a_pure_feedback_generator_runs_without_inputs() {
    let config = EsnConfig {
        reservoir: ReservoirConfig {
            units: 40,
            inputs: 0,
            ..EsnConfig::default().reservoir
        },
        washout: 20,
        feedback_scaling: Some(1.0),
        input_to_readout: false,
        ..EsnConfig::default()
    };
    let mut esn = config.build(&mut seeded_rng(3)).unwrap();
    let y: Vec<f64> = (0..400).map(|t| (t as f64 * 0.2).sin() * 0.5).collect();
    esn.fit(&[Sequence::new(&[], &y[..300])]).unwrap();
    assert!(matches!(
        esn.warm_up(&[], None),
        Err(Error::InvalidParameter {
            name: "teacher",
            ..
        })
    ));
    let mut state = esn.warm_up(&[], Some(&y[..300])).unwrap();
    let generated = esn.generate(&mut state, 20).unwrap();
    assert!(crate::metrics::nrmse(&generated, &y[300..320]).unwrap() < 0.1);
}

/// A training sequence's inputs and targets.
type Series = (Vec<f64>, Vec<f64>);

/// `small_config` with `learner`, trained on two sequences of different lengths (seed 4).
fn fit_with_learner(learner: EsnLearner) -> (Esn, [Series; 2]) {
    let config = EsnConfig {
        learner,
        ..small_config()
    };
    let mut esn = config.build(&mut seeded_rng(4)).unwrap();
    let data = [
        (signal(40, 2, 0), signal(40, 2, 5)),
        (signal(25, 2, 11), signal(25, 2, 17)),
    ];
    esn.fit(&[
        Sequence::new(&data[0].0, &data[0].1),
        Sequence::new(&data[1].0, &data[1].1),
    ])
    .unwrap();
    (esn, data)
}

#[test]
fn rls_without_forgetting_is_the_ridge_solution_with_lambda_one_over_delta() {
    let delta = 10.0;
    let (esn, data) = fit_with_learner(EsnLearner::Rls(RlsConfig {
        forgetting: 1.0,
        delta,
        fit_intercept: false,
    }));
    let (rows, targets) = hand_harvest(
        &esn,
        &[(&data[0].0, &data[0].1), (&data[1].0, &data[1].1)],
        false,
    );
    let mut sums = NormalEquations::new(14, 2).unwrap();
    for (z, y) in rows.iter().zip(&targets) {
        sums.add(z, y).unwrap();
    }
    let ridge = sums
        .solve(&Ridge {
            lambda: 1.0 / delta,
            fit_intercept: false,
            ..Ridge::default()
        })
        .unwrap();
    for (g, e) in esn.readout().weights().iter().zip(ridge.weights()) {
        assert!((g - e).abs() < 1e-8 * e.abs().max(1.0), "{g} vs {e}");
    }
    assert_eq!(esn.readout().intercept(), &[0.0, 0.0]);
}

#[test]
fn warming_up_in_pieces_equals_warming_up_whole() {
    // Trained, with feedback and two outputs: the carried value matters at the seam.
    let (esn, data) = fit_with_learner(EsnLearner::Ridge);
    let (u, y) = (&data[0].0, &data[0].1);
    let (m, o, split) = (2, 2, 17);
    for teacher in [true, false] {
        let whole = esn.warm_up(u, teacher.then_some(&y[..])).unwrap();
        let mut pieces = esn
            .warm_up(&u[..split * m], teacher.then_some(&y[..split * o]))
            .unwrap();
        esn.warm_up_from(
            &mut pieces,
            &u[split * m..],
            teacher.then_some(&y[split * o..]),
        )
        .unwrap();
        assert_eq!(pieces, whole, "teacher: {teacher}");
        assert_ne!(whole, esn.zero_state());
    }
    // A bad chunk, or a state of another network, leaves the state as it was.
    let mut state = esn.warm_up(&u[..split * m], Some(&y[..split * o])).unwrap();
    let before = state.clone();
    let mut bad = u[split * m..].to_vec();
    bad[3] = f64::NAN;
    assert!(matches!(
        esn.warm_up_from(&mut state, &bad, None),
        Err(Error::NotFinite { .. })
    ));
    assert_eq!(state, before);
    let other = EsnConfig {
        outputs: 1,
        ..small_config()
    }
    .build(&mut seeded_rng(4))
    .unwrap();
    let mut foreign = other.zero_state();
    assert!(matches!(
        esn.warm_up_from(&mut foreign, &u[..m], None),
        Err(Error::DimensionMismatch { .. })
    ));
}

#[test]
fn harvested_features_are_the_rows_fit_sums_and_train_a_readout_in_chunks() {
    use crate::readout::Rls;
    let rls = RlsConfig {
        forgetting: 0.99,
        ..RlsConfig::default()
    };
    let (esn, data) = fit_with_learner(EsnLearner::Rls(rls));
    let (u, y) = (&data[0].0, &data[0].1);
    let (m, o, f, washout) = (2, 2, 14, 3);
    // From the zero state with the targets as teacher: the hand-harvested rows.
    let whole = esn.harvest(&mut esn.zero_state(), u, Some(y)).unwrap();
    let (rows, _) = hand_harvest(&esn, &[(u, y)], false);
    assert_eq!(whole.len(), u.len() / m * f);
    assert_eq!(&whole[washout * f..], &rows.concat()[..]);
    // In chunks: the same rows, and RLS over them the same readout as `fit` on the
    // one sequence, bit for bit.
    let mut state = esn.zero_state();
    let mut trainer = Rls::new(f, o, rls).unwrap();
    let mut chunks = Vec::new();
    for (a, b) in [(0, 5), (5, 23), (23, 40)] {
        let rows = esn
            .harvest(&mut state, &u[a * m..b * m], Some(&y[a * o..b * o]))
            .unwrap();
        let kept = a.max(washout).min(b);
        trainer
            .train_batch(&rows[(kept - a) * f..], &y[kept * o..b * o])
            .unwrap();
        chunks.extend(rows);
    }
    assert_eq!(chunks, whole);
    let mut refit = esn.clone();
    refit.fit(&[Sequence::new(u, y)]).unwrap();
    let mut online = esn.clone();
    online.set_readout(trainer.readout().unwrap()).unwrap();
    assert_eq!(online.readout(), refit.readout());
}

#[test]
fn set_readout_checks_shape_and_intercept_and_keeps_the_old_one_on_error() {
    let (mut esn, _) = fit_with_learner(EsnLearner::Ridge);
    let before = esn.readout().clone();
    let wrong_features = Readout::new(vec![0.0; 13 * 2], vec![0.0; 2]).unwrap();
    assert!(matches!(
        esn.set_readout(wrong_features),
        Err(Error::DimensionMismatch {
            what: "readout features",
            expected: 14,
            found: 13
        })
    ));
    let wrong_outputs = Readout::new(vec![0.0; 14], vec![0.0]).unwrap();
    assert!(matches!(
        esn.set_readout(wrong_outputs),
        Err(Error::DimensionMismatch {
            what: "readout outputs",
            expected: 2,
            found: 1
        })
    ));
    let mut no_intercept = esn.clone();
    no_intercept.config.ridge.fit_intercept = false;
    let with_intercept = Readout::new(vec![0.0; 28], vec![0.5, 0.0]).unwrap();
    assert!(matches!(
        no_intercept.set_readout(with_intercept.clone()),
        Err(Error::InvalidParameter {
            name: "readout",
            ..
        })
    ));
    assert_eq!(no_intercept.readout(), &before);
    assert_eq!(esn.readout(), &before);
    esn.set_readout(with_intercept.clone()).unwrap();
    assert_eq!(esn.readout(), &with_intercept);
}

#[test]
fn online_fits_report_their_samples_weight_and_learner() {
    use crate::readout::SolverUsed;
    let rls = RlsConfig {
        forgetting: 0.9,
        ..RlsConfig::default()
    };
    for (learner, used) in [
        (EsnLearner::Rls(rls), SolverUsed::Rls),
        (EsnLearner::Lms(LmsConfig::default()), SolverUsed::Lms),
    ] {
        let (esn, data) = fit_with_learner(learner);
        let sequences = [(&data[0].0, &data[0].1), (&data[1].0, &data[1].1)];
        let kept = hand_harvest(&esn, &sequences, false).0.len();
        let d = *esn.readout().diagnostics();
        assert_eq!((d.samples, d.solver_used, d.rank), (kept, used, 0));
        assert_eq!(d.condition_estimate, 0.0);
        // RLS: a sample k steps old weighs 0.9^k; LMS: every sample weighs 1.
        let expected = match used {
            SolverUsed::Rls => (0..kept).map(|k| 0.9f64.powi(k as i32)).sum::<f64>(),
            _ => kept as f64,
        };
        assert!(
            (d.total_weight - expected).abs() < 1e-12 * expected,
            "{d:?}"
        );
    }
}

#[test]
fn online_learners_see_the_rows_in_sequence_then_time_order() {
    let lms = LmsConfig {
        learning_rate: 0.3,
        ..LmsConfig::default()
    };
    let (esn, data) = fit_with_learner(EsnLearner::Lms(lms));
    let feed = |order: [usize; 2]| {
        let sequences: Vec<_> = order.iter().map(|&i| (&data[i].0, &data[i].1)).collect();
        let (rows, targets) = hand_harvest(&esn, &sequences, false);
        let mut trainer = Lms::new(14, 2, lms).unwrap();
        for (z, y) in rows.iter().zip(&targets) {
            trainer.train(z, y).unwrap();
        }
        trainer.readout().unwrap()
    };
    let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-10);
    let (in_order, reversed) = (feed([0, 1]), feed([1, 0]));
    assert!(close(esn.readout().weights(), in_order.weights()));
    assert!(close(esn.readout().intercept(), in_order.intercept()));
    assert!(!close(esn.readout().weights(), reversed.weights()));
}

#[test]
fn online_fits_are_bit_identical_whatever_the_thread_count() {
    let data: Vec<(Vec<f64>, Vec<f64>)> = (0..8)
        .map(|i| (signal(30 + 3 * i, 2, i), signal(30 + 3 * i, 2, 50 + i)))
        .collect();
    let sequences: Vec<Sequence<'_>> = data.iter().map(|(u, y)| Sequence::new(u, y)).collect();
    for learner in [
        EsnLearner::Rls(RlsConfig::default()),
        EsnLearner::Lms(LmsConfig::default()),
    ] {
        let config = EsnConfig {
            learner,
            state_noise: 1e-3,
            ..small_config()
        };
        let fit_with = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut esn = config.build(&mut seeded_rng(1)).unwrap();
            pool.install(|| esn.fit(&sequences)).unwrap();
            let readout = esn.readout();
            let bits = |v: &[f64]| v.iter().map(|w| w.to_bits()).collect::<Vec<_>>();
            (bits(readout.weights()), bits(readout.intercept()))
        };
        let one = fit_with(1);
        assert!(one.0.iter().any(|&b| b != 0), "{learner:?} learned nothing");
        assert_eq!(one, fit_with(3), "{learner:?}");
        assert_eq!(one, fit_with(8), "{learner:?}");
    }
}

#[test]
fn normalized_lms_learns_a_one_step_memory() {
    // y(t) = u(t−1), as in the `Esn` example; the zero readout has NRMSE ≈ 1.
    let u = signal(3_000, 1, 0);
    let y: Vec<f64> = std::iter::once(0.0)
        .chain(u[..2_999].iter().copied())
        .collect();
    let config = EsnConfig {
        reservoir: ReservoirConfig {
            units: 50,
            inputs: 1,
            ..EsnConfig::default().reservoir
        },
        washout: 10,
        learner: EsnLearner::Lms(LmsConfig::default()),
        ..EsnConfig::default()
    };
    let mut esn = config.build(&mut seeded_rng(3)).unwrap();
    let error = |esn: &Esn| {
        let predicted = esn.predict(&mut esn.zero_state(), &u[2_000..]).unwrap();
        crate::metrics::nrmse(&predicted[10..], &y[2_010..]).unwrap()
    };
    assert!(error(&esn) > 0.9);
    esn.fit(&[Sequence::new(&u[..2_000], &y[..2_000])]).unwrap();
    let trained = error(&esn);
    assert!(trained < 0.1, "NRMSE {trained}"); // one pass over 2 000 steps: ≈ 0.05
}

#[test]
fn an_invalid_learner_is_a_typed_error() {
    let bad_rls = EsnConfig {
        learner: EsnLearner::Rls(RlsConfig {
            forgetting: 0.0,
            ..RlsConfig::default()
        }),
        ..small_config()
    };
    assert!(matches!(
        bad_rls.build(&mut seeded_rng(0)),
        Err(Error::InvalidParameter {
            name: "forgetting",
            ..
        })
    ));
    let bad_lms = EsnConfig {
        learner: EsnLearner::Lms(LmsConfig {
            learning_rate: f64::NAN,
            ..LmsConfig::default()
        }),
        ..small_config()
    };
    assert!(matches!(
        bad_lms.validate(),
        Err(Error::InvalidParameter {
            name: "learning_rate",
            ..
        })
    ));
}

#[cfg(feature = "serde")]
mod serde_tests {
    use super::*;

    fn trained() -> Esn {
        let mut esn = small_config().build(&mut seeded_rng(6)).unwrap();
        let (u, y) = (signal(40, 2, 0), signal(40, 2, 9));
        esn.fit(&[Sequence::new(&u, &y)]).unwrap();
        esn
    }

    #[test]
    fn a_saved_model_loads_and_runs_identically() {
        let esn = trained();
        let json = serde_json::to_string(&esn).unwrap();
        let loaded: Esn = serde_json::from_str(&json).unwrap();
        assert_eq!(serde_json::to_string(&loaded).unwrap(), json);
        let u = signal(12, 2, 4);
        let (mut a, mut b) = (esn.zero_state(), loaded.zero_state());
        assert_eq!(
            esn.predict(&mut a, &u).unwrap(),
            loaded.predict(&mut b, &u).unwrap()
        );
        assert_eq!(
            esn.generate(&mut a, 5).unwrap(),
            loaded.generate(&mut b, 5).unwrap()
        );
    }

    #[test]
    fn models_saved_without_a_learner_load_as_ridge_and_online_ones_round_trip() {
        let esn = trained();
        let mut value = serde_json::to_value(&esn).unwrap();
        assert!(
            value["config"]
                .as_object_mut()
                .unwrap()
                .remove("learner")
                .is_some()
        );
        let loaded: Esn = serde_json::from_value(value).unwrap();
        assert_eq!(loaded.config(), esn.config());
        assert_eq!(loaded.config().learner, EsnLearner::Ridge);
        let (rls, _) = fit_with_learner(EsnLearner::Rls(RlsConfig::default()));
        let json = serde_json::to_string(&rls).unwrap();
        let loaded: Esn = serde_json::from_str(&json).unwrap();
        assert_eq!(loaded.config(), rls.config());
        assert_eq!(loaded.readout().weights(), rls.readout().weights());
    }

    #[test]
    fn inconsistent_files_are_rejected() {
        let value = serde_json::to_value(trained()).unwrap();
        let load = |v: &serde_json::Value| serde_json::from_value::<Esn>(v.clone());
        let mut wrong_units = value.clone();
        wrong_units["config"]["reservoir"]["units"] = 13.into();
        assert!(load(&wrong_units).is_err());
        let mut wrong_features = value.clone();
        wrong_features["config"]["input_to_readout"] = false.into();
        assert!(load(&wrong_features).is_err());
        // Through resq::io, the error is typed and names the part.
        let typed = crate::io::from_json_str::<Esn>(&wrong_features.to_string()).unwrap_err();
        assert!(
            matches!(&typed, Error::InvalidModel { what: "esn", field, .. } if field == "readout"),
            "{typed:?}"
        );
        let mut bad_config = value.clone();
        bad_config["config"]["state_noise"] = (-1.0).into();
        assert!(load(&bad_config).is_err());
        let mut no_intercept = value.clone();
        no_intercept["config"]["ridge"]["fit_intercept"] = false.into();
        assert!(load(&no_intercept).is_err());
        let mut fewer_outputs = value.clone();
        fewer_outputs["config"]["outputs"] = 1.into();
        assert!(load(&fewer_outputs).is_err());
    }

    #[test]
    fn a_diverging_generator_reports_the_step() {
        let mut value = serde_json::to_value(trained()).unwrap();
        // Output = 1e200 · (input 0): finite at step 0, overflows at step 1.
        let weights = value["readout"]["weights"].as_array_mut().unwrap();
        for w in weights.iter_mut() {
            *w = 0.0.into();
        }
        weights[12] = 1e200.into(); // output 0, feature "input 0"
        weights[14 + 12] = 1e200.into(); // output 1, feature "input 0"
        // A hand-made readout: without the checksums, as files written before them.
        value["readout"].as_object_mut().unwrap().remove("checksum");
        value.as_object_mut().unwrap().remove("checksum");
        let esn: Esn = serde_json::from_value(value).unwrap();
        let mut state = esn.warm_up(&[1.0, 1.0], Some(&[1.0, 1.0])).unwrap();
        let before = state.clone();
        assert!(matches!(
            esn.generate(&mut state, 10),
            Err(Error::NotFinite {
                what: "generated output (step)",
                index: 1
            })
        ));
        assert_eq!(state, before);
    }
}

#[test]
fn sizes_whose_sums_wrap_are_rejected_by_validate() {
    // A loaded file can hold any count: units + inputs must not wrap (it used to panic).
    let config = EsnConfig {
        reservoir: ReservoirConfig {
            units: usize::MAX,
            inputs: 2,
            ..ReservoirConfig::paper()
        },
        ..EsnConfig::default()
    };
    assert!(matches!(
        config.validate(),
        Err(Error::InvalidParameter { name: "inputs", .. })
    ));
}

#[test]
fn a_readout_too_large_to_allocate_is_an_error_not_an_abort() {
    for outputs in [1usize << 40, 1 << 58, usize::MAX] {
        let config = EsnConfig {
            outputs,
            feedback_scaling: None,
            ..small_config()
        };
        let built = config.build(&mut crate::seeded_rng(0));
        assert!(
            matches!(
                built,
                Err(Error::TooLarge {
                    what: "readout weights",
                    ..
                })
            ),
            "outputs {outputs}: {:?}",
            built.err()
        );
    }
}

#[test]
fn a_teacher_forced_warm_up_whose_state_diverges_is_an_error() {
    // Fed-back values whose scaled sum overflows: inf − inf in the pre-activation.
    let esn = EsnConfig {
        feedback_scaling: Some(10.0),
        ..small_config()
    }
    .build(&mut crate::seeded_rng(0))
    .unwrap();
    let teacher = vec![1e308; 2 * 10];
    let err = esn.warm_up(&[0.1; 2 * 10], Some(&teacher)).unwrap_err();
    assert!(
        matches!(err, Error::NotFinite { what, index } if what.starts_with("warm-up state") && index <= 1),
        "{err:?}"
    );
    // A linear reservoir with ρ = 50 blows up under a moderate teacher.
    let linear = EsnConfig {
        reservoir: ReservoirConfig {
            activation: crate::Activation::Identity,
            spectral_radius: 50.0,
            ..small_config().reservoir
        },
        ..small_config()
    }
    .build(&mut crate::seeded_rng(0))
    .unwrap();
    let steps = 500;
    let inputs = vec![1.0; 2 * steps];
    let teacher = vec![0.1; 2 * steps];
    let err = linear.warm_up(&inputs, Some(&teacher)).unwrap_err();
    let Error::NotFinite { index, .. } = err else {
        panic!("{err:?}")
    };
    // The same drive by hand: the state is finite before that step and not at it.
    let mut state = linear.zero_state();
    for t in 0..=index {
        let fed: &[f64] = if t == 0 {
            &[0.0, 0.0]
        } else {
            &teacher[2 * (t - 1)..2 * t]
        };
        linear.advance(&mut state, &inputs[2 * t..2 * t + 2], fed);
        let finite = state.reservoir.as_slice().iter().all(|v| v.is_finite());
        assert_eq!(finite, t < index, "step {t}");
    }
}

#[test]
fn lms_on_features_whose_norm_overflows_is_an_error_not_a_zero_readout() {
    let config = EsnConfig {
        learner: EsnLearner::Lms(crate::readout::LmsConfig::default()),
        feedback_scaling: None,
        washout: 0,
        ..small_config()
    };
    // tanh keeps the states bounded; the inputs, fed to the readout too, square to ∞.
    assert!(config.input_to_readout);
    let mut esn = config.build(&mut crate::seeded_rng(0)).unwrap();
    let huge = vec![1e200; 2 * 20];
    let err = esn.fit(&[Sequence::new(&huge, &huge)]).unwrap_err();
    assert!(
        matches!(err, Error::NotFinite { what, index: 0 } if what.starts_with("LMS sample")),
        "{err:?}"
    );
    assert!(esn.readout().weights().iter().all(|&w| w == 0.0)); // kept: still untrained
    // The trainer alone: NLMS used to take a zero step and report success.
    let mut lms = Lms::new(2, 1, LmsConfig::default()).unwrap();
    lms.train(&[0.5, -0.5], &[1.0]).unwrap();
    let err = lms.train(&[1e200, 1e200], &[1.0]).unwrap_err();
    assert!(matches!(err, Error::NotFinite { index: 1, .. }), "{err:?}");
    assert_eq!(lms.samples(), 1);
}
