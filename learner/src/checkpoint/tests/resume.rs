//! A run saved and resumed makes the same updates, to the bit, as one never interrupted.

use llpm_nn::{PolicyAction, TensorFile};
use llpm_proxy::Discriminator;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::fixtures::*;
use crate::checkpoint::{load_checkpoint, save_checkpoint, CheckpointError, DiscriminatorSpec};
use crate::ppo::Ppo;

#[test]
fn a_resumed_ppo_run_is_bit_identical_to_an_uninterrupted_one() {
    let dir = tempfile::tempdir().unwrap();
    for action in [CONT, PolicyAction::Discrete { n: 3 }] {
        let mut straight = Ppo::new(OBS, action, config(), 7);
        let all = iterate(&mut straight, None, 0..K);

        let mut first = Ppo::new(OBS, action, config(), 7);
        let head = iterate(&mut first, None, 0..SAVE_AT);
        assert_eq!(stats_bits(&head), stats_bits(&all[..SAVE_AT as usize]));
        let path = dir.path().join("latest.safetensors");
        let meta = r#"{"iteration": 2, "env_steps": 256, "run_id": 1, "batch_seq": [3, 4]}"#;
        save_checkpoint(&path, &first, None, meta).unwrap();

        let loaded = load_checkpoint(&path, OBS, action, config(), None).unwrap();
        assert_eq!(loaded.meta_json, meta);
        assert!(loaded.disc.is_none());
        let mut resumed = loaded.ppo;
        assert_eq!(resumed.updates(), SAVE_AT);
        assert_eq!(state_bytes(&resumed, None), state_bytes(&first, None));
        drop(first);
        let tail = iterate(&mut resumed, None, SAVE_AT..K);
        assert_eq!(stats_bits(&tail), stats_bits(&all[SAVE_AT as usize..]));
        assert_eq!(params_bits(&resumed), params_bits(&straight));
        assert_eq!(state_bytes(&resumed, None), state_bytes(&straight, None));

        // The comparison can fail: without the saved RNG the shuffles, and so the
        // parameters, differ.
        let mut reseeded = load_checkpoint(&path, OBS, action, config(), None)
            .unwrap()
            .ppo;
        let mut state = reseeded.state();
        state.rng = ChaCha8Rng::seed_from_u64(7);
        reseeded.set_state(state);
        iterate(&mut reseeded, None, SAVE_AT..K);
        assert_ne!(params_bits(&reseeded), params_bits(&straight));
    }
}

#[test]
fn a_resumed_gaifo_run_is_bit_identical_to_an_uninterrupted_one() {
    let dir = tempfile::tempdir().unwrap();
    let data = expert();
    let spec = || DiscriminatorSpec {
        dataset: &data,
        config: gaifo_config(),
    };
    let mut ppo = Ppo::new(OBS, CONT, config(), 3);
    let mut disc = Discriminator::new(&data, gaifo_config(), 5);
    let all = iterate(&mut ppo, Some(&mut disc), 0..K);

    let mut ppo1 = Ppo::new(OBS, CONT, config(), 3);
    let mut disc1 = Discriminator::new(&data, gaifo_config(), 5);
    iterate(&mut ppo1, Some(&mut disc1), 0..SAVE_AT);
    let path = dir.path().join("ckpt.safetensors");
    save_checkpoint(&path, &ppo1, Some(&disc1), r#"{"iteration": 2}"#).unwrap();
    drop((ppo1, disc1));

    let loaded = load_checkpoint(&path, OBS, CONT, config(), Some(spec())).unwrap();
    let (mut ppo2, mut disc2) = (loaded.ppo, loaded.disc.unwrap());
    let tail = iterate(&mut ppo2, Some(&mut disc2), SAVE_AT..K);
    assert_eq!(stats_bits(&tail), stats_bits(&all[SAVE_AT as usize..]));
    assert_eq!(disc2.reward(), disc.reward());
    assert_eq!(
        state_bytes(&ppo2, Some(&disc2)),
        state_bytes(&ppo, Some(&disc))
    );

    // Without the discriminator's RNG position the minibatches, and so the network,
    // differ: the comparison above can fail.
    let loaded = load_checkpoint(&path, OBS, CONT, config(), Some(spec())).unwrap();
    let mut file = TensorFile::new();
    loaded.disc.unwrap().write_state(&mut file, "d.").unwrap();
    file.set_metadata("d.rng.word_pos", "0");
    let mut fresh = Discriminator::new(&data, gaifo_config(), 5);
    fresh.read_state(&file, "d.").unwrap();
    for k in SAVE_AT..K {
        let (s, n) = transitions(k);
        fresh.update(&s, &n);
    }
    assert_ne!(fresh.reward(), disc.reward());

    // A discriminator in the file is ignored when none is asked for; one asked for from
    // a checkpoint without one is an error.
    assert!(load_checkpoint(&path, OBS, CONT, config(), None)
        .unwrap()
        .disc
        .is_none());
    save_checkpoint(&path, &ppo2, None, "{}").unwrap();
    let err = load_checkpoint(&path, OBS, CONT, config(), Some(spec())).unwrap_err();
    assert!(
        matches!(err, CheckpointError::NoDiscriminator { .. }),
        "{err}"
    );
}
