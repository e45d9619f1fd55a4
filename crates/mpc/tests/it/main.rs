//! The integration tests of feasible-mpc, one binary (each file a module): every extra test
//! binary is another link on a 2-core machine. The no-allocation tests are
//! modules too: the binary's global allocator counts per thread.

mod alloc;
mod candidate_repair;
mod common;
mod disturbed;
mod example1;
mod example2;
mod local_certified;
mod nominal_prop;
mod optimal_qp;
mod riccati_recompute;
mod robot;
mod robot_certify;
mod terminal_sets;
mod tracking;

// The allocation tests count only what their own thread allocates (`feasible_testkit`
// counts per thread), so they share this binary with the tests running beside them.
#[global_allocator]
static ALLOCATOR: feasible_testkit::CountingAllocator = feasible_testkit::CountingAllocator;
