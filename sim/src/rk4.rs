//! The classical Runge–Kutta step on fixed-size `f64` states, as Acrobot (Gymnasium's `rk4`
//! helper) and the quadrotor integrate.

/// One classical RK4 step of `h` seconds from `y` for `ẏ = f(y)`: stages at `y`,
/// `y + h/2·k1`, `y + h/2·k2`, `y + h·k3`, then each entry `y_i + h/6·(k1_i + 2·k2_i +
/// 2·k3_i + k4_i)`, in that operation order (Gymnasium's).
pub(crate) fn rk4_step<const N: usize>(
    y: &[f64; N],
    h: f64,
    f: impl Fn(&[f64; N]) -> [f64; N],
) -> [f64; N] {
    let k1 = f(y);
    let k2 = f(&axpy(y, 0.5 * h, &k1));
    let k3 = f(&axpy(y, 0.5 * h, &k2));
    let k4 = f(&axpy(y, h, &k3));
    let mut out = *y;
    for (i, o) in out.iter_mut().enumerate() {
        *o += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    out
}

/// `y + h·k`, entry by entry.
fn axpy<const N: usize>(y: &[f64; N], h: f64, k: &[f64; N]) -> [f64; N] {
    let mut out = *y;
    for (o, k) in out.iter_mut().zip(k) {
        *o += h * k;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_step_of_exponential_growth_is_the_fourth_order_taylor_polynomial() {
        let h = 0.1;
        let y = rk4_step(&[1.0, 2.0], h, |y| [y[0], -y[1]]);
        let taylor = |x: f64| 1.0 + x + x * x / 2.0 + x.powi(3) / 6.0 + x.powi(4) / 24.0;
        assert!((y[0] - taylor(h)).abs() < 1e-15, "{y:?}");
        assert!((y[1] - 2.0 * taylor(-h)).abs() < 1e-15, "{y:?}");
    }
}
