//! `feasible-model`: a robot manipulator from URDF, its rigid-body dynamics, and
//! the linearized, discretized joint model the MPC predicts with.
//!
//! The manipulator model (Marino & Tomei's form, the second paper of the seed
//! set) is
//!
//! ```text
//! B(q, alpha) qdd + C(q, qd, alpha) qd + h(q, alpha) + f(qd, alpha) = u + d(t)
//! ```
//!
//! with `B` the symmetric positive definite mass matrix, `C qd` the Coriolis and
//! centrifugal effort, `h = g(q)` gravity (`-9.81` m/s² along world `z`), `f`
//! viscous damping plus (smoothed) Coulomb friction, and `p(t)` the
//! time-varying parameters ([`Parameters`]: payload, per-link mass scale,
//! damping and friction).
//!
//! * [`Robot`] loads and validates a URDF (revolute, continuous, prismatic, fixed
//!   and mimic joints; fixed joints merged; [`Robot::lock`] turns joints rigid).
//!   Errors are [`UrdfError`]s naming the file, line, element and fault.
//! * Dynamics ([`Robot::rnea`], [`Robot::mass_matrix`], [`Robot::gravity_torque`],
//!   [`Robot::coriolis_torque`], [`Robot::coriolis_matrix`],
//!   [`Robot::forward_dynamics`], [`Robot::friction_torque`],
//!   [`Robot::gravity_jacobian`]) and kinematics ([`Robot::world_from_link`],
//!   [`Robot::link_jacobian`]) run on a reusable [`DynamicsWorkspace`] and do not
//!   allocate. Mimic joints are folded in by their constant Jacobian `G`
//!   (`M = G' M_full G`, `tau = G' tau_full`).
//! * [`Robot::linearize`] gives, at an equilibrium `(q*, 0)`, the continuous
//!   `A_c, B_c` of `x = (q - q*, qd)`, `u = tau - g(q*)` (gravity derivative
//!   computed analytically) and the exact zero-order-hold `A, B`;
//!   [`DiscreteMap`] is the nonlinear map `x+ = f_h(x, u)` of the same model
//!   (fixed-step RK4).
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use feasible_model::{DynamicsWorkspace, Robot};
//! let robot = Robot::from_urdf_file("robots/planar2.urdf")?;
//! let params = robot.nominal_parameters();
//! let mut ws = DynamicsWorkspace::new(&robot);
//! let q = vec![0.3, -0.5];
//! let mut g = vec![0.0; robot.dof()];
//! robot.gravity_torque(&params, &q, &mut ws, &mut g)?;
//! # Ok(()) }
//! ```

pub mod cholesky;
mod coriolis;
mod dynamics;
mod error;
pub mod expm;
mod gravity_derivative;
mod inspect;
pub mod interval;
pub mod interval_dynamics;
mod jacobian;
mod joint;
mod linearize;
mod link;
mod parameters;
mod rk4;
pub mod rng;
mod robot;
pub mod spatial;
mod urdf;
mod urdf_check;
mod workspace;
mod xml;

pub use error::{ModelError, UrdfError, UrdfErrorKind};
pub use inspect::{InspectReport, inspect};
pub use interval::{Dual, Interval, Scalar};
pub use interval_dynamics::{ClosedLoopEnclosure, GravityOffset, IntervalMap};
pub use joint::{Joint, JointKind, JointLimits, Mimic};
pub use linearize::{DiscreteMap, Linearization};
pub use link::{Geometry, Link, LinkInertial, Shape};
pub use parameters::{DEFAULT_FRICTION_VELOCITY, Parameters, Payload, STANDARD_GRAVITY};
pub use rk4::Rk4;
pub use robot::Robot;
pub use workspace::DynamicsWorkspace;
