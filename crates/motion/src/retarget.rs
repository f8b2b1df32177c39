//! IK retargeting of keypoint trajectories to H1 in MuJoCo: per frame, damped least squares
//! on body-point Jacobians (`mj_jac`) over all 25 degrees of freedom (root included), warm
//! started from the previous frame, joint limits enforced, feet kept on or above the floor.
use crate::clip::{quat_to_rotvec, Clip};
use crate::error::{MotionError, Result};
use crate::h1_points::{keypoint_site, world_point};
use crate::keypoints::{Keypoint, KeypointTrajectory};
use drdp_sim::math::quat_mul;
use drdp_sim::model::{build_model, Ground, H1Layout, QPOS_JOINTS};
use drdp_sim::{SimConfig, NUM_JOINTS};
use mujoco_rs::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

const NV: usize = 25;

/// Weights and iteration limits of the solver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IkConfig {
    pub pelvis_pos_weight: f64,
    pub pelvis_rot_weight: f64,
    pub foot_pos_weight: f64,
    pub foot_rot_weight: f64,
    pub hand_weight: f64,
    pub knee_elbow_weight: f64,
    /// Pull of the joints toward the default pose, resolving redundancy.
    pub posture_weight: f64,
    /// Levenberg damping λ of the normal equations.
    pub damping: f64,
    pub max_iterations: usize,
    /// Stop when the step norm falls below this.
    pub tolerance: f64,
}

impl Default for IkConfig {
    fn default() -> Self {
        IkConfig {
            pelvis_pos_weight: 1.0,
            pelvis_rot_weight: 0.3,
            foot_pos_weight: 1.0,
            foot_rot_weight: 0.3,
            hand_weight: 0.3,
            knee_elbow_weight: 0.1,
            posture_weight: 2e-4,
            damping: 1e-4,
            max_iterations: 60,
            tolerance: 1e-7,
        }
    }
}

/// Per-clip retargeting quality.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RetargetReport {
    pub frames: usize,
    pub mean_keypoint_error_m: f64,
    pub max_keypoint_error_m: f64,
    /// Deepest foot point below the floor over the clip (m, ≥ 0).
    pub max_foot_penetration_m: f64,
    /// Max position error per keypoint (name, m).
    pub max_error_by_keypoint: Vec<(String, f64)>,
    /// Per frame: the largest keypoint error (m) and which keypoint it is.
    pub frame_errors: Vec<(f64, String)>,
}

impl RetargetReport {
    /// The `n` frames with the largest error, worst first: (frame, error m, keypoint).
    pub fn worst_frames(&self, n: usize) -> Vec<(usize, f64, String)> {
        let mut v: Vec<(usize, f64, String)> = self
            .frame_errors
            .iter()
            .enumerate()
            .map(|(i, (e, k))| (i, *e, k.clone()))
            .collect();
        v.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        v.truncate(n);
        v
    }

    /// Frames whose largest keypoint error exceeds `limit_m`.
    pub fn frames_over(&self, limit_m: f64) -> usize {
        self.frame_errors
            .iter()
            .filter(|(e, _)| *e > limit_m)
            .count()
    }
}

pub struct Retargeter {
    data: MjData<Box<MjModel>>,
    layout: H1Layout,
    default_pose: [f64; NUM_JOINTS],
    pub cfg: IkConfig,
}

struct Target {
    body: usize,
    local: [f64; 3],
    pos: [f64; 3],
    quat: Option<[f64; 4]>,
    pos_w: f64,
    rot_w: f64,
    keypoint: Keypoint,
}

/// Solves the n×n symmetric positive definite system A x = b in place (Cholesky).
fn cholesky_solve(a: &mut [f64], b: &mut [f64], n: usize) -> bool {
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= a[j * n + k] * a[j * n + k];
        }
        if d <= 0.0 {
            return false;
        }
        let d = d.sqrt();
        a[j * n + j] = d;
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = s / d;
        }
    }
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= a[i * n + k] * b[k];
        }
        b[i] = s / a[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= a[k * n + i] * b[k];
        }
        b[i] = s / a[i * n + i];
    }
    true
}

