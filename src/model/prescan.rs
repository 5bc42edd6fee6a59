//! A linear-time streaming check of URDF text before the tree parser sees it.
//!
//! The tree parser (urdf-rs) recurses once per nesting level and is quadratic in depth, so
//! a small hostile document can exhaust the stack or the CPU. This pass reads the document
//! once, with a bounded element stack, and refuses what a plain URDF never contains. It
//! also records per-joint facts the tree parser loses (whether `<limit>` was written),
//! and checks that numeric attributes hold exactly the expected count of finite numbers,
//! since urdf-rs silently skips unparsable tokens.

use std::collections::HashMap;

use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;

use super::error::clip;
use super::UrdfError;

/// Structural limits of the pre-scan. Defaults suit every real URDF seen (the largest are
/// ~200 KB with a nesting depth below 10).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ScanLimits {
    /// Deepest element nesting accepted (the root `<robot>` is depth 1).
    pub max_depth: usize,
    /// Most elements in the document.
    pub max_elements: usize,
    /// Longest start tag, in bytes.
    pub max_tag_bytes: usize,
    /// Most attributes on one element.
    pub max_attributes: usize,
}

impl Default for ScanLimits {
    fn default() -> Self {
        ScanLimits {
            max_depth: 32,
            max_elements: 50_000,
            max_tag_bytes: 4096,
            max_attributes: 32,
        }
    }
}

/// Facts about one top-level `<joint>` that the tree parser does not keep.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct JointFacts {
    /// The `type` attribute as written, if any.
    pub type_attr: Option<String>,
    /// Whether a `<limit>` child was written.
    pub has_limit: bool,
}

/// What the pre-scan learnt about the document.
#[derive(Debug, Clone, Default)]
pub struct ScanReport {
    /// Facts for each top-level joint, by name (first occurrence).
    pub joints: HashMap<String, JointFacts>,
    /// Names of top-level joints in document order (duplicates included).
    pub joint_order: Vec<String>,
}

/// Expected count of numbers in a numeric attribute of a URDF element, `None` when the
/// attribute is not numeric.
fn numeric_arity(element: &str, attribute: &str) -> Option<usize> {
    match (element, attribute) {
        ("origin", "xyz" | "rpy") => Some(3),
        ("origin", "quat_xyzw") => Some(4),
        ("axis", "xyz") => Some(3),
        ("box", "size") => Some(3),
        ("mesh", "scale") => Some(3),
        ("cylinder" | "capsule", "radius" | "length") => Some(1),
        ("sphere", "radius") => Some(1),
        ("color", "rgba") => Some(4),
        ("mass", "value") => Some(1),
        ("inertia", "ixx" | "ixy" | "ixz" | "iyy" | "iyz" | "izz") => Some(1),
        ("limit", "lower" | "upper" | "effort" | "velocity" | "acceleration" | "deceleration" | "jerk") => Some(1),
        ("mimic", "multiplier" | "offset") => Some(1),
        ("dynamics", "damping" | "friction") => Some(1),
        ("calibration", "rising" | "falling") => Some(1),
        ("safety_controller", "soft_lower_limit" | "soft_upper_limit" | "k_position" | "k_velocity") => Some(1),
        _ => None,
    }
}

fn check_numbers(element: &str, attribute: &str, value: &str, expected: usize) -> Result<(), UrdfError> {
    let mut count = 0;
    let mut ok = true;
    for token in value.split_ascii_whitespace() {
        count += 1;
        match token.parse::<f64>() {
            Ok(v) if v.is_finite() => {}
            _ => ok = false,
        }
    }
    if ok && count == expected {
        Ok(())
    } else {
        Err(UrdfError::BadNumber {
            element: element.to_string(),
            attribute: attribute.to_string(),
            expected,
            value: clip(value, 60),
        })
    }
}

