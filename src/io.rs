//! Loading and saving models and configs as JSON, with typed errors (feature `serde`).
//!
//! The models ([`Reservoir`](crate::Reservoir), [`Readout`](crate::Readout),
//! [`Esn`](crate::Esn), [`TrainedAgent`](crate::TrainedAgent)) and the configs with a
//! `validate` ([`ReservoirConfig`](crate::ReservoirConfig), [`EsnConfig`](crate::EsnConfig),
//! [`FittedQConfig`](crate::FittedQConfig), [`Ridge`](crate::Ridge),
//! [`RlsConfig`](crate::readout::RlsConfig), [`LmsConfig`](crate::readout::LmsConfig),
//! [`EpsilonSchedule`](crate::EpsilonSchedule)) validate themselves while they are
//! deserialized, by serde_json or any other format; the other serializable types (a
//! [`MemoryCapacityConfig`](crate::memory_capacity::MemoryCapacityConfig), a lone weight
//! distribution) are checked where they are used. These entry points report a rejected file
//! as [`Error::InvalidModel`] naming the part, the field, what it should be and what was
//! found, with the parser's error as its [`source`](std::error::Error::source); a file
//! that cannot be read or written is [`Error::Io`]. Saving re-reads what it wrote in
//! memory first, so it never writes a file that loading would reject.
//!
//! Each model file also stores an FNV-1a checksum of what decides its outputs (a
//! reservoir's W, W_in, b, radii, leak rate, activation, product precision and weight
//! storage — the last two change only the rounding, which a closed loop can amplify; a
//! readout's weights and intercept; an ESN's feedback scaling and its two parts' hashes;
//! an agent's action encoding and its two parts' hashes), so a consistent edit — a weight
//! ×10, a flipped bit that stays finite, a part moved in from another model of the same
//! shape — is rejected with `field = "checksum"`. Settings that only steer training
//! (washout, λ, noise, the ε schedule, …) are not covered and may be edited before a
//! re-fit. Files written before the checksums existed (none in any part) load unchecked;
//! an ESN or agent file whose readout has a checksum must have its own too, so deleting
//! that one alone is caught. The checksum is a `u64`: a format or tool that cannot hold
//! one exactly (TOML, or a JSON tool that reads numbers as doubles) breaks the file; JSON
//! through this module keeps it, and so does postcard, a format that is not
//! self-describing (a test round-trips every model type through it).
//!
//! ```
//! use resq::{ReservoirConfig, Reservoir, io};
//! let reservoir = ReservoirConfig { units: 30, inputs: 2, ..ReservoirConfig::paper() }
//!     .build(&mut resq::seeded_rng(0))?;
//! let path = std::env::temp_dir().join("resq-io-doc-reservoir.json");
//! io::save_json(&reservoir, &path)?;
//! let loaded: Reservoir = io::load_json(&path)?;
//! assert_eq!(loaded.weights(), reservoir.weights());
//!
//! let json = std::fs::read_to_string(&path)?.replacen("\"leak_rate\":0.1", "\"leak_rate\":0.5", 1);
//! let err = io::from_json_str::<Reservoir>(&json).unwrap_err();
//! assert!(matches!(err, resq::Error::InvalidModel { ref field, .. } if field == "checksum"));
//! # std::fs::remove_file(&path)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::cell::RefCell;
use std::io::{Read, Write};
use std::path::Path;

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::{Error, Result};

/// What a validation inside deserialization rejected, kept for the loader's error (serde
/// itself passes errors on as text only).
struct Rejection {
    what: &'static str,
    field: String,
    expected: String,
    found: String,
}

thread_local! {
    static REJECTION: RefCell<Option<Rejection>> = const { RefCell::new(None) };
}

/// Implements `Serialize` and a validating `Deserialize` for a config type whose serde
/// derive carries `#[serde(remote = "Self")]` (which makes the derived code the inherent
/// `Type::serialize` / `Type::deserialize`): a loaded config is checked by its
/// `validate()`, and a rejection names `$what`.
macro_rules! validated_on_load {
    ($type:ty, $what:literal) => {
        impl serde::Serialize for $type {
            fn serialize<S: serde::Serializer>(
                &self,
                serializer: S,
            ) -> std::result::Result<S::Ok, S::Error> {
                <$type>::serialize(self, serializer)
            }
        }

        impl<'de> serde::Deserialize<'de> for $type {
            fn deserialize<D: serde::Deserializer<'de>>(
                deserializer: D,
            ) -> std::result::Result<Self, D::Error> {
                let value = <$type>::deserialize(deserializer)?;
                value
                    .validate()
                    .map_err(|e| serde::de::Error::custom(crate::io::rejected($what, e)))?;
                Ok(value)
            }
        }
    };
}
pub(crate) use validated_on_load;

/// Records `e` as the reason a deserialization fails (the first, innermost one wins) and
/// returns it; every validating `TryFrom` of a mirror type calls this.
pub(crate) fn rejected(what: &'static str, e: Error) -> Error {
    let what = match &e {
        Error::InvalidModel { what, .. } => what,
        _ => what,
    };
    let (field, expected, found) = crate::error::describe(&e);
    let rejection = Rejection {
        what,
        field,
        expected,
        found,
    };
    REJECTION.with(|r| {
        r.borrow_mut().get_or_insert(rejection);
    });
    e
}

fn type_name<T>() -> &'static str {
    let full = std::any::type_name::<T>();
    full.rsplit("::").next().unwrap_or(full)
}

