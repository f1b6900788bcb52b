//! The exploration schedule: ε as a piecewise-constant function of the decision count.

use crate::{Error, Result};

/// A piecewise-constant ε schedule over decisions.
///
/// `values[i]` is used for decisions `k < switches[i]` (and `k ≥ switches[i-1]`); after
/// the last switch point the last value stays in force. The paper's schedule
/// ([`EpsilonSchedule::paper`]) uses ε = 0.9 for the first 40 000 decisions, 0.8 until
/// 140 000, …, and 0.01 from 310 000 on.
///
/// ```
/// use resq::EpsilonSchedule;
/// let s = EpsilonSchedule::new(vec![0.5, 0.1], vec![100, 200]).unwrap();
/// assert_eq!(s.epsilon(0), 0.5);
/// assert_eq!(s.epsilon(99), 0.5);
/// assert_eq!(s.epsilon(100), 0.1);
/// assert_eq!(s.epsilon(10_000), 0.1);
/// ```
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(try_from = "ScheduleData"))]
pub struct EpsilonSchedule {
    values: Vec<f64>,
    switches: Vec<u64>,
}

#[cfg(feature = "serde")]
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct ScheduleData {
    values: Vec<f64>,
    switches: Vec<u64>,
}

#[cfg(feature = "serde")]
impl TryFrom<ScheduleData> for EpsilonSchedule {
    type Error = Error;
    fn try_from(d: ScheduleData) -> Result<Self> {
        EpsilonSchedule::new(d.values, d.switches)
            .map_err(|e| crate::io::rejected("epsilon schedule", e))
    }
}

impl EpsilonSchedule {
    /// A schedule from its values and the decision counts at which each value ends.
    ///
    /// # Errors
    ///
    /// [`Error::DimensionMismatch`] if the two lengths differ, [`Error::InvalidParameter`]
    /// if there are no values, a value is outside `[0, 1]`, or the switch points are not
    /// strictly increasing.
    ///
    /// ```
    /// assert!(resq::EpsilonSchedule::new(vec![0.5], vec![10]).is_ok());
    /// assert!(resq::EpsilonSchedule::new(vec![1.5], vec![10]).is_err());
    /// ```
    pub fn new(values: Vec<f64>, switches: Vec<u64>) -> Result<Self> {
        if values.is_empty() {
            return Err(Error::InvalidParameter {
                name: "epsilon.values",
                value: "[]".into(),
                expected: "at least one value",
            });
        }
        crate::error::check_len("epsilon.switches", values.len(), switches.len())?;
        if let Some(&bad) = values.iter().find(|v| !(0.0..=1.0).contains(*v)) {
            return Err(Error::InvalidParameter {
                name: "epsilon.values",
                value: bad.to_string(),
                expected: "every value in [0, 1]",
            });
        }
        if let Some(w) = switches.windows(2).find(|w| w[0] >= w[1]) {
            return Err(Error::InvalidParameter {
                name: "epsilon.switches",
                value: format!("{} then {}", w[0], w[1]),
                expected: "strictly increasing decision counts",
            });
        }
        Ok(EpsilonSchedule { values, switches })
    }

    /// A constant ε.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] unless `epsilon ∈ [0, 1]`.
    ///
    /// ```
    /// assert_eq!(resq::EpsilonSchedule::constant(0.2).unwrap().epsilon(5), 0.2);
    /// ```
    pub fn constant(epsilon: f64) -> Result<Self> {
        Self::new(vec![epsilon], vec![u64::MAX])
    }

    /// The paper's schedule (§3.2): ε = [0.9, 0.8, 0.6, 0.5, 0.4, 0.3, 0.1, 0.01] ending at
    /// [40, 140, 190, 220, 240, 260, 310, 330]·10³ decisions.
    ///
    /// ```
    /// let s = resq::EpsilonSchedule::paper();
    /// assert_eq!(s.epsilon(39_999), 0.9);
    /// assert_eq!(s.epsilon(40_000), 0.8);
    /// assert_eq!(s.epsilon(329_999), 0.01);
    /// ```
    pub fn paper() -> Self {
        let values = vec![0.9, 0.8, 0.6, 0.5, 0.4, 0.3, 0.1, 0.01];
        let switches = [40, 140, 190, 220, 240, 260, 310, 330]
            .map(|k| k * 1000)
            .to_vec();
        Self::new(values, switches).expect("the paper's schedule is valid")
    }

    /// ε at decision `k` (counting from 0, forced decisions included).
    ///
    /// ```
    /// assert_eq!(resq::EpsilonSchedule::paper().epsilon(1_000_000), 0.01);
    /// ```
    pub fn epsilon(&self, decision: u64) -> f64 {
        let phase = self.switches.partition_point(|&s| s <= decision);
        self.values[phase.min(self.values.len() - 1)]
    }

    /// The values, one per phase.
    ///
    /// ```
    /// assert_eq!(resq::EpsilonSchedule::paper().values().len(), 8);
    /// ```
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// The decision counts at which each phase ends.
    ///
    /// ```
    /// assert_eq!(resq::EpsilonSchedule::paper().switches()[0], 40_000);
    /// ```
    pub fn switches(&self) -> &[u64] {
        &self.switches
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boundaries_switch_exactly_at_the_switch_point() {
        let s = EpsilonSchedule::paper();
        let expect = [
            (0, 0.9),
            (39_999, 0.9),
            (40_000, 0.8),
            (139_999, 0.8),
            (140_000, 0.6),
            (189_999, 0.6),
            (190_000, 0.5),
            (220_000, 0.4),
            (240_000, 0.3),
            (260_000, 0.1),
            (309_999, 0.1),
            (310_000, 0.01),
            (330_000, 0.01),
            (u64::MAX, 0.01),
        ];
        for (k, eps) in expect {
            assert_eq!(s.epsilon(k), eps, "decision {k}");
        }
    }

    #[test]
    fn invalid_schedules_are_rejected_with_their_reason() {
        assert!(matches!(
            EpsilonSchedule::new(vec![], vec![]),
            Err(Error::InvalidParameter {
                name: "epsilon.values",
                ..
            })
        ));
        assert!(matches!(
            EpsilonSchedule::new(vec![0.1, 0.2], vec![5]),
            Err(Error::DimensionMismatch {
                expected: 2,
                found: 1,
                ..
            })
        ));
        assert!(matches!(
            EpsilonSchedule::new(vec![0.1, -0.2], vec![5, 6]),
            Err(Error::InvalidParameter {
                name: "epsilon.values",
                ..
            })
        ));
        assert!(matches!(
            EpsilonSchedule::new(vec![0.1, f64::NAN], vec![5, 6]),
            Err(Error::InvalidParameter {
                name: "epsilon.values",
                ..
            })
        ));
        assert!(matches!(
            EpsilonSchedule::new(vec![0.1, 0.2], vec![6, 6]),
            Err(Error::InvalidParameter {
                name: "epsilon.switches",
                ..
            })
        ));
    }
}