impl Retargeter {
    /// An H1 at scale 1 on a plane, from the model folder `assets`.
    pub fn new(assets: &Path, cfg: IkConfig) -> Result<Retargeter> {
        let sim = SimConfig::default();
        let h1 = build_model(assets, 1.0, &Ground::Plane, &sim)?;
        let layout = H1Layout::from_model(&h1.model)?;
        let data = MjData::new(Box::new(h1.model));
        Ok(Retargeter {
            data,
            layout,
            default_pose: sim.control.default_joint_pos_rad,
            cfg,
        })
    }

    pub fn layout(&self) -> &H1Layout {
        &self.layout
    }

    /// Forward kinematics of a pose: the keypoint positions (and body orientations).
    pub fn keypoints_of(
        &mut self,
        qpos: &[f64; 26],
        kinds: &[Keypoint],
    ) -> Vec<([f64; 3], [f64; 4])> {
        self.data.qpos_mut().copy_from_slice(qpos);
        self.data.kinematics();
        kinds
            .iter()
            .map(|&k| {
                let (body, local) = keypoint_site(self.data.model(), &self.layout, k);
                (
                    world_point(&self.data, body, &local),
                    self.data.xquat()[body],
                )
            })
            .collect()
    }

    fn weights(&self, k: Keypoint) -> (f64, f64) {
        let c = &self.cfg;
        match k {
            Keypoint::Pelvis => (c.pelvis_pos_weight, c.pelvis_rot_weight),
            Keypoint::LeftFoot | Keypoint::RightFoot => (c.foot_pos_weight, c.foot_rot_weight),
            Keypoint::LeftHand | Keypoint::RightHand => (c.hand_weight, 0.0),
            _ => (c.knee_elbow_weight, 0.0),
        }
    }

    /// Lowest point of the foot collision capsules (m); needs kinematics.
    fn lowest_foot_point(&self, foot_body: usize) -> f64 {
        let m = self.data.model();
        let gb = m.geom_bodyid();
        let size = m.geom_size();
        let mut lowest = f64::MAX;
        for &g in &self.layout.foot_geoms {
            if gb[g] as usize != foot_body {
                continue;
            }
            let z = self.data.geom_xpos()[g][2]
                - self.data.geom_xmat()[g][8].abs() * size[g][1]
                - size[g][0];
            lowest = lowest.min(z);
        }
        lowest
    }

