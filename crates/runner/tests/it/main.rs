//! The integration tests of feasible-runner, one binary (each file a module): every extra test
//! binary is another link on a 2-core machine. Tests that install a counting global
//! allocator stay binaries of their own.

mod compute_delay;
mod paper_loops;
mod refused_state_roles;
mod robot_loops;
