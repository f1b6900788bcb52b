//! Any bytes, loaded as each config type: an error, or a config that validates or not
//! (configs are plain data; building is left out: a valid config may legitimately ask
//! for a large reservoir).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(config) = resq::io::from_json_str::<resq::ReservoirConfig>(text) {
        let _ = config.validate();
    }
    if let Ok(config) = resq::io::from_json_str::<resq::FittedQConfig>(text) {
        let _ = config.validate();
    }
    if let Ok(ridge) = resq::io::from_json_str::<resq::Ridge>(text) {
        let _ = ridge.validate();
    }
    let _ = resq::io::from_json_str::<resq::EpsilonSchedule>(text);
});
