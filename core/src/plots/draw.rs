//! What every plot shares: the font (a TrueType file read from the system at run time, see
//! [`FONT_PATHS`]), the colours, axis-label formatting and ranges.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::{bail, Context, Result};
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

/// Where the font for plot text is looked for, in order; the first is Debian's
/// `fonts-dejavu-core`.
pub const FONT_PATHS: [&str; 5] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/truetype/noto/NotoSans-Regular.ttf",
];

pub const FONT: &str = "sans-serif";
pub const CURVE_COLOR: RGBColor = RGBColor(31, 119, 180);
pub const EXPERT_COLOR: RGBColor = RGBColor(44, 160, 44);
pub const RANDOM_COLOR: RGBColor = RGBColor(214, 39, 40);
pub const TRAJ_COLOR: RGBColor = RGBColor(255, 64, 64);

/// `[lo, hi]` widened by `frac` of its span on each side; a zero span becomes `lo ± 1`.
pub fn padded(lo: f64, hi: f64, frac: f64) -> (f64, f64) {
    let span = hi - lo;
    if span > 0.0 {
        (lo - frac * span, hi + frac * span)
    } else {
        let half = if lo.abs() > 0.0 { 0.5 * lo.abs() } else { 1.0 };
        (lo - half, hi + half)
    }
}

/// Minimum and maximum of the finite values, `None` when there are none.
pub fn finite_range(values: &[f32]) -> Option<(f64, f64)> {
    values
        .iter()
        .filter(|v| v.is_finite())
        .fold(None, |acc, &v| {
            let v = v as f64;
            Some(acc.map_or((v, v), |(lo, hi): (f64, f64)| (lo.min(v), hi.max(v))))
        })
}

/// A count for an axis label: `950`, `12k`, `1.5M`.
pub fn format_count(v: f64) -> String {
    let a = v.abs();
    if a >= 1e9 {
        format!("{}G", trim_float(v / 1e9))
    } else if a >= 1e6 {
        format!("{}M", trim_float(v / 1e6))
    } else if a >= 1e3 {
        format!("{}k", trim_float(v / 1e3))
    } else {
        trim_float(v)
    }
}

/// A value for an axis label, with at most three decimals; rounding noise such as
/// `-5.6e-17` (a tick meant to be 0) prints as `0`.
pub fn format_value(v: f64) -> String {
    let a = v.abs();
    if a < 1e-12 {
        "0".into()
    } else if !(1e-3..1e5).contains(&a) {
        format!("{v:.1e}")
    } else {
        trim_float(v)
    }
}

pub fn trim_float(v: f64) -> String {
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.into()
    }
}

pub fn create_parent(out_png: &Path) -> Result<()> {
    match out_png.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {dir:?}"))
        }
        _ => Ok(()),
    }
}

/// Registers the first usable font of [`FONT_PATHS`] as plotters' `sans-serif`, once per
/// process; later calls return the first call's outcome.
pub fn ensure_font() -> Result<()> {
    static REGISTERED: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    let paths: Vec<&Path> = FONT_PATHS.iter().map(Path::new).collect();
    match REGISTERED.get_or_init(|| register_first_font(&paths)) {
        Ok(_) => Ok(()),
        Err(message) => bail!("{message}"),
    }
}

/// Reads the first of `paths` that holds a font and registers it as `sans-serif`. The
/// font's bytes are leaked: plotters keeps a `'static` reference, and this runs once.
pub fn register_first_font(paths: &[&Path]) -> Result<PathBuf, String> {
    let mut tried = Vec::new();
    for path in paths {
        match std::fs::read(path) {
            Ok(bytes) => {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                match register_font(FONT, FontStyle::Normal, bytes) {
                    Ok(()) => return Ok(path.to_path_buf()),
                    Err(_) => tried.push(format!("{path:?} (not a TrueType/OpenType font)")),
                }
            }
            Err(err) => tried.push(format!("{path:?} ({err})")),
        }
    }
    Err(format!(
        "no font for plot text; tried {} (install fonts-dejavu-core)",
        tried.join(", ")
    ))
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];

    /// Asserts `path` is a PNG of at least `min_bytes`.
    pub fn assert_png(path: &Path, min_bytes: usize) {
        let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("reading {path:?}: {e}"));
        assert_eq!(bytes[..8], PNG_SIGNATURE, "{path:?} is not a PNG");
        assert!(
            bytes.len() > min_bytes,
            "{path:?} has {} bytes, expected more than {min_bytes}",
            bytes.len()
        );
    }

    #[test]
    fn font_search_names_every_path_tried() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.ttf"), dir.path().join("b.ttf"));
        std::fs::write(&b, b"not a font").unwrap();
        let message = register_first_font(&[&a, &b]).unwrap_err();
        assert!(
            message.contains("a.ttf") && message.contains("b.ttf\" (not a TrueType"),
            "{message}"
        );
    }

    #[test]
    fn axis_labels_are_short() {
        assert_eq!(format_count(950.0), "950");
        assert_eq!(format_count(12_000.0), "12k");
        assert_eq!(format_count(1_500_000.0), "1.5M");
        assert_eq!(format_value(0.25), "0.25");
        assert_eq!(format_value(-0.0), "0");
        assert_eq!(format_value(-5.6e-17), "0");
        assert_eq!(format_value(2e-4), "2.0e-4");
        assert_eq!(format_value(2.5e6), "2.5e6");
    }
}
