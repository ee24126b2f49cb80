//! Policy tests: files round-trip bit-exactly, and hostile files are errors, never panics.

use super::*;
use crate::activation::Activation;
use crate::error::TensorFileError;
use crate::tensor_file::TensorFile;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn policies() -> Vec<Policy> {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut cont = Policy::new(
        4,
        PolicyAction::Continuous { act_dim: 2 },
        &[16, 16],
        Activation::Tanh,
        &mut rng,
    );
    cont.log_std = vec![-0.5, 0.25];
    cont.obs_norm
        .update(&[1.0, 2.0, 3.0, 4.0, -1.0, 0.0, 1.0, 9.0]);
    let disc = Policy::new(
        6,
        PolicyAction::Discrete { n: 3 },
        &[8],
        Activation::Relu,
        &mut rng,
    );
    vec![cont, disc]
}

#[test]
fn save_then_load_is_bit_exact_and_acts_the_same() {
    let dir = tempfile::tempdir().unwrap();
    for (i, policy) in policies().into_iter().enumerate() {
        let path = dir.path().join(format!("p{i}.safetensors"));
        policy.save(&path, &[("llpm.env", "test")]).unwrap();
        let (back, file) = Policy::load(&path).unwrap();
        assert_eq!(back.net, policy.net);
        assert_eq!(back.log_std, policy.log_std);
        assert_eq!(file.metadata("llpm.env"), Some("test"));
        let d = policy.obs_dim();
        let obs: Vec<f32> = (0..3 * d).map(|k| (k as f32 * 0.7).cos() * 3.0).collect();
        let w = policy.action.wire_dim();
        let (mut a1, mut a2) = (vec![0.0; 3 * w], vec![0.0; 3 * w]);
        let (mut l1, mut l2) = (vec![0.0; 3], vec![0.0; 3]);
        let none: Option<&mut ChaCha8Rng> = None;
        policy.act_into(&obs, &mut policy.scratch(3), none, &mut a1, &mut l1);
        let none: Option<&mut ChaCha8Rng> = None;
        back.act_into(&obs, &mut back.scratch(3), none, &mut a2, &mut l2);
        assert_eq!(a1, a2);
        // The normaliser travels exactly (f64 metadata), so the log-probabilities match
        // bit for bit, not just closely.
        assert_eq!(back.obs_norm.count(), policy.obs_norm.count());
        assert_eq!(back.obs_norm.mean(), policy.obs_norm.mean());
        assert_eq!(back.obs_norm.m2(), policy.obs_norm.m2());
        assert_eq!(l1, l2);
    }
}

#[test]
fn a_file_without_the_exact_statistics_falls_back_to_the_f32_tensors() {
    let policy = &policies()[0];
    let mut file = TensorFile::new();
    policy.write_to(&mut file).unwrap();
    let mut plain = TensorFile::new();
    for name in file.names() {
        let t = file.tensor(name).unwrap();
        plain.insert(name, t.shape.clone(), t.data.clone()).unwrap();
    }
    for (k, v) in file.metadata_map() {
        if !k.ends_with("_f64") {
            plain.set_metadata(k, v);
        }
    }
    let back = Policy::read_from(&plain).unwrap();
    assert_eq!(back.obs_norm.count(), policy.obs_norm.count());
    for (a, b) in back.obs_norm.mean().iter().zip(policy.obs_norm.mean()) {
        assert!((a - b).abs() < 1e-6, "{a} {b}");
    }
    file.set_metadata("llpm.obs_m2_f64", "1,2");
    let err = Policy::read_from(&file).unwrap_err().to_string();
    assert!(
        err.contains("llpm.obs_m2_f64") && err.contains("expected 4"),
        "{err}"
    );
}

#[test]
fn a_non_policy_file_is_a_named_error() {
    let mut file = TensorFile::new();
    file.set_metadata("llpm.kind", "proxy");
    let err = Policy::read_from(&file).unwrap_err().to_string();
    assert!(err.contains("llpm.kind"), "{err}");
    let mut file = TensorFile::new();
    policies()[1].write_to(&mut file).unwrap();
    file.set_metadata("llpm.action", "discrete:4");
    let err = Policy::read_from(&file).unwrap_err().to_string();
    assert!(err.contains("needs 4 network outputs"), "{err}");
}

