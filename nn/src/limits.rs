//! The largest networks and values a file or message may describe: a decoder checks these
//! before it allocates, so that no metadata can ask for an absurd amount of memory.

/// Widest layer (inputs or outputs of one `Linear`) a file may describe. llpm's networks
/// are at most a few hundred wide; 4096 leaves room and bounds a layer at 64 MiB of f32.
pub const MAX_LAYER_WIDTH: usize = 4096;

/// Most `Linear` layers a network in a file may have (hidden layers + the output layer).
pub const MAX_LAYERS: usize = 16;

/// Largest `|log_std|` a policy file may hold: `exp(±20)` spans 2e-9 to 5e8, far beyond
/// any action scale, and keeps every log-probability finite in f32.
pub const MAX_ABS_LOG_STD: f32 = 20.0;

/// Whether `sizes` (input width, then each layer's output width) is a network shape a file
/// may describe: 2 to `MAX_LAYERS + 1` entries, each in `1..=MAX_LAYER_WIDTH`. Within these
/// bounds every parameter count fits in `usize` (at most 16 · 4096 · 4097 values).
///
/// # Errors
/// What is wrong and what was expected, for a metadata error message.
pub fn check_layer_sizes(sizes: &[usize]) -> Result<(), String> {
    if sizes.len() < 2 || sizes.len() > MAX_LAYERS + 1 {
        return Err(format!(
            "layer_sizes {sizes:?}: {} layers, expected 1 to {MAX_LAYERS}",
            sizes.len().saturating_sub(1)
        ));
    }
    if let Some(&bad) = sizes.iter().find(|&&s| s == 0 || s > MAX_LAYER_WIDTH) {
        return Err(format!(
            "layer_sizes {sizes:?}: width {bad}, expected every width in 1..={MAX_LAYER_WIDTH}"
        ));
    }
    Ok(())
}

/// Checks a policy's log-std: no entry NaN or beyond ±[`MAX_ABS_LOG_STD`].
///
/// # Errors
/// The first entry at fault and what was expected, for a value error message.
pub fn check_log_std(log_std: &[f32]) -> Result<(), String> {
    if let Some(i) = log_std
        .iter()
        .position(|v| v.is_nan() || v.abs() > MAX_ABS_LOG_STD)
    {
        return Err(format!(
            "entry {i} is {}, expected a value in ±{MAX_ABS_LOG_STD}",
            log_std[i]
        ));
    }
    Ok(())
}

/// Checks a policy's observation clip: finite and > 0.
///
/// # Errors
/// The clip and what was expected, for a value error message.
pub fn check_obs_clip(obs_clip: f32) -> Result<(), String> {
    if !(obs_clip.is_finite() && obs_clip > 0.0) {
        return Err(format!("{obs_clip}, expected a finite clip > 0"));
    }
    Ok(())
}

/// Index and value of the first non-finite entry of `values`, if any.
pub(crate) fn first_non_finite(values: &[f32]) -> Option<(usize, f32)> {
    values
        .iter()
        .position(|v| !v.is_finite())
        .map(|i| (i, values[i]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layer_sizes_are_bounded_in_count_and_width() {
        assert!(check_layer_sizes(&[3, 64, 64, 1]).is_ok());
        assert!(check_layer_sizes(&[MAX_LAYER_WIDTH; MAX_LAYERS + 1]).is_ok());
        for bad in [
            vec![],
            vec![3],
            vec![3, 0, 1],
            vec![3, MAX_LAYER_WIDTH + 1, 1],
            vec![usize::MAX, 2],
            vec![2; MAX_LAYERS + 2],
        ] {
            let err = check_layer_sizes(&bad).unwrap_err();
            assert!(err.contains("expected"), "{bad:?}: {err}");
        }
        assert_eq!(
            first_non_finite(&[0.0, 1.0, f32::NAN]).map(|p| p.0),
            Some(2)
        );
        assert_eq!(first_non_finite(&[0.0, -1e30]), None);
    }

    #[test]
    fn log_std_and_obs_clip_are_bounded() {
        assert!(check_log_std(&[-MAX_ABS_LOG_STD, 0.0, MAX_ABS_LOG_STD]).is_ok());
        let err = check_log_std(&[0.0, f32::NAN]).unwrap_err();
        assert!(err.starts_with("entry 1 is NaN"), "{err}");
        assert!(check_log_std(&[MAX_ABS_LOG_STD + 1.0]).is_err());
        assert!(check_obs_clip(10.0).is_ok());
        for bad in [0.0, -1.0, f32::INFINITY, f32::NAN] {
            assert!(check_obs_clip(bad).is_err(), "{bad}");
        }
    }
}
