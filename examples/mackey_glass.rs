//! Mackey–Glass (τ = 17) free-running forecast with a 400-unit echo state network,
//! scored by NRMSE84 as in Jaeger (GMD Report 148, 2001, §6.4).
//!
//! For each seed (a new reservoir and a new series): train a one-step forecaster
//! (u(t) = s(t) − shift, y(t) = s(t+1) − shift) on `--train` steps, then from each of
//! `--starts` test points warm up on the preceding `--warmup` true values and run closed
//! loop for 84 steps; NRMSE84 is the RMSE of the 84th value over the starts divided by
//! the series' standard deviation. Reports mean ± std over seeds, the fit time and the
//! times per warm-up and per generated step (each the median of `--repeats` runs, which
//! must give the same values, then the mean over seeds), into `--out DIR/summary.json` with a plot
//! (`DIR/mackey_glass.svg`, target vs generated). `--export DIR` also writes the data
//! and the hyperparameters for `scripts/reservoirpy_compare.py`.
//!
//! The defaults (no feedback, no noise; input shift 0.9, α = 0.5, ρ = 1, λ = 1e-10) reach
//! NRMSE84 ≈ 3e-4; `--noise 1e-7` (Jaeger's state noise) brings it to ≈ 2.8e-4.
//!
//! ```text
//! cargo run --release --example mackey_glass -- --seeds 5 --starts 20
//! ```

#[path = "support/plot.rs"]
mod plot;
#[path = "support/timing.rs"]
mod timing;

use std::path::PathBuf;
use std::time::Instant;

use clap::Parser;
use resq::datasets::{MackeyGlass, mackey_glass};
use resq::metrics::{Normalization, nrmse_at_horizon};
use resq::{EsnConfig, ReservoirConfig, Ridge, Sequence, WeightDistribution};

#[derive(Parser, Debug)]
struct Cli {
    /// Directory of summary.json and the plot
    #[arg(long, default_value = "target/mackey_glass")]
    out: PathBuf,
    /// Also export the series and hyperparameters (JSON) for the ReservoirPy comparison
    #[arg(long)]
    export: Option<PathBuf>,
    /// Seeds (reservoir and series)
    #[arg(long, default_value_t = 5)]
    seeds: u64,
    /// First seed: seeds run from here (the defaults were tuned on seeds 0–4; a later
    /// range is a held-out check)
    #[arg(long, default_value_t = 0)]
    first_seed: u64,
    /// Test starts per seed
    #[arg(long, default_value_t = 20)]
    starts: usize,
    /// Reservoir units
    #[arg(long, default_value_t = 400)]
    units: usize,
    /// Training steps (including the washout)
    #[arg(long, default_value_t = 3000)]
    train: usize,
    /// Washout steps
    #[arg(long, default_value_t = 100)]
    washout: usize,
    /// True values fed before each free run
    #[arg(long, default_value_t = 1000)]
    warmup: usize,
    /// Free-run horizon
    #[arg(long, default_value_t = 84)]
    horizon: usize,
    /// Spectral radius of W
    #[arg(long, default_value_t = 1.0)]
    spectral_radius: f64,
    /// Leak rate α
    #[arg(long, default_value_t = 0.5)]
    leak_rate: f64,
    /// Density of W
    #[arg(long, default_value_t = 0.05)]
    density: f64,
    /// W_in entries uniform in ±input_scale
    #[arg(long, default_value_t = 1.0)]
    input_scale: f64,
    /// Bias entries uniform in ±bias_scale
    #[arg(long, default_value_t = 0.2)]
    bias_scale: f64,
    /// Subtracted from the series before it enters the network
    #[arg(long, default_value_t = 0.9)]
    shift: f64,
    /// Ridge λ
    #[arg(long, default_value_t = 1e-10)]
    lambda: f64,
    /// Training state noise amplitude
    #[arg(long, default_value_t = 0.0)]
    noise: f64,
    /// Output feedback scaling (absent: no feedback)
    #[arg(long)]
    feedback: Option<f64>,
    /// Timing runs per seed (fit, and warm-ups + generation): times are their medians
    #[arg(long, default_value_t = 5)]
    repeats: usize,
}

