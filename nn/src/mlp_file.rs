//! MLPs in safetensors files ([`TensorFile`]), named as a PyTorch `nn.Sequential` of
//! `nn.Linear` and activation modules would name them; [`save_mlp`] and [`load_mlp`].
//!
//! # Naming and layout
//! An [`Mlp`] stored under prefix `p` (often empty) becomes, for each layer `l`:
//! - `p{2l}.weight`: shape `[out, in]`, row-major (PyTorch's `nn.Linear.weight`);
//! - `p{2l}.bias`: shape `[out]`;
//!
//! because `torch.nn.Sequential(Linear, Act, Linear, Act, ...)` puts the `l`-th `Linear` at
//! index `2l` and its activation at `2l + 1` (every layer gets an activation module,
//! `nn.Identity` for a linear one, so indices never shift). The metadata entry `pmlp` holds
//! JSON `{"layer_sizes": [11, 64, 64, 1], "activations": ["tanh", "tanh", "identity"]}`.
//! In Python:
//! ```python
//! import json, torch
//! from safetensors import safe_open
//! from safetensors.torch import load_file
//! path = "proxy.safetensors"
//! with safe_open(path, "pt") as f:
//!     meta = json.loads(f.metadata()["mlp"])
//! act = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU, "identity": torch.nn.Identity}
//! s = meta["layer_sizes"]
//! net = torch.nn.Sequential(*[m for i, a in enumerate(meta["activations"])
//!                             for m in (torch.nn.Linear(s[i], s[i + 1]), act[a]())])
//! net.load_state_dict({k: v for k, v in load_file(path).items() if k.split(".")[0].isdigit()})
//! ```
//! A `state_dict` saved by PyTorch without this metadata loads with
//! [`TensorFile::mlp_with_activations`].

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::activation::Activation;
use crate::error::TensorFileError;
use crate::limits::check_layer_sizes;
use crate::mlp::Mlp;
use crate::tensor_file::TensorFile;

/// JSON of the `{prefix}mlp` metadata entry.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MlpMeta {
    layer_sizes: Vec<usize>,
    activations: Vec<Activation>,
}

impl TensorFile {
    /// Adds `mlp` as `{prefix}{2l}.weight` / `{prefix}{2l}.bias` tensors and the
    /// `{prefix}mlp` metadata entry (see the module docs). Use a prefix such as `"critic."`
    /// to keep several networks in one file.
    ///
    /// # Errors
    /// [`TensorFileError::Duplicate`] if one of those names is already taken.
    pub fn insert_mlp(&mut self, prefix: &str, mlp: &Mlp) -> Result<(), TensorFileError> {
        let key = format!("{prefix}mlp");
        if self.metadata.contains_key(&key) {
            return Err(TensorFileError::Duplicate {
                source_name: self.source_name.clone(),
                name: key,
            });
        }
        for l in 0..mlp.num_layers() {
            let (inp, out) = (mlp.sizes()[l], mlp.sizes()[l + 1]);
            // Parameters are stored in PyTorch's layout already: a plain copy.
            let weight = mlp.params()[mlp.weight_range(l)].to_vec();
            let bias = mlp.params()[mlp.bias_range(l)].to_vec();
            self.insert(&format!("{prefix}{}.weight", 2 * l), vec![out, inp], weight)?;
            self.insert(&format!("{prefix}{}.bias", 2 * l), vec![out], bias)?;
        }
        let meta = MlpMeta {
            layer_sizes: mlp.sizes().to_vec(),
            activations: mlp.activations().to_vec(),
        };
        let json = serde_json::to_string(&meta).expect("MLP metadata serialises");
        self.metadata.insert(key, json);
        Ok(())
    }

