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

    // A read-only directory (only effective when not running as root).
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let perms = |mode| {
            std::fs::set_permissions(dir.path(), std::fs::Permissions::from_mode(mode)).unwrap()
        };
        perms(0o555);
        let probe = dir.path().join("probe");
        if std::fs::write(&probe, b"").is_ok() {
            std::fs::remove_file(&probe).unwrap();
            eprintln!("running as root: the read-only directory case is not checkable");
        } else {
            let err = save_checkpoint(&path, &ppo, None, "{}").unwrap_err();
            assert!(
                matches!(err, CheckpointError::File(TensorFileError::Io { .. })),
                "{err}"
            );
        }
        perms(0o755);
        intact();
    }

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
