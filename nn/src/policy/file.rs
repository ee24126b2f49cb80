//! A [`Policy`] in a safetensors file: [`Policy::write_to`], and [`Policy::read_from`],
//! which checks every entry before the policy can act.

use std::path::Path;

use super::acting::OBS_EPS;
use super::{Policy, PolicyAction};
use crate::error::TensorFileError;
use crate::limits::{check_log_std, check_obs_clip, MAX_LAYER_WIDTH};
use crate::running_norm::{check_parts, BadPart, RunningNorm};
use crate::tensor_file::TensorFile;

impl Policy {
    /// Stores the policy in `file` (see the type's docs for names).
    ///
    /// # Errors
    /// [`TensorFileError::Duplicate`] if `file` already holds one of the names.
    pub fn write_to(&self, file: &mut TensorFile) -> Result<(), TensorFileError> {
        let d = self.obs_dim();
        file.insert_mlp("", &self.net)?;
        if !self.log_std.is_empty() {
            file.insert("log_std", vec![self.log_std.len()], self.log_std.clone())?;
        }
        let (mut mean, mut var) = (vec![0.0; d], vec![0.0; d]);
        self.obs_norm.mean_var_into(&mut mean, &mut var);
        file.insert("obs_mean", vec![d], mean)?;
        file.insert("obs_var", vec![d], var)?;
        file.set_metadata("llpm.kind", "policy");
        file.set_metadata("llpm.action", &self.action.to_text());
        file.set_metadata("llpm.obs_clip", &format!("{:e}", self.obs_clip));
        file.set_metadata("llpm.obs_eps", &format!("{OBS_EPS:e}"));
        file.set_metadata("llpm.obs_count", &self.obs_norm.count().to_string());
        // The exact f64 statistics, so that a policy read back (by an actor process, or
        // from a checkpoint) normalises bit for bit as the learner's does.
        file.set_metadata("llpm.obs_mean_f64", &join_f64(self.obs_norm.mean()));
        file.set_metadata("llpm.obs_m2_f64", &join_f64(self.obs_norm.m2()));
        Ok(())
    }