    /// The MLP stored under `prefix` by [`TensorFile::insert_mlp`] (or by PyTorch with the
    /// same names and metadata).
    ///
    /// # Errors
    /// [`TensorFileError::Metadata`] if `{prefix}mlp` is missing or malformed, or describes a
    /// network beyond [`MAX_LAYERS`](crate::MAX_LAYERS) layers of
    /// [`MAX_LAYER_WIDTH`](crate::MAX_LAYER_WIDTH) (checked before anything is allocated);
    /// [`TensorFileError::MissingTensor`] / [`TensorFileError::Shape`] if a layer's tensor is
    /// absent or disagrees with the sizes.
    pub fn mlp(&self, prefix: &str) -> Result<Mlp, TensorFileError> {
        let key = format!("{prefix}mlp");
        let meta_error = |reason: String| TensorFileError::Metadata {
            source_name: self.source_name.clone(),
            key: key.clone(),
            reason,
        };
        let json = self
            .metadata(&key)
            .ok_or_else(|| meta_error("missing (no MLP stored under this prefix)".to_string()))?;
        let meta: MlpMeta = serde_json::from_str(json).map_err(|e| {
            meta_error(format!(
                "{e}; expected {{\"layer_sizes\": [..], \"activations\": [..]}}"
            ))
        })?;
        let sizes = &meta.layer_sizes;
        check_layer_sizes(sizes).map_err(meta_error)?;
        if meta.activations.len() != sizes.len() - 1 {
            return Err(meta_error(format!(
                "{} activations for {} layers",
                meta.activations.len(),
                sizes.len() - 1
            )));
        }
        // Every tensor is checked against the sizes before anything is allocated, so the
        // network never holds more values than the file does.
        let mut layers = Vec::with_capacity(sizes.len() - 1);
        for (l, pair) in sizes.windows(2).enumerate() {
            let (inp, out) = (pair[0], pair[1]);
            let w = self.tensor_with_shape(&format!("{prefix}{}.weight", 2 * l), &[out, inp])?;
            let b = self.tensor_with_shape(&format!("{prefix}{}.bias", 2 * l), &[out])?;
            layers.push((w, b));
        }
        let mut mlp = Mlp::new(sizes, &meta.activations);
        for (l, (w, b)) in layers.into_iter().enumerate() {
            let (w_range, b_range) = (mlp.weight_range(l), mlp.bias_range(l));
            mlp.params_mut()[w_range].copy_from_slice(w);
            mlp.params_mut()[b_range].copy_from_slice(b);
        }
        Ok(mlp)
    }

    /// The MLP stored under `prefix`, as [`TensorFile::mlp`], with every parameter finite:
    /// for networks that will run (a policy, a reward model).
    ///
    /// # Errors
    /// As [`TensorFile::mlp`], and [`TensorFileError::Value`] naming the first tensor that
    /// holds a NaN or an infinity.
    pub fn finite_mlp(&self, prefix: &str) -> Result<Mlp, TensorFileError> {
        let mlp = self.mlp(prefix)?;
        for l in 0..mlp.num_layers() {
            for (kind, range) in [("weight", mlp.weight_range(l)), ("bias", mlp.bias_range(l))] {
                let name = format!("{prefix}{}.{kind}", 2 * l);
                self.check_finite(&name, &mlp.params()[range])?;
            }
        }
        Ok(mlp)
    }

    /// An MLP from `{prefix}{2l}.weight` / `{prefix}{2l}.bias` tensors alone, with the given
    /// activations (one per layer) and the sizes read from the weight shapes: for a
    /// `state_dict` saved by PyTorch without llpm's metadata.
    ///
    /// # Errors
    /// [`TensorFileError::MissingTensor`] / [`TensorFileError::Shape`] if a layer's tensor is
    /// absent, not 2-D, or does not chain with the previous layer.
    ///
    /// # Panics
    /// If `activations` is empty.
    pub fn mlp_with_activations(
        &self,
        prefix: &str,
        activations: &[Activation],
    ) -> Result<Mlp, TensorFileError> {
        assert!(!activations.is_empty(), "an MLP needs at least one layer");
        let first = format!("{prefix}0.weight");
        let shape = &self.tensor(&first)?.shape;
        if shape.len() != 2 || shape.contains(&0) {
            return Err(TensorFileError::Shape {
                source_name: self.source_name.clone(),
                name: first,
                got: shape.clone(),
                expected: vec![0, 0],
            });
        }
        let mut sizes = vec![shape[1]];
        for l in 0..activations.len() {
            let name = format!("{prefix}{}.weight", 2 * l);
            let out = self
                .tensor(&name)?
                .shape
                .first()
                .copied()
                .unwrap_or(0)
                .max(1);
            // Checks the whole shape: 2-D and `in` equal to the previous `out`.
            self.tensor_with_shape(&name, &[out, sizes[l]])?;
            sizes.push(out);
        }
        let mut file = self.clone();
        let meta = MlpMeta {
            layer_sizes: sizes,
            activations: activations.to_vec(),
        };
        file.metadata.insert(
            format!("{prefix}mlp"),
            serde_json::to_string(&meta).expect("MLP metadata serialises"),
        );
        file.mlp(prefix)
    }
}

