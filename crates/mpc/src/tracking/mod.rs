//! MPC for tracking under the suboptimal scheme.
//!
//! The plan ends in an invariant ellipsoid around an *artificial steady state*
//! `x_s = (q_s, 0)` that is itself a decision variable, and an offset cost
//! `(q_s - q_t)'T(q_s - q_t)` pulls it to the target `q_t` (Limon, Alvarado, Alamo and
//! Camacho, *MPC for tracking piecewise constant references for constrained linear
//! systems*, Automatica 44 (2008) 2382-2387). A target change leaves the shifted plan
//! feasible, since its steady state is still admissible; only the offset cost changes.
//!
//! The prediction model is the joint-space double integrator `x = (q, qd)`, input the
//! joint acceleration `v` ([`TrackingMpc`]); [`RobotTracking`] makes the robot behave like
//! it by computed torque at the measured state, `tau = M(q) v + C(q, qd) qd + g(q) + f(qd)`.
//! The model is the same at every step, so nothing about it changes along a motion and the
//! certificate never has to be restarted because the model moved.
//!
//! The suboptimal scheme of Scokaert, Mayne and Rawlings carried over (see
//! `docs/tracking.md` for the result relied on, its conditions and where this departs):
//! 1. `local`: the state is in the terminal set `W(x_t)` of the (admissible) target: the LQR
//!    law around it;
//! 2. `warm-start`: the previous plan shifted and closed by the LQR law around its own
//!    steady state passes every check and its cost `phi` meets
//!    `phi <= phi_prev - mu L(x_prev - x_s, v_prev)`, where `phi_prev` is the previous plan's
//!    cost evaluated with the *current* target (a target change moves only the offset term);
//! 3. the recompute (one conic program, [`qp`]), when the warm start fails, or when the
//!    plan's steady state is not yet the target: the suboptimal scheme alone would keep the
//!    shifted plan's `q_s` and converge to it, not to the target. The minimiser meets the
//!    decrease iff any feasible plan does, so a minimiser that does not meet it is reported
//!    as `restarted` (the certificate is lost, honestly);
//! 4. `failed`: no feasible plan: the joints brake as hard as the acceleration box allows.

// Index loops over joints and stages read like the formulas they implement.
#![allow(clippy::needless_range_loop)]

mod qp;
mod robot;

use nalgebra::DMatrix;

use feasible_vocab::StepMode;
pub use qp::{FAST_MARGIN, ROW_MARGIN};
pub use robot::{JointBox, RobotTracking, RobotTrackingOptions};

use crate::constraint::CHECK_TOL;
use crate::controller::StepReport;
use crate::cost::quad_form;
use crate::error::{MpcError, check_len};
use crate::lqr::dlqr;
use qp::{QpData, TrackingQp};

/// The most joints a tracking controller takes (its per-joint scratch lives on the stack).
pub const MAX_DOF: usize = 64;

/// Tuning of the tracking controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackingOptions {
    /// `mu` of the decrease certificate, in `(0, 1]`.
    pub mu: f64,
    /// `T = offset_weight P_qq`: the offset cost's weight relative to the terminal cost's
    /// position block (large: the steady state stays close to the target whenever it can).
    pub offset_weight: f64,
    /// The share of the torque-sized acceleration box the local law may use inside `W`
    /// (the rest is left to reject what the model does not know; [`RobotTracking`]).
    pub local_accel_fraction: f64,
    /// The largest position half-width of `W` around a steady state (rad or m); steady
    /// states keep this far from the position limits.
    pub steady_margin: f64,
    /// Interior-point iteration cap of the recompute.
    pub max_solver_iterations: u32,
}

impl Default for TrackingOptions {
    fn default() -> Self {
        TrackingOptions {
            mu: 0.1,
            offset_weight: 1000.0,
            local_accel_fraction: 0.5,
            steady_margin: 0.1,
            max_solver_iterations: 100,
        }
    }
}

