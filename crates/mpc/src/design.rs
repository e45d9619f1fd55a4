//! Terminal-set reports for the CLI (`feasible terminal-set`) and the builders the
//! scenario runner uses to turn `(A, B, Q, R, N, mu, boxes, terminal kind)` into a controller.

use feasible_vocab::TerminalKind;
use nalgebra::DMatrix;

use crate::constraint::{BoxConstraints, Terminal};
use crate::controller::{
    Controller, DualModeCost, LqrController, MpcProblem, OptimalMpc, SuboptimalMpc,
    SuboptimalOptions,
};
use crate::cost::QuadraticCost;
use crate::error::MpcError;
use crate::examples;
use crate::lqr::{dlqr, dlyap, norm_inf};
use crate::moas::maximal_output_admissible_set;
use crate::model::{LinearModel, PredictionModel, ScalarPowerModel};
use crate::terminal_set::{
    EllipsoidCertificate, appendix_ellipsoid, box_certificate, linearize_at_origin,
};

/// A terminal set, as printed by `feasible terminal-set --json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TerminalSetReport {
    /// `ellipsoid`, `box` or `polytope`.
    pub kind: String,
    /// Local gain rows (`h_L(x) = -K x`).
    #[serde(rename = "K")]
    pub k: Vec<Vec<f64>>,
    /// Lyapunov matrix rows (`P = F'PF + Q`).
    #[serde(rename = "P")]
    pub p: Vec<Vec<f64>>,
    /// Level of the ellipsoid (`None` otherwise).
    pub alpha: Option<f64>,
    /// Largest per-state additive disturbance under which `h_L` keeps `W` invariant, for
    /// the prediction model.
    pub disturbance_margin: Vec<f64>,
    /// The same margin for the process the scenario runs, when that process is known in
    /// closed form and differs from the model (Example 2's mismatched process), with its
    /// name; `None` otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub plant_disturbance_margin: Option<PlantMargin>,
    /// What was verified, and how.
    pub verified: String,
}

/// The disturbance margin of `W` for a closed-form process other than the model.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PlantMargin {
    /// The process, e.g. `x^3 + 0.5u^3`.
    pub plant: String,
    /// Largest per-state additive disturbance under which `h_L`, applied to this process,
    /// keeps `W` invariant.
    pub margin: Vec<f64>,
}

/// The paper's examples accepted by `feasible terminal-set --paper NAME`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PaperExample {
    /// Example 1: box `||x||_inf <= 0.225`, LQR law.
    Example1,
    /// Example 2: box `|x| <= 0.5`, `h_L = 0`, nominal model (19).
    Example2,
    /// Example 2, margin for the mismatched plant (21).
    Example2Mismatch,
}

impl PaperExample {
    /// Parse `example1 | example2 | example2-mismatch`.
    pub fn from_name(name: &str) -> Result<Self, MpcError> {
        match name {
            "example1" => Ok(Self::Example1),
            "example2" => Ok(Self::Example2),
            "example2-mismatch" => Ok(Self::Example2Mismatch),
            other => Err(MpcError::Invalid {
                what: "paper example name",
                why: format!("`{other}`: expected example1, example2 or example2-mismatch"),
            }),
        }
    }
}

/// A designed terminal constraint together with its report.
#[derive(Debug, Clone, PartialEq)]
pub struct TerminalDesign {
    /// The constraint for [`MpcProblem::terminal`].
    pub terminal: Terminal,
    /// What was built and verified.
    pub report: TerminalSetReport,
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}

impl TerminalDesign {
    /// The design of an Appendix ellipsoid `{x'Px <= alpha}` with its local law `-Kx`, its
    /// report saying how it was `verified` (the linear and the robot designs certify it
    /// differently, and say so there).
    pub(crate) fn ellipsoid(cert: &EllipsoidCertificate, verified: String) -> TerminalDesign {
        TerminalDesign {
            terminal: Terminal::Set {
                set: crate::constraint::TerminalSet::Ellipsoid {
                    p: cert.p.clone(),
                    alpha: cert.alpha,
                },
                k: cert.k.clone(),
            },
            report: TerminalSetReport {
                kind: "ellipsoid".into(),
                k: rows(&cert.k),
                p: rows(&cert.p),
                alpha: Some(cert.alpha),
                disturbance_margin: cert.disturbance_margin.clone(),
                plant_disturbance_margin: None,
                verified,
            },
        }
    }
}

