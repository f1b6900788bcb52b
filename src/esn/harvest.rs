//! Training: harvest the features of every sequence block by block and sum each block
//! into the readout's normal equations while the next one is harvested.

use super::learner::Accumulator;
use super::{Esn, EsnState, Sequence};
use crate::{Error, Result, SeededRng};
use rand::RngExt;
use rayon::prelude::*;

/// Kept steps per harvested block: ≈ 0.8 MB of features at 400 units, so a block is
/// still in cache when it is summed.
pub(super) const BLOCK_ROWS: usize = 256;

/// Sequences harvested side by side for a batch learner. A constant, not the thread
/// count, because it fixes the order in which blocks are summed.
pub(super) const LANES: usize = 8;

impl Esn {
    /// Fits the readout on the features of all `sequences` with the configured
    /// [`learner`](super::EsnConfig::learner) (ridge regression by default).
    ///
    /// Every sequence starts from x = 0 with a zero fed-back value; with feedback, the
    /// value fed back at step t is the target y(t−1) (teacher forcing). The first
    /// `washout` steps of each sequence are driven but not used.
    ///
    /// **How.** The kept steps are harvested in blocks of 256, and each block is summed
    /// into the learner while the next blocks are harvested (both on rayon's pool), so the
    /// features are never stored whole: memory is O(F²) plus a few blocks. Up to 8
    /// sequences are harvested side by side, one block each per round, and the round's
    /// blocks are summed in lane order (a finished sequence's lane goes to the next
    /// sequence). Each block's ridge sums are split into
    /// [`sum_parts`](super::EsnConfig::sum_parts) parts computed in parallel. Block
    /// boundaries, lanes and parts are fixed by the sizes alone, so the readout has the
    /// same bits whatever the thread count. An online learner
    /// ([`EsnLearner::Rls`](super::EsnLearner::Rls) / [`Lms`](super::EsnLearner::Lms))
    /// starts afresh and gets one lane: it is fed the kept rows one by one, in sequence
    /// order and then time order.
    ///
    /// Cost: O(T · (nnz(W) + n · (m + o))) for the harvest, then for ridge O(T · F²) for
    /// the sums and O(F³) for the solve, for RLS O(T · F²), for LMS O(T · F) (T kept
    /// steps, F = [`EsnConfig::features`](super::EsnConfig::features)).
    ///
    /// # Errors
    /// Before anything changes: [`Error::DimensionMismatch`] / [`Error::NotFinite`] for a
    /// sequence's shapes or values (what = `"inputs"` / `"targets"`),
    /// [`Error::NotEnoughSamples`] if no step is left after the washouts. Then
    /// [`Error::NotFinite`] (what names the harvested states, index = the step of its
    /// sequence) if the reservoir diverged (a linear reservoir can), and the learner's
    /// errors (ridge: [`Error::Singular`], [`Error::NotFinite`] for overflowing sums;
    /// RLS: [`Error::NotPositiveDefinite`]). The previous readout is kept on error.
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
        let washout = self.config.washout;
        let mut kept = 0usize;
        for sequence in sequences {
            let steps = self.check_sequence(sequence.inputs, Some(sequence.targets))?;
            kept = kept.saturating_add(steps.saturating_sub(washout));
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
            self.config.features(),
            self.config.outputs,
            self.config.sum_parts,
        )?;
        let esn: &Esn = self;
        let lanes_wanted = if learner.is_online() { 1 } else { LANES };
        let mut waiting = sequences
            .iter()
            .enumerate()
            .filter(|(_, s)| s.targets.len() / esn.config.outputs > washout);
        let mut lanes: Vec<Harvester<'_>> = Vec::new();
        let mut spare: Vec<Vec<f64>> = Vec::new();
        let mut ready: Vec<Block<'_>> = Vec::new();
        loop {
            lanes.retain(|lane| !lane.finished());
            while lanes.len() < lanes_wanted {
                match waiting.next() {
                    Some((index, sequence)) => lanes.push(Harvester::new(esn, index, *sequence)),
                    None => break,
                }
            }
            if lanes.is_empty() && ready.is_empty() {
                break;
            }
            let mut buffers: Vec<Vec<f64>> = lanes
                .iter()
                .map(|_| spare.pop().unwrap_or_default())
                .collect();
            // This thread sums (its parts spawn more tasks); the harvest is the task
            // another thread steals first.
            let (summed, harvested) = rayon::join(
                || sum_blocks(&mut learner, &ready, esn.config.features()),
                || {
                    lanes
                        .par_iter_mut()
                        .zip(buffers.par_iter_mut())
                        .map(|(lane, features)| lane.next_block(esn, features))
                        .collect::<Vec<_>>()
                },
            );
            summed?;
            spare.extend(ready.drain(..).map(|block| block.features));
            ready = harvested
                .into_iter()
                .zip(buffers)
                .map(|((first_step, targets), features)| Block {
                    first_step,
                    targets,
                    features,
                })
                .collect();
        }
        self.readout = learner.readout()?;
        Ok(())
    }
}