/// Scans `text` once and refuses documents outside the limits or outside plain URDF:
/// a DOCTYPE, a root other than one `<robot>`, content after the root, xacro elements or
/// `${...}` expressions, and malformed numeric attributes.
pub fn scan(text: &str, limits: &ScanLimits) -> Result<ScanReport, UrdfError> {
    let mut reader = Reader::from_str(text);
    reader.config_mut().check_end_names = true;
    let mut report = ScanReport::default();
    // Names of the open elements; bounded by `max_depth`.
    let mut stack: Vec<String> = Vec::with_capacity(limits.max_depth + 1);
    let mut elements = 0usize;
    let mut root_done = false;
    let mut current_joint: Option<String> = None;

    loop {
        let position = reader.buffer_position();
        let event = reader.read_event().map_err(|e| UrdfError::Xml {
            position: reader.error_position(),
            message: clip(&e.to_string(), 160),
        })?;
        match event {
            Event::Start(ref start) | Event::Empty(ref start) => {
                let is_empty = matches!(event, Event::Empty(_));
                elements += 1;
                if elements > limits.max_elements {
                    return Err(UrdfError::LimitExceeded {
                        what: "elements",
                        limit: limits.max_elements,
                        position,
                    });
                }
                if start.len() > limits.max_tag_bytes {
                    return Err(UrdfError::LimitExceeded {
                        what: "bytes in a start tag",
                        limit: limits.max_tag_bytes,
                        position,
                    });
                }
                if stack.len() + 1 > limits.max_depth {
                    return Err(UrdfError::LimitExceeded {
                        what: "levels of nesting",
                        limit: limits.max_depth,
                        position,
                    });
                }
                let name = start.name().0.to_string();
                if stack.is_empty() {
                    if root_done {
                        return Err(UrdfError::Forbidden {
                            what: "content after the root element",
                            detail: format!("a second top-level element <{}>", clip(&name, 40)),
                        });
                    }
                    if name != "robot" {
                        return Err(UrdfError::Forbidden {
                            what: "a root element other than <robot>",
                            detail: format!("the root is <{}>", clip(&name, 40)),
                        });
                    }
                }
                if name.starts_with("xacro:") {
                    return Err(UrdfError::Forbidden {
                        what: "xacro",
                        detail: format!("element <{}>; expand the xacro file to URDF first", clip(&name, 40)),
                    });
                }
                check_attributes(start, &name, &stack, limits, &mut report, &mut current_joint)?;
                if is_empty {
                    if stack.is_empty() {
                        root_done = true;
                    }
                } else {
                    stack.push(name);
                }
            }
            Event::End(_) => {
                stack.pop();
                match stack.len() {
                    0 => root_done = true,
                    1 => current_joint = None,
                    _ => {}
                }
            }
            Event::Text(ref t) => {
                let raw: &str = t.as_ref();
                if raw.contains("${") {
                    return Err(UrdfError::Forbidden {
                        what: "xacro",
                        detail: "a ${...} expression in text; expand the xacro file to URDF first".into(),
                    });
                }
                if stack.is_empty() && !raw.trim().is_empty() {
                    return Err(UrdfError::Forbidden {
                        what: "text outside the root element",
                        detail: format!("\"{}\"", clip(raw.trim(), 40)),
                    });
                }
            }
            Event::CData(_) | Event::GeneralRef(_) => {
                if stack.is_empty() {
                    return Err(UrdfError::Forbidden {
                        what: "content outside the root element",
                        detail: "character data or a reference".into(),
                    });
                }
            }
            Event::DocType(_) => {
                return Err(UrdfError::Forbidden {
                    what: "a DOCTYPE",
                    detail: "document type declarations (and the entities they define) are refused".into(),
                });
            }
            Event::PI(_) if root_done => {
                return Err(UrdfError::Forbidden {
                    what: "content after the root element",
                    detail: "a processing instruction".into(),
                });
            }
            Event::Decl(_) | Event::PI(_) | Event::Comment(_) => {}
            Event::Eof => break,
        }
    }
    if !stack.is_empty() {
        return Err(UrdfError::Xml {
            position: reader.buffer_position(),
            message: format!(
                "unexpected end of document: <{}> is not closed",
                clip(stack.last().map_or("", |s| s), 40)
            ),
        });
    }
    if !root_done {
        return Err(UrdfError::Forbidden {
            what: "a document without <robot>",
            detail: "no root element found".into(),
        });
    }
    Ok(report)
}

