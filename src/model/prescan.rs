//! A linear-time streaming check of URDF text before its elements are read.
//!
//! This pass reads the document once, with a bounded element stack, and refuses what a
//! plain URDF never contains (so the element reader after it, [`super::elements`], only
//! meets documents of bounded depth and size). It also records per-joint facts the
//! element types lose (whether `<limit>` was written), and checks that numeric attributes
//! hold exactly the expected count of finite numbers.
//!
//! Attribute values are read as XML defines them: a raw `<` is malformed, and the
//! predefined entities and character references (`&amp;`, `&#38;`) are decoded, as the
//! element reader decodes them, before any check or comparison.
//!
//! Some elements that real URDFs contain make the tree parser fail the whole document
//! although they carry nothing a kinematic model needs: a `<visual>` or `<collision>`
//! without usable geometry (no `<geometry>`, no shape, a `<mesh>` without `filename`) and a
//! `<texture>` without `filename`. The pre-scan records their byte ranges in
//! [`ScanReport::removed`], with a warning each, and [`ScanReport::kept_text`] gives the
//! document without them.

use std::borrow::Cow;
use std::ops::Range;

use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;

use super::error::{clip, element_name};
use super::UrdfError;

/// Largest accepted `|‖q‖ − 1|` of a `quat_xyzw` origin (the quaternion is then normalised).
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

/// Structural limits of the pre-scan. Defaults suit every real URDF seen (the largest are
/// ~200 KB with a nesting depth below 10 and fewer than 200 links).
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
    /// Most `<link>` elements, and separately most `<joint>` elements, in a robot.
    pub max_links: usize,
}

impl Default for ScanLimits {
    fn default() -> Self {
        ScanLimits {
            max_depth: 32,
            max_elements: 50_000,
            max_tag_bytes: 4096,
            max_attributes: 32,
            max_links: 1000,
        }
    }
}

/// Facts about one top-level `<joint>` that the tree parser does not keep.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct JointFacts {
    /// The `name` attribute, decoded (empty when missing).
    pub name: String,
    /// The `type` attribute, decoded, if any.
    pub type_attr: Option<String>,
    /// Whether a `<limit>` child was written.
    pub has_limit: bool,
}

/// What the pre-scan learnt about the document.
#[derive(Debug, Clone, Default)]
pub struct ScanReport {
    /// Facts for each top-level joint, in document order (duplicates included).
    pub joints: Vec<JointFacts>,
    /// Byte ranges of whole elements to leave out before the tree parser reads the text:
    /// increasing and disjoint.
    pub removed: Vec<Range<usize>>,
    /// Leniencies, each starting with the element it concerns (`link 'x': ...`).
    pub warnings: Vec<String>,
}

impl ScanReport {
    /// `text` (the scanned document) without the [`ScanReport::removed`] elements.
    pub fn kept_text<'t>(&self, text: &'t str) -> Cow<'t, str> {
        if self.removed.is_empty() {
            return Cow::Borrowed(text);
        }
        let mut kept = String::with_capacity(text.len());
        let mut from = 0;
        for range in &self.removed {
            kept.push_str(&text[from..range.start]);
            from = range.end;
        }
        kept.push_str(&text[from..]);
        Cow::Owned(kept)
    }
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

fn check_numbers(owner: &str, element: &str, attribute: &str, value: &str, expected: usize) -> Result<(), UrdfError> {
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
            owner: owner.to_string(),
            element: element.to_string(),
            attribute: attribute.to_string(),
            expected,
            value: clip(value, 60),
        })
    }
}

/// Refuses a `quat_xyzw` whose norm is not 1 within [`QUATERNION_NORM_TOLERANCE`]; its
/// four numbers have been checked already.
fn check_quaternion(owner: &str, value: &str) -> Result<(), UrdfError> {
    let norm = value
        .split_ascii_whitespace()
        .filter_map(|t| t.parse::<f64>().ok())
        .map(|v| v * v)
        .sum::<f64>()
        .sqrt();
    if (norm - 1.0).abs() <= QUATERNION_NORM_TOLERANCE {
        Ok(())
    } else {
        Err(UrdfError::invalid(
            owner,
            format!(
                "<origin> quat_xyzw=\"{}\" is not a unit quaternion (norm {norm:.6}, accepted within {QUATERNION_NORM_TOLERANCE} of 1)",
                clip(value, 60)
            ),
        ))
    }
}

