//! `feasible bench`: suboptimal dual-mode MPC against optimal MPC (clarabel), side by side
//! in one process, for planar2, arm3 and arm7 at `N = 10, 20, 40`, and the recompute on the
//! Riccati solver against clarabel (the measuring logic is [`feasible_bench`]; this file
//! loads the robots and prints).

use std::path::{Path, PathBuf};

use anyhow::Context;
use feasible_bench::{self as bench, BenchSettings, RobotCase};
use feasible_model::Robot;

use crate::exit::{Failure, OK};

/// Horizons of the comparison.
const HORIZONS: [usize; 3] = [10, 20, 40];

/// Arguments of `feasible bench`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Print one JSON object (keys rows, ratio_optimal_over_suboptimal, ...).
    #[arg(long)]
    pub json: bool,
    /// Fewer steps per run (a smoke test; figures are noisier).
    #[arg(long)]
    pub quick: bool,
    /// Folder with planar2.urdf, arm3.urdf, arm7.urdf (default: ./robots, else the
    /// source tree's robots/).
    #[arg(long, value_name = "DIR")]
    pub robots: Option<PathBuf>,
    /// Only this robot (`planar2`, `arm3`, `arm7`; repeatable; default: all three).
    #[arg(long = "robot", value_name = "NAME")]
    pub robot: Vec<String>,
    /// Only this horizon (repeatable; default: 10, 20 and 40).
    #[arg(long = "horizon", value_name = "N", value_parser = clap::value_parser!(u16).range(1..=1000))]
    pub horizon: Vec<u16>,
    /// Every recompute at full accuracy (no fast solve, no early stop).
    #[arg(long)]
    pub exact: bool,
    /// Fast solves without stopping at the first plan that passes the check.
    #[arg(long)]
    pub no_early: bool,
    /// States of the recompute comparison per robot and horizon (default: 1000, 12 with
    /// --quick; 0 skips it).
    #[arg(long, value_name = "K")]
    pub recompute_states: Option<usize>,
}

fn robots_dir(given: Option<&Path>) -> Result<PathBuf, Failure> {
    if let Some(dir) = given {
        return Ok(dir.to_path_buf());
    }
    let candidates = [
        PathBuf::from("robots"),
        Path::new(env!("CARGO_MANIFEST_DIR")).join("robots"),
    ];
    candidates
        .iter()
        .find(|d| d.join("arm7.urdf").is_file())
        .cloned()
        .ok_or_else(|| {
            Failure::bad_input(anyhow::anyhow!(
                "robots/ not found (looked in ./robots and {}); pass --robots DIR",
                candidates[1].display()
            ))
        })
}

/// Runs `feasible bench`.
pub fn run(a: &BenchArgs) -> Result<u8, Failure> {
    let dir = robots_dir(a.robots.as_deref())?;
    let cases = bench::robot_cases();
    if let Some(bad) = a.robot.iter().find(|r| !cases.iter().any(|c| c.name == *r)) {
        return Err(Failure::bad_input(anyhow::anyhow!(
            "--robot {bad}: not a benchmarked robot (planar2, arm3, arm7)"
        )));
    }
    let mut robots: Vec<(RobotCase, Robot)> = Vec::new();
    for case in cases
        .into_iter()
        .filter(|c| a.robot.is_empty() || a.robot.iter().any(|r| r == c.name))
    {
        let path = dir.join(case.urdf);
        let robot = Robot::from_urdf_file(&path)
            .with_context(|| format!("{}", path.display()))
            .map_err(Failure::bad_input)?;
        robots.push((case, robot));
    }
    let mut settings = if a.quick {
        BenchSettings::quick()
    } else {
        BenchSettings::full()
    };
    settings.fast_solve = !a.exact;
    settings.early_stop = !a.exact && !a.no_early;
    if let Some(k) = a.recompute_states {
        settings.recompute_states = k;
    }
    let horizons: Vec<usize> = if a.horizon.is_empty() {
        HORIZONS.to_vec()
    } else {
        a.horizon.iter().map(|&h| usize::from(h)).collect()
    };
    let report = bench::run(&robots, &horizons, &settings).map_err(Failure::aborted)?;
    if a.json {
        let text = serde_json::to_string_pretty(&report).map_err(Failure::aborted)?;
        println!("{text}");
    } else {
        print!("{}", report.table());
    }
    Ok(OK)
}
