//! FNV-1a 64: a digest of bytes for identity and integrity checks (a run's centres file,
//! a pickled Python `Session`). A few lines, stable across platforms and versions, enough
//! to tell contents apart or to notice damage; not a security boundary.

/// The 64-bit FNV-1a digest of `bytes`.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325_u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

#[cfg(test)]
mod tests {
    use super::fnv1a64;

    #[test]
    fn digest_is_the_published_fnv1a_64() {
        // The FNV reference values of "" and "a" (the offset basis and one round).
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_ne!(fnv1a64(b"ab"), fnv1a64(b"ba"));
    }
}
