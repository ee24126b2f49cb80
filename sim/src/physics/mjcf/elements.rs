//! Readers for `<body>`, `<joint>`, `<geom>` and `<motor>`, and the inertia of a body from
//! its geoms (`inertiafromgeom`).

use roxmltree::Node;

use super::defaults::{Ctx, GEOM_ATTRS, JOINT_ATTRS, MOTOR_ATTRS};
use super::values::{
    bad, check_attrs, elements, parse_arr, parse_bool_auto, parse_f64, parse_u32, parse_vec,
    planar_point, quat_angle_y, unsupported,
};
use crate::physics::error::MjcfError;
use crate::physics::model::{
    capsule_inertia, Actuator, Body, Geom, GeomShape, Joint, JointKind, Model,
};
use crate::physics::spatial::rot;

pub(super) const BODY_ATTRS: &[&str] = &["name", "pos", "quat", "childclass"];

pub(super) fn read_body_children(
    ctx: &Ctx,
    n: Node,
    body: usize,
    class: usize,
    model: &mut Model,
) -> Result<(), MjcfError> {
    for child in elements(n) {
        match child.tag_name().name() {
            "light" | "camera" => {}
            "geom" => {
                let g = read_geom(ctx, child, body, class)?;
                model.geoms.push(g);
            }
            "joint" => {
                if body == 0 {
                    return Err(unsupported(child));
                }
                let j = read_joint(ctx, child, body, class)?;
                let b = &mut model.bodies[body];
                if b.joint_count > 0 && b.joint_start + b.joint_count != model.joints.len() {
                    return Err(unsupported(child));
                }
                if b.joint_count == 0 {
                    b.joint_start = model.joints.len();
                }
                b.joint_count += 1;
                model.joints.push(j);
            }
            "body" => {
                check_attrs(child, BODY_ATTRS)?;
                let pos = match child.attribute("pos") {
                    Some(v) => planar_point(child, "pos", v)?,
                    None => [0.0; 2],
                };
                let angle = match child.attribute("quat") {
                    Some(v) => quat_angle_y(child, v)?,
                    None => 0.0,
                };
                let child_class = ctx.defaults.class_of(child, "childclass", class)?;
                model.bodies.push(Body {
                    name: child.attribute("name").unwrap_or("").to_string(),
                    parent: body,
                    pos,
                    angle,
                    mass: 0.0,
                    com: [0.0; 2],
                    inertia_yy: 0.0,
                    joint_start: model.joints.len(),
                    joint_count: 0,
                });
                let id = model.bodies.len() - 1;
                let first_geom = model.geoms.len();
                read_body_children(ctx, child, id, child_class, model)?;
                compute_body_inertia(model, id, first_geom)?;
            }
            _ => return Err(unsupported(child)),
        }
    }
    Ok(())
}

/// Body mass, centre of mass and y-inertia from its own geoms (`inertiafromgeom`).
pub(super) fn compute_body_inertia(
    model: &mut Model,
    id: usize,
    first_geom: usize,
) -> Result<(), MjcfError> {
    let geoms: Vec<&Geom> = model.geoms[first_geom..]
        .iter()
        .filter(|g| g.body == id)
        .collect();
    let mut mass = 0.0;
    let mut com = [0.0; 2];
    for g in &geoms {
        mass += g.mass;
        com[0] += g.mass * g.pos[0];
        com[1] += g.mass * g.pos[1];
    }
    if mass <= 0.0 {
        return Err(MjcfError::BadValue {
            element: "body".into(),
            attribute: "name".into(),
            value: model.bodies[id].name.clone(),
            expected: "a body with at least one geom of positive mass",
        });
    }
    com = [com[0] / mass, com[1] / mass];
    let mut iyy = 0.0;
    for g in &geoms {
        let GeomShape::Capsule {
            radius,
            half_length,
        } = g.shape
        else {
            continue;
        };
        let density = g.mass / capsule_inertia(1.0, radius, half_length).0;
        let (_, inertia) = capsule_inertia(density, radius, half_length);
        // The geom's rotation is about y, so its y axis stays the body's y axis and the
        // capsule's transverse inertia is the y-inertia; shift it to the body COM.
        let dx = g.pos[0] - com[0];
        let dz = g.pos[1] - com[1];
        iyy += inertia[1] + g.mass * (dx * dx + dz * dz);
    }
    let b = &mut model.bodies[id];
    b.mass = mass;
    b.com = com;
    b.inertia_yy = iyy;
    Ok(())
}

