//! The integration tests of feasible-ipc, one binary (each file a module): every extra test
//! binary is another link on a 2-core machine. The no-allocation tests are modules too:
//! the binary's global allocator counts per thread, and the counting echo controller
//! counts on its own thread. `processes` re-executes this binary as its child roles.

#[path = "../common/mod.rs"]
mod common;
mod in_process;
mod no_alloc;
mod no_alloc_realtime;
mod processes;

// The allocation tests count only what their own thread allocates (`feasible_testkit`
// counts per thread), so they share this binary with the tests running beside them.
#[global_allocator]
static ALLOCATOR: feasible_testkit::CountingAllocator = feasible_testkit::CountingAllocator;