/// The problem data: a double integrator per joint, absolute coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackingSpec {
    /// Number of joints `m` (state `n = 2m`).
    pub dof: usize,
    /// Sampling period (s).
    pub dt: f64,
    /// Horizon `N`.
    pub horizon: usize,
    /// Stage weight on `x - x_s` (`n x n`, symmetric positive definite).
    pub q: DMatrix<f64>,
    /// Stage weight on the acceleration (`m x m`, symmetric positive definite).
    pub r: DMatrix<f64>,
    /// State box `(q_min, qd_min)` (`n`).
    pub x_min: Vec<f64>,
    /// State box `(q_max, qd_max)` (`n`).
    pub x_max: Vec<f64>,
    /// Acceleration box `|v_i| <= a_max_i` (`m`, positive).
    pub a_max: Vec<f64>,
    /// The local law's acceleration budget inside `W` (`m`, positive, at most `a_max`): what
    /// the terminal set's level is sized with.
    pub a_local: Vec<f64>,
}

/// What the terminal-set construction gave.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackingDesign {
    /// LQR gain `K` (`m x n`), law `v = -K (x - x_s)`.
    pub k: DMatrix<f64>,
    /// Terminal weight and shape `P` (the DARE solution).
    pub p: DMatrix<f64>,
    /// Level of `W(x_s) = {(x - x_s)'P(x - x_s) <= alpha}`.
    pub alpha: f64,
    /// Offset weight `T` (`m x m`).
    pub t: DMatrix<f64>,
    /// Admissible steady states: `q_min + delta`.
    pub qs_min: Vec<f64>,
    /// Admissible steady states: `q_max - delta`.
    pub qs_max: Vec<f64>,
    /// Which constraint fixes `alpha` (for reports).
    pub binding: String,
}

/// The double-integrator matrices `(A, B)` of `dof` joints at period `dt` (exact ZOH of
/// `qdd = v`).
pub fn double_integrator(dof: usize, dt: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = 2 * dof;
    let mut a = DMatrix::identity(n, n);
    let mut b = DMatrix::zeros(n, dof);
    for i in 0..dof {
        a[(i, dof + i)] = dt;
        b[(i, i)] = 0.5 * dt * dt;
        b[(dof + i, i)] = dt;
    }
    (a, b)
}

/// Design the terminal ingredients: LQR `K`, `P`, and the largest `alpha` such that for
/// every steady state in the shrunk position box the ellipsoid keeps the velocity box,
/// the local law's share of the acceleration box and its own position half-width
/// (Appendix construction, closed form for boxes: `alpha = min_c r_c^2 / c'P^-1 c`).
pub fn design_tracking(
    spec: &TrackingSpec,
    opts: &TrackingOptions,
) -> Result<TrackingDesign, MpcError> {
    let m = spec.dof;
    let (a, b) = double_integrator(m, spec.dt);
    let lqr = dlqr(&a, &b, &spec.q, &spec.r)?;
    let p = lqr.p_dare.clone();
    let p_inv = p.clone().try_inverse().ok_or_else(|| MpcError::Numerical {
        what: "tracking terminal set",
        why: "P is singular".into(),
    })?;
    let mut alpha = f64::INFINITY;
    let mut binding = String::new();
    let mut consider = |r: f64, cpc: f64, what: String| {
        if cpc > 0.0 {
            let lv = r * r / cpc;
            if lv < alpha {
                alpha = lv;
                binding = what;
            }
        }
    };
    for i in 0..m {
        let range = spec.x_max[i] - spec.x_min[i];
        let half = opts.steady_margin.min(0.25 * range);
        consider(
            half,
            p_inv[(i, i)],
            format!("position half-width of joint {}", i + 1),
        );
        let vmax = spec.x_max[m + i].min(-spec.x_min[m + i]);
        consider(
            vmax,
            p_inv[(m + i, m + i)],
            format!("velocity of joint {}", i + 1),
        );
        let ki = lqr.k.row(i).into_owned();
        let kpk = (&ki * &p_inv * ki.transpose())[(0, 0)];
        consider(
            spec.a_local[i].min(spec.a_max[i]),
            kpk,
            format!("local-law acceleration of joint {}", i + 1),
        );
    }
    if !(alpha.is_finite() && alpha > 0.0) {
        return Err(MpcError::Numerical {
            what: "tracking terminal set",
            why: format!("no positive level (alpha = {alpha})"),
        });
    }
    let mut qs_min = vec![0.0; m];
    let mut qs_max = vec![0.0; m];
    for i in 0..m {
        let delta = (alpha * p_inv[(i, i)]).sqrt();
        qs_min[i] = spec.x_min[i] + delta;
        qs_max[i] = spec.x_max[i] - delta;
        if qs_min[i] > qs_max[i] {
            return Err(MpcError::Invalid {
                what: "tracking position limits",
                why: format!(
                    "joint {}: its range {:.4} is narrower than twice the terminal set's \
                     half-width {delta:.4}",
                    i + 1,
                    spec.x_max[i] - spec.x_min[i]
                ),
            });
        }
    }
    let t = p.view((0, 0), (m, m)).into_owned() * opts.offset_weight;
    Ok(TrackingDesign {
        k: lqr.k,
        p,
        alpha,
        t,
        qs_min,
        qs_max,
        binding,
    })
}

