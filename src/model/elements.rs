//! The URDF elements of a pre-scanned document, read into urdf-rs's types in one pass.
//!
//! urdf-rs reads a document three times (an XML tree, printed back in a sorted order, then
//! deserialised by a second XML parser), which was four fifths of an upload's parse time.
//! This reader builds the same [`urdf_rs::Robot`] from one pass of quick-xml over the text
//! that [`super::prescan`] has already checked (well-formed, bounded, numbers finite and of
//! the right count), with urdf-rs's rules: the required attributes and elements, the
//! defaults, at most one of each single child, and the URDF 1.1 (`quat_xyzw`) and 1.2
//! (limits, positive shape sizes) rules of `<robot version>`. A unit test compares it with
//! urdf-rs on every stored fixture.
//!
//! Two differences, both where urdf-rs departs from urdfdom (ROS's reference parser):
//! names are matched whole, so a prefixed `<x:origin>` is an unknown element rather than an
//! origin; and a link's `<visual>`s need not be consecutive (urdf-rs refuses a `<visual>`
//! after an `<inertial>` that follows another `<visual>`).

use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;

use super::error::{clip, element_name};
use super::UrdfError;

/// One element of a `<link>`, `<joint>` or robot-level `<material>`, with its attributes
/// decoded.
struct Element {
    name: String,
    attributes: Vec<(String, String)>,
    children: Vec<Element>,
}

impl Element {
    fn attribute(&self, key: &str) -> Option<&str> {
        self.attributes.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }

    fn children<'e>(&'e self, name: &'e str) -> impl Iterator<Item = &'e Element> + 'e {
        self.children.iter().filter(move |c| c.name == name)
    }
}

/// How errors name the element being read: `joint 'elbow'`, and the path inside it.
struct Context<'a> {
    owner: &'a str,
}

impl Context<'_> {
    fn error(&self, message: impl Into<String>) -> UrdfError {
        UrdfError::invalid(self.owner, message)
    }

    /// The one `<name>` child of `element`, if any; a second one is an error.
    fn single<'e>(&self, element: &'e Element, name: &str) -> Result<Option<&'e Element>, UrdfError> {
        let mut found = element.children.iter().filter(|c| c.name == name);
        let first = found.next();
        if first.is_some() && found.next().is_some() {
            return Err(self.error(format!("<{}> has more than one <{name}>", element.name)));
        }
        Ok(first)
    }

    fn required<'e>(&self, element: &'e Element, name: &str) -> Result<&'e Element, UrdfError> {
        self.single(element, name)?
            .ok_or_else(|| self.error(format!("<{}> has no <{name}>", element.name)))
    }

    fn attribute<'e>(&self, element: &'e Element, key: &str) -> Result<&'e str, UrdfError> {
        element
            .attribute(key)
            .ok_or_else(|| self.error(format!("<{}> has no {key} attribute", element.name)))
    }

    fn number(&self, element: &Element, key: &str, value: &str) -> Result<f64, UrdfError> {
        value.trim().parse::<f64>().map_err(|_| {
            self.error(format!(
                "<{}> {key}=\"{}\" is not a number",
                element.name,
                clip(value, 40)
            ))
        })
    }

    fn optional_f64(&self, element: &Element, key: &str) -> Result<Option<f64>, UrdfError> {
        element.attribute(key).map(|v| self.number(element, key, v)).transpose()
    }

    fn f64_or(&self, element: &Element, key: &str, default: f64) -> Result<f64, UrdfError> {
        Ok(self.optional_f64(element, key)?.unwrap_or(default))
    }

    fn required_f64(&self, element: &Element, key: &str) -> Result<f64, UrdfError> {
        let value = self.attribute(element, key)?;
        self.number(element, key, value)
    }

    fn numbers<const N: usize>(&self, element: &Element, key: &str, value: &str) -> Result<[f64; N], UrdfError> {
        let mut out = [0.0; N];
        let mut tokens = value.split_whitespace();
        for slot in &mut out {
            *slot = tokens
                .next()
                .and_then(|t| t.parse().ok())
                .ok_or_else(|| self.bad_count::<N>(element, key, value))?;
        }
        if tokens.next().is_some() {
            return Err(self.bad_count::<N>(element, key, value));
        }
        Ok(out)
    }

    fn bad_count<const N: usize>(&self, element: &Element, key: &str, value: &str) -> UrdfError {
        self.error(format!(
            "<{}> {key}=\"{}\" is not {N} numbers",
            element.name,
            clip(value, 60)
        ))
    }

    fn vec3(&self, element: &Element, key: &str) -> Result<Option<urdf_rs::Vec3>, UrdfError> {
        element
            .attribute(key)
            .map(|v| self.numbers::<3>(element, key, v).map(urdf_rs::Vec3))
            .transpose()
    }
}

