//! The integration tests of feasible-plant, one binary (each file a module): every extra test
//! binary is another link on a 2-core machine. Tests that install a counting global
//! allocator stay binaries of their own.

mod conformance;
mod locked_mimic_leader;
