//! A cache hint for loads the caller knows it will make soon.

/// Starts loading the 64-byte cache line holding `p` (and the `lines − 1` lines after it)
/// into the nearest cache level. A value that straddles two lines needs `lines = 2` to be
/// fetched whole. A hint only: it never faults, whatever the address, and does
/// nothing on targets without a prefetch instruction.
#[inline(always)]
pub fn prefetch<T>(p: *const T, lines: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        let p = p.cast::<i8>();
        for line in 0..lines {
            // SAFETY: prefetching is a hint; it never faults, whatever the address.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(64 * line)) };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (p, lines);
}
