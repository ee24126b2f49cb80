//! Generalized advantage estimation over a `[T][E]` rollout, with truncation bootstrapping
//! and a declared value for terminal states.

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
    /// The value of a terminal state: 0 when nothing follows, or the value of the absorbing
    /// state that the env's termination meaning implies.
    pub terminal_value: f32,
}

/// Computes advantages and returns (advantage + value) into `adv_out` and `ret_out`
/// (`[T][E]` each), with discount `gamma` and GAE parameter `lambda`.
///
/// At step `t` the next state's value is `terminal_value` if the episode terminated,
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
    let e = input.envs;
    let n = input.reward.len();
    assert!(
        e > 0 && n.is_multiple_of(e),
        "reward length {n} is not T·E with E={e}"
    );
    assert_eq!(input.value.len(), n + e, "value must be [T+1][E]");
    for len in [
        input.final_value.len(),
        input.terminated.len(),
        input.truncated.len(),
        adv_out.len(),
        ret_out.len(),
    ] {
        assert_eq!(len, n, "every per-step array must be [T][E]");
    }
    let steps = n / e;
    for env in 0..e {
        let mut next_adv = 0.0f32;
        for t in (0..steps).rev() {
            let i = t * e + env;
            let terminated = input.terminated[i] != 0.0;
            let truncated = input.truncated[i] != 0.0;
            let next_value = if terminated {
                input.terminal_value
            } else if truncated {
                input.final_value[i]
            } else {
                input.value[i + e]
            };
            let delta = input.reward[i] + gamma * next_value - input.value[i];
            let carry = if terminated || truncated {
                0.0
            } else {
                next_adv
            };
            next_adv = delta + gamma * lambda * carry;
            adv_out[i] = next_adv;
            ret_out[i] = next_adv + input.value[i];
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
                input.terminal_value as f64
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
            terminal_value: 0.0,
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
        let input = GaeInput {
            envs,
            reward: &reward,
            value: &value,
            final_value: &final_value,
            terminated: &terminated,
            truncated: &truncated,
            terminal_value: -2.5,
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
}