    /// Iterates DLS from the current qpos toward `targets`. Returns the final step norm.
    fn solve(&mut self, targets: &[Target], iterations: usize) -> f64 {
        let rows: usize = targets
            .iter()
            .map(|t| {
                3 + if t.quat.is_some() && t.rot_w > 0.0 {
                    3
                } else {
                    0
                }
            })
            .sum();
        let mut jac = vec![0.0; rows * NV];
        let mut err = vec![0.0; rows];
        let mut wts = vec![0.0; rows];
        let mut last = f64::MAX;
        for _ in 0..iterations {
            self.data.kinematics();
            self.data.com_pos();
            let mut r = 0;
            for t in targets {
                let p = world_point(&self.data, t.body, &t.local);
                let (jp, jr) = self.data.jac(true, t.quat.is_some(), &p, t.body);
                for a in 0..3 {
                    err[r] = t.pos[a] - p[a];
                    wts[r] = t.pos_w;
                    jac[r * NV..(r + 1) * NV].copy_from_slice(&jp[a * NV..(a + 1) * NV]);
                    r += 1;
                }
                if let Some(q) = t.quat {
                    if t.rot_w > 0.0 {
                        let cur = self.data.xquat()[t.body];
                        // World-frame rotation taking the current orientation to the target.
                        let rel = quat_mul(&q, &[cur[0], -cur[1], -cur[2], -cur[3]]);
                        let e = quat_to_rotvec(&rel);
                        for a in 0..3 {
                            err[r] = e[a];
                            wts[r] = t.rot_w;
                            jac[r * NV..(r + 1) * NV].copy_from_slice(&jr[a * NV..(a + 1) * NV]);
                            r += 1;
                        }
                    }
                }
            }
            // (JᵀWJ + λI + μP) dq = JᵀW e + μ P (q_default − q), P selecting the joints.
            let mut a = vec![0.0; NV * NV];
            let mut b = vec![0.0; NV];
            for row in 0..rows {
                let w = wts[row];
                let jr = &jac[row * NV..(row + 1) * NV];
                for i in 0..NV {
                    if jr[i] == 0.0 {
                        continue;
                    }
                    b[i] += w * jr[i] * err[row];
                    for j in 0..NV {
                        a[i * NV + j] += w * jr[i] * jr[j];
                    }
                }
            }
            let qpos = self.data.qpos();
            for i in 0..NV {
                a[i * NV + i] += self.cfg.damping;
                if i >= 6 {
                    let j = i - 6;
                    a[i * NV + i] += self.cfg.posture_weight;
                    b[i] +=
                        self.cfg.posture_weight * (self.default_pose[j] - qpos[QPOS_JOINTS + j]);
                }
            }
            if !cholesky_solve(&mut a, &mut b, NV) {
                break;
            }
            let step = b.iter().map(|v| v * v).sum::<f64>().sqrt();
            // SAFETY: qpos has nq entries and b nv entries, as mj_integratePos requires.
            unsafe {
                let m = self.data.model().ffi() as *const _;
                let q = self.data.qpos_mut().as_mut_ptr();
                mujoco_rs::mujoco_c::mj_integratePos(m, q, b.as_ptr(), 1.0);
            }
            let ranges = self.layout.joint_ranges;
            let qpos = self.data.qpos_mut();
            for j in 0..NUM_JOINTS {
                qpos[QPOS_JOINTS + j] = qpos[QPOS_JOINTS + j].clamp(ranges[j][0], ranges[j][1]);
            }
            last = step;
            if step < self.cfg.tolerance {
                break;
            }
        }
        self.data.kinematics();
        last
    }

    /// The IK targets of frame `f`: one per keypoint track.
    fn frame_targets(&self, traj: &KeypointTrajectory, f: usize) -> Vec<Target> {
        traj.tracks
            .iter()
            .map(|tr| {
                let (body, local) = keypoint_site(self.data.model(), &self.layout, tr.keypoint);
                let (pos_w, rot_w) = self.weights(tr.keypoint);
                Target {
                    body,
                    local,
                    pos: tr.pos[f],
                    quat: tr.quat.as_ref().map(|q| q[f]),
                    pos_w,
                    rot_w,
                    keypoint: tr.keypoint,
                }
            })
            .collect()
    }

    /// Keeps the soles on or above the floor: lifts a penetrating foot's target and re-solves,
    /// up to three times.
    fn lift_feet(&mut self, targets: &mut [Target]) {
        for _ in 0..3 {
            let mut lifted = false;
            for t in targets.iter_mut() {
                if matches!(t.keypoint, Keypoint::LeftFoot | Keypoint::RightFoot) {
                    let low = self.lowest_foot_point(t.body);
                    if low < -1e-3 {
                        t.pos[2] -= low;
                        lifted = true;
                    }
                }
            }
            if !lifted {
                break;
            }
            self.solve(targets, self.cfg.max_iterations);
        }
    }

