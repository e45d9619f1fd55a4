//! The local law alone, `u = sat(-K x)`, as a reference controller.

use feasible_vocab::StepMode;
use nalgebra::DMatrix;

use super::{Controller, StepReport, check_state};
use crate::constraint::BoxConstraints;
use crate::error::{MpcError, check_len};

/// `u = -K x`, saturated into the input box. Reports `local` every step.
#[derive(Debug, Clone)]
pub struct LqrController {
    k_gain: DMatrix<f64>,
    bounds: BoxConstraints,
    step_count: usize,
    report: StepReport,
}

impl LqrController {
    /// Build from `K` (`m x n`) and the boxes (only the input box is used).
    pub fn new(k: DMatrix<f64>, bounds: BoxConstraints) -> Result<Self, MpcError> {
        let (m, n) = (k.nrows(), k.ncols());
        bounds.validate(n, m)?;
        check_len("LqrController.K rows", m, bounds.u_min.len())?;
        Ok(Self {
            k_gain: k,
            bounds,
            step_count: 0,
            report: StepReport::new(n, m, 1),
        })
    }
}

impl Controller for LqrController {
    fn step(&mut self, x: &[f64]) -> Result<&StepReport, MpcError> {
        let (m, n) = (self.k_gain.nrows(), self.k_gain.ncols());
        check_state(x, n)?;
        let ks = self.k_gain.as_slice();
        for i in 0..m {
            let mut s = 0.0;
            for (j, xj) in x.iter().enumerate() {
                s -= ks[i + j * m] * xj;
            }
            self.report.control[i] = s;
        }
        self.bounds.saturate_u(&mut self.report.control);
        self.report.plan.copy_from_slice(&self.report.control);
        self.report.predicted[..n].copy_from_slice(x);
        self.report.k = self.step_count;
        self.report.mode = StepMode::Local;
        self.step_count += 1;
        Ok(&self.report)
    }

    fn reset(&mut self) {
        self.step_count = 0;
    }
}
