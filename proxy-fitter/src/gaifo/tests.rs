//! The tests of the GAIfO discriminator and its reward.

use llpm_nn::TensorFile;

use super::reward::softplus;
use super::*;
use crate::dataset::ExpertDataset;
use crate::gaifo_config::GaifoConfig;

/// An expert that contracts towards 0 (ten trajectories of 20 2-D states) and a "learner"
/// whose 100 transitions drift away: `(expert, learner_s, learner_next)`.
pub(super) fn contracting_expert_drifting_learner() -> (ExpertDataset, Vec<f32>, Vec<f32>) {
    let mut obs = Vec::new();
    for k in 0..10 {
        let mut s = [1.0 - 0.2 * k as f32, 0.5];
        for _ in 0..20 {
            obs.extend_from_slice(&s);
            s = [0.8 * s[0], 0.8 * s[1]];
        }
    }
    let data = ExpertDataset::new(obs, 2, vec![20; 10]).unwrap();
    let learner_s: Vec<f32> = (0..200).map(|i| (i as f32 * 0.37).sin()).collect();
    let learner_next: Vec<f32> = learner_s.iter().map(|x| x * 1.2 + 0.1).collect();
    (data, learner_s, learner_next)
}

#[test]
fn discriminator_learns_to_separate_expert_from_learner_transitions() {
    let (data, learner_s, learner_next) = contracting_expert_drifting_learner();
    let config = GaifoConfig {
        updates_per_iteration: 300,
        batch_size: 64,
        ..GaifoConfig::default()
    };
    let mut disc = Discriminator::new(&data, config, 1);
    let stats = disc.update(&learner_s, &learner_next);
    assert!(stats.loss.is_finite());
    let (es, en) = data.transitions();
    let reward = disc.reward();
    let mut r_e = vec![0.0; es.len() / 2];
    let mut r_l = vec![0.0; 100];
    reward.rewards_into(&es, &en, &mut reward.scratch(200), &mut r_e);
    reward.rewards_into(
        &learner_s,
        &learner_next,
        &mut reward.scratch(200),
        &mut r_l,
    );
    let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len() as f32;
    assert!(
        mean(&r_e) > mean(&r_l) + 1.0,
        "expert {} learner {}",
        mean(&r_e),
        mean(&r_l)
    );
    let (lo, hi) = reward.bounds();
    assert!(r_e.iter().chain(&r_l).all(|&r| r >= lo && r <= hi));
}

#[test]
fn a_restored_state_continues_bit_identically() {
    let obs: Vec<f32> = (0..60).map(|i| (i as f32 * 0.61).sin()).collect();
    let data = ExpertDataset::new(obs, 2, vec![10, 10, 10]).unwrap();
    let config = GaifoConfig {
        hidden: vec![8],
        updates_per_iteration: 3,
        batch_size: 16,
        ..GaifoConfig::default()
    };
    let learner = |k: usize| -> (Vec<f32>, Vec<f32>) {
        let s: Vec<f32> = (0..40).map(|i| ((i + k) as f32 * 0.37).cos()).collect();
        let n = s.iter().map(|x| x * 1.1 + 0.05).collect();
        (s, n)
    };
    let mut a = Discriminator::new(&data, config.clone(), 3);
    for k in 0..2 {
        let (s, n) = learner(k);
        a.update(&s, &n);
    }
    let mut file = TensorFile::new();
    a.write_state(&mut file, "disc.").unwrap();
    let mut b = Discriminator::new(&data, config.clone(), 99);
    b.read_state(&file, "disc.").unwrap();
    for k in 2..4 {
        let (s, n) = learner(k);
        assert_eq!(a.update(&s, &n), b.update(&s, &n));
    }
    assert_eq!(a.reward(), b.reward());
    assert_eq!(a.adam, b.adam);
    assert_eq!(a.rng, b.rng);

    // Other hidden widths: a named error, and the discriminator is left as it was.
    let mut other = Discriminator::new(
        &data,
        GaifoConfig {
            hidden: vec![9],
            ..config
        },
        1,
    );
    let before = other.reward().clone();
    let err = other.read_state(&file, "disc.").unwrap_err().to_string();
    assert!(err.contains("disc.hidden") && err.contains("[8]"), "{err}");
    assert_eq!(other.reward(), &before);
}

/// Two trajectories of 2-D states and a learner whose transitions depend on `k`.
fn small_data() -> ExpertDataset {
    let obs: Vec<f32> = (0..60).map(|i| (i as f32 * 0.61).sin()).collect();
    ExpertDataset::new(obs, 2, vec![10, 10, 10]).unwrap()
}

fn learner_batch(k: usize) -> (Vec<f32>, Vec<f32>) {
    let s: Vec<f32> = (0..600)
        .map(|i| ((i + 7 * k) as f32 * 0.37).cos())
        .collect();
    let n = s.iter().map(|x| x * 1.1 + 0.05 * k as f32).collect();
    (s, n)
}

