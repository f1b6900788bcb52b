//! Serialization of a built [`Reservoir`] through plain mirror types (faer and the kernel
//! layouts are not serialized: the kernel is rebuilt from W on loading). Loading validates
//! everything a corrupt or hand-edited file could break.

use super::{Reservoir, ReservoirConfig};
use crate::Error;
use crate::init::Csr;
use serde::{Deserialize, Serialize};

/// Relative tolerance between the stored ρ(W) and the config's target.
const RADIUS_TOLERANCE: f64 = 1e-6;

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ReservoirData {
    config: ReservoirConfig,
    weights: CsrData,
    input_weights: Vec<f64>,
    bias: Vec<f64>,
    spectral_radius: f64,
    /// `None` (null) if it had not been computed yet: it is then computed on first use.
    effective_spectral_radius: Option<f64>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CsrData {
    rows: usize,
    cols: usize,
    row_ptr: Vec<usize>,
    col_idx: Vec<u32>,
    values: Vec<f64>,
}

impl From<Reservoir> for ReservoirData {
    fn from(r: Reservoir) -> Self {
        let Csr {
            rows,
            cols,
            row_ptr,
            col_idx,
            values,
        } = r.w;
        Self {
            config: r.config,
            weights: CsrData {
                rows,
                cols,
                row_ptr,
                col_idx,
                values,
            },
            input_weights: r.w_in,
            bias: r.bias,
            spectral_radius: r.rho,
            effective_spectral_radius: r.effective_rho.get().copied(),
        }
    }
}

impl TryFrom<ReservoirData> for Reservoir {
    type Error = Error;

    fn try_from(d: ReservoirData) -> Result<Self, Error> {
        d.config.validate()?;
        let (n, m) = (d.config.units, d.config.inputs);
        let CsrData {
            rows,
            cols,
            row_ptr,
            col_idx,
            values,
        } = d.weights;
        let w = Csr {
            rows,
            cols,
            row_ptr,
            col_idx,
            values,
        };
        if w.rows != n || w.cols != n {
            return Err(model(
                "recurrent weights",
                format!("shape {}×{}, config says {n}×{n}", w.rows, w.cols),
            ));
        }
        w.validate()?;
        crate::error::check_len("input_weights", n * m, d.input_weights.len())?;
        crate::error::check_finite("input_weights", &d.input_weights)?;
        crate::error::check_len("bias", n, d.bias.len())?;
        crate::error::check_finite("bias", &d.bias)?;
        check_radii(
            &d.config,
            &w,
            d.spectral_radius,
            d.effective_spectral_radius,
        )?;
        Ok(Reservoir::assemble(
            d.config,
            w,
            d.input_weights,
            d.bias,
            d.spectral_radius,
            d.effective_spectral_radius,
        ))
    }
}

fn model(what: &'static str, reason: String) -> Error {
    Error::InvalidModel { what, reason }
}

/// The stored radii must be those the config asks for (they are not recomputed: that
/// would cost as much as a build).
fn check_radii(
    config: &ReservoirConfig,
    w: &Csr,
    rho: f64,
    effective: Option<f64>,
) -> Result<(), Error> {
    let target = config.spectral_radius;
    if !config.topology.follows_spectral_radius() {
        // A deterministic topology's weights fix ρ; there is no target to compare with.
    } else if target == 0.0 {
        if w.nnz() != 0 || rho != 0.0 {
            return Err(model(
                "spectral radius",
                format!(
                    "target 0 needs W = 0, found {} non-zeros and ρ = {rho}",
                    w.nnz()
                ),
            ));
        }
    } else if (rho - target).abs() > RADIUS_TOLERANCE * target || rho.is_nan() {
        return Err(model(
            "spectral radius",
            format!("stored ρ = {rho}, config target {target}"),
        ));
    }
    let alpha = config.leak_rate;
    let bound = (1.0 - alpha) + alpha * rho;
    let Some(effective) = effective else {
        return Ok(());
    };
    if !(effective.is_finite() && effective >= 0.0 && effective <= bound * (1.0 + 1e-9)) {
        return Err(model(
            "effective spectral radius",
            format!("{effective} is not in [0, 1 − α + αρ = {bound}]"),
        ));
    }
    Ok(())
}
