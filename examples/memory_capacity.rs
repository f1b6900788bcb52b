//! Memory capacity of 100-unit reservoirs by topology: random sparse (tanh and linear),
//! orthogonal, simple cycle, cycle with jumps and delay line (each linear and tanh).
//!
//! ```text
//! cargo run --release --example memory_capacity -- --out target/memory_capacity/summary.json
//! ```
//!
//! Writes `summary.json` (`{"units": 100, "memory_capacity": {"random_tanh": …, …}}`;
//! the names without a suffix are the linear reservoirs, except `random_tanh`) and
//! `mc_k.svg` (MC_k against the delay k) next to it.

use std::error::Error;
use std::path::PathBuf;

use clap::Parser;
use plotters::prelude::*;
use resq::init::WeightDistribution;
use resq::memory_capacity::{MemoryCapacity, MemoryCapacityConfig, memory_capacity};
use resq::{Activation, ReservoirConfig, Topology};

#[derive(Parser)]
struct Args {
    /// Where to write summary.json (mc_k.svg goes to the same directory).
    #[arg(long, default_value = "target/memory_capacity/summary.json")]
    out: PathBuf,
    /// Reservoir units.
    #[arg(long, default_value_t = 100)]
    units: usize,
    /// Seed of the reservoirs (the input sequence has its own, fixed).
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// Spectral radius of the random and orthogonal W, and the weight of the rings and chain.
const RADIUS: f64 = 0.95;
/// Magnitude of every input weight: small enough that tanh reservoirs work near their
/// linear regime for inputs in [−1, 1] (at ±1 they saturate and MC falls below 10).
const INPUT_SCALE: f64 = 0.1;
/// The cycle-with-jumps' jump weight (with the ring at 0.95 it keeps ρ(W) below 1).
const JUMP_WEIGHT: f64 = 0.05;

fn topologies(units: usize) -> Vec<(&'static str, Topology)> {
    vec![
        ("random", Topology::RandomSparse),
        ("orthogonal", Topology::Orthogonal),
        ("simple_cycle", Topology::SimpleCycle { weight: RADIUS }),
        (
            "cycle_jumps",
            Topology::CycleWithJumps {
                cycle_weight: RADIUS,
                jump_weight: JUMP_WEIGHT,
                jump: (units / 10).max(2),
            },
        ),
        ("delay_line", Topology::DelayLine { weight: RADIUS }),
    ]
}

fn measure(
    units: usize,
    topology: Topology,
    activation: Activation,
    seed: u64,
) -> resq::Result<MemoryCapacity> {
    let reservoir = ReservoirConfig {
        units,
        inputs: 1,
        leak_rate: 1.0,
        spectral_radius: RADIUS,
        density: 0.1,
        weights: WeightDistribution::Normal {
            mean: 0.0,
            std_dev: 1.0,
        },
        // Input weights ±INPUT_SCALE with random signs, and no bias.
        input_weights: WeightDistribution::Discrete {
            values: vec![-INPUT_SCALE, INPUT_SCALE],
            probabilities: vec![0.5, 0.5],
        },
        bias: WeightDistribution::Normal {
            mean: 0.0,
            std_dev: 0.0,
        },
        activation,
        topology,
        ..ReservoirConfig::paper()
    }
    .build(&mut resq::seeded_rng(seed))?;
    println!("  ρ(W) = {:.4}", reservoir.spectral_radius());
    memory_capacity(&reservoir, &MemoryCapacityConfig::default())
}

fn main() -> Result<(), Box<dyn Error>> {
    let args = Args::parse();
    let dir = args
        .out
        .parent()
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("."));
    std::fs::create_dir_all(&dir)?;
    let mut results: Vec<(String, MemoryCapacity)> = Vec::new();
    for (name, topology) in topologies(args.units) {
        for (activation, suffix) in [(Activation::Identity, "linear"), (Activation::Tanh, "tanh")] {
            let started = std::time::Instant::now();
            let mc = measure(args.units, topology.clone(), activation, args.seed)?;
            let key = format!("{name}_{suffix}");
            println!(
                "{key:<20} MC = {:6.2}  ({:.2} s)",
                mc.total,
                started.elapsed().as_secs_f64()
            );
            results.push((key, mc));
        }
    }
    let mut capacity = serde_json::Map::new();
    for (key, mc) in &results {
        capacity.insert(key.clone(), mc.total.into());
        // The required names: linear unless the name says tanh.
        if let Some(plain) = key.strip_suffix("_linear")
            && plain != "random"
        {
            capacity.insert(plain.to_string(), mc.total.into());
        }
    }
    let summary = serde_json::json!({
        "units": args.units,
        "radius": RADIUS,
        "input_scale": INPUT_SCALE,
        "jump_weight": JUMP_WEIGHT,
        "estimator": serde_json::to_value(MemoryCapacityConfig::default())?,
        "memory_capacity": capacity,
        "mc_k": results.iter().map(|(k, mc)| (k.clone(), mc.per_delay.clone().into()))
            .collect::<serde_json::Map<String, serde_json::Value>>(),
    });
    std::fs::write(&args.out, serde_json::to_string_pretty(&summary)?)?;
    let svg = dir.join("mc_k.svg");
    plot(&svg, args.units, &results)?;
    println!("wrote {} and {}", args.out.display(), svg.display());
    Ok(())
}

fn plot(
    path: &std::path::Path,
    units: usize,
    results: &[(String, MemoryCapacity)],
) -> Result<(), Box<dyn Error>> {
    let root = SVGBackend::new(path, (1000, 520)).into_drawing_area();
    root.fill(&WHITE)?;
    let max_delay = results
        .iter()
        .map(|(_, mc)| mc.per_delay.len())
        .max()
        .unwrap_or(1);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("memory capacity MC_k by delay k, {units} units"),
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(1.0..max_delay as f64, 0.0..1.05)?;
    chart
        .configure_mesh()
        .x_desc("delay k")
        .y_desc("MC_k")
        .draw()?;
    for (i, (name, mc)) in results.iter().enumerate() {
        let colour = Palette99::pick(i);
        let style = if name.ends_with("tanh") {
            colour.stroke_width(1)
        } else {
            colour.stroke_width(2)
        };
        let label = format!("{name} ({:.1})", mc.total);
        chart
            .draw_series(LineSeries::new(
                mc.per_delay
                    .iter()
                    .enumerate()
                    .map(|(k, &m)| ((k + 1) as f64, m)),
                style,
            ))?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], style));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}
