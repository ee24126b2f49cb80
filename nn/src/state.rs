//! Exact training state in a [`TensorFile`], under a name prefix: [`StateWriter`] stores f32
//! vectors as tensors and everything else as metadata text (integers in decimal, f64 values
//! as the 16 hexadecimal digits of their bits, an RNG's seed, stream and word position, an
//! optimiser's step count); [`StateReader`] gives back the same bits, or an error naming the
//! file and the entry.

use std::fmt::Display;
use std::str::FromStr;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::running_norm::{check_parts, BadPart};
use crate::{Adam, RunningNorm, TensorFile, TensorFileError};

/// Most optimiser steps (or updates) a state may claim: 2^48, far beyond any run, so that
/// counting on never overflows.
pub const MAX_STEPS: u64 = 1 << 48;

/// Writes state entries named `{prefix}{name}` into a [`TensorFile`].
///
/// # Examples
/// ```
/// use llpm_nn::{StateReader, StateWriter, TensorFile};
/// use rand::{Rng, SeedableRng};
/// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
/// let _: u32 = rng.random();
/// let mut file = TensorFile::new();
/// let mut w = StateWriter::new(&mut file, "opt.");
/// w.vector("params", &[0.5, -1.0])?;
/// w.number("updates", 12);
/// w.f64s("mean", &[0.1, 1.0 / 3.0]);
/// w.rng("rng", &rng);
///
/// let r = StateReader::new(&file, "opt.");
/// assert_eq!(r.vector("params", 2)?, &[0.5, -1.0]);
/// assert_eq!(r.number::<u64>("updates")?, 12);
/// assert_eq!(r.f64s("mean", 2)?, [0.1, 1.0 / 3.0]);
/// assert_eq!(r.rng("rng")?, rng);
/// assert!(r.vector("params", 3).unwrap_err().to_string().contains("`opt.params`"));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct StateWriter<'a> {
    file: &'a mut TensorFile,
    prefix: &'a str,
}

impl<'a> StateWriter<'a> {
    /// A writer of entries named `{prefix}{name}` into `file`.
    pub fn new(file: &'a mut TensorFile, prefix: &'a str) -> Self {
        Self { file, prefix }
    }

    fn key(&self, name: &str) -> String {
        format!("{}{name}", self.prefix)
    }

    /// Stores `values` as the 1-D tensor `{prefix}{name}`.
    ///
    /// # Errors
    /// [`TensorFileError::Duplicate`] if the file already holds a tensor of that name.
    pub fn vector(&mut self, name: &str, values: &[f32]) -> Result<(), TensorFileError> {
        let key = self.key(name);
        self.file.insert(&key, vec![values.len()], values.to_vec())
    }

    /// Stores `value` as the scalar (0-D) tensor `{prefix}{name}`.
    ///
    /// # Errors
    /// [`TensorFileError::Duplicate`] if the file already holds a tensor of that name.
    pub fn scalar(&mut self, name: &str, value: f32) -> Result<(), TensorFileError> {
        let key = self.key(name);
        self.file.insert(&key, vec![], vec![value])
    }

    /// Sets the metadata entry `{prefix}{name}` to `value`.
    pub fn text(&mut self, name: &str, value: &str) {
        let key = self.key(name);
        self.file.set_metadata(&key, value);
    }

    /// Sets the metadata entry `{prefix}{name}` to `value` in decimal (for integers: exact).
    pub fn number(&mut self, name: &str, value: impl Display) {
        self.text(name, &value.to_string());
    }

    /// Sets the metadata entry `{prefix}{name}` to `values` as the space-separated
    /// hexadecimal digits of their bits, so that they read back exactly.
    pub fn f64s(&mut self, name: &str, values: &[f64]) {
        let text = values
            .iter()
            .map(|v| format!("{:016x}", v.to_bits()))
            .collect::<Vec<_>>()
            .join(" ");
        self.text(name, &text);
    }

