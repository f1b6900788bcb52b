//! The reservoir: a leaky-integrator echo state network, eq. (5) of the paper,
//!
//! `x(t+1) = (1 − α) x(t) + α f(W x(t) + W_in u(t) + b)`, `x(0) = 0`,
//!
//! with W sparse, random and rescaled to a target spectral radius.
//!
//! ```
//! use resq::{ReservoirConfig, seeded_rng};
//! let reservoir = ReservoirConfig { units: 100, inputs: 3, ..ReservoirConfig::paper() }
//!     .build(&mut seeded_rng(0))?;
//! let mut state = reservoir.zero_state();
//! reservoir.step(&mut state, &[0.5, -1.0, 0.0])?;
//! assert!(state.as_slice().iter().all(|x| x.abs() <= 1.0));
//! assert!((reservoir.spectral_radius() - 0.9).abs() < 1e-9);
//! # Ok::<(), resq::Error>(())
//! ```

mod kernel;
#[cfg(feature = "serde")]
mod serde_impl;
mod topology;
mod windows;

pub use kernel::{FAST_TANH_MAX_ABS_ERROR, FAST_TANH_MAX_REL_ERROR, WeightLayout, fast_tanh};
pub use topology::Topology;

use crate::error::{check_finite, check_len};
use crate::init::{Csr, Stream, SubStreams, WeightDistribution, random_sparse};
use crate::spectral::{self, SpectralMethod};
use crate::{Error, Result};
use kernel::Kernel;
use rand::Rng;

/// The reservoir's activation function f.
///
/// ```
/// assert_eq!(resq::Activation::default(), resq::Activation::Tanh);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Activation {
    /// tanh by the vectorized [`fast_tanh`] (≤ [`FAST_TANH_MAX_ABS_ERROR`] from `f64::tanh`).
    #[default]
    Tanh,
    /// `f64::tanh` from the platform's libm (≈ 9 ns per unit, not vectorized).
    TanhExact,
    /// f(z) = z: a linear reservoir.
    Identity,
}

/// Where W lives for the product `W x` (see [`WeightLayout`] for what each choice becomes).
///
/// ```
/// assert_eq!(resq::WeightStorage::default(), resq::WeightStorage::Auto);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum WeightStorage {
    /// Sparse below a measured density crossover (≈ 35 % for single-magnitude W, ≈ 15 %
    /// otherwise) and for n > 4096; dense above.
    #[default]
    Auto,
    /// Always sparse (signed CSR for single-magnitude W, else f32 CSR).
    Sparse,
    /// Always dense f32 (n² · 4 bytes).
    Dense,
}

/// Hyperparameters of a [`Reservoir`]; [`build`](Self::build) validates them and draws the
/// weights.
///
/// | field | default ([`paper`](Self::paper)) | range | meaning |
/// |---|---|---|---|
/// | `units` | 400 | ≥ 1 | reservoir size n |
/// | `inputs` | 10 | ≥ 1 | input dimension (8 sensors, action, cue) |
/// | `leak_rate` | 0.1 | (0, 1] | α in eq. (5); 1 = no leak |
/// | `spectral_radius` | 0.9 | ≥ 0, finite | ρ(W) after rescaling; 0 gives W = 0, the memoryless control |
/// | `density` | 0.1 | (0, 1] | probability that an entry of W is non-zero |
/// | `weights` | ±1, ½ each | valid [`WeightDistribution`] | W's non-zeros before rescaling |
/// | `input_weights` | {−0.14, 0, 0.14} w.p. ¼, ½, ¼ | valid distribution | entries of W_in |
/// | `input_density` | 1.0 | (0, 1] | probability that an entry of W_in is drawn (else 0) |
/// | `bias` | N(0, 0.2), 0.2 = std dev | valid distribution | entries of b |
/// | `activation` | [`Activation::Tanh`] | — | f in eq. (5) |
/// | `storage` | [`WeightStorage::Auto`] | — | layout of W for the product |
/// | `spectral` | [`SpectralMethod::Auto`] | valid method | how ρ(W) is measured |
/// | `topology` | [`Topology::RandomSparse`] | valid for `units` | W's structure: random sparse, orthogonal, or a deterministic cycle / cycle with jumps / delay line (whose weights replace `spectral_radius`, `density` and `weights`) |
///
/// ```
/// use resq::ReservoirConfig;
/// let config = ReservoirConfig { units: 50, inputs: 2, spectral_radius: 0.0, ..ReservoirConfig::paper() };
/// config.validate()?;
/// let memoryless = config.build(&mut resq::seeded_rng(1))?;
/// assert_eq!(memoryless.spectral_radius(), 0.0);
/// # Ok::<(), resq::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ReservoirConfig {
    /// Number of reservoir units n.
    pub units: usize,
    /// Input dimension.
    pub inputs: usize,
    /// Leak rate α ∈ (0, 1].
    pub leak_rate: f64,
    /// Target spectral radius ρ ≥ 0 of W.
    pub spectral_radius: f64,
    /// Fraction of non-zero entries of W, in (0, 1].
    pub density: f64,
    /// Distribution of W's non-zeros before rescaling.
    pub weights: WeightDistribution,
    /// Distribution of the input weights.
    pub input_weights: WeightDistribution,
    /// Fraction of input weights that are drawn (the others are 0), in (0, 1].
    pub input_density: f64,
    /// Distribution of the bias.
    pub bias: WeightDistribution,
    /// Activation function.
    pub activation: Activation,
    /// Layout of W.
    pub storage: WeightStorage,
    /// How the spectral radius is measured.
    #[cfg_attr(feature = "serde", serde(default))]
    pub spectral: SpectralMethod,
    /// Structure of W (configs saved without it load as random sparse).
    #[cfg_attr(feature = "serde", serde(default))]
    pub topology: Topology,
}