pub(super) fn read_joint(
    ctx: &Ctx,
    n: Node,
    body: usize,
    class: usize,
) -> Result<Joint, MjcfError> {
    check_attrs(n, JOINT_ATTRS)?;
    let class = ctx.defaults.class_of(n, "class", class)?;
    let d = ctx.defaults;
    let get = |name: &str| d.get(n, class, name);
    let kind = match get("type").unwrap_or("hinge") {
        "hinge" => JointKind::Hinge,
        "slide" => JointKind::Slide,
        v => return Err(bad(n, "type", v, "hinge or slide")),
    };
    let axis3: [f64; 3] = match get("axis") {
        Some(v) => parse_arr(n, "axis", v)?,
        None => [0.0, 0.0, 1.0],
    };
    let norm = (axis3[0] * axis3[0] + axis3[1] * axis3[1] + axis3[2] * axis3[2]).sqrt();
    if norm == 0.0 {
        return Err(bad(n, "axis", get("axis").unwrap_or(""), "a non-zero axis"));
    }
    let axis3 = [axis3[0] / norm, axis3[1] / norm, axis3[2] / norm];
    let name = n.attribute("name").unwrap_or("").to_string();
    let (axis, hinge_sign) = match kind {
        JointKind::Hinge => {
            if axis3[0] != 0.0 || axis3[2] != 0.0 {
                return Err(MjcfError::NotPlanar {
                    what: format!("hinge `{name}` axis is not ±y"),
                });
            }
            ([0.0; 2], axis3[1])
        }
        JointKind::Slide => {
            if axis3[1] != 0.0 {
                return Err(MjcfError::NotPlanar {
                    what: format!("slide `{name}` axis has a y component"),
                });
            }
            ([axis3[0], axis3[2]], 0.0)
        }
    };
    let pos = match get("pos") {
        Some(v) => planar_point(n, "pos", v)?,
        None => [0.0; 2],
    };
    let angle_scale = if kind == JointKind::Hinge && ctx.compiler.degree {
        std::f64::consts::PI / 180.0
    } else {
        1.0
    };
    let num = |attr: &str, default: f64| -> Result<f64, MjcfError> {
        match get(attr) {
            Some(v) => parse_f64(n, attr, v),
            None => Ok(default),
        }
    };
    let range_given = get("range");
    let range = match range_given {
        Some(v) => {
            let r: [f64; 2] = parse_arr(n, "range", v)?;
            [r[0] * angle_scale, r[1] * angle_scale]
        }
        None => [0.0; 2],
    };
    let limited = match get("limited") {
        Some(v) => parse_bool_auto(n, "limited", v)?.unwrap_or(range_given.is_some()),
        None => range_given.is_some(),
    };
    if limited && range[0] >= range[1] {
        return Err(bad(
            n,
            "range",
            range_given.unwrap_or(""),
            "lo < hi on a limited joint",
        ));
    }
    let solref = d.vector(n, class, "solreflimit", [0.02, 1.0])?;
    let solimp = d.vector(n, class, "solimplimit", [0.9, 0.95, 0.001, 0.5, 2.0])?;
    Ok(Joint {
        name,
        kind,
        body,
        pos,
        axis,
        hinge_sign,
        qpos0: num("ref", 0.0)? * angle_scale,
        limited,
        range,
        damping: num("damping", 0.0)?,
        armature: num("armature", 0.0)?,
        stiffness: num("stiffness", 0.0)?,
        springref: num("springref", 0.0)? * angle_scale,
        margin: num("margin", 0.0)?,
        solref,
        solimp,
    })
}

