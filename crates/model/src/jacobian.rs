//! The geometric Jacobian of a point on a link: `[omega; v_p] = J(q) qd` in world
//! coordinates, with mimic followers folded onto their leaders' columns.

use nalgebra::{DMatrix, Vector3};

use crate::dynamics::check_len;
use crate::error::ModelError;
use crate::robot::Robot;
use crate::workspace::DynamicsWorkspace;

impl Robot {
    /// Jacobian (`6 x dof`, rows: angular velocity, then linear velocity of the
    /// point) of the point `point_in_link` (link frame) on link `link` (index
    /// into [`Robot::links`]), in world coordinates. `J' F` maps a world wrench
    /// `F = [torque about the point; force]` applied there to joint efforts.
    pub fn link_jacobian(
        &self,
        q: &[f64],
        link: usize,
        point_in_link: [f64; 3],
        ws: &mut DynamicsWorkspace,
        out: &mut DMatrix<f64>,
    ) -> Result<(), ModelError> {
        ws.check(self)?;
        check_len("q", self.dof(), q.len())?;
        check_len("jacobian rows", 6, out.nrows())?;
        check_len("jacobian columns", self.dof(), out.ncols())?;
        let placement = self
            .placement(link)
            .ok_or_else(|| ModelError::UnknownLink {
                context: "link_jacobian",
                name: format!("#{link}"),
            })?;
        self.kinematics(q, ws);
        let p = self
            .world_from_link_pose(link, ws)
            .transform_point(&Vector3::from(point_in_link));
        out.fill(0.0);
        let mut b = placement.body;
        while let Some(i) = b {
            let body = &self.bodies[i];
            let pose = ws.world_from_body[i];
            let axis = pose.rotation * body.axis;
            let (w, v) = if body.revolute {
                (axis, axis.cross(&(p - pose.translation)))
            } else {
                (Vector3::zeros(), axis)
            };
            for r in 0..3 {
                out[(r, body.dof)] += body.multiplier * w[r];
                out[(r + 3, body.dof)] += body.multiplier * v[r];
            }
            b = body.parent;
        }
        Ok(())
    }
}
