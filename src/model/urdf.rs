//! URDF text → [`Robot`]: the only user of `urdf_rs`.
//!
//! [`parse`] runs the streaming [`super::prescan`] first, then urdf-rs, then checks
//! every semantic rule once. It never panics and never touches the file system: mesh
//! paths are kept as strings and never resolved.

use std::collections::HashMap;

use nalgebra::{Matrix3, SymmetricEigen, Unit, Vector3};

use super::error::clip;
use super::prescan::{self, ScanLimits, ScanReport};
use super::{Geometry, Inertial, Joint, JointKind, Limits, Link, Mimic, Origin, Robot, UrdfError, Visual};

/// Relative tolerance on negative eigenvalues of an inertia tensor.
const INERTIA_PSD_TOLERANCE: f64 = 1e-6;
/// Axes shorter than this are zero.
const MIN_AXIS_NORM: f64 = 1e-12;

/// Parses and validates URDF bytes into a [`Robot`].
pub fn parse(bytes: &[u8], limits: &ScanLimits) -> Result<Robot, UrdfError> {
    let text = std::str::from_utf8(bytes).map_err(|e| UrdfError::NotUtf8 {
        position: e.valid_up_to(),
    })?;
    let report = prescan::scan(text, limits)?;
    check_joint_types(&report)?;
    let raw = urdf_rs::read_from_string(text).map_err(|e| {
        UrdfError::invalid(
            "robot",
            format!(
                "the document does not follow the URDF schema: {}",
                clip(&e.to_string(), 200)
            ),
        )
    })?;
    convert(raw, &report)
}

fn joint_element(name: &str) -> String {
    format!("joint '{}'", clip(name, 80))
}

fn link_element(name: &str) -> String {
    format!("link '{}'", clip(name, 80))
}

fn check_joint_types(report: &ScanReport) -> Result<(), UrdfError> {
    for name in &report.joint_order {
        if name.is_empty() {
            return Err(UrdfError::invalid("joint", "a <joint> has no name"));
        }
        match report.joints[name].type_attr.as_deref() {
            None => return Err(UrdfError::invalid(joint_element(name), "missing attribute 'type'")),
            Some("fixed" | "revolute" | "continuous" | "prismatic" | "floating" | "planar" | "spherical") => {}
            Some(other) => {
                return Err(UrdfError::invalid(
                    joint_element(name),
                    format!(
                        "unknown joint type '{}' (expected fixed, revolute, continuous, prismatic, floating or planar)",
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
            Err(UrdfError::invalid(element, format!("{what} must be positive, got {v}")))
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

fn inertial(element: &str, i: &urdf_rs::Inertial) -> Result<Option<Inertial>, UrdfError> {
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
            format!("mass must not be negative, got {}", i.mass.value),
        ));
    }
    let inertia = Matrix3::new(t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz);
    let eigen = SymmetricEigen::new(inertia);
    let largest = eigen.eigenvalues.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let smallest = eigen.eigenvalues.min();
    if smallest < -(1e-12 + INERTIA_PSD_TOLERANCE * largest) {
        return Err(UrdfError::invalid(
            element,
            format!("inertia is not positive semi-definite (smallest eigenvalue {smallest:.3e} kg·m²)"),
        ));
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
                format!("limit {what} must not be negative, got {v}"),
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
            inertial: inertial(&element, &l.inertial)?,
            visuals,
            parent_joint: None,
            child_joints: Vec::new(),
        });
    }

    let mut warnings = Vec::new();
    let mut joints = Vec::with_capacity(raw.joints.len());
    let mut joint_index = HashMap::with_capacity(raw.joints.len());
    for j in &raw.joints {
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
        let axis = match Unit::try_new(axis_raw, MIN_AXIS_NORM) {
            Some(a) => a,
            None if kind == JointKind::Fixed => Vector3::x_axis(),
            None => {
                return Err(UrdfError::invalid(
                    &element,
                    format!("a {} joint needs a non-zero axis", kind.as_str()),
                ))
            }
        };
        let has_limit = report.joints.get(&j.name).is_some_and(|f| f.has_limit);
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

    // Mimic relations need every joint's index first.
    for (index, j) in raw.joints.iter().enumerate() {
        let Some(m) = &j.mimic else { continue };
        let element = joint_element(&j.name);
        let leader = joint_index.get(&m.joint).copied().ok_or_else(|| {
            UrdfError::invalid(
                &element,
                format!("mimics joint '{}', which does not exist", clip(&m.joint, 80)),
            )
        })?;
        if leader == index {
            return Err(UrdfError::invalid(&element, "mimics itself"));
        }
        if !joints[index].kind.is_single_dof() || !joints[leader].kind.is_single_dof() {
            return Err(UrdfError::invalid(
                &element,
                "mimic needs a moving joint following a moving joint",
            ));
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
                r#"<robot name="r"><link name="a"><inertial><mass value="1"/><inertia ixx="1" ixy="2" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link></robot>"#.into(),
                "link 'a'",
                "not positive semi-definite",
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
            (one_joint("continuous", r#"<mimic joint="nope"/>"#), "joint 'j'", "'nope', which does not exist"),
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
    fn rejects_non_finite_numbers_before_urdf_rs_sees_them() {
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
        let robot = parse_str(&text).unwrap();
        assert_eq!(robot.links.len(), n);
        assert_eq!(robot.path_from_root(n - 1).len(), n - 1);
    }
}