/// NRMSE84 and timings (medians of `--repeats` runs) of one seed.
struct SeedResult {
    nrmse: f64,
    fit_seconds: f64,
    warmup_seconds_per_step: f64,
    generate_seconds_per_step: f64,
    /// Which solver the readout fit ended up using.
    solver: String,
    plot: Option<(Vec<f64>, Vec<f64>)>,
}

fn config(cli: &Cli) -> EsnConfig {
    let uniform = |s: f64| WeightDistribution::Uniform { low: -s, high: s };
    EsnConfig {
        reservoir: ReservoirConfig {
            units: cli.units,
            inputs: 1,
            leak_rate: cli.leak_rate,
            spectral_radius: cli.spectral_radius,
            density: cli.density,
            input_weights: uniform(cli.input_scale),
            bias: uniform(cli.bias_scale),
            ..ReservoirConfig::paper()
        },
        washout: cli.washout,
        ridge: Ridge {
            lambda: cli.lambda,
            ..Ridge::default()
        },
        feedback_scaling: cli.feedback,
        state_noise: cli.noise,
        ..EsnConfig::default()
    }
}

/// The series of `seed`, long enough for training, the test starts and their horizons.
fn series(cli: &Cli, seed: u64) -> resq::Result<Vec<f64>> {
    let len = cli.train + 1 + cli.starts * (cli.warmup + cli.horizon);
    let params = MackeyGlass {
        transient: 1000,
        ..MackeyGlass::default()
    };
    mackey_glass(&params, len, &mut resq::seeded_rng(1000 + seed))
}

fn run_seed(cli: &Cli, seed: u64) -> Result<SeedResult, Box<dyn std::error::Error>> {
    let s = series(cli, seed)?;
    let shifted: Vec<f64> = s.iter().map(|v| v - cli.shift).collect();
    let mut esn = config(cli).build(&mut resq::seeded_rng(seed))?;
    let train = Sequence::new(&shifted[..cli.train], &shifted[1..=cli.train]);
    let fit_seconds = timing::fit_seconds(&mut esn, train, cli.repeats)?;
    let solver = format!("{:?}", esn.readout().diagnostics().solver_used);
    let ((predicted, actual), [warmup_seconds, generate_seconds]) =
        timing::repeated(cli.repeats, || {
            let (mut predicted, mut actual) = (Vec::new(), Vec::new());
            let (mut warmup_seconds, mut generate_seconds) = (0.0, 0.0);
            for k in 0..cli.starts {
                // Warm up on s(a..b), teacher s(a+1..=b); generated values are s(b+1), ….
                let a = cli.train + 1 + k * (cli.warmup + cli.horizon) - 1;
                let b = a + cli.warmup;
                let t0 = Instant::now();
                let mut state = esn.warm_up(&shifted[a..b], Some(&shifted[a + 1..=b]))?;
                warmup_seconds += t0.elapsed().as_secs_f64();
                let t0 = Instant::now();
                let generated = esn.generate(&mut state, cli.horizon)?;
                generate_seconds += t0.elapsed().as_secs_f64();
                predicted.extend(generated);
                actual.extend_from_slice(&shifted[b + 1..=b + cli.horizon]);
            }
            Ok(((predicted, actual), [warmup_seconds, generate_seconds]))
        })?;
    let plot = (cli.starts > 0).then(|| {
        (
            actual[..cli.horizon].to_vec(),
            predicted[..cli.horizon].to_vec(),
        )
    });
    let sigma = Normalization::Std.scale(&s)?;
    let nrmse = nrmse_at_horizon(&predicted, &actual, cli.horizon, cli.horizon, sigma)?;
    Ok(SeedResult {
        nrmse,
        fit_seconds,
        warmup_seconds_per_step: warmup_seconds / (cli.starts * cli.warmup).max(1) as f64,
        generate_seconds_per_step: generate_seconds / (cli.starts * cli.horizon).max(1) as f64,
        solver,
        plot,
    })
}