/// The attributes of one start tag that the scan acts upon, decoded.
#[derive(Default)]
struct Attributes {
    name: Option<String>,
    type_attr: Option<String>,
    filename: Option<String>,
    version: Option<String>,
    /// `link` of a joint's `<parent>` or `<child>`.
    link: Option<String>,
    /// `quat_xyzw` of an `<origin>` in a URDF element, its four numbers checked.
    quaternion: Option<String>,
    /// Namespace prefixes this element declares (`xmlns:p="…"`).
    declared: Vec<String>,
    /// Prefixes of its attributes' names (other than `xmlns:`), to be bound in scope.
    prefixes: Vec<String>,
}

/// Whether `c` may start an XML name (the `NameStartChar` production, without ':').
fn is_name_start_char(c: char) -> bool {
    matches!(c,
        'A'..='Z' | '_' | 'a'..='z' | '\u{C0}'..='\u{D6}' | '\u{D8}'..='\u{F6}' | '\u{F8}'..='\u{2FF}'
        | '\u{370}'..='\u{37D}' | '\u{37F}'..='\u{1FFF}' | '\u{200C}'..='\u{200D}' | '\u{2070}'..='\u{218F}'
        | '\u{2C00}'..='\u{2FEF}' | '\u{3001}'..='\u{D7FF}' | '\u{F900}'..='\u{FDCF}' | '\u{FDF0}'..='\u{FFFD}'
        | '\u{10000}'..='\u{EFFFF}')
}

/// Whether `c` may continue an XML name (`NameChar`, without ':').
fn is_name_char(c: char) -> bool {
    is_name_start_char(c)
        || matches!(c, '-' | '.' | '0'..='9' | '\u{B7}' | '\u{300}'..='\u{36F}' | '\u{203F}'..='\u{2040}')
}

fn is_nc_name(s: &str) -> bool {
    let mut chars = s.chars();
    chars.next().is_some_and(is_name_start_char) && chars.all(is_name_char)
}

/// Checks that `name` (of an element or attribute, as `what` says) is a qualified XML name,
/// `local` or `prefix:local`, and returns its prefix.
fn check_qname<'n>(name: &'n str, what: &str, position: u64) -> Result<Option<&'n str>, UrdfError> {
    let (prefix, local) = match name.split_once(':') {
        Some((p, l)) => (Some(p), l),
        None => (None, name),
    };
    if prefix.is_none_or(is_nc_name) && is_nc_name(local) {
        return Ok(prefix);
    }
    Err(UrdfError::Xml {
        position,
        message: format!(
            "{what} name '{}' is not an XML name (letters, digits, '_', '-', '.', one ':' after a prefix; not starting with a digit, '-' or '.')",
            visible(&clip(name, 40))
        ),
    })
}

/// A `<visual>` or `<collision>` of a link, kept only if it has usable geometry.
struct Candidate {
    kind: &'static str,
    start: usize,
    has_geometry: bool,
    has_shape: bool,
    problem: Option<&'static str>,
    /// Removals inside it, committed only if the element itself is kept.
    inner: Vec<(Range<usize>, String)>,
}

/// An element being removed whose end tag is still to come.
struct OpenRemoval {
    depth: usize,
    start: usize,
    warning: String,
}

