//! Attribute parsing helpers: numbers, vectors, booleans, planar points and rotations,
//! each failing with an error that names the element, attribute and value.

use roxmltree::Node;

use crate::physics::error::MjcfError;

pub(super) fn elements<'a, 'input>(n: Node<'a, 'input>) -> impl Iterator<Item = Node<'a, 'input>> {
    n.children().filter(|c| c.is_element())
}

pub(super) fn unsupported(n: Node) -> MjcfError {
    MjcfError::UnsupportedElement {
        element: n.tag_name().name().to_string(),
        parent: n
            .parent_element()
            .map_or("document", |p| p.tag_name().name())
            .to_string(),
    }
}

pub(super) fn bad(n: Node, attr: &str, value: &str, expected: &'static str) -> MjcfError {
    MjcfError::BadValue {
        element: n.tag_name().name().to_string(),
        attribute: attr.to_string(),
        value: value.to_string(),
        expected,
    }
}

pub(super) fn check_attrs(n: Node, allowed: &[&str]) -> Result<(), MjcfError> {
    for a in n.attributes() {
        if !allowed.contains(&a.name()) {
            return Err(MjcfError::UnsupportedAttribute {
                element: n.tag_name().name().to_string(),
                attribute: a.name().to_string(),
            });
        }
    }
    Ok(())
}

pub(super) fn parse_f64(n: Node, attr: &str, v: &str) -> Result<f64, MjcfError> {
    v.trim()
        .parse::<f64>()
        .map_err(|_| bad(n, attr, v, "a number"))
}

pub(super) fn parse_vec(n: Node, attr: &str, v: &str) -> Result<Vec<f64>, MjcfError> {
    v.split_whitespace()
        .map(|t| {
            t.parse::<f64>()
                .map_err(|_| bad(n, attr, v, "numbers separated by spaces"))
        })
        .collect()
}

pub(super) fn parse_arr<const N: usize>(
    n: Node,
    attr: &str,
    v: &str,
) -> Result<[f64; N], MjcfError> {
    let xs = parse_vec(n, attr, v)?;
    xs.try_into()
        .map_err(|_| bad(n, attr, v, "a fixed number of values"))
}

/// Parses up to N values, the rest taken from `default` (MuJoCo's partial vectors).
pub(super) fn parse_prefix<const N: usize>(
    n: Node,
    attr: &str,
    v: &str,
    default: [f64; N],
) -> Result<[f64; N], MjcfError> {
    let xs = parse_vec(n, attr, v)?;
    if xs.is_empty() || xs.len() > N {
        return Err(bad(
            n,
            attr,
            v,
            "between 1 and the attribute's number of values",
        ));
    }
    let mut out = default;
    out[..xs.len()].copy_from_slice(&xs);
    Ok(out)
}

pub(super) fn parse_bool_auto(n: Node, attr: &str, v: &str) -> Result<Option<bool>, MjcfError> {
    match v {
        "true" => Ok(Some(true)),
        "false" => Ok(Some(false)),
        "auto" => Ok(None),
        _ => Err(bad(n, attr, v, "true, false or auto")),
    }
}

pub(super) fn parse_u32(n: Node, attr: &str, v: &str) -> Result<u32, MjcfError> {
    v.trim()
        .parse::<u32>()
        .map_err(|_| bad(n, attr, v, "a non-negative integer"))
}

/// Rotation angle about +y of an MJCF quaternion `w x y z`; errors if it is not about y.
pub(super) fn quat_angle_y(n: Node, v: &str) -> Result<f64, MjcfError> {
    let q: [f64; 4] = parse_arr(n, "quat", v)?;
    let norm = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if norm == 0.0 {
        return Err(bad(n, "quat", v, "a non-zero quaternion"));
    }
    if (q[1] / norm).abs() > 1e-12 || (q[3] / norm).abs() > 1e-12 {
        return Err(MjcfError::NotPlanar {
            what: format!(
                "<{}> quat=\"{v}\" is not a rotation about y",
                n.tag_name().name()
            ),
        });
    }
    Ok(2.0 * q[2].atan2(q[0]))
}

pub(super) fn planar_point(n: Node, attr: &str, v: &str) -> Result<[f64; 2], MjcfError> {
    let p: [f64; 3] = parse_arr(n, attr, v)?;
    if p[1] != 0.0 {
        return Err(MjcfError::NotPlanar {
            what: format!("<{} {attr}=\"{v}\"> has a y component", n.tag_name().name()),
        });
    }
    Ok([p[0], p[2]])
}
