//! One MPC problem as JSON, for `feasible qp` and for debugging a controller.

use std::time::Instant;

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::error::OcpError;
use crate::problem::{Problem, Terminal};
use crate::solver::{Settings, Solver, Start, Status};

/// The terminal constraint of an [`Instance`].
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize, Default)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum TerminalSpec {
    /// No terminal constraint.
    #[default]
    None,
    /// `x_N = 0`.
    Equality,
    /// `x_N' P x_N <= alpha`, with the terminal weight `P`.
    Ellipsoid {
        /// The level.
        alpha: f64,
    },
}

/// A linear MPC problem: minimise `sum_{k<N} x_k'Q x_k + u_k'R u_k + x_N'P x_N` from `x0`
/// subject to `x_{k+1} = A x_k + B u_k`, the bounds (omitted = unbounded) and the
/// terminal constraint. Matrices are given as rows.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
pub struct Instance {
    /// `A`, `n x n`.
    pub A: Vec<Vec<f64>>,
    /// `B`, `n x m`.
    pub B: Vec<Vec<f64>>,
    /// `Q`, `n x n`.
    pub Q: Vec<Vec<f64>>,
    /// `R`, `m x m`.
    pub R: Vec<Vec<f64>>,
    /// `P`, `n x n`.
    pub P: Vec<Vec<f64>>,
    /// The horizon.
    pub N: usize,
    /// The initial state.
    pub x0: Vec<f64>,
    /// Lower input bounds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub u_min: Option<Vec<f64>>,
    /// Upper input bounds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub u_max: Option<Vec<f64>>,
    /// Lower state bounds (on `x_1..x_N`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x_min: Option<Vec<f64>>,
    /// Upper state bounds (on `x_1..x_N`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x_max: Option<Vec<f64>>,
    /// The terminal constraint (default none).
    #[serde(default)]
    pub terminal: TerminalSpec,
}

/// The verdict of [`solve_instance`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReportStatus {
    /// Solved to tolerance.
    Solved,
    /// Primal infeasible.
    Infeasible,
    /// Iteration cap (or numerical failure) without convergence.
    MaxIterations,
}

/// The result of [`solve_instance`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// The verdict.
    pub status: ReportStatus,
    /// `sum x'Qx + u'Ru + x_N'Px_N` at the returned plan (including `x0'Q x0`).
    pub objective: f64,
    /// `N` rows of `m` inputs.
    pub u: Vec<Vec<f64>>,
    /// `N + 1` rows of `n` states, `x0` first.
    pub x: Vec<Vec<f64>>,
    /// Interior-point iterations.
    pub iterations: usize,
    /// Wall time of the solve, microseconds (excludes validation and set-up).
    pub solve_us: f64,
}

impl Instance {
    /// Validates the instance and builds the [`Problem`].
    ///
    /// # Errors
    /// [`OcpError`] naming the field.
    pub fn to_problem(&self) -> Result<Problem, OcpError> {
        let n = self.A.len();
        let a = matrix("A", &self.A, n, n)?;
        let m = self.B.first().map_or(0, Vec::len);
        if m == 0 {
            return Err(OcpError::field("B", "must have at least one column"));
        }
        let b = matrix("B", &self.B, n, m)?;
        let q = matrix("Q", &self.Q, n, n)?;
        let r = matrix("R", &self.R, m, m)?;
        let p = matrix("P", &self.P, n, n)?;
        if self.x0.len() != n {
            return Err(OcpError::field(
                "x0",
                format!("needs {n} entries, has {}", self.x0.len()),
            ));
        }
        if self.x0.iter().any(|v| !v.is_finite()) {
            return Err(OcpError::field("x0", "has a non-finite entry"));
        }
        let mut prob = Problem::new(a, b, self.N, &q, &r, &p);
        let vecs = [
            ("u_min", &self.u_min, &mut prob.u_min),
            ("u_max", &self.u_max, &mut prob.u_max),
            ("x_min", &self.x_min, &mut prob.x_min),
            ("x_max", &self.x_max, &mut prob.x_max),
        ];
        for (name, given, dest) in vecs {
            if let Some(v) = given {
                if v.len() != dest.len() {
                    return Err(OcpError::field(
                        name,
                        format!("needs {} entries, has {}", dest.len(), v.len()),
                    ));
                }
                dest.copy_from_slice(v);
            }
        }
        prob.terminal = match self.terminal {
            TerminalSpec::None => Terminal::None,
            TerminalSpec::Equality => Terminal::Equality,
            TerminalSpec::Ellipsoid { alpha } => Terminal::Ellipsoid {
                p_f: prob.state_weight[self.N.min(prob.state_weight.len() - 1)].clone(),
                alpha,
            },
        };
        prob.validate().map_err(|e| match e {
            OcpError::Field { field, reason } if field == "terminal.P" => OcpError::Field {
                field: "P".into(),
                reason: format!("{reason} (the ellipsoid uses P)"),
            },
            OcpError::NotDefinite { field, kind } if field == "terminal.P" => OcpError::Field {
                field: "P".into(),
                reason: format!("must be positive {kind} for the terminal ellipsoid"),
            },
            other => other,
        })?;
        Ok(prob)
    }
}

