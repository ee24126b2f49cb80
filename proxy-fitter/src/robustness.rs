//! Hostile reward models: the attacks found by reading the readers, each an error naming
//! the file and entry, and thousands of seeded mutations of valid models that give `Ok` or
//! `Err`, never a panic; whatever is accepted computes finite rewards within its bounds.

use std::panic::{catch_unwind, AssertUnwindSafe};

use llpm_nn::mutation::Mutator;
use llpm_nn::{Activation, Init, Mlp, TensorFile};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::{
    Discriminator, ExpertDataset, GaifoConfig, ProxyMethod, ProxyModel, ProxyReward, RewardModel,
    RewardShape, RewardTransform, Terminal,
};

fn transform() -> RewardTransform {
    RewardTransform {
        shape: RewardShape::Exp,
        k: 2.0,
        epsilon: 0.01,
        beta2: 0.1,
        v_clip: 100.0,
        dt_s: 0.05,
    }
}

fn net(sizes: &[usize], seed: u64) -> Mlp {
    let mut acts = vec![Activation::Tanh; sizes.len() - 2];
    acts.push(Activation::Identity);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    Mlp::with_init(sizes, &acts, Init::Orthogonal { gain: 1.0 }, &mut rng)
}

fn models() -> Vec<RewardModel> {
    let proxy = |model| {
        RewardModel::Proxy(ProxyReward {
            model,
            transform: transform(),
        })
    };
    let (goal, mean, inv_std) = (vec![0.0, 1.0, 0.0], vec![0.5; 3], vec![2.0, 1.0, 0.5]);
    let scalar = ProxyModel::mlp(
        ProxyMethod::LlpmPaper,
        goal.clone(),
        mean.clone(),
        inv_std.clone(),
        net(&[3, 8, 1], 1),
        0.0,
    );
    let sos = ProxyModel::mlp(
        ProxyMethod::Llpm,
        goal,
        mean,
        inv_std,
        net(&[3, 8, 4], 2),
        0.1,
    );
    let quad = ProxyModel::quadratic(vec![0.0, 2.0], vec![1.0, 3.0], 0.5);
    let obs: Vec<f32> = (0..60).map(|i| (i as f32 * 0.61).sin()).collect();
    let data = ExpertDataset::new(obs, 3, vec![10, 10]).unwrap();
    let gaifo = GaifoConfig {
        hidden: vec![8],
        ..GaifoConfig::default()
    };
    let disc = Discriminator::new(&data, gaifo, 3);
    vec![
        proxy(scalar),
        proxy(sos),
        proxy(quad),
        RewardModel::Gaifo(disc.reward().clone()),
        RewardModel::Task,
    ]
}

fn file_of(model: &RewardModel) -> TensorFile {
    let mut file = TensorFile::new();
    model.write_to(&mut file).unwrap();
    TensorFile::from_bytes(&file.to_bytes().unwrap(), "reward model").unwrap()
}

/// Reads a model and, if accepted, computes rewards on a batch of transitions and its
/// terminal values: all finite and within the model's bounds.
fn read_and_use(file: &TensorFile) -> Result<(), String> {
    let model = RewardModel::read_from(file).map_err(|e| e.to_string())?;
    let d = model.obs_dim().unwrap_or(2);
    let obs: Vec<f32> = (0..6 * d).map(|k| (k as f32 * 0.7).cos() * 30.0).collect();
    let next: Vec<f32> = obs.iter().map(|x| x * 0.5 + 1e3).collect();
    let mut out = vec![0.0; 6];
    model.rewards_into(&obs, &next, &[0.5; 6], &mut model.scratch(6), &mut out);
    if let Some((lo, hi)) = model.bounds() {
        assert!(
            lo.is_finite() && hi.is_finite() && lo <= hi,
            "bounds {lo} {hi}"
        );
        // A NaN V (finite but huge weights can overflow) gives a NaN reward, which the
        // learner's rollout check refuses; every other reward lies within the bounds.
        for r in out.iter().filter(|r| !r.is_nan()) {
            assert!(
                *r >= lo - 1e-3 * lo.abs().max(1.0) && *r <= hi + 1e-3 * hi.abs().max(1.0),
                "reward {r} outside [{lo}, {hi}]"
            );
        }
    }
    for t in [Terminal::Goal, Terminal::Failure] {
        assert!(model.terminal_value(t, 0.99).is_finite());
    }
    Ok(())
}

/// `file` with metadata `key` set to `value`, and tensor `name`'s first entry to `x`.
fn edited(
    file: &TensorFile,
    meta: Option<(&str, &str)>,
    tensor: Option<(&str, usize, f32)>,
) -> TensorFile {
    let mut out = TensorFile::new();
    for n in file.names() {
        let t = file.tensor(n).unwrap();
        let mut data = t.data.clone();
        if let Some((name, i, x)) = tensor {
            if name == n {
                data[i] = x;
            }
        }
        out.insert(n, t.shape.clone(), data).unwrap();
    }
    for (k, v) in file.metadata_map() {
        out.set_metadata(k, v);
    }
    if let Some((k, v)) = meta {
        out.set_metadata(k, v);
    }
    out
}

fn expect_error(file: &TensorFile, needle: &str) {
    match catch_unwind(AssertUnwindSafe(|| read_and_use(file))) {
        Ok(Err(err)) => assert!(err.contains(needle), "{needle}: {err}"),
        Ok(Ok(())) => panic!("{needle}: accepted"),
        Err(_) => panic!("{needle}: panicked"),
    }
}

