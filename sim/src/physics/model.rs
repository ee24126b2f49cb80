//! The compiled planar model: bodies, joints, geoms, actuators and options, as MuJoCo's
//! `mjModel` holds them after compilation, reduced to the x–z plane.
//!
//! Conventions: positions are `[x, z]` (metres), angles are rotations about the world +y
//! axis (radians), so a point `[x, z]` rotated by `θ` becomes
//! `[cos θ·x + sin θ·z, −sin θ·x + cos θ·z]` (MuJoCo's right-handed rotation about y).

/// MJCF text of Gymnasium's `hopper.xml` (Hopper-v5), MIT-licensed, unmodified.
pub const HOPPER_XML: &str = include_str!("models/hopper.xml");
/// MJCF text of Gymnasium's `walker2d_v5.xml` (Walker2d-v5), MIT-licensed, unmodified.
pub const WALKER2D_XML: &str = include_str!("models/walker2d_v5.xml");

/// Joint type (both have one degree of freedom and one qpos entry).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Translation along `axis`.
    Slide,
    /// Rotation about the y axis (sign in [`Joint::hinge_sign`]).
    Hinge,
}

/// One joint = one degree of freedom (index = dof index = qpos index).
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// MJCF name (empty if unnamed).
    pub name: String,
    /// Slide or hinge.
    pub kind: JointKind,
    /// Index of the body the joint moves.
    pub body: usize,
    /// Anchor in the body frame, `[x, z]` (m).
    pub pos: [f64; 2],
    /// Slide direction in the body frame, unit `[x, z]` (unused for hinges).
    pub axis: [f64; 2],
    /// Hinge axis y component after normalisation: +1 rotates about +y, −1 about −y.
    pub hinge_sign: f64,
    /// Reference position (`ref`), the joint value at which the body sits at its MJCF pose.
    pub qpos0: f64,
    /// Whether the joint limit is active.
    pub limited: bool,
    /// Limit range `[lo, hi]` (m or rad).
    pub range: [f64; 2],
    /// Viscous damping (N·s/m or N·m·s/rad), applied as passive force −damping·qvel.
    pub damping: f64,
    /// Armature inertia added to the mass matrix diagonal.
    pub armature: f64,
    /// Spring stiffness, passive force −stiffness·(q − springref).
    pub stiffness: f64,
    /// Spring rest position.
    pub springref: f64,
    /// Limit margin (m or rad).
    pub margin: f64,
    /// Limit `solref` (time constant s, damping ratio).
    pub solref: [f64; 2],
    /// Limit `solimp` (dmin, dmax, width, midpoint, power).
    pub solimp: [f64; 5],
}

/// A rigid body of the tree (index 0 is the world).
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// MJCF name (`world` for body 0).
    pub name: String,
    /// Parent body index (0 for the world itself).
    pub parent: usize,
    /// Origin in the parent frame at qpos0, `[x, z]` (m).
    pub pos: [f64; 2],
    /// Rotation about +y relative to the parent frame (rad).
    pub angle: f64,
    /// Mass (kg), from the geoms.
    pub mass: f64,
    /// Centre of mass in the body frame, `[x, z]` (m).
    pub com: [f64; 2],
    /// Moment of inertia about the y axis through the centre of mass (kg·m²).
    pub inertia_yy: f64,
    /// Joints of this body: indices `joint_start..joint_start + joint_count`.
    pub joint_start: usize,
    /// Number of joints of this body.
    pub joint_count: usize,
}

/// Collision shape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GeomShape {
    /// Infinite plane through `pos` with normal +z (world body only).
    Plane,
    /// Segment of half-length `half_length` along `axis`, swept by a sphere of `radius` (m).
    Capsule {
        /// Sphere radius (m).
        radius: f64,
        /// Half the segment length (m).
        half_length: f64,
    },
}

/// A collision/inertia geom.
#[derive(Debug, Clone, PartialEq)]
pub struct Geom {
    /// MJCF name (empty if unnamed).
    pub name: String,
    /// Body the geom is attached to.
    pub body: usize,
    /// Shape and size.
    pub shape: GeomShape,
    /// Centre in the body frame, `[x, z]` (m).
    pub pos: [f64; 2],
    /// Capsule axis in the body frame, unit `[x, z]`.
    pub axis: [f64; 2],
    /// Sliding, torsional, rolling friction.
    pub friction: [f64; 3],
    /// Contact type bitmask.
    pub contype: u32,
    /// Contact affinity bitmask.
    pub conaffinity: u32,
    /// Contact dimensionality (1 frictionless, 3 sliding friction).
    pub condim: u32,
    /// Contact margin (m).
    pub margin: f64,
    /// Contact `solref`.
    pub solref: [f64; 2],
    /// Contact `solimp`.
    pub solimp: [f64; 5],
    /// Mass (kg) from density and volume.
    pub mass: f64,
}

/// A motor on one joint: generalized force = gear · clamp(ctrl).
#[derive(Debug, Clone, PartialEq)]
pub struct Actuator {
    /// MJCF name (empty if unnamed).
    pub name: String,
    /// Driven joint (= dof).
    pub joint: usize,
    /// Gear ratio.
    pub gear: f64,
    /// Whether ctrl is clamped to `ctrlrange`.
    pub ctrllimited: bool,
    /// Control range `[lo, hi]`.
    pub ctrlrange: [f64; 2],
}

