//! Training: harvest the features of every sequence block by block and sum each block
//! into the readout's normal equations while the next one is harvested.

use super::learner::{Accumulator, Consumer};
use super::{Esn, EsnState, Sequence};
use crate::readout::GramPart;
use crate::{Error, Result, SeededRng};
use rand::RngExt;
use rayon::prelude::*;
use std::sync::mpsc;

/// Kept steps per harvested block: ≈ 0.2 MB of features at 400 units, so the few
/// blocks in flight stay in cache (and cost few fresh pages). 64 rather than 128 cut
/// the Mackey–Glass fit (3 000 steps, 401 features) by ≈ 10 %: less is left for the
/// second thread after the harvest ends (a fixed saving: at 10 000 steps they are level).
pub(super) const BLOCK_ROWS: usize = 64;

/// Sequences harvested side by side for a batch learner. A constant, not the thread
/// count, because it fixes the order in which blocks are summed.
pub(super) const LANES: usize = 8;

/// Harvested blocks waiting for the consumer, at most (memory: a few blocks).
const QUEUE: usize = 2;

/// A side's first rejected block: its number in summation order, and the error.
type Failure = Box<(usize, Error)>;

impl Esn {
    /// Fits the readout on the features of all `sequences` with the configured
    /// [`learner`](super::EsnConfig::learner) (ridge regression by default).
    ///
    /// Every sequence starts from x = 0 with a zero fed-back value; with feedback, the
    /// value fed back at step t is the target y(t−1) (teacher forcing). The first
    /// `washout` steps of each sequence are driven but not used.
    ///
    /// **How.** The kept steps are harvested in blocks of 64 on the calling thread and
    /// summed as they come, so the features are never stored whole (memory: O(F²) plus a
    /// few blocks). The calling thread sums the first rows of each block's Gram matrix
    /// itself, while the block is hot in its cache; a second thread sums the rest (split
    /// into [`sum_parts`](super::EsnConfig::sum_parts) parts, on rayon's global pool) and the
    /// cross products, a block or two behind. How many Gram rows the harvesting thread
    /// takes comes from a cost model of a step against a Gram row, so that both threads
    /// finish together. Up to 8 sequences are harvested side by side (on rayon's pool),
    /// one block each per round, and each round's blocks are summed in lane order (a
    /// finished sequence leaves its lane, the lanes after it move up, and the next
    /// sequence joins at the end). Block boundaries, lanes and the split of the Gram
    /// matrix are fixed by the sizes alone, so the readout has the same bits whatever the
    /// thread count. An online learner
    /// ([`EsnLearner::Rls`](super::EsnLearner::Rls) / [`Lms`](super::EsnLearner::Lms))
    /// starts afresh, on the second thread, with one lane: it is fed the kept rows one by
    /// one, in sequence order and then time order.
    ///
    /// Cost: O(T · (nnz(W) + n · (m + o))) for the harvest, then for ridge O(T · F²) for
    /// the sums and O(F³) for the solve, for RLS O(T · F²), for LMS O(T · F) (T kept
    /// steps, F = [`EsnConfig::features`](super::EsnConfig::features)).
    ///
    /// # Errors
    /// Before anything changes: [`Error::DimensionMismatch`] / [`Error::NotFinite`] for a
    /// sequence's shapes or values (what = `"inputs"` / `"targets"`),
    /// [`Error::NotEnoughSamples`] if no step is left after the washouts,
    /// [`Error::TooLarge`] if the sums cannot be allocated. Then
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
        self.fit_on(sequences, true)
    }

    /// [`fit`](Self::fit), summing the consumer's share on a second thread or (as when no
    /// thread can be started) on this one.
    pub(super) fn fit_on(&mut self, sequences: &[Sequence<'_>], second_thread: bool) -> Result<()> {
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
        let lanes = if learner.is_online() { 1 } else { LANES };
        let head_rows = self.head_rows();
        let (head, consumer) = learner.sides(head_rows);
        self.pipeline(sequences, lanes, head, consumer, second_thread)?;
        self.readout = learner.readout()?;
        Ok(())
    }

    /// Harvests every sequence (`lanes` side by side) on this thread, summing each block
    /// into `head` at once, and hands the blocks through a short queue to `consumer` on a
    /// thread of its own (on this thread, a block at a time, if no thread can be
    /// started). Returns the error of the first block (in summation order) that either
    /// side rejects.
    fn pipeline(
        &self,
        sequences: &[Sequence<'_>],
        lanes: usize,
        head: Option<GramPart<'_>>,
        consumer: Consumer<'_>,
        second_thread: bool,
    ) -> Result<()> {
        let features = self.config.features();
        let absorb = |consumer: &mut Consumer<'_>, ordinal: usize, block: &Block<'_>| {
            consumer
                .absorb(&block.features, block.targets)
                .map_err(|e| Box::new((ordinal, block.locate(e, features))))
        };
        // A consumer whose parts run on rayon's pool needs this thread, if it is one of a
        // pool's, to help the pool while the queue is full and while it waits for the
        // consumer. Any other thread blocks (spinning there would take a core from them).
        let cooperative = consumer.uses_rayon() && rayon::current_thread_index().is_some();
        // The consumer waits here until its thread takes it (or this thread does).
        let slot = std::sync::Mutex::new(Some(consumer));
        let take = || slot.lock().ok().and_then(|mut c| c.take());
        let (produced, consumed) = std::thread::scope(|scope| {
            let (to_consumer, from_producer) = mpsc::sync_channel::<(usize, Block<'_>)>(QUEUE);
            let (recycle, recycled) = mpsc::channel::<Vec<f64>>();
            let consuming = second_thread.then(|| {
                std::thread::Builder::new()
                    .name("resq-fit-sums".into())
                    .spawn_scoped(scope, move || {
                        let mut consumer = take().expect("the consumer waits for its thread");
                        for (ordinal, block) in from_producer {
                            absorb(&mut consumer, ordinal, &block)?;
                            // The producer may be gone (it failed): nothing reuses it then.
                            let _ = recycle.send(block.features);
                        }
                        Ok::<(), Failure>(())
                    })
            });
            match consuming.and_then(|spawned| spawned.ok()) {
                Some(thread) => {
                    let send =
                        |ordinal, block| send_to(&to_consumer, (ordinal, block), cooperative);
                    let produced =
                        self.produce(sequences, lanes, head, send, || recycled.try_recv().ok());
                    drop(to_consumer);
                    help_pool_until_finished(&thread, cooperative);
                    let consumed = thread
                        .join()
                        .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
                    (produced, consumed)
                }
                None => {
                    let mut consumer = take().expect("no thread took the consumer");
                    let mut failed = None;
                    let spare = std::cell::Cell::new(None);
                    let produced = self.produce(
                        sequences,
                        lanes,
                        head,
                        |ordinal, block: Block<'_>| match absorb(&mut consumer, ordinal, &block) {
                            Ok(()) => {
                                spare.set(Some(block.features));
                                true
                            }
                            Err(failure) => {
                                failed = Some(failure);
                                false
                            }
                        },
                        || spare.take(),
                    );
                    (produced, failed.map_or(Ok(()), Err))
                }
            }
        });
        match (produced, consumed) {
            (Err(a), Err(b)) => Err(if a.0 <= b.0 { a.1 } else { b.1 }),
            (Err(failure), Ok(())) | (Ok(()), Err(failure)) => Err(failure.1),
            (Ok(()), Ok(())) => Ok(()),
        }
    }

    /// The producing side of [`pipeline`](Self::pipeline): blocks numbered in summation
    /// order (rounds, then lanes), each given to `send` after `head` has summed it.
    /// Stops early, without error, when `send` returns false (the consumer stopped: its
    /// error is the one to report). Feature buffers come from `spare` when it has one.
    fn produce<'s>(
        &self,
        sequences: &[Sequence<'s>],
        lanes_wanted: usize,
        mut head: Option<GramPart<'_>>,
        mut send: impl FnMut(usize, Block<'s>) -> bool,
        mut spare: impl FnMut() -> Option<Vec<f64>>,
    ) -> std::result::Result<(), Failure> {
        let (features, washout) = (self.config.features(), self.config.washout);
        let mut waiting = sequences
            .iter()
            .enumerate()
            .filter(|(_, s)| s.targets.len() / self.config.outputs > washout);
        let mut lanes: Vec<Harvester<'s>> = Vec::new();
        let mut ordinal = 0;
        loop {
            lanes.retain(|lane| !lane.finished());
            while lanes.len() < lanes_wanted {
                match waiting.next() {
                    Some((index, sequence)) => lanes.push(Harvester::new(self, index, *sequence)),
                    None => break,
                }
            }
            if lanes.is_empty() {
                return Ok(());
            }
            let mut buffers: Vec<Vec<f64>> =
                lanes.iter().map(|_| spare().unwrap_or_default()).collect();
            let harvested: Vec<(usize, &'s [f64])> = match lanes.as_mut_slice() {
                [lane] => vec![lane.next_block(self, &mut buffers[0])],
                lanes => lanes
                    .par_iter_mut()
                    .zip(buffers.par_iter_mut())
                    .map(|(lane, features)| lane.next_block(self, features))
                    .collect(),
            };
            for ((first_step, targets), features_buffer) in harvested.into_iter().zip(buffers) {
                let block = Block {
                    first_step,
                    targets,
                    features: features_buffer,
                };
                if let Some(head) = head.as_mut() {
                    head.push(&block.features, block.targets)
                        .map_err(|e| Box::new((ordinal, block.locate(e, features))))?;
                }
                if !send(ordinal, block) {
                    return Ok(());
                }
                ordinal += 1;
            }
        }
    }

    /// Gram rows the harvesting thread sums itself: the share f of the Gram work that
    /// balances the two threads, harvest + f · Gram = (1 − f) · Gram, from a cost model
    /// of one kept step (≈ 0.16 ns per non-zero of W and W_in, 1.7 ns per unit, 3 ns
    /// more per unit with training noise: its draw measured 2.8 ns) and of its share of
    /// the Gram matrix (F²/2 multiply-adds, 0.017 ns · F²: set by measurement, as the
    /// Mackey–Glass fit, 401 features, was fastest at 130–150 head rows and this gives
    /// 145; 0.02 gave 172, 4–6 % slower). Sizes alone decide it, so the split never
    /// depends on the machine's speed or the threads.
    pub(super) fn head_rows(&self) -> usize {
        let reservoir = &self.reservoir;
        let n = reservoir.units() as f64;
        let input_nnz = reservoir
            .input_weights()
            .iter()
            .filter(|w| **w != 0.0)
            .count();
        let per_unit = if self.config.state_noise > 0.0 {
            4.7
        } else {
            1.7
        };
        let harvest = 0.16 * (reservoir.weights().nnz() + input_nnz) as f64 + per_unit * n;
        let features = self.config.features() as f64;
        let gram = 0.017 * features * features;
        let share = ((gram - harvest) / (2.0 * gram)).clamp(0.0, 0.5);
        (features * share.sqrt()).round() as usize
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

/// Queues `item` for the consumer; false if the consumer has stopped. `cooperative`:
/// while the queue is full, run rayon's pending jobs (the consumer's parts may be among
/// them, and every pool thread may be a producer waiting here) instead of blocking.
fn send_to<T>(queue: &mpsc::SyncSender<T>, mut item: T, cooperative: bool) -> bool {
    if !cooperative {
        return queue.send(item).is_ok();
    }
    loop {
        match queue.try_send(item) {
            Ok(()) => return true,
            Err(mpsc::TrySendError::Disconnected(_)) => return false,
            Err(mpsc::TrySendError::Full(back)) => {
                item = back;
                help_pool();
            }
        }
    }
}

/// Returns once `thread` has finished. `cooperative`: meanwhile runs rayon's pending
/// jobs, as [`send_to`] does. A plain join here hung: every thread of the pool a
/// harvesting thread, each waiting for a consumer whose parts wait for the pool.
fn help_pool_until_finished<T>(thread: &std::thread::ScopedJoinHandle<'_, T>, cooperative: bool) {
    while cooperative && !thread.is_finished() {
        help_pool();
    }
}

/// Runs one of the pool's pending jobs on this thread (one of the pool's), or gives up
/// its time slice if there is none.
fn help_pool() {
    if rayon::yield_now() != Some(rayon::Yield::Executed) {
        std::thread::yield_now();
    }
}

impl Block<'_> {
    /// `error` of this block, a non-finite state turned into the step where the
    /// reservoir diverged.
    fn locate(&self, error: Error, features: usize) -> Error {
        match error {
            // "xs": an online learner's check of the block.
            Error::NotFinite {
                what: "states" | "xs",
                index,
            } => Error::NotFinite {
                what: "harvested states (the reservoir diverged; index = the step of its sequence)",
                index: self.first_step + index / features,
            },
            other => other,
        }
    }
}

/// The training-noise stream of sequence `index`.
fn noise_rng(seed: u64, index: usize) -> SeededRng {
    crate::seeded_rng(seed ^ (index as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15))
}
