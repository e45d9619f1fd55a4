//! The integration tests of feasible-model, one binary (each file a module): every extra test
//! binary is another link on a 2-core machine. The no-allocation tests are
//! modules too: the binary's global allocator counts per thread.

#[path = "../common/mod.rs"]
mod common;
mod dynamics_properties;
mod fuzz_corpus;
mod fuzz_urdf;
mod interval_map;
mod linearization;
mod load_robots;
mod malformed_urdf;
mod no_alloc;
mod pinocchio_agreement;
mod planar2_closed_form;
mod reduction;
mod urdf_semantics;

// The allocation tests count only what their own thread allocates (`feasible_testkit`
// counts per thread), so they share this binary with the tests running beside them.
#[global_allocator]
static ALLOCATOR: feasible_testkit::CountingAllocator = feasible_testkit::CountingAllocator;
