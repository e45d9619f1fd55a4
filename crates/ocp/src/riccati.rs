//! The Newton step of the interior-point method as an equality-constrained LQ problem,
//! solved by a backward Riccati recursion and a forward substitution.
//!
//! The step problem is
//!
//! ```text
//! min  sum_{k=0}^{N-1} ( 1/2 du_k' Hu_k du_k + gu_k' du_k )
//!    + sum_{k=1}^{N}   ( 1/2 dx_k' Hx_k dx_k + gx_k' dx_k )
//! s.t. dx_{k+1} = A dx_k + B du_k + c_k,   dx_0 = 0,
//! ```
//!
//! whose KKT system, with multipliers `dy_k` of the dynamics in the Lagrangian
//! `... + dy_k'(dx_{k+1} - A dx_k - B du_k - c_k)`, is the interior-point method's reduced
//! Newton system. With the value function `V_k(x) = 1/2 x'P_k x + p_k'x` and
//! `[B A]' P_{k+1} [B A] = [[M_uu, M_ux], [M_xu, M_xx]]`:
//!
//! ```text
//! P_N = Hx_N,  p_N = gx_N
//! L_k L_k' = Hu_k + M_uu                      (Cholesky, m x m)
//! W_k      = L_k^{-1} M_ux                    (m x n)
//! P_k      = Hx_k + M_xx - W_k' W_k
//! f_k      = L_k^{-1} (gu_k + B'(P_{k+1} c_k + p_{k+1}))
//! p_k      = gx_k + A'(P_{k+1} c_k + p_{k+1}) - W_k' f_k
//! du_k     = -L_k^{-T} (W_k dx_k + f_k),  dx_{k+1} = A dx_k + B du_k + c_k
//! dy_k     = -(P_{k+1} dx_{k+1} + p_{k+1})
//! ```
//!
//! [`Riccati::factor`] does the matrix part once per interior-point iteration;
//! [`Riccati::solve`] is the vector part, run once per right-hand side.

use nalgebra::DMatrix;

use crate::dense::{
    backward_solve, cholesky_in_place, forward_solve, forward_solve_columns, gemm_nn,
    gemm_symmetric, mat_vec, mat_vec_add,
};
use crate::kernel_dispatch;

/// A refinement residual below this multiple of the right-hand side's size is rounding
/// (about 450 units in the last place, for sums of a few dozen products).
const REFINE_NOISE: f64 = 1e-13;

#[inline(always)]
fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |a, x| a.max(x.abs()))
}

/// Workspace of the Riccati recursion for fixed `(n, m, N)`.
#[derive(Debug, Clone)]
pub struct Riccati {
    n: usize,
    m: usize,
    horizon: usize,
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    /// `[B A]`.
    ab: DMatrix<f64>,
    // The transposes of the time-invariant `A`, `B`, `[B A]`, formed once: products with
    // a transpose then run as column axpys, which vectorise, instead of column dot
    // products, which are chains of dependent additions.
    at: DMatrix<f64>,
    bt: DMatrix<f64>,
    abt: DMatrix<f64>,
    /// `P_k`, `k = 0..=N` (`P_0` is not formed: `dx_0 = 0`).
    p: Vec<DMatrix<f64>>,
    /// Cholesky factors `L_k` of `Hu_k + B'P_{k+1}B`.
    l: Vec<DMatrix<f64>>,
    /// `W_k = L_k^{-1} B'P_{k+1}A`.
    w: Vec<DMatrix<f64>>,
    /// `W_k'`, for `W_k'W_k` and `W_k' f_k` as column axpys.
    wt: Vec<DMatrix<f64>>,
    p_ab: DMatrix<f64>,
    m_full: DMatrix<f64>,
    /// Linear terms `p_k` of the value function, `(N + 1) n`.
    pv: Vec<f64>,
    /// `f_k`, `N m`.
    f: Vec<f64>,
    tmp_n: Vec<f64>,
    tmp_m: Vec<f64>,
    // Residual and correction of one refinement pass.
    res_x: Vec<f64>,
    res_u: Vec<f64>,
    res_c: Vec<f64>,
    cor_x: Vec<f64>,
    cor_u: Vec<f64>,
    cor_y: Vec<f64>,
}

