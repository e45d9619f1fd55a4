//! # feasible-plant: the simulated plants the controller is tested against
//!
//! The controller of `feasible` (suboptimal dual-mode MPC) runs against a
//! *plant*, a simulation it knows only through states and controls. This
//! crate provides the [`Plant`] trait and its implementations:
//!
//! * [`PaperPlant`]: the paper's difference equations (Scokaert, Mayne,
//!   Rawlings): linear `x+ = A x + B u`, Example 2's `x+ = x^2 + u^3 + p_{k+1}`
//!   (eq. 20) and the mismatched `x+ = x^3 + 0.5 u^3 + p_{k+1}` (eq. 21);
//! * robot plants for a manipulator obeying (second paper, eq. 1)
//!   `B(q, p(t)) qdd + C(q, qd, p(t)) qd + h(q, p(t)) + f(q, qd, p(t)) + (dB/dt) qd = u + d(t)`,
//!   with parameters `p(t)` scheduled inside a ball of radius `theta_M`
//!   around their nominal values and bounded disturbances `d(t)`:
//!   [`RapierPlant`] (rapier's reduced-coordinate multibody, built from the
//!   same parsed `Robot` as the controller) and [`AnalyticPlant`] (the
//!   project's own RNEA/CRBA dynamics under RK4). Both take a [`PlantConfig`]
//!   (integration step, gravity, disturbances, schedules).
//!
//! The perturbations are scenario data, [`spec`]; [`Signal`] evaluates a
//! disturbance profile. A conformance suite (`tests/conformance.rs`) runs
//! the same checks on every plant.
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use feasible_model::Robot;
//! use feasible_plant::{Plant, PlantConfig, RapierPlant};
//! let robot = Robot::from_urdf_file("robots/arm7.urdf")?;
//! let n = robot.dof();
//! let mut plant = RapierPlant::new(&robot, &PlantConfig::default(), &vec![0.0; n], &vec![0.0; n])?;
//! plant.advance(&vec![0.0; n], 1e-3)?; // hold tau = 0 for one 1 ms period
//! let x = plant.state(); // [q..., qd...]
//! # let _ = x; Ok(()) }
//! ```

pub mod analytic;
pub mod error;
pub mod paper;
pub mod plant;
mod rapier_plant;
pub mod rapier_world;
mod robot_core;
pub mod signal;
pub mod spec;

pub use analytic::AnalyticPlant;
pub use error::{PlantError, SpecError};
pub use paper::{PaperModel, PaperPlant};
pub use plant::Plant;
pub use rapier_plant::RapierPlant;
pub use robot_core::PlantConfig;
pub use signal::Signal;

/// Which robot plant to build with [`robot_plant`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RobotPlantKind {
    /// [`RapierPlant`].
    Rapier,
    /// [`AnalyticPlant`].
    Analytic,
}

/// Builds a robot plant of the given kind at `(q0, qd0)` (Robot joint order).
pub fn robot_plant(
    kind: RobotPlantKind,
    robot: &feasible_model::Robot,
    config: &PlantConfig,
    q0: &[f64],
    qd0: &[f64],
) -> Result<Box<dyn Plant>, PlantError> {
    Ok(match kind {
        RobotPlantKind::Rapier => Box::new(RapierPlant::new(robot, config, q0, qd0)?),
        RobotPlantKind::Analytic => Box::new(AnalyticPlant::new(robot, config, q0, qd0)?),
    })
}