impl Default for ReservoirConfig {
    fn default() -> Self {
        Self::paper()
    }
}

impl ReservoirConfig {
    /// The reservoir of the paper's §3.2: n = 400, 10 inputs, α = 0.1, ρ = 0.9, W 10 %
    /// non-zero with entries ±1, W_in ∈ {−0.14, 0, 0.14} w.p. 0.25/0.5/0.25, b ~ N(0, 0.2).
    ///
    /// ```
    /// let c = resq::ReservoirConfig::paper();
    /// assert_eq!((c.units, c.inputs, c.leak_rate, c.spectral_radius), (400, 10, 0.1, 0.9));
    /// ```
    pub fn paper() -> Self {
        Self {
            units: 400,
            inputs: 10,
            leak_rate: 0.1,
            spectral_radius: 0.9,
            density: 0.1,
            weights: WeightDistribution::paper_recurrent(),
            input_weights: WeightDistribution::paper_input(),
            input_density: 1.0,
            bias: WeightDistribution::paper_bias(),
            activation: Activation::Tanh,
            storage: WeightStorage::Auto,
            spectral: SpectralMethod::Auto,
            topology: Topology::RandomSparse,
        }
    }

    /// Checks every field against the ranges of the table above.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the first bad field (or
    /// [`WeightDistribution::validate`]'s errors for a distribution).
    ///
    /// ```
    /// use resq::{Error, ReservoirConfig};
    /// let bad = ReservoirConfig { leak_rate: 0.0, ..ReservoirConfig::paper() };
    /// assert!(matches!(bad.validate(), Err(Error::InvalidParameter { name: "leak_rate", .. })));
    /// ```
    pub fn validate(&self) -> Result<()> {
        let invalid = |name, value: String, expected| {
            Err(Error::InvalidParameter {
                name,
                value,
                expected,
            })
        };
        if self.units == 0 {
            return invalid("units", "0".into(), ">= 1");
        }
        if self.inputs == 0 {
            return invalid("inputs", "0".into(), ">= 1");
        }
        if !(self.leak_rate > 0.0 && self.leak_rate <= 1.0) {
            return invalid("leak_rate", self.leak_rate.to_string(), "in (0, 1]");
        }
        if !(self.spectral_radius.is_finite() && self.spectral_radius >= 0.0) {
            return invalid(
                "spectral_radius",
                self.spectral_radius.to_string(),
                "finite and >= 0",
            );
        }
        if !(self.density > 0.0 && self.density <= 1.0) {
            return invalid("density", self.density.to_string(), "in (0, 1]");
        }
        if !(self.input_density > 0.0 && self.input_density <= 1.0) {
            return invalid("input_density", self.input_density.to_string(), "in (0, 1]");
        }
        self.weights.validate("weights")?;
        self.input_weights.validate("input_weights")?;
        self.bias.validate("bias")?;
        self.topology.validate(self.units)?;
        self.spectral.validate()
    }

    /// Validates, draws W, W_in and b from independent sub-streams of `rng` (see
    /// [`SubStreams`]), rescales W to the target spectral radius and lays it out.
    ///
    /// Same seed, same reservoir, bit for bit. Cost: O(nnz(W) + n · inputs) draws plus one
    /// spectral radius run for ρ(W) (the leaky map's radius is computed lazily, see
    /// [`Reservoir::effective_spectral_radius`]), which dominates: measured medians ≈ 20 ms
    /// for the paper's reservoir, ≈ 0.24 s for n = 2000 at 10 %, ≈ 2.0 s for n = 10 000 at
    /// 1 % (2-core machine, `benches/reservoir.rs`).
    ///
    /// # Errors
    /// Validation errors; [`Error::NoConvergence`] if the iterative spectral radius does not
    /// converge; [`Error::InvalidParameter`] (`spectral_radius`) if the drawn W has
    /// spectral radius 0 (e.g. too few non-zeros) and cannot be rescaled — never a silent
    /// redraw.
    ///
    /// ```
    /// use resq::{ReservoirConfig, seeded_rng};
    /// let config = ReservoirConfig { units: 60, inputs: 2, ..ReservoirConfig::paper() };
    /// let a = config.build(&mut seeded_rng(5))?;
    /// let b = config.build(&mut seeded_rng(5))?;
    /// assert_eq!(a.weights_dense(), b.weights_dense());
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn build<R: Rng + ?Sized>(&self, rng: &mut R) -> Result<Reservoir> {
        self.validate()?;
        let streams = SubStreams::new(rng);
        let n = self.units;
        let (w, rho) = self.draw_recurrent(&streams)?;
        let w_in = random_sparse(
            n,
            self.inputs,
            self.input_density,
            &self.input_weights,
            &mut streams.stream(Stream::Input),
            &mut streams.stream(Stream::InputValues),
        )
        .to_dense();
        let mut bias_rng = streams.stream(Stream::Bias);
        let bias = (0..n).map(|_| self.bias.sample(&mut bias_rng)).collect();
        let effective = known_effective_radius(&w, rho, self.leak_rate);
        Ok(Reservoir::assemble(
            self.clone(),
            w,
            w_in,
            bias,
            rho,
            effective,
        ))
    }

