//! The colours of every picture: one small palette, so that a frame is exactly one GIF
//! frame (an index per pixel) and the same state gives the same bytes everywhere.

use super::canvas::Rgb;

/// The background.
pub const BACKGROUND: Rgb = [255, 255, 255];
/// The ground line and the acrobot's goal line.
pub const GROUND: Rgb = [40, 40, 40];
/// Ground marks, the car's track edges and the quadrotor's shadow.
pub const FAINT: Rgb = [200, 200, 200];
/// The car's target path.
pub const PATH: Rgb = [150, 150, 150];
/// The path the car drove (its rear axle's trace).
pub const TRACE: Rgb = [30, 90, 220];
/// The car's body, the quadrotor's front rotor, Hopper's and Walker's right leg.
pub const ACCENT: Rgb = [220, 40, 40];
/// Links, arms and torsos.
pub const BODY: Rgb = [0, 150, 160];
/// Walker's left leg and the quadrotor's other rotors.
pub const SECOND: Rgb = [240, 150, 30];
/// Joints and pivots.
pub const JOINT: Rgb = [20, 20, 20];
/// The goal (the quadrotor's hover target, the car's path end).
pub const GOAL: Rgb = [40, 170, 70];

/// Every colour a picture uses; a GIF's global palette.
pub const PALETTE: [Rgb; 10] = [
    BACKGROUND, GROUND, FAINT, PATH, TRACE, ACCENT, BODY, SECOND, JOINT, GOAL,
];

/// The index of `color` in [`PALETTE`], if it is one of them.
pub fn palette_index(color: Rgb) -> Option<u8> {
    PALETTE.iter().position(|c| *c == color).map(|i| i as u8)
}
