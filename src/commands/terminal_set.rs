//! `feasible terminal-set`: the terminal set `W` of a controller — gain `K`,
//! Lyapunov matrix `P`, level `alpha`, disturbance margin and how each was verified.
//!
//! For a URDF scenario with the Appendix ellipsoid and the LQR law it also certifies a level
//! for the robot's NONLINEAR RK4 map (interval mean-value enclosure,
//! `feasible_mpc::robot_certify`), for `K`, `P` designed on that map's own Jacobians at 0,
//! and says whether the controller's level is within it.
//!
//! For a URDF scenario with an ellipsoid `W` it also maps the state-disturbance margin to
//! joint torques through the input matrix `B` ([`TorqueMargin`]).

use std::path::PathBuf;

use feasible_model::{DiscreteMap, Linearization};
use feasible_mpc::robot_certify::{CertifyOptions, RobotCertifier, robot_terminal_design};
use feasible_mpc::{
    BoxConstraints, LinearModel, PaperExample, QuadraticCost, TerminalSetReport,
    terminal_set_report,
};
use feasible_scenario::{LocalLaw, ModelSpec, Scenario};
use feasible_vocab::TerminalKind;
use nalgebra::{DMatrix, SymmetricEigen};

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
    /// Sub-box budget per tried level of the nonlinear certificate (robots; 0: skip it).
    #[arg(long, value_name = "N", default_value_t = 32)]
    pub certify_boxes: usize,
}

/// The nonlinear-map certificate of a robot scenario's ellipsoid.
#[derive(Debug, serde::Serialize)]
struct NonlinearReport {
    /// Level certified for the RK4 map (min with (22)).
    alpha: Option<f64>,
    /// The controller's level (from its linear prediction model).
    controller_alpha: Option<f64>,
    /// Whether the controller's level is within the certified one.
    controller_alpha_certified: bool,
    /// RK4 substeps of the map certified.
    substeps: usize,
    /// Wall time of the certificate (s).
    seconds: f64,
    /// How, or why not.
    verified: String,
}

/// The largest joint-torque disturbances under which the local law `h_L(x) = -Kx` keeps the
/// ellipsoid `W = {x : x'Px <= alpha}` invariant for the controller's linear model.
///
/// Derivation. A torque disturbance `d` adds to the applied torque, i.e. to `u = tau - g(q*)`;
/// held over a control period (a `random` disturbance whose `sample_period_s` is `dt` and that
/// has no `bandwidth_hz`), the ZOH model gives `x+ = (A - BK) x + B d = F x + B d`. Write
/// `||y||_P = sqrt(y'Py)`, a norm since `P` is positive definite, so `W = {||x||_P <=
/// sqrt(alpha)}`. With the Cholesky factor `P = LL'` and `x = L^{-T} z`, `||x||_P = ||z||` and
/// `||Fx||_P^2 = z' L^{-1} F'PF L^{-T} z`, so `||Fx||_P <= rho ||x||_P` with
/// `rho^2 = lambda_max(L^{-1} F'PF L^{-T})` (the eigenvalues of `P^{-1/2} F'PF P^{-1/2}`).
/// By the triangle inequality, for `x` in `W`:
/// `||Fx + Bd||_P <= rho sqrt(alpha) + ||Bd||_P`, which is at most `sqrt(alpha)` whenever
/// `||Bd||_P <= gamma = (1 - rho) sqrt(alpha)` (needs `rho < 1`). Hence:
/// * one joint `j` disturbed: `|d_j| <= gamma / sqrt((B'PB)_jj)` (`per_joint`);
/// * any `d` with `||d||_2 <= gamma / sqrt(lambda_max(B'PB))` (`norm_bound`);
/// * several joints at once, `|d_j| <= b_j`: sufficient that `sum_j b_j / per_joint_j <= 1`
///   (triangle inequality again).
///
/// The bound is sufficient, not tight (the triangle inequality ignores the direction of `Fx`),
/// and it is for the model: the rapier and analytic plants differ from `F` by their
/// nonlinearity and, for rapier, by their contact solver.
#[derive(Debug, serde::Serialize)]
pub struct TorqueMargin {
    /// Joint names, in the order of `per_joint` (the controller's inputs).
    pub joints: Vec<String>,
    /// Largest `|d_j|` (N m) on joint `j` alone that keeps `W` invariant.
    pub per_joint: Vec<f64>,
    /// Largest Euclidean norm of `d` (N m) that keeps `W` invariant, whatever its direction.
    pub norm_bound: f64,
    /// `rho`: the contraction of `F = A - BK` in the `P`-norm.
    pub rho: f64,
    /// `gamma = (1 - rho) sqrt(alpha)`: the `P`-norm a disturbance `Bd` may have.
    pub gamma: f64,
}

