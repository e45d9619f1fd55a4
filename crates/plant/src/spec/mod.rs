//! Serde data types for the perturbations a scenario applies to the plant:
//! disturbance profiles `d(t)` (`[[plant.disturbance]]`), parameter schedules
//! `p(t)` (`[[plant.schedule]]`) and the radius `theta_m` of the ball
//! around the nominal parameters that the schedules must stay in.
//!
//! ```toml
//! [plant]
//! theta_m = 2.0
//!
//! [[plant.disturbance]]
//! kind = "pulse"
//! joint = "elbow"
//! start_s = 1.0
//! duration_s = 0.05
//! impulse = 1.0       # N m s
//! bound = 20.0        # >= impulse / duration_s
//!
//! [[plant.schedule]]
//! kind = "payload"
//! link = "hand"
//! mass_kg = 1.5
//! com_m = [0.0, 0.0, 0.05]
//! inertia = [1e-3, 1e-3, 1e-3, 0.0, 0.0, 0.0]
//! profile = { kind = "step", at_s = 2.0 }   # pick-up at 2 s
//! ```
//!
//! The types deny unknown fields; the scenario loader embeds them and reports
//! toml's line/column on a parse error. `validate` methods check values once.

mod csv;
mod disturbance;
mod schedule;

pub use csv::{CsvSequence, load_csv_sequence, parse_csv_sequence};
pub use disturbance::{
    ConstantDisturbance, CsvDisturbance, DecayingDisturbance, DisturbanceSpec, PulseDisturbance,
    RandomDisturbance, SinusoidDisturbance, StepDisturbance, TargetSpec,
};
pub use schedule::{
    Envelope, NominalParameters, ScheduleSpec, inertia_is_psd, peak_deviation, standard_parameters,
    validate_schedules,
};

use serde::{Deserialize, Serialize};

use crate::error::SpecError;

/// The perturbation part of a plant declaration: `theta_m`, disturbances, schedules.
///
/// A scenario's `[plant]` table may embed these three fields directly (serde's
/// `flatten` does not combine with `deny_unknown_fields`, so copy the fields
/// rather than flattening this struct).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerturbationSpec {
    /// Radius of the ball around the nominal parameters (see [`schedule`](ScheduleSpec)).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub theta_m: Option<f64>,
    /// Disturbance profiles, summed.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub disturbance: Vec<DisturbanceSpec>,
    /// Parameter schedules, superposed.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub schedule: Vec<ScheduleSpec>,
}

/// Validates each disturbance (fields, target, declared bound); errors name
/// `plant.disturbance[i].field`.
pub fn validate_disturbances(disturbances: &[DisturbanceSpec]) -> Result<(), SpecError> {
    for (i, d) in disturbances.iter().enumerate() {
        d.validate()
            .map_err(|e| e.within(&format!("plant.disturbance[{i}]")))?;
    }
    Ok(())
}

impl PerturbationSpec {
    /// Validates the disturbances, and the schedules against `theta_m` over
    /// `[0, duration_s]`. Schedules without `theta_m` are an error (the ball must
    /// be declared). Returns the peak parameter deviation (0 without schedules).
    pub fn validate(
        &self,
        duration_s: f64,
        nominal: &dyn NominalParameters,
    ) -> Result<f64, SpecError> {
        validate_disturbances(&self.disturbance)?;
        if self.schedule.is_empty() {
            return Ok(0.0);
        }
        let theta_m = self.theta_m.ok_or_else(|| SpecError::Field {
            field: "plant.theta_m".into(),
            reason: "parameter schedules are given but the ball radius theta_m is not".into(),
        })?;
        validate_schedules(&self.schedule, theta_m, duration_s, nominal)
    }
}

#[cfg(test)]
mod tests;
