//! The [`Plant`] trait: what the closed loop steps.

use crate::error::PlantError;

/// A simulated plant in absolute coordinates.
///
/// Robot plants have state `[q..., qd...]` (joint order of the `Robot`) and input
/// the joint generalized forces `tau`; the paper's plants have state `x` and input `u`.
/// [`advance`](Plant::advance) holds `u` over one controller period, integrating
/// with the plant's own fixed step (independent of the controller's sample time).
pub trait Plant {
    /// Short name for summaries: `rapier`, `analytic`, `linear`, `example2`, `example2-mismatch`.
    fn name(&self) -> &'static str;
    /// Length of [`state`](Plant::state).
    fn state_dim(&self) -> usize;
    /// Length of the input `u`.
    fn input_dim(&self) -> usize;
    /// Simulated time (s).
    fn time(&self) -> f64;
    /// Number of completed controller periods `k` (the state is `x_k`).
    fn step_index(&self) -> u64;
    /// The current state (robot: `[q..., qd...]`).
    fn state(&self) -> &[f64];
    /// Holds `u` for `period_s` seconds (paper plants: one step of the difference equation).
    ///
    /// A non-finite `u`, a wrong length or a non-positive period is an error and
    /// leaves the state untouched; a diverging integration is an error too.
    fn advance(&mut self, u: &[f64], period_s: f64) -> Result<(), PlantError>;
    /// The disturbance actually applied over the last period, averaged over it:
    /// robot plants: the generalized force per joint (link wrenches mapped through
    /// the link Jacobian); paper plants: what was added to each state component.
    fn applied_disturbance(&self) -> &[f64];
    /// Names of the scheduled parameters reported by [`parameter_values`](Plant::parameter_values).
    fn parameter_names(&self) -> &[String];
    /// Values of the scheduled parameters at the current time (same order as the names).
    fn parameter_values(&self) -> &[f64];
    /// Restarts at time 0, step 0, from `x0` (the schedules and disturbances restart too).
    fn reset(&mut self, x0: &[f64]) -> Result<(), PlantError>;
}

/// The [`Plant`] accessors every plant of this crate answers from the same three fields:
/// `x` (the state), `t` (the simulated time) and `k` (the completed periods). Expanded
/// inside each `impl Plant`, so that what `state_dim`, `time`, `step_index` and `state`
/// report is written once and cannot drift between the plants.
macro_rules! state_clock_accessors {
    () => {
        fn state_dim(&self) -> usize {
            self.x.len()
        }

        fn time(&self) -> f64 {
            self.t
        }

        fn step_index(&self) -> u64 {
            self.k
        }

        fn state(&self) -> &[f64] {
            &self.x
        }
    };
}
pub(crate) use state_clock_accessors;

/// The [`Plant`] accessors the two robot plants answer from their shared `RobotCore`
/// (field `core`) and their joint-force buffer (field `tau`, one entry per joint), with
/// `$name` the plant's name: both plants report the same bookkeeping, so it is written
/// once.
macro_rules! robot_core_accessors {
    ($name:expr) => {
        fn name(&self) -> &'static str {
            $name
        }

        fn input_dim(&self) -> usize {
            self.tau.len()
        }

        fn applied_disturbance(&self) -> &[f64] {
            &self.core.applied
        }

        fn parameter_names(&self) -> &[String] {
            &self.core.names
        }

        fn parameter_values(&self) -> &[f64] {
            &self.core.values
        }
    };
}
pub(crate) use robot_core_accessors;

/// Checks the input of `advance`: length, finiteness, period.
pub(crate) fn check_advance(
    plant: &'static str,
    u: &[f64],
    expected: usize,
    period_s: f64,
) -> Result<(), PlantError> {
    if u.len() != expected {
        return Err(PlantError::InputDimension {
            plant,
            got: u.len(),
            expected,
        });
    }
    if let Some((index, &value)) = u.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(PlantError::NonFiniteInput {
            plant,
            index,
            value,
        });
    }
    if !(period_s.is_finite() && period_s > 0.0) {
        return Err(PlantError::BadPeriod { plant, period_s });
    }
    Ok(())
}

/// Checks a state vector: length and finiteness.
pub(crate) fn check_state(
    plant: &'static str,
    x: &[f64],
    expected: usize,
    t: f64,
) -> Result<(), PlantError> {
    if x.len() != expected {
        return Err(PlantError::StateDimension {
            plant,
            got: x.len(),
            expected,
        });
    }
    if let Some((index, &value)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(PlantError::NonFiniteState {
            plant,
            index,
            value,
            t,
        });
    }
    Ok(())
}
