use thiserror::Error;

/// Why a URDF document was refused. Every message is bounded in length and names
/// the element at fault; none echoes more than a short excerpt of the input.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum UrdfError {
    /// The bytes are not UTF-8.
    #[error("the URDF is not valid UTF-8 (first bad byte at offset {position}){}", if *utf16 { "; it starts with a UTF-16 byte order mark: save it as UTF-8" } else { "" })]
    NotUtf8 { position: usize, utf16: bool },
    /// The bytes are not well-formed XML.
    #[error("malformed XML near byte {position}: {message}")]
    Xml { position: u64, message: String },
    /// A construct that a plain URDF never needs and that is refused for safety.
    #[error("{what} is not accepted in a URDF: {detail}")]
    Forbidden { what: &'static str, detail: String },
    /// The document is larger or deeper than the configured limits.
    #[error("the URDF exceeds the limit of {limit} {what} (near byte {position})")]
    LimitExceeded {
        what: &'static str,
        limit: usize,
        position: u64,
    },
    /// A numeric attribute does not hold exactly the expected count of finite numbers.
    #[error("{owner}: <{element}> attribute '{attribute}' must be {expected} finite number(s), got \"{value}\"")]
    BadNumber {
        /// The top-level element it is in (`joint 'elbow'`), or `robot`.
        owner: String,
        element: String,
        attribute: String,
        expected: usize,
        value: String,
    },
    /// A semantic rule of URDF is broken; `element` names the element (e.g. `joint 'elbow'`).
    #[error("{element}: {message}")]
    Invalid { element: String, message: String },
}

impl UrdfError {
    /// The element the error is about, when one is known.
    pub fn element(&self) -> Option<String> {
        match self {
            UrdfError::BadNumber { owner, element, .. } => Some(format!("{owner} <{element}>")),
            UrdfError::Invalid { element, .. } => Some(element.clone()),
            _ => None,
        }
    }

    pub(crate) fn invalid(element: impl Into<String>, message: impl Into<String>) -> Self {
        UrdfError::Invalid {
            element: clip(&element.into(), 120),
            message: clip(&message.into(), 240),
        }
    }
}

/// Shortens `s` to at most `max` bytes on a character boundary, marking the cut.
pub fn clip(s: &str, max: usize) -> String {
    if s.len() <= max {
        return s.to_string();
    }
    format!("{}…", prefix_on_char(s, max))
}

/// The longest start of `s` of at most `max` bytes that ends on a character.
pub fn prefix_on_char(s: &str, max: usize) -> &str {
    let mut end = max.min(s.len());
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    &s[..end]
}

/// How messages name an element of a robot: `joint 'elbow'`, the name clipped.
pub(crate) fn element_name(kind: &str, name: &str) -> String {
    format!("{kind} '{}'", clip(name, 80))
}
