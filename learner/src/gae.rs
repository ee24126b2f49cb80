//! Generalized advantage estimation over a `[T][E]` rollout, with truncation bootstrapping
//! and a declared value for terminal states; and its off-policy form for batches collected
//! with an older policy, V-trace's truncated importance weights (Espeholt et al., 2018).

/// The arrays GAE reads, all row-major over time then env.
#[derive(Debug, Clone, Copy)]
pub struct GaeInput<'a> {
    /// `E`: envs per step.
    pub envs: usize,
    /// `reward[T][E]`.
    pub reward: &'a [f32],
    /// `value[T+1][E]`: the critic on `obs[t]`; row `T` bootstraps the last step.
    pub value: &'a [f32],
    /// `final_value[T][E]`: the critic on the observation an episode was truncated in
    /// (read only where `truncated` is set).
    pub final_value: &'a [f32],
    /// `terminated[T][E]` as 0.0/1.0.
    pub terminated: &'a [f32],
    /// `truncated[T][E]` as 0.0/1.0.
    pub truncated: &'a [f32],
    /// `terminal_value[T][E]`: the value of the terminal state an episode ended in (read
    /// only where `terminated` is set): what its absorbing state is worth.
    pub terminal_value: &'a [f32],
}

/// Computes advantages and returns (advantage + value) into `adv_out` and `ret_out`
/// (`[T][E]` each), with discount `gamma` and GAE parameter `lambda`.
///
/// At step `t` the next state's value is `terminal_value[t]` if the episode terminated,
/// `final_value[t]` if it was truncated (the time limit is not part of the state, so the
/// critic bootstraps), else `value[t+1]`; the advantage recursion restarts at either end.
///
/// # Panics
/// If the array lengths do not match `T = reward.len() / envs`.
pub fn gae_into(
    input: &GaeInput<'_>,
    gamma: f32,
    lambda: f32,
    adv_out: &mut [f32],
    ret_out: &mut [f32],
) {
    let (e, steps) = check_lengths(input, &[adv_out.len(), ret_out.len()]);
    for env in 0..e {
        let mut next_adv = 0.0f32;
        for t in (0..steps).rev() {
            let i = t * e + env;
            let (delta, ends) = td_error(input, gamma, i);
            let carry = if ends { 0.0 } else { next_adv };
            next_adv = delta + gamma * lambda * carry;
            adv_out[i] = next_adv;
            ret_out[i] = next_adv + input.value[i];
        }
    }
}

/// Checks that every array is `[T][E]` (`value` `[T+1][E]`), with `extra` the lengths of the
/// caller's other per-step arrays; returns `(E, T)`.
fn check_lengths(input: &GaeInput<'_>, extra: &[usize]) -> (usize, usize) {
    let e = input.envs;
    let n = input.reward.len();
    assert!(
        e > 0 && n.is_multiple_of(e),
        "reward length {n} is not T·E with E={e}"
    );
    assert_eq!(input.value.len(), n + e, "value must be [T+1][E]");
    let own = [
        input.final_value.len(),
        input.terminal_value.len(),
        input.terminated.len(),
        input.truncated.len(),
    ];
    for len in own.into_iter().chain(extra.iter().copied()) {
        assert_eq!(len, n, "every per-step array must be [T][E]");
    }
    (e, n / e)
}

/// The TD error `δ_t` at flat index `i`, bootstrapping from the terminal value, the final
/// observation's value or the next state's, and whether the episode ends there.
#[inline]
fn td_error(input: &GaeInput<'_>, gamma: f32, i: usize) -> (f32, bool) {
    let terminated = input.terminated[i] != 0.0;
    let truncated = input.truncated[i] != 0.0;
    let next_value = if terminated {
        input.terminal_value[i]
    } else if truncated {
        input.final_value[i]
    } else {
        input.value[i + input.envs]
    };
    (
        input.reward[i] + gamma * next_value - input.value[i],
        terminated || truncated,
    )
}

/// V-trace's truncation levels: `rho_bar` caps the importance weight of each TD error,
/// `c_bar` that of the trace carried back past a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truncation {
    /// ρ̄: the TD error of step t is weighted by `min(rho_bar, π/μ)`.
    pub rho_bar: f32,
    /// c̄: the trace through step t is cut by `λ · min(c_bar, π/μ)`.
    pub c_bar: f32,
}