/// Reads the `<robot>` of `text`, which [`super::prescan::scan`] has accepted.
pub(super) fn read(text: &str) -> Result<urdf_rs::Robot, UrdfError> {
    let mut reader = Reader::from_str(text);
    let mut robot = urdf_rs::Robot {
        name: String::new(),
        version: None,
        links: Vec::new(),
        joints: Vec::new(),
        materials: Vec::new(),
    };
    let mut top_level = Vec::new();
    // The open elements kept for the tree (the pre-scan bounds their depth), and the depth
    // of the open element outside it (`<gazebo>`, `<transmission>`) being skipped.
    let mut open: Vec<Element> = Vec::new();
    let mut depth = 0usize;
    let mut skipped_from: Option<usize> = None;
    loop {
        let event = reader
            .read_event()
            .map_err(|e| super::prescan::read_error(&reader, &e))?;
        match event {
            Event::Start(ref start) | Event::Empty(ref start) => {
                let is_empty = matches!(event, Event::Empty(_));
                let name = start.name().0;
                if depth == 0 {
                    let root = attributes(start)?;
                    let value = |key: &str| root.iter().find(|(k, _)| k == key).map(|(_, v)| v.clone());
                    robot.name = value("name").unwrap_or_default();
                    robot.version = value("version");
                } else if skipped_from.is_none() && (depth > 1 || matches!(name, "link" | "joint" | "material")) {
                    let element = Element {
                        name: name.to_string(),
                        attributes: attributes(start)?,
                        children: Vec::new(),
                    };
                    if is_empty {
                        attach(element, &mut open, &mut top_level);
                    } else {
                        open.push(element);
                    }
                } else if skipped_from.is_none() && !is_empty {
                    skipped_from = Some(depth);
                }
                if !is_empty {
                    depth += 1;
                }
            }
            Event::End(_) => {
                // The pre-scan has checked that every end tag closes an open element.
                depth = depth.saturating_sub(1);
                if skipped_from == Some(depth) {
                    skipped_from = None;
                } else if skipped_from.is_none() && depth > 0 {
                    if let Some(element) = open.pop() {
                        attach(element, &mut open, &mut top_level);
                    }
                }
            }
            Event::Eof => break,
            _ => {}
        }
    }
    let v = super::prescan::parse_version(robot.version.as_deref());
    for element in &top_level {
        let owner = match element.attribute("name") {
            Some(name) => element_name(&element.name, name),
            None => element.name.clone(),
        };
        let cx = Context { owner: &owner };
        match element.name.as_str() {
            "link" => robot.links.push(link(element, &cx, v)?),
            "joint" => robot.joints.push(joint(element, &cx, v)?),
            _ => robot.materials.push(material(element, &cx)?),
        }
    }
    Ok(robot)
}

fn attach(element: Element, open: &mut [Element], top_level: &mut Vec<Element>) {
    match open.last_mut() {
        Some(parent) => parent.children.push(element),
        None => top_level.push(element),
    }
}

