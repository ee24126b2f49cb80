//! Errors of the MJCF reader and model compiler.

use std::fmt;
use std::path::PathBuf;

/// What failed while reading or compiling an MJCF model.
///
/// Every message names the element (and attribute) involved, what was found and what the
/// reader expected, so an unsupported model fails loudly instead of simulating something else.
#[derive(Debug)]
pub enum MjcfError {
    /// The file could not be read.
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The text is not well-formed XML.
    Xml(String),
    /// An element the reader does not implement (its physics would be silently lost).
    UnsupportedElement {
        /// The element's tag.
        element: String,
        /// The enclosing element's tag.
        parent: String,
    },
    /// An attribute the reader does not implement, or that is not valid on this element.
    UnsupportedAttribute {
        /// The element's tag.
        element: String,
        /// The attribute's name.
        attribute: String,
    },
    /// An attribute whose value cannot be parsed or is out of the supported range.
    BadValue {
        /// The element's tag.
        element: String,
        /// The attribute's name.
        attribute: String,
        /// The text found.
        value: String,
        /// What the reader expected.
        expected: &'static str,
    },
    /// The model leaves the x–z plane (this engine simulates planar trees only).
    NotPlanar {
        /// Which element, and why.
        what: String,
    },
    /// A reference to an element that does not exist (e.g. an actuator's joint).
    UnknownName {
        /// The element holding the reference.
        element: String,
        /// The name not found.
        name: String,
    },
    /// A default class referenced but never defined.
    UnknownClass {
        /// The class name.
        class: String,
    },
}

impl fmt::Display for MjcfError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io { path, source } => write!(f, "{path:?}: {source}"),
            Self::Xml(msg) => write!(f, "MJCF is not valid XML: {msg}"),
            Self::UnsupportedElement { element, parent } => {
                write!(
                    f,
                    "MJCF: element <{element}> inside <{parent}> is not supported"
                )
            }
            Self::UnsupportedAttribute { element, attribute } => {
                write!(
                    f,
                    "MJCF: attribute `{attribute}` on <{element}> is not supported"
                )
            }
            Self::BadValue {
                element,
                attribute,
                value,
                expected,
            } => write!(
                f,
                "MJCF: <{element} {attribute}=\"{value}\">: expected {expected}"
            ),
            Self::NotPlanar { what } => write!(f, "MJCF: not a planar x-z model: {what}"),
            Self::UnknownName { element, name } => {
                write!(
                    f,
                    "MJCF: <{element}> refers to `{name}`, which does not exist"
                )
            }
            Self::UnknownClass { class } => {
                write!(f, "MJCF: default class `{class}` is not defined")
            }
        }
    }
}

impl std::error::Error for MjcfError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}
