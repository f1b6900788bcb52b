//! [`Topology`]: the structure of the recurrent matrix W.

use super::{SpectralMethod, measure_radius};
use crate::init::{Csr, Stream, SubStreams};
use crate::{Error, Result};
use rand_distr::{Distribution, StandardNormal};

/// The structure of W. The default keeps the random sparse reservoir (every existing
/// config builds bit for bit as before); the others are the minimum-complexity
/// reservoirs of Rodan & Tiňo and an orthogonal W.
///
/// | variant | W | ρ(W) | non-zeros per row | what the config's `spectral_radius`, `density`, `weights` do |
/// |---|---|---|---|---|
/// | `RandomSparse` | random pattern of density `density`, values from `weights`, rescaled | `spectral_radius` (measured, then rescaled) | ≈ density · n | as documented on [`ReservoirConfig`](super::ReservoirConfig) |
/// | `Orthogonal` | `spectral_radius · Q`, Q from the QR factorization of an n × n standard Gaussian matrix (Q's columns sign-fixed so diag(R) > 0: Haar-distributed) | `spectral_radius` exactly (all eigenvalues on that circle) | n (dense) | `spectral_radius` scales; the others are ignored |
/// | `SimpleCycle { weight }` | `W[i+1][i] = W[0][n−1] = weight`: a ring | `|weight|` exactly | 1 | ignored: W is deterministic given `weight` |
/// | `CycleWithJumps { cycle_weight, jump_weight, jump }` | the ring with `cycle_weight`, plus bidirectional jumps `k ↔ k + jump` for k = 0, jump, 2·jump, … (and `n − jump ↔ 0` when jump divides n) with `jump_weight` | measured (dense eigenvalues up to 1 000 units, else `spectral`) | 1 to 3 | ignored |
/// | `DelayLine { weight }` | `W[i+1][i] = weight`: a chain | 0 (nilpotent) | 1 (row 0 empty) | ignored |
///
/// The three deterministic topologies are those of Rodan & Tiňo, "Minimum complexity
/// echo state network" (IEEE TNN 22, 2011: simple cycle, delay line) and "Simple
/// deterministically constructed cycle reservoirs with regular jumps" (Neural
/// Computation 24, 2012). Their input weights all have one magnitude v and a sign
/// pattern that the papers either draw at random or read from the digits of π; resq draws
/// the signs from the config's seeded input stream: set `input_weights` to
/// `Discrete { values: [−v, v], probabilities: [½, ½] }` for the papers' input layer.
///
/// Products: the cycle and the delay line have one non-zero per row and one magnitude,
/// so the step runs them on the sign-table layout (`WeightLayout::SignedSparse`, O(n)
/// loads per step, no multiplications); the cycle with jumps has two magnitudes and runs
/// on the f32 CSR layout (O(nnz) ≤ 3n); the orthogonal W is dense (O(n²)).
///
/// ```
/// use resq::reservoir::{Topology, WeightLayout};
/// use resq::{Activation, ReservoirConfig};
/// let config = ReservoirConfig {
///     units: 6,
///     inputs: 1,
///     topology: Topology::SimpleCycle { weight: 0.5 },
///     ..ReservoirConfig::paper()
/// };
/// let ring = config.build(&mut resq::seeded_rng(0))?;
/// assert_eq!(ring.spectral_radius(), 0.5);
/// assert_eq!(ring.layout(), WeightLayout::SignedSparse);
/// let w = ring.weights_dense()?;
/// assert_eq!((w[6 + 0], w[0 * 6 + 5]), (0.5, 0.5)); // unit 0 feeds 1; unit 5 feeds 0
/// # Ok::<(), resq::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub enum Topology {
    /// Random sparse W rescaled to the target spectral radius (the paper's reservoir).
    #[default]
    RandomSparse,
    /// `spectral_radius` times a random orthogonal matrix.
    Orthogonal,
    /// A ring: unit i feeds unit i + 1 (mod n) with `weight`.
    SimpleCycle {
        /// The ring's weight r (ρ(W) = |r|).
        weight: f64,
    },
    /// A ring with `cycle_weight` plus regular bidirectional jumps with `jump_weight`.
    CycleWithJumps {
        /// The ring's weight r_c.
        cycle_weight: f64,
        /// The jumps' weight r_j.
        jump_weight: f64,
        /// The jump size ℓ, in [2, n / 2].
        jump: usize,
    },
    /// A chain: unit i feeds unit i + 1 with `weight`; unit 0 is fed only by the input.
    DelayLine {
        /// The chain's weight r.
        weight: f64,
    },
}

