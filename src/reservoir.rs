//! STUB — the contract for issue 2. The reservoir helper replaces the bodies; the public
//! signatures below are relied on by `fitted_q` and the example and must stay.
#![allow(missing_docs, unused_variables, dead_code)]

use crate::Result;
use crate::init::WeightDistribution;
use rand::Rng;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Activation {
    #[default]
    Tanh,
    TanhExact,
    Identity,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum WeightStorage {
    #[default]
    Auto,
    Sparse,
    Dense,
}

#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ReservoirConfig {
    pub units: usize,
    pub inputs: usize,
    pub leak_rate: f64,
    pub spectral_radius: f64,
    pub density: f64,
    pub weights: WeightDistribution,
    pub input_weights: WeightDistribution,
    pub input_density: f64,
    pub bias: WeightDistribution,
    pub activation: Activation,
    pub storage: WeightStorage,
}

impl Default for ReservoirConfig {
    fn default() -> Self {
        Self::paper()
    }
}

impl ReservoirConfig {
    pub fn paper() -> Self {
        todo!()
    }
    pub fn validate(&self) -> Result<()> {
        todo!()
    }
    pub fn build<R: Rng + ?Sized>(&self, rng: &mut R) -> Result<Reservoir> {
        todo!()
    }
}

#[derive(Debug, Clone)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Reservoir {}

impl Reservoir {
    pub fn config(&self) -> &ReservoirConfig {
        todo!()
    }
    pub fn units(&self) -> usize {
        todo!()
    }
    pub fn inputs(&self) -> usize {
        todo!()
    }
    pub fn spectral_radius(&self) -> f64 {
        todo!()
    }
    pub fn effective_spectral_radius(&self) -> f64 {
        todo!()
    }
    pub fn zero_state(&self) -> State {
        State::zeros(self.units())
    }
    pub fn step(&self, state: &mut State, input: &[f64]) -> Result<()> {
        todo!()
    }
    pub fn step_unchecked(&self, state: &mut State, input: &[f64]) {
        todo!()
    }
    pub fn run(&self, inputs: &[f64]) -> Result<Vec<f64>> {
        todo!()
    }
    pub fn candidates(
        &self,
        state: &State,
        base_input: &[f64],
        varied: &[usize],
        alternatives: &[f64],
        out: &mut Candidates,
    ) -> Result<()> {
        todo!()
    }
    pub fn candidates_unchecked(
        &self,
        state: &State,
        base_input: &[f64],
        varied: &[usize],
        alternatives: &[f64],
        out: &mut Candidates,
    ) {
        todo!()
    }
    pub fn weights_dense(&self) -> Vec<f64> {
        todo!()
    }
    pub fn input_weights(&self) -> &[f64] {
        todo!()
    }
    pub fn bias(&self) -> &[f64] {
        todo!()
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct State {
    x: Vec<f64>,
}

impl State {
    pub fn zeros(units: usize) -> Self {
        State {
            x: vec![0.0; units],
        }
    }
    pub fn as_slice(&self) -> &[f64] {
        &self.x
    }
    pub fn as_mut_slice(&mut self) -> &mut [f64] {
        &mut self.x
    }
    pub fn len(&self) -> usize {
        self.x.len()
    }
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
    pub fn reset(&mut self) {
        self.x.fill(0.0)
    }
}

#[derive(Debug, Clone, Default)]
pub struct Candidates {
    states: Vec<f64>,
    units: usize,
}

impl Candidates {
    pub fn new() -> Self {
        Self::default()
    }
    pub fn len(&self) -> usize {
        todo!()
    }
    pub fn is_empty(&self) -> bool {
        todo!()
    }
    pub fn state(&self, i: usize) -> &[f64] {
        todo!()
    }
    pub fn commit(&self, i: usize, state: &mut State) {
        todo!()
    }
}