/// Design the terminal set for `model` (LQR of its linearisation at 0 unless `gain` is
/// given). `plant` (default: the model) is the map used for the disturbance margin of a box.
pub fn design_terminal(
    model: &dyn PredictionModel,
    cost: &QuadraticCost,
    bounds: &BoxConstraints,
    kind: &TerminalKind,
    gain: Option<&DMatrix<f64>>,
    plant: Option<&dyn PredictionModel>,
) -> Result<TerminalDesign, MpcError> {
    let (a, b) = linearize_at_origin(model);
    let k = match gain {
        Some(k) => k.clone(),
        None => dlqr(&a, &b, cost.q(), cost.r())?.k,
    };
    let f = &a - &b * &k;
    let p = dlyap(&f, cost.q())?;
    match kind {
        TerminalKind::Origin => Ok(TerminalDesign {
            terminal: Terminal::Origin,
            report: TerminalSetReport {
                kind: "origin".into(),
                k: rows(&DMatrix::zeros(model.nu(), model.nx())),
                p: rows(&p),
                alpha: None,
                disturbance_margin: vec![0.0; model.nx()],
                plant_disturbance_margin: None,
                verified: "terminal equality x_N = 0 (h_L = 0); no disturbance margin".into(),
            },
        }),
        TerminalKind::Ellipsoid => {
            let cert = appendix_ellipsoid(model, cost, bounds)?;
            Ok(TerminalDesign::ellipsoid(&cert, cert.verified.clone()))
        }
        TerminalKind::MaximalAdmissible => {
            if model.as_linear().is_none() {
                return Err(MpcError::Invalid {
                    what: "terminal kind",
                    why: "the maximal output admissible set needs a linear model".into(),
                });
            }
            let moas = maximal_output_admissible_set(&f, &k, bounds, 200)?;
            let nrows = match &moas.set {
                crate::constraint::TerminalSet::Polytope { h, .. } => h.nrows(),
                crate::constraint::TerminalSet::Ellipsoid { .. } => 0,
            };
            Ok(TerminalDesign {
                terminal: Terminal::Set {
                    set: moas.set.clone(),
                    k: k.clone(),
                },
                report: TerminalSetReport {
                    kind: "polytope".into(),
                    k: rows(&k),
                    p: rows(&p),
                    alpha: None,
                    disturbance_margin: moas.disturbance_margin,
                    plant_disturbance_margin: None,
                    verified: format!(
                        "maximal output admissible set (Gilbert-Tan): O_inf = O_t, t* = {}, \
                         {nrows} rows, {} LPs (clarabel); invariant and admissible by construction; \
                         margin_j = min_i slack_i/|H_ij| by LP",
                        moas.t_star, moas.lps
                    ),
                },
            })
        }
        TerminalKind::Box(w) => {
            let cert = box_certificate(plant.unwrap_or(model), &k, w, bounds)?;
            if !(cert.invariant && cert.admissible) {
                return Err(MpcError::Invalid {
                    what: "terminal box",
                    why: format!("not a valid terminal set: {}", cert.verified),
                });
            }
            let extra = if let Some(lin) = model.as_linear() {
                format!(
                    "; ||A-BK||_inf = {:.6}",
                    norm_inf(&(lin.a() - lin.b() * &k))
                )
            } else {
                String::new()
            };
            Ok(TerminalDesign {
                terminal: Terminal::Set {
                    set: cert.set,
                    k: k.clone(),
                },
                report: TerminalSetReport {
                    kind: "box".into(),
                    k: rows(&k),
                    p: rows(&p),
                    alpha: None,
                    disturbance_margin: cert.disturbance_margin,
                    plant_disturbance_margin: None,
                    verified: format!("{}{extra}", cert.verified),
                },
            })
        }
    }
}

