//! One interior-point iteration: the Newton blocks and their factorisation, the
//! predictor-corrector directions, the low-rank corrections and the step length.

use crate::dense::{dot, lu_solve_in_place, quad_form};
use crate::problem::Terminal;

use super::{Solver, axpy};

impl Solver {
    /// Assembles the Newton blocks at the iterate and factors them; `false` if a block is
    /// not numerically positive definite.
    pub(super) fn factor(&mut self) -> bool {
        let (n, m, nn) = (self.n, self.m, self.nn);
        let p = &self.prob;
        let lam_d = self.dec.map_or(0.0, |i| self.lam[i]);
        for k in 1..=nn {
            let h = &mut self.hx[k];
            h.copy_from(&p.state_weight[k]);
            *h *= 2.0;
            if let Some(d) = &p.decrease {
                let w = if k == nn { &d.p } else { &d.q };
                h.zip_apply(w, |a, b| *a += 2.0 * lam_d * b);
            }
        }
        for k in 0..nn {
            let h = &mut self.hu[k];
            h.copy_from(&p.input_weight[k]);
            *h *= 2.0;
            if let Some(d) = &p.decrease {
                h.zip_apply(&d.r, |a, b| *a += 2.0 * lam_d * b);
            }
        }
        for (i, row) in self.rows.iter().enumerate() {
            let w = self.lam[i] / self.s[i];
            if row.on_x {
                let (k, j) = (row.idx / n, row.idx % n);
                self.hx[k][(j, j)] += w;
            } else {
                let (k, j) = (row.idx / m, row.idx % m);
                self.hu[k][(j, j)] += w;
            }
        }
        if let (Some(ie), Terminal::Ellipsoid { p_f, .. }) = (self.ell, &p.terminal) {
            // The curvature 2 lam_e P_f goes into the block; the rank-one part
            // (lam_e / s_e) g_e g_e' is a low-rank term (see `low_rank_correction`).
            let l = self.lam[ie];
            self.hx[nn].zip_apply(p_f, |a, b| *a += 2.0 * l * b);
        }
        // Rounding in P_k can cost definiteness when barrier weights reach ~1e12 near
        // the solution; a diagonal shift at the rounding level of the largest block entry
        // restores it, and refinement against the shifted blocks keeps the step consistent.
        let mut shift = 0.0;
        // The scale is a pass over every block, only needed when a factorisation fails.
        let mut scale = None;
        while self.ric.factor(&self.hx, &self.hu).is_err() {
            let scale = *scale.get_or_insert_with(|| {
                self.hx
                    .iter()
                    .chain(&self.hu)
                    .fold(1.0f64, |a, h| a.max(h.amax()))
            });
            let next = if shift == 0.0 {
                1e-14 * scale
            } else {
                shift * 100.0
            };
            if !next.is_finite() || next > 1e-6 * scale {
                return false;
            }
            for h in self.hx.iter_mut().skip(1).chain(self.hu.iter_mut()) {
                for i in 0..h.nrows() {
                    h[(i, i)] += next - shift;
                }
            }
            shift = next;
        }
        // Responses of the factored step to the low-rank parts (crate docs, "Low-rank
        // terms"): the rank-one rows' gradients, and unit multipliers of x_N = 0.
        let nr = self.rank_rows.len();
        for r in 0..nr {
            if Some(self.rank_rows[r]) == self.ell {
                self.rg_x[r].fill(0.0);
                self.rg_x[r][nn * n..].copy_from_slice(&self.ge);
                self.rg_u[r].fill(0.0);
            } else {
                self.rg_x[r].copy_from_slice(&self.gdx);
                self.rg_u[r].copy_from_slice(&self.gdu);
            }
        }
        self.cv.fill(0.0);
        let blocks = self
            .settings
            .refinement
            .then_some([&self.hx[..], &self.hu[..]]);
        for r in 0..nr {
            self.ric.solve_refined(
                blocks,
                [&self.rg_x[r], &self.rg_u[r], &self.cv],
                [&mut self.rv_x[r], &mut self.rv_u[r], &mut self.rv_y[r]],
            );
        }
        for r in 0..nr {
            for c in 0..nr {
                self.g_v[(r, c)] =
                    dot(&self.rg_x[r], &self.rv_x[c]) + dot(&self.rg_u[r], &self.rv_u[c]);
            }
        }
        if self.equality {
            self.gu.fill(0.0);
            for i in 0..n {
                self.gx.fill(0.0);
                self.gx[nn * n + i] = 1.0;
                self.ric.solve_refined(
                    blocks,
                    [&self.gx, &self.gu, &self.cv],
                    [&mut self.ry_x[i], &mut self.ry_u[i], &mut self.ry_y[i]],
                );
                for r in 0..n {
                    self.resp_xn[(r, i)] = self.ry_x[i][nn * n + r];
                }
                for r in 0..nr {
                    self.g_y[(r, i)] =
                        dot(&self.rg_x[r], &self.ry_x[i]) + dot(&self.rg_u[r], &self.ry_u[i]);
                }
            }
        }
        true
    }

