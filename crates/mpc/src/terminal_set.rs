//! Terminal sets `W` with the local law `h_L(x) = -K x`, each with what was verified.
//!
//! * [`appendix_ellipsoid`]: the Appendix construction — `K` from the DARE, `P` from
//!   `P = F'PF + Q` (`F = A - BK`), `W_alpha = {x'Px <= alpha}` with `alpha` the largest
//!   value certified to give `V(g(x)) - V(x) <= -(1/4) x'Qx` (`V = x'Px/2`,
//!   `g(x) = f(x, -Kx)`), then reduced for (22) `W_alpha ⊂ X`, `K W_alpha ⊂ U`.
//!   Certificate: the Taylor-remainder bound of the Appendix. With `c` a Lipschitz
//!   constant of `f_z` on `||z|| <= rho` (from [`PredictionModel::jacobian_lipschitz`]),
//!   `g_x` is Lipschitz with `c_g = c (1 + ||K||^2)` on `||x|| <= rho / sqrt(1 + ||K||^2)`,
//!   so `||e(x)|| = ||g(x) - Fx|| <= (c_g/2) ||x||^2`, and
//!   `V(g) - V(x) = -x'Qx/2 + e'PFx + e'Pe/2 <= -x'Qx/4` whenever
//!   `||P|| (||F|| c1 r + c1^2 r^2 / 2) <= lambda_min(Q)/4`, `c1 = c_g/2`, `r = ||x||`.
//!   The largest such `r` is found by bisection (monotone), and `alpha = lambda_min(P) r^2`
//!   puts `W_alpha` inside that ball. For a linear model `c = 0`: the condition holds for
//!   every `alpha` and only (22) binds. (22) is closed form for boxes:
//!   `max_{W_alpha} e_i'x = sqrt(alpha (P^-1)_ii)`, `max_{W_alpha} K_i x = sqrt(alpha K_i P^-1 K_i')`.
//! * [`box_certificate`]: a user-given box `W = {|x_i| <= w_i}` checked for positive
//!   invariance under `h_L` and admissibility, with the disturbance margin
//!   `margin_i = w_i - max_{x in W} |g_i(x)|` (exact for linear maps: `sum_j |F_ij| w_j`;
//!   certified branch and bound [`crate::bnb`] otherwise).
//! * [`crate::moas`]: the maximal output admissible set for linear models.

use nalgebra::DMatrix;

use crate::bnb::certified_max;
use crate::constraint::{BoxConstraints, TerminalSet};
use crate::cost::QuadraticCost;
use crate::error::MpcError;
use crate::lqr::{dlqr, dlyap, norm_2, sym_eig_range};
use crate::model::PredictionModel;

/// Linearisation `A = f_x(0,0)`, `B = f_u(0,0)` of a model.
pub fn linearize_at_origin(model: &dyn PredictionModel) -> (DMatrix<f64>, DMatrix<f64>) {
    let (n, m) = (model.nx(), model.nu());
    let mut fx = vec![0.0; n * n];
    let mut fu = vec![0.0; n * m];
    model.jacobians(&vec![0.0; n], &vec![0.0; m], &mut fx, &mut fu);
    (
        DMatrix::from_column_slice(n, n, &fx),
        DMatrix::from_column_slice(n, m, &fu),
    )
}

/// The Appendix ellipsoid and its certificate.
#[derive(Debug, Clone, PartialEq)]
pub struct EllipsoidCertificate {
    /// LQR gain, `h_L(x) = -K x`.
    pub k: DMatrix<f64>,
    /// Lyapunov `P = F'PF + Q`.
    pub p: DMatrix<f64>,
    /// Final level `alpha`.
    pub alpha: f64,
    /// Level certified by the nonlinear decrease condition alone (`inf` for linear models).
    pub alpha_decrease: f64,
    /// Level allowed by `W ⊂ X`.
    pub alpha_state: f64,
    /// Level allowed by `K W ⊂ U`.
    pub alpha_input: f64,
    /// Per-state disturbance margin (disturbance in one component at a time).
    pub disturbance_margin: Vec<f64>,
    /// What was verified, and how.
    pub verified: String,
}

fn sym_inverse(p: &DMatrix<f64>) -> Result<DMatrix<f64>, MpcError> {
    p.clone()
        .cholesky()
        .map(|c| c.inverse())
        .ok_or_else(|| MpcError::Numerical {
            what: "terminal set P",
            why: "P not positive definite".into(),
        })
}

fn admissible_level(limit_lo: f64, limit_hi: f64, var: f64) -> f64 {
    // sqrt(alpha * var) <= min(-lo, hi)
    let lim = (-limit_lo).min(limit_hi);
    if var <= 0.0 || !lim.is_finite() {
        f64::INFINITY
    } else {
        lim * lim / var
    }
}

