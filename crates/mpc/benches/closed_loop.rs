//! The side-by-side closed-loop comparison of `feasible bench` for a chosen subset of
//! robots and horizons, without building the application (no rapier, no IPC):
//!
//! `cargo bench -p feasible-mpc --bench closed_loop -- [ROBOT..] [N..] [--quick] [--exact]`
//! (`--exact`: the suboptimal controller's clarabel solves at full accuracy only;
//! `--no-early`: fast solves without the early stop, `SuboptimalOptions::early_stop`)
//!
//! e.g. `-- arm7 20` runs only arm7 at N = 20 with the full settings (1000 steps, a kick
//! every 100). Prints the same table as `feasible bench`.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use feasible_model::Robot;
use feasible_mpc::bench::{self, BenchSettings, robot_cases};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let quick = args.iter().any(|a| a == "--quick");
    let mut names: Vec<&str> = args
        .iter()
        .filter(|a| !a.starts_with('-') && a.parse::<usize>().is_err())
        .map(String::as_str)
        .collect();
    let mut horizons: Vec<usize> = args.iter().filter_map(|a| a.parse().ok()).collect();
    if names.is_empty() {
        names = vec!["planar2", "arm3", "arm7"];
    }
    if horizons.is_empty() {
        horizons = vec![10, 20, 40];
    }
    let robots: Vec<_> = robot_cases()
        .into_iter()
        .filter(|c| names.contains(&c.name))
        .map(|c| {
            let path = format!("{}/../../robots/{}", env!("CARGO_MANIFEST_DIR"), c.urdf);
            let robot = Robot::from_urdf_file(&path).expect("robot URDF");
            (c, robot)
        })
        .collect();
    let mut settings = if quick {
        BenchSettings::quick()
    } else {
        BenchSettings::full()
    };
    settings.fast_solve = !args.iter().any(|a| a == "--exact");
    settings.early_stop = !args.iter().any(|a| a == "--no-early");
    let report = bench::run(&robots, &horizons, &settings).expect("bench run");
    print!("{}", report.table());
}
