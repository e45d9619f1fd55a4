//! The `feasible` subcommands, one file each.

pub mod check;
pub mod inspect;
