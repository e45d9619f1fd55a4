//! `feasible bench`: suboptimal dual-mode MPC against optimal MPC (clarabel), side by side
//! in one process, for planar2, arm3 and arm7 at `N = 10, 20, 40` (the measuring logic is
//! [`feasible_mpc::bench`]; this file loads the robots and prints).

use std::path::{Path, PathBuf};

use anyhow::Context;
use feasible_model::Robot;
use feasible_mpc::bench::{self, BenchSettings, RobotCase};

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
    let mut robots: Vec<(RobotCase, Robot)> = Vec::new();
    for case in bench::robot_cases() {
        let path = dir.join(case.urdf);
        let robot = Robot::from_urdf_file(&path)
            .with_context(|| format!("{}", path.display()))
            .map_err(Failure::bad_input)?;
        robots.push((case, robot));
    }
    let settings = if a.quick {
        BenchSettings::quick()
    } else {
        BenchSettings::full()
    };
    let report = bench::run(&robots, &HORIZONS, &settings).map_err(Failure::aborted)?;
    if a.json {
        let text = serde_json::to_string_pretty(&report).map_err(Failure::aborted)?;
        println!("{text}");
    } else {
        print!("{}", report.table());
    }
    Ok(OK)
}
