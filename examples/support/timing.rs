//! Wall-clock timing for the time-series examples: the median of repeated runs, so that
//! one run descheduled on a shared machine does not decide the figure.

use std::error::Error;
use std::time::Instant;

use resq::{Esn, Sequence};

/// Fits `esn` on `train` `repeats` times and returns the median seconds of a fit. Every
/// fit must give the same readout, bit for bit.
pub fn fit_seconds(
    esn: &mut Esn,
    train: Sequence<'_>,
    repeats: usize,
) -> Result<f64, Box<dyn Error>> {
    let (_, [seconds]) = repeated(repeats, || {
        let start = Instant::now();
        esn.fit(&[train])?;
        let seconds = start.elapsed().as_secs_f64();
        let readout = esn.readout();
        Ok((
            (readout.weights().to_vec(), readout.intercept().to_vec()),
            [seconds],
        ))
    })?;
    Ok(seconds)
}

/// Runs `run` `repeats` times (at least once). Each run returns its result and the seconds
/// of each of its `P` timed phases. Returns the result and each phase's median seconds.
///
/// The timed work is deterministic, so every run must return the same result; a run that
/// does not is an error (it would mean the timing repeats change what is measured).
pub fn repeated<T: PartialEq, const P: usize>(
    repeats: usize,
    mut run: impl FnMut() -> Result<(T, [f64; P]), Box<dyn Error>>,
) -> Result<(T, [f64; P]), Box<dyn Error>> {
    let (first, seconds) = run()?;
    let mut runs: Vec<[f64; P]> = vec![seconds];
    for repeat in 1..repeats.max(1) {
        let (result, seconds) = run()?;
        if result != first {
            return Err(format!(
                "timing repeat {repeat} gave a different result than the first run"
            )
            .into());
        }
        runs.push(seconds);
    }
    let medians = std::array::from_fn(|phase| {
        let mut times: Vec<f64> = runs.iter().map(|run| run[phase]).collect();
        times.sort_by(f64::total_cmp);
        let mid = times.len() / 2;
        if times.len() % 2 == 1 {
            times[mid]
        } else {
            0.5 * (times[mid - 1] + times[mid])
        }
    });
    Ok((first, medians))
}
