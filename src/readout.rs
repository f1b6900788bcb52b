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
        Ok(())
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
pub struct NormalEquations {
    nf: usize,
    no: usize,
    g: Vec<f64>,
    r: Vec<f64>,
    count: usize,
}

impl NormalEquations {
    pub fn new(n_features: usize, n_outputs: usize) -> Result<Self> {
        let m = n_features + 1;
        Ok(NormalEquations {
            nf: n_features,
            no: n_outputs,
            g: vec![0.0; m * m],
            r: vec![0.0; m * n_outputs],
            count: 0,
        })
    }
    pub fn n_features(&self) -> usize {
        self.nf
    }
    pub fn n_outputs(&self) -> usize {
        self.no
    }
    pub fn samples(&self) -> usize {
        self.count
    }
    fn upd(&mut self, x: &[f64], y: &[f64], s: f64) {
        let m = self.nf + 1;
        let xa: Vec<f64> = x.iter().copied().chain(std::iter::once(1.0)).collect();
        for i in 0..m {
            for j in 0..m {
                self.g[i * m + j] += s * xa[i] * xa[j];
            }
            for o in 0..self.no {
                self.r[i * self.no + o] += s * xa[i] * y[o];
            }
        }
    }
    pub fn add(&mut self, x: &[f64], y: &[f64]) -> Result<()> {
        self.upd(x, y, 1.0);
        self.count += 1;
        Ok(())
    }
    pub fn add_weighted(&mut self, x: &[f64], y: &[f64], weight: f64) -> Result<()> {
        self.upd(x, y, weight);
        self.count += 1;
        Ok(())
    }
    pub fn remove(&mut self, x: &[f64], y: &[f64]) -> Result<()> {
        self.upd(x, y, -1.0);
        self.count -= 1;
        Ok(())
    }
    pub fn add_batch<T: Element>(&mut self, xs: &[T], ys: &[f64]) -> Result<()> {
        for (x, y) in xs.chunks(self.nf).zip(ys.chunks(self.no)) {
            let x: Vec<f64> = x.iter().map(|v| v.to_f64()).collect();
            self.add(&x, y)?;
        }
        Ok(())
    }
    pub fn remove_batch<T: Element>(&mut self, xs: &[T], ys: &[f64]) -> Result<()> {
        for (x, y) in xs.chunks(self.nf).zip(ys.chunks(self.no)) {
            let x: Vec<f64> = x.iter().map(|v| v.to_f64()).collect();
            self.remove(&x, y)?;
        }
        Ok(())
    }
    pub fn merge(&mut self, other: &NormalEquations) -> Result<()> {
        todo!()
    }
    pub fn clear(&mut self) {
        self.g.fill(0.0);
        self.r.fill(0.0);
        self.count = 0;
    }
    pub fn solve(&self, ridge: &Ridge) -> Result<Readout> {
        let m = self.nf + 1;
        let a = faer::Mat::<f64>::from_fn(m, m, |i, j| {
            self.g[i * m + j]
                + if i == j && i < self.nf {
                    ridge.lambda
                } else {
                    0.0
                }
        });
        let b = faer::Mat::<f64>::from_fn(m, self.no, |i, o| self.r[i * self.no + o]);
        use faer::linalg::solvers::Solve;
        let sol = match a.llt(faer::Side::Lower) {
            Ok(llt) => llt.solve(&b),
            Err(_) => {
                let e = a.self_adjoint_eigen(faer::Side::Lower).unwrap();
                e.pseudoinverse() * &b
            }
        };
        let mut w = vec![0.0; self.no * self.nf];
        let mut c = vec![0.0; self.no];
        for o in 0..self.no {
            for i in 0..self.nf {
                w[o * self.nf + i] = sol[(i, o)];
            }
            c[o] = sol[(self.nf, o)];
        }
        Ok(Readout {
            nf: self.nf,
            no: self.no,
            w,
            c,
        })
    }
}

#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Readout {
    nf: usize,
    no: usize,
    w: Vec<f64>,
    c: Vec<f64>,
}

impl Readout {
    pub fn new(weights: Vec<f64>, intercept: Vec<f64>) -> Result<Self> {
        let no = intercept.len();
        Ok(Readout {
            nf: weights.len() / no,
            no,
            w: weights,
            c: intercept,
        })
    }
    pub fn zeros(n_features: usize, n_outputs: usize) -> Self {
        Readout {
            nf: n_features,
            no: n_outputs,
            w: vec![0.0; n_features * n_outputs],
            c: vec![0.0; n_outputs],
        }
    }
    pub fn n_features(&self) -> usize {
        self.nf
    }
    pub fn n_outputs(&self) -> usize {
        self.no
    }
    pub fn weights(&self) -> &[f64] {
        &self.w
    }
    pub fn intercept(&self) -> &[f64] {
        &self.c
    }
    pub fn predict(&self, x: &[f64]) -> Result<Vec<f64>> {
        Ok((0..self.no).map(|o| self.score(o, x)).collect())
    }
    pub fn predict_into(&self, x: &[f64], out: &mut [f64]) -> Result<()> {
        todo!()
    }
    pub fn predict_scalar(&self, x: &[f64]) -> Result<f64> {
        Ok(self.score(0, x))
    }
    pub fn predict_batch(&self, xs: &[f64]) -> Result<Vec<f64>> {
        todo!()
    }
    pub fn score(&self, output: usize, x: &[f64]) -> f64 {
        self.c[output]
            + self.w[output * self.nf..(output + 1) * self.nf]
                .iter()
                .zip(x)
                .map(|(a, b)| a * b)
                .sum::<f64>()
    }
}
