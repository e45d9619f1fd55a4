//! A certified terminal level for the robot's NONLINEAR discrete map (the Appendix
//! construction without a Lipschitz constant), by validated numerics.
//!
//! With `V(x) = x'Px/2`, `g(x) = f_h(x, -Kx)` the RK4 closed loop and `F` the linear closed
//! loop `P` was solved for (`E = F'PF - P + Q`, the Lyapunov residual), the decrease
//! `V(g(x)) - V(x) <= -x'Qx/4` on `W_alpha = {x'Px <= alpha}` is certified as follows.
//!
//! 1. `g(0) = 0` exactly for the model whose input offset is the exact gravity torque at
//!    `q*`; the interval map ([`feasible_model::IntervalMap`], offset
//!    [`GravityOffset::Enclosing`]) integrates with an interval containing that torque and
//!    the implementation's `f64` one, so its Jacobian enclosure covers both models.
//! 2. `W_alpha` is convex and contains 0, so by the mean-value theorem (row by row)
//!    `g(x) = J x` with every row of `J` a row of `g_x` at a point of `W_alpha`:
//!    `g(x) - F x = M x`, `M ∈ [J(W_alpha)] - F`. `[J]` is the hull of interval/dual
//!    enclosures of `g_x` over sub-boxes covering `W_alpha` (the box
//!    `|x_i| <= sqrt(alpha (P^-1)_ii)`, bisected on its widest coordinate, P-scaled; sub-boxes
//!    separated from `W_alpha` by a supporting hyperplane are dropped).
//!    Sharper, the integral form `g(x) - F_c x = int_0^1 (J(tx) - F_c) x dt` with `tx` in
//!    `W_{alpha (k/m)^2}` for `t <= k/m`: `delta` is the mean over `m` shells
//!    ([`CertifyOptions::shells`]) of the bound below on `W_{alpha (k/m)^2}` (covered by the
//!    sub-boxes scaled by `k/m`, outward); about `(m+1)/(2m)` of the mean-value `delta`.
//! 3. In `y = L'x` (`P = LL'`), for a centre `F_c` (the design's `F`, or the midpoint of
//!    the RK4 closed loop's Jacobian enclosure at 0, whichever leaves more room; `M = J - F_c`,
//!    `E = F_c'PF_c - P + Q`): `g'Pg - x'Px + x'Qx/2 <= (-s + 2 a delta + delta^2) ||y||^2`
//!    with `a = ||L'F_cL^-T||_2`, `s = lambda_min(L^-1 (Q/2 - E) L^-T)` and
//!    `delta >= ||L'ML^-T||_2` over the interval matrix (bounded by the spectral norm of the
//!    elementwise magnitudes, itself bounded by a Collatz-Wielandt quotient). So
//!    `2 a delta + delta^2 <= s` certifies the level.
//!
//! Floating point: the interval enclosures are rigorous (outward rounding); the small
//! eigenvalue/norm computations (`L`, `a`, `s`, `lambda_min(P)`, `P^-1`) are `f64` and get
//! safety margins: `a` and `delta` are inflated by `1e-9` relative, `s` deflated by `1e-6`
//! relative, the box half-widths inflated by `1e-6` relative.
//!
//! The implemented map's own offset leaves `g(0) = gamma_0 != 0` at the rounding level; the
//! report states `||g(0)||_P` and the radius `rho_0 = gamma / (c - delta)`
//! (`c = sqrt(a^2 + s) - a`) above which the decrease also holds for that map.

#![allow(clippy::needless_range_loop)] // dense small-matrix kernels read clearer indexed

use feasible_model::{DiscreteMap, Dual, GravityOffset, Interval, IntervalMap};
use nalgebra::DMatrix;

use crate::constraint::BoxConstraints;
use crate::cost::QuadraticCost;
use crate::design::TerminalDesign;
use crate::error::MpcError;
use crate::lqr::{dlqr, dlyap, norm_2, sym_eig_range};
use crate::model::LinearModel;
use crate::terminal_set::{DecreaseCertifier, LocalLaw, appendix_ellipsoid_with};

/// Work limits of the certificate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CertifyOptions {
    /// Most sub-boxes enclosed per tried level.
    pub max_boxes: usize,
    /// Geometric bisection steps between the best certified and the smallest failed level.
    pub bisection_steps: usize,
    /// Shells `m` of the integral remainder form (`delta = (1/m) sum_k delta(W_{alpha (k/m)^2})`;
    /// 1: the plain mean-value form). Each costs one enclosure per sub-box.
    pub shells: usize,
}

