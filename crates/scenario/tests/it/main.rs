//! The integration tests of feasible-scenario, one binary (each file a module): every extra test
//! binary is another link on a 2-core machine. The no-allocation tests are
//! modules too: the binary's global allocator counts per thread.

mod bad_scenarios;
mod fuzz_corpus;
mod mutated_scenarios;
mod no_alloc;
mod paper_scenarios;
mod realtime_scheduling;
mod reference;
mod robot_feasibility;
mod robot_scenarios;
mod validation_rules;

// The allocation tests count only what their own thread allocates (`feasible_testkit`
// counts per thread), so they share this binary with the tests running beside them.
#[global_allocator]
static ALLOCATOR: feasible_testkit::CountingAllocator = feasible_testkit::CountingAllocator;
