//! STUB — the contract for issue 3. The readout helper replaces the bodies; the public
//! signatures below are relied on by `fitted_q` and the example and must stay.
#![allow(missing_docs, unused_variables, dead_code)]

use crate::Result;

#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Solver {
    Cholesky,
    PseudoInverse { rcond: f64 },
    CholeskyOrPseudoInverse { rcond: f64 },
}

#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Ridge {
    pub lambda: f64,
    pub fit_intercept: bool,
    pub solver: Solver,
}

impl Ridge {
    pub fn validate(&self) -> Result<()> {
        todo!()
    }
}

/// Sealed: f32 and f64 rows can be accumulated.
pub trait Element: Copy + Send + Sync + 'static + private::Sealed {
    fn to_f64(self) -> f64;
}
impl Element for f32 {
    fn to_f64(self) -> f64 {
        self as f64
    }
}
impl Element for f64 {
    fn to_f64(self) -> f64 {
        self
    }
}
mod private {
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for f64 {}
}

#[derive(Debug, Clone)]
pub struct NormalEquations {}

impl NormalEquations {
    pub fn new(n_features: usize, n_outputs: usize) -> Result<Self> {
        todo!()
    }
    pub fn n_features(&self) -> usize {
        todo!()
    }
    pub fn n_outputs(&self) -> usize {
        todo!()
    }
    pub fn samples(&self) -> usize {
        todo!()
    }
    pub fn add(&mut self, x: &[f64], y: &[f64]) -> Result<()> {
        todo!()
    }
    pub fn add_weighted(&mut self, x: &[f64], y: &[f64], weight: f64) -> Result<()> {
        todo!()
    }
    pub fn remove(&mut self, x: &[f64], y: &[f64]) -> Result<()> {
        todo!()
    }
    pub fn add_batch<T: Element>(&mut self, xs: &[T], ys: &[f64]) -> Result<()> {
        todo!()
    }
    pub fn remove_batch<T: Element>(&mut self, xs: &[T], ys: &[f64]) -> Result<()> {
        todo!()
    }
    pub fn merge(&mut self, other: &NormalEquations) -> Result<()> {
        todo!()
    }
    pub fn clear(&mut self) {
        todo!()
    }
    pub fn solve(&self, ridge: &Ridge) -> Result<Readout> {
        todo!()
    }
}

#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Readout {}

impl Readout {
    pub fn new(weights: Vec<f64>, intercept: Vec<f64>) -> Result<Self> {
        todo!()
    }
    pub fn zeros(n_features: usize, n_outputs: usize) -> Self {
        todo!()
    }
    pub fn n_features(&self) -> usize {
        todo!()
    }
    pub fn n_outputs(&self) -> usize {
        todo!()
    }
    pub fn weights(&self) -> &[f64] {
        todo!()
    }
    pub fn intercept(&self) -> &[f64] {
        todo!()
    }
    pub fn predict(&self, x: &[f64]) -> Result<Vec<f64>> {
        todo!()
    }
    pub fn predict_into(&self, x: &[f64], out: &mut [f64]) -> Result<()> {
        todo!()
    }
    pub fn predict_scalar(&self, x: &[f64]) -> Result<f64> {
        todo!()
    }
    pub fn predict_batch(&self, xs: &[f64]) -> Result<Vec<f64>> {
        todo!()
    }
    pub fn score(&self, output: usize, x: &[f64]) -> f64 {
        todo!()
    }
}
