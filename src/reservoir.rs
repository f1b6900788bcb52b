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
        ReservoirConfig {
            units: 400,
            inputs: 10,
            leak_rate: 0.1,
            spectral_radius: 0.9,
            density: 0.1,
            weights: WeightDistribution::Discrete {
                values: vec![-1.0, 1.0],
                probabilities: vec![0.5, 0.5],
            },
            input_weights: WeightDistribution::Discrete {
                values: vec![-0.14, 0.0, 0.14],
                probabilities: vec![0.25, 0.5, 0.25],
            },
            input_density: 1.0,
            bias: WeightDistribution::Normal {
                mean: 0.0,
                std_dev: 0.2,
            },
            activation: Activation::Tanh,
            storage: WeightStorage::Auto,
        }
    }
    pub fn validate(&self) -> Result<()> {
        Ok(())
    }
    pub fn build<R: Rng + ?Sized>(&self, rng: &mut R) -> Result<Reservoir> {
        use rand::RngExt;
        let n = self.units;
        let draw = |d: &WeightDistribution, rng: &mut R| -> f64 {
            match d {
                WeightDistribution::Discrete {
                    values,
                    probabilities,
                } => {
                    let u: f64 = rng.random();
                    let mut acc = 0.0;
                    for (v, p) in values.iter().zip(probabilities) {
                        acc += p;
                        if u < acc {
                            return *v;
                        }
                    }
                    *values.last().unwrap()
                }
                WeightDistribution::Uniform { low, high } => {
                    low + (high - low) * rng.random::<f64>()
                }
                WeightDistribution::Normal { mean, std_dev } => {
                    let n: f64 = rand_distr::Distribution::sample(&rand_distr::StandardNormal, rng);
                    mean + std_dev * n
                }
            }
        };
        let mut w = vec![0.0; n * n];
        for v in w.iter_mut() {
            if rng.random::<f64>() < self.density {
                *v = draw(&self.weights, rng);
            }
        }
        let mut w_in = vec![0.0; n * self.inputs];
        for v in w_in.iter_mut() {
            if rng.random::<f64>() < self.input_density {
                *v = draw(&self.input_weights, rng);
            }
        }
        let b: Vec<f64> = (0..n).map(|_| draw(&self.bias, rng)).collect();
        let m = faer::Mat::<f64>::from_fn(n, n, |i, j| w[i * n + j]);
        let rho0 = m
            .eigenvalues()
            .unwrap()
            .iter()
            .map(|z| z.norm())
            .fold(0.0, f64::max);
        let scale = if rho0 > 0.0 {
            self.spectral_radius / rho0
        } else {
            0.0
        };
        for v in w.iter_mut() {
            *v *= scale;
        }
        Ok(Reservoir {
            config: self.clone(),
            w,
            w_in,
            b,
            rho: rho0 * scale,
        })
    }
}

#[derive(Debug, Clone)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Reservoir {
    config: ReservoirConfig,
    w: Vec<f64>,
    w_in: Vec<f64>,
    b: Vec<f64>,
    rho: f64,
}

impl Reservoir {
    pub fn config(&self) -> &ReservoirConfig {
        &self.config
    }
    pub fn units(&self) -> usize {
        self.config.units
    }
    pub fn inputs(&self) -> usize {
        self.config.inputs
    }
    pub fn spectral_radius(&self) -> f64 {
        self.rho
    }
    pub fn effective_spectral_radius(&self) -> f64 {
        todo!()
    }
    fn pre(&self, x: &[f64], u: &[f64], out: &mut Vec<f64>) {
        let n = self.units();
        let k = self.inputs();
        out.clear();
        for i in 0..n {
            let mut s = self.b[i];
            for j in 0..n {
                s += self.w[i * n + j] * x[j];
            }
            for j in 0..k {
                s += self.w_in[i * k + j] * u[j];
            }
            out.push(s);
        }
    }
    pub fn zero_state(&self) -> State {
        State::zeros(self.units())
    }
    pub fn step(&self, state: &mut State, input: &[f64]) -> Result<()> {
        crate::error::check_len("input", self.inputs(), input.len())?;
        crate::error::check_finite("input", input)?;
        self.step_unchecked(state, input);
        Ok(())
    }
    pub fn step_unchecked(&self, state: &mut State, input: &[f64]) {
        let mut pre = Vec::new();
        self.pre(&state.x, input, &mut pre);
        let a = self.config.leak_rate;
        for (x, p) in state.x.iter_mut().zip(pre) {
            *x = (1.0 - a) * *x + a * p.tanh();
        }
    }
    pub fn run(&self, inputs: &[f64]) -> Result<Vec<f64>> {
        let mut s = self.zero_state();
        let mut out = Vec::new();
        for u in inputs.chunks(self.inputs()) {
            self.step(&mut s, u)?;
            out.extend_from_slice(s.as_slice());
        }
        Ok(out)
    }
    pub fn candidates(
        &self,
        state: &State,
        base_input: &[f64],
        varied: &[usize],
        alternatives: &[f64],
        out: &mut Candidates,
    ) -> Result<()> {
        crate::error::check_len("input", self.inputs(), base_input.len())?;
        crate::error::check_finite("input", base_input)?;
        self.candidates_unchecked(state, base_input, varied, alternatives, out);
        Ok(())
    }
    pub fn candidates_unchecked(
        &self,
        state: &State,
        base_input: &[f64],
        varied: &[usize],
        alternatives: &[f64],
        out: &mut Candidates,
    ) {
        let n = self.units();
        let k = self.inputs();
        let mut pre = Vec::new();
        self.pre(&state.x, base_input, &mut pre);
        let m = varied.len();
        let count = alternatives.len() / m;
        out.units = n;
        out.states.clear();
        let a = self.config.leak_rate;
        for c in 0..count {
            for i in 0..n {
                let mut p = pre[i];
                for (jj, &j) in varied.iter().enumerate() {
                    p += self.w_in[i * k + j] * (alternatives[c * m + jj] - base_input[j]);
                }
                out.states.push((1.0 - a) * state.x[i] + a * p.tanh());
            }
        }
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
        self.states.len() / self.units.max(1)
    }
    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }
    pub fn state(&self, i: usize) -> &[f64] {
        &self.states[i * self.units..(i + 1) * self.units]
    }
    pub fn commit(&self, i: usize, state: &mut State) {
        state.x.copy_from_slice(self.state(i));
    }
}
