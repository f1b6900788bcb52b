//! Model files: every kind of corruption is a typed error, never a panic or a silently
//! wrong model; sizes that cannot be allocated are errors, not aborts; every model type
//! saves and loads back to the same model.

mod common;

use common::CuedTMaze;
use resq::init::{Csr, WeightDistribution};
use resq::spectral::SpectralMethod;
use resq::{
    Activation, EpsilonSchedule, Error, FittedQ, FittedQConfig, NormalEquations, Readout,
    Reservoir, ReservoirConfig, Ridge, TrainedAgent, WeightStorage, io, seeded_rng,
};
use serde_json::{Value, json};

fn small_config(units: usize, inputs: usize) -> ReservoirConfig {
    ReservoirConfig {
        units,
        inputs,
        ..ReservoirConfig::paper()
    }
}

fn small_reservoir() -> Reservoir {
    small_config(40, 3).build(&mut seeded_rng(3)).unwrap()
}

fn to_value<T: serde::Serialize + serde::de::DeserializeOwned>(model: &T) -> Value {
    serde_json::from_str(&io::to_json_string(model).unwrap()).unwrap()
}

fn load<T: serde::de::DeserializeOwned>(value: &Value) -> resq::Result<T> {
    io::from_json_str(&value.to_string())
}

/// The field an `InvalidModel` names, or a panic with what was returned instead.
fn rejected_field<T: std::fmt::Debug>(result: resq::Result<T>) -> String {
    match result {
        Err(Error::InvalidModel {
            field,
            source,
            expected,
            found,
            ..
        }) => {
            assert!(!expected.is_empty() && !found.is_empty());
            let source = source.expect("a rejected file keeps the parser's error as source");
            assert!(source.downcast_ref::<serde_json::Error>().is_some());
            field
        }
        other => panic!("expected InvalidModel, got {other:?}"),
    }
}

/// A saved file with its checksum removed: the form files had before checksums.
fn without_checksum(mut file: Value) -> Value {
    file.as_object_mut().unwrap().remove("checksum").unwrap();
    file
}

#[test]
fn the_reported_corrupt_row_pointers_are_rejected_not_a_panic() {
    // 2 units, row_ptr [0, 5, 1], col_idx [0], values [0.9]: sliced out of range before.
    let memoryless = ReservoirConfig {
        spectral_radius: 0.0,
        ..small_config(2, 1)
    };
    let mut file = to_value(&memoryless.build(&mut seeded_rng(0)).unwrap());
    file["weights"] =
        json!({"rows": 2, "cols": 2, "row_ptr": [0, 5, 1], "col_idx": [0], "values": [0.9]});
    assert_eq!(
        rejected_field(load::<Reservoir>(&file)),
        "weights.row_ptr[1]"
    );
    assert!(Csr::new(2, 2, vec![0, 5, 1], vec![0], vec![0.9]).is_err());
}

#[test]
fn every_broken_csr_invariant_is_named() {
    let reservoir = small_reservoir();
    let w = reservoir.weights();
    let nnz = w.nnz();
    let arrays = || {
        (
            w.row_ptr().to_vec(),
            w.col_idx().to_vec(),
            w.values().to_vec(),
        )
    };
    let field = |(row_ptr, col_idx, values): (Vec<usize>, Vec<u32>, Vec<f64>)| match Csr::new(
        40, 40, row_ptr, col_idx, values,
    ) {
        Err(Error::InvalidModel { field, .. }) => field,
        other => panic!("expected InvalidModel, got {other:?}"),
    };
    let (mut p, c, v) = arrays();
    p[0] = 1;
    assert_eq!(field((p, c, v)), "row_ptr[0]");
    let (mut p, c, v) = arrays();
    p[40] = nnz - 1;
    assert_eq!(field((p, c, v)), "row_ptr[40]");
    let (mut p, c, v) = arrays();
    p[20] = nnz + 7; // beyond nnz in the middle: sliced out of range before
    assert_eq!(field((p, c, v)), "row_ptr[20]");
    let (mut p, c, v) = arrays();
    p[20] = 0; // decreasing
    assert_eq!(field((p, c, v)), "row_ptr[20]");
    let (p, mut c, v) = arrays();
    c[0] = 40;
    assert_eq!(field((p, c, v)), "col_idx (row 0)");
    let (p, mut c, v) = arrays();
    c[1] = c[0]; // row 0 has several entries (density 0.1 of 40 columns, seed 3)
    assert_eq!(field((p, c, v)), "col_idx (row 0)");
    let (p, c, mut v) = arrays();
    v.pop();
    assert_eq!(field((p, c, v)), "col_idx");
    let (p, c, mut v) = arrays();
    v[3] = f64::NAN;
    assert_eq!(field((p, c, v)), "values[3]");
    let (mut p, c, v) = arrays();
    p.pop();
    assert_eq!(field((p, c, v)), "row_ptr");
    // The same edits in a file are rejected as the reservoir's weights.
    let file = to_value(&reservoir);
    for (k, bad) in [(20, nnz + 7), (20, 0)] {
        let mut broken = file.clone();
        broken["weights"]["row_ptr"][k] = json!(bad);
        assert_eq!(
            rejected_field(load::<Reservoir>(&broken)),
            "weights.row_ptr[20]"
        );
    }
}

