//! Element-wise activations (tanh, ReLU, identity): forward with bias, and the derivative
//! written in terms of the activation's output so backward needs no pre-activations.

use serde::{Deserialize, Serialize};

/// The non-linearity applied after a [`Linear`](crate::Linear) layer.
///
/// Serialised in lower case (`"tanh"`, `"relu"`, `"identity"`), as in the safetensors metadata.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    /// `tanh(z)`; derivative `1 − tanh(z)²`.
    Tanh,
    /// `max(z, 0)`; derivative 1 where the output is positive, else 0.
    Relu,
    /// `z` (a linear output layer); derivative 1.
    Identity,
}

impl Activation {
    /// The lower-case name used in files and configs: `"tanh"`, `"relu"` or `"identity"`.
    pub fn name(self) -> &'static str {
        match self {
            Activation::Tanh => "tanh",
            Activation::Relu => "relu",
            Activation::Identity => "identity",
        }
    }

    /// Parses a name written by [`Activation::name`]; `None` for anything else.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "tanh" => Some(Activation::Tanh),
            "relu" => Some(Activation::Relu),
            "identity" => Some(Activation::Identity),
            _ => None,
        }
    }

    /// The PyTorch module that computes this activation (`"torch.nn.Tanh"`, ...).
    pub fn torch_module(self) -> &'static str {
        match self {
            Activation::Tanh => "torch.nn.Tanh",
            Activation::Relu => "torch.nn.ReLU",
            Activation::Identity => "torch.nn.Identity",
        }
    }

    /// Applies the activation to one value.
    #[inline]
    pub fn apply(self, z: f32) -> f32 {
        match self {
            Activation::Tanh => tanh_f32(z),
            Activation::Relu => z.max(0.0),
            Activation::Identity => z,
        }
    }

    /// The derivative `f'(z)` expressed through the output `a = f(z)`.
    #[inline]
    pub fn derivative_from_output(self, a: f32) -> f32 {
        match self {
            Activation::Tanh => 1.0 - a * a,
            Activation::Relu => {
                if a > 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
            Activation::Identity => 1.0,
        }
    }
}

/// `tanh` in f32 as a clamped rational function (the minimax approximation Eigen uses):
/// within 4e-7 absolute and 1e-6 relative of the exact value (a few ulp), branch-free, so
/// loops over it vectorise; `f32::tanh` is a scalar libm call several times slower.
#[inline(always)]
pub(crate) fn tanh_f32(x: f32) -> f32 {
    const CLAMP: f32 = 7.905_311;
    const A1: f32 = 4.893_524_6e-3;
    const A3: f32 = 6.372_619_3e-4;
    const A5: f32 = 1.485_722_4e-5;
    const A7: f32 = 5.122_297e-8;
    const A9: f32 = -8.604_672e-11;
    const A11: f32 = 2.000_188e-13;
    const A13: f32 = -2.760_768_5e-16;
    const B0: f32 = 4.893_525e-3;
    const B2: f32 = 2.268_434_7e-3;
    const B4: f32 = 1.185_347_1e-4;
    const B6: f32 = 1.198_258_4e-6;
    // NaN passes through the clamp and stays NaN.
    let x_c = x.clamp(-CLAMP, CLAMP);
    let x2 = x_c * x_c;
    let p = x2 * (x2 * (x2 * (x2 * (x2 * (x2 * A13 + A11) + A9) + A7) + A5) + A3) + A1;
    let q = x2 * (x2 * (x2 * B6 + B4) + B2) + B0;
    x_c * p / q
}

/// `y[i] = f(y[i] + bias[i mod out])` over a column-major `out × batch` buffer (each sample a
/// contiguous column of `out = bias.len()` values), in one pass.
#[inline]
pub(crate) fn add_bias_activate(act: Activation, y: &mut [f32], bias: &[f32]) {
    debug_assert_eq!(y.len() % bias.len(), 0);
    match act {
        Activation::Tanh => add_bias_tanh(y, bias),
        Activation::Relu => {
            for column in y.chunks_exact_mut(bias.len()) {
                for (z, &b) in column.iter_mut().zip(bias) {
                    *z = (*z + b).max(0.0);
                }
            }
        }
        Activation::Identity => {
            for column in y.chunks_exact_mut(bias.len()) {
                for (z, &b) in column.iter_mut().zip(bias) {
                    *z += b;
                }
            }
        }
    }
}

/// Bias plus tanh, 16 or 8 lanes wide where the CPU has AVX-512 or AVX2, else in the
/// baseline SIMD width. Every path runs the same operations in the same order (no fused
/// multiply-add), so all give the same bits.
fn add_bias_tanh(y: &mut [f32], bias: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports AVX-512F, checked just above.
            unsafe { add_bias_tanh_avx512(y, bias) };
            return;
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, checked just above.
            unsafe { add_bias_tanh_avx2(y, bias) };
            return;
        }
    }
    add_bias_tanh_portable(y, bias);
}