impl Riccati {
    /// Allocates the workspace for the dynamics `x_{k+1} = A x_k + B u_k` over `horizon`
    /// stages. `a` is `n x n`, `b` is `n x m` (checked by the caller).
    pub fn new(a: &DMatrix<f64>, b: &DMatrix<f64>, horizon: usize) -> Self {
        let n = a.nrows();
        let m = b.ncols();
        let mut ab = DMatrix::zeros(n, n + m);
        ab.view_mut((0, 0), (n, m)).copy_from(b);
        ab.view_mut((0, m), (n, n)).copy_from(a);
        Self {
            n,
            m,
            horizon,
            a: a.clone(),
            b: b.clone(),
            at: a.transpose(),
            bt: b.transpose(),
            abt: ab.transpose(),
            ab,
            p: vec![DMatrix::zeros(n, n); horizon + 1],
            l: vec![DMatrix::zeros(m, m); horizon],
            w: vec![DMatrix::zeros(m, n); horizon],
            wt: vec![DMatrix::zeros(n, m); horizon],
            p_ab: DMatrix::zeros(n, n + m),
            m_full: DMatrix::zeros(n + m, n + m),
            pv: vec![0.0; (horizon + 1) * n],
            f: vec![0.0; horizon * m],
            tmp_n: vec![0.0; n],
            tmp_m: vec![0.0; m],
            res_x: vec![0.0; (horizon + 1) * n],
            res_u: vec![0.0; horizon * m],
            res_c: vec![0.0; horizon * n],
            cor_x: vec![0.0; (horizon + 1) * n],
            cor_u: vec![0.0; horizon * m],
            cor_y: vec![0.0; horizon * n],
        }
    }

    /// Multiply-adds of one [`Riccati::factor`], counted from the kernels it runs:
    /// per stage `P [B A]` (`n^2 (n+m)`), the symmetric `[B A]' (P [B A])`
    /// (`(n+m)(n+m+1) n / 2`), the Cholesky (`m^3 / 6`), `L^{-1} M_ux` (`m^2 n / 2`) and
    /// the symmetric `W'W` (`n (n+1) m / 2`); stage 0 skips `W'W`.
    pub fn factor_multiply_adds(n: usize, m: usize, horizon: usize) -> f64 {
        let (n, m, h) = (n as f64, m as f64, horizon as f64);
        let stage =
            n * n * (n + m) + (n + m) * (n + m + 1.0) * n / 2.0 + m * m * m / 6.0 + m * m * n / 2.0;
        stage * h + n * (n + 1.0) * m / 2.0 * (h - 1.0)
    }

    /// Factors the step problem with Hessian blocks `hx[k]` (`k = 1..=N`, `hx[0]` unused)
    /// and `hu[k]` (`k = 0..N`). Only the lower triangles of `Hu_k + B'P_{k+1}B` are read.
    ///
    /// # Errors
    /// The stage `k` whose `Hu_k + B'P_{k+1}B` is not numerically positive definite.
    pub fn factor(&mut self, hx: &[DMatrix<f64>], hu: &[DMatrix<f64>]) -> Result<(), usize> {
        kernel_dispatch::factor(self, hx, hu)
    }

    /// [`Riccati::factor`] compiled for the baseline instruction set; inlined into each
    /// instruction-set variant of `kernel_dispatch`.
    #[inline(always)]
    pub(crate) fn factor_kernel(
        &mut self,
        hx: &[DMatrix<f64>],
        hu: &[DMatrix<f64>],
    ) -> Result<(), usize> {
        let (n, m, nn) = (self.n, self.m, self.horizon);
        debug_assert!(hx.len() > nn && hu.len() >= nn);
        self.p[nn].copy_from(&hx[nn]);
        for k in (0..nn).rev() {
            let (head, tail) = self.p.split_at_mut(k + 1);
            let p_next = &tail[0];
            gemm_nn(&mut self.p_ab, p_next, &self.ab);
            gemm_symmetric(&mut self.m_full, 1.0, &self.abt, &self.p_ab, 0.0);
            let l = &mut self.l[k];
            l.copy_from(&hu[k]);
            l.zip_apply(&self.m_full.view((0, 0), (m, m)), |a, b| *a += b);
            if !cholesky_in_place(l) {
                return Err(k);
            }
            let w = &mut self.w[k];
            w.copy_from(&self.m_full.view((0, m), (m, n)));
            forward_solve_columns(l, w);
            let wt = &mut self.wt[k];
            wt.tr_copy_from(w);
            if k > 0 {
                let pk = &mut head[k];
                pk.copy_from(&hx[k]);
                pk.zip_apply(&self.m_full.view((m, m), (n, n)), |a, b| *a += b);
                gemm_symmetric(pk, -1.0, wt, w, 1.0);
            }
        }
        Ok(())
    }

