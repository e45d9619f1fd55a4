//! URDF text -> validated description (links, joints, tree), via urdf-rs plus
//! the strict raw checks of [`crate::urdf_check`].

use std::collections::HashMap;

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use crate::error::{UrdfError, UrdfErrorKind};
use crate::joint::{Joint, JointKind, JointLimits, Mimic};
use crate::link::{Geometry, Link, LinkInertial, Shape};
use crate::spatial::Pose;
use crate::urdf_check::{Located, check_joint, check_link, required_attr};
use crate::xml::{self, Element};

/// Relative tolerance of the inertia triangle inequality `I1 + I2 >= I3`
/// (rounded values in published files).
const TRIANGLE_TOLERANCE: f64 = 1e-6;

/// A URDF that passed every check: links, joints, and the tree structure.
#[derive(Clone, Debug)]
pub(crate) struct Description {
    pub name: String,
    pub source_name: String,
    pub links: Vec<Link>,
    pub joints: Vec<Joint>,
    pub joint_lines: Vec<Option<usize>>,
    pub root: usize,
    /// Child joints of each link, in document order.
    pub child_joints: Vec<Vec<usize>>,
}

impl Description {
    /// An error for this description's source, at `line`.
    pub(crate) fn error(&self, line: Option<usize>, kind: UrdfErrorKind) -> UrdfError {
        UrdfError {
            source_name: self.source_name.clone(),
            line,
            kind: Box::new(kind),
        }
    }
}

