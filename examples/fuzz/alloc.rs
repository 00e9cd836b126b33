//! The global allocator of the fuzz binaries: the system allocator, counting live heap
//! bytes and their peak. In a worker process it also enforces the memory limit: an
//! allocation that would take the live bytes over the limit writes a marker to stderr and
//! ends the process with [`OVER_MEMORY_EXIT`], which the supervisor classifies as "over
//! memory" (an allocation cannot fail by unwinding, so the case cannot be caught in-process).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

/// Exit status of a worker that reached the memory limit.
pub const OVER_MEMORY_EXIT: i32 = 86;

/// The line a worker writes to stderr just before it exits over memory.
pub const OVER_MEMORY_MARKER: &str = "fuzz-worker: over the memory limit";

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);
static LIMIT: AtomicUsize = AtomicUsize::new(usize::MAX);

/// The counting allocator (see the module docs).
pub struct Counting;

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Sets the limit on live heap bytes (`usize::MAX`: none).
pub fn set_limit(bytes: usize) {
    LIMIT.store(bytes, Ordering::SeqCst);
}

/// Heap bytes allocated and not yet freed.
pub fn live() -> usize {
    LIVE.load(Ordering::Relaxed)
}

/// The highest [`live`] since the last [`reset_peak`].
pub fn peak() -> usize {
    PEAK.load(Ordering::Relaxed)
}

/// Starts a new peak measurement at the current live bytes.
pub fn reset_peak() {
    PEAK.store(live(), Ordering::Relaxed);
}

/// Counts `n` more live bytes, or ends the process when that passes the limit.
fn reserve(n: usize) {
    let now = LIVE.fetch_add(n, Ordering::Relaxed).saturating_add(n);
    if now > LIMIT.load(Ordering::Relaxed) {
        over_limit(now);
    }
    PEAK.fetch_max(now, Ordering::Relaxed);
}

fn release(n: usize) {
    LIVE.fetch_sub(n, Ordering::Relaxed);
}

/// Writes the marker (without allocating) and exits at once.
#[cold]
fn over_limit(bytes: usize) -> ! {
    let mut line = [0u8; 96];
    let mut len = 0;
    for &b in OVER_MEMORY_MARKER.as_bytes().iter().chain(b" (") {
        line[len] = b;
        len += 1;
    }
    let mut digits = [0u8; 20];
    let mut d = 0;
    let mut v = bytes;
    loop {
        digits[d] = b'0' + (v % 10) as u8;
        d += 1;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    while d > 0 {
        d -= 1;
        line[len] = digits[d];
        len += 1;
    }
    for &b in b" bytes)\n" {
        line[len] = b;
        len += 1;
    }
    // SAFETY: writes a stack buffer to fd 2, then ends the process without running
    // destructors or atexit handlers (nothing that could allocate).
    unsafe {
        libc::write(2, line.as_ptr().cast(), len);
        libc::_exit(OVER_MEMORY_EXIT);
    }
}

// SAFETY: every call is forwarded to `System`; the counters only observe sizes.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        reserve(layout.size());
        // SAFETY: the caller upholds `GlobalAlloc::alloc`'s contract.
        let p = unsafe { System.alloc(layout) };
        if p.is_null() {
            release(layout.size());
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        reserve(layout.size());
        // SAFETY: as for `alloc`.
        let p = unsafe { System.alloc_zeroed(layout) };
        if p.is_null() {
            release(layout.size());
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` was allocated by `System` with `layout`.
        unsafe { System.dealloc(ptr, layout) };
        release(layout.size());
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let old = layout.size();
        if new_size > old {
            reserve(new_size - old);
        }
        // SAFETY: as for `alloc`; `ptr` was allocated by `System` with `layout`.
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if p.is_null() {
            if new_size > old {
                release(new_size - old);
            }
        } else if new_size < old {
            release(old - new_size);
        }
        p
    }
}
