//! `feasible-mpc`: suboptimal model predictive control — feasibility implies stability.
//!
//! This crate implements Sections III–IV and the Appendix of Scokaert, Mayne & Rawlings,
//! *Suboptimal MPC (Feasibility Implies Stability)*. For `x_{k+1} = f(x_k, u_k)` with
//! constraints `u in U`, `x in X` (7), a receding-horizon controller picks at each state a
//! plan `pi_k = {v_0..v_{N-1}}` whose cost `phi(x, pi) = sum_j L(x_j, v_j)` (8) need not
//! be minimal: it suffices that the plan is feasible — constraints (7), model (9) and a
//! stability constraint, `x_N = 0` (12, classical) or `x_N in W` (13, dual-mode, with a
//! local law `h_L` inside the positively invariant set `W` and the stage cost
//! `theta(x) L(x, u)` that vanishes in `W`, 15–16) — and that the cost falls,
//! `phi(x_k, pi_k) <= phi(x_{k-1}, pi_{k-1}) - mu L(x_{k-1}, u_{k-1})`, `mu in (0, 1]`.
//! In the nominal case the shifted plan closed by `h_L` always qualifies, so most steps
//! cost one rollout; a solver runs only when disturbances or model error break the
//! certificate. Inside `W` a linear model whose `W` is verified strictly invariant under
//! `h_L` skips the per-stage cost and membership tests of the local plan (`phi = 0` by
//! invariance, [`MpcProblem::local_plans_certified`]), and the recompute may stop clarabel
//! at its first primal-feasible iterate ([`SuboptimalOptions::early_stop`]), checked like
//! every plan.
//!
//! Modules: [`model`] (prediction models), [`cost`], [`constraint`], [`lqr`] (DARE and
//! Lyapunov), [`terminal_set`] (Appendix ellipsoid, boxes, disturbance margins), [`moas`]
//! (Gilbert–Tan), [`qp`] (clarabel formulation), [`controller`] (Algorithms 1–2, optimal
//! baselines, LQR), [`design`] (terminal-set design, CLI reports and controller builders), [`examples`],
//! [`robot_model`] (adapters for `feasible-model`'s linearisation and nonlinear map),
//! [`bench`] (the in-process suboptimal-vs-optimal comparison of `feasible bench`).
//! No I/O.
//!
//! ```
//! use feasible_mpc::{examples, Controller, SuboptimalMpc, SuboptimalOptions};
//! use feasible_vocab::StepMode;
//! // Example 1, Algorithm 2 (dual-mode, W = {||x||_inf <= 0.225}, h_L = -Kx).
//! let problem = examples::example1_problem(true)?;
//! let mut ctrl = SuboptimalMpc::new_linear(problem, SuboptimalOptions::default())?;
//! let report = ctrl.step(&[1.0, 1.0])?;
//! assert_eq!(report.mode, StepMode::Restarted); // time 0: a feasible plan, no decrease to meet
//! assert!(report.control[0].abs() <= 0.5);
//! # Ok::<(), feasible_mpc::MpcError>(())
//! ```

pub mod bnb;
pub mod constraint;
pub mod controller;
pub mod cost;
pub mod design;
pub mod error;
pub mod examples;
pub mod lqr;
pub mod moas;
pub mod model;
pub mod qp;
/// The deterministic generator of the benchmark and the tracking controller's sizing
/// (shared with the plants' random disturbances).
pub use feasible_model::rng;
pub mod robot_certify;
pub mod robot_model;
pub mod robot_problem;
pub mod terminal_set;
pub mod tracking;

pub use constraint::{BoxConstraints, Terminal, TerminalSet};
pub use controller::{
    Controller, DualModeCost, LqrController, MpcProblem, OptimalMpc, RecomputeSolver, SqpOptions,
    StepReport, SuboptimalMpc, SuboptimalOptions,
};
pub use cost::QuadraticCost;
pub use design::{
    ControllerKind, PaperExample, PlantMargin, TerminalDesign, TerminalSetReport,
    build_linear_controller, design_terminal, terminal_set_report, terminal_set_report_linear,
};
pub use error::MpcError;
pub use model::{LinearModel, PredictionModel, ScalarPowerModel};
