//! Global gradient-norm clipping over one or several flat gradient slices.

/// The global L2 norm of all `parts` taken together, summed in f64 in a fixed order.
pub fn grad_norm(parts: &[&[f32]]) -> f32 {
    parts
        .iter()
        .flat_map(|p| p.iter())
        .map(|&g| g as f64 * g as f64)
        .sum::<f64>()
        .sqrt() as f32
}

/// Scales all `parts` together so their global L2 norm is at most `max_norm`, as
/// `torch.nn.utils.clip_grad_norm_` does (factor `max_norm / (norm + 1e-6)` when below 1);
/// returns the norm before clipping. Pass the MLP gradient and, say, a log-std gradient as
/// two parts to clip them jointly.
///
/// # Examples
/// ```
/// let mut g = vec![3.0f32, 4.0];
/// let norm = llpm_nn::clip_grad_norm(&mut [&mut g[..]], 1.0);
/// assert_eq!(norm, 5.0);
/// assert!((llpm_nn::grad_norm(&[&g[..]]) - 1.0).abs() < 1e-5);
/// ```
pub fn clip_grad_norm(parts: &mut [&mut [f32]], max_norm: f32) -> f32 {
    let norm = {
        let views: &[&mut [f32]] = parts;
        views
            .iter()
            .flat_map(|p| p.iter())
            .map(|&g| g as f64 * g as f64)
            .sum::<f64>()
            .sqrt()
    };
    let coef = max_norm as f64 / (norm + 1e-6);
    if coef < 1.0 {
        let coef = coef as f32;
        for part in parts.iter_mut() {
            for g in part.iter_mut() {
                *g *= coef;
            }
        }
    }
    norm as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clips_jointly_across_parts_and_leaves_small_gradients_alone() {
        let mut a = [3.0f32, 0.0];
        let mut b = [4.0f32];
        let norm = clip_grad_norm(&mut [&mut a[..], &mut b[..]], 0.5);
        assert_eq!(norm, 5.0);
        assert!((a[0] - 0.3).abs() < 1e-6 && (b[0] - 0.4).abs() < 1e-6);
        let mut c = [0.1f32, 0.2];
        let before = c;
        let norm = clip_grad_norm(&mut [&mut c[..]], 1.0);
        assert!((norm - 0.223_606_8).abs() < 1e-6);
        assert_eq!(c, before);
    }
}
