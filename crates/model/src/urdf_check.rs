//! Strict checks on the raw element tree, run before urdf-rs's typed parse.
//!
//! urdf-rs accepts `xyz="1 oops 2 3"` (it drops the token it cannot parse), NaN
//! and infinity, and defaults a missing `<limit>` or `<inertial>` to zeros. These
//! checks reject such input with the element, attribute and line named.

use crate::error::UrdfErrorKind;
use crate::xml::Element;

/// An error located at a line.
pub(crate) type Located = (Option<usize>, UrdfErrorKind);

/// Parses an optional finite number attribute.
pub(crate) fn number(el: &Element, attr: &str, ctx: &str) -> Result<Option<f64>, Located> {
    let Some(text) = el.attr(attr) else {
        return Ok(None);
    };
    parse_finite(text, attr, ctx)
        .map(Some)
        .map_err(|k| (Some(el.line), k))
}

/// Parses a required finite number attribute.
pub(crate) fn required_number(el: &Element, attr: &str, ctx: &str) -> Result<f64, Located> {
    number(el, attr, ctx)?.ok_or_else(|| {
        (
            Some(el.line),
            UrdfErrorKind::MissingAttribute {
                element: ctx.to_owned(),
                attribute: attr.to_owned(),
            },
        )
    })
}

fn parse_finite(text: &str, attr: &str, ctx: &str) -> Result<f64, UrdfErrorKind> {
    let v: f64 = text
        .trim()
        .parse()
        .map_err(|_| UrdfErrorKind::InvalidNumber {
            element: ctx.to_owned(),
            attribute: attr.to_owned(),
            value: text.to_owned(),
            expected: "a number".into(),
        })?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(UrdfErrorKind::NonFinite {
            element: ctx.to_owned(),
            attribute: attr.to_owned(),
            value: text.to_owned(),
        })
    }
}

/// Parses an optional attribute of exactly `N` finite numbers.
pub(crate) fn numbers<const N: usize>(
    el: &Element,
    attr: &str,
    ctx: &str,
) -> Result<Option<[f64; N]>, Located> {
    let Some(text) = el.attr(attr) else {
        return Ok(None);
    };
    let located = |k| (Some(el.line), k);
    let mut out = [0.0; N];
    let mut count = 0usize;
    for token in text.split_whitespace() {
        if count >= N {
            count += 1;
            break;
        }
        let v = parse_finite(token, attr, ctx).map_err(|k| match k {
            UrdfErrorKind::InvalidNumber { .. } => UrdfErrorKind::InvalidNumber {
                element: ctx.to_owned(),
                attribute: attr.to_owned(),
                value: text.to_owned(),
                expected: format!("{N} numbers"),
            },
            UrdfErrorKind::NonFinite { .. } => UrdfErrorKind::NonFinite {
                element: ctx.to_owned(),
                attribute: attr.to_owned(),
                value: text.to_owned(),
            },
            other => other,
        });
        let v = v.map_err(located)?;
        if let Some(slot) = out.get_mut(count) {
            *slot = v;
        }
        count += 1;
    }
    if count != N {
        return Err(located(UrdfErrorKind::InvalidNumber {
            element: ctx.to_owned(),
            attribute: attr.to_owned(),
            value: text.to_owned(),
            expected: format!("{N} numbers"),
        }));
    }
    Ok(Some(out))
}

/// A required string attribute.
pub(crate) fn required_attr<'a>(
    el: &'a Element,
    attr: &str,
    ctx: &str,
) -> Result<&'a str, Located> {
    el.attr(attr).ok_or_else(|| {
        (
            Some(el.line),
            UrdfErrorKind::MissingAttribute {
                element: ctx.to_owned(),
                attribute: attr.to_owned(),
            },
        )
    })
}

/// A required child element.
pub(crate) fn required_child<'a>(
    el: &'a Element,
    tag: &str,
    ctx: &str,
) -> Result<&'a Element, Located> {
    el.child(tag).ok_or_else(|| {
        (
            Some(el.line),
            UrdfErrorKind::MissingElement {
                element: ctx.to_owned(),
                child: tag.to_owned(),
            },
        )
    })
}

/// Checks `<origin>` (if present) under `el`.
fn check_origin(el: &Element, ctx: &str) -> Result<(), Located> {
    if let Some(origin) = el.child("origin") {
        let c = format!("{ctx} <origin>");
        numbers::<3>(origin, "xyz", &c)?;
        numbers::<3>(origin, "rpy", &c)?;
        numbers::<4>(origin, "quat_xyzw", &c)?;
    }
    Ok(())
}

