//! The range checks the `[proxy]` and `[gaifo]` tables share: each returns the text of what
//! was expected, or `None` when the value is in range.

use llpm_nn::{MAX_LAYERS, MAX_LAYER_WIDTH};

/// Largest minibatch (of expert transitions, or of each half of a discriminator batch).
pub const MAX_BATCH_SIZE: usize = 1 << 20;

/// Hidden widths: at most `MAX_LAYERS − 1` layers (the output layer is the last), each of
/// 1 to `MAX_LAYER_WIDTH` units, so that every network built from them can be stored and
/// read back.
pub(crate) fn hidden(widths: &[usize]) -> Option<&'static str> {
    let ok =
        widths.len() < MAX_LAYERS && widths.iter().all(|&w| (1..=MAX_LAYER_WIDTH).contains(&w));
    (!ok).then_some("expected at most 15 hidden layers, each of 1 to 4096 units")
}

/// `x` finite and in `[lo, hi]` (with `lo` excluded when `open_low`).
pub(crate) fn in_range(x: f32, lo: f32, open_low: bool, hi: f32) -> bool {
    let low_ok = if open_low { x > lo } else { x >= lo };
    low_ok && x <= hi && x.is_finite()
}

/// A learning rate: finite, in (0, 1].
pub(crate) fn lr(x: f32) -> Option<&'static str> {
    (!in_range(x, 0.0, true, 1.0)).then_some("expected a learning rate in (0, 1]")
}

/// A batch size: 1 to `MAX_BATCH_SIZE`.
pub(crate) fn batch(n: usize) -> Option<&'static str> {
    (!(1..=MAX_BATCH_SIZE).contains(&n)).then_some("expected 1 to 1048576 (2^20)")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_the_limits_they_check() {
        assert!(hidden(&[1; MAX_LAYERS - 1]).is_none());
        assert!(hidden(&[1; MAX_LAYERS])
            .unwrap()
            .contains(&(MAX_LAYERS - 1).to_string()));
        assert!(hidden(&[MAX_LAYER_WIDTH + 1])
            .unwrap()
            .contains(&MAX_LAYER_WIDTH.to_string()));
        assert!(batch(MAX_BATCH_SIZE).is_none());
        assert!(batch(MAX_BATCH_SIZE + 1)
            .unwrap()
            .contains(&MAX_BATCH_SIZE.to_string()));
        assert!(lr(1.0).is_none() && lr(0.0).is_some() && lr(f32::NAN).is_some());
    }
}
