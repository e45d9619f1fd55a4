//! Integration tests of the OCP interior-point solver: the Riccati step against a dense
//! KKT solve, the solver against clarabel, and an independent KKT residual check.
#![allow(clippy::unwrap_used, missing_docs)]

mod budget_and_start;
mod common;
mod kkt_residual;
// The no-allocation test stays at `tests/no_alloc.rs` and brings this binary's global
// allocator (testkit's per-thread counter: a test counts only its own thread, so the
// other tests running beside it do not add to its count).
#[path = "../no_alloc.rs"]
mod no_alloc;
mod oracle;
mod riccati_step;
