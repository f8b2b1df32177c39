//! Generalized advantage estimation with time-out bootstrapping, as a pure function over
//! flat `[step][env]` slices.

/// Returns (advantages, returns), each `[T][N]`.
///
/// `rewards`, `values`, `dones` are `[T][N]`; `last_values` is V(s_T) per env. A step whose
/// episode ended by time-out must have its reward already increased by γ·V(s_terminal) (the
/// bootstrap) and `done` set, so the trace is cut but the value is not lost — rsl_rl's scheme.
pub fn gae(
    rewards: &[f32],
    values: &[f32],
    dones: &[u8],
    last_values: &[f32],
    n: usize,
    gamma: f32,
    lambda: f32,
) -> (Vec<f32>, Vec<f32>) {
    let t_len = rewards.len() / n;
    let mut adv = vec![0.0f32; rewards.len()];
    let mut running = vec![0.0f32; n];
    for t in (0..t_len).rev() {
        for e in 0..n {
            let i = t * n + e;
            let next_value = if t + 1 == t_len {
                last_values[e]
            } else {
                values[i + n]
            };
            let not_done = 1.0 - dones[i] as f32;
            let delta = rewards[i] + gamma * next_value * not_done - values[i];
            running[e] = delta + gamma * lambda * not_done * running[e];
            adv[i] = running[e];
        }
    }
    let returns = adv.iter().zip(values).map(|(a, v)| a + v).collect();
    (adv, returns)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_a_hand_computed_example() {
        // One env, three steps, done after step 1 (index 1).
        let r = [1.0, 2.0, 3.0];
        let v = [0.5, 1.0, 1.5];
        let d = [0u8, 1, 0];
        let last = [2.0];
        let (g, l) = (0.9f32, 0.8f32);
        let (adv, ret) = gae(&r, &v, &d, &last, 1, g, l);
        // t=2: δ = 3 + 0.9·2 − 1.5 = 3.3; A = 3.3
        // t=1: δ = 2 − 1 = 1 (done: no bootstrap, trace cut); A = 1
        // t=0: δ = 1 + 0.9·1.0 − 0.5 = 1.4; A = 1.4 + 0.72·1 = 2.12
        let want = [2.12, 1.0, 3.3];
        for i in 0..3 {
            assert!((adv[i] - want[i]).abs() < 1e-6, "{adv:?}");
            assert!((ret[i] - (want[i] + v[i])).abs() < 1e-6);
        }
    }

    #[test]
    fn envs_are_independent() {
        // Two envs interleaved [t][env]: env 1 is env 0's data shifted.
        let r = [1.0, 0.0, 2.0, 0.0];
        let v = [0.0; 4];
        let d = [0u8; 4];
        let (adv, _) = gae(&r, &v, &d, &[0.0, 0.0], 2, 1.0, 1.0);
        assert_eq!(adv, vec![3.0, 0.0, 2.0, 0.0]);
    }
}
