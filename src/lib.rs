//! # feasible: the application
//!
//! Command-line parsing and role wiring for the `feasible` and `sim-loop`
//! binaries. Thin by design: every figure comes from the library crates
//! (`feasible-model`, `feasible-mpc`, `feasible-scenario`, ...); this crate only
//! turns arguments into calls and errors into exit codes.

pub mod args;
pub mod commands;
pub mod exit;
pub mod logging;
pub mod simloop;
pub mod supervise;
