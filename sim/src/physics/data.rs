//! Simulation state and every buffer the step needs, sized once from the model.

use super::constraint::ConstraintScratch;
use super::model::Model;

/// Planar spatial motion `[ω_y, v_x, v_z]` (velocity of the point at the world origin) or
/// force `[n_y, f_x, f_z]` (moment about the world origin).
pub(crate) type Spatial = [f64; 3];

/// Reused buffers of [`Data`] (kinematics, dynamics, integrator, constraints).
#[derive(Debug, Clone)]
pub struct DataScratch {
    /// Body origin in the world, `[x, z]` per body.
    pub(crate) xpos: Vec<[f64; 2]>,
    /// Body rotation about +y in the world (rad).
    pub(crate) xangle: Vec<f64>,
    /// Body centre of mass in the world.
    pub(crate) xcom: Vec<[f64; 2]>,
    /// Each dof's motion subspace in world coordinates.
    pub(crate) cdof: Vec<Spatial>,
    /// Each dof's motion subspace time derivative.
    pub(crate) cdof_dot: Vec<Spatial>,
    /// Body spatial velocity.
    pub(crate) cvel: Vec<Spatial>,
    /// Body spatial bias acceleration (gravity and velocity-product terms).
    pub(crate) cacc: Vec<Spatial>,
    /// Body force accumulated over its subtree.
    pub(crate) cfrc: Vec<Spatial>,
    /// Body spatial inertia about the world origin (row-major 3×3), then composite.
    pub(crate) cinert: Vec<[f64; 9]>,
    /// Composite inertia (CRB).
    pub(crate) crb: Vec<[f64; 9]>,
    /// Mass matrix, row-major nv×nv (armature included).
    pub(crate) mass: Vec<f64>,
    /// Cholesky factor of the mass matrix, row-major lower triangle.
    pub(crate) chol: Vec<f64>,
    /// Bias force C(q, q̇)·q̇ + g(q).
    pub(crate) qfrc_bias: Vec<f64>,
    /// Passive force (damping, springs).
    pub(crate) qfrc_passive: Vec<f64>,
    /// Actuator force.
    pub(crate) qfrc_actuator: Vec<f64>,
    /// passive + actuator − bias.
    pub(crate) qfrc_smooth: Vec<f64>,
    /// Unconstrained acceleration M⁻¹·qfrc_smooth.
    pub(crate) qacc_smooth: Vec<f64>,
    /// Constraint force in joint space.
    pub(crate) qfrc_constraint: Vec<f64>,
    /// RK4: state at the start of the step.
    pub(crate) rk_qpos0: Vec<f64>,
    pub(crate) rk_qvel0: Vec<f64>,
    /// RK4: stage velocities and accelerations, 4 × nv each.
    pub(crate) rk_vel: Vec<f64>,
    pub(crate) rk_acc: Vec<f64>,
    /// Temporary nv vector.
    pub(crate) tmp: Vec<f64>,
    /// Constraint rows and solver state.
    pub(crate) con: ConstraintScratch,
}

/// The mutable state of a simulation (MuJoCo's `mjData`, reduced).
///
/// `qpos`, `qvel` and `ctrl` are yours to set; `qacc` is written by [`forward`](super::forward).
#[derive(Debug, Clone)]
pub struct Data {
    /// Simulation time (s).
    pub time: f64,
    /// Joint positions (m or rad), length nq.
    pub qpos: Vec<f64>,
    /// Joint velocities, length nv.
    pub qvel: Vec<f64>,
    /// Joint accelerations from the last [`forward`](super::forward), length nv.
    pub qacc: Vec<f64>,
    /// Actuator controls, length nu (clamped to each `ctrlrange` when applied, not here).
    pub ctrl: Vec<f64>,
    /// Buffers reused by every step.
    pub scratch: DataScratch,
}

