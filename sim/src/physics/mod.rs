//! A generalized-coordinate engine for planar kinematic trees, following MuJoCo's formulation
//! so that Gymnasium's Hopper and Walker2d models move as they do in MuJoCo.
//!
//! - [`Model`]: compiled from MJCF by a small reader for the subset these models use
//!   ([`Model::from_xml_str`], [`Model::from_xml_path`]; [`Model::hopper`] and
//!   [`Model::walker2d`] embed Gymnasium's files). Unsupported elements or attributes are
//!   errors ([`MjcfError`]). Body masses and inertias come from the capsule geoms.
//! - [`Data`]: the state (`qpos`, `qvel`, `ctrl`, `time`) and every buffer a step needs,
//!   sized once from the model: [`step`] never allocates.
//! - [`forward`]: kinematics, composite-rigid-body mass matrix, recursive Newton–Euler bias,
//!   joint damping/springs, motors (gear × clamped ctrl), then joint limits and contacts as
//!   MuJoCo soft constraints; writes `qacc`.
//! - [`step`]: MuJoCo's RK4 (four `forward` calls, constraints recomputed at each stage) at
//!   `m.opt.timestep_s`; [`step_n`] for Gymnasium's frame skip (4 for both models).
//! - Toggles: `m.opt.contacts` and `m.opt.joint_limits` (MuJoCo's `mjDSBL_CONTACT`,
//!   `mjDSBL_LIMIT`).
//!
//! Coordinates are planar: positions `[x, z]`, angles about +y. Agreement with MuJoCo 4.0.1
//! is tested against traces in `sim/tests/fixtures/mujoco/` (`tools/mujoco_reference.py`):
//! the largest relative qpos/qvel error over 100 control steps is 1e-14 (Hopper) and 1e-11
//! (Walker2d) without contacts, and 2.5e-14 / 9e-12 with contacts and random controls; the
//! step at which the torso falls below the healthy height is the same step.
//!
//! # Where it differs from MuJoCo
//! - Exactly parallel capsule–capsule pairs get one contact point where MuJoCo makes two
//!   (neither model reaches that case in the traces).
//! - Capsule–capsule contacts with friction (`condim` 3) would use the in-plane tangent;
//!   neither model has such a pair (Hopper's self-contacts are frictionless in effect).
//! - Only `impratio = 1`, pyramidal cones, `gap = 0` and equal `solmix` are supported; other
//!   values are rejected by the reader rather than approximated.
//! - The two out-of-plane friction rows of a pyramidal cone act identically in 2-D and are
//!   merged into one row (exact; about 25% fewer constraint rows).
//! - A contact's margin is the sum of its geoms' margins, as MuJoCo 4.0.1 does.
//! - The constraint problem is solved to its optimum at every RK4 stage (MuJoCo: Newton to
//!   1e-8); the solver starts cold each control step in the standing envs so that replay
//!   from a saved state is bit-exact.
//!
//! # Examples
//! One Gymnasium-style control step of Hopper (action held for 4 physics steps):
//! ```
//! use llpm_sim::physics::{step_n, Data, Model};
//! let m = Model::hopper();
//! let mut d = Data::new(&m);
//! d.ctrl.copy_from_slice(&[0.1, -0.2, 0.3]);
//! step_n(&m, &mut d, 4);
//! let (torso_z, torso_angle) = (d.qpos[1], d.qpos[2]);
//! assert!(torso_z < 1.25 && torso_angle.is_finite());
//! ```

// Index loops over dofs, bodies and rows read like the equations they implement.
#![allow(clippy::needless_range_loop)]

mod collision;
mod constraint;
mod data;
mod dynamics;
mod error;
mod integrator;
mod mjcf;
mod model;

pub use data::{Data, DataScratch};
pub use dynamics::forward;
pub use error::MjcfError;
pub use integrator::{step, step_n};
pub use model::{
    capsule_inertia, Actuator, Body, Geom, GeomShape, Joint, JointKind, Model, Options, HOPPER_XML,
    WALKER2D_XML,
};
