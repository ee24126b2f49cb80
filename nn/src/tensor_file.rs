//! [`TensorFile`]: a safetensors file of named f32 tensors and string metadata, to and from
//! bytes (a weights message) or disk (written atomically). MLP naming is in `mlp_file.rs`.
//!
//! All tensors are little-endian `F32`; a file holding another dtype is rejected with a
//! [`TensorFileError::Dtype`] naming the tensor.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

use safetensors::tensor::{Dtype, SafeTensors, TensorView};

use crate::error::TensorFileError;
use crate::files::write_atomic;
use crate::limits::first_non_finite;

/// An f32 tensor: its shape and its values in row-major (C) order.
#[derive(Debug, Clone, PartialEq)]
pub struct Tensor {
    /// Size of each dimension (empty for a scalar).
    pub shape: Vec<usize>,
    /// `shape.iter().product()` values, row-major.
    pub data: Vec<f32>,
}

/// The contents of one safetensors file: named f32 tensors and string metadata.
///
/// Build one with [`TensorFile::insert_mlp`], [`TensorFile::insert`] and
/// [`TensorFile::set_metadata`], then [`save`](TensorFile::save) it (atomically) or turn it
/// into [`bytes`](TensorFile::to_bytes) for a weights message; read one back with
/// [`open`](TensorFile::open) or [`from_bytes`](TensorFile::from_bytes) and take out
/// [`mlp`](TensorFile::mlp)s and [`tensor`](TensorFile::tensor)s, whose errors name the file
/// and the tensor.
///
/// # Examples
/// ```
/// use llpm_nn::{Activation, Mlp, TensorFile};
/// let mlp = Mlp::new(&[4, 8, 2], &[Activation::Tanh, Activation::Identity]);
/// let mut file = TensorFile::new();
/// file.insert_mlp("", &mlp)?;
/// file.insert("log_std", vec![2], vec![-0.5, -0.5])?;
/// file.set_metadata("env", "car");
/// let bytes = file.to_bytes()?;
///
/// let back = TensorFile::from_bytes(&bytes, "weights message")?;
/// assert_eq!(back.mlp("")?, mlp);
/// assert_eq!(back.tensor_with_shape("log_std", &[2])?, &[-0.5, -0.5]);
/// assert_eq!(back.metadata("env"), Some("car"));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct TensorFile {
    pub(crate) source_name: String,
    tensors: BTreeMap<String, Tensor>,
    pub(crate) metadata: BTreeMap<String, String>,
}

impl Default for TensorFile {
    fn default() -> Self {
        Self::new()
    }
}

impl TensorFile {
    /// An empty file (named `"<memory>"` in errors until saved or read).
    pub fn new() -> Self {
        Self {
            source_name: "<memory>".to_string(),
            tensors: BTreeMap::new(),
            metadata: BTreeMap::new(),
        }
    }

    /// An empty file called `source_name` in error messages.
    pub(crate) fn with_source_name(source_name: &str) -> Self {
        Self {
            source_name: source_name.to_string(),
            ..Self::new()
        }
    }

    /// The path or buffer name used in error messages.
    pub fn source_name(&self) -> &str {
        &self.source_name
    }

    /// Adds a tensor.
    ///
    /// # Errors
    /// [`TensorFileError::Duplicate`] if a tensor of that name is already present.
    ///
    /// # Panics
    /// If `data.len()` is not the product of `shape`.
    pub fn insert(
        &mut self,
        name: &str,
        shape: Vec<usize>,
        data: Vec<f32>,
    ) -> Result<(), TensorFileError> {
        assert_eq!(
            data.len(),
            shape.iter().product::<usize>(),
            "tensor `{name}`: {} values for shape {shape:?}",
            data.len()
        );
        if self.tensors.contains_key(name) {
            return Err(TensorFileError::Duplicate {
                source_name: self.source_name.clone(),
                name: name.to_string(),
            });
        }
        self.tensors
            .insert(name.to_string(), Tensor { shape, data });
        Ok(())
    }

