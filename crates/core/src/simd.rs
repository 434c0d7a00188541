//! Which wide kernels may run: the CPU's AVX/AVX2, unless `DURIAN_SCALAR=1` forces every
//! scalar fallback. The wide kernels give the scalar results bit for bit, so the variable
//! changes nothing but speed; CI runs the bit-identity check (`scripts/golden.sh`) both ways,
//! so the fallbacks are tested on a CPU that has the wide instructions too.

use std::sync::OnceLock;

/// Environment variable that, set to `1`, forces the scalar kernels.
pub const SCALAR_ENV: &str = "DURIAN_SCALAR";

fn forced_scalar() -> bool {
    static FORCED: OnceLock<bool> = OnceLock::new();
    *FORCED.get_or_init(|| std::env::var(SCALAR_ENV).is_ok_and(|v| v == "1"))
}

/// Whether the AVX kernels may run (the CPU has AVX, and scalar is not forced).
#[inline]
pub fn avx() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        !forced_scalar() && std::arch::is_x86_feature_detected!("avx")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Whether the AVX2 kernels may run (the CPU has AVX2, and scalar is not forced).
#[inline]
pub fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        !forced_scalar() && std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}
