//! Any bytes, loaded as a reservoir file: an error or a reservoir that steps.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(reservoir) = resq::io::from_json_str::<resq::Reservoir>(text) {
        let input = vec![0.5; reservoir.inputs()];
        let mut state = reservoir.zero_state();
        let _ = reservoir.step(&mut state, &input);
        let mut out = resq::Candidates::new();
        let _ = reservoir.candidates(&state, &input, &[0], &[-1.0, 1.0], &mut out);
    }
});