#[test]
fn declared_dimensions_that_wrap_are_rejected() {
    let file = to_value(&small_reservoir());
    let mut wraps = file.clone();
    wraps["weights"]["rows"] = json!(usize::MAX);
    wraps["weights"]["cols"] = json!(usize::MAX);
    assert_eq!(
        rejected_field(load::<Reservoir>(&wraps)),
        "weights.rows, weights.cols"
    );
    for units in [4_000_000_000u64, 1 << 32, 1 << 63, u64::MAX] {
        let mut huge = file.clone();
        huge["config"]["units"] = json!(units);
        let field = rejected_field(load::<Reservoir>(&huge));
        assert!(
            field.starts_with("config.") || field.starts_with("weights."),
            "{field}"
        );
    }
    let mut inputs = file.clone();
    inputs["config"]["inputs"] = json!(1u64 << 62);
    assert!(matches!(
        load::<Reservoir>(&inputs),
        Err(Error::InvalidModel { .. })
    ));
    // n_features · n_outputs = 2⁶³ · 2 wraps to 0 = the weights' length.
    let readout = json!({"n_features": 1u64 << 63, "weights": [], "intercept": [0.0, 0.0]});
    assert_eq!(rejected_field(load::<Readout>(&readout)), "readout weights");
}

#[test]
fn array_lengths_must_match_the_declared_shapes() {
    let file = to_value(&small_reservoir());
    for field in ["input_weights", "bias"] {
        let mut short = file.clone();
        short[field].as_array_mut().unwrap().pop();
        assert_eq!(rejected_field(load::<Reservoir>(&short)), field);
    }
    let mut values = file.clone();
    values["weights"]["values"].as_array_mut().unwrap().pop();
    assert_eq!(
        rejected_field(load::<Reservoir>(&values)),
        "weights.col_idx"
    );
    let readout = json!({"n_features": 3, "weights": [1.0, 2.0], "intercept": [0.5]});
    assert_eq!(rejected_field(load::<Readout>(&readout)), "weights");
}

#[test]
fn non_finite_and_f32_overflowing_values_are_rejected() {
    let file = to_value(&small_reservoir());
    // 1e39 is finite in f64 and infinite as f32: the product would give NaN states.
    let mut big = without_checksum(file.clone());
    big["weights"]["values"][0] = json!(1e39);
    assert_eq!(rejected_field(load::<Reservoir>(&big)), "weights.values[0]");
    let mut null_bias = file.clone();
    null_bias["bias"][0] = Value::Null;
    assert_eq!(rejected_field(load::<Reservoir>(&null_bias)), "file");
    let overflow = r#"{"n_features":1,"weights":[1e400],"intercept":[0.0]}"#;
    assert_eq!(
        rejected_field(io::from_json_str::<Readout>(overflow)),
        "file"
    );
}

#[test]
fn a_scaled_w_is_caught_by_the_checksum_and_by_the_recomputed_radius() {
    let reservoir = small_reservoir();
    let file = to_value(&reservoir);
    let scale = |mut f: Value| {
        for v in f["weights"]["values"].as_array_mut().unwrap() {
            *v = json!(v.as_f64().unwrap() * 3.0);
        }
        f
    };
    assert_eq!(
        rejected_field(load::<Reservoir>(&scale(file.clone()))),
        "checksum"
    );
    // Without a checksum, ρ(W) is recomputed: 2.7, not the stored 0.9.
    assert_eq!(
        rejected_field(load::<Reservoir>(&scale(without_checksum(file.clone())))),
        "spectral_radius"
    );
    // The unedited file without checksum still loads, to the same model.
    let old: Reservoir = load(&without_checksum(file)).unwrap();
    assert_eq!(old.weights(), reservoir.weights());
    assert_eq!(old.spectral_radius(), reservoir.spectral_radius());
}

#[test]
fn an_edited_effective_radius_is_never_returned() {
    let reservoir = small_reservoir();
    let truth = reservoir.effective_spectral_radius();
    let mut file = to_value(&reservoir);
    assert_eq!(file["effective_spectral_radius"], json!(truth));
    file["effective_spectral_radius"] = json!(0.5);
    assert_eq!(rejected_field(load::<Reservoir>(&file)), "checksum");
    // A file without checksum: the stored value is discarded and recomputed.
    let old: Reservoir = load(&without_checksum(file)).unwrap();
    let fresh = small_reservoir();
    assert!((old.effective_spectral_radius() - truth).abs() < 1e-9 * truth);
    assert_eq!(
        old.effective_spectral_radius(),
        fresh.effective_spectral_radius()
    );
}

#[test]
fn an_edited_leak_rate_is_caught_by_the_checksum() {
    let mut file = to_value(&small_reservoir());
    file["config"]["leak_rate"] = json!(0.5);
    assert_eq!(rejected_field(load::<Reservoir>(&file)), "checksum");
    file["config"]["leak_rate"] = json!(0.0);
    assert_eq!(rejected_field(load::<Reservoir>(&file)), "config.leak_rate");
}

