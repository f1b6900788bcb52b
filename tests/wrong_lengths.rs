//! Every public stepping and product function called with wrong lengths: a typed error or
//! the documented panic, never garbage or a read out of bounds.

use resq::reservoir::{ProductPrecision, WeightLayout};
use resq::{
    Candidates, Error, Reservoir, ReservoirConfig, State, WeightDistribution, WeightStorage,
    seeded_rng,
};

/// Reservoirs of every product layout and precision, 2 000 units (the size whose kernels
/// read out of bounds before the lengths were checked) down to 40.
fn every_layout() -> Vec<Reservoir> {
    let general = WeightDistribution::Uniform {
        low: -1.0,
        high: 1.0,
    };
    let mut configs = Vec::new();
    for precision in [ProductPrecision::F32, ProductPrecision::F64] {
        let base = ReservoirConfig {
            units: 40,
            inputs: 3,
            precision,
            ..ReservoirConfig::paper()
        };
        configs.extend([
            ReservoirConfig {
                units: 2_000,
                density: 0.01,
                ..base.clone()
            },
            base.clone(),
            ReservoirConfig {
                weights: general.clone(),
                ..base.clone()
            },
            ReservoirConfig {
                storage: WeightStorage::Dense,
                ..base.clone()
            },
            ReservoirConfig {
                spectral_radius: 0.0,
                ..base.clone()
            },
        ]);
    }
    let reservoirs: Vec<Reservoir> = configs
        .iter()
        .map(|c| c.build(&mut seeded_rng(1)).unwrap())
        .collect();
    let layouts: Vec<WeightLayout> = reservoirs.iter().map(Reservoir::layout).collect();
    use WeightLayout::{Dense, SignedSparse, Sparse, Zero};
    let each = [SignedSparse, SignedSparse, Sparse, Dense, Zero];
    assert_eq!(layouts, [each, each].concat());
    reservoirs
}

fn is_dimension_error(result: resq::Result<()>, what: &str) -> bool {
    matches!(result, Err(Error::DimensionMismatch { what: w, .. }) if w == what)
}

#[test]
fn step_and_candidates_return_dimension_errors_and_leave_the_state_alone() {
    for r in every_layout() {
        let n = r.units();
        let layout = r.layout();
        for len in [0, 3, n - 1, n + 1] {
            let mut short = State::from_vec(vec![0.25; len]);
            assert!(
                is_dimension_error(r.step(&mut short, &[0.1, 0.2, 0.3]), "state"),
                "{layout:?}, state of {len}"
            );
            assert_eq!(short.as_slice(), vec![0.25; len].as_slice());
            let mut out = Candidates::new();
            let result = r.candidates(&short, &[0.0; 3], &[2], &[-1.0, 1.0], &mut out);
            assert!(is_dimension_error(result, "state"), "{layout:?}");
        }
        let mut x = r.zero_state();
        for input in [&[][..], &[1.0, 2.0], &[1.0, 2.0, 3.0, 4.0]] {
            assert!(is_dimension_error(r.step(&mut x, input), "input"));
            let mut out = Candidates::new();
            let result = r.candidates(&x, input, &[2], &[-1.0, 1.0], &mut out);
            assert!(is_dimension_error(result, "input"), "{layout:?}");
        }
        assert_eq!(x, r.zero_state());
        let mut out = Candidates::new();
        let odd = r.candidates(&x, &[0.0; 3], &[1, 2], &[1.0, 2.0, 3.0], &mut out);
        assert!(is_dimension_error(odd, "alternatives"), "{layout:?}");
        for varied in [&[][..], &[3], &[2, 2]] {
            let result = r.candidates(&x, &[0.0; 3], varied, &[1.0; 2], &mut out);
            assert!(
                matches!(result, Err(Error::InvalidParameter { name: "varied", .. })),
                "{varied:?}"
            );
        }
        assert!(is_dimension_error(r.run(&[1.0; 4]).map(drop), "inputs"));
    }
}

/// Runs `f` and returns its panic message (it must panic).
fn panic_message(f: impl FnOnce()) -> String {
    let payload = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f))
        .expect_err("a wrong length must panic");
    payload
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_default()
}

