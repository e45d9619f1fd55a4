//! `sim-loop`: run a scenario closed loop (see `feasible::simloop`).

use std::process::ExitCode;

use feasible::exit;
use feasible::simloop::{self, SimLoopArgs};

fn main() -> ExitCode {
    feasible::logging::init();
    let args: SimLoopArgs = feasible::args::parse_or_exit("sim-loop");
    exit::report("sim-loop", simloop::run(&args))
}
