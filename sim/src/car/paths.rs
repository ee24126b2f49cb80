//! The named target paths, embedded from `sim/data/paths/*.csv` (`x,y` waypoints in metres).

use serde::{Deserialize, Serialize};

use super::spline::CubicSpline2D;
use crate::error::ConfigError;

/// A named target path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum PathName {
    /// The course of PythonRobotics' `stanley_controller.py` (full-size car scale, ~190 m).
    #[default]
    Pythonrobotics,
    /// Path I, hardware scale: an S-curve (one sine period of amplitude 0.8 m over 6 m,
    /// 1 m straights before and after; tightest radius ≈ 1.1 m).
    PathI,
    /// Path II, hardware scale: a stadium loop (3 m straights, 1 m radius half circles), one
    /// lap counter-clockwise plus 1 m (≈ 13.3 m).
    PathIi,
}

impl PathName {
    /// The name as written in configs (`pythonrobotics`, `path-i`, `path-ii`).
    pub fn as_str(self) -> &'static str {
        match self {
            PathName::Pythonrobotics => "pythonrobotics",
            PathName::PathI => "path-i",
            PathName::PathIi => "path-ii",
        }
    }

    /// The embedded waypoint file.
    pub fn waypoint_csv(self) -> &'static str {
        match self {
            PathName::Pythonrobotics => include_str!("../../data/paths/pythonrobotics.csv"),
            PathName::PathI => include_str!("../../data/paths/path-i.csv"),
            PathName::PathIi => include_str!("../../data/paths/path-ii.csv"),
        }
    }

    /// Parses the waypoints: lines `x,y`; `#` comments and the `x,y` header skipped.
    ///
    /// # Errors
    /// [`ConfigError::PathData`] naming the line of a malformed entry, or if fewer than two
    /// waypoints are found.
    pub fn waypoints(self) -> Result<(Vec<f64>, Vec<f64>), ConfigError> {
        let name = self.as_str();
        let (mut xs, mut ys) = (Vec::new(), Vec::new());
        for (i, line) in self.waypoint_csv().lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') || line == "x,y" {
                continue;
            }
            let err = |message: String| ConfigError::PathData {
                name,
                line: i + 1,
                message,
            };
            let mut cells = line.split(',');
            let mut cell = |col: &str| -> Result<f64, ConfigError> {
                let c = cells
                    .next()
                    .ok_or_else(|| err(format!("missing column {col}")))?;
                c.trim()
                    .parse::<f64>()
                    .map_err(|_| err(format!("column {col}: `{c}` is not a number")))
            };
            xs.push(cell("x")?);
            ys.push(cell("y")?);
        }
        if xs.len() < 2 {
            return Err(ConfigError::PathData {
                name,
                line: 0,
                message: format!("{} waypoints, expected at least 2", xs.len()),
            });
        }
        Ok((xs, ys))
    }

    /// The cubic spline through the waypoints.
    ///
    /// # Errors
    /// As [`PathName::waypoints`].
    pub fn spline(self) -> Result<CubicSpline2D, ConfigError> {
        let (x, y) = self.waypoints()?;
        Ok(CubicSpline2D::new(&x, &y))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_named_path_parses_and_has_expected_length() {
        for (p, lo, hi) in [
            (PathName::Pythonrobotics, 150.0, 260.0),
            (PathName::PathI, 8.0, 11.0),
            (PathName::PathIi, 12.0, 14.5),
        ] {
            let len = p.spline().unwrap().length();
            assert!(len > lo && len < hi, "{}: {len}", p.as_str());
        }
    }
}