fn check_attributes(
    start: &BytesStart<'_>,
    name: &str,
    stack: &[String],
    limits: &ScanLimits,
    report: &mut ScanReport,
    current_joint: &mut Option<String>,
) -> Result<(), UrdfError> {
    // Numbers are checked only inside URDF's own elements; <gazebo>, <transmission> and
    // other extensions may use attributes of the same name with other meanings.
    let in_urdf_element = stack.len() >= 2 && matches!(stack[1].as_str(), "link" | "joint" | "material")
        || stack.len() == 1 && matches!(name, "link" | "joint" | "material");
    let top_level_joint = stack.len() == 1 && name == "joint";
    let mut joint_name = None;
    let mut type_attr = None;
    for (count, attribute) in start.attributes().with_checks(true).enumerate() {
        if count + 1 > limits.max_attributes {
            return Err(UrdfError::LimitExceeded {
                what: "attributes on an element",
                limit: limits.max_attributes,
                position: 0,
            });
        }
        let attribute = attribute.map_err(|e| UrdfError::Xml {
            position: 0,
            message: clip(&e.to_string(), 160),
        })?;
        let key = attribute.key.0;
        let value: &str = &attribute.value;
        if value.contains("${") {
            return Err(UrdfError::Forbidden {
                what: "xacro",
                detail: format!(
                    "attribute {}=\"{}\" of <{}> holds a ${{...}} expression; expand the xacro file to URDF first",
                    clip(key, 40),
                    clip(value, 40),
                    clip(name, 40)
                ),
            });
        }
        if in_urdf_element {
            if let Some(expected) = numeric_arity(name, key) {
                check_numbers(name, key, value, expected)?;
            }
        }
        if top_level_joint {
            match key {
                "name" => joint_name = Some(value.to_string()),
                "type" => type_attr = Some(value.to_string()),
                _ => {}
            }
        }
    }
    if top_level_joint {
        let joint_name = joint_name.unwrap_or_default();
        report.joint_order.push(joint_name.clone());
        report.joints.entry(joint_name.clone()).or_insert(JointFacts {
            type_attr,
            has_limit: false,
        });
        *current_joint = Some(joint_name);
    } else if stack.len() == 2 && stack[1] == "joint" && name == "limit" {
        if let Some(joint) = current_joint.as_ref().and_then(|j| report.joints.get_mut(j)) {
            joint.has_limit = true;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scan_default(text: &str) -> Result<ScanReport, UrdfError> {
        scan(text, &ScanLimits::default())
    }

    #[test]
    fn accepts_plain_urdf_with_extensions() {
        let text = r#"<?xml version="1.0"?>
            <!-- comment -->
            <robot name="r" xmlns:xacro="http://wiki.ros.org/xacro">
              <link name="a"/>
              <gazebo><plugin filename="x.so" xyz="anything"/></gazebo>
              <transmission name="t"><joint name="j"><hardwareInterface>E</hardwareInterface></joint></transmission>
              <joint name="j" type="revolute"><parent link="a"/><child link="b"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
              <link name="b"/>
            </robot>
            <!-- trailing comment -->
        "#;
        let report = scan_default(text).unwrap();
        assert_eq!(report.joint_order, vec!["j".to_string()]);
        assert!(report.joints["j"].has_limit);
        assert_eq!(report.joints["j"].type_attr.as_deref(), Some("revolute"));
    }

    #[test]
    fn refuses_doctype() {
        let text = r#"<!DOCTYPE robot [<!ENTITY a "b">]><robot name="r"><link name="a"/></robot>"#;
        assert!(matches!(
            scan_default(text),
            Err(UrdfError::Forbidden { what: "a DOCTYPE", .. })
        ));
    }

    #[test]
    fn refuses_other_root_and_content_after_root() {
        assert!(matches!(scan_default("<sdf/>"), Err(UrdfError::Forbidden { .. })));
        assert!(matches!(
            scan_default("<robot name='a'/><robot name='b'/>"),
            Err(UrdfError::Forbidden { .. })
        ));
        assert!(matches!(
            scan_default("<robot name='a'/>junk"),
            Err(UrdfError::Forbidden { .. })
        ));
        assert!(matches!(
            scan_default("<!-- only a comment -->"),
            Err(UrdfError::Forbidden { .. })
        ));
    }

    #[test]
    fn refuses_deep_nesting_without_reading_everything() {
        let deep = "<robot name='r'>".to_string() + &"<a>".repeat(100_000);
        match scan_default(&deep) {
            Err(UrdfError::LimitExceeded {
                what: "levels of nesting",
                limit: 32,
                ..
            }) => {}
            other => panic!("unexpected {other:?}"),
        }
        let ok = "<robot name='r'>".to_string() + &"<a>".repeat(31) + &"</a>".repeat(31) + "</robot>";
        assert!(scan_default(&ok).is_ok());
    }

    #[test]
    fn refuses_too_many_elements_attributes_and_long_tags() {
        let many = "<robot name='r'>".to_string() + &"<a/>".repeat(50_000) + "</robot>";
        assert!(matches!(
            scan_default(&many),
            Err(UrdfError::LimitExceeded { what: "elements", .. })
        ));
        let attrs: String = (0..33).map(|i| format!(" a{i}='1'")).collect();
        let text = format!("<robot name='r'><link name='l'{attrs}/></robot>");
        assert!(matches!(
            scan_default(&text),
            Err(UrdfError::LimitExceeded {
                what: "attributes on an element",
                ..
            })
        ));
        let long = format!("<robot name='r'><link name='{}'/></robot>", "x".repeat(5000));
        assert!(matches!(
            scan_default(&long),
            Err(UrdfError::LimitExceeded {
                what: "bytes in a start tag",
                ..
            })
        ));
    }

    #[test]
    fn refuses_xacro() {
        assert!(matches!(
            scan_default("<robot name='r'><xacro:macro name='m'/></robot>"),
            Err(UrdfError::Forbidden { what: "xacro", .. })
        ));
        assert!(matches!(
            scan_default("<robot name='r'><link name='${prefix}base'/></robot>"),
            Err(UrdfError::Forbidden { what: "xacro", .. })
        ));
    }

    #[test]
    fn refuses_bad_numbers() {
        for (attr, bad) in [
            ("xyz", "1 foo 2 3"),
            ("xyz", "1 2"),
            ("xyz", "1 2 3 4"),
            ("xyz", "nan 0 0"),
            ("xyz", "inf 0 0"),
            ("xyz", "1e400 0 0"),
            ("rpy", ""),
        ] {
            let text = format!(
                "<robot name='r'><link name='a'/><joint name='j' type='fixed'><origin {attr}='{bad}'/><parent link='a'/><child link='b'/></joint><link name='b'/></robot>"
            );
            match scan_default(&text) {
                Err(UrdfError::BadNumber {
                    element,
                    attribute,
                    expected: 3,
                    ..
                }) => {
                    assert_eq!(element, "origin");
                    assert_eq!(attribute, attr);
                }
                other => panic!("{bad}: unexpected {other:?}"),
            }
        }
        let mass = "<robot name='r'><link name='a'><inertial><mass value='1 2'/></inertial></link></robot>";
        assert!(matches!(
            scan_default(mass),
            Err(UrdfError::BadNumber { expected: 1, .. })
        ));
    }

    #[test]
    fn reports_malformed_xml() {
        assert!(matches!(
            scan_default("<robot name='r'><link></robot>"),
            Err(UrdfError::Xml { .. })
        ));
        assert!(matches!(
            scan_default("<robot name='r'><link name='a'>"),
            Err(UrdfError::Xml { .. })
        ));
        assert!(matches!(
            scan_default("<robot name='r' name='s'/>"),
            Err(UrdfError::Xml { .. })
        ));
    }
}