impl Default for CertifyOptions {
    fn default() -> Self {
        Self {
            max_boxes: 32,
            bisection_steps: 8,
            shells: 4,
        }
    }
}

/// What the certificate found at one level.
#[derive(Debug, Clone, PartialEq)]
pub struct LevelCheck {
    /// The level tried.
    pub alpha: f64,
    /// Whether `2 a delta + delta^2 <= s` held.
    pub certified: bool,
    /// Bound on `||L'ML^-T||_2`.
    pub delta: f64,
    /// The largest admissible `delta`: `sqrt(a^2 + s) - a`.
    pub delta_allowed: f64,
    /// Sub-boxes enclosed (meeting `W_alpha`).
    pub boxes: usize,
}

impl LevelCheck {
    /// A level whose check could not be carried out (the enclosure failed): not certified,
    /// with an unbounded `delta`, so that the search treats it as a failed level.
    fn failed(alpha: f64, delta_allowed: f64, boxes: usize) -> LevelCheck {
        LevelCheck {
            alpha,
            certified: false,
            delta: f64::INFINITY,
            delta_allowed,
            boxes,
        }
    }
}

/// Result of [`RobotCertifier::largest_level`].
#[derive(Debug, Clone, PartialEq)]
pub struct NonlinearLevel {
    /// The largest certified level tried (0 when none was).
    pub alpha: f64,
    /// The check at `alpha` (or at the smallest level tried when none was certified).
    pub check: LevelCheck,
    /// Levels tried.
    pub tries: usize,
    /// Sub-boxes enclosed in total.
    pub total_boxes: usize,
    /// `||L' g(0)||` for the implementation's offset (upper bound).
    pub gamma: f64,
    /// Human-readable account.
    pub text: String,
}

/// The interval certificate of the decrease condition for a robot map.
#[derive(Debug, Clone)]
pub struct RobotCertifier {
    map: IntervalMap,
    /// Work limits.
    pub options: CertifyOptions,
}

struct Geometry {
    n: usize,
    k: DMatrix<f64>,
    f: DMatrix<f64>,
    p: DMatrix<f64>,
    lt: DMatrix<f64>,
    lit: DMatrix<f64>,
    pinv: DMatrix<f64>,
    a: f64,
    s: f64,
    c: f64,
    e_norm: f64,
    centre: &'static str,
}

const REL_MARGIN: f64 = 1e-9;
const S_MARGIN: f64 = 1e-6;
const BOX_MARGIN: f64 = 1e-6;

fn num(why: String) -> MpcError {
    MpcError::Numerical {
        what: "robot nonlinear terminal certificate",
        why,
    }
}

fn model_err(e: feasible_model::ModelError) -> MpcError {
    num(e.to_string())
}

/// Upper bound on the spectral norm of every matrix with `|N_ij| <= mag[(i, j)]`:
/// `||N||_2 <= || |N| ||_2 = sqrt(rho(|N|'|N|))`, with `rho` bounded by the
/// Collatz-Wielandt quotient `max_i (Bv)_i / v_i` (any `v > 0`; `v` from power iteration).
pub fn magnitude_norm_bound(mag: &DMatrix<f64>) -> f64 {
    let b = mag.transpose() * mag;
    let n = b.nrows();
    if n == 0 {
        return 0.0;
    }
    let mut v = nalgebra::DVector::from_element(n, 1.0);
    for _ in 0..100 {
        let w = &b * &v;
        let norm = w.amax();
        if !(norm > 0.0 && norm.is_finite()) {
            break;
        }
        v = w / norm;
    }
    let floor = 1e-12 * v.amax().max(f64::MIN_POSITIVE);
    v.iter_mut().for_each(|x| *x = x.max(floor));
    let w = &b * &v;
    let rho = (0..n).map(|i| w[i] / v[i]).fold(0.0, f64::max);
    (rho * (1.0 + REL_MARGIN)).sqrt() * (1.0 + REL_MARGIN)
}

