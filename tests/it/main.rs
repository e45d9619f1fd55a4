//! The end-to-end tests of the feasible application (the real binaries on real scenario
//! files), one binary with a module per topic: every extra test binary is another link of
//! the big dependencies on a 2-core machine. The fault tests (real-time runs whose
//! processes are killed) are the `faults` binary, so that no other test shares the
//! machine with their deadlines.

#[path = "../common/mod.rs"]
mod common;

mod bad_cli;
mod bad_scenarios;
mod campaign;
mod disturbance_claims;
mod example1_qp;
mod guarantees;
mod inspect_cli;
mod paper_figures;
mod qp_cli;
mod retarget;
mod scenarios_e2e;
mod trace_certificate;
mod tracking;
