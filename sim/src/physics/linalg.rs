//! Small dense linear algebra on row-major `n×n` slices: Cholesky factorisation and the
//! triangular solves that use the factor (the mass matrix, the constraint solver's Hessian).
//! The size is a [`Dim`]: [`Fixed`] for the sizes of the embedded models, whose loops then
//! have constant bounds (unrolled, no bounds checks), [`Dyn`] otherwise; the arithmetic and
//! its order are the same either way.

/// A matrix or vector size known at compile time ([`Fixed`]) or at run time ([`Dyn`]).
pub(crate) trait Dim: Copy {
    /// The size.
    fn get(self) -> usize;
}

/// The size `N`, known at compile time.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Fixed<const N: usize>;

impl<const N: usize> Dim for Fixed<N> {
    #[inline(always)]
    fn get(self) -> usize {
        N
    }
}

/// A size known at run time.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Dyn(pub usize);

impl Dim for Dyn {
    #[inline(always)]
    fn get(self) -> usize {
        self.0
    }
}

/// Calls `$f($d)` with `$d` the [`Dim`] for `$n`: [`Fixed`] for the dof counts of Hopper (6)
/// and Walker2d (9), [`Dyn`] for any other.
macro_rules! with_dim {
    ($n:expr, |$d:ident| $body:expr) => {
        match $n {
            6 => {
                let $d = $crate::physics::linalg::Fixed::<6>;
                $body
            }
            9 => {
                let $d = $crate::physics::linalg::Fixed::<9>;
                $body
            }
            n => {
                let $d = $crate::physics::linalg::Dyn(n);
                $body
            }
        }
    };
}
pub(crate) use with_dim;

/// In-place Cholesky factorisation of the row-major `n×n` SPD matrix in `l` (lower part).
pub(crate) fn cholesky(l: &mut [f64], n: impl Dim) {
    let n = n.get();
    let l = &mut l[..n * n];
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
pub(crate) fn chol_forward(l: &[f64], n: impl Dim, x: &mut [f64]) {
    let n = n.get();
    let (l, x) = (&l[..n * n], &mut x[..n]);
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
pub(crate) fn chol_solve(l: &[f64], n: impl Dim, x: &mut [f64]) {
    chol_forward(l, n, x);
    let n = n.get();
    let (l, x) = (&l[..n * n], &mut x[..n]);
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
        cholesky(&mut l, Dyn(2));
        let mut x = vec![1.0, 2.0];
        chol_solve(&l, Dyn(2), &mut x);
        let r0 = a[0] * x[0] + a[1] * x[1] - 1.0;
        let r1 = a[2] * x[0] + a[3] * x[1] - 2.0;
        assert!(r0.abs() < 1e-14 && r1.abs() < 1e-14);
    }
}
