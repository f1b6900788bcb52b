//! Seeded mutation test of the loaders: thousands of corrupted model files per model type
//! (reservoir, readout, trained agent, configs), each loaded under `catch_unwind`.
//! Required: zero panics, zero aborts (the test finishing is the evidence), and every
//! file that loads yields a model that steps and predicts without a panic.
//!
//! Mutations are drawn from `resq::seeded_rng`, so a failure reproduces with its seed:
//! text edits (a byte changed, a span deleted or duplicated, a digit inserted) and
//! structural edits of the JSON tree (a number replaced by an edge value or scaled, an
//! array element removed or duplicated, a key removed, an array emptied).

mod common;

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Mutex;

use common::CuedTMaze;
use rand::{Rng, RngExt};
use resq::spectral::SpectralMethod;
use resq::{
    Candidates, EpsilonSchedule, FittedQ, FittedQConfig, Readout, Reservoir, ReservoirConfig,
    Ridge, SeededRng, TrainedAgent, io, seeded_rng,
};
use serde_json::{Value, json};

/// Mutated files per model type and CI run.
const FILES_PER_TYPE: usize = 10_000;

#[derive(Debug, Default)]
struct Counts {
    tried: usize,
    rejected: usize,
    loaded: usize,
    other_errors_after_loading: usize,
    panics: usize,
}

static PANICS: Mutex<Vec<String>> = Mutex::new(Vec::new());

/// Runs `f`, counting (and recording) a panic instead of unwinding through the test.
fn guarded<T>(what: &str, counts: &mut Counts, f: impl FnOnce() -> T) -> Option<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(value) => Some(value),
        Err(payload) => {
            counts.panics += 1;
            let message = payload
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            PANICS.lock().unwrap().push(format!("{what}: {message}"));
            None
        }
    }
}

const EDGE_NUMBERS: [f64; 14] = [
    0.0,
    -1.0,
    1.0,
    2.0,
    0.5,
    1e39,
    1e308,
    -1e308,
    4e9,
    4294967296.0,
    9.3e18,
    1e-300,
    65536.0,
    3.0,
];

fn pick<R: Rng + ?Sized>(rng: &mut R, n: usize) -> usize {
    rng.random_range(0..n)
}

/// Every node of the tree, as JSON pointers.
fn pointers(value: &Value, at: String, out: &mut Vec<String>) {
    out.push(at.clone());
    match value {
        Value::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                pointers(item, format!("{at}/{i}"), out);
            }
        }
        Value::Object(map) => {
            for (key, item) in map {
                pointers(item, format!("{at}/{key}"), out);
            }
        }
        _ => {}
    }
}

fn mutate_tree(tree: &Value, rng: &mut SeededRng) -> String {
    let mut tree = tree.clone();
    let mut all = Vec::new();
    pointers(&tree, String::new(), &mut all);
    let edits = 1 + pick(rng, 3);
    for _ in 0..edits {
        let at = &all[pick(rng, all.len())];
        let Some(node) = tree.pointer_mut(at) else {
            continue;
        };
        match node {
            Value::Number(n) => {
                let x = n.as_f64().unwrap_or(0.0);
                let replacement = match pick(rng, 6) {
                    0 => json!(EDGE_NUMBERS[pick(rng, EDGE_NUMBERS.len())]),
                    1 => json!(x * 3.0),
                    2 => json!(x + 1.0),
                    3 => json!(u64::MAX),
                    4 => json!(-(x.abs()) - 1.0),
                    _ => Value::Null,
                };
                *node = replacement;
            }
            Value::Array(items) if !items.is_empty() => match pick(rng, 4) {
                0 => {
                    items.remove(pick(rng, items.len()));
                }
                1 => {
                    let k = pick(rng, items.len());
                    items.insert(k, items[k].clone());
                }
                2 => items.clear(),
                _ => {
                    let (a, b) = (pick(rng, items.len()), pick(rng, items.len()));
                    items.swap(a, b);
                }
            },
            Value::Object(map) if !map.is_empty() => {
                let key = map.keys().nth(pick(rng, map.len())).unwrap().clone();
                map.remove(&key);
            }
            Value::String(s) => s.push('x'),
            Value::Bool(b) => *b = !*b,
            _ => *node = json!(pick(rng, 100)),
        }
    }
    tree.to_string()
}

fn mutate_text(text: &str, rng: &mut SeededRng) -> String {
    let mut bytes = text.as_bytes().to_vec();
    for _ in 0..1 + pick(rng, 2) {
        let len = bytes.len().max(1);
        let k = pick(rng, len);
        match pick(rng, 4) {
            0 => {
                if k < bytes.len() {
                    bytes[k] = b"0123456789-.,:[]{}\"e"[pick(rng, 20)];
                }
            }
            1 => {
                let end = (k + 1 + pick(rng, 16)).min(bytes.len());
                bytes.drain(k.min(end)..end);
            }
            2 => {
                let end = (k + 1 + pick(rng, 16)).min(bytes.len());
                let span: Vec<u8> = bytes[k.min(end)..end].to_vec();
                let at = k.min(bytes.len());
                bytes.splice(at..at, span);
            }
            _ => {
                let at = k.min(bytes.len());
                bytes.insert(at, b"0123456789"[pick(rng, 10)]);
            }
        }
    }
    String::from_utf8_lossy(&bytes).into_owned()
}

