//! The robot's nonlinear discrete map evaluated in validated arithmetic.
//!
//! [`IntervalMap`] mirrors [`DiscreteMap::step`] operation for operation — forward
//! kinematics, RNEA for the bias `C(q, qd) qd + g(q)`, viscous damping, CRBA for `M(q)`,
//! the mimic reduction `G'(.)G`, then `qdd = M^-1 (tau - bias - D qd)` by Gaussian
//! elimination whose pivots are checked to stay positive, and classical RK4 with the
//! same substep count and step `h = dt / substeps` — on any [`Scalar`]: on [`Interval`]s
//! it encloses the map over a box of states, on [`Dual`]s it also encloses the Jacobian.
//!
//! What is enclosed is the map in exact arithmetic with the model's constants (link
//! poses, inertias, `h`) as the `f64` values the point map uses; the point map's own
//! rounding errors (about `1e-16` relative) are not part of it. Coulomb friction (the
//! smoothed `tanh`) is not enclosed: a map with nonzero friction is refused.

#![allow(clippy::needless_range_loop)] // dense small-matrix kernels read clearer indexed

use nalgebra::{DMatrix, Matrix3, Vector3};

use crate::dynamics::check_len;
use crate::error::ModelError;
use crate::interval::{Dual, Interval, Scalar};
use crate::linearize::DiscreteMap;
use crate::parameters::Parameters;
use crate::robot::Robot;
use crate::spatial::{Inertia, Pose, skew};
use crate::workspace::DynamicsWorkspace;

type V3<T> = [T; 3];
type M3<T> = [[T; 3]; 3];

#[inline]
fn vadd<T: Scalar>(a: &V3<T>, b: &V3<T>) -> V3<T> {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

#[inline]
fn vsub<T: Scalar>(a: &V3<T>, b: &V3<T>) -> V3<T> {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
fn cross<T: Scalar>(a: &V3<T>, b: &V3<T>) -> V3<T> {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline]
fn dot<T: Scalar>(a: &V3<T>, b: &V3<T>) -> T {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
fn mv<T: Scalar>(m: &M3<T>, v: &V3<T>) -> V3<T> {
    [dot(&m[0], v), dot(&m[1], v), dot(&m[2], v)]
}

#[inline]
fn mtv<T: Scalar>(m: &M3<T>, v: &V3<T>) -> V3<T> {
    std::array::from_fn(|j| m[0][j] * v[0] + m[1][j] * v[1] + m[2][j] * v[2])
}

#[inline]
fn mm<T: Scalar>(a: &M3<T>, b: &M3<T>) -> M3<T> {
    std::array::from_fn(|i| {
        std::array::from_fn(|j| a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j])
    })
}

#[inline]
fn mmt<T: Scalar>(a: &M3<T>, b: &M3<T>) -> M3<T> {
    // a * b'
    std::array::from_fn(|i| std::array::from_fn(|j| dot(&a[i], &b[j])))
}

#[inline]
fn madd<T: Scalar>(a: &M3<T>, b: &M3<T>) -> M3<T> {
    std::array::from_fn(|i| std::array::from_fn(|j| a[i][j] + b[i][j]))
}

#[inline]
fn msub<T: Scalar>(a: &M3<T>, b: &M3<T>) -> M3<T> {
    std::array::from_fn(|i| std::array::from_fn(|j| a[i][j] - b[i][j]))
}

#[inline]
fn vskew<T: Scalar>(a: &V3<T>) -> M3<T> {
    let z = T::cst(0.0);
    [[z, -a[2], a[1]], [a[2], z, -a[0]], [-a[1], a[0], z]]
}

/// Constant matrix times variable vector.
#[inline]
fn cmv<T: Scalar>(c: &Matrix3<f64>, v: &V3<T>) -> V3<T> {
    std::array::from_fn(|i| v[0].scale(c[(i, 0)]) + v[1].scale(c[(i, 1)]) + v[2].scale(c[(i, 2)]))
}

/// Constant matrix times variable matrix.
#[inline]
fn cmm<T: Scalar>(c: &Matrix3<f64>, m: &M3<T>) -> M3<T> {
    std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            m[0][j].scale(c[(i, 0)]) + m[1][j].scale(c[(i, 1)]) + m[2][j].scale(c[(i, 2)])
        })
    })
}

