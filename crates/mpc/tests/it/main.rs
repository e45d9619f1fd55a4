//! The integration tests of feasible-mpc, one binary (each file a module): every extra test
//! binary is another link on a 2-core machine. Tests that install a counting global
//! allocator stay binaries of their own.

mod candidate_repair;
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