#[test]
fn a_switched_product_precision_or_storage_is_caught_by_the_checksum() {
    // Both only change the rounding, but a closed loop amplifies rounding.
    let file = to_value(&small_reservoir());
    assert_eq!(file["config"]["precision"], json!("F32"));
    assert_eq!(file["config"]["storage"], json!("Auto"));
    for (field, value) in [("precision", "F64"), ("storage", "Dense")] {
        let mut edited = file.clone();
        edited["config"][field] = json!(value);
        assert_eq!(rejected_field(load::<Reservoir>(&edited)), "checksum");
        // The edit itself is valid: without the checksum (a file of 0.1.0) it loads.
        let legacy: Reservoir = load(&without_checksum(edited)).unwrap();
        assert_ne!(legacy.config(), small_reservoir().config());
    }
}

#[test]
fn builds_with_non_finite_draws_are_errors_so_nothing_unloadable_is_saved() {
    for (field, config) in [
        (
            "bias",
            ReservoirConfig {
                bias: WeightDistribution::Normal {
                    mean: 0.0,
                    std_dev: f64::MAX,
                },
                ..small_config(30, 2)
            },
        ),
        (
            "input_weights",
            ReservoirConfig {
                input_weights: WeightDistribution::Uniform {
                    low: -f64::MAX,
                    high: f64::MAX,
                },
                ..small_config(30, 2)
            },
        ),
        (
            "weights",
            ReservoirConfig {
                weights: WeightDistribution::Uniform {
                    low: -f64::MAX,
                    high: f64::MAX,
                },
                ..small_config(30, 2)
            },
        ),
    ] {
        match config.build(&mut seeded_rng(1)) {
            Err(Error::InvalidParameter { name, .. }) => assert_eq!(name, field),
            other => panic!("{field}: {other:?}"),
        }
    }
    // Rescaled weights beyond f32 range: ρ = 1e300 on entries ±1.
    let huge_radius = ReservoirConfig {
        spectral_radius: 1e300,
        ..small_config(30, 2)
    };
    assert!(matches!(
        huge_radius.build(&mut seeded_rng(1)),
        Err(Error::InvalidParameter {
            name: "spectral_radius",
            ..
        })
    ));
}

fn trained_agent() -> (TrainedAgent, CuedTMaze) {
    let env = CuedTMaze::new(3);
    let config = FittedQConfig {
        reservoir: small_config(30, 4),
        epsilon: EpsilonSchedule::constant(0.5).unwrap(),
        horizon: 5,
        retrain_every: 100,
        window: 500,
        ..FittedQConfig::paper()
    };
    let mut env_run = env.clone();
    let mut agent = FittedQ::new(config, &env).unwrap();
    agent.run(&mut env_run, 400, &mut ()).unwrap();
    (agent.trained(), env)
}

/// Both agents' greedy evaluations on the same environment and seed are equal.
fn assert_same_greedy_runs(a: &TrainedAgent, b: &TrainedAgent, env: &CuedTMaze) {
    let evaluate = |agent: &TrainedAgent| {
        agent
            .policy()
            .evaluate(&mut env.clone(), 5, &mut seeded_rng(2))
            .unwrap()
    };
    assert_eq!(evaluate(a), evaluate(b));
}

fn round_trip<T>(model: &T) -> T
where
    T: serde::Serialize + serde::de::DeserializeOwned + PartialEq + std::fmt::Debug,
{
    let path = std::env::temp_dir().join(format!(
        "resq-model-files-{}-{}.json",
        std::process::id(),
        std::any::type_name::<T>().rsplit("::").next().unwrap()
    ));
    io::save_json(model, &path).unwrap();
    let loaded: T = io::load_json(&path).unwrap();
    std::fs::remove_file(&path).unwrap();
    assert_eq!(&loaded, model);
    loaded
}

