//! Drawing the robot: static link geometry, the target configuration, per-step poses.

use re_log_types::EntityPath;
use re_sdk_types::archetypes::{
    Boxes3D, Cylinders3D, Ellipsoids3D, LineStrips3D, Points3D, Transform3D, ViewCoordinates,
};
use re_sdk_types::components::{self, Color, FillMode};
use re_sdk_types::datatypes::Quaternion;

use super::{Recorder, check_names};
use crate::error::RecordError;
use crate::sample::{LinkPose, RobotVisual, Shape, Visual};
use crate::schema::entity_path;

/// The robot model as the recorder keeps it.
pub(super) struct RobotModel {
    pub(super) visual: RobotVisual,
    pub(super) link_paths: Vec<EntityPath>,
    pub(super) parents: Vec<Option<usize>>,
}

const LINK_COLORS: [(u8, u8, u8); 4] = [
    (230, 126, 34),
    (52, 152, 219),
    (155, 89, 182),
    (46, 204, 113),
];
const TARGET_COLOR: (u8, u8, u8, u8) = (46, 204, 113, 90);
fn rotation(pose: &LinkPose) -> Quaternion {
    let [x, y, z, w] = pose.rotation_xyzw;
    Quaternion::from_xyzw([x as f32, y as f32, z as f32, w as f32])
}

fn translation(pose: &LinkPose) -> [f32; 3] {
    let [x, y, z] = pose.translation;
    [x as f32, y as f32, z as f32]
}

pub(super) fn transform(pose: &LinkPose) -> Transform3D {
    Transform3D::from_translation_rotation(translation(pose), rotation(pose))
}

pub(super) fn pose_is_finite(pose: &LinkPose) -> bool {
    pose.translation.iter().all(|v| v.is_finite())
        && pose.rotation_xyzw.iter().all(|v| v.is_finite())
}

impl Recorder {
    /// Logs the robot's links and visuals (static). Call once, before the first step with
    /// link poses.
    pub fn log_robot_model(&mut self, robot: &RobotVisual) -> Result<(), RecordError> {
        let names: Vec<String> = robot.links.iter().map(|l| l.name.clone()).collect();
        check_names(&self.path, "RobotVisual.links[].name", &names)?;
        let mut parents = Vec::with_capacity(robot.links.len());
        for link in &robot.links {
            let parent =
                match &link.parent {
                    None => None,
                    Some(p) => Some(names.iter().position(|n| n == p).ok_or_else(|| {
                        RecordError::BadName {
                            path: self.path.clone(),
                            field: "RobotVisual.links[].parent",
                            name: p.clone(),
                            fault: "not a link of the model",
                        }
                    })?),
                };
            parents.push(parent);
        }
        for link in &robot.links {
            for v in &link.visuals {
                if !pose_is_finite(&v.link_from_visual) {
                    return Err(RecordError::NotFinite {
                        path: self.path.clone(),
                        field: "RobotVisual.links[].visuals[].link_from_visual",
                        value: f64::NAN,
                        at: format!(" in link {:?}", link.name),
                    });
                }
            }
        }
        let link_paths: Vec<EntityPath> = names
            .iter()
            .map(|n| entity_path(&["robot", "links", n]))
            .collect();

        self.log_static(
            &entity_path(&["robot"]),
            &ViewCoordinates::new(components::ViewCoordinates::RIGHT_HAND_Z_UP),
        )?;
        for (i, (link, path)) in robot.links.iter().zip(&link_paths).enumerate() {
            let (r, g, b) = LINK_COLORS[i % LINK_COLORS.len()];
            self.log_visuals(
                path,
                &link.visuals,
                Color::from_rgb(r, g, b),
                FillMode::Solid,
            )?;
        }
        self.robot = Some(RobotModel {
            visual: robot.clone(),
            link_paths,
            parents,
        });
        self.flush()
    }