    /// Sets a metadata entry (replacing any previous value of `key`).
    pub fn set_metadata(&mut self, key: &str, value: &str) {
        self.metadata.insert(key.to_string(), value.to_string());
    }

    /// Names of all tensors, sorted.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.tensors.keys().map(String::as_str)
    }

    /// All metadata entries, sorted by key.
    pub fn metadata_map(&self) -> &BTreeMap<String, String> {
        &self.metadata
    }

    /// One metadata entry.
    pub fn metadata(&self, key: &str) -> Option<&str> {
        self.metadata.get(key).map(String::as_str)
    }

    /// The tensor called `name`.
    ///
    /// # Errors
    /// [`TensorFileError::MissingTensor`] if there is none.
    pub fn tensor(&self, name: &str) -> Result<&Tensor, TensorFileError> {
        self.tensors
            .get(name)
            .ok_or_else(|| TensorFileError::MissingTensor {
                source_name: self.source_name.clone(),
                name: name.to_string(),
                available: self.names().collect::<Vec<_>>().join(", "),
            })
    }

    /// The values of tensor `name`, checked to have shape `shape`.
    ///
    /// # Errors
    /// [`TensorFileError::MissingTensor`] or [`TensorFileError::Shape`].
    pub fn tensor_with_shape(
        &self,
        name: &str,
        shape: &[usize],
    ) -> Result<&[f32], TensorFileError> {
        let tensor = self.tensor(name)?;
        if tensor.shape != shape {
            return Err(TensorFileError::Shape {
                source_name: self.source_name.clone(),
                name: name.to_string(),
                got: tensor.shape.clone(),
                expected: shape.to_vec(),
            });
        }
        Ok(&tensor.data)
    }

    /// Checks that every value of the tensor called `name` (given as `values`) is finite.
    ///
    /// # Errors
    /// [`TensorFileError::Value`] naming the file, the tensor and its first non-finite entry.
    pub fn check_finite(&self, name: &str, values: &[f32]) -> Result<(), TensorFileError> {
        match first_non_finite(values) {
            None => Ok(()),
            Some((i, v)) => {
                Err(self.value_error(name, format!("entry {i} is {v}, expected a finite value")))
            }
        }
    }

    /// A [`TensorFileError::Value`] about tensor `name` of this file.
    pub fn value_error(&self, name: &str, reason: impl Into<String>) -> TensorFileError {
        TensorFileError::Value {
            source_name: self.source_name.clone(),
            name: name.to_string(),
            reason: reason.into(),
        }
    }

    /// The safetensors bytes of this file (for a weights message, or [`TensorFile::save`]).
    ///
    /// # Errors
    /// [`TensorFileError::Format`] if the safetensors writer refuses (it does not for valid
    /// f32 tensors).
    pub fn to_bytes(&self) -> Result<Vec<u8>, TensorFileError> {
        let format_error = |e: safetensors::SafeTensorError| TensorFileError::Format {
            source_name: self.source_name.clone(),
            len: 0,
            reason: e.to_string(),
        };
        let raw: Vec<(&str, &[usize], Vec<u8>)> = self
            .tensors
            .iter()
            .map(|(name, t)| {
                let bytes = t.data.iter().flat_map(|v| v.to_le_bytes()).collect();
                (name.as_str(), t.shape.as_slice(), bytes)
            })
            .collect();
        let views = raw
            .iter()
            .map(|(name, shape, bytes)| {
                TensorView::new(Dtype::F32, shape.to_vec(), bytes).map(|view| (*name, view))
            })
            .collect::<Result<Vec<_>, _>>()
            .map_err(format_error)?;
        let metadata = (!self.metadata.is_empty()).then(|| {
            self.metadata
                .iter()
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect()
        });
        let mut bytes = safetensors::serialize(views, metadata).map_err(format_error)?;
        canonical_header(&mut bytes).map_err(|reason| TensorFileError::Format {
            source_name: self.source_name.clone(),
            len: bytes.len(),
            reason,
        })?;
        Ok(bytes)
    }

    /// Parses safetensors `bytes`; `source_name` names them in errors (a path, or e.g.
    /// `"weights message v12"`).
    ///
    /// # Errors
    /// [`TensorFileError::Format`] for a truncated or malformed buffer,
    /// [`TensorFileError::Dtype`] for a tensor that is not `F32`.
    pub fn from_bytes(bytes: &[u8], source_name: &str) -> Result<Self, TensorFileError> {
        let parsed = SafeTensors::deserialize(bytes).map_err(|e| TensorFileError::Format {
            source_name: source_name.to_string(),
            len: bytes.len(),
            reason: e.to_string(),
        })?;
        let mut file = Self {
            source_name: source_name.to_string(),
            ..Self::new()
        };
        for (name, view) in parsed.iter() {
            if view.dtype() != Dtype::F32 {
                return Err(TensorFileError::Dtype {
                    source_name: source_name.to_string(),
                    name: name.to_string(),
                    got: format!("{:?}", view.dtype()),
                    expected: "F32",
                });
            }
            let data = view
                .data()
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect();
            file.tensors.insert(
                name.to_string(),
                Tensor {
                    shape: view.shape().to_vec(),
                    data,
                },
            );
        }
        let (_, header) =
            SafeTensors::read_metadata(bytes).map_err(|e| TensorFileError::Format {
                source_name: source_name.to_string(),
                len: bytes.len(),
                reason: e.to_string(),
            })?;
        if let Some(map) = header.metadata() {
            file.metadata = map.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
        }
        Ok(file)
    }

    /// Reads and parses the safetensors file at `path`.
    ///
    /// # Errors
    /// [`TensorFileError::Io`] if it cannot be read, else as [`TensorFile::from_bytes`].
    pub fn open(path: impl AsRef<Path>) -> Result<Self, TensorFileError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|source| TensorFileError::Io {
            path: path.to_path_buf(),
            action: "reading",
            source,
        })?;
        Self::from_bytes(&bytes, &path.display().to_string())
    }

    /// Writes the file to `path` atomically ([`write_atomic`]: a temporary file in the same
    /// directory, fsynced, then renamed over `path`), so a reader sees the old file or the new
    /// one, never a partial one.
    ///
    /// # Errors
    /// [`TensorFileError::Io`] naming the path and the step that failed.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), TensorFileError> {
        let path = path.as_ref();
        let bytes = self.to_bytes()?;
        write_atomic(path, |out| out.write_all(&bytes)).map_err(|e| TensorFileError::Io {
            path: e.path,
            action: e.action,
            source: e.source,
        })
    }
}

