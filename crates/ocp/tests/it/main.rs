//! Integration tests of the OCP interior-point solver: the Riccati step against a dense
//! KKT solve, the solver against clarabel, and an independent KKT residual check.
#![allow(clippy::unwrap_used, missing_docs)]

mod common;
mod oracle;
mod riccati_step;