/// Scans `text` once and refuses documents outside the limits or outside plain URDF:
/// a DOCTYPE, a root other than one `<robot>`, content after the root, names that are not
/// XML names or whose namespace prefix is not declared, xacro elements or `${...}`
/// expressions, malformed numeric attributes, quaternions that are not of unit
/// norm, and more links or joints than [`ScanLimits::max_links`].
pub fn scan(text: &str, limits: &ScanLimits) -> Result<ScanReport, UrdfError> {
    // XML allows neither NUL nor most control characters anywhere; a file full of NULs is
    // usually UTF-16 read as UTF-8.
    if let Some((at, c)) = text.char_indices().find(|&(_, c)| !is_xml_char(c)) {
        let utf16 = c == '\0' && text.bytes().filter(|&b| b == 0).count() * 4 > text.len();
        return Err(UrdfError::Xml {
            position: at as u64,
            message: format!(
                "the character U+{:04X} is not allowed in XML{}",
                c as u32,
                if utf16 {
                    "; the file looks like UTF-16: save it as UTF-8"
                } else {
                    ""
                }
            ),
        });
    }
    let mut reader = Reader::from_str(text);
    reader.config_mut().check_end_names = true;
    reader.config_mut().check_comments = true;
    let mut report = ScanReport::default();
    // Names of the open elements; bounded by `max_depth`.
    let mut stack: Vec<String> = Vec::with_capacity(limits.max_depth + 1);
    let mut elements = 0usize;
    let mut links = 0usize;
    let mut joints = 0usize;
    let mut root_done = false;
    let mut urdf_version = (1u32, 0u32);
    // How warnings and errors name the top-level element being read: `link 'base'`.
    let mut top: Option<String> = None;
    let mut candidate: Option<Candidate> = None;
    let mut open_removal: Option<OpenRemoval> = None;
    // Namespace prefixes in scope, with the depth of the element declaring each.
    let mut namespaces: Vec<(usize, String)> = Vec::new();

    loop {
        let position = reader.buffer_position();
        let event = reader.read_event().map_err(|e| read_error(&reader, &e))?;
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
                let element_prefix = check_qname(&name, "element", position)?.map(str::to_string);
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
                            detail: format!("the root is <{}>", visible(&clip(&name, 40))),
                        });
                    }
                }
                if name.starts_with("xacro:") {
                    return Err(UrdfError::Forbidden {
                        what: "xacro",
                        detail: format!("element <{}>; expand the xacro file to URDF first", clip(&name, 40)),
                    });
                }
                if stack.len() == 1 && (name == "link" || name == "joint") {
                    let (count, what) = if name == "link" {
                        (&mut links, "links")
                    } else {
                        (&mut joints, "joints")
                    };
                    *count += 1;
                    if *count > limits.max_links {
                        return Err(UrdfError::LimitExceeded {
                            what,
                            limit: limits.max_links,
                            position,
                        });
                    }
                }
                let owner = match (&top, stack.len()) {
                    (Some(t), 2..) => t.clone(),
                    _ => "robot".to_string(),
                };
                let attributes = check_attributes(start, &name, &owner, &stack, limits, position)?;
                namespaces.extend(attributes.declared.iter().map(|p| (stack.len(), p.clone())));
                check_prefixes(
                    &name,
                    element_prefix.as_deref(),
                    &attributes.prefixes,
                    &namespaces,
                    position,
                )?;
                if is_empty {
                    namespaces.retain(|(depth, _)| *depth < stack.len());
                }
                if let Some(quaternion) = &attributes.quaternion {
                    check_quaternion(&owner, quaternion)?;
                    if urdf_version < (1, 1) {
                        report.warnings.push(clip(
                            &format!(
                                "{owner}: <origin> quat_xyzw is ignored, as urdfdom ignores it, because the <robot> does not declare version=\"1.1\" or later"
                            ),
                            300,
                        ));
                    }
                }
                let after = reader.buffer_position() as usize;
                let start_offset = position as usize;
                match stack.len() {
                    0 => urdf_version = parse_version(attributes.version.as_deref()),
                    1 => {
                        if name == "link" && attributes.name.is_none() {
                            return Err(UrdfError::invalid("link", "a <link> has no name attribute"));
                        }
                        let decoded = attributes.name.clone().unwrap_or_default();
                        top = Some(element_name(&name, &decoded));
                        if name == "joint" {
                            report.joints.push(JointFacts {
                                name: decoded,
                                type_attr: attributes.type_attr.clone(),
                                has_limit: false,
                            });
                        }
                    }
                    2 if stack[1] == "joint" && (name == "parent" || name == "child") && attributes.link.is_none() => {
                        return Err(UrdfError::invalid(
                            top.clone().unwrap_or_else(|| "joint".into()),
                            format!("<{name}> has no link attribute (<{name} link=\"...\"/>)"),
                        ));
                    }
                    2 if stack[1] == "joint" && name == "limit" => {
                        if let Some(joint) = report.joints.last_mut() {
                            joint.has_limit = true;
                        }
                    }
                    _ => {}
                }
                // Visuals and collisions of a link: kept only with usable geometry.
                if stack.len() == 2 && stack[1] == "link" && (name == "visual" || name == "collision") {
                    let kind = if name == "visual" { "visual" } else { "collision" };
                    if is_empty {
                        report.removed.push(start_offset..after);
                        report
                            .warnings
                            .push(dropped_warning(&owner, kind, "it has no <geometry>"));
                    } else {
                        candidate = Some(Candidate {
                            kind,
                            start: start_offset,
                            has_geometry: false,
                            has_shape: false,
                            problem: None,
                            inner: Vec::new(),
                        });
                    }
                } else if let Some(c) = candidate.as_mut() {
                    if stack.len() == 3 && name == "geometry" {
                        c.has_geometry = true;
                    } else if stack.len() == 4 && stack[3] == "geometry" {
                        if matches!(name.as_str(), "box" | "cylinder" | "sphere" | "capsule" | "mesh") {
                            c.has_shape = true;
                        }
                        if name == "mesh" && attributes.filename.as_deref().is_none_or(|f| f.trim().is_empty()) {
                            c.problem = Some("its <mesh> has no filename");
                        }
                    }
                }
                // A <texture> without filename, in a visual's material or a robot-level one.
                let material_texture = name == "texture"
                    && (stack.len() == 4 && stack[1] == "link" && stack[2] == "visual" && stack[3] == "material"
                        || stack.len() == 2 && stack[1] == "material");
                if material_texture && attributes.filename.as_deref().is_none_or(|f| f.trim().is_empty()) {
                    let warning = clip(&format!("{owner}: <texture> without filename ignored"), 300);
                    if is_empty {
                        match candidate.as_mut() {
                            Some(c) => c.inner.push((start_offset..after, warning)),
                            None => {
                                report.removed.push(start_offset..after);
                                report.warnings.push(warning);
                            }
                        }
                    } else {
                        open_removal = Some(OpenRemoval {
                            depth: stack.len(),
                            start: start_offset,
                            warning,
                        });
                    }
                }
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
                namespaces.retain(|(depth, _)| *depth < stack.len());
                let end = reader.buffer_position() as usize;
                if open_removal.as_ref().is_some_and(|r| r.depth == stack.len()) {
                    if let Some(r) = open_removal.take() {
                        match candidate.as_mut() {
                            Some(c) => c.inner.push((r.start..end, r.warning)),
                            None => {
                                report.removed.push(r.start..end);
                                report.warnings.push(r.warning);
                            }
                        }
                    }
                }
                match stack.len() {
                    0 => root_done = true,
                    1 => top = None,
                    2 => {
                        if let Some(c) = candidate.take() {
                            let owner = top.as_deref().unwrap_or("link");
                            let problem = if !c.has_geometry {
                                Some("it has no <geometry>")
                            } else if !c.has_shape {
                                Some("its <geometry> has no box, cylinder, sphere, capsule or mesh")
                            } else {
                                c.problem
                            };
                            match problem {
                                Some(problem) => {
                                    report.removed.push(c.start..end);
                                    report.warnings.push(dropped_warning(owner, c.kind, problem));
                                }
                                None => {
                                    for (range, warning) in c.inner {
                                        report.removed.push(range);
                                        report.warnings.push(warning);
                                    }
                                }
                            }
                        }
                    }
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
                        detail: format!("\"{}\"", visible(&clip(raw.trim(), 40))),
                    });
                }
            }
            Event::GeneralRef(ref reference) => {
                if stack.is_empty() {
                    return Err(UrdfError::Forbidden {
                        what: "content outside the root element",
                        detail: "a reference".into(),
                    });
                }
                check_reference(reference, position)?;
            }
            // Blank lines before the declaration are tolerated, as ROS's parser tolerates them.
            Event::Decl(_)
                if !text[..position as usize]
                    .trim_start_matches('\u{feff}')
                    .trim()
                    .is_empty() =>
            {
                return Err(UrdfError::Xml {
                    position,
                    message: "an XML declaration (<?xml ...?>) may only open the document".into(),
                });
            }
            Event::CData(_) => {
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

fn dropped_warning(owner: &str, kind: &str, problem: &str) -> String {
    clip(&format!("{owner}: a <{kind}> dropped because {problem}"), 300)
}

/// Checks that every namespace prefix of element `name` (its own, `element_prefix`, and its
/// attributes' `attribute_prefixes`) is declared in scope (`namespaces`, this element's
/// declarations included) or is `xml`.
fn check_prefixes(
    name: &str,
    element_prefix: Option<&str>,
    attribute_prefixes: &[String],
    namespaces: &[(usize, String)],
    position: u64,
) -> Result<(), UrdfError> {
    let refuse = |message: String| UrdfError::Xml { position, message };
    if element_prefix == Some("xmlns") {
        return Err(refuse(format!(
            "<{}>: the prefix 'xmlns' is reserved for namespace declarations",
            clip(name, 40)
        )));
    }
    let used = element_prefix
        .map(|p| (p, "element"))
        .into_iter()
        .chain(attribute_prefixes.iter().map(|p| (p.as_str(), "attribute")));
    for (prefix, what) in used {
        if prefix != "xml" && !namespaces.iter().any(|(_, declared)| declared == prefix) {
            let prefix = clip(prefix, 40);
            return Err(refuse(format!(
                "<{}>: the namespace prefix '{prefix}' of an {what} name is not declared (xmlns:{prefix}=\"...\" on it or an enclosing element)",
                clip(name, 40)
            )));
        }
    }
    Ok(())
}

/// A reader's error as a refusal, at the position where it was found.
pub(super) fn read_error(reader: &Reader<&[u8]>, e: &quick_xml::Error) -> UrdfError {
    UrdfError::Xml {
        position: reader.error_position(),
        message: clip(&e.to_string(), 160),
    }
}

/// `major.minor` of `<robot version>`; like urdfdom, missing or malformed means 1.0.
pub(super) fn parse_version(version: Option<&str>) -> (u32, u32) {
    version
        .and_then(|v| {
            let (major, minor) = v.trim().split_once('.')?;
            Some((major.parse().ok()?, minor.parse().ok()?))
        })
        .unwrap_or((1, 0))
}

/// Decodes an attribute value: a raw `<` is malformed XML, entities are the predefined
/// ones and character references (a DOCTYPE, which could define others, is refused).
fn decode_value<'v>(raw: &'v str, key: &str, element: &str, position: u64) -> Result<Cow<'v, str>, UrdfError> {
    if raw.contains('<') {
        return Err(UrdfError::Xml {
            position,
            message: format!(
                "a raw '<' in the value of attribute '{}' of <{}> (write &lt;)",
                clip(key, 40),
                clip(element, 40)
            ),
        });
    }
    let value = quick_xml::escape::unescape(raw).map_err(|e| UrdfError::Xml {
        position,
        message: clip(
            &format!("attribute '{}' of <{}>: {e}", clip(key, 40), clip(element, 40)),
            160,
        ),
    })?;
    if let Some(c) = value.chars().find(|&c| !is_xml_char(c)) {
        return Err(UrdfError::Xml {
            position,
            message: format!(
                "attribute '{}' of <{}> refers to the character U+{:04X}, which XML does not allow",
                clip(key, 40),
                clip(element, 40),
                c as u32
            ),
        });
    }
    Ok(value)
}