#[test]
fn every_model_type_round_trips_through_a_file() {
    let configs = [
        small_config(40, 3),
        ReservoirConfig {
            activation: Activation::Identity,
            spectral_radius: 0.5,
            ..small_config(20, 1)
        },
        ReservoirConfig {
            storage: WeightStorage::Dense,
            weights: WeightDistribution::paper_bias(),
            leak_rate: 1.0,
            ..small_config(70, 2)
        },
        ReservoirConfig {
            spectral_radius: 0.0,
            activation: Activation::TanhExact,
            ..small_config(10, 2)
        },
        ReservoirConfig {
            spectral: SpectralMethod::Iterative {
                tolerance: 1e-10,
                max_restarts: 100,
            },
            ..small_config(120, 2)
        },
    ];
    for config in &configs {
        let reservoir = config.build(&mut seeded_rng(8)).unwrap();
        let _ = reservoir.effective_spectral_radius(); // stored once computed
        let path = std::env::temp_dir().join(format!("resq-mf-{}.json", std::process::id()));
        io::save_json(&reservoir, &path).unwrap();
        let loaded: Reservoir = io::load_json(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        assert_eq!(loaded.weights(), reservoir.weights());
        assert_eq!(loaded.input_weights(), reservoir.input_weights());
        assert_eq!(loaded.bias(), reservoir.bias());
        assert_eq!(loaded.config(), reservoir.config());
        assert_eq!(
            loaded.effective_spectral_radius(),
            reservoir.effective_spectral_radius()
        );
        let inputs: Vec<f64> = (0..config.inputs * 25)
            .map(|k| (k as f64 * 0.37).sin())
            .collect();
        assert_eq!(
            loaded.run(&inputs).unwrap(),
            reservoir.run(&inputs).unwrap()
        );
        round_trip(config);
    }
    round_trip(&Readout::new(vec![1.0, -2.5, 1e-300, 3.0], vec![0.25, -1.0]).unwrap());
    round_trip(&Ridge::default());
    round_trip(&EpsilonSchedule::paper());
    round_trip(&FittedQConfig::paper());

    let (trained, env) = trained_agent();
    let path = std::env::temp_dir().join(format!("resq-mf-agent-{}.json", std::process::id()));
    io::save_json(&trained, &path).unwrap();
    let loaded: TrainedAgent = io::load_json(&path).unwrap();
    std::fs::remove_file(&path).unwrap();
    assert_eq!(loaded.readout(), trained.readout());
    assert_eq!(loaded.config(), trained.config());
    assert_same_greedy_runs(&loaded, &trained, &env);
}

/// Through postcard, a format that is not self-describing (fields by position, an
/// `Option` by its tag byte): what saving writes must be what loading reads, type for
/// type, or the bytes after the first mismatch are misread.
fn postcard_round_trip<T: serde::Serialize + serde::de::DeserializeOwned>(model: &T) -> T {
    let bytes = postcard::to_stdvec(model).unwrap();
    postcard::from_bytes(&bytes).unwrap()
}

#[test]
fn model_files_round_trip_through_a_format_that_is_not_self_describing() {
    let reservoir = small_reservoir();
    let _ = reservoir.effective_spectral_radius(); // stored once computed
    let loaded = postcard_round_trip(&reservoir);
    assert_eq!(loaded.weights(), reservoir.weights());
    assert_eq!(loaded.config(), reservoir.config());
    let inputs: Vec<f64> = (0..3 * 25).map(|k| (k as f64 * 0.37).sin()).collect();
    assert_eq!(
        loaded.run(&inputs).unwrap(),
        reservoir.run(&inputs).unwrap()
    );

    let readout = Readout::new(vec![1.0, -2.5, 1e-300, 3.0], vec![0.25, -1.0]).unwrap();
    assert_eq!(postcard_round_trip(&readout), readout);

    let mut esn = resq::EsnConfig {
        reservoir: small_config(20, 1),
        feedback_scaling: Some(0.5),
        ..resq::EsnConfig::default()
    }
    .build(&mut seeded_rng(4))
    .unwrap();
    let u: Vec<f64> = (0..300).map(|t| (t as f64 * 0.3).sin()).collect();
    esn.fit(&[resq::Sequence::new(&u[..299], &u[1..])]).unwrap();
    let loaded = postcard_round_trip(&esn);
    assert_eq!(loaded.readout(), esn.readout());
    let run = |esn: &resq::Esn| esn.predict(&mut esn.zero_state(), &u[..50]).unwrap();
    assert_eq!(run(&loaded), run(&esn));

    let (trained, env) = trained_agent();
    let loaded = postcard_round_trip(&trained);
    assert_eq!(loaded.readout(), trained.readout());
    assert_same_greedy_runs(&loaded, &trained, &env);
}

#[test]
fn edited_readouts_feedback_and_actions_are_caught_by_the_checksums() {
    let readout = Readout::new(vec![1.0, -2.5], vec![0.25]).unwrap();
    let esn_of_seed = |seed| {
        resq::EsnConfig {
            reservoir: small_config(20, 1),
            feedback_scaling: Some(0.5),
            ..resq::EsnConfig::default()
        }
        .build(&mut seeded_rng(seed))
        .unwrap()
    };
    let esn = esn_of_seed(1);
    let (trained, _) = trained_agent();
    let agent = to_value(&trained);

    // Consistent edits: every value stays valid, the shapes still fit.
    let mut scaled = to_value(&readout);
    scaled["weights"][0] = json!(10.0);
    assert_eq!(rejected_field(load::<Readout>(&scaled)), "checksum");
    let mut moved = to_value(&readout);
    moved["intercept"][0] = json!(0.5);
    assert_eq!(rejected_field(load::<Readout>(&moved)), "checksum");
    let mut feedback = to_value(&esn);
    feedback["config"]["feedback_scaling"] = json!(2.0);
    assert_eq!(rejected_field(load::<resq::Esn>(&feedback)), "checksum");
    let mut weight = to_value(&esn);
    weight["readout"]["weights"][3] = json!(1.0);
    assert_eq!(rejected_field(load::<resq::Esn>(&weight)), "checksum");
    // A readout of the same shape from another model, with its own valid checksum.
    let mut fitted = esn_of_seed(2);
    let u: Vec<f64> = (0..300).map(|t| (t as f64 * 0.3).sin()).collect();
    fitted
        .fit(&[resq::Sequence::new(&u[..299], &u[1..])])
        .unwrap();
    let mut swapped = to_value(&esn);
    swapped["readout"] = to_value(fitted.readout());
    assert!(load::<Readout>(&swapped["readout"]).is_ok());
    assert_eq!(rejected_field(load::<resq::Esn>(&swapped)), "checksum");
    // So is a reservoir of the same config from another seed.
    let mut swapped = to_value(&esn);
    swapped["reservoir"] = to_value(fitted.reservoir());
    assert!(load::<Reservoir>(&swapped["reservoir"]).is_ok());
    assert_eq!(rejected_field(load::<resq::Esn>(&swapped)), "checksum");
    let other_agent = TrainedAgent::new(
        trained.config().clone(),
        trained
            .config()
            .reservoir
            .build(&mut seeded_rng(77))
            .unwrap(),
        trained.readout().clone(),
    )
    .unwrap();
    let mut swapped = agent.clone();
    swapped["reservoir"] = to_value(other_agent.reservoir());
    assert_eq!(rejected_field(load::<TrainedAgent>(&swapped)), "checksum");
    // Deleting the model's own checksum does not skip that check: its readout still
    // has one, which a file from before the checksums would not.
    let esn_swapped = {
        let mut file = to_value(&esn);
        file["reservoir"] = to_value(fitted.reservoir());
        without_checksum(file)
    };
    assert_eq!(rejected_field(load::<resq::Esn>(&esn_swapped)), "checksum");
    assert_eq!(
        rejected_field(load::<TrainedAgent>(&without_checksum(swapped))),
        "checksum"
    );
    let mut actions = agent.clone();
    actions["config"]["actions"]["Scalar"][0] = json!(-0.5);
    assert_eq!(rejected_field(load::<TrainedAgent>(&actions)), "checksum");

    // Settings that do not change the outputs may be edited (before a re-fit).
    let mut washout = to_value(&esn);
    washout["config"]["washout"] = json!(7);
    assert_eq!(load::<resq::Esn>(&washout).unwrap().config().washout, 7);
    let mut horizon = agent.clone();
    horizon["config"]["horizon"] = json!(3);
    assert_eq!(load::<TrainedAgent>(&horizon).unwrap().config().horizon, 3);

    // Files written before the checksums existed load, and unchanged files load equal.
    assert_eq!(
        load::<Readout>(&without_checksum(to_value(&readout))).unwrap(),
        readout
    );
    let mut legacy = without_checksum(to_value(&esn));
    legacy["readout"] = without_checksum(legacy["readout"].clone());
    assert_eq!(load::<resq::Esn>(&legacy).unwrap().readout(), esn.readout());
    let mut legacy = without_checksum(agent.clone());
    legacy["readout"] = without_checksum(legacy["readout"].clone());
    assert!(load::<TrainedAgent>(&legacy).is_ok());
    assert_eq!(load::<Readout>(&to_value(&readout)).unwrap(), readout);
}

#[test]
fn model_files_with_a_field_this_version_does_not_know_are_rejected() {
    // A field a newer version may give meaning to is not silently dropped.
    let with_extra = |mut file: Value| {
        file.as_object_mut()
            .unwrap()
            .insert("surprise".into(), json!(1));
        file
    };
    let unknown = |message: String| assert!(message.contains("surprise"), "{message}");
    let readout = Readout::new(vec![1.0, -2.5], vec![0.25]).unwrap();
    let esn = resq::EsnConfig {
        reservoir: small_config(20, 1),
        ..resq::EsnConfig::default()
    }
    .build(&mut seeded_rng(1))
    .unwrap();
    let (trained, _) = trained_agent();
    unknown(format!(
        "{:?}",
        load::<Reservoir>(&with_extra(to_value(&small_reservoir()))).unwrap_err()
    ));
    unknown(format!(
        "{:?}",
        load::<Readout>(&with_extra(to_value(&readout))).unwrap_err()
    ));
    unknown(format!(
        "{:?}",
        load::<resq::Esn>(&with_extra(to_value(&esn))).unwrap_err()
    ));
    let agent = serde_json::to_value(&trained).unwrap();
    unknown(format!(
        "{:?}",
        load::<TrainedAgent>(&with_extra(agent)).unwrap_err()
    ));
    // Without the extra field each loads.
    assert!(load::<Readout>(&to_value(&readout)).is_ok());
    assert!(load::<resq::Esn>(&to_value(&esn)).is_ok());
}

#[test]
fn load_errors_are_typed_with_the_parser_error_as_source() {
    assert_eq!(
        rejected_field(io::from_json_str::<Reservoir>("{\"config\": 3")),
        "file"
    );
    assert_eq!(
        rejected_field(io::from_reader::<Readout, _>(&b"[]"[..])),
        "file"
    );
    match io::load_json::<Reservoir>("/nonexistent/dir/reservoir.json") {
        Err(Error::Io { path, source }) => {
            assert!(path.contains("reservoir.json"));
            assert_eq!(source.kind(), std::io::ErrorKind::NotFound);
        }
        other => panic!("{other:?}"),
    }
    // A rejected part inside a trained agent names the part.
    let (trained, _) = trained_agent();
    let mut file = to_value(&trained);
    file["readout"]["intercept"] = json!([0.0, 0.0]);
    match load::<TrainedAgent>(&file) {
        Err(Error::InvalidModel { what, field, .. }) => {
            assert_eq!((what, field.as_str()), ("readout", "weights"))
        }
        other => panic!("{other:?}"),
    }
    let mut mismatched = to_value(&trained);
    mismatched["readout"] = to_value(&Readout::zeros(7, 1));
    match load::<TrainedAgent>(&mismatched) {
        Err(Error::InvalidModel { what, field, .. }) => {
            assert_eq!((what, field.as_str()), ("trained agent", "readout"))
        }
        other => panic!("{other:?}"),
    }
    // An action encoding wider than the reservoir's inputs (it loaded, and failed only
    // when the agent was evaluated).
    let inputs = trained.reservoir().inputs();
    let mut too_wide = to_value(&trained);
    too_wide["config"]["actions"] = json!({ "OneHot": inputs + 1 });
    match load::<TrainedAgent>(&too_wide) {
        Err(Error::InvalidModel { what, field, .. }) => {
            assert_eq!((what, field.as_str()), ("trained agent", "actions"))
        }
        other => panic!("{other:?}"),
    }
}

fn too_large<T: std::fmt::Debug>(result: resq::Result<T>) -> u128 {
    match result {
        Err(Error::TooLarge {
            requested_bytes, ..
        }) => requested_bytes,
        other => panic!("expected TooLarge, got {other:?}"),
    }
}

#[test]
fn reservoir_sizes_that_cannot_be_allocated_are_errors() {
    // Each asks for petabytes or more, or wraps: beyond any machine's memory.
    for units in [
        1_000_000_000usize,
        4_000_000_000,
        1 << 32,
        (1 << 32) + 1,
        1 << 63,
    ] {
        let bytes = too_large(small_config(units, 10).build(&mut seeded_rng(0)));
        assert!(bytes >= 1 << 50, "units {units}: {bytes} bytes");
    }
    let bytes = too_large(small_config(400, 1_000_000_000_000).build(&mut seeded_rng(0)));
    assert!(bytes >= 400 * 1_000_000_000_000 * 8);
    assert!(matches!(
        small_config(1 << 40, 1 << 40).validate(),
        Err(Error::TooLarge { .. })
    ));
    assert!(matches!(
        Csr::zeros(usize::MAX, 1),
        Err(Error::TooLarge {
            what: "row pointers",
            ..
        })
    ));
    // A config file with 4·10⁹ units loads (configs are plain data) and fails to build.
    let mut file = to_value(&ReservoirConfig::paper());
    file["units"] = json!(4_000_000_000u64);
    let config: ReservoirConfig = load(&file).unwrap();
    too_large(config.build(&mut seeded_rng(0)));
}

#[test]
fn accumulators_agents_and_evaluations_too_large_to_allocate_are_errors() {
    let bytes = too_large(NormalEquations::new(10_000_000, 1));
    assert_eq!(bytes, 16 * (10_000_001u128 * 10_000_001 + 10_000_001));
    too_large(NormalEquations::new(usize::MAX, 1));
    too_large(NormalEquations::new(1, usize::MAX));
    let config = FittedQConfig {
        reservoir: ReservoirConfig {
            density: 1e-6,
            ..small_config(10_000_000, 4)
        },
        ..FittedQConfig::paper()
    };
    too_large(FittedQ::new(config, &CuedTMaze::new(3)));
    let (trained, env) = trained_agent();
    too_large(
        trained
            .policy()
            .evaluate(&mut env.clone(), usize::MAX / 2, &mut seeded_rng(0)),
    );
}

/// Sizes measured to abort before, which fit in no 24 GiB machine but might in a bigger
/// one (so not in CI): `cargo test --test model_files -- --ignored beyond_24_gib`.
#[test]
#[ignore = "sizes relative to a 24 GiB machine; run by hand"]
fn sizes_beyond_a_24_gib_machine_are_errors() {
    too_large(NormalEquations::new(100_000, 1));
    let config = FittedQConfig {
        reservoir: small_config(40_000, 4),
        ..FittedQConfig::paper()
    };
    too_large(FittedQ::new(config, &CuedTMaze::new(3)));
    let (trained, env) = trained_agent();
    too_large(
        trained
            .policy()
            .evaluate(&mut env.clone(), 1_000_000_000_000, &mut seeded_rng(0)),
    );
}

/// A 10⁵-unit paper reservoir needs ≈ 25 GB, about a 24 GiB machine's memory: whether
/// the system grants it depends on the machine, so this runs only under an address-space
/// limit that it exceeds: `ulimit -v 8000000` (8 GB) and `RESQ_UNDER_ULIMIT=1`, then
/// `cargo test --test model_files -- --ignored under_a_memory_limit`.
#[test]
#[ignore = "needs `ulimit -v 8000000` and RESQ_UNDER_ULIMIT=1"]
fn a_paper_reservoir_of_1e5_units_under_a_memory_limit_is_an_error() {
    assert!(
        std::env::var_os("RESQ_UNDER_ULIMIT").is_some(),
        "set `ulimit -v 8000000` and RESQ_UNDER_ULIMIT=1: without a limit this would try to allocate 25 GB"
    );
    too_large(small_config(100_000, 10).build(&mut seeded_rng(0)));
}

#[test]
fn misspelled_or_unknown_config_fields_are_rejected_at_every_depth() {
    use resq::memory_capacity::MemoryCapacityConfig;
    use resq::readout::{LmsConfig, RlsConfig};
    use resq::{EsnConfig, FittedQConfig, Ridge};
    // A misspelled optional field would otherwise load as None (feedback off).
    let esn_config = EsnConfig {
        feedback_scaling: Some(0.5),
        ..EsnConfig::default()
    };
    let renamed = |mut value: Value, path: &[&str], to: &str| {
        let (last, parents) = path.split_last().unwrap();
        let mut object = &mut value;
        for key in parents {
            object = &mut object[*key];
        }
        let map = object.as_object_mut().unwrap();
        let moved = map
            .remove(*last)
            .unwrap_or_else(|| panic!("no field {last}"));
        map.insert(to.into(), moved);
        value
    };
    let names = |error: String, field: &str| assert!(error.contains(field), "{error}");
    let config = to_value(&esn_config);
    names(
        format!(
            "{:?}",
            load::<EsnConfig>(&renamed(
                config.clone(),
                &["feedback_scaling"],
                "feedback_scalng"
            ))
            .unwrap_err()
        ),
        "feedback_scalng",
    );
    names(
        format!(
            "{:?}",
            load::<EsnConfig>(&renamed(config.clone(), &["ridge", "lambda"], "lamda")).unwrap_err()
        ),
        "lamda",
    );
    names(
        format!(
            "{:?}",
            load::<EsnConfig>(&renamed(config, &["reservoir", "leak_rate"], "leak_rtae"))
                .unwrap_err()
        ),
        "leak_rtae",
    );
    // Inside a saved model, where the config sits under the model's own fields.
    let esn = esn_config.build(&mut seeded_rng(1)).unwrap();
    let file = to_value(&esn);
    assert!(load::<resq::Esn>(&file).is_ok());
    let config_key = ["config", "ridge", "lambda"];
    names(
        format!(
            "{:?}",
            load::<resq::Esn>(&renamed(file, &config_key, "lamda")).unwrap_err()
        ),
        "lamda",
    );
    // A struct variant of an enum (the solver's rcond) and every other config type.
    let ridge = to_value(&Ridge::default());
    names(
        format!(
            "{:?}",
            load::<Ridge>(&renamed(
                ridge,
                &["solver", "CholeskyOrPseudoInverse", "rcond"],
                "rcnd"
            ))
            .unwrap_err()
        ),
        "rcnd",
    );
    let with_extra = |mut value: Value| {
        value
            .as_object_mut()
            .unwrap()
            .insert("surprise".into(), json!(1));
        value
    };
    let extra = |error: String| names(error, "surprise");
    extra(format!(
        "{:?}",
        load::<ReservoirConfig>(&with_extra(to_value(&small_config(5, 1)))).unwrap_err()
    ));
    extra(format!(
        "{:?}",
        load::<RlsConfig>(&with_extra(to_value(&RlsConfig::default()))).unwrap_err()
    ));
    extra(format!(
        "{:?}",
        load::<LmsConfig>(&with_extra(to_value(&LmsConfig::default()))).unwrap_err()
    ));
    extra(format!(
        "{:?}",
        load::<FittedQConfig>(&with_extra(to_value(&FittedQConfig::default()))).unwrap_err()
    ));
    extra(format!(
        "{:?}",
        load::<MemoryCapacityConfig>(&with_extra(to_value(&MemoryCapacityConfig::default())))
            .unwrap_err()
    ));
}

#[test]
fn configs_are_validated_when_loaded_and_never_saved_invalid() {
    use resq::EsnConfig;
    use resq::readout::{LmsConfig, RlsConfig};
    let esn = to_value(&EsnConfig::default());
    let mut bad = esn.clone();
    bad["state_noise"] = json!(-1.0);
    assert_eq!(rejected_field(load::<EsnConfig>(&bad)), "state_noise");
    let mut bad = esn.clone();
    bad["outputs"] = json!(0);
    assert_eq!(rejected_field(load::<EsnConfig>(&bad)), "outputs");
    let mut bad = esn.clone();
    bad["reservoir"]["leak_rate"] = json!(-5.0);
    assert_eq!(rejected_field(load::<EsnConfig>(&bad)), "leak_rate");

    let reservoir = to_value(&small_config(40, 3));
    let mut bad = reservoir.clone();
    bad["leak_rate"] = json!(-5.0);
    assert_eq!(rejected_field(load::<ReservoirConfig>(&bad)), "leak_rate");
    let mut huge = reservoir.clone();
    huge["units"] = json!(u64::MAX);
    assert!(matches!(
        load::<ReservoirConfig>(&huge),
        Err(Error::InvalidModel {
            what: "reservoir config",
            ..
        })
    ));

    let mut bad = to_value(&FittedQConfig::default());
    bad["discount"] = json!(1.5);
    assert_eq!(rejected_field(load::<FittedQConfig>(&bad)), "discount");
    let mut bad = to_value(&RlsConfig::default());
    bad["delta"] = json!(0.0);
    assert!(load::<RlsConfig>(&bad).is_err());
    let mut bad = to_value(&LmsConfig::default());
    bad["learning_rate"] = json!(3.0);
    assert!(load::<LmsConfig>(&bad).is_err());

    // A pure feedback generator's reservoir has no input column of its own: valid as part
    // of its EsnConfig, which checks it with the feedback column added.
    let generator = EsnConfig {
        reservoir: ReservoirConfig {
            inputs: 0,
            ..EsnConfig::default().reservoir
        },
        feedback_scaling: Some(0.5),
        ..EsnConfig::default()
    };
    generator.validate().unwrap();
    assert_eq!(load::<EsnConfig>(&to_value(&generator)).unwrap(), generator);

    // Saving re-reads what it wrote: an invalid config is never written.
    let invalid = EsnConfig {
        state_noise: -1.0,
        ..EsnConfig::default()
    };
    assert!(io::to_json_string(&invalid).is_err());
}

#[test]
fn online_learners_runs_and_batch_predictions_too_large_to_allocate_are_errors() {
    use resq::readout::{Lms, LmsConfig, Rls, RlsConfig};
    for (features, outputs) in [(1usize << 30, 1usize), (1, 1 << 40), (1, usize::MAX)] {
        let rls = Rls::new(features, outputs, RlsConfig::default());
        assert!(
            matches!(
                rls,
                Err(Error::TooLarge { .. } | Error::InvalidParameter { .. })
            ),
            "RLS {features} × {outputs}: {:?}",
            rls.err()
        );
    }
    for (features, outputs) in [(1usize << 40, 1usize), (2, usize::MAX)] {
        let lms = Lms::new(features, outputs, LmsConfig::default());
        assert!(
            matches!(lms, Err(Error::TooLarge { .. })),
            "{:?}",
            lms.err()
        );
    }
    // n_features + 1 used to wrap to a zero-width learner in release builds.
    let wraps = Lms::new(usize::MAX, 1, LmsConfig::default());
    assert!(
        matches!(
            wraps,
            Err(Error::InvalidParameter {
                name: "n_features",
                ..
            })
        ),
        "{:?}",
        wraps.err()
    );
    // 2¹⁷ × 2¹⁷ predictions of 8 bytes: 128 GiB.
    let wide = Readout::new(vec![1.0; 1 << 17], vec![0.0; 1 << 17]).unwrap();
    let batch = wide.predict_batch(&vec![1.0; 1 << 17]);
    assert!(matches!(
        batch,
        Err(Error::TooLarge {
            what: "predictions",
            ..
        })
    ));
    // 2²⁶ steps × 2 000 units × 8 bytes ≈ 1.1 TB of states: they do not fit.
    let r = small_config(2_000, 1).build(&mut seeded_rng(1)).unwrap();
    let states = r.run(&vec![0.1; 1 << 26]);
    assert!(
        matches!(
            states,
            Err(Error::TooLarge {
                what: "reservoir states",
                ..
            })
        ),
        "{:?}",
        states.err().map(|e| e.to_string())
    );
}

#[test]
fn structured_weights_beyond_f32_and_dense_working_copies_are_checked_at_build() {
    use resq::Topology;
    let build = |topology: Topology, spectral_radius: f64| {
        ReservoirConfig {
            units: 20,
            inputs: 1,
            topology,
            spectral_radius,
            ..ReservoirConfig::paper()
        }
        .build(&mut seeded_rng(0))
    };
    // A cycle weight or an orthogonal radius whose entries overflow f32: the product
    // would be infinite, the states NaN.
    for (topology, radius) in [
        (Topology::SimpleCycle { weight: 1e300 }, 0.9),
        (Topology::DelayLine { weight: 1e300 }, 0.9),
        (Topology::Orthogonal, 1e39),
    ] {
        let r = build(topology.clone(), radius);
        assert!(
            matches!(
                r,
                Err(Error::InvalidParameter {
                    name: "topology",
                    ..
                })
            ),
            "{topology:?}: {:?}",
            r.err()
        );
    }
    assert!(build(Topology::SimpleCycle { weight: 1e30 }, 0.9).is_ok());
    // Dense copies the sparse estimate did not count: an orthogonal W of 2¹⁷ units
    // (137 GB of f64), and dense eigenvalues of 60 000 units.
    let orthogonal = ReservoirConfig {
        units: 1 << 17,
        inputs: 1,
        density: 1e-9,
        topology: Topology::Orthogonal,
        ..ReservoirConfig::paper()
    };
    assert!(too_large(orthogonal.build(&mut seeded_rng(0))) > 100_000_000_000);
    let exact = ReservoirConfig {
        units: 60_000,
        inputs: 1,
        density: 1e-4,
        spectral: SpectralMethod::Exact,
        ..ReservoirConfig::paper()
    };
    assert!(too_large(exact.build(&mut seeded_rng(0))) > 60_000 * 60_000 * 8);
}
