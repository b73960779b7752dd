//! A counting global allocator for the no-allocation tests: it counts the heap
//! allocations (and reallocations) of the *current thread* while counting is on, so test
//! threads running concurrently — and the test harness's own threads — are not counted.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

/// Defers to the system allocator; counts calls on a thread that switched counting on.
pub struct Counting;

// SAFETY: defers to the system allocator; only counts calls while enabled.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

fn count() {
    if COUNTING.try_with(Cell::get).unwrap_or(false) {
        let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
    }
}

/// Runs `f` and returns what it returned with the number of heap allocations it made on
/// this thread.
pub fn allocations_during<R>(f: impl FnOnce() -> R) -> (usize, R) {
    ALLOCATIONS.with(|n| n.set(0));
    COUNTING.with(|c| c.set(true));
    let result = f();
    COUNTING.with(|c| c.set(false));
    (ALLOCATIONS.with(Cell::get), result)
}

/// Checks that the counter sees an allocation made while counting.
pub fn assert_counter_works() {
    let (n, probe) = allocations_during(|| std::hint::black_box(vec![1u8; 8]));
    assert!(
        n >= 1 && probe.len() == 8,
        "the counting allocator saw {n} allocations"
    );
}
