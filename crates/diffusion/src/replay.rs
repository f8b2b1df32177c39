//! Open-loop replay: a diffusion policy fed a dataset's recorded observations, its actions
//! compared with the recorded ones — how well it fits its data before any closed-loop test.
//! Errors are per action dimension divided by the recorded actions' variance, so 1.0 is as bad
//! as always predicting the mean action; beside it the same error of repeating the last
//! recorded action (what a policy that only copies its history would score).
use crate::policy::DpPolicy;
use drdp_data::reader::Dataset;
use drdp_sim::{BatchPolicy, ACTION_DIM, OBS_DIM};
use serde::Serialize;

/// Fields in alphabetical order, as `--json` has always printed them.
#[derive(Debug, Clone, Serialize)]
pub struct ReplayReport {
    pub frames: usize,
    pub hold_last_action_normalized_mse: f64,
    pub mean_action_normalized_mse: f64,
    pub normalized_mse: f64,
}

/// Replays the first `episodes` episodes of `data` (columns `observation.state` and
/// `action`), at most `steps` frames each. `None` when there is nothing to replay.
pub fn replay(
    policy: &mut DpPolicy,
    data: &Dataset,
    episodes: usize,
    steps: usize,
) -> Option<ReplayReport> {
    let (obs, act) = (data.column("observation.state"), data.column("action"));
    // Per-dimension spread of the recorded actions: the scale errors are judged against.
    let n = data.frames() as f64;
    let mut mean = [0.0f64; ACTION_DIM];
    let mut var = [0.0f64; ACTION_DIM];
    for f in act.chunks(ACTION_DIM) {
        for j in 0..ACTION_DIM {
            mean[j] += f[j] as f64 / n;
        }
    }
    for f in act.chunks(ACTION_DIM) {
        for j in 0..ACTION_DIM {
            var[j] += (f[j] as f64 - mean[j]).powi(2) / n;
        }
    }
    let (mut se_dp, mut se_hold, mut count) = (0.0f64, 0.0f64, 0usize);
    let mut out = vec![0.0f32; ACTION_DIM];
    for (s, e) in data.episodes().into_iter().take(episodes) {
        policy.reset_env(0);
        for t in s..e.min(s + steps) {
            policy.act(&obs[t * OBS_DIM..(t + 1) * OBS_DIM], &[], &mut out);
            let rec = &act[t * ACTION_DIM..(t + 1) * ACTION_DIM];
            for j in 0..ACTION_DIM {
                se_dp += ((out[j] - rec[j]) as f64).powi(2) / var[j].max(1e-12);
                if t > s {
                    let prev = act[(t - 1) * ACTION_DIM + j];
                    se_hold += ((prev - rec[j]) as f64).powi(2) / var[j].max(1e-12);
                }
            }
            count += 1;
        }
    }
    if count == 0 {
        return None;
    }
    let k = (count * ACTION_DIM) as f64;
    Some(ReplayReport {
        frames: count,
        normalized_mse: se_dp / k,
        hold_last_action_normalized_mse: se_hold / k,
        mean_action_normalized_mse: 1.0,
    })
}