#[test]
fn the_unchecked_functions_panic_with_their_documented_message_on_every_layout() {
    for r in every_layout() {
        let n = r.units();
        let layout = r.layout();
        for len in [0, 3, n - 1, n + 1] {
            let message = panic_message(|| {
                let mut short = State::from_vec(vec![0.25; len]);
                r.step_unchecked(&mut short, &[0.1, 0.2, 0.3]);
            });
            assert!(
                message.contains(&format!("state has {len} units")),
                "{layout:?}: {message}"
            );
            let message = panic_message(|| {
                let short = State::from_vec(vec![0.25; len]);
                let mut out = Candidates::new();
                r.candidates_unchecked(&short, &[0.0; 3], &[2], &[-1.0, 1.0], &mut out);
            });
            assert!(
                message.contains(&format!("state has {len} units")),
                "{message}"
            );
        }
        for input in [&[][..], &[1.0, 2.0], &[1.0, 2.0, 3.0, 4.0]] {
            let message = panic_message(|| r.step_unchecked(&mut r.zero_state(), input));
            let expected = format!("input {} values", input.len());
            assert!(message.contains(&expected), "{message}");
            let message = panic_message(|| {
                let mut out = Candidates::new();
                r.candidates_unchecked(&r.zero_state(), input, &[2], &[1.0], &mut out);
            });
            let expected = format!("base_input {} values", input.len());
            assert!(message.contains(&expected), "{message}");
        }
        for varied in [&[][..], &[3]] {
            let message = panic_message(|| {
                let mut out = Candidates::new();
                r.candidates_unchecked(&r.zero_state(), &[0.0; 3], varied, &[1.0], &mut out);
            });
            assert!(
                message.contains("varied must list input indices < 3"),
                "{message}"
            );
        }
        let message = panic_message(|| {
            let mut out = Candidates::new();
            r.candidates_unchecked(&r.zero_state(), &[0.0; 3], &[1, 2], &[1.0; 3], &mut out);
        });
        assert!(
            message.contains("not a multiple of varied's 2"),
            "{message}"
        );
    }
}

#[test]
#[should_panic(expected = "candidate 2 of 2")]
fn a_candidate_index_past_the_end_panics() {
    let r = every_layout().swap_remove(1);
    let mut out = Candidates::new();
    r.candidates(&r.zero_state(), &[0.0; 3], &[2], &[-1.0, 1.0], &mut out)
        .unwrap();
    out.state(2);
}

#[test]
#[should_panic(expected = "commit into a state of 3 units from candidates of 40")]
fn committing_into_a_state_of_another_size_panics() {
    let r = every_layout().swap_remove(1);
    let mut out = Candidates::new();
    r.candidates(&r.zero_state(), &[0.0; 3], &[2], &[-1.0, 1.0], &mut out)
        .unwrap();
    out.commit(0, &mut State::zeros(3));
}

#[test]
fn the_dense_radius_checks_the_matrix_length() {
    let result = resq::spectral::dense_radius(3, &[1.0; 8], 0.0);
    assert!(matches!(
        result,
        Err(Error::DimensionMismatch {
            what: "matrix",
            expected: 9,
            found: 8
        })
    ));
    // n² wraps to 0 in usize: still a mismatch, not an n × n allocation.
    let wrapping = resq::spectral::dense_radius(1 << 32, &[], 0.0);
    assert!(matches!(
        wrapping,
        Err(Error::DimensionMismatch { found: 0, .. })
    ));
}

#[test]
fn the_dense_radius_names_a_bad_shift() {
    // A NaN shift is the caller's value, not a convergence failure.
    let a = [0.5, 0.0, 0.0, 0.25];
    assert!(matches!(
        resq::spectral::dense_radius(2, &a, f64::NAN),
        Err(Error::NotFinite { what: "shift", .. })
    ));
    // Finite, but the shifted diagonal overflows.
    assert!(matches!(
        resq::spectral::dense_radius(2, &[f64::MAX, 0.0, 0.0, 1.0], f64::MAX),
        Err(Error::OutOfRange { index: 0, .. })
    ));
    // Check against the hand value: eigenvalues 0.5 and 0.25, shifted by 1.
    assert_eq!(resq::spectral::dense_radius(2, &a, 1.0).unwrap(), 1.5);
}

#[test]
fn the_right_lengths_still_step_as_the_checked_functions_do() {
    // The panicking checks must not reject valid calls: unchecked and checked agree.
    for r in every_layout() {
        let (mut a, mut b) = (r.zero_state(), r.zero_state());
        for t in 0..5 {
            let u = [0.3 * t as f64, -0.2, 1.0];
            r.step(&mut a, &u).unwrap();
            r.step_unchecked(&mut b, &u);
        }
        assert_eq!(a, b, "{:?}", r.layout());
        assert!(a.as_slice().iter().all(|v| v.is_finite() && v.abs() <= 1.0));
    }
}