    /// W rescaled to the target radius, and its measured radius.
    fn draw_recurrent(&self, streams: &SubStreams) -> Result<(Csr, f64)> {
        let n = self.units;
        let structured = self
            .topology
            .build(n, self.spectral_radius, streams, self.spectral)?;
        if let Some(structured) = structured {
            return Ok(structured);
        }
        if self.spectral_radius == 0.0 {
            let empty = Csr {
                rows: n,
                cols: n,
                row_ptr: vec![0; n + 1],
                col_idx: vec![],
                values: vec![],
            };
            return Ok((empty, 0.0));
        }
        let mut w = random_sparse(
            n,
            n,
            self.density,
            &self.weights,
            &mut streams.stream(Stream::Pattern),
            &mut streams.stream(Stream::Values),
        );
        let rho0 = measure_radius(&w, 0.0, self.spectral)?;
        // A nilpotent W measures as rounding noise, not exactly 0: rescaling that noise to
        // the target would blow W up by orders of magnitude.
        let largest = w.values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if rho0.is_nan() || rho0 <= 1e-8 * largest {
            return Err(Error::InvalidParameter {
                name: "spectral_radius",
                value: self.spectral_radius.to_string(),
                expected: "a drawn W with non-zero spectral radius (this W is nilpotent: raise density or units)",
            });
        }
        let scale = self.spectral_radius / rho0;
        w.values.iter_mut().for_each(|v| *v *= scale);
        Ok((w, rho0 * scale))
    }
}

/// `max |λ + shift|` over W's eigenvalues by the configured method.
fn measure_radius(w: &Csr, shift: f64, method: SpectralMethod) -> Result<f64> {
    let Some(options) = method.iterative_options(w.rows) else {
        return spectral::dense_radius(w.rows, &w.to_dense(), shift);
    };
    let options = spectral::ArnoldiOptions { shift, ..options };
    if let Some(scale) = kernel::single_magnitude(&w.values)
        && 2 * w.rows < 1 << 16
    {
        // The step's sliced layout, in f64.
        let slices = kernel::SignedSlices::new(w);
        let mut table = Vec::<f64>::new();
        return spectral::arnoldi_radius(
            w.rows,
            |x, y| slices.mul_vec(scale, x, &mut table, y),
            &options,
        );
    }
    match SignedPattern::new(w) {
        Some(signed) => spectral::arnoldi_radius(w.rows, |x, y| signed.mul_vec(x, y), &options),
        None => spectral::arnoldi_radius(w.rows, |x, y| w.mul_vec(x, y), &options),
    }
}

/// A single-magnitude W as `s · P` with P's ±1 entries packed as u32 columns with the sign
/// in the top bit: 4 bytes per non-zero instead of 12, for the spectral run's products
/// when n is too large for [`kernel::SignedSlices`] (memory-bound there). f64 throughout,
/// like [`Csr::mul_vec`].
struct SignedPattern<'a> {
    scale: f64,
    row_ptr: &'a [usize],
    entries: Vec<u32>,
}

impl<'a> SignedPattern<'a> {
    fn new(w: &'a Csr) -> Option<Self> {
        let scale = kernel::single_magnitude(&w.values)?;
        if w.cols > (1 << 31) {
            return None;
        }
        let entries = w
            .col_idx
            .iter()
            .zip(&w.values)
            .map(|(&c, &v)| c | (u32::from(v < 0.0) << 31))
            .collect();
        Some(Self {
            scale,
            row_ptr: &w.row_ptr,
            entries,
        })
    }

    /// `y = W x`: per row, four accumulators of `±x[c]` (sign flipped by a bit), then × s.
    fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        let signed = |e: u32| {
            let v = x[(e & 0x7fff_ffff) as usize];
            f64::from_bits(v.to_bits() ^ (u64::from(e >> 31) << 63))
        };
        for (r, out) in y.iter_mut().enumerate() {
            let row = &self.entries[self.row_ptr[r]..self.row_ptr[r + 1]];
            let mut acc = [0.0f64; 4];
            let chunks = row.chunks_exact(4);
            let mut tail = 0.0;
            for &e in chunks.remainder() {
                tail += signed(e);
            }
            for c in chunks {
                for l in 0..4 {
                    acc[l] += signed(c[l]);
                }
            }
            *out = self.scale * ((acc[0] + acc[1]) + (acc[2] + acc[3]) + tail);
        }
    }
}

/// ρ((1−α)I + αW) when it needs no eigenvalue computation (α = 1 or W = 0).
fn known_effective_radius(w: &Csr, rho: f64, alpha: f64) -> Option<f64> {
    if alpha == 1.0 {
        Some(rho)
    } else if w.nnz() == 0 {
        Some(1.0 - alpha)
    } else {
        None
    }
}

/// ρ((1−α)I + αW) = α · max |λ + (1−α)/α|.
fn effective_radius(w: &Csr, rho: f64, alpha: f64, method: SpectralMethod) -> Result<f64> {
    match known_effective_radius(w, rho, alpha) {
        Some(known) => Ok(known),
        None => Ok(alpha * measure_radius(w, (1.0 - alpha) / alpha, method)?),
    }
}

/// A built echo state network: fixed random weights and the update of eq. (5).
///
/// Built by [`ReservoirConfig::build`] (so its config is valid) or deserialized (which
/// validates). Immutable: states live in [`State`]s, so one reservoir can drive many runs.
///
/// ```
/// use resq::{ReservoirConfig, seeded_rng};
/// let r = ReservoirConfig { units: 20, inputs: 1, ..ReservoirConfig::paper() }.build(&mut seeded_rng(0))?;
/// let states = r.run(&[1.0, 0.0, -1.0])?;
/// assert_eq!(states.len(), 3 * 20);
/// # Ok::<(), resq::Error>(())
/// ```
#[derive(Debug, Clone)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(
        into = "serde_impl::ReservoirData",
        try_from = "serde_impl::ReservoirData"
    )
)]
pub struct Reservoir {
    config: ReservoirConfig,
    /// Rescaled W, f64 (the reference; the kernel holds its own layout).
    w: Csr,
    /// W_in row-major (units × inputs).
    w_in: Vec<f64>,
    /// W_in column-major (inputs × units): the step adds whole columns.
    w_in_columns: Vec<f64>,
    bias: Vec<f64>,
    rho: f64,
    /// ρ((1−α)I + αW), computed on first use (it costs a second eigenvalue run).
    effective_rho: std::sync::OnceLock<f64>,
    kernel: Kernel,
    /// Per input, how many leading units its W_in column does not reach: candidates that
    /// vary only such inputs share those units' next state.
    unreached_prefix: Vec<usize>,
}