/// Saves `mlp` (names as in the module docs, no prefix), the `extras` tensors
/// (`(name, shape, values)`, e.g. a log-std vector or normaliser mean and variance) and the
/// `metadata` entries (e.g. `("env", "car")`) to `path`, atomically.
///
/// # Errors
/// [`TensorFileError::Duplicate`] if an extra name collides with a layer name or `mlp`;
/// [`TensorFileError::Io`] if writing fails.
///
/// # Panics
/// If an extra's value count is not the product of its shape.
///
/// # Examples
/// ```
/// use llpm_nn::{load_mlp, save_mlp, Activation, Mlp};
/// let dir = tempfile::tempdir()?;
/// let path = dir.path().join("policy.safetensors");
/// let mlp = Mlp::new(&[3, 2], &[Activation::Identity]);
/// save_mlp(&path, &mlp, &[("log_std", &[2], &[0.0, 0.0])], &[("env", "acrobot")])?;
/// let (back, file) = load_mlp(&path)?;
/// assert_eq!(back, mlp);
/// assert_eq!(file.metadata("env"), Some("acrobot"));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn save_mlp(
    path: impl AsRef<Path>,
    mlp: &Mlp,
    extras: &[(&str, &[usize], &[f32])],
    metadata: &[(&str, &str)],
) -> Result<(), TensorFileError> {
    let path = path.as_ref();
    let mut file = TensorFile::with_source_name(&path.display().to_string());
    for (key, value) in metadata {
        if file.metadata.contains_key(*key) {
            return Err(TensorFileError::Duplicate {
                source_name: file.source_name.clone(),
                name: key.to_string(),
            });
        }
        file.set_metadata(key, value);
    }
    for (name, shape, data) in extras {
        file.insert(name, shape.to_vec(), data.to_vec())?;
    }
    file.insert_mlp("", mlp)?;
    file.save(path)
}