/// The torque polytopes of the plan's inputs, `lo0 <= M v_0 <= hi0` for the input applied
/// and `lo <= M v_j <= hi` for the later ones (computed torque at the measured state).
/// Without them (the defaults) the acceleration box alone bounds the inputs.
#[derive(Debug, Clone)]
struct Polytope {
    m: DMatrix<f64>,
    lo0: Vec<f64>,
    hi0: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
}

impl Polytope {
    fn view(&self) -> qp::PolyRef<'_> {
        qp::PolyRef {
            m: &self.m,
            lo0: &self.lo0,
            hi0: &self.hi0,
            lo: &self.lo,
            hi: &self.hi,
        }
    }
}

/// MPC for tracking on the double integrator with the suboptimal scheme (module docs).
/// Allocation-free per step after construction, except inside clarabel's solve.
pub struct TrackingMpc {
    spec: TrackingSpec,
    opts: TrackingOptions,
    design: TrackingDesign,
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    qp: TrackingQp,
    poly: Polytope,
    /// Target as requested, and as projected onto the admissible steady states.
    target_req: Vec<f64>,
    target: Vec<f64>,
    /// The accepted plan (accelerations), its steady state, its cost without the offset
    /// term, and its first stage cost.
    plan: Vec<f64>,
    qs: Vec<f64>,
    have_plan: bool,
    phi_prev_base: f64,
    l_prev: f64,
    // Scratch.
    cand: Vec<f64>,
    cand_qs: Vec<f64>,
    states: Vec<f64>,
    sol: Vec<f64>,
    sol_qs: Vec<f64>,
    sol_states: Vec<f64>,
    e: Vec<f64>,
    v: Vec<f64>,
    report: StepReport,
    k: usize,
}

