//! [`inspect`]: the figures `feasible inspect` prints (joint names, `M(q)`,
//! `C(q, qd) qd`, `g(q)`, and optionally the ZOH `A`, `B` at `q`).

use serde::Serialize;

use crate::error::ModelError;
use crate::robot::Robot;
use crate::workspace::DynamicsWorkspace;

/// What `feasible inspect` reports. Serializes to the JSON object with keys
/// `joints`, `q`, `qd`, `mass_matrix`, `coriolis`, `gravity` and, when
/// linearized, `dt`, `A`, `B` (matrices as arrays of rows).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct InspectReport {
    /// Robot name.
    pub robot: String,
    /// Independent joint names in coordinate order.
    pub joints: Vec<String>,
    /// Configuration used.
    pub q: Vec<f64>,
    /// Velocity used.
    pub qd: Vec<f64>,
    /// `M(q)`, rows.
    pub mass_matrix: Vec<Vec<f64>>,
    /// `C(q, qd) qd`.
    pub coriolis: Vec<f64>,
    /// `g(q)`.
    pub gravity: Vec<f64>,
    /// Sample time of the linearization.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dt: Option<f64>,
    /// ZOH `A` at `(q, 0)`, rows.
    #[serde(rename = "A", skip_serializing_if = "Option::is_none")]
    pub a: Option<Vec<Vec<f64>>>,
    /// ZOH `B` at `(q, 0)`, rows.
    #[serde(rename = "B", skip_serializing_if = "Option::is_none")]
    pub b: Option<Vec<Vec<f64>>>,
}

fn rows(m: &nalgebra::DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

/// Evaluates the robot at `q`, `qd` (zeros when `None`) with nominal
/// parameters; with `linearize_dt = Some(h)` also linearizes at `(q, 0)` and
/// discretizes over `h`.
pub fn inspect(
    robot: &Robot,
    q: Option<&[f64]>,
    qd: Option<&[f64]>,
    linearize_dt: Option<f64>,
) -> Result<InspectReport, ModelError> {
    let n = robot.dof();
    let q = q.map_or_else(|| vec![0.0; n], <[f64]>::to_vec);
    let qd = qd.map_or_else(|| vec![0.0; n], <[f64]>::to_vec);
    for (what, v) in [("q", &q), ("qd", &qd)] {
        if v.len() != n {
            return Err(ModelError::Dimension {
                what,
                expected: n,
                got: v.len(),
            });
        }
        if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
            return Err(ModelError::InvalidParameter {
                field: what.into(),
                value: *bad,
                fault: "must be finite",
            });
        }
    }
    let params = robot.nominal_parameters();
    let mut ws = DynamicsWorkspace::new(robot);
    let mut m = nalgebra::DMatrix::zeros(n, n);
    robot.mass_matrix(&params, &q, &mut ws, &mut m)?;
    let mut coriolis = vec![0.0; n];
    robot.coriolis_torque(&params, &q, &qd, &mut ws, &mut coriolis)?;
    let mut gravity = vec![0.0; n];
    robot.gravity_torque(&params, &q, &mut ws, &mut gravity)?;
    let lin = linearize_dt
        .map(|dt| robot.linearize(&params, &q, dt))
        .transpose()?;
    Ok(InspectReport {
        robot: robot.name().to_owned(),
        joints: robot.joint_names().to_vec(),
        q,
        qd,
        mass_matrix: rows(&m),
        coriolis,
        gravity,
        dt: lin.as_ref().map(|l| l.dt),
        a: lin.as_ref().map(|l| rows(&l.a)),
        b: lin.as_ref().map(|l| rows(&l.b)),
    })
}

impl InspectReport {
    /// A human-readable rendering.
    pub fn to_text(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let vec = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:>12.6}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let _ = writeln!(s, "robot {} ({} joints)", self.robot, self.joints.len());
        let _ = writeln!(s, "joints: {}", self.joints.join(", "));
        let _ = writeln!(s, "q     = {}", vec(&self.q));
        let _ = writeln!(s, "qd    = {}", vec(&self.qd));
        let _ = writeln!(s, "M(q) =");
        for r in &self.mass_matrix {
            let _ = writeln!(s, "  {}", vec(r));
        }
        let _ = writeln!(s, "C(q,qd) qd = {}", vec(&self.coriolis));
        let _ = writeln!(s, "g(q)       = {}", vec(&self.gravity));
        if let (Some(dt), Some(a), Some(b)) = (self.dt, &self.a, &self.b) {
            let _ = writeln!(s, "A (ZOH, dt = {dt}) =");
            for r in a {
                let _ = writeln!(s, "  {}", vec(r));
            }
            let _ = writeln!(s, "B =");
            for r in b {
                let _ = writeln!(s, "  {}", vec(r));
            }
        }
        s
    }
}