/// Candidates share a prefix of units only when it is at least this long (a shorter one
/// saves less than the bookkeeping costs).
const MIN_SHARED_PREFIX: usize = 16;

impl Reservoir {
    fn assemble(
        config: ReservoirConfig,
        w: Csr,
        w_in: Vec<f64>,
        bias: Vec<f64>,
        rho: f64,
        effective_rho: Option<f64>,
    ) -> Self {
        let (n, m) = (config.units, config.inputs);
        let w_in_columns: Vec<f64> = (0..m * n).map(|k| w_in[(k % n) * m + k / n]).collect();
        let kernel = Kernel::new(&w, config.storage);
        let unreached_prefix = w_in_columns
            .chunks_exact(n.max(1))
            .map(|column| column.iter().take_while(|&&v| v == 0.0).count())
            .collect();
        Self {
            config,
            w,
            w_in,
            w_in_columns,
            bias,
            rho,
            effective_rho: effective_rho
                .map(std::sync::OnceLock::from)
                .unwrap_or_default(),
            kernel,
            unreached_prefix,
        }
    }

    /// The same network with its units relabelled: first those that none of `inputs`
    /// reaches (W_in is 0 there), then the others, each group in its original order.
    ///
    /// The dynamics are those of the original up to this permutation of the state (and
    /// rounding: W's rows are summed in the new column order). What it is for:
    /// [`candidates`](Self::candidates) varying only some of `inputs` gives the units
    /// they do not reach the same next state in every candidate, so it computes them
    /// once. With the paper's W_in (half zeros), three candidates then cost two full
    /// passes of the activation instead of three. [`FittedQ`](crate::FittedQ) relabels its
    /// reservoir this way for its action inputs.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] (`inputs`) for an index ≥ the input dimension.
    ///
    /// ```
    /// use resq::{ReservoirConfig, seeded_rng};
    /// let r = ReservoirConfig { units: 50, inputs: 3, ..ReservoirConfig::paper() }.build(&mut seeded_rng(0))?;
    /// let g = r.with_unreached_units_first(&[2])?;
    /// let reached: Vec<bool> = g.input_weights().chunks(3).map(|row| row[2] != 0.0).collect();
    /// // Unreached units first, then the reached ones.
    /// assert!(reached.windows(2).all(|w| w[0] <= w[1]));
    /// assert_eq!(g.spectral_radius(), r.spectral_radius());
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn with_unreached_units_first(&self, inputs: &[usize]) -> Result<Reservoir> {
        let (n, m) = (self.units(), self.inputs());
        if let Some(&c) = inputs.iter().find(|&&c| c >= m) {
            return Err(Error::InvalidParameter {
                name: "inputs",
                value: c.to_string(),
                expected: "input indices < inputs",
            });
        }
        let reached = |r: usize| inputs.iter().any(|&c| self.w_in[r * m + c] != 0.0);
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by_key(|&r| reached(r)); // stable: each group keeps its order
        let mut new_index = vec![0u32; n];
        for (i, &r) in order.iter().enumerate() {
            new_index[r] = i as u32;
        }
        let mut w = Csr {
            rows: n,
            cols: n,
            row_ptr: Vec::with_capacity(n + 1),
            col_idx: Vec::with_capacity(self.w.nnz()),
            values: Vec::with_capacity(self.w.nnz()),
        };
        w.row_ptr.push(0);
        let mut row: Vec<(u32, f64)> = Vec::new();
        for &r in &order {
            let entries = self.w.row_ptr[r]..self.w.row_ptr[r + 1];
            row.clear();
            row.extend(
                self.w.col_idx[entries.clone()]
                    .iter()
                    .map(|&c| new_index[c as usize])
                    .zip(self.w.values[entries].iter().copied()),
            );
            row.sort_unstable_by_key(|&(c, _)| c);
            w.col_idx.extend(row.iter().map(|&(c, _)| c));
            w.values.extend(row.iter().map(|&(_, v)| v));
            w.row_ptr.push(w.col_idx.len());
        }
        let w_in = order
            .iter()
            .flat_map(|&r| self.w_in[r * m..(r + 1) * m].iter().copied())
            .collect();
        let bias = order.iter().map(|&r| self.bias[r]).collect();
        // A permutation is a similarity transform: both radii are unchanged.
        Ok(Reservoir::assemble(
            self.config.clone(),
            w,
            w_in,
            bias,
            self.rho,
            self.effective_rho.get().copied(),
        ))
    }