fn cvec<T: Scalar>(v: &Vector3<f64>) -> V3<T> {
    [T::cst(v.x), T::cst(v.y), T::cst(v.z)]
}

fn cmat<T: Scalar>(m: &Matrix3<f64>) -> M3<T> {
    std::array::from_fn(|i| std::array::from_fn(|j| T::cst(m[(i, j)])))
}

fn zero3<T: Scalar>() -> V3<T> {
    [T::cst(0.0); 3]
}

#[derive(Clone, Copy)]
struct XPose<T> {
    r: M3<T>,
    t: V3<T>,
}

#[derive(Clone, Copy)]
struct XMotion<T> {
    w: V3<T>,
    v: V3<T>,
}

#[derive(Clone, Copy)]
struct XForce<T> {
    n: V3<T>,
    f: V3<T>,
}

#[derive(Clone, Copy)]
struct XInertia<T> {
    m: T,
    h: V3<T>,
    i: M3<T>,
}

impl<T: Scalar> XPose<T> {
    fn inv_act_motion(&self, m: &XMotion<T>) -> XMotion<T> {
        XMotion {
            w: mtv(&self.r, &m.w),
            v: mtv(&self.r, &vsub(&m.v, &cross(&self.t, &m.w))),
        }
    }
    fn act_force(&self, f: &XForce<T>) -> XForce<T> {
        let lin = mv(&self.r, &f.f);
        XForce {
            n: vadd(&mv(&self.r, &f.n), &cross(&self.t, &lin)),
            f: lin,
        }
    }
    fn act_inertia(&self, i: &XInertia<T>) -> XInertia<T> {
        let rh = mv(&self.r, &i.h);
        let st = vskew(&self.t);
        let srh = vskew(&rh);
        let rir = mmt(&mm(&self.r, &i.i), &self.r);
        let stst = mm(&st, &st);
        let stst_m: M3<T> = std::array::from_fn(|a| std::array::from_fn(|b| stst[a][b] * i.m));
        XInertia {
            m: i.m,
            h: vadd(&rh, &[self.t[0] * i.m, self.t[1] * i.m, self.t[2] * i.m]),
            i: msub(&msub(&msub(&rir, &mm(&srh, &st)), &mm(&st, &srh)), &stst_m),
        }
    }
}

impl<T: Scalar> XMotion<T> {
    fn add(&self, o: &XMotion<T>) -> XMotion<T> {
        XMotion {
            w: vadd(&self.w, &o.w),
            v: vadd(&self.v, &o.v),
        }
    }
    fn cross_motion(&self, m: &XMotion<T>) -> XMotion<T> {
        XMotion {
            w: cross(&self.w, &m.w),
            v: vadd(&cross(&self.w, &m.v), &cross(&self.v, &m.w)),
        }
    }
    fn cross_force(&self, f: &XForce<T>) -> XForce<T> {
        XForce {
            n: vadd(&cross(&self.w, &f.n), &cross(&self.v, &f.f)),
            f: cross(&self.w, &f.f),
        }
    }
}

impl<T: Scalar> XForce<T> {
    fn add(&self, o: &XForce<T>) -> XForce<T> {
        XForce {
            n: vadd(&self.n, &o.n),
            f: vadd(&self.f, &o.f),
        }
    }
}

