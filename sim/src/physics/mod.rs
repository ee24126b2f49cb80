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
//! # Stages
//! One [`forward`] (`forward.rs`) runs these stages in this order, each writing buffers of
//! [`DataScratch`] that the next ones read:
//! 1. `kinematics.rs`: body poses, centres of mass, dof motion subspaces and spatial inertias
//!    from `qpos`; body velocities from `qvel`; the mass matrix `M` by the
//!    composite-rigid-body algorithm.
//! 2. `forces.rs`: the bias force by recursive Newton–Euler, passive and actuator forces;
//!    their sum is the smooth force.
//! 3. `constraint.rs`: joint-limit rows, contact rows (contacts from `collision.rs`;
//!    `constraint/rows.rs`), then MuJoCo's primal constrained problem solved for `qacc` by
//!    Newton's method (each step a Cholesky factorisation of `M + JᵀDJ`, `linalg.rs`;
//!    `constraint/newton.rs`), `qfrc_constraint = Jᵀ·f`; without rows, `qacc = M⁻¹·qfrc_smooth`
//!    by a Cholesky factorisation of `M`.
//!
//! [`step`] (`integrator.rs`) evaluates `forward` at the four RK4 stages.
//!
//! # Cost per stage
//! Share of [`step`]'s time in the `physics_perf` scenario (zero-control collapse from qpos0,
//! contacts and limits on; `sim/tests/physics_perf.rs`), measured on the 2-core development
//! machine with `perf record --call-graph dwarf` on a build with debug symbols and every stage
//! function `#[inline(never)]`, samples attributed to the innermost stage on their stack
//! (`LLPM_PERF_MODEL=hopper|walker2d` runs one model). Before the issue-15 work (dense
//! Cholesky of `M`, the dual `(A+R)·f` problem over all rows, 10.7 / 17.0 rows per stage on
//! average):
//!
//! | stage                                                       | Hopper | Walker2d |
//! |-------------------------------------------------------------|-------:|---------:|
//! | kinematics (poses, velocities; `sin_cos` included)          |   7.1% |     6.9% |
//! | CRBA                                                        |   2.8% |     2.3% |
//! | factorisation of `M` (dense Cholesky)                       |   2.7% |     2.2% |
//! | `M⁻¹` solves (`qacc_smooth`, `M⁻¹·qfrc_constraint`)         |   6.2% |     5.9% |
//! | RNE                                                         |   2.1% |     1.7% |
//! | passive and actuator forces                                 |   1.2% |     0.4% |
//! | collision (`sin_cos` of the geom frames included)           |  12.0% |     4.3% |
//! | constraint rows (Jacobians, `R`, `aref`)                    |   5.5% |     3.8% |
//! | constraint: `Y = L⁻¹·Jᵀ`                                    |   9.8% |    16.3% |
//! | constraint: `A + R = YᵀY + R`, `b`, `Jᵀ·f`                  |  27.1% |    28.8% |
//! | constraint: exact solve on the active set (Cholesky, check) |  21.2% |    26.2% |
//! | `forward` glue and RK4 bookkeeping                          |   2.5% |     1.3% |
//!
//! The constraint problem took 64% (Hopper) and 75% (Walker2d) of a step, its cost growing
//! with the square of the row count (the `nefc × nefc` dual matrix) and the cube of the
//! active rows; the tree-structured parts (kinematics, CRBA, RNE, the factorisation of `M`)
//! together under 15%, so a sparse factorisation of `M` alone could not pay much here.
//!
//! After it (the primal Newton solver on the `nv × nv` Hessian, one factorisation per stage
//! with the warm start; `sin_cos` once per body; contact parameters and `solref` gains once
//! per pair; a contact's point Jacobian walked once for its rows; the solver's loops over
//! dofs with constant bounds for nv 6 and 9, `linalg::Dim`), the same measurement, profiled
//! before the last two (the constant bounds then made Hopper's step about 20% and Walker2d's
//! 3% faster in CPU time), and the standing envs' control step under the balance expert
//! (`hopper-standing`, `walker2d-standing`: 99% of that step is [`step`]; the solver starts
//! cold each control step):
//!
//! | stage                                                       | Hopper | Walker2d | Hopper standing | Walker2d standing |
//! |-------------------------------------------------------------|-------:|---------:|------:|------:|
//! | kinematics (poses, velocities)                              |  11.0% |     9.7% | 10.1% |  8.3% |
//! | CRBA                                                        |   5.7% |     6.8% |  8.1% |  7.6% |
//! | RNE                                                         |   4.5% |     4.3% |  5.5% |  5.5% |
//! | passive and actuator forces                                 |   1.8% |     1.4% |  1.5% |  1.8% |
//! | collision                                                   |   9.1% |     3.1% |  6.0% |  3.5% |
//! | constraint rows (Jacobians, `R`, `aref`)                    |  18.8% |    21.8% | 20.0% | 18.9% |
//! | `H = M + JᵀDJ`, its Cholesky factorisation and solve        |  25.1% |    25.9% | 25.3% | 29.9% |
//! | residuals `J·a − aref`, complementarity check               |   6.0% |     6.3% |  4.5% |  5.9% |
//! | warm start, forces, `Jᵀ·f`                                  |  15.0% |    17.6% | 13.9% | 16.1% |
//! | `forward` glue and RK4 bookkeeping                          |   2.9% |     3.0% |  5.0% |  2.5% |
//!
//! The line search is almost never reached (well under 0.1%). What is left is spread over
//! the stages, none dominant; the biggest, the `nv × nv` factorisation, keeps MuJoCo-like
//! dense Cholesky with divisions (the Hopper collapse fixture starts at an exact joint limit,
//! where rounding decides whether the limit row exists, and a reciprocal-diagonal variant
//! flipped it).
//!
//! Files use only files listed before them (the `use super::…` graph is a DAG):
//! `model` (the compiled model), `spatial` (planar motion/force algebra) and `linalg`;
//! `collision` (contacts); `data` (state and buffers); `kinematics`, `forces`; `constraint`;
//! `forward`; `integrator`. The reader `mjcf` builds a [`Model`] and takes its regulariser
//! weights from `constraint` (MuJoCo's `body_invweight0`/`dof_invweight0` at `qpos0`).
//!
//! Coordinates are planar: positions `[x, z]`, angles about +y. Agreement with MuJoCo 4.0.1
//! is tested against traces in `sim/tests/fixtures/mujoco/` (`tools/mujoco_reference.py`):
//! the largest relative qpos/qvel error over 100 control steps is 1e-14 (Hopper) and 1e-11
//! (Walker2d) without contacts, and 4e-14 / 1.5e-11 with contacts and random controls; the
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
//! - The constraint problem is solved to its exact optimum at every RK4 stage (MuJoCo's
//!   Newton stops at a gradient tolerance of 1e-8); the solver starts cold each control step
//!   in the standing envs so that replay from a saved state is bit-exact.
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
mod error;
mod forces;
mod forward;
mod integrator;
mod kinematics;
mod linalg;
mod mjcf;
mod model;
mod spatial;

pub use data::{Data, DataScratch};
pub use error::MjcfError;
pub use forward::forward;
pub use integrator::{step, step_n};
pub(crate) use kinematics::kinematics;
pub use model::{
    capsule_inertia, Actuator, Body, Geom, GeomShape, Joint, JointKind, Model, Options, HOPPER_XML,
    WALKER2D_XML,
};
pub(crate) use spatial::rot_sc;