    /// The configuration it was built from.
    ///
    /// ```
    /// let r = resq::ReservoirConfig { units: 8, inputs: 1, density: 0.5, ..Default::default() }.build(&mut resq::seeded_rng(0))?;
    /// assert_eq!(r.config().units, 8);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn config(&self) -> &ReservoirConfig {
        &self.config
    }

    /// Number of units n.
    ///
    /// ```
    /// let r = resq::ReservoirConfig { units: 8, inputs: 1, density: 0.5, ..Default::default() }.build(&mut resq::seeded_rng(0))?;
    /// assert_eq!(r.units(), 8);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn units(&self) -> usize {
        self.config.units
    }

    /// Input dimension.
    ///
    /// ```
    /// let r = resq::ReservoirConfig { units: 8, inputs: 3, density: 0.5, ..Default::default() }.build(&mut resq::seeded_rng(0))?;
    /// assert_eq!(r.inputs(), 3);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn inputs(&self) -> usize {
        self.config.inputs
    }

    /// The measured spectral radius ρ(W) after rescaling (the target, up to rounding;
    /// 0 for the memoryless control). The kernel's f32 copy of W may differ from it by
    /// ≈ 1e-7 relative.
    ///
    /// ```
    /// let r = resq::ReservoirConfig { units: 100, inputs: 1, ..Default::default() }.build(&mut resq::seeded_rng(0))?;
    /// assert!((r.spectral_radius() - 0.9).abs() < 1e-9);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn spectral_radius(&self) -> f64 {
        self.rho
    }

    /// The spectral radius of the linearized leaky map, ρ((1−α)I + αW), at most
    /// `1 − α + α ρ(W)`.
    ///
    /// Computed on the first call (one more eigenvalue run by the config's
    /// [`SpectralMethod`], as expensive as the build's ρ(W); free for α = 1 or W = 0)
    /// and cached; clones made afterwards share the cached value.
    ///
    /// # Panics
    /// If the iterative method does not converge (the build's own ρ(W) run did, so this is
    /// not expected); [`try_effective_spectral_radius`](Self::try_effective_spectral_radius)
    /// returns that case as an error.
    ///
    /// ```
    /// let r = resq::ReservoirConfig { units: 100, inputs: 1, ..Default::default() }.build(&mut resq::seeded_rng(0))?;
    /// assert!(r.effective_spectral_radius() <= 0.9 + 0.1 * 0.9 + 1e-12);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn effective_spectral_radius(&self) -> f64 {
        match self.try_effective_spectral_radius() {
            Ok(value) => value,
            Err(e) => panic!("effective spectral radius: {e}"),
        }
    }

    /// [`effective_spectral_radius`](Self::effective_spectral_radius), with
    /// non-convergence as an error instead of a panic (a failure is not cached).
    ///
    /// # Errors
    /// [`Error::NoConvergence`] if the iterative method does not converge.
    ///
    /// ```
    /// let r = resq::ReservoirConfig { units: 100, inputs: 1, ..Default::default() }.build(&mut resq::seeded_rng(0))?;
    /// let eff = r.try_effective_spectral_radius()?;
    /// assert!(eff > 0.9 && eff <= 0.9 + 0.1 * 0.9 + 1e-12);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn try_effective_spectral_radius(&self) -> Result<f64> {
        if let Some(&value) = self.effective_rho.get() {
            return Ok(value);
        }
        let value = effective_radius(
            &self.w,
            self.rho,
            self.config.leak_rate,
            self.config.spectral,
        )?;
        Ok(*self.effective_rho.get_or_init(|| value))
    }

    /// The layout the product `W x` uses.
    ///
    /// ```
    /// use resq::reservoir::WeightLayout;
    /// let c = resq::ReservoirConfig { units: 30, inputs: 1, spectral_radius: 0.0, ..Default::default() };
    /// assert_eq!(c.build(&mut resq::seeded_rng(0))?.layout(), WeightLayout::Zero);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn layout(&self) -> WeightLayout {
        self.kernel.layout()
    }

    /// The rescaled W in sparse form (f64).
    ///
    /// ```
    /// let r = resq::ReservoirConfig { units: 100, inputs: 1, ..Default::default() }.build(&mut resq::seeded_rng(0))?;
    /// assert!(r.weights().nnz() > 800 && r.weights().nnz() < 1200);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn weights(&self) -> &Csr {
        &self.w
    }

    /// A zero state (x = 0) of the right size.
    ///
    /// ```
    /// let r = resq::ReservoirConfig { units: 8, inputs: 1, density: 0.5, ..Default::default() }.build(&mut resq::seeded_rng(0))?;
    /// assert_eq!(r.zero_state().as_slice(), &[0.0; 8]);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn zero_state(&self) -> State {
        State::zeros(self.units())
    }

    /// One update of eq. (5), in place. O(nnz(W) + n · inputs); allocation-free once the
    /// state has been stepped once.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] if `state` or `input` has the wrong length;
    /// [`Error::NotFinite`] for a NaN or infinite input (or state). The state is unchanged
    /// on error.
    ///
    /// ```
    /// let r = resq::ReservoirConfig { units: 8, inputs: 2, density: 0.5, ..Default::default() }.build(&mut resq::seeded_rng(0))?;
    /// let mut x = r.zero_state();
    /// r.step(&mut x, &[1.0, 0.0])?;
    /// assert!(r.step(&mut x, &[f64::NAN, 0.0]).is_err());
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn step(&self, state: &mut State, input: &[f64]) -> Result<()> {
        check_len("state", self.units(), state.len())?;
        check_len("input", self.inputs(), input.len())?;
        check_finite("input", input)?;
        check_finite("state", state.as_slice())?;
        self.step_unchecked(state, input);
        Ok(())
    }

    /// [`step`](Self::step) without the checks (debug builds still assert the lengths).
    /// A wrong length panics or gives garbage; a NaN input propagates into the state.
    ///
    /// # Panics
    /// If `state` or `input` has the wrong length (in release builds possibly only through a
    /// slice index out of bounds).
    ///
    /// ```
    /// let r = resq::ReservoirConfig { units: 8, inputs: 1, density: 0.5, ..Default::default() }.build(&mut resq::seeded_rng(0))?;
    /// let mut x = r.zero_state();
    /// r.step_unchecked(&mut x, &[0.3]);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn step_unchecked(&self, state: &mut State, input: &[f64]) {
        debug_assert_eq!(state.len(), self.units());
        debug_assert_eq!(input.len(), self.inputs());
        let State { x, pre, table } = state;
        pre.resize(x.len(), 0.0);
        self.kernel.product(x, table, pre);
        kernel::add_bias_and_inputs(pre, &self.bias, &self.w_in_columns, input, &[]);
        kernel::activate_leak_in_place(x, pre, self.config.leak_rate, self.config.activation);
    }

    /// Drives the reservoir from x = 0 through `inputs` (row-major T × inputs) and returns
    /// the T states after each input (row-major T × units). O(T · (nnz(W) + n · inputs)).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] if `inputs.len()` is not a multiple of the input
    /// dimension; [`Error::NotFinite`] for a NaN or infinite input.
    ///
    /// ```
    /// let r = resq::ReservoirConfig { units: 5, inputs: 2, density: 0.5, ..Default::default() }.build(&mut resq::seeded_rng(0))?;
    /// let states = r.run(&[1.0, 0.0, 0.0, 1.0])?;
    /// assert_eq!(states.len(), 2 * 5);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn run(&self, inputs: &[f64]) -> Result<Vec<f64>> {
        let m = self.inputs();
        check_len("inputs", inputs.len() / m * m, inputs.len())?;
        check_finite("inputs", inputs)?;
        let mut state = self.zero_state();
        let mut states = Vec::with_capacity(inputs.len() / m * self.units());
        for u in inputs.chunks_exact(m) {
            self.step_unchecked(&mut state, u);
            states.extend_from_slice(state.as_slice());
        }
        Ok(states)
    }

    /// The next states for several alternative values of some input components, at the
    /// cost of one recurrent product.
    ///
    /// Candidate i is the state [`step`](Self::step) would produce from `state` with
    /// `base_input` whose components `varied[j]` are replaced by
    /// `alternatives[i * varied.len() + j]` (so `alternatives` is row-major
    /// k × `varied.len()`). `W x + Σ_{c ∉ varied} W_in[:, c] u_c + b` is computed once; each
    /// candidate then adds only its varied columns, the activation and the leak.
    /// Cost: O(nnz(W) + n · inputs + k · n · (varied.len() + 1)); allocation-free after the
    /// first call with a given `out`. Leading units that no varied input reaches (at least
    /// 16 of them, as [`with_unreached_units_first`](Self::with_unreached_units_first)
    /// arranges) have the same next state in every candidate: they are computed once and
    /// copied, with the same bits, so each candidate after the first costs only the other
    /// units. Results equal separate steps up to rounding (the input terms are summed in
    /// another order: differences ≈ 1e-16).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] for a wrong `state` or `base_input` length or an
    /// `alternatives` length that is not a multiple of `varied.len()`;
    /// [`Error::InvalidParameter`] (`varied`) for an empty list, an index ≥ inputs or a
    /// repeated index; [`Error::NotFinite`] for NaN/inf in the inputs or state.
    ///
    /// ```
    /// use resq::{Candidates, ReservoirConfig, seeded_rng};
    /// let r = ReservoirConfig { units: 30, inputs: 3, ..ReservoirConfig::paper() }.build(&mut seeded_rng(0))?;
    /// let mut x = r.zero_state();
    /// let mut out = Candidates::new();
    /// // Three actions −1, 0, 1 in input component 2.
    /// r.candidates(&x, &[0.5, 0.2, 0.0], &[2], &[-1.0, 0.0, 1.0], &mut out)?;
    /// assert_eq!(out.len(), 3);
    /// let mut stepped = x.clone();
    /// r.step(&mut stepped, &[0.5, 0.2, 1.0])?;
    /// for (a, b) in out.state(2).iter().zip(stepped.as_slice()) {
    ///     assert!((a - b).abs() < 1e-12);
    /// }
    /// out.commit(2, &mut x);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn candidates(
        &self,
        state: &State,
        base_input: &[f64],
        varied: &[usize],
        alternatives: &[f64],
        out: &mut Candidates,
    ) -> Result<()> {
        check_len("state", self.units(), state.len())?;
        check_len("input", self.inputs(), base_input.len())?;
        self.check_varied(varied)?;
        check_len(
            "alternatives",
            alternatives.len() / varied.len() * varied.len(),
            alternatives.len(),
        )?;
        check_finite("input", base_input)?;
        check_finite("alternatives", alternatives)?;
        check_finite("state", state.as_slice())?;
        self.candidates_unchecked(state, base_input, varied, alternatives, out);
        Ok(())
    }

    fn check_varied(&self, varied: &[usize]) -> Result<()> {
        let bad = |value: String, expected| {
            Err(Error::InvalidParameter {
                name: "varied",
                value,
                expected,
            })
        };
        if varied.is_empty() {
            return bad("[]".into(), "at least one input index");
        }
        for (j, &c) in varied.iter().enumerate() {
            if c >= self.inputs() {
                return bad(c.to_string(), "input indices < inputs");
            }
            if varied[..j].contains(&c) {
                return bad(c.to_string(), "distinct input indices");
            }
        }
        Ok(())
    }

    /// [`candidates`](Self::candidates) without the checks (debug builds assert lengths).
    ///
    /// # Panics
    /// If `varied` is empty, or on wrong lengths or out-of-range indices (possibly only
    /// through a slice index out of bounds in release builds).
    ///
    /// ```
    /// let r = resq::ReservoirConfig { units: 10, inputs: 2, density: 0.5, ..Default::default() }.build(&mut resq::seeded_rng(0))?;
    /// let mut out = resq::Candidates::new();
    /// r.candidates_unchecked(&r.zero_state(), &[0.0, 0.0], &[1], &[-1.0, 1.0], &mut out);
    /// assert_eq!(out.len(), 2);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn candidates_unchecked(
        &self,
        state: &State,
        base_input: &[f64],
        varied: &[usize],
        alternatives: &[f64],
        out: &mut Candidates,
    ) {
        let n = self.units();
        debug_assert_eq!(state.len(), n);
        debug_assert_eq!(base_input.len(), self.inputs());
        let count = alternatives.len() / varied.len();
        out.units = n;
        out.count = count;
        out.states.resize(count * n, 0.0);
        out.shared.resize(n, 0.0);
        out.pre.resize(n, 0.0);
        self.kernel
            .product(state.as_slice(), &mut out.table, &mut out.shared);
        kernel::add_bias_and_inputs(
            &mut out.shared,
            &self.bias,
            &self.w_in_columns,
            base_input,
            varied,
        );
        if count == 0 {
            return;
        }
        let shared_prefix = self.shared_prefix(varied, alternatives, &out.shared);
        let (first, others) = out.states.split_at_mut(n);
        let x = state.as_slice();
        let rows = 0..n;
        self.candidate(
            x,
            &out.shared,
            varied,
            &alternatives[..varied.len()],
            rows,
            &mut out.pre,
            first,
        );
        let rows = shared_prefix..n;
        for (target, values) in others
            .chunks_exact_mut(n)
            .zip(alternatives.chunks_exact(varied.len()).skip(1))
        {
            // Same bits as computing them: 0 · u + s = s for finite u and s ≠ −0.
            target[..shared_prefix].copy_from_slice(&first[..shared_prefix]);
            self.candidate(
                x,
                &out.shared,
                varied,
                values,
                rows.clone(),
                &mut out.pre,
                target,
            );
        }
    }

    /// How many leading units every candidate shares: those the varied inputs do not
    /// reach, if that is worth it; 0 if not, or if an alternative is not finite (so that
    /// NaN propagates into every unit as it would without sharing).
    ///
    /// `0 · u + s` is `s` except for s = −0 (then it takes the sign of `0 · u`), so the
    /// shared units stop before the first −0 in `shared`. Sums start from +0 and stay
    /// there unless a product underflows to −0 (a subnormal input), so this is rare.
    fn shared_prefix(&self, varied: &[usize], alternatives: &[f64], shared: &[f64]) -> usize {
        let prefix = varied
            .iter()
            .map(|&c| self.unreached_prefix[c])
            .min()
            .unwrap_or(0);
        let worth_it = prefix >= MIN_SHARED_PREFIX && alternatives.len() > varied.len();
        if !worth_it || !alternatives.iter().all(|u| u.is_finite()) {
            return 0;
        }
        let is_negative_zero = |s: &f64| s.to_bits() == (-0.0f64).to_bits();
        // A branch-free scan first (it vectorizes); the position only if there is one.
        if shared[..prefix]
            .iter()
            .fold(false, |any, s| any | is_negative_zero(s))
        {
            shared[..prefix]
                .iter()
                .position(is_negative_zero)
                .unwrap_or(prefix)
        } else {
            prefix
        }
    }

    /// One candidate's next state on `rows`, into `target[rows]`: `shared` plus the varied
    /// columns times `values`, activated and leaked from `x`.
    #[allow(clippy::too_many_arguments)]
    fn candidate(
        &self,
        x: &[f64],
        shared: &[f64],
        varied: &[usize],
        values: &[f64],
        rows: std::ops::Range<usize>,
        pre: &mut [f64],
        target: &mut [f64],
    ) {
        let n = x.len();
        let (alpha, activation) = (self.config.leak_rate, self.config.activation);
        let (x, shared, target) = (
            &x[rows.clone()],
            &shared[rows.clone()],
            &mut target[rows.clone()],
        );
        match (varied, values) {
            (&[c], &[u]) => {
                let column = &self.w_in_columns[c * n..(c + 1) * n][rows];
                kernel::candidate_with_column(x, shared, column, u, alpha, activation, target);
            }
            _ => {
                let pre = &mut pre[rows.clone()];
                pre.copy_from_slice(shared);
                for (&c, &u) in varied.iter().zip(values) {
                    if u != 0.0 {
                        let column = &self.w_in_columns[c * n..(c + 1) * n][rows.clone()];
                        crate::simd::axpy(pre, u, column);
                    }
                }
                target.copy_from_slice(x);
                kernel::activate_leak_in_place(target, pre, alpha, activation);
            }
        }
    }

    /// The rescaled W as a dense row-major n × n f64 matrix. O(n²) memory.
    ///
    /// ```
    /// let r = resq::ReservoirConfig { units: 10, inputs: 1, density: 0.5, ..Default::default() }.build(&mut resq::seeded_rng(0))?;
    /// assert_eq!(r.weights_dense().len(), 100);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn weights_dense(&self) -> Vec<f64> {
        self.w.to_dense()
    }

    /// W_in, row-major units × inputs.
    ///
    /// ```
    /// let r = resq::ReservoirConfig { units: 10, inputs: 2, density: 0.5, ..Default::default() }.build(&mut resq::seeded_rng(0))?;
    /// assert!(r.input_weights().iter().all(|w| [-0.14, 0.0, 0.14].contains(w)));
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn input_weights(&self) -> &[f64] {
        &self.w_in
    }

    /// The bias b (length n).
    ///
    /// ```
    /// let r = resq::ReservoirConfig { units: 10, inputs: 2, density: 0.5, ..Default::default() }.build(&mut resq::seeded_rng(0))?;
    /// assert_eq!(r.bias().len(), 10);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn bias(&self) -> &[f64] {
        &self.bias
    }
}