/// A certifier of the Appendix decrease condition for a nonlinear map that has no Jacobian
/// Lipschitz constant (e.g. the robot's RK4 map, [`crate::robot_certify`]).
pub trait DecreaseCertifier {
    /// The largest level `alpha` in `(0, alpha_max]` certified (by the certifier's own
    /// method) to give `V(g(x)) - V(x) <= -x'Qx/4` on `{x'Px <= alpha}`, `V = x'Px/2`,
    /// `g(x) = f(x, -Kx)`, for `P` solving `P = F'PF + Q`; `0` when none is; with a text
    /// saying how.
    fn certify_decrease(
        &self,
        law: &LocalLaw<'_>,
        alpha_max: f64,
    ) -> Result<(f64, String), MpcError>;
}

/// The local law `h_L(x) = -Kx` with what its certificates are stated in: the gain `K`,
/// the closed loop `F = A - BK`, the stage weight `Q` and `P` solving `P = F'PF + Q`.
/// Borrowed, so a certifier reads the design without copying it.
#[derive(Debug, Clone, Copy)]
pub struct LocalLaw<'a> {
    /// Gain `K` (`m x n`).
    pub k: &'a DMatrix<f64>,
    /// Lyapunov matrix `P` (`n x n`).
    pub p: &'a DMatrix<f64>,
    /// Closed loop `F = A - BK` (`n x n`).
    pub f: &'a DMatrix<f64>,
    /// Stage weight `Q` (`n x n`).
    pub q: &'a DMatrix<f64>,
}

/// The Appendix construction for `model` (linearised at the origin), weights `Q, R`. A model
/// with a [`PredictionModel::decrease_certifier`] is certified by it, otherwise by the
/// Taylor-remainder bound.
pub fn appendix_ellipsoid(
    model: &dyn PredictionModel,
    cost: &QuadraticCost,
    bounds: &BoxConstraints,
) -> Result<EllipsoidCertificate, MpcError> {
    appendix_ellipsoid_with(model, cost, bounds, model.decrease_certifier())
}

