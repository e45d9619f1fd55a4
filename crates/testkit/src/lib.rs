//! Test support for the workspace's crates: a counting global allocator.
//!
//! The no-allocation tests (the controller step, the step one period ahead, the plant
//! step, the dynamics, the IPC exchange) install [`CountingAllocator`] as their test
//! binary's global allocator and count what one thread allocates:
//!
//! ```text
//! #[global_allocator]
//! static ALLOCATOR: feasible_testkit::CountingAllocator = feasible_testkit::CountingAllocator;
//!
//! let (_, made) = feasible_testkit::count(|| controller.step(&x));
//! assert_eq!(made, 0);
//! ```
//!
//! The counter is per thread, so tests that run in parallel in one binary, and the
//! threads a library starts, do not add to each other's counts. Every way of getting
//! memory counts: `alloc`, `alloc_zeroed` and `realloc` (a `Vec` that grows in place is
//! an allocation too); `dealloc` does not. Counting itself never allocates (a
//! const-initialised thread-local `Cell`).
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// A global allocator that forwards to [`System`] and counts, per thread, the calls that
/// obtain memory.
pub struct CountingAllocator;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn bump() {
    // `try_with`: an allocation during the thread-local's destruction is not counted
    // rather than aborting the process.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: every method forwards its arguments unchanged to the system allocator, whose
// contract is the caller's; the only addition is a thread-local counter that does not
// allocate.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations this thread has made so far (0 unless [`CountingAllocator`] is the global
/// allocator).
pub fn allocations() -> u64 {
    ALLOCATIONS.try_with(Cell::get).unwrap_or(0)
}

/// Runs `f` and returns its result with the allocations this thread made during it.
pub fn count<R>(f: impl FnOnce() -> R) -> (R, u64) {
    let before = allocations();
    let r = f();
    (r, allocations() - before)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[global_allocator]
    static ALLOCATOR: CountingAllocator = CountingAllocator;

    #[test]
    fn counts_this_threads_allocations_and_growth() {
        // One allocation for the buffer, none for arithmetic.
        let (v, made) = count(|| vec![1u8; 16]);
        assert_eq!((v.len(), made), (16, 1));
        let (_, made) = count(|| std::hint::black_box(3.0f64).sqrt());
        assert_eq!(made, 0);
        // Growth past the capacity reallocates: counted.
        let mut v: Vec<u64> = Vec::with_capacity(1);
        v.push(1);
        let (_, made) = count(|| v.extend_from_slice(&[2, 3, 4, 5, 6, 7, 8, 9]));
        assert!(made >= 1, "growth not counted");
        // Zeroed memory (`vec![0; n]` asks for it) is counted.
        let (z, made) = count(|| vec![0u64; 1024]);
        assert_eq!((z.len(), made), (1024, 1));
    }

    #[test]
    fn another_threads_allocations_are_not_counted() {
        const OTHER: usize = 1000;
        let (_, made) = count(|| {
            std::thread::scope(|s| {
                s.spawn(|| {
                    for i in 0..OTHER {
                        std::hint::black_box(vec![0u8; 8 + i]);
                    }
                });
            });
        });
        // Spawning allocates a few times on this thread (the handle, the thread's name and
        // packet); the other thread's 1000 buffers are its own.
        assert!(made < 50, "{made} allocations seen from the spawned thread");
    }
}