/// Parses and validates `text`; `source_name` is used in error messages.
pub(crate) fn parse(text: &str, source_name: &str) -> Result<Description, UrdfError> {
    let err = |(line, kind): Located| UrdfError {
        source_name: source_name.to_owned(),
        line,
        kind: Box::new(kind),
    };
    let root = xml::parse(text).map_err(err)?;
    if root.name != "robot" {
        return Err(err((
            Some(root.line),
            UrdfErrorKind::NotARobot {
                found: root.name.clone(),
            },
        )));
    }
    let raw_links: Vec<&Element> = root.children_named("link").collect();
    let raw_joints: Vec<&Element> = root.children_named("joint").collect();
    if raw_links.is_empty() {
        return Err(err((Some(root.line), UrdfErrorKind::NoLinks)));
    }
    let mut link_index = HashMap::new();
    for (i, el) in raw_links.iter().enumerate() {
        let name = required_attr(el, "name", "<link>").map_err(err)?;
        if link_index.insert(name.to_owned(), i).is_some() {
            return Err(err((
                Some(el.line),
                UrdfErrorKind::DuplicateLink { link: name.into() },
            )));
        }
        check_link(el, name).map_err(err)?;
    }
    let mut joint_index = HashMap::new();
    for (i, el) in raw_joints.iter().enumerate() {
        let name = required_attr(el, "name", "<joint>").map_err(err)?;
        if joint_index.insert(name.to_owned(), i).is_some() {
            return Err(err((
                Some(el.line),
                UrdfErrorKind::DuplicateJoint { joint: name.into() },
            )));
        }
        check_joint(el, name).map_err(err)?;
    }

    // The typed parse. urdf-rs is not expected to panic on input our checks
    // passed, but a panic must not escape the loader.
    let typed = std::panic::catch_unwind(|| urdf_rs::read_from_string(text))
        .map_err(|_| {
            err((
                None,
                UrdfErrorKind::Parse {
                    message: "urdf-rs panicked on this document".into(),
                },
            ))
        })?
        .map_err(|e| {
            err((
                None,
                UrdfErrorKind::Parse {
                    message: e.to_string(),
                },
            ))
        })?;
    if typed.links.len() != raw_links.len() || typed.joints.len() != raw_joints.len() {
        return Err(err((
            None,
            UrdfErrorKind::Parse {
                message: format!(
                    "urdf-rs read {} links and {} joints, the document has {} and {}",
                    typed.links.len(),
                    typed.joints.len(),
                    raw_links.len(),
                    raw_joints.len()
                ),
            },
        )));
    }
    let materials: HashMap<&str, [f64; 4]> = typed
        .materials
        .iter()
        .filter_map(|m| m.color.as_ref().map(|c| (m.name.as_str(), c.rgba.0)))
        .collect();

    let mut links = Vec::with_capacity(raw_links.len());
    for (raw, ul) in raw_links.iter().zip(&typed.links) {
        links.push(convert_link(raw, ul, &materials).map_err(err)?);
    }
    let mut joints = Vec::with_capacity(raw_joints.len());
    for (raw, uj) in raw_joints.iter().zip(&typed.joints) {
        joints.push(convert_joint(raw, uj, &link_index).map_err(err)?);
    }
    let joint_lines: Vec<Option<usize>> = raw_joints.iter().map(|e| Some(e.line)).collect();
    let link_lines: Vec<Option<usize>> = raw_links.iter().map(|e| Some(e.line)).collect();

    // Tree structure.
    let mut parent_joint: Vec<Option<usize>> = vec![None; links.len()];
    let mut child_joints: Vec<Vec<usize>> = vec![Vec::new(); links.len()];
    for (j, joint) in joints.iter().enumerate() {
        let line = joint_lines.get(j).copied().flatten();
        if joint.parent == joint.child {
            return Err(err((
                line,
                UrdfErrorKind::SelfLoop {
                    joint: joint.name.clone(),
                    link: link_name(&links, joint.child),
                },
            )));
        }
        match parent_joint.get_mut(joint.child) {
            Some(Some(first)) => {
                return Err(err((
                    line,
                    UrdfErrorKind::MultipleParents {
                        link: link_name(&links, joint.child),
                        first: joints
                            .get(*first)
                            .map(|f| f.name.clone())
                            .unwrap_or_default(),
                        second: joint.name.clone(),
                    },
                )));
            }
            Some(slot) => *slot = Some(j),
            None => {}
        }
        if let Some(c) = child_joints.get_mut(joint.parent) {
            c.push(j);
        }
    }
    let roots: Vec<usize> = (0..links.len())
        .filter(|&l| parent_joint.get(l).is_some_and(Option::is_none))
        .collect();
    let root_link = match roots.as_slice() {
        [] => {
            return Err(err((
                None,
                UrdfErrorKind::Cycle {
                    link: link_name(&links, 0),
                },
            )));
        }
        [r] => *r,
        many => {
            return Err(err((
                None,
                UrdfErrorKind::MultipleRoots {
                    roots: many.iter().map(|&l| link_name(&links, l)).collect(),
                },
            )));
        }
    };
    // Every link has at most one parent and exactly one link has none: a link
    // not reachable from the root lies on a cycle.
    let mut reached = vec![false; links.len()];
    let mut stack = vec![root_link];
    while let Some(l) = stack.pop() {
        if let Some(r) = reached.get_mut(l) {
            *r = true;
        }
        for &j in child_joints.get(l).map_or(&[][..], Vec::as_slice) {
            if let Some(joint) = joints.get(j)
                && !reached.get(joint.child).copied().unwrap_or(true)
            {
                stack.push(joint.child);
            }
        }
    }
    if let Some(l) = reached.iter().position(|r| !r) {
        return Err(err((
            link_lines.get(l).copied().flatten(),
            UrdfErrorKind::Cycle {
                link: link_name(&links, l),
            },
        )));
    }
    check_mimics(&joints, &joint_index, &joint_lines).map_err(err)?;

    Ok(Description {
        name: typed.name,
        source_name: source_name.to_owned(),
        links,
        joints,
        joint_lines,
        root: root_link,
        child_joints,
    })
}

fn link_name(links: &[Link], i: usize) -> String {
    links.get(i).map(|l| l.name.clone()).unwrap_or_default()
}

fn pose(p: &urdf_rs::Pose) -> Pose {
    Pose::from_xyz_rpy(p.xyz.0, p.rpy.0)
}

fn convert_geometry(g: &urdf_rs::Geometry) -> Geometry {
    match g {
        urdf_rs::Geometry::Box { size } => Geometry::Box { size: size.0 },
        urdf_rs::Geometry::Cylinder { radius, length } => Geometry::Cylinder {
            radius: *radius,
            length: *length,
        },
        urdf_rs::Geometry::Capsule { radius, length } => Geometry::Capsule {
            radius: *radius,
            length: *length,
        },
        urdf_rs::Geometry::Sphere { radius } => Geometry::Sphere { radius: *radius },
        urdf_rs::Geometry::Mesh { filename, scale } => Geometry::Mesh {
            filename: filename.clone(),
            scale: scale.map_or([1.0; 3], |s| s.0),
        },
    }
}