impl TrackingMpc {
    /// Build the controller for `spec` with initial target `target` (absolute, `m`).
    pub fn new(
        spec: TrackingSpec,
        opts: TrackingOptions,
        target: &[f64],
    ) -> Result<Self, MpcError> {
        let m = spec.dof;
        let n = 2 * m;
        let h = spec.horizon;
        if m == 0 || h == 0 || m > MAX_DOF {
            return Err(MpcError::Invalid {
                what: "TrackingSpec",
                why: format!(
                    "needs 1 to {MAX_DOF} joints (got {m}) and a horizon of at least 1 (got {h})"
                ),
            });
        }
        check_len("TrackingSpec q", spec.q.nrows() * spec.q.ncols(), n * n)?;
        check_len("TrackingSpec r", spec.r.nrows() * spec.r.ncols(), m * m)?;
        check_len("TrackingSpec x_min", spec.x_min.len(), n)?;
        check_len("TrackingSpec x_max", spec.x_max.len(), n)?;
        check_len("TrackingSpec a_max", spec.a_max.len(), m)?;
        check_len("TrackingSpec a_local", spec.a_local.len(), m)?;
        check_len("TrackingMpc target", target.len(), m)?;
        if !(spec.dt.is_finite() && spec.dt > 0.0) {
            return Err(MpcError::Invalid {
                what: "TrackingSpec dt",
                why: format!("{} is not a positive period", spec.dt),
            });
        }
        if spec
            .a_max
            .iter()
            .chain(&spec.a_local)
            .any(|a| !(a.is_finite() && *a > 0.0))
        {
            return Err(MpcError::Invalid {
                what: "TrackingSpec a_max, a_local",
                why: "every acceleration bound must be finite and positive".into(),
            });
        }
        if !(opts.mu > 0.0 && opts.mu <= 1.0) {
            return Err(MpcError::Invalid {
                what: "TrackingOptions mu",
                why: format!("{} is outside (0, 1]", opts.mu),
            });
        }
        let design = design_tracking(&spec, &opts)?;
        let (a, b) = double_integrator(m, spec.dt);
        let l = design
            .p
            .clone()
            .cholesky()
            .ok_or_else(|| MpcError::Numerical {
                what: "tracking terminal set",
                why: "P is not positive definite".into(),
            })?
            .l();
        let qp = TrackingQp::new(&QpData {
            dof: m,
            horizon: h,
            a: &a,
            b: &b,
            q: &spec.q,
            r: &spec.r,
            p: &design.p,
            t: &design.t,
            l: &l,
            alpha: design.alpha,
            x_min: &spec.x_min,
            x_max: &spec.x_max,
            v_max: &spec.a_max,
            qs_min: &design.qs_min,
            qs_max: &design.qs_max,
            max_iter: opts.max_solver_iterations,
        })?;
        let lo: Vec<f64> = spec.a_max.iter().map(|a| -2.0 * a).collect();
        let hi: Vec<f64> = spec.a_max.iter().map(|a| 2.0 * a).collect();
        let poly = Polytope {
            m: DMatrix::identity(m, m),
            lo0: lo.clone(),
            hi0: hi.clone(),
            lo,
            hi,
        };
        let mut report = StepReport::new(n, m, h);
        report.target = vec![0.0; m];
        report.steady_state = vec![0.0; m];
        let mut s = TrackingMpc {
            a,
            b,
            qp,
            poly,
            target_req: target.to_vec(),
            target: target.to_vec(),
            plan: vec![0.0; h * m],
            qs: vec![0.0; m],
            have_plan: false,
            phi_prev_base: f64::NAN,
            l_prev: f64::NAN,
            cand: vec![0.0; h * m],
            cand_qs: vec![0.0; m],
            states: vec![0.0; (h + 1) * n],
            sol: vec![0.0; h * m],
            sol_qs: vec![0.0; m],
            sol_states: vec![0.0; (h + 1) * n],
            e: vec![0.0; n],
            v: vec![0.0; m],
            report,
            k: 0,
            spec,
            opts,
            design,
        };
        s.set_target_projected(target, target)?;
        Ok(s)
    }

    /// The terminal design (LQR gain, `P`, `alpha`, admissible steady states).
    pub fn design(&self) -> &TrackingDesign {
        &self.design
    }

    /// The problem data.
    pub fn spec(&self) -> &TrackingSpec {
        &self.spec
    }

    /// The target as requested and as projected (absolute joint positions).
    pub fn target(&self) -> (&[f64], &[f64]) {
        (&self.target_req, &self.target)
    }

    /// Set the target: `requested` is what was asked for, `projected` the admissible steady
    /// state it is tracked as (clamped again into the admissible box here).
    pub fn set_target_projected(
        &mut self,
        requested: &[f64],
        projected: &[f64],
    ) -> Result<(), MpcError> {
        let m = self.spec.dof;
        check_len("target", requested.len(), m)?;
        check_len("projected target", projected.len(), m)?;
        if requested.iter().chain(projected).any(|v| !v.is_finite()) {
            return Err(MpcError::Invalid {
                what: "target",
                why: "non-finite entry".into(),
            });
        }
        self.target_req.copy_from_slice(requested);
        for i in 0..m {
            self.target[i] = projected[i].clamp(self.design.qs_min[i], self.design.qs_max[i]);
        }
        Ok(())
    }