    /// Retargets a whole trajectory (which must have pelvis and both feet) to an H1 clip.
    pub fn retarget(
        &mut self,
        name: &str,
        traj: &KeypointTrajectory,
    ) -> Result<(Clip, RetargetReport)> {
        for k in [Keypoint::Pelvis, Keypoint::LeftFoot, Keypoint::RightFoot] {
            if traj.track(k).is_none() {
                return Err(MotionError::Invalid(format!(
                    "{name}: keypoint `{}` is required for retargeting",
                    k.name()
                )));
            }
        }
        let n = traj.frames();
        if n < 2 {
            return Err(MotionError::Invalid(format!(
                "{name}: needs at least 2 frames, got {n}"
            )));
        }
        // Start from the default pose under the first pelvis keypoint.
        {
            let pelvis = traj.track(Keypoint::Pelvis).unwrap();
            let qpos = self.data.qpos_mut();
            qpos[..3].copy_from_slice(&pelvis.pos[0]);
            qpos[3..7]
                .copy_from_slice(&pelvis.quat.as_ref().map_or([1.0, 0.0, 0.0, 0.0], |q| q[0]));
            qpos[QPOS_JOINTS..].copy_from_slice(&self.default_pose);
        }
        let (mut root_pos, mut root_quat, mut joint_pos) = (vec![], vec![], vec![]);
        let (mut err_sum, mut err_max, mut err_count, mut pen_max) = (0.0, 0.0f64, 0usize, 0.0f64);
        let mut frame_errors = Vec::with_capacity(n);
        let mut by_kp: Vec<(String, f64)> = traj
            .tracks
            .iter()
            .map(|t| (t.keypoint.name().to_string(), 0.0))
            .collect();
        for f in 0..n {
            let mut targets = self.frame_targets(traj, f);
            // The first frame has no warm start from a previous one: more iterations.
            let iterations = if f == 0 {
                self.cfg.max_iterations * 4
            } else {
                self.cfg.max_iterations
            };
            self.solve(&targets, iterations);
            self.lift_feet(&mut targets);
            let mut worst = (0.0f64, String::new());
            for (ti, t) in targets.iter().enumerate() {
                let p = world_point(&self.data, t.body, &t.local);
                let want = traj.track(t.keypoint).unwrap().pos[f];
                let e = ((p[0] - want[0]).powi(2)
                    + (p[1] - want[1]).powi(2)
                    + (p[2] - want[2]).powi(2))
                .sqrt();
                err_sum += e;
                err_max = err_max.max(e);
                by_kp[ti].1 = by_kp[ti].1.max(e);
                err_count += 1;
                if e > worst.0 {
                    worst = (e, t.keypoint.name().to_string());
                }
            }
            frame_errors.push(worst);
            for b in [self.layout.left_foot_body, self.layout.right_foot_body] {
                pen_max = pen_max.max(-self.lowest_foot_point(b));
            }
            let q = self.data.qpos();
            root_pos.push([q[0], q[1], q[2]]);
            root_quat.push([q[3], q[4], q[5], q[6]]);
            joint_pos.push(q[QPOS_JOINTS..QPOS_JOINTS + NUM_JOINTS].try_into().unwrap());
        }
        let report = RetargetReport {
            frames: n,
            mean_keypoint_error_m: err_sum / err_count as f64,
            max_keypoint_error_m: err_max,
            max_foot_penetration_m: pen_max.max(0.0),
            max_error_by_keypoint: by_kp,
            frame_errors,
        };
        let clip = Clip::new(
            name,
            traj.fps,
            root_pos,
            root_quat,
            joint_pos,
            Some(traj.clone()),
        );
        Ok((clip, report))
    }
}

#[cfg(test)]
mod tests {
    use super::cholesky_solve;

    #[test]
    fn cholesky_solves_spd_systems() {
        let mut a = vec![4.0, 2.0, 0.6, 2.0, 5.0, 1.0, 0.6, 1.0, 3.0];
        let x = [1.0, -2.0, 0.5];
        let a0 = a.clone();
        let mut b: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|j| a0[i * 3 + j] * x[j]).sum())
            .collect();
        assert!(cholesky_solve(&mut a, &mut b, 3));
        for i in 0..3 {
            assert!((b[i] - x[i]).abs() < 1e-12);
        }
    }
}