fn unescape(raw: &str) -> Result<String, UrdfError> {
    quick_xml::escape::unescape(raw)
        .map(|v| v.into_owned())
        .map_err(|e| UrdfError::Xml {
            position: 0,
            message: clip(&e.to_string(), 160),
        })
}

fn attributes(start: &BytesStart<'_>) -> Result<Vec<(String, String)>, UrdfError> {
    let mut out = Vec::new();
    for attribute in start.attributes() {
        let attribute = attribute.map_err(|e| UrdfError::Xml {
            position: 0,
            message: clip(&e.to_string(), 160),
        })?;
        out.push((attribute.key.0.to_string(), unescape(&attribute.value)?));
    }
    Ok(out)
}

fn pose(element: Option<&Element>, cx: &Context<'_>, v: (u32, u32)) -> Result<urdf_rs::Pose, UrdfError> {
    let Some(origin) = element else {
        return Ok(urdf_rs::Pose::default());
    };
    let xyz = cx.vec3(origin, "xyz")?.unwrap_or_default();
    let mut rpy = cx.vec3(origin, "rpy")?.unwrap_or_default();
    if v >= (1, 1) {
        if let Some(quaternion) = origin.attribute("quat_xyzw") {
            if origin.attribute("rpy").is_some() {
                return Err(cx.error("<origin> has both rpy and quat_xyzw; write one of them"));
            }
            rpy = urdf_rs::Vec3(quaternion_to_rpy(cx.numbers::<4>(origin, "quat_xyzw", quaternion)?));
        }
    }
    Ok(urdf_rs::Pose { xyz, rpy })
}

/// Roll, pitch and yaw of the quaternion `(x, y, z, w)`, normalised first, as urdfdom's
/// `Rotation::getRPY` computes them (so both read a `quat_xyzw` origin the same).
fn quaternion_to_rpy([x, y, z, w]: [f64; 4]) -> [f64; 3] {
    let norm = (x * x + y * y + z * z + w * w).sqrt();
    let (x, y, z, w) = if norm > 0.0 {
        (x / norm, y / norm, z / norm, w / norm)
    } else {
        (0.0, 0.0, 0.0, 1.0)
    };
    let sin_pitch = -2.0 * (x * z - w * y);
    // Within 1e-5 of gimbal lock, roll is taken as 0 and the rotation about z is all yaw.
    if sin_pitch <= -0.99999 {
        [0.0, -std::f64::consts::FRAC_PI_2, 2.0 * x.atan2(-y)]
    } else if sin_pitch >= 0.99999 {
        [0.0, std::f64::consts::FRAC_PI_2, 2.0 * (-x).atan2(y)]
    } else {
        [
            (2.0 * (y * z + w * x)).atan2(w * w - x * x - y * y + z * z),
            sin_pitch.asin(),
            (2.0 * (x * y + w * z)).atan2(w * w + x * x - y * y - z * z),
        ]
    }
}

fn geometry(parent: &Element, cx: &Context<'_>, v: (u32, u32)) -> Result<urdf_rs::Geometry, UrdfError> {
    let geometry = cx.required(parent, "geometry")?;
    let mut shapes = geometry.children.iter();
    let (Some(shape), None) = (shapes.next(), shapes.next()) else {
        return Err(
            cx.error("<geometry> holds more than one element: it must hold one box, cylinder, capsule, sphere or mesh")
        );
    };
    let positive = |key: &str, values: &[f64]| {
        if v >= (1, 2) && !values.iter().all(|x| x.is_finite() && *x > 0.0) {
            Err(cx.error(format!("<{}> {key} must be positive (URDF 1.2)", shape.name)))
        } else {
            Ok(())
        }
    };
    Ok(match shape.name.as_str() {
        "box" => {
            let size = cx.numbers::<3>(shape, "size", cx.attribute(shape, "size")?)?;
            positive("size", &size)?;
            urdf_rs::Geometry::Box {
                size: urdf_rs::Vec3(size),
            }
        }
        "cylinder" | "capsule" => {
            let radius = cx.required_f64(shape, "radius")?;
            let length = cx.required_f64(shape, "length")?;
            positive("radius", &[radius])?;
            positive("length", &[length])?;
            if shape.name == "cylinder" {
                urdf_rs::Geometry::Cylinder { radius, length }
            } else {
                urdf_rs::Geometry::Capsule { radius, length }
            }
        }
        "sphere" => {
            let radius = cx.required_f64(shape, "radius")?;
            positive("radius", &[radius])?;
            urdf_rs::Geometry::Sphere { radius }
        }
        "mesh" => urdf_rs::Geometry::Mesh {
            filename: cx.attribute(shape, "filename")?.to_string(),
            scale: cx.vec3(shape, "scale")?,
        },
        other => {
            return Err(cx.error(format!(
                "<geometry> holds <{}>, not a box, cylinder, capsule, sphere or mesh",
                clip(other, 40)
            )))
        }
    })
}

