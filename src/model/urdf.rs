//! URDF text → [`Robot`].
//!
//! [`parse`] runs the streaming [`super::prescan`] first, then reads the elements into
//! urdf-rs's types ([`super::elements`]), then checks every semantic rule once. It never panics and never touches the file system: mesh
//! paths are kept as strings and never resolved.
//!
//! Lenient where real files are wrong but harmless, each time with a warning naming the
//! element: a mimic of a missing or non-moving joint, or on a fixed joint, is ignored (the
//! joint is independent); a `<visual>` or `<collision>` without usable geometry and a
//! `<texture>` without filename are dropped before the elements are read; an inertia whose
//! moments are valid but whose products make it indefinite has its negative principal
//! moments set to zero. Strict where the text is meaningless or unsafe: malformed XML
//! (a raw `<` in an attribute, an unknown entity), a DOCTYPE, xacro, a quaternion whose
//! norm is not 1, a negative mass or moment of inertia, the structural rules of the tree.

use std::collections::HashMap;

use nalgebra::{Matrix3, SymmetricEigen, Unit, Vector3};

use super::error::{clip, element_name};
use super::prescan::{self, ScanLimits, ScanReport};
use super::{Geometry, Inertial, Joint, JointKind, Limits, Link, Mimic, Origin, Robot, UrdfError, Visual};

/// Round-off accepted in an inertia tensor: a principal moment (or a moment about an axis)
/// down to `-(INERTIA_PSD_TOLERANCE · (|ixx| + |iyy| + |izz|) + INERTIA_ABSOLUTE_TOLERANCE)`.
const INERTIA_PSD_TOLERANCE: f64 = 1e-6;
/// Absolute part of the round-off accepted in an inertia tensor, in kg·m² (exporters write
/// values such as `-5.4e-20` for a zero moment).
const INERTIA_ABSOLUTE_TOLERANCE: f64 = 1e-12;
/// Axes shorter than this are zero.
const MIN_AXIS_NORM: f64 = 1e-12;

/// Parses and validates URDF bytes into a [`Robot`].
pub fn parse(bytes: &[u8], limits: &ScanLimits) -> Result<Robot, UrdfError> {
    let text = std::str::from_utf8(bytes).map_err(|e| UrdfError::NotUtf8 {
        position: e.valid_up_to(),
        utf16: bytes.starts_with(&[0xFF, 0xFE]) || bytes.starts_with(&[0xFE, 0xFF]),
    })?;
    let report = prescan::scan(text, limits)?;
    check_joint_types(&report)?;
    let raw = super::elements::read(&report.kept_text(text))?;
    convert(raw, &report)
}

fn joint_element(name: &str) -> String {
    element_name("joint", name)
}

fn link_element(name: &str) -> String {
    element_name("link", name)
}

fn check_joint_types(report: &ScanReport) -> Result<(), UrdfError> {
    for facts in &report.joints {
        let name = &facts.name;
        if name.is_empty() {
            return Err(UrdfError::invalid("joint", "a <joint> has no name"));
        }
        match facts.type_attr.as_deref() {
            None => return Err(UrdfError::invalid(joint_element(name), "missing attribute 'type'")),
            Some("fixed" | "revolute" | "continuous" | "prismatic" | "floating" | "planar" | "spherical") => {}
            Some(other) => {
                return Err(UrdfError::invalid(
                    joint_element(name),
                    format!(
                        "unknown joint type '{}' (expected fixed, revolute, continuous, prismatic, floating, planar or spherical)",
                        clip(other, 40)
                    ),
                ))
            }
        }
    }
    Ok(())
}

fn finite3(element: &str, what: &str, v: &[f64; 3]) -> Result<[f64; 3], UrdfError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(*v)
    } else {
        Err(UrdfError::invalid(element, format!("{what} has a non-finite number")))
    }
}

/// The unit vector along `axis`, or `None` when it is shorter than [`MIN_AXIS_NORM`]. The
/// components are divided by the largest magnitude first, so an axis such as `1e200 0 0`
/// (whose squared norm overflows) is the x axis rather than the zero vector.
fn unit_axis(axis: Vector3<f64>) -> Option<Unit<Vector3<f64>>> {
    if axis.norm() <= MIN_AXIS_NORM {
        return None;
    }
    Some(Unit::new_normalize(axis / axis.amax()))
}

fn origin(element: &str, pose: &urdf_rs::Pose) -> Result<Origin, UrdfError> {
    Ok(Origin::new(
        finite3(element, "origin xyz", &pose.xyz)?,
        finite3(element, "origin rpy", &pose.rpy)?,
    ))
}

fn geometry(element: &str, g: &urdf_rs::Geometry) -> Result<Geometry, UrdfError> {
    let positive = |what: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(UrdfError::invalid(
                element,
                format!("{what} must be positive, got {v:?}"),
            ))
        }
    };
    Ok(match g {
        urdf_rs::Geometry::Box { size } => Geometry::Box {
            size: [
                positive("box size", size[0])?,
                positive("box size", size[1])?,
                positive("box size", size[2])?,
            ],
        },
        urdf_rs::Geometry::Cylinder { radius, length } => Geometry::Cylinder {
            radius: positive("cylinder radius", *radius)?,
            length: positive("cylinder length", *length)?,
        },
        urdf_rs::Geometry::Capsule { radius, length } => Geometry::Capsule {
            radius: positive("capsule radius", *radius)?,
            length: positive("capsule length", *length)?,
        },
        urdf_rs::Geometry::Sphere { radius } => Geometry::Sphere {
            radius: positive("sphere radius", *radius)?,
        },
        urdf_rs::Geometry::Mesh { filename, scale } => Geometry::Mesh {
            filename: clip(filename, 300),
            scale: finite3(element, "mesh scale", &scale.map(|s| s.0).unwrap_or([1.0; 3]))?,
        },
    })
}

