//! The Coriolis matrix `C(q, qd)` built from Christoffel symbols, so that
//! `dM/dt - 2C` is skew-symmetric (Siciliano et al., *Robotics*, eq. 7.45; the
//! choice (2) of Marino & Tomei).
//!
//! `c(q, qd) = C(q, qd) qd` is a quadratic form `c_k = sum_ij Gamma_kij qd_i qd_j`
//! whose coefficients, the Christoffel symbols of the first kind, are symmetric
//! in `i, j`. A quadratic form determines its symmetric bilinear form exactly
//! (polarization): `b(u, v) = (c(u + v) - c(u - v)) / 4`, hence column `j` of the
//! Christoffel `C` is `b(qd, e_j)` — two RNEA passes per column, no finite
//! differences.

use nalgebra::DMatrix;

use crate::dynamics::{check_len, check_square};
use crate::error::ModelError;
use crate::parameters::Parameters;
use crate::robot::Robot;
use crate::workspace::DynamicsWorkspace;

impl Robot {
    /// The Coriolis matrix `C(q, qd)` (Christoffel form: `C qd` equals
    /// [`Robot::coriolis_torque`] and `dM/dt - 2C` is skew-symmetric).
    pub fn coriolis_matrix(
        &self,
        params: &Parameters,
        q: &[f64],
        qd: &[f64],
        ws: &mut DynamicsWorkspace,
        out: &mut DMatrix<f64>,
    ) -> Result<(), ModelError> {
        self.prepare(params, q, ws)?;
        check_len("qd", self.dof(), qd.len())?;
        check_square("coriolis matrix output", self.dof(), out)?;
        let n = self.dof();
        ws.qdd_full.iter_mut().for_each(|v| *v = 0.0);
        let mut plus = std::mem::take(&mut ws.tmp_b);
        let mut minus = std::mem::take(&mut ws.tmp_c);
        for j in 0..n {
            for sign in [1.0, -1.0] {
                let v = &mut ws.tmp;
                v.copy_from_slice(qd);
                v[j] += sign;
                let mut full = std::mem::take(&mut ws.qd_full);
                self.expand(&ws.tmp, &mut full);
                ws.qd_full = full;
                self.rnea_full(params, false, ws);
                let target = if sign > 0.0 { &mut plus } else { &mut minus };
                self.reduce(&ws.tau_full, target);
            }
            for k in 0..n {
                out[(k, j)] = 0.25 * (plus[k] - minus[k]);
            }
        }
        ws.tmp_b = plus;
        ws.tmp_c = minus;
        Ok(())
    }
}
