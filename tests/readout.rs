//! Readout: ridge regression on streaming normal equations, against independent solves.

use faer::Mat;
use faer::prelude::SolveLstsq;
use rand::RngExt;
use resq::readout::SolverUsed;
use resq::{Error, NormalEquations, Readout, Ridge, Solver};

/// Random row-major states (T × n, offset so they are not centred) and targets
/// (T × n_o) from a random linear map plus noise.
fn problem(t: usize, n: usize, n_o: usize, noise: f64, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let mut rng = resq::seeded_rng(seed);
    let xs: Vec<f64> = (0..t * n)
        .map(|_| rng.random_range(-1.0..1.0) + 0.3)
        .collect();
    let w: Vec<f64> = (0..n * n_o).map(|_| rng.random_range(-2.0..2.0)).collect();
    let mut ys = vec![0.0; t * n_o];
    for r in 0..t {
        for o in 0..n_o {
            let dot: f64 = (0..n).map(|i| w[o * n + i] * xs[r * n + i]).sum();
            ys[r * n_o + o] = dot + 0.7 - o as f64 + noise * rng.random_range(-1.0..1.0);
        }
    }
    (xs, ys)
}

fn accumulate(xs: &[f64], ys: &[f64], n: usize, n_o: usize) -> NormalEquations {
    let mut eq = NormalEquations::new(n, n_o).unwrap();
    eq.add_batch(xs, ys).unwrap();
    eq
}

/// Relative distance of two vectors, `‖a − b‖∞ / max(‖b‖∞, 1e-300)`.
fn rel(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let diff = a
        .iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    let scale = b.iter().fold(0.0f64, |m, y| m.max(y.abs()));
    diff / scale.max(1e-300)
}

/// Weights and intercept concatenated, for comparisons.
fn params(r: &Readout) -> Vec<f64> {
    r.weights().iter().chain(r.intercept()).copied().collect()
}

/// The independent solve: QR least squares on `[X 1; √λ I 0] W = [Y; 0]` (the intercept
/// column is not penalized), returned as `params` would.
fn qr_reference(xs: &[f64], ys: &[f64], n: usize, n_o: usize, ridge: &Ridge) -> Vec<f64> {
    let t = xs.len() / n;
    let cols = n + usize::from(ridge.fit_intercept);
    let a = Mat::<f64>::from_fn(t + n, cols, |r, c| match (r < t, c < n) {
        (true, true) => xs[r * n + c],
        (true, false) => 1.0,
        (false, true) => f64::from(u8::from(r - t == c)) * ridge.lambda.sqrt(),
        (false, false) => 0.0,
    });
    let b = Mat::<f64>::from_fn(t + n, n_o, |r, o| if r < t { ys[r * n_o + o] } else { 0.0 });
    let x = a.qr().solve_lstsq(&b);
    let mut out = vec![0.0; n_o * n];
    for o in 0..n_o {
        for i in 0..n {
            out[o * n + i] = x[(i, o)];
        }
    }
    out.extend((0..n_o).map(|o| if ridge.fit_intercept { x[(n, o)] } else { 0.0 }));
    out
}

/// Everything observable about an accumulator, bit for bit.
fn snapshot(eq: &NormalEquations) -> Vec<u64> {
    let m = eq.n_features() + 1;
    let mut v = vec![eq.samples() as u64, eq.total_weight().to_bits()];
    for j in 0..m {
        for i in j..m {
            v.push(eq.gram(i, j).to_bits());
        }
        for o in 0..eq.n_outputs() {
            v.push(eq.cross(j, o).to_bits());
        }
    }
    v
}

#[test]
fn agrees_with_qr_least_squares_on_the_augmented_system() {
    let (n, n_o) = (20, 2);
    let (xs, ys) = problem(300, n, n_o, 0.1, 1);
    let eq = accumulate(&xs, &ys, n, n_o);
    for lambda in [0.0, 0.1, 3.0] {
        for fit_intercept in [true, false] {
            for solver in [Solver::Cholesky, Solver::PseudoInverse { rcond: 1e-12 }] {
                let ridge = Ridge {
                    lambda,
                    fit_intercept,
                    solver,
                    ..Ridge::default()
                };
                let got = params(&eq.solve(&ridge).unwrap());
                let want = qr_reference(&xs, &ys, n, n_o, &ridge);
                let e = rel(&got, &want);
                assert!(
                    e <= 1e-8,
                    "λ={lambda} intercept={fit_intercept} {solver:?}: {e:e}"
                );
            }
        }
    }
}