    /// Sets the metadata entry `{prefix}{name}` to `value` as JSON (for reference).
    ///
    /// # Errors
    /// [`TensorFileError::Metadata`] if `value` cannot be written as JSON.
    pub fn json(
        &mut self,
        name: &str,
        value: &impl serde::Serialize,
    ) -> Result<(), TensorFileError> {
        let text = serde_json::to_string(value).map_err(|e| TensorFileError::Metadata {
            source_name: self.file.source_name().to_string(),
            key: self.key(name),
            reason: format!("cannot be written as JSON: {e}"),
        })?;
        self.text(name, &text);
        Ok(())
    }

    /// Stores the exact position of `rng`: `{name}.seed` (64 hexadecimal digits),
    /// `{name}.stream` and `{name}.word_pos` (decimal).
    pub fn rng(&mut self, name: &str, rng: &ChaCha8Rng) {
        let seed: String = rng.get_seed().iter().map(|b| format!("{b:02x}")).collect();
        self.text(&format!("{name}.seed"), &seed);
        self.number(&format!("{name}.stream"), rng.get_stream());
        self.number(&format!("{name}.word_pos"), rng.get_word_pos());
    }

    /// Stores an optimiser's state: its moments as the tensors `{name}.m` and `{name}.v`,
    /// its step count as `{name}.t` (not its hyperparameters).
    ///
    /// # Errors
    /// [`TensorFileError::Duplicate`] if one of the tensors is already present.
    pub fn adam(&mut self, name: &str, adam: &Adam) -> Result<(), TensorFileError> {
        self.vector(&format!("{name}.m"), adam.first_moment())?;
        self.vector(&format!("{name}.v"), adam.second_moment())?;
        self.number(&format!("{name}.t"), adam.steps());
        Ok(())
    }

    /// Stores running statistics exactly: `{name}.count` (decimal), `{name}.mean`,
    /// `{name}.m2` and `{name}.epsilon` (f64 bits, as [`StateWriter::f64s`]).
    pub fn running_norm(&mut self, name: &str, norm: &RunningNorm) {
        self.number(&format!("{name}.count"), norm.count());
        self.f64s(&format!("{name}.mean"), norm.mean());
        self.f64s(&format!("{name}.m2"), norm.m2());
        self.f64s(&format!("{name}.epsilon"), &[norm.epsilon()]);
    }
}

/// Reads state entries named `{prefix}{name}` written by a [`StateWriter`]; every error
/// names the file and the full entry name.
#[derive(Debug, Clone, Copy)]
pub struct StateReader<'a> {
    file: &'a TensorFile,
    prefix: &'a str,
}

impl<'a> StateReader<'a> {
    /// A reader of entries named `{prefix}{name}` from `file`.
    pub fn new(file: &'a TensorFile, prefix: &'a str) -> Self {
        Self { file, prefix }
    }

