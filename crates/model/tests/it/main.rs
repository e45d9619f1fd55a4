//! The integration tests of feasible-model, one binary (each file a module): every extra test
//! binary is another link on a 2-core machine. Tests that install a counting global
//! allocator stay binaries of their own.

#[path = "../common/mod.rs"]
mod common;
mod dynamics_properties;
mod fuzz_corpus;
mod fuzz_urdf;
mod interval_map;
mod linearization;
mod load_robots;
mod malformed_urdf;
mod pinocchio_agreement;
mod planar2_closed_form;
mod reduction;
mod urdf_semantics;