/// A reservoir state x (f64), with the scratch its updates reuse.
///
/// Equality and `Debug` look at x only.
///
/// ```
/// let mut s = resq::State::zeros(3);
/// s.as_mut_slice()[1] = 0.5;
/// assert_eq!(s.as_slice(), &[0.0, 0.5, 0.0]);
/// s.reset();
/// assert_eq!(s, resq::State::zeros(3));
/// ```
#[derive(Clone)]
pub struct State {
    x: Vec<f64>,
    /// Pre-activations (scratch).
    pre: Vec<f64>,
    /// The f32 table the product reads (`[x, −x, 0]` or x, by layout; scratch).
    table: Vec<f32>,
}

impl PartialEq for State {
    fn eq(&self, other: &Self) -> bool {
        self.x == other.x
    }
}

impl std::fmt::Debug for State {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("State").field("x", &self.x).finish()
    }
}

impl State {
    /// x = 0 with `units` components.
    ///
    /// ```
    /// assert_eq!(resq::State::zeros(4).len(), 4);
    /// ```
    pub fn zeros(units: usize) -> Self {
        State {
            x: vec![0.0; units],
            pre: Vec::new(),
            table: Vec::new(),
        }
    }

    /// A state with the given values.
    ///
    /// ```
    /// assert_eq!(resq::State::from_vec(vec![0.1, 0.2]).as_slice(), &[0.1, 0.2]);
    /// ```
    pub fn from_vec(x: Vec<f64>) -> Self {
        State {
            x,
            pre: Vec::new(),
            table: Vec::new(),
        }
    }

