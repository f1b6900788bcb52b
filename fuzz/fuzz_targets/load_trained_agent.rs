//! Any bytes, loaded as a trained agent file: an error or an agent whose parts step and
//! score.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(agent) = resq::io::from_json_str::<resq::TrainedAgent>(text) {
        let reservoir = agent.reservoir();
        let mut state = reservoir.zero_state();
        let _ = reservoir.step(&mut state, &vec![0.5; reservoir.inputs()]);
        let _ = agent.readout().predict(state.as_slice());
    }
});
