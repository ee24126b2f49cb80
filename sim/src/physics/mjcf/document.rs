//! The `<mujoco>` document: compiler and option settings, defaults, the world body tree and
//! the actuators, compiled into a [`Model`] ([`Model::from_xml_str`] and the constructors
//! built on it).

use std::collections::HashMap;
use std::path::Path;

use super::defaults::{read_default, Compiler, Ctx, DefaultClass, Defaults};
use super::elements::{read_body_children, read_motor};
use super::values::{bad, check_attrs, elements, parse_arr, parse_f64, unsupported};
use crate::physics::constraint;
use crate::physics::error::MjcfError;
use crate::physics::model::{Body, Model, Options, HOPPER_XML, WALKER2D_XML};

impl Model {
    /// Parses and compiles MJCF text.
    ///
    /// # Errors
    /// [`MjcfError`] for malformed XML, unsupported elements or attributes, bad values, or a
    /// model that is not planar.
    ///
    /// # Examples
    /// ```
    /// use llpm_sim::physics::Model;
    /// let m = Model::from_xml_str(llpm_sim::physics::HOPPER_XML)?;
    /// assert_eq!((m.nq(), m.nu()), (6, 3));
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn from_xml_str(xml: &str) -> Result<Self, MjcfError> {
        parse(xml)
    }

    /// Reads and compiles an MJCF file.
    ///
    /// # Errors
    /// [`MjcfError::Io`] if the file cannot be read, otherwise as [`Model::from_xml_str`].
    pub fn from_xml_path(path: impl AsRef<Path>) -> Result<Self, MjcfError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| MjcfError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_xml_str(&text)
    }

    /// Gymnasium's Hopper (`hopper.xml`, embedded).
    pub fn hopper() -> Self {
        Self::from_xml_str(HOPPER_XML).expect("embedded hopper.xml compiles")
    }

    /// Gymnasium's Walker2d-v5 (`walker2d_v5.xml`, embedded).
    pub fn walker2d() -> Self {
        Self::from_xml_str(WALKER2D_XML).expect("embedded walker2d_v5.xml compiles")
    }
}

/// Parses MJCF text into a compiled planar [`Model`].
fn parse(xml: &str) -> Result<Model, MjcfError> {
    let doc = roxmltree::Document::parse(xml).map_err(|e| MjcfError::Xml(e.to_string()))?;
    let root = doc.root_element();
    if root.tag_name().name() != "mujoco" {
        return Err(MjcfError::UnsupportedElement {
            element: root.tag_name().name().to_string(),
            parent: "document".into(),
        });
    }
    check_attrs(root, &["model"])?;

    let mut defaults = Defaults {
        classes: vec![DefaultClass {
            parent: None,
            attrs: HashMap::new(),
        }],
        by_name: HashMap::from([("main".to_string(), 0)]),
    };
    let mut compiler = Compiler { degree: true };
    let mut opt = Options {
        timestep_s: 0.002,
        gravity: [0.0, -9.81],
        contacts: true,
        joint_limits: true,
        solver_iterations: 1000,
        solver_tolerance: 1e-12,
    };
    // Pass 1: compiler, option, defaults (they apply regardless of order in the file).
    for child in elements(root) {
        match child.tag_name().name() {
            "compiler" => {
                check_attrs(child, &["angle", "inertiafromgeom", "coordinate"])?;
                if let Some(a) = child.attribute("angle") {
                    compiler.degree = match a {
                        "degree" => true,
                        "radian" => false,
                        _ => return Err(bad(child, "angle", a, "degree or radian")),
                    };
                }
                if let Some(v) = child.attribute("inertiafromgeom") {
                    if v != "true" && v != "auto" {
                        return Err(bad(child, "inertiafromgeom", v, "true or auto"));
                    }
                }
                if let Some(v) = child.attribute("coordinate") {
                    if v != "local" {
                        return Err(bad(child, "coordinate", v, "local"));
                    }
                }
            }
            "option" => {
                check_attrs(child, &["timestep", "integrator", "gravity"])?;
                if let Some(v) = child.attribute("timestep") {
                    opt.timestep_s = parse_f64(child, "timestep", v)?;
                }
                if let Some(v) = child.attribute("integrator") {
                    if v != "RK4" {
                        return Err(bad(
                            child,
                            "integrator",
                            v,
                            "RK4 (the only integrator implemented)",
                        ));
                    }
                }
                if let Some(v) = child.attribute("gravity") {
                    let g: [f64; 3] = parse_arr(child, "gravity", v)?;
                    if g[1] != 0.0 {
                        return Err(MjcfError::NotPlanar {
                            what: "gravity has a y component".into(),
                        });
                    }
                    opt.gravity = [g[0], g[2]];
                }
                if let Some(e) = elements(child).next() {
                    return Err(unsupported(e));
                }
            }
            "default" => read_default(child, None, &mut defaults)?,
            "worldbody" | "actuator" | "visual" | "asset" => {}
            _ => return Err(unsupported(child)),
        }
    }

    let mut model = Model {
        name: root.attribute("model").unwrap_or("").to_string(),
        bodies: vec![Body {
            name: "world".into(),
            parent: 0,
            pos: [0.0; 2],
            angle: 0.0,
            mass: 0.0,
            com: [0.0; 2],
            inertia_yy: 0.0,
            joint_start: 0,
            joint_count: 0,
        }],
        joints: Vec::new(),
        geoms: Vec::new(),
        actuators: Vec::new(),
        opt,
        dof_parent: Vec::new(),
        body_invweight0: Vec::new(),
        dof_invweight0: Vec::new(),
    };
    let ctx = Ctx {
        defaults: &defaults,
        compiler: &compiler,
    };
    for child in elements(root) {
        if child.tag_name().name() == "worldbody" {
            check_attrs(child, &[])?;
            read_body_children(&ctx, child, 0, 0, &mut model)?;
        }
    }
    for child in elements(root) {
        if child.tag_name().name() == "actuator" {
            check_attrs(child, &[])?;
            for m in elements(child) {
                if m.tag_name().name() != "motor" {
                    return Err(unsupported(m));
                }
                let a = read_motor(&ctx, m, &model)?;
                model.actuators.push(a);
            }
        }
    }
    model.dof_parent = (0..model.joints.len())
        .map(|j| dof_parent(&model, j))
        .collect();
    let (body_w, dof_w) = constraint::invweights(&model);
    model.body_invweight0 = body_w;
    model.dof_invweight0 = dof_w;
    Ok(model)
}

