//! Serialization of a built [`Reservoir`] through plain mirror types (faer and the kernel
//! layouts are not serialized: the kernel is rebuilt from W on loading).
//!
//! Loading validates everything a corrupt or hand-edited file could break, before
//! anything is built from it: the config, W's CSR structure, every array's length against
//! the config's shape, finiteness (W within f32 range, since the product runs in f32),
//! the radii, and the memory the kernel will take. Values that are consistent but wrong
//! (W scaled by 3, an edited effective radius) are caught by a checksum: saving stores
//! the FNV-1a hash of everything that determines the dynamics, and loading recomputes it.
//! Files written before the checksum existed load too; for them ρ(W) is recomputed by the
//! config's method and compared, and a stored effective radius is discarded (it is
//! recomputed on first use).

use super::{Activation, ProductPrecision, Reservoir, ReservoirConfig, WeightStorage, fits_f32};
use crate::checksum::Fnv1a;
use crate::error::invalid_model;
use crate::init::Csr;
use crate::{Error, Result};
use serde::{Deserialize, Serialize};

/// Relative tolerance between the stored ρ(W) and the config's target, or the recomputed
/// ρ(W) of a file without checksum.
const RADIUS_TOLERANCE: f64 = 1e-6;

const WHAT: &str = "reservoir";

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ReservoirData {
    // Checked by the reservoir's validation, which names its fields `config.…`.
    #[serde(with = "ReservoirConfig")]
    config: ReservoirConfig,
    weights: CsrData,
    input_weights: Vec<f64>,
    bias: Vec<f64>,
    spectral_radius: f64,
    /// `None` (null) if it had not been computed yet: it is then computed on first use.
    effective_spectral_radius: Option<f64>,
    /// FNV-1a hash of the dynamics ([`checksum`]); absent in files of resq 0.1.0.
    #[serde(default)]
    checksum: Option<u64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CsrData {
    rows: usize,
    cols: usize,
    row_ptr: Vec<usize>,
    col_idx: Vec<u32>,
    values: Vec<f64>,
}

/// The stored form, borrowed: saving a large reservoir copies none of its arrays.
#[derive(Serialize)]
struct StoredReservoir<'a> {
    config: &'a ReservoirConfig,
    weights: StoredCsr<'a>,
    input_weights: &'a [f64],
    bias: &'a [f64],
    spectral_radius: f64,
    effective_spectral_radius: Option<f64>,
    /// Always `Some`: the loading side's type, so that formats that are not
    /// self-describing (postcard, bincode) read back what was written.
    checksum: Option<u64>,
}

#[derive(Serialize)]
struct StoredCsr<'a> {
    rows: usize,
    cols: usize,
    row_ptr: &'a [usize],
    col_idx: &'a [u32],
    values: &'a [f64],
}

impl Serialize for Reservoir {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let effective = self.effective_rho.get().copied();
        let w = &self.w;
        StoredReservoir {
            config: &self.config,
            weights: StoredCsr {
                rows: w.rows,
                cols: w.cols,
                row_ptr: &w.row_ptr,
                col_idx: &w.col_idx,
                values: &w.values,
            },
            input_weights: &self.w_in,
            bias: &self.bias,
            spectral_radius: self.rho,
            effective_spectral_radius: effective,
            checksum: Some(checksum(
                &self.config,
                w,
                &self.w_in,
                &self.bias,
                self.rho,
                effective,
            )),
        }
        .serialize(serializer)
    }
}

impl TryFrom<ReservoirData> for Reservoir {
    type Error = Error;

    fn try_from(d: ReservoirData) -> Result<Self> {
        validated(d).map_err(|e| crate::io::rejected(WHAT, e))
    }
}

fn validated(d: ReservoirData) -> Result<Reservoir> {
    {
        d.config.validate().map_err(|e| part_error("config", e))?;
        let (n, m) = (d.config.units, d.config.inputs);
        let CsrData {
            rows,
            cols,
            row_ptr,
            col_idx,
            values,
        } = d.weights;
        if rows != n || cols != n {
            return Err(invalid_model(
                WHAT,
                "weights.rows, weights.cols",
                format!("shape {n} × {n} (config.units)"),
                format!("{rows} × {cols}"),
            ));
        }
        let w =
            Csr::new(rows, cols, row_ptr, col_idx, values).map_err(|e| part_error("weights", e))?;
        if let Some(k) = w.values.iter().position(|v| !fits_f32(*v)) {
            return Err(invalid_model(
                WHAT,
                format!("weights.values[{k}]"),
                "within f32 range (the product runs in f32)",
                w.values[k].to_string(),
            ));
        }
        check_array("input_weights", n * m, &d.input_weights)?;
        check_array("bias", n, &d.bias)?;
        crate::memory::check_obtainable("reservoir", kernel_bytes(&d.config, &w))?;
        check_radii(
            &d.config,
            &w,
            d.spectral_radius,
            d.effective_spectral_radius,
        )?;
        let mut effective = d.effective_spectral_radius;
        match d.checksum {
            Some(stored) => {
                let computed = checksum(
                    &d.config,
                    &w,
                    &d.input_weights,
                    &d.bias,
                    d.spectral_radius,
                    effective,
                );
                let covers = "the weights, radii and config";
                crate::checksum::verify(WHAT, Some(stored), computed, covers)?;
            }
            None => {
                check_measured_radius(&d.config, &w, d.spectral_radius)?;
                effective = None;
            }
        }
        Ok(Reservoir::assemble(
            d.config,
            w,
            d.input_weights,
            d.bias,
            d.spectral_radius,
            effective,
        ))
    }
}

