//! The analytic derivative `dg/dq` of the gravity torque.
//!
//! For a revolute joint `i` with world axis `a_i` through `o_i`, whose subtree has
//! mass `M_i` and first moment `h_i = sum m_k c_k`, the gravity torque is
//! `g_i = -a_i . (w_i x g0)` with `w_i = h_i - M_i o_i`; for a prismatic joint
//! `g_i = -M_i a_i . g0`. Turning an ancestor (or the joint itself) `j` rotates
//! `a_i` and `w_i` about `a_j` (`da_i = a_j x a_i`, `dw_i = a_j x w_i`); turning a
//! descendant `j` changes `h_i` by `a_j x w_j` (revolute) or `M_j a_j`
//! (prismatic); translating an ancestor changes nothing. The result is the
//! Hessian of the potential energy, hence symmetric.

use nalgebra::{DMatrix, Vector3};

use crate::dynamics::check_square;
use crate::error::ModelError;
use crate::parameters::Parameters;
use crate::robot::Robot;
use crate::workspace::DynamicsWorkspace;

impl Robot {
    /// The gravity stiffness `dg/dq` at `q` (`dof x dof`, symmetric), computed
    /// analytically (no finite differences).
    pub fn gravity_jacobian(
        &self,
        params: &Parameters,
        q: &[f64],
        ws: &mut DynamicsWorkspace,
        out: &mut DMatrix<f64>,
    ) -> Result<(), ModelError> {
        self.prepare(params, q, ws)?;
        check_square("gravity jacobian output", self.dof(), out)?;
        self.gravity_jacobian_full(params, ws);
        self.reduce_matrix(&ws.dg_full, out);
        Ok(())
    }

    /// `ws.dg_full` from the prepared workspace.
    pub(crate) fn gravity_jacobian_full(&self, params: &Parameters, ws: &mut DynamicsWorkspace) {
        let g0 = params.gravity;
        let nb = self.bodies.len();
        for (b, body) in self.bodies.iter().enumerate() {
            let pose = ws.world_from_body[b];
            ws.axis_world[b] = pose.rotation * body.axis;
            // The joint frame origin (fixed in the parent): for a revolute joint it
            // coincides with the body origin.
            let joint_in_world = match body.parent {
                Some(p) => ws.world_from_body[p].compose(&body.parent_from_joint),
                None => body.parent_from_joint,
            };
            ws.origin_world[b] = joint_in_world.translation;
            let inertia = ws.inertia[b];
            ws.sub_mass[b] = inertia.mass;
            ws.sub_moment[b] =
                pose.rotation * inertia.first_moment + pose.translation * inertia.mass;
        }
        for (b, body) in self.bodies.iter().enumerate().rev() {
            if let Some(p) = body.parent {
                let (m, h) = (ws.sub_mass[b], ws.sub_moment[b]);
                ws.sub_mass[p] += m;
                ws.sub_moment[p] += h;
            }
        }
        let w = |ws: &DynamicsWorkspace, i: usize| {
            ws.sub_moment[i] - ws.origin_world[i] * ws.sub_mass[i]
        };
        ws.dg_full.fill(0.0);
        for i in 0..nb {
            let ai = ws.axis_world[i];
            let wi = w(ws, i);
            let rev_i = self.bodies[i].revolute;
            // Ancestors and the joint itself.
            let mut j = Some(i);
            while let Some(jj) = j {
                if self.bodies[jj].revolute {
                    let aj = ws.axis_world[jj];
                    let d = if rev_i {
                        -(aj.cross(&ai).dot(&wi.cross(&g0)) + ai.dot(&aj.cross(&wi).cross(&g0)))
                    } else {
                        -ws.sub_mass[i] * aj.cross(&ai).dot(&g0)
                    };
                    ws.dg_full[(i, jj)] = d;
                }
                j = self.bodies[jj].parent;
            }
            // Strict descendants.
            if rev_i {
                for jj in (i + 1)..nb {
                    if !self.is_ancestor(i, jj) {
                        continue;
                    }
                    let aj = ws.axis_world[jj];
                    let dh: Vector3<f64> = if self.bodies[jj].revolute {
                        aj.cross(&w(ws, jj))
                    } else {
                        aj * ws.sub_mass[jj]
                    };
                    ws.dg_full[(i, jj)] = -ai.dot(&dh.cross(&g0));
                }
            }
        }
    }

    /// Whether body `a` is a strict ancestor of body `b`.
    pub(crate) fn is_ancestor(&self, a: usize, b: usize) -> bool {
        let mut j = self.bodies.get(b).and_then(|x| x.parent);
        while let Some(p) = j {
            if p == a {
                return true;
            }
            j = self.bodies.get(p).and_then(|x| x.parent);
        }
        false
    }
}