#[test]
fn recovers_a_noiseless_linear_target_with_plain_least_squares() {
    let n = 12;
    let mut rng = resq::seeded_rng(2);
    let w: Vec<f64> = (0..n).map(|_| rng.random_range(-3.0..3.0)).collect();
    let b = -1.25;
    let xs: Vec<f64> = (0..100 * n).map(|_| rng.random_range(0.0..1.0)).collect();
    let ys: Vec<f64> = xs
        .chunks(n)
        .map(|x| x.iter().zip(&w).map(|(x, w)| x * w).sum::<f64>() + b)
        .collect();
    let readout = accumulate(&xs, &ys, n, 1)
        .solve(&Ridge::least_squares())
        .unwrap();
    assert!(rel(readout.weights(), &w) < 1e-10);
    assert!((readout.intercept()[0] - b).abs() < 1e-10);
    assert_eq!(readout.diagnostics().solver_used, SolverUsed::Cholesky);
    assert_eq!(readout.diagnostics().rank, n + 1);
    assert_eq!(readout.diagnostics().samples, 100);
}

#[test]
fn the_normal_equations_hold_for_the_solution() {
    let n = 10;
    let (xs, ys) = problem(200, n, 1, 0.5, 3);
    let lambda = 0.5;
    let ridge = Ridge {
        lambda,
        ..Ridge::default()
    };
    let r = accumulate(&xs, &ys, n, 1).solve(&ridge).unwrap();
    // Residuals r_t = y_t − w·x_t − b satisfy Xᵀr = λw and Σ r = 0 (b unpenalized).
    let res: Vec<f64> = xs
        .chunks(n)
        .zip(&ys)
        .map(|(x, y)| y - r.score(0, x))
        .collect();
    for i in 0..n {
        let xtr: f64 = xs.chunks(n).zip(&res).map(|(x, r)| x[i] * r).sum();
        assert!((xtr - lambda * r.weights()[i]).abs() < 1e-9, "feature {i}");
    }
    assert!(res.iter().sum::<f64>().abs() < 1e-9);
}

#[test]
fn weight_norm_is_non_increasing_in_lambda() {
    let n = 15;
    let (xs, ys) = problem(100, n, 2, 1.0, 4);
    let eq = accumulate(&xs, &ys, n, 2);
    let norm = |lambda: f64| {
        let r = eq
            .solve(&Ridge {
                lambda,
                ..Ridge::default()
            })
            .unwrap();
        r.weights().iter().map(|w| w * w).sum::<f64>().sqrt()
    };
    let mut last = f64::INFINITY;
    for lambda in [0.0, 1e-3, 1e-2, 0.1, 1.0, 10.0, 100.0, 1e4] {
        let now = norm(lambda);
        assert!(now <= last * (1.0 + 1e-12), "λ = {lambda}: {now} > {last}");
        last = now;
    }
}

#[test]
fn intercept_is_not_penalized() {
    let n = 6;
    let (mut xs, ys) = problem(80, n, 1, 0.3, 5);
    // Centre the states: the least-squares intercept is then mean(y) for every λ.
    for i in 0..n {
        let mean = xs.chunks(n).map(|x| x[i]).sum::<f64>() / 80.0;
        xs.chunks_mut(n).for_each(|x| x[i] -= mean);
    }
    let mean_y = ys.iter().sum::<f64>() / 80.0;
    let eq = accumulate(&xs, &ys, n, 1);
    for lambda in [0.0, 1.0, 1e3] {
        let r = eq
            .solve(&Ridge {
                lambda,
                ..Ridge::default()
            })
            .unwrap();
        assert!((r.intercept()[0] - mean_y).abs() < 1e-10, "λ = {lambda}");
    }
    // A huge λ shrinks the weights to ~0 but leaves the intercept where it was.
    let r = eq
        .solve(&Ridge {
            lambda: 1e12,
            ..Ridge::default()
        })
        .unwrap();
    assert!(r.weights().iter().all(|w| w.abs() < 1e-9));
}

#[test]
fn sliding_window_after_a_million_cycles_equals_a_fresh_fit() {
    // 10⁶ samples stream through a window of 400; rows are added in batches of 16 and
    // removed in a *different* grouping (one by one, and in batches of 8), the worst
    // case for cancellation.
    let (n, window, total) = (8, 400, 1_000_000);
    let (xs, ys) = problem(total, n, 1, 0.5, 6);
    let mut eq = NormalEquations::new(n, 1).unwrap();
    let mut removed = 0;
    for start in (0..total).step_by(16) {
        let end = (start + 16).min(total);
        let xs32: Vec<f32> = xs[start * n..end * n].iter().map(|&v| v as f32).collect();
        // f32 rows exercise the agent's path; targets stay f64.
        eq.add_batch(&xs32, &ys[start..end]).unwrap();
        while end - removed > window {
            let x: Vec<f64> = xs[removed * n..(removed + 1) * n]
                .iter()
                .map(|&v| v as f32 as f64)
                .collect();
            if removed % 16 < 8 {
                eq.remove(&x, &ys[removed..removed + 1]).unwrap();
                removed += 1;
            } else {
                let xs32: Vec<f32> = xs[removed * n..(removed + 8) * n]
                    .iter()
                    .map(|&v| v as f32)
                    .collect();
                eq.remove_batch(&xs32, &ys[removed..removed + 8]).unwrap();
                removed += 8;
            }
        }
    }
    assert_eq!(eq.samples(), total - removed);
    let win_xs: Vec<f32> = xs[removed * n..].iter().map(|&v| v as f32).collect();
    let mut fresh = NormalEquations::new(n, 1).unwrap();
    fresh.add_batch(&win_xs, &ys[removed..]).unwrap();
    for lambda in [0.0, 1e-3] {
        let ridge = Ridge {
            lambda,
            ..Ridge::default()
        };
        let got = params(&eq.solve(&ridge).unwrap());
        let want = params(&fresh.solve(&ridge).unwrap());
        let e = rel(&got, &want);
        assert!(e <= 1e-8, "λ = {lambda}: relative drift {e:e}");
    }
    // The accumulated sums themselves agree far below 1e-8.
    let m = n + 1;
    for j in 0..m {
        for i in j..m {
            let (a, b) = (eq.gram(i, j), fresh.gram(i, j));
            assert!(
                (a - b).abs() <= 1e-11 * b.abs().max(1.0),
                "gram({i},{j}) {a} vs {b}"
            );
        }
    }
}

