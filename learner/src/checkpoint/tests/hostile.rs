//! Hostile checkpoints: anyone can recompute the checksum, so a checkpoint whose contents
//! are out of range must still be an error naming the entry, never a panic or an absurd
//! allocation; and thousands of seeded mutations (resealed) give `Ok` or `Err`, never a panic.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use llpm_nn::mutation::Mutator;
use llpm_nn::{PolicyAction, TensorFile};
use llpm_proxy::{Discriminator, GaifoConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::fixtures::*;
use crate::checkpoint::load::{parse_checkpoint, LoadAs};
use crate::checkpoint::save::checkpoint_file;
use crate::checkpoint::seal::seal;
use crate::checkpoint::{Checkpoint, CheckpointError, DiscriminatorSpec};
use crate::config::PpoConfig;
use crate::ppo::Ppo;
use llpm_transport::RolloutBatch;

const PATH: &str = "hostile.safetensors";

/// A learner and discriminator one iteration in, and their checkpoint.
fn saved() -> TensorFile {
    let data = expert();
    let mut ppo = Ppo::new(OBS, CONT, config(), 1);
    let mut disc = Discriminator::new(&data, gaifo_config(), 2);
    iterate(&mut ppo, Some(&mut disc), 0..1);
    checkpoint_file(&ppo, Some(&disc), "{}").unwrap()
}

/// Loads `file` (resealed, so the checksum passes) for the fixtures' learner shape.
fn load(file: &TensorFile, disc: Option<GaifoConfig>) -> Result<Checkpoint, CheckpointError> {
    load_as(file, OBS, CONT, config(), disc)
}

fn load_as(
    file: &TensorFile,
    obs_dim: usize,
    action: PolicyAction,
    config: PpoConfig,
    disc: Option<GaifoConfig>,
) -> Result<Checkpoint, CheckpointError> {
    let mut sealed = file.clone();
    seal(&mut sealed);
    let data = expert();
    let spec = disc.map(|config| DiscriminatorSpec {
        dataset: &data,
        config,
    });
    let bytes = sealed.to_bytes().unwrap();
    let want = LoadAs {
        obs_dim,
        action,
        config,
        disc: spec,
    };
    parse_checkpoint(&bytes, Path::new(PATH), want)
}

/// Acts with the loaded policy and runs one more iteration: what a resumed run does. A
/// rollout that the transport's check refuses (a huge but finite policy can act with
/// infinite values) is not learnt from, as the learner would drop it.
fn resume(mut ck: Checkpoint) {
    let (s, n) = transitions(9);
    if let Some(d) = &mut ck.disc {
        d.update(&s, &n);
    }
    let expect = expect(&ck.ppo.policy);
    let (header, body) = rollout(&ck.ppo, 7);
    if let Ok(batch) = RolloutBatch::parse(header, &body, &expect) {
        let zeros = vec![0.0; batch.layout().steps * batch.layout().envs];
        ck.ppo.update(&[batch], 0, &zeros, 0.5);
    }
}

/// `file` with tensor `name`'s entry 0 set to `x`.
fn with_value(file: &TensorFile, name: &str, x: f32) -> TensorFile {
    let mut out = TensorFile::new();
    for n in file.names() {
        let t = file.tensor(n).unwrap();
        let mut data = t.data.clone();
        if n == name {
            data[0] = x;
        }
        out.insert(n, t.shape.clone(), data).unwrap();
    }
    for (k, v) in file.metadata_map() {
        out.set_metadata(k, v);
    }
    out
}

fn expect_error(file: &TensorFile, needle: &str) {
    let result = catch_unwind(AssertUnwindSafe(|| {
        load(file, Some(gaifo_config())).map(resume)
    }));
    match result {
        Ok(Err(err)) => {
            let msg = err.to_string();
            assert!(
                msg.contains(PATH) && msg.contains(needle),
                "{needle}: {msg}"
            );
        }
        Ok(Ok(())) => panic!("{needle}: accepted"),
        Err(_) => panic!("{needle}: panicked"),
    }
}

#[test]
fn out_of_range_state_that_passes_the_checksum_is_an_error_naming_the_entry() {
    let good = saved();
    assert!(load(&good, Some(gaifo_config())).is_ok());
    let metadata = [
        (
            "ppo.rng.word_pos",
            "340282366920938463463374607431768211455",
        ),
        ("ppo.adam_actor.t", "18446744073709551615"),
        ("ppo.adam_critic.t", "18446744073709551615"),
        ("ppo.updates", "18446744073709551615"),
        ("ppo.obs_norm.count", "18446744073709551615"),
        ("ppo.obs_norm.m2", "bff0000000000000 0 0"),
        ("ppo.obs_norm.epsilon", "7ff8000000000000"),
        ("disc.adam.t", "18446744073709551615"),
        (
            "disc.rng.word_pos",
            "340282366920938463463374607431768211455",
        ),
    ];
    for (key, value) in metadata {
        let mut file = good.clone();
        file.set_metadata(key, value);
        expect_error(&file, key);
    }
    let tensors = [
        ("ppo.obs_clip", -1.0),
        ("ppo.obs_clip", f32::NAN),
        ("ppo.actor.params", f32::NAN),
        ("ppo.critic.params", f32::INFINITY),
        ("ppo.log_std", 1e4),
        ("ppo.log_std", f32::NAN),
        ("ppo.adam_actor.v", -1.0),
        ("ppo.adam_log_std.m", f32::NAN),
        ("disc.params", f32::NAN),
        ("disc.obs_inv_std", f32::INFINITY),
    ];
    for (name, x) in tensors {
        expect_error(&with_value(&good, name, x), name);
    }
}

#[test]
fn a_learner_asked_for_of_impossible_shape_is_an_error_not_a_panic() {
    let good = saved();
    let cases = [
        (0, CONT, config(), "obs_dim"),
        (
            OBS,
            PolicyAction::Continuous { act_dim: 0 },
            config(),
            "action",
        ),
        (
            OBS,
            PolicyAction::Discrete { n: 1 << 40 },
            config(),
            "action",
        ),
        (
            OBS,
            CONT,
            PpoConfig {
                hidden: vec![0],
                ..config()
            },
            "[ppo] hidden = [0]",
        ),
        (
            OBS,
            CONT,
            PpoConfig {
                minibatch_size: 0,
                ..config()
            },
            "minibatch_size",
        ),
    ];
    for (obs_dim, action, config, needle) in cases {
        // A checkpoint claiming exactly the shape asked for.
        let mut file = good.clone();
        file.set_metadata("ppo.obs_dim", &obs_dim.to_string());
        file.set_metadata("ppo.action", &action.to_text());
        file.set_metadata("ppo.hidden", &format!("{:?}", config.hidden));
        let result = catch_unwind(AssertUnwindSafe(|| {
            load_as(&file, obs_dim, action, config, None).map(|_| ())
        }));
        let err = result.expect("no panic").unwrap_err().to_string();
        assert!(err.contains(needle), "{needle}: {err}");
    }
    let gaifo = GaifoConfig {
        hidden: vec![0],
        ..gaifo_config()
    };
    let result = catch_unwind(AssertUnwindSafe(|| load(&good, Some(gaifo)).map(|_| ())));
    let err = result.expect("no panic").unwrap_err().to_string();
    assert!(err.contains("[gaifo] hidden = [0]"), "{err}");
}

#[test]
fn mutated_checkpoints_never_panic_the_loader_or_the_resumed_learner() {
    let good = saved();
    let mut m = Mutator::new(51);
    let mut rng = ChaCha8Rng::seed_from_u64(52);
    let mut accepted = 0;
    for case in 0..2000 {
        let mut file = m.tensor_file(&good);
        if case % 4 == 0 {
            file = m.tensor_file(&file);
        }
        let with_disc = rand::Rng::random_bool(&mut rng, 0.5);
        let result = catch_unwind(AssertUnwindSafe(|| {
            let ck = load(&file, with_disc.then(gaifo_config))?;
            // Resuming is slower than loading: every 20th accepted case runs an iteration.
            if accepted % 20 == 0 {
                resume(ck);
            }
            Ok::<_, CheckpointError>(())
        }));
        match result {
            Ok(r) => accepted += usize::from(r.is_ok()),
            Err(_) => panic!("case {case} panicked"),
        }
    }
    assert!(accepted > 100, "{accepted}");
}
