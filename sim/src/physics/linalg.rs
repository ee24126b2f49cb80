//! Small dense linear algebra on row-major `n×n` slices: Cholesky factorisation and the
//! triangular solves that use the factor (the mass matrix, the constraint active set).

/// In-place Cholesky factorisation of the row-major `n×n` SPD matrix in `l` (lower part).
pub(crate) fn cholesky(l: &mut [f64], n: usize) {
    for j in 0..n {
        let mut d = l[j * n + j];
        for k in 0..j {
            d -= l[j * n + k] * l[j * n + k];
        }
        let d = d.sqrt();
        l[j * n + j] = d;
        for i in j + 1..n {
            let mut v = l[i * n + j];
            for k in 0..j {
                v -= l[i * n + k] * l[j * n + k];
            }
            l[i * n + j] = v / d;
        }
    }
}

/// Solves `L·y = x` in place (forward substitution) with the factor from [`cholesky`].
pub(crate) fn chol_forward(l: &[f64], n: usize, x: &mut [f64]) {
    for i in 0..n {
        let mut v = x[i];
        for k in 0..i {
            v -= l[i * n + k] * x[k];
        }
        x[i] = v / l[i * n + i];
    }
}

/// Solves `L·Lᵀ·x = x` in place with the factor from [`cholesky`]: [`chol_forward`], then
/// back substitution with `Lᵀ`.
pub(crate) fn chol_solve(l: &[f64], n: usize, x: &mut [f64]) {
    chol_forward(l, n, x);
    for i in (0..n).rev() {
        let mut v = x[i];
        for k in i + 1..n {
            v -= l[k * n + i] * x[k];
        }
        x[i] = v / l[i * n + i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_small_spd_system() {
        let mut l = vec![4.0, 2.0, 2.0, 3.0];
        let a = l.clone();
        cholesky(&mut l, 2);
        let mut x = vec![1.0, 2.0];
        chol_solve(&l, 2, &mut x);
        let r0 = a[0] * x[0] + a[1] * x[1] - 1.0;
        let r1 = a[2] * x[0] + a[3] * x[1] - 2.0;
        assert!(r0.abs() < 1e-14 && r1.abs() < 1e-14);
    }
}
