//! The planar engine against MuJoCo 4.0.1 traces (`tools/mujoco_reference.py` writes the
//! fixtures in `tests/fixtures/mujoco/`). Error measure, per entry: `|ours − mujoco| /
//! max(|mujoco|, 1)` (relative for entries above 1, absolute below), maximised over entries
//! and control steps.

use llpm_sim::physics::{forward, step_n, Data, Model};

const FRAME_SKIP: usize = 4;

/// A CSV fixture: header names and rows of f64.
struct Table {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Table {
    fn load(name: &str) -> Self {
        let path = format!(
            "{}/tests/fixtures/mujoco/{name}",
            env!("CARGO_MANIFEST_DIR")
        );
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
        let mut lines = text.lines();
        let header = lines
            .next()
            .expect("header")
            .split(',')
            .map(str::to_string)
            .collect();
        let rows = lines
            .filter(|l| !l.is_empty())
            .map(|l| {
                l.split(',')
                    .map(|t| t.parse::<f64>().expect("float"))
                    .collect()
            })
            .collect();
        Self { header, rows }
    }

    /// Columns whose name starts with `prefix` followed by a digit, in order.
    fn cols(&self, prefix: &str) -> Vec<usize> {
        (0..self.header.len())
            .filter(|&i| {
                let h = &self.header[i];
                h.strip_prefix(prefix)
                    .is_some_and(|r| r.starts_with(|c: char| c.is_ascii_digit()))
            })
            .collect()
    }

