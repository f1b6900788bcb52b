//! Two standard reservoir-computing benchmarks with the [`resq::Esn`] pipeline:
//!
//! * NARMA-10 one-step prediction (system identification): NRMSE on a held-out part;
//! * Lorenz closed-loop generation (dt = 0.02, λ_max = 0.906): the valid prediction time
//!   (normalized error ≤ 0.4) in Lyapunov times, mean over test starts.
//!
//! Times (fits, Lorenz warm-ups and generation) are medians of `--repeats` runs, which
//! must give the same values. Writes `--out DIR/summary.json` (default `target/forecast`) and two plots
//! (`narma10.svg`, `lorenz.svg`); `--export DIR` also writes the data and settings for
//! `scripts/reservoirpy_compare.py`.
//!
//! ```text
//! cargo run --release --example forecast
//! ```

#[path = "support/plot.rs"]
mod plot;
#[path = "support/timing.rs"]
mod timing;

use std::path::PathBuf;
use std::time::Instant;

use clap::Parser;
use resq::datasets::{FlowSampling, LORENZ_LYAPUNOV_EXPONENT, Lorenz, lorenz, narma};
use resq::metrics::{VALID_TIME_THRESHOLD, lyapunov_times, nrmse, valid_prediction_steps};
use resq::{EsnConfig, ReservoirConfig, Ridge, Sequence, WeightDistribution};

#[derive(Parser, Debug)]
struct Cli {
    /// Directory of summary.json and the plots
    #[arg(long, default_value = "target/forecast")]
    out: PathBuf,
    /// Also export the data and settings (JSON) for the ReservoirPy comparison
    #[arg(long)]
    export: Option<PathBuf>,
    /// Reservoir units (both tasks)
    #[arg(long, default_value_t = 400)]
    units: usize,
    /// Seed of the data and the reservoir
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Lorenz test starts
    #[arg(long, default_value_t = 10)]
    starts: usize,
    /// Lorenz spectral radius
    #[arg(long, default_value_t = 0.9)]
    lorenz_radius: f64,
    /// Lorenz input scale (W_in uniform in ±scale)
    #[arg(long, default_value_t = 0.2)]
    lorenz_input_scale: f64,
    /// Lorenz ridge λ
    #[arg(long, default_value_t = 1e-7)]
    lorenz_lambda: f64,
    /// Timing runs (each fit, and the Lorenz warm-ups + generation): times are their medians
    #[arg(long, default_value_t = 5)]
    repeats: usize,
}

/// Sizes of the two experiments (steps).
const NARMA_TRAIN: usize = 4_000;
const NARMA_TEST: usize = 1_000;
const LORENZ_DT: f64 = 0.02;
const LORENZ_TRAIN: usize = 5_000;
const LORENZ_WARMUP: usize = 200;
const LORENZ_HORIZON: usize = 500;
/// Lorenz coordinates are divided by this before entering the network.
const LORENZ_SCALE: f64 = 20.0;

fn uniform(s: f64) -> WeightDistribution {
    WeightDistribution::Uniform { low: -s, high: s }
}

fn narma_config(cli: &Cli) -> EsnConfig {
    EsnConfig {
        reservoir: ReservoirConfig {
            units: cli.units,
            inputs: 1,
            leak_rate: 1.0,
            spectral_radius: 0.9,
            density: 0.05,
            input_weights: uniform(0.5),
            bias: uniform(0.2),
            ..ReservoirConfig::paper()
        },
        washout: 100,
        ridge: Ridge {
            lambda: 1e-8,
            ..Ridge::default()
        },
        ..EsnConfig::default()
    }
}

fn lorenz_config(cli: &Cli) -> EsnConfig {
    EsnConfig {
        reservoir: ReservoirConfig {
            units: cli.units,
            inputs: 3,
            leak_rate: 1.0,
            spectral_radius: cli.lorenz_radius,
            density: 0.05,
            input_weights: uniform(cli.lorenz_input_scale),
            bias: uniform(0.2),
            ..ReservoirConfig::paper()
        },
        outputs: 3,
        washout: 100,
        ridge: Ridge {
            lambda: cli.lorenz_lambda,
            ..Ridge::default()
        },
        ..EsnConfig::default()
    }
}