fn parse<T: DeserializeOwned>(parse: impl FnOnce() -> serde_json::Result<T>) -> Result<T> {
    REJECTION.with(|r| r.borrow_mut().take());
    let parsed = parse();
    let rejection = REJECTION.with(|r| r.borrow_mut().take());
    parsed.map_err(|e| {
        let source = Some(Box::new(e) as Box<dyn std::error::Error + Send + Sync>);
        match rejection {
            Some(r) => Error::InvalidModel {
                what: r.what,
                field: r.field,
                expected: r.expected,
                found: r.found,
                source,
            },
            None => Error::InvalidModel {
                what: type_name::<T>(),
                field: "file".into(),
                expected: format!("JSON of a {}", type_name::<T>()),
                found: source.as_ref().map(|e| e.to_string()).unwrap_or_default(),
                source,
            },
        }
    })
}

/// Reads a `T` from JSON text.
///
/// # Errors
/// [`Error::InvalidModel`] if the text is not JSON of a `T` or `T`'s validation rejects
/// it (the parser's error as source).
///
/// ```
/// let readout: resq::Readout = resq::io::from_json_str(r#"{"n_features":2,"weights":[1.0,2.0],"intercept":[0.5]}"#)?;
/// assert_eq!(readout.predict(&[1.0, 1.0])?, vec![3.5]);
/// let wrong = resq::io::from_json_str::<resq::Readout>(r#"{"n_features":3,"weights":[1.0,2.0],"intercept":[0.5]}"#);
/// assert!(matches!(wrong, Err(resq::Error::InvalidModel { what: "readout", .. })));
/// # Ok::<(), resq::Error>(())
/// ```
pub fn from_json_str<T: DeserializeOwned>(json: &str) -> Result<T> {
    parse(|| serde_json::from_str(json))
}

/// Reads a `T` from a JSON stream (buffer it: this reads byte by byte otherwise).
///
/// # Errors
/// As [`from_json_str`]; a failing reader is reported as [`Error::InvalidModel`] with the
/// I/O error inside the parser's.
///
/// ```
/// let json = br#"{"lambda":0.5,"fit_intercept":true,"solver":"Cholesky"}"#;
/// let ridge: resq::Ridge = resq::io::from_reader(&json[..])?;
/// assert_eq!(ridge.lambda, 0.5);
/// # Ok::<(), resq::Error>(())
/// ```
pub fn from_reader<T: DeserializeOwned, R: Read>(reader: R) -> Result<T> {
    parse(|| serde_json::from_reader(reader))
}

/// Reads a `T` from a JSON file.
///
/// # Errors
/// [`Error::Io`] if the file cannot be read; otherwise as [`from_json_str`].
///
/// ```
/// let path = std::env::temp_dir().join("resq-io-doc-ridge.json");
/// resq::io::save_json(&resq::Ridge::default(), &path)?;
/// assert_eq!(resq::io::load_json::<resq::Ridge>(&path)?, resq::Ridge::default());
/// # std::fs::remove_file(&path).unwrap();
/// # Ok::<(), resq::Error>(())
/// ```
pub fn load_json<T: DeserializeOwned>(path: impl AsRef<Path>) -> Result<T> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| io_error(path, source))?;
    from_json_str(&text)
}

/// `value` as JSON text, checked to load back.
///
/// # Errors
/// [`Error::InvalidModel`] if the text would not load (nothing built by resq's own
/// constructors does that; the check makes it impossible to write such a file).
///
/// ```
/// let json = resq::io::to_json_string(&resq::Readout::zeros(2, 1))?;
/// assert!(json.starts_with(r#"{"n_features":2,"weights":[0.0,0.0],"intercept":[0.0],"checksum":"#));
/// # Ok::<(), resq::Error>(())
/// ```
pub fn to_json_string<T: Serialize + DeserializeOwned>(value: &T) -> Result<String> {
    let json = serde_json::to_string(value).map_err(|e| Error::InvalidModel {
        what: type_name::<T>(),
        field: "value".into(),
        expected: "serializable".into(),
        found: e.to_string(),
        source: Some(Box::new(e)),
    })?;
    from_json_str::<T>(&json)?;
    Ok(json)
}

/// Writes `value` as JSON to `writer`, checked to load back first.
///
/// # Errors
/// As [`to_json_string`]; [`Error::Io`] if writing fails.
///
/// ```
/// let mut out = Vec::new();
/// resq::io::to_writer(&resq::Ridge::default(), &mut out)?;
/// assert!(out.starts_with(b"{\"lambda\""));
/// # Ok::<(), resq::Error>(())
/// ```
pub fn to_writer<T: Serialize + DeserializeOwned, W: Write>(
    value: &T,
    mut writer: W,
) -> Result<()> {
    let json = to_json_string(value)?;
    writer
        .write_all(json.as_bytes())
        .map_err(|source| io_error(Path::new("writer"), source))
}

/// Writes `value` as JSON to the file at `path` (created or replaced), checked to load
/// back first: nothing is written if it would not.
///
/// # Errors
/// As [`to_writer`].
///
/// ```
/// let path = std::env::temp_dir().join("resq-io-doc-save.json");
/// resq::io::save_json(&resq::FittedQConfig::paper(), &path)?;
/// let config: resq::FittedQConfig = resq::io::load_json(&path)?;
/// assert_eq!(config, resq::FittedQConfig::paper());
/// # std::fs::remove_file(&path).unwrap();
/// # Ok::<(), resq::Error>(())
/// ```
pub fn save_json<T: Serialize + DeserializeOwned>(value: &T, path: impl AsRef<Path>) -> Result<()> {
    let path = path.as_ref();
    let json = to_json_string(value)?;
    std::fs::write(path, json).map_err(|source| io_error(path, source))
}

fn io_error(path: &Path, source: std::io::Error) -> Error {
    Error::Io {
        path: path.display().to_string(),
        source,
    }
}