    /// The file the entries are read from.
    pub fn file(&self) -> &'a TensorFile {
        self.file
    }

    /// The full name of entry `name`: `{prefix}{name}`.
    pub fn key(&self, name: &str) -> String {
        format!("{}{name}", self.prefix)
    }

    /// A [`TensorFileError::Metadata`] about entry `name`, naming the file.
    pub fn error(&self, name: &str, reason: impl Into<String>) -> TensorFileError {
        TensorFileError::Metadata {
            source_name: self.file.source_name().to_string(),
            key: self.key(name),
            reason: reason.into(),
        }
    }

    /// The values of the 1-D tensor `{prefix}{name}`, checked to have `len` of them.
    ///
    /// # Errors
    /// [`TensorFileError::MissingTensor`] or [`TensorFileError::Shape`].
    pub fn vector(&self, name: &str, len: usize) -> Result<&'a [f32], TensorFileError> {
        self.file.tensor_with_shape(&self.key(name), &[len])
    }

    /// The values of the 1-D tensor `{prefix}{name}`, checked to have `len` of them, every
    /// one finite.
    ///
    /// # Errors
    /// [`TensorFileError::MissingTensor`], [`TensorFileError::Shape`], or
    /// [`TensorFileError::Value`] naming the tensor and its first non-finite entry.
    pub fn finite_vector(&self, name: &str, len: usize) -> Result<&'a [f32], TensorFileError> {
        let values = self.vector(name, len)?;
        self.file.check_finite(&self.key(name), values)?;
        Ok(values)
    }

    /// The value of the scalar (0-D) tensor `{prefix}{name}`.
    ///
    /// # Errors
    /// [`TensorFileError::MissingTensor`] or [`TensorFileError::Shape`].
    pub fn scalar(&self, name: &str) -> Result<f32, TensorFileError> {
        let key = self.key(name);
        let values = self.file.tensor_with_shape(&key, &[])?;
        values.first().copied().ok_or(TensorFileError::Shape {
            source_name: self.file.source_name().to_string(),
            name: key,
            got: vec![0],
            expected: Vec::new(),
        })
    }

    /// The metadata entry `{prefix}{name}`.
    ///
    /// # Errors
    /// [`TensorFileError::Metadata`] if it is missing.
    pub fn text(&self, name: &str) -> Result<&'a str, TensorFileError> {
        self.file
            .metadata(&self.key(name))
            .ok_or_else(|| self.error(name, "missing"))
    }

    /// The metadata entry `{prefix}{name}` parsed as a number.
    ///
    /// # Errors
    /// [`TensorFileError::Metadata`] if it is missing or not a valid number of type `T`.
    pub fn number<T: FromStr>(&self, name: &str) -> Result<T, TensorFileError> {
        let text = self.text(name)?;
        text.parse()
            .map_err(|_| self.error(name, format!("`{text}` is not a valid number")))
    }

    /// `len` f64 values written by [`StateWriter::f64s`].
    ///
    /// # Errors
    /// [`TensorFileError::Metadata`] if the entry is missing, holds something other than
    /// hexadecimal bit patterns, or another number of them.
    pub fn f64s(&self, name: &str, len: usize) -> Result<Vec<f64>, TensorFileError> {
        let values = self
            .text(name)?
            .split_whitespace()
            .map(|w| u64::from_str_radix(w, 16).map(f64::from_bits))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|_| self.error(name, "expected hexadecimal f64 bit patterns"))?;
        if values.len() != len {
            return Err(self.error(name, format!("{} values, expected {len}", values.len())));
        }
        Ok(values)
    }

    /// The RNG written by [`StateWriter::rng`] as `name`, at the exact position it was.
    ///
    /// # Errors
    /// [`TensorFileError::Metadata`] for a missing or malformed entry, or a word position
    /// beyond the generator's stream (2^68).
    pub fn rng(&self, name: &str) -> Result<ChaCha8Rng, TensorFileError> {
        let seed_name = format!("{name}.seed");
        let text = self.text(&seed_name)?;
        let mut seed = [0u8; 32];
        let valid = text.len() == 64
            && text.is_ascii()
            && seed.iter_mut().enumerate().all(|(i, b)| {
                u8::from_str_radix(&text[2 * i..2 * i + 2], 16)
                    .map(|v| *b = v)
                    .is_ok()
            });
        if !valid {
            return Err(self.error(&seed_name, "expected 64 hexadecimal digits"));
        }
        let mut rng = ChaCha8Rng::from_seed(seed);
        rng.set_stream(self.number(&format!("{name}.stream"))?);
        let pos_name = format!("{name}.word_pos");
        let word_pos: u128 = self.number(&pos_name)?;
        if word_pos >= 1 << 68 {
            let reason =
                format!("{word_pos}, expected a position below 2^68 (2^64 blocks of 16 words)");
            return Err(self.error(&pos_name, reason));
        }
        rng.set_word_pos(word_pos);
        Ok(rng)
    }

    /// The optimiser written by [`StateWriter::adam`] as `name`, with the hyperparameters
    /// and the number of parameters of `like`.
    ///
    /// # Errors
    /// [`TensorFileError::MissingTensor`] or [`TensorFileError::Shape`] for a moment
    /// vector, [`TensorFileError::Value`] for a non-finite moment or a negative second
    /// moment, [`TensorFileError::Metadata`] for a step count that is malformed or above
    /// [`MAX_STEPS`].
    pub fn adam(&self, name: &str, like: &Adam) -> Result<Adam, TensorFileError> {
        let n = like.first_moment().len();
        let m = self.finite_vector(&format!("{name}.m"), n)?.to_vec();
        let v_name = format!("{name}.v");
        let v = self.finite_vector(&v_name, n)?.to_vec();
        if let Some(i) = v.iter().position(|&x| x < 0.0) {
            let reason = format!("entry {i} is {}, expected a second moment ≥ 0", v[i]);
            return Err(self.file.value_error(&self.key(&v_name), reason));
        }
        let t_name = format!("{name}.t");
        let t: u64 = self.number(&t_name)?;
        if t > MAX_STEPS {
            return Err(self.error(&t_name, format!("{t} steps, expected at most 2^48")));
        }
        Ok(Adam::from_state(like.config().clone(), t, m, v))
    }

    /// The running statistics of `dim` features written by [`StateWriter::running_norm`].
    ///
    /// # Errors
    /// [`TensorFileError::Metadata`] for a missing or malformed entry, or statistics out of
    /// range (a count above 2^53, a non-finite mean, a negative or non-finite `M2`, an
    /// epsilon outside (0, 1]).
    pub fn running_norm(&self, name: &str, dim: usize) -> Result<RunningNorm, TensorFileError> {
        let count = self.number(&format!("{name}.count"))?;
        let mean = self.f64s(&format!("{name}.mean"), dim)?;
        let m2 = self.f64s(&format!("{name}.m2"), dim)?;
        let epsilon = self.f64s(&format!("{name}.epsilon"), 1)?;
        if let Err((part, reason)) = check_parts(count, &mean, &m2, epsilon[0]) {
            let entry = match part {
                BadPart::Count => "count",
                BadPart::Mean => "mean",
                BadPart::M2 => "m2",
                BadPart::Epsilon => "epsilon",
            };
            return Err(self.error(&format!("{name}.{entry}"), reason));
        }
        Ok(RunningNorm::from_parts(count, mean, m2).with_epsilon(epsilon[0]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::AdamConfig;
    use proptest::prelude::*;
    use rand::Rng;

    /// A file holding one of each kind of entry under `p.`, and what went in.
    fn sample() -> (TensorFile, ChaCha8Rng, Adam, RunningNorm) {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        rng.set_stream(5);
        let _: [u64; 3] = rng.random();
        let mut adam = Adam::new(AdamConfig::default(), 3);
        let mut params = [1.0, 2.0, 3.0];
        adam.step(&mut params, &[0.1, -0.2, 0.3]);
        let mut norm = RunningNorm::new(2).with_epsilon(1e-6);
        norm.update(&[1.0, 2.0, 0.3, -7.0, 0.125, 1e-3]);
        let mut file = TensorFile::new();
        let mut w = StateWriter::new(&mut file, "p.");
        w.vector("params", &params).unwrap();
        w.scalar("clip", 10.0).unwrap();
        w.rng("rng", &rng);
        w.adam("adam", &adam).unwrap();
        w.running_norm("norm", &norm);
        w.json("config", &AdamConfig::default()).unwrap();
        (file, rng, adam, norm)
    }

    #[test]
    fn every_kind_of_entry_round_trips_exactly_through_bytes() {
        let (file, rng, adam, norm) = sample();
        let back = TensorFile::from_bytes(&file.to_bytes().unwrap(), "state").unwrap();
        let r = StateReader::new(&back, "p.");
        assert_eq!(r.scalar("clip").unwrap(), 10.0);
        let mut restored = r.rng("rng").unwrap();
        assert_eq!(restored, rng);
        assert_eq!(restored.random::<u64>(), rng.clone().random::<u64>());
        let fresh = Adam::new(AdamConfig::default(), 3);
        assert_eq!(r.adam("adam", &fresh).unwrap(), adam);
        let back_norm = r.running_norm("norm", 2).unwrap();
        assert_eq!(back_norm.count(), norm.count());
        assert_eq!(back_norm.mean(), norm.mean());
        assert_eq!(back_norm.m2(), norm.m2());
        assert_eq!(back_norm.epsilon(), norm.epsilon());
        assert_eq!(r.text("adam.t").unwrap(), "1");
        assert!(r.text("config").unwrap().starts_with('{'));
        // The names in the file are the ones the checkpoint format documents.
        let names: Vec<&str> = back.names().collect();
        assert_eq!(names, ["p.adam.m", "p.adam.v", "p.clip", "p.params"]);
        let keys: Vec<&str> = back.metadata_map().keys().map(String::as_str).collect();
        assert_eq!(
            keys,
            [
                "p.adam.t",
                "p.config",
                "p.norm.count",
                "p.norm.epsilon",
                "p.norm.m2",
                "p.norm.mean",
                "p.rng.seed",
                "p.rng.stream",
                "p.rng.word_pos"
            ]
        );
    }

    #[test]
    fn malformed_entries_are_errors_naming_file_and_entry() {
        let (mut file, ..) = sample();
        file.set_metadata("p.rng.seed", "abc");
        file.set_metadata("p.adam.t", "-1");
        file.set_metadata("p.norm.mean", "zz 00");
        let r = StateReader::new(&file, "p.");
        let msg = |e: TensorFileError| e.to_string();
        assert_eq!(
            msg(r.rng("rng").unwrap_err()),
            "<memory>: metadata `p.rng.seed`: expected 64 hexadecimal digits"
        );
        let fresh = Adam::new(AdamConfig::default(), 3);
        assert!(msg(r.adam("adam", &fresh).unwrap_err())
            .contains("`p.adam.t`: `-1` is not a valid number"));
        assert!(msg(r.running_norm("norm", 2).unwrap_err())
            .contains("`p.norm.mean`: expected hexadecimal"));
        assert!(
            msg(r.f64s("norm.m2", 3).unwrap_err()).contains("`p.norm.m2`: 2 values, expected 3")
        );
        assert!(msg(r.text("absent").unwrap_err()).contains("`p.absent`: missing"));
        let other = Adam::new(AdamConfig::default(), 4);
        assert!(msg(r.adam("adam", &other).unwrap_err())
            .contains("`p.adam.m` has shape [3], expected [4]"));
        assert!(matches!(
            r.vector("nope", 1),
            Err(TensorFileError::MissingTensor { .. })
        ));
        assert!(matches!(
            r.scalar("params"),
            Err(TensorFileError::Shape { .. })
        ));
    }

    #[test]
    fn out_of_range_state_is_an_error_naming_the_entry() {
        let cases = [
            ("p.adam.t", "18446744073709551615"),
            ("p.rng.word_pos", "340282366920938463463374607431768211455"),
            ("p.norm.count", "18446744073709551615"),
            ("p.norm.mean", "7ff8000000000000 0000000000000000"),
            ("p.norm.m2", "bff0000000000000 0000000000000000"),
            ("p.norm.epsilon", "bff0000000000000"),
            ("p.norm.epsilon", "0000000000000000"),
        ];
        for (key, value) in cases {
            let (mut file, ..) = sample();
            file.set_metadata(key, value);
            let r = StateReader::new(&file, "p.");
            let fresh = Adam::new(AdamConfig::default(), 3);
            let err = r
                .adam("adam", &fresh)
                .and_then(|_| r.rng("rng"))
                .and_then(|_| r.running_norm("norm", 2))
                .unwrap_err()
                .to_string();
            assert!(err.contains(&format!("`{key}`")), "{key} = {value}: {err}");
        }
        for (name, value) in [("p.adam.m", f32::NAN), ("p.adam.v", -1.0)] {
            let (file, ..) = sample();
            let mut edited = TensorFile::new();
            for n in file.names() {
                let t = file.tensor(n).unwrap();
                let mut data = t.data.clone();
                if n == name {
                    data[0] = value;
                }
                edited.insert(n, t.shape.clone(), data).unwrap();
            }
            let r = StateReader::new(&edited, "p.");
            let err = r.adam("adam", &Adam::new(AdamConfig::default(), 3));
            let err = err.unwrap_err().to_string();
            assert!(err.contains(&format!("`{name}`")), "{name}: {err}");
        }
    }

    fn f64_vectors() -> impl Strategy<Value = Vec<f64>> {
        prop::collection::vec(any::<f64>(), 0..8)
    }

    proptest! {
        #[test]
        fn any_f64_reads_back_to_the_same_bits(values in f64_vectors()) {
            let mut file = TensorFile::new();
            StateWriter::new(&mut file, "").f64s("x", &values);
            let back = StateReader::new(&file, "").f64s("x", values.len()).unwrap();
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            prop_assert_eq!(bits(&back), bits(&values));
        }
    }
}
