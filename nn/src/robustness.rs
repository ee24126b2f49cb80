//! Robustness of llpm-nn's decoders: thousands of seeded mutations of valid encodings
//! (bytes, metadata, tensors) give `Ok` or `Err`, never a panic; and whatever a decoder
//! accepts can be used without a panic.

use std::panic::{catch_unwind, AssertUnwindSafe};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::mutation::Mutator;
use crate::{
    Activation, Adam, AdamConfig, Policy, PolicyAction, RunningNorm, StateReader, StateWriter,
    TensorFile,
};

const CASES: usize = 3000;

fn policies() -> [Policy; 2] {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut cont = Policy::new(
        3,
        PolicyAction::Continuous { act_dim: 2 },
        &[8, 8],
        Activation::Tanh,
        &mut rng,
    );
    cont.obs_norm.update(&[1.0, 2.0, 3.0, -1.0, 0.5, 4.0]);
    let disc = Policy::new(
        4,
        PolicyAction::Discrete { n: 3 },
        &[6],
        Activation::Relu,
        &mut rng,
    );
    [cont, disc]
}

/// Reads a policy from `file` and acts with it (sampled and mode) if it is accepted.
fn read_and_act(file: &TensorFile) -> bool {
    let Ok(policy) = Policy::read_from(file) else {
        return false;
    };
    let d = policy.obs_dim();
    let obs: Vec<f32> = (0..5 * d).map(|k| (k as f32 * 1.3).cos() * 50.0).collect();
    let w = policy.action.wire_dim();
    let (mut a, mut l) = (vec![0.0; 5 * w], vec![0.0; 5]);
    let mut scratch = policy.scratch(5);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    policy.act_into(&obs, &mut scratch, Some(&mut rng), &mut a, &mut l);
    policy.act_into(&obs, &mut scratch, None::<&mut ChaCha8Rng>, &mut a, &mut l);
    true
}

/// Runs `f` on `count` mutations; a panic fails the test naming the case.
fn never_panics(count: usize, mut f: impl FnMut(usize)) {
    for case in 0..count {
        if catch_unwind(AssertUnwindSafe(|| f(case))).is_err() {
            panic!("case {case} panicked");
        }
    }
}

#[test]
fn mutated_policy_bytes_never_panic_the_decoders_or_the_policy() {
    let mut m = Mutator::new(1);
    let mut accepted = 0;
    for policy in policies() {
        let mut file = TensorFile::new();
        policy.write_to(&mut file).unwrap();
        let bytes = file.to_bytes().unwrap();
        never_panics(CASES, |_| {
            let mutated = m.bytes(&bytes);
            if let Ok(file) = TensorFile::from_bytes(&mutated, "mutated") {
                let _ = file.mlp("");
                accepted += usize::from(read_and_act(&file));
            }
        });
    }
    assert!(
        accepted > 0,
        "no mutation was accepted: the test reaches no decoder"
    );
}

#[test]
fn mutated_policy_entries_never_panic_the_reader_or_the_policy() {
    let mut m = Mutator::new(2);
    let mut accepted = 0;
    for policy in policies() {
        let mut file = TensorFile::new();
        policy.write_to(&mut file).unwrap();
        never_panics(CASES, |_| {
            let mut mutated = m.tensor_file(&file);
            if m.rng().random_bool(0.3) {
                mutated = m.tensor_file(&mutated);
            }
            accepted += usize::from(read_and_act(&mutated));
        });
    }
    assert!(accepted > 100, "{accepted}");
}

#[test]
fn mutated_training_state_never_panics_the_state_reader() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut adam = Adam::new(AdamConfig::default(), 4);
    adam.step(&mut [0.0; 4], &[0.1, 0.2, -0.3, 0.4]);
    let mut norm = RunningNorm::new(2);
    norm.update(&[1.0, 2.0, 4.0, -1.0]);
    let mut file = TensorFile::new();
    let mut w = StateWriter::new(&mut file, "s.");
    w.vector("params", &[1.0, 2.0, 3.0, 4.0]).unwrap();
    w.scalar("clip", 10.0).unwrap();
    w.adam("adam", &adam).unwrap();
    let _: [u64; 3] = rng.random();
    w.rng("rng", &rng);
    w.running_norm("norm", &norm);
    w.number("updates", 7u64);
    let mut m = Mutator::new(4);
    never_panics(CASES, |_| {
        let mutated = m.tensor_file(&file);
        let r = StateReader::new(&mutated, "s.");
        let _ = r.vector("params", 4);
        let _ = r.finite_vector("params", 4);
        let _ = r.scalar("clip");
        let _ = r.number::<u64>("updates");
        if let Ok(mut a) = r.adam("adam", &adam) {
            a.step(&mut [0.0; 4], &[1.0; 4]);
        }
        if let Ok(mut rng) = r.rng("rng") {
            let _: u64 = rng.random();
        }
        if let Ok(mut n) = r.running_norm("norm", 2) {
            n.update(&[1.0, 1.0]);
            let mut out = [0.0; 2];
            n.normalize_into(&[3.0, -3.0], &mut out, 5.0);
        }
    });
}
