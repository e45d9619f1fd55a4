//! `feasible inspect ROBOT.urdf`: joint names, `M(q)`, `C(q, qd) qd`, `g(q)` and,
//! with `--linearize --dt H`, the zero-order-hold `A`, `B` at `q` as the target.

use std::path::PathBuf;

use anyhow::Context;
use feasible_model::Robot;

use crate::args;
use crate::exit::{Failure, OK};

/// Arguments of `feasible inspect`.
#[derive(Debug, clap::Args)]
pub struct InspectArgs {
    /// The URDF file.
    pub urdf: PathBuf,
    /// Lock a joint at a position (turns it into a fixed joint), e.g. `--lock finger_left=0.02`.
    #[arg(long = "lock", value_name = "NAME=VALUE", value_parser = args::name_value)]
    pub locks: Vec<(String, f64)>,
    /// Joint positions, comma-separated, in the printed joint order (default zeros).
    #[arg(long, value_name = "v1,v2,...", value_parser = args::number_list, allow_hyphen_values = true)]
    pub q: Option<args::NumberList>,
    /// Joint velocities, comma-separated (default zeros).
    #[arg(long, value_name = "v1,v2,...", value_parser = args::number_list, allow_hyphen_values = true)]
    pub qd: Option<args::NumberList>,
    /// Also linearize at `(q, 0)` and discretize by zero-order hold over `--dt`.
    #[arg(long, requires = "dt")]
    pub linearize: bool,
    /// Sample time for `--linearize`, in seconds.
    #[arg(long, value_parser = args::positive)]
    pub dt: Option<f64>,
    /// Print one JSON object instead of tables.
    #[arg(long)]
    pub json: bool,
}

/// Runs `feasible inspect`.
pub fn run(a: &InspectArgs) -> Result<u8, Failure> {
    let robot = Robot::from_urdf_file(&a.urdf).map_err(Failure::bad_input)?;
    let robot = if a.locks.is_empty() {
        robot
    } else {
        let locks: Vec<(&str, f64)> = a.locks.iter().map(|(n, v)| (n.as_str(), *v)).collect();
        robot
            .lock(&locks)
            .with_context(|| format!("{}: --lock", a.urdf.display()))
            .map_err(Failure::bad_input)?
    };
    let dt = if a.linearize { a.dt } else { None };
    let report = feasible_model::inspect(
        &robot,
        a.q.as_ref().map(|v| v.0.as_slice()),
        a.qd.as_ref().map(|v| v.0.as_slice()),
        dt,
    )
    .with_context(|| format!("{}", a.urdf.display()))
    .map_err(Failure::bad_input)?;
    if a.json {
        let text = serde_json::to_string_pretty(&report).map_err(Failure::aborted)?;
        println!("{text}");
        return Ok(OK);
    }
    println!("robot {} ({} joints)", report.robot, report.joints.len());
    println!("joints: {}", report.joints.join(", "));
    println!("q  = {}", fmt_row(&report.q));
    println!("qd = {}", fmt_row(&report.qd));
    print_matrix("M(q)", &report.mass_matrix);
    println!("C(q, qd) qd = {}", fmt_row(&report.coriolis));
    println!("g(q) = {}", fmt_row(&report.gravity));
    if let (Some(a_rows), Some(b_rows), Some(dt)) = (&report.a, &report.b, report.dt) {
        print_matrix(&format!("A (ZOH, dt = {dt} s)"), a_rows);
        print_matrix(&format!("B (ZOH, dt = {dt} s)"), b_rows);
    }
    Ok(OK)
}

fn fmt_row(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:>12.6}")).collect();
    format!("[{}]", items.join(" "))
}

fn print_matrix(title: &str, rows: &[Vec<f64>]) {
    println!("{title} =");
    for r in rows {
        println!("  {}", fmt_row(r));
    }
}
