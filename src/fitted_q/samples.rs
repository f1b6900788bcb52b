//! Training samples: h-step return targets (paper eq. 4) and the sliding window of
//! labelled samples the readout is refitted on.

use std::collections::VecDeque;

use crate::readout::BatchSums;
use crate::{NormalEquations, Result, Status};

/// How the rewards past an episode's end are extended when an h-step return reaches
/// beyond it.
///
/// ```
/// use resq::RewardExtension;
/// assert_eq!(RewardExtension::Zero.value(-1.0), 0.0);
/// assert_eq!(RewardExtension::RepeatLast.value(-1.0), -1.0);
/// assert_eq!(RewardExtension::Constant(-5.0).value(-1.0), -5.0);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum RewardExtension {
    /// Reward 0 for ever (an absorbing goal state).
    Zero,
    /// The episode's last reward for ever (an absorbing failure state that keeps costing).
    RepeatLast,
    /// A fixed reward for ever.
    Constant(f64),
}

impl RewardExtension {
    /// The reward that extends an episode whose last reward was `last`.
    ///
    /// ```
    /// assert_eq!(resq::RewardExtension::RepeatLast.value(0.5), 0.5);
    /// ```
    pub fn value(self, last: f64) -> f64 {
        match self {
            RewardExtension::Zero => 0.0,
            RewardExtension::RepeatLast => last,
            RewardExtension::Constant(r) => r,
        }
    }
}

/// The rule that extends rewards past an episode's end, per way of ending
/// (DESIGN.md §3 step 7).
///
/// The default is the paper's reading: after success the goal is absorbing with reward 0;
/// after a failure (crash) or a truncation (time-out) the step reward goes on for ever. That
/// makes crashing early worse than reaching the goal slowly.
///
/// ```
/// use resq::{AbsorbingReward, RewardExtension, Status};
/// let rule = AbsorbingReward::default();
/// assert_eq!(rule.for_status(Status::Terminated { success: true }), RewardExtension::Zero);
/// assert_eq!(rule.for_status(Status::Truncated), RewardExtension::RepeatLast);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct AbsorbingReward {
    /// After `Terminated { success: true }`.
    pub success: RewardExtension,
    /// After `Terminated { success: false }`.
    pub failure: RewardExtension,
    /// After `Truncated`.
    pub truncation: RewardExtension,
}

impl Default for AbsorbingReward {
    fn default() -> Self {
        AbsorbingReward {
            success: RewardExtension::Zero,
            failure: RewardExtension::RepeatLast,
            truncation: RewardExtension::RepeatLast,
        }
    }
}

impl AbsorbingReward {
    /// The extension that applies to an episode that ended with `status`
    /// (`Running` — an episode cut off by the caller — is treated as a truncation).
    ///
    /// ```
    /// use resq::{AbsorbingReward, RewardExtension, Status};
    /// let rule = AbsorbingReward::default();
    /// assert_eq!(rule.for_status(Status::Terminated { success: false }), RewardExtension::RepeatLast);
    /// ```
    pub fn for_status(&self, status: Status) -> RewardExtension {
        match status {
            Status::Terminated { success: true } => self.success,
            Status::Terminated { success: false } => self.failure,
            Status::Truncated | Status::Running => self.truncation,
        }
    }
}