fn color(element: &str, rgba: &[f64; 4]) -> Result<[f64; 4], UrdfError> {
    if rgba.iter().all(|c| c.is_finite()) {
        Ok(rgba.map(|c| c.clamp(0.0, 1.0)))
    } else {
        Err(UrdfError::invalid(element, "color rgba has a non-finite number"))
    }
}

/// Accepts round-off in an inertia tensor, refuses a negative moment about an axis, and
/// repairs (with a warning) a tensor whose moments are valid but whose products of inertia
/// make it indefinite, by setting its negative principal moments to zero.
fn inertial(element: &str, i: &urdf_rs::Inertial, warnings: &mut Vec<String>) -> Result<Option<Inertial>, UrdfError> {
    let t = &i.inertia;
    let values = [i.mass.value, t.ixx, t.ixy, t.ixz, t.iyy, t.iyz, t.izz];
    if values.iter().any(|v| !v.is_finite()) {
        return Err(UrdfError::invalid(element, "inertial has a non-finite number"));
    }
    let origin = origin(element, &i.origin)?;
    // urdf-rs fills a missing <inertial> with zeros: treat all-zero as absent.
    if values.iter().all(|v| *v == 0.0) && origin.xyz == [0.0; 3] && origin.rpy == [0.0; 3] {
        return Ok(None);
    }
    if i.mass.value < 0.0 {
        return Err(UrdfError::invalid(
            element,
            format!("mass must not be negative, got {:?}", i.mass.value),
        ));
    }
    let diagonal = [("ixx", t.ixx), ("iyy", t.iyy), ("izz", t.izz)];
    let scale: f64 = diagonal.iter().map(|(_, v)| v.abs()).sum();
    let tolerance = INERTIA_PSD_TOLERANCE * scale + INERTIA_ABSOLUTE_TOLERANCE;
    if let Some((what, v)) = diagonal.iter().find(|(_, v)| *v < -tolerance) {
        return Err(UrdfError::invalid(
            element,
            format!("inertia {what} must not be negative (a moment of inertia about an axis), got {v:?}"),
        ));
    }
    let mut inertia = Matrix3::new(t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz);
    let eigen = SymmetricEigen::new(inertia);
    let smallest = eigen.eigenvalues.min();
    if smallest < -tolerance {
        let trace = t.ixx + t.iyy + t.izz;
        warnings.push(clip(
            &format!(
                "{element}: inertia is not positive semi-definite (smallest principal moment {smallest:.3e} kg·m², trace {trace:.3e} kg·m²); its negative principal moments are set to zero"
            ),
            300,
        ));
        let clamped = eigen.eigenvalues.map(|v| v.max(0.0));
        inertia = eigen.eigenvectors * Matrix3::from_diagonal(&clamped) * eigen.eigenvectors.transpose();
        // Exactly symmetric, as the invariant says.
        inertia = (inertia + inertia.transpose()) * 0.5;
    }
    Ok(Some(Inertial {
        origin,
        mass: i.mass.value,
        inertia,
    }))
}

fn joint_kind(t: &urdf_rs::JointType) -> JointKind {
    match t {
        urdf_rs::JointType::Revolute => JointKind::Revolute,
        urdf_rs::JointType::Continuous => JointKind::Continuous,
        urdf_rs::JointType::Prismatic => JointKind::Prismatic,
        urdf_rs::JointType::Fixed => JointKind::Fixed,
        urdf_rs::JointType::Floating => JointKind::Floating,
        urdf_rs::JointType::Planar => JointKind::Planar,
        urdf_rs::JointType::Spherical => JointKind::Spherical,
    }
}

/// Limits of a moving joint; infinite values only come from URDF 1.2's defaults for
/// omitted attributes (the pre-scan refuses written ones) and mean "unbounded".
fn limits(
    element: &str,
    kind: JointKind,
    limit: &urdf_rs::JointLimit,
    has_limit: bool,
    warnings: &mut Vec<String>,
) -> Result<Option<Limits>, UrdfError> {
    let bounded = |v: f64| v.is_finite().then_some(v);
    let non_negative = |what: &str, v: f64| {
        if v < 0.0 {
            Err(UrdfError::invalid(
                element,
                format!("limit {what} must not be negative, got {v:?}"),
            ))
        } else {
            Ok(bounded(v))
        }
    };
    match kind {
        JointKind::Fixed | JointKind::Floating | JointKind::Planar | JointKind::Spherical => Ok(None),
        JointKind::Continuous => Ok(Some(Limits {
            position: None,
            effort: if has_limit {
                non_negative("effort", limit.effort)?
            } else {
                None
            },
            velocity: if has_limit {
                non_negative("velocity", limit.velocity)?
            } else {
                None
            },
        })),
        JointKind::Revolute | JointKind::Prismatic => {
            if !has_limit {
                return Err(UrdfError::invalid(
                    element,
                    format!("a {} joint needs a <limit> element", kind.as_str()),
                ));
            }
            let (lower, upper) = (limit.lower, limit.upper);
            if lower.is_nan() || upper.is_nan() {
                return Err(UrdfError::invalid(element, "limit has a non-finite number"));
            }
            if lower > upper {
                return Err(UrdfError::invalid(
                    element,
                    format!("limit lower ({lower}) is greater than upper ({upper})"),
                ));
            }
            let effort = non_negative("effort", limit.effort)?;
            let velocity = non_negative("velocity", limit.velocity)?;
            let position = if !lower.is_finite() || !upper.is_finite() {
                None
            } else if kind == JointKind::Revolute && lower == 0.0 && upper == 0.0 {
                warnings.push(format!(
                    "{element}: revolute joint with lower = upper = 0 is treated as unlimited (as exporters such as SolidWorks' write free joints)"
                ));
                None
            } else {
                Some((lower, upper))
            };
            Ok(Some(Limits {
                position,
                effort,
                velocity,
            }))
        }
    }
}

