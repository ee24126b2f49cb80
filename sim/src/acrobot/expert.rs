//! [`AcrobotExpert`]: energy-pumping swing-up by short exhaustive look-ahead on the exact model.

use super::env::{
    Acrobot, AVAIL_TORQUE, GRAVITY, LINK_COM_POS_1, LINK_COM_POS_2, LINK_LENGTH_1, LINK_MASS_1,
    LINK_MASS_2, LINK_MOI,
};
use crate::env::{Env, Expert};

/// Energy-based swing-up for [`Acrobot`].
///
/// At each step it reads the env's physical state and tries every torque sequence of
/// `depth` steps on the exact Acrobot model (`3^depth` leaves). A sequence that reaches the
/// goal height scores highest (earlier is better); otherwise a leaf scores its total
/// mechanical energy (links' kinetic + potential energy, zero when hanging at rest) plus
/// `height_weight ×` tip height, so the controller pumps energy into the swing and steers it
/// up once there is enough. The first torque of the best sequence is applied; ties go to the
/// lowest action index, so the expert is deterministic.
#[derive(Debug, Clone)]
pub struct AcrobotExpert {
    /// Look-ahead depth in steps (each 0.2 s).
    pub depth: usize,
    /// Weight of tip height (link lengths) against energy (J) in the leaf score.
    pub height_weight: f64,
}

impl Default for AcrobotExpert {
    fn default() -> Self {
        Self {
            depth: 4,
            height_weight: 2.0,
        }
    }
}

impl AcrobotExpert {
    /// Total mechanical energy (J) of a physical state, zero when hanging at rest.
    pub fn energy(s: &[f64; 4]) -> f64 {
        let (m1, m2, l1, lc1, lc2, i) = (
            LINK_MASS_1,
            LINK_MASS_2,
            LINK_LENGTH_1,
            LINK_COM_POS_1,
            LINK_COM_POS_2,
            LINK_MOI,
        );
        let (t1, t2, w1, w2) = (s[0], s[1], s[2], s[3]);
        let d11 = m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * t2.cos()) + 2.0 * i;
        let d12 = m2 * (lc2 * lc2 + l1 * lc2 * t2.cos()) + i;
        let d22 = m2 * lc2 * lc2 + i;
        let kinetic = 0.5 * d11 * w1 * w1 + d12 * w1 * w2 + 0.5 * d22 * w2 * w2;
        let y1 = -lc1 * t1.cos();
        let y2 = -l1 * t1.cos() - lc2 * (t1 + t2).cos();
        let potential = m1 * GRAVITY * (y1 + lc1) + m2 * GRAVITY * (y2 + l1 + lc2);
        kinetic + potential
    }

    fn search(&self, s: &[f64; 4], depth: usize) -> f64 {
        let mut best = f64::NEG_INFINITY;
        for &torque in &AVAIL_TORQUE {
            let ns = Acrobot::next_state(s, torque);
            let score = if Acrobot::tip_height(&ns) > 1.0 {
                1e6 * (depth as f64 + 1.0)
            } else if depth <= 1 {
                Self::energy(&ns) + self.height_weight * Acrobot::tip_height(&ns)
            } else {
                self.search(&ns, depth - 1)
            };
            best = best.max(score);
        }
        best
    }
}

impl Expert<Acrobot> for AcrobotExpert {
    fn act(&mut self, env: &Acrobot, _obs: &[f32], action_out: &mut [f32]) {
        assert_eq!(action_out.len(), env.spec().action_dim());
        let s = env.physical_state();
        let mut best = (f64::NEG_INFINITY, 1usize);
        for (index, &torque) in AVAIL_TORQUE.iter().enumerate() {
            let ns = Acrobot::next_state(&s, torque);
            let score = if Acrobot::tip_height(&ns) > 1.0 {
                1e6 * (self.depth as f64 + 1.0) * 2.0
            } else if self.depth <= 1 {
                Self::energy(&ns) + self.height_weight * Acrobot::tip_height(&ns)
            } else {
                self.search(&ns, self.depth - 1)
            };
            if score > best.0 {
                best = (score, index);
            }
        }
        action_out[0] = best.1 as f32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::run_expert_episode;

    /// Mean and longest episode length of the expert over `episodes` resets seeded
    /// `0..episodes`.
    fn mean_expert_steps(expert: &mut AcrobotExpert, episodes: u64) -> (f64, usize) {
        let mut env = Acrobot::new();
        let (mut total, mut worst) = (0usize, 0usize);
        for seed in 0..episodes {
            let mut steps = 0;
            run_expert_episode(&mut env, expert, seed, |_, _| steps += 1);
            total += steps;
            worst = worst.max(steps);
        }
        (total as f64 / episodes as f64, worst)
    }

    #[test]
    fn energy_is_zero_hanging_at_rest_and_39_2_upright() {
        assert!(AcrobotExpert::energy(&[0.0; 4]).abs() < 1e-12);
        let top = AcrobotExpert::energy(&[std::f64::consts::PI, 0.0, 0.0, 0.0]);
        assert!((top - 39.2).abs() < 1e-9, "{top}");
    }

    #[test]
    fn expert_reaches_goal_within_90_steps_on_average() {
        let (mean, worst) = mean_expert_steps(&mut AcrobotExpert::default(), 20);
        eprintln!("acrobot expert: mean {mean} steps, worst {worst} over 20 seeds");
        assert!(mean <= 90.0, "mean {mean}");
    }

    #[test]
    #[ignore = "measurement: cargo test --release -p llpm-sim -- --ignored acrobot_expert_100"]
    fn acrobot_expert_100_seed_measurement() {
        let (mean, worst) = mean_expert_steps(&mut AcrobotExpert::default(), 100);
        eprintln!("acrobot expert over 100 seeds: mean {mean} steps, worst {worst}");
        assert!(mean <= 90.0);
    }
}
