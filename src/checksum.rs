//! FNV-1a (64 bit): the checksum model files store over what determines a model's
//! outputs, so that loading can tell a consistent but edited or corrupted file from the
//! one that was saved. Not cryptographic: it catches accidents, not forgeries.

/// An FNV-1a hash, fed 64-bit words as little-endian bytes.
pub(crate) struct Fnv1a(u64);

impl Fnv1a {
    pub(crate) fn new() -> Self {
        Fnv1a(0xcbf2_9ce4_8422_2325)
    }

    pub(crate) fn words(&mut self, words: impl IntoIterator<Item = u64>) {
        for word in words {
            for byte in word.to_le_bytes() {
                self.0 = (self.0 ^ u64::from(byte)).wrapping_mul(0x0100_0000_01b3);
            }
        }
    }

    /// The bits of each value (so −0 and 0, or two NaNs, differ).
    pub(crate) fn floats(&mut self, values: &[f64]) {
        self.words(values.iter().map(|v| v.to_bits()));
    }

    pub(crate) fn finish(&self) -> u64 {
        self.0
    }
}

/// `Ok` unless a file stored a checksum that differs from the one recomputed from what
/// it loaded (a file without one, written before checksums existed, passes): then the
/// [`Error::InvalidModel`](crate::Error::InvalidModel) of part `what`, field
/// `"checksum"`, saying what the hash covers.
pub(crate) fn verify(
    what: &'static str,
    stored: Option<u64>,
    computed: u64,
    covers: &str,
) -> crate::Result<()> {
    match stored {
        Some(stored) if stored != computed => Err(crate::io::rejected(
            what,
            crate::error::invalid_model(
                what,
                "checksum",
                format!("{computed} (the hash of {covers})"),
                stored.to_string(),
            ),
        )),
        _ => Ok(()),
    }
}

/// [`verify`] for a model whose readout carries a checksum of its own (an ESN, a
/// trained agent). A file whose readout has one was written with checksums, so the
/// model's own must be there too: deleting it alone would skip the check that binds
/// the parts together (a reservoir from another seed would load silently).
pub(crate) fn verify_whole(
    what: &'static str,
    stored: Option<u64>,
    readout_has_checksum: bool,
    computed: u64,
    covers: &str,
) -> crate::Result<()> {
    if stored.is_none() && readout_has_checksum {
        return Err(crate::io::rejected(
            what,
            crate::error::invalid_model(
                what,
                "checksum",
                "a checksum, as its readout has one (a file without checksums has none)",
                "none",
            ),
        ));
    }
    verify(what, stored, computed, covers)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_published_fnv1a_test_vectors() {
        // FNV-1a 64 of the empty input is the offset basis; of the single byte "a"
        // (0x61) it is 0xaf63dc4c8601ec8c (the reference test suite's values).
        assert_eq!(Fnv1a::new().finish(), 0xcbf2_9ce4_8422_2325);
        let mut one_byte = Fnv1a(0xcbf2_9ce4_8422_2325);
        one_byte.0 = (one_byte.0 ^ 0x61).wrapping_mul(0x0100_0000_01b3);
        assert_eq!(one_byte.finish(), 0xaf63_dc4c_8601_ec8c);
        // A word is its eight little-endian bytes, one by one.
        let mut word = Fnv1a::new();
        word.words([0x61]);
        let mut bytes = Fnv1a::new();
        for byte in [0x61u8, 0, 0, 0, 0, 0, 0, 0] {
            bytes.0 = (bytes.0 ^ u64::from(byte)).wrapping_mul(0x0100_0000_01b3);
        }
        assert_eq!(word.finish(), bytes.finish());
        // FNV-1a 64 of 61 00 00 00 00 00 00 00, worked out separately (a Python loop).
        assert_eq!(word.finish(), 0x6926_124a_7b14_33c4);
        let mut signed = Fnv1a::new();
        signed.floats(&[-0.0]);
        let mut unsigned = Fnv1a::new();
        unsigned.floats(&[0.0]);
        assert_ne!(signed.finish(), unsigned.finish());
    }
}
