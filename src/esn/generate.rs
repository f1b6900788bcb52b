//! Running a trained network: warm-up from a prefix, open-loop prediction and
//! closed-loop generation.

use super::{Esn, EsnState, diverged};
use crate::error::check_len;
use crate::{Error, Result};

/// An output buffer of `len` values, or a typed error if it cannot be allocated.
fn output_buffer(what: &'static str, steps: usize, outputs: usize) -> Result<Vec<f64>> {
    let too_large = || Error::InvalidParameter {
        name: what,
        value: steps.to_string(),
        expected: "steps × outputs small enough to allocate",
    };
    let len = steps.checked_mul(outputs).ok_or_else(too_large)?;
    let mut out = Vec::new();
    out.try_reserve_exact(len).map_err(|_| too_large())?;
    out.resize(len, 0.0);
    Ok(out)
}

impl Esn {
    /// Drives the network from the zero state through a prefix and returns the state to
    /// continue from.
    ///
    /// With `teacher` (the prefix's targets, row-major T × o), the fed-back value at step t
    /// is `teacher[t−1]`, as in training, and the returned state carries `teacher[T−1]` as
    /// its last output; without it, the network feeds back its own outputs and carries its
    /// last one. With m = 0 the prefix length comes from `teacher` (required then).
    /// O(T · (nnz(W) + n · (m + o))).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] / [`Error::NotFinite`] for the prefix's shapes or values;
    /// [`Error::InvalidParameter`] (`teacher`) for m = 0 without a teacher;
    /// [`Error::NotFinite`] (what = `"generated output (step)"`) if the outputs diverge, or
    /// with a teacher (what names the warm-up state) if the state does (a linear
    /// reservoir can; so can fed-back values whose scaled sum overflows).
    ///
    /// ```
    /// use resq::{EsnConfig, Sequence};
    /// let mut esn = EsnConfig { washout: 0, ..EsnConfig::default() }.build(&mut resq::seeded_rng(0))?;
    /// let u = [0.1, 0.2, 0.3];
    /// let state = esn.warm_up(&u, Some(&[0.2, 0.3, 0.4]))?;
    /// assert_eq!(state.last_output(), &[0.4]);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn warm_up(&self, inputs: &[f64], teacher: Option<&[f64]>) -> Result<EsnState> {
        let mut state = self.zero_state();
        self.warm_up_from(&mut state, inputs, teacher)?;
        Ok(state)
    }

    /// [`warm_up`](Self::warm_up) continued from `state` instead of the zero state: the
    /// first fed-back value is the state's last output (a teacher's last target, or the
    /// network's last output), so warming up on a series in two pieces gives the same
    /// state, bit for bit, as warming up on it whole. For a stream that arrives in
    /// chunks. O(T · (nnz(W) + n · (m + o))).
    ///
    /// # Errors
    /// As [`warm_up`](Self::warm_up), plus [`Error::DimensionMismatch`] for a state of
    /// another network. `state` is only updated on success.
    ///
    /// ```
    /// let esn = resq::EsnConfig::default().build(&mut resq::seeded_rng(0))?;
    /// let (u, y) = ([0.1, 0.2, 0.3, 0.4], [0.2, 0.3, 0.4, 0.5]);
    /// let mut state = esn.warm_up(&u[..2], Some(&y[..2]))?;
    /// esn.warm_up_from(&mut state, &u[2..], Some(&y[2..]))?;
    /// assert_eq!(state, esn.warm_up(&u, Some(&y))?);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn warm_up_from(
        &self,
        state: &mut EsnState,
        inputs: &[f64],
        teacher: Option<&[f64]>,
    ) -> Result<()> {
        let steps = self.check_drive(state, inputs, teacher)?;
        self.drive_from(state, inputs, teacher, steps, |_, _| {})
    }

    /// The readout's features `[x(t); u(t)]` (u only with
    /// [`input_to_readout`](super::EsnConfig::input_to_readout); row-major T × F, F =
    /// [`EsnConfig::features`](super::EsnConfig::features)) of every step of a
    /// [`warm_up_from`](Self::warm_up_from) on `inputs`, which advances `state`. From the
    /// zero state with the targets as teacher, these are the rows [`fit`](Self::fit)
    /// sums before it drops the washout, when [`state_noise`](super::EsnConfig::state_noise)
    /// is 0 (training noise enters the state, and so every later row). With a
    /// [`Trainer`](crate::readout::Trainer) and [`set_readout`](Self::set_readout) this
    /// trains a readout on a stream, chunk by chunk, or by any other method.
    /// O(T · (nnz(W) + n · (m + o))).
    ///
    /// # Errors
    /// As [`warm_up_from`](Self::warm_up_from), plus [`Error::TooLarge`] if the T × F
    /// features cannot be allocated. `state` is only updated on success.
    ///
    /// ```
    /// use resq::readout::{Rls, RlsConfig, Trainer};
    /// use resq::{EsnConfig, ReservoirConfig};
    /// let config = EsnConfig {
    ///     reservoir: ReservoirConfig { units: 40, inputs: 1, ..EsnConfig::default().reservoir },
    ///     ..EsnConfig::default()
    /// };
    /// let mut esn = config.build(&mut resq::seeded_rng(0))?;
    /// let s: Vec<f64> = (0..401).map(|t| (t as f64 * 0.2).sin()).collect();
    /// // Online: 4 chunks of 100 steps, RLS updated after each.
    /// let mut rls = Rls::new(esn.config().features(), 1, RlsConfig::default())?;
    /// let mut state = esn.zero_state();
    /// for c in 0..4 {
    ///     let (u, y) = (&s[c * 100..(c + 1) * 100], &s[c * 100 + 1..=(c + 1) * 100]);
    ///     let features = esn.harvest(&mut state, u, Some(y))?;
    ///     rls.train_batch(&features, y)?;
    ///     esn.set_readout(rls.readout()?)?;
    /// }
    /// let next = esn.predict(&mut state, &s[400..])?; // one step ahead of s(400)
    /// assert!((next[0] - (400.0 * 0.2f64 + 0.2).sin()).abs() < 1e-2);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn harvest(
        &self,
        state: &mut EsnState,
        inputs: &[f64],
        teacher: Option<&[f64]>,
    ) -> Result<Vec<f64>> {
        let f = self.config.features();
        let steps = self.check_drive(state, inputs, teacher)?;
        let len = steps.checked_mul(f);
        let too_large = || Error::TooLarge {
            what: "harvested features",
            requested_bytes: crate::memory::bytes_of::<f64>(crate::memory::product(steps, f)),
        };
        let mut features = Vec::new();
        features
            .try_reserve_exact(len.ok_or_else(too_large)?)
            .map_err(|_| too_large())?;
        let input_to_readout = self.config.input_to_readout;
        self.drive_from(state, inputs, teacher, steps, |x, u| {
            features.extend_from_slice(x);
            if input_to_readout {
                features.extend_from_slice(u);
            }
        })?;
        Ok(features)
    }

    /// The checks of [`warm_up_from`](Self::warm_up_from) before it drives anything;
    /// returns the number of steps.
    fn check_drive(
        &self,
        state: &EsnState,
        inputs: &[f64],
        teacher: Option<&[f64]>,
    ) -> Result<usize> {
        self.check_state(state)?;
        if self.config.inputs() == 0 && teacher.is_none() {
            return Err(Error::InvalidParameter {
                name: "teacher",
                value: "None".into(),
                expected: "the prefix's targets when the network has no inputs",
            });
        }
        self.check_sequence(inputs, teacher)
    }

    /// The loop of [`warm_up_from`](Self::warm_up_from) over `steps` checked steps
    /// ([`check_drive`](Self::check_drive)): `visit(x(t), u(t))` after every update
    /// that passed. `state` is only updated on success.
    fn drive_from(
        &self,
        state: &mut EsnState,
        inputs: &[f64],
        teacher: Option<&[f64]>,
        steps: usize,
        mut visit: impl FnMut(&[f64], &[f64]),
    ) -> Result<()> {
        let (m, o) = (self.config.inputs(), self.config.outputs);
        let mut work = state.clone();
        let mut fed_back = work.last_output.clone();
        let mut output = vec![0.0; o];
        for t in 0..steps {
            let u = &inputs[t * m..(t + 1) * m];
            self.advance(&mut work, u, &fed_back);
            match teacher {
                Some(y) => {
                    // No output is computed to catch a diverged state here: check it.
                    if crate::simd::first_non_finite_f64(work.reservoir.as_slice()).is_some() {
                        return Err(Error::NotFinite {
                            what: "warm-up state (the reservoir diverged; index = the step)",
                            index: t,
                        });
                    }
                    fed_back.copy_from_slice(&y[t * o..(t + 1) * o]);
                }
                None => {
                    self.output_into(work.reservoir.as_slice(), u, &mut output);
                    if crate::simd::first_non_finite_f64(&output).is_some() {
                        return Err(diverged(t));
                    }
                    fed_back.copy_from_slice(&output);
                }
            }
            visit(work.reservoir.as_slice(), u);
        }
        work.last_output = fed_back;
        *state = work;
        Ok(())
    }

    /// Open-loop prediction: for each given input u(t) (row-major T × m), one update (fed
    /// back: the previous output) and the output ŷ(t); returns T × o row-major (empty for a
    /// network without inputs: it runs with [`generate`](Self::generate)). O(T · (nnz(W)
    /// + n · (m + o))).
    ///
    /// # Errors
    /// Before anything changes: [`Error::DimensionMismatch`] / [`Error::NotFinite`] for the
    /// inputs or a state of another network; [`Error::NotFinite`] (what =
    /// `"generated output (step)"`, index = the step) if an output is NaN or infinite.
    /// `state` is only updated on success.
    ///
    /// ```
    /// let esn = resq::EsnConfig::default().build(&mut resq::seeded_rng(0))?;
    /// let mut state = esn.zero_state();
    /// assert_eq!(esn.predict(&mut state, &[0.5, 0.1])?, vec![0.0, 0.0]); // untrained: zero readout
    /// assert!(esn.predict(&mut state, &[f64::NAN]).is_err());
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn predict(&self, state: &mut EsnState, inputs: &[f64]) -> Result<Vec<f64>> {
        self.check_state(state)?;
        let steps = self.check_sequence(inputs, None)?;
        let m = self.config.inputs();
        self.run_loop(state, steps, "predict steps", |t, _, u| {
            u.copy_from_slice(&inputs[t * m..(t + 1) * m]);
        })
    }

    /// Closed-loop generation of `steps` outputs (row-major steps × o): at every step the
    /// carried value v (the last output, or the teacher's last target after
    /// [`warm_up`](Self::warm_up)) is fed back and, when the network has inputs, fed in as
    /// the input; the new output becomes v. Trained as a one-step forecaster
    /// (u(t) = s(t), y(t) = s(t+1)) and warmed up on s(0..T) with teacher s(1..=T), the
    /// outputs are s(T+1), …, s(T+steps). O(steps · (nnz(W) + n · (m + o))), allocation-free
    /// per step.
    ///
    /// # Errors
    /// Before anything changes: [`Error::DimensionMismatch`] (what = `"generated inputs"`)
    /// if the network has inputs and m ≠ o, or for a state of another network;
    /// [`Error::InvalidParameter`] if the output cannot be allocated. A run that diverges
    /// returns [`Error::NotFinite`] with what = `"generated output (step)"` and index = the
    /// first step whose output is NaN or infinite; `state` is only updated on success.
    ///
    /// ```
    /// use resq::EsnConfig;
    /// let esn = EsnConfig::default().build(&mut resq::seeded_rng(0))?;
    /// let mut state = esn.zero_state();
    /// assert_eq!(esn.generate(&mut state, 3)?.len(), 3);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn generate(&self, state: &mut EsnState, steps: usize) -> Result<Vec<f64>> {
        let (m, o) = (self.config.inputs(), self.config.outputs);
        if m > 0 {
            check_len("generated inputs", o, m)?;
        }
        self.check_state(state)?;
        self.run_loop(state, steps, "generate steps", |_, carried, u| {
            u.copy_from_slice(&carried[..m]);
        })
    }

    /// `steps` updates from `state` (checked), each with the input that `next_input(t,
    /// carried, u)` writes into `u` and the carried value fed back; the output becomes the
    /// carried value. `state` is replaced only if no output diverges.
    fn run_loop(
        &self,
        state: &mut EsnState,
        steps: usize,
        what: &'static str,
        mut next_input: impl FnMut(usize, &[f64], &mut [f64]),
    ) -> Result<Vec<f64>> {
        let o = self.config.outputs;
        let mut out = output_buffer(what, steps, o)?;
        let mut work = state.clone();
        let mut carried = work.last_output.clone();
        let mut u = vec![0.0; self.config.inputs()];
        for (t, y) in out.chunks_exact_mut(o).enumerate() {
            next_input(t, &carried, &mut u);
            self.advance(&mut work, &u, &carried);
            self.output_into(work.reservoir.as_slice(), &u, y);
            if crate::simd::first_non_finite_f64(y).is_some() {
                return Err(diverged(t));
            }
            carried.copy_from_slice(y);
        }
        work.last_output = carried;
        *state = work;
        Ok(out)
    }
}