fn convert_link(
    raw: &Element,
    ul: &urdf_rs::Link,
    materials: &HashMap<&str, [f64; 4]>,
) -> Result<Link, Located> {
    let name = ul.name.clone();
    let line = Some(raw.line);
    let inertial = if raw.child("inertial").is_some() {
        let i = &ul.inertial;
        let t = &i.inertia;
        let tensor = Matrix3::new(
            t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
        );
        let mass = i.mass.value;
        check_inertia(&name, mass, &tensor).map_err(|k| (line, k))?;
        let p = pose(&i.origin);
        Some(LinkInertial {
            mass,
            link_from_inertial: p.to_isometry(),
            inertia: tensor,
            link_from_inertial_pose: p,
        })
    } else {
        None
    };
    let visuals = ul
        .visual
        .iter()
        .map(|v| Shape {
            name: v.name.clone(),
            link_from_shape: pose(&v.origin).to_isometry(),
            geometry: convert_geometry(&v.geometry),
            rgba: v.material.as_ref().and_then(|m| {
                m.color
                    .as_ref()
                    .map(|c| c.rgba.0)
                    .or_else(|| materials.get(m.name.as_str()).copied())
            }),
        })
        .collect();
    let collisions = ul
        .collision
        .iter()
        .map(|c| Shape {
            name: c.name.clone(),
            link_from_shape: pose(&c.origin).to_isometry(),
            geometry: convert_geometry(&c.geometry),
            rgba: None,
        })
        .collect();
    Ok(Link {
        name,
        inertial,
        visuals,
        collisions,
    })
}

/// Mass and inertia checks for one link.
fn check_inertia(link: &str, mass: f64, tensor: &Matrix3<f64>) -> Result<(), UrdfErrorKind> {
    let is_zero = tensor.iter().all(|&v| v == 0.0);
    if mass < 0.0 || (mass == 0.0 && !is_zero) {
        return Err(UrdfErrorKind::InvalidMass {
            link: link.to_owned(),
            mass,
        });
    }
    if mass == 0.0 {
        return Ok(());
    }
    let eig = SymmetricEigen::new(*tensor);
    let mut m = [eig.eigenvalues[0], eig.eigenvalues[1], eig.eigenvalues[2]];
    m.sort_by(f64::total_cmp);
    // Positive semi-definite, as Pinocchio and KDL accept: vendor files attach tool and
    // frame links with a zero tensor (and a tiny mass) by fixed joints. A zero tensor's
    // eigenvalues come out as tiny negatives of rounding size, hence the relative slack.
    let rounding = 1e-12 * m[2].abs().max(m[0].abs());
    if m[0] < -rounding || m.iter().any(|v| !v.is_finite()) {
        return Err(UrdfErrorKind::InertiaNegativeMoment {
            link: link.to_owned(),
            moments: m,
        });
    }
    if m[0] + m[1] < m[2] * (1.0 - TRIANGLE_TOLERANCE) {
        return Err(UrdfErrorKind::InertiaTriangleInequality {
            link: link.to_owned(),
            moments: m,
        });
    }
    Ok(())
}

