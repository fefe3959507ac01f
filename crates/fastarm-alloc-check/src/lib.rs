//! A counting global allocator for tests that prove a code path does not touch the heap.
//!
//! The workspace forbids `unsafe` code in the core, and `forbid` cannot be lifted for a test
//! target, so the one `unsafe impl GlobalAlloc` lives in this test-only crate. A test binary
//! installs it with
//!
//! ```text
//! #[global_allocator]
//! static ALLOCATOR: fastarm_alloc_check::CountingAllocator = fastarm_alloc_check::CountingAllocator;
//! ```
//!
//! and measures a closure with [`count_allocations`]. Counts are per thread, so tests that the
//! harness runs in parallel, and the harness itself, do not disturb each other.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    /// Heap requests (allocations, zeroed allocations, reallocations) of this thread.
    static REQUESTS: Cell<u64> = const { Cell::new(0) };
    /// Bytes requested by them.
    static BYTES: Cell<u64> = const { Cell::new(0) };
}

/// `std::alloc::System`, counting every request of the calling thread.
#[derive(Debug, Clone, Copy, Default)]
pub struct CountingAllocator;

fn record(bytes: usize) {
    // `try_with`: during thread teardown the counters may be gone; such requests are not ours.
    let _ = REQUESTS.try_with(|c| c.set(c.get() + 1));
    let _ = BYTES.try_with(|c| c.set(c.get() + bytes as u64));
}

// SAFETY: every method forwards to `System` with the caller's arguments unchanged; counting
// touches only const-initialised thread-locals without destructors, which never allocate.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        record(layout.size());
        // SAFETY: forwarded contract of `GlobalAlloc::alloc`.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        record(layout.size());
        // SAFETY: forwarded contract of `GlobalAlloc::alloc_zeroed`.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        record(new_size);
        // SAFETY: forwarded contract of `GlobalAlloc::realloc`.
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded contract of `GlobalAlloc::dealloc`.
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Heap requests made by the calling thread while a closure ran.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Allocations {
    /// Allocations, zeroed allocations and reallocations.
    pub requests: u64,
    /// Bytes requested by them.
    pub bytes: u64,
}

/// Runs `f` and returns its result with the heap requests the calling thread made meanwhile.
/// Meaningful only in a binary whose `#[global_allocator]` is [`CountingAllocator`]; with any
/// other allocator the counts stay 0.
pub fn count_allocations<R>(f: impl FnOnce() -> R) -> (R, Allocations) {
    let (requests, bytes) = (REQUESTS.with(Cell::get), BYTES.with(Cell::get));
    let result = f();
    let counted = Allocations { requests: REQUESTS.with(Cell::get) - requests, bytes: BYTES.with(Cell::get) - bytes };
    (result, counted)
}

/// Whether this binary's global allocator is [`CountingAllocator`]: one boxed value must be
/// counted. Tests call it first, so that a forgotten `#[global_allocator]` fails instead of
/// proving nothing.
pub fn is_counting() -> bool {
    let (_, counted) = count_allocations(|| std::hint::black_box(Box::new(1_u64)));
    counted.requests == 1
}