pub(super) fn read_geom(ctx: &Ctx, n: Node, body: usize, class: usize) -> Result<Geom, MjcfError> {
    check_attrs(n, GEOM_ATTRS)?;
    let class = ctx.defaults.class_of(n, "class", class)?;
    let d = ctx.defaults;
    let get = |name: &str| d.get(n, class, name);
    let num = |attr: &str, default: f64| -> Result<f64, MjcfError> {
        match get(attr) {
            Some(v) => parse_f64(n, attr, v),
            None => Ok(default),
        }
    };
    let int = |attr: &str, default: u32| -> Result<u32, MjcfError> {
        match get(attr) {
            Some(v) => parse_u32(n, attr, v),
            None => Ok(default),
        }
    };
    let name = n.attribute("name").unwrap_or("").to_string();
    let size = match get("size") {
        Some(v) => parse_vec(n, "size", v)?,
        None => Vec::new(),
    };
    let mut pos = match get("pos") {
        Some(v) => planar_point(n, "pos", v)?,
        None => [0.0; 2],
    };
    let mut angle = match get("quat") {
        Some(v) => quat_angle_y(n, v)?,
        None => 0.0,
    };
    let shape = match get("type").unwrap_or("sphere") {
        "plane" => {
            if body != 0 || pos[1] != 0.0 || angle != 0.0 {
                return Err(bad(n, "type", "plane", "a plane at z = 0 in the worldbody"));
            }
            GeomShape::Plane
        }
        "capsule" => {
            let radius = *size.first().ok_or_else(|| bad(n, "size", "", "a radius"))?;
            let half_length = if let Some(v) = get("fromto") {
                let ft: [f64; 6] = parse_arr(n, "fromto", v)?;
                if ft[1] != 0.0 || ft[4] != 0.0 {
                    return Err(MjcfError::NotPlanar {
                        what: format!("geom `{name}` fromto has y"),
                    });
                }
                let (dx, dz) = (ft[3] - ft[0], ft[5] - ft[2]);
                pos = [0.5 * (ft[0] + ft[3]), 0.5 * (ft[2] + ft[5])];
                // Local z axis along (dx, dz): rotation about y by atan2(dx, dz).
                angle = dx.atan2(dz);
                0.5 * (dx * dx + dz * dz).sqrt()
            } else {
                *size
                    .get(1)
                    .ok_or_else(|| bad(n, "size", "", "radius and half-length"))?
            };
            if radius <= 0.0 || half_length <= 0.0 {
                return Err(bad(n, "size", get("size").unwrap_or(""), "positive sizes"));
            }
            GeomShape::Capsule {
                radius,
                half_length,
            }
        }
        v => return Err(bad(n, "type", v, "capsule or plane")),
    };
    let density = num("density", 1000.0)?;
    let mass = match shape {
        GeomShape::Capsule {
            radius,
            half_length,
        } => capsule_inertia(density, radius, half_length).0,
        GeomShape::Plane => 0.0,
    };
    let friction = d.vector(n, class, "friction", [1.0, 0.005, 0.0001])?;
    let condim = int("condim", 3)?;
    if condim != 1 && condim != 3 {
        return Err(bad(n, "condim", get("condim").unwrap_or(""), "1 or 3"));
    }
    let solref = d.vector(n, class, "solref", [0.02, 1.0])?;
    let solimp = d.vector(n, class, "solimp", [0.9, 0.95, 0.001, 0.5, 2.0])?;
    Ok(Geom {
        name,
        body,
        shape,
        pos,
        axis: rot(angle, [0.0, 1.0]),
        friction,
        contype: int("contype", 1)?,
        conaffinity: int("conaffinity", 1)?,
        condim,
        margin: num("margin", 0.0)?,
        solref,
        solimp,
        mass,
    })
}

pub(super) fn read_motor(ctx: &Ctx, n: Node, model: &Model) -> Result<Actuator, MjcfError> {
    check_attrs(n, MOTOR_ATTRS)?;
    let class = ctx.defaults.class_of(n, "class", 0)?;
    let d = ctx.defaults;
    let get = |name: &str| d.get(n, class, name);
    let jname = get("joint").ok_or_else(|| bad(n, "joint", "", "a joint name"))?;
    let joint = model
        .joint_id(jname)
        .ok_or_else(|| MjcfError::UnknownName {
            element: "motor".into(),
            name: jname.to_string(),
        })?;
    let g = d.vector(n, class, "gear", [1.0, 0.0, 0.0, 0.0, 0.0, 0.0])?;
    if g[1..].iter().any(|&x| x != 0.0) {
        return Err(bad(
            n,
            "gear",
            get("gear").unwrap_or(""),
            "a scalar gear (joint transmission)",
        ));
    }
    let gear = g[0];
    let range_given = get("ctrlrange");
    let ctrlrange = match range_given {
        Some(v) => parse_arr(n, "ctrlrange", v)?,
        None => [0.0; 2],
    };
    let ctrllimited = match get("ctrllimited") {
        Some(v) => parse_bool_auto(n, "ctrllimited", v)?.unwrap_or(range_given.is_some()),
        None => range_given.is_some(),
    };
    if ctrllimited && ctrlrange[0] >= ctrlrange[1] {
        return Err(bad(n, "ctrlrange", range_given.unwrap_or(""), "lo < hi"));
    }
    Ok(Actuator {
        name: n.attribute("name").unwrap_or("").to_string(),
        joint,
        gear,
        ctrllimited,
        ctrlrange,
    })
}
