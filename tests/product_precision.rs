//! The f64 product option: states against an independent dense f64 reference, and the
//! default f32 product's distance from it.

use resq::reservoir::ProductPrecision;
use resq::{Activation, ReservoirConfig, WeightDistribution, WeightStorage, seeded_rng};

/// Eq. (5) from the public weights, dense, in f64 with `f64::tanh`.
fn reference_states(r: &resq::Reservoir, inputs: &[f64]) -> Vec<f64> {
    let (n, m) = (r.units(), r.inputs());
    let (w, w_in, b) = (r.weights_dense().unwrap(), r.input_weights(), r.bias());
    let alpha = r.config().leak_rate;
    let mut x = vec![0.0; n];
    let mut states = Vec::new();
    for u in inputs.chunks_exact(m) {
        let next: Vec<f64> = (0..n)
            .map(|i| {
                let recurrent: f64 = (0..n).map(|j| w[i * n + j] * x[j]).sum();
                let driven: f64 = (0..m).map(|k| w_in[i * m + k] * u[k]).sum();
                (1.0 - alpha) * x[i] + alpha * (recurrent + driven + b[i]).tanh()
            })
            .collect();
        x = next;
        states.extend_from_slice(&x);
    }
    states
}

fn max_difference(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn the_f64_product_follows_the_f64_reference_on_every_layout() {
    let inputs: Vec<f64> = (0..3 * 200)
        .map(|t| ((t * 37) % 19) as f64 / 9.0 - 1.0)
        .collect();
    let general = WeightDistribution::Uniform {
        low: -1.0,
        high: 1.0,
    };
    for (weights, storage) in [
        (WeightDistribution::paper_recurrent(), WeightStorage::Auto),
        (general.clone(), WeightStorage::Sparse),
        (general, WeightStorage::Dense),
    ] {
        let config = |precision| ReservoirConfig {
            units: 120,
            inputs: 3,
            leak_rate: 0.3,
            weights: weights.clone(),
            storage,
            activation: Activation::TanhExact,
            precision,
            ..ReservoirConfig::paper()
        };
        let f64_product = config(ProductPrecision::F64)
            .build(&mut seeded_rng(4))
            .unwrap();
        let f32_product = config(ProductPrecision::F32)
            .build(&mut seeded_rng(4))
            .unwrap();
        assert_eq!(
            f64_product.weights_dense().unwrap(),
            f32_product.weights_dense().unwrap()
        );
        let reference = reference_states(&f64_product, &inputs);
        let with_f64 = max_difference(&f64_product.run(&inputs).unwrap(), &reference);
        let with_f32 = max_difference(&f32_product.run(&inputs).unwrap(), &reference);
        // f64 sums in another order than the reference: rounding only (3e-16 measured).
        // The f32 product's single-precision rounding shows (5e-8 measured), so the
        // option is not a no-op.
        assert!(
            with_f64 < 1e-14,
            "{storage:?}: f64 product off by {with_f64:e}"
        );
        assert!(
            with_f32 > 1e-9 && with_f32 < 1e-6,
            "{storage:?}: f32 off by {with_f32:e}"
        );
    }
}

#[cfg(feature = "serde")]
#[test]
fn configs_saved_without_the_precision_load_with_the_f32_product() {
    let mut json = serde_json::to_value(ReservoirConfig::paper()).unwrap();
    assert_eq!(json["precision"], "F32");
    json.as_object_mut().unwrap().remove("precision");
    let loaded: ReservoirConfig = serde_json::from_value(json).unwrap();
    assert_eq!(loaded, ReservoirConfig::paper());
    let f64_config = ReservoirConfig {
        precision: ProductPrecision::F64,
        ..ReservoirConfig::paper()
    };
    let text = serde_json::to_string(&f64_config).unwrap();
    assert_eq!(
        serde_json::from_str::<ReservoirConfig>(&text).unwrap(),
        f64_config
    );
}