/// Rewrites the JSON header of serialised safetensors with its keys sorted, in place.
///
/// `safetensors::serialize` takes the metadata as a `HashMap`, whose order differs from one
/// process to the next; sorting makes the same tensors give the same bytes (and the same
/// SHA-256 in a weights message) everywhere. The sorted header has the same length, and is
/// padded with spaces to the original length as the format allows.
fn canonical_header(bytes: &mut [u8]) -> Result<(), String> {
    let n = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes")) as usize;
    let header = &bytes[8..8 + n];
    let value: serde_json::Value =
        serde_json::from_slice(header).map_err(|e| format!("header: {e}"))?;
    let sorted = serde_json::to_vec(&value).map_err(|e| format!("header: {e}"))?;
    if sorted.len() > n {
        return Err("sorted header is longer than the original".into());
    }
    bytes[8..8 + sorted.len()].copy_from_slice(&sorted);
    bytes[8 + sorted.len()..8 + n].fill(b' ');
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn sample_file() -> TensorFile {
        let mut file = TensorFile::new();
        file.insert("a", vec![2, 3], (0..6).map(|k| k as f32 * 0.5).collect())
            .unwrap();
        file.insert("b", vec![], vec![-1.0]).unwrap();
        file.set_metadata("env", "acrobot");
        file
    }

    #[test]
    fn the_same_contents_give_the_same_bytes_whatever_the_insertion_order() {
        let build = |keys: &[&str]| {
            let mut f = TensorFile::new();
            for (i, k) in keys.iter().enumerate() {
                f.set_metadata(k, &format!("value {k}"));
                f.insert(&format!("t{k}"), vec![1], vec![i as f32 * 0.0 + 1.0])
                    .unwrap();
            }
            f.to_bytes().unwrap()
        };
        let keys = [
            "alpha", "beta", "gamma", "delta", "epsilon", "zeta", "eta", "theta",
        ];
        let mut reversed = keys;
        reversed.reverse();
        let a = build(&keys);
        assert_eq!(a, build(&reversed));
        // Several builds in one process hash with different seeds: same bytes each time.
        for _ in 0..5 {
            assert_eq!(a, build(&keys));
        }
        let back = TensorFile::from_bytes(&a, "test").unwrap();
        assert_eq!(back.metadata("gamma"), Some("value gamma"));
    }

    #[test]
    fn generic_tensors_and_metadata_round_trip_through_disk() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.safetensors");
        let file = sample_file();
        file.save(&path).unwrap();
        // Saving again replaces the file atomically and leaves no temporary behind.
        file.save(&path).unwrap();
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        let back = TensorFile::open(&path).unwrap();
        assert_eq!(
            back.tensor_with_shape("a", &[2, 3]).unwrap(),
            file.tensor("a").unwrap().data
        );
        assert_eq!(back.tensor_with_shape("b", &[]).unwrap(), &[-1.0]);
        assert_eq!(back.metadata_map(), file.metadata_map());
        assert_eq!(back.source_name(), path.display().to_string());
        let err = back.tensor_with_shape("a", &[3, 2]).unwrap_err();
        assert!(
            err.to_string()
                .contains("`a` has shape [2, 3], expected [3, 2]"),
            "{err}"
        );
        let err = back.tensor("c").unwrap_err();
        assert!(
            err.to_string()
                .contains("`c` is missing (the file holds: a, b)"),
            "{err}"
        );
        let mut dup = sample_file();
        assert!(matches!(
            dup.insert("a", vec![1], vec![0.0]),
            Err(TensorFileError::Duplicate { .. })
        ));
    }

    #[test]
    fn truncated_and_garbage_files_are_format_errors_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.safetensors");
        sample_file().save(&path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        for cut in [bytes.len() - 1, bytes.len() / 2, 20, 7, 0] {
            std::fs::write(&path, &bytes[..cut]).unwrap();
            let err = TensorFile::open(&path).unwrap_err();
            assert!(
                matches!(err, TensorFileError::Format { .. }),
                "cut {cut}: {err}"
            );
            assert!(err.to_string().contains("p.safetensors"), "{err}");
        }
        std::fs::write(
            &path,
            b"\xff\xff\xff\xff\xff\xff\xff\xffnot a header at all",
        )
        .unwrap();
        assert!(matches!(
            TensorFile::open(&path),
            Err(TensorFileError::Format { .. })
        ));
        let missing = dir.path().join("absent.safetensors");
        let err = TensorFile::open(&missing).unwrap_err();
        assert!(matches!(err, TensorFileError::Io { .. }) && err.to_string().contains("absent"));
    }

    #[test]
    fn non_f32_tensors_are_dtype_errors() {
        let data = [0u8; 16];
        let view = TensorView::new(Dtype::F64, vec![2], &data).unwrap();
        let bytes =
            safetensors::serialize([("0.weight", view)], None::<HashMap<String, String>>).unwrap();
        let err = TensorFile::from_bytes(&bytes, "f64.safetensors").unwrap_err();
        let msg = err.to_string();
        assert!(matches!(err, TensorFileError::Dtype { .. }), "{msg}");
        assert!(
            msg.contains("f64.safetensors") && msg.contains("0.weight") && msg.contains("F64"),
            "{msg}"
        );
    }
}