/// Constant inertia times a variable motion.
fn inertia_mul<T: Scalar>(i: &Inertia, v: &XMotion<T>) -> XForce<T> {
    let h = cvec::<T>(&i.first_moment);
    XForce {
        n: vadd(&cmv(&i.rotational, &v.w), &cross(&h, &v.v)),
        f: vsub(
            &[
                v.v[0].scale(i.mass),
                v.v[1].scale(i.mass),
                v.v[2].scale(i.mass),
            ],
            &cross(&h, &v.w),
        ),
    }
}

/// Variable inertia times a constant motion subspace `s`.
fn xinertia_mul_const<T: Scalar>(
    i: &XInertia<T>,
    s_w: &Vector3<f64>,
    s_v: &Vector3<f64>,
) -> XForce<T> {
    let sw = cvec::<T>(s_w);
    let sv = cvec::<T>(s_v);
    XForce {
        n: vadd(&mv(&i.i, &sw), &cross(&i.h, &sv)),
        f: vsub(&[i.m * sv[0], i.m * sv[1], i.m * sv[2]], &cross(&i.h, &sw)),
    }
}

/// One moving body, as the interval evaluation needs it.
#[derive(Clone, Debug)]
struct IBody {
    parent: Option<usize>,
    revolute: bool,
    axis: Vector3<f64>,
    axis_skew: Matrix3<f64>,
    axis_skew2: Matrix3<f64>,
    r0: Matrix3<f64>,
    t0: Vector3<f64>,
    dof: usize,
    multiplier: f64,
    offset: f64,
    damping: f64,
    inertia: Inertia,
}

impl IBody {
    fn s(&self) -> (Vector3<f64>, Vector3<f64>) {
        if self.revolute {
            (self.axis, Vector3::zeros())
        } else {
            (Vector3::zeros(), self.axis)
        }
    }
}

/// Which input offset `tau = u + offset` to integrate with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GravityOffset {
    /// The point map's `f64` offset `g(q*)` exactly (the implemented map).
    Implementation,
    /// An interval containing both the point map's offset and the exact gravity torque at
    /// `q*` (for which `x = 0, u = 0` is an exact equilibrium).
    Enclosing,
}

/// The closed-loop map and its Jacobian enclosed over a box (see
/// [`IntervalMap::closed_loop_enclosure`]).
#[derive(Clone, Debug, PartialEq)]
pub struct ClosedLoopEnclosure {
    /// Enclosure of `g(x)` over the box, per component.
    pub value: Vec<Interval>,
    /// Enclosure of `dg/dx` over the box, column-major `n x n` (`jac[i + j n] = dg_i/dx_j`).
    pub jacobian: Vec<Interval>,
}

/// The robot's discrete map `x+ = f_h(x, u)` in validated (interval) arithmetic; see the
/// module documentation.
#[derive(Clone, Debug)]
pub struct IntervalMap {
    bodies: Vec<IBody>,
    dof: usize,
    gravity: Vector3<f64>,
    q_target: Vec<f64>,
    offset_impl: Vec<Interval>,
    offset_enclosing: Vec<Interval>,
    dt: f64,
    substeps: usize,
}

