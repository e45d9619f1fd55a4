//! The KKT residuals at the iterate, the objective and the infeasibility tests.

use crate::dense::{dot, mat_tr_vec_add, mat_vec, mat_vec_add, quad_form};
use crate::problem::Terminal;

use super::{Solver, inf_norm};

impl Solver {
    /// Residuals of the KKT conditions at the iterate; returns the primal and dual
    /// residual (max norms), `mu` and the dual residual's scale `1 + |grad f|_inf`.
    pub(super) fn residuals(&mut self) -> (f64, f64, f64, f64) {
        crate::kernel_dispatch::residuals(self)
    }

    /// [`Solver::residuals`] for inlining into the variants of `kernel_dispatch`.
    #[inline(always)]
    pub(crate) fn residuals_kernel(&mut self) -> (f64, f64, f64, f64) {
        let (n, m, nn) = (self.n, self.m, self.nn);
        let p = &self.prob;
        self.rdx[..n].fill(0.0);
        for k in 1..=nn {
            let r = &mut self.rdx[k * n..(k + 1) * n];
            mat_vec(&p.state_weight[k], &self.x[k * n..(k + 1) * n], r);
            for (ri, qi) in r.iter_mut().zip(&self.q_lin[k * n..(k + 1) * n]) {
                *ri = 2.0 * *ri + qi;
            }
        }
        for k in 0..nn {
            let r = &mut self.rdu[k * m..(k + 1) * m];
            mat_vec(&p.input_weight[k], &self.u[k * m..(k + 1) * m], r);
            for (ri, qi) in r.iter_mut().zip(&self.r_lin[k * m..(k + 1) * m]) {
                *ri = 2.0 * *ri + qi;
            }
        }
        let grad_scale = 1.0 + inf_norm(&self.rdx).max(inf_norm(&self.rdu));
        for k in 0..nn {
            let yk = &self.y[k * n..(k + 1) * n];
            mat_tr_vec_add(&p.b, -1.0, yk, &mut self.rdu[k * m..(k + 1) * m]);
            for (r, yi) in self.rdx[(k + 1) * n..(k + 2) * n].iter_mut().zip(yk) {
                *r += yi;
            }
            if k > 0 {
                mat_tr_vec_add(&p.a, -1.0, yk, &mut self.rdx[k * n..(k + 1) * n]);
            }
            let rp = &mut self.rp[k * n..(k + 1) * n];
            rp.copy_from_slice(&self.x[(k + 1) * n..(k + 2) * n]);
            mat_vec_add(&p.a, -1.0, &self.x[k * n..(k + 1) * n], rp);
            mat_vec_add(&p.b, -1.0, &self.u[k * m..(k + 1) * m], rp);
        }
        let mut res_p = inf_norm(&self.rp);
        for (i, row) in self.rows.iter().enumerate() {
            let v = if row.on_x {
                self.x[row.idx]
            } else {
                self.u[row.idx]
            };
            let c = row.sign * v - row.beta;
            self.rc[i] = c + self.s[i];
            res_p = res_p.max(c.max(0.0));
            let g = if row.on_x {
                &mut self.rdx[row.idx]
            } else {
                &mut self.rdu[row.idx]
            };
            *g += row.sign * self.lam[i];
        }
        let xn = &self.x[nn * n..];
        if let (Some(ie), Terminal::Ellipsoid { p_f, alpha }) = (self.ell, &p.terminal) {
            mat_vec(p_f, xn, &mut self.ge);
            self.ge.iter_mut().for_each(|g| *g *= 2.0);
            let c = 0.5 * dot(&self.ge, xn) - alpha;
            self.rc[ie] = c + self.s[ie];
            res_p = res_p.max(c.max(0.0));
            for (r, g) in self.rdx[nn * n..].iter_mut().zip(&self.ge) {
                *r += self.lam[ie] * g;
            }
        }
        if self.equality {
            res_p = res_p.max(inf_norm(xn));
            for (r, v) in self.rdx[nn * n..].iter_mut().zip(&self.nu) {
                *r += v;
            }
        }
        if let (Some(id), Some(d)) = (self.dec, &p.decrease) {
            let mut val = quad_form(&d.q, &self.x[..n]);
            for k in 1..=nn {
                let w = if k == nn { &d.p } else { &d.q };
                let g = &mut self.gdx[k * n..(k + 1) * n];
                mat_vec(w, &self.x[k * n..(k + 1) * n], g);
                val += dot(g, &self.x[k * n..(k + 1) * n]);
                g.iter_mut().for_each(|v| *v *= 2.0);
            }
            for k in 0..nn {
                let g = &mut self.gdu[k * m..(k + 1) * m];
                mat_vec(&d.r, &self.u[k * m..(k + 1) * m], g);
                val += dot(g, &self.u[k * m..(k + 1) * m]);
                g.iter_mut().for_each(|v| *v *= 2.0);
            }
            let c = val - self.decrease_bound;
            self.rc[id] = c + self.s[id];
            res_p = res_p.max(c.max(0.0));
            let l = self.lam[id];
            for (r, g) in self.rdx.iter_mut().zip(&self.gdx) {
                *r += l * g;
            }
            for (r, g) in self.rdu.iter_mut().zip(&self.gdu) {
                *r += l * g;
            }
        }
        // The rows' residual `c + s` also counts: an iterate whose slack disagrees with its
        // constraint value is not primal feasible in the interior-point sense.
        res_p = res_p.max(inf_norm(&self.rc));
        self.rdx[..n].fill(0.0);
        let res_d = inf_norm(&self.rdx).max(inf_norm(&self.rdu));
        let mu = if self.s.is_empty() {
            0.0
        } else {
            dot(&self.s, &self.lam) / self.s.len() as f64
        };
        (res_p, res_d, mu, grad_scale)
    }