/// `FILES_PER_TYPE` mutants of `bases` (round robin), loaded as `T` and, when they load,
/// exercised by `exercise` (which returns whether it ran without an error).
fn mutation_run<T: serde::de::DeserializeOwned>(
    name: &str,
    seed: u64,
    bases: &[String],
    exercise: impl Fn(&T) -> bool,
) -> Counts {
    let trees: Vec<Value> = bases
        .iter()
        .map(|b| serde_json::from_str(b).unwrap())
        .collect();
    let mut rng = seeded_rng(seed);
    let mut counts = Counts::default();
    for i in 0..FILES_PER_TYPE {
        let base = i % bases.len();
        let text = if rng.random::<bool>() {
            mutate_tree(&trees[base], &mut rng)
        } else {
            mutate_text(&bases[base], &mut rng)
        };
        counts.tried += 1;
        let Some(loaded) = guarded(name, &mut counts, || io::from_json_str::<T>(&text)) else {
            continue;
        };
        match loaded {
            Err(_) => counts.rejected += 1,
            Ok(model) => {
                counts.loaded += 1;
                if guarded(name, &mut counts, || exercise(&model)) == Some(false) {
                    counts.other_errors_after_loading += 1;
                }
            }
        }
    }
    println!("{name}: {counts:?}");
    counts
}

fn step_and_candidates(r: &Reservoir) -> bool {
    let inputs: Vec<f64> = (0..r.inputs()).map(|k| 0.3 * k as f64 - 0.5).collect();
    let mut state = r.zero_state();
    let stepped = (0..3).all(|_| r.step(&mut state, &inputs).is_ok());
    let mut out = Candidates::new();
    let varied = [r.inputs() - 1];
    stepped
        && r.candidates(&state, &inputs, &varied, &[-1.0, 0.0, 1.0], &mut out)
            .is_ok()
        && state.as_slice().iter().all(|x| x.is_finite())
}

/// Builds and steps a config only when that is cheap (a mutated size or restart count
/// could ask for hours of legitimate work, which is not what this test measures).
fn cheap_to_build(c: &ReservoirConfig) -> bool {
    let restarts_ok = match c.spectral {
        SpectralMethod::Iterative { max_restarts, .. } => max_restarts <= 1_000,
        _ => true,
    };
    c.units <= 64 && c.inputs <= 64 && restarts_ok
}

fn small_reservoir_config() -> ReservoirConfig {
    ReservoirConfig {
        units: 12,
        inputs: 4,
        density: 0.3,
        ..ReservoirConfig::paper()
    }
}

fn json<T: serde::Serialize + serde::de::DeserializeOwned>(model: &T) -> String {
    io::to_json_string(model).unwrap()
}

fn trained_agent() -> TrainedAgent {
    let env = CuedTMaze::new(2);
    let config = FittedQConfig {
        reservoir: ReservoirConfig {
            units: 10,
            ..small_reservoir_config()
        },
        epsilon: EpsilonSchedule::constant(0.5).unwrap(),
        horizon: 3,
        retrain_every: 50,
        window: 200,
        ..FittedQConfig::paper()
    };
    let mut agent = FittedQ::new(config, &env).unwrap();
    agent.run(&mut env.clone(), 150, &mut ()).unwrap();
    agent.trained()
}

fn assert_no_panics(counts: &[Counts]) {
    let panics: usize = counts.iter().map(|c| c.panics).sum();
    let recorded = PANICS.lock().unwrap();
    assert_eq!(
        panics,
        0,
        "panics: {:?}",
        &recorded[..recorded.len().min(10)]
    );
    for c in counts {
        assert_eq!(c.tried, FILES_PER_TYPE);
        assert_eq!(c.rejected + c.loaded, c.tried);
    }
}

#[test]
fn the_guard_counts_a_panic_instead_of_unwinding() {
    let mut counts = Counts::default();
    let quiet = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let result: Option<()> = guarded("self-check", &mut counts, || panic!("deliberate"));
    std::panic::set_hook(quiet);
    assert!(result.is_none());
    assert_eq!(counts.panics, 1);
    assert!(
        PANICS
            .lock()
            .unwrap()
            .iter()
            .any(|m| m == "self-check: deliberate")
    );
    PANICS
        .lock()
        .unwrap()
        .retain(|m| m != "self-check: deliberate");
}

