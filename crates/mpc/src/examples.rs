//! The data of the paper's two examples (Section V).

use nalgebra::DMatrix;

use crate::constraint::{BoxConstraints, Terminal, TerminalSet};
use crate::controller::MpcProblem;
use crate::cost::QuadraticCost;
use crate::error::MpcError;
use crate::lqr::dlqr;
use crate::model::{LinearModel, ScalarPowerModel};

/// Example 1 model (17)–(18): `A = [2 -0.96; 1 0]`, `B = [1; 0]`.
pub fn example1_model() -> Result<LinearModel, MpcError> {
    LinearModel::from_rows(2, 1, &[2.0, -0.96, 1.0, 0.0], &[1.0, 0.0])
}

/// Example 1 constraints: `|u| <= 0.5`, `||x||_inf <= 1`.
pub fn example1_bounds() -> BoxConstraints {
    BoxConstraints::symmetric(&[0.5], &[1.0, 1.0])
}

/// Example 1 problem, `N = 5`, `L = x'x + u'u`; classical (`x_N = 0`) or dual-mode with
/// `W = {||x||_inf <= 0.225}` and the LQR law `h_L = -Kx`.
pub fn example1_problem(dual_mode: bool) -> Result<MpcProblem<LinearModel>, MpcError> {
    let model = example1_model()?;
    let cost = QuadraticCost::identity(2, 1);
    let terminal = if dual_mode {
        let lqr = dlqr(model.a(), model.b(), cost.q(), cost.r())?;
        Terminal::Set {
            set: TerminalSet::symmetric_box(&[0.225, 0.225]),
            k: lqr.k,
        }
    } else {
        Terminal::Origin
    };
    Ok(MpcProblem {
        model,
        cost,
        bounds: example1_bounds(),
        terminal,
        horizon: 5,
    })
}

/// Example 2 constraints: `|u| <= 2`, `|x| <= 2.5`.
pub fn example2_bounds() -> BoxConstraints {
    BoxConstraints::symmetric(&[2.0], &[2.5])
}

/// Example 2 problem: model (19), `N = 2`, `W = {|x| <= 0.5}`, `h_L = 0`, `L = theta (x^2 + u^2)`.
pub fn example2_problem() -> MpcProblem<ScalarPowerModel> {
    MpcProblem {
        model: ScalarPowerModel::EXAMPLE2,
        cost: QuadraticCost::identity(1, 1),
        bounds: example2_bounds(),
        terminal: Terminal::Set {
            set: TerminalSet::symmetric_box(&[0.5]),
            k: DMatrix::zeros(1, 1),
        },
        horizon: 2,
    }
}
