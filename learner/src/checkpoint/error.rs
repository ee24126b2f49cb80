//! [`CheckpointError`]: what can go wrong writing or reading a checkpoint.

use std::path::PathBuf;

use llpm_nn::TensorFileError;

/// A checkpoint could not be written or read; every message names the checkpoint file and
/// the tensor or metadata entry at fault.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// The file could not be read or written, or it is not a safetensors file holding the
    /// tensors and entries of the learner asked for (truncated, garbage, non-f32 tensors, a
    /// missing or misshapen tensor, a missing or malformed metadata entry). A file read is
    /// named `checkpoint {path}` in the message, which also names the entry.
    #[error(transparent)]
    File(#[from] TensorFileError),
    /// The file's contents do not match the checksum stored in it.
    #[error("checkpoint {}: corrupted: the contents do not match the stored checksum", path.display())]
    Checksum {
        /// The checkpoint.
        path: PathBuf,
    },
    /// The checkpoint was written for another shape of learner than the one asked for.
    #[error(
        "checkpoint {}: `{key}` is {found} in the checkpoint, but {expected} was asked for",
        path.display()
    )]
    Mismatch {
        /// The checkpoint.
        path: PathBuf,
        /// The metadata key describing the shape (`ppo.obs_dim`, `ppo.hidden`, ...).
        key: String,
        /// The value in the checkpoint.
        found: String,
        /// The value asked for.
        expected: String,
    },
    /// The learner (or discriminator) asked for cannot be built: its configuration does not
    /// validate ([`PpoConfig::validate`](crate::PpoConfig::validate),
    /// [`GaifoConfig::validate`](llpm_proxy::GaifoConfig::validate)), or its observation or
    /// action width is 0 or above [`llpm_nn::MAX_LAYER_WIDTH`].
    #[error("checkpoint {}: the learner asked for is invalid: {reason}", path.display())]
    Invalid {
        /// The checkpoint.
        path: PathBuf,
        /// The configuration error, or the width out of range.
        reason: String,
    },
    /// A discriminator was asked for, but the checkpoint holds none.
    #[error("checkpoint {}: holds no discriminator state, but one was asked for", path.display())]
    NoDiscriminator {
        /// The checkpoint.
        path: PathBuf,
    },
    /// The caller's metadata is not valid JSON.
    #[error("checkpoint {}: the metadata is not valid JSON: {reason}", path.display())]
    MetaJson {
        /// The checkpoint.
        path: PathBuf,
        /// What the JSON parser reported.
        reason: String,
    },
}
