//! `feasible`: inspect robots, compute terminal sets, check scenarios, plot runs, run
//! campaigns, benchmark, solve one MPC QP, re-target a running run.

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use feasible::commands::{bench, campaign, check, inspect, plot, qp, target, terminal_set};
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
    /// Print the terminal set of a scenario's controller (or of a paper example).
    TerminalSet(terminal_set::TerminalSetArgs),
    /// Validate scenario files and report every error.
    Check(check::CheckArgs),
    /// Draw a run's trace (states, inputs, bounds, terminal-set entry, step modes) as a PNG.
    Plot(plot::PlotArgs),
    /// Run many closed loops of a scenario, sweeping one field and/or the seeds.
    Campaign(campaign::CampaignArgs),
    /// Time suboptimal against optimal MPC steps on the project's robots.
    Bench(bench::BenchArgs),
    /// Solve one linear MPC problem given as JSON (fast solver or clarabel).
    Qp(qp::QpArgs),
    /// Send a running run (`sim-loop --run-id ID`) a new target and wait for the
    /// controller's answer.
    Target(target::TargetArgs),
}

fn main() -> ExitCode {
    feasible::logging::init();
    let cli: Cli = feasible::args::parse_or_exit("feasible");
    let result: Result<u8, Failure> = match &cli.command {
        Command::Inspect(a) => inspect::run(a),
        Command::TerminalSet(a) => terminal_set::run(a),
        Command::Check(a) => check::run(a),
        Command::Plot(a) => plot::run(a),
        Command::Campaign(a) => campaign::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Qp(a) => qp::run(a),
        Command::Target(a) => target::run(a),
    };
    exit::report("feasible", result)
}