impl IntervalMap {
    /// The interval version of `map` (same robot, parameters, target, offset, `dt`,
    /// substeps). Refuses a map with nonzero Coulomb friction (not enclosed) and one whose
    /// parameters make `q*` no equilibrium of the offset (e.g. after
    /// [`DiscreteMap::set_parameters`] with other masses).
    pub fn new(map: &DiscreteMap) -> Result<Self, ModelError> {
        let robot: &Robot = map.robot();
        let params: &Parameters = map.parameters();
        let n = robot.dof();
        if 2 * n > crate::interval::DUAL_CAPACITY {
            return Err(ModelError::Numerical {
                what: "IntervalMap::new",
                fault: format!(
                    "state dimension {} exceeds the dual-number capacity {}",
                    2 * n,
                    crate::interval::DUAL_CAPACITY
                ),
            });
        }
        let nb = robot.bodies.len();
        if let Some((b, f)) = (0..nb)
            .map(|b| (b, params.friction.get(b).copied().unwrap_or(0.0)))
            .find(|(_, f)| *f != 0.0)
        {
            return Err(ModelError::Numerical {
                what: "IntervalMap::new",
                fault: format!(
                    "body {b} has Coulomb friction {f}: the smoothed tanh friction is not \
                     enclosed, so no interval map (set friction to 0)"
                ),
            });
        }
        let mut ws = DynamicsWorkspace::new(robot);
        robot.prepare(params, map.q_target(), &mut ws)?;
        let bodies: Vec<IBody> = robot
            .bodies
            .iter()
            .enumerate()
            .map(|(b, body)| {
                let k = skew(&body.axis);
                let p: Pose = body.parent_from_joint;
                IBody {
                    parent: body.parent,
                    revolute: body.revolute,
                    axis: body.axis,
                    axis_skew: k,
                    axis_skew2: k * k,
                    r0: p.rotation,
                    t0: p.translation,
                    dof: body.dof,
                    multiplier: body.multiplier,
                    offset: body.offset,
                    damping: params.damping.get(b).copied().unwrap_or(0.0),
                    inertia: ws.inertia.get(b).copied().unwrap_or(Inertia::ZERO),
                }
            })
            .collect();
        let offset_impl: Vec<Interval> = map
            .tau_gravity()
            .iter()
            .map(|g| Interval::point(*g))
            .collect();
        let mut out = IntervalMap {
            bodies,
            dof: n,
            gravity: params.gravity,
            q_target: map.q_target().to_vec(),
            offset_enclosing: offset_impl.clone(),
            offset_impl,
            dt: map.dt(),
            substeps: map.substeps(),
        };
        // The exact gravity torque at q*: the bias at (q*, 0) in interval arithmetic.
        let q: Vec<Interval> = out.q_target.iter().map(|v| Interval::point(*v)).collect();
        let zero = vec![Interval::ZERO; n];
        let mut g = vec![Interval::ZERO; n];
        out.bias(&q, &zero, &mut g);
        for ((e, gi), fp) in out
            .offset_enclosing
            .iter_mut()
            .zip(&g)
            .zip(map.tau_gravity())
        {
            let scale = 1.0 + fp.abs();
            if !(gi.is_finite()
                && gi.width() <= 1e-9 * scale
                && gi.contains_near(*fp, 1e-9 * scale))
            {
                return Err(ModelError::Numerical {
                    what: "IntervalMap::new",
                    fault: format!(
                        "the map's offset g(q*) = {fp} is not the gravity torque [{:e}, {:e}] \
                         of its parameters: x = 0 is no equilibrium",
                        gi.lo(),
                        gi.hi()
                    ),
                });
            }
            *e = e.hull(gi);
        }
        Ok(out)
    }

    /// State dimension `2 * dof`.
    pub fn state_dim(&self) -> usize {
        2 * self.dof
    }

    /// Input dimension `dof`.
    pub fn input_dim(&self) -> usize {
        self.dof
    }

    /// RK4 substeps per sample (as the point map).
    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// The offset intervals of `which`.
    pub fn offset(&self, which: GravityOffset) -> &[Interval] {
        match which {
            GravityOffset::Implementation => &self.offset_impl,
            GravityOffset::Enclosing => &self.offset_enclosing,
        }
    }