/// [`appendix_ellipsoid`] with `K`, `P` designed on `model` and the decrease condition
/// certified by `certifier` (for another, nonlinear map with the same origin linearisation,
/// e.g. the robot's RK4 map for its ZOH linear model); `None`: as [`appendix_ellipsoid`]
/// without a certifier. The level is `min(alpha certified, alpha of (22))`.
pub fn appendix_ellipsoid_with(
    model: &dyn PredictionModel,
    cost: &QuadraticCost,
    bounds: &BoxConstraints,
    certifier: Option<&dyn DecreaseCertifier>,
) -> Result<EllipsoidCertificate, MpcError> {
    let (n, m) = (model.nx(), model.nu());
    bounds.validate(n, m)?;
    let (a, b) = linearize_at_origin(model);
    let lqr = dlqr(&a, &b, cost.q(), cost.r())?;
    let k = lqr.k.clone();
    let f = lqr.f.clone();
    let p = dlyap(&f, cost.q())?;
    let (lp_min, _) = sym_eig_range(&p);
    let p_norm = norm_2(&p);
    let (lq_min, _) = sym_eig_range(cost.q());
    let k_norm = norm_2(&k);
    let f_norm = norm_2(&f);
    let lift = (1.0 + k_norm * k_norm).sqrt();
    let holds = |r: f64| -> Option<bool> {
        let c = model.jacobian_lipschitz(lift * r)?;
        let c1 = 0.5 * c * (1.0 + k_norm * k_norm);
        Some(p_norm * (f_norm * c1 * r + 0.5 * c1 * c1 * r * r) <= 0.25 * lq_min)
    };
    let pinv = sym_inverse(&p)?;
    let mut alpha_state = f64::INFINITY;
    for i in 0..n {
        alpha_state = alpha_state.min(admissible_level(
            bounds.x_min[i],
            bounds.x_max[i],
            pinv[(i, i)],
        ));
    }
    let mut alpha_input = f64::INFINITY;
    for i in 0..m {
        let ki = k.row(i);
        let var = (ki * &pinv * ki.transpose())[(0, 0)];
        alpha_input = alpha_input.min(admissible_level(bounds.u_min[i], bounds.u_max[i], var));
    }
    let (alpha_decrease, decrease_text) = match (certifier, model.jacobian_lipschitz(1.0)) {
        (Some(cert), _) => {
            let alpha_22 = alpha_state.min(alpha_input);
            if !alpha_22.is_finite() {
                return Err(MpcError::Invalid {
                    what: "appendix ellipsoid bounds",
                    why: "no finite state or input bound: W_alpha would be unbounded".into(),
                });
            }
            let (level, text) = cert.certify_decrease(
                &LocalLaw {
                    k: &k,
                    p: &p,
                    f: &f,
                    q: cost.q(),
                },
                alpha_22,
            )?;
            if level.is_nan() || level <= 0.0 {
                return Err(MpcError::Numerical {
                    what: "appendix ellipsoid",
                    why: format!("{text}; alpha is certified for the linear model only"),
                });
            }
            (
                level,
                format!(
                    "{text}; alpha_linear (22 alone) = {alpha_22:.6e}, alpha_nonlinear = {level:.6e}"
                ),
            )
        }
        (None, Some(c)) if c == 0.0 && model.jacobian_lipschitz(1e6) == Some(0.0) => (
            f64::INFINITY,
            "linear model: V(g(x)) - V(x) = -x'Qx/2 <= -x'Qx/4 for every alpha".to_string(),
        ),
        (None, Some(_)) => {
            let mut lo = 0.0;
            let mut hi = 1e-6;
            while hi < 1e6 && holds(hi) == Some(true) {
                lo = hi;
                hi *= 2.0;
            }
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if holds(mid) == Some(true) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            if lo <= 0.0 {
                return Err(MpcError::Numerical {
                    what: "appendix ellipsoid",
                    why: "the Taylor-remainder bound certifies no neighbourhood".into(),
                });
            }
            (
                lp_min * lo * lo,
                format!(
                    "nonlinear model: certified by the Taylor-remainder bound \
                     ||g(x)-Fx|| <= (c_g/2)||x||^2 with c from the model's Jacobian Lipschitz \
                     bound; decrease certified on ||x||_2 <= {lo:.6}"
                ),
            )
        }
        (None, None) => {
            return Err(MpcError::Invalid {
                what: "appendix ellipsoid model",
                why: format!(
                    "model `{}` provides no Jacobian Lipschitz bound; no certified alpha",
                    model.name()
                ),
            });
        }
    };
    let alpha = alpha_decrease.min(alpha_state).min(alpha_input);
    if !alpha.is_finite() {
        return Err(MpcError::Invalid {
            what: "appendix ellipsoid bounds",
            why: "no finite state or input bound: W_alpha would be unbounded".into(),
        });
    }
    let binding = if alpha_decrease < alpha_state.min(alpha_input) {
        "the decrease condition"
    } else if alpha == alpha_state {
        "W ⊂ X"
    } else {
        "K W ⊂ U"
    };
    // Disturbance margin: rho = sup_{W} ||P^{1/2} g(x)|| / sqrt(alpha).
    let rho = if alpha_decrease.is_infinite() {
        let l = p.clone().cholesky().map(|c| c.l());
        match l {
            Some(l) => {
                let linv = l
                    .clone()
                    .try_inverse()
                    .unwrap_or_else(|| DMatrix::zeros(n, n));
                norm_2(&(l.transpose() * &f * linv.transpose()))
            }
            None => 1.0,
        }
    } else {
        // From the certificate: g'Pg <= x'Px - x'Qx/2 <= (1 - lambda_min(P^-1 Q)/2) x'Px.
        let l = p.clone().cholesky().map(|c| c.l());
        let lam = l
            .and_then(|l| l.try_inverse())
            .map(|li| sym_eig_range(&(&li * cost.q() * li.transpose())).0)
            .unwrap_or(0.0);
        (1.0 - 0.5 * lam).max(0.0).sqrt()
    };
    let disturbance_margin: Vec<f64> = (0..n)
        .map(|j| (alpha.sqrt() * (1.0 - rho) / p[(j, j)].sqrt()).max(0.0))
        .collect();
    let verified = format!(
        "appendix ellipsoid W = {{x'Px <= alpha}}, K from DARE (u = -Kx), P from P = F'PF + Q; \
         {decrease_text}; alpha = {alpha:.6e} (decrease {alpha_decrease:.6e}, W ⊂ X {alpha_state:.6e}, \
         K W ⊂ U {alpha_input:.6e}; binding: {binding}), (22) in closed form for boxes; \
         margin_j = sqrt(alpha)(1 - rho)/sqrt(P_jj), rho = {rho:.6}"
    );
    Ok(EllipsoidCertificate {
        k,
        p,
        alpha,
        alpha_decrease,
        alpha_state,
        alpha_input,
        disturbance_margin,
        verified,
    })
}

/// Result of checking a user-given box `W = {|x_i| <= w_i}` under `h_L(x) = -Kx`.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxCertificate {
    /// The box as a polytope.
    pub set: TerminalSet,
    /// Certified `max_{x in W} |g_i(x)|` per component (upper bounds).
    pub image_bound: Vec<f64>,
    /// `g(W) ⊂ W`.
    pub invariant: bool,
    /// `W ⊂ X` and `K W ⊂ U` (exact for boxes).
    pub admissible: bool,
    /// `margin_i = w_i - max_W |g_i|` (negative: not invariant).
    pub disturbance_margin: Vec<f64>,
    /// What was verified, and how.
    pub verified: String,
}

