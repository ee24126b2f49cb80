//! Simulation state and every buffer the step needs, sized once from the model.

use super::collision::{candidate_pairs, contact_rows, params, Contact, MAX_CONTACTS_PER_PAIR};
use super::model::Model;
use super::spatial::Spatial;

/// Reused buffers of [`Data`] (kinematics, dynamics, integrator, constraints).
#[derive(Debug, Clone)]
pub struct DataScratch {
    /// Body origin in the world, `[x, z]` per body.
    pub(crate) xpos: Vec<[f64; 2]>,
    /// Body rotation about +y in the world (rad).
    pub(crate) xangle: Vec<f64>,
    /// `xangle.sin_cos()`, per body.
    pub(crate) xsincos: Vec<(f64, f64)>,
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
    /// Cholesky factor of the mass matrix, or of the constraint solver's Hessian
    /// `M + JᵀDJ` on the active rows; row-major lower triangle.
    pub(crate) chol: Vec<f64>,
    /// Bias force C(q, q̇)·q̇ + g(q).
    pub(crate) qfrc_bias: Vec<f64>,
    /// Passive force (damping, springs).
    pub(crate) qfrc_passive: Vec<f64>,
    /// Actuator force.
    pub(crate) qfrc_actuator: Vec<f64>,
    /// passive + actuator − bias.
    pub(crate) qfrc_smooth: Vec<f64>,
    /// The constraint solver's Newton point (nv).
    pub(crate) qacc_newton: Vec<f64>,
    /// Constraint force in joint space.
    pub(crate) qfrc_constraint: Vec<f64>,
    /// RK4: state at the start of the step.
    pub(crate) rk_qpos0: Vec<f64>,
    pub(crate) rk_qvel0: Vec<f64>,
    /// RK4: stage velocities and accelerations, 4 × nv each.
    pub(crate) rk_vel: Vec<f64>,
    pub(crate) rk_acc: Vec<f64>,
    /// Constraint rows and solver state.
    pub(crate) con: ConstraintScratch,
}

impl DataScratch {
    /// Buffers sized for `model`: per body, per dof, `nv × nv` matrices, the RK4 stages and
    /// the largest constraint problem the model can produce.
    fn new(model: &Model) -> Self {
        let (nv, nb) = (model.nv(), model.nbody());
        Self {
            xpos: vec![[0.0; 2]; nb],
            xangle: vec![0.0; nb],
            xsincos: vec![(0.0, 1.0); nb],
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
            qacc_newton: vec![0.0; nv],
            qfrc_constraint: vec![0.0; nv],
            rk_qpos0: vec![0.0; nv],
            rk_qvel0: vec![0.0; nv],
            rk_vel: vec![0.0; 4 * nv],
            rk_acc: vec![0.0; 4 * nv],
            con: ConstraintScratch::new(model),
        }
    }
}