/// Writes the h-step return of every step of an episode into `out`:
/// `out[k] = Σ_{j=0..=h} γ^j r_{k+j}` (paper eq. 4), where rewards at and past the end are
/// `extension.value(last reward)`.
///
/// Cost O(len · min(h, len)): the rewards past the end are summed in closed form.
///
/// # Panics
///
/// If `out.len() != rewards.len()`.
///
/// ```
/// use resq::{fitted_q::h_step_returns, RewardExtension};
/// let mut out = [0.0; 3];
/// // Three steps of −1, then a crash: the −1 goes on for ever.
/// h_step_returns(&[-1.0, -1.0, -1.0], RewardExtension::RepeatLast, 4, 1.0, &mut out);
/// assert_eq!(out, [-5.0, -5.0, -5.0]);
/// // The same rewards ending at the goal (absorbing reward 0).
/// h_step_returns(&[-1.0, -1.0, 0.0], RewardExtension::Zero, 4, 1.0, &mut out);
/// assert_eq!(out, [-2.0, -1.0, 0.0]);
/// ```
pub fn h_step_returns(
    rewards: &[f64],
    extension: RewardExtension,
    horizon: usize,
    discount: f64,
    out: &mut [f64],
) {
    assert_eq!(rewards.len(), out.len(), "one return per reward");
    let Some(&last) = rewards.last() else { return };
    let beyond = extension.value(last);
    let len = rewards.len();
    for (k, target) in out.iter_mut().enumerate() {
        // Terms j = 0..=h: rewards inside the episode, then `beyond` for the rest, summed
        // in closed form so that a long horizon costs nothing extra.
        let inside = (len - k).min(horizon.saturating_add(1));
        let mut sum = 0.0;
        let mut weight = 1.0;
        for &r in &rewards[k..k + inside] {
            sum += weight * r;
            weight *= discount;
        }
        let outside = (horizon - (inside - 1)) as f64; // terms j = inside..=h
        if outside > 0.0 && beyond != 0.0 {
            // Σ_{i=0}^{outside-1} γ^i, times γ^inside (= weight).
            let geometric = if discount == 1.0 {
                outside
            } else {
                (1.0 - discount.powf(outside)) / (1.0 - discount)
            };
            sum += beyond * weight * geometric;
        }
        *target = sum;
    }
}

/// The samples of the episode in progress: every reward, and the states of the decisions
/// that are training samples, waiting for their targets until the episode ends.
#[derive(Debug, Clone, Default)]
pub(crate) struct EpisodeBuffer {
    rewards: Vec<f64>,
    /// States (f32, `units` per row) of the sample decisions.
    states: Vec<f32>,
    /// Index within the episode of each sample decision.
    steps: Vec<usize>,
    /// Global decision index of each sample decision.
    decisions: Vec<u64>,
    targets: Vec<f64>,
}

impl EpisodeBuffer {
    pub(crate) fn clear(&mut self) {
        self.rewards.clear();
        self.states.clear();
        self.steps.clear();
        self.decisions.clear();
    }

    pub(crate) fn len(&self) -> usize {
        self.rewards.len()
    }

    pub(crate) fn samples(&self) -> usize {
        self.steps.len()
    }

    pub(crate) fn push_reward(&mut self, reward: f64) {
        self.rewards.push(reward);
    }

    /// Marks the decision whose reward is about to be pushed as a sample with `state`.
    pub(crate) fn push_sample(&mut self, state: &[f64], decision: u64) {
        self.steps.push(self.rewards.len());
        self.decisions.push(decision);
        self.states.extend(state.iter().map(|&v| v as f32));
    }

    /// Labels the samples with their h-step returns and moves them into `window`.
    pub(crate) fn finish_into(
        &mut self,
        window: &mut SampleWindow,
        extension: RewardExtension,
        horizon: usize,
        discount: f64,
    ) {
        self.targets.resize(self.rewards.len(), 0.0);
        h_step_returns(
            &self.rewards,
            extension,
            horizon,
            discount,
            &mut self.targets,
        );
        let units = window.units;
        for (i, (&step, &decision)) in self.steps.iter().zip(&self.decisions).enumerate() {
            let state = &self.states[i * units..(i + 1) * units];
            window.push(state, self.targets[step], decision);
        }
        self.clear();
    }
}

/// How samples leave the sliding window of a [`FittedQ`](crate::FittedQ) agent.
///
/// ```
/// assert_eq!(resq::WindowEviction::default(), resq::WindowEviction::Sample);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum WindowEviction {
    /// Each sample leaves exactly `window` decisions after it was made: refits use the
    /// samples of precisely the last `window` decisions. Removing them costs a rank-k
    /// update per refit (k ≈ `retrain_every`). The default: the paper's window.
    #[default]
    Sample,
    /// Samples leave in the batches they were added in (one batch per refit), once the
    /// batch's oldest sample is more than `window` decisions old. Refits then use the
    /// samples of the last `window − retrain_every − episode length` to `window`
    /// decisions. Each batch's sums are kept (≈ 1.3 MB at n = 400) so removing it costs
    /// O(n²) and leaves no rounding residue beyond ε²: about half the cost of a refit with `Sample`.
    Batch,
}

/// A batch of samples folded into the accumulator by one refit.
#[derive(Debug, Clone)]
struct Batch {
    rows: usize,
    oldest_decision: u64,
    sums: BatchSums,
}