/// Solves one instance with the default settings.
///
/// # Errors
/// [`OcpError`] naming the field of an ill-posed instance.
pub fn solve_instance(instance: &Instance) -> Result<Report, OcpError> {
    let prob = instance.to_problem()?;
    let (n, m, nn) = (prob.n(), prob.m(), prob.horizon);
    let mut solver = Solver::new(prob, Settings::default())?;
    let t0 = Instant::now();
    let out = solver.solve(&instance.x0, Start::Cold)?;
    let solve_us = t0.elapsed().as_secs_f64() * 1e6;
    let status = match out.status {
        Status::Solved => ReportStatus::Solved,
        Status::Infeasible => ReportStatus::Infeasible,
        Status::MaxIterations
        | Status::OverBudget
        | Status::NumericalFailure
        | Status::Accepted => ReportStatus::MaxIterations,
    };
    Ok(Report {
        status,
        objective: out.objective,
        u: solver
            .inputs()
            .chunks(m)
            .take(nn)
            .map(<[f64]>::to_vec)
            .collect(),
        x: solver
            .states()
            .chunks(n)
            .take(nn + 1)
            .map(<[f64]>::to_vec)
            .collect(),
        iterations: out.iterations,
        solve_us,
    })
}

fn matrix(field: &str, rows: &[Vec<f64>], r: usize, c: usize) -> Result<DMatrix<f64>, OcpError> {
    if rows.len() != r {
        return Err(OcpError::field(
            field,
            format!("needs {r} rows, has {}", rows.len()),
        ));
    }
    for (i, row) in rows.iter().enumerate() {
        if row.len() != c {
            return Err(OcpError::field(
                field,
                format!("row {i} needs {c} entries, has {}", row.len()),
            ));
        }
        if row.iter().any(|v| !v.is_finite()) {
            return Err(OcpError::field(
                field,
                format!("row {i} has a non-finite entry"),
            ));
        }
    }
    Ok(DMatrix::from_fn(r, c, |i, j| rows[i][j]))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn scalar(json: &str) -> Result<Report, OcpError> {
        let inst: Instance = serde_json::from_str(json).unwrap();
        solve_instance(&inst)
    }

    #[test]
    fn scalar_one_step_problem_matches_the_hand_solution() {
        // x1 = x0 + u, cost x0^2 + u^2 + x1^2 with x0 = 1: minimise u^2 + (1 + u)^2, so
        // u = -1/2 and the objective is 1 + 1/4 + 1/4 = 1.5.
        let r = scalar(r#"{"A":[[1]],"B":[[1]],"Q":[[1]],"R":[[1]],"P":[[1]],"N":1,"x0":[1]}"#)
            .unwrap();
        assert_eq!(r.status, ReportStatus::Solved);
        assert!((r.u[0][0] + 0.5).abs() < 1e-9, "{:?}", r.u);
        assert!((r.objective - 1.5).abs() < 1e-9);
        assert_eq!(r.x.len(), 2);
    }

    #[test]
    fn active_input_bound_gives_the_clipped_solution() {
        // Same problem with u >= -0.2: the objective is convex in u, so u = -0.2 and the
        // cost is 1 + 0.04 + 0.64 = 1.68.
        let r = scalar(
            r#"{"A":[[1]],"B":[[1]],"Q":[[1]],"R":[[1]],"P":[[1]],"N":1,"x0":[1],"u_min":[-0.2]}"#,
        )
        .unwrap();
        assert_eq!(r.status, ReportStatus::Solved);
        assert!((r.u[0][0] + 0.2).abs() < 1e-8, "{:?}", r.u);
        assert!((r.objective - 1.68).abs() < 1e-8);
    }

    #[test]
    fn terminal_equality_forces_the_deadbeat_input() {
        // x1 = 0 needs u = -1: objective 1 + 1 = 2.
        let r = scalar(r#"{"A":[[1]],"B":[[1]],"Q":[[1]],"R":[[1]],"P":[[1]],"N":1,"x0":[1],"terminal":{"kind":"equality"}}"#)
            .unwrap();
        assert_eq!(r.status, ReportStatus::Solved);
        assert!((r.u[0][0] + 1.0).abs() < 1e-8, "{:?}", r.u);
        assert!((r.objective - 2.0).abs() < 1e-8);
    }

    #[test]
    fn unreachable_terminal_equality_is_infeasible() {
        // |u| <= 0.5 cannot bring x0 = 1 to 0 in one step.
        let r = scalar(r#"{"A":[[1]],"B":[[1]],"Q":[[1]],"R":[[1]],"P":[[1]],"N":1,"x0":[1],"u_min":[-0.5],"u_max":[0.5],"terminal":{"kind":"equality"}}"#)
            .unwrap();
        assert_eq!(r.status, ReportStatus::Infeasible);
    }

    #[test]
    fn bad_fields_are_named() {
        let e = scalar(r#"{"A":[[1]],"B":[[1]],"Q":[[1]],"R":[[1, 2]],"P":[[1]],"N":1,"x0":[1]}"#)
            .unwrap_err();
        assert!(e.to_string().contains("`R`"), "{e}");
        let e = scalar(r#"{"A":[[1]],"B":[[1]],"Q":[[1]],"R":[[1]],"P":[[1]],"N":1,"x0":[1],"u_min":[1],"u_max":[0]}"#)
            .unwrap_err();
        assert!(e.to_string().contains("`u_min`"), "{e}");
        let e = scalar(r#"{"A":[[1]],"B":[[1]],"Q":[[-1]],"R":[[1]],"P":[[1]],"N":1,"x0":[1]}"#)
            .unwrap_err();
        assert!(e.to_string().contains("`Q`"), "{e}");
        let e = scalar(r#"{"A":[[1]],"B":[[1]],"Q":[[1]],"R":[[1]],"P":[[1]],"N":0,"x0":[1]}"#)
            .unwrap_err();
        assert!(e.to_string().contains("`N`"), "{e}");
        assert!(
            serde_json::from_str::<Instance>(
                r#"{"A":[[1]],"B":[[1]],"Q":[[1]],"R":[[1]],"P":[[1]],"N":1,"x0":[1],"extra":1}"#
            )
            .is_err()
        );
    }
}
