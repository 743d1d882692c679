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

/// The digest of `bytes`, as the text `fnv1a64:<16 hex digits>`.
pub fn fnv1a64_text(bytes: &[u8]) -> String {
    format!("fnv1a64:{:016x}", extend(FNV_START, bytes))
}