    /// The torque polytopes, set before each step: `lo0 <= mm v_0 <= hi0` for the input
    /// applied now, `lo <= mm v_j <= hi` for the plan's later inputs.
    pub fn set_input_polytope(
        &mut self,
        mm: &DMatrix<f64>,
        first: (&[f64], &[f64]),
        later: (&[f64], &[f64]),
    ) {
        self.poly.m.copy_from(mm);
        self.poly.lo0.copy_from_slice(first.0);
        self.poly.hi0.copy_from_slice(first.1);
        self.poly.lo.copy_from_slice(later.0);
        self.poly.hi.copy_from_slice(later.1);
    }

    /// `(x - (q_s, 0))'P(x - (q_s, 0)) / alpha`: at most 1 inside `W(q_s)`.
    pub fn level_about(&self, x: &[f64], qs: &[f64]) -> f64 {
        let m = self.spec.dof;
        let mut acc = 0.0;
        let p = &self.design.p;
        for c in 0..2 * m {
            let ec = x[c] - if c < m { qs[c] } else { 0.0 };
            let mut s = 0.0;
            for r in 0..2 * m {
                let er = x[r] - if r < m { qs[r] } else { 0.0 };
                s += p[(r, c)] * er;
            }
            acc += s * ec;
        }
        acc / self.design.alpha
    }

    fn stage(&self, x: &[f64], qs: &[f64], v: &[f64], e: &mut [f64]) -> f64 {
        let m = self.spec.dof;
        for (i, ei) in e.iter_mut().enumerate() {
            *ei = x[i] - if i < m { qs[i] } else { 0.0 };
        }
        quad_form(&self.spec.q, e) + quad_form(&self.spec.r, v)
    }

    fn offset(&self, qs: &[f64]) -> f64 {
        let m = self.spec.dof;
        let mut d = [0.0f64; MAX_DOF];
        let d = &mut d[..m.min(MAX_DOF)];
        for (i, di) in d.iter_mut().enumerate() {
            *di = qs[i] - self.target[i];
        }
        quad_form(&self.design.t, d)
    }

    /// Roll `plan` out from `x0` into `states` (`(N+1) n`).
    fn rollout(a: &DMatrix<f64>, b: &DMatrix<f64>, x0: &[f64], plan: &[f64], states: &mut [f64]) {
        let n = a.nrows();
        let m = b.ncols();
        states[..n].copy_from_slice(x0);
        for j in 0..plan.len() / m {
            let (done, rest) = states.split_at_mut((j + 1) * n);
            advance(
                a,
                b,
                &done[j * n..],
                &plan[j * m..(j + 1) * m],
                &mut rest[..n],
            );
        }
    }

    /// Largest violation of a rolled-out plan (absolute units; terminal: level - 1).
    fn violation(&self, plan: &[f64], states: &[f64], qs: &[f64]) -> f64 {
        let m = self.spec.dof;
        let n = 2 * m;
        let h = self.spec.horizon;
        let mut worst = 0.0f64;
        for j in 1..=h {
            let x = &states[j * n..(j + 1) * n];
            for i in 0..n {
                worst = worst
                    .max(x[i] - self.spec.x_max[i])
                    .max(self.spec.x_min[i] - x[i]);
            }
        }
        for j in 0..h {
            for i in 0..m {
                worst = worst.max(plan[j * m + i].abs() - self.spec.a_max[i]);
            }
        }
        for j in 0..h {
            let (lo, hi) = if j == 0 {
                (&self.poly.lo0, &self.poly.hi0)
            } else {
                (&self.poly.lo, &self.poly.hi)
            };
            let v = &plan[j * m..(j + 1) * m];
            for i in 0..m {
                let mut s = 0.0;
                for k in 0..m {
                    s += self.poly.m[(i, k)] * v[k];
                }
                worst = worst.max(s - hi[i]).max(lo[i] - s);
            }
        }
        for i in 0..m {
            worst = worst
                .max(qs[i] - self.design.qs_max[i])
                .max(self.design.qs_min[i] - qs[i]);
        }
        let level = self.level_about(&states[h * n..], qs);
        worst.max(level - 1.0)
    }