    /// Solves the factored step problem for `rhs = [gx, gu, c]`: the linear terms `gx`
    /// (`(N+1) n`, stage 0 unused), `gu` (`N m`) and the dynamics offsets `c` (`N n`),
    /// writing `out = [dx, du, dy]`: `dx` (`(N+1) n`, `dx_0 = 0`), `du` (`N m`) and the
    /// dynamics multipliers `dy` (`N n`).
    pub fn solve(&mut self, rhs: [&[f64]; 3], out: [&mut [f64]; 3]) {
        kernel_dispatch::solve(self, rhs, out);
    }

    /// [`Riccati::solve`] of `rhs = [gx, gu, c]` into `out = [dx, du, dy]`, followed, when
    /// the step blocks `[hx, hu]` are given, by one [`Riccati::refine`] pass with them: the
    /// solver asks for refinement per solve (by its settings), and every right-hand side
    /// it solves for goes through this one path.
    pub fn solve_refined(
        &mut self,
        blocks: Option<[&[DMatrix<f64>]; 2]>,
        rhs: [&[f64]; 3],
        out: [&mut [f64]; 3],
    ) {
        let [dx, du, dy] = out;
        self.solve(rhs, [&mut *dx, &mut *du, &mut *dy]);
        if let Some(blocks) = blocks {
            self.refine(blocks, rhs, [dx, du, dy]);
        }
    }

    /// [`Riccati::solve`] for inlining into the variants of `kernel_dispatch`.
    #[inline(always)]
    pub(crate) fn solve_kernel(&mut self, rhs: [&[f64]; 3], out: [&mut [f64]; 3]) {
        let ([gx, gu, c], [dx, du, dy]) = (rhs, out);
        let (n, m, nn) = (self.n, self.m, self.horizon);
        self.pv[nn * n..].copy_from_slice(&gx[nn * n..(nn + 1) * n]);
        for k in (0..nn).rev() {
            // tmp_n = P_{k+1} c_k + p_{k+1}
            mat_vec(&self.p[k + 1], &c[k * n..(k + 1) * n], &mut self.tmp_n);
            for (t, p) in self
                .tmp_n
                .iter_mut()
                .zip(&self.pv[(k + 1) * n..(k + 2) * n])
            {
                *t += p;
            }
            let fk = &mut self.f[k * m..(k + 1) * m];
            fk.copy_from_slice(&gu[k * m..(k + 1) * m]);
            mat_vec_add(&self.bt, 1.0, &self.tmp_n, fk);
            forward_solve(&self.l[k], fk);
            if k > 0 {
                let (lo, _) = self.pv.split_at_mut((k + 1) * n);
                let pk = &mut lo[k * n..];
                pk.copy_from_slice(&gx[k * n..(k + 1) * n]);
                mat_vec_add(&self.at, 1.0, &self.tmp_n, pk);
                mat_vec_add(&self.wt[k], -1.0, fk, pk);
            }
        }
        dx[..n].fill(0.0);
        for k in 0..nn {
            let (xlo, xhi) = dx.split_at_mut((k + 1) * n);
            let xk = &xlo[k * n..];
            let xn = &mut xhi[..n];
            let uk = &mut du[k * m..(k + 1) * m];
            mat_vec(&self.w[k], xk, &mut self.tmp_m);
            for (t, f) in self.tmp_m.iter_mut().zip(&self.f[k * m..(k + 1) * m]) {
                *t = -(*t + f);
            }
            backward_solve(&self.l[k], &mut self.tmp_m);
            uk.copy_from_slice(&self.tmp_m);
            xn.copy_from_slice(&c[k * n..(k + 1) * n]);
            mat_vec_add(&self.a, 1.0, xk, xn);
            mat_vec_add(&self.b, 1.0, uk, xn);
            let yk = &mut dy[k * n..(k + 1) * n];
            mat_vec(&self.p[k + 1], xn, yk);
            for (y, p) in yk.iter_mut().zip(&self.pv[(k + 1) * n..(k + 2) * n]) {
                *y = -(*y + p);
            }
        }
    }