/// Simulation options (`<option>`), plus toggles mirroring MuJoCo's disable flags.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// Physics timestep (s).
    pub timestep_s: f64,
    /// Gravity, `[x, z]` (m/s²).
    pub gravity: [f64; 2],
    /// Contacts on (MuJoCo `mjDSBL_CONTACT` off).
    pub contacts: bool,
    /// Joint limits on (MuJoCo `mjDSBL_LIMIT` off).
    pub joint_limits: bool,
    /// Constraint solver: maximum Newton steps (factorisations of `M + JᵀDJ`).
    pub solver_iterations: usize,
    /// Constraint solver: a Newton point is the optimum when no row's force violates
    /// complementarity by more than this times `max(1, largest force)`.
    pub solver_tolerance: f64,
}

/// A compiled planar model (immutable during simulation).
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// Model name (`<mujoco model=..>`).
    pub name: String,
    /// Bodies in MJCF depth-first order; 0 is the world.
    pub bodies: Vec<Body>,
    /// Joints (= dofs) in MJCF order.
    pub joints: Vec<Joint>,
    /// Geoms in MJCF order.
    pub geoms: Vec<Geom>,
    /// Actuators in MJCF order.
    pub actuators: Vec<Actuator>,
    /// Options.
    pub opt: Options,
    /// For each dof, the previous dof on its path to the root (same body first, then the
    /// nearest ancestor body with joints), `None` at the root.
    pub dof_parent: Vec<Option<usize>>,
    /// Per body, MuJoCo's `body_invweight0` (translation, rotation) at qpos0: the mean
    /// diagonal of J·M⁻¹·Jᵀ at the body's centre of mass (scales contact regularisers).
    pub body_invweight0: Vec<[f64; 2]>,
    /// Per dof, MuJoCo's `dof_invweight0`: (M⁻¹)ᵢᵢ at qpos0 (scales limit regularisers).
    pub dof_invweight0: Vec<f64>,
}

impl Model {
    /// Number of position coordinates.
    pub fn nq(&self) -> usize {
        self.joints.len()
    }

    /// Number of degrees of freedom (equal to `nq` for slide and hinge joints).
    pub fn nv(&self) -> usize {
        self.joints.len()
    }

    /// Number of actuators.
    pub fn nu(&self) -> usize {
        self.actuators.len()
    }

    /// Number of bodies including the world.
    pub fn nbody(&self) -> usize {
        self.bodies.len()
    }

    /// The default configuration (each joint at its `ref`).
    pub fn qpos0_into(&self, out: &mut [f64]) {
        for (o, j) in out.iter_mut().zip(&self.joints) {
            *o = j.qpos0;
        }
    }

    /// Index of the body named `name`.
    pub fn body_id(&self, name: &str) -> Option<usize> {
        self.bodies.iter().position(|b| b.name == name)
    }

    /// Index of the joint named `name`.
    pub fn joint_id(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// The last dof on the path from body `b` to the root: `b`'s own last joint, else its
    /// nearest ancestor's with joints; `None` if no body on the path has joints.
    pub(crate) fn body_last_dof(&self, mut b: usize) -> Option<usize> {
        while b != 0 {
            let body = &self.bodies[b];
            if body.joint_count > 0 {
                return Some(body.joint_start + body.joint_count - 1);
            }
            b = body.parent;
        }
        None
    }
}

/// Mass (kg) and principal inertia `[transverse, transverse, axial]` (kg·m²) of a capsule
/// of uniform `density`, about its centre, as MuJoCo computes it: a cylinder of length
/// `2·half_length` plus two hemispheres, each hemisphere's inertia taken about the capsule
/// centre by the parallel-axis theorem from its own centre of mass (3r/8 from its base).
pub fn capsule_inertia(density: f64, radius: f64, half_length: f64) -> (f64, [f64; 3]) {
    let r = radius;
    let h = 2.0 * half_length;
    let cyl_mass = density * std::f64::consts::PI * r * r * h;
    let sphere_mass = density * 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
    let transverse = cyl_mass * (3.0 * r * r + h * h) / 12.0
        + sphere_mass * (2.0 * r * r / 5.0 + h * h / 4.0 + 3.0 * h * r / 8.0);
    let axial = cyl_mass * r * r / 2.0 + sphere_mass * 2.0 * r * r / 5.0;
    (cyl_mass + sphere_mass, [transverse, transverse, axial])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn capsule_inertia_matches_mujoco_torso() {
        // MuJoCo 4.0.1 compiled hopper torso: radius 0.05, half-length 0.2, density 1000.
        let (m, i) = capsule_inertia(1000.0, 0.05, 0.199_999_999_999_999_96);
        assert!((m - 3.665_191_429_188_092_3).abs() < 1e-12);
        assert!((i[0] - 0.069_245_938_072_875).abs() < 1e-12);
        assert!((i[2] - 0.004_450_589_592_585_541).abs() < 1e-12);
    }
}
