//! Fits run from every thread of rayon's global pool while their Gram parts need that
//! same pool: each harvesting thread must help the pool run those parts whenever it
//! waits on its fit's second thread, or the fits wait on each other for ever.
//!
//! The global pool has one thread here (its own test binary, so no other test shares
//! the pool), which makes a wait that does not help a certain deadlock, not a race.

use resq::{EsnConfig, ReservoirConfig, Sequence, seeded_rng};
use std::sync::mpsc;
use std::time::Duration;

fn signal(len: usize, phase: usize) -> Vec<f64> {
    (0..len)
        .map(|k| (((k + phase) * 7919) % 113) as f64 / 56.0 - 1.0)
        .collect()
}

#[test]
fn fits_started_from_a_one_thread_pool_finish_and_agree() {
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global()
        .expect("the first use of the global pool in this binary");
    let config = EsnConfig {
        reservoir: ReservoirConfig {
            units: 40,
            inputs: 1,
            ..EsnConfig::default().reservoir
        },
        washout: 10,
        sum_parts: 3,
        ..EsnConfig::default()
    };
    let esn = config.build(&mut seeded_rng(1)).unwrap();
    // Enough blocks that the producer reaches its end while the consumer is behind.
    let (u, y) = (signal(3_000, 0), signal(3_000, 5));
    let fit = move || {
        let mut e = esn.clone();
        e.fit(&[Sequence::new(&u, &y)]).unwrap();
        e.readout().clone()
    };
    let alone = fit.clone()();
    let (done, finished) = mpsc::channel();
    std::thread::spawn(move || {
        use rayon::prelude::*;
        let readouts: Vec<resq::Readout> = (0..4).into_par_iter().map(|_| fit()).collect();
        let _ = done.send(readouts);
    });
    // A deadlock fails the test instead of hanging the suite.
    let readouts = finished
        .recv_timeout(Duration::from_secs(60))
        .expect("the fits deadlocked: a harvesting thread blocked the pool its parts need");
    assert_eq!(readouts.len(), 4);
    assert!(readouts.iter().all(|r| r == &alone));
}
