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

pub use kernel::WeightLayout;
pub use topology::Topology;

use crate::error::{check_bounded, check_len};
use crate::init::{Csr, Stream, SubStreams, WeightDistribution, try_random_sparse};
use crate::spectral::{self, SpectralMethod};
use crate::{Error, Result};
use kernel::{Kernel, SignedPattern, SignedSlices};
use rand::Rng;

/// The reservoir's activation function f.
///
/// ```
/// assert_eq!(resq::Activation::default(), resq::Activation::Tanh);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub enum Activation {
    /// tanh by a vectorized, branch-free polynomial in pure Rust: within 3.4e-16 absolute
    /// and 5e-16 relative of `f64::tanh`, the same bits on every platform.
    #[default]
    Tanh,
    /// `f64::tanh` from the platform's libm (not vectorized: several times slower).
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
#[non_exhaustive]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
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

/// The arithmetic of the recurrent product `W x` in every step (everything else in a step
/// is f64).
///
/// ```
/// use resq::{ReservoirConfig, reservoir::ProductPrecision};
/// let config = ReservoirConfig { units: 50, inputs: 1, precision: ProductPrecision::F64, ..ReservoirConfig::paper() };
/// let r = config.build(&mut resq::seeded_rng(0))?;
/// let states = r.run(&[1.0, -1.0])?;
/// assert_eq!(states.len(), 2 * 50);
/// # Ok::<(), resq::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub enum ProductPrecision {
    /// An f32 copy of the state times W's values as f32 (for single-magnitude W only the
    /// signs are stored, the f64 magnitude multiplies the f32 sum), summed in f32: single
    /// precision rounding in every product (states of a 120-unit reservoir end ≈ 5e-8 from
    /// an all-f64 computation after 200 steps), half the memory traffic of f64.
    #[default]
    F32,
    /// f64 state, f64 W, f64 sums: the product is as accurate as the rest of the step
    /// (the same states to ≈ 3e-16). A step costs 1.0–1.6× the f32 one.
    F64,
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
/// | `precision` | [`ProductPrecision::F32`] | — | arithmetic of the product `W x` |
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
#[cfg_attr(feature = "serde", serde(remote = "Self"))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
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
    /// Arithmetic of the product `W x` (files without it load as f32).
    #[cfg_attr(feature = "serde", serde(default))]
    pub precision: ProductPrecision,
    /// How the spectral radius is measured.
    #[cfg_attr(feature = "serde", serde(default))]
    pub spectral: SpectralMethod,
    /// Structure of W (configs saved without it load as random sparse).
    #[cfg_attr(feature = "serde", serde(default))]
    pub topology: Topology,
    /// Keeps this struct open to new fields: build it with `..` from a preset
    /// (`..Default::default()`), never field by field.
    #[cfg_attr(feature = "serde", serde(skip))]
    pub non_exhaustive: crate::NonExhaustive,
}