fn part_error(part: &str, e: Error) -> Error {
    crate::error::in_part(WHAT, part, e)
}

fn check_array(field: &'static str, expected: usize, values: &[f64]) -> Result<()> {
    if values.len() != expected {
        return Err(invalid_model(
            WHAT,
            field,
            format!("{expected} values (from config.units and config.inputs)"),
            format!("{} values", values.len()),
        ));
    }
    match crate::simd::first_non_finite_f64(values) {
        Some(k) => Err(invalid_model(
            WHAT,
            format!("{field}[{k}]"),
            "finite",
            values[k].to_string(),
        )),
        None => Ok(()),
    }
}

/// Bytes the kernel and W_in layouts built from `w` take, at most (4 n² for a dense
/// layout, which `Auto` chooses only for n ≤ 4096).
fn kernel_bytes(config: &ReservoirConfig, w: &Csr) -> u128 {
    use crate::memory::{bytes_of, product};
    let n = config.units;
    let dense = match config.storage {
        WeightStorage::Dense => bytes_of::<f32>(product(n, n)),
        _ => 0,
    };
    bytes_of::<[u8; 24]>(w.nnz() as u128)
        .saturating_add(dense)
        .saturating_add(bytes_of::<f64>(product(n, config.inputs)))
}

impl Reservoir {
    /// The file checksum without the lazily computed effective radius (which a file may
    /// or may not hold): what the ESN and agent files bind their parts with.
    pub(crate) fn dynamics_checksum(&self) -> u64 {
        checksum(
            &self.config,
            &self.w,
            &self.w_in,
            &self.bias,
            self.rho,
            None,
        )
    }
}

/// FNV-1a (64 bit) over the bits of everything that determines the dynamics, in a fixed
/// order: the shape, α, the activation, the product's precision and storage (both
/// change the rounding, which a closed loop can amplify), the target radius, W, W_in, b
/// and both radii. O(nnz + n · inputs).
fn checksum(
    config: &ReservoirConfig,
    w: &Csr,
    w_in: &[f64],
    bias: &[f64],
    rho: f64,
    effective: Option<f64>,
) -> u64 {
    let mut hash = Fnv1a::new();
    let activation = match config.activation {
        Activation::Tanh => 0,
        Activation::TanhExact => 1,
        Activation::Identity => 2,
    };
    let precision = match config.precision {
        ProductPrecision::F32 => 0,
        ProductPrecision::F64 => 1,
    };
    let storage = match config.storage {
        WeightStorage::Auto => 0,
        WeightStorage::Sparse => 1,
        WeightStorage::Dense => 2,
    };
    hash.words([
        config.units as u64,
        config.inputs as u64,
        activation,
        precision,
        storage,
    ]);
    hash.floats(&[config.leak_rate, config.spectral_radius, rho]);
    hash.words([effective.map_or(u64::MAX, f64::to_bits)]);
    hash.words(w.row_ptr.iter().map(|&p| p as u64));
    hash.words(w.col_idx.iter().map(|&c| u64::from(c)));
    hash.floats(&w.values);
    hash.floats(w_in);
    hash.floats(bias);
    hash.finish()
}

/// A file without checksum: ρ(W) recomputed by the config's method must match the stored
/// one (one eigenvalue run, the cost of a build's).
fn check_measured_radius(config: &ReservoirConfig, w: &Csr, rho: f64) -> Result<()> {
    if w.nnz() == 0 {
        return Ok(()); // check_radii requires the target 0 then
    }
    let measured = super::measure_radius(w, 0.0, config.spectral)
        .map_err(|e| part_error("spectral_radius", e))?;
    let close = (measured - rho).abs() <= RADIUS_TOLERANCE * measured.max(rho);
    if !close {
        return Err(invalid_model(
            WHAT,
            "spectral_radius",
            format!("ρ(W) recomputed from the weights, {measured}"),
            rho.to_string(),
        ));
    }
    Ok(())
}

/// The stored radii must be those the config asks for, and the effective radius within
/// its bound.
fn check_radii(config: &ReservoirConfig, w: &Csr, rho: f64, effective: Option<f64>) -> Result<()> {
    let target = config.spectral_radius;
    if !config.topology.follows_spectral_radius() {
        // A deterministic topology's weights fix ρ; there is no target to compare with.
    } else if target == 0.0 {
        if w.nnz() != 0 || rho != 0.0 {
            return Err(invalid_model(
                WHAT,
                "weights, spectral_radius",
                "W = 0 and ρ = 0 (config.spectral_radius is 0)",
                format!("{} non-zeros and ρ = {rho}", w.nnz()),
            ));
        }
    } else if (rho - target).abs().is_nan() || (rho - target).abs() > RADIUS_TOLERANCE * target {
        return Err(invalid_model(
            WHAT,
            "spectral_radius",
            format!("the config's spectral radius, {target}"),
            rho.to_string(),
        ));
    }
    let alpha = config.leak_rate;
    let bound = (1.0 - alpha) + alpha * rho;
    let Some(effective) = effective else {
        return Ok(());
    };
    if !(effective.is_finite() && effective >= 0.0 && effective <= bound * (1.0 + 1e-9)) {
        return Err(invalid_model(
            WHAT,
            "effective_spectral_radius",
            format!("an effective spectral radius in [0, 1 − α + αρ = {bound}]"),
            effective.to_string(),
        ));
    }
    Ok(())
}