/// Whether XML 1.0 allows `c` in a document (its `Char` production).
fn is_xml_char(c: char) -> bool {
    matches!(c, '\t' | '\n' | '\r' | '\u{20}'..='\u{D7FF}' | '\u{E000}'..='\u{FFFD}' | '\u{10000}'..)
}

/// `s` with characters a reader cannot see (controls, byte order marks) written as `U+XXXX`.
fn visible(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_control() || c == '\u{feff}' {
                format!("U+{:04X}", c as u32)
            } else {
                c.to_string()
            }
        })
        .collect()
}

/// A reference in text: a character XML allows, or one of the five predefined entities (a
/// DOCTYPE, which could define others, is refused).
fn check_reference(reference: &quick_xml::events::BytesRef<'_>, position: u64) -> Result<(), UrdfError> {
    let bad = |message: String| UrdfError::Xml { position, message };
    match reference.resolve_char_ref() {
        Ok(Some(c)) if is_xml_char(c) => Ok(()),
        Ok(Some(c)) => Err(bad(format!(
            "the character reference to U+{:04X} is not allowed in XML",
            c as u32
        ))),
        Ok(None) => {
            let name: &str = &reference[..];
            if matches!(name, "lt" | "gt" | "amp" | "apos" | "quot") {
                Ok(())
            } else {
                Err(bad(format!(
                    "the entity &{}; is not defined (XML defines &lt; &gt; &amp; &apos; &quot;)",
                    clip(name, 40)
                )))
            }
        }
        Err(e) => Err(bad(clip(&e.to_string(), 160))),
    }
}