fn convert_joint(
    raw: &Element,
    uj: &urdf_rs::Joint,
    link_index: &HashMap<String, usize>,
) -> Result<Joint, Located> {
    let name = uj.name.clone();
    let line = Some(raw.line);
    let located = |k| (line, k);
    let kind = match uj.joint_type {
        urdf_rs::JointType::Revolute => JointKind::Revolute,
        urdf_rs::JointType::Continuous => JointKind::Continuous,
        urdf_rs::JointType::Prismatic => JointKind::Prismatic,
        urdf_rs::JointType::Fixed => JointKind::Fixed,
        ref other => {
            return Err(located(UrdfErrorKind::UnsupportedJointType {
                joint: name,
                found: format!("{other:?}").to_lowercase(),
            }));
        }
    };
    let lookup = |role: &'static str, link: &str| {
        link_index.get(link).copied().ok_or_else(|| {
            located(UrdfErrorKind::UnknownLink {
                joint: name.clone(),
                role,
                link: link.to_owned(),
            })
        })
    };
    let parent = lookup("parent", &uj.parent.link)?;
    let child = lookup("child", &uj.child.link)?;
    let axis_raw = Vector3::from(uj.axis.xyz.0);
    let norm = axis_raw.norm();
    let axis = if kind.is_moving() {
        if !(norm > 0.0 && norm.is_finite()) {
            return Err(located(UrdfErrorKind::ZeroAxis { joint: name }));
        }
        axis_raw / norm
    } else if norm > 0.0 && norm.is_finite() {
        axis_raw / norm
    } else {
        Vector3::x()
    };
    let has_limit = raw.child("limit").is_some();
    let l = &uj.limit;
    let limits = match kind {
        JointKind::Revolute | JointKind::Prismatic => {
            if l.lower > l.upper {
                return Err(located(UrdfErrorKind::InvalidLimit {
                    joint: name,
                    fault: format!("lower {} > upper {}", l.lower, l.upper),
                }));
            }
            Some(JointLimits {
                lower: l.lower,
                upper: l.upper,
                velocity: l.velocity,
                effort: l.effort,
            })
        }
        JointKind::Continuous => Some(JointLimits {
            lower: f64::NEG_INFINITY,
            upper: f64::INFINITY,
            velocity: if has_limit { l.velocity } else { f64::INFINITY },
            effort: if has_limit { l.effort } else { f64::INFINITY },
        }),
        JointKind::Fixed => None,
    };
    if let Some(lim) = &limits {
        for (what, v) in [("velocity", lim.velocity), ("effort", lim.effort)] {
            if v < 0.0 {
                return Err(located(UrdfErrorKind::InvalidLimit {
                    joint: name,
                    fault: format!("{what} {v} is negative"),
                }));
            }
        }
    }
    let (damping, friction) = uj
        .dynamics
        .as_ref()
        .map_or((0.0, 0.0), |d| (d.damping, d.friction));
    for (attribute, value) in [("damping", damping), ("friction", friction)] {
        if value < 0.0 {
            return Err(located(UrdfErrorKind::NegativeDynamics {
                joint: name,
                attribute,
                value,
            }));
        }
    }
    let mimic = if kind.is_moving() {
        uj.mimic.as_ref().map(|m| Mimic {
            leader: m.joint.clone(),
            multiplier: m.multiplier.unwrap_or(1.0),
            offset: m.offset.unwrap_or(0.0),
        })
    } else {
        None
    };
    let origin = pose(&uj.origin);
    Ok(Joint {
        name,
        kind,
        parent,
        child,
        parent_from_joint: origin.to_isometry(),
        axis,
        limits,
        damping,
        friction,
        mimic,
        locked: None,
        origin,
    })
}

fn check_mimics(
    joints: &[Joint],
    joint_index: &HashMap<String, usize>,
    lines: &[Option<usize>],
) -> Result<(), Located> {
    for (j, joint) in joints.iter().enumerate() {
        let Some(m) = &joint.mimic else { continue };
        let line = lines.get(j).copied().flatten();
        let Some(&leader) = joint_index.get(&m.leader) else {
            return Err((
                line,
                UrdfErrorKind::MimicLeaderMissing {
                    joint: joint.name.clone(),
                    leader: m.leader.clone(),
                },
            ));
        };
        let fault = if leader == j {
            Some("is the joint itself")
        } else if !joints.get(leader).is_some_and(|l| l.kind.is_moving()) {
            Some("is a fixed joint")
        } else {
            None
        };
        if let Some(fault) = fault {
            return Err((
                line,
                UrdfErrorKind::InvalidMimic {
                    joint: joint.name.clone(),
                    leader: m.leader.clone(),
                    fault,
                },
            ));
        }
        // Follow the chain of leaders; more steps than joints means a loop.
        let mut current = leader;
        for _ in 0..=joints.len() {
            match joints.get(current).and_then(|l| l.mimic.as_ref()) {
                Some(next) => match joint_index.get(&next.leader) {
                    Some(&n) => current = n,
                    None => break,
                },
                None => break,
            }
            if current == j {
                return Err((
                    line,
                    UrdfErrorKind::MimicCycle {
                        joint: joint.name.clone(),
                    },
                ));
            }
        }
    }
    Ok(())
}