    /// The predictor, the centring parameter, the corrector and the update.
    pub(super) fn mehrotra_step(&mut self, mu: f64) {
        let ni = self.s.len();
        for i in 0..ni {
            self.rs[i] = self.s[i] * self.lam[i];
        }
        // The affine step only sets the centring and the second-order terms, so it is not
        // refined, unless there are no inequalities and it is the step.
        self.newton_direction(ni == 0 && self.settings.refinement);
        if ni > 0 {
            let a_aff = self.max_step();
            let mut mu_aff = 0.0;
            for i in 0..ni {
                mu_aff += (self.s[i] + a_aff * self.ds[i]) * (self.lam[i] + a_aff * self.dlam[i]);
            }
            mu_aff /= ni as f64;
            let sigma = (mu_aff / mu).clamp(0.0, 1.0).powi(3);
            self.ds_aff.copy_from_slice(&self.ds);
            self.dlam_aff.copy_from_slice(&self.dlam);
            self.curvature_correction();
            for i in 0..ni {
                self.rs[i] =
                    self.s[i] * self.lam[i] + self.ds_aff[i] * self.dlam_aff[i] - sigma * mu;
            }
            self.newton_direction(self.settings.refinement);
        }
        let alpha = if ni > 0 {
            (0.99 * self.max_step()).min(1.0)
        } else {
            1.0
        };
        // The step is cut where a multiplier would turn negative, typically an inactive
        // row's multiplier heading for zero; the primal part alone may go further. Its
        // inputs, the step as far as the slacks allow (at most the full step, on which
        // the linearised rows hold exactly), are a candidate for the caller's test: with
        // the full primal step the states are the inputs' rollout and the linear rows are
        // met, so a plan that passes the controller's checks often appears one iteration
        // earlier than the iterate does.
        let primal = self.max_primal_step().min(1.0);
        self.trial = primal > alpha;
        if self.trial {
            self.trial_u.copy_from_slice(&self.u);
            axpy(primal, &self.du, &mut self.trial_u);
        }
        axpy(alpha, &self.dx, &mut self.x);
        axpy(alpha, &self.du, &mut self.u);
        axpy(alpha, &self.dy, &mut self.y);
        axpy(alpha, &self.dnu, &mut self.nu);
        axpy(alpha, &self.ds, &mut self.s);
        axpy(alpha, &self.dlam, &mut self.lam);
    }

    /// Second-order correction of the quadratic rows for the corrector: the linearised
    /// row `c + J dz` misses `dz'(Hess c / 2) dz`, which along the affine step is known;
    /// adding it to `rc` makes the corrected step aim at the curved boundary (as
    /// Mehrotra's `ds_aff dlam_aff` does for complementarity). Without it the iteration
    /// can cycle with an active ellipsoid and active input bounds.
    fn curvature_correction(&mut self) {
        let (n, m, nn) = (self.n, self.m, self.nn);
        if let (Some(ie), Terminal::Ellipsoid { p_f, .. }) = (self.ell, &self.prob.terminal) {
            self.rc[ie] += quad_form(p_f, &self.dx[nn * n..]);
        }
        if let (Some(id), Some(d)) = (self.dec, &self.prob.decrease) {
            let mut q = 0.0;
            for k in 1..=nn {
                let w = if k == nn { &d.p } else { &d.q };
                q += quad_form(w, &self.dx[k * n..(k + 1) * n]);
            }
            for k in 0..nn {
                q += quad_form(&d.r, &self.du[k * m..(k + 1) * m]);
            }
            self.rc[id] += q;
        }
    }

    /// Largest step in `(0, 1]` keeping `s` non-negative.
    fn max_primal_step(&self) -> f64 {
        let mut a = 1.0f64;
        for (s, ds) in self.s.iter().zip(&self.ds) {
            if *ds < 0.0 {
                a = a.min(-s / ds);
            }
        }
        a
    }

    /// Largest step in `(0, 1]` keeping `s` and `lam` non-negative.
    fn max_step(&self) -> f64 {
        let mut a = 1.0f64;
        for i in 0..self.s.len() {
            if self.ds[i] < 0.0 {
                a = a.min(-self.s[i] / self.ds[i]);
            }
            if self.dlam[i] < 0.0 {
                a = a.min(-self.lam[i] / self.dlam[i]);
            }
        }
        a
    }