#[test]
fn mutated_reservoir_and_readout_files_never_panic() {
    let config = small_reservoir_config();
    let reservoir = config.build(&mut seeded_rng(1)).unwrap();
    let _ = reservoir.effective_spectral_radius();
    let with_checksum = json(&reservoir);
    let mut old: Value = serde_json::from_str(&with_checksum).unwrap();
    old.as_object_mut().unwrap().remove("checksum");
    let identity = ReservoirConfig {
        activation: resq::Activation::Identity,
        leak_rate: 1.0,
        units: 8,
        ..config
    }
    .build(&mut seeded_rng(2))
    .unwrap();
    let reservoirs = mutation_run(
        "reservoir",
        11,
        &[with_checksum, old.to_string(), json(&identity)],
        step_and_candidates,
    );
    let readout = Readout::new(vec![0.5, -1.0, 2.0, 0.25, 1.0, 0.0], vec![0.1, -0.2]).unwrap();
    // Without its checksum, mutated values also reach the checks after the shapes.
    let mut unchecked: Value = serde_json::from_str(&json(&readout)).unwrap();
    unchecked.as_object_mut().unwrap().remove("checksum");
    let readout_files = [json(&readout), unchecked.to_string()];
    let readouts = mutation_run("readout", 12, &readout_files, |r: &Readout| {
        let x = vec![0.7; r.n_features()];
        r.predict(&x).is_ok() && r.predict_batch(&[x.clone(), x].concat()).is_ok()
    });
    assert!(reservoirs.loaded > 0 && readouts.loaded > 0);
    assert_no_panics(&[reservoirs, readouts]);
}

#[test]
fn mutated_trained_agent_files_never_panic() {
    let agent = trained_agent();
    let env = CuedTMaze::new(2);
    let counts = mutation_run("trained agent", 13, &[json(&agent)], |a: &TrainedAgent| {
        let mut env = env.clone();
        let stepped = step_and_candidates(a.reservoir());
        let episode = a.policy().episode(&mut env, &mut seeded_rng(0), None);
        // Errors here are mutated action counts that no longer fit the environment.
        stepped && episode.is_ok()
    });
    assert!(counts.loaded > 0);
    assert_no_panics(&[counts]);
}

#[test]
fn mutated_config_files_never_panic() {
    let env = CuedTMaze::new(2);
    let build_and_step = |c: &ReservoirConfig| {
        c.validate().is_ok()
            && (!cheap_to_build(c)
                || c.build(&mut seeded_rng(0))
                    .is_ok_and(|r| step_and_candidates(&r)))
    };
    let reservoir_configs = mutation_run(
        "reservoir config",
        14,
        &[
            json(&small_reservoir_config()),
            json(&ReservoirConfig::paper()),
        ],
        build_and_step,
    );
    let agent_config = trained_agent().config().clone();
    let agent_configs = mutation_run(
        "FittedQ config",
        15,
        &[json(&agent_config), json(&FittedQConfig::paper())],
        |c: &FittedQConfig| {
            if c.validate().is_err() || !cheap_to_build(&c.reservoir) || c.window > 10_000 {
                return c.validate().is_ok();
            }
            match FittedQ::new(c.clone(), &env) {
                Ok(mut agent) => agent.run(&mut env.clone(), 60, &mut ()).is_ok(),
                Err(_) => false,
            }
        },
    );
    let ridges = mutation_run("ridge", 17, &[json(&Ridge::default())], |r: &Ridge| {
        r.validate().is_ok()
    });
    let schedules = mutation_run(
        "epsilon schedule",
        18,
        &[json(&EpsilonSchedule::paper())],
        |s: &EpsilonSchedule| (0.0..=1.0).contains(&s.epsilon(u64::MAX)),
    );
    assert!(reservoir_configs.loaded > 0 && agent_configs.loaded > 0);
    assert_no_panics(&[reservoir_configs, agent_configs, ridges, schedules]);
}

/// A small fitted time-series model with feedback (every part of the file in use).
fn fitted_esn() -> resq::Esn {
    let config = resq::EsnConfig {
        reservoir: ReservoirConfig {
            units: 10,
            inputs: 1,
            ..small_reservoir_config()
        },
        washout: 5,
        feedback_scaling: Some(0.2),
        ..resq::EsnConfig::default()
    };
    let mut esn = config.build(&mut seeded_rng(3)).unwrap();
    let series: Vec<f64> = (0..80).map(|t| (t as f64 * 0.3).sin()).collect();
    esn.fit(&[resq::Sequence::new(&series[..79], &series[1..])])
        .unwrap();
    esn
}

#[test]
fn mutated_esn_files_never_panic() {
    let esn = fitted_esn();
    let counts = mutation_run("esn", 14, &[json(&esn)], |e: &resq::Esn| {
        let inputs = vec![0.1; 3 * e.config().reservoir.inputs];
        let mut state = e.zero_state();
        let predicted = e.predict(&mut state, &inputs);
        // A mutated readout may make the generator diverge: that is an error, not a panic.
        let generated = e.generate(&mut state, 4);
        predicted.is_ok() && generated.is_ok() && predicted.unwrap().iter().all(|v| v.is_finite())
    });
    assert!(counts.loaded > 0);
    assert_no_panics(&[counts]);
}