    /// Bias `C(q, qd) qd + g(q)` (RNEA with `qdd = 0`) into `out` (reduced).
    fn bias<T: Scalar>(&self, q: &[T], qd: &[T], out: &mut [T]) {
        let poses = self.kinematics(q);
        let nb = self.bodies.len();
        let a0 = XMotion {
            w: zero3::<T>(),
            v: cvec::<T>(&(-self.gravity)),
        };
        let zero_m = XMotion {
            w: zero3::<T>(),
            v: zero3::<T>(),
        };
        let mut v: Vec<XMotion<T>> = Vec::with_capacity(nb);
        let mut a: Vec<XMotion<T>> = Vec::with_capacity(nb);
        let mut f: Vec<XForce<T>> = Vec::with_capacity(nb);
        for (b, body) in self.bodies.iter().enumerate() {
            let x = &poses[b];
            let (sw, sv) = body.s();
            let qdb = qd
                .get(body.dof)
                .copied()
                .unwrap_or(T::cst(0.0))
                .scale(body.multiplier);
            let vj = XMotion {
                w: [qdb.scale(sw.x), qdb.scale(sw.y), qdb.scale(sw.z)],
                v: [qdb.scale(sv.x), qdb.scale(sv.y), qdb.scale(sv.z)],
            };
            let (vp, ap) = match body.parent {
                Some(p) => (v[p], a[p]),
                None => (zero_m, a0),
            };
            let vb = x.inv_act_motion(&vp).add(&vj);
            let ab = x.inv_act_motion(&ap).add(&vb.cross_motion(&vj));
            let fb = inertia_mul(&body.inertia, &ab)
                .add(&vb.cross_force(&inertia_mul(&body.inertia, &vb)));
            v.push(vb);
            a.push(ab);
            f.push(fb);
        }
        out.iter_mut().for_each(|o| *o = T::cst(0.0));
        for (b, body) in self.bodies.iter().enumerate().rev() {
            let (sw, sv) = body.s();
            let fb = f[b];
            let tau_b = dot(&cvec::<T>(&sw), &fb.n) + dot(&cvec::<T>(&sv), &fb.f);
            if let Some(o) = out.get_mut(body.dof) {
                *o = *o + tau_b.scale(body.multiplier);
            }
            if let Some(p) = body.parent {
                let fp = poses[b].act_force(&fb);
                f[p] = f[p].add(&fp);
            }
        }
    }

    fn kinematics<T: Scalar>(&self, q: &[T]) -> Vec<XPose<T>> {
        self.bodies
            .iter()
            .map(|body| {
                let qb = q
                    .get(body.dof)
                    .copied()
                    .unwrap_or(T::cst(0.0))
                    .scale(body.multiplier)
                    + T::cst(body.offset);
                if body.revolute {
                    let (s, c) = qb.sin_cos();
                    let omc = T::cst(1.0) - c;
                    let rj: M3<T> = std::array::from_fn(|i| {
                        std::array::from_fn(|j| {
                            let id = if i == j { 1.0 } else { 0.0 };
                            T::cst(id)
                                + s.scale(body.axis_skew[(i, j)])
                                + omc.scale(body.axis_skew2[(i, j)])
                        })
                    });
                    XPose {
                        r: cmm(&body.r0, &rj),
                        t: cvec::<T>(&body.t0),
                    }
                } else {
                    let t: V3<T> = [
                        qb.scale(body.axis.x),
                        qb.scale(body.axis.y),
                        qb.scale(body.axis.z),
                    ];
                    XPose {
                        r: cmat::<T>(&body.r0),
                        t: vadd(&cmv(&body.r0, &t), &cvec::<T>(&body.t0)),
                    }
                }
            })
            .collect()
    }

