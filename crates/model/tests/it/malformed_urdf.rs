//! The malformed-URDF corpus: every file in tests/malformed/ gives its own
//! specific error (never a panic), and the message names the file.

use crate::common::path;
use feasible_model::{Robot, UrdfErrorKind as K};

/// Expected fault per corpus file.
fn expected(name: &str) -> Option<fn(&K) -> bool> {
    Some(match name {
        "xml_unclosed_tag" | "xml_mismatched_tag" | "xml_garbage" | "xml_empty_file" => {
            |k| matches!(k, K::Xml { .. })
        }
        "not_a_robot" => |k| matches!(k, K::NotARobot { found } if found == "sdf"),
        "no_links" => |k| matches!(k, K::NoLinks),
        "unknown_parent_link" => {
            |k| matches!(k, K::UnknownLink { role: "parent", link, .. } if link == "bse")
        }
        "unknown_child_link" => {
            |k| matches!(k, K::UnknownLink { role: "child", link, .. } if link == "arm")
        }
        "cycle" => |k| matches!(k, K::Cycle { .. }),
        "multiple_roots" => |k| matches!(k, K::MultipleRoots { roots } if roots.len() == 2),
        "multiple_parents" => |k| matches!(k, K::MultipleParents { link, .. } if link == "b"),
        "self_loop" => |k| matches!(k, K::SelfLoop { .. }),
        "massless_moving_body" | "zero_mass_moving_body" => {
            |k| matches!(k, K::MasslessMovingBody { joint, link, .. } if joint == "j1" && link == "a")
        }
        "negative_mass" => |k| matches!(k, K::InvalidMass { mass, .. } if *mass == -2.0),
        "inertia_not_positive_definite" | "inertia_off_diagonal_indefinite" => {
            |k| matches!(k, K::InertiaNegativeMoment { link, .. } if link == "a")
        }
        "inertia_triangle_inequality" => |k| matches!(k, K::InertiaTriangleInequality { .. }),
        "nan_in_origin" => |k| matches!(k, K::NonFinite { attribute, .. } if attribute == "xyz"),
        "inf_mass" => |k| matches!(k, K::NonFinite { attribute, .. } if attribute == "value"),
        "huge_number_overflows" => {
            |k| matches!(k, K::NonFinite { attribute, .. } if attribute == "upper")
        }
        "bad_vector_token" | "short_vector" | "xacro_unexpanded" => {
            |k| matches!(k, K::InvalidNumber { attribute, .. } if attribute == "xyz")
        }
        "bad_number" => |k| matches!(k, K::InvalidNumber { attribute, .. } if attribute == "value"),
        "revolute_without_limit" => |k| {
            matches!(
                k,
                K::MissingLimit {
                    joint_type: "revolute",
                    ..
                }
            )
        },
        "prismatic_without_limit" => |k| {
            matches!(
                k,
                K::MissingLimit {
                    joint_type: "prismatic",
                    ..
                }
            )
        },
        "limit_without_velocity" => {
            |k| matches!(k, K::MissingAttribute { attribute, .. } if attribute == "velocity")
        }
        "limit_lower_above_upper" | "limit_negative_velocity" => {
            |k| matches!(k, K::InvalidLimit { .. })
        }
        "floating_joint" => {
            |k| matches!(k, K::UnsupportedJointType { found, .. } if found == "floating")
        }
        "planar_joint" => {
            |k| matches!(k, K::UnsupportedJointType { found, .. } if found == "planar")
        }
        "unknown_joint_type" => {
            |k| matches!(k, K::UnknownJointType { found, .. } if found == "revolut")
        }
        "mimic_missing_leader" => {
            |k| matches!(k, K::MimicLeaderMissing { leader, .. } if leader == "j9")
        }
        "mimic_of_fixed_joint" => |k| matches!(k, K::InvalidMimic { .. }),
        "mimic_cycle" => |k| matches!(k, K::MimicCycle { .. }),
        "zero_axis" => |k| matches!(k, K::ZeroAxis { .. }),
        "duplicate_link" => |k| matches!(k, K::DuplicateLink { link } if link == "a"),
        "duplicate_joint" => |k| matches!(k, K::DuplicateJoint { joint } if joint == "j1"),
        "missing_joint_name" => {
            |k| matches!(k, K::MissingAttribute { attribute, .. } if attribute == "name")
        }
        "inertial_without_inertia" => {
            |k| matches!(k, K::MissingElement { child, .. } if child == "inertia")
        }
        "negative_damping" => |k| {
            matches!(
                k,
                K::NegativeDynamics {
                    attribute: "damping",
                    ..
                }
            )
        },
        "empty_geometry" | "negative_box_size" => |k| matches!(k, K::InvalidGeometry { .. }),
        "too_deep" => |k| matches!(k, K::TooDeep { .. }),
        _ => return None,
    })
}

#[test]
fn every_malformed_file_gives_its_specific_error() {
    let dir = path("tests/malformed");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("corpus dir")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "urdf"))
        .collect();
    files.sort();
    assert!(files.len() >= 20, "corpus has {} files", files.len());
    for file in &files {
        let stem = file
            .file_stem()
            .and_then(|s| s.to_str())
            .expect("name")
            .to_owned();
        let check = expected(&stem)
            .unwrap_or_else(|| panic!("{stem}: no expectation for this corpus file"));
        let err = match Robot::from_urdf_file(file) {
            Ok(_) => panic!("{stem}: loaded, expected an error"),
            Err(e) => e,
        };
        assert!(
            check(err.kind()),
            "{stem}: unexpected error {:?}\n  message: {err}",
            err.kind()
        );
        let msg = err.to_string();
        assert!(
            msg.contains(&format!("{stem}.urdf")),
            "{stem}: message does not name the file: {msg}"
        );
        println!("{msg}");
    }
}

#[test]
fn missing_file_is_an_io_error() {
    let err =
        Robot::from_urdf_file(path("tests/malformed/does_not_exist.urdf")).expect_err("missing");
    assert!(matches!(err.kind(), K::Io { .. }));
    assert!(err.to_string().contains("does_not_exist.urdf"));
}

#[test]
fn errors_carry_the_line_of_the_element() {
    let err = Robot::from_urdf_file(path("tests/malformed/revolute_without_limit.urdf"))
        .expect_err("bad");
    // The joint is on line 6 of that file.
    assert_eq!(err.line, Some(6), "{err}");
    assert!(
        err.to_string()
            .contains("revolute_without_limit.urdf:6: joint 'j1'"),
        "{err}"
    );
}