impl RobotCertifier {
    /// A certifier for `map` (refused if the map has Coulomb friction or `q*` is no
    /// equilibrium of its parameters).
    pub fn new(map: &DiscreteMap, options: CertifyOptions) -> Result<Self, MpcError> {
        Ok(Self {
            map: IntervalMap::new(map).map_err(model_err)?,
            options,
        })
    }

    fn geometry(&self, law: &LocalLaw<'_>) -> Result<Geometry, MpcError> {
        let LocalLaw { k, p, f, q } = *law;
        let n = self.map.state_dim();
        for (what, m, r, c) in [
            ("K", k, self.map.input_dim(), n),
            ("P", p, n, n),
            ("F", f, n, n),
            ("Q", q, n, n),
        ] {
            if m.nrows() != r || m.ncols() != c {
                return Err(MpcError::Invalid {
                    what: "robot certificate matrices",
                    why: format!("{what} is {}x{}, expected {r}x{c}", m.nrows(), m.ncols()),
                });
            }
        }
        let l = p
            .clone()
            .cholesky()
            .map(|c| c.l())
            .ok_or_else(|| num("P is not positive definite".into()))?;
        let linv = l
            .clone()
            .try_inverse()
            .ok_or_else(|| num("Cholesky factor of P is singular".into()))?;
        let lt = l.transpose();
        let lit = linv.transpose();
        let pinv = &lit * &linv;
        let (lp_min, _) = sym_eig_range(p);
        if lp_min <= 0.0 {
            return Err(num("P has a nonpositive eigenvalue".into()));
        }
        // Two centres for g(x) = F_c x + M x: the design's F, and the midpoint of the RK4
        // closed loop's Jacobian enclosure at 0 (removes the ZOH-vs-RK4 mismatch from M;
        // its effect then enters exactly through E_c = F_c'PF_c - P + Q). The one leaving
        // the larger room c - delta(0) is used.
        let zero = vec![0.0; n];
        let j0 = self
            .map
            .closed_loop_enclosure(&zero, &zero, k)
            .map_err(model_err)?;
        let f_mid = DMatrix::from_fn(n, n, |i, j| j0.jacobian[i + j * n].mid());
        let mut best: Option<(f64, Geometry)> = None;
        for (centre, fc) in [("F", f.clone()), ("mid J(0)", f_mid)] {
            let a = norm_2(&(&lt * &fc * &lit)) * (1.0 + REL_MARGIN) + f64::MIN_POSITIVE;
            // E_c = F_c'PF_c - P + Q in interval arithmetic: midpoint and radius.
            let mut e_mid = DMatrix::zeros(n, n);
            let mut e_rad2 = 0.0;
            for i in 0..n {
                for j in 0..n {
                    let mut acc = Interval::point(q[(i, j)]) - Interval::point(p[(i, j)]);
                    for r in 0..n {
                        let mut inner = Interval::ZERO;
                        for c in 0..n {
                            inner = inner + Interval::point(p[(r, c)]).scale(fc[(c, j)]);
                        }
                        acc = acc + inner.scale(fc[(r, i)]);
                    }
                    e_mid[(i, j)] = acc.mid();
                    let rad = 0.5 * acc.width();
                    e_rad2 += rad * rad;
                }
            }
            let e_mid = (&e_mid + e_mid.transpose()) * 0.5;
            let e_norm = e_mid.norm();
            let rad_bound = e_rad2.sqrt() * (1.0 + REL_MARGIN) / (lp_min * (1.0 - S_MARGIN));
            let sm = &linv * (q * 0.5 - &e_mid) * &lit;
            let (smin, smax) = sym_eig_range(&((&sm + sm.transpose()) * 0.5));
            let s = smin - S_MARGIN * smax.abs().max(smin.abs()) - rad_bound;
            if s <= 0.0 {
                continue;
            }
            let c = (a * a + s).sqrt() - a;
            let g = Geometry {
                n,
                k: k.clone(),
                f: fc,
                p: p.clone(),
                lt: lt.clone(),
                lit: lit.clone(),
                pinv: pinv.clone(),
                a,
                s,
                c,
                e_norm,
                centre,
            };
            let room = c - Self::delta_of(&g, &j0.jacobian);
            if best.as_ref().is_none_or(|(r, _)| room > *r) {
                best = Some((room, g));
            }
        }
        best.map(|(_, g)| g).ok_or_else(|| {
            num("lambda_min(P^-1/2 (Q/2 - E_c) P^-1/2) <= 0 for both centres F and mid J(0)".into())
        })
    }

