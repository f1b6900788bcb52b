//! Serialization of a trained [`Esn`], validated on load.

use super::{Esn, EsnConfig};
use crate::error::invalid_model;
use crate::{Error, Readout, Reservoir};

/// The stored form: the configuration, the reservoir and the readout (each of which
/// validates itself), checked against each other on load.
#[derive(serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct EsnData {
    // Validated by `Esn::from_parts`, whose errors name the model.
    #[serde(with = "EsnConfig")]
    config: EsnConfig,
    reservoir: Reservoir,
    readout: Readout,
}

impl From<Esn> for EsnData {
    fn from(esn: Esn) -> Self {
        EsnData {
            config: esn.config,
            reservoir: esn.reservoir,
            readout: esn.readout,
        }
    }
}

impl TryFrom<EsnData> for Esn {
    type Error = Error;

    fn try_from(data: EsnData) -> Result<Self, Error> {
        Esn::from_parts(data.config, data.reservoir, data.readout)
            .map_err(|e| crate::io::rejected("esn", e))
    }
}

impl Esn {
    /// The loaded parts, checked against each other.
    fn from_parts(
        config: EsnConfig,
        reservoir: Reservoir,
        readout: Readout,
    ) -> Result<Self, Error> {
        config.validate()?;
        if *reservoir.config() != config.reservoir_config() {
            return Err(invalid_model(
                "esn",
                "reservoir.config",
                "the configuration the model's config builds",
                "a different reservoir configuration",
            ));
        }
        if readout.n_features() != config.features() || readout.n_outputs() != config.outputs {
            return Err(invalid_model(
                "esn",
                "readout",
                format!(
                    "{} features × {} outputs",
                    config.features(),
                    config.outputs
                ),
                format!("{} × {}", readout.n_features(), readout.n_outputs()),
            ));
        }
        if !config.learner.fits_intercept(&config.ridge)
            && readout.intercept().iter().any(|&b| b != 0.0)
        {
            return Err(invalid_model(
                "esn",
                "readout.intercept",
                "zeros (the learner fits no intercept)",
                "a non-zero intercept",
            ));
        }
        Ok(Esn::assemble(config, reservoir, readout))
    }
}
