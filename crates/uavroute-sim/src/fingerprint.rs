//! FNV-1a, 64 bit: a stable, dependency-free fingerprint of bytes, used to tie an
//! exported policy or a report to its config, to key the reference cache, and as the
//! checksum that detects a corrupt checkpoint.

/// The FNV-1a state after `bytes`, starting from `h` (chainable over several slices).
pub fn fnv1a_update(mut h: u64, bytes: &[u8]) -> u64 {
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// FNV-1a's offset basis: the state before any byte.
pub const FNV1A_START: u64 = 0xcbf2_9ce4_8422_2325;

/// FNV-1a of `bytes` as 16 hex digits.
pub fn fnv1a(bytes: &[u8]) -> String {
    format!("{:016x}", fnv1a_update(FNV1A_START, bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_published_test_vectors() {
        // From the FNV reference (draft-eastlake-fnv): "" and "a" and "foobar", 64-bit FNV-1a.
        assert_eq!(fnv1a(b""), "cbf29ce484222325");
        assert_eq!(fnv1a(b"a"), "af63dc4c8601ec8c");
        assert_eq!(fnv1a(b"foobar"), "85944171f73967e8");
        let h = fnv1a_update(fnv1a_update(FNV1A_START, b"foo"), b"bar");
        assert_eq!(format!("{h:016x}"), "85944171f73967e8");
    }
}