    /// The values of x.
    ///
    /// ```
    /// assert_eq!(resq::State::zeros(2).as_slice(), &[0.0, 0.0]);
    /// ```
    pub fn as_slice(&self) -> &[f64] {
        &self.x
    }

    /// The values of x, mutable (e.g. to start from a given state).
    ///
    /// ```
    /// let mut s = resq::State::zeros(2);
    /// s.as_mut_slice()[0] = 1.0;
    /// assert_eq!(s.as_slice()[0], 1.0);
    /// ```
    pub fn as_mut_slice(&mut self) -> &mut [f64] {
        &mut self.x
    }

    /// Number of units.
    ///
    /// ```
    /// assert_eq!(resq::State::zeros(7).len(), 7);
    /// ```
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether the state has no units.
    ///
    /// ```
    /// assert!(resq::State::zeros(0).is_empty());
    /// ```
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Back to x = 0 (the start of an episode).
    ///
    /// ```
    /// let mut s = resq::State::from_vec(vec![0.3]);
    /// s.reset();
    /// assert_eq!(s.as_slice(), &[0.0]);
    /// ```
    pub fn reset(&mut self) {
        self.x.fill(0.0)
    }
}

/// The candidate next states computed by [`Reservoir::candidates`]; its buffers are reused
/// from call to call.
///
/// ```
/// let c = resq::Candidates::new();
/// assert!(c.is_empty());
/// ```
#[derive(Debug, Clone, Default)]
pub struct Candidates {
    states: Vec<f64>,
    units: usize,
    count: usize,
    /// `W x + b + inputs that do not vary` (scratch).
    shared: Vec<f64>,
    /// One candidate's pre-activation (scratch).
    pre: Vec<f64>,
    /// The f32 table the product reads (`[x, −x, 0]` or x, by layout; scratch).
    table: Vec<f32>,
}