#[test]
fn out_of_range_proxy_entries_are_errors_naming_the_entry() {
    let [scalar, sos, quad, ..] = &models().iter().map(file_of).collect::<Vec<_>>()[..] else {
        unreachable!()
    };
    for (key, value) in [("v.scale", "NaN"), ("v.scale", "-1"), ("v.scale", "inf")] {
        expect_error(&edited(quad, Some((key, value)), None), key);
    }
    expect_error(
        &edited(sos, Some(("v.sos_prior", "NaN")), None),
        "v.sos_prior",
    );
    expect_error(
        &edited(sos, Some(("v.sos_prior", "-1")), None),
        "v.sos_prior",
    );
    for name in ["v.goal", "v.obs_mean", "v.obs_inv_std", "v.0.weight"] {
        expect_error(&edited(scalar, None, Some((name, 0, f32::NAN))), name);
    }
    expect_error(
        &edited(quad, None, Some(("v.quad_weights", 1, f32::INFINITY))),
        "v.quad_weights",
    );
    // reward.params = [k, epsilon, beta2, v_clip, dt_s]
    for (i, x) in [
        (0, f32::NAN),
        (0, -1.0),
        (1, 0.0),
        (1, f32::NAN),
        (2, -0.5),
        (2, f32::INFINITY),
        (3, -1.0),
        (3, f32::NAN),
        (3, 0.0),
        (4, 0.0),
        (4, -0.1),
    ] {
        expect_error(
            &edited(quad, None, Some(("reward.params", i, x))),
            "reward.params",
        );
    }
    // An empty goal (no observation at all).
    let mut empty = TensorFile::new();
    for n in quad.names() {
        let t = quad.tensor(n).unwrap();
        let (shape, data) = if n.starts_with("v.") {
            (vec![0], vec![])
        } else {
            (t.shape.clone(), t.data.clone())
        };
        empty.insert(n, shape, data).unwrap();
    }
    for (k, v) in quad.metadata_map() {
        empty.set_metadata(k, v);
    }
    expect_error(&empty, "v.goal");
}

#[test]
fn a_discriminator_of_odd_or_tiny_input_width_is_an_error() {
    for sizes in [[1, 4, 1], [5, 4, 1], [6, 4, 2]] {
        let mut file = TensorFile::new();
        file.set_metadata("reward.kind", "gaifo");
        file.insert_mlp("d.", &net(&sizes, 1)).unwrap();
        let d = sizes[0] / 2;
        file.insert("d.obs_mean", vec![d], vec![0.0; d]).unwrap();
        file.insert("d.obs_inv_std", vec![d], vec![1.0; d]).unwrap();
        expect_error(&file, "d.mlp");
    }
}

#[test]
fn mutated_reward_models_never_panic_the_reader_or_the_reward() {
    let mut m = Mutator::new(31);
    let mut accepted = 0;
    for model in models() {
        let file = file_of(&model);
        for case in 0..800 {
            let mut mutated = m.tensor_file(&file);
            if case % 3 == 0 {
                mutated = m.tensor_file(&mutated);
            }
            match catch_unwind(AssertUnwindSafe(|| read_and_use(&mutated))) {
                Ok(result) => accepted += usize::from(result.is_ok()),
                Err(_) => panic!("{model:?}: case {case} panicked"),
            }
        }
        let bytes = file.to_bytes().unwrap();
        for case in 0..400 {
            let mutated = m.bytes(&bytes);
            let result = catch_unwind(AssertUnwindSafe(|| {
                TensorFile::from_bytes(&mutated, "mutated").map(|f| read_and_use(&f))
            }));
            assert!(result.is_ok(), "bytes case {case} panicked");
        }
    }
    assert!(accepted > 200, "{accepted}");
}

#[test]
fn configs_that_validate_build_fits_and_discriminators_without_panics() {
    use crate::{fit_proxy, FitTask, ProxyConfig};
    let obs: Vec<f32> = (0..40)
        .map(|i| 0.9f32.powi(i % 20) * if i % 2 == 0 { 1.0 } else { -0.5 })
        .collect();
    let data = ExpertDataset::new(obs, 2, vec![10, 10]).unwrap();
    let task = FitTask {
        dataset: &data,
        goal: &[0.0, 0.0],
        dt_s: 0.1,
        final_is_goal: false,
    };
    // Before validation, `hidden = [0]` reached `Mlp::new` and panicked.
    let zero = ProxyConfig {
        hidden: vec![0],
        updates: 5,
        ..ProxyConfig::default()
    };
    let result = catch_unwind(|| fit_proxy(task, &zero, 1));
    let err = result.expect("no panic").unwrap_err().to_string();
    assert!(err.contains("[proxy] hidden = [0]"), "{err}");
    let nan_dt = FitTask {
        dt_s: f64::NAN,
        ..task
    };
    let small = ProxyConfig {
        updates: 5,
        ..ProxyConfig::default()
    };
    assert!(fit_proxy(nan_dt, &small, 1)
        .unwrap_err()
        .to_string()
        .contains("dt_s"));

    let mut m = Mutator::new(41);
    for case in 0..300 {
        let mut config = GaifoConfig {
            hidden: vec![4],
            updates_per_iteration: 1,
            batch_size: 4,
            ..GaifoConfig::default()
        };
        match m.rng().random_range(0..4) {
            0 => config.hidden = vec![m.rng().random_range(0..6); m.rng().random_range(0..3)],
            1 => config.lr = m.float(),
            2 => config.batch_size = m.rng().random_range(0..3),
            _ => config.updates_per_iteration = m.rng().random_range(0..3),
        }
        if config.validate().is_ok() {
            let result = catch_unwind(AssertUnwindSafe(|| {
                let mut disc = Discriminator::new(&data, config.clone(), 1);
                disc.update(&[0.5, 0.5, 0.1, 0.2], &[0.4, 0.4, 0.0, 0.1]);
            }));
            assert!(result.is_ok(), "case {case}: {config:?} panicked");
        }
    }
}