impl Topology {
    /// Checks the variant's parameters for `units` units.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `topology.weight`, `topology.cycle_weight`,
    /// `topology.jump_weight` (finite, non-zero) or `topology.jump` (in [2, units / 2]).
    ///
    /// ```
    /// use resq::reservoir::Topology;
    /// let jumps = Topology::CycleWithJumps { cycle_weight: 0.7, jump_weight: 0.3, jump: 5 };
    /// assert!(jumps.validate(100).is_ok());
    /// assert!(jumps.validate(8).is_err()); // a jump of 5 needs n ≥ 10
    /// ```
    pub fn validate(&self, units: usize) -> Result<()> {
        let weight = |name, w: f64| {
            if w.is_finite() && w != 0.0 {
                Ok(())
            } else {
                Err(Error::InvalidParameter {
                    name,
                    value: w.to_string(),
                    expected: "finite and non-zero",
                })
            }
        };
        match *self {
            Topology::RandomSparse | Topology::Orthogonal => Ok(()),
            Topology::SimpleCycle { weight: w } | Topology::DelayLine { weight: w } => {
                weight("topology.weight", w)
            }
            Topology::CycleWithJumps {
                cycle_weight,
                jump_weight,
                jump,
            } => {
                weight("topology.cycle_weight", cycle_weight)?;
                weight("topology.jump_weight", jump_weight)?;
                if jump < 2 || jump > units / 2 {
                    return Err(Error::InvalidParameter {
                        name: "topology.jump",
                        value: format!("{jump} with {units} units"),
                        expected: "in [2, units / 2]",
                    });
                }
                Ok(())
            }
        }
    }

    /// Whether W is rescaled to the config's `spectral_radius` (random and orthogonal);
    /// the deterministic topologies fix ρ(W) through their weights.
    #[cfg(feature = "serde")]
    pub(crate) fn follows_spectral_radius(&self) -> bool {
        matches!(self, Topology::RandomSparse | Topology::Orthogonal)
    }

    /// W and ρ(W) for every topology except [`RandomSparse`](Self::RandomSparse)
    /// (`None`: the caller draws it).
    pub(crate) fn build(
        &self,
        n: usize,
        target_radius: f64,
        streams: &SubStreams,
        method: SpectralMethod,
    ) -> Result<Option<(Csr, f64)>> {
        let ring = |r: f64| (0..n).map(move |i| ((i + 1) % n, i, r));
        let built = match *self {
            Topology::RandomSparse => return Ok(None),
            Topology::Orthogonal => {
                let q = orthogonal(n, streams);
                let entries = (0..n * n)
                    .map(|k| (k / n, k % n, target_radius * q[k]))
                    .filter(|e| e.2 != 0.0);
                (from_entries(n, entries), target_radius)
            }
            Topology::SimpleCycle { weight } => (from_entries(n, ring(weight)), weight.abs()),
            Topology::DelayLine { weight } => {
                let chain = (0..n.saturating_sub(1)).map(|i| (i + 1, i, weight));
                (from_entries(n, chain), 0.0)
            }
            Topology::CycleWithJumps {
                cycle_weight,
                jump_weight,
                jump,
            } => {
                let mut jumps: Vec<(usize, usize)> = (0..n)
                    .step_by(jump)
                    .filter(|k| k + jump < n)
                    .map(|k| (k, k + jump))
                    .collect();
                if n.is_multiple_of(jump) && n - jump != jump {
                    jumps.push((0, n - jump));
                }
                let both_ways = jumps
                    .into_iter()
                    .flat_map(|(a, b)| [(a, b, jump_weight), (b, a, jump_weight)]);
                let w = from_entries(n, ring(cycle_weight).chain(both_ways));
                // Its eigenvalues crowd a circle, where restarted Arnoldi converges
                // slowly: the dense solver up to a size where it is cheap.
                let rho = if n <= DENSE_RADIUS_UNITS {
                    crate::spectral::dense_radius(n, &w.to_dense()?, 0.0)?
                } else {
                    measure_radius(&w, 0.0, method)?
                };
                (w, rho)
            }
        };
        Ok(Some(built))
    }
}

/// Up to this many units the cycle with jumps' radius comes from the dense eigenvalue
/// solver (O(n³), ≈ 0.1 s at 1 000 units).
const DENSE_RADIUS_UNITS: usize = 1_000;

