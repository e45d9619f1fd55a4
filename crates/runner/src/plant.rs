//! Building the plant of a scenario.

use std::path::Path;

use feasible_plant::paper::{PaperModel as PlantModel, PaperPlant};
use feasible_plant::spec::{Envelope, ScheduleSpec};
use feasible_plant::{AnalyticPlant, Plant, PlantConfig, RapierPlant};
use feasible_scenario::{ModelSpec, PlantKind, Scenario};

use crate::error::RunError;

/// Build the plant of a scenario at its initial state, with its disturbances and
/// parameter schedules (and, for robots, the uniform `mass_scale` mismatch as a constant
/// mass-scale schedule on every link).
///
/// Robots: [`RapierPlant`] (`kind = "rapier"`, the default) or [`AnalyticPlant`], state
/// `[q, qd]`, input `tau`. Linear and paper models: [`PaperPlant`], state `x`, input `u`.
pub fn build_plant(s: &Scenario) -> Result<Box<dyn Plant>, RunError> {
    let dir = s.path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let plant_err = |source| RunError::Plant {
        file: s.path.clone(),
        source,
    };
    let unsupported = |reason: &str| RunError::Unsupported {
        file: s.path.clone(),
        field: "plant.kind".into(),
        reason: reason.to_owned(),
    };
    match (&s.model, s.plant.kind) {
        (ModelSpec::Urdf(u), PlantKind::Rapier | PlantKind::Analytic) => {
            let mut schedules = s.plant.schedule.clone();
            if s.plant.mass_scale != 1.0 {
                schedules.push(ScheduleSpec::MassScale {
                    link: "*".into(),
                    scale: s.plant.mass_scale,
                    profile: Envelope::Constant { value: 1.0 },
                });
            }
            let config = PlantConfig {
                step_s: s.plant.step_s,
                disturbances: s.plant.disturbance.clone(),
                schedules,
                base_dir: dir,
                ..PlantConfig::default()
            };
            Ok(if s.plant.kind == PlantKind::Rapier {
                Box::new(
                    RapierPlant::new(&u.robot, &config, &u.initial_q, &u.initial_qd)
                        .map_err(plant_err)?,
                )
            } else {
                Box::new(
                    AnalyticPlant::new(&u.robot, &config, &u.initial_q, &u.initial_qd)
                        .map_err(plant_err)?,
                )
            })
        }
        (ModelSpec::Urdf(_), _) => Err(unsupported(
            "a URDF model runs on a robot plant (`rapier` or `analytic`)",
        )),
        (_, PlantKind::Rapier | PlantKind::Analytic) => Err(unsupported(
            "robot plants (`rapier`, `analytic`) need a URDF model",
        )),
        (model, kind) => {
            let plant_model = match (model, kind) {
                (ModelSpec::Linear(m), PlantKind::Linear) => match &s.plant.linear {
                    Some((a, b)) => PlantModel::Linear {
                        a: a.clone(),
                        b: b.clone(),
                    },
                    None => PlantModel::Linear {
                        a: m.a.clone(),
                        b: m.b.clone(),
                    },
                },
                (_, PlantKind::Example2) => PlantModel::Example2,
                (_, PlantKind::Example2Mismatch) => PlantModel::Example2Mismatch,
                _ => {
                    return Err(unsupported("a `linear` plant needs a linear model (A, B)"));
                }
            };
            let x0: Vec<f64> = s.model.initial_state().iter().copied().collect();
            Ok(Box::new(
                PaperPlant::new(plant_model, &x0, &s.plant.disturbance, &dir).map_err(plant_err)?,
            ))
        }
    }
}

/// Split a plant state into `(q, qd)` for a robot (`[q, qd]`), or `(x, [])` for a model.
pub fn split_state(state: &[f64], robot: bool) -> (&[f64], &[f64]) {
    if robot {
        state.split_at(state.len() / 2)
    } else {
        (state, &[])
    }
}
