//! Sizes in bytes with checked arithmetic, and fallible allocation of big buffers: a size
//! that cannot be allocated is an [`Error::TooLarge`], never an abort.

use crate::{Error, Result};

/// Bytes of `count` values of `T`, saturating (a saturated count is rejected anyway).
pub(crate) fn bytes_of<T>(count: u128) -> u128 {
    count.saturating_mul(std::mem::size_of::<T>() as u128)
}

/// `a · b`, saturating at `u128::MAX` (sizes are estimated in u128 so nothing wraps).
pub(crate) fn product(a: usize, b: usize) -> u128 {
    (a as u128).saturating_mul(b as u128)
}

fn too_large(what: &'static str, requested_bytes: u128) -> Error {
    Error::TooLarge {
        what,
        requested_bytes,
    }
}

/// `count` as a `usize` element count of `T` whose bytes fit in one allocation
/// (≤ `isize::MAX`), or [`Error::TooLarge`].
pub(crate) fn checked_len<T>(what: &'static str, count: u128) -> Result<usize> {
    let bytes = bytes_of::<T>(count);
    if bytes > isize::MAX as u128 {
        return Err(too_large(what, bytes));
    }
    Ok(count as usize)
}

/// An empty vector with room for `count` values, reserved fallibly.
pub(crate) fn try_with_capacity<T>(what: &'static str, count: u128) -> Result<Vec<T>> {
    let len = checked_len::<T>(what, count)?;
    let mut v = Vec::new();
    v.try_reserve_exact(len)
        .map_err(|_| too_large(what, bytes_of::<T>(count)))?;
    Ok(v)
}

/// Makes room in `v` for `count` values in all (its current ones included), fallibly.
pub(crate) fn try_reserve_total<T>(v: &mut Vec<T>, what: &'static str, count: u128) -> Result<()> {
    let len = checked_len::<T>(what, count)?;
    v.try_reserve_exact(len.saturating_sub(v.len()))
        .map_err(|_| too_large(what, bytes_of::<T>(count)))
}

/// `count` copies of `value`, reserved fallibly.
pub(crate) fn try_filled<T: Clone>(what: &'static str, count: u128, value: T) -> Result<Vec<T>> {
    let mut v = try_with_capacity(what, count)?;
    v.resize(count as usize, value);
    Ok(v)
}

/// Asks the allocator, up front, whether `bytes` in total could be granted (one fallible
/// reservation, released at once, no page touched), so that a computation whose
/// buffers together exceed what the system can give fails with [`Error::TooLarge`]
/// before it allocates any of them. With memory overcommit the system may still run
/// short later; this catches what it refuses outright.
pub(crate) fn check_obtainable(what: &'static str, bytes: u128) -> Result<()> {
    let probe = try_with_capacity::<u8>(what, bytes)?;
    // An allocation that is never used may be optimized away, assumed to succeed: the
    // pointer must be seen to escape for the probe to reach the allocator at all.
    std::hint::black_box(probe.as_ptr());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_that_wrap_or_exceed_isize_are_rejected_without_allocating() {
        let wraps = product(1 << 32, 1 << 32); // 2⁶⁴: wraps in u64 arithmetic
        assert_eq!(wraps, 1u128 << 64);
        assert!(matches!(
            checked_len::<f64>("x", wraps),
            Err(Error::TooLarge {
                what: "x",
                requested_bytes
            }) if requested_bytes == 1u128 << 67
        ));
        assert_eq!(bytes_of::<f64>(u128::MAX), u128::MAX);
        assert!(checked_len::<u8>("y", isize::MAX as u128).is_ok());
        assert!(checked_len::<u16>("y", isize::MAX as u128).is_err());
    }

    #[test]
    fn an_impossible_reservation_is_an_error_and_a_small_one_works() {
        // 2⁶² bytes: within isize::MAX, beyond any address space.
        assert!(matches!(
            try_with_capacity::<u8>("huge", 1 << 62),
            Err(Error::TooLarge { what: "huge", requested_bytes }) if requested_bytes == 1 << 62
        ));
        assert!(check_obtainable("huge", 1 << 62).is_err());
        assert_eq!(try_filled("small", 3, 1.5f64).unwrap(), vec![1.5; 3]);
    }
}
