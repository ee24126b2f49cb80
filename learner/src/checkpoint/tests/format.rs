//! The file format stays: checkpoints written before the state code moved to llpm-nn
//! (format version 1, `v1-*.safetensors` beside this file) load, and save back to the
//! same bytes.

use std::path::Path;

use llpm_nn::PolicyAction;

use super::fixtures::*;
use crate::checkpoint::save::checkpoint_file;
use crate::checkpoint::{load_checkpoint, DiscriminatorSpec};

#[test]
fn version_1_checkpoints_load_and_save_back_to_the_same_bytes() {
    let data = expert();
    let cases = [
        ("v1-gaifo.safetensors", CONT, true),
        (
            "v1-discrete.safetensors",
            PolicyAction::Discrete { n: 3 },
            false,
        ),
    ];
    for (name, action, with_disc) in cases {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("src/checkpoint/tests")
            .join(name);
        let spec = with_disc.then(|| DiscriminatorSpec {
            dataset: &data,
            config: gaifo_config(),
        });
        let loaded = load_checkpoint(&path, OBS, action, config(), spec).unwrap();
        assert_eq!(loaded.meta_json, r#"{"iteration": 2}"#);
        assert_eq!(loaded.ppo.updates(), SAVE_AT);
        assert_eq!(loaded.disc.is_some(), with_disc);
        let again = checkpoint_file(&loaded.ppo, loaded.disc.as_ref(), &loaded.meta_json)
            .unwrap()
            .to_bytes()
            .unwrap();
        assert!(again == std::fs::read(&path).unwrap(), "{name} changed");
    }
}