fn lorenz_series(cli: &Cli) -> resq::Result<Vec<f64>> {
    let sampling = FlowSampling {
        dt: 0.01,
        subsample: 2,
        transient: 500,
    };
    let len = LORENZ_TRAIN + 1 + cli.starts * (LORENZ_WARMUP + LORENZ_HORIZON);
    let start = 1.0 + 0.01 * cli.seed as f64;
    let xyz = lorenz(
        &Lorenz {
            initial: [start, 1.0, 1.0],
            ..Lorenz::default()
        },
        &sampling,
        len,
    )?;
    Ok(xyz.iter().map(|v| v / LORENZ_SCALE).collect())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let cli = Cli::parse();
    std::fs::create_dir_all(&cli.out)?;

    // NARMA-10: u(t) → y(t+1), one step, open loop.
    let task = narma(
        10,
        NARMA_TRAIN + NARMA_TEST,
        &mut resq::seeded_rng(cli.seed),
    )
    .map_err(|e| match e {
        resq::Error::NotFinite { index, .. } => format!(
            "NARMA-10 diverges for the inputs of --seed {} (from step {index}): \
             about 1 seed in 40 does at this length; pick another",
            cli.seed
        )
        .into(),
        e => Box::<dyn std::error::Error>::from(e),
    })?;
    let mut esn = narma_config(&cli).build(&mut resq::seeded_rng(100 + cli.seed))?;
    let narma_train = Sequence::new(&task.inputs[..NARMA_TRAIN], &task.targets[..NARMA_TRAIN]);
    let narma_fit = timing::fit_seconds(&mut esn, narma_train, cli.repeats)?;
    let mut state = esn.warm_up(&task.inputs[..NARMA_TRAIN], None)?;
    let predicted = esn.predict(&mut state, &task.inputs[NARMA_TRAIN..])?;
    let narma_nrmse = nrmse(&predicted, &task.targets[NARMA_TRAIN..])?;
    println!(
        "NARMA-10: test NRMSE {narma_nrmse:.4} ({} units, fit {narma_fit:.3} s)",
        cli.units
    );
    plot::target_vs_predicted(
        &cli.out.join("narma10.svg"),
        &[(
            "NARMA-10, one-step prediction (first 200 test steps)",
            &task.targets[NARMA_TRAIN..NARMA_TRAIN + 200],
            &predicted[..200],
        )],
    )?;

    // Lorenz: s(t) → s(t+1) (3-D), then closed loop from several starts.
    let s = lorenz_series(&cli)?;
    let mut esn = lorenz_config(&cli).build(&mut resq::seeded_rng(200 + cli.seed))?;
    let lorenz_train = Sequence::new(&s[..3 * LORENZ_TRAIN], &s[3..3 * (LORENZ_TRAIN + 1)]);
    let lorenz_fit = timing::fit_seconds(&mut esn, lorenz_train, cli.repeats)?;
    let (runs, [warmup_seconds, generate_seconds]) = timing::repeated(cli.repeats, || {
        let (mut runs, mut warmup_seconds, mut generate_seconds) = (Vec::new(), 0.0, 0.0);
        for k in 0..cli.starts {
            let a = LORENZ_TRAIN + k * (LORENZ_WARMUP + LORENZ_HORIZON);
            let b = a + LORENZ_WARMUP;
            let t0 = Instant::now();
            let mut state = esn.warm_up(&s[3 * a..3 * b], Some(&s[3 * (a + 1)..3 * (b + 1)]))?;
            warmup_seconds += t0.elapsed().as_secs_f64();
            let t0 = Instant::now();
            let generated = esn.generate(&mut state, LORENZ_HORIZON)?;
            generate_seconds += t0.elapsed().as_secs_f64();
            let truth = s[3 * (b + 1)..3 * (b + 1 + LORENZ_HORIZON)].to_vec();
            runs.push((truth, generated));
        }
        Ok((runs, [warmup_seconds, generate_seconds]))
    })?;
    let valid_times = runs
        .iter()
        .map(|(truth, generated)| {
            let steps = valid_prediction_steps(generated, truth, 3, VALID_TIME_THRESHOLD)?;
            lyapunov_times(steps, LORENZ_DT, LORENZ_LYAPUNOV_EXPONENT)
        })
        .collect::<resq::Result<Vec<f64>>>()?;
    let first_run = runs.first();
    let mean = valid_times.iter().sum::<f64>() / valid_times.len() as f64;
    let std = (valid_times.iter().map(|v| (v - mean).powi(2)).sum::<f64>()
        / valid_times.len() as f64)
        .sqrt();
    let per_step = generate_seconds / (cli.starts * LORENZ_HORIZON).max(1) as f64;
    let warmup_per_step = warmup_seconds / (cli.starts * LORENZ_WARMUP).max(1) as f64;
    println!(
        "Lorenz: valid time {mean:.2} ± {std:.2} Lyapunov times over {} starts (fit {lorenz_fit:.3} s, {:.2} µs per generated step)",
        cli.starts,
        1e6 * per_step
    );
    if let Some((truth, generated)) = first_run {
        let x = |v: &[f64]| {
            v.iter()
                .step_by(3)
                .map(|c| c * LORENZ_SCALE)
                .collect::<Vec<f64>>()
        };
        let z = |v: &[f64]| {
            v.iter()
                .skip(2)
                .step_by(3)
                .map(|c| c * LORENZ_SCALE)
                .collect::<Vec<f64>>()
        };
        plot::target_vs_predicted(
            &cli.out.join("lorenz.svg"),
            &[
                (
                    "Lorenz x, closed loop (dt = 0.02)",
                    &x(truth),
                    &x(generated),
                ),
                ("Lorenz z, closed loop", &z(truth), &z(generated)),
            ],
        )?;
    }
    let summary = serde_json::json!({
        "units": cli.units,
        "seed": cli.seed,
        "timing_repeats": cli.repeats.max(1),
        "narma10": { "nrmse": narma_nrmse, "train_steps": NARMA_TRAIN, "test_steps": NARMA_TEST, "fit_seconds": narma_fit },
        "lorenz": {
            "valid_lyapunov_times": { "mean": mean, "std": std, "per_start": valid_times },
            "threshold": VALID_TIME_THRESHOLD, "dt": LORENZ_DT, "lyapunov_exponent": LORENZ_LYAPUNOV_EXPONENT,
            "train_steps": LORENZ_TRAIN, "fit_seconds": lorenz_fit, "generate_seconds_per_step": per_step,
            "warmup_seconds_per_step": warmup_per_step,
            "radius": cli.lorenz_radius, "input_scale": cli.lorenz_input_scale, "lambda": cli.lorenz_lambda,
        },
    });
    let path = cli.out.join("summary.json");
    std::fs::write(&path, serde_json::to_string_pretty(&summary)?)?;
    println!("wrote {}", path.display());
    if let Some(dir) = &cli.export {
        std::fs::create_dir_all(dir)?;
        let data = serde_json::json!({
            "narma10": { "inputs": task.inputs, "targets": task.targets, "train": NARMA_TRAIN },
            "lorenz": { "series": s, "train": LORENZ_TRAIN, "warmup": LORENZ_WARMUP, "horizon": LORENZ_HORIZON, "starts": cli.starts },
            "summary": summary,
        });
        std::fs::write(dir.join("forecast.json"), serde_json::to_string(&data)?)?;
        println!("exported {}", dir.join("forecast.json").display());
    }
    Ok(())
}