    fn get(&self, row: usize, cols: &[usize]) -> Vec<f64> {
        cols.iter().map(|&c| self.rows[row][c]).collect()
    }
}

fn rel_err(ours: &[f64], theirs: &[f64]) -> f64 {
    ours.iter()
        .zip(theirs)
        .map(|(a, b)| (a - b).abs() / b.abs().max(1.0))
        .fold(0.0, f64::max)
}

fn model(name: &str, contacts: bool, limits: bool) -> Model {
    let mut m = match name {
        "hopper" => Model::hopper(),
        "walker2d" => Model::walker2d(),
        _ => unreachable!(),
    };
    m.opt.contacts = contacts;
    m.opt.joint_limits = limits;
    m
}

/// Replays a trace's controls from its first state; returns the error after each step.
fn replay(name: &str, scenario: &str, contacts: bool, limits: bool) -> Vec<f64> {
    let t = Table::load(&format!("{name}_{scenario}.csv"));
    let m = model(name, contacts, limits);
    let (cu, cq, cv) = (t.cols("ctrl"), t.cols("qpos"), t.cols("qvel"));
    let mut d = Data::new(&m);
    d.qpos.copy_from_slice(&t.get(0, &cq));
    d.qvel.copy_from_slice(&t.get(0, &cv));
    let mut errs = Vec::new();
    for k in 0..t.rows.len() - 1 {
        d.ctrl.copy_from_slice(&t.get(k, &cu));
        step_n(&m, &mut d, FRAME_SKIP);
        let e = rel_err(&d.qpos, &t.get(k + 1, &cq)).max(rel_err(&d.qvel, &t.get(k + 1, &cv)));
        errs.push(e);
    }
    errs
}

fn report(label: &str, errs: &[f64], upto: usize) -> f64 {
    let worst = errs[..upto].iter().copied().fold(0.0, f64::max);
    eprintln!("{label}: max error over {upto} control steps = {worst:.3e}");
    worst
}

#[test]
fn mass_matrix_bias_and_qacc_match_mujoco_at_random_states() {
    for name in ["hopper", "walker2d"] {
        let t = Table::load(&format!("{name}_smooth.csv"));
        let m = model(name, false, false);
        let nv = m.nv();
        let (cq, cv, cu) = (t.cols("qpos"), t.cols("qvel"), t.cols("ctrl"));
        let (cm, cb, ca) = (t.cols("m"), t.cols("bias"), t.cols("qacc"));
        assert_eq!(cm.len(), nv * nv);
        let mut d = Data::new(&m);
        for r in 0..t.rows.len() {
            d.qpos.copy_from_slice(&t.get(r, &cq));
            d.qvel.copy_from_slice(&t.get(r, &cv));
            d.ctrl.copy_from_slice(&t.get(r, &cu));
            forward(&m, &mut d);
            let em = rel_err(d.mass_matrix(), &t.get(r, &cm));
            let eb = rel_err(d.qfrc_bias(), &t.get(r, &cb));
            let ea = rel_err(&d.qacc, &t.get(r, &ca));
            assert!(
                em < 1e-12 && eb < 1e-12 && ea < 1e-11,
                "{name} row {r}: M {em:e} bias {eb:e} qacc {ea:e}"
            );
        }
    }
}

#[test]
fn hopper_without_contacts_matches_mujoco_for_100_control_steps() {
    let errs = replay("hopper", "free", false, false);
    assert!(report("hopper free", &errs, 100) <= 1e-6);
}

#[test]
fn walker_without_contacts_matches_mujoco_for_100_control_steps() {
    let errs = replay("walker2d", "free", false, false);
    assert!(report("walker2d free", &errs, 100) <= 1e-6);
}

#[test]
fn joint_limits_without_contacts_match_mujoco_for_100_control_steps() {
    for name in ["hopper", "walker2d"] {
        let errs = replay(name, "limits", false, true);
        assert!(report(&format!("{name} limits"), &errs, 100) <= 1e-6);
    }
}

#[test]
fn zero_control_collapse_with_contacts_matches_mujoco() {
    for name in ["hopper", "walker2d"] {
        let errs = replay(name, "collapse", true, true);
        assert!(report(&format!("{name} collapse"), &errs, 25) <= 1e-6);
        assert!(report(&format!("{name} collapse"), &errs, 100) <= 1e-6);
    }
}

#[test]
fn random_control_rollout_with_contacts_matches_mujoco() {
    for name in ["hopper", "walker2d"] {
        let errs = replay(name, "random", true, true);
        assert!(report(&format!("{name} random"), &errs, 25) <= 1e-6);
        assert!(report(&format!("{name} random"), &errs, 100) <= 1e-6);
    }
}

/// First control step after which the torso height is below `healthy_z`, up to `max_steps`.
fn fall_step(
    m: &Model,
    controls: impl Fn(usize) -> Vec<f64>,
    healthy_z: f64,
    max_steps: usize,
) -> Option<usize> {
    let mut d = Data::new(m);
    for k in 0..max_steps {
        d.ctrl.copy_from_slice(&controls(k));
        step_n(m, &mut d, FRAME_SKIP);
        if d.qpos[1] < healthy_z {
            return Some(k + 1);
        }
    }
    None
}

#[test]
fn fall_time_matches_mujoco_within_5_percent() {
    let falls = std::fs::read_to_string(format!(
        "{}/tests/fixtures/mujoco/falls.csv",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    for line in falls.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let (name, scenario, want) = (f[0], f[1], f[2].parse::<i64>().unwrap());
        let m = model(name, true, true);
        let healthy_z = if name == "hopper" { 0.7 } else { 0.8 };
        // The random scenario's first 100 controls are in its trace; the fall must come
        // within them for the comparison to be self-contained.
        let t = Table::load(&format!("{name}_random.csv"));
        let cu = t.cols("ctrl");
        let nu = m.nu();
        let got = match scenario {
            "collapse" => fall_step(&m, |_| vec![0.0; nu], healthy_z, 2000),
            _ => {
                assert!(
                    want > 0 && (want as usize) < t.rows.len(),
                    "{name}: fall beyond the stored controls"
                );
                fall_step(&m, |k| t.get(k, &cu), healthy_z, t.rows.len() - 1)
            }
        };
        let got = got.map_or(-1, |k| k as i64);
        eprintln!("{name} {scenario}: fall at control step {got} (MuJoCo {want})");
        assert!(
            ((got - want).abs() as f64) <= 0.05 * want as f64,
            "{name} {scenario}: {got} vs {want}"
        );
    }
}

#[test]
fn hopper_torso_foot_capsule_contact_matches_mujoco() {
    let errs = replay("hopper", "selfcontact", true, true);
    assert!(report("hopper selfcontact", &errs, 50) <= 1e-6);
    // The window really contains torso-foot (capsule-capsule) contact.
    let t = Table::load("hopper_selfcontact.csv");
    let m = model("hopper", true, true);
    let mut d = Data::new(&m);
    let mut seen = false;
    for k in 0..t.rows.len() {
        d.qpos.copy_from_slice(&t.get(k, &t.cols("qpos")));
        d.qvel.copy_from_slice(&t.get(k, &t.cols("qvel")));
        forward(&m, &mut d);
        seen |= (0..d.n_contacts()).any(|i| d.contact_geoms(i).0 != 0);
    }
    assert!(
        seen,
        "no capsule-capsule contact in the self-contact window"
    );
}