#[test]
fn update_every_trains_in_the_first_and_every_nth_iteration_only() {
    let config = GaifoConfig {
        hidden: vec![8],
        updates_per_iteration: 2,
        batch_size: 16,
        update_every: 3,
        ..GaifoConfig::default()
    };
    let mut disc = Discriminator::new(&small_data(), config, 3);
    let mut trained = Vec::new();
    for k in 0..7 {
        let before = disc.reward().clone();
        let (s, n) = learner_batch(k);
        let stats = disc.iteration(&s, &n);
        assert_eq!(stats.is_some(), disc.reward() != &before, "iteration {k}");
        trained.push(stats.is_some());
    }
    let want = [true, false, false, true, false, false, true];
    assert_eq!(trained, want);
}

#[test]
fn a_normalised_reward_has_the_running_statistics_of_the_learners_rewards() {
    let config = GaifoConfig {
        hidden: vec![8],
        updates_per_iteration: 20,
        batch_size: 32,
        normalize_reward: true,
        ..GaifoConfig::default()
    };
    let mut disc = Discriminator::new(&small_data(), config, 5);
    assert_eq!(disc.reward().reward_norm(), None);
    let mut raw_all = Vec::new();
    for k in 0..2 {
        let (s, n) = learner_batch(k);
        disc.iteration(&s, &n);
        let reward = disc.reward();
        let (mean, inv_std) = reward.reward_norm().expect("normalised after an iteration");
        let mut r = vec![0.0; s.len() / 2];
        reward.rewards_into(&s, &n, &mut reward.scratch(r.len()), &mut r);
        let (lo, hi) = reward.bounds();
        assert!(r.iter().all(|&x| x >= lo && x <= hi));
        // Undo the normalisation: the raw rewards of this iteration.
        raw_all.extend(r.iter().map(|&x| f64::from(x / inv_std + mean)));
        let m = raw_all.iter().sum::<f64>() / raw_all.len() as f64;
        let var = raw_all.iter().map(|x| (x - m).powi(2)).sum::<f64>() / raw_all.len() as f64;
        assert!(
            (f64::from(mean) - m).abs() < 1e-4,
            "{k}: mean {mean} vs {m}"
        );
        let want = 1.0 / (var + REWARD_NORM_EPSILON).sqrt();
        assert!(
            (f64::from(inv_std) / want - 1.0).abs() < 1e-3,
            "{k}: 1/std {inv_std} vs {want}"
        );
        assert!(var > 1e-4, "rewards too alike to test: var {var}");
    }
    // The reward as stored for the actors keeps its normalisation.
    let mut file = TensorFile::new();
    disc.reward().write_to(&mut file).unwrap();
    assert_eq!(&GaifoReward::read_from(&file).unwrap(), disc.reward());
    let mut bad = TensorFile::new();
    GaifoReward {
        reward_norm: Some((0.5, 0.0)),
        ..disc.reward().clone()
    }
    .write_to(&mut bad)
    .unwrap();
    let err = GaifoReward::read_from(&bad).unwrap_err().to_string();
    assert!(
        err.contains("d.reward_norm") && err.contains("1/std"),
        "{err}"
    );
}

#[test]
fn a_restored_state_with_every_option_continues_bit_identically() {
    let data = small_data();
    let config = GaifoConfig {
        hidden: vec![8],
        updates_per_iteration: 2,
        batch_size: 16,
        update_every: 2,
        grad_penalty: 1.0,
        normalize_reward: true,
        ..GaifoConfig::default()
    };
    let mut a = Discriminator::new(&data, config.clone(), 3);
    for k in 0..3 {
        let (s, n) = learner_batch(k);
        a.iteration(&s, &n);
    }
    let mut file = TensorFile::new();
    a.write_state(&mut file, "disc.").unwrap();
    let mut b = Discriminator::new(&data, config, 99);
    b.read_state(&file, "disc.").unwrap();
    assert_eq!(a.reward(), b.reward());
    for k in 3..6 {
        let (s, n) = learner_batch(k);
        assert_eq!(a.iteration(&s, &n), b.iteration(&s, &n), "iteration {k}");
    }
    assert_eq!(a.reward(), b.reward());
    assert_eq!(a.reward_stats, b.reward_stats);
    assert_eq!(a.iterations, b.iterations);
}

#[test]
fn softplus_is_stable_at_both_ends() {
    assert!((softplus(0.0) - 2f32.ln()).abs() < 1e-6);
    assert!((softplus(50.0) - 50.0).abs() < 1e-4);
    assert!(softplus(-50.0) > 0.0 && softplus(-50.0) < 1e-20);
}
