//! Rigid-body dynamics on a [`Robot`]: forward kinematics, RNEA, CRBA, gravity,
//! Coriolis, friction and forward dynamics, allocation-free on a
//! [`DynamicsWorkspace`].
//!
//! The algorithms run on the *full* tree (one coordinate per moving body,
//! mimic followers included) and are reduced onto the independent coordinates
//! by the constant mimic Jacobian `G` (`q_full = G q + offset`):
//! `tau = G' tau_full`, `M = G' M_full G`. Velocities are body-frame spatial
//! vectors (Featherstone, *Rigid Body Dynamics Algorithms*, ch. 5-6).

use nalgebra::{DMatrix, Isometry3};

use crate::cholesky;
use crate::error::ModelError;
use crate::joint::{JointKind, joint_motion};
use crate::parameters::Parameters;
use crate::robot::Robot;
use crate::spatial::{Force, Motion, Pose};
use crate::workspace::DynamicsWorkspace;

pub(crate) fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), ModelError> {
    if expected == got {
        Ok(())
    } else {
        Err(ModelError::Dimension {
            what,
            expected,
            got,
        })
    }
}

pub(crate) fn check_square(
    what: &'static str,
    n: usize,
    m: &DMatrix<f64>,
) -> Result<(), ModelError> {
    check_len(what, n, m.nrows())?;
    check_len(what, n, m.ncols())
}

/// Which terms of `tau = M(q) qdd + C(q, qd) qd + g(q)` one RNEA pass keeps, and the
/// name its output is checked under.
#[derive(Clone, Copy)]
struct RneaTerms<'a> {
    qd: Option<&'a [f64]>,
    qdd: Option<&'a [f64]>,
    gravity: bool,
    output: &'static str,
}

/// The motion subspace of a body's joint, in its body frame.
#[inline]
pub(crate) fn subspace(revolute: bool, axis: &nalgebra::Vector3<f64>) -> Motion {
    if revolute {
        Motion {
            angular: *axis,
            linear: nalgebra::Vector3::zeros(),
        }
    } else {
        Motion {
            angular: nalgebra::Vector3::zeros(),
            linear: *axis,
        }
    }
}

impl Robot {
    /// Expands reduced coordinates into `ws.q_full` and computes link poses and
    /// the parameter-dependent body inertias.
    pub(crate) fn prepare(
        &self,
        params: &Parameters,
        q: &[f64],
        ws: &mut DynamicsWorkspace,
    ) -> Result<(), ModelError> {
        ws.check(self)?;
        params.check(self)?;
        check_len("q", self.dof(), q.len())?;
        self.kinematics(q, ws);
        // Effective inertias.
        ws.inertia
            .iter_mut()
            .for_each(|i| *i = crate::spatial::Inertia::ZERO);
        for term in &self.inertia_terms {
            if let Some(i) = ws.inertia.get_mut(term.body) {
                *i = i.add(&term.inertia.scale(params.link_mass_scale(term.link)));
            }
        }
        if let Some(p) = &params.payload
            && let Some(placement) = self.placement(p.link)
            && let Some(b) = placement.body
            && let Some(i) = ws.inertia.get_mut(b)
        {
            *i = i.add(&placement.body_from_link.act_inertia(&p.spatial()));
        }
        Ok(())
    }

    /// Full coordinates and poses only (no parameters).
    pub(crate) fn kinematics(&self, q: &[f64], ws: &mut DynamicsWorkspace) {
        for (b, body) in self.bodies.iter().enumerate() {
            let qb = body.multiplier * q.get(body.dof).copied().unwrap_or(0.0) + body.offset;
            let kind = if body.revolute {
                JointKind::Revolute
            } else {
                JointKind::Prismatic
            };
            let x = body
                .parent_from_joint
                .compose(&joint_motion(kind, &body.axis, qb));
            let world = match body.parent.and_then(|p| ws.world_from_body.get(p)) {
                Some(wp) => wp.compose(&x),
                None => x,
            };
            if let (Some(qf), Some(pb), Some(wb)) = (
                ws.q_full.get_mut(b),
                ws.parent_from_body.get_mut(b),
                ws.world_from_body.get_mut(b),
            ) {
                *qf = qb;
                *pb = x;
                *wb = world;
            }
        }
    }

    /// `out_full = G v` (velocity-like expansion, no offset).
    pub(crate) fn expand(&self, v: &[f64], out_full: &mut [f64]) {
        for (body, o) in self.bodies.iter().zip(out_full.iter_mut()) {
            *o = body.multiplier * v.get(body.dof).copied().unwrap_or(0.0);
        }
    }