/// Checks one `<link>` element.
pub(crate) fn check_link(el: &Element, name: &str) -> Result<(), Located> {
    let ctx = format!("link '{name}'");
    if let Some(inertial) = el.child("inertial") {
        let c = format!("{ctx} <inertial>");
        check_origin(inertial, &c)?;
        let mass = required_child(inertial, "mass", &c)?;
        required_number(mass, "value", &format!("{c} <mass>"))?;
        let inertia = required_child(inertial, "inertia", &c)?;
        let ci = format!("{c} <inertia>");
        for a in ["ixx", "ixy", "ixz", "iyy", "iyz", "izz"] {
            required_number(inertia, a, &ci)?;
        }
    }
    for (tag, shapes) in [
        ("visual", el.children_named("visual").collect::<Vec<_>>()),
        ("collision", el.children_named("collision").collect()),
    ] {
        for shape in shapes {
            let c = format!("{ctx} <{tag}>");
            check_origin(shape, &c)?;
            let geometry = required_child(shape, "geometry", &c)?;
            check_geometry(geometry, &format!("{c} <geometry>"))?;
            if let Some(color) = shape.child("material").and_then(|m| m.child("color")) {
                numbers::<4>(color, "rgba", &format!("{c} <material><color>"))?;
            }
        }
    }
    Ok(())
}

fn check_geometry(g: &Element, ctx: &str) -> Result<(), Located> {
    let shape = g
        .children
        .iter()
        .find(|c| {
            matches!(
                c.name.as_str(),
                "box" | "cylinder" | "sphere" | "mesh" | "capsule"
            )
        })
        .ok_or_else(|| {
            (
                Some(g.line),
                UrdfErrorKind::InvalidGeometry {
                    element: ctx.to_owned(),
                    fault: "no <box>, <cylinder>, <sphere>, <capsule> or <mesh> inside".into(),
                },
            )
        })?;
    let c = format!("{ctx} <{}>", shape.name);
    let bad = |fault: String| {
        (
            Some(shape.line),
            UrdfErrorKind::InvalidGeometry {
                element: c.clone(),
                fault,
            },
        )
    };
    match shape.name.as_str() {
        "box" => {
            let size =
                numbers::<3>(shape, "size", &c)?.ok_or_else(|| bad("'size' is missing".into()))?;
            if size.iter().any(|&s| s < 0.0) {
                return Err(bad(format!("size {size:?} has a negative side")));
            }
        }
        "cylinder" | "capsule" => {
            let r = required_number(shape, "radius", &c)?;
            let l = required_number(shape, "length", &c)?;
            if r < 0.0 || l < 0.0 {
                return Err(bad(format!("radius {r} / length {l} is negative")));
            }
        }
        "sphere" => {
            let r = required_number(shape, "radius", &c)?;
            if r < 0.0 {
                return Err(bad(format!("radius {r} is negative")));
            }
        }
        _ => {
            required_attr(shape, "filename", &c)?;
            numbers::<3>(shape, "scale", &c)?;
        }
    }
    Ok(())
}

/// Checks one `<joint>` element.
pub(crate) fn check_joint(el: &Element, name: &str) -> Result<(), Located> {
    let ctx = format!("joint '{name}'");
    let ty = required_attr(el, "type", &ctx)?;
    match ty {
        "revolute" | "continuous" | "prismatic" | "fixed" => {}
        "floating" | "planar" | "spherical" => {
            return Err((
                Some(el.line),
                UrdfErrorKind::UnsupportedJointType {
                    joint: name.to_owned(),
                    found: ty.to_owned(),
                },
            ));
        }
        other => {
            return Err((
                Some(el.line),
                UrdfErrorKind::UnknownJointType {
                    joint: name.to_owned(),
                    found: other.to_owned(),
                },
            ));
        }
    }
    check_origin(el, &ctx)?;
    for role in ["parent", "child"] {
        let e = required_child(el, role, &ctx)?;
        required_attr(e, "link", &format!("{ctx} <{role}>"))?;
    }
    if let Some(axis) = el.child("axis") {
        let c = format!("{ctx} <axis>");
        if numbers::<3>(axis, "xyz", &c)?.is_none() {
            return Err((
                Some(axis.line),
                UrdfErrorKind::MissingAttribute {
                    element: c,
                    attribute: "xyz".into(),
                },
            ));
        }
    }
    let limit = el.child("limit");
    let needs_limit = matches!(ty, "revolute" | "prismatic");
    match limit {
        None if needs_limit => {
            return Err((
                Some(el.line),
                UrdfErrorKind::MissingLimit {
                    joint: name.to_owned(),
                    joint_type: if ty == "revolute" {
                        "revolute"
                    } else {
                        "prismatic"
                    },
                },
            ));
        }
        None => {}
        Some(limit) => {
            let c = format!("{ctx} <limit>");
            for a in ["effort", "velocity"] {
                if ty != "fixed" {
                    required_number(limit, a, &c)?;
                }
            }
            for a in ["lower", "upper"] {
                if needs_limit {
                    required_number(limit, a, &c)?;
                } else {
                    number(limit, a, &c)?;
                }
            }
            for a in ["acceleration", "deceleration", "jerk"] {
                number(limit, a, &c)?;
            }
        }
    }
    if let Some(d) = el.child("dynamics") {
        let c = format!("{ctx} <dynamics>");
        number(d, "damping", &c)?;
        number(d, "friction", &c)?;
    }
    if let Some(m) = el.child("mimic") {
        let c = format!("{ctx} <mimic>");
        required_attr(m, "joint", &c)?;
        number(m, "multiplier", &c)?;
        number(m, "offset", &c)?;
    }
    Ok(())
}
