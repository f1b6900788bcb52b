//! Any bytes, loaded as a readout file: an error or a readout that predicts.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(readout) = resq::io::from_json_str::<resq::Readout>(text) {
        let _ = readout.predict(&vec![0.5; readout.n_features()]);
    }
});
