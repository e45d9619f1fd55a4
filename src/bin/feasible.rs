//! `feasible`: inspect robots, compute terminal sets, check scenarios.

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use feasible::commands::{check, inspect};
use feasible::exit::{self, Failure};

/// Suboptimal dual-mode MPC for robot manipulators: tools around a run.
#[derive(Debug, Parser)]
#[command(name = "feasible", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Print a robot's joints, M(q), C(q,qd)qd, g(q) and optionally the linearized A, B.
    Inspect(inspect::InspectArgs),
    /// Validate scenario files and report every error.
    Check(check::CheckArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result: Result<u8, Failure> = match &cli.command {
        Command::Inspect(a) => inspect::run(a),
        Command::Check(a) => check::run(a),
    };
    exit::report("feasible", result)
}