impl Data {
    /// State at the model's default pose (`qpos0`), at rest, zero control, time 0.
    pub fn new(model: &Model) -> Self {
        let nv = model.nv();
        let nb = model.nbody();
        let mut qpos = vec![0.0; nv];
        model.qpos0_into(&mut qpos);
        Self {
            time: 0.0,
            qpos,
            qvel: vec![0.0; nv],
            qacc: vec![0.0; nv],
            ctrl: vec![0.0; model.nu()],
            scratch: DataScratch {
                xpos: vec![[0.0; 2]; nb],
                xangle: vec![0.0; nb],
                xcom: vec![[0.0; 2]; nb],
                cdof: vec![[0.0; 3]; nv],
                cdof_dot: vec![[0.0; 3]; nv],
                cvel: vec![[0.0; 3]; nb],
                cacc: vec![[0.0; 3]; nb],
                cfrc: vec![[0.0; 3]; nb],
                cinert: vec![[0.0; 9]; nb],
                crb: vec![[0.0; 9]; nb],
                mass: vec![0.0; nv * nv],
                chol: vec![0.0; nv * nv],
                qfrc_bias: vec![0.0; nv],
                qfrc_passive: vec![0.0; nv],
                qfrc_actuator: vec![0.0; nv],
                qfrc_smooth: vec![0.0; nv],
                qacc_smooth: vec![0.0; nv],
                qfrc_constraint: vec![0.0; nv],
                rk_qpos0: vec![0.0; nv],
                rk_qvel0: vec![0.0; nv],
                rk_vel: vec![0.0; 4 * nv],
                rk_acc: vec![0.0; 4 * nv],
                tmp: vec![0.0; nv],
                con: ConstraintScratch::new(model),
            },
        }
    }

    /// Back to the default pose at rest, zero control, time 0 (MuJoCo's `mj_resetData`).
    pub fn reset(&mut self, model: &Model) {
        self.time = 0.0;
        model.qpos0_into(&mut self.qpos);
        self.qvel.fill(0.0);
        self.qacc.fill(0.0);
        self.ctrl.fill(0.0);
        // Forget the solver's warm start so a reset rollout repeats bit for bit.
        self.scratch.con.prev_n = 0;
    }

    /// World position `[x, z]` of body `b`'s origin, as of the last kinematics pass.
    pub fn body_xpos(&self, b: usize) -> [f64; 2] {
        self.scratch.xpos[b]
    }

    /// World rotation of body `b` about +y (rad), as of the last kinematics pass.
    pub fn body_angle(&self, b: usize) -> f64 {
        self.scratch.xangle[b]
    }

    /// World centre of mass `[x, z]` of body `b`, as of the last kinematics pass.
    pub fn body_xcom(&self, b: usize) -> [f64; 2] {
        self.scratch.xcom[b]
    }

    /// Mass matrix (row-major nv×nv) from the last [`forward`](super::forward).
    pub fn mass_matrix(&self) -> &[f64] {
        &self.scratch.mass
    }

    /// Bias force C(q, q̇)·q̇ + g(q) from the last [`forward`](super::forward).
    pub fn qfrc_bias(&self) -> &[f64] {
        &self.scratch.qfrc_bias
    }

    /// Constraint force (joint space) from the last [`forward`](super::forward).
    pub fn qfrc_constraint(&self) -> &[f64] {
        &self.scratch.qfrc_constraint
    }

    /// Number of active constraint rows in the last [`forward`](super::forward) (after a
    /// [`step`](super::step): its last RK4 stage).
    pub fn n_constraint_rows(&self) -> usize {
        self.scratch.con.nefc
    }

    /// Number of contacts found in the last [`forward`](super::forward).
    pub fn n_contacts(&self) -> usize {
        self.scratch.con.ncon
    }

    /// Geom pair `(geom1, geom2)` of contact `i` of the last [`forward`](super::forward);
    /// for floor contacts `geom1` is the plane.
    ///
    /// # Panics
    /// If `i >= n_contacts()`.
    pub fn contact_geoms(&self, i: usize) -> (usize, usize) {
        assert!(
            i < self.scratch.con.ncon,
            "contact {i} of {}",
            self.scratch.con.ncon
        );
        let c = &self.scratch.con.contacts[i];
        (c.geom1, c.geom2)
    }

    /// Signed distance (m) of contact `i` of the last [`forward`](super::forward).
    ///
    /// # Panics
    /// If `i >= n_contacts()`.
    pub fn contact_dist(&self, i: usize) -> f64 {
        assert!(
            i < self.scratch.con.ncon,
            "contact {i} of {}",
            self.scratch.con.ncon
        );
        self.scratch.con.contacts[i].dist
    }

    /// Sweeps the constraint solver took in the last [`forward`](super::forward).
    pub fn solver_iterations(&self) -> usize {
        self.scratch.con.iterations
    }
}
