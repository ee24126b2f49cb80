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
    use crate::car::spline::SampledPath;

    #[test]
    fn every_named_path_interpolates_its_waypoints_and_is_as_long_as_their_polyline() {
        for p in [PathName::Pythonrobotics, PathName::PathI, PathName::PathIi] {
            let name = p.as_str();
            let (x, y) = p.waypoints().unwrap();
            assert!(x.len() >= 4, "{name}: {} waypoints", x.len());
            let mut chord = vec![0.0];
            for i in 1..x.len() {
                chord.push(chord[i - 1] + (x[i] - x[i - 1]).hypot(y[i] - y[i - 1]));
            }
            let polyline = *chord.last().unwrap();
            let spline = p.spline().unwrap();
            assert!(
                (spline.length() - polyline).abs() <= 1e-9 * polyline,
                "{name}: spline parameter range {} vs polyline {polyline}",
                spline.length()
            );
            for (i, &s) in chord.iter().enumerate() {
                let (sx, sy, _, _) = spline.eval(s);
                assert!(
                    (sx - x[i]).hypot(sy - y[i]) < 1e-9,
                    "{name}: waypoint {i} ({}, {}) but the spline is at ({sx}, {sy})",
                    x[i],
                    y[i]
                );
            }
            // The curve through the waypoints is at least as long as their polyline. Through
            // the dense hardware paths (15, 16 waypoints) it is barely longer: +0.7%, +1.1%
            // (the stadium's bends). The PythonRobotics course has 5 waypoints, 30 to 100 m
            // apart, and its spline swings wide (+9%): its length is pinned to the value
            // measured when this test was written.
            let arc = SampledPath::new(&spline, 0.01).length();
            assert!(
                arc >= polyline * (1.0 - 1e-9),
                "{name}: sampled arc length {arc} shorter than the polyline {polyline}"
            );
            let (lo, hi) = match p {
                PathName::Pythonrobotics => (0.995 * 221.587, 1.005 * 221.587),
                _ => (polyline, 1.015 * polyline),
            };
            assert!(
                (lo..=hi).contains(&arc),
                "{name}: sampled arc length {arc}, expected [{lo}, {hi}] (polyline {polyline})"
            );
        }
    }
}
