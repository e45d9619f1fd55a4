//! The plant's disturbances resolved against the robot (joint or link targets), and their
//! evaluation over a substep: generalized forces for the integrating plant, link wrenches
//! for the plant that applies them physically.

use nalgebra::{Isometry3, Vector3};

use super::{LinkWrench, RobotCore, model_err};
use crate::error::{PlantError, SpecError};
use crate::robot_core::PlantConfig;
use crate::signal::Signal;
use crate::spec::TargetSpec;
use feasible_model::Robot;

#[derive(Debug, Clone)]
enum Target {
    Joint(usize),
    Link {
        link: usize,
        force: Vector3<f64>,
        torque: Vector3<f64>,
        point: Vector3<f64>,
    },
}

#[derive(Debug, Clone)]
pub(super) struct ResolvedDisturbance {
    pub signal: Signal,
    target: Target,
}

/// Resolves the configuration's disturbances on `robot`: each one's signal and target
/// (an independent joint's coordinate, or a link with its wrench direction).
pub(super) fn resolve(
    robot: &Robot,
    config: &PlantConfig,
) -> Result<Vec<ResolvedDisturbance>, PlantError> {
    let mut disturbances = Vec::with_capacity(config.disturbances.len());
    for (i, d) in config.disturbances.iter().enumerate() {
        let field = format!("plant.disturbance[{i}]");
        let signal = Signal::from_spec(d, &config.base_dir).map_err(|e| e.within(&field))?;
        let target = match d.target().map_err(|e| e.within(&field))? {
            TargetSpec::Joint(name) => {
                Target::Joint(robot.dof_index(name).ok_or_else(|| SpecError::Field {
                    field: format!("{field}.joint"),
                    reason: format!(
                        "`{name}` is not an independent joint of robot `{}` (joints: {})",
                        robot.name(),
                        robot.joint_names().join(", ")
                    ),
                })?)
            }
            TargetSpec::Link {
                link,
                force,
                torque,
                point,
            } => Target::Link {
                link: robot.link_index(link).ok_or_else(|| SpecError::Field {
                    field: format!("{field}.link"),
                    reason: format!("no link `{link}` in robot `{}`", robot.name()),
                })?,
                force: Vector3::from(force),
                torque: Vector3::from(torque),
                point: Vector3::from(point),
            },
        };
        disturbances.push(ResolvedDisturbance { signal, target });
    }
    Ok(disturbances)
}

impl RobotCore {
    /// Evaluates the disturbances over the substep `[t0, t1)` of period `k` at
    /// configuration `q`: fills `tau_d` (generalized force, link wrenches mapped
    /// by `J^T`) and `wrenches` (for plants that apply them physically).
    pub fn disturbance(&mut self, k: u64, t0: f64, t1: f64, q: &[f64]) -> Result<(), PlantError> {
        self.tau_d.iter_mut().for_each(|v| *v = 0.0);
        self.tau_joint.iter_mut().for_each(|v| *v = 0.0);
        self.wrenches.clear();
        if self.disturbances.is_empty() {
            return Ok(());
        }
        let needs_poses = self
            .disturbances
            .iter()
            .any(|d| matches!(d.target, Target::Link { .. }));
        if needs_poses {
            self.robot
                .world_from_links(q, &mut self.ws, &mut self.link_poses)
                .map_err(|e| model_err(self.plant, e))?;
        }
        for d in &mut self.disturbances {
            let s = d.signal.mean(k, t0, t1);
            match &d.target {
                Target::Joint(i) => {
                    if let Some(t) = self.tau_d.get_mut(*i) {
                        *t += s;
                    }
                    if let Some(t) = self.tau_joint.get_mut(*i) {
                        *t += s;
                    }
                }
                Target::Link {
                    link,
                    force,
                    torque,
                    point,
                } => {
                    let pose = self
                        .link_poses
                        .get(*link)
                        .copied()
                        .unwrap_or_else(Isometry3::identity);
                    let w = LinkWrench {
                        link: *link,
                        force: force * s,
                        torque: torque * s,
                        point_world: (pose * nalgebra::Point3::from(*point)).coords,
                    };
                    self.wrenches.push(w);
                }
            }
        }
        for w in &self.wrenches {
            // Walk from the link to the root through the joints.
            let mut link = w.link;
            for _ in 0..self.joint_map.len() + 1 {
                let Some(ji) = self.link_parent_joint.get(link).copied().flatten() else {
                    break;
                };
                let (Some(jm), Some(joint)) = (self.joint_map.get(ji), self.robot.joints().get(ji))
                else {
                    break;
                };
                if let Some((dof, mult)) = jm.coord {
                    let parent_pose = self
                        .link_poses
                        .get(jm.parent)
                        .copied()
                        .unwrap_or_else(Isometry3::identity);
                    let frame = parent_pose * joint.parent_from_joint;
                    let axis = frame.rotation * joint.axis;
                    let gf = if jm.revolute {
                        let r = w.point_world - frame.translation.vector;
                        axis.dot(&(w.torque + r.cross(&w.force)))
                    } else {
                        axis.dot(&w.force)
                    };
                    if let Some(t) = self.tau_d.get_mut(dof) {
                        *t += mult * gf;
                    }
                }
                link = jm.parent;
            }
        }
        Ok(())
    }
}