    /// Reduced mass matrix `G' M_full(q) G` (CRBA), row-major `dof x dof`.
    fn mass<T: Scalar>(&self, q: &[T]) -> Vec<T> {
        let poses = self.kinematics(q);
        let nb = self.bodies.len();
        let mut comp: Vec<XInertia<T>> = self
            .bodies
            .iter()
            .map(|b| XInertia {
                m: T::cst(b.inertia.mass),
                h: cvec::<T>(&b.inertia.first_moment),
                i: cmat::<T>(&b.inertia.rotational),
            })
            .collect();
        for b in (0..nb).rev() {
            if let Some(p) = self.bodies[b].parent {
                let moved = poses[b].act_inertia(&comp[b]);
                comp[p] = XInertia {
                    m: comp[p].m + moved.m,
                    h: vadd(&comp[p].h, &moved.h),
                    i: madd(&comp[p].i, &moved.i),
                };
            }
        }
        let mut m_full = vec![T::cst(0.0); nb * nb];
        for b in 0..nb {
            let (sw, sv) = self.bodies[b].s();
            let mut f = xinertia_mul_const(&comp[b], &sw, &sv);
            m_full[b * nb + b] = dot(&cvec::<T>(&sw), &f.n) + dot(&cvec::<T>(&sv), &f.f);
            let mut j = b;
            while let Some(p) = self.bodies[j].parent {
                f = poses[j].act_force(&f);
                j = p;
                let (pw, pv) = self.bodies[j].s();
                let val = dot(&cvec::<T>(&pw), &f.n) + dot(&cvec::<T>(&pv), &f.f);
                m_full[j * nb + b] = val;
                m_full[b * nb + j] = val;
            }
        }
        let n = self.dof;
        let mut m = vec![T::cst(0.0); n * n];
        for (i, bi) in self.bodies.iter().enumerate() {
            for (j, bj) in self.bodies.iter().enumerate() {
                let v = m_full[i * nb + j].scale(bi.multiplier * bj.multiplier);
                if let Some(o) = m.get_mut(bi.dof * n + bj.dof) {
                    *o = *o + v;
                }
            }
        }
        m
    }

    /// `qdd = M(q)^-1 (tau - bias(q, qd) - D qd)`.
    fn forward_dynamics<T: Scalar>(
        &self,
        q: &[T],
        qd: &[T],
        tau: &[T],
        qdd: &mut [T],
    ) -> Result<(), ModelError> {
        let n = self.dof;
        self.bias(q, qd, qdd);
        for (o, t) in qdd.iter_mut().zip(tau) {
            *o = *t - *o;
        }
        for body in &self.bodies {
            if body.damping != 0.0 {
                let qdb = qd
                    .get(body.dof)
                    .copied()
                    .unwrap_or(T::cst(0.0))
                    .scale(body.multiplier);
                if let Some(o) = qdd.get_mut(body.dof) {
                    *o = *o - qdb.scale(body.damping).scale(body.multiplier);
                }
            }
        }
        let mut m = self.mass(q);
        // Gaussian elimination without pivoting (M is symmetric positive definite); every
        // pivot interval must be certainly positive.
        for k in 0..n {
            let piv = m[k * n + k];
            if piv.value().lo() <= 0.0 {
                return Err(ModelError::Numerical {
                    what: "interval forward dynamics",
                    fault: format!(
                        "mass-matrix pivot {k} encloses [{:e}, {:e}], not certainly positive",
                        piv.value().lo(),
                        piv.value().hi()
                    ),
                });
            }
            for i in k + 1..n {
                let l = m[i * n + k].try_div(piv)?;
                for j in k + 1..n {
                    m[i * n + j] = m[i * n + j] - l * m[k * n + j];
                }
                qdd[i] = qdd[i] - l * qdd[k];
            }
        }
        for k in (0..n).rev() {
            let mut s = qdd[k];
            for j in k + 1..n {
                s = s - m[k * n + j] * qdd[j];
            }
            qdd[k] = s.try_div(m[k * n + k])?;
        }
        Ok(())
    }

    fn derivative<T: Scalar>(&self, x: &[T], tau: &[T], out: &mut [T]) -> Result<(), ModelError> {
        let n = self.dof;
        let q: Vec<T> = (0..n).map(|i| x[i] + T::cst(self.q_target[i])).collect();
        out[..n].copy_from_slice(&x[n..]);
        let (qd, rest) = (&x[n..], &mut out[n..]);
        self.forward_dynamics(&q, qd, tau, rest)
    }