#[test]
fn same_batches_removed_cancel_exactly() {
    let n = 9;
    let (xs, ys) = problem(600, n, 1, 0.5, 7);
    let mut eq = NormalEquations::new(n, 1).unwrap();
    eq.add_batch(&xs[..200 * n], &ys[..200]).unwrap();
    let before = snapshot(&eq);
    for round in 0..200 {
        let s = (round % 2) * 200 + 200;
        eq.add_batch(&xs[s * n..(s + 200) * n], &ys[s..s + 200])
            .unwrap();
        eq.remove_batch(&xs[s * n..(s + 200) * n], &ys[s..s + 200])
            .unwrap();
    }
    assert_eq!(snapshot(&eq), before);
    eq.remove_batch(&xs[..200 * n], &ys[..200]).unwrap();
    assert_eq!(eq.samples(), 0);
    assert!(snapshot(&eq)[1..].iter().all(|&b| f64::from_bits(b) == 0.0));
}

#[test]
fn merge_equals_one_accumulator_fed_both_halves() {
    let (n, n_o) = (11, 3);
    let (xs, ys) = problem(500, n, n_o, 0.2, 8);
    let mut a = accumulate(&xs[..250 * n], &ys[..250 * n_o], n, n_o);
    let b = accumulate(&xs[250 * n..], &ys[250 * n_o..], n, n_o);
    a.merge(&b).unwrap();
    let whole = accumulate(&xs, &ys, n, n_o);
    assert_eq!(a.samples(), whole.samples());
    let ridge = Ridge::default();
    let e = rel(
        &params(&a.solve(&ridge).unwrap()),
        &params(&whole.solve(&ridge).unwrap()),
    );
    assert!(e < 1e-12, "{e:e}");
}

#[test]
fn f32_batches_equal_f64_batches_of_the_same_values() {
    let n = 7;
    let (xs, ys) = problem(300, n, 1, 0.1, 9);
    let xs32: Vec<f32> = xs.iter().map(|&v| v as f32).collect();
    let xs64: Vec<f64> = xs32.iter().map(|&v| v as f64).collect();
    let mut a = NormalEquations::new(n, 1).unwrap();
    a.add_batch(&xs32, &ys).unwrap();
    let mut b = NormalEquations::new(n, 1).unwrap();
    b.add_batch(&xs64, &ys).unwrap();
    assert_eq!(snapshot(&a), snapshot(&b));
}

#[test]
fn single_adds_weights_and_batches_agree() {
    let n = 5;
    let (xs, ys) = problem(40, n, 1, 0.1, 10);
    let batch = accumulate(&xs, &ys, n, 1);
    let mut singles = NormalEquations::new(n, 1).unwrap();
    let mut weighted = NormalEquations::new(n, 1).unwrap();
    for (x, y) in xs.chunks(n).zip(ys.chunks(1)) {
        singles.add(x, y).unwrap();
    }
    // Weight 2 on the first half of the rows equals adding them twice.
    let mut twice = NormalEquations::new(n, 1).unwrap();
    twice.add_batch(&xs, &ys).unwrap();
    twice.add_batch(&xs[..20 * n], &ys[..20]).unwrap();
    let w: Vec<f64> = (0..40).map(|r| if r < 20 { 2.0 } else { 1.0 }).collect();
    weighted.add_batch_weighted(&xs, &ys, &w).unwrap();
    assert_eq!(weighted.total_weight(), 60.0);
    let ridge = Ridge::default();
    let p = |eq: &NormalEquations| params(&eq.solve(&ridge).unwrap());
    assert!(rel(&p(&singles), &p(&batch)) < 1e-12);
    assert!(rel(&p(&weighted), &p(&twice)) < 1e-12);
    // Removing the weighted rows with their weights empties it.
    weighted.remove_batch_weighted(&xs, &ys, &w).unwrap();
    assert_eq!(weighted.samples(), 0);
}