/// Check the box `{|x_i| <= w_i}` for the closed loop `g(x) = f(x, -Kx)` of `map` (the
/// prediction model, or a plant map for a mismatch margin).
pub fn box_certificate(
    map: &dyn PredictionModel,
    k: &DMatrix<f64>,
    w: &[f64],
    bounds: &BoxConstraints,
) -> Result<BoxCertificate, MpcError> {
    let (n, m) = (map.nx(), map.nu());
    crate::error::check_len("box_certificate w", w.len(), n)?;
    crate::error::check_len("box_certificate K rows", k.nrows(), m)?;
    crate::error::check_len("box_certificate K columns", k.ncols(), n)?;
    bounds.validate(n, m)?;
    if w.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        return Err(MpcError::Invalid {
            what: "box_certificate w",
            why: "half-widths must be finite and > 0".into(),
        });
    }
    let mut image_bound = vec![0.0; n];
    let method;
    if let Some(lin) = map.as_linear() {
        let f = lin.a() - lin.b() * k;
        for i in 0..n {
            image_bound[i] = (0..n).map(|j| f[(i, j)].abs() * w[j]).sum();
        }
        method = "linear map: max_W |(A-BK)_i x| = sum_j |(A-BK)_ij| w_j (exact)".to_string();
    } else {
        let k_norm = norm_2(k);
        let wnorm = w.iter().map(|v| v * v).sum::<f64>().sqrt();
        let c = map
            .jacobian_lipschitz((1.0 + k_norm * k_norm).sqrt() * wnorm)
            .ok_or_else(|| MpcError::Invalid {
                what: "box_certificate map",
                why: format!("model `{}` gives no Jacobian Lipschitz bound", map.name()),
            })?;
        let lg = c * (1.0 + k_norm * k_norm);
        let lo: Vec<f64> = w.iter().map(|v| -v).collect();
        let mut gaps = 0.0_f64;
        let mut boxes = 0;
        let mut u = vec![0.0; m];
        let mut gx = vec![0.0; n];
        let mut fx = vec![0.0; n * n];
        let mut fu = vec![0.0; n * m];
        for i in 0..n {
            for sign in [1.0, -1.0] {
                let res = certified_max(
                    |x, grad| {
                        for (r, ur) in u.iter_mut().enumerate() {
                            *ur = -(0..n).map(|j| k[(r, j)] * x[j]).sum::<f64>();
                        }
                        map.step(x, &u, &mut gx);
                        map.jacobians(x, &u, &mut fx, &mut fu);
                        for (j, gj) in grad.iter_mut().enumerate() {
                            // d g_i / d x_j = fx_ij - sum_r fu_ir K_rj
                            let mut d = fx[i + j * n];
                            for r in 0..m {
                                d -= fu[i + r * n] * k[(r, j)];
                            }
                            *gj = sign * d;
                        }
                        sign * gx[i]
                    },
                    lg,
                    &lo,
                    w,
                    1e-10,
                    200_000,
                );
                image_bound[i] = image_bound[i].max(res.upper);
                gaps = gaps.max(res.upper - res.lower);
                boxes += res.boxes;
            }
        }
        method = format!(
            "nonlinear map `{}`: certified branch and bound (Taylor bound with gradient \
             Lipschitz constant {lg:.4} from the model), {boxes} boxes, gap <= {gaps:.1e}",
            map.name()
        );
    }
    let disturbance_margin: Vec<f64> = (0..n).map(|i| w[i] - image_bound[i]).collect();
    let invariant = disturbance_margin.iter().all(|d| *d >= -1e-12);
    let in_x = (0..n).all(|i| -w[i] >= bounds.x_min[i] && w[i] <= bounds.x_max[i]);
    let in_u = (0..m).all(|r| {
        let reach: f64 = (0..n).map(|j| k[(r, j)].abs() * w[j]).sum();
        -reach >= bounds.u_min[r] && reach <= bounds.u_max[r]
    });
    let verified = format!(
        "user box |x_i| <= w_i: invariance g(W) ⊂ W {} ({method}); W ⊂ X {}; K W ⊂ U {} \
         (exact: max_W |K_r x| = sum_j |K_rj| w_j); margin_i = w_i - max_W |g_i|",
        if invariant { "holds" } else { "FAILS" },
        if in_x { "holds" } else { "FAILS" },
        if in_u { "holds" } else { "FAILS" },
    );
    Ok(BoxCertificate {
        set: TerminalSet::symmetric_box(w),
        image_bound,
        invariant,
        admissible: in_x && in_u,
        disturbance_margin,
        verified,
    })
}