    /// `x_next = f_h(x, u)` with input offset `which`, on any [`Scalar`] (RK4, the point
    /// map's substeps).
    pub fn step_generic<T: Scalar>(
        &self,
        x: &[T],
        u: &[T],
        which: GravityOffset,
        x_next: &mut [T],
    ) -> Result<(), ModelError> {
        let n = self.dof;
        check_len("x", 2 * n, x.len())?;
        check_len("u", n, u.len())?;
        check_len("x_next", 2 * n, x_next.len())?;
        let tau: Vec<T> = u
            .iter()
            .zip(self.offset(which))
            .map(|(ui, g)| *ui + T::from_interval(*g))
            .collect();
        x_next.copy_from_slice(x);
        let h = self.dt / self.substeps as f64;
        let hi = Interval::point(h);
        let half_h = hi.scale(0.5);
        let sixth_h = hi.checked_div(Interval::point(6.0))?;
        let (th, tsix) = (T::from_interval(half_h), T::from_interval(sixth_h));
        let th_full = T::from_interval(hi);
        let mut k: [Vec<T>; 4] = std::array::from_fn(|_| vec![T::cst(0.0); 2 * n]);
        let mut stage = vec![T::cst(0.0); 2 * n];
        for _ in 0..self.substeps {
            self.derivative(x_next, &tau, &mut k[0])?;
            // Stage j + 1 is evaluated at x + c_j h k_j, with c = 1/2, 1/2, 1.
            for (j, c) in [th, th, th_full].into_iter().enumerate() {
                for i in 0..2 * n {
                    stage[i] = x_next[i] + c * k[j][i];
                }
                self.derivative(&stage, &tau, &mut k[j + 1])?;
            }
            for i in 0..2 * n {
                let sum = k[0][i] + k[1][i].scale(2.0) + k[2][i].scale(2.0) + k[3][i];
                x_next[i] = x_next[i] + tsix * sum;
            }
        }
        Ok(())
    }

    /// Enclosure of `f_h` over the box `x in [lo, hi]`, `u` given as intervals.
    pub fn step_box(
        &self,
        x: &[Interval],
        u: &[Interval],
        which: GravityOffset,
        x_next: &mut [Interval],
    ) -> Result<(), ModelError> {
        self.step_generic(x, u, which, x_next)
    }

    /// The closed loop `g(x) = f_h(x, -K x)` (offset [`GravityOffset::Enclosing`]) and its
    /// Jacobian enclosed over the box `lo <= x <= hi` (`K` is `dof x 2 dof`).
    pub fn closed_loop_enclosure(
        &self,
        lo: &[f64],
        hi: &[f64],
        k: &DMatrix<f64>,
    ) -> Result<ClosedLoopEnclosure, ModelError> {
        let n = 2 * self.dof;
        check_len("box lower corner", n, lo.len())?;
        check_len("box upper corner", n, hi.len())?;
        check_len("gain rows", self.dof, k.nrows())?;
        check_len("gain columns", n, k.ncols())?;
        let x: Vec<Dual> = (0..n)
            .map(|j| Dual::variable(Interval::new(lo[j], hi[j])?, j, n))
            .collect::<Result<_, _>>()?;
        let u: Vec<Dual> = (0..self.dof)
            .map(|r| {
                (0..n).fold(Dual::constant(Interval::ZERO), |acc, j| {
                    acc + x[j].scale(-k[(r, j)])
                })
            })
            .collect();
        let mut out = vec![Dual::constant(Interval::ZERO); n];
        self.step_generic(&x, &u, GravityOffset::Enclosing, &mut out)?;
        let value: Vec<Interval> = out.iter().map(|d| d.val()).collect();
        let mut jacobian = vec![Interval::ZERO; n * n];
        for (i, d) in out.iter().enumerate() {
            for j in 0..n {
                jacobian[i + j * n] = d.tangent_at(j);
            }
        }
        if value.iter().chain(&jacobian).any(|v| !v.is_finite()) {
            return Err(ModelError::Numerical {
                what: "IntervalMap::closed_loop_enclosure",
                fault: "the enclosure is unbounded (box too large)".into(),
            });
        }
        Ok(ClosedLoopEnclosure { value, jacobian })
    }
}