fn mean_std(values: &[f64]) -> (f64, f64) {
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / values.len() as f64;
    (mean, var.sqrt())
}

/// The seeds run: `--seeds` of them from `--first-seed`.
fn seed_range(cli: &Cli) -> std::ops::Range<u64> {
    cli.first_seed..cli.first_seed.saturating_add(cli.seeds)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let cli = Cli::parse();
    let mut results = Vec::new();
    for seed in seed_range(&cli) {
        let r = run_seed(&cli, seed)?;
        println!(
            "seed {seed}: NRMSE{} = {:.3e}, fit {:.3} s ({}), {:.2} µs per generated step",
            cli.horizon,
            r.nrmse,
            r.fit_seconds,
            r.solver,
            1e6 * r.generate_seconds_per_step
        );
        results.push(r);
    }
    let nrmse: Vec<f64> = results.iter().map(|r| r.nrmse).collect();
    let (mean, std) = mean_std(&nrmse);
    let mean_of =
        |f: fn(&SeedResult) -> f64| mean_std(&results.iter().map(f).collect::<Vec<_>>()).0;
    let fit = mean_of(|r| r.fit_seconds);
    let per_step = mean_of(|r| r.generate_seconds_per_step);
    let warmup_per_step = mean_of(|r| r.warmup_seconds_per_step);
    println!(
        "NRMSE{} over {} seeds × {} starts: {mean:.3e} ± {std:.1e} (Jaeger 2001: 2.8e-4)",
        cli.horizon, cli.seeds, cli.starts
    );
    std::fs::create_dir_all(&cli.out)?;
    let summary = serde_json::json!({
        "nrmse84": { "mean": mean, "std": std, "per_seed": nrmse },
        "horizon": cli.horizon,
        "units": cli.units,
        "train_steps": cli.train,
        "seeds": cli.seeds,
        "first_seed": cli.first_seed,
        "starts": cli.starts,
        "fit_seconds": fit,
        "solver_used": results.iter().map(|r| r.solver.clone()).collect::<Vec<_>>(),
        "generate_seconds_per_step": per_step,
        "warmup_seconds_per_step": warmup_per_step,
        "timing_repeats": cli.repeats.max(1),
        "hyperparameters": {
            "spectral_radius": cli.spectral_radius, "leak_rate": cli.leak_rate, "density": cli.density,
            "input_scale": cli.input_scale, "bias_scale": cli.bias_scale, "shift": cli.shift,
            "lambda": cli.lambda, "noise": cli.noise, "feedback": cli.feedback,
            "washout": cli.washout, "warmup": cli.warmup,
        },
    });
    let path = cli.out.join("summary.json");
    std::fs::write(&path, serde_json::to_string_pretty(&summary)?)?;
    if let Some((truth, generated)) = results.first().and_then(|r| r.plot.as_ref()) {
        let title = format!(
            "Mackey–Glass, seed {}, first test start: {} free-running steps",
            cli.first_seed, cli.horizon
        );
        plot::target_vs_predicted(
            &cli.out.join("mackey_glass.svg"),
            &[(&title, truth, generated)],
        )?;
    }
    println!("wrote {}", path.display());
    if let Some(dir) = &cli.export {
        export(&cli, dir, &summary)?;
    }
    Ok(())
}

/// Writes every seed's series and the experiment's settings for the ReservoirPy script.
fn export(
    cli: &Cli,
    dir: &std::path::Path,
    summary: &serde_json::Value,
) -> Result<(), Box<dyn std::error::Error>> {
    std::fs::create_dir_all(dir)?;
    let data = serde_json::json!({
        "series": seed_range(cli).map(|seed| series(cli, seed)).collect::<resq::Result<Vec<_>>>()?,
        "summary": summary,
    });
    std::fs::write(dir.join("mackey_glass.json"), serde_json::to_string(&data)?)?;
    println!("exported {}", dir.join("mackey_glass.json").display());
    Ok(())
}
