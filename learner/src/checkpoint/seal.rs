//! The checksum that seals a checkpoint: SHA-256 over its tensors and metadata.

use llpm_nn::TensorFile;
use sha2::{Digest, Sha256};

use super::CHECKSUM_KEY;

/// Sets the checksum entry of `file` to the checksum of its other contents.
pub(super) fn seal(file: &mut TensorFile) {
    let sum = checksum(file);
    file.set_metadata(CHECKSUM_KEY, &sum);
}

/// SHA-256, in hex, of every tensor (name, shape, values) and every metadata entry but the
/// checksum itself, in name order.
pub(super) fn checksum(file: &TensorFile) -> String {
    let mut h = Sha256::new();
    let mut put = |bytes: &[u8]| {
        h.update((bytes.len() as u64).to_le_bytes());
        h.update(bytes);
    };
    for name in file.names() {
        put(name.as_bytes());
        if let Ok(t) = file.tensor(name) {
            let shape: Vec<u8> = t
                .shape
                .iter()
                .flat_map(|&n| (n as u64).to_le_bytes())
                .collect();
            put(&shape);
            let data: Vec<u8> = t.data.iter().flat_map(|v| v.to_le_bytes()).collect();
            put(&data);
        }
    }
    for (key, value) in file.metadata_map() {
        if key != CHECKSUM_KEY {
            put(key.as_bytes());
            put(value.as_bytes());
        }
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}
