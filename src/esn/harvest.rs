//! Training: harvest the features of every sequence (in parallel) and fit the readout.

use super::learner::Accumulator;
use super::{Esn, Sequence};
use crate::{Error, Result, SeededRng};
use rand::RngExt;
use rayon::prelude::*;

/// A sequence's harvested features (rows × features, row-major) and where its kept
/// targets start.
struct Harvest {
    features: Vec<f64>,
    first_kept: usize,
}

impl Esn {
    /// Fits the readout on the features of all `sequences` with the configured
    /// [`learner`](super::EsnConfig::learner) (ridge regression by default).
    ///
    /// Every sequence starts from x = 0 with a zero fed-back value; with feedback, the
    /// value fed back at step t is the target y(t−1) (teacher forcing). The first
    /// `washout` steps of each sequence are driven but not used. Sequences are harvested in
    /// parallel on rayon's pool and their sums added in sequence order, each sequence as
    /// one batch split into [`sum_parts`](super::EsnConfig::sum_parts) parallel parts, so
    /// the readout has the same bits whatever the thread count. An online learner
    /// ([`EsnLearner::Rls`](super::EsnLearner::Rls) / [`Lms`](super::EsnLearner::Lms))
    /// starts afresh and is fed the kept rows one by one, in sequence order and then time
    /// order, so it too does not depend on the thread count.
    ///
    /// Cost: O(T · (nnz(W) + n · (m + o))) for the harvest, then for ridge O(T · F²) for
    /// the sums and O(F³) for the solve, for RLS O(T · F²), for LMS O(T · F) (T kept
    /// steps, F = [`EsnConfig::features`](super::EsnConfig::features)); memory O(F²) plus
    /// the features of a few sequences at a time.
    ///
    /// # Errors
    /// Before anything changes: [`Error::DimensionMismatch`] / [`Error::NotFinite`] for a
    /// sequence's shapes or values (what = `"inputs"` / `"targets"`),
    /// [`Error::NotEnoughSamples`] if no step is left after the washouts,
    /// [`Error::InvalidParameter`] (`sequence length`) if a sequence's features would not
    /// fit in memory; then the learner's errors (ridge: [`Error::Singular`],
    /// [`Error::NotFinite`] for overflowing sums; RLS: [`Error::NotPositiveDefinite`]).
    /// The previous readout is kept on error.
    ///
    /// ```
    /// use resq::{EsnConfig, ReservoirConfig, Sequence};
    /// let config = EsnConfig {
    ///     reservoir: ReservoirConfig { units: 30, inputs: 1, ..EsnConfig::default().reservoir },
    ///     washout: 5,
    ///     ..EsnConfig::default()
    /// };
    /// let mut esn = config.build(&mut resq::seeded_rng(0))?;
    /// let (u1, u2) = (vec![0.1; 40], vec![0.3; 25]); // two episodes of different lengths
    /// esn.fit(&[Sequence::new(&u1, &u1), Sequence::new(&u2, &u2)])?;
    /// assert_eq!(esn.readout().diagnostics().samples, 35 + 20);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn fit(&mut self, sequences: &[Sequence<'_>]) -> Result<()> {
        let features = self.config.features();
        let washout = self.config.washout;
        let mut kept = 0usize;
        for sequence in sequences {
            let steps = self.check_sequence(sequence.inputs, Some(sequence.targets))?;
            let rows = steps.saturating_sub(washout);
            if rows
                .checked_mul(features)
                .and_then(|len| len.checked_mul(size_of::<f64>()))
                .is_none_or(|bytes| bytes > isize::MAX as usize)
            {
                return Err(Error::InvalidParameter {
                    name: "sequence length",
                    value: steps.to_string(),
                    expected: "steps × features small enough to allocate",
                });
            }
            kept += rows;
        }
        if kept == 0 {
            return Err(Error::NotEnoughSamples {
                what: "fit (steps after washout)",
                needed: 1,
                available: 0,
            });
        }
        let mut learner = Accumulator::new(
            &self.config.learner,
            &self.config.ridge,
            features,
            self.config.outputs,
            self.config.sum_parts,
        )?;
        let group = 2 * rayon::current_num_threads().max(1);
        for (g, chunk) in sequences.chunks(group).enumerate() {
            let harvests: Vec<Harvest> = chunk
                .par_iter()
                .enumerate()
                .map(|(i, sequence)| self.harvest(g * group + i, sequence))
                .collect();
            for (harvest, sequence) in harvests.iter().zip(chunk) {
                if !harvest.features.is_empty() {
                    let targets = &sequence.targets[harvest.first_kept * self.config.outputs..];
                    learner.add(&harvest.features, targets)?;
                }
            }
        }
        self.readout = learner.readout()?;
        Ok(())
    }

    /// Drives sequence `index` (already checked) from the zero state and returns the
    /// features of its steps after the washout.
    fn harvest(&self, index: usize, sequence: &Sequence<'_>) -> Harvest {
        let (m, o) = (self.config.inputs(), self.config.outputs);
        let steps = sequence.targets.len() / o;
        let washout = self.config.washout.min(steps);
        let zeros = vec![0.0; o];
        let features = self.config.features();
        let mut noise =
            (self.config.state_noise > 0.0).then(|| noise_rng(self.config.noise_seed, index));
        let mut state = self.zero_state();
        let mut out = Vec::with_capacity((steps - washout) * features);
        for t in 0..steps {
            let u = &sequence.inputs[t * m..(t + 1) * m];
            let fed_back = if t == 0 {
                &zeros[..]
            } else {
                &sequence.targets[(t - 1) * o..t * o]
            };
            self.advance(&mut state, u, fed_back);
            if let Some(rng) = noise.as_mut() {
                let nu = self.config.state_noise;
                for x in state.reservoir.as_mut_slice() {
                    *x += nu * (2.0 * rng.random::<f64>() - 1.0);
                }
            }
            if t >= washout {
                out.extend_from_slice(state.reservoir.as_slice());
                if self.config.input_to_readout {
                    out.extend_from_slice(u);
                }
            }
        }
        debug_assert_eq!(out.len(), (steps - washout) * features);
        Harvest {
            features: out,
            first_kept: washout,
        }
    }
}

/// The training-noise stream of sequence `index`.
fn noise_rng(seed: u64, index: usize) -> SeededRng {
    crate::seeded_rng(seed ^ (index as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15))
}
