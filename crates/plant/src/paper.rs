//! The paper's difference-equation plants (Scokaert, Mayne, Rawlings):
//! linear `x+ = A x + B u + p`, Example 2's `x+ = x^2 + u^3 + p` (eq. 20) and
//! the mismatched `x+ = x^3 + 0.5 u^3 + p` (eq. 21).
//!
//! One [`advance`](Plant::advance) is one step `k -> k + 1` of the difference
//! equation; the period only sets the clock (`t_k = sum of periods`). The
//! disturbance added to `x_{k+1}` is `p_{k+1}`, the mean of each declared signal
//! over `[t_k, t_{k+1})` (a `decaying` signal gives `scale / (k + 1)`, the
//! paper's `p_k = 1/k`). With period 1 the mismatch example's `p_10 = 1` is
//! `kind = "pulse"`, `start_s = 9`, `duration_s = 1`, `impulse = 1`: it acts
//! during step 9 -> 10 and shows in `x_10`.

use std::path::Path;

use nalgebra::DMatrix;

use crate::error::{PlantError, SpecError};
use crate::plant::{Plant, check_advance, check_state, state_clock_accessors};
use crate::signal::Signal;
use crate::spec::{DisturbanceSpec, TargetSpec};

/// Which difference equation.
#[derive(Debug, Clone, PartialEq)]
pub enum PaperModel {
    /// `x+ = A x + B u`.
    Linear {
        /// State matrix, n x n.
        a: DMatrix<f64>,
        /// Input matrix, n x m.
        b: DMatrix<f64>,
    },
    /// Example 2, eq. (19)/(20): `x+ = x^2 + u^3`.
    Example2,
    /// Example 2's mismatched process, eq. (21): `x+ = x^3 + 0.5 u^3`.
    Example2Mismatch,
}

/// A plant stepping one of the paper's difference equations.
#[derive(Debug, Clone)]
pub struct PaperPlant {
    model: PaperModel,
    x: Vec<f64>,
    next: Vec<f64>,
    applied: Vec<f64>,
    disturbances: Vec<(usize, Signal)>,
    k: u64,
    t: f64,
    names: Vec<String>,
    values: Vec<f64>,
}

impl PaperPlant {
    /// Builds a plant from its model, initial state, and disturbances (targets
    /// `joint = "i"` name the state index `i`; CSV paths resolve against `base_dir`).
    pub fn new(
        model: PaperModel,
        x0: &[f64],
        disturbances: &[DisturbanceSpec],
        base_dir: &Path,
    ) -> Result<Self, PlantError> {
        let n = match &model {
            PaperModel::Linear { a, b } => {
                if a.nrows() != a.ncols() || b.nrows() != a.nrows() || a.nrows() == 0 {
                    return Err(PlantError::Config {
                        plant: "linear",
                        field: "A/B".into(),
                        reason: format!(
                            "A is {}x{} and B is {}x{}: A must be square and B have as many rows",
                            a.nrows(),
                            a.ncols(),
                            b.nrows(),
                            b.ncols()
                        ),
                    });
                }
                if a.iter().chain(b.iter()).any(|v| !v.is_finite()) {
                    return Err(PlantError::Config {
                        plant: "linear",
                        field: "A/B".into(),
                        reason: "entries must be finite".into(),
                    });
                }
                a.nrows()
            }
            PaperModel::Example2 | PaperModel::Example2Mismatch => 1,
        };
        let name = model_name(&model);
        check_state(name, x0, n, 0.0)?;
        let mut resolved = Vec::with_capacity(disturbances.len());
        for (i, d) in disturbances.iter().enumerate() {
            let field = format!("plant.disturbance[{i}]");
            let signal = Signal::from_spec(d, base_dir).map_err(|e| e.within(&field))?;
            let index = match d.target().map_err(|e| e.within(&field))? {
                TargetSpec::Joint(j) => j.parse::<usize>().ok().filter(|&j| j < n).ok_or_else(
                    || SpecError::Field {
                        field: format!("{field}.joint"),
                        reason: format!(
                            "`{j}`: a disturbance on a difference-equation plant names a state index 0..{n}"
                        ),
                    },
                )?,
                TargetSpec::Link { link, .. } => {
                    return Err(SpecError::Field {
                        field: format!("{field}.link"),
                        reason: format!("`{link}`: the {name} plant has no links"),
                    }
                    .into());
                }
            };
            resolved.push((index, signal));
        }
        Ok(PaperPlant {
            model,
            x: x0.to_vec(),
            next: vec![0.0; n],
            applied: vec![0.0; n],
            disturbances: resolved,
            k: 0,
            t: 0.0,
            names: Vec::new(),
            values: Vec::new(),
        })
    }

