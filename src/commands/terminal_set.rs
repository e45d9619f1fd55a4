//! `feasible terminal-set`: the terminal set `W` of a controller — gain `K`,
//! Lyapunov matrix `P`, level `alpha`, disturbance margin and how each was verified.

use std::path::PathBuf;

use feasible_mpc::{PaperExample, TerminalSetReport, terminal_set_report};

use crate::exit::{Failure, OK};

/// Arguments of `feasible terminal-set`.
#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["scenario", "paper"])))]
pub struct TerminalSetArgs {
    /// A scenario file: the terminal set of its controller.
    pub scenario: Option<PathBuf>,
    /// One of the paper's examples by name: example1, example2, example2-mismatch.
    #[arg(long, value_name = "NAME")]
    pub paper: Option<String>,
    /// Print one JSON object (keys kind, K, P, alpha, disturbance_margin, verified).
    #[arg(long)]
    pub json: bool,
}

/// Runs `feasible terminal-set`.
pub fn run(a: &TerminalSetArgs) -> Result<u8, Failure> {
    let report = match (&a.paper, &a.scenario) {
        (Some(name), _) => {
            let example = PaperExample::from_name(name)
                .map_err(|e| Failure::bad_input(anyhow::anyhow!("--paper: {e}")))?;
            terminal_set_report(example).map_err(Failure::aborted)?
        }
        (None, Some(path)) => scenario_report(path)?,
        (None, None) => {
            return Err(Failure::bad_input(anyhow::anyhow!(
                "give a scenario file or --paper NAME"
            )));
        }
    };
    if a.json {
        let text = serde_json::to_string_pretty(&report).map_err(Failure::aborted)?;
        println!("{text}");
    } else {
        print_report(&report);
    }
    Ok(OK)
}

fn scenario_report(path: &std::path::Path) -> Result<TerminalSetReport, Failure> {
    let scenario = feasible_scenario::load(path).map_err(Failure::bad_input)?;
    feasible_runner::build_controller(&scenario)
        .map(|setup| setup.report)
        .map_err(Failure::bad_input)
}

fn print_report(r: &TerminalSetReport) {
    println!("terminal set: {}", r.kind);
    if let Some(alpha) = r.alpha {
        println!("alpha = {alpha:.6}   (W = {{x : x'Px <= alpha}})");
    }
    println!("K (h_L(x) = -K x) =");
    for row in &r.k {
        println!("  {}", fmt_row(row));
    }
    println!("P =");
    for row in &r.p {
        println!("  {}", fmt_row(row));
    }
    println!("disturbance margin = {}", fmt_row(&r.disturbance_margin));
    println!("verified: {}", r.verified);
}

fn fmt_row(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:>11.5}")).collect();
    format!("[{}]", items.join(" "))
}