fn material(element: &Element, cx: &Context<'_>) -> Result<urdf_rs::Material, UrdfError> {
    Ok(urdf_rs::Material {
        name: cx.attribute(element, "name")?.to_string(),
        color: cx
            .single(element, "color")?
            .map(|c| -> Result<_, UrdfError> {
                Ok(urdf_rs::Color {
                    rgba: urdf_rs::Vec4(cx.numbers::<4>(c, "rgba", cx.attribute(c, "rgba")?)?),
                })
            })
            .transpose()?,
        texture: cx
            .single(element, "texture")?
            .map(|t| -> Result<_, UrdfError> {
                Ok(urdf_rs::Texture {
                    filename: cx.attribute(t, "filename")?.to_string(),
                })
            })
            .transpose()?,
    })
}

fn link(element: &Element, cx: &Context<'_>, v: (u32, u32)) -> Result<urdf_rs::Link, UrdfError> {
    let inertial = match cx.single(element, "inertial")? {
        None => urdf_rs::Inertial::default(),
        Some(i) => {
            let mass = cx.required(i, "mass")?;
            let t = cx.required(i, "inertia")?;
            urdf_rs::Inertial {
                origin: pose(cx.single(i, "origin")?, cx, v)?,
                mass: urdf_rs::Mass {
                    value: cx.required_f64(mass, "value")?,
                },
                inertia: urdf_rs::Inertia {
                    ixx: cx.required_f64(t, "ixx")?,
                    ixy: cx.required_f64(t, "ixy")?,
                    ixz: cx.required_f64(t, "ixz")?,
                    iyy: cx.required_f64(t, "iyy")?,
                    iyz: cx.required_f64(t, "iyz")?,
                    izz: cx.required_f64(t, "izz")?,
                },
            }
        }
    };
    let mut visual = Vec::new();
    for e in element.children("visual") {
        visual.push(urdf_rs::Visual {
            name: e.attribute("name").map(str::to_string),
            origin: pose(cx.single(e, "origin")?, cx, v)?,
            geometry: geometry(e, cx, v)?,
            material: cx.single(e, "material")?.map(|m| material(m, cx)).transpose()?,
        });
    }
    let mut collision = Vec::new();
    for e in element.children("collision") {
        collision.push(urdf_rs::Collision {
            name: e.attribute("name").map(str::to_string),
            origin: pose(cx.single(e, "origin")?, cx, v)?,
            geometry: geometry(e, cx, v)?,
        });
    }
    Ok(urdf_rs::Link {
        name: cx.attribute(element, "name")?.to_string(),
        inertial,
        visual,
        collision,
    })
}

fn joint_type(cx: &Context<'_>, value: &str) -> Result<urdf_rs::JointType, UrdfError> {
    use urdf_rs::JointType::*;
    Ok(match value {
        "revolute" => Revolute,
        "continuous" => Continuous,
        "prismatic" => Prismatic,
        "fixed" => Fixed,
        "floating" => Floating,
        "planar" => Planar,
        "spherical" => Spherical,
        other => return Err(cx.error(format!("unknown joint type '{}'", clip(other, 40)))),
    })
}

