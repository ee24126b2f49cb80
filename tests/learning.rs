//! Training learns: with a fixed seed and the shipped config (its whole step budget), a run
//! reaches a normalized score far above chance. A change that keeps every file format and
//! count but breaks learning (the wrong reward trained on, the terminal transitions'
//! rewards lost, a sign flipped in the update) fails here; the unit tests of the learner and
//! the actor pin the individual mechanisms.

mod util;

use util::{json, Sandbox};

/// Trains `env` with `method` (seed 0, the shipped config) and returns its summary.
fn train(sb: &Sandbox, env: &str, method: &str) -> serde_json::Value {
    sb.llpm(&[
        "train",
        "--env",
        env,
        "--method",
        method,
        "--seed",
        "0",
        "--run-dir",
        env,
    ])
    .ok();
    json(&std::fs::read_to_string(sb.join(env).join("summary.json")).unwrap())
}

#[test]
fn llpm_learns_the_car_from_ten_demonstrations_within_its_budget() {
    let sb = Sandbox::new();
    let summary = train(&sb, "car", "llpm");
    let score = summary["normalized_score"].as_f64().unwrap();
    // A random policy scores 0, the expert 1; docs/results.md: 1.00 on every held-out seed.
    assert!(score >= 0.9, "car llpm seed 0: normalized score {score}");
}

#[test]
fn ppo_on_the_true_reward_learns_acrobot_within_its_budget() {
    let sb = Sandbox::new();
    let summary = train(&sb, "acrobot", "true-reward");
    let score = summary["normalized_score"].as_f64().unwrap();
    // docs/results.md: 0.99 over the held-out seeds.
    assert!(
        score >= 0.9,
        "acrobot true-reward seed 0: normalized score {score}"
    );
}