/// Loads the MLP saved by [`save_mlp`] from `path`, and the whole file for its extra
/// tensors and metadata.
///
/// # Errors
/// As [`TensorFile::open`] and [`TensorFile::mlp`]: every error names the file, and the
/// tensor or metadata key at fault.
pub fn load_mlp(path: impl AsRef<Path>) -> Result<(Mlp, TensorFile), TensorFileError> {
    let file = TensorFile::open(path)?;
    let mlp = file.mlp("")?;
    Ok((mlp, file))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::init::Init;
    use proptest::prelude::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn sample_mlp() -> Mlp {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        Mlp::with_init(
            &[11, 64, 64, 3],
            &[Activation::Tanh, Activation::Relu, Activation::Identity],
            Init::TorchDefault,
            &mut rng,
        )
    }

    fn bits(v: &[f32]) -> Vec<u32> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn save_load_round_trip_is_bit_exact_with_extras_and_metadata() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("policy.safetensors");
        let mlp = sample_mlp();
        let log_std = [-0.5f32, f32::MIN_POSITIVE, -0.0];
        let mean = [1.0f32, 2.0, 3.0, 4.0];
        save_mlp(
            &path,
            &mlp,
            &[("log_std", &[3], &log_std), ("obs_norm.mean", &[4], &mean)],
            &[("env", "car"), ("action_space", "box")],
        )
        .unwrap();
        let (back, file) = load_mlp(&path).unwrap();
        assert_eq!(back.sizes(), mlp.sizes());
        assert_eq!(back.activations(), mlp.activations());
        assert_eq!(bits(back.params()), bits(mlp.params()));
        assert_eq!(
            bits(file.tensor_with_shape("log_std", &[3]).unwrap()),
            bits(&log_std)
        );
        assert_eq!(
            file.tensor_with_shape("obs_norm.mean", &[4]).unwrap(),
            &mean
        );
        assert_eq!(file.metadata("env"), Some("car"));
        assert_eq!(file.metadata("action_space"), Some("box"));
        // No temporary files are left behind.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn tensors_use_pytorch_sequential_names_and_row_major_out_by_in() {
        let mlp = sample_mlp();
        let mut file = TensorFile::new();
        file.insert_mlp("", &mlp).unwrap();
        let names: Vec<&str> = file.names().collect();
        assert_eq!(
            names,
            ["0.bias", "0.weight", "2.bias", "2.weight", "4.bias", "4.weight"]
        );
        let w = file.tensor_with_shape("2.weight", &[64, 64]).unwrap();
        let layer = mlp.layer(1);
        for i in [0, 5, 63] {
            for j in [0, 7, 63] {
                assert_eq!(w[i * 64 + j], layer.weight[(i, j)]);
            }
        }
        assert_eq!(file.tensor("4.weight").unwrap().shape, [3, 64]);
        let meta: serde_json::Value = serde_json::from_str(file.metadata("mlp").unwrap()).unwrap();
        assert_eq!(meta["layer_sizes"], serde_json::json!([11, 64, 64, 3]));
        assert_eq!(
            meta["activations"],
            serde_json::json!(["tanh", "relu", "identity"])
        );
    }

    #[test]
    fn several_mlps_under_prefixes_share_one_file() {
        let actor = sample_mlp();
        let critic = Mlp::new(&[11, 8, 1], &[Activation::Tanh, Activation::Identity]);
        let mut file = TensorFile::new();
        file.insert_mlp("actor.", &actor).unwrap();
        file.insert_mlp("critic.", &critic).unwrap();
        assert!(matches!(
            file.insert_mlp("critic.", &critic),
            Err(TensorFileError::Duplicate { .. })
        ));
        let back = TensorFile::from_bytes(&file.to_bytes().unwrap(), "msg").unwrap();
        assert_eq!(back.mlp("actor.").unwrap(), actor);
        assert_eq!(back.mlp("critic.").unwrap(), critic);
    }

    #[test]
    fn pytorch_state_dict_without_metadata_loads_with_given_activations() {
        let mlp = sample_mlp();
        let mut file = TensorFile::new();
        file.insert_mlp("", &mlp).unwrap();
        file.metadata.clear();
        let back = file.mlp_with_activations("", mlp.activations()).unwrap();
        assert_eq!(back, mlp);
        // One layer too many: the missing tensor is named.
        let err = file
            .mlp_with_activations("", &[Activation::Tanh; 4])
            .unwrap_err();
        assert!(err.to_string().contains("6.weight"), "{err}");
    }

    #[test]
    fn wrong_shape_missing_tensor_and_bad_metadata_are_named() {
        let mlp = Mlp::new(&[3, 4, 1], &[Activation::Tanh, Activation::Identity]);
        let mut good = TensorFile::new();
        good.insert_mlp("", &mlp).unwrap();

        // 2.weight stored as [1, 5] where [1, 4] is expected.
        let mut bad = TensorFile::new();
        for name in ["0.weight", "0.bias", "2.bias"] {
            let t = good.tensor(name).unwrap().clone();
            bad.insert(name, t.shape, t.data).unwrap();
        }
        bad.insert("2.weight", vec![1, 5], vec![0.0; 5]).unwrap();
        bad.set_metadata("mlp", good.metadata("mlp").unwrap());
        let err = TensorFile::from_bytes(&bad.to_bytes().unwrap(), "bad.safetensors")
            .unwrap()
            .mlp("")
            .unwrap_err();
        let msg = err.to_string();
        assert!(matches!(err, TensorFileError::Shape { .. }), "{msg}");
        assert!(
            msg.contains("bad.safetensors") && msg.contains("2.weight") && msg.contains("[1, 4]"),
            "{msg}"
        );

        // Missing bias.
        let mut missing = TensorFile::new();
        for name in ["0.weight", "2.weight", "2.bias"] {
            let t = good.tensor(name).unwrap().clone();
            missing.insert(name, t.shape, t.data).unwrap();
        }
        missing.set_metadata("mlp", good.metadata("mlp").unwrap());
        let err = missing.mlp("").unwrap_err();
        assert!(
            matches!(err, TensorFileError::MissingTensor { .. })
                && err.to_string().contains("0.bias"),
            "{err}"
        );

        // Metadata absent or inconsistent.
        let mut no_meta = good.clone();
        no_meta.metadata.clear();
        assert!(matches!(
            no_meta.mlp(""),
            Err(TensorFileError::Metadata { .. })
        ));
        let mut wrong_meta = good.clone();
        wrong_meta.set_metadata("mlp", r#"{"layer_sizes":[3,4,1],"activations":["tanh"]}"#);
        let err = wrong_meta.mlp("").unwrap_err();
        assert!(
            err.to_string().contains("1 activations for 2 layers"),
            "{err}"
        );
        wrong_meta.set_metadata(
            "mlp",
            r#"{"layer_sizes":[3,4,1],"activations":["tanh","gelu"]}"#,
        );
        assert!(matches!(
            wrong_meta.mlp(""),
            Err(TensorFileError::Metadata { .. })
        ));

        // Extra names colliding with layer names are refused on save.
        let dir = tempfile::tempdir().unwrap();
        let err = save_mlp(
            dir.path().join("x"),
            &mlp,
            &[("0.bias", &[4], &[0.0; 4])],
            &[],
        )
        .unwrap_err();
        assert!(matches!(err, TensorFileError::Duplicate { .. }));
    }

    #[test]
    fn layer_sizes_that_overflow_or_ask_for_terabytes_are_refused_before_allocating() {
        let mlp = Mlp::new(&[3, 4, 1], &[Activation::Tanh, Activation::Identity]);
        let mut file = TensorFile::new();
        file.insert_mlp("", &mlp).unwrap();
        let huge: [&[usize]; 5] = [
            &[1 << 63, 3, 1],       // the parameter count overflows usize
            &[1 << 20, 1 << 20, 1], // 4 TiB of parameters
            &[3, 0, 1],
            &[3, crate::MAX_LAYER_WIDTH + 1, 1],
            &[3; crate::MAX_LAYERS + 2],
        ];
        for sizes in huge {
            let acts = vec!["tanh"; sizes.len() - 1];
            let meta = serde_json::json!({"layer_sizes": sizes, "activations": acts});
            let mut bad = file.clone();
            bad.set_metadata("mlp", &meta.to_string());
            let result = std::panic::catch_unwind(|| bad.mlp(""));
            let err = result.expect("no panic").unwrap_err().to_string();
            assert!(
                err.contains("metadata `mlp`: layer_sizes"),
                "{sizes:?}: {err}"
            );
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]
        #[test]
        fn random_mlps_round_trip_through_bytes_bit_exactly(
            sizes in prop::collection::vec(1usize..9, 2..5),
            seed in any::<u64>(),
        ) {
            let acts = vec![Activation::Relu; sizes.len() - 1];
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut mlp = Mlp::with_init(&sizes, &acts, Init::TorchDefault, &mut rng);
            // Arbitrary bit patterns, NaN payloads included, survive.
            for p in mlp.params_mut() {
                *p = f32::from_bits(rand::Rng::random::<u32>(&mut rng));
            }
            let mut file = TensorFile::new();
            file.insert_mlp("", &mlp).unwrap();
            let back = TensorFile::from_bytes(&file.to_bytes().unwrap(), "msg").unwrap().mlp("").unwrap();
            prop_assert_eq!(bits(back.params()), bits(mlp.params()));
            prop_assert_eq!(back.sizes(), mlp.sizes());
        }
    }
}
