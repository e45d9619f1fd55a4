//! # feasible-plant: the simulated plants the controller is tested against
//!
//! The controller of `feasible` (suboptimal dual-mode MPC) is run against a
//! *plant*, a simulation that it knows only through states and controls. This
//! crate provides the [`Plant`] trait and its implementations:
//!
//! * the paper's difference-equation plants (Scokaert, Mayne, Rawlings):
//!   linear `x+ = A x + B u`, Example 2's `x+ = x^2 + u^3 + p_{k+1}`, and the
//!   mismatched `x+ = x^3 + 0.5 u^3 + p_{k+1}`;
//! * robot plants for a manipulator obeying (second paper, eq. 1)
//!   `B(q, alpha(t)) qdd + C(q, qd, alpha(t)) qd + h(q, alpha(t)) + f(q, qd, alpha(t)) = u + d(t)`,
//!   with parameters `alpha(t)` scheduled inside a ball of radius `theta_M`
//!   around their nominal values and bounded disturbances `d(t)`.
//!
//! The perturbations are scenario data: see [`spec`].

pub mod error;
pub mod spec;

pub use error::{PlantError, SpecError};
pub mod paper;
pub mod plant;
pub mod signal;

pub use paper::{PaperModel, PaperPlant};
pub use plant::Plant;
pub use signal::Signal;
pub mod analytic;
pub mod rapier_plant;
mod robot_core;

pub use analytic::AnalyticPlant;
pub use robot_core::PlantConfig;
mod rapier_robot;

pub use rapier_robot::RapierPlant;
