//! Integration tests of the Reservoir: eq. (5) by hand, spectral radius,
//! weight statistics, candidates, boundedness, validation, serde, value stability.

use resq::init::WeightDistribution;
use resq::reservoir::WeightLayout;
use resq::spectral::{self, SpectralMethod};
use resq::{
    Activation, Candidates, Error, Reservoir, ReservoirConfig, State, WeightStorage, seeded_rng,
};

fn constant(v: f64) -> WeightDistribution {
    WeightDistribution::Discrete {
        values: vec![v],
        probabilities: vec![1.0],
    }
}

fn small(units: usize, inputs: usize) -> ReservoirConfig {
    ReservoirConfig {
        units,
        inputs,
        ..ReservoirConfig::paper()
    }
}

/// Plain f64 eq. (5) from the public weights, with `f64::tanh`.
fn reference_run(r: &Reservoir, inputs: &[f64]) -> Vec<f64> {
    let (n, m, alpha) = (r.units(), r.inputs(), r.config().leak_rate);
    let (w, w_in, b) = (r.weights_dense().unwrap(), r.input_weights(), r.bias());
    let mut x = vec![0.0; n];
    let mut out = Vec::new();
    for u in inputs.chunks(m) {
        let next: Vec<f64> = (0..n)
            .map(|i| {
                let z = (0..n).map(|j| w[i * n + j] * x[j]).sum::<f64>()
                    + (0..m).map(|c| w_in[i * m + c] * u[c]).sum::<f64>()
                    + b[i];
                let f = if r.config().activation == Activation::Identity {
                    z
                } else {
                    z.tanh()
                };
                (1.0 - alpha) * x[i] + alpha * f
            })
            .collect();
        x = next;
        out.extend_from_slice(&x);
    }
    out
}

