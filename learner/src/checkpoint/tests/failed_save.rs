//! A save that fails, however it fails, leaves the checkpoint already there intact.

use llpm_nn::TensorFileError;

use super::fixtures::*;
use crate::checkpoint::{load_checkpoint, save_checkpoint, CheckpointError};
use crate::ppo::Ppo;

#[test]
fn a_failed_save_leaves_the_existing_checkpoint_intact() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("latest.safetensors");
    let mut ppo = Ppo::new(OBS, CONT, config(), 4);
    save_checkpoint(&path, &ppo, None, r#"{"iteration": 0}"#).unwrap();
    let original = std::fs::read(&path).unwrap();
    iterate(&mut ppo, None, 0..1);
    let intact = || {
        assert_eq!(std::fs::read(&path).unwrap(), original);
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with('.'))
            .collect();
        assert!(names.is_empty(), "temporary files left behind: {names:?}");
    };

    // Invalid metadata: nothing is written.
    let err = save_checkpoint(&path, &ppo, None, "{not json").unwrap_err();
    assert!(matches!(err, CheckpointError::MetaJson { .. }), "{err}");
    intact();

    // A missing directory: an I/O error naming the checkpoint, nothing created.
    let missing = dir.path().join("no/such/dir/latest.safetensors");
    let err = save_checkpoint(&missing, &ppo, None, "{}").unwrap_err();
    assert!(
        matches!(err, CheckpointError::File(TensorFileError::Io { .. })),
        "{err}"
    );
    assert!(
        err.to_string().contains(&missing.display().to_string()),
        "{err}"
    );
    assert!(!dir.path().join("no").exists());
    intact();

    // The rename fails (the final name is a directory): the temporary file is removed.
    let blocked = dir.path().join("blocked.safetensors");
    std::fs::create_dir(&blocked).unwrap();
    std::fs::write(blocked.join("keep"), b"x").unwrap();
    let err = save_checkpoint(&blocked, &ppo, None, "{}").unwrap_err();
    assert!(err.to_string().contains("renaming"), "{err}");
    intact();

    // The temporary file cannot be created beside an existing checkpoint (as root too, unlike
    // a read-only directory): its name, the checkpoint's plus a prefix and suffix, exceeds
    // the 255 bytes a file name may have. The save fails; the checkpoint is unchanged.
    let long = dir.path().join(format!("{}.safetensors", "c".repeat(240)));
    std::fs::write(&long, &original).unwrap();
    let err = save_checkpoint(&long, &ppo, None, "{}").unwrap_err();
    assert!(
        matches!(err, CheckpointError::File(TensorFileError::Io { .. })),
        "{err}"
    );
    assert!(err.to_string().contains("temporary file"), "{err}");
    assert!(
        std::fs::read(&long).unwrap() == original,
        "the failed save changed the checkpoint"
    );
    std::fs::remove_file(&long).unwrap();
    intact();

    // A path under a regular file (as root too): an I/O error, the file untouched.
    let regular = dir.path().join("regular");
    std::fs::write(&regular, b"x").unwrap();
    let under = regular.join("latest.safetensors");
    let err = save_checkpoint(&under, &ppo, None, "{}").unwrap_err();
    assert!(
        matches!(err, CheckpointError::File(TensorFileError::Io { .. })),
        "{err}"
    );
    assert!(
        err.to_string().contains(&under.display().to_string()),
        "{err}"
    );
    assert_eq!(std::fs::read(&regular).unwrap(), b"x");
    std::fs::remove_file(&regular).unwrap();
    intact();

    // A save that crashed mid-way leaves only a temporary file, which loading ignores.
    let stale = dir.path().join(".latest.safetensors.tmp-1-0");
    std::fs::write(&stale, &original[..original.len() / 2]).unwrap();
    let back = load_checkpoint(&path, OBS, CONT, config(), None).unwrap();
    assert_eq!(back.meta_json, r#"{"iteration": 0}"#);
    assert_eq!(back.ppo.updates(), 0);
    std::fs::remove_file(&stale).unwrap();

    // And a successful save replaces the checkpoint.
    save_checkpoint(&path, &ppo, None, r#"{"iteration": 1}"#).unwrap();
    let back = load_checkpoint(&path, OBS, CONT, config(), None).unwrap();
    assert_eq!(back.ppo.updates(), 1);
    assert_eq!(state_bytes(&back.ppo, None), state_bytes(&ppo, None));
}
