//! Quadrotor rigid-body model ([`QuadrotorParams`]) and its RK4 integration.

use crate::rk4::rk4_step;

/// State size: position (3), velocity (3), roll/pitch/yaw (3), body rates (3).
pub const STATE_DIM: usize = 12;

/// Physical constants of the quadrotor, "+" configuration.
///
/// Defaults are the model of T. Luukkonen, *Modelling and control of quadcopter*, Aalto
/// University, 2011 (Table 1; values from Bresciani, *Modelling, identification and control
/// of a quadrotor helicopter*, Lund University, 2008): `m = 0.468 kg`, `l = 0.225 m`,
/// `k = 2.980e-6 N s²` (thrust per Ω²), `b = 1.140e-7 N m s²` (drag torque per Ω²),
/// `I = diag(4.856e-3, 4.856e-3, 8.801e-3) kg m²`, linear drag `A = 0.25 kg/s` per axis,
/// `g = 9.81 m/s²`. Rotors 1 and 3 lie on the body x axis, 2 and 4 on the y axis; 1 and 3
/// spin opposite to 2 and 4. The rotors' gyroscopic torque (`I_M = 3.357e-5`) is neglected.
#[derive(Debug, Clone, PartialEq)]
pub struct QuadrotorParams {
    /// Mass (kg).
    pub mass_kg: f64,
    /// Rotor distance from the centre of mass (m).
    pub arm_m: f64,
    /// Thrust coefficient `k` (N s²): rotor thrust `k Ω²`.
    pub thrust_coeff: f64,
    /// Drag coefficient `b` (N m s²): rotor reaction torque `b Ω²`.
    pub drag_coeff: f64,
    /// Principal moments of inertia `(Ixx, Iyy, Izz)` (kg m²).
    pub inertia: [f64; 3],
    /// Linear air drag per axis (kg/s).
    pub linear_drag: [f64; 3],
    /// Gravity (m/s²).
    pub gravity: f64,
}

impl Default for QuadrotorParams {
    fn default() -> Self {
        Self {
            mass_kg: 0.468,
            arm_m: 0.225,
            thrust_coeff: 2.980e-6,
            drag_coeff: 1.140e-7,
            inertia: [4.856e-3, 4.856e-3, 8.801e-3],
            linear_drag: [0.25; 3],
            gravity: 9.81,
        }
    }
}

impl QuadrotorParams {
    /// Rotor speed (rad/s) at which the four rotors together carry the weight.
    pub fn hover_speed_radps(&self) -> f64 {
        (self.mass_kg * self.gravity / (4.0 * self.thrust_coeff)).sqrt()
    }

    /// Time derivative of `s = [x, y, z, ẋ, ẏ, ż, φ, θ, ψ, p, q, r]` (world position and
    /// velocity, ZYX Euler angles, body rates) under rotor speeds `omega` (rad/s).
    pub fn derivative(&self, s: &[f64; STATE_DIM], omega: &[f64; 4]) -> [f64; STATE_DIM] {
        let w2 = omega.map(|w| w * w);
        let (k, b, l, m) = (self.thrust_coeff, self.drag_coeff, self.arm_m, self.mass_kg);
        let thrust = k * (w2[0] + w2[1] + w2[2] + w2[3]);
        let tau = [
            l * k * (w2[3] - w2[1]),
            l * k * (w2[2] - w2[0]),
            b * (-w2[0] + w2[1] - w2[2] + w2[3]),
        ];
        let (phi, theta, psi) = (s[6], s[7], s[8]);
        let (p, q, r) = (s[9], s[10], s[11]);
        let (sphi, cphi) = phi.sin_cos();
        let (sth, cth) = theta.sin_cos();
        let (spsi, cpsi) = psi.sin_cos();
        // Thrust direction R e_z for R = Rz(ψ) Ry(θ) Rx(φ).
        let ez = [
            cpsi * sth * cphi + spsi * sphi,
            spsi * sth * cphi - cpsi * sphi,
            cth * cphi,
        ];
        let a = thrust / m;
        let mut ds = [0.0; STATE_DIM];
        ds[0] = s[3];
        ds[1] = s[4];
        ds[2] = s[5];
        ds[3] = a * ez[0] - self.linear_drag[0] / m * s[3];
        ds[4] = a * ez[1] - self.linear_drag[1] / m * s[4];
        ds[5] = a * ez[2] - self.gravity - self.linear_drag[2] / m * s[5];
        // Euler angle rates from body rates.
        let tth = sth / cth;
        ds[6] = p + sphi * tth * q + cphi * tth * r;
        ds[7] = cphi * q - sphi * r;
        ds[8] = (sphi * q + cphi * r) / cth;
        let [ixx, iyy, izz] = self.inertia;
        ds[9] = (tau[0] - (izz - iyy) * q * r) / ixx;
        ds[10] = (tau[1] - (ixx - izz) * p * r) / iyy;
        ds[11] = (tau[2] - (iyy - ixx) * p * q) / izz;
        ds
    }

    /// Advances `s` by `substeps` classical RK4 steps of `h` seconds, rotor speeds held.
    pub fn integrate(&self, s: &mut [f64; STATE_DIM], omega: &[f64; 4], h: f64, substeps: usize) {
        for _ in 0..substeps {
            *s = rk4_step(s, h, |s| self.derivative(s, omega));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hover_speed_holds_the_quadrotor_still() {
        let p = QuadrotorParams::default();
        let w = p.hover_speed_radps();
        assert!((w - 620.6).abs() < 0.5, "{w}");
        let mut s = [0.0; STATE_DIM];
        p.integrate(&mut s, &[w; 4], 0.005, 200);
        assert!(s.iter().all(|x| x.abs() < 1e-9), "{s:?}");
    }

    #[test]
    fn rotor_imbalance_rolls_pitches_and_yaws_the_right_way() {
        let p = QuadrotorParams::default();
        let w = p.hover_speed_radps();
        let s = [0.0; STATE_DIM];
        // Rotor 4 faster than 2: positive roll torque.
        assert!(p.derivative(&s, &[w, w - 10.0, w, w + 10.0])[9] > 0.0);
        // Rotor 3 faster than 1: positive pitch torque, and positive pitch accelerates +x.
        assert!(p.derivative(&s, &[w - 10.0, w, w + 10.0, w])[10] > 0.0);
        let pitched = {
            let mut s = s;
            s[7] = 0.1;
            s
        };
        assert!(p.derivative(&pitched, &[w; 4])[3] > 0.0);
        // Rotors 2 and 4 faster: positive yaw torque.
        assert!(p.derivative(&s, &[w - 10.0, w + 10.0, w - 10.0, w + 10.0])[11] > 0.0);
    }
}
