//! Why resq sums its Gram matrix in f64: the Mackey–Glass forecaster of the
//! `mackey_glass` example (400 units, 3 000 training steps, λ = 10⁻¹⁰ there) refitted
//! from the same harvested features `z = [x; u; 1]` with three Gram matrices `Σ z zᵀ`:
//!
//! * **f64**: the features and the sums in f64 (what `Esn::fit` computes, here summed
//!   row by row);
//! * **f32 features**: the features rounded to f32 (their products are exact), summed in
//!   f64: f32 storage, the same arithmetic;
//! * **f32 sums**: the rounded features multiplied and summed in f32 in blocks of 128
//!   rows (as an f32 Gram product would), the blocks added in f64: half the arithmetic's
//!   width.
//!
//! `Zᵀy` comes from the same (rounded or not) features, summed in f64. Each system is
//! solved by Cholesky (faer) with λ on the weights, not the intercept, and scored by
//! NRMSE84 over 20 closed-loop starts, mean over 5 seeds, with a closed loop written
//! out here; the `Esn::fit` column is resq's own fit scored by `Esn::warm_up` and
//! `Esn::generate`. At λ = 10⁻¹⁰ the system is so ill-conditioned that the order of the
//! sums alone moves NRMSE84 by a few per cent (f64 against `Esn::fit`). A system that
//! is not positive definite is reported as such, and so is a free run that diverges
//! (NRMSE84 above 1, worse than predicting the mean, or not finite).
//!
//! ```text
//! cargo run --release --example gram_precision            # λ = 1e-10, 1e-8, 1e-7, 1e-6
//! cargo run --release --example gram_precision -- --lambda 1e-9 --lambda 1e-5
//! ```

use clap::Parser;
use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use resq::datasets::{MackeyGlass, mackey_glass};
use resq::metrics::{Normalization, nrmse_at_horizon};
use resq::{EsnConfig, ReservoirConfig, Ridge, Sequence, WeightDistribution};

#[derive(Parser, Debug)]
struct Cli {
    /// Ridge λ (repeat the flag for several)
    #[arg(long, default_values_t = [1e-10, 1e-8, 1e-7, 1e-6])]
    lambda: Vec<f64>,
    /// Seeds (reservoir and series)
    #[arg(long, default_value_t = 5)]
    seeds: u64,
}

const UNITS: usize = 400;
const TRAIN: usize = 3_000;
const WASHOUT: usize = 100;
const WARMUP: usize = 1_000;
const HORIZON: usize = 84;
const STARTS: usize = 20;
const SHIFT: f64 = 0.9;
/// Rows per f32 block of the "f32 sums" variant.
const BLOCK: usize = 128;

fn config(lambda: f64) -> EsnConfig {
    EsnConfig {
        reservoir: ReservoirConfig {
            units: UNITS,
            inputs: 1,
            leak_rate: 0.5,
            spectral_radius: 1.0,
            density: 0.05,
            input_weights: WeightDistribution::Uniform {
                low: -1.0,
                high: 1.0,
            },
            bias: WeightDistribution::Uniform {
                low: -0.2,
                high: 0.2,
            },
            ..ReservoirConfig::paper()
        },
        washout: WASHOUT,
        ridge: Ridge {
            lambda,
            ..Ridge::default()
        },
        ..EsnConfig::default()
    }
}

/// Lower triangle (row-major, full storage) of `Σ_t z_t z_tᵀ`, summed in f64.
fn gram_f64(rows: &[f64], f: usize) -> Vec<f64> {
    let mut g = vec![0.0; f * f];
    for z in rows.chunks_exact(f) {
        for i in 0..f {
            for j in 0..=i {
                g[i * f + j] += z[i] * z[j];
            }
        }
    }
    g
}

/// As [`gram_f64`], each block of [`BLOCK`] rows summed in f32, the blocks in f64.
fn gram_f32_sums(rows: &[f32], f: usize) -> Vec<f64> {
    let mut g = vec![0.0; f * f];
    let mut block = vec![0.0f32; f * f];
    for rows in rows.chunks(BLOCK * f) {
        block.fill(0.0);
        for z in rows.chunks_exact(f) {
            for i in 0..f {
                for j in 0..=i {
                    block[i * f + j] = z[i].mul_add(z[j], block[i * f + j]);
                }
            }
        }
        for (g, b) in g.iter_mut().zip(&block) {
            *g += f64::from(*b);
        }
    }
    g
}

/// Weights and intercept `[w; b]` of the ridge system (λ on all but the last feature,
/// the constant), or `None` if Cholesky finds it not positive definite.
fn solve(gram: &[f64], rhs: &[f64], f: usize, lambda: f64) -> Option<Vec<f64>> {
    let a = Mat::<f64>::from_fn(f, f, |i, j| {
        let (i, j) = (i.max(j), i.min(j));
        gram[i * f + j] + if i == j && i + 1 < f { lambda } else { 0.0 }
    });
    let b = Mat::<f64>::from_fn(f, 1, |i, _| rhs[i]);
    let w = a.llt(Side::Lower).ok()?.solve(&b);
    Some((0..f).map(|i| w[(i, 0)]).collect())
}

