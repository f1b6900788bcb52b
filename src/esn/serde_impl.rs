//! Serialization of a trained [`Esn`], validated on load.

use super::{Esn, EsnConfig, ReadoutMismatch, readout_mismatch};
use crate::error::invalid_model;
use crate::readout::ReadoutMirror;
use crate::{Error, Readout, Reservoir};

/// The stored form: the configuration, the reservoir and the readout (each of which
/// validates itself), checked against each other on load.
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct EsnData {
    // Validated by `Esn::from_parts`, whose errors name the model.
    #[serde(with = "EsnConfig")]
    config: EsnConfig,
    reservoir: Reservoir,
    /// Converted after parsing, to know whether it stored a checksum.
    readout: ReadoutMirror,
    /// FNV-1a hash ([`checksum`]) of what the parts' own checks leave out; absent in
    /// files written before checksums existed (whose readout has none either), which
    /// load without it.
    #[serde(default)]
    checksum: Option<u64>,
}

/// The stored form, borrowed (saving copies nothing).
#[derive(serde::Serialize)]
struct StoredEsn<'a> {
    config: &'a EsnConfig,
    reservoir: &'a Reservoir,
    readout: &'a Readout,
    /// Always `Some`: the loading side's type, so that formats that are not
    /// self-describing (postcard, bincode) read back what was written.
    checksum: Option<u64>,
}

impl serde::Serialize for Esn {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        StoredEsn {
            config: &self.config,
            reservoir: &self.reservoir,
            readout: &self.readout,
            checksum: Some(checksum(self)),
        }
        .serialize(serializer)
    }
}

impl TryFrom<EsnData> for Esn {
    type Error = Error;

    fn try_from(data: EsnData) -> Result<Self, Error> {
        let readout_has_checksum = data.readout.has_checksum();
        let readout = Readout::try_from(data.readout)?;
        let esn = Esn::from_parts(data.config, data.reservoir, readout)
            .map_err(|e| crate::io::rejected("esn", e))?;
        let covers = "the outputs, feedback, reservoir and readout";
        let computed = checksum(&esn);
        crate::checksum::verify_whole(
            "esn",
            data.checksum,
            readout_has_checksum,
            computed,
            covers,
        )?;
        Ok(esn)
    }
}

/// FNV-1a over what determines the model's outputs beyond what its parts' own
/// checksums cover: the output count, whether the readout reads the input, the feedback
/// scaling (which multiplies the fed-back value), and the reservoir's and the readout's
/// hashes, so that a part taken from another model of the same shape is caught. The
/// training-only settings (washout, λ, noise, `sum_parts`) are left out: they may be
/// edited before a re-fit.
fn checksum(esn: &Esn) -> u64 {
    let config = &esn.config;
    let mut hash = crate::checksum::Fnv1a::new();
    hash.words([
        config.outputs as u64,
        u64::from(config.input_to_readout),
        config.feedback_scaling.map_or(u64::MAX, f64::to_bits),
        esn.reservoir.dynamics_checksum(),
        esn.readout.checksum(),
    ]);
    hash.finish()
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
        match readout_mismatch(&config, &readout) {
            Some(ReadoutMismatch::Shape) => Err(invalid_model(
                "esn",
                "readout",
                format!(
                    "{} features × {} outputs",
                    config.features(),
                    config.outputs
                ),
                format!("{} × {}", readout.n_features(), readout.n_outputs()),
            )),
            Some(ReadoutMismatch::Intercept) => Err(invalid_model(
                "esn",
                "readout.intercept",
                "zeros (the learner fits no intercept)",
                "a non-zero intercept",
            )),
            None => Ok(Esn::assemble(config, reservoir, readout)),
        }
    }
}
