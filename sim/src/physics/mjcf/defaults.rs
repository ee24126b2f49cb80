//! `<default>` classes: attribute values per element kind, inherited down the class tree,
//! with MuJoCo's partial-vector rule; the attributes each element kind accepts; and the
//! context ([`Ctx`]: defaults and compiler settings) the element readers get.

use std::collections::HashMap;

use roxmltree::Node;

use super::values::{check_attrs, elements, parse_prefix, unsupported};
use crate::physics::error::MjcfError;

/// Attributes a `<joint>` accepts (a `<default>` class: all but `name` and `class`).
pub(super) const JOINT_ATTRS: &[&str] = &[
    "name",
    "class",
    "type",
    "axis",
    "pos",
    "range",
    "limited",
    "damping",
    "armature",
    "stiffness",
    "ref",
    "springref",
    "margin",
    "solreflimit",
    "solimplimit",
];
/// Attributes a `<geom>` accepts (a `<default>` class: all but `name` and `class`).
pub(super) const GEOM_ATTRS: &[&str] = &[
    "name",
    "class",
    "type",
    "size",
    "fromto",
    "pos",
    "quat",
    "density",
    "friction",
    "contype",
    "conaffinity",
    "condim",
    "margin",
    "solref",
    "solimp",
    "rgba",
    "material",
];
/// Attributes a `<motor>` accepts (a `<default>` class: all but `name` and `class`).
pub(super) const MOTOR_ATTRS: &[&str] =
    &["name", "class", "joint", "gear", "ctrlrange", "ctrllimited"];

/// `<compiler>` settings the element readers need.
pub(super) struct Compiler {
    /// Angles in degrees (MuJoCo's default) rather than radians.
    pub(super) degree: bool,
}

/// What the element readers take from the document: its default classes and compiler
/// settings.
pub(super) struct Ctx<'a> {
    pub(super) defaults: &'a Defaults,
    pub(super) compiler: &'a Compiler,
}

/// Default classes: attributes per element kind, with inheritance.
pub(super) struct Defaults {
    pub(super) classes: Vec<DefaultClass>,
    pub(super) by_name: HashMap<String, usize>,
}

pub(super) struct DefaultClass {
    pub(super) parent: Option<usize>,
    /// (element kind, attribute) -> value.
    pub(super) attrs: HashMap<(String, String), String>,
}

impl Defaults {
    pub(super) fn class_id(&self, name: &str) -> Result<usize, MjcfError> {
        self.by_name
            .get(name)
            .copied()
            .ok_or_else(|| MjcfError::UnknownClass {
                class: name.to_string(),
            })
    }

    /// The class element `n` takes defaults from: the one its attribute `attr` names
    /// (`class`; a body's `childclass` for its children), else `inherited`.
    pub(super) fn class_of(
        &self,
        n: Node,
        attr: &str,
        inherited: usize,
    ) -> Result<usize, MjcfError> {
        match n.attribute(attr) {
            Some(name) => self.class_id(name),
            None => Ok(inherited),
        }
    }

    /// The attribute from the element itself, else from its class chain.
    pub(super) fn get<'a>(
        &'a self,
        node: Node<'a, 'a>,
        class: usize,
        name: &str,
    ) -> Option<&'a str> {
        if let Some(v) = node.attribute(name) {
            return Some(v);
        }
        let kind = node.tag_name().name().to_string();
        let key = (kind, name.to_string());
        let mut c = Some(class);
        while let Some(ci) = c {
            if let Some(v) = self.classes[ci].attrs.get(&key) {
                return Some(v.as_str());
            }
            c = self.classes[ci].parent;
        }
        None
    }

    /// A vector attribute with MuJoCo's partial-vector rule: values given on a class or the
    /// element overwrite a prefix of what the enclosing classes (root first) and the
    /// built-in default `builtin` give.
    pub(super) fn vector<const N: usize>(
        &self,
        node: Node,
        class: usize,
        name: &str,
        builtin: [f64; N],
    ) -> Result<[f64; N], MjcfError> {
        let key = (node.tag_name().name().to_string(), name.to_string());
        let mut chain = [usize::MAX; 32];
        let mut len = 0;
        let mut c = Some(class);
        while let Some(ci) = c {
            if len < chain.len() {
                chain[len] = ci;
                len += 1;
            }
            c = self.classes[ci].parent;
        }
        let mut out = builtin;
        for &ci in chain[..len].iter().rev() {
            if let Some(v) = self.classes[ci].attrs.get(&key) {
                out = parse_prefix(node, name, v, out)?;
            }
        }
        if let Some(v) = node.attribute(name) {
            out = parse_prefix(node, name, v, out)?;
        }
        Ok(out)
    }
}

pub(super) fn read_default(
    n: Node,
    parent: Option<usize>,
    d: &mut Defaults,
) -> Result<(), MjcfError> {
    check_attrs(n, &["class"])?;
    let id = match (parent, n.attribute("class")) {
        (None, None) | (None, Some("main")) => 0,
        (_, Some(name)) => {
            let mut attrs = HashMap::new();
            // Inherit by chain lookup: store nothing copied, only the parent link.
            attrs.clear();
            d.classes.push(DefaultClass { parent, attrs });
            let id = d.classes.len() - 1;
            d.by_name.insert(name.to_string(), id);
            id
        }
        (Some(_), None) => {
            return Err(MjcfError::BadValue {
                element: "default".into(),
                attribute: "class".into(),
                value: String::new(),
                expected: "a class name on a nested <default>",
            })
        }
    };
    for child in elements(n) {
        let kind = child.tag_name().name();
        let allowed = match kind {
            "joint" => JOINT_ATTRS,
            "geom" => GEOM_ATTRS,
            "motor" => MOTOR_ATTRS,
            "default" => {
                read_default(child, Some(id), d)?;
                continue;
            }
            _ => return Err(unsupported(child)),
        };
        check_attrs(child, allowed)?;
        for a in child.attributes() {
            if a.name() == "class" || a.name() == "name" {
                return Err(MjcfError::UnsupportedAttribute {
                    element: format!("default/{kind}"),
                    attribute: a.name().to_string(),
                });
            }
            d.classes[id].attrs.insert(
                (kind.to_string(), a.name().to_string()),
                a.value().to_string(),
            );
        }
    }
    Ok(())
}