fn convert(raw: urdf_rs::Robot, report: &ScanReport) -> Result<Robot, UrdfError> {
    if raw.name.trim().is_empty() {
        return Err(UrdfError::invalid("robot", "the <robot> element has no name"));
    }
    if raw.links.is_empty() {
        return Err(UrdfError::invalid("robot", "the robot has no <link>"));
    }
    let materials: HashMap<&str, [f64; 4]> = raw
        .materials
        .iter()
        .filter_map(|m| m.color.as_ref().map(|c| (m.name.as_str(), c.rgba.0)))
        .collect();

    let mut warnings = report.warnings.clone();
    let mut links = Vec::with_capacity(raw.links.len());
    let mut link_index = HashMap::with_capacity(raw.links.len());
    for l in &raw.links {
        let element = link_element(&l.name);
        if l.name.is_empty() {
            return Err(UrdfError::invalid("link", "a <link> has no name"));
        }
        if link_index.insert(l.name.clone(), links.len()).is_some() {
            return Err(UrdfError::invalid(element, "duplicate link name"));
        }
        let mut visuals = Vec::with_capacity(l.visual.len());
        for v in &l.visual {
            let rgba = match &v.material {
                Some(m) => match &m.color {
                    Some(c) => Some(c.rgba.0),
                    None => materials.get(m.name.as_str()).copied(),
                },
                None => None,
            };
            visuals.push(Visual {
                origin: origin(&element, &v.origin)?,
                geometry: geometry(&element, &v.geometry)?,
                color: rgba.map(|c| color(&element, &c)).transpose()?,
            });
        }
        for c in &l.collision {
            origin(&element, &c.origin)?;
            geometry(&element, &c.geometry)?;
        }
        links.push(Link {
            name: l.name.clone(),
            inertial: inertial(&element, &l.inertial, &mut warnings)?,
            visuals,
            parent_joint: None,
            child_joints: Vec::new(),
        });
    }

    let mut joints = Vec::with_capacity(raw.joints.len());
    let mut joint_index = HashMap::with_capacity(raw.joints.len());
    // The pre-scan saw the same top-level joints in the same order.
    let facts_by_order = report.joints.len() == raw.joints.len();
    for (index, j) in raw.joints.iter().enumerate() {
        let element = joint_element(&j.name);
        if joint_index.insert(j.name.clone(), joints.len()).is_some() {
            return Err(UrdfError::invalid(element, "duplicate joint name"));
        }
        let find = |role: &str, name: &str| {
            link_index
                .get(name)
                .copied()
                .ok_or_else(|| UrdfError::invalid(&element, format!("{role} link '{}' does not exist", clip(name, 80))))
        };
        let parent = find("parent", &j.parent.link)?;
        let child = find("child", &j.child.link)?;
        if parent == child {
            return Err(UrdfError::invalid(
                &element,
                "parent and child are the same link (a cycle)",
            ));
        }
        if let Some(other) = links[child].parent_joint {
            let other: &Joint = &joints[other];
            return Err(UrdfError::invalid(
                link_element(&j.child.link),
                format!(
                    "has two parents (joints '{}' and '{}')",
                    clip(&other.name, 80),
                    clip(&j.name, 80)
                ),
            ));
        }
        let kind = joint_kind(&j.joint_type);
        let axis_raw = Vector3::from(finite3(&element, "axis", &j.axis.xyz)?);
        let axis = match unit_axis(axis_raw) {
            Some(a) => a,
            None if kind == JointKind::Fixed => Vector3::x_axis(),
            None => {
                return Err(UrdfError::invalid(
                    &element,
                    format!("a {} joint needs a non-zero axis", kind.as_str()),
                ))
            }
        };
        let facts = if facts_by_order {
            report.joints.get(index)
        } else {
            report.joints.iter().find(|f| f.name == j.name)
        };
        let has_limit = facts.is_some_and(|f| f.has_limit);
        let limits = limits(&element, kind, &j.limit, has_limit, &mut warnings)?;
        links[child].parent_joint = Some(joints.len());
        links[parent].child_joints.push(joints.len());
        joints.push(Joint {
            name: j.name.clone(),
            kind,
            parent,
            child,
            origin: origin(&element, &j.origin)?,
            axis,
            limits,
            mimic: None,
        });
    }

    // Mimic relations need every joint's index first. A mimic that cannot mean anything
    // (its leader is missing or does not move, or the joint itself does not move) is
    // ignored with a warning, as Pinocchio and urdfdom-based tools load such files; a
    // self-mimic or a cycle of mimics is refused.
    for (index, j) in raw.joints.iter().enumerate() {
        let Some(m) = &j.mimic else { continue };
        let element = joint_element(&j.name);
        let leader_name = clip(&m.joint, 80);
        let Some(leader) = joint_index.get(&m.joint).copied() else {
            warnings.push(clip(
                &format!("{element}: mimics missing joint '{leader_name}'; treated as an independent joint"),
                300,
            ));
            continue;
        };
        if leader == index {
            return Err(UrdfError::invalid(&element, "mimics itself"));
        }
        if !joints[index].kind.is_single_dof() {
            warnings.push(clip(
                &format!(
                    "{element}: a {} joint cannot mimic joint '{leader_name}'; mimic ignored",
                    joints[index].kind.as_str()
                ),
                300,
            ));
            continue;
        }
        if !joints[leader].kind.is_single_dof() {
            warnings.push(clip(
                &format!(
                    "{element}: mimics joint '{leader_name}', which is {} and does not drive a single degree of freedom; treated as an independent joint",
                    joints[leader].kind.as_str()
                ),
                300,
            ));
            continue;
        }
        let multiplier = m.multiplier.unwrap_or(1.0);
        let offset = m.offset.unwrap_or(0.0);
        if !multiplier.is_finite() || !offset.is_finite() {
            return Err(UrdfError::invalid(&element, "mimic has a non-finite number"));
        }
        joints[index].mimic = Some(Mimic {
            leader,
            multiplier,
            offset,
        });
    }
    check_mimic_cycles(&joints)?;

    let (root, top_down) = find_root(&links, &joints)?;
    Ok(Robot {
        name: raw.name,
        links,
        joints,
        root,
        top_down,
        warnings,
        link_index,
        joint_index,
    })
}