#[cfg(feature = "serde")]
crate::io::validated_on_load!(ReservoirConfig, "reservoir config");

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
            precision: ProductPrecision::F32,
            spectral: SpectralMethod::Auto,
            topology: Topology::RandomSparse,
            non_exhaustive: crate::NonExhaustive::default(),
        }
    }

    /// Checks every field against the ranges of the table above.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the first bad field (or
    /// [`WeightDistribution::validate`]'s errors for a distribution);
    /// [`Error::TooLarge`] if a weight array's size overflows (`units` above 2³², or
    /// `units × inputs` values beyond what one allocation may hold).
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
        self.check_sizes()?;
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

    /// Validates, draws W, W_in and b from independent sub-streams of `rng` (one key drawn
    /// from it, one ChaCha8 stream per weight group: changing one group's distribution
    /// leaves the others' draws unchanged), rescales W to the target spectral radius and
    /// lays it out.
    ///
    /// Same seed, same reservoir, bit for bit. Cost: O(nnz(W) + n · inputs) draws plus one
    /// spectral radius run for ρ(W) (the leaky map's radius is computed lazily, see
    /// [`Reservoir::effective_spectral_radius`]), which dominates (see
    /// [`SpectralMethod`] for its cost).
    ///
    /// # Errors
    /// Validation errors; [`Error::NoConvergence`] if the iterative spectral radius does not
    /// converge; [`Error::InvalidParameter`] (`spectral_radius`) if the drawn W has
    /// spectral radius 0 (e.g. too few non-zeros) and cannot be rescaled — never a silent
    /// redraw — or its rescaled weights leave f32 range (the product's);
    /// [`Error::InvalidParameter`] naming `weights`, `input_weights` or `bias` if a drawn
    /// value is not finite (e.g. `Normal { std_dev: f64::MAX }`); [`Error::TooLarge`] if
    /// the build's memory (≈ 24 bytes per expected non-zero of W, 16 per entry of W_in,
    /// 4n² more for dense storage) cannot be allocated — asked for up front, before any
    /// weight is drawn.
    ///
    /// ```
    /// use resq::{ReservoirConfig, seeded_rng};
    /// let config = ReservoirConfig { units: 60, inputs: 2, ..ReservoirConfig::paper() };
    /// let a = config.build(&mut seeded_rng(5))?;
    /// let b = config.build(&mut seeded_rng(5))?;
    /// assert_eq!(a.weights_dense()?, b.weights_dense()?);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn build<R: Rng + ?Sized>(&self, rng: &mut R) -> Result<Reservoir> {
        self.validate()?;
        crate::memory::check_obtainable("reservoir", self.estimated_bytes())?;
        let streams = SubStreams::new(rng);
        let n = self.units;
        let (w, rho) = self.draw_recurrent(&streams)?;
        let w_in = try_random_sparse(
            n,
            self.inputs,
            self.input_density,
            &self.input_weights,
            &mut streams.stream(Stream::Input),
            &mut streams.stream(Stream::InputValues),
        )?
        .to_dense()?;
        drawn_finite("input_weights", &self.input_weights, &w_in)?;
        let mut bias_rng = streams.stream(Stream::Bias);
        let bias: Vec<f64> = (0..n).map(|_| self.bias.sample(&mut bias_rng)).collect();
        drawn_finite("bias", &self.bias, &bias)?;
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

    /// Rejects sizes whose arrays could not even be indexed: W's columns are u32, and
    /// W_in holds `units × inputs` f64 values in two layouts.
    fn check_sizes(&self) -> Result<()> {
        if self.units as u128 > 1 << 32 {
            return Err(Error::TooLarge {
                what: "recurrent weights (units > 2^32)",
                requested_bytes: crate::memory::bytes_of::<f64>(crate::memory::product(
                    self.units, self.units,
                )),
            });
        }
        let w_in = crate::memory::product(self.units, self.inputs);
        crate::memory::checked_len::<[f64; 2]>("input weights", w_in)?;
        Ok(())
    }

    /// The build's peak memory, approximately: W as CSR (12 bytes per expected
    /// non-zero) and its product layout and spectral copy (≤ 12 more, or 4n² dense),
    /// W_in in two f64 layouts, the bias and the row pointers.
    pub(crate) fn estimated_bytes(&self) -> u128 {
        use crate::memory::{bytes_of, product};
        let n = self.units;
        let square = product(n, n);
        let orthogonal = matches!(self.topology, Topology::Orthogonal);
        let nnz = if self.spectral_radius == 0.0 {
            0
        } else if orthogonal {
            square
        } else {
            (square as f64 * self.density * 1.05) as u128
        };
        let dense = match self.storage {
            WeightStorage::Dense => bytes_of::<f32>(square),
            _ => 0,
        };
        // Dense f64 working copies: an orthogonal W is drawn as a QR factor and listed as
        // (row, column, value) triplets; a radius measured by dense eigenvalues copies W
        // and factors it.
        let orthogonal_draw = if orthogonal {
            bytes_of::<[f64; 6]>(square)
        } else {
            0
        };
        let dense_radius = if self.spectral.iterative_options(n).is_none() {
            bytes_of::<[f64; 3]>(square)
        } else {
            0
        };
        bytes_of::<[u8; 24]>(nnz)
            .saturating_add(dense)
            .saturating_add(orthogonal_draw)
            .saturating_add(dense_radius)
            .saturating_add(bytes_of::<[f64; 2]>(product(n, self.inputs)))
            .saturating_add(bytes_of::<[f64; 2]>(n as u128 + 1))
    }

    /// W rescaled to the target radius, and its measured radius.
    fn draw_recurrent(&self, streams: &SubStreams) -> Result<(Csr, f64)> {
        let n = self.units;
        let structured = self
            .topology
            .build(n, self.spectral_radius, streams, self.spectral)?;
        if let Some((w, rho)) = structured {
            // The product runs in f32: a weight beyond its range would be infinite.
            if let Some(v) = w.values.iter().find(|v| !fits_f32(**v)) {
                return Err(Error::InvalidParameter {
                    name: "topology",
                    value: format!("{:?} (a weight of W is {v})", self.topology),
                    expected: "weights within f32 range (the product runs in f32)",
                });
            }
            return Ok((w, rho));
        }
        if self.spectral_radius == 0.0 {
            return Ok((Csr::zeros(n, n)?, 0.0));
        }
        let mut w = try_random_sparse(
            n,
            n,
            self.density,
            &self.weights,
            &mut streams.stream(Stream::Pattern),
            &mut streams.stream(Stream::Values),
        )?;
        drawn_finite("weights", &self.weights, &w.values)?;
        // |W x| ≤ largest · (row length) · |x|: if that bound overflows, so would the
        // spectral run's products. Only the shape of W matters before the rescaling, so
        // such a W is first divided by its largest entry (other Ws are left untouched,
        // bit for bit).
        let mut largest = w.values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let longest_row = w.row_ptr.windows(2).map(|r| r[1] - r[0]).max().unwrap_or(0);
        if !(largest * longest_row as f64).is_finite() {
            w.values.iter_mut().for_each(|v| *v /= largest);
            largest = 1.0;
        }
        let rho0 = measure_radius(&w, 0.0, self.spectral)?;
        // A nilpotent W measures as rounding noise, not exactly 0: rescaling that noise to
        // the target would blow W up by orders of magnitude.
        if rho0.is_nan() || rho0 <= 1e-8 * largest {
            return Err(Error::InvalidParameter {
                name: "spectral_radius",
                value: self.spectral_radius.to_string(),
                expected: "a drawn W with non-zero spectral radius (this W is nilpotent: raise density or units)",
            });
        }
        let scale = self.spectral_radius / rho0;
        w.values.iter_mut().for_each(|v| *v *= scale);
        // The product runs in f32: a rescaled weight beyond its range would be infinite.
        if let Some(v) = w.values.iter().find(|v| !fits_f32(**v)) {
            return Err(Error::InvalidParameter {
                name: "spectral_radius",
                value: format!("{} (a rescaled weight is {v})", self.spectral_radius),
                expected: "a radius whose rescaled weights stay within f32 range",
            });
        }
        Ok((w, rho0 * scale))
    }
}

