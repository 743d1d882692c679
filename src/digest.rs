//! 64-bit FNV-1a, the digest of the run's identity checks (a centres file's contents,
//! the effective configuration, the build's sources). A few lines, stable across
//! platforms and versions, enough to tell files apart: an identity check, not a
//! security boundary. Shared with `build.rs`, which includes this file.

/// The digest of nothing, to [`extend`] from.
pub const FNV_START: u64 = 0xcbf2_9ce4_8422_2325;

/// The digest of what `h` digested followed by `bytes`.
pub fn extend(h: u64, bytes: &[u8]) -> u64 {
    bytes.iter().fold(h, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The 64-bit FNV-1a digest of `bytes`.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    extend(FNV_START, bytes)
}

/// The digest of `bytes`, as the text `fnv1a64:<16 hex digits>`.
pub fn fnv1a64_text(bytes: &[u8]) -> String {
    format!("fnv1a64:{:016x}", extend(FNV_START, bytes))
}

#[cfg(test)]
mod tests {
    use super::{fnv1a64, fnv1a64_text};

    #[test]
    fn digest_is_the_published_fnv1a_64() {
        // The FNV reference values of "" and "a" (the offset basis and one round).
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_ne!(fnv1a64(b"ab"), fnv1a64(b"ba"));
        assert_eq!(fnv1a64_text(b"a"), "fnv1a64:af63dc4c8601ec8c");
    }
}