fn bounded_inputs(steps: usize, m: usize, seed: u64) -> Vec<f64> {
    let d = WeightDistribution::Uniform {
        low: -1.0,
        high: 1.0,
    };
    let mut rng = seeded_rng(seed);
    (0..steps * m).map(|_| d.sample(&mut rng)).collect()
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn one_unit_matches_hand_computed_eq5() {
    // W = [0.5] (the single +1 rescaled to ρ = 0.5), W_in = 2, b = 0.1, α = 0.5.
    for activation in [Activation::TanhExact, Activation::Tanh] {
        let config = ReservoirConfig {
            units: 1,
            inputs: 1,
            leak_rate: 0.5,
            spectral_radius: 0.5,
            density: 1.0,
            weights: constant(1.0),
            input_weights: constant(2.0),
            bias: constant(0.1),
            activation,
            ..ReservoirConfig::paper()
        };
        let r = config.build(&mut seeded_rng(0)).unwrap();
        assert_eq!(r.weights_dense().unwrap(), vec![0.5]);
        let states = r.run(&[1.0, -0.5, 0.0]).unwrap();
        // x1 = ½ tanh(2.1); x2 = ½ x1 + ½ tanh(½ x1 − 1 + 0.1); x3 = ½ x2 + ½ tanh(½ x2 + 0.1)
        let expected = [
            0.48522596830672693,
            -0.045697943441467714,
            0.015650186774444734,
        ];
        // The recurrent product reads an f32 copy of x: ≈ 1e-8 relative.
        assert!(
            max_diff(&states, &expected) < 1e-7,
            "{activation:?}: {states:?}"
        );
    }
}

#[test]
fn two_unit_linear_reservoir_matches_hand_computed_values() {
    // W = 0.4 everywhere (all-ones has ρ = 2, rescaled to 0.8), W_in = 1, b = 0, α = 1.
    let config = ReservoirConfig {
        units: 2,
        inputs: 1,
        leak_rate: 1.0,
        spectral_radius: 0.8,
        density: 1.0,
        weights: constant(1.0),
        input_weights: constant(1.0),
        bias: constant(0.0),
        activation: Activation::Identity,
        ..ReservoirConfig::paper()
    };
    let r = config.build(&mut seeded_rng(3)).unwrap();
    assert!((r.spectral_radius() - 0.8).abs() < 1e-15);
    let states = r.run(&[1.0, 0.0, 2.0]).unwrap();
    // x1 = (1, 1); x2 = 0.8·(1, 1); x3 = 0.64 + 2 = 2.64.
    assert!(
        max_diff(&states, &[1.0, 1.0, 0.8, 0.8, 2.64, 2.64]) < 1e-6,
        "{states:?}"
    );
}

#[test]
fn every_layout_matches_the_plain_reference_implementation() {
    let base = small(120, 4);
    let configs = [
        base.clone(),
        ReservoirConfig {
            storage: WeightStorage::Dense,
            ..base.clone()
        },
        ReservoirConfig {
            weights: WeightDistribution::Normal {
                mean: 0.0,
                std_dev: 1.0,
            },
            ..base.clone()
        },
        ReservoirConfig {
            weights: WeightDistribution::Uniform {
                low: -1.0,
                high: 1.0,
            },
            storage: WeightStorage::Dense,
            ..base.clone()
        },
        ReservoirConfig {
            activation: Activation::TanhExact,
            density: 0.5,
            ..base.clone()
        },
        ReservoirConfig {
            activation: Activation::Identity,
            spectral_radius: 0.5,
            ..base.clone()
        },
        ReservoirConfig {
            spectral_radius: 0.0,
            ..base
        },
    ];
    let inputs = bounded_inputs(300, 4, 11);
    let mut layouts = Vec::new();
    for config in configs {
        let r = config.build(&mut seeded_rng(1)).unwrap();
        layouts.push(r.layout());
        let (fast, reference) = (r.run(&inputs).unwrap(), reference_run(&r, &inputs));
        // f32 recurrent product (≈ 1e-7 per step, contracted by the leaky map).
        let d = max_diff(&fast, &reference);
        assert!(
            d < 2e-5,
            "{:?} / {:?}: max diff {d:e}",
            r.layout(),
            config.activation
        );
    }
    for layout in [
        WeightLayout::SignedSparse,
        WeightLayout::Sparse,
        WeightLayout::Dense,
        WeightLayout::Zero,
    ] {
        assert!(
            layouts.contains(&layout),
            "{layout:?} not exercised: {layouts:?}"
        );
    }
}

#[test]
fn step_and_run_agree_and_runs_are_reproducible() {
    let r = small(50, 3).build(&mut seeded_rng(2)).unwrap();
    let inputs = bounded_inputs(20, 3, 5);
    let states = r.run(&inputs).unwrap();
    let mut x = r.zero_state();
    for (t, u) in inputs.chunks(3).enumerate() {
        r.step(&mut x, u).unwrap();
        assert_eq!(x.as_slice(), &states[t * 50..(t + 1) * 50]);
    }
    assert_eq!(states, r.run(&inputs).unwrap());
}

fn dense_rho(r: &Reservoir) -> f64 {
    spectral::dense_radius(r.units(), &r.weights_dense().unwrap(), 0.0).unwrap()
}

#[test]
fn weights_of_extreme_magnitude_are_rescaled_to_the_target_radius() {
    // 30 units: dense eigenvalues; 200: the iterative radius. A W drawn at 1e-300 (or
    // 1e300) has the shape of one drawn at 1: its rescaled radius must be the target.
    for units in [30, 200] {
        for std_dev in [1e-300, 1e-305, 1e250] {
            let r = ReservoirConfig {
                density: 0.3,
                weights: WeightDistribution::Normal { mean: 0.0, std_dev },
                ..small(units, 1)
            }
            .build(&mut seeded_rng(0))
            .unwrap();
            let rho = dense_rho(&r);
            assert!(
                (rho - 0.9).abs() <= 1e-9,
                "n={units} σ={std_dev:e}: dense ρ = {rho}"
            );
            assert!((r.spectral_radius() - 0.9).abs() <= 1e-12);
        }
    }
}

#[test]
fn spectral_radius_is_the_target_within_1e_9_against_dense_eigenvalues() {
    // 50: exact path; 200 and 500: iterative (Auto) and forced iterative.
    for (units, spectral) in [
        (50, SpectralMethod::Auto),
        (200, SpectralMethod::Auto),
        (500, SpectralMethod::Auto),
        (
            60,
            SpectralMethod::Iterative {
                tolerance: 1e-12,
                max_restarts: 1000,
            },
        ),
    ] {
        let r = ReservoirConfig {
            spectral,
            ..small(units, 2)
        }
        .build(&mut seeded_rng(units as u64))
        .unwrap();
        let rho = dense_rho(&r);
        assert!(
            (rho - 0.9).abs() <= 1e-9 * 0.9,
            "n={units}: dense ρ = {rho}"
        );
        assert!((r.spectral_radius() - 0.9).abs() <= 1e-12);
        // Effective radius of the leaky map, against dense eigenvalues of (1−α)I + αW.
        let alpha = r.config().leak_rate;
        let leaky: Vec<f64> = r
            .weights_dense()
            .unwrap()
            .iter()
            .enumerate()
            .map(|(k, w)| {
                alpha * w
                    + if k % (units + 1) == 0 {
                        1.0 - alpha
                    } else {
                        0.0
                    }
            })
            .collect();
        let eff = spectral::dense_radius(units, &leaky, 0.0).unwrap();
        assert!(
            (r.effective_spectral_radius() - eff).abs() <= 1e-9 * eff,
            "n={units}: {} vs {eff}",
            r.effective_spectral_radius()
        );
    }
}

#[test]
fn iterative_radius_within_1_percent_at_n_2000_against_dense() {
    let r = ReservoirConfig {
        density: 0.1,
        ..small(2000, 2)
    }
    .build(&mut seeded_rng(7))
    .unwrap();
    let rho = dense_rho(&r);
    assert!((rho - 0.9).abs() <= 0.01 * 0.9, "dense ρ = {rho}");
}

#[test]
fn iterative_radius_within_1_percent_at_n_10000_against_a_second_estimate() {
    // α = 1 skips the effective radius (same operator): one Arnoldi run in the build.
    let config = ReservoirConfig {
        density: 0.01,
        leak_rate: 1.0,
        spectral: SpectralMethod::Iterative {
            tolerance: 1e-7,
            max_restarts: 1000,
        },
        ..small(10_000, 2)
    };
    let r = config.build(&mut seeded_rng(8)).unwrap();
    let w = r.weights();
    // Independent of Arnoldi: the growth rate of ‖W^k v‖ over k ∈ [200, 500] (the window
    // cancels the start vector's weight; a complex leading pair only makes it oscillate).
    let mut v = vec![1.0 / (w.rows() as f64).sqrt(); w.rows()];
    let mut y = vec![0.0; w.rows()];
    let mut log_growth = 0.0;
    for k in 0..500 {
        w.mul_vec(&v, &mut y);
        let norm = y.iter().map(|a| a * a).sum::<f64>().sqrt();
        if k >= 200 {
            log_growth += norm.ln();
        }
        v.iter_mut().zip(&y).for_each(|(a, b)| *a = b / norm);
    }
    let power = (log_growth / 300.0).exp();
    assert!((power - 0.9).abs() <= 0.01 * 0.9, "power estimate {power}");
}

#[test]
fn density_and_values_match_the_configuration() {
    let r = ReservoirConfig::paper().build(&mut seeded_rng(4)).unwrap();
    let w = r.weights();
    let (total, p) = (400.0 * 400.0, 0.1);
    let nnz = w.nnz() as f64;
    assert!(
        (nnz - total * p).abs() < 5.0 * (total * p * (1.0 - p)).sqrt(),
        "nnz {nnz}"
    );
    let s = w.values()[0].abs();
    assert!(w.values().iter().all(|v| v.abs() == s), "single magnitude");
    let positive = w.values().iter().filter(|v| **v > 0.0).count() as f64;
    assert!(
        (positive - nnz / 2.0).abs() < 5.0 * (nnz * 0.25).sqrt(),
        "positive {positive}"
    );

    let big = ReservoirConfig {
        units: 2000,
        ..ReservoirConfig::paper()
    };
    let r = ReservoirConfig {
        spectral_radius: 0.0,
        ..big
    }
    .build(&mut seeded_rng(5))
    .unwrap();
    let w_in = r.input_weights();
    let n = w_in.len() as f64;
    for (value, prob) in [(-0.14, 0.25), (0.0, 0.5), (0.14, 0.25)] {
        let count = w_in.iter().filter(|w| **w == value).count() as f64;
        assert!(
            (count - n * prob).abs() < 5.0 * (n * prob * (1.0 - prob)).sqrt(),
            "{value}: {count}"
        );
    }
    let b = r.bias();
    let m = b.len() as f64;
    let mean = b.iter().sum::<f64>() / m;
    let sd = (b.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (m - 1.0)).sqrt();
    assert!(mean.abs() < 5.0 * 0.2 / m.sqrt(), "bias mean {mean}");
    assert!(
        (sd - 0.2).abs() < 5.0 * 0.2 / (2.0 * m).sqrt(),
        "bias sd {sd}"
    );

    let sparse_in = ReservoirConfig {
        input_density: 0.3,
        input_weights: WeightDistribution::Uniform {
            low: 1.0,
            high: 2.0,
        },
        spectral_radius: 0.0,
        ..small(1000, 10)
    };
    let r = sparse_in.build(&mut seeded_rng(6)).unwrap();
    let present = r.input_weights().iter().filter(|w| **w != 0.0).count() as f64;
    assert!(
        (present - 3000.0).abs() < 5.0 * (10_000.0f64 * 0.3 * 0.7).sqrt(),
        "present {present}"
    );
    assert!(
        r.input_weights()
            .iter()
            .all(|w| *w == 0.0 || (1.0..2.0).contains(w))
    );
}

#[test]
fn buffers_too_large_to_allocate_are_errors_not_aborts() {
    // 16 million candidates of 1 000 units: 128 GB of states (the slice itself: 128 MB).
    let r = small(1_000, 1).build(&mut seeded_rng(0)).unwrap();
    let alternatives = vec![0.5; 16_000_000];
    let mut out = Candidates::new();
    match r.candidates(&r.zero_state(), &[0.0], &[0], &alternatives, &mut out) {
        Err(Error::TooLarge {
            what: "candidate states",
            requested_bytes,
        }) => {
            assert_eq!(requested_bytes, 16_000_000 * 1_000 * 8)
        }
        other => panic!("{other:?}"),
    }
    // The same call with a few candidates still works on the same `out`.
    r.candidates(&r.zero_state(), &[0.0], &[0], &[0.5, -0.5], &mut out)
        .unwrap();
    assert_eq!(out.len(), 2);
    // A dense copy of an empty 200 000 × 200 000 matrix: 320 GB.
    let empty = resq::init::Csr::new(200_000, 200_000, vec![0; 200_001], vec![], vec![]).unwrap();
    assert!(matches!(empty.to_dense(), Err(Error::TooLarge { .. })));
}

#[test]
fn candidates_equal_separate_steps() {
    let r = small(200, 10).build(&mut seeded_rng(9)).unwrap();
    let mut x = r.zero_state();
    for u in bounded_inputs(30, 10, 1).chunks(10) {
        r.step(&mut x, u).unwrap();
    }
    let base: Vec<f64> = bounded_inputs(1, 10, 2);
    let mut out = Candidates::new();
    for (varied, alternatives) in [
        (vec![8], vec![-1.0, 0.0, 1.0]),
        (vec![7, 2], vec![0.5, -0.5, 0.0, 0.0, 1.0, 2.0]),
    ] {
        r.candidates(&x, &base, &varied, &alternatives, &mut out)
            .unwrap();
        assert_eq!(out.len(), alternatives.len() / varied.len());
        for (i, values) in alternatives.chunks(varied.len()).enumerate() {
            let mut u = base.clone();
            for (&c, &v) in varied.iter().zip(values) {
                u[c] = v;
            }
            let mut stepped = x.clone();
            r.step(&mut stepped, &u).unwrap();
            assert!(
                max_diff(out.state(i), stepped.as_slice()) < 1e-13,
                "candidate {i}"
            );
        }
    }
    let mut committed = x.clone();
    out.commit(2, &mut committed);
    assert_eq!(committed.as_slice(), out.state(2));
}

#[test]
fn relabelled_units_follow_the_original_dynamics_permuted() {
    let (n, m) = (120, 6);
    let r = small(n, m).build(&mut seeded_rng(21)).unwrap();
    let g = r.with_unreached_units_first(&[4, 5]).unwrap();
    let reached = |w_in: &[f64], i: usize| w_in[i * m + 4] != 0.0 || w_in[i * m + 5] != 0.0;
    // Recover the permutation from the original: unreached units first, each group in order.
    let mut order: Vec<usize> = (0..n).filter(|&i| !reached(r.input_weights(), i)).collect();
    let unreached = order.len();
    order.extend((0..n).filter(|&i| reached(r.input_weights(), i)));
    assert!(unreached > 0 && unreached < n);
    assert!((0..n).all(|i| reached(g.input_weights(), i) == (i >= unreached)));
    let (w, wg) = (r.weights_dense().unwrap(), g.weights_dense().unwrap());
    for (i, &oi) in order.iter().enumerate() {
        assert_eq!(g.bias()[i], r.bias()[oi]);
        assert_eq!(
            g.input_weights()[i * m..(i + 1) * m],
            r.input_weights()[oi * m..(oi + 1) * m]
        );
        for (j, &oj) in order.iter().enumerate() {
            assert_eq!(wg[i * n + j], w[oi * n + oj], "W[{i}, {j}]");
        }
    }
    assert_eq!(g.spectral_radius(), r.spectral_radius());
    assert_eq!(g.layout(), r.layout());
    g.weights().validate().unwrap(); // columns sorted within each row
    // Same trajectory up to the permutation (and the rounding of the f32 product).
    let inputs = bounded_inputs(200, m, 22);
    let (a, b) = (r.run(&inputs).unwrap(), g.run(&inputs).unwrap());
    for (sa, sb) in a.chunks(n).zip(b.chunks(n)) {
        for (i, &oi) in order.iter().enumerate() {
            assert!(
                (sb[i] - sa[oi]).abs() < 1e-5,
                "unit {i}: {} vs {}",
                sb[i],
                sa[oi]
            );
        }
    }
    assert!(matches!(
        r.with_unreached_units_first(&[6]),
        Err(Error::InvalidParameter { name: "inputs", .. })
    ));
}

#[test]
fn candidates_sharing_unreached_units_equal_candidates_one_at_a_time_bit_for_bit() {
    // With unreached units first, candidates copy those units from the first candidate
    // instead of computing them; computed one at a time, nothing is shared.
    let r = small(300, 10).build(&mut seeded_rng(23)).unwrap();
    for (varied, alternatives) in [
        (vec![9], vec![-1.0, 0.0, 1.0, 0.25]),
        (vec![8, 9], vec![1.0, 0.0, 0.0, 1.0, 0.0, 0.0, -1.0, 0.5]),
    ] {
        let g = r.with_unreached_units_first(&varied).unwrap();
        let mut x = g.zero_state();
        for u in bounded_inputs(40, 10, 24).chunks(10) {
            g.step(&mut x, u).unwrap();
        }
        let base = bounded_inputs(1, 10, 25);
        let mut together = Candidates::new();
        g.candidates(&x, &base, &varied, &alternatives, &mut together)
            .unwrap();
        let mut alone = Candidates::new();
        for (i, values) in alternatives.chunks(varied.len()).enumerate() {
            g.candidates(&x, &base, &varied, values, &mut alone)
                .unwrap();
            assert_eq!(
                bits(together.state(i)),
                bits(alone.state(0)),
                "candidate {i} of {varied:?}"
            );
        }
    }
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn a_negative_zero_pre_activation_is_not_shared() {
    // 0 · u + (−0) takes the sign of 0 · u: a unit whose shared pre-activation is −0 must
    // be computed per candidate. −0 arises when a product underflows: here a subnormal
    // input times W_in, with W = 0 and b = 0. With leak 1 and a negative state, the
    // identity activation carries the sign of zero into the next state.
    let r = ReservoirConfig {
        spectral_radius: 0.0,
        bias: constant(0.0),
        leak_rate: 1.0,
        activation: Activation::Identity,
        ..small(200, 3)
    }
    .build(&mut seeded_rng(26))
    .unwrap();
    let g = r.with_unreached_units_first(&[2]).unwrap();
    let x = State::from_vec(vec![-0.5; 200]);
    let base = [-5e-324, 0.0, 0.0];
    let mut together = Candidates::new();
    g.candidates(&x, &base, &[2], &[-1.0, 1.0], &mut together)
        .unwrap();
    let mut alone = Candidates::new();
    for (i, u) in [-1.0, 1.0].into_iter().enumerate() {
        g.candidates(&x, &base, &[2], &[u], &mut alone).unwrap();
        assert_eq!(
            bits(together.state(i)),
            bits(alone.state(0)),
            "candidate {i}"
        );
    }
    // The case occurs: some unit's next state is −0 for u = −1 and +0 for u = +1.
    let signs_differ = (0..200).any(|i| {
        together.state(0)[i].to_bits() != together.state(1)[i].to_bits()
            && together.state(0)[i] == 0.0
    });
    assert!(signs_differ);
}

#[test]
fn states_stay_in_the_unit_cube_over_1e5_steps() {
    let r = ReservoirConfig::paper().build(&mut seeded_rng(10)).unwrap();
    let inputs = bounded_inputs(100_000, 10, 3);
    let mut x = r.zero_state();
    for u in inputs.chunks(10) {
        r.step_unchecked(&mut x, u);
        assert!(
            x.as_slice().iter().all(|v| v.abs() <= 1.0),
            "left [-1, 1]: {:?}",
            x
        );
    }
}

fn invalid(config: ReservoirConfig, name: &str) {
    match config.build(&mut seeded_rng(0)) {
        Err(Error::InvalidParameter { name: found, .. }) => assert_eq!(found, name),
        other => panic!("{name}: expected InvalidParameter, got {other:?}"),
    }
}

#[test]
fn every_validation_rule_is_enforced() {
    let p = || small(20, 2);
    invalid(ReservoirConfig { units: 0, ..p() }, "units");
    invalid(ReservoirConfig { inputs: 0, ..p() }, "inputs");
    for leak_rate in [0.0, -0.1, 1.01, f64::NAN] {
        invalid(ReservoirConfig { leak_rate, ..p() }, "leak_rate");
    }
    for spectral_radius in [-0.5, f64::INFINITY, f64::NAN] {
        invalid(
            ReservoirConfig {
                spectral_radius,
                ..p()
            },
            "spectral_radius",
        );
    }
    for density in [0.0, 1.5, f64::NAN] {
        invalid(ReservoirConfig { density, ..p() }, "density");
        invalid(
            ReservoirConfig {
                input_density: density,
                ..p()
            },
            "input_density",
        );
    }
    let unnormalized = WeightDistribution::Discrete {
        values: vec![1.0, 2.0],
        probabilities: vec![0.5, 0.6],
    };
    invalid(
        ReservoirConfig {
            weights: unnormalized,
            ..p()
        },
        "weights",
    );
    let negative = WeightDistribution::Discrete {
        values: vec![1.0, 2.0],
        probabilities: vec![1.5, -0.5],
    };
    invalid(
        ReservoirConfig {
            input_weights: negative,
            ..p()
        },
        "input_weights",
    );
    let empty = WeightDistribution::Discrete {
        values: vec![],
        probabilities: vec![],
    };
    invalid(ReservoirConfig { bias: empty, ..p() }, "bias");
    invalid(
        ReservoirConfig {
            bias: WeightDistribution::Uniform {
                low: 1.0,
                high: 0.0,
            },
            ..p()
        },
        "bias",
    );
    invalid(
        ReservoirConfig {
            bias: WeightDistribution::Normal {
                mean: 0.0,
                std_dev: -1.0,
            },
            ..p()
        },
        "bias",
    );
    invalid(
        ReservoirConfig {
            bias: WeightDistribution::Normal {
                mean: f64::NAN,
                std_dev: 1.0,
            },
            ..p()
        },
        "bias",
    );
    invalid(
        ReservoirConfig {
            spectral: SpectralMethod::Iterative {
                tolerance: 0.0,
                max_restarts: 5,
            },
            ..p()
        },
        "spectral.tolerance",
    );
    invalid(
        ReservoirConfig {
            spectral: SpectralMethod::Iterative {
                tolerance: 1e-9,
                max_restarts: 0,
            },
            ..p()
        },
        "spectral.max_restarts",
    );
    // A W with all-zero entries cannot be rescaled: an error, not a redraw.
    invalid(
        ReservoirConfig {
            weights: constant(0.0),
            ..p()
        },
        "spectral_radius",
    );

    let mismatched = WeightDistribution::Discrete {
        values: vec![1.0, 2.0],
        probabilities: vec![1.0],
    };
    assert!(matches!(
        ReservoirConfig {
            weights: mismatched,
            ..p()
        }
        .build(&mut seeded_rng(0)),
        Err(Error::DimensionMismatch {
            what: "weights",
            expected: 2,
            found: 1
        })
    ));
    let nan_value = WeightDistribution::Discrete {
        values: vec![f64::NAN],
        probabilities: vec![1.0],
    };
    assert!(matches!(
        ReservoirConfig {
            input_weights: nan_value,
            ..p()
        }
        .build(&mut seeded_rng(0)),
        Err(Error::NotFinite {
            what: "input_weights",
            index: 0
        })
    ));
}

#[test]
fn driving_entry_points_check_their_arguments() {
    let r = small(20, 3).build(&mut seeded_rng(0)).unwrap();
    let mut x = r.zero_state();
    assert!(matches!(
        r.step(&mut x, &[0.0; 2]),
        Err(Error::DimensionMismatch {
            what: "input",
            expected: 3,
            found: 2
        })
    ));
    assert!(matches!(
        r.step(&mut x, &[0.0, f64::INFINITY, 0.0]),
        Err(Error::NotFinite {
            what: "input",
            index: 1
        })
    ));
    assert!(matches!(
        r.step(&mut State::zeros(19), &[0.0; 3]),
        Err(Error::DimensionMismatch {
            what: "state",
            expected: 20,
            found: 19
        })
    ));
    let mut poisoned = r.zero_state();
    poisoned.as_mut_slice()[4] = f64::NAN;
    assert!(matches!(
        r.step(&mut poisoned, &[0.0; 3]),
        Err(Error::NotFinite {
            what: "state",
            index: 4
        })
    ));
    assert!(matches!(
        r.run(&[0.0; 7]),
        Err(Error::DimensionMismatch {
            what: "inputs",
            expected: 6,
            found: 7
        })
    ));
    assert!(matches!(
        r.run(&[0.0, f64::NAN, 0.0]),
        Err(Error::NotFinite {
            what: "inputs",
            index: 1
        })
    ));

    let mut out = Candidates::new();
    let base = [0.0; 3];
    let bad_varied = |v: &[usize]| {
        matches!(
            r.candidates(&x, &base, v, &[1.0; 2], &mut Candidates::new()),
            Err(Error::InvalidParameter { name: "varied", .. })
        )
    };
    assert!(bad_varied(&[]));
    assert!(bad_varied(&[3]));
    assert!(bad_varied(&[1, 1]));
    assert!(matches!(
        r.candidates(&x, &base, &[0, 1], &[1.0; 3], &mut out),
        Err(Error::DimensionMismatch {
            what: "alternatives",
            ..
        })
    ));
    assert!(matches!(
        r.candidates(&x, &base, &[0], &[1.0, f64::NAN], &mut out),
        Err(Error::NotFinite {
            what: "alternatives",
            index: 1
        })
    ));
    assert!(matches!(
        r.candidates(&x, &[0.0; 4], &[0], &[1.0], &mut out),
        Err(Error::DimensionMismatch { what: "input", .. })
    ));
    assert!(matches!(
        r.candidates(&State::zeros(3), &base, &[0], &[1.0], &mut out),
        Err(Error::DimensionMismatch { what: "state", .. })
    ));
    // Failed checks leave the state untouched.
    assert_eq!(x, r.zero_state());
    r.step(&mut x, &[1.0, 0.0, 0.0]).unwrap();
    assert_ne!(x, r.zero_state());
}

#[test]
fn same_seed_same_reservoir_and_streams_are_independent() {
    let config = small(100, 5);
    let a = config.build(&mut seeded_rng(42)).unwrap();
    let b = config.build(&mut seeded_rng(42)).unwrap();
    assert_eq!(a.weights_dense().unwrap(), b.weights_dense().unwrap());
    assert_eq!(a.input_weights(), b.input_weights());
    assert_eq!(a.bias(), b.bias());
    let c = config.build(&mut seeded_rng(43)).unwrap();
    assert_ne!(a.bias(), c.bias());
    // Changing W's density or distribution leaves W_in and b unchanged.
    let d = ReservoirConfig {
        density: 0.3,
        weights: WeightDistribution::paper_bias(),
        ..config
    }
    .build(&mut seeded_rng(42))
    .unwrap();
    assert_eq!(a.input_weights(), d.input_weights());
    assert_eq!(a.bias(), d.bias());
    assert_ne!(a.weights_dense().unwrap(), d.weights_dense().unwrap());
}

#[test]
fn value_stability_seed_0() {
    let r = ReservoirConfig::paper().build(&mut seeded_rng(0)).unwrap();
    let w = r.weights();
    let first: Vec<(u32, f64)> = w
        .col_idx()
        .iter()
        .copied()
        .zip(w.values().iter().copied())
        .take(3)
        .collect();
    let pinned_w_in = &r.input_weights()[..6];
    let pinned_bias = &r.bias()[..3];
    assert_eq!(w.nnz(), PINNED_NNZ);
    // Positions and signs are pinned exactly; the magnitude 0.9 / ρ(W₀) to 1e-12 (it
    // depends on the spectral solver's last bits).
    for ((c, v), (pc, pv)) in first.iter().zip(PINNED_W) {
        assert_eq!(*c, pc);
        assert!((v - pv).abs() < 1e-12, "{v} vs {pv}");
    }
    assert_eq!(pinned_w_in, PINNED_W_IN);
    assert_eq!(pinned_bias, PINNED_BIAS);
}

const PINNED_NNZ: usize = 15811;
const PINNED_W: [(u32, f64); 3] = [
    (3, 0.1368146483270933),
    (37, 0.1368146483270933),
    (57, 0.1368146483270933),
];
const PINNED_W_IN: [f64; 6] = [0.14, 0.0, 0.14, -0.14, 0.0, 0.14];
const PINNED_BIAS: [f64; 3] = [
    -0.052708162750620416,
    0.041864543653783434,
    0.1333035633585728,
];

#[cfg(feature = "serde")]
mod serde_tests {
    use super::*;
    use serde_json::Value;

    fn saved() -> (Reservoir, Value) {
        let r = small(40, 3).build(&mut seeded_rng(12)).unwrap();
        let json = serde_json::to_value(&r).unwrap();
        (r, json)
    }

    fn rejected(json: Value, needle: &str) {
        let err = serde_json::from_value::<Reservoir>(json)
            .expect_err("tampered file accepted")
            .to_string();
        assert!(
            err.contains(needle),
            "error {err:?} should mention {needle:?}"
        );
    }

    #[test]
    fn round_trip_gives_identical_outputs() {
        let (r, json) = saved();
        // Through serde's data model the round trip is exact.
        let back: Reservoir = serde_json::from_value(json).unwrap();
        let inputs = bounded_inputs(50, 3, 4);
        assert_eq!(r.run(&inputs).unwrap(), back.run(&inputs).unwrap());
        assert_eq!(r.weights_dense().unwrap(), back.weights_dense().unwrap());
        assert_eq!(r.spectral_radius(), back.spectral_radius());
        assert_eq!(r.config(), back.config());
        let config: ReservoirConfig =
            serde_json::from_str(&serde_json::to_string(r.config()).unwrap()).unwrap();
        assert_eq!(&config, r.config());
        // Through JSON text, serde_json's default float parser may move the last bit
        // (its `float_roundtrip` feature makes it exact).
        let text: Reservoir = serde_json::from_str(&serde_json::to_string(&r).unwrap()).unwrap();
        assert!(max_diff(&r.run(&inputs).unwrap(), &text.run(&inputs).unwrap()) < 1e-12);
    }

    #[test]
    fn lazy_effective_radius_is_saved_once_computed() {
        let (r, json) = saved();
        // Not computed at build (α < 1): saved as null, computed after loading.
        assert!(json["effective_spectral_radius"].is_null());
        let back: Reservoir = serde_json::from_value(json).unwrap();
        let copy = r.clone();
        let eff = r.effective_spectral_radius();
        assert_eq!(back.effective_spectral_radius(), eff);
        assert_eq!(copy.effective_spectral_radius(), eff);
        let json = serde_json::to_value(&r).unwrap();
        assert_eq!(json["effective_spectral_radius"].as_f64(), Some(eff));
        let back: Reservoir = serde_json::from_value(json).unwrap();
        assert_eq!(back.try_effective_spectral_radius().unwrap(), eff);
    }

    #[test]
    fn tampered_files_are_rejected() {
        let (_, json) = saved();
        let mut j = json.clone();
        j["bias"].as_array_mut().unwrap().pop();
        rejected(j, "bias");
        let mut j = json.clone();
        j["weights"]["rows"] = 41.into();
        rejected(j, "shape");
        let mut j = json.clone();
        j["weights"]["col_idx"][0] = 400.into();
        rejected(j, "out of bounds");
        let mut j = json.clone();
        j["weights"]["values"][0] = Value::Null; // how serde_json writes NaN
        rejected(j, "invalid type");
        let mut j = json.clone();
        j["input_weights"][0] = Value::Null;
        rejected(j, "invalid type");
        let mut j = json.clone();
        j["weights"]["row_ptr"][3] = 0.into();
        rejected(j, "row_ptr");
        let mut j = json.clone();
        let cols = j["weights"]["col_idx"].as_array_mut().unwrap();
        cols.swap(0, 1);
        rejected(j, "strictly increasing");
        let mut j = json.clone();
        j["config"]["leak_rate"] = 2.0.into();
        rejected(j, "leak_rate");
        let mut j = json.clone();
        j["spectral_radius"] = 0.5.into();
        rejected(j, "spectral radius");
        let mut j = json.clone();
        j["effective_spectral_radius"] = 5.0.into();
        rejected(j, "effective spectral radius");
        let mut j = json;
        j["config"]["units"] = 41.into();
        rejected(j, "shape");
    }
}

/// Timing aid, not a check: `cargo test --test reservoir build_timing -- --ignored
/// --nocapture` (env `TIMING_UNITS=400` for one size).
#[test]
#[ignore = "timing aid, not a check; run by hand"]
fn build_timing() {
    let only: Option<usize> = std::env::var("TIMING_UNITS")
        .ok()
        .map(|v| v.parse().unwrap());
    for (units, density) in [(400, 0.1), (2000, 0.1), (10_000, 0.01)] {
        if only.is_some_and(|o| o != units) {
            continue;
        }
        let t = std::time::Instant::now();
        let r = ReservoirConfig {
            units,
            density,
            ..ReservoirConfig::paper()
        }
        .build(&mut seeded_rng(1))
        .unwrap();
        println!(
            "n={units} build {:?} ({})",
            t.elapsed(),
            r.spectral_radius()
        );
        let t = std::time::Instant::now();
        let eff = r.effective_spectral_radius();
        println!("n={units} effective {eff} in {:?}", t.elapsed());
    }
}

#[test]
fn draws_that_are_not_finite_are_errors_naming_the_distribution() {
    let p = || small(20, 2);
    // N(0, f64::MAX) draws ±∞ for |z| > 1: the bias is named, not a later NaN state.
    let infinite_bias = WeightDistribution::Normal {
        mean: 0.0,
        std_dev: f64::MAX,
    };
    invalid(
        ReservoirConfig {
            bias: infinite_bias.clone(),
            ..p()
        },
        "bias",
    );
    invalid(
        ReservoirConfig {
            input_weights: infinite_bias,
            ..p()
        },
        "input_weights",
    );
    // high − low overflows: the draws are infinite, and the weights are named.
    invalid(
        ReservoirConfig {
            weights: WeightDistribution::Uniform {
                low: -1e308,
                high: 1e308,
            },
            ..p()
        },
        "weights",
    );
}

#[test]
fn huge_but_finite_recurrent_weights_are_rescaled_like_any_other() {
    // ±1e308 entries overflow a row sum, but only W's shape matters before the
    // rescaling: the reservoir is the ±1 one, bit for bit.
    let huge = ReservoirConfig {
        weights: WeightDistribution::Discrete {
            values: vec![-1e308, 1e308],
            probabilities: vec![0.5, 0.5],
        },
        ..small(60, 2)
    };
    let a = huge.build(&mut seeded_rng(4)).unwrap();
    let b = small(60, 2).build(&mut seeded_rng(4)).unwrap();
    assert!((a.spectral_radius() - 0.9).abs() < 1e-9);
    assert_eq!(a.weights_dense().unwrap(), b.weights_dense().unwrap());
}

#[test]
fn states_and_inputs_that_would_overflow_are_refused_and_ok_results_are_finite() {
    let r = small(30, 2).build(&mut seeded_rng(1)).unwrap();
    // A finite state beyond the f32 product's range: refused, the state unchanged.
    let mut huge = State::from_vec(vec![1e308; 30]);
    match r.step(&mut huge, &[0.0, 0.0]) {
        Err(Error::OutOfRange {
            what: "state",
            index: 0,
            value,
            limit,
        }) => assert!(value == 1e308 && limit < 1e38, "{limit}"),
        other => panic!("expected OutOfRange for the state, got {other:?}"),
    }
    assert_eq!(huge.as_slice(), &[1e308; 30][..]);
    // A linear reservoir driven by huge finite inputs: refused, not infinite states.
    let linear = ReservoirConfig {
        activation: Activation::Identity,
        ..small(30, 2)
    }
    .build(&mut seeded_rng(1))
    .unwrap();
    let mut x = linear.zero_state();
    assert!(matches!(
        linear.step(&mut x, &[1e308, -1e308]),
        Err(Error::OutOfRange { what: "input", .. })
    ));
    assert!(matches!(
        linear.run(&[1.0, 1e308]),
        Err(Error::OutOfRange {
            what: "inputs",
            index: 1,
            ..
        })
    ));
    // An unstable linear reservoir diverges: every Ok state is finite, and the step that
    // would overflow is an error.
    let unstable = ReservoirConfig {
        activation: Activation::Identity,
        spectral_radius: 50.0,
        leak_rate: 1.0,
        ..small(30, 2)
    }
    .build(&mut seeded_rng(1))
    .unwrap();
    let mut x = unstable.zero_state();
    let mut steps = 0;
    let err = loop {
        match unstable.step(&mut x, &[1.0, -1.0]) {
            Ok(()) => {
                assert!(x.as_slice().iter().all(|v| v.is_finite()), "step {steps}");
                steps += 1;
                assert!(steps < 1_000, "never diverged");
            }
            Err(e) => break e,
        }
    };
    assert!(
        matches!(err, Error::OutOfRange { what: "state", .. }),
        "{err:?}"
    );
    let inputs: Vec<f64> = [1.0, -1.0].repeat(steps + 5);
    match unstable.run(&inputs) {
        Err(Error::OutOfRange { what, index, .. }) => {
            assert!(what.starts_with("states"), "{what}");
            assert!(index / 30 < steps + 5);
        }
        other => panic!("expected the run to report the divergence, got {other:?}"),
    }
}