/// `<limit>` as urdf-rs reads it: before URDF 1.2, `velocity` is required, the other
/// bounds default to 0 and the 1.2 attributes are ignored; from 1.2 on, an omitted bound is
/// infinite, none may be negative and `deceleration` defaults to `acceleration`.
fn limit(element: &Element, cx: &Context<'_>, v: (u32, u32)) -> Result<urdf_rs::JointLimit, UrdfError> {
    if v < (1, 2) {
        return Ok(urdf_rs::JointLimit {
            lower: cx.f64_or(element, "lower", 0.0)?,
            upper: cx.f64_or(element, "upper", 0.0)?,
            effort: cx.f64_or(element, "effort", 0.0)?,
            velocity: cx.required_f64(element, "velocity")?,
            ..urdf_rs::JointLimit::default()
        });
    }
    let lower = cx.f64_or(element, "lower", f64::NEG_INFINITY)?;
    let upper = cx.f64_or(element, "upper", f64::INFINITY)?;
    if upper < lower {
        return Err(cx.error(format!("<limit> upper ({upper}) is smaller than lower ({lower})")));
    }
    let non_negative = |key: &str| -> Result<Option<f64>, UrdfError> {
        match cx.optional_f64(element, key)? {
            Some(x) if x < 0.0 => Err(cx.error(format!("<limit> {key} ({x}) is negative (URDF 1.2)"))),
            x => Ok(x),
        }
    };
    let effort = non_negative("effort")?.unwrap_or(f64::INFINITY);
    let velocity = non_negative("velocity")?.unwrap_or(f64::INFINITY);
    let acceleration = non_negative("acceleration")?.unwrap_or(f64::INFINITY);
    let deceleration = non_negative("deceleration")?.unwrap_or(acceleration);
    let jerk = non_negative("jerk")?.unwrap_or(f64::INFINITY);
    Ok(urdf_rs::JointLimit {
        lower,
        upper,
        effort,
        velocity,
        acceleration,
        deceleration,
        jerk,
    })
}