#[test]
fn singular_system_errors_with_cholesky_and_pinv_gives_minimum_norm() {
    // Features [a, a, b]: column 0 and 1 identical, rank 2 (+ intercept).
    let mut rng = resq::seeded_rng(11);
    let t = 50;
    let (mut x3, mut x2, mut ys) = (vec![], vec![], vec![]);
    for _ in 0..t {
        let (a, b) = (rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
        x3.extend([a, a, b]);
        x2.extend([a, b]);
        ys.push(3.0 * a - b + 0.5 + 0.1 * rng.random_range(-1.0..1.0));
    }
    let eq = accumulate(&x3, &ys, 3, 1);
    let chol = Ridge {
        lambda: 0.0,
        fit_intercept: true,
        solver: Solver::Cholesky,
        ..Ridge::default()
    };
    match eq.solve(&chol) {
        Err(Error::Singular {
            size, lambda, rank, ..
        }) => assert_eq!((size, lambda, rank), (4, 0.0, 3)),
        other => panic!("expected Singular, got {other:?}"),
    }
    // Minimum norm: the weight on a is split evenly between the two copies
    // (w = [wa/2, wa/2, wb] is the least-norm point on the solution line).
    let reduced = accumulate(&x2, &ys, 2, 1)
        .solve(&Ridge {
            solver: Solver::Cholesky,
            ..chol
        })
        .unwrap();
    let (wa, wb) = (reduced.weights()[0], reduced.weights()[1]);
    for solver in [
        Solver::PseudoInverse { rcond: 1e-12 },
        Solver::CholeskyOrPseudoInverse { rcond: 1e-12 },
    ] {
        let r = eq.solve(&Ridge { solver, ..chol }).unwrap();
        let want = [wa / 2.0, wa / 2.0, wb, reduced.intercept()[0]];
        assert!(
            rel(&params(&r), &want) < 1e-9,
            "{solver:?}: {:?}",
            params(&r)
        );
        let d = r.diagnostics();
        assert_eq!((d.rank, d.solver_used), (3, SolverUsed::PseudoInverse));
        assert!(d.condition_estimate.is_infinite() || d.condition_estimate > 1e12);
    }
    // A positive λ makes it definite: the fallback then uses Cholesky.
    let r = eq
        .solve(&Ridge {
            lambda: 1e-3,
            ..Ridge::default()
        })
        .unwrap();
    assert_eq!(r.diagnostics().solver_used, SolverUsed::Cholesky);
}

#[test]
fn every_error_path_is_typed_and_leaves_the_accumulator_unchanged() {
    let (n, n_o) = (3, 2);
    let (xs, ys) = problem(10, n, n_o, 0.1, 12);
    let mut eq = accumulate(&xs, &ys, n, n_o);
    let before = snapshot(&eq);
    let x = &xs[..n];
    let y = &ys[..n_o];
    let mut nan_x = xs.clone();
    nan_x[7] = f64::NAN;
    let mut inf_y = ys.clone();
    inf_y[5] = f64::INFINITY;
    let dim = |r: resq::Result<()>, w: &str| match r {
        Err(Error::DimensionMismatch { what, .. }) => assert_eq!(what, w),
        other => panic!("expected DimensionMismatch({w}), got {other:?}"),
    };
    dim(eq.add(&x[..2], y), "state");
    dim(eq.add(x, &y[..1]), "target");
    dim(eq.remove(x, &[1.0, 2.0, 3.0]), "target");
    dim(eq.add_batch(&xs[..4], &ys[..2]), "states");
    dim(eq.add_batch(&xs[..6], &ys[..2]), "targets");
    dim(eq.remove_batch(&xs[..6], &ys[..3]), "targets");
    dim(eq.add_batch_weighted(&xs[..6], &ys[..4], &[1.0]), "weights");
    assert!(matches!(
        eq.add_batch(&nan_x, &ys),
        Err(Error::NotFinite {
            what: "states",
            index: 7
        })
    ));
    assert!(matches!(
        eq.add_batch(&xs, &inf_y),
        Err(Error::NotFinite {
            what: "targets",
            index: 5
        })
    ));
    assert!(matches!(
        eq.add(&[1.0, f64::NAN, 0.0], y),
        Err(Error::NotFinite {
            what: "states",
            index: 1
        })
    ));
    // Finite states whose squares overflow: an error too (and nothing changes), not an
    // infinite Gram matrix.
    let huge = [1e200, 0.0, 1.0];
    assert!(matches!(
        eq.add_batch(&huge, &ys[..2]),
        Err(Error::NotFinite { what, index: 0 }) if what.contains("overflow")
    ));
    let nan32 = [1.0f32, 2.0, f32::NAN];
    assert!(matches!(
        eq.add_batch(&nan32, &ys[..2]),
        Err(Error::NotFinite {
            what: "states",
            index: 2
        })
    ));
    assert!(matches!(
        eq.add_weighted(x, y, -1.0),
        Err(Error::InvalidParameter { name: "weight", .. })
    ));
    assert!(matches!(
        eq.add_weighted(x, y, f64::NAN),
        Err(Error::InvalidParameter { name: "weight", .. })
    ));
    let eleven: Vec<f64> = xs.iter().chain(&xs[..n]).copied().collect();
    let eleven_y: Vec<f64> = ys.iter().chain(&ys[..n_o]).copied().collect();
    assert!(matches!(
        eq.remove_batch(&eleven, &eleven_y),
        Err(Error::NotEnoughSamples {
            what: "remove",
            needed: 11,
            available: 10
        })
    ));
    assert!(matches!(
        eq.remove_weighted(x, y, 100.0),
        Err(Error::InvalidParameter { name: "weight", .. })
    ));
    let other = NormalEquations::new(n + 1, n_o).unwrap();
    assert!(matches!(
        eq.merge(&other),
        Err(Error::DimensionMismatch { .. })
    ));
    let bad_ridge = Ridge {
        lambda: f64::NAN,
        ..Ridge::default()
    };
    assert!(matches!(
        eq.solve(&bad_ridge),
        Err(Error::InvalidParameter { name: "lambda", .. })
    ));
    let bad_rcond = Ridge {
        solver: Solver::CholeskyOrPseudoInverse { rcond: 1.5 },
        ..Ridge::default()
    };
    assert!(matches!(
        eq.solve(&bad_rcond),
        Err(Error::InvalidParameter { name: "rcond", .. })
    ));
    assert_eq!(snapshot(&eq), before);

    let mut empty = NormalEquations::new(n, n_o).unwrap();
    let empty_before = snapshot(&empty);
    assert!(matches!(
        empty.solve(&Ridge::default()),
        Err(Error::NotEnoughSamples { what: "solve", .. })
    ));
    assert!(matches!(
        empty.remove(x, y),
        Err(Error::NotEnoughSamples { what: "remove", .. })
    ));
    assert_eq!(snapshot(&empty), empty_before);
    assert!(matches!(
        NormalEquations::new(0, 1),
        Err(Error::InvalidParameter { .. })
    ));
    assert!(matches!(
        NormalEquations::new(1, 0),
        Err(Error::InvalidParameter { .. })
    ));
}

#[test]
fn predictions_agree_across_entry_points() {
    let (n, n_o) = (6, 2);
    let (xs, ys) = problem(50, n, n_o, 0.1, 13);
    let r = accumulate(&xs, &ys, n, n_o)
        .solve(&Ridge::default())
        .unwrap();
    let batch = r.predict_batch(&xs).unwrap();
    for (row, x) in xs.chunks(n).enumerate() {
        let p = r.predict(x).unwrap();
        let mut into = [0.0; 2];
        r.predict_into(x, &mut into).unwrap();
        for o in 0..n_o {
            assert!((batch[row * n_o + o] - p[o]).abs() < 1e-12);
            assert_eq!(p[o], into[o]);
            assert_eq!(p[o], r.score(o, x));
        }
    }
    assert!(matches!(
        r.predict_scalar(&xs[..n]),
        Err(Error::DimensionMismatch {
            what: "outputs",
            ..
        })
    ));
    assert!(matches!(
        r.predict(&xs[..n - 1]),
        Err(Error::DimensionMismatch { .. })
    ));
    assert!(matches!(
        r.predict_batch(&xs[..n + 1]),
        Err(Error::DimensionMismatch { .. })
    ));
    assert!(matches!(
        r.predict(&[f64::NAN; 6]),
        Err(Error::NotFinite { .. })
    ));
    let zeros = Readout::zeros(n, 1);
    assert_eq!(zeros.predict_scalar(&xs[..n]).unwrap(), 0.0);
    assert_eq!(zeros.diagnostics().solver_used, SolverUsed::NotFitted);
    assert!(Readout::new(vec![f64::INFINITY], vec![0.0]).is_err());
    assert!(Readout::new(vec![1.0], vec![]).is_err());
}

#[cfg(feature = "serde")]
#[test]
fn serde_round_trips_and_rejects_tampered_files() {
    let (n, n_o) = (4, 2);
    let (xs, ys) = problem(30, n, n_o, 0.1, 14);
    let r = accumulate(&xs, &ys, n, n_o)
        .solve(&Ridge::default())
        .unwrap();
    let json = serde_json::to_string(&r).unwrap();
    let back: Readout = serde_json::from_str(&json).unwrap();
    assert_eq!(back, r);
    assert_eq!(params(&back), params(&r)); // bit-identical values
    let ridge = Ridge {
        lambda: 0.25,
        fit_intercept: false,
        solver: Solver::PseudoInverse { rcond: 1e-9 },
        ..Ridge::default()
    };
    let back: Ridge = serde_json::from_str(&serde_json::to_string(&ridge).unwrap()).unwrap();
    assert_eq!(back, ridge);

    let tampered = [
        r#"{"n_features":3,"weights":[1,2,3,4,5,6,7,8],"intercept":[0,0]}"#, // wrong shape
        r#"{"n_features":0,"weights":[],"intercept":[0]}"#,                  // no features
        r#"{"n_features":1,"weights":[1,2],"intercept":[]}"#,                // no outputs
        r#"{"n_features":1,"weights":[null],"intercept":[0]}"#, // NaN is written as null
        r#"{"n_features":1,"weights":[1e999],"intercept":[0]}"#, // infinity
    ];
    for t in tampered {
        assert!(serde_json::from_str::<Readout>(t).is_err(), "accepted {t}");
    }
    let bad_ridge = r#"{"lambda":-1.0,"fit_intercept":true,"solver":"Cholesky"}"#;
    assert!(serde_json::from_str::<Ridge>(bad_ridge).is_err());
    let ok_ridge = r#"{"lambda":1.0,"fit_intercept":true,"solver":"Cholesky"}"#;
    assert!(serde_json::from_str::<Ridge>(ok_ridge).is_ok());
}

#[test]
fn cached_batch_sums_slide_a_window_exactly() {
    let (n, batch, batches) = (10, 50, 60);
    let (xs, ys) = problem(batch * batches, n, 1, 0.3, 15);
    let rows = |b: usize| {
        (
            &xs[b * batch * n..(b + 1) * batch * n],
            &ys[b * batch..(b + 1) * batch],
        )
    };
    let mut eq = NormalEquations::new(n, 1).unwrap();
    let mut window = std::collections::VecDeque::new();
    for b in 0..batches {
        let (x, y) = rows(b);
        let sums = eq.batch_sums(x, y).unwrap();
        eq.add_sums(&sums).unwrap();
        window.push_back(sums);
        if window.len() > 5 {
            eq.remove_sums(&window.pop_front().unwrap()).unwrap();
        }
    }
    let mut fresh = NormalEquations::new(n, 1).unwrap();
    for b in batches - 5..batches {
        let (x, y) = rows(b);
        fresh.add_batch(x, y).unwrap();
    }
    let ridge = Ridge::least_squares();
    let e = rel(
        &params(&eq.solve(&ridge).unwrap()),
        &params(&fresh.solve(&ridge).unwrap()),
    );
    assert!(e < 1e-12, "{e:e}");

    // Errors: other sizes, or removing more rows than are held; nothing changes.
    let before = snapshot(&eq);
    let mut other = NormalEquations::new(n + 1, 1).unwrap();
    let foreign = other.batch_sums(&xs[..(n + 1) * 2], &ys[..2]).unwrap();
    assert!(matches!(
        eq.add_sums(&foreign),
        Err(Error::DimensionMismatch { .. })
    ));
    assert!(matches!(
        eq.remove_sums(&foreign),
        Err(Error::DimensionMismatch { .. })
    ));
    let (x, y) = rows(0);
    assert!(matches!(
        eq.batch_sums(&x[1..], y),
        Err(Error::DimensionMismatch { .. })
    ));
    let mut small = NormalEquations::new(n, 1).unwrap();
    let sums = small.batch_sums(x, y).unwrap();
    assert!(matches!(
        small.remove_sums(&sums),
        Err(Error::NotEnoughSamples { .. })
    ));
    assert_eq!(snapshot(&eq), before);
}

/// Rows per thread part in `NormalEquations` (its `MIN_PART_ROWS`): batches of twice
/// this many rows use two threads.
const MIN_ROWS: usize = 256;

#[test]
fn threaded_batches_agree_with_sequential_ones() {
    let mut rng = resq::seeded_rng(77);
    let (n, rows) = (30, 5_000);
    let xs: Vec<f64> = (0..rows * n)
        .map(|_| rand::RngExt::random_range(&mut rng, -1.0..1.0))
        .collect();
    let ys: Vec<f64> = (0..rows).map(|i| (i % 7) as f64).collect();
    let mut seq = NormalEquations::new(n, 1).unwrap();
    let mut par = NormalEquations::new(n, 1).unwrap().with_threads(2).unwrap();
    seq.add_batch(&xs, &ys).unwrap();
    par.add_batch(&xs, &ys).unwrap();
    for i in 0..=n {
        for j in 0..=i {
            let (a, b) = (seq.gram(i, j), par.gram(i, j));
            assert!(
                (a - b).abs() <= 1e-12 * a.abs().max(1.0),
                "gram({i},{j}): {a} vs {b}"
            );
        }
    }
    for threads in [2, 3] {
        let mut par = NormalEquations::new(n, 1)
            .unwrap()
            .with_threads(threads)
            .unwrap();
        let weights: Vec<f64> = (0..rows).map(|i| 0.5 + (i % 3) as f64).collect();
        let mut seq = NormalEquations::new(n, 1).unwrap();
        seq.add_batch_weighted(&xs, &ys, &weights).unwrap();
        par.add_batch_weighted(&xs, &ys, &weights).unwrap();
        assert_eq!(par.samples(), rows);
        for i in 0..=n {
            for j in 0..=i {
                let (a, b) = (seq.gram(i, j), par.gram(i, j));
                assert!(
                    (a - b).abs() <= 1e-12 * a.abs().max(1.0),
                    "{threads} threads gram({i},{j}): {a} vs {b}"
                );
            }
            let (a, b) = (seq.cross(i, 0), par.cross(i, 0));
            assert!(
                (a - b).abs() <= 1e-12 * a.abs().max(1.0),
                "{threads} threads cross({i}): {a} vs {b}"
            );
        }
        // Bad values in the last thread's part, and then also in the first: the one
        // first in batch order is named, with its index in the whole batch, and nothing
        // changes.
        let mut bad = xs.clone();
        bad[(rows - 10) * n + 3] = f64::INFINITY;
        bad[(rows - 1) * n] = f64::NAN;
        let before = (par.samples(), par.gram(3, 3), par.cross(3, 0));
        assert!(matches!(
            par.add_batch(&bad, &ys),
            Err(resq::Error::NotFinite { what: "states", index }) if index == (rows - 10) * n + 3
        ));
        bad[5 * n + 1] = f64::NAN;
        assert!(matches!(
            par.add_batch(&bad, &ys),
            Err(resq::Error::NotFinite { what: "states", index }) if index == 5 * n + 1
        ));
        assert_eq!((par.samples(), par.gram(3, 3), par.cross(3, 0)), before);
        // Same thread count, same bits.
        let mut again = NormalEquations::new(n, 1)
            .unwrap()
            .with_threads(threads)
            .unwrap();
        again.add_batch_weighted(&xs, &ys, &weights).unwrap();
        for i in 0..=n {
            for j in 0..=i {
                assert_eq!(again.gram(i, j).to_bits(), par.gram(i, j).to_bits());
            }
            assert_eq!(again.cross(i, 0).to_bits(), par.cross(i, 0).to_bits());
        }
        // Parts whose sums are finite but whose total overflows: an error too.
        let big = vec![6.25e152; 2 * MIN_ROWS]; // 256 squares ≈ 1.0e308 per part
        let mut one = NormalEquations::new(1, 1)
            .unwrap()
            .with_threads(threads)
            .unwrap();
        assert!(matches!(
            one.add_batch(&big, &vec![0.0; 2 * MIN_ROWS]),
            Err(resq::Error::NotFinite { what, .. }) if what.contains("overflow")
        ));
        assert_eq!(one.samples(), 0);
        // Batches that are each fine but whose running sums would overflow: refused, by
        // adding, by kept sums and by merging, and the accumulator keeps its one row.
        let mut full = NormalEquations::new(1, 1).unwrap();
        full.add(&[1e154], &[0.0]).unwrap();
        let overflow = |r: resq::Result<()>| {
            assert!(
                matches!(r, Err(resq::Error::NotFinite { what, index: 0 }) if what.contains("running sums")),
                "{r:?}"
            )
        };
        overflow(full.add(&[1e154], &[0.0]));
        let sums = full.batch_sums(&[1e154], &[0.0]).unwrap();
        overflow(full.add_sums(&sums));
        overflow(full.merge(&full.clone()));
        assert_eq!((full.samples(), full.gram(0, 0)), (1, 1e308));
        // And a state × target product that overflows while the squares do not.
        assert!(matches!(
            one.add_batch(&[1e150], &[1e200]),
            Err(resq::Error::NotFinite { what, .. }) if what.contains("overflow")
        ));
    }
    assert!(matches!(
        NormalEquations::new(n, 1).unwrap().with_threads(0),
        Err(resq::Error::InvalidParameter {
            name: "threads",
            ..
        })
    ));
}

#[test]
fn removing_samples_that_were_never_added_is_an_error_and_changes_nothing() {
    let mut eq = NormalEquations::new(2, 1).unwrap();
    eq.add(&[1.0, 0.5], &[1.0]).unwrap();
    eq.add(&[0.2, -0.3], &[0.0]).unwrap();
    let before = (eq.samples(), eq.gram(0, 0), eq.gram(1, 1), eq.cross(0, 0));
    // Feature 0 holds 1.0² + 0.2² = 1.04; removing a row with x0 = 3 would leave −7.96.
    match eq.remove(&[3.0, 0.0], &[0.0]) {
        Err(Error::RemovedMoreThanAdded { feature, remaining }) => {
            assert_eq!(feature, 0);
            assert!((remaining - (1.04 - 9.0)).abs() < 1e-12, "{remaining}");
        }
        other => panic!("expected RemovedMoreThanAdded, got {other:?}"),
    }
    let batch: [f32; 4] = [0.0, 0.0, 0.0, 5.0];
    assert!(matches!(
        eq.remove_batch(&batch, &[0.0, 0.0]),
        Err(Error::RemovedMoreThanAdded { feature: 1, .. })
    ));
    let mut other = NormalEquations::new(2, 1).unwrap();
    let foreign = other.batch_sums(&[4.0f32, 4.0], &[1.0]).unwrap();
    assert!(matches!(
        eq.remove_sums(&foreign),
        Err(Error::RemovedMoreThanAdded { feature: 0, .. })
    ));
    assert_eq!(
        (eq.samples(), eq.gram(0, 0), eq.gram(1, 1), eq.cross(0, 0)),
        before
    );
    // Removing what was added, in another grouping, is still fine.
    eq.remove_batch(&[1.0, 0.5, 0.2, -0.3], &[1.0, 0.0])
        .unwrap();
    assert_eq!(eq.samples(), 0);
}

#[test]
fn predictions_that_overflow_are_errors_not_infinities() {
    let r = Readout::new(vec![1e308, 1e308], vec![0.0]).unwrap();
    let x = [1.0, 1.0]; // finite, but 1e308 + 1e308 overflows
    let prediction_overflow = |e: Error| match e {
        Error::NotFinite { what, index: 0 } => assert!(what.starts_with("prediction"), "{what}"),
        other => panic!("expected an overflowing prediction, got {other:?}"),
    };
    prediction_overflow(r.predict(&x).unwrap_err());
    prediction_overflow(r.predict_scalar(&x).unwrap_err());
    prediction_overflow(r.predict_batch(&x).unwrap_err());
    let mut out = [0.0];
    prediction_overflow(r.predict_into(&x, &mut out).unwrap_err());
    // The same readout on a state that does not overflow answers.
    assert_eq!(r.predict(&[1.0, -1.0]).unwrap(), vec![0.0]);
}

#[test]
#[should_panic(expected = "Readout::score: state length")]
fn score_with_a_short_state_panics_in_every_build() {
    let r = Readout::new(vec![1.0, 2.0, 3.0], vec![0.0]).unwrap();
    let _ = r.score(0, &[1.0, 2.0]);
}

#[test]
fn a_solve_that_overflows_names_lambda_or_the_solution() {
    // λ so large that λ + Σx² overflows (Σx² = 1e300): the user's λ is named.
    let mut big_states = NormalEquations::new(2, 1).unwrap();
    big_states.add(&[1e150, 1.0], &[1.0]).unwrap();
    let huge_lambda = Ridge {
        lambda: f64::MAX,
        ..Ridge::default()
    };
    let r = big_states.solve(&huge_lambda);
    assert!(
        matches!(r, Err(Error::InvalidParameter { name: "lambda", .. })),
        "{r:?}"
    );
    // Targets of 1e306 from states of 1e-3 with a tiny ridge: the weights (1e309) overflow, and the error says the
    // solve overflowed (not that the user passed non-finite weights).
    let mut eq = NormalEquations::new(2, 1).unwrap();
    for t in 0..10 {
        let t = t as f64;
        eq.add(&[1e-3 * t, 1e-3 * (t * 0.7).sin()], &[1e306 * t])
            .unwrap();
    }
    match eq.solve(&Ridge {
        lambda: 1e-300,
        ..Ridge::default()
    }) {
        Err(Error::NotFinite { what, .. }) => assert!(what.starts_with("solution"), "{what}"),
        Ok(r) => panic!(
            "expected an overflowing solve, got weights {:?}",
            r.weights()
        ),
        Err(other) => panic!("expected NotFinite for the solution, got {other:?}"),
    }
}

/// A huge λ beside the unpenalized intercept is a badly scaled but well-posed system:
/// the weights go to r/λ and the intercept to the targets' mean. It is solved by
/// Cholesky (judged on its Jacobi-scaled pivots); the pseudo-inverse it fell back to
/// dropped the intercept's direction and returned an intercept of ≈ 0 from λ ≈ 10¹⁰⁰ on.
#[test]
fn a_huge_lambda_leaves_the_intercept_at_the_target_mean() {
    let (xs, ys) = problem(60, 3, 2, 0.1, 9);
    let mut eq = NormalEquations::new(3, 2).unwrap();
    eq.add_batch(&xs, &ys).unwrap();
    // The means, summed independently of the accumulator.
    let mean = |o: usize| ys.iter().skip(o).step_by(2).sum::<f64>() / 60.0;
    for lambda in [1e100, 1e200, 1e300] {
        let readout = eq
            .solve(&Ridge {
                lambda,
                ..Ridge::default()
            })
            .unwrap();
        let d = readout.diagnostics();
        assert_eq!(d.solver_used, SolverUsed::Cholesky, "λ = {lambda:e}");
        assert!(d.condition_estimate < 10.0, "{}", d.condition_estimate);
        for o in 0..2 {
            let b = readout.intercept()[o];
            assert!(
                (b - mean(o)).abs() <= 1e-12 * mean(o).abs(),
                "{b} vs {}",
                mean(o)
            );
        }
        // Each weight is Σ x_i (y − ȳ) / λ to first order: far below 1/λ · 60 · 10.
        assert!(readout.weights().iter().all(|w| w.abs() < 600.0 / lambda));
    }
    // A singular system is still diagnosed as one: a feature that copies another.
    let mut copied = NormalEquations::new(2, 1).unwrap();
    for t in 0..20 {
        let x = (t as f64 * 0.7).sin();
        copied.add(&[x, x], &[2.0 * x + 1.0]).unwrap();
    }
    let d = *copied.solve(&Ridge::least_squares()).unwrap().diagnostics();
    assert_eq!((d.rank, d.solver_used), (2, SolverUsed::PseudoInverse));
}