fn check_mimic_cycles(joints: &[Joint]) -> Result<(), UrdfError> {
    // 0 = unvisited, 1 = on the current path, 2 = known to end at a non-mimic joint.
    let mut state = vec![0u8; joints.len()];
    let mut path = Vec::new();
    for start in 0..joints.len() {
        let mut j = start;
        while state[j] == 0 {
            state[j] = 1;
            path.push(j);
            match joints[j].mimic {
                Some(m) => j = m.leader,
                None => break,
            }
        }
        if state[j] == 1 && joints[j].mimic.is_some() {
            return Err(UrdfError::invalid(
                joint_element(&joints[j].name),
                "mimic relations form a cycle",
            ));
        }
        for p in path.drain(..) {
            state[p] = 2;
        }
    }
    Ok(())
}

/// The root link and the joints in parent-before-child order.
fn find_root(links: &[Link], joints: &[Joint]) -> Result<(usize, Vec<usize>), UrdfError> {
    let roots: Vec<usize> = (0..links.len()).filter(|&l| links[l].parent_joint.is_none()).collect();
    let root = match roots.as_slice() {
        [] => {
            return Err(UrdfError::invalid(
                "robot",
                "the joints form a cycle: every link has a parent",
            ))
        }
        [root] => *root,
        several => {
            let names: Vec<String> = several
                .iter()
                .take(4)
                .map(|&l| format!("'{}'", clip(&links[l].name, 60)))
                .collect();
            return Err(UrdfError::invalid(
                "robot",
                format!(
                    "more than one root link ({} roots: {}{})",
                    several.len(),
                    names.join(", "),
                    if several.len() > 4 { ", …" } else { "" }
                ),
            ));
        }
    };
    // One root and one parent per link: every link is reachable unless a cycle hangs apart.
    let mut seen = vec![false; links.len()];
    let mut stack = vec![root];
    let mut top_down = Vec::with_capacity(joints.len());
    let mut count = 0;
    while let Some(l) = stack.pop() {
        if std::mem::replace(&mut seen[l], true) {
            continue;
        }
        count += 1;
        for &j in &links[l].child_joints {
            top_down.push(j);
            stack.push(joints[j].child);
        }
    }
    if count != links.len() {
        let stray = (0..links.len()).find(|&l| !seen[l]).unwrap_or(root);
        return Err(UrdfError::invalid(
            link_element(&links[stray].name),
            "is on a cycle of joints, unreachable from the root",
        ));
    }
    Ok((root, top_down))
}

#[cfg(test)]
mod tests {
    use super::*;

    const COBOT: &str = include_str!("../store/Cobot.urdf");

    fn parse_str(text: &str) -> Result<Robot, UrdfError> {
        parse(text.as_bytes(), &ScanLimits::default())
    }

    /// A two-link robot with one joint whose body is `joint_body`.
    fn one_joint(kind: &str, joint_body: &str) -> String {
        format!(
            r#"<robot name="r"><link name="a"/><link name="b"/>
               <joint name="j" type="{kind}"><parent link="a"/><child link="b"/>{joint_body}</joint></robot>"#
        )
    }

    fn invalid_message(text: &str) -> (String, String) {
        match parse_str(text) {
            Err(UrdfError::Invalid { element, message }) => (element, message),
            other => panic!("expected a validation error, got {other:?}"),
        }
    }

    #[test]
    fn a_document_declaring_a_reserved_namespace_prefix_is_refused() {
        // The pre-scan refuses the reserved prefix (it once made urdf-rs's XML parser panic).
        for text in [
            r#"<robot name="r" xmlns:xmlns="x"><link name="a"/></robot>"#,
            r#"<robot name="r"><link name="a" xmlns:xmlns="t"></link></robot>"#,
        ] {
            assert!(matches!(parse_str(text), Err(UrdfError::Xml { .. })), "{text}");
        }
    }

    #[test]
    #[expect(clippy::approx_constant, reason = "the course's rounded π/2 is what the file says")]
    fn parses_the_course_robot() {
        let robot = parse_str(COBOT).unwrap();
        assert_eq!(robot.name, "cobot");
        assert_eq!(robot.links.len(), 9);
        assert_eq!(robot.joints.len(), 8);
        assert_eq!(robot.links[robot.root].name, "base_link");
        assert!(robot.warnings.is_empty());
        let j1 = &robot.joints[robot.joint_id("joint_1").unwrap()];
        assert_eq!(j1.kind, JointKind::Revolute);
        assert_eq!(j1.origin.rpy, [1.57079633, 0.0, 0.0]);
        assert_eq!(
            j1.limits.unwrap().position,
            Some((-std::f64::consts::TAU, std::f64::consts::TAU))
        );
        let link2 = &robot.links[robot.link_id("link_2").unwrap()];
        assert_eq!(link2.visuals.len(), 2);
        assert_eq!(link2.visuals[0].color, Some([0.20, 0.45, 0.80, 1.0]));
    }

    #[test]
    fn parses_real_files() {
        for (file, links, joints) in [
            ("ur5_robot.urdf", 11, 10),
            ("panda.urdf", 13, 12),
            ("irb120.urdf", 12, 11),
        ] {
            let text =
                std::fs::read_to_string(format!("{}/tests/fixtures/{file}", env!("CARGO_MANIFEST_DIR"))).unwrap();
            let robot = parse_str(&text).unwrap_or_else(|e| panic!("{file}: {e}"));
            assert_eq!((robot.links.len(), robot.joints.len()), (links, joints), "{file}");
        }
    }