/// The off-policy form of [`gae_into`] for a batch collected by an older policy `μ`, given
/// `ratio[T][E]` = π(a_t|s_t) / μ(a_t|s_t) of the policy being trained.
///
/// With δ_t the TD error of [`gae_into`], ρ_t = min(ρ̄, ratio_t) and c_t = λ·min(c̄, ratio_t),
/// the V-trace correction of each state is `W_t = ρ_t δ_t + γ c_t W_{t+1}` (restarting at
/// an episode's end), `ret_out` gets the V-trace target `V(s_t) + W_t` for the critic, and
/// `adv_out` gets the advantage of the action taken, `δ_t + γλ W_{t+1}`: PPO's probability
/// ratio already weights that action, so ρ_t is not applied to it a second time. Where every
/// ratio is 1 both are exactly [`gae_into`]'s.
///
/// # Panics
/// If the array lengths do not match, as [`gae_into`].
pub fn vtrace_into(
    input: &GaeInput<'_>,
    ratio: &[f32],
    truncation: Truncation,
    gamma: f32,
    lambda: f32,
    adv_out: &mut [f32],
    ret_out: &mut [f32],
) {
    let (e, steps) = check_lengths(input, &[ratio.len(), adv_out.len(), ret_out.len()]);
    for env in 0..e {
        let mut next_w = 0.0f32;
        for t in (0..steps).rev() {
            let i = t * e + env;
            let (delta, ends) = td_error(input, gamma, i);
            let carry = if ends { 0.0 } else { next_w };
            let rho = ratio[i].min(truncation.rho_bar);
            let c = lambda * ratio[i].min(truncation.c_bar);
            adv_out[i] = delta + gamma * lambda * carry;
            next_w = rho * delta + gamma * c * carry;
            ret_out[i] = next_w + input.value[i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Advantage as the explicit sum `Σ_k (γλ)^k δ_{t+k}` up to the episode's end.
    fn direct(input: &GaeInput<'_>, gamma: f32, lambda: f32) -> Vec<f64> {
        let e = input.envs;
        let steps = input.reward.len() / e;
        let (g, l) = (gamma as f64, lambda as f64);
        let delta = |i: usize| -> f64 {
            let next = if input.terminated[i] != 0.0 {
                input.terminal_value[i] as f64
            } else if input.truncated[i] != 0.0 {
                input.final_value[i] as f64
            } else {
                input.value[i + e] as f64
            };
            input.reward[i] as f64 + g * next - input.value[i] as f64
        };
        let mut out = vec![0.0; steps * e];
        for env in 0..e {
            for t in 0..steps {
                let mut sum = 0.0;
                let mut weight = 1.0;
                for k in t..steps {
                    let i = k * e + env;
                    sum += weight * delta(i);
                    if input.terminated[i] != 0.0 || input.truncated[i] != 0.0 {
                        break;
                    }
                    weight *= g * l;
                }
                out[t * e + env] = sum;
            }
        }
        out
    }

    #[test]
    fn gae_matches_hand_computed_three_step_episode() {
        // One env, three steps, terminating at the last one with terminal value 0.
        let input = GaeInput {
            envs: 1,
            reward: &[1.0, 2.0, 3.0],
            value: &[0.5, 1.0, 1.5, 9.0],
            final_value: &[0.0; 3],
            terminated: &[0.0, 0.0, 1.0],
            truncated: &[0.0; 3],
            terminal_value: &[0.0; 3],
        };
        let (gamma, lambda) = (0.9f32, 0.8f32);
        let mut adv = [0.0; 3];
        let mut ret = [0.0; 3];
        gae_into(&input, gamma, lambda, &mut adv, &mut ret);
        // δ2 = 3 − 1.5 = 1.5; δ1 = 2 + 0.9·1.5 − 1 = 2.35; δ0 = 1 + 0.9·1 − 0.5 = 1.4
        let a2 = 1.5;
        let a1 = 2.35 + 0.72 * a2;
        let a0 = 1.4 + 0.72 * a1;
        for (got, want) in adv.iter().zip([a0, a1, a2]) {
            assert!((got - want).abs() < 1e-5, "{adv:?}");
        }
        assert!((ret[0] - (a0 + 0.5)).abs() < 1e-5);
    }

    #[test]
    fn gae_equals_direct_sum_with_truncation_and_terminal_value() {
        let (steps, envs) = (7, 3);
        let n = steps * envs;
        let f = |i: usize, k: f32| ((i as f32 * 12.9898 + k).sin() * 43758.547).fract();
        let reward: Vec<f32> = (0..n).map(|i| f(i, 1.0)).collect();
        let value: Vec<f32> = (0..n + envs).map(|i| f(i, 2.0)).collect();
        let final_value: Vec<f32> = (0..n).map(|i| f(i, 3.0)).collect();
        let mut terminated = vec![0.0; n];
        let mut truncated = vec![0.0; n];
        terminated[2 * envs] = 1.0;
        truncated[3 * envs + 1] = 1.0;
        terminated[5 * envs + 2] = 1.0;
        truncated[6 * envs] = 1.0;
        // Each terminal state its own value (the state-only treatment gives each its own).
        let terminal_value: Vec<f32> = (0..n).map(|i| -2.5 + f(i, 4.0)).collect();
        let input = GaeInput {
            envs,
            reward: &reward,
            value: &value,
            final_value: &final_value,
            terminated: &terminated,
            truncated: &truncated,
            terminal_value: &terminal_value,
        };
        let mut adv = vec![0.0; n];
        let mut ret = vec![0.0; n];
        gae_into(&input, 0.97, 0.9, &mut adv, &mut ret);
        for (i, want) in direct(&input, 0.97, 0.9).into_iter().enumerate() {
            assert!(
                (adv[i] as f64 - want).abs() < 1e-5,
                "step {i}: {} vs {want}",
                adv[i]
            );
            assert!((ret[i] - adv[i] - value[i]).abs() < 1e-6);
        }
    }

    /// A rollout of `steps × envs` with episode ends of both kinds, deterministic.
    fn rollout(steps: usize, envs: usize) -> [Vec<f32>; 5] {
        let n = steps * envs;
        let f = |i: usize, k: f32| ((i as f32 * 12.9898 + k).sin() * 43758.547).fract();
        let mut terminated = vec![0.0; n];
        let mut truncated = vec![0.0; n];
        terminated[2 * envs] = 1.0;
        truncated[3 * envs + 1] = 1.0;
        terminated[5 * envs + 2] = 1.0;
        [
            (0..n).map(|i| f(i, 1.0)).collect(),
            (0..n + envs).map(|i| f(i, 2.0)).collect(),
            (0..n).map(|i| f(i, 3.0)).collect(),
            terminated,
            truncated,
        ]
    }

    #[test]
    fn vtrace_with_unit_ratios_is_gae_bit_for_bit() {
        let (steps, envs) = (7, 3);
        let [reward, value, final_value, terminated, truncated] = rollout(steps, envs);
        let n = steps * envs;
        let terminal_value = vec![0.7; n];
        let input = GaeInput {
            envs,
            reward: &reward,
            value: &value,
            final_value: &final_value,
            terminated: &terminated,
            truncated: &truncated,
            terminal_value: &terminal_value,
        };
        let (mut adv, mut ret) = (vec![0.0; n], vec![0.0; n]);
        gae_into(&input, 0.97, 0.9, &mut adv, &mut ret);
        let (mut vadv, mut vret) = (vec![0.0; n], vec![0.0; n]);
        let cut = Truncation {
            rho_bar: 1.0,
            c_bar: 1.0,
        };
        vtrace_into(&input, &vec![1.0; n], cut, 0.97, 0.9, &mut vadv, &mut vret);
        assert_eq!(adv, vadv);
        assert_eq!(ret, vret);
    }

    #[test]
    fn vtrace_equals_its_direct_sum_and_truncates_large_ratios() {
        let (steps, envs) = (7, 3);
        let [reward, value, final_value, terminated, truncated] = rollout(steps, envs);
        let n = steps * envs;
        let terminal_value = vec![-1.5; n];
        let input = GaeInput {
            envs,
            reward: &reward,
            value: &value,
            final_value: &final_value,
            terminated: &terminated,
            truncated: &truncated,
            terminal_value: &terminal_value,
        };
        let ratio: Vec<f32> = (0..n).map(|i| [0.3, 1.0, 2.5, 0.8][i % 4]).collect();
        let cut = Truncation {
            rho_bar: 1.0,
            c_bar: 0.9,
        };
        let (gamma, lambda) = (0.97f64, 0.9f64);
        let (mut adv, mut ret) = (vec![0.0; n], vec![0.0; n]);
        vtrace_into(&input, &ratio, cut, 0.97, 0.9, &mut adv, &mut ret);
        // δ_t, as the one-step (λ = 0) GAE gives it.
        let (mut td, mut unused) = (vec![0.0; n], vec![0.0; n]);
        gae_into(&input, 0.97, 0.0, &mut td, &mut unused);
        let ends = |i: usize| terminated[i] != 0.0 || truncated[i] != 0.0;
        // W_s = Σ_{t ≥ s} γ^{t−s} (Π_{s ≤ i < t} c_i) ρ_t δ_t, up to the episode's end.
        let w = |s: usize, env: usize| -> f64 {
            let (mut sum, mut weight) = (0.0, 1.0);
            for t in s..steps {
                let i = t * envs + env;
                let r = ratio[i] as f64;
                sum += weight * r.min(1.0) * td[i] as f64;
                if ends(i) {
                    break;
                }
                weight *= gamma * lambda * r.min(0.9);
            }
            sum
        };
        for env in 0..envs {
            for s in 0..steps {
                let i = s * envs + env;
                let want_ret = value[i] as f64 + w(s, env);
                let tail = if ends(i) || s + 1 == steps {
                    0.0
                } else {
                    w(s + 1, env)
                };
                let want_adv = td[i] as f64 + gamma * lambda * tail;
                assert!((ret[i] as f64 - want_ret).abs() < 1e-5, "ret {i}");
                assert!((adv[i] as f64 - want_adv).abs() < 1e-5, "adv {i}");
            }
        }
        // A ratio of 2.5 weighs its TD error by ρ̄ = 1, no more.
        let big = (0..n)
            .find(|&i| ratio[i] == 2.5 && ends(i))
            .expect("an end at ratio 2.5");
        assert!((ret[big] - value[big] - td[big]).abs() < 1e-6);
    }
}