impl Candidates {
    /// An empty set (buffers grow on first use).
    ///
    /// ```
    /// assert_eq!(resq::Candidates::new().len(), 0);
    /// ```
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of candidates from the last call.
    ///
    /// ```
    /// assert_eq!(resq::Candidates::new().len(), 0);
    /// ```
    pub fn len(&self) -> usize {
        self.count
    }

    /// Whether there are no candidates.
    ///
    /// ```
    /// assert!(resq::Candidates::new().is_empty());
    /// ```
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Candidate `i`'s state.
    ///
    /// # Panics
    /// If `i >= len()`.
    ///
    /// ```
    /// let r = resq::ReservoirConfig { units: 4, inputs: 1, density: 0.5, ..Default::default() }.build(&mut resq::seeded_rng(0))?;
    /// let mut c = resq::Candidates::new();
    /// r.candidates(&r.zero_state(), &[0.0], &[0], &[1.0], &mut c)?;
    /// assert_eq!(c.state(0).len(), 4);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn state(&self, i: usize) -> &[f64] {
        assert!(i < self.count, "candidate {i} of {}", self.count);
        &self.states[i * self.units..(i + 1) * self.units]
    }

    /// Copies candidate `i` into `state` (the executed action's next state).
    ///
    /// # Panics
    /// If `i >= len()` or `state` has another number of units.
    ///
    /// ```
    /// let r = resq::ReservoirConfig { units: 4, inputs: 1, density: 0.5, ..Default::default() }.build(&mut resq::seeded_rng(0))?;
    /// let (mut x, mut c) = (r.zero_state(), resq::Candidates::new());
    /// r.candidates(&x, &[0.0], &[0], &[-1.0, 1.0], &mut c)?;
    /// c.commit(1, &mut x);
    /// assert_eq!(x.as_slice(), c.state(1));
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn commit(&self, i: usize, state: &mut State) {
        state.as_mut_slice().copy_from_slice(self.state(i));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_agent_reservoir_shares_half_its_units_across_candidates() {
        let r = ReservoirConfig::paper()
            .build(&mut crate::seeded_rng(3))
            .unwrap();
        let action = [r.inputs() - 1];
        let s = vec![0.5; r.units()];
        assert!(r.shared_prefix(&action, &[-1.0, 0.0, 1.0], &s) < MIN_SHARED_PREFIX);
        let g = r.with_unreached_units_first(&action).unwrap();
        let shared = g.shared_prefix(&action, &[-1.0, 0.0, 1.0], &s);
        // W_in is half zeros: about 200 of 400 units.
        assert!((150..250).contains(&shared), "{shared}");
        // Nothing to share with one candidate, or with a NaN alternative.
        assert_eq!(g.shared_prefix(&action, &[1.0], &s), 0);
        assert_eq!(g.shared_prefix(&action, &[1.0, f64::NAN], &s), 0);
        // Sharing stops before a −0 pre-activation (+0 is fine).
        let mut z = s.clone();
        z[20] = 0.0;
        z[100] = -0.0;
        assert_eq!(g.shared_prefix(&action, &[-1.0, 1.0], &z), 100);
    }
}
