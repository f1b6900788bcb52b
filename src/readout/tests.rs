//! Test support shared with other modules' tests, and the kept-sums test.

use super::*;

/// Asserts that every Gram entry (lower triangle) and the first output's `MᵀY` of `a`
/// are within `tol` of `b`'s, relative to `max(|b|, 1)`.
pub(crate) fn assert_sums_close(a: &NormalEquations, b: &NormalEquations, tol: f64) {
    for i in 0..=b.n_features {
        for j in 0..=i {
            let (x, y) = (a.gram(i, j), b.gram(i, j));
            assert!(
                (x - y).abs() <= tol * y.abs().max(1.0),
                "gram({i},{j}) {x} vs {y}"
            );
        }
        let (x, y) = (a.cross(i, 0), b.cross(i, 0));
        assert!(
            (x - y).abs() <= tol * y.abs().max(1.0),
            "cross({i}) {x} vs {y}"
        );
    }
}

#[test]
fn kept_group_sums_leave_no_residue() {
    // Base samples of order 1, then a group kept as one BatchSums: a huge batch
    // (entries 1e4, squares 1e8) and a tiny one folded through it. Removing the group
    // must give back the base to ε², although the kept sums rounded the tiny batch
    // away (a plain `add_sums(tiny)` then `remove_sums(kept)` leaves ≈ 1e-8).
    let mut eq = NormalEquations::new(2, 1).unwrap();
    let base_x = [0.3, -0.7, 1.1, 0.4, -0.2, 0.9];
    let base_y = [0.5, -1.0, 2.0];
    eq.add_batch(&base_x, &base_y).unwrap();
    let mut base = NormalEquations::new(2, 1).unwrap();
    base.add_batch(&base_x, &base_y).unwrap();
    let huge = eq.batch_sums(&[1e4, -1e4, 2e4, 1e4], &[3e4, 1e4]).unwrap();
    let tiny = eq
        .batch_sums(&[1.3e-4, 2.9e-4, -0.7e-4, 1.9e-4], &[1e-4, 5e-4])
        .unwrap();
    eq.add_sums(&huge).unwrap();
    let mut kept = huge.clone();
    eq.fold_through_kept(&mut kept, &tiny, 1.0).unwrap();
    assert_eq!((kept.rows(), eq.samples()), (4, 7));
    // Part of the group can leave alone, too.
    eq.fold_through_kept(&mut kept, &tiny, -1.0).unwrap();
    eq.fold_through_kept(&mut kept, &tiny, 1.0).unwrap();
    eq.remove_sums(&kept).unwrap();
    assert_eq!(eq.samples(), 3);
    assert_sums_close(&eq, &base, 1e-14);
    // Removing more rows than the group holds is refused, and changes nothing.
    let mut one_row = eq.batch_sums(&[1.0, 1.0], &[1.0]).unwrap();
    let before = (eq.samples(), eq.gram(0, 0));
    assert!(matches!(
        eq.fold_through_kept(&mut one_row, &huge, -1.0),
        Err(Error::NotEnoughSamples {
            needed: 2,
            available: 1,
            ..
        })
    ));
    assert_eq!((eq.samples(), eq.gram(0, 0)), before);
    assert_eq!((one_row.rows(), one_row.gram[0]), (1, 1.0));
}