fn joint(element: &Element, cx: &Context<'_>, v: (u32, u32)) -> Result<urdf_rs::Joint, UrdfError> {
    let link_name = |role: &str| -> Result<urdf_rs::LinkName, UrdfError> {
        Ok(urdf_rs::LinkName {
            link: cx.attribute(cx.required(element, role)?, "link")?.to_string(),
        })
    };
    Ok(urdf_rs::Joint {
        name: cx.attribute(element, "name")?.to_string(),
        joint_type: joint_type(cx, cx.attribute(element, "type")?)?,
        origin: pose(cx.single(element, "origin")?, cx, v)?,
        parent: link_name("parent")?,
        child: link_name("child")?,
        axis: match cx.single(element, "axis")? {
            None => urdf_rs::Axis::default(),
            Some(a) => urdf_rs::Axis {
                xyz: urdf_rs::Vec3(cx.numbers::<3>(a, "xyz", cx.attribute(a, "xyz")?)?),
            },
        },
        limit: match cx.single(element, "limit")? {
            None => urdf_rs::JointLimit::default(),
            Some(l) => limit(l, cx, v)?,
        },
        calibration: cx
            .single(element, "calibration")?
            .map(|c| -> Result<_, UrdfError> {
                Ok(urdf_rs::Calibration {
                    rising: cx.optional_f64(c, "rising")?,
                    falling: cx.optional_f64(c, "falling")?,
                })
            })
            .transpose()?,
        dynamics: cx
            .single(element, "dynamics")?
            .map(|d| -> Result<_, UrdfError> {
                Ok(urdf_rs::Dynamics {
                    damping: cx.f64_or(d, "damping", 0.0)?,
                    friction: cx.f64_or(d, "friction", 0.0)?,
                })
            })
            .transpose()?,
        mimic: cx
            .single(element, "mimic")?
            .map(|m| -> Result<_, UrdfError> {
                Ok(urdf_rs::Mimic {
                    joint: cx.attribute(m, "joint")?.to_string(),
                    multiplier: cx.optional_f64(m, "multiplier")?,
                    offset: cx.optional_f64(m, "offset")?,
                })
            })
            .transpose()?,
        safety_controller: cx
            .single(element, "safety_controller")?
            .map(|s| -> Result<_, UrdfError> {
                Ok(urdf_rs::SafetyController {
                    soft_lower_limit: cx.f64_or(s, "soft_lower_limit", 0.0)?,
                    soft_upper_limit: cx.f64_or(s, "soft_upper_limit", 0.0)?,
                    k_position: cx.f64_or(s, "k_position", 0.0)?,
                    k_velocity: cx.required_f64(s, "k_velocity")?,
                })
            })
            .transpose()?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::prescan::{self, ScanLimits};

    /// The document as [`super::super::urdf::parse`] hands it over.
    fn kept(text: &str) -> String {
        let report = prescan::scan(text, &ScanLimits::default()).expect("the pre-scan accepts it");
        report.kept_text(text).into_owned()
    }

    fn fixtures() -> Vec<std::path::PathBuf> {
        let mut found = Vec::new();
        let mut dirs = vec![std::path::PathBuf::from(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/fixtures"
        ))];
        while let Some(dir) = dirs.pop() {
            for entry in std::fs::read_dir(&dir).expect("fixture directory") {
                let path = entry.expect("entry").path();
                if path.is_dir() {
                    dirs.push(path);
                } else if path.extension().is_some_and(|e| e == "urdf") {
                    found.push(path);
                }
            }
        }
        found.sort();
        found
    }

    #[test]
    fn reads_every_fixture_as_urdf_rs_does() {
        let files = fixtures();
        assert!(files.len() > 60, "only {} fixtures found", files.len());
        let mut compared = 0;
        for path in &files {
            // Some fixtures are refused before their elements are read (UTF-16, hostile).
            let Ok(text) = std::fs::read_to_string(path) else {
                continue;
            };
            let Ok(report) = prescan::scan(&text, &ScanLimits::default()) else {
                continue;
            };
            let text = report.kept_text(&text);
            let theirs = urdf_rs::read_from_string(&text);
            let ours = read(&text);
            match (&theirs, &ours) {
                (Ok(theirs), Ok(ours)) => {
                    assert_eq!(format!("{theirs:?}"), format!("{ours:?}"), "{}", path.display());
                    compared += 1;
                }
                (Err(_), Err(_)) => {}
                _ => panic!(
                    "{}: urdf-rs {:?}, this reader {:?}",
                    path.display(),
                    theirs.as_ref().map(|_| ()),
                    ours.as_ref().map(|_| ())
                ),
            }
        }
        assert!(compared > 60, "only {compared} fixtures were read by both");
    }

    /// Small documents at the edges of urdf-rs's rules: the same answer, and on success
    /// the same robot.
    #[test]
    fn agrees_with_urdf_rs_at_the_edges_of_its_rules() {
        let joint = |inner: &str| {
            format!(
                r#"<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="revolute">{inner}<parent link="a"/><child link="b"/></joint></robot>"#
            )
        };
        let link = |inner: &str| format!(r#"<robot name="r"><link name="a">{inner}</link></robot>"#);
        let versioned = |version: &str, body: &str| {
            body.replacen(
                r#"<robot name="r">"#,
                &format!(r#"<robot name="r" version="{version}">"#),
                1,
            )
        };
        let limit = r#"<limit lower="-1" upper="1" effort="2" velocity="3"/>"#;
        let inertia = r#"<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>"#;
        let cases = [
            joint(limit),
            joint(&format!(r#"<origin xyz="1 0 0"/><origin xyz="2 0 0"/>{limit}"#)),
            joint(r#"<limit lower="0" upper="1" effort="1"/>"#),
            // Every default: limit bounds and effort, dynamics, calibration, the safety
            // controller, the axis, the origin's rpy.
            joint(r#"<limit velocity="1"/><dynamics/><calibration/><safety_controller k_velocity="2"/><origin xyz="1 2 3"/>"#),
            joint(r#"<limit velocity="1"/><dynamics friction="0.3"/><calibration falling="0.2"/><origin rpy="1 2 3"/>"#),
            versioned("1.2", &joint("<limit/>")),
            joint(&format!(r#"{limit}<axis/>"#)),
            joint(&format!(r#"{limit}<axis xyz="0 0 1"/><mimic multiplier="2"/>"#)),
            joint(&format!(r#"{limit}<mimic joint="k" offset="0.5"/><dynamics damping="0.1"/><calibration rising="1"/>"#)),
            joint(&format!(r#"{limit}<safety_controller k_position="1"/>"#)),
            joint(&format!(r#"{limit}<safety_controller k_velocity="1" soft_lower_limit="-1"/>"#)),
            joint(&format!(r#"{limit}<origin rpy="0.1 0.2 0.3" quat_xyzw="0 0 0 1"/>"#)),
            versioned("1.1", &joint(&format!(r#"{limit}<origin quat_xyzw="0 0 0.7071067811865476 0.7071067811865476"/>"#))),
            versioned("1.1", &joint(&format!(r#"{limit}<origin quat_xyzw="0.5 0.5 0.5 0.5"/>"#))),
            versioned("1.1", &joint(&format!(r#"{limit}<origin quat_xyzw="0 0.7071067811865476 0 0.7071067811865476"/>"#))),
            versioned("1.1", &joint(&format!(r#"{limit}<origin rpy="0 0 1" quat_xyzw="0 0 0 1"/>"#))),
            versioned("1.2", &joint(r#"<limit lower="0"/>"#)),
            versioned("1.2", &joint(r#"<limit lower="0" upper="1" velocity="1" acceleration="3"/>"#)),
            versioned("1.2", &joint(r#"<limit lower="1" upper="0"/>"#)),
            versioned("1.2", &joint(r#"<limit effort="-1"/>"#)),
            versioned(" 1.2 ", &joint(r#"<limit jerk="2" deceleration="1"/>"#)),
            versioned("1", &joint(limit)),
            link(&format!(r#"<inertial><origin xyz="0 0 1"/><mass value="2"/>{inertia}</inertial>"#)),
            link(&format!("<inertial>{inertia}</inertial>")),
            link(r#"<inertial><mass value="1"/></inertial>"#),
            link(&format!(r#"<inertial><mass value="1"/>{inertia}</inertial><inertial><mass value="1"/>{inertia}</inertial>"#)),
            link(r#"<visual name="v"><origin xyz="1 2 3"/><geometry><box size="1 2 3"/></geometry><material name="m"><color rgba="1 0 0 1"/></material></visual>"#),
            link(r#"<visual><geometry><box size="1 1 1"/></geometry><material><color rgba="1 0 0 1"/></material></visual>"#),
            link(r#"<visual><geometry><box size="1 1 1"/><sphere radius="1"/></geometry></visual>"#),
            link(r#"<visual><geometry><box size="1 1 1"/></geometry><geometry><sphere radius="1"/></geometry></visual>"#),
            link(r#"<visual><geometry><foo/><box size="1 1 1"/></geometry></visual>"#),
            link(r#"<visual><geometry><box size="1 1 1"/></geometry></visual><collision><geometry><cylinder radius="1" length="2"/></geometry></collision>"#),
            link(r#"<collision><geometry><capsule radius="1" length="2"/></geometry></collision><visual><geometry><mesh filename="a.stl" scale="1 2 3"/></geometry></visual><collision name="c"><geometry><sphere radius="1"/></geometry></collision>"#),
            link(r#"<visual><geometry><cylinder radius="1"/></geometry></visual>"#),
            link(r#"<visual><geometry><mesh filename="package://x/a.dae"/></geometry><material name="m"><texture filename="t.png"/></material></visual>"#),
            link(r#"<visual><geometry><box size="1 1 1"/></geometry><material name="m"><color/></material></visual>"#),
            versioned("1.2", &link(r#"<visual><geometry><box size="0 1 1"/></geometry></visual>"#)),
            versioned("1.2", &link(r#"<visual><geometry><sphere radius="2"/></geometry></visual>"#)),
            link("text <gazebo><link name=\"hidden\"/></gazebo>"),
            r#"<robot name="r"><material name="m"><color rgba="0 1 0 1"/></material><link name="a"/><gazebo reference="a"><material>Gazebo/Red</material></gazebo><transmission name="t"><joint name="j"/></transmission></robot>"#.to_string(),
            r#"<robot name="r"><material><color rgba="0 1 0 1"/></material><link name="a"/></robot>"#.to_string(),
            "<robot name=\"r &amp; co\"><link name=\"a\n\tb\"/><link name=\" c&#65; \"/></robot>".to_string(),
            r#"<robot><link name="a"/></robot>"#.to_string(),
        ];
        for case in &cases {
            let text = kept(case);
            let theirs = urdf_rs::read_from_string(&text);
            let ours = read(&text);
            match (&theirs, &ours) {
                (Ok(theirs), Ok(ours)) => assert_eq!(format!("{theirs:?}"), format!("{ours:?}"), "{case}"),
                (Err(_), Err(_)) => {}
                _ => panic!("{case}\nurdf-rs: {theirs:?}\nthis reader: {ours:?}"),
            }
        }
    }

    #[test]
    fn names_what_is_missing_and_where() {
        let text = kept(r#"<robot name="r"><link name="base"><inertial><mass value="1"/></inertial></link></robot>"#);
        let message = read(&text).expect_err("no <inertia>").to_string();
        assert!(
            message.contains("link 'base'") && message.contains("<inertial> has no <inertia>"),
            "{message}"
        );
        let text = kept(
            r#"<robot name="r"><link name="a"/><link name="b"/><joint name="elbow" type="revolute"><limit lower="0" upper="1"/><parent link="a"/><child link="b"/></joint></robot>"#,
        );
        let message = read(&text).expect_err("no velocity").to_string();
        assert!(
            message.contains("joint 'elbow'") && message.contains("<limit> has no velocity attribute"),
            "{message}"
        );
    }

    /// Where urdf-rs departs from urdfdom, this reader follows urdfdom.
    #[test]
    fn follows_urdfdom_where_urdf_rs_departs_from_it() {
        let text = kept(
            r#"<robot name="r"><link name="a"><visual><geometry><box size="1 1 1"/></geometry></visual><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial><visual><geometry><sphere radius="1"/></geometry></visual></link></robot>"#,
        );
        assert!(urdf_rs::read_from_string(&text).is_err());
        let robot = read(&text).expect("visuals around an inertial");
        assert_eq!(robot.links[0].visual.len(), 2);
        assert_eq!(robot.links[0].inertial.mass.value, 1.0);

        let text = kept(
            r#"<robot name="r" xmlns:x="urn:x"><link name="a"/><link name="b"/><joint name="j" type="fixed"><x:origin xyz="1 0 0"/><parent link="a"/><child link="b"/></joint></robot>"#,
        );
        let robot = read(&text).expect("a prefixed element is unknown");
        assert_eq!(robot.joints[0].origin.xyz.0, [0.0; 3]);
    }

    #[test]
    fn quaternion_to_rpy_inverts_the_rpy_rotation() {
        for rpy in [[0.1, 0.2, 0.3], [-2.0, 1.2, 3.0], [0.0, 0.0, 0.0], [1.0, -1.5, -0.5]] {
            let q = nalgebra::UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]);
            let back = quaternion_to_rpy([q.i, q.j, q.k, q.w]);
            for (a, b) in rpy.iter().zip(back) {
                assert!((a - b).abs() < 1e-12, "{rpy:?} -> {back:?}");
            }
        }
    }
}