fn check_attributes(
    start: &BytesStart<'_>,
    name: &str,
    owner: &str,
    stack: &[String],
    limits: &ScanLimits,
    position: u64,
) -> Result<Attributes, UrdfError> {
    // Numbers are checked only inside URDF's own elements; <gazebo>, <transmission> and
    // other extensions may use attributes of the same name with other meanings.
    let in_urdf_element = stack.len() >= 2 && matches!(stack[1].as_str(), "link" | "joint" | "material")
        || stack.len() == 1 && matches!(name, "link" | "joint" | "material");
    let mut found = Attributes::default();
    for (count, attribute) in start.attributes().with_checks(true).enumerate() {
        if count + 1 > limits.max_attributes {
            return Err(UrdfError::LimitExceeded {
                what: "attributes on an element",
                limit: limits.max_attributes,
                position,
            });
        }
        let attribute = attribute.map_err(|e| UrdfError::Xml {
            position,
            message: clip(&e.to_string(), 160),
        })?;
        let key = attribute.key.0;
        match check_qname(key, "attribute", position)? {
            Some("xmlns") => found.declared.push(key[6..].to_string()),
            Some(prefix) => found.prefixes.push(prefix.to_string()),
            None => {}
        }
        // XML reserves these prefixes: `xmlns` may not be declared, `xml` only as itself.
        if key == "xmlns:xmlns" || key == "xmlns:xml" {
            return Err(UrdfError::Xml {
                position,
                message: format!(
                    "<{}> declares the reserved namespace prefix '{}'",
                    clip(name, 40),
                    &key[6..]
                ),
            });
        }
        let value = decode_value(&attribute.value, key, name, position)?;
        if value.contains("${") {
            return Err(UrdfError::Forbidden {
                what: "xacro",
                detail: format!(
                    "attribute {}=\"{}\" of <{}> holds a ${{...}} expression; expand the xacro file to URDF first",
                    clip(key, 40),
                    clip(&value, 40),
                    clip(name, 40)
                ),
            });
        }
        if in_urdf_element {
            if let Some(expected) = numeric_arity(name, key) {
                check_numbers(owner, name, key, &value, expected)?;
                if name == "origin" && key == "quat_xyzw" {
                    found.quaternion = Some(value.to_string());
                }
            }
        }
        match key {
            "name" => found.name = Some(value.into_owned()),
            "type" => found.type_attr = Some(value.into_owned()),
            "filename" => found.filename = Some(value.into_owned()),
            "link" => found.link = Some(value.into_owned()),
            "version" if stack.is_empty() => found.version = Some(value.into_owned()),
            _ => {}
        }
    }
    Ok(found)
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
        assert_eq!(
            report.joints,
            vec![JointFacts {
                name: "j".into(),
                type_attr: Some("revolute".into()),
                has_limit: true
            }]
        );
        assert!(report.removed.is_empty() && report.warnings.is_empty());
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
    fn refuses_characters_and_references_xml_does_not_allow() {
        let xml_error = |text: &str| match scan_default(text) {
            Err(UrdfError::Xml { message, .. }) => message,
            other => panic!("{text:?}: {other:?}"),
        };
        assert!(xml_error("<robot name='r'>\0<link name='a'/></robot>").contains("U+0000"));
        let utf16: String = "<robot name='r'/>".chars().flat_map(|c| [c, '\0']).collect();
        assert!(xml_error(&utf16).contains("UTF-16"));
        assert!(xml_error("<robot name='r\u{1}'/>").contains("U+0001"));
        assert!(xml_error("<robot name='r'><link name='a&#1;'/></robot>").contains("U+0001"));
        assert!(xml_error("<robot name='r'>&#1;</robot>").contains("U+0001"));
        assert!(xml_error("<robot name='r'>&nbsp;</robot>").contains("&nbsp;"));
        assert!(
            xml_error("<robot name='r'><!-- a -- b --></robot>").contains("comment"),
            "double dash"
        );
        assert!(xml_error("<robot name='r'><?xml version='1.0'?></robot>").contains("declaration"));
        // Found by fuzzing: this one made the XML parser behind urdf-rs panic.
        assert!(xml_error("<robot xmlns:xmlns=\"x\"/>").contains("reserved namespace prefix"));
        // What XML allows stays allowed.
        for ok in [
            "\u{feff}<?xml version='1.0'?><robot name='r'/>",
            "\n\n<?xml version='1.0'?><robot name='r'/>",
            "<?xml version='1.0'?>\n<robot name='r'>&lt;&amp;&#233;&#x41;</robot>",
            "<robot name='r'>\t\r\n<!-- - a - --></robot>",
        ] {
            assert!(scan_default(ok).is_ok(), "{ok:?}: {:?}", scan_default(ok));
        }
    }

    #[test]
    fn names_a_link_or_joint_end_without_its_attribute() {
        let invalid = |text: &str| match scan_default(text) {
            Err(UrdfError::Invalid { element, message }) => format!("{element}: {message}"),
            other => panic!("{text:?}: {other:?}"),
        };
        assert_eq!(
            invalid("<robot name='r'><link/></robot>"),
            "link: a <link> has no name attribute"
        );
        assert_eq!(
            invalid("<robot name='r'><joint name='j' type='fixed'><parent/><child link='b'/></joint></robot>"),
            "joint 'j': <parent> has no link attribute (<parent link=\"...\"/>)"
        );
    }

    #[test]
    fn reports_malformed_xml() {
        assert!(matches!(
            scan_default("<robot name='r'><link name='a'></robot>"),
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

    /// Found by comparing with urdf-rs's XML parsers on a fuzzed corpus: quick-xml reads
    /// these tags, XML and its namespaces do not allow them.
    #[test]
    fn refuses_names_xml_does_not_allow_and_undeclared_prefixes() {
        let link = |tag: &str| format!(r#"<robot name="r"><link name="a">{tag}</link></robot>"#);
        for (text, says) in [
            (
                r#"<robot ```nape="one"><link name="a"/></robot>"#.to_string(),
                "attribute name '```nape'",
            ),
            (link(r#"<child link="c"/="x"/>"#), "attribute name '/'"),
            (link(r#"<visual 2d="1"/>"#), "attribute name '2d'"),
            (link("<@x/>"), "element name '@x'"),
            (link("<a:b:c/>"), "element name 'a:b:c'"),
            (
                link(r#"<origin xxmlns:xyz="1 2 3"/>"#),
                "prefix 'xxmlns' of an attribute name is not declared",
            ),
            (
                link("<gz:plugin/>"),
                "prefix 'gz' of an element name is not declared (xmlns:gz=\"...\"",
            ),
            (
                link(r#"<visual gz:k="1"/>"#),
                "prefix 'gz' of an attribute name is not declared (xmlns:gz=\"...\"",
            ),
            (link("<xmlns:foo/>"), "the prefix 'xmlns' is reserved"),
            (
                r#"<robot name="r"><link name="a"><x:a xmlns:x="urn:x"/><x:b/></link></robot>"#.to_string(),
                "prefix 'x' of an element name",
            ),
        ] {
            match scan_default(&text) {
                Err(UrdfError::Xml { message, .. }) => assert!(message.contains(says), "{text}: {message}"),
                other => panic!("{text}: {other:?}"),
            }
        }
        // Declared on the element itself or an ancestor, or the built-in `xml`.
        for text in [
            r#"<robot name="r" xmlns:gz="urn:gz"><link name="a"/><gazebo><gz:plugin gz:name="p"/></gazebo></robot>"#,
            r#"<robot name="r"><link name="a"><x:a xmlns:x="urn:x" x:k="1"/></link></robot>"#,
            r#"<robot name="r" xml:lang="en"><link name="é-1.b_c"/></robot>"#,
        ] {
            assert!(scan_default(text).is_ok(), "{text}");
        }
    }

    #[test]
    fn refuses_a_raw_less_than_in_attribute_values() {
        for text in [
            "<robot name='r'><link name='a<b'/></robot>",
            "<robot name='r'><link name=\"<\"/></robot>",
            "<robot name='r'><gazebo reference='a<b'/></robot>",
        ] {
            match scan_default(text) {
                Err(UrdfError::Xml { position, message }) => {
                    assert!(message.contains("raw '<'"), "{message}");
                    assert!(position > 0, "{text}");
                }
                other => panic!("{text}: unexpected {other:?}"),
            }
        }
    }

    #[test]
    fn decodes_attribute_values() {
        let text = r#"<robot name="r"><joint name="j&amp;1" type="&#114;evolute"><limit lower="&#45;1" upper="1"/></joint></robot>"#;
        let report = scan_default(text).unwrap();
        assert_eq!(
            report.joints,
            vec![JointFacts {
                name: "j&1".into(),
                type_attr: Some("revolute".into()),
                has_limit: true
            }]
        );
        // Numbers are checked after decoding, and so is xacro.
        assert!(matches!(
            scan_default(
                r#"<robot name="r"><link name="a"><visual><origin xyz="1 2 &#120;"/></visual></link></robot>"#
            ),
            Err(UrdfError::BadNumber { .. })
        ));
        assert!(matches!(
            scan_default(r#"<robot name="r"><link name="&#36;{p}a"/></robot>"#),
            Err(UrdfError::Forbidden { what: "xacro", .. })
        ));
        assert!(matches!(
            scan_default(r#"<robot name="r"><link name="a&unknown;"/></robot>"#),
            Err(UrdfError::Xml { .. })
        ));
    }

    #[test]
    fn counts_links_and_joints_separately_against_max_links() {
        let limits = ScanLimits {
            max_links: 2,
            ..ScanLimits::default()
        };
        let links = "<robot name='r'><link name='a'/><link name='b'/><link name='c'/></robot>";
        match scan(links, &limits) {
            Err(UrdfError::LimitExceeded {
                what: "links",
                limit: 2,
                position,
            }) => assert_eq!(&links[position as usize..position as usize + 5], "<link"),
            other => panic!("unexpected {other:?}"),
        }
        let joints = "<robot name='r'><link name='a'/><link name='b'/>\
            <joint name='j1' type='fixed'/><joint name='j2' type='fixed'/><joint name='j3' type='fixed'/></robot>";
        assert!(matches!(
            scan(joints, &limits),
            Err(UrdfError::LimitExceeded {
                what: "joints",
                limit: 2,
                ..
            })
        ));
        // Two of each is within the limit, and nested <joint>s (transmissions) do not count.
        let ok = "<robot name='r'><link name='a'/><link name='b'/><joint name='j1' type='fixed'/><joint name='j2' type='fixed'/>\
            <transmission name='t'><joint name='j1'/><joint name='j2'/></transmission></robot>";
        assert!(scan(ok, &limits).is_ok());
        assert_eq!(ScanLimits::default().max_links, 1000);
    }

    #[test]
    fn refuses_a_quaternion_that_is_not_unit() {
        let text = "<robot name='r' version='1.1'><link name='a'><visual><origin quat_xyzw='0 0 0 0'/></visual></link></robot>";
        match scan_default(text) {
            Err(UrdfError::Invalid { element, message }) => {
                assert_eq!(element, "link 'a'");
                assert!(message.contains("norm 0.000000"), "{message}");
            }
            other => panic!("unexpected {other:?}"),
        }
        // Extensions may use the attribute for other things.
        assert!(scan_default("<robot name='r'><gazebo><origin quat_xyzw='0 0 0 0'/></gazebo></robot>").is_ok());
    }

    #[test]
    fn records_exact_ranges_of_elements_without_usable_geometry() {
        let text = "<robot name='r'>\n  <link name='a'>\n    <visual>\n      <geometry><mesh/></geometry>\n    </visual>\n    \
            <collision><geometry><box size='1 1 1'/></geometry></collision>\n    <visual/>\n    \
            <visual><geometry><sphere radius='1'/></geometry><material name='m'><texture> </texture></material></visual>\n  \
            </link>\n  <material name='g'><texture/></material>\n</robot>";
        let report = scan_default(text).unwrap();
        let removed: Vec<&str> = report.removed.iter().map(|r| &text[r.clone()]).collect();
        assert_eq!(
            removed,
            vec![
                "<visual>\n      <geometry><mesh/></geometry>\n    </visual>",
                "<visual/>",
                "<texture> </texture>",
                "<texture/>",
            ]
        );
        assert_eq!(report.warnings.len(), 4);
        let kept = report.kept_text(text);
        assert!(!kept.contains("<mesh") && !kept.contains("texture") && !kept.contains("<visual/>"));
        assert!(kept.contains("<collision><geometry><box size='1 1 1'/></geometry></collision>"));
        // What is left is still a well-formed, plain URDF.
        let again = scan_default(&kept).unwrap();
        assert!(again.removed.is_empty() && again.warnings.is_empty());
    }
}
