//! Serialization of a trained [`Esn`], validated on load.

use super::{Esn, EsnConfig};
use crate::{Error, Readout, Reservoir};

/// The stored form: the configuration, the reservoir and the readout (each of which
/// validates itself), checked against each other on load.
#[derive(serde::Serialize, serde::Deserialize)]
pub(super) struct EsnData {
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
        let EsnData {
            config,
            reservoir,
            readout,
        } = data;
        config.validate()?;
        let invalid = |what, reason: String| Err(Error::InvalidModel { what, reason });
        if *reservoir.config() != config.reservoir_config() {
            return invalid(
                "esn reservoir",
                "the reservoir's configuration differs from the model's".into(),
            );
        }
        if readout.n_features() != config.features() || readout.n_outputs() != config.outputs {
            return invalid(
                "esn readout",
                format!(
                    "expected {} features × {} outputs, found {} × {}",
                    config.features(),
                    config.outputs,
                    readout.n_features(),
                    readout.n_outputs()
                ),
            );
        }
        if !config.ridge.fit_intercept && readout.intercept().iter().any(|&b| b != 0.0) {
            return invalid(
                "esn readout",
                "non-zero intercept although fit_intercept is false".into(),
            );
        }
        Ok(Esn::assemble(config, reservoir, readout))
    }
}
