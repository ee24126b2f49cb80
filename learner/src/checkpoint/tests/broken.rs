//! Truncated, corrupted, misshapen or foreign files are errors naming the file and entry.

use std::path::Path;

use llpm_nn::{PolicyAction, TensorFile, TensorFileError};
use llpm_proxy::{Discriminator, GaifoConfig};

use super::fixtures::*;
use crate::checkpoint::seal::seal;
use crate::checkpoint::{load_checkpoint, save_checkpoint, CheckpointError, DiscriminatorSpec};
use crate::config::PpoConfig;
use crate::ppo::Ppo;

/// A copy of the checkpoint at `path` with `edit` applied to its tensors (name, shape,
/// data; `None` drops the tensor) and metadata, resealed so that the checksum passes.
fn rewrite(
    path: &Path,
    out: &Path,
    edit: impl Fn(&str, &[usize], &[f32]) -> Option<(Vec<usize>, Vec<f32>)>,
    meta: &[(&str, &str)],
) {
    let src = TensorFile::open(path).unwrap();
    let mut file = TensorFile::new();
    for name in src.names() {
        let t = src.tensor(name).unwrap();
        if let Some((shape, data)) = edit(name, &t.shape, &t.data) {
            file.insert(name, shape, data).unwrap();
        }
    }
    for (k, v) in src.metadata_map() {
        file.set_metadata(k, v);
    }
    for (k, v) in meta {
        file.set_metadata(k, v);
    }
    seal(&mut file);
    file.save(out).unwrap();
}

fn keep(_: &str, shape: &[usize], data: &[f32]) -> Option<(Vec<usize>, Vec<f32>)> {
    Some((shape.to_vec(), data.to_vec()))
}

#[test]
fn corrupted_truncated_and_misshapen_checkpoints_are_errors_naming_file_and_entry() {
    let dir = tempfile::tempdir().unwrap();
    let data = expert();
    let mut ppo = Ppo::new(OBS, CONT, config(), 1);
    let mut disc = Discriminator::new(&data, gaifo_config(), 2);
    iterate(&mut ppo, Some(&mut disc), 0..1);
    let good = dir.path().join("good.safetensors");
    save_checkpoint(&good, &ppo, Some(&disc), "{}").unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let bad = dir.path().join("bad.safetensors");
    let load = |disc_config: Option<GaifoConfig>| {
        let spec = disc_config.map(|config| DiscriminatorSpec {
            dataset: &data,
            config,
        });
        load_checkpoint(&bad, OBS, CONT, config(), spec)
    };
    let bad_name = bad.display().to_string();
    let check = |err: CheckpointError, needle: &str| {
        let msg = err.to_string();
        assert!(
            msg.contains(&format!("checkpoint {bad_name}")) && msg.contains(needle),
            "{needle}: {msg}"
        );
        err
    };

    // Truncated anywhere: a format error.
    for cut in [0, 7, 20, bytes.len() / 2, bytes.len() - 1] {
        std::fs::write(&bad, &bytes[..cut]).unwrap();
        let err = check(load(Some(gaifo_config())).unwrap_err(), "");
        assert!(
            matches!(err, CheckpointError::File(TensorFileError::Format { .. })),
            "{err}"
        );
    }
    // Any flipped byte, in the header or in the data: an error, never a panic.
    for pos in (0..bytes.len()).step_by(53).chain([bytes.len() - 1]) {
        let mut corrupt = bytes.clone();
        corrupt[pos] ^= 0xff;
        std::fs::write(&bad, &corrupt).unwrap();
        check(load(Some(gaifo_config())).unwrap_err(), "");
    }
    // A flipped value in the tensor data is caught by the checksum.
    let mut corrupt = bytes.clone();
    let last = corrupt.len() - 2;
    corrupt[last] ^= 0x01;
    std::fs::write(&bad, &corrupt).unwrap();
    let err = check(load(None).unwrap_err(), "checksum");
    assert!(matches!(err, CheckpointError::Checksum { .. }));

    // A misshapen tensor, with a valid checksum.
    rewrite(
        &good,
        &bad,
        |name, shape, data| {
            if name == "ppo.critic.params" {
                Some((vec![data.len() - 1], data[1..].to_vec()))
            } else {
                keep(name, shape, data)
            }
        },
        &[],
    );
    let n = ppo.critic.num_params();
    let err = check(
        load(None).unwrap_err(),
        &format!(
            "tensor `ppo.critic.params` has shape [{}], expected [{n}]",
            n - 1
        ),
    );
    assert!(matches!(
        err,
        CheckpointError::File(TensorFileError::Shape { .. })
    ));
    // A missing tensor, of the learner or of the discriminator.
    for missing in ["ppo.adam_critic.v", "disc.adam.m"] {
        rewrite(
            &good,
            &bad,
            |name, shape, data| (name != missing).then(|| keep(name, shape, data)).flatten(),
            &[],
        );
        check(
            load(Some(gaifo_config())).unwrap_err(),
            &format!("tensor `{missing}` is missing"),
        );
    }
    // Malformed metadata.
    for key in [
        "ppo.rng.word_pos",
        "ppo.obs_norm.mean",
        "ppo.adam_actor.t",
        "disc.rng.seed",
    ] {
        rewrite(&good, &bad, keep, &[(key, "x")]);
        let err = check(load(Some(gaifo_config())).unwrap_err(), &format!("`{key}`"));
        assert!(
            matches!(err, CheckpointError::File(TensorFileError::Metadata { .. })),
            "{err}"
        );
    }

    // A learner of another shape than the checkpoint's.
    std::fs::copy(&good, &bad).unwrap();
    let shapes = [
        (
            4,
            CONT,
            vec![16, 16],
            "`ppo.obs_dim` is 3 in the checkpoint, but 4",
        ),
        (
            OBS,
            PolicyAction::Discrete { n: 2 },
            vec![16, 16],
            "`ppo.action` is continuous:2 in the checkpoint, but discrete:2",
        ),
        (
            OBS,
            CONT,
            vec![16, 17],
            "`ppo.hidden` is [16, 16] in the checkpoint, but [16, 17]",
        ),
    ];
    for (obs_dim, action, hidden, needle) in shapes {
        let config = PpoConfig { hidden, ..config() };
        let err = load_checkpoint(&bad, obs_dim, action, config, None).unwrap_err();
        assert!(matches!(err, CheckpointError::Mismatch { .. }), "{err}");
        check(err, needle);
    }
    let err = load(Some(GaifoConfig {
        hidden: vec![8],
        ..gaifo_config()
    }))
    .unwrap_err();
    check(err, "`disc.hidden`");
    assert!(load(Some(gaifo_config())).is_ok());

    // Not a checkpoint, or no file at all.
    ppo.policy.save(&bad, &[]).unwrap();
    check(load(None).unwrap_err(), "`llpm.kind`");
    std::fs::remove_file(&bad).unwrap();
    let err = load(None).unwrap_err();
    assert!(
        err.to_string().contains(&bad_name) && err.to_string().contains("reading the checkpoint"),
        "{err}"
    );
    assert!(matches!(
        err,
        CheckpointError::File(TensorFileError::Io { .. })
    ));
}