    /// One pass of iterative refinement of a solution of the step problem: its KKT
    /// residual, computed from the unfactored blocks, is solved with the same factors and
    /// the correction added. The recursion is backward stable, but with barrier weights
    /// far apart (1e-8 next to 1e8) its forward error can reach ~1e-9 relative; one pass
    /// brings it to the level of a refined dense solve. A residual at rounding level
    /// (below `1e-13` of the right-hand side and multipliers) is left uncorrected.
    /// `blocks = [hx, hu]` are the unfactored step blocks, `rhs` and `out` as in
    /// [`Riccati::solve`] (`out` holds the solution to refine).
    pub fn refine(&mut self, blocks: [&[DMatrix<f64>]; 2], rhs: [&[f64]; 3], out: [&mut [f64]; 3]) {
        kernel_dispatch::refine(self, blocks, rhs, out);
    }

    /// [`Riccati::refine`] for inlining into the variants of `kernel_dispatch`.
    #[inline(always)]
    pub(crate) fn refine_kernel(
        &mut self,
        h: [&[DMatrix<f64>]; 2],
        rhs: [&[f64]; 3],
        out: [&mut [f64]; 3],
    ) {
        let ([hx, hu], [gx, gu, c], [dx, du, dy]) = (h, rhs, out);
        let (n, m, nn) = (self.n, self.m, self.horizon);
        self.res_x[..n].fill(0.0);
        for k in 1..=nn {
            let r = &mut self.res_x[k * n..(k + 1) * n];
            mat_vec(&hx[k], &dx[k * n..(k + 1) * n], r);
            for (ri, g) in r.iter_mut().zip(&gx[k * n..(k + 1) * n]) {
                *ri += g;
            }
            for (ri, y) in r.iter_mut().zip(&dy[(k - 1) * n..k * n]) {
                *ri += y;
            }
            if k < nn {
                mat_vec_add(&self.at, -1.0, &dy[k * n..(k + 1) * n], r);
            }
        }
        for k in 0..nn {
            let r = &mut self.res_u[k * m..(k + 1) * m];
            mat_vec(&hu[k], &du[k * m..(k + 1) * m], r);
            for (ri, g) in r.iter_mut().zip(&gu[k * m..(k + 1) * m]) {
                *ri += g;
            }
            mat_vec_add(&self.bt, -1.0, &dy[k * n..(k + 1) * n], r);
            // The correction's offset is minus the dynamics residual.
            let rc = &mut self.res_c[k * n..(k + 1) * n];
            for ((ri, xn), ck) in rc
                .iter_mut()
                .zip(&dx[(k + 1) * n..(k + 2) * n])
                .zip(&c[k * n..(k + 1) * n])
            {
                *ri = ck - xn;
            }
            mat_vec_add(&self.a, 1.0, &dx[k * n..(k + 1) * n], rc);
            mat_vec_add(&self.b, 1.0, &du[k * m..(k + 1) * m], rc);
        }
        // A residual at the rounding level of the terms it sums carries no information: the
        // correction it yields is noise, so the second back-substitution is skipped. Where
        // the recursion has lost accuracy (barrier weights orders of magnitude apart) the
        // residual is far above that level and the pass runs.
        let scale = inf_norm(gx)
            .max(inf_norm(gu))
            .max(inf_norm(c))
            .max(inf_norm(dy));
        let residual = inf_norm(&self.res_x)
            .max(inf_norm(&self.res_u))
            .max(inf_norm(&self.res_c));
        if residual <= REFINE_NOISE * scale {
            return;
        }
        let (rx, ru, rc) = (
            std::mem::take(&mut self.res_x),
            std::mem::take(&mut self.res_u),
            std::mem::take(&mut self.res_c),
        );
        let (mut cx, mut cu, mut cy) = (
            std::mem::take(&mut self.cor_x),
            std::mem::take(&mut self.cor_u),
            std::mem::take(&mut self.cor_y),
        );
        self.solve_kernel([&rx, &ru, &rc], [&mut cx, &mut cu, &mut cy]);
        for (d, e) in dx.iter_mut().zip(&cx) {
            *d += e;
        }
        for (d, e) in du.iter_mut().zip(&cu) {
            *d += e;
        }
        for (d, e) in dy.iter_mut().zip(&cy) {
            *d += e;
        }
        (self.res_x, self.res_u, self.res_c) = (rx, ru, rc);
        (self.cor_x, self.cor_u, self.cor_y) = (cx, cu, cy);
    }
}