    /// Objective at the iterate, including the constant stage-0 term.
    pub(super) fn objective(&self) -> f64 {
        let (n, m, nn) = (self.n, self.m, self.nn);
        let p = &self.prob;
        let mut f = 0.0;
        for k in 0..=nn {
            let xk = &self.x[k * n..(k + 1) * n];
            f += quad_form(&p.state_weight[k], xk) + dot(&self.q_lin[k * n..(k + 1) * n], xk);
        }
        for k in 0..nn {
            let uk = &self.u[k * m..(k + 1) * m];
            f += quad_form(&p.input_weight[k], uk) + dot(&self.r_lin[k * m..(k + 1) * m], uk);
        }
        f
    }

    /// A Farkas-type test: with the duals normalised to unit max norm, the Lagrangian
    /// without the objective, `l(z) = y'(Cz - b) + nu'x_N + sum lam_i c_i(z)`, is convex;
    /// where its gradient vanishes its value is its infimum, and a positive infimum proves
    /// that no `z` satisfies the constraints. The objective's share of the dual residual
    /// shrinks as the duals diverge, which is what an infeasible problem makes them do.
    pub(super) fn certifies_infeasibility(&mut self) -> bool {
        let big = inf_norm(&self.lam)
            .max(inf_norm(&self.y))
            .max(inf_norm(&self.nu));
        if big < 1e6 {
            return false;
        }
        // l(z) from the residuals: c_i(z) = rc_i - s_i, Cz - b = rp.
        let mut ell = dot(&self.y, &self.rp);
        for i in 0..self.s.len() {
            ell += self.lam[i] * (self.rc[i] - self.s[i]);
        }
        if self.equality {
            ell += dot(&self.nu, &self.x[self.nn * self.n..]);
        }
        let ell = ell / big;
        if ell <= 1e-8 {
            return false;
        }
        // Gradient of l: the dual residual minus the objective gradient.
        let (n, m, nn) = (self.n, self.m, self.nn);
        let p = &self.prob;
        let mut g_inf = 0.0f64;
        for k in 1..=nn {
            mat_vec(
                &p.state_weight[k],
                &self.x[k * n..(k + 1) * n],
                &mut self.scratch_x[..n],
            );
            for j in 0..n {
                let gf = 2.0 * self.scratch_x[j] + self.q_lin[k * n + j];
                g_inf = g_inf.max((self.rdx[k * n + j] - gf).abs());
            }
        }
        for k in 0..nn {
            mat_vec(
                &p.input_weight[k],
                &self.u[k * m..(k + 1) * m],
                &mut self.scratch_u[..m],
            );
            for j in 0..m {
                let gf = 2.0 * self.scratch_u[j] + self.r_lin[k * m + j];
                g_inf = g_inf.max((self.rdu[k * m + j] - gf).abs());
            }
        }
        let z_inf = 1.0 + inf_norm(&self.x).max(inf_norm(&self.u));
        let dim = (self.x.len() + self.u.len()) as f64;
        g_inf / big * z_inf * dim <= 0.1 * ell
    }

    /// The divergence test: multipliers beyond `1e9` times the objective's gradient scale
    /// while the primal residual stays above `1e-6` of its scale. A feasible problem's
    /// multipliers are bounded (by its Lagrange multipliers, large only within a relative
    /// distance ~1e-9 of infeasibility); an infeasible-start method on an infeasible
    /// problem drives them up geometrically while the residual stalls. This is a
    /// heuristic verdict, checked against clarabel's certificates in the tests; with the
    /// ellipsoid's curvature the dual residual grows with the duals, so the Farkas test
    /// above rarely fires on an infeasible ellipsoid.
    pub(super) fn duals_diverge(&self, res_p: f64, scale_p: f64, grad_scale: f64) -> bool {
        let big = inf_norm(&self.lam)
            .max(inf_norm(&self.y))
            .max(inf_norm(&self.nu));
        big > 1e9 * grad_scale && res_p > 1e-6 * scale_p
    }
}