/// A Haar-random orthogonal n × n matrix, row-major: Q of the QR factorization of a
/// standard Gaussian matrix (drawn column by column from the `Values` stream), each
/// column multiplied by the sign of R's diagonal entry (Mezzadri 2007).
fn orthogonal(n: usize, streams: &SubStreams) -> Vec<f64> {
    let mut rng = streams.stream(Stream::Values);
    let mut gaussian = faer::Mat::<f64>::zeros(n, n);
    for j in 0..n {
        for i in 0..n {
            gaussian[(i, j)] = StandardNormal.sample(&mut rng);
        }
    }
    let qr = gaussian.qr();
    let (q, r) = (qr.compute_Q(), qr.R());
    let mut out = vec![0.0; n * n];
    for j in 0..n {
        let sign = if r[(j, j)] < 0.0 { -1.0 } else { 1.0 };
        for i in 0..n {
            out[i * n + j] = sign * q[(i, j)];
        }
    }
    out
}

/// An n × n CSR from (row, column, value) entries (any order, no duplicates).
fn from_entries(n: usize, entries: impl Iterator<Item = (usize, usize, f64)>) -> Csr {
    let mut entries: Vec<(usize, usize, f64)> = entries.collect();
    entries.sort_by_key(|&(r, c, _)| (r, c));
    let mut row_ptr = vec![0; n + 1];
    for &(r, _, _) in &entries {
        row_ptr[r + 1] += 1;
    }
    for r in 0..n {
        row_ptr[r + 1] += row_ptr[r];
    }
    Csr {
        rows: n,
        cols: n,
        row_ptr,
        col_idx: entries.iter().map(|&(_, c, _)| c as u32).collect(),
        values: entries.iter().map(|&(_, _, v)| v).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reservoir::WeightLayout;
    use crate::{Activation, ReservoirConfig};

    fn build(units: usize, topology: Topology) -> crate::Reservoir {
        ReservoirConfig {
            units,
            inputs: 1,
            leak_rate: 1.0,
            topology,
            ..ReservoirConfig::paper()
        }
        .build(&mut crate::seeded_rng(9))
        .unwrap()
    }

    /// Dense row-major from hand-written (row, column, value) lists.
    fn dense(n: usize, entries: &[(usize, usize, f64)]) -> Vec<f64> {
        let mut w = vec![0.0; n * n];
        for &(r, c, v) in entries {
            w[r * n + c] = v;
        }
        w
    }

    #[test]
    fn simple_cycle_is_the_hand_written_ring_with_radius_its_weight() {
        let r = build(4, Topology::SimpleCycle { weight: 0.8 });
        let expected = dense(4, &[(1, 0, 0.8), (2, 1, 0.8), (3, 2, 0.8), (0, 3, 0.8)]);
        assert_eq!(r.weights_dense().unwrap(), expected);
        assert_eq!(r.spectral_radius(), 0.8);
        // Independent check: the dense eigenvalue solver.
        let dense_rho = crate::spectral::dense_radius(4, &expected, 0.0).unwrap();
        assert!((dense_rho - 0.8).abs() < 1e-12, "{dense_rho}");
        assert_eq!(r.layout(), WeightLayout::SignedSparse);
    }

    #[test]
    fn delay_line_is_the_hand_written_chain_and_nilpotent() {
        let r = build(4, Topology::DelayLine { weight: 0.5 });
        let expected = dense(4, &[(1, 0, 0.5), (2, 1, 0.5), (3, 2, 0.5)]);
        assert_eq!(r.weights_dense().unwrap(), expected);
        assert_eq!(r.spectral_radius(), 0.0);
        // W⁴ = 0: a signal entering unit 0 leaves the chain after 4 steps.
        let mut v = vec![1.0, 0.0, 0.0, 0.0];
        for _ in 0..4 {
            let mut next = vec![0.0; 4];
            r.weights().mul_vec(&v, &mut next);
            v = next;
        }
        assert_eq!(v, vec![0.0; 4]);
        assert_eq!(r.layout(), WeightLayout::SignedSparse);
    }

    #[test]
    fn cycle_with_jumps_is_the_hand_written_matrix() {
        // n = 8, ℓ = 2: jumps 0↔2, 2↔4, 4↔6 and (ℓ divides n) 6↔0.
        let (rc, rj) = (0.7, 0.2);
        let r = build(
            8,
            Topology::CycleWithJumps {
                cycle_weight: rc,
                jump_weight: rj,
                jump: 2,
            },
        );
        let mut entries: Vec<(usize, usize, f64)> = (0..8).map(|i| ((i + 1) % 8, i, rc)).collect();
        for (a, b) in [(0, 2), (2, 4), (4, 6), (6, 0)] {
            entries.push((a, b, rj));
            entries.push((b, a, rj));
        }
        let expected = dense(8, &entries);
        assert_eq!(r.weights_dense().unwrap(), expected);
        let dense_rho = crate::spectral::dense_radius(8, &expected, 0.0).unwrap();
        assert!((r.spectral_radius() - dense_rho).abs() < 1e-9 * dense_rho);
        let jumps = |cycle_weight, jump| Topology::CycleWithJumps {
            cycle_weight,
            jump_weight: rj,
            jump,
        };
        // Two magnitudes: the f32 CSR product (at a density the Auto storage keeps sparse).
        assert_eq!(build(100, jumps(rc, 5)).layout(), WeightLayout::Sparse);
        // n = 7, ℓ = 3: 0↔3, 3↔6, no wrap-around.
        let r = build(7, jumps(rc, 3));
        let jumps = r.weights().nnz() - 7;
        assert_eq!(jumps, 4);
        let w = r.weights_dense().unwrap();
        assert_eq!(
            (w[3], w[3 * 7], w[3 * 7 + 6], w[6 * 7 + 3]),
            (rj, rj, rj, rj)
        );
    }

    #[test]
    fn orthogonal_w_has_orthonormal_rows_and_the_target_radius() {
        let n = 30;
        let r = ReservoirConfig {
            units: n,
            inputs: 1,
            spectral_radius: 0.95,
            activation: Activation::Identity,
            topology: Topology::Orthogonal,
            ..ReservoirConfig::paper()
        }
        .build(&mut crate::seeded_rng(2))
        .unwrap();
        let w = r.weights_dense().unwrap();
        for i in 0..n {
            for j in 0..n {
                let dot: f64 = (0..n).map(|k| w[i * n + k] * w[j * n + k]).sum();
                let expected = if i == j { 0.95 * 0.95 } else { 0.0 };
                assert!((dot - expected).abs() < 1e-12, "({i},{j}) {dot}");
            }
        }
        let dense_rho = crate::spectral::dense_radius(n, &w, 0.0).unwrap();
        assert!((dense_rho - 0.95).abs() < 1e-10, "{dense_rho}");
        assert_eq!(r.spectral_radius(), 0.95);
        assert_eq!(r.layout(), WeightLayout::Dense);
    }

    #[test]
    fn deterministic_topologies_do_not_depend_on_the_seed() {
        let config = ReservoirConfig {
            units: 20,
            inputs: 2,
            topology: Topology::CycleWithJumps {
                cycle_weight: 0.6,
                jump_weight: 0.3,
                jump: 4,
            },
            ..ReservoirConfig::paper()
        };
        let a = config.build(&mut crate::seeded_rng(1)).unwrap();
        let b = config.build(&mut crate::seeded_rng(2)).unwrap();
        assert_eq!(a.weights_dense().unwrap(), b.weights_dense().unwrap());
        assert_ne!(a.input_weights(), b.input_weights()); // the input signs are drawn
    }

    #[test]
    fn invalid_parameters_are_typed_errors() {
        let bad = |topology: Topology| {
            ReservoirConfig {
                units: 10,
                inputs: 1,
                topology,
                ..ReservoirConfig::paper()
            }
            .validate()
        };
        assert!(matches!(
            bad(Topology::SimpleCycle { weight: f64::NAN }),
            Err(Error::InvalidParameter {
                name: "topology.weight",
                ..
            })
        ));
        assert!(matches!(
            bad(Topology::DelayLine { weight: 0.0 }),
            Err(Error::InvalidParameter {
                name: "topology.weight",
                ..
            })
        ));
        for jump in [0, 1, 6] {
            assert!(matches!(
                bad(Topology::CycleWithJumps {
                    cycle_weight: 0.5,
                    jump_weight: 0.5,
                    jump
                }),
                Err(Error::InvalidParameter {
                    name: "topology.jump",
                    ..
                })
            ));
        }
    }
}

#[cfg(all(test, feature = "serde"))]
mod serde_tests {
    use super::*;
    use crate::ReservoirConfig;

    #[test]
    fn deterministic_reservoirs_round_trip() {
        for topology in [
            Topology::SimpleCycle { weight: 0.9 },
            Topology::DelayLine { weight: 0.9 },
            Topology::CycleWithJumps {
                cycle_weight: 0.8,
                jump_weight: 0.4,
                jump: 3,
            },
            Topology::Orthogonal,
        ] {
            let r = ReservoirConfig {
                units: 12,
                inputs: 1,
                topology,
                ..ReservoirConfig::paper()
            }
            .build(&mut crate::seeded_rng(0))
            .unwrap();
            let text = serde_json::to_string(&r).unwrap();
            let back: crate::Reservoir = serde_json::from_str(&text).unwrap();
            assert_eq!(back.weights_dense().unwrap(), r.weights_dense().unwrap());
            assert_eq!(back.spectral_radius(), r.spectral_radius());
        }
    }
}