/// The terminal set of one of the paper's examples (what `--paper NAME` prints).
pub fn terminal_set_report(example: PaperExample) -> Result<TerminalSetReport, MpcError> {
    let design = match example {
        PaperExample::Example1 => {
            let model = examples::example1_model()?;
            design_terminal(
                &model,
                &QuadraticCost::identity(2, 1),
                &examples::example1_bounds(),
                &TerminalKind::Box(vec![0.225, 0.225]),
                None,
                None,
            )?
        }
        PaperExample::Example2 | PaperExample::Example2Mismatch => {
            let plant = if example == PaperExample::Example2 {
                ScalarPowerModel::EXAMPLE2
            } else {
                ScalarPowerModel::EXAMPLE2_MISMATCH
            };
            let model = ScalarPowerModel::EXAMPLE2;
            let cost = QuadraticCost::identity(1, 1);
            let bounds = examples::example2_bounds();
            let mut d = design_terminal(
                &model,
                &cost,
                &bounds,
                &TerminalKind::Box(vec![0.5]),
                Some(&DMatrix::zeros(1, 1)),
                Some(&plant),
            )?;
            let ell = appendix_ellipsoid(&model, &cost, &bounds)?;
            d.report.verified = format!(
                "h_L = 0; margin for plant `{}`; {} (for comparison, the Appendix ellipsoid of \
                 the model: alpha = {:.6})",
                if example == PaperExample::Example2 {
                    "x^2 + u^3"
                } else {
                    "x^3 + 0.5u^3"
                },
                d.report.verified,
                ell.alpha
            );
            d
        }
    };
    Ok(design.report)
}

/// The terminal set of a linear problem `(A, B, Q, R, boxes)`, as printed by the CLI.
pub fn terminal_set_report_linear(
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    bounds: &BoxConstraints,
    kind: &TerminalKind,
) -> Result<TerminalSetReport, MpcError> {
    let model = LinearModel::new(a, b)?;
    let cost = QuadraticCost::new(q, r)?;
    Ok(design_terminal(&model, &cost, bounds, kind, None, None)?.report)
}

/// Which controller the scenario asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControllerKind {
    /// Algorithm 1 (needs [`TerminalKind::Origin`]) or Algorithm 2 (any set).
    Suboptimal,
    /// Optimal baseline; dual-mode cost handled as given.
    Optimal(DualModeCost),
    /// The local law alone.
    Lqr,
}

/// Build a controller for a linear model from `(A, B, Q, R, N, boxes, terminal kind)`.
/// Returns the controller and the terminal-set report.
#[allow(clippy::too_many_arguments)]
pub fn build_linear_controller(
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    horizon: usize,
    bounds: BoxConstraints,
    terminal: &TerminalKind,
    kind: ControllerKind,
    opts: SuboptimalOptions,
) -> Result<(Box<dyn Controller + Send>, TerminalSetReport), MpcError> {
    let model = LinearModel::new(a, b)?;
    let cost = QuadraticCost::new(q, r)?;
    let design = design_terminal(&model, &cost, &bounds, terminal, None, None)?;
    if kind == ControllerKind::Lqr {
        let k = match &design.terminal {
            Terminal::Set { k, .. } => k.clone(),
            Terminal::Origin => dlqr(model.a(), model.b(), cost.q(), cost.r())?.k,
        };
        return Ok((Box::new(LqrController::new(k, bounds)?), design.report));
    }
    let problem = MpcProblem {
        model,
        cost,
        bounds,
        terminal: design.terminal,
        horizon,
    };
    let ctrl: Box<dyn Controller + Send> = match kind {
        ControllerKind::Suboptimal => Box::new(SuboptimalMpc::new_linear(problem, opts)?),
        ControllerKind::Optimal(d) => {
            Box::new(OptimalMpc::new(problem, d, opts.max_solver_iterations)?)
        }
        ControllerKind::Lqr => unreachable_lqr()?,
    };
    Ok((ctrl, design.report))
}

fn unreachable_lqr() -> Result<Box<dyn Controller + Send>, MpcError> {
    Err(MpcError::Invalid {
        what: "ControllerKind",
        why: "internal: LQR handled above".into(),
    })
}
