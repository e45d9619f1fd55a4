//! Integration tests of the OCP interior-point solver: the Riccati step against a dense
//! KKT solve, the solver against clarabel, and an independent KKT residual check.
#![allow(clippy::unwrap_used, missing_docs)]

mod budget_and_start;
mod common;
mod kkt_residual;
mod oracle;
mod riccati_step;