/// Whether `v` is finite and stays finite as an f32.
pub(crate) fn fits_f32(v: f64) -> bool {
    v.is_finite() && v.abs() <= f32::MAX as f64
}

/// A build whose drawn weights are not all finite is an error (such a reservoir could
/// not be saved: JSON has no infinities).
fn drawn_finite(
    name: &'static str,
    distribution: &WeightDistribution,
    drawn: &[f64],
) -> Result<()> {
    match crate::simd::first_non_finite_f64(drawn) {
        None => Ok(()),
        Some(index) => Err(Error::InvalidParameter {
            name,
            value: format!("{distribution:?} (draw {index} is {})", drawn[index]),
            expected: "a distribution whose draws are finite",
        }),
    }
}

/// `max |λ + shift|` over W's eigenvalues by the configured method. A W (and shift) of
/// extreme magnitude is measured scaled by a power of two (see
/// [`dense_radius`](spectral::dense_radius)); any other is measured as it is.
fn measure_radius(w: &Csr, shift: f64, method: SpectralMethod) -> Result<f64> {
    let magnitude = w.values.iter().fold(shift.abs(), |m, v| m.max(v.abs()));
    let Some(power) = spectral::scaling_for(magnitude) else {
        return measure_radius_as_is(w, shift, method);
    };
    let mut scaled = w.clone();
    scaled.values.iter_mut().for_each(|v| *v *= power);
    let radius = measure_radius_as_is(&scaled, shift * power, method)?;
    spectral::unscaled_radius(radius, power, magnitude)
}