    /// The plan's cost `phi` with the current target.
    fn cost(&mut self, plan: &[f64], states: &[f64], qs: &[f64]) -> f64 {
        let m = self.spec.dof;
        let n = 2 * m;
        let h = self.spec.horizon;
        let mut e = std::mem::take(&mut self.e);
        let mut phi = 0.0;
        for j in 0..h {
            phi += self.stage(
                &states[j * n..(j + 1) * n],
                qs,
                &plan[j * m..(j + 1) * m],
                &mut e,
            );
        }
        for i in 0..n {
            e[i] = states[h * n + i] - if i < m { qs[i] } else { 0.0 };
        }
        phi += quad_form(&self.design.p, &e);
        self.e = e;
        phi + self.offset(qs)
    }

    /// `v = -K (x - (qs, 0))` into `v`.
    fn local_law(&self, x: &[f64], qs: &[f64], v: &mut [f64]) {
        let m = self.spec.dof;
        for (i, vi) in v.iter_mut().enumerate() {
            let mut s = 0.0;
            for c in 0..2 * m {
                let ec = x[c] - if c < m { qs[c] } else { 0.0 };
                s += self.design.k[(i, c)] * ec;
            }
            *vi = -s;
        }
    }

    /// The local law rolled out over the horizon from `x0` about `qs` into `plan`/`states`.
    fn local_rollout(&mut self, x0: &[f64], qs: &[f64], into_solution: bool) {
        let m = self.spec.dof;
        let n = 2 * m;
        let h = self.spec.horizon;
        let (mut plan, mut states) = if into_solution {
            (
                std::mem::take(&mut self.sol),
                std::mem::take(&mut self.sol_states),
            )
        } else {
            (
                std::mem::take(&mut self.cand),
                std::mem::take(&mut self.states),
            )
        };
        let mut v = std::mem::take(&mut self.v);
        states[..n].copy_from_slice(x0);
        for j in 0..h {
            let (done, rest) = states.split_at_mut((j + 1) * n);
            let xj = &done[j * n..];
            self.local_law(xj, qs, &mut v);
            plan[j * m..(j + 1) * m].copy_from_slice(&v);
            advance(&self.a, &self.b, xj, &v, &mut rest[..n]);
        }
        self.v = v;
        if into_solution {
            self.sol = plan;
            self.sol_states = states;
        } else {
            self.cand = plan;
            self.states = states;
        }
    }
}

/// `out = A x + B v`.
fn advance(a: &DMatrix<f64>, b: &DMatrix<f64>, x: &[f64], v: &[f64], out: &mut [f64]) {
    let (n, m) = (a.nrows(), b.ncols());
    for (i, o) in out.iter_mut().enumerate().take(n) {
        let mut s = 0.0;
        for k in 0..n {
            s += a[(i, k)] * x[k];
        }
        for k in 0..m {
            s += b[(i, k)] * v[k];
        }
        *o = s;
    }
}

