//! Acrobot against the Gymnasium 1.4 reference trace written by `tools/acrobot_reference.py`.

use llpm_sim::{Acrobot, Env};

const FIXTURE: &str = include_str!("fixtures/acrobot_trace.csv");

/// Largest absolute difference allowed per state entry (float64 rounding, not physics).
const TOL: f64 = 1e-12;
/// Steps compared per trace: all 200 of the fixture (the issue asks for at least 100).
const STEPS: usize = 200;

struct Row {
    trace: String,
    step: usize,
    action: i64,
    state: [f64; 4],
    reward: f64,
    terminated: bool,
}

fn rows() -> Vec<Row> {
    FIXTURE
        .lines()
        .skip(1)
        .map(|line| {
            let c: Vec<&str> = line.split(',').collect();
            let f = |i: usize| c[i].parse::<f64>().unwrap();
            Row {
                trace: c[0].to_string(),
                step: c[1].parse().unwrap(),
                action: c[2].parse().unwrap(),
                state: [f(3), f(4), f(5), f(6)],
                reward: f(7),
                terminated: c[8] == "1",
            }
        })
        .collect()
}

#[test]
fn acrobot_matches_gymnasium_fixture() {
    let rows = rows();
    let mut env = Acrobot::new();
    let mut obs = [0.0f32; 6];
    let mut state = [0.0f64; 5];
    let mut traces = 0;
    let mut worst = 0.0f64;
    let mut terminations = 0;
    for row in &rows {
        if row.step == 0 {
            traces += 1;
            env.set_state(&[row.state[0], row.state[1], row.state[2], row.state[3], 0.0])
                .unwrap();
            continue;
        }
        if row.step > STEPS {
            continue;
        }
        let info = env.step(&[row.action as f32], &mut obs).unwrap();
        env.state_into(&mut state);
        for (i, (ours, theirs)) in state.iter().zip(&row.state).enumerate() {
            let err = (ours - theirs).abs();
            worst = worst.max(err);
            assert!(
                err <= TOL,
                "trace {} step {} entry {i}: llpm {ours} gymnasium {theirs} (diff {err:e})",
                row.trace,
                row.step,
            );
        }
        assert_eq!(
            info.terminated, row.terminated,
            "trace {} step {}",
            row.trace, row.step
        );
        assert_eq!(
            f64::from(info.task_reward),
            row.reward,
            "trace {} step {}",
            row.trace,
            row.step
        );
        terminations += usize::from(info.terminated);
    }
    assert_eq!(traces, 3);
    assert!(terminations > 0, "fixture should exercise termination");
    eprintln!(
        "acrobot parity: worst abs state diff over {STEPS} steps × {traces} traces = {worst:e}"
    );
}