fn measure_radius_as_is(w: &Csr, shift: f64, method: SpectralMethod) -> Result<f64> {
    let Some(options) = method.iterative_options(w.rows) else {
        return spectral::dense_radius(w.rows, &w.to_dense()?, shift);
    };
    let options = spectral::ArnoldiOptions { shift, ..options };
    if let Some(scale) = kernel::single_magnitude(&w.values)
        && SignedSlices::fits(w.rows)
    {
        // The step's sliced layout, in f64.
        let slices = SignedSlices::new(w);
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
/// States are f64; the recurrent product `W x` runs in f32 by default (an f32 copy of x
/// times W's values as f32, summed in f32) and in f64 with
/// [`ProductPrecision::F64`] — see [`ReservoirConfig::precision`].
///
/// Built by [`ReservoirConfig::build`] (so its config is valid) or deserialized (which
/// validates). Immutable: states live in [`State`]s, so one reservoir can drive many runs.
///
/// **Files** (feature `serde`; [`resq::io`](crate::io) loads and saves them with typed
/// errors). A file holds the config, W (CSR), W_in, b, ρ(W), the effective radius once
/// computed, and a checksum: the FNV-1a hash of the shape, α, the activation, the radii
/// and the bits of W, W_in and b. Loading checks the structure (CSR invariants, lengths
/// against the config, finite values, W within f32 range, the memory the layout needs)
/// and then recomputes the checksum in O(nnz + n · inputs), so a file whose W was scaled
/// or whose radii were edited is rejected instead of reporting a ρ that W does not have.
/// A file without checksum (written before it existed) loads too: its ρ(W) is recomputed
/// by the config's [`SpectralMethod`] (the cost of a build's) and compared, and its stored
/// effective radius is discarded and recomputed on first use. The checksum is over the
/// parsed values, so text must be parsed exactly (serde_json's `float_roundtrip`, which
/// resq enables). It leaves out, on purpose, the fields a user may edit in a file: how
/// the step is computed (`storage`, `precision`, `spectral`; storage and precision change
/// the product's rounding, not the model) and how the stored W, W_in and b were drawn
/// (`density`, `input_density`, the distributions, `topology`: they record the draw; the
/// stored arrays are what runs, and loading checks those fields for validity only).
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
    derive(serde::Deserialize),
    serde(try_from = "serde_impl::ReservoirData")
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
    /// The largest state and input magnitudes a step accepts.
    limits: StepLimits,
    /// Per input, how many leading units its W_in column does not reach: candidates that
    /// vary only such inputs share those units' next state.
    unreached_prefix: Vec<usize>,
}

/// `e` with its element index moved by `offset` (for errors found in one row of a larger
/// output).
fn shift_index(e: Error, offset: usize) -> Error {
    match e {
        Error::NotFinite { what, index } => Error::NotFinite {
            what,
            index: index + offset,
        },
        Error::OutOfRange {
            what,
            index,
            value,
            limit,
        } => Error::OutOfRange {
            what,
            index: index + offset,
            value,
            limit,
        },
        other => other,
    }
}

/// The magnitudes below which a step cannot overflow, so that its result is finite.
///
/// `|W x|` is at most the largest absolute row sum of W times `max |x|`, and the product
/// runs in f32 (or f64): states are accepted up to half the product's range over that row
/// sum. Inputs are accepted up to a quarter of f64's range over the largest absolute row
/// sum of W_in. The pre-activation is then finite, and so is the next state (for every
/// activation: tanh is bounded, the identity passes a finite value on).
#[derive(Debug, Clone, Copy, PartialEq)]
struct StepLimits {
    state: f64,
    input: f64,
}

impl StepLimits {
    fn new(w: &Csr, w_in: &[f64], inputs: usize, precision: ProductPrecision) -> Self {
        let range = match precision {
            ProductPrecision::F64 => f64::MAX,
            _ => f64::from(f32::MAX),
        };
        let row_sum = w
            .row_ptr
            .windows(2)
            .map(|r| w.values[r[0]..r[1]].iter().map(|v| v.abs()).sum::<f64>())
            .fold(1.0f64, f64::max);
        let input_row_sum = w_in
            .chunks_exact(inputs.max(1))
            .map(|row| row.iter().map(|v| v.abs()).sum::<f64>())
            .fold(1.0f64, f64::max);
        StepLimits {
            state: range / 2.0 / row_sum,
            input: f64::MAX / 4.0 / input_row_sum,
        }
    }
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
        let kernel = Kernel::new(&w, config.storage, config.precision);
        let limits = StepLimits::new(&w, &w_in, m, config.precision);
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
            limits,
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
    /// state has been stepped once. The product `W x` runs in the config's
    /// [`ProductPrecision`] (f32 by default); the rest of the step in f64.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] if `state` or `input` has the wrong length;
    /// [`Error::NotFinite`] for a NaN or infinite input (or state); [`Error::OutOfRange`]
    /// for a finite input or state so large that the step could overflow (states beyond
    /// half the product's range over W's largest absolute row sum; inputs beyond a quarter
    /// of f64's range over W_in's). So an `Ok` state is always finite. The state is
    /// unchanged on error.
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
        check_bounded("input", input, self.limits.input)?;
        check_bounded("state", state.as_slice(), self.limits.state)?;
        self.step_unchecked(state, input);
        Ok(())
    }

    /// [`step`](Self::step) without the finiteness scans: a NaN or infinite input or
    /// state propagates into the state. The lengths are still checked (two comparisons,
    /// negligible against the O(nnz) step), so a wrong length is a panic, never a read out
    /// of bounds or a silently wrong state.
    ///
    /// # Panics
    /// If `state` does not have [`units`](Self::units) entries or `input` does not have
    /// [`inputs`](Self::inputs) entries.
    ///
    /// ```
    /// let r = resq::ReservoirConfig { units: 8, inputs: 1, density: 0.5, ..Default::default() }.build(&mut resq::seeded_rng(0))?;
    /// let mut x = r.zero_state();
    /// r.step_unchecked(&mut x, &[0.3]);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn step_unchecked(&self, state: &mut State, input: &[f64]) {
        self.assert_lengths(state, input, "input");
        let State { x, pre, table } = state;
        pre.resize(x.len(), 0.0);
        self.kernel.product(x, table, pre);
        kernel::add_bias_and_inputs(pre, &self.bias, &self.w_in_columns, input, &[]);
        kernel::activate_leak_in_place(x, pre, self.config.leak_rate, self.config.activation);
    }

    /// Drives the reservoir from x = 0 through `inputs` (row-major T × inputs) and returns
    /// the T states after each input (row-major T × units). O(T · (nnz(W) + n · inputs)).
    /// Each step's product `W x` runs in the config's [`ProductPrecision`] (f32 by
    /// default), as in [`step`](Self::step).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] if `inputs.len()` is not a multiple of the input
    /// dimension; [`Error::NotFinite`] for a NaN or infinite input; [`Error::OutOfRange`]
    /// for an input beyond [`step`](Self::step)'s bound, or (linear activation only) for a
    /// state that grew past it: the reservoir diverged, and the index says where;
    /// [`Error::TooLarge`] if the T × n states cannot be allocated.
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
        check_bounded("inputs", inputs, self.limits.input)?;
        let mut state = self.zero_state();
        let mut states = crate::memory::try_with_capacity::<f64>(
            "reservoir states",
            crate::memory::product(inputs.len() / m, self.units()),
        )?;
        // A tanh state stays in [−1, 1]; a linear one can grow past the product's range.
        let bounded = matches!(
            self.config.activation,
            Activation::Tanh | Activation::TanhExact
        );
        for u in inputs.chunks_exact(m) {
            if !bounded {
                let start = states.len().saturating_sub(state.len());
                check_bounded(
                    "states (a linear reservoir diverged; index into the returned states)",
                    state.as_slice(),
                    self.limits.state,
                )
                .map_err(|e| shift_index(e, start))?;
            }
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
    /// repeated index; [`Error::NotFinite`] for NaN/inf in the inputs or state;
    /// [`Error::OutOfRange`] as for [`step`](Self::step); [`Error::TooLarge`] if the
    /// candidates × units states cannot be allocated.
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
        check_bounded("input", base_input, self.limits.input)?;
        check_bounded("alternatives", alternatives, self.limits.input)?;
        check_bounded("state", state.as_slice(), self.limits.state)?;
        let count = alternatives.len() / varied.len();
        crate::memory::try_reserve_total(
            &mut out.states,
            "candidate states",
            crate::memory::product(count, self.units()),
        )?;
        self.candidates_unchecked(state, base_input, varied, alternatives, out);
        Ok(())
    }

    /// The length checks of the unchecked functions.
    fn assert_lengths(&self, state: &State, input: &[f64], input_name: &str) {
        assert!(
            state.len() == self.units() && input.len() == self.inputs(),
            "state has {} units and {input_name} {} values; the reservoir has {} units and {} inputs",
            state.len(),
            input.len(),
            self.units(),
            self.inputs()
        );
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

    /// [`candidates`](Self::candidates) without the finiteness scans (NaN or infinite
    /// values propagate into the candidates) and without the check that `varied` has no
    /// repeated index (a repeated index adds its column twice), and with the candidates'
    /// states allocated as any `Vec` (a failure aborts). Lengths and indices are still
    /// checked.
    ///
    /// # Panics
    /// If `state` does not have [`units`](Self::units) entries, `base_input` does not have
    /// [`inputs`](Self::inputs) entries, `varied` is empty or holds an index ≥ inputs, or
    /// `alternatives.len()` is not a multiple of `varied.len()`.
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
        self.assert_lengths(state, base_input, "base_input");
        assert!(
            !varied.is_empty() && varied.iter().all(|&c| c < self.inputs()),
            "varied must list input indices < {} (got {varied:?})",
            self.inputs()
        );
        assert!(
            alternatives.len().is_multiple_of(varied.len()),
            "alternatives has {} values, not a multiple of varied's {}",
            alternatives.len(),
            varied.len()
        );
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
    /// # Errors
    /// [`Error::TooLarge`] if the n² values cannot be allocated.
    ///
    /// ```
    /// let r = resq::ReservoirConfig { units: 10, inputs: 1, density: 0.5, ..Default::default() }.build(&mut resq::seeded_rng(0))?;
    /// assert_eq!(r.weights_dense()?.len(), 100);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn weights_dense(&self) -> Result<Vec<f64>> {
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
    /// # Panics
    /// If the `units` values cannot be allocated, as any `Vec` (a reservoir's own
    /// [`zero_state`](Reservoir::zero_state) is as large as the reservoir it built).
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
        assert_eq!(
            state.len(),
            self.units,
            "commit into a state of {} units from candidates of {}",
            state.len(),
            self.units
        );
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
