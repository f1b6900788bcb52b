//! Wall-clock timing for the time-series examples: the median of repeated runs, so that
//! one run descheduled on a shared machine does not decide the figure.

use std::error::Error;
use std::time::Instant;

use resq::{Esn, Sequence};

/// Fits `esn` on `train` `repeats` times and returns the median seconds of a fit. Every
/// fit must give the same readout (equal values).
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

#[cfg(test)]
mod tests {
    use super::repeated;

    #[test]
    fn medians_are_per_phase_over_the_runs() {
        // Phase 0 gets 3, 1, 2 (median 2); phase 1 gets 10, 40, 20, 30 (median 25) with
        // four runs.
        let times = [[3.0, 10.0], [1.0, 40.0], [2.0, 20.0], [9.0, 30.0]];
        let mut run = 0;
        let (result, medians) = repeated(3, || {
            run += 1;
            Ok(("same", times[run - 1]))
        })
        .unwrap();
        assert_eq!((result, medians, run), ("same", [2.0, 20.0], 3));
        let mut run = 0;
        let (_, medians) = repeated(4, || {
            run += 1;
            Ok(((), times[run - 1]))
        })
        .unwrap();
        assert_eq!(medians, [2.5, 25.0]);
    }

    #[test]
    fn zero_repeats_still_run_once() {
        let mut runs = 0;
        let (_, [seconds]) = repeated(0, || {
            runs += 1;
            Ok(((), [7.0]))
        })
        .unwrap();
        assert_eq!((runs, seconds), (1, 7.0));
    }

    #[test]
    fn a_run_with_another_result_is_an_error() {
        let mut run = 0;
        let outcome = repeated(3, || {
            run += 1;
            Ok((run.min(2), [0.0]))
        });
        let message = outcome.unwrap_err().to_string();
        assert!(message.contains("timing repeat 1"), "{message}");
    }
}