    /// `out = G' v_full` (effort-like reduction).
    pub(crate) fn reduce(&self, v_full: &[f64], out: &mut [f64]) {
        out.iter_mut().for_each(|o| *o = 0.0);
        for (body, &v) in self.bodies.iter().zip(v_full) {
            if let Some(o) = out.get_mut(body.dof) {
                *o += body.multiplier * v;
            }
        }
    }

    /// `out = G' m_full G`.
    pub(crate) fn reduce_matrix(&self, m_full: &DMatrix<f64>, out: &mut DMatrix<f64>) {
        out.fill(0.0);
        for (i, bi) in self.bodies.iter().enumerate() {
            for (j, bj) in self.bodies.iter().enumerate() {
                let v = bi.multiplier * bj.multiplier * m_full[(i, j)];
                out[(bi.dof, bj.dof)] += v;
            }
        }
    }

    /// RNEA on the full tree from `ws.qd_full`, `ws.qdd_full` into `ws.tau_full`.
    /// `with_gravity` adds `g(q)`. Requires [`Robot::prepare`].
    pub(crate) fn rnea_full(
        &self,
        params: &Parameters,
        with_gravity: bool,
        ws: &mut DynamicsWorkspace,
    ) {
        let a0 = Motion {
            angular: nalgebra::Vector3::zeros(),
            linear: if with_gravity {
                -params.gravity
            } else {
                nalgebra::Vector3::zeros()
            },
        };
        for (b, body) in self.bodies.iter().enumerate() {
            let x = ws.parent_from_body[b];
            let s = subspace(body.revolute, &body.axis);
            let (vp, ap) = match body.parent {
                Some(p) => (ws.v[p], ws.a[p]),
                None => (Motion::ZERO, a0),
            };
            let vj = s.scale(ws.qd_full[b]);
            let v = x.inv_act_motion(&vp).add(&vj);
            let a = x
                .inv_act_motion(&ap)
                .add(&s.scale(ws.qdd_full[b]))
                .add(&v.cross_motion(&vj));
            let inertia = ws.inertia[b];
            let f = inertia
                .mul_motion(&a)
                .add(&v.cross_force(&inertia.mul_motion(&v)));
            ws.v[b] = v;
            ws.a[b] = a;
            ws.f[b] = f;
        }
        for (b, body) in self.bodies.iter().enumerate().rev() {
            let s = subspace(body.revolute, &body.axis);
            let f = ws.f[b];
            ws.tau_full[b] = s.dot(&f);
            if let Some(p) = body.parent {
                let fp = ws.parent_from_body[b].act_force(&f);
                ws.f[p] = ws.f[p].add(&fp);
            }
        }
    }

    /// CRBA on the full tree into `ws.m_full`. Requires [`Robot::prepare`].
    pub(crate) fn crba_full(&self, ws: &mut DynamicsWorkspace) {
        ws.composite.copy_from_slice(&ws.inertia);
        for (b, body) in self.bodies.iter().enumerate().rev() {
            if let Some(p) = body.parent {
                let moved = ws.parent_from_body[b].act_inertia(&ws.composite[b]);
                ws.composite[p] = ws.composite[p].add(&moved);
            }
        }
        ws.m_full.fill(0.0);
        for (b, body) in self.bodies.iter().enumerate() {
            let s = subspace(body.revolute, &body.axis);
            let mut f: Force = ws.composite[b].mul_motion(&s);
            ws.m_full[(b, b)] = s.dot(&f);
            let mut j = b;
            while let Some(p) = self.bodies[j].parent {
                f = ws.parent_from_body[j].act_force(&f);
                j = p;
                let sj = subspace(self.bodies[j].revolute, &self.bodies[j].axis);
                let v = sj.dot(&f);
                ws.m_full[(j, b)] = v;
                ws.m_full[(b, j)] = v;
            }
        }
    }

    /// Inverse dynamics (RNEA): `tau = M(q) qdd + C(q, qd) qd + g(q)`; friction
    /// and damping are not included (see [`Robot::friction_torque`]).
    pub fn rnea(
        &self,
        params: &Parameters,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        ws: &mut DynamicsWorkspace,
        tau: &mut [f64],
    ) -> Result<(), ModelError> {
        let terms = RneaTerms {
            qd: Some(qd),
            qdd: Some(qdd),
            gravity: true,
            output: "tau",
        };
        self.rnea_terms(params, q, terms, ws, tau)
    }

