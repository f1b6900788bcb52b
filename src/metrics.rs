//! STUB — metrics (issue 3).
#![allow(missing_docs, unused_variables)]
use crate::Result;
pub fn mse(predictions: &[f64], targets: &[f64]) -> Result<f64> {
    todo!()
}
pub fn nrmse(predictions: &[f64], targets: &[f64]) -> Result<f64> {
    todo!()
}
pub fn r2(predictions: &[f64], targets: &[f64]) -> Result<f64> {
    todo!()
}