impl TorqueMargin {
    /// The margin of `W = {x'Px <= alpha}` under `h_L = -Kx` for the model `(lin.a, lin.b)`;
    /// `None` when `P` is not positive definite or `F` does not contract (`rho >= 1`).
    pub fn of(
        lin: &Linearization,
        k: &[Vec<f64>],
        p: &[Vec<f64>],
        alpha: f64,
        joints: Vec<String>,
    ) -> Option<TorqueMargin> {
        let n = lin.a.nrows();
        let m = lin.b.ncols();
        let rows = |v: &[Vec<f64>], r: usize, c: usize| -> Option<DMatrix<f64>> {
            (v.len() == r && v.iter().all(|row| row.len() == c))
                .then(|| DMatrix::from_fn(r, c, |i, j| v[i][j]))
        };
        let k = rows(k, m, n)?;
        let p = rows(p, n, n)?;
        let f = &lin.a - &lin.b * k;
        let l = p.clone().cholesky()?.l();
        let l_inv = l.clone().try_inverse()?;
        let g = &l_inv * f.transpose() * &p * &f * l_inv.transpose();
        let g = (&g + g.transpose()) * 0.5;
        let lambda = SymmetricEigen::new(g).eigenvalues.max();
        let rho = lambda.max(0.0).sqrt();
        if !(rho < 1.0 && alpha > 0.0) {
            return None;
        }
        let gamma = (1.0 - rho) * alpha.sqrt();
        let bpb = lin.b.transpose() * &p * &lin.b;
        let bpb = (&bpb + bpb.transpose()) * 0.5;
        let per_joint = (0..m).map(|j| gamma / bpb[(j, j)].sqrt()).collect();
        let norm_bound = gamma / SymmetricEigen::new(bpb).eigenvalues.max().sqrt();
        Some(TorqueMargin {
            joints,
            per_joint,
            norm_bound,
            rho,
            gamma,
        })
    }
}

/// The torque margin of a robot scenario's ellipsoid `W` (`None` for other scenarios).
fn robot_torque_margin(
    s: &Scenario,
    report: &TerminalSetReport,
) -> Result<Option<TorqueMargin>, Failure> {
    let (ModelSpec::Urdf(u), TerminalKind::Ellipsoid, Some(alpha)) =
        (&s.model, &s.controller.terminal.set, report.alpha)
    else {
        return Ok(None);
    };
    let frame = feasible_runner::Frame::of(s).map_err(Failure::bad_input)?;
    let Some(lin) = &frame.linearization else {
        return Ok(None);
    };
    let joints = u.robot.joint_names().to_vec();
    Ok(TorqueMargin::of(lin, &report.k, &report.p, alpha, joints))
}

/// Runs `feasible terminal-set`.
pub fn run(a: &TerminalSetArgs) -> Result<u8, Failure> {
    let mut nonlinear = None;
    let mut torque = None;
    let report = match (&a.paper, &a.scenario) {
        (Some(name), _) => {
            let example = PaperExample::from_name(name)
                .map_err(|e| Failure::bad_input(anyhow::anyhow!("--paper: {e}")))?;
            terminal_set_report(example).map_err(Failure::aborted)?
        }
        (None, Some(path)) => {
            let scenario = feasible_scenario::load(path).map_err(Failure::bad_input)?;
            let report = feasible_runner::build_controller(&scenario)
                .map(|setup| setup.report)
                .map_err(Failure::bad_input)?;
            torque = robot_torque_margin(&scenario, &report)?;
            if a.certify_boxes > 0 {
                nonlinear = robot_nonlinear(&scenario, &report, a.certify_boxes)?;
            }
            report
        }
        (None, None) => {
            return Err(Failure::bad_input(anyhow::anyhow!(
                "give a scenario file or --paper NAME"
            )));
        }
    };
    if a.json {
        let mut value = serde_json::to_value(&report).map_err(Failure::aborted)?;
        if let (Some(nl), Some(obj)) = (&nonlinear, value.as_object_mut()) {
            obj.insert(
                "nonlinear".into(),
                serde_json::to_value(nl).map_err(Failure::aborted)?,
            );
        }
        if let (Some(tm), Some(obj)) = (&torque, value.as_object_mut()) {
            obj.insert(
                "torque_margin".into(),
                serde_json::to_value(tm).map_err(Failure::aborted)?,
            );
        }
        let text = serde_json::to_string_pretty(&value).map_err(Failure::aborted)?;
        println!("{text}");
    } else {
        print_report(&report);
        if let Some(tm) = &torque {
            print_torque(tm);
        }
        if let Some(nl) = &nonlinear {
            print_nonlinear(nl);
        }
    }
    Ok(OK)
}