    /// Reads a policy written by [`Policy::write_to`], checking every entry, so that the
    /// policy returned can act on any observations without a panic.
    ///
    /// # Errors
    /// A [`TensorFileError`] naming the file and the tensor or metadata key at fault: a
    /// missing entry, a wrong shape, a network beyond [`MAX_LAYERS`](crate::MAX_LAYERS) ×
    /// [`MAX_LAYER_WIDTH`](crate::MAX_LAYER_WIDTH) or that does not fit the action space, a
    /// non-finite parameter, a log-std beyond ±[`MAX_ABS_LOG_STD`](crate::MAX_ABS_LOG_STD),
    /// a clip that is not positive and finite, or normaliser statistics out of range (a count
    /// above 2^53, non-finite means, negative or non-finite variances, an epsilon outside
    /// (0, 1]).
    pub fn read_from(file: &TensorFile) -> Result<Self, TensorFileError> {
        let bad = |key: &str, reason: String| TensorFileError::Metadata {
            source_name: file.source_name().to_string(),
            key: key.to_string(),
            reason,
        };
        let text = |key: &str| {
            file.metadata(key)
                .ok_or_else(|| bad(key, "missing (is this an llpm policy file?)".into()))
        };
        if text("llpm.kind")? != "policy" {
            return Err(bad("llpm.kind", "expected `policy`".into()));
        }
        let action_text = text("llpm.action")?;
        let action = PolicyAction::from_text(action_text).ok_or_else(|| {
            bad(
                "llpm.action",
                format!("`{action_text}`, expected `continuous:N` or `discrete:N` with N in 1..={MAX_LAYER_WIDTH}"),
            )
        })?;
        let number = |key: &str| -> Result<f64, TensorFileError> {
            text(key)?
                .parse()
                .map_err(|_| bad(key, "not a number".into()))
        };
        let obs_clip = number("llpm.obs_clip")? as f32;
        check_obs_clip(obs_clip).map_err(|reason| bad("llpm.obs_clip", reason))?;
        let obs_eps = number("llpm.obs_eps")?;
        let count_text = text("llpm.obs_count")?;
        let count: u64 = count_text.parse().map_err(|_| {
            bad(
                "llpm.obs_count",
                format!("`{count_text}`, expected a whole number ≥ 0"),
            )
        })?;
        let net = file.finite_mlp("")?;
        if net.output_dim() != action.head_dim() {
            return Err(bad(
                "llpm.action",
                format!(
                    "{action_text} needs {} network outputs, the network has {}",
                    action.head_dim(),
                    net.output_dim()
                ),
            ));
        }
        let d = net.input_dim();
        let log_std = match action {
            PolicyAction::Continuous { act_dim } => {
                let log_std = file.tensor_with_shape("log_std", &[act_dim])?;
                check_log_std(log_std).map_err(|reason| file.value_error("log_std", reason))?;
                log_std.to_vec()
            }
            PolicyAction::Discrete { .. } => Vec::new(),
        };
        let mean = file.tensor_with_shape("obs_mean", &[d])?;
        let var = file.tensor_with_shape("obs_var", &[d])?;
        let exact = |key: &str| -> Result<Option<Vec<f64>>, TensorFileError> {
            let Some(text) = file.metadata(key) else {
                return Ok(None);
            };
            let values = text
                .split(',')
                .map(str::parse::<f64>)
                .collect::<Result<Vec<_>, _>>()
                .map_err(|_| bad(key, "expected comma-separated numbers".into()))?;
            if values.len() != d {
                return Err(bad(key, format!("{} values, expected {d}", values.len())));
            }
            Ok(Some(values))
        };
        let (mean_key, m2_key) = ("llpm.obs_mean_f64", "llpm.obs_m2_f64");
        let (mean, m2, keys) = match (exact(mean_key)?, exact(m2_key)?) {
            (Some(mean), Some(m2)) => (mean, m2, [mean_key, m2_key]),
            _ => {
                file.check_finite("obs_mean", mean)?;
                if let Some(i) = var.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
                    let reason = format!("entry {i} is {}, expected a finite variance ≥ 0", var[i]);
                    return Err(file.value_error("obs_var", reason));
                }
                let m2 = var.iter().map(|&v| v as f64 * count as f64).collect();
                (
                    mean.iter().map(|&m| m as f64).collect(),
                    m2,
                    ["obs_mean", "obs_var"],
                )
            }
        };
        if let Err((part, reason)) = check_parts(count, &mean, &m2, obs_eps) {
            let key = match part {
                BadPart::Count => "llpm.obs_count",
                BadPart::Mean => keys[0],
                BadPart::M2 => keys[1],
                BadPart::Epsilon => "llpm.obs_eps",
            };
            return Err(bad(key, reason));
        }
        Ok(Self {
            net,
            log_std,
            action,
            obs_norm: RunningNorm::from_parts(count, mean, m2).with_epsilon(obs_eps),
            obs_clip,
        })
    }

    /// Saves the policy atomically to `path`, with extra metadata entries (e.g. `llpm.env`).
    ///
    /// # Errors
    /// As [`TensorFile::save`].
    pub fn save(
        &self,
        path: impl AsRef<Path>,
        metadata: &[(&str, &str)],
    ) -> Result<(), TensorFileError> {
        let mut file = TensorFile::new();
        self.write_to(&mut file)?;
        for (k, v) in metadata {
            file.set_metadata(k, v);
        }
        file.save(path)
    }

    /// Loads a policy file, returning the policy and the file (for its metadata).
    ///
    /// # Errors
    /// As [`TensorFile::open`] and [`Policy::read_from`].
    pub fn load(path: impl AsRef<Path>) -> Result<(Self, TensorFile), TensorFileError> {
        let file = TensorFile::open(path)?;
        let policy = Self::read_from(&file)?;
        Ok((policy, file))
    }
}

/// Numbers joined by commas, each printed so that it parses back to the same `f64`.
fn join_f64(values: &[f64]) -> String {
    values
        .iter()
        .map(|v| format!("{v:?}"))
        .collect::<Vec<_>>()
        .join(",")
}