    /// Joint-space mass matrix `M(q)` (CRBA) into `m` (`dof x dof`).
    pub fn mass_matrix(
        &self,
        params: &Parameters,
        q: &[f64],
        ws: &mut DynamicsWorkspace,
        m: &mut DMatrix<f64>,
    ) -> Result<(), ModelError> {
        self.prepare(params, q, ws)?;
        check_square("mass matrix output", self.dof(), m)?;
        self.crba_full(ws);
        self.reduce_matrix(&ws.m_full, m);
        Ok(())
    }

    /// Gravity torque `g(q)` (the effort that holds the robot still).
    pub fn gravity_torque(
        &self,
        params: &Parameters,
        q: &[f64],
        ws: &mut DynamicsWorkspace,
        g: &mut [f64],
    ) -> Result<(), ModelError> {
        let terms = RneaTerms {
            qd: None,
            qdd: None,
            gravity: true,
            output: "gravity output",
        };
        self.rnea_terms(params, q, terms, ws, g)
    }

    /// Coriolis and centrifugal effort `C(q, qd) qd`.
    pub fn coriolis_torque(
        &self,
        params: &Parameters,
        q: &[f64],
        qd: &[f64],
        ws: &mut DynamicsWorkspace,
        c: &mut [f64],
    ) -> Result<(), ModelError> {
        let terms = RneaTerms {
            qd: Some(qd),
            qdd: None,
            gravity: false,
            output: "coriolis output",
        };
        self.rnea_terms(params, q, terms, ws, c)
    }

    /// Nonlinear effects `C(q, qd) qd + g(q)`.
    pub fn bias_torque(
        &self,
        params: &Parameters,
        q: &[f64],
        qd: &[f64],
        ws: &mut DynamicsWorkspace,
        out: &mut [f64],
    ) -> Result<(), ModelError> {
        let terms = RneaTerms {
            qd: Some(qd),
            qdd: None,
            gravity: true,
            output: "bias output",
        };
        self.rnea_terms(params, q, terms, ws, out)
    }

    /// The RNEA at `q` with the terms `terms` keeps (a velocity or acceleration that is
    /// `None` is zero), into `out`: the four public torques above are its settings, so
    /// their checks and the walk are written once.
    fn rnea_terms(
        &self,
        params: &Parameters,
        q: &[f64],
        terms: RneaTerms<'_>,
        ws: &mut DynamicsWorkspace,
        out: &mut [f64],
    ) -> Result<(), ModelError> {
        self.prepare(params, q, ws)?;
        for (what, v) in [("qd", terms.qd), ("qdd", terms.qdd)] {
            if let Some(v) = v {
                check_len(what, self.dof(), v.len())?;
            }
        }
        check_len(terms.output, self.dof(), out.len())?;
        for (v, full) in [(terms.qd, &mut ws.qd_full), (terms.qdd, &mut ws.qdd_full)] {
            match v {
                Some(v) => self.expand(v, full),
                None => full.fill(0.0),
            }
        }
        self.rnea_full(params, terms.gravity, ws);
        self.reduce(&ws.tau_full, out);
        Ok(())
    }

    /// Joint friction `f(qd) = G' (damping qd_j + friction tanh(qd_j / v_f))` over
    /// all moving joints `j` (mimic followers included), `v_f` =
    /// [`Parameters::friction_velocity`]. It opposes motion: the forward dynamics
    /// subtract it.
    pub fn friction_torque(
        &self,
        params: &Parameters,
        qd: &[f64],
        out: &mut [f64],
    ) -> Result<(), ModelError> {
        params.check(self)?;
        check_len("qd", self.dof(), qd.len())?;
        check_len("friction output", self.dof(), out.len())?;
        out.iter_mut().for_each(|o| *o = 0.0);
        let vf = params.friction_velocity;
        for (b, body) in self.bodies.iter().enumerate() {
            let qdb = body.multiplier * qd.get(body.dof).copied().unwrap_or(0.0);
            let d = params.damping.get(b).copied().unwrap_or(0.0);
            let fc = params.friction.get(b).copied().unwrap_or(0.0);
            let fb = d * qdb + fc * (qdb / vf).tanh();
            if let Some(o) = out.get_mut(body.dof) {
                *o += body.multiplier * fb;
            }
        }
        Ok(())
    }

