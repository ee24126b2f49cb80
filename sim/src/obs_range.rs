//! [`obs_ranges`]: per observation entry, the range an env's observations stay within: what a
//! learner accepts from an actor (a batch outside is refused) and what it clips observations
//! to before its running normaliser sees them.
//!
//! Each range is an envelope the simulator cannot leave (a clip, a wrap, a termination that
//! ends the episode one step past its bound), widened by a margin so that no honest
//! observation, terminal ones included, falls outside; it is far tighter than the transport's
//! ±1e9 bound on any value.

use std::f64::consts::PI;

use crate::car::CarParams;
use crate::{EnvConfig, EnvName};

/// Gaussian observation noise is taken to stay within this many standard deviations
/// (beyond 10 σ: a chance below 1e-23 per value).
const NOISE_SIGMAS: f64 = 10.0;

/// Quadrotor: position error (m; the episode ends beyond 5 m), velocity (m/s), body rates
/// (rad/s; the episode ends beyond 20 rad/s), pitch (rad; ends beyond 1.2 rad), yaw (wrapped
/// to [−π, π)). Roll has a heavy tail on a crash's last step, where the Euler angles pass
/// through gimbal lock (1045 rad in 364k random-action episodes): its bound is loose.
const QUAD_POSITION_M: f64 = 50.0;
const QUAD_VELOCITY_MPS: f64 = 100.0;
const QUAD_ROLL_RAD: f64 = 1e6;
const QUAD_PITCH_RAD: f64 = 2.0 * PI;
const QUAD_RATE_RADPS: f64 = 200.0;

/// Hopper and Walker: joint positions (m or rad: joint limits, a fall ends the episode) and
/// velocities (clipped to ±10 in the observation).
const STANDING_QPOS: f64 = 50.0;
const STANDING_QVEL: f64 = 10.0;

/// The `(low, high)` range of each of the `obs_dim` observation entries of the env `config`
/// describes (see the module's doc for the envelopes).
///
/// # Examples
/// ```
/// let config = llpm_sim::EnvConfig::named("acrobot")?;
/// let ranges = llpm_sim::obs_ranges(&config, 6);
/// assert_eq!(ranges.len(), 6);
/// assert!(ranges[0].0 <= -1.0 && ranges[0].1 >= 1.0);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn obs_ranges(config: &EnvConfig, obs_dim: usize) -> Vec<(f32, f32)> {
    let sym = |b: f64| (-b, b);
    let ranges: Vec<(f64, f64)> = match config.name {
        // cos/sin of the two angles, then θ̇1 clipped to ±4π and θ̇2 to ±9π.
        EnvName::Acrobot => vec![
            sym(1.0),
            sym(1.0),
            sym(1.0),
            sym(1.0),
            sym(4.0 * PI),
            sym(9.0 * PI),
        ],
        EnvName::Car => {
            let p = CarParams::from_config(&config.car);
            let noise = config.car.obs_noise_std.map(|s| NOISE_SIGMAS * s.abs());
            let (vt, vmax) = (p.target_speed_mps, p.max_speed_mps);
            // Off the track ends the episode, at most one period's travel past its edge.
            let lateral = 2.0 * (p.track_half_width_m + p.reset_lateral_m + vmax * p.dt_s);
            vec![
                (vt - vmax - noise[0], vt + noise[0]),
                sym(PI + noise[1]),
                sym(lateral + noise[2]),
                (-noise[3], vmax + noise[3]),
            ]
        }
        EnvName::Quadrotor => {
            let mut r = vec![sym(QUAD_POSITION_M); 3];
            r.extend([sym(QUAD_VELOCITY_MPS); 3]);
            r.extend([sym(QUAD_ROLL_RAD), sym(QUAD_PITCH_RAD), sym(PI)]);
            r.extend([sym(QUAD_RATE_RADPS); 3]);
            r
        }
        EnvName::HopperStanding | EnvName::WalkerStanding => {
            // qpos without the root's x (nq − 1 entries), then qvel (nq).
            let positions = obs_dim.saturating_sub(1) / 2;
            (0..obs_dim)
                .map(|i| {
                    sym(if i < positions {
                        STANDING_QPOS
                    } else {
                        STANDING_QVEL
                    })
                })
                .collect()
        }
    };
    // A relative margin, so that rounding to f32 never takes a value past its bound.
    let widen = |v: f64| (v + v.abs() * 1e-3) as f32;
    let mut out: Vec<(f32, f32)> = ranges
        .into_iter()
        .map(|(lo, hi)| (-widen(-lo), widen(hi)))
        .collect();
    // An env whose width differs from the table's (none of llpm's) gets no range rather than
    // a wrong one.
    if out.len() != obs_dim {
        out.clear();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{AnyEnv, Env};
    use rand::{Rng, SeedableRng};

    /// Every env, driven by uniformly random actions through many episodes (terminations,
    /// truncations and resets included), observes within its ranges.
    #[test]
    fn random_actions_keep_every_env_within_its_observation_ranges() {
        let mut configs: Vec<EnvConfig> = [
            "acrobot",
            "car",
            "quadrotor",
            "hopper-standing",
            "walker-standing",
        ]
        .iter()
        .map(|n| EnvConfig::named(n).unwrap())
        .collect();
        let mut hardware = EnvConfig::named("car").unwrap();
        hardware.car.params = crate::CarParamSet::Hardware;
        hardware.car.obs_noise_std = [0.01, 0.01, 0.005, 0.01];
        configs.push(hardware);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for config in configs {
            let mut env = AnyEnv::from_config(&config).unwrap();
            let d = env.spec().obs_dim();
            let ranges = obs_ranges(&config, d);
            assert_eq!(ranges.len(), d, "{:?}", config.name);
            let mut obs = vec![0.0f32; d];
            let mut action = vec![0.0f32; env.spec().action_dim()];
            let discrete = env.spec().action_space.discrete_n();
            env.reset(Some(1), &mut obs);
            let (mut ends, mut worst) = (0, 0.0f32);
            for step in 0..20_000 {
                for (i, (&v, &(lo, hi))) in obs.iter().zip(&ranges).enumerate() {
                    assert!(
                        (lo..=hi).contains(&v),
                        "{:?} step {step}: obs[{i}] = {v} outside [{lo}, {hi}]",
                        config.name
                    );
                    worst = worst.max(v.abs() / hi.abs().max(lo.abs()));
                }
                for a in action.iter_mut() {
                    *a = match discrete {
                        Some(n) => rng.random_range(0..n) as f32,
                        None => rng.random_range(-1.0..=1.0),
                    };
                }
                let info = env.step(&action, &mut obs).unwrap();
                if info.terminated || info.truncated {
                    ends += 1;
                    // The last observation was checked above on the next turn; then reset.
                    for (i, (&v, &(lo, hi))) in obs.iter().zip(&ranges).enumerate() {
                        assert!(
                            (lo..=hi).contains(&v),
                            "{:?}: final obs[{i}] = {v} outside [{lo}, {hi}]",
                            config.name
                        );
                    }
                    env.reset(None, &mut obs);
                }
            }
            assert!(ends > 0, "{:?}: no episode ended", config.name);
            eprintln!(
                "{:?}: {ends} episodes, largest |obs| {:.2} of its bound",
                config.name, worst
            );
        }
    }
}