/// The previous dof of dof `j` on its path to the root: the previous joint of its body, else
/// the last dof above the body.
fn dof_parent(model: &Model, j: usize) -> Option<usize> {
    let b = model.joints[j].body;
    if j > model.bodies[b].joint_start {
        return Some(j - 1);
    }
    model.body_last_dof(model.bodies[b].parent)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::model::GeomShape;
    use crate::physics::model::{HOPPER_XML, WALKER2D_XML};

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * b.abs().max(1.0)
    }

    #[test]
    fn hopper_compiles_to_mujoco_masses_and_inertias() {
        let m = parse(HOPPER_XML).unwrap();
        // MuJoCo 4.0.1 `body_mass`, `body_inertia[1]`, `body_ipos`.
        let want = [
            (3.665_191_429_188_092_3, 0.069_245_938_072_875, [0.0, 0.0]),
            (
                4.057_890_510_886_818,
                0.093_298_756_826_921_94,
                [0.0, -0.225_000_000_000_000_1],
            ),
            (
                2.781_356_695_978_163_7,
                0.072_302_540_173_209_71,
                [0.0, 0.0],
            ),
            (
                5.315_574_769_873_931,
                0.103_523_080_590_005_4,
                [-0.065, 0.1],
            ),
        ];
        assert_eq!(m.nbody(), 5);
        for (b, (mass, iyy, com)) in m.bodies[1..].iter().zip(want) {
            assert!(close(b.mass, mass), "{}: {} vs {mass}", b.name, b.mass);
            assert!(
                close(b.inertia_yy, iyy),
                "{}: {} vs {iyy}",
                b.name,
                b.inertia_yy
            );
            assert!(
                close(b.com[0], com[0]) && close(b.com[1], com[1]),
                "{}",
                b.name
            );
        }
        assert_eq!(m.joints[1].qpos0, 1.25);
        assert!(close(m.joints[3].range[0], -2.617_993_877_991_494_4));
        assert_eq!((m.joints[3].damping, m.joints[3].armature), (1.0, 1.0));
        assert!(!m.joints[0].limited && m.joints[5].limited);
        assert_eq!(m.actuators[2].gear, 200.0);
        assert_eq!(m.geoms[0].shape, GeomShape::Plane);
        assert_eq!(m.geoms[4].friction, [2.0, 0.005, 0.0001]);
        assert_eq!(m.geoms[1].solimp, [0.8, 0.8, 0.01, 0.5, 2.0]);
        assert_eq!(m.geoms[1].margin, 0.001);
    }

    #[test]
    fn walker_compiles_to_mujoco_feet() {
        let m = parse(WALKER2D_XML).unwrap();
        assert_eq!((m.nq(), m.nu(), m.nbody()), (9, 6, 8));
        for b in [4, 7] {
            assert!(close(m.bodies[b].mass, 3.166_725_394_818_511_7));
            assert!(close(m.bodies[b].inertia_yy, 0.023_997_746_634_829_43));
        }
        assert_eq!(m.geoms[1].conaffinity, 0);
        assert_eq!(m.geoms[7].friction, [1.9, 0.1, 0.1]);
        assert_eq!(m.joints[8].damping, 0.1);
    }

    #[test]
    fn unsupported_attribute_is_named() {
        let xml = HOPPER_XML.replace(
            "<joint armature=\"1\"",
            "<joint frictionloss=\"1\" armature=\"1\"",
        );
        let err = parse(&xml).unwrap_err().to_string();
        assert!(
            err.contains("frictionloss") && err.contains("joint"),
            "{err}"
        );
    }

    #[test]
    fn unsupported_element_is_named() {
        let xml = HOPPER_XML.replace("<worldbody>", "<worldbody><site name=\"s\"/>");
        let err = parse(&xml).unwrap_err().to_string();
        assert!(err.contains("<site>"), "{err}");
    }
}