/// Labelled samples of the last `window` decisions, in decision order, and the part of
/// them already folded into a [`NormalEquations`] accumulator.
///
/// Storage is a `Vec` with a moving front (evicted rows are dropped by compaction once
/// they are half of it), so every batch handed to the accumulator is one contiguous slice
/// and memory stays below twice the window.
#[derive(Debug, Clone)]
pub(crate) struct SampleWindow {
    units: usize,
    states: Vec<f32>,
    targets: Vec<f64>,
    decisions: Vec<u64>,
    /// First live row.
    head: usize,
    /// Rows `head..accumulated` are in the accumulator; the rest are pending.
    accumulated: usize,
    /// With [`WindowEviction::Batch`]: the accumulated rows, batch by batch, oldest first.
    batches: VecDeque<Batch>,
}

impl SampleWindow {
    pub(crate) fn new(units: usize) -> Self {
        SampleWindow {
            units,
            states: Vec::new(),
            targets: Vec::new(),
            decisions: Vec::new(),
            head: 0,
            accumulated: 0,
            batches: VecDeque::new(),
        }
    }

    /// Live samples (accumulated and pending).
    pub(crate) fn len(&self) -> usize {
        self.targets.len() - self.head
    }

    pub(crate) fn pending(&self) -> usize {
        self.targets.len() - self.accumulated
    }

    fn push(&mut self, state: &[f32], target: f64, decision: u64) {
        self.states.extend_from_slice(state);
        self.targets.push(target);
        self.decisions.push(decision);
    }

    /// The pending rows: (states, targets), contiguous.
    pub(crate) fn pending_rows(&self) -> (&[f32], &[f64]) {
        let a = self.accumulated;
        (&self.states[a * self.units..], &self.targets[a..])
    }

    /// Brings `acc` up to date for a refit at decision `now`: samples older than the
    /// window are removed (or just dropped if they were never added), pending ones added.
    pub(crate) fn sync(
        &mut self,
        acc: &mut NormalEquations,
        now: u64,
        window: u64,
        eviction: WindowEviction,
    ) -> Result<()> {
        let oldest_kept = now.saturating_sub(window);
        match eviction {
            WindowEviction::Sample => self.evict_samples(acc, oldest_kept)?,
            WindowEviction::Batch => self.evict_batches(acc, oldest_kept)?,
        }
        if self.pending() > 0 {
            let (states, targets) = self.pending_rows();
            match eviction {
                WindowEviction::Sample => acc.add_batch(states, targets)?,
                WindowEviction::Batch => {
                    let sums = acc.batch_sums(states, targets)?;
                    acc.add_sums(&sums)?;
                    self.batches.push_back(Batch {
                        rows: sums.rows(),
                        oldest_decision: self.decisions[self.accumulated],
                        sums,
                    });
                }
            }
            self.accumulated = self.targets.len();
        }
        self.compact();
        Ok(())
    }

    fn evict_samples(&mut self, acc: &mut NormalEquations, oldest_kept: u64) -> Result<()> {
        let live = &self.decisions[self.head..];
        let expired = live.partition_point(|&d| d < oldest_kept);
        let expired_added = expired.min(self.accumulated - self.head);
        if expired_added > 0 {
            let rows = self.head..self.head + expired_added;
            acc.remove_batch(
                &self.states[rows.start * self.units..rows.end * self.units],
                &self.targets[rows],
            )?;
        }
        self.head += expired;
        self.accumulated = self.accumulated.max(self.head);
        Ok(())
    }

    fn evict_batches(&mut self, acc: &mut NormalEquations, oldest_kept: u64) -> Result<()> {
        while let Some(batch) = self.batches.front() {
            if batch.oldest_decision >= oldest_kept {
                break;
            }
            acc.remove_sums(&batch.sums)?;
            self.head += batch.rows;
            self.batches.pop_front();
        }
        // Pending samples can only have expired when no batch is left (batches are
        // older than pending samples): drop them unfitted.
        let pending = &self.decisions[self.accumulated..];
        let expired = pending.partition_point(|&d| d < oldest_kept);
        if expired > 0 {
            debug_assert!(self.batches.is_empty() && self.head == self.accumulated);
            self.head += expired;
            self.accumulated = self.head;
        }
        Ok(())
    }