#[inline(always)]
fn add_bias_tanh_portable(y: &mut [f32], bias: &[f32]) {
    for column in y.chunks_exact_mut(bias.len()) {
        for (z, &b) in column.iter_mut().zip(bias) {
            *z = tanh_f32(*z + b);
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn add_bias_tanh_avx2(y: &mut [f32], bias: &[f32]) {
    add_bias_tanh_portable(y, bias);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn add_bias_tanh_avx512(y: &mut [f32], bias: &[f32]) {
    add_bias_tanh_portable(y, bias);
}

/// `grad[i] *= f'(z_i)` given the outputs `out[i] = f(z_i)`, turning `∂L/∂a` into `∂L/∂z`.
#[inline]
pub(crate) fn mul_derivative(act: Activation, grad: &mut [f32], out: &[f32]) {
    debug_assert_eq!(grad.len(), out.len());
    match act {
        Activation::Tanh => {
            for (g, &a) in grad.iter_mut().zip(out) {
                *g *= 1.0 - a * a;
            }
        }
        Activation::Relu => {
            for (g, &a) in grad.iter_mut().zip(out) {
                if a <= 0.0 {
                    *g = 0.0;
                }
            }
        }
        Activation::Identity => {}
    }
}

/// `dst[i] = src[i] · f'(z_i)` given the outputs `out[i] = f(z_i)`.
#[inline]
pub(crate) fn derivative_product(act: Activation, dst: &mut [f32], src: &[f32], out: &[f32]) {
    debug_assert_eq!(dst.len(), src.len());
    debug_assert_eq!(dst.len(), out.len());
    match act {
        Activation::Tanh => {
            for ((d, &g), &a) in dst.iter_mut().zip(src).zip(out) {
                *d = g * (1.0 - a * a);
            }
        }
        Activation::Relu => {
            for ((d, &g), &a) in dst.iter_mut().zip(src).zip(out) {
                *d = if a > 0.0 { g } else { 0.0 };
            }
        }
        Activation::Identity => dst.copy_from_slice(src),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_tanh_is_within_a_few_ulp_of_exact_tanh() {
        let mut worst_rel = 0.0f64;
        let mut worst_abs = 0.0f64;
        let mut worst_x = 0.0f64;
        let n = 400_000;
        for k in 0..=n {
            let x = -12.0 + 24.0 * k as f64 / n as f64;
            let got = tanh_f32(x as f32) as f64;
            let exact = (x as f32 as f64).tanh();
            if (got - exact).abs() > worst_abs {
                worst_abs = (got - exact).abs();
                worst_x = x;
            }
            if exact.abs() > 1e-30 {
                worst_rel = worst_rel.max(((got - exact) / exact).abs());
            }
        }
        assert!(
            worst_abs < 4e-7,
            "worst absolute error {worst_abs} at {worst_x}"
        );
        assert!(worst_rel < 1e-6, "worst relative error {worst_rel}");
        for x in [1e-7f32, -3e-5, 1e-3, -0.5, 20.0, -100.0, f32::MAX] {
            let exact = (x as f64).tanh();
            assert!((tanh_f32(x) as f64 - exact).abs() <= 1e-6 * exact.abs().max(1e-30) + 1e-7);
        }
        assert_eq!(tanh_f32(0.0), 0.0);
        // Saturated exactly (the clamp's value rounds to ±1), and NaN stays NaN.
        assert_eq!(tanh_f32(f32::INFINITY), 1.0);
        assert_eq!(tanh_f32(f32::NEG_INFINITY), -1.0);
        assert!(tanh_f32(f32::NAN).is_nan());
    }

    #[test]
    fn dispatched_tanh_pass_equals_portable_pass_bit_for_bit() {
        let bias: Vec<f32> = (0..13).map(|k| k as f32 * 0.05 - 0.3).collect();
        let z: Vec<f32> = (0..13 * 29)
            .map(|k| ((k as f32) * 0.731).sin() * 9.0)
            .collect();
        let (mut fast, mut portable) = (z.clone(), z.clone());
        add_bias_activate(Activation::Tanh, &mut fast, &bias);
        add_bias_tanh_portable(&mut portable, &bias);
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&fast), bits(&portable));
        #[cfg(target_arch = "x86_64")]
        {
            let mut wide = z.clone();
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: AVX2 was detected just above.
                unsafe { add_bias_tanh_avx2(&mut wide, &bias) };
                assert_eq!(bits(&wide), bits(&portable), "avx2");
            }
            let mut wide = z;
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: AVX-512F was detected just above.
                unsafe { add_bias_tanh_avx512(&mut wide, &bias) };
                assert_eq!(bits(&wide), bits(&portable), "avx512f");
            }
        }
        assert!(tanh_f32(f32::NAN).is_nan());
    }

    #[test]
    fn names_round_trip() {
        for a in [Activation::Tanh, Activation::Relu, Activation::Identity] {
            assert_eq!(Activation::from_name(a.name()), Some(a));
            let json = serde_json::to_string(&a).unwrap();
            assert_eq!(json, format!("\"{}\"", a.name()));
        }
        assert_eq!(Activation::from_name("sigmoid"), None);
    }

    #[test]
    fn derivative_from_output_matches_finite_difference() {
        for act in [Activation::Tanh, Activation::Relu, Activation::Identity] {
            for &z in &[-2.0f64, -0.3, 0.2, 1.7] {
                let h = 1e-3f64;
                let fd = (act.apply((z + h) as f32) as f64 - act.apply((z - h) as f32) as f64)
                    / (2.0 * h);
                let d = act.derivative_from_output(act.apply(z as f32)) as f64;
                assert!((fd - d).abs() < 1e-3, "{act:?} at {z}: fd {fd} vs {d}");
            }
        }
    }
}