/// The level certified for the robot's nonlinear RK4 map (URDF scenarios with the Appendix
/// ellipsoid and the LQR law; `None` otherwise).
fn robot_nonlinear(
    s: &Scenario,
    report: &TerminalSetReport,
    max_boxes: usize,
) -> Result<Option<NonlinearReport>, Failure> {
    let (ModelSpec::Urdf(u), TerminalKind::Ellipsoid, LocalLaw::Lqr) = (
        &s.model,
        &s.controller.terminal.set,
        s.controller.terminal.local_law,
    ) else {
        return Ok(None);
    };
    let start = std::time::Instant::now();
    let frame = feasible_runner::Frame::of(s).map_err(Failure::bad_input)?;
    let Some(lin) = &frame.linearization else {
        return Ok(None);
    };
    let params = u.robot.nominal_parameters();
    let dt = s.controller.dt;
    let substeps = DiscreteMap::recommended_substeps(&u.robot, &params, &u.target_q, dt)
        .map_err(Failure::aborted)?;
    let map =
        DiscreteMap::new(&u.robot, &params, &u.target_q, dt, substeps).map_err(Failure::aborted)?;
    let b = &frame.bounds;
    let bounds = BoxConstraints {
        u_min: b.u_min.iter().copied().collect(),
        u_max: b.u_max.iter().copied().collect(),
        x_min: b.x_min.iter().copied().collect(),
        x_max: b.x_max.iter().copied().collect(),
    };
    let cost = QuadraticCost::new(s.controller.q.clone(), s.controller.r.clone())
        .map_err(Failure::aborted)?;
    let model = LinearModel::new(lin.a.clone(), lin.b.clone()).map_err(Failure::aborted)?;
    let options = CertifyOptions {
        max_boxes,
        ..CertifyOptions::default()
    };
    let outcome = RobotCertifier::new(&map, options)
        .and_then(|c| robot_terminal_design(&model, &c, &cost, &bounds));
    let seconds = start.elapsed().as_secs_f64();
    Ok(Some(match outcome {
        Ok(design) => {
            let alpha = design.report.alpha;
            NonlinearReport {
                alpha,
                controller_alpha: report.alpha,
                controller_alpha_certified: matches!(
                    (alpha, report.alpha),
                    (Some(nl), Some(c)) if c <= nl
                ),
                substeps,
                seconds,
                verified: design.report.verified,
            }
        }
        Err(e) => NonlinearReport {
            alpha: None,
            controller_alpha: report.alpha,
            controller_alpha_certified: false,
            substeps,
            seconds,
            verified: e.to_string(),
        },
    }))
}

fn print_nonlinear(nl: &NonlinearReport) {
    match nl.alpha {
        Some(alpha) => println!(
            "nonlinear RK4 map ({} substeps): alpha certified = {alpha:.6e} for K_rk4, P_rk4 \
             (designed on the RK4 map's own Jacobians at 0; their difference to the controller's \
             ZOH K, P is stated below); the controller's alpha {} ({:.1} s)",
            nl.substeps,
            if nl.controller_alpha_certified {
                "is within it"
            } else {
                "is NOT within it: certified for the linear model only"
            },
            nl.seconds
        ),
        None => println!(
            "nonlinear RK4 map ({} substeps): no level certified; the controller's alpha is \
             certified for the linear model only ({:.1} s)",
            nl.substeps, nl.seconds
        ),
    }
    println!("nonlinear certificate: {}", nl.verified);
}

fn print_torque(tm: &TorqueMargin) {
    println!(
        "torque margin (N m, one joint at a time; W invariant under h_L for the linear model):"
    );
    for (name, m) in tm.joints.iter().zip(&tm.per_joint) {
        println!("  {name:>12}  {m:.5}");
    }
    println!(
        "  ||d||_2 <= {:.5} N m keeps W invariant in any direction (rho = {:.6}, \
         gamma = (1 - rho) sqrt(alpha) = {:.6})",
        tm.norm_bound, tm.rho, tm.gamma
    );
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
    match &r.plant_disturbance_margin {
        Some(pm) => {
            println!(
                "disturbance margin = {}   (process {})",
                fmt_row(&pm.margin),
                pm.plant
            );
            println!(
                "                     {}   (prediction model)",
                fmt_row(&r.disturbance_margin)
            );
        }
        None => println!("disturbance margin = {}", fmt_row(&r.disturbance_margin)),
    }
    println!("verified: {}", r.verified);
}

fn fmt_row(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:>11.5}")).collect();
    format!("[{}]", items.join(" "))
}