    #[test]
    fn normalises_axes_and_accepts_zero_axis_on_fixed_joints() {
        let robot = parse_str(&one_joint("continuous", r#"<axis xyz="0 3 4"/>"#)).unwrap();
        let axis = robot.joints[0].axis;
        assert!((axis.y - 0.6).abs() < 1e-15 && (axis.z - 0.8).abs() < 1e-15);
        assert!(parse_str(&one_joint("fixed", r#"<axis xyz="0 0 0"/>"#)).is_ok());
        // Huge magnitudes (whose squares overflow) and small ones are still directions.
        for (xyz, expected) in [
            ("1e200 0 0", Vector3::x()),
            ("0 -1.7976931348623157e308 0", -Vector3::y()),
            ("3e300 4e300 0", Vector3::new(0.6, 0.8, 0.0)),
            ("0 3e-11 4e-11", Vector3::new(0.0, 0.6, 0.8)),
        ] {
            let robot = parse_str(&one_joint("continuous", &format!(r#"<axis xyz="{xyz}"/>"#))).unwrap();
            let axis = robot.joints[0].axis.into_inner();
            assert!((axis - expected).amax() < 1e-15, "{xyz}: {axis:?}");
        }
        let (element, message) = invalid_message(&one_joint("continuous", r#"<axis xyz="0 0 0"/>"#));
        assert_eq!(element, "joint 'j'");
        assert!(message.contains("non-zero axis"), "{message}");
    }

    #[test]
    fn zero_range_revolute_is_unlimited_with_a_warning() {
        let robot = parse_str(&one_joint(
            "revolute",
            r#"<limit lower="0" upper="0" effort="1" velocity="1"/>"#,
        ))
        .unwrap();
        assert_eq!(robot.joints[0].limits.unwrap().position, None);
        assert_eq!(robot.warnings.len(), 1);
        assert!(robot.warnings[0].contains("joint 'j'"));
    }

    #[test]
    fn rejects_each_semantic_error_naming_the_element() {
        let limit = r#"<limit lower="-1" upper="1" effort="1" velocity="1"/>"#;
        let cases: Vec<(String, &str, &str)> = vec![
            (r#"<robot name="r"></robot>"#.into(), "robot", "no <link>"),
            (r#"<robot name=""><link name="a"/></robot>"#.into(), "robot", "no name"),
            (r#"<robot name="r"><link name="a"/><link name="a"/></robot>"#.into(), "link 'a'", "duplicate link"),
            (
                r#"<robot name="r"><link name="a"/><link name="b"/><link name="c"/>
                  <joint name="j" type="fixed"><parent link="a"/><child link="b"/></joint>
                  <joint name="j" type="fixed"><parent link="b"/><child link="c"/></joint></robot>"#
                    .into(),
                "joint 'j'",
                "duplicate joint",
            ),
            (
                r#"<robot name="r"><link name="a"/><joint name="j" type="fixed"><parent link="a"/><child link="zz"/></joint></robot>"#.into(),
                "joint 'j'",
                "child link 'zz' does not exist",
            ),
            (
                r#"<robot name="r"><link name="a"/><link name="b"/></robot>"#.into(),
                "robot",
                "more than one root",
            ),
            (
                r#"<robot name="r"><link name="a"/><link name="b"/><link name="c"/>
                  <joint name="j1" type="fixed"><parent link="a"/><child link="c"/></joint>
                  <joint name="j2" type="fixed"><parent link="b"/><child link="c"/></joint>
                  <joint name="j3" type="fixed"><parent link="a"/><child link="b"/></joint></robot>"#
                    .into(),
                "link 'c'",
                "has two parents",
            ),
            (
                r#"<robot name="r"><link name="a"/><link name="b"/><link name="c"/>
                  <joint name="j1" type="fixed"><parent link="b"/><child link="c"/></joint>
                  <joint name="j2" type="fixed"><parent link="c"/><child link="b"/></joint></robot>"#
                    .into(),
                "link 'b'",
                "cycle",
            ),
            (
                r#"<robot name="r"><link name="a"/><link name="b"/>
                  <joint name="j1" type="fixed"><parent link="a"/><child link="b"/></joint>
                  <joint name="j2" type="fixed"><parent link="b"/><child link="a"/></joint></robot>"#
                    .into(),
                "robot",
                "cycle",
            ),
            (one_joint("revolute", ""), "joint 'j'", "needs a <limit>"),
            (one_joint("prismatic", r#"<axis xyz="1 0 0"/>"#), "joint 'j'", "needs a <limit>"),
            (one_joint("revolute", r#"<limit lower="1" upper="-1" effort="1" velocity="1"/>"#), "joint 'j'", "greater than upper"),
            (one_joint("revolute", r#"<limit lower="-1" upper="1" effort="-1" velocity="1"/>"#), "joint 'j'", "effort must not be negative"),
            (one_joint("revolute", r#"<limit lower="-1" upper="1" effort="1" velocity="-1"/>"#), "joint 'j'", "velocity must not be negative"),
            (one_joint("screw", limit), "joint 'j'", "unknown joint type 'screw'"),
            (
                r#"<robot name="r"><link name="a"/><link name="b"/><joint name="j"><parent link="a"/><child link="b"/></joint></robot>"#.into(),
                "joint 'j'",
                "missing attribute 'type'",
            ),
            (
                r#"<robot name="r"><link name="a"><inertial><mass value="-1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link></robot>"#.into(),
                "link 'a'",
                "mass must not be negative",
            ),
            (
                r#"<robot name="r"><link name="a"><inertial><mass value="1"/><inertia ixx="-0.1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link></robot>"#.into(),
                "link 'a'",
                "ixx must not be negative",
            ),
            (
                r#"<robot name="r"><link name="a"><visual><geometry><box size="1 0 1"/></geometry></visual></link></robot>"#.into(),
                "link 'a'",
                "box size must be positive",
            ),
            (
                r#"<robot name="r"><link name="a"><collision><geometry><cylinder radius="-1" length="1"/></geometry></collision></link></robot>"#.into(),
                "link 'a'",
                "cylinder radius must be positive",
            ),
            (
                r#"<robot name="r"><link name="a"><visual><geometry><sphere radius="0"/></geometry></visual></link></robot>"#.into(),
                "link 'a'",
                "sphere radius must be positive",
            ),
            (one_joint("continuous", r#"<mimic joint="j"/>"#), "joint 'j'", "mimics itself"),
            (
                r#"<robot name="r"><link name="a"/><link name="b"/><link name="c"/>
                  <joint name="j1" type="continuous"><parent link="a"/><child link="b"/><mimic joint="j2"/></joint>
                  <joint name="j2" type="continuous"><parent link="b"/><child link="c"/><mimic joint="j1"/></joint></robot>"#
                    .into(),
                "joint 'j1'",
                "cycle",
            ),
        ];
        for (text, element, fragment) in cases {
            let (got_element, message) = invalid_message(&text);
            assert_eq!(got_element, element, "{text}");
            assert!(
                message.contains(fragment),
                "{text}\nexpected '{fragment}' in '{message}'"
            );
            assert!(message.len() < 400);
        }
    }

    #[test]
    fn says_which_link_or_joint_a_bad_number_is_in_and_recognises_utf16() {
        let text = one_joint(
            "revolute",
            r#"<axis xyz="0 nan 1"/><limit lower="0" upper="1" effort="1" velocity="1"/>"#,
        );
        let message = parse_str(&text).unwrap_err().to_string();
        assert!(message.starts_with("joint 'j': <axis> attribute 'xyz'"), "{message}");
        let utf16: Vec<u8> = [0xFF, 0xFE]
            .into_iter()
            .chain(r#"<robot name="r"/>"#.encode_utf16().flat_map(u16::to_le_bytes))
            .collect();
        let message = parse(&utf16, &ScanLimits::default()).unwrap_err().to_string();
        assert!(
            message.contains("UTF-16 byte order mark: save it as UTF-8"),
            "{message}"
        );
    }

    #[test]
    fn rejects_non_finite_numbers_before_the_elements_are_read() {
        for bad in ["nan", "inf", "-inf", "1e400", "NaN"] {
            let text = one_joint(
                "revolute",
                &format!(r#"<limit lower="{bad}" upper="1" effort="1" velocity="1"/>"#),
            );
            assert!(matches!(parse_str(&text), Err(UrdfError::BadNumber { .. })), "{bad}");
            let text =
                format!(r#"<robot name="r"><link name="a"><inertial><mass value="{bad}"/></inertial></link></robot>"#);
            assert!(matches!(parse_str(&text), Err(UrdfError::BadNumber { .. })), "{bad}");
        }
    }

    #[test]
    fn error_texts_are_bounded() {
        let long = "x".repeat(3000);
        let text = format!(
            r#"<robot name="r"><link name="a"/><joint name="j" type="fixed"><parent link="a"/><child link="{long}"/></joint></robot>"#
        );
        let err = parse_str(&text).unwrap_err().to_string();
        assert!(err.len() < 400, "{}", err.len());
        let text = format!(r#"<robot name="r"><link name="a"><visual><origin xyz="{long}"/></visual></link></robot>"#);
        assert!(parse_str(&text).unwrap_err().to_string().len() < 400);
    }

    #[test]
    fn validates_a_long_chain_in_linear_time() {
        let n = 9000;
        let mut text = String::from(r#"<robot name="long"><link name="l0"/>"#);
        for i in 1..n {
            text.push_str(&format!(
                r#"<link name="l{i}"/><joint name="j{i}" type="continuous"><parent link="l{}"/><child link="l{i}"/></joint>"#,
                i - 1
            ));
        }
        text.push_str("</robot>");
        let limits = ScanLimits {
            max_links: n,
            ..ScanLimits::default()
        };
        let robot = parse(text.as_bytes(), &limits).unwrap();
        assert_eq!(robot.links.len(), n);
        assert_eq!(robot.path_from_root(n - 1).len(), n - 1);
    }

    /// A robot of two links and one continuous joint whose origin carries `origin_attrs`.
    fn quaternion_robot(version: &str, origin_attrs: &str) -> String {
        format!(
            r#"<robot name="r" version="{version}"><link name="a"/><link name="b"/>
               <joint name="j" type="continuous"><origin {origin_attrs}/><parent link="a"/><child link="b"/></joint></robot>"#
        )
    }

    #[test]
    fn refuses_quaternions_that_are_not_unit_naming_the_element() {
        for quat in ["0 0 0 0", "0 0 0 2", "0 0 0 1.01", "0.5 0.5 0.5 0.4"] {
            let (element, message) = invalid_message(&quaternion_robot("1.1", &format!(r#"quat_xyzw="{quat}""#)));
            assert_eq!(element, "joint 'j'", "{quat}");
            assert!(message.contains("not a unit quaternion"), "{quat}: {message}");
            assert!(message.contains("norm"), "{quat}: {message}");
        }
        let (_, message) = invalid_message(&quaternion_robot("1.1", r#"quat_xyzw="0 0 0 0""#));
        assert!(message.contains("norm 0.000000"), "{message}");
        let text = r#"<robot name="r" version="1.1"><link name="a"><visual><origin quat_xyzw="0 0 0 3"/>
            <geometry><sphere radius="1"/></geometry></visual></link></robot>"#;
        assert_eq!(invalid_message(text).0, "link 'a'");
    }

    #[test]
    fn accepts_nearly_unit_quaternions_and_normalises_them() {
        let (s, c) = std::f64::consts::FRAC_PI_4.sin_cos();
        for scale in [1.0, 1.0009, 0.9991] {
            let attrs = format!(r#"quat_xyzw="0 0 {} {}""#, s * scale, c * scale);
            let robot = parse_str(&quaternion_robot("1.1", &attrs)).unwrap();
            let rotation = robot.joints[0].origin.transform.rotation;
            let expected = nalgebra::Rotation3::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2);
            assert!((rotation.matrix() - expected.matrix()).abs().max() < 1e-12, "{scale}");
            assert!(robot.warnings.is_empty());
        }
    }

    #[test]
    fn quaternions_of_urdf_1_0_are_ignored_with_a_warning() {
        let robot = parse_str(&quaternion_robot("1.0", r#"quat_xyzw="0 0 1 0""#)).unwrap();
        assert_eq!(robot.joints[0].origin.rpy, [0.0; 3]);
        assert_eq!(robot.warnings.len(), 1);
        assert!(
            robot.warnings[0].starts_with("joint 'j': <origin> quat_xyzw is ignored"),
            "{:?}",
            robot.warnings
        );
        // Still refused when meaningless, whatever the version.
        assert_eq!(
            invalid_message(&quaternion_robot("1.0", r#"quat_xyzw="0 0 0 0""#)).0,
            "joint 'j'"
        );
    }

    #[test]
    fn refuses_a_raw_less_than_in_an_attribute_as_malformed_xml() {
        for text in [
            r#"<robot name="r"><link name="a<b"/></robot>"#,
            r#"<robot name="r<"><link name="a"/></robot>"#,
            r#"<robot name="r"><link name="a"><visual><geometry><mesh filename="x<y.stl"/></geometry></visual></link></robot>"#,
        ] {
            match parse_str(text) {
                Err(UrdfError::Xml { message, .. }) => assert!(message.contains("raw '<'"), "{message}"),
                other => panic!("{text}: expected malformed XML, got {other:?}"),
            }
        }
        // Escaped, it is an ordinary character of the name.
        let robot = parse_str(r#"<robot name="r"><link name="a&lt;b"/></robot>"#).unwrap();
        assert_eq!(robot.links[0].name, "a<b");
    }

    #[test]
    fn refuses_unknown_entities_and_bare_ampersands_as_malformed_xml() {
        for text in [
            r#"<robot name="r"><link name="a&b"/></robot>"#,
            r#"<robot name="r"><link name="a&nbsp;b"/></robot>"#,
        ] {
            assert!(matches!(parse_str(text), Err(UrdfError::Xml { .. })), "{text}");
        }
    }

    #[test]
    fn decodes_entities_in_names_like_the_tree_parser() {
        let text = r#"<robot name="r&amp;d"><link name="a&amp;1"/><link name="b&#38;2"/>
            <joint name="j&amp;1" type="revolute"><parent link="a&amp;1"/><child link="b&amp;2"/>
            <limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"#;
        let robot = parse_str(text).unwrap();
        assert_eq!(robot.name, "r&d");
        let j = robot.joint_id("j&1").expect("decoded joint name");
        assert_eq!(robot.joints[j].limits.unwrap().position, Some((-1.0, 1.0)));
        assert_eq!(robot.links[robot.joints[j].child].name, "b&2");
        // The type is decoded too.
        let text = one_joint(
            "&#114;evolute",
            r#"<limit lower="-1" upper="1" effort="1" velocity="1"/>"#,
        );
        assert_eq!(parse_str(&text).unwrap().joints[0].kind, JointKind::Revolute);
    }

    #[test]
    fn refuses_more_links_or_joints_than_the_limit() {
        let chain = |n: usize| {
            let mut text = String::from(r#"<robot name="r"><link name="l0"/>"#);
            for i in 1..n {
                text.push_str(&format!(
                    r#"<link name="l{i}"/><joint name="j{i}" type="fixed"><parent link="l{}"/><child link="l{i}"/></joint>"#,
                    i - 1
                ));
            }
            text + "</robot>"
        };
        assert_eq!(parse_str(&chain(1000)).unwrap().links.len(), 1000);
        let err = parse_str(&chain(1001)).unwrap_err();
        assert!(
            matches!(
                err,
                UrdfError::LimitExceeded {
                    what: "links",
                    limit: 1000,
                    ..
                }
            ),
            "{err:?}"
        );
        assert!(err.to_string().contains("limit of 1000 links"), "{err}");
        let limits = ScanLimits {
            max_links: 5,
            ..ScanLimits::default()
        };
        assert!(parse(chain(5).as_bytes(), &limits).is_ok());
        assert!(matches!(
            parse(chain(6).as_bytes(), &limits),
            Err(UrdfError::LimitExceeded {
                what: "links",
                limit: 5,
                ..
            })
        ));
    }

    #[test]
    fn a_mimic_of_a_missing_joint_is_an_independent_joint_with_a_warning() {
        let robot = parse_str(&one_joint("continuous", r#"<mimic joint="nope" multiplier="2"/>"#)).unwrap();
        assert!(robot.joints[0].mimic.is_none());
        assert_eq!(
            robot.warnings,
            vec!["joint 'j': mimics missing joint 'nope'; treated as an independent joint".to_string()]
        );
    }

    #[test]
    fn a_mimic_on_or_of_a_joint_that_does_not_move_is_ignored_with_a_warning() {
        let text = r#"<robot name="r"><link name="a"/><link name="b"/><link name="c"/><link name="d"/>
            <joint name="leader" type="revolute"><parent link="a"/><child link="b"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
            <joint name="stuck" type="fixed"><parent link="b"/><child link="c"/><mimic joint="leader"/></joint>
            <joint name="follower" type="prismatic"><parent link="c"/><child link="d"/><limit lower="-1" upper="1" effort="1" velocity="1"/><mimic joint="stuck"/></joint>
            </robot>"#;
        let robot = parse_str(text).unwrap();
        assert!(robot.joints.iter().all(|j| j.mimic.is_none()));
        assert_eq!(
            robot.warnings,
            vec![
                "joint 'stuck': a fixed joint cannot mimic joint 'leader'; mimic ignored".to_string(),
                "joint 'follower': mimics joint 'stuck', which is fixed and does not drive a single degree of freedom; treated as an independent joint".to_string(),
            ]
        );
        // A valid mimic next to them is kept.
        let text = r#"<robot name="r"><link name="a"/><link name="b"/><link name="c"/>
            <joint name="leader" type="continuous"><parent link="a"/><child link="b"/></joint>
            <joint name="follower" type="continuous"><parent link="b"/><child link="c"/><mimic joint="leader" multiplier="-1" offset="0.5"/></joint>
            </robot>"#;
        let robot = parse_str(text).unwrap();
        assert_eq!(
            robot.joints[1].mimic,
            Some(Mimic {
                leader: 0,
                multiplier: -1.0,
                offset: 0.5
            })
        );
        assert!(robot.warnings.is_empty());
    }

    #[test]
    fn drops_visuals_and_collisions_without_usable_geometry_with_a_warning() {
        let text = r#"<robot name="r"><link name="a">
              <visual><geometry><mesh/></geometry></visual>
              <visual><origin xyz="1 2 3"/><geometry><box size="1 2 3"/></geometry></visual>
              <collision><geometry><mesh filename=""/></geometry></collision>
              <visual><origin xyz="0 0 1"/></visual>
              <visual/>
              <collision><geometry/></collision>
              <visual><geometry><mesh filename="m.stl" scale="1 1 1"/></geometry></visual>
            </link></robot>"#;
        let robot = parse_str(text).unwrap();
        let visuals = &robot.links[0].visuals;
        assert_eq!(visuals.len(), 2);
        assert_eq!(visuals[0].geometry, Geometry::Box { size: [1.0, 2.0, 3.0] });
        assert!(matches!(&visuals[1].geometry, Geometry::Mesh { filename, .. } if filename == "m.stl"));
        assert_eq!(
            robot.warnings,
            vec![
                "link 'a': a <visual> dropped because its <mesh> has no filename".to_string(),
                "link 'a': a <collision> dropped because its <mesh> has no filename".to_string(),
                "link 'a': a <visual> dropped because it has no <geometry>".to_string(),
                "link 'a': a <visual> dropped because it has no <geometry>".to_string(),
                "link 'a': a <collision> dropped because its <geometry> has no box, cylinder, sphere, capsule or mesh"
                    .to_string(),
            ]
        );
    }

    #[test]
    fn ignores_textures_without_filename_with_a_warning() {
        let text = r#"<robot name="r">
              <material name="grey"><texture/><color rgba="0.5 0.5 0.5 1"/></material>
              <link name="a">
                <visual><geometry><sphere radius="1"/></geometry>
                  <material name="m"><texture></texture><color rgba="0 0 1 1"/></material></visual>
                <visual><geometry><sphere radius="2"/></geometry><material name="grey"/></visual>
                <visual><geometry><mesh/></geometry><material name="m"><texture/></material></visual>
                <visual><geometry><sphere radius="3"/></geometry><material name="t"><texture filename="t.png"/></material></visual>
              </link></robot>"#;
        let robot = parse_str(text).unwrap();
        let colors: Vec<_> = robot.links[0].visuals.iter().map(|v| v.color).collect();
        assert_eq!(
            colors,
            vec![Some([0.0, 0.0, 1.0, 1.0]), Some([0.5, 0.5, 0.5, 1.0]), None]
        );
        assert_eq!(
            robot.warnings,
            vec![
                "material 'grey': <texture> without filename ignored".to_string(),
                "link 'a': <texture> without filename ignored".to_string(),
                "link 'a': a <visual> dropped because its <mesh> has no filename".to_string(),
            ]
        );
    }

    fn inertia_robot(ixx: f64, ixy: f64, iyy: f64, izz: f64) -> String {
        format!(
            r#"<robot name="r"><link name="a"><inertial><mass value="1"/>
               <inertia ixx="{ixx:e}" ixy="{ixy:e}" ixz="0" iyy="{iyy:e}" iyz="0" izz="{izz:e}"/></inertial></link></robot>"#
        )
    }

    #[test]
    fn accepts_round_off_in_inertias_relative_to_their_trace_and_absolute_zeros() {
        // Smallest eigenvalue -1e-7 with trace 3: round-off.
        let robot = parse_str(&inertia_robot(1.0, 1.0 + 1e-7, 1.0, 1.0)).unwrap();
        assert!(robot.warnings.is_empty(), "{:?}", robot.warnings);
        assert_eq!(robot.links[0].inertial.as_ref().unwrap().inertia[(0, 1)], 1.0 + 1e-7);
        // Tiny tensors: scaled tolerance.
        let robot = parse_str(&inertia_robot(1e-9, 1e-9 * (1.0 + 1e-7), 1e-9, 1e-9)).unwrap();
        assert!(robot.warnings.is_empty(), "{:?}", robot.warnings);
        // A zero moment written as -5.4e-20 (as exporters do).
        let robot = parse_str(&inertia_robot(-5.42101e-20, 0.0, -5.42101e-20, 0.0)).unwrap();
        assert!(robot.warnings.is_empty(), "{:?}", robot.warnings);
    }

    #[test]
    fn repairs_an_indefinite_inertia_with_valid_moments_with_a_warning() {
        // The shape of the tiago antennas: products of inertia larger than the moments.
        let text = r#"<robot name="r"><link name="antenna"><inertial><mass value="0.000001"/>
            <inertia ixx="0.00000002371" ixy="0.00000006119" ixz="0.00000001179" iyy="0.00000002833" iyz="0.00000000774" izz="0.00000003849"/>
            </inertial></link></robot>"#;
        let robot = parse_str(text).unwrap();
        assert_eq!(robot.warnings.len(), 1);
        assert!(
            robot.warnings[0].starts_with(
                "link 'antenna': inertia is not positive semi-definite (smallest principal moment -3.535e-8"
            ),
            "{}",
            robot.warnings[0]
        );
        let inertial = robot.links[0].inertial.as_ref().unwrap();
        assert_eq!(inertial.mass, 0.000001);
        let inertia = inertial.inertia;
        assert_eq!(inertia, inertia.transpose());
        let eigen = SymmetricEigen::new(inertia);
        assert!(eigen.eigenvalues.min() > -1e-20, "{}", eigen.eigenvalues);
        // The positive principal moments are kept.
        assert!(
            (eigen.eigenvalues.max() - 9.087e-8).abs() < 1e-11,
            "{}",
            eigen.eigenvalues
        );
        assert!(
            (eigen.eigenvalues.sum() - (9.053e-8 + 3.535e-8)).abs() < 1e-11,
            "{}",
            eigen.eigenvalues
        );
        // Clearly invalid moments are still refused.
        let (element, message) = invalid_message(&inertia_robot(1.0, 0.0, -1e-3, 1.0));
        assert_eq!(element, "link 'a'");
        assert!(message.contains("iyy must not be negative"), "{message}");
    }
}