    /// Forward dynamics `qdd = M(q)^-1 (tau - C(q, qd) qd - g(q) - f(qd))` by
    /// Cholesky factorisation of `M`.
    pub fn forward_dynamics(
        &self,
        params: &Parameters,
        q: &[f64],
        qd: &[f64],
        tau: &[f64],
        ws: &mut DynamicsWorkspace,
        qdd: &mut [f64],
    ) -> Result<(), ModelError> {
        self.prepare(params, q, ws)?;
        check_len("qd", self.dof(), qd.len())?;
        check_len("tau", self.dof(), tau.len())?;
        check_len("qdd", self.dof(), qdd.len())?;
        // Bias into qdd, friction into tmp.
        self.expand(qd, &mut ws.qd_full);
        ws.qdd_full.iter_mut().for_each(|v| *v = 0.0);
        self.rnea_full(params, true, ws);
        self.reduce(&ws.tau_full, qdd);
        let mut friction = std::mem::take(&mut ws.tmp);
        let r = self.friction_torque(params, qd, &mut friction);
        ws.tmp = friction;
        r?;
        for ((o, &t), &f) in qdd.iter_mut().zip(tau).zip(&ws.tmp) {
            *o = t - *o - f;
        }
        self.crba_full(ws);
        self.reduce_matrix(&ws.m_full, &mut ws.m_red);
        cholesky::factor_in_place(&mut ws.m_red, "mass matrix")?;
        cholesky::solve_in_place(&ws.m_red, qdd);
        Ok(())
    }

    /// Pose of every link in the world (`out[i]` for [`Robot::links`]`[i]`).
    pub fn world_from_links(
        &self,
        q: &[f64],
        ws: &mut DynamicsWorkspace,
        out: &mut [Isometry3<f64>],
    ) -> Result<(), ModelError> {
        ws.check(self)?;
        check_len("q", self.dof(), q.len())?;
        check_len("link poses output", self.desc.links.len(), out.len())?;
        self.kinematics(q, ws);
        for (l, o) in out.iter_mut().enumerate() {
            *o = self.world_from_link_pose(l, ws).to_isometry();
        }
        Ok(())
    }

    /// Pose of one link (index into [`Robot::links`]) in the world.
    pub fn world_from_link(
        &self,
        q: &[f64],
        link: usize,
        ws: &mut DynamicsWorkspace,
    ) -> Result<Isometry3<f64>, ModelError> {
        ws.check(self)?;
        check_len("q", self.dof(), q.len())?;
        if link >= self.desc.links.len() {
            return Err(ModelError::UnknownLink {
                context: "world_from_link",
                name: format!("#{link}"),
            });
        }
        self.kinematics(q, ws);
        Ok(self.world_from_link_pose(link, ws).to_isometry())
    }

    /// After [`Robot::kinematics`]: the world pose of link `l`.
    pub(crate) fn world_from_link_pose(&self, l: usize, ws: &DynamicsWorkspace) -> Pose {
        match self.placement(l) {
            Some(p) => match p.body.and_then(|b| ws.world_from_body.get(b)) {
                Some(wb) => wb.compose(&p.body_from_link),
                None => p.body_from_link,
            },
            None => Pose::IDENTITY,
        }
    }

    /// Kinetic energy `qd' M(q) qd / 2` (J).
    pub fn kinetic_energy(
        &self,
        params: &Parameters,
        q: &[f64],
        qd: &[f64],
        ws: &mut DynamicsWorkspace,
    ) -> Result<f64, ModelError> {
        self.prepare(params, q, ws)?;
        check_len("qd", self.dof(), qd.len())?;
        self.crba_full(ws);
        self.reduce_matrix(&ws.m_full, &mut ws.m_red);
        let n = self.dof();
        let mut e = 0.0;
        for i in 0..n {
            for j in 0..n {
                e += qd[i] * ws.m_red[(i, j)] * qd[j];
            }
        }
        Ok(0.5 * e)
    }

    /// Potential energy `-sum_k m_k g . c_k` of the moving bodies (J; zero at the
    /// world origin height).
    pub fn potential_energy(
        &self,
        params: &Parameters,
        q: &[f64],
        ws: &mut DynamicsWorkspace,
    ) -> Result<f64, ModelError> {
        self.prepare(params, q, ws)?;
        let mut e = 0.0;
        for (inertia, pose) in ws.inertia.iter().zip(&ws.world_from_body) {
            let h_world = pose.rotation * inertia.first_moment + pose.translation * inertia.mass;
            e -= params.gravity.dot(&h_world);
        }
        Ok(e)
    }
}
