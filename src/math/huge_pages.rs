//! Large buffers backed by transparent huge pages where the kernel offers them.
//!
//! A ray map's leaf lists are written once, right after they are allocated, and a large
//! list is a fresh mapping from the allocator: every 4 KiB page of it is a page fault on
//! first touch. On a virtual machine a fault costs far more than writing the page (here
//! 1.9 µs a page against 0.11–0.14 µs to fill it, docs/benchmarks.md), and the splits of a
//! 10⁶-path map write gigabytes. A 2 MiB huge page takes one fault for 512 of them. The
//! advice changes no contents, so results never depend on whether it is taken.

/// Bytes from which a buffer is worth the advice (a few huge pages).
const MIN_BYTES: usize = 4 << 20;

/// The huge-page size the advice aims at (x86-64 and most arm64 kernels).
const HUGE_PAGE: usize = 2 << 20;

/// `Vec::reserve_exact(additional)`, then, when the buffer was (re)allocated and is large,
/// advises the kernel to back the whole 2 MiB blocks inside it with huge pages
/// (`madvise(MADV_HUGEPAGE)`, Linux only; elsewhere, or when refused, nothing changes).
pub fn reserve_exact_huge<T>(v: &mut Vec<T>, additional: usize) {
    let (ptr, cap) = (v.as_ptr(), v.capacity());
    v.reserve_exact(additional);
    if v.as_ptr() != ptr || v.capacity() != cap {
        advise(v.as_mut_ptr().cast::<u8>(), v.capacity() * size_of::<T>());
    }
}

/// Advises huge pages for the 2 MiB-aligned blocks inside `[p, p + bytes)`.
fn advise(p: *mut u8, bytes: usize) {
    if bytes < MIN_BYTES {
        return;
    }
    let start = (p as usize).next_multiple_of(HUGE_PAGE);
    let end = (p as usize + bytes) / HUGE_PAGE * HUGE_PAGE;
    if end <= start {
        return;
    }
    #[cfg(target_os = "linux")]
    // SAFETY: the range lies inside one live allocation of ours; MADV_HUGEPAGE only
    // changes how the kernel backs those pages, never their contents or mapping.
    unsafe {
        libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
    }
    #[cfg(not(target_os = "linux"))]
    let _ = (start, end);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reserves_like_reserve_exact_and_keeps_contents() {
        let mut v: Vec<u64> = (0..1000).collect();
        reserve_exact_huge(&mut v, (8 << 20) / 8);
        assert!(v.capacity() >= 1000 + (1 << 20));
        assert!(v.iter().copied().eq(0..1000));
        v.extend(1000..(1 << 20));
        assert!(v.iter().copied().eq(0..(1 << 20)));
        // A reserve that fits changes nothing.
        let (p, c) = (v.as_ptr(), v.capacity());
        reserve_exact_huge(&mut v, 0);
        assert_eq!((v.as_ptr(), v.capacity()), (p, c));
    }
}
