//! Wall time per 1 ms controller period of the robot plants on `arm7`
//! (default 100 us plant step), printed, not asserted.
//!
//! `cargo run --release -p feasible-plant --example plant_speed`

use std::path::Path;
use std::time::Instant;

use feasible_model::Robot;
use feasible_plant::{AnalyticPlant, Plant, PlantConfig, RapierPlant};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robots/arm7.urdf");
    let robot = Robot::from_urdf_file(&path)?;
    let n = robot.dof();
    let q0 = vec![0.0, -1.7, 0.0, 0.0, 0.0, -1.5, 0.0, 0.02];
    let qd0 = vec![0.0; n];
    let u = vec![0.0; n];
    let config = PlantConfig::default();
    let mut plants: Vec<Box<dyn Plant>> = vec![
        Box::new(RapierPlant::new(&robot, &config, &q0, &qd0)?),
        Box::new(AnalyticPlant::new(&robot, &config, &q0, &qd0)?),
    ];
    for plant in &mut plants {
        let periods = 1000;
        let start = Instant::now();
        for _ in 0..periods {
            plant.advance(&u, 1e-3)?;
        }
        let per = start.elapsed().as_secs_f64() / periods as f64;
        println!(
            "{:>8}: {:.1} us per 1 ms period (10 substeps), {:.1}x real time",
            plant.name(),
            per * 1e6,
            1e-3 / per
        );
    }
    Ok(())
}