    /// Rebuilds `acc` from the live samples alone (bounds any rounding drift of the
    /// add/remove stream of [`WindowEviction::Sample`]; batches leave no residue beyond ε²
    /// and are kept as they are).
    pub(crate) fn rebuild(&mut self, acc: &mut NormalEquations) -> Result<()> {
        if !self.batches.is_empty() {
            return Ok(());
        }
        acc.clear();
        if self.len() > 0 {
            acc.add_batch(
                &self.states[self.head * self.units..],
                &self.targets[self.head..],
            )?;
        }
        self.accumulated = self.targets.len();
        Ok(())
    }

    fn compact(&mut self) {
        if self.head > 0 && self.head * 2 >= self.targets.len() {
            self.states.drain(..self.head * self.units);
            self.targets.drain(..self.head);
            self.decisions.drain(..self.head);
            self.accumulated -= self.head;
            self.head = 0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn returns(rewards: &[f64], ext: RewardExtension, h: usize, gamma: f64) -> Vec<f64> {
        let mut out = vec![0.0; rewards.len()];
        h_step_returns(rewards, ext, h, gamma, &mut out);
        out
    }

    #[test]
    fn success_episode_with_horizon_longer_than_episode() {
        // −1, −1, −1, then the goal step (reward 0); absorbing 0 after.
        let y = returns(&[-1.0, -1.0, -1.0, 0.0], RewardExtension::Zero, 40, 1.0);
        assert_eq!(y, vec![-3.0, -2.0, -1.0, 0.0]);
    }

    #[test]
    fn crash_episode_extends_the_step_reward_to_the_horizon() {
        // Four steps of −1 ending in a crash, h = 5 (six terms per return).
        let y = returns(&[-1.0; 4], RewardExtension::RepeatLast, 5, 1.0);
        assert_eq!(y, vec![-6.0; 4]);
    }

    #[test]
    fn horizon_shorter_than_episode_only_sees_h_plus_one_rewards() {
        let r = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let y = returns(&r, RewardExtension::Zero, 2, 1.0);
        assert_eq!(y, vec![6.0, 9.0, 12.0, 15.0, 11.0, 6.0]);
    }

    #[test]
    fn discount_weights_each_later_reward_by_gamma() {
        // r = [1, 0, 2], truncation extends with the last reward (2), h = 3, γ = 0.5:
        // y0 = 1 + 0.5·0 + 0.25·2 + 0.125·2 = 1.75
        // y1 = 0 + 0.5·2 + 0.25·2 + 0.125·2 = 1.75
        // y2 = 2 + 1 + 0.5 + 0.25 = 3.75
        let y = returns(&[1.0, 0.0, 2.0], RewardExtension::RepeatLast, 3, 0.5);
        assert_eq!(y, vec![1.75, 1.75, 3.75]);
    }

    #[test]
    fn huge_horizon_is_a_geometric_series() {
        // γ = 0.5, two rewards of −1 then −1 for ever: y0 = −Σ 0.5^j = −2 (to rounding).
        let y = returns(&[-1.0, -1.0], RewardExtension::RepeatLast, usize::MAX, 0.5);
        assert!(
            (y[0] + 2.0).abs() < 1e-12 && (y[1] + 2.0).abs() < 1e-12,
            "{y:?}"
        );
        // γ = 1 and h = 10⁹: the count of extended terms, exactly.
        let y = returns(
            &[0.0, -1.0],
            RewardExtension::RepeatLast,
            1_000_000_000,
            1.0,
        );
        assert_eq!(y, vec![-1_000_000_000.0, -1_000_000_001.0]);
    }

    #[test]
    fn closed_form_tail_matches_the_term_by_term_sum() {
        let rewards = [-1.0, 0.5, -0.25, 2.0, -1.0];
        for gamma in [0.0, 0.3, 0.9, 1.0] {
            for h in 0..12 {
                let got = returns(&rewards, RewardExtension::Constant(-0.7), h, gamma);
                for (k, &y) in got.iter().enumerate() {
                    let want: f64 = (0..=h)
                        .map(|j| gamma.powi(j as i32) * rewards.get(k + j).copied().unwrap_or(-0.7))
                        .sum();
                    assert!(
                        (y - want).abs() < 1e-12,
                        "γ {gamma} h {h} k {k}: {y} vs {want}"
                    );
                }
            }
        }
    }

    #[test]
    fn horizon_zero_is_the_immediate_reward() {
        let y = returns(&[-1.0, 0.5], RewardExtension::Constant(9.0), 0, 1.0);
        assert_eq!(y, vec![-1.0, 0.5]);
    }

    #[test]
    fn extension_follows_the_way_the_episode_ended() {
        let rule = AbsorbingReward {
            success: RewardExtension::Constant(1.0),
            failure: RewardExtension::Constant(2.0),
            truncation: RewardExtension::Constant(3.0),
        };
        assert_eq!(
            rule.for_status(Status::Terminated { success: true }),
            RewardExtension::Constant(1.0)
        );
        assert_eq!(
            rule.for_status(Status::Terminated { success: false }),
            RewardExtension::Constant(2.0)
        );
        assert_eq!(
            rule.for_status(Status::Truncated),
            RewardExtension::Constant(3.0)
        );
    }

    /// Feeds random labelled episodes through a window for many refits and checks the
    /// accumulator against a fresh one built from the live samples only.
    fn window_matches_a_fresh_accumulator(eviction: WindowEviction) {
        use rand::RngExt;
        let units = 6;
        let mut rng = crate::seeded_rng(3);
        let mut window = SampleWindow::new(units);
        let mut acc = NormalEquations::new(units, 1).unwrap();
        let mut episode = EpisodeBuffer::default();
        let mut decision = 0u64;
        for refit in 1..=300u64 {
            while decision < refit * 40 {
                for _ in 0..rng.random_range(1..9) {
                    let state: Vec<f64> = (0..units)
                        .map(|_| rng.random::<f64>() * 2.0 - 1.0)
                        .collect();
                    if rng.random_bool(0.7) {
                        episode.push_sample(&state, decision);
                    }
                    episode.push_reward(-rng.random::<f64>());
                    decision += 1;
                }
                episode.finish_into(&mut window, RewardExtension::RepeatLast, 5, 0.9);
            }
            window.sync(&mut acc, decision, 300, eviction).unwrap();
            assert_eq!(window.pending(), 0);
            let oldest = window.decisions[window.head];
            assert!(
                oldest + 300 >= decision,
                "nothing older than the window is fitted"
            );
            if eviction == WindowEviction::Sample {
                assert!(window.head == 0 || window.decisions[window.head - 1] + 300 < decision);
            }
        }
        let mut fresh = NormalEquations::new(units, 1).unwrap();
        fresh
            .add_batch(
                &window.states[window.head * units..],
                &window.targets[window.head..],
            )
            .unwrap();
        assert_eq!(acc.samples(), fresh.samples());
        for i in 0..=units {
            for j in 0..=i {
                let (a, b) = (acc.gram(i, j), fresh.gram(i, j));
                assert!(
                    (a - b).abs() <= 1e-10 * b.abs().max(1.0),
                    "gram({i},{j}) {a} vs {b}"
                );
            }
            let (a, b) = (acc.cross(i, 0), fresh.cross(i, 0));
            assert!(
                (a - b).abs() <= 1e-10 * b.abs().max(1.0),
                "cross({i}) {a} vs {b}"
            );
        }
    }

    #[test]
    fn sample_eviction_keeps_the_accumulator_equal_to_the_window() {
        window_matches_a_fresh_accumulator(WindowEviction::Sample);
    }

    #[test]
    fn batch_eviction_keeps_the_accumulator_equal_to_the_window() {
        window_matches_a_fresh_accumulator(WindowEviction::Batch);
    }

    #[test]
    fn episode_buffer_labels_only_its_samples() {
        let mut ep = EpisodeBuffer::default();
        let mut window = SampleWindow::new(2);
        ep.push_reward(-1.0); // forced, not a sample
        ep.push_sample(&[0.5, -0.5], 1);
        ep.push_reward(-1.0);
        ep.push_reward(-1.0); // exploratory, not a sample
        ep.push_sample(&[0.25, 0.75], 3);
        ep.push_reward(0.0);
        ep.finish_into(&mut window, RewardExtension::Zero, 10, 1.0);
        assert_eq!(window.len(), 2);
        assert_eq!(window.targets, vec![-2.0, 0.0]);
        assert_eq!(window.states, vec![0.5, -0.5, 0.25, 0.75]);
        assert_eq!(window.decisions, vec![1, 3]);
        assert_eq!(ep.len(), 0);
        assert_eq!(ep.samples(), 0);
    }
}