    /// Whether the box `[lo, hi]` is separated from `{x'Px <= alpha}` by the hyperplane
    /// normal to `P x_c` at the box centre (certainly disjoint, up to an f64 margin).
    fn disjoint(g: &Geometry, lo: &[f64], hi: &[f64], alpha: f64) -> bool {
        let n = g.n;
        let xc: Vec<f64> = (0..n).map(|i| 0.5 * (lo[i] + hi[i])).collect();
        let cvec: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|j| g.p[(i, j)] * xc[j]).sum())
            .collect();
        let xpx: f64 = (0..n).map(|i| cvec[i] * xc[i]).sum();
        if xpx <= 0.0 {
            return false;
        }
        // min over the box of c'x, vs the ellipsoid's support sqrt(alpha c'P^-1 c) = sqrt(alpha x'Px).
        let min_box: f64 = (0..n)
            .map(|i| cvec[i] * xc[i] - cvec[i].abs() * 0.5 * (hi[i] - lo[i]))
            .sum();
        min_box > (alpha * xpx).sqrt() * (1.0 + 1e-6) + 1e-300
    }

    fn delta_of(g: &Geometry, jac: &[Interval]) -> f64 {
        let n = g.n;
        // N = L' (J - F) L^-T elementwise in interval arithmetic, then magnitudes.
        let mut m = vec![Interval::ZERO; n * n];
        for i in 0..n {
            for j in 0..n {
                m[i + j * n] = jac[i + j * n] - Interval::point(g.f[(i, j)]);
            }
        }
        let mut t = vec![Interval::ZERO; n * n]; // t = M L^-T
        for i in 0..n {
            for j in 0..n {
                let mut acc = Interval::ZERO;
                for r in 0..n {
                    acc = acc + m[i + r * n].scale(g.lit[(r, j)]);
                }
                t[i + j * n] = acc;
            }
        }
        let mut mag = DMatrix::zeros(n, n);
        for i in 0..n {
            for j in 0..n {
                let mut acc = Interval::ZERO;
                for r in 0..n {
                    acc = acc + t[r + j * n].scale(g.lt[(i, r)]);
                }
                mag[(i, j)] = acc.mag();
            }
        }
        magnitude_norm_bound(&mag)
    }

    fn check(&self, g: &Geometry, alpha: f64, max_boxes: usize) -> Result<LevelCheck, MpcError> {
        let n = g.n;
        let half: Vec<f64> = (0..n)
            .map(|i| (alpha * g.pinv[(i, i)]).sqrt() * (1.0 + BOX_MARGIN))
            .collect();
        let mut boxes: Vec<(Vec<f64>, Vec<f64>)> =
            vec![(half.iter().map(|h| -h).collect(), half.clone())];
        let mut last = None;
        loop {
            // Integral form g(x) - F_c x = int_0^1 (J(tx) - F_c) x dt: for t in
            // [(k-1)/m, k/m], tx lies in W_{alpha (k/m)^2}, covered by the boxes scaled by
            // k/m, so ||L'(g(x) - F_c x)|| <= (1/m) sum_k delta_k ||L'x||.
            // The outer shell first: its share delta_m / m alone failing means no
            // certificate at this subdivision, and delta_m is reported (the plain bound).
            let m = self.options.shells.max(1);
            let mut delta = 0.0;
            let mut outer = 0.0;
            for shell in (1..=m).rev() {
                let t = shell as f64 / m as f64;
                let mut hull: Option<Vec<Interval>> = None;
                for (lo, hi) in &boxes {
                    let (lo_t, hi_t): (Vec<f64>, Vec<f64>) = if shell == m {
                        (lo.clone(), hi.clone())
                    } else {
                        // Scaled outward (a few ulps), so the scaled boxes still cover.
                        let out = |v: f64, dir: f64| {
                            let w = v * t;
                            w + dir * (w.abs() * 4.0 * f64::EPSILON + f64::MIN_POSITIVE)
                        };
                        (
                            lo.iter().map(|v| out(*v, -1.0)).collect(),
                            hi.iter().map(|v| out(*v, 1.0)).collect(),
                        )
                    };
                    let e = self
                        .map
                        .closed_loop_enclosure(&lo_t, &hi_t, &g.k)
                        .map_err(model_err)?;
                    hull = Some(match hull {
                        None => e.jacobian,
                        Some(h) => h.iter().zip(&e.jacobian).map(|(a, b)| a.hull(b)).collect(),
                    });
                }
                let d = hull.as_ref().map_or(0.0, |h| Self::delta_of(g, h));
                delta += d;
                if shell == m {
                    outer = d;
                    let share = d / m as f64;
                    if m > 1 && 2.0 * g.a * share + share * share > g.s {
                        delta = d * m as f64;
                        break;
                    }
                }
            }
            // The f64 sum and division get the relative margin.
            let delta = (delta / m as f64 * (1.0 + REL_MARGIN)).min(outer);
            let certified = 2.0 * g.a * delta + delta * delta <= g.s;
            let chk = LevelCheck {
                alpha,
                certified,
                delta,
                delta_allowed: g.c,
                boxes: boxes.len(),
            };
            if certified || boxes.len() * 2 > max_boxes {
                return Ok(chk);
            }
            // Stop refining when halving no longer pays (the enclosure excess is gone).
            if let Some(prev) = last
                && delta > 0.97 * prev
            {
                return Ok(chk);
            }
            last = Some(delta);
            let mut next = Vec::with_capacity(boxes.len() * 2);
            for (lo, hi) in boxes {
                let j = (0..n)
                    .max_by(|&a, &b| {
                        ((hi[a] - lo[a]) / half[a]).total_cmp(&((hi[b] - lo[b]) / half[b]))
                    })
                    .unwrap_or(0);
                let mid = 0.5 * (lo[j] + hi[j]);
                let (mut hi1, mut lo2) = (hi.clone(), lo.clone());
                hi1[j] = mid;
                lo2[j] = mid;
                for (l, h) in [(lo, hi1), (lo2, hi)] {
                    if !Self::disjoint(g, &l, &h, alpha) {
                        next.push((l, h));
                    }
                }
            }
            boxes = next;
        }
    }

    /// The interval map certified.
    pub fn map(&self) -> &IntervalMap {
        &self.map
    }

    /// The Jacobians `A = df_h/dx`, `B = df_h/du` of the certified RK4 map at the origin
    /// (midpoints of their dual-interval enclosures at the point, offset
    /// [`GravityOffset::Enclosing`]; the enclosure widths are returned as the largest radius).
    pub fn jacobians_at_origin(&self) -> Result<(DMatrix<f64>, DMatrix<f64>, f64), MpcError> {
        let n = self.map.state_dim();
        let m = self.map.input_dim();
        let zero = vec![0.0; n];
        let ja = self
            .map
            .closed_loop_enclosure(&zero, &zero, &DMatrix::zeros(m, n))
            .map_err(model_err)?;
        let a = DMatrix::from_fn(n, n, |i, j| ja.jacobian[i + j * n].mid());
        let mut rad = ja
            .jacobian
            .iter()
            .map(|v| 0.5 * v.width())
            .fold(0.0, f64::max);
        let x = vec![Dual::constant(Interval::ZERO); n];
        let u: Vec<Dual> = (0..m)
            .map(|j| Dual::variable(Interval::ZERO, j, m))
            .collect::<Result<_, _>>()
            .map_err(model_err)?;
        let mut out = vec![Dual::constant(Interval::ZERO); n];
        self.map
            .step_generic(&x, &u, GravityOffset::Enclosing, &mut out)
            .map_err(model_err)?;
        let mut b = DMatrix::zeros(n, m);
        for i in 0..n {
            for j in 0..m {
                let v = out[i].tangent_at(j);
                if !v.is_finite() {
                    return Err(num("the input Jacobian enclosure at 0 is unbounded".into()));
                }
                b[(i, j)] = v.mid();
                rad = rad.max(0.5 * v.width());
            }
        }
        Ok((a, b, rad))
    }

    /// The check of one level (`max_boxes` sub-boxes at most): the measured `delta` against
    /// the allowed one, for `K`, `P`, `F` as in [`RobotCertifier::largest_level`].
    pub fn level_check(
        &self,
        law: &LocalLaw<'_>,
        alpha: f64,
        max_boxes: usize,
    ) -> Result<(LevelCheck, String), MpcError> {
        let g = self.geometry(law)?;
        let chk = self.check(&g, alpha, max_boxes.max(1))?;
        Ok((
            chk,
            format!(
                "centre {}, a = {:.6}, s = {:.6e}, ||E_c|| = {:.3e}",
                g.centre, g.a, g.s, g.e_norm
            ),
        ))
    }

    /// The largest level in `(0, alpha_max]` (of those tried) certified for the decrease
    /// `V(g(x)) - V(x) <= -x'Qx/4` of `g(x) = f_h(x, -Kx)`, for `P` solving
    /// `P = F'PF + Q` (up to the residual, which is accounted for).
    pub fn largest_level(
        &self,
        law: &LocalLaw<'_>,
        alpha_max: f64,
    ) -> Result<NonlinearLevel, MpcError> {
        if !(alpha_max.is_finite() && alpha_max > 0.0) {
            return Err(MpcError::Invalid {
                what: "robot certificate alpha_max",
                why: format!("{alpha_max}: must be finite and > 0"),
            });
        }
        let g = self.geometry(law)?;
        let budget = self.options.max_boxes.max(1);
        let mut tries = 0;
        let mut total = 0;
        // Phase 1 (one box per level): step down, guided by delta ~ sqrt(alpha).
        let mut alpha = alpha_max;
        let mut best: Option<LevelCheck> = None;
        let mut failed: Option<LevelCheck> = None;
        let mut failures: Vec<f64> = Vec::new();
        for _ in 0..40 {
            let chk = self
                .check(&g, alpha, 1)
                .unwrap_or_else(|_| LevelCheck::failed(alpha, g.c, 1));
            tries += 1;
            total += chk.boxes;
            if chk.certified {
                best = Some(chk);
                break;
            }
            let ratio = if chk.delta.is_finite() && chk.delta > 0.0 {
                (g.c / chk.delta).powi(2) * 0.9
            } else {
                0.01
            };
            let next = alpha * ratio.clamp(1e-4, 0.5);
            failures.push(alpha);
            failed = Some(chk);
            alpha = next;
            if alpha < alpha_max * 1e-14 {
                break;
            }
        }
        // Phase 2: refine with sub-boxes. The single-box failures above the certified level
        // are retried with sub-boxes from the smallest up; at the first one that still fails,
        // geometric bisection.
        if let Some(lo_chk) = &best {
            let mut lo = lo_chk.alpha;
            failures.sort_by(f64::total_cmp);
            let mut pending: Vec<f64> = failures.iter().copied().filter(|a| *a > lo).collect();
            pending.reverse();
            let mut hi: Option<f64> = None;
            for _ in 0..=self.options.bisection_steps + failures.len() {
                let trial = match (hi, pending.pop()) {
                    (None, Some(a)) => a,
                    (Some(h), _) => (lo * h).sqrt(),
                    (None, None) => break,
                };
                let chk = self
                    .check(&g, trial, budget)
                    .unwrap_or_else(|_| LevelCheck::failed(trial, g.c, 0));
                tries += 1;
                total += chk.boxes;
                if chk.certified {
                    lo = trial;
                    best = Some(chk);
                } else {
                    hi = Some(trial);
                    failed = Some(chk);
                }
                if hi.is_some_and(|h| h / lo < 1.01) {
                    break;
                }
            }
        }
        // The implemented map's g(0) (offset in f64).
        let n = g.n;
        let zeros = vec![Interval::ZERO; n];
        let mut g0 = vec![Interval::ZERO; n];
        self.map
            .step_box(
                &zeros,
                &vec![Interval::ZERO; self.map.input_dim()],
                GravityOffset::Implementation,
                &mut g0,
            )
            .map_err(model_err)?;
        let gamma = (0..n)
            .map(|i| {
                let v: f64 = (0..n).map(|j| g.lt[(i, j)].abs() * g0[j].mag()).sum();
                v * v
            })
            .sum::<f64>()
            .sqrt()
            * (1.0 + REL_MARGIN);
        let method = format!(
            "interval mean-value enclosure of the closed-loop Jacobian of the RK4 map \
             ({} substeps; outward-rounded interval/dual arithmetic, exact equilibrium g(0) = 0; \
             integral remainder form over {} shells)",
            self.map.substeps(),
            self.options.shells.max(1)
        );
        Ok(match best {
            Some(chk) => {
                let shell = if g.c > chk.delta {
                    gamma / (g.c - chk.delta)
                } else {
                    f64::INFINITY
                };
                NonlinearLevel {
                    alpha: chk.alpha,
                    text: format!(
                        "nonlinear map: decrease V(g(x)) - V(x) <= -x'Qx/4 certified by {method} \
                         over {} sub-boxes covering W_alpha: delta = ||P^1/2 (J - F_c) P^-1/2|| <= \
                         {:.3e} <= {:.3e} allowed (centre F_c = {}, a = {:.4}, s = {:.3e}, \
                         ||F_c'PF_c - P + Q|| = {:.1e}); alpha_nonlinear = {:.6e} (largest certified of {tries} levels \
                         tried, {total} boxes; alpha_max = {alpha_max:.6e}); f64 margins on the \
                         eigen/norm computations; the implemented f64 offset gives \
                         ||g(0)||_P <= {gamma:.1e}, decrease for it on ||x||_P >= {shell:.1e}",
                        chk.boxes, chk.delta, g.c, g.centre, g.a, g.s, g.e_norm, chk.alpha,
                    ),
                    check: chk,
                    tries,
                    total_boxes: total,
                    gamma,
                }
            }
            None => {
                let chk = failed.unwrap_or(LevelCheck {
                    alpha: 0.0,
                    certified: false,
                    delta: f64::INFINITY,
                    delta_allowed: g.c,
                    boxes: 0,
                });
                NonlinearLevel {
                    alpha: 0.0,
                    text: format!(
                        "nonlinear map: NO level certified by {method}: at the smallest level \
                         tried, alpha = {:.3e}, delta <= {:.3e} but {:.3e} was needed \
                         ({tries} levels, {total} boxes)",
                        chk.alpha, chk.delta, g.c
                    ),
                    check: chk,
                    tries,
                    total_boxes: total,
                    gamma,
                }
            }
        })
    }
}

