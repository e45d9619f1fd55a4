//! Which terminal set a controller's plans end in.

/// Which terminal set `W` to design: what a scenario's `[controller.terminal]` declares
/// and what `feasible_mpc::design_terminal` builds. The set itself, with its matrices, is
/// `feasible_mpc::TerminalSet`.
#[derive(Debug, Clone, PartialEq)]
pub enum TerminalKind {
    /// `W = {0}`: classical MPC, the terminal equality `x_N = 0`.
    Origin,
    /// The Appendix ellipsoid `{x' P x <= alpha}` with the LQR law.
    Ellipsoid,
    /// The maximal output admissible set (Gilbert–Tan), linear models only.
    MaximalAdmissible,
    /// The box `{|x_i| <= w_i}`, one half-width per state, checked for invariance under
    /// the local law.
    Box(Vec<f64>),
}
