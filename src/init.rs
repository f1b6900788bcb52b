//! STUB — the contract for issue 2 (weight initializers).
#![allow(missing_docs)]

#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum WeightDistribution {
    Discrete {
        values: Vec<f64>,
        probabilities: Vec<f64>,
    },
    Uniform {
        low: f64,
        high: f64,
    },
    Normal {
        mean: f64,
        std_dev: f64,
    },
}