    fn log_visuals(
        &mut self,
        link_path: &EntityPath,
        visuals: &[Visual],
        color: Color,
        fill: FillMode,
    ) -> Result<(), RecordError> {
        for (i, v) in visuals.iter().enumerate() {
            let index = i.to_string();
            let path = link_path
                .join(&EntityPath::from_single_string("visual"))
                .join(&EntityPath::from_single_string(index));
            self.log_static(&path, &transform(&v.link_from_visual))?;
            match &v.shape {
                Shape::Box { size } => {
                    let size = [size[0] as f32, size[1] as f32, size[2] as f32];
                    self.log_static(
                        &path,
                        &Boxes3D::from_sizes([size])
                            .with_colors([color])
                            .with_fill_mode(fill),
                    )?;
                }
                Shape::Cylinder { radius, length } => {
                    self.log_static(
                        &path,
                        &Cylinders3D::from_lengths_and_radii([*length as f32], [*radius as f32])
                            .with_colors([color])
                            .with_fill_mode(fill),
                    )?;
                }
                Shape::Sphere { radius } => {
                    self.log_static(
                        &path,
                        &Ellipsoids3D::from_radii([*radius as f32])
                            .with_colors([color])
                            .with_fill_mode(fill),
                    )?;
                }
                Shape::Mesh { name, .. } => {
                    self.log_static(
                        &path,
                        &Points3D::new([[0.0f32, 0.0, 0.0]])
                            .with_colors([color])
                            .with_labels([format!("mesh {name}")]),
                    )?;
                }
            }
        }
        Ok(())
    }

    /// Logs the target configuration (static): `world_from_link` per link of the model, in
    /// its order, drawn as translucent copies of the links and a skeleton.
    pub fn log_target(&mut self, world_from_link: &[LinkPose]) -> Result<(), RecordError> {
        let Some(robot) = self.robot.take() else {
            return Err(RecordError::NoRobotModel {
                path: self.path.clone(),
            });
        };
        let result = self.log_target_with(&robot, world_from_link);
        self.robot = Some(robot);
        result?;
        self.flush()
    }

    fn log_target_with(
        &mut self,
        robot: &RobotModel,
        poses: &[LinkPose],
    ) -> Result<(), RecordError> {
        self.check_poses(robot, poses, "log_target", 0)?;
        let (r, g, b, a) = TARGET_COLOR;
        let color = Color::from_unmultiplied_rgba(r, g, b, a);
        for (link, pose) in robot.visual.links.iter().zip(poses) {
            let path = entity_path(&["robot", "target", &link.name]);
            self.log_static(&path, &transform(pose))?;
            self.log_visuals(&path, &link.visuals, color, FillMode::MajorWireframe)?;
        }
        let strips = skeleton(robot, poses);
        self.log_static(
            &entity_path(&["robot", "target", "skeleton"]),
            &LineStrips3D::new(strips).with_colors([color]),
        )
    }

    pub(super) fn check_poses(
        &self,
        robot: &RobotModel,
        poses: &[LinkPose],
        field: &'static str,
        k: u64,
    ) -> Result<(), RecordError> {
        if poses.len() != robot.visual.links.len() {
            return Err(RecordError::Dimension {
                path: self.path.clone(),
                k,
                field,
                names: "RobotVisual.links",
                got: poses.len(),
                expected: robot.visual.links.len(),
            });
        }
        if let Some(i) = poses.iter().position(|p| !pose_is_finite(p)) {
            return Err(RecordError::NotFinite {
                path: self.path.clone(),
                field,
                value: f64::NAN,
                at: format!(" for link {i} at step {k}"),
            });
        }
        Ok(())
    }
}

/// One line strip per link with a parent: parent origin to link origin.
pub(super) fn skeleton(robot: &RobotModel, poses: &[LinkPose]) -> Vec<[[f32; 3]; 2]> {
    robot
        .parents
        .iter()
        .zip(poses)
        .filter_map(|(parent, pose)| {
            let parent_pose = poses.get((*parent)?)?;
            Some([translation(parent_pose), translation(pose)])
        })
        .collect()
}