impl DecreaseCertifier for RobotCertifier {
    fn certify_decrease(
        &self,
        law: &LocalLaw<'_>,
        alpha_max: f64,
    ) -> Result<(f64, String), MpcError> {
        let level = self.largest_level(law, alpha_max)?;
        Ok((level.alpha, level.text))
    }
}

/// The Appendix ellipsoid of a robot scenario, designed on the map it is certified for:
/// `A_rk4 = df_h/dx`, `B_rk4 = df_h/du` of the robot's RK4 map at the origin
/// ([`RobotCertifier::jacobians_at_origin`]), `K_rk4` from the DARE on them, `P_rk4` from
/// `P = F'PF + Q` with `F = A_rk4 - B_rk4 K_rk4`, so the certificate's residual is the
/// curvature alone (no ZOH-vs-RK4 mismatch). The level is certified for the NONLINEAR RK4
/// map by `certifier`, `alpha = min(alpha certified, alpha of (22))`. `lin` (the ZOH model
/// the controller predicts with) only serves the comparison stated in the report.
pub fn robot_terminal_design(
    lin: &LinearModel,
    certifier: &RobotCertifier,
    cost: &QuadraticCost,
    bounds: &BoxConstraints,
) -> Result<TerminalDesign, MpcError> {
    let (a, b, rad) = certifier.jacobians_at_origin()?;
    let rk4 = LinearModel::new(a, b)?;
    let cert = appendix_ellipsoid_with(&rk4, cost, bounds, Some(certifier))?;
    let (az, bz) = crate::terminal_set::linearize_at_origin(lin);
    let zoh = dlqr(&az, &bz, cost.q(), cost.r())?;
    let pz = dlyap(&zoh.f, cost.q())?;
    let rel = |x: &DMatrix<f64>, y: &DMatrix<f64>| (x - y).norm() / y.norm().max(f64::MIN_POSITIVE);
    let (ra, rb) = (rel(rk4.a(), &az), rel(rk4.b(), &bz));
    let (rk, rp) = (rel(&cert.k, &zoh.k), rel(&cert.p, &pz));
    let verified = format!(
        "K = K_rk4, P = P_rk4: designed on the RK4 map's own Jacobians at 0 (A_rk4, B_rk4 from \
         dual-interval enclosures, radius <= {rad:.1e}); relative Frobenius differences to the \
         ZOH design: A {ra:.2e}, B {rb:.2e}, K {rk:.2e}, P {rp:.2e}; {}",
        cert.verified
    );
    Ok(TerminalDesign::ellipsoid(&cert, verified))
}