/// NRMSE84 of each variant for one seed: `Esn::fit` (resq's own closed loop), then f64,
/// f32 features, f32 sums (`None`: not positive definite).
fn seed_scores(seed: u64, lambda: f64) -> resq::Result<[Option<f64>; 4]> {
    let len = TRAIN + 1 + STARTS * (WARMUP + HORIZON);
    let params = MackeyGlass {
        transient: 1000,
        ..MackeyGlass::default()
    };
    let raw = mackey_glass(&params, len, &mut resq::seeded_rng(1000 + seed))?;
    let s: Vec<f64> = raw.iter().map(|v| v - SHIFT).collect();
    let mut esn = config(lambda).build(&mut resq::seeded_rng(seed))?;
    esn.fit(&[Sequence::new(&s[..TRAIN], &s[1..=TRAIN])])?;
    let reservoir = esn.reservoir();

    // Features z(t) = [x(t); u(t); 1] after the washout, targets s(t+1).
    let f = UNITS + 2;
    let (mut rows, mut targets) = (Vec::new(), Vec::new());
    let mut x = reservoir.zero_state();
    for t in 0..TRAIN {
        reservoir.step_unchecked(&mut x, &s[t..=t]);
        if t >= WASHOUT {
            rows.extend_from_slice(x.as_slice());
            rows.extend([s[t], 1.0]);
            targets.push(s[t + 1]);
        }
    }
    let rows32: Vec<f32> = rows.iter().map(|&v| v as f32).collect();
    let widened: Vec<f64> = rows32.iter().map(|&v| f64::from(v)).collect();

    let sigma = Normalization::Std.scale(&raw)?;
    let nrmse84 = |predicted: &[f64], actual: &[f64]| -> resq::Result<f64> {
        if predicted.iter().any(|v| !v.is_finite()) {
            return Ok(f64::INFINITY);
        }
        nrmse_at_horizon(predicted, actual, HORIZON, HORIZON, sigma)
    };
    let windows = (0..STARTS).map(|k| TRAIN + k * (WARMUP + HORIZON) + WARMUP);
    let actual: Vec<f64> = windows
        .clone()
        .flat_map(|b| s[b + 1..=b + HORIZON].iter().copied())
        .collect();
    // The reference: resq's own warm-up and closed loop.
    let mut predicted = Vec::new();
    for b in windows.clone() {
        let mut state = esn.warm_up(&s[b - WARMUP..b], Some(&s[b - WARMUP + 1..=b]))?;
        match esn.generate(&mut state, HORIZON) {
            Ok(generated) => predicted.extend(generated),
            Err(resq::Error::NotFinite { .. }) => predicted.push(f64::NAN),
            Err(e) => return Err(e),
        }
    }
    let reference = nrmse84(&predicted, &actual)?;
    // The same closed loop by hand for a solved `[w; b]`.
    let score = |w: &[f64]| -> resq::Result<f64> {
        let mut predicted = Vec::new();
        for b in windows.clone() {
            let mut x = reservoir.zero_state();
            for t in b - WARMUP..b {
                reservoir.step_unchecked(&mut x, &s[t..=t]);
            }
            let mut u = s[b];
            for _ in 0..HORIZON {
                reservoir.step_unchecked(&mut x, &[u]);
                let dot: f64 = x.as_slice().iter().zip(w).map(|(x, w)| x * w).sum();
                u = dot + w[UNITS] * u + w[UNITS + 1];
                predicted.push(u);
            }
        }
        nrmse84(&predicted, &actual)
    };
    // `Zᵀy` from the same features as the Gram matrix it is solved with.
    let rhs = |rows: &[f64]| -> Vec<f64> {
        let mut rhs = vec![0.0; f];
        for (z, y) in rows.chunks_exact(f).zip(&targets) {
            for (r, z) in rhs.iter_mut().zip(z) {
                *r += z * y;
            }
        }
        rhs
    };
    let variant = |gram: Vec<f64>, rhs: Vec<f64>| -> resq::Result<Option<f64>> {
        solve(&gram, &rhs, f, lambda).map(|w| score(&w)).transpose()
    };
    Ok([
        Some(reference),
        variant(gram_f64(&rows, f), rhs(&rows))?,
        variant(gram_f64(&widened, f), rhs(&widened))?,
        variant(gram_f32_sums(&rows32, f), rhs(&widened))?,
    ])
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let cli = Cli::parse();
    println!("| λ | Esn::fit | f64 | f32 features | f32 sums |");
    println!("|---|---|---|---|---|");
    for &lambda in &cli.lambda {
        let mut per_seed = Vec::new();
        for seed in 0..cli.seeds {
            per_seed.push(seed_scores(seed, lambda)?);
        }
        let cells: Vec<String> = (0..4)
            .map(|v| {
                let scores: Vec<Option<f64>> = per_seed.iter().map(|s| s[v]).collect();
                let singular = scores.iter().filter(|s| s.is_none()).count();
                let (diverged, good): (Vec<f64>, Vec<f64>) = scores
                    .into_iter()
                    .flatten()
                    .partition(|s| s.is_nan() || *s > 1.0);
                let mut cell = Vec::new();
                if !good.is_empty() {
                    let mean = good.iter().sum::<f64>() / good.len() as f64;
                    cell.push(if good.len() as u64 == cli.seeds {
                        format!("{mean:.3e}")
                    } else {
                        format!("{mean:.3e} ({} of {})", good.len(), cli.seeds)
                    });
                }
                if !diverged.is_empty() {
                    cell.push(format!(
                        "free run diverges ({} of {})",
                        diverged.len(),
                        cli.seeds
                    ));
                }
                if singular > 0 {
                    cell.push(format!(
                        "not positive definite ({singular} of {})",
                        cli.seeds
                    ));
                }
                cell.join("; ")
            })
            .collect();
        println!("| {lambda:e} | {} |", cells.join(" | "));
    }
    Ok(())
}
