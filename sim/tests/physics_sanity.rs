//! Fixture-free checks of the planar engine: free fall, energy conservation, mass-matrix
//! properties, and the equations of motion against finite differences of the Lagrangian.

use llpm_sim::physics::{forward, step, Data, Model};

/// A free body (slide x, slide z, hinge y at the origin) whose COM is off the origin.
const FREE_BODY: &str = r#"
<mujoco model="free">
  <worldbody>
    <body name="b" pos="0 0 2">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <joint name="r" type="hinge" axis="0 1 0"/>
      <geom type="capsule" size="0.05 0.2" pos="0.1 0 0.3" quat="0.9 0 0.3 0"/>
    </body>
  </worldbody>
</mujoco>"#;

/// An undamped double pendulum hanging from the world (second hinge about −y, armature).
const DOUBLE_PENDULUM: &str = r#"
<mujoco model="pendulum">
  <compiler angle="radian"/>
  <worldbody>
    <body name="a" pos="0 0 0">
      <joint name="h1" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 -0.4" size="0.04"/>
      <body name="b" pos="0.3 0 -0.4">
        <joint name="h2" axis="0 -1 0" armature="0.01"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.5" size="0.05"/>
      </body>
    </body>
  </worldbody>
</mujoco>"#;

/// Deterministic uniform numbers in [-1, 1) (xorshift64*).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d);
        (x >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

fn kinetic(m: &Model, d: &mut Data) -> f64 {
    forward(m, d);
    let nv = m.nv();
    let mm = d.mass_matrix();
    let mut t = 0.0;
    for i in 0..nv {
        for j in 0..nv {
            t += 0.5 * d.qvel[i] * mm[i * nv + j] * d.qvel[j];
        }
    }
    t
}

/// Gravitational potential energy (after a kinematics pass).
fn potential(m: &Model, d: &Data) -> f64 {
    let g = m.opt.gravity;
    (1..m.nbody())
        .map(|b| {
            let c = d.body_xcom(b);
            -m.bodies[b].mass * (g[0] * c[0] + g[1] * c[1])
        })
        .sum()
}

fn energy(m: &Model, d: &mut Data) -> f64 {
    kinetic(m, d) + potential(m, d)
}

fn no_constraints(mut m: Model) -> Model {
    m.opt.contacts = false;
    m.opt.joint_limits = false;
    m
}

#[test]
fn free_body_com_follows_a_parabola_and_spin_is_constant() {
    let m = Model::from_xml_str(FREE_BODY).unwrap();
    let mut d = Data::new(&m);
    d.qvel.copy_from_slice(&[0.3, 1.0, 2.0]);
    forward(&m, &mut d);
    let (c0, p0) = (d.body_xcom(1), d.body_xpos(1));
    let w = d.qvel[2];
    // COM velocity = origin velocity + ω × (COM − origin), ω about +y.
    let v0 = [
        d.qvel[0] + w * (c0[1] - p0[1]),
        d.qvel[1] - w * (c0[0] - p0[0]),
    ];
    let n = 500;
    for _ in 0..n {
        step(&m, &mut d);
    }
    forward(&m, &mut d);
    let t = n as f64 * m.opt.timestep_s;
    let c = d.body_xcom(1);
    let want = [c0[0] + v0[0] * t, c0[1] + v0[1] * t - 0.5 * 9.81 * t * t];
    assert!(
        (c[0] - want[0]).abs() < 1e-9 && (c[1] - want[1]).abs() < 1e-9,
        "{c:?} vs {want:?}"
    );
    assert!((d.qvel[2] - w).abs() < 1e-12 && (d.qpos[2] - w * t).abs() < 1e-12);
}

#[test]
fn undamped_double_pendulum_conserves_energy() {
    let m = Model::from_xml_str(DOUBLE_PENDULUM).unwrap();
    let mut d = Data::new(&m);
    d.qpos.copy_from_slice(&[1.2, -0.7]);
    d.qvel.copy_from_slice(&[0.5, 3.0]);
    let e0 = energy(&m, &mut d);
    let mut worst: f64 = 0.0;
    for _ in 0..2000 {
        step(&m, &mut d);
        worst = worst.max((energy(&m, &mut d) - e0).abs());
    }
    assert!(
        worst < 1e-7 * e0.abs().max(1.0),
        "energy drift {worst:e} of {e0}"
    );
}

/// The pivots `L_kk²` of the Cholesky factorisation `M = L·Lᵀ` of the symmetric row-major
/// `n × n` matrix `m`: all positive exactly when `m` is positive definite. Stops at the first
/// pivot that is not (the rest would be meaningless).
fn cholesky_pivots(m: &[f64], n: usize) -> Vec<f64> {
    let mut l = vec![0.0; n * n];
    let mut pivots = Vec::with_capacity(n);
    for j in 0..n {
        let pivot = m[j * n + j] - (0..j).map(|k| l[j * n + k] * l[j * n + k]).sum::<f64>();
        pivots.push(pivot);
        if pivot.is_nan() || pivot <= 0.0 {
            break;
        }
        let d = pivot.sqrt();
        l[j * n + j] = d;
        for i in j + 1..n {
            let dot: f64 = (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum();
            l[i * n + j] = (m[i * n + j] - dot) / d;
        }
    }
    pivots
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    // The check itself: an indefinite matrix with a positive diagonal has a pivot ≤ 0.
    assert_eq!(cholesky_pivots(&[1.0, 2.0, 2.0, 1.0], 2), [1.0, -3.0]);
    let mut rng = Rng(7);
    for m in [Model::hopper(), Model::walker2d()] {
        let nv = m.nv();
        let mut d = Data::new(&m);
        for _ in 0..20 {
            for q in d.qpos.iter_mut() {
                *q += 2.0 * rng.next();
            }
            forward(&m, &mut d);
            let mm = d.mass_matrix();
            for i in 0..nv {
                assert!(mm[i * nv + i] > 0.0);
                for j in 0..nv {
                    assert_eq!(mm[i * nv + j], mm[j * nv + i]);
                }
            }
            let pivots = cholesky_pivots(mm, nv);
            let largest = (0..nv).map(|i| mm[i * nv + i]).fold(0.0, f64::max);
            for (k, &p) in pivots.iter().enumerate() {
                assert!(
                    p > 1e-12 * largest,
                    "pivot {k} of {nv} is {p} (largest diagonal entry {largest})"
                );
            }
        }
    }
}

#[test]
fn qacc_satisfies_the_equations_of_motion() {
    let mut rng = Rng(11);
    for m in [Model::hopper(), Model::walker2d()].map(no_constraints) {
        let nv = m.nv();
        let mut d = Data::new(&m);
        for _ in 0..10 {
            for j in 0..nv {
                d.qpos[j] = m.joints[j].qpos0 + rng.next();
                d.qvel[j] = 5.0 * rng.next();
            }
            for u in d.ctrl.iter_mut() {
                *u = 1.5 * rng.next();
            }
            forward(&m, &mut d);
            let mut tau = vec![0.0; nv];
            for (j, jnt) in m.joints.iter().enumerate() {
                tau[j] = -jnt.damping * d.qvel[j];
            }
            for (a, act) in m.actuators.iter().enumerate() {
                tau[act.joint] += act.gear * d.ctrl[a].clamp(act.ctrlrange[0], act.ctrlrange[1]);
            }
            let mm = d.mass_matrix();
            for i in 0..nv {
                let lhs: f64 =
                    (0..nv).map(|j| mm[i * nv + j] * d.qacc[j]).sum::<f64>() + d.qfrc_bias()[i];
                assert!(
                    (lhs - tau[i]).abs() < 1e-9 * tau[i].abs().max(1.0),
                    "dof {i}: {lhs} vs {}",
                    tau[i]
                );
            }
        }
    }
}

#[test]
fn bias_force_matches_finite_differences_of_the_lagrangian() {
    // Lagrange: bias = Ṁ·q̇ − ∂T/∂q + ∂V/∂q, with Ṁ = Σ_k ∂M/∂q_k·q̇_k.
    let mut rng = Rng(3);
    let eps = 1e-6;
    for m in [Model::hopper(), Model::walker2d()].map(no_constraints) {
        let nv = m.nv();
        let mut d = Data::new(&m);
        for _ in 0..5 {
            for j in 0..nv {
                d.qpos[j] = m.joints[j].qpos0 + rng.next();
                d.qvel[j] = 3.0 * rng.next();
            }
            forward(&m, &mut d);
            let bias = d.qfrc_bias().to_vec();
            let (q, v) = (d.qpos.clone(), d.qvel.clone());
            let mut want = vec![0.0; nv];
            for k in 0..nv {
                let probe = |delta: f64| {
                    let mut p = Data::new(&m);
                    p.qpos.copy_from_slice(&q);
                    p.qpos[k] += delta;
                    p.qvel.copy_from_slice(&v);
                    let t = kinetic(&m, &mut p);
                    (p.mass_matrix().to_vec(), t, potential(&m, &p))
                };
                let (mp, tp, vp) = probe(eps);
                let (mn, tn, vn) = probe(-eps);
                // ∂M/∂q_k·q̇_k·q̇ contributes to every row i.
                for i in 0..nv {
                    let dm: f64 = (0..nv)
                        .map(|j| (mp[i * nv + j] - mn[i * nv + j]) / (2.0 * eps) * v[j])
                        .sum();
                    want[i] += dm * v[k];
                }
                want[k] += -(tp - tn) / (2.0 * eps) + (vp - vn) / (2.0 * eps);
            }
            for i in 0..nv {
                assert!(
                    (bias[i] - want[i]).abs() < 1e-5 * want[i].abs().max(1.0),
                    "dof {i}: {} vs {}",
                    bias[i],
                    want[i]
                );
            }
        }
    }
}

#[test]
fn reset_rollouts_repeat_bit_for_bit() {
    let m = Model::walker2d();
    let mut d = Data::new(&m);
    let mut runs = Vec::new();
    for _ in 0..2 {
        d.reset(&m);
        for k in 0..300 {
            for (i, u) in d.ctrl.iter_mut().enumerate() {
                *u = ((k + 3 * i) as f64 * 0.7).sin();
            }
            step(&m, &mut d);
        }
        runs.push((d.qpos.clone(), d.qvel.clone()));
    }
    assert_eq!(runs[0], runs[1]);
}

#[test]
fn non_planar_and_unsupported_models_are_rejected_with_the_culprit_named() {
    let tilted = FREE_BODY.replace(
        r#"name="r" type="hinge" axis="0 1 0""#,
        r#"name="r" type="hinge" axis="1 0 0""#,
    );
    let err = Model::from_xml_str(&tilted).unwrap_err().to_string();
    assert!(err.contains("planar") && err.contains('r'), "{err}");
    let euler = FREE_BODY.replace(r#"quat="0.9 0 0.3 0""#, r#"euler="0 10 0""#);
    let err = Model::from_xml_str(&euler).unwrap_err().to_string();
    assert!(err.contains("euler") && err.contains("geom"), "{err}");
    let box_geom = FREE_BODY.replace(r#"type="capsule""#, r#"type="box""#);
    let err = Model::from_xml_str(&box_geom).unwrap_err().to_string();
    assert!(err.contains("box"), "{err}");
}

#[test]
fn default_classes_inherit_and_childclass_applies() {
    let xml = r#"
<mujoco model="classes">
  <default>
    <joint damping="0.5"/>
    <geom friction="0.3 0.2 0.1"/>
    <default class="a">
      <joint armature="2"/>
      <default class="b">
        <joint stiffness="3"/>
        <geom friction="0.8"/>
      </default>
    </default>
  </default>
  <worldbody>
    <body name="p" childclass="b">
      <joint name="j1" axis="0 1 0"/>
      <joint name="j2" type="slide" axis="1 0 0" class="a" damping="7"/>
      <geom type="capsule" size="0.05 0.2"/>
    </body>
  </worldbody>
</mujoco>"#;
    let m = Model::from_xml_str(xml).unwrap();
    let (j1, j2) = (&m.joints[0], &m.joints[1]);
    assert_eq!((j1.damping, j1.armature, j1.stiffness), (0.5, 2.0, 3.0));
    assert_eq!((j2.damping, j2.armature, j2.stiffness), (7.0, 2.0, 0.0));
    assert_eq!(m.geoms[0].friction, [0.8, 0.2, 0.1]);
}
