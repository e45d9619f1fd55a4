//! `sim-loop`: run a scenario closed loop (see `feasible::simloop`).

use std::process::ExitCode;

use clap::Parser;
use feasible::exit;
use feasible::simloop::{self, SimLoopArgs};

fn main() -> ExitCode {
    let args = SimLoopArgs::parse();
    exit::report("sim-loop", simloop::run(&args))
}
