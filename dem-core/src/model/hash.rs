//! Hashing for run caches and checkpoints.

/// FNV-1a (Fowler, Noll and Vo), 64 bits, continued from `h` (start from
/// 0xcbf29ce484222325): stable across platforms and releases, unlike `std`'s hasher.
///
/// ```
/// use dem_core::model::fnv1a;
/// assert_eq!(fnv1a(0xcbf2_9ce4_8422_2325, b""), 0xcbf2_9ce4_8422_2325);
/// assert_eq!(fnv1a(0xcbf2_9ce4_8422_2325, b"a"), 0xaf63_dc4c_8601_ec8c);
/// ```
pub fn fnv1a(h: u64, bytes: &[u8]) -> u64 {
    bytes.iter().fold(h, |h, &b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
}

/// The code that computes a result: dem-core's version, and the git revision when it
/// was built from a checkout (a changed revision invalidates cached runs).
pub fn code_version() -> String {
    let rev = env!("DEM_GIT_REVISION");
    if rev.is_empty() {
        format!("dem-core {}", env!("CARGO_PKG_VERSION"))
    } else {
        format!("dem-core {} ({rev})", env!("CARGO_PKG_VERSION"))
    }
}