impl TrackingMpc {
    /// One step from the state `x = (q, qd)` (absolute): the report's `control` is the
    /// acceleration `v_0`, its `plan` the accelerations, `steady_state` the plan's `q_s`.
    pub fn step(&mut self, x: &[f64]) -> Result<&StepReport, MpcError> {
        let m = self.spec.dof;
        let n = 2 * m;
        let h = self.spec.horizon;
        crate::controller::check_state(x, n)?;
        let tol_level = 1e-9;
        let mu = self.opts.mu;
        let (phi_prev, required) = if self.have_plan {
            let qs = std::mem::take(&mut self.qs);
            let p = self.phi_prev_base + self.offset(&qs);
            self.qs = qs;
            (p, p - mu * self.l_prev)
        } else {
            (f64::NAN, f64::NAN)
        };
        let dec_tol = |phi: f64| 1e-9 * phi.abs().max(1.0);
        let mut iterations = 0u32;
        let mut solve_time = 0.0;
        let mut improved = false;

        // 1. Local: x in W(x_t), the LQR law about the target.
        let target = std::mem::take(&mut self.target);
        let level_t = self.level_about(x, &target);
        let mut chosen: Option<(StepMode, bool)> = None; // (mode, plan is in `sol`)
        // The cost and the violation of the plan in `sol` and in `cand` once evaluated (the
        // commit below reuses them instead of evaluating the chosen plan again).
        let mut sol_eval = (f64::NAN, f64::NAN);
        let mut cand_eval = (f64::NAN, f64::NAN);
        if level_t <= 1.0 + tol_level {
            self.local_rollout(x, &target, true);
            let (sol, st) = (
                std::mem::take(&mut self.sol),
                std::mem::take(&mut self.sol_states),
            );
            let viol = self.violation(&sol, &st, &target);
            sol_eval = (f64::NAN, viol);
            self.sol = sol;
            self.sol_states = st;
            if viol <= CHECK_TOL {
                self.sol_qs.copy_from_slice(&target);
                chosen = Some((StepMode::Local, true));
            }
        }
        self.target = target;
        if chosen.is_some() {
            // The cost reads the target, which is back in place now.
            let (sol, st, qs) = (
                std::mem::take(&mut self.sol),
                std::mem::take(&mut self.sol_states),
                std::mem::take(&mut self.sol_qs),
            );
            sol_eval.0 = self.cost(&sol, &st, &qs);
            (self.sol, self.sol_states, self.sol_qs) = (sol, st, qs);
        }

        // 2. Warm start: the shifted plan closed by the local law about its steady state.
        let mut cand_ok = false;
        let mut cand_phi = f64::NAN;
        if chosen.is_none() && self.have_plan {
            self.cand[..(h - 1) * m].copy_from_slice(&self.plan[m..]);
            self.cand_qs.copy_from_slice(&self.qs);
            let (cand, mut st) = (
                std::mem::take(&mut self.cand),
                std::mem::take(&mut self.states),
            );
            Self::rollout(&self.a, &self.b, x, &cand[..(h - 1) * m], &mut st[..h * n]);
            let mut cand = cand;
            let mut v = std::mem::take(&mut self.v);
            self.local_law(&st[(h - 1) * n..h * n], &self.cand_qs, &mut v);
            cand[(h - 1) * m..].copy_from_slice(&v);
            {
                // The last stage only: x_N = A x_{N-1} + B v_{N-1}.
                let (done, last) = st.split_at_mut(h * n);
                advance(&self.a, &self.b, &done[(h - 1) * n..], &v, last);
            }
            self.v = v;
            let qs = std::mem::take(&mut self.cand_qs);
            let viol = self.violation(&cand, &st, &qs);
            cand_phi = self.cost(&cand, &st, &qs);
            cand_eval = (cand_phi, viol);
            self.cand_qs = qs;
            self.cand = cand;
            self.states = st;
            cand_ok = viol <= CHECK_TOL;
            let cert = cand_phi <= required + dec_tol(required);
            let at_target = self
                .cand_qs
                .iter()
                .zip(&self.target)
                .all(|(a, b)| (a - b).abs() <= 1e-6);
            if cand_ok && cert && at_target {
                chosen = Some((StepMode::WarmStart, false));
            }
        }

        // 3. Recompute.
        if chosen.is_none() {
            let mut sol_ok = false;
            let mut sol_phi = f64::NAN;
            // A fast solve first; its plan is checked exactly like any other, and solved
            // again at full accuracy when it does not pass.
            for fast in [true, false] {
                let out = self.qp.solve(
                    x,
                    &self.target,
                    self.poly.view(),
                    fast,
                    &mut self.sol,
                    &mut self.sol_qs,
                );
                iterations += out.iterations;
                solve_time += out.solve_time_s;
                if out.solved {
                    let (sol, mut st) = (
                        std::mem::take(&mut self.sol),
                        std::mem::take(&mut self.sol_states),
                    );
                    Self::rollout(&self.a, &self.b, x, &sol, &mut st);
                    let qs = std::mem::take(&mut self.sol_qs);
                    let viol = self.violation(&sol, &st, &qs);
                    sol_ok = viol <= CHECK_TOL;
                    sol_phi = self.cost(&sol, &st, &qs);
                    sol_eval = (sol_phi, viol);
                    self.sol_qs = qs;
                    self.sol = sol;
                    self.sol_states = st;
                }
                if sol_ok {
                    break;
                }
            }
            let cand_cert = cand_ok && cand_phi <= required + dec_tol(required);
            if sol_ok && (!cand_ok || sol_phi <= cand_phi) {
                let cert = self.have_plan && sol_phi <= required + dec_tol(required);
                improved = cand_cert;
                chosen = Some((
                    if cert {
                        StepMode::Recomputed
                    } else {
                        StepMode::Restarted
                    },
                    true,
                ));
            } else if cand_ok {
                chosen = Some((
                    if cand_cert {
                        StepMode::WarmStart
                    } else {
                        StepMode::Restarted
                    },
                    false,
                ));
            }
        }

        let r = &mut self.report;
        r.k = self.k;
        r.solver_iterations = iterations;
        r.solver_time_s = solve_time;
        r.improved = improved;
        r.phi_prev = phi_prev;
        r.mu_l = if self.have_plan {
            mu * self.l_prev
        } else {
            f64::NAN
        };
        r.target.copy_from_slice(&self.target_req);
        r.state_level = level_t;
        match chosen {
            Some((mode, in_sol)) => {
                if in_sol {
                    self.plan.copy_from_slice(&self.sol);
                    self.qs.copy_from_slice(&self.sol_qs);
                    self.report.predicted.copy_from_slice(&self.sol_states);
                } else {
                    self.plan.copy_from_slice(&self.cand);
                    self.qs.copy_from_slice(&self.cand_qs);
                    self.report.predicted.copy_from_slice(&self.states);
                }
                let st = std::mem::take(&mut self.report.predicted);
                let plan = std::mem::take(&mut self.plan);
                let qs = std::mem::take(&mut self.qs);
                let (phi, viol) = if in_sol { sol_eval } else { cand_eval };
                let level_n = self.level_about(&st[h * n..], &qs);
                let mut e = std::mem::take(&mut self.e);
                let l0 = self.stage(x, &qs, &plan[..m], &mut e);
                self.e = e;
                let off = self.offset(&qs);
                self.report.predicted = st;
                let r = &mut self.report;
                r.mode = mode;
                r.control.copy_from_slice(&plan[..m]);
                r.plan.copy_from_slice(&plan);
                r.steady_state.copy_from_slice(&qs);
                r.phi = phi;
                r.decrease = phi_prev - phi;
                // Inside W(x_t) Algorithm 2 applies the local law and asks for no decrease
                // (W is invariant under it); elsewhere the certificate is the decrease.
                r.certificate = mode == StepMode::Local
                    || (self.have_plan && phi <= required + dec_tol(required));
                r.terminal_level = level_n;
                r.violation = viol.max(0.0);
                self.plan = plan;
                self.qs = qs;
                self.have_plan = true;
                self.phi_prev_base = phi - off;
                self.l_prev = l0;
            }
            None => {
                // 4. No feasible plan: brake as hard as the acceleration box allows.
                for i in 0..m {
                    let a = self.spec.a_max[i];
                    self.report.control[i] = (-x[m + i] / self.spec.dt).clamp(-a, a);
                }
                let r = &mut self.report;
                r.mode = StepMode::Failed;
                r.plan.iter_mut().for_each(|v| *v = f64::NAN);
                r.predicted.iter_mut().for_each(|v| *v = f64::NAN);
                r.steady_state.copy_from_slice(&self.qs);
                r.phi = f64::NAN;
                r.decrease = f64::NAN;
                r.certificate = false;
                r.terminal_level = f64::NAN;
                r.violation = f64::NAN;
                self.have_plan = false;
            }
        }
        self.k += 1;
        Ok(&self.report)
    }

    /// Forget the plan and the step counter.
    pub fn reset(&mut self) {
        self.have_plan = false;
        self.phi_prev_base = f64::NAN;
        self.l_prev = f64::NAN;
        self.k = 0;
    }
}