    /// The model this plant steps.
    pub fn model(&self) -> &PaperModel {
        &self.model
    }
}

fn model_name(model: &PaperModel) -> &'static str {
    match model {
        PaperModel::Linear { .. } => "linear",
        PaperModel::Example2 => "example2",
        PaperModel::Example2Mismatch => "example2-mismatch",
    }
}

impl Plant for PaperPlant {
    fn name(&self) -> &'static str {
        model_name(&self.model)
    }

    state_clock_accessors!();

    fn input_dim(&self) -> usize {
        match &self.model {
            PaperModel::Linear { b, .. } => b.ncols(),
            _ => 1,
        }
    }

    fn advance(&mut self, u: &[f64], period_s: f64) -> Result<(), PlantError> {
        let name = self.name();
        check_advance(name, u, self.input_dim(), period_s)?;
        match &self.model {
            PaperModel::Linear { a, b } => {
                for (i, out) in self.next.iter_mut().enumerate() {
                    let ax: f64 = a.row(i).iter().zip(&self.x).map(|(a, x)| a * x).sum();
                    let bu: f64 = b.row(i).iter().zip(u).map(|(b, u)| b * u).sum();
                    *out = ax + bu;
                }
            }
            PaperModel::Example2 => {
                if let (Some(out), Some(&x), Some(&u)) =
                    (self.next.first_mut(), self.x.first(), u.first())
                {
                    *out = x * x + u * u * u;
                }
            }
            PaperModel::Example2Mismatch => {
                if let (Some(out), Some(&x), Some(&u)) =
                    (self.next.first_mut(), self.x.first(), u.first())
                {
                    *out = x * x * x + 0.5 * u * u * u;
                }
            }
        }
        let t1 = self.t + period_s;
        self.applied.fill(0.0);
        for (index, signal) in &mut self.disturbances {
            let p = signal.mean(self.k, self.t, t1);
            if let Some(a) = self.applied.get_mut(*index) {
                *a += p;
            }
        }
        for (n, p) in self.next.iter_mut().zip(&self.applied) {
            *n += p;
        }
        check_state(name, &self.next, self.x.len(), t1)?;
        std::mem::swap(&mut self.x, &mut self.next);
        self.t = t1;
        self.k += 1;
        Ok(())
    }

    fn applied_disturbance(&self) -> &[f64] {
        &self.applied
    }

    fn parameter_names(&self) -> &[String] {
        &self.names
    }

    fn parameter_values(&self) -> &[f64] {
        &self.values
    }

    fn reset(&mut self, x0: &[f64]) -> Result<(), PlantError> {
        check_state(self.name(), x0, self.x.len(), 0.0)?;
        self.x.copy_from_slice(x0);
        self.applied.fill(0.0);
        self.k = 0;
        self.t = 0.0;
        for (_, s) in &mut self.disturbances {
            s.restart();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::{DecayingDisturbance, PulseDisturbance};

    fn decaying() -> DisturbanceSpec {
        DisturbanceSpec::Decaying(DecayingDisturbance {
            joint: Some("0".into()),
            link: None,
            force: None,
            torque: None,
            point: None,
            bound: 1.0,
            scale: 1.0,
        })
    }

    #[test]
    fn example2_adds_p_k_plus_1_equal_one_over_k_plus_1() {
        // Eq. (20): x_{k+1} = x_k^2 + u_k^3 + 1/(k+1); by hand from x_0 = 0.5, u = 0:
        // x_1 = 0.25 + 1 = 1.25, x_2 = 1.5625 + 0.5 = 2.0625.
        let mut p = PaperPlant::new(PaperModel::Example2, &[0.5], &[decaying()], Path::new("."))
            .expect("plant");
        p.advance(&[0.0], 1.0).expect("step");
        assert_eq!(p.state(), &[1.25]);
        assert_eq!(p.applied_disturbance(), &[1.0]);
        p.advance(&[0.0], 1.0).expect("step");
        assert_eq!(p.state(), &[2.0625]);
        assert_eq!(p.applied_disturbance(), &[0.5]);
        assert_eq!((p.step_index(), p.time()), (2, 2.0));
        // u enters cubed: from x = 0, u = -1: x+ = -1 + 1/3.
        p.reset(&[0.0]).expect("reset");
        p.advance(&[0.0], 1.0).expect("step");
        p.advance(&[0.0], 1.0).expect("step");
        p.reset(&[0.0]).expect("reset");
        p.advance(&[-1.0], 1.0).expect("step");
        assert_eq!(p.state(), &[0.0]);
    }

    #[test]
    fn mismatch_pulse_p10_shows_in_x10_only() {
        // Eq. (21) with p_10 = 1: the pulse over [9, 10) is added in x_10.
        let pulse = DisturbanceSpec::Pulse(PulseDisturbance {
            joint: Some("0".into()),
            link: None,
            force: None,
            torque: None,
            point: None,
            bound: 1.0,
            start_s: 9.0,
            duration_s: 1.0,
            impulse: 1.0,
        });
        let mut p = PaperPlant::new(
            PaperModel::Example2Mismatch,
            &[0.0],
            &[pulse],
            Path::new("."),
        )
        .expect("plant");
        for k in 0..12 {
            p.advance(&[0.0], 1.0).expect("step");
            // x^3 + 0.5 u^3 with x = 0, u = 0 stays 0 except for the pulse: x_10 = 1, x_11 = 1.
            let expected = if k + 1 >= 10 { 1.0 } else { 0.0 };
            assert_eq!(p.state(), &[expected], "x_{}", k + 1);
        }
        let mut q = PaperPlant::new(PaperModel::Example2Mismatch, &[0.5], &[], Path::new("."))
            .expect("plant");
        q.advance(&[1.0], 1.0).expect("step");
        assert_eq!(q.state(), &[0.125 + 0.5]);
    }

    #[test]
    fn linear_plant_matches_the_paper_example_1_matrices() {
        // A = [[2, -0.96], [1, 0]], B = [1, 0]': from x = (1, 1), u = 0.5:
        // x+ = (2 - 0.96 + 0.5, 1) = (1.54, 1).
        let a = DMatrix::from_row_slice(2, 2, &[2.0, -0.96, 1.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[1.0, 0.0]);
        let mut p = PaperPlant::new(
            PaperModel::Linear { a, b },
            &[1.0, 1.0],
            &[],
            Path::new("."),
        )
        .expect("plant");
        p.advance(&[0.5], 1.0).expect("step");
        assert!((p.state()[0] - 1.54).abs() < 1e-15 && p.state()[1] == 1.0);
        assert_eq!((p.name(), p.input_dim(), p.state_dim()), ("linear", 1, 2));
        let bad = PaperPlant::new(
            PaperModel::Linear {
                a: DMatrix::zeros(2, 3),
                b: DMatrix::zeros(2, 1),
            },
            &[0.0, 0.0],
            &[],
            Path::new("."),
        );
        assert!(bad.is_err());
    }

    #[test]
    fn link_or_bad_index_targets_are_rejected() {
        let mut d = decaying();
        if let DisturbanceSpec::Decaying(x) = &mut d {
            x.joint = Some("3".into());
        }
        let err = PaperPlant::new(PaperModel::Example2, &[0.0], &[d], Path::new("."))
            .expect_err("index out of range");
        assert!(
            err.to_string().contains("plant.disturbance[0].joint"),
            "{err}"
        );
    }
}
