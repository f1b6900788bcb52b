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
#[non_exhaustive]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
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
/// (step 7 of the loop in the [module docs](crate::fitted_q)).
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
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct AbsorbingReward {
    /// After `Terminated { success: true }`.
    pub success: RewardExtension,
    /// After `Terminated { success: false }`.
    pub failure: RewardExtension,
    /// After `Truncated`.
    pub truncation: RewardExtension,
    /// Keeps this struct open to new fields: build it with `..` from a preset
    /// (`..Default::default()`), never field by field.
    #[cfg_attr(feature = "serde", serde(skip))]
    pub non_exhaustive: crate::NonExhaustive,
}

impl Default for AbsorbingReward {
    fn default() -> Self {
        AbsorbingReward {
            success: RewardExtension::Zero,
            failure: RewardExtension::RepeatLast,
            truncation: RewardExtension::RepeatLast,
            non_exhaustive: crate::NonExhaustive::default(),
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
/// # Errors
/// Before `out` is written: [`Error::DimensionMismatch`](crate::Error::DimensionMismatch)
/// (what = `"returns"`) unless `out` has one slot per reward,
/// [`Error::InvalidParameter`](crate::Error::InvalidParameter) for a discount outside
/// [0, 1] (or NaN), [`Error::NotFinite`](crate::Error::NotFinite) for a NaN or infinite
/// reward or [`RewardExtension::Constant`]. Finite rewards whose discounted sum
/// overflows give infinite returns: check them if that can happen.
///
/// ```
/// use resq::{fitted_q::h_step_returns, RewardExtension};
/// let mut out = [0.0; 3];
/// // Three steps of −1, then a crash: the −1 goes on for ever.
/// h_step_returns(&[-1.0, -1.0, -1.0], RewardExtension::RepeatLast, 4, 1.0, &mut out)?;
/// assert_eq!(out, [-5.0, -5.0, -5.0]);
/// // The same rewards ending at the goal (absorbing reward 0).
/// h_step_returns(&[-1.0, -1.0, 0.0], RewardExtension::Zero, 4, 1.0, &mut out)?;
/// assert_eq!(out, [-2.0, -1.0, 0.0]);
/// assert!(h_step_returns(&[-1.0], RewardExtension::Zero, 4, 2.0, &mut out[..1]).is_err());
/// # Ok::<(), resq::Error>(())
/// ```
pub fn h_step_returns(
    rewards: &[f64],
    extension: RewardExtension,
    horizon: usize,
    discount: f64,
    out: &mut [f64],
) -> crate::Result<()> {
    crate::error::check_len("returns", rewards.len(), out.len())?;
    if !(0.0..=1.0).contains(&discount) {
        return Err(crate::Error::InvalidParameter {
            name: "discount",
            value: discount.to_string(),
            expected: "in [0, 1]",
        });
    }
    crate::error::check_finite("rewards", rewards)?;
    if let RewardExtension::Constant(r) = extension {
        crate::error::check_finite("extension (constant reward)", &[r])?;
    }
    let Some(&last) = rewards.last() else {
        return Ok(());
    };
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
    Ok(())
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
    ///
    /// # Errors
    /// [`Error::NotFinite`](crate::Error::NotFinite) if a return overflows (finite rewards whose sum over the
    /// horizon does not fit in f64); the episode's samples are then dropped, `window` is
    /// unchanged.
    pub(crate) fn finish_into(
        &mut self,
        window: &mut SampleWindow,
        extension: RewardExtension,
        horizon: usize,
        discount: f64,
    ) -> Result<()> {
        self.targets.resize(self.rewards.len(), 0.0);
        let labelled = h_step_returns(
            &self.rewards,
            extension,
            horizon,
            discount,
            &mut self.targets,
        );
        if let Err(e) = labelled.and_then(|()| crate::error::check_finite(
            "h-step returns (the episode's rewards overflow when summed over the horizon; index = episode step)",
            &self.targets,
        )) {
            self.clear();
            return Err(e);
        }
        let units = window.units;
        for (i, (&step, &decision)) in self.steps.iter().zip(&self.decisions).enumerate() {
            let state = &self.states[i * units..(i + 1) * units];
            window.push(state, self.targets[step], decision);
        }
        self.clear();
        Ok(())
    }
}

/// How samples leave the sliding window of a [`FittedQ`](crate::FittedQ) agent.
///
/// ```
/// assert_eq!(resq::WindowEviction::default(), resq::WindowEviction::Sample);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub enum WindowEviction {
    /// Each sample leaves exactly `window` decisions after it was made: refits use the
    /// samples of precisely the last `window` decisions. The default: the paper's window.
    ///
    /// The accumulated samples are grouped in *eviction bins* of `retrain_every`
    /// decisions, aligned so that each refit of the schedule evicts whole bins, and each
    /// bin's sums are kept: a scheduled refit then removes the expired samples in
    /// O(n²) per bin instead of a rank-k product (k ≈ `retrain_every`), which halves its
    /// cost. Memory: 8(n+1)² bytes per bin (≈ 1.3 MB at n = 400; 34 bins, 43.8 MB measured, for the
    /// paper's window; see [`FittedQ::kept_sums_bytes`](crate::FittedQ::kept_sums_bytes)). The bins are kept only while there are at most
    /// [`MAX_WINDOW_BATCHES`](crate::fitted_q::MAX_WINDOW_BATCHES) of them and they take no
    /// more memory than the window's own samples (4n bytes each); otherwise, and for
    /// refits off the schedule, the expired samples are removed by a rank-k product, as
    /// with [`SampleLowMemory`](Self::SampleLowMemory). Same window, same samples either way;
    /// only the rounding differs.
    #[default]
    Sample,
    /// Samples leave in the batches they were added in (one batch per refit), once the
    /// batch's oldest sample is more than `window` decisions old. Refits then use the
    /// samples of the last `window − retrain_every − episode length` to `window`
    /// decisions. Each batch's sums are kept (≈ 1.3 MB at n = 400) so removing it costs
    /// O(n²) and leaves no rounding residue beyond ε². The cost of a scheduled refit with
    /// `Sample`, for any refit timing.
    Batch,
    /// The same exact window as [`Sample`](Self::Sample), without the bins' memory: every
    /// refit removes the expired samples by a rank-k product (k ≈ `retrain_every`), about
    /// twice the cost of a scheduled refit with `Sample`.
    SampleLowMemory,
}

/// Accumulated rows (`sums.rows()` of them) whose sums are kept, so that they leave the
/// accumulator in O(n²).
#[derive(Debug, Clone)]
struct Group {
    /// The eviction bin ([`Removal::Bins`]) or the refit ([`Removal::Batches`]).
    key: u64,
    sums: BatchSums,
}

/// How accumulated samples leave the accumulator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Removal {
    /// Each expired sample by a rank-k product.
    Rows,
    /// Exact window, sums kept per eviction bin: sample `d` is in bin
    /// `(d + offset) / width`, and a refit at a multiple of `width` evicts whole bins.
    Bins { width: u64, offset: u64 },
    /// Whole refit batches, once their oldest sample has expired.
    Batches,
}

impl Removal {
    fn new(eviction: WindowEviction, units: usize, window: u64, retrain_every: u64) -> Self {
        match eviction {
            WindowEviction::Batch => Removal::Batches,
            WindowEviction::SampleLowMemory => Removal::Rows,
            WindowEviction::Sample => {
                let bins = window.div_ceil(retrain_every).saturating_add(1);
                let m = units as u128 + 1;
                let bin_bytes = 8 * m * m;
                let sample_bytes = 4 * units as u128 * u128::from(window);
                if retrain_every <= window
                    && bins <= super::MAX_WINDOW_BATCHES
                    && u128::from(bins) * bin_bytes <= sample_bytes
                {
                    Removal::Bins {
                        width: retrain_every,
                        offset: window % retrain_every,
                    }
                } else {
                    Removal::Rows
                }
            }
        }
    }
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
    removal: Removal,
    /// With kept sums (bins or batches): the accumulated rows, group by group, oldest
    /// first; together exactly rows `head..accumulated`.
    groups: VecDeque<Group>,
    /// Refits so far ([`Removal::Batches`] keys).
    syncs: u64,
    /// Accumulated rows removed by a rank-k product so far (the costly way).
    pub(crate) rows_removed_by_product: u64,
}

impl SampleWindow {
    pub(crate) fn new(
        units: usize,
        eviction: WindowEviction,
        window: u64,
        retrain_every: u64,
    ) -> Self {
        SampleWindow {
            units,
            states: Vec::new(),
            targets: Vec::new(),
            decisions: Vec::new(),
            head: 0,
            accumulated: 0,
            removal: Removal::new(eviction, units, window, retrain_every),
            groups: VecDeque::new(),
            syncs: 0,
            rows_removed_by_product: 0,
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

    /// Memory of the kept sums (bins or batches), in bytes.
    pub(crate) fn kept_sums_bytes(&self) -> usize {
        self.groups.iter().map(|g| g.sums.bytes()).sum()
    }

    fn rows(&self, rows: std::ops::Range<usize>) -> (&[f32], &[f64]) {
        (
            &self.states[rows.start * self.units..rows.end * self.units],
            &self.targets[rows],
        )
    }

    /// Brings `acc` up to date for a refit at decision `now`: samples older than the
    /// window are removed (or just dropped if they were never added), pending ones added.
    pub(crate) fn sync(&mut self, acc: &mut NormalEquations, now: u64, window: u64) -> Result<()> {
        let oldest_kept = now.saturating_sub(window);
        match self.removal {
            Removal::Batches => self.evict_batches(acc, oldest_kept)?,
            Removal::Rows | Removal::Bins { .. } => self.evict_samples(acc, oldest_kept)?,
        }
        self.syncs += 1;
        self.add_pending(acc)?;
        self.compact();
        Ok(())
    }

    /// Folds the pending rows into `acc` (and into their groups, when sums are kept).
    fn add_pending(&mut self, acc: &mut NormalEquations) -> Result<()> {
        let end = self.targets.len();
        if self.accumulated == end {
            return Ok(());
        }
        if self.removal == Removal::Rows {
            let (states, targets) = self.pending_rows();
            acc.add_batch(states, targets)?;
            self.accumulated = end;
            return Ok(());
        }
        while self.accumulated < end {
            let start = self.accumulated;
            let key = self.group_key(self.decisions[start]);
            let run = self.decisions[start..end].partition_point(|&d| self.group_key(d) == key);
            let (states, targets) = self.rows(start..start + run);
            let sums = acc.batch_sums(states, targets)?;
            match self.groups.back_mut() {
                Some(group) if group.key == key => {
                    acc.fold_through_kept(&mut group.sums, &sums, 1.0)?;
                }
                _ => {
                    acc.add_sums(&sums)?;
                    self.groups.push_back(Group { key, sums });
                }
            }
            self.accumulated = start + run;
        }
        Ok(())
    }

    fn group_key(&self, decision: u64) -> u64 {
        match self.removal {
            Removal::Bins { width, offset } => decision.saturating_add(offset) / width,
            Removal::Batches => self.syncs,
            Removal::Rows => 0,
        }
    }

    fn evict_samples(&mut self, acc: &mut NormalEquations, oldest_kept: u64) -> Result<()> {
        // Whole bins first, from their kept sums.
        while let Some(group) = self.groups.front() {
            if self.decisions[self.head + group.sums.rows() - 1] >= oldest_kept {
                break;
            }
            acc.remove_sums(&group.sums)?;
            self.head += group.sums.rows();
            self.groups.pop_front();
        }
        let live = &self.decisions[self.head..];
        let expired = live.partition_point(|&d| d < oldest_kept);
        let expired_added = expired.min(self.accumulated - self.head);
        if expired_added > 0 {
            let rows = self.head..self.head + expired_added;
            let states = &self.states[rows.start * self.units..rows.end * self.units];
            let targets = &self.targets[rows];
            match self.groups.front_mut() {
                // A refit off the schedule: part of the oldest bin has expired.
                Some(group) => {
                    let sums = acc.batch_sums(states, targets)?;
                    acc.fold_through_kept(&mut group.sums, &sums, -1.0)?;
                }
                None => acc.remove_batch(states, targets)?,
            }
            self.rows_removed_by_product += expired_added as u64;
        }
        self.head += expired;
        self.accumulated = self.accumulated.max(self.head);
        Ok(())
    }

    fn evict_batches(&mut self, acc: &mut NormalEquations, oldest_kept: u64) -> Result<()> {
        while let Some(batch) = self.groups.front() {
            if self.decisions[self.head] >= oldest_kept {
                break;
            }
            acc.remove_sums(&batch.sums)?;
            self.head += batch.sums.rows();
            self.groups.pop_front();
        }
        // Pending samples can only have expired when no batch is left (batches are
        // older than pending samples): drop them unfitted.
        let pending = &self.decisions[self.accumulated..];
        let expired = pending.partition_point(|&d| d < oldest_kept);
        if expired > 0 {
            debug_assert!(self.groups.is_empty() && self.head == self.accumulated);
            self.head += expired;
            self.accumulated = self.head;
        }
        Ok(())
    }

    /// Hands every pending row to `absorb`, in order, then drops all samples (an online
    /// critic keeps no window). The rows are dropped even if `absorb` fails.
    pub(crate) fn drain_pending(
        &mut self,
        mut absorb: impl FnMut(&[f32], f64) -> Result<()>,
    ) -> Result<()> {
        let end = self.targets.len();
        let result = (self.accumulated..end).try_for_each(|i| {
            absorb(
                &self.states[i * self.units..(i + 1) * self.units],
                self.targets[i],
            )
        });
        self.head = end;
        self.accumulated = end;
        self.compact();
        result
    }

    /// Rebuilds `acc` from the live samples alone: bounds the rounding drift that removals
    /// by rank-k products leave (the product of the removed rows does not round like the
    /// products they were added in). Kept sums (bins, batches) cancel to ε² when they
    /// leave, so with them there is nothing to rebuild.
    pub(crate) fn rebuild(&mut self, acc: &mut NormalEquations) -> Result<()> {
        if self.removal != Removal::Rows {
            return Ok(());
        }
        acc.clear();
        if self.len() > 0 {
            let (states, targets) = self.rows(self.head..self.targets.len());
            acc.add_batch(states, targets)?;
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
        h_step_returns(rewards, ext, h, gamma, &mut out).unwrap();
        out
    }

    #[test]
    fn bad_returns_input_is_an_error_and_writes_nothing() {
        use crate::Error;
        let mut out = [7.0; 2];
        let ext = RewardExtension::Zero;
        assert!(matches!(
            h_step_returns(&[-1.0; 3], ext, 4, 1.0, &mut out),
            Err(Error::DimensionMismatch {
                what: "returns",
                expected: 3,
                found: 2
            })
        ));
        for discount in [2.0, -0.1, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                h_step_returns(&[-1.0; 2], ext, 4, discount, &mut out),
                Err(Error::InvalidParameter {
                    name: "discount",
                    ..
                })
            ));
        }
        assert!(matches!(
            h_step_returns(&[-1.0, f64::NAN], ext, 4, 1.0, &mut out),
            Err(Error::NotFinite {
                what: "rewards",
                index: 1
            })
        ));
        for constant in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(matches!(
                h_step_returns(
                    &[1.0, 2.0],
                    RewardExtension::Constant(constant),
                    3,
                    0.9,
                    &mut out
                ),
                Err(Error::NotFinite {
                    what: "extension (constant reward)",
                    index: 0
                })
            ));
        }
        assert_eq!(out, [7.0; 2]);
        // The ends of the range are valid.
        assert_eq!(returns(&[-1.0, -1.0], ext, 4, 0.0), vec![-1.0, -1.0]);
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
            ..AbsorbingReward::default()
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

    /// Feeds random labelled episodes through a window for many refits (every 40
    /// decisions, or at irregular times when `irregular`) and checks the accumulator
    /// against a fresh one built from the live samples only. Returns the window.
    fn window_matches_a_fresh_accumulator(
        eviction: WindowEviction,
        irregular: bool,
        rebuild_every: u64,
    ) -> SampleWindow {
        use rand::RngExt;
        let (units, window_len, retrain_every) = (6, 300, 40);
        let mut rng = crate::seeded_rng(3);
        let mut window = SampleWindow::new(units, eviction, window_len, retrain_every);
        let mut acc = NormalEquations::new(units, 1).unwrap();
        let mut episode = EpisodeBuffer::default();
        let mut decision = 0u64;
        let mut next_refit = retrain_every;
        let mut episode_left = rng.random_range(1..9);
        for refit in 1..=300u64 {
            // Refits come at exactly `next_refit`, mid-episode as in the agent.
            while decision < next_refit {
                let state: Vec<f64> = (0..units)
                    .map(|_| rng.random::<f64>() * 2.0 - 1.0)
                    .collect();
                if rng.random_bool(0.7) {
                    episode.push_sample(&state, decision);
                }
                episode.push_reward(-rng.random::<f64>());
                decision += 1;
                episode_left -= 1;
                if episode_left == 0 {
                    episode
                        .finish_into(&mut window, RewardExtension::RepeatLast, 5, 0.9)
                        .unwrap();
                    episode_left = rng.random_range(1..9);
                }
            }
            next_refit += if irregular {
                rng.random_range(1..90)
            } else {
                retrain_every
            };
            window.sync(&mut acc, decision, window_len).unwrap();
            if rebuild_every > 0 && refit % rebuild_every == 0 {
                window.rebuild(&mut acc).unwrap();
            }
            assert_eq!(window.pending(), 0);
            let oldest = window.decisions[window.head];
            assert!(
                oldest + window_len >= decision,
                "nothing older than the window is fitted"
            );
            if eviction != WindowEviction::Batch {
                assert!(
                    window.head == 0 || window.decisions[window.head - 1] + window_len < decision,
                    "every sample of the window is fitted"
                );
            }
            if window.removal != Removal::Rows {
                let grouped: usize = window.groups.iter().map(|g| g.sums.rows()).sum();
                assert_eq!(grouped, window.accumulated - window.head);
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
        crate::readout::tests::assert_sums_close(&acc, &fresh, 1e-10);
        window
    }

    #[test]
    fn sample_eviction_on_schedule_removes_whole_bins_only() {
        let window = window_matches_a_fresh_accumulator(WindowEviction::Sample, false, 0);
        assert!(matches!(
            window.removal,
            Removal::Bins {
                width: 40,
                offset: 20
            }
        ));
        assert_eq!(window.rows_removed_by_product, 0);
    }

    #[test]
    fn sample_eviction_off_schedule_removes_partial_bins_by_product() {
        let window = window_matches_a_fresh_accumulator(WindowEviction::Sample, true, 0);
        assert!(window.rows_removed_by_product > 0);
    }

    #[test]
    fn low_memory_sample_eviction_keeps_the_accumulator_equal_to_the_window() {
        for irregular in [false, true] {
            let window =
                window_matches_a_fresh_accumulator(WindowEviction::SampleLowMemory, irregular, 7);
            assert!(window.groups.is_empty() && window.rows_removed_by_product > 0);
        }
    }

    #[test]
    fn batch_eviction_keeps_the_accumulator_equal_to_the_window() {
        for irregular in [false, true] {
            window_matches_a_fresh_accumulator(WindowEviction::Batch, irregular, 7);
        }
    }

    #[test]
    fn bins_are_kept_only_while_they_fit() {
        let paper = Removal::new(WindowEviction::Sample, 400, 50_000, 1_500);
        assert_eq!(
            paper,
            Removal::Bins {
                width: 1_500,
                offset: 500
            }
        );
        // At n = 2 000, 35 bins of 8·2 001² bytes (1.1 GB) would outweigh 50 000 samples
        // of 4·2 000 bytes (400 MB): no bins.
        assert_eq!(
            Removal::new(WindowEviction::Sample, 2_000, 50_000, 1_500),
            Removal::Rows
        );
        // More than 256 bins, or a retrain interval longer than the window: no bins.
        assert_eq!(
            Removal::new(WindowEviction::Sample, 10, 50_000, 100),
            Removal::Rows
        );
        assert_eq!(
            Removal::new(WindowEviction::Sample, 10, 1_000, u64::MAX),
            Removal::Rows
        );
    }

    #[test]
    fn episode_buffer_labels_only_its_samples() {
        let mut ep = EpisodeBuffer::default();
        let mut window = SampleWindow::new(2, WindowEviction::Sample, 10, 5);
        ep.push_reward(-1.0); // forced, not a sample
        ep.push_sample(&[0.5, -0.5], 1);
        ep.push_reward(-1.0);
        ep.push_reward(-1.0); // exploratory, not a sample
        ep.push_sample(&[0.25, 0.75], 3);
        ep.push_reward(0.0);
        ep.finish_into(&mut window, RewardExtension::Zero, 10, 1.0)
            .unwrap();
        assert_eq!(window.len(), 2);
        assert_eq!(window.targets, vec![-2.0, 0.0]);
        assert_eq!(window.states, vec![0.5, -0.5, 0.25, 0.75]);
        assert_eq!(window.decisions, vec![1, 3]);
        assert_eq!(ep.len(), 0);
        assert_eq!(ep.samples(), 0);
    }
}