/// One sequence being harvested: where it is and the state to continue from.
struct Harvester<'s> {
    sequence: Sequence<'s>,
    steps: usize,
    /// The next step to drive.
    t: usize,
    state: EsnState,
    /// The value fed back at step t: y(t−1), zero at t = 0.
    fed_back: Vec<f64>,
    noise: Option<SeededRng>,
}

/// A harvested block: the features of the kept steps `first_step..` (row-major) and
/// their targets.
struct Block<'s> {
    first_step: usize,
    targets: &'s [f64],
    features: Vec<f64>,
}

impl<'s> Harvester<'s> {
    /// Sequence `index` (already checked), from the zero state.
    fn new(esn: &Esn, index: usize, sequence: Sequence<'s>) -> Self {
        let noise = (esn.config.state_noise > 0.0).then(|| noise_rng(esn.config.noise_seed, index));
        Harvester {
            steps: sequence.targets.len() / esn.config.outputs,
            sequence,
            t: 0,
            state: esn.zero_state(),
            fed_back: vec![0.0; esn.config.outputs],
            noise,
        }
    }

    fn finished(&self) -> bool {
        self.t == self.steps
    }

    /// Drives the sequence on (through what is left of the washout) until
    /// [`BLOCK_ROWS`] more steps are kept or it ends; writes their features into
    /// `features` and returns the first kept step and the block's targets.
    fn next_block(&mut self, esn: &Esn, features: &mut Vec<f64>) -> (usize, &'s [f64]) {
        let (m, o) = (esn.config.inputs(), esn.config.outputs);
        let washout = esn.config.washout;
        let first_step = self.t.max(washout);
        let end = (first_step + BLOCK_ROWS).min(self.steps);
        features.clear();
        features.reserve_exact((end - first_step) * esn.config.features());
        let (inputs, targets) = (self.sequence.inputs, self.sequence.targets);
        for t in self.t..end {
            let u = &inputs[t * m..(t + 1) * m];
            esn.advance(&mut self.state, u, &self.fed_back);
            self.fed_back.copy_from_slice(&targets[t * o..(t + 1) * o]);
            if let Some(rng) = self.noise.as_mut() {
                let nu = esn.config.state_noise;
                for x in self.state.reservoir.as_mut_slice() {
                    *x += nu * (2.0 * rng.random::<f64>() - 1.0);
                }
            }
            if t >= washout {
                features.extend_from_slice(self.state.reservoir.as_slice());
                if esn.config.input_to_readout {
                    features.extend_from_slice(u);
                }
            }
        }
        self.t = end;
        (first_step, &targets[first_step * o..end * o])
    }
}

/// Sums a round's blocks into the learner, in lane order.
fn sum_blocks(learner: &mut Accumulator, blocks: &[Block<'_>], features: usize) -> Result<()> {
    for block in blocks {
        learner.add(&block.features, block.targets).map_err(|e| match e {
            Error::NotFinite { what: "states", index } => Error::NotFinite {
                what: "harvested states (the reservoir diverged; index = the step of its sequence)",
                index: block.first_step + index / features,
            },
            other => other,
        })?;
    }
    Ok(())
}

/// The training-noise stream of sequence `index`.
fn noise_rng(seed: u64, index: usize) -> SeededRng {
    crate::seeded_rng(seed ^ (index as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15))
}