/// Constraint rows and solver buffers, sized once from the model.
#[derive(Debug, Clone)]
pub struct ConstraintScratch {
    /// Geom pairs that may collide, each with its contact parameters.
    pub(crate) pairs: Vec<Contact>,
    /// `solref`'s (stiffness, damping) per joint limit and per pair, for the timestep
    /// `kb_timestep` (NaN until the first solve).
    pub(crate) limit_kb: Vec<(f64, f64)>,
    pub(crate) pair_kb: Vec<(f64, f64)>,
    pub(crate) kb_timestep: f64,
    /// Contacts found by the last collision pass (first `ncon`).
    pub(crate) contacts: Vec<Contact>,
    /// Number of contacts.
    pub(crate) ncon: usize,
    /// Number of active constraint rows.
    pub(crate) nefc: usize,
    /// Constraint Jacobian, row-major nefc×nv.
    pub(crate) jac: Vec<f64>,
    /// Per row: regulariser R.
    pub(crate) r: Vec<f64>,
    /// Per row: its inverse D = 1/R (the primal cost's weight).
    pub(crate) d: Vec<f64>,
    /// Per row: reference acceleration.
    pub(crate) aref: Vec<f64>,
    /// Per row: force.
    pub(crate) force: Vec<f64>,
    /// Per row: J·qacc − aref at the solver's current point, and at its Newton point.
    pub(crate) jar: Vec<f64>,
    pub(crate) jar_new: Vec<f64>,
    /// Per row: J·dir along the line search.
    pub(crate) jdir: Vec<f64>,
    /// A contact point's Jacobian, x and z rows (nv each).
    pub(crate) jpx: Vec<f64>,
    pub(crate) jpz: Vec<f64>,
    /// Line search direction (nv).
    pub(crate) dir: Vec<f64>,
    /// Per row: in the active set (J·qacc < aref, the row pushes).
    pub(crate) active: Vec<bool>,
    /// Factorisations the last solve took.
    pub(crate) iterations: usize,
    /// Per row: identity (limits `2·joint + side`, contacts offset by `2·njoint`), increasing.
    pub(crate) keys: Vec<usize>,
    /// Keys of the rows active at the end of the previous solve (warm start), increasing.
    pub(crate) prev_n: usize,
    pub(crate) prev_keys: Vec<usize>,
}

impl ConstraintScratch {
    /// Buffers for the largest number of rows `m` can produce.
    fn new(m: &Model) -> Self {
        let nv = m.nv();
        let pairs = candidate_pairs(m);
        let max_contacts = pairs.len() * MAX_CONTACTS_PER_PAIR;
        let rows_per_contact =
            |&(g1, g2): &(usize, usize)| contact_rows(m.geoms[g1].condim.max(m.geoms[g2].condim));
        let max_rows = 2 * m.joints.iter().filter(|j| j.limited).count()
            + pairs.iter().map(rows_per_contact).sum::<usize>() * MAX_CONTACTS_PER_PAIR;
        Self {
            pairs: pairs.iter().map(|&(g1, g2)| params(m, g1, g2)).collect(),
            limit_kb: vec![(0.0, 0.0); m.joints.len()],
            pair_kb: vec![(0.0, 0.0); pairs.len()],
            kb_timestep: f64::NAN,
            contacts: vec![Contact::default(); max_contacts],
            ncon: 0,
            nefc: 0,
            jac: vec![0.0; max_rows * nv],
            r: vec![0.0; max_rows],
            d: vec![0.0; max_rows],
            aref: vec![0.0; max_rows],
            force: vec![0.0; max_rows],
            jar: vec![0.0; max_rows],
            jar_new: vec![0.0; max_rows],
            jdir: vec![0.0; max_rows],
            jpx: vec![0.0; nv],
            jpz: vec![0.0; nv],
            dir: vec![0.0; nv],
            active: vec![false; max_rows],
            iterations: 0,
            keys: vec![0; max_rows],
            prev_n: 0,
            prev_keys: vec![0; max_rows],
        }
    }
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
    ///
    /// The candidate contact pairs and their mixed contact parameters (friction, `solref`,
    /// `solimp`, margins) are taken from `model` here, and the limits' and contacts' `solref`
    /// stiffness and damping at the first step (again whenever the timestep changes): after
    /// editing the model's geoms or joints, make a new `Data`.
    pub fn new(model: &Model) -> Self {
        let nv = model.nv();
        let mut qpos = vec![0.0; nv];
        model.qpos0_into(&mut qpos);
        Self {
            time: 0.0,
            qpos,
            qvel: vec![0.0; nv],
            qacc: vec![0.0; nv],
            ctrl: vec![0.0; model.nu()],
            scratch: DataScratch::new(model),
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

    /// Factorisations of `M + JᵀDJ` (Newton steps) the constraint solver took in the last
    /// [`forward`](super::forward); 0 without constraint rows.
    pub fn solver_iterations(&self) -> usize {
        self.scratch.con.iterations
    }
}