    /// The Newton direction for the current complementarity target `rs`.
    fn newton_direction(&mut self, refine: bool) {
        let (n, nn) = (self.n, self.nn);
        // Linear term of the step problem: rd + J' S^{-1} (Lam rc - rs).
        self.gx.copy_from_slice(&self.rdx);
        self.gu.copy_from_slice(&self.rdu);
        for (i, row) in self.rows.iter().enumerate() {
            let w = row.sign * (self.lam[i] * self.rc[i] - self.rs[i]) / self.s[i];
            if row.on_x {
                self.gx[row.idx] += w;
            } else {
                self.gu[row.idx] += w;
            }
        }
        if let Some(ie) = self.ell {
            let w = (self.lam[ie] * self.rc[ie] - self.rs[ie]) / self.s[ie];
            for (g, e) in self.gx[nn * n..].iter_mut().zip(&self.ge) {
                *g += w * e;
            }
        }
        if let Some(id) = self.dec {
            let w = (self.lam[id] * self.rc[id] - self.rs[id]) / self.s[id];
            axpy(w, &self.gdx, &mut self.gx);
            axpy(w, &self.gdu, &mut self.gu);
        }
        for (c, r) in self.cv.iter_mut().zip(&self.rp) {
            *c = -r;
        }
        self.gx[..n].fill(0.0);
        self.back_substitute(refine);
        self.dnu.fill(0.0);
        if !self.rank_rows.is_empty() || self.equality {
            self.low_rank_correction();
        }
        // Slack and multiplier steps: ds = -rc - J dz, dlam = (-rs - lam ds) / s.
        for (i, row) in self.rows.iter().enumerate() {
            let dv = if row.on_x {
                self.dx[row.idx]
            } else {
                self.du[row.idx]
            };
            self.ds[i] = -self.rc[i] - row.sign * dv;
        }
        if let Some(ie) = self.ell {
            self.ds[ie] = -self.rc[ie] - dot(&self.ge, &self.dx[nn * n..]);
        }
        if let Some(id) = self.dec {
            self.ds[id] = -self.rc[id] - dot(&self.gdx, &self.dx) - dot(&self.gdu, &self.du);
        }
        for i in 0..self.s.len() {
            self.dlam[i] = (-self.rs[i] - self.lam[i] * self.ds[i]) / self.s[i];
        }
        for (r, &i) in self.rank_rows.iter().enumerate() {
            // dlam_r = S^{-1}(Lam rc - rs) + rho g_r'dz, and rho g_r'dz is t_r: taking it
            // from the small system avoids forming rho (g_r'dz), whose rounding is amplified
            // by rho ~ 1e12 once the row is active and its slack small.
            self.dlam[i] = (self.lam[i] * self.rc[i] - self.rs[i]) / self.s[i] + self.t_rank[r];
        }
    }

    /// Adds the rank-one Hessian terms `rho_r g_r g_r'` of the quadratic rows
    /// (Sherman-Morrison) and the terminal equality's multiplier (a Schur complement on
    /// `nu`) to the step in `dx, du, dy`: the step is linear in a few scalars
    /// `(t_r, dnu)`, which a small dense system fixes, and is the uncorrected step plus
    /// the stored responses weighted by them.
    fn low_rank_correction(&mut self) {
        let (n, nn) = (self.n, self.nn);
        let nr = self.rank_rows.len();
        let size = nr + if self.equality { n } else { 0 };
        // Row r: t_r - rho_r (g_r'w + sum_s t_s g_r'V_s + sum_i dnu_i g_r'Y_i) = 0.
        for (r, &i) in self.rank_rows.iter().enumerate() {
            let rho = self.lam[i] / self.s[i];
            for c in 0..nr {
                self.small[(r, c)] = f64::from(u8::from(r == c)) - rho * self.g_v[(r, c)];
            }
            if self.equality {
                for c in 0..n {
                    self.small[(r, nr + c)] = -rho * self.g_y[(r, c)];
                }
            }
            self.small_rhs[r] = rho * (dot(&self.rg_x[r], &self.dx) + dot(&self.rg_u[r], &self.du));
        }
        // Rows of x_N = 0: w_xN + sum_s t_s V_s,xN + X dnu = -x_N.
        if self.equality {
            for r in 0..n {
                for c in 0..nr {
                    self.small[(nr + r, c)] = self.rv_x[c][nn * n + r];
                }
                for c in 0..n {
                    self.small[(nr + r, nr + c)] = self.resp_xn[(r, c)];
                }
                self.small_rhs[nr + r] = -self.x[nn * n + r] - self.dx[nn * n + r];
            }
        }
        self.t_rank.fill(0.0);
        if !lu_solve_in_place(&mut self.small, size, &mut self.small_rhs) {
            // A singular coupling (an uncontrollable terminal equality) leaves the
            // uncorrected step; the iteration then makes no progress and stops at its cap.
            return;
        }
        // The step is linear in (t, dnu): combine the stored responses rather than
        // back-substituting once more.
        for r in 0..nr {
            let t = self.small_rhs[r];
            self.t_rank[r] = t;
            axpy(t, &self.rv_x[r], &mut self.dx);
            axpy(t, &self.rv_u[r], &mut self.du);
            axpy(t, &self.rv_y[r], &mut self.dy);
        }
        if self.equality {
            for i in 0..n {
                let v = self.small_rhs[nr + i];
                self.dnu[i] = v;
                axpy(v, &self.ry_x[i], &mut self.dx);
                axpy(v, &self.ry_u[i], &mut self.du);
                axpy(v, &self.ry_y[i], &mut self.dy);
            }
        }
    }

    /// The step for the current `gx, gu, cv` into `dx, du, dy`, refined once if asked.
    fn back_substitute(&mut self, refine: bool) {
        let blocks = refine.then_some([&self.hx[..], &self.hu[..]]);
        self.ric.solve_refined(
            blocks,
            [&self.gx, &self.gu, &self.cv],
            [&mut self.dx, &mut self.du, &mut self.dy],
        );
    }
}
