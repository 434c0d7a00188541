//! sha256 as lowercase hex, the one digest of this crate: job ids ([`crate::grid`]), the sweep
//! file's hash ([`crate::spec`]), checkpoint checksums and the hashes of `outputs.json`. A leaf
//! module, so that `spec` and `grid` both use it without importing each other.

use sha2::{Digest, Sha256};

/// sha256 of bytes as lowercase hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}