#[test]
fn sampled_discrete_actions_are_valid_indices() {
    let policy = &policies()[1];
    let obs = vec![0.5f32; 6 * 50];
    let (mut a, mut l) = (vec![0.0; 50], vec![0.0; 50]);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    policy.act_into(
        &obs,
        &mut policy.scratch(50),
        Some(&mut rng),
        &mut a,
        &mut l,
    );
    assert!(a.iter().all(|&x| x == 0.0 || x == 1.0 || x == 2.0));
    assert!(l.iter().all(|&x| x <= 0.0 && x > -5.0));
}

/// The file of `policy` with metadata `key` set to `value`.
fn file_with(policy: &Policy, key: &str, value: &str) -> TensorFile {
    let mut file = TensorFile::new();
    policy.write_to(&mut file).unwrap();
    file.set_metadata(key, value);
    file
}

/// Reads `file` and, if that succeeds, samples and takes the mode on a batch.
fn read_and_act(file: &TensorFile) -> Result<(), TensorFileError> {
    let policy = Policy::read_from(file)?;
    let d = policy.obs_dim();
    let obs: Vec<f32> = (0..4 * d).map(|k| (k as f32 * 0.9).sin() * 1e3).collect();
    let w = policy.action.wire_dim();
    let (mut a, mut l) = (vec![0.0; 4 * w], vec![0.0; 4]);
    let mut scratch = policy.scratch(4);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    policy.act_into(&obs, &mut scratch, Some(&mut rng), &mut a, &mut l);
    policy.act_into(&obs, &mut scratch, None::<&mut ChaCha8Rng>, &mut a, &mut l);
    Ok(())
}

#[test]
fn hostile_normaliser_and_action_metadata_are_errors_naming_the_key() {
    let cases = [
        ("llpm.obs_clip", "-1"),
        ("llpm.obs_clip", "NaN"),
        ("llpm.obs_clip", "inf"),
        ("llpm.obs_clip", "0"),
        ("llpm.obs_eps", "-1"),
        ("llpm.obs_eps", "NaN"),
        ("llpm.obs_eps", "0"),
        ("llpm.obs_count", "-5"),
        ("llpm.obs_count", "NaN"),
        ("llpm.obs_count", "1.5"),
        ("llpm.obs_mean_f64", "NaN,0,0,0"),
        ("llpm.obs_mean_f64", "inf,0,0,0"),
        ("llpm.obs_m2_f64", "-1,0,0,0"),
        ("llpm.obs_m2_f64", "1e309,0,0,0"),
        ("llpm.action", "continuous:18446744073709551616"),
        ("llpm.action", "continuous:4097"),
        ("llpm.action", "discrete:0"),
    ];
    let policy = &policies()[0];
    for (key, value) in cases {
        let file = file_with(policy, key, value);
        let result = std::panic::catch_unwind(|| read_and_act(&file));
        let err = match result {
            Ok(Err(e)) => e.to_string(),
            other => panic!("{key} = {value}: expected an error, got {other:?}"),
        };
        assert!(err.contains(key), "{key} = {value}: {err}");
    }
}

#[test]
fn non_finite_or_huge_tensors_are_errors_naming_the_tensor() {
    let cont = &policies()[0];
    let mut base = TensorFile::new();
    cont.write_to(&mut base).unwrap();
    // The f32 statistics are read when the exact f64 ones are absent.
    let mut plain = TensorFile::new();
    for name in base.names() {
        let t = base.tensor(name).unwrap();
        plain.insert(name, t.shape.clone(), t.data.clone()).unwrap();
    }
    for (k, v) in base.metadata_map() {
        if !k.ends_with("_f64") {
            plain.set_metadata(k, v);
        }
    }
    let cases = [
        ("log_std", f32::NAN),
        ("log_std", 1e4),
        ("log_std", -21.0),
        ("0.weight", f32::INFINITY),
        ("2.bias", f32::NAN),
        ("obs_mean", f32::NAN),
        ("obs_var", -1.0),
        ("obs_var", f32::INFINITY),
    ];
    for (name, value) in cases {
        let mut file = TensorFile::new();
        for n in plain.names() {
            let t = plain.tensor(n).unwrap();
            let mut data = t.data.clone();
            if n == name {
                data[0] = value;
            }
            file.insert(n, t.shape.clone(), data).unwrap();
        }
        for (k, v) in plain.metadata_map() {
            file.set_metadata(k, v);
        }
        let result = std::panic::catch_unwind(|| read_and_act(&file));
        let err = match result {
            Ok(Err(e)) => e.to_string(),
            other => panic!("{name}[0] = {value}: expected an error, got {other:?}"),
        };
        assert!(err.contains(&format!("`{name}`")), "{name}: {err}");
    }
}
