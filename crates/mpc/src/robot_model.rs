//! Adapters from `feasible-model` to the prediction-model trait.
//!
//! * [`robot_linear_model`]: the ZOH discretisation `(A, B)` of the robot's linearisation
//!   at `(q*, 0)` as a [`LinearModel`] (the prediction model of the design).
//! * [`RobotModel`]: the robot's nonlinear discrete map `x+ = f_h(x, u)` (RK4, from
//!   [`feasible_model::DiscreteMap`]) as a nonlinear [`PredictionModel`], with Jacobians by
//!   central differences. It certifies no Jacobian Lipschitz constant (`None`); instead it
//!   carries a [`RobotCertifier`] (interval mean-value enclosure, [`crate::robot_certify`]),
//!   so the Appendix ellipsoid of this map has a level certified for the NONLINEAR map.
//!   A map with Coulomb friction has no certifier (the smoothed `tanh` is not enclosed):
//!   the ellipsoid is then refused with that reason.

use std::cell::RefCell;

use feasible_model::{DiscreteMap, Linearization};

use crate::error::MpcError;
use crate::model::{LinearModel, PredictionModel};
use crate::robot_certify::{CertifyOptions, RobotCertifier};
use crate::terminal_set::{DecreaseCertifier, LocalLaw};

/// `(A, B)` of a linearisation as a linear prediction model.
pub fn robot_linear_model(lin: &Linearization) -> Result<LinearModel, MpcError> {
    LinearModel::new(lin.a.clone(), lin.b.clone())
}

#[derive(Debug)]
struct Buffers {
    xp: Vec<f64>,
    up: Vec<f64>,
    fp: Vec<f64>,
    fm: Vec<f64>,
}

/// The robot's nonlinear discrete map as a prediction model (allocation-free after `new`).
#[derive(Debug)]
pub struct RobotModel {
    map: RefCell<DiscreteMap>,
    buf: RefCell<Buffers>,
    n: usize,
    m: usize,
    certifier: Result<RobotCertifier, String>,
    /// Relative finite-difference step of the Jacobians.
    pub fd_step: f64,
}

impl RobotModel {
    /// Wrap a discrete map (state `(q - q*, qd)`, input `tau - g(q*)`).
    pub fn new(map: DiscreteMap) -> Self {
        let (n, m) = (map.state_dim(), map.input_dim());
        let certifier =
            RobotCertifier::new(&map, CertifyOptions::default()).map_err(|e| e.to_string());
        Self {
            certifier,
            map: RefCell::new(map),
            buf: RefCell::new(Buffers {
                xp: vec![0.0; n],
                up: vec![0.0; m],
                fp: vec![0.0; n],
                fm: vec![0.0; n],
            }),
            n,
            m,
            fd_step: 1e-6,
        }
    }

    /// The work limits of the nonlinear terminal certificate (sub-box budget, bisection).
    pub fn set_certify_options(&mut self, options: CertifyOptions) {
        if let Ok(c) = &mut self.certifier {
            c.options = options;
        }
    }

    /// The interval certifier, or why there is none.
    pub fn certifier(&self) -> Result<&RobotCertifier, &str> {
        self.certifier.as_ref().map_err(|e| e.as_str())
    }

    fn eval(&self, x: &[f64], u: &[f64], out: &mut [f64]) {
        let ok = match self.map.try_borrow_mut() {
            Ok(mut map) => map.step(x, u, out).is_ok(),
            Err(_) => false,
        };
        if !ok {
            // A failed integration is reported as a non-finite state: every plan check
            // then rejects it.
            out.iter_mut().for_each(|v| *v = f64::NAN);
        }
    }
}

impl PredictionModel for RobotModel {
    fn nx(&self) -> usize {
        self.n
    }
    fn nu(&self) -> usize {
        self.m
    }
    fn step(&self, x: &[f64], u: &[f64], x_next: &mut [f64]) {
        self.eval(x, u, x_next);
    }
    fn jacobians(&self, x: &[f64], u: &[f64], fx: &mut [f64], fu: &mut [f64]) {
        let Ok(mut b) = self.buf.try_borrow_mut() else {
            fx.iter_mut()
                .chain(fu.iter_mut())
                .for_each(|v| *v = f64::NAN);
            return;
        };
        let Buffers { xp, up, fp, fm } = &mut *b;
        let n = self.n;
        up.copy_from_slice(u);
        for j in 0..n {
            xp.copy_from_slice(x);
            let h = self.fd_step * (1.0 + x[j].abs());
            xp[j] = x[j] + h;
            self.eval(xp, up, fp);
            xp[j] = x[j] - h;
            self.eval(xp, up, fm);
            for i in 0..n {
                fx[i + j * n] = (fp[i] - fm[i]) / (2.0 * h);
            }
        }
        xp.copy_from_slice(x);
        for j in 0..self.m {
            up.copy_from_slice(u);
            let h = self.fd_step * (1.0 + u[j].abs());
            up[j] = u[j] + h;
            self.eval(xp, up, fp);
            up[j] = u[j] - h;
            self.eval(xp, up, fm);
            for i in 0..n {
                fu[i + j * n] = (fp[i] - fm[i]) / (2.0 * h);
            }
        }
    }
    fn jacobian_lipschitz(&self, _radius: f64) -> Option<f64> {
        None
    }
    fn decrease_certifier(&self) -> Option<&dyn DecreaseCertifier> {
        Some(self)
    }
    fn name(&self) -> &str {
        "robot-rk4"
    }
}

impl DecreaseCertifier for RobotModel {
    fn certify_decrease(
        &self,
        law: &LocalLaw<'_>,
        alpha_max: f64,
    ) -> Result<(f64, String), MpcError> {
        match &self.certifier {
            Ok(c) => c.certify_decrease(law, alpha_max),
            Err(why) => Err(MpcError::Invalid {
                what: "robot nonlinear terminal certificate",
                why: format!("{why}; alpha is certified for the linear model only"),
            }),
        }
    }
}
