//! `feasible qp`: solve one linear MPC problem given as JSON (`feasible_ocp::Instance`)
//! with the structure-exploiting solver or with clarabel, and print the plan.

use std::path::PathBuf;

use anyhow::Context;
use feasible_ocp::{Instance, Report, ReportStatus};

use crate::exit::{Failure, OK};

/// Which solver `feasible qp` uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum QpSolver {
    /// The Riccati interior-point solver of `feasible-ocp`.
    Fast,
    /// clarabel on the conic form of the same QP (the oracle).
    Clarabel,
}

/// Arguments of `feasible qp`.
#[derive(Debug, clap::Args)]
pub struct QpArgs {
    /// The instance: a JSON object with A, B, Q, R, P, N, x0, and optionally u_min,
    /// u_max, x_min, x_max and terminal.
    pub instance: PathBuf,
    /// The solver.
    #[arg(long, value_enum, default_value_t = QpSolver::Fast)]
    pub solver: QpSolver,
    /// Print one JSON object (keys status, objective, u, x, iterations, solve_us).
    #[arg(long)]
    pub json: bool,
}

/// Runs `feasible qp`.
pub fn run(a: &QpArgs) -> Result<u8, Failure> {
    let path = &a.instance;
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))
        .map_err(Failure::bad_input)?;
    let instance: Instance = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a valid instance", path.display()))
        .map_err(Failure::bad_input)?;
    let report = match a.solver {
        QpSolver::Fast => feasible_ocp::solve_instance(&instance),
        QpSolver::Clarabel => feasible_ocp::oracle::solve_with_clarabel(&instance),
    }
    .with_context(|| format!("{}", path.display()))
    .map_err(Failure::bad_input)?;
    if a.json {
        let text = serde_json::to_string_pretty(&report).map_err(Failure::aborted)?;
        println!("{text}");
    } else {
        print_table(&report);
    }
    Ok(OK)
}

fn print_table(r: &Report) {
    let status = match r.status {
        ReportStatus::Solved => "solved",
        ReportStatus::Infeasible => "infeasible",
        ReportStatus::MaxIterations => "max-iterations",
    };
    println!("status      {status}");
    println!("objective   {:.10e}", r.objective);
    println!("iterations  {}", r.iterations);
    println!("solve_us    {:.1}", r.solve_us);
    let row = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:>14.6e}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    println!("u (k = 0..N-1)");
    for (k, u) in r.u.iter().enumerate() {
        println!("{k:>4}  {}", row(u));
    }
    println!("x (k = 0..N)");
    for (k, x) in r.x.iter().enumerate() {
        println!("{k:>4}  {}", row(x));
    }
}
