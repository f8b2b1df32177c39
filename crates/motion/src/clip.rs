//! A retargeted H1 motion clip: root position, root quaternion (w, x, y, z) and the 19 joint
//! positions per frame at a fixed rate, plus the keypoints it was retargeted from. Velocities
//! are derived by finite differences on load. Stored as `.npz` (SPEC §7), written atomically.
use crate::error::{MotionError, Result};
use crate::keypoints::{Keypoint, KeypointTrajectory, Track};
use drdp_sim::math::{quat_mul, quat_to_mat, rotate_inverse, yaw};
use drdp_sim::NUM_JOINTS;
use ndarray::{Array1, Array2, Array3};
use ndarray_npy::{NpzReader, NpzWriter};
use std::fs::File;
use std::io::Write;
use std::path::Path;

/// Half-width (rad) of the dead band on left − right hip pitch for counting steps: a walk's
/// legs pass with ±0.3–0.6 rad between them, a standing sway stays well inside 0.1.
const CADENCE_BAND_RAD: f64 = 0.1;

#[derive(Debug, Clone, PartialEq)]
pub struct Clip {
    pub name: String,
    pub fps: f64,
    pub root_pos: Vec<[f64; 3]>,
    pub root_quat: Vec<[f64; 4]>,
    pub joint_pos: Vec<[f64; NUM_JOINTS]>,
    /// The keypoints the clip was retargeted from, if known.
    pub keypoints: Option<KeypointTrajectory>,
    /// Root linear velocity, world frame (m/s). Derived.
    pub root_lin_vel: Vec<[f64; 3]>,
    /// Root angular velocity, body frame (rad/s), as MuJoCo's free-joint qvel. Derived.
    pub root_ang_vel: Vec<[f64; 3]>,
    /// Joint velocities (rad/s). Derived.
    pub joint_vel: Vec<[f64; NUM_JOINTS]>,
}

/// Conjugate of a unit quaternion.
fn conj(q: &[f64; 4]) -> [f64; 4] {
    [q[0], -q[1], -q[2], -q[3]]
}

/// Rotation vector (axis · angle) of a unit quaternion.
pub(crate) fn quat_to_rotvec(q: &[f64; 4]) -> [f64; 3] {
    let q = if q[0] < 0.0 { q.map(|v| -v) } else { *q };
    let s = (q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if s < 1e-12 {
        return [2.0 * q[1], 2.0 * q[2], 2.0 * q[3]];
    }
    let angle = 2.0 * s.atan2(q[0]);
    [q[1] / s * angle, q[2] / s * angle, q[3] / s * angle]
}

impl Clip {
    /// Builds a clip from poses and derives its velocities.
    pub fn new(
        name: impl Into<String>,
        fps: f64,
        root_pos: Vec<[f64; 3]>,
        root_quat: Vec<[f64; 4]>,
        joint_pos: Vec<[f64; NUM_JOINTS]>,
        keypoints: Option<KeypointTrajectory>,
    ) -> Clip {
        let mut c = Clip {
            name: name.into(),
            fps,
            root_pos,
            root_quat,
            joint_pos,
            keypoints,
            root_lin_vel: vec![],
            root_ang_vel: vec![],
            joint_vel: vec![],
        };
        c.derive_velocities();
        c
    }

    pub fn frames(&self) -> usize {
        self.root_pos.len()
    }

    pub fn duration_s(&self) -> f64 {
        (self.frames().saturating_sub(1)) as f64 / self.fps
    }

    /// Central differences inside, one-sided at the ends.
    fn derive_velocities(&mut self) {
        let n = self.frames();
        let dt = 1.0 / self.fps;
        let span = |i: usize| -> (usize, usize) {
            if n < 2 {
                (0, 0)
            } else if i == 0 {
                (0, 1)
            } else if i == n - 1 {
                (n - 2, n - 1)
            } else {
                (i - 1, i + 1)
            }
        };
        self.root_lin_vel = (0..n)
            .map(|i| {
                let (a, b) = span(i);
                if a == b {
                    return [0.0; 3];
                }
                let h = (b - a) as f64 * dt;
                [0, 1, 2].map(|k| (self.root_pos[b][k] - self.root_pos[a][k]) / h)
            })
            .collect();
        self.root_ang_vel = (0..n)
            .map(|i| {
                let (a, b) = span(i);
                if a == b {
                    return [0.0; 3];
                }
                let h = (b - a) as f64 * dt;
                // Body-frame rotation from a to b: q_a⁻¹ ⊗ q_b.
                let rel = quat_mul(&conj(&self.root_quat[a]), &self.root_quat[b]);
                quat_to_rotvec(&rel).map(|v| v / h)
            })
            .collect();
        self.joint_vel = (0..n)
            .map(|i| {
                let (a, b) = span(i);
                if a == b {
                    return [0.0; NUM_JOINTS];
                }
                let h = (b - a) as f64 * dt;
                let mut v = [0.0; NUM_JOINTS];
                for j in 0..NUM_JOINTS {
                    v[j] = (self.joint_pos[b][j] - self.joint_pos[a][j]) / h;
                }
                v
            })
            .collect();
    }

    /// Mean horizontal root speed (m/s) over the clip.
    pub fn mean_root_speed(&self) -> f64 {
        let n = self.frames();
        if n < 2 {
            return 0.0;
        }
        let mut dist = 0.0;
        for i in 1..n {
            let (a, b) = (self.root_pos[i - 1], self.root_pos[i]);
            dist += ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        }
        dist / self.duration_s()
    }

    /// Mean heading rate (rad/s, + = left turn): the root's yaw change over the clip, unwrapped
    /// frame to frame so a turn past ±π counts in full, divided by the duration.
    pub fn mean_yaw_rate(&self) -> f64 {
        if self.frames() < 2 {
            return 0.0;
        }
        let mut total = 0.0;
        for w in self.root_quat.windows(2) {
            let d = yaw(&w[1]) - yaw(&w[0]);
            total +=
                (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        }
        total / self.duration_s()
    }

    /// Steps per minute, counted where the legs pass each other: the left minus right hip
    /// pitch changes sign, with a hysteresis of ±`CADENCE_BAND_RAD` so a standing clip's
    /// sway counts no steps. Each sign change is one step (one foot placed).
    pub fn cadence_steps_per_min(&self) -> f64 {
        const LEFT_HIP_PITCH: usize = 2;
        const RIGHT_HIP_PITCH: usize = 7;
        if self.frames() < 2 {
            return 0.0;
        }
        let mut side = 0i8;
        let mut steps = 0usize;
        for q in &self.joint_pos {
            let d = q[LEFT_HIP_PITCH] - q[RIGHT_HIP_PITCH];
            let now = if d > CADENCE_BAND_RAD {
                1
            } else if d < -CADENCE_BAND_RAD {
                -1
            } else {
                side
            };
            if side != 0 && now != side {
                steps += 1;
            }
            side = now;
        }
        steps as f64 / self.duration_s() * 60.0
    }

    /// Joint positions at time `t` (s), linearly interpolated and held at the ends.
    pub fn joint_pos_at(&self, t: f64) -> [f64; NUM_JOINTS] {
        let n = self.frames();
        let x = (t * self.fps).clamp(0.0, (n.max(1) - 1) as f64);
        let (i, w) = (x.floor() as usize, x.fract());
        let j = (i + 1).min(n - 1);
        let (a, b) = (&self.joint_pos[i], &self.joint_pos[j]);
        std::array::from_fn(|k| a[k] + w * (b[k] - a[k]))
    }

    /// The study's smoothness (SPEC §5: Σ_t ‖a_t − a_{t−1}‖² over an episode of `seconds`)
    /// of a policy that tracks this clip exactly at `policy_dt`, with q_des = q_default +
    /// `action_scale`·a, i.e. a = Δq / action_scale. The per-step mean over the clip is
    /// scaled to the episode length, so short clips are comparable. A floor for what an expert
    /// imitating the clip can score: PD lag only adds to it.
    pub fn action_smoothness(&self, action_scale: f64, policy_dt: f64, seconds: f64) -> f64 {
        let steps = (self.duration_s() / policy_dt).floor() as usize;
        if steps == 0 {
            return 0.0;
        }
        let mut prev = self.joint_pos_at(0.0);
        let mut sum = 0.0;
        for k in 1..=steps {
            let q = self.joint_pos_at(k as f64 * policy_dt);
            sum += q
                .iter()
                .zip(&prev)
                .map(|(a, b)| ((a - b) / action_scale).powi(2))
                .sum::<f64>();
            prev = q;
        }
        sum / steps as f64 * (seconds / policy_dt)
    }

    /// Root linear velocity of frame `i` in the root's own frame.
    pub fn root_lin_vel_local(&self, i: usize) -> [f64; 3] {
        rotate_inverse(&quat_to_mat(&self.root_quat[i]), &self.root_lin_vel[i])
    }

    /// Full MuJoCo state of frame `i`: qpos (26) and qvel (25).
    pub fn qpos_qvel(&self, i: usize) -> ([f64; 26], [f64; 25]) {
        let mut qpos = [0.0; 26];
        let mut qvel = [0.0; 25];
        qpos[..3].copy_from_slice(&self.root_pos[i]);
        qpos[3..7].copy_from_slice(&self.root_quat[i]);
        qpos[7..].copy_from_slice(&self.joint_pos[i]);
        qvel[..3].copy_from_slice(&self.root_lin_vel[i]);
        qvel[3..6].copy_from_slice(&self.root_ang_vel[i]);
        qvel[6..].copy_from_slice(&self.joint_vel[i]);
        (qpos, qvel)
    }

    /// Writes `.npz` atomically (temp name, fsync, rename).
    pub fn save(&self, path: &Path) -> Result<()> {
        let n = self.frames();
        drdp_run::atomic::write_file_with(path, |tmp| {
            let io = |e: &dyn std::fmt::Display| e.to_string();
            let file = File::create(tmp).map_err(|e| io(&e))?;
            let mut npz = NpzWriter::new(file);
            let arr2 =
                |rows: Vec<f64>, cols: usize| Array2::from_shape_vec((n, cols), rows).unwrap();
            npz.add_array("root_pos", &arr2(self.root_pos.concat(), 3))
                .map_err(|e| io(&e))?;
            npz.add_array("root_quat", &arr2(self.root_quat.concat(), 4))
                .map_err(|e| io(&e))?;
            npz.add_array("joint_pos", &arr2(self.joint_pos.concat(), NUM_JOINTS))
                .map_err(|e| io(&e))?;
            npz.add_array("fps", &Array1::from_vec(vec![self.fps]))
                .map_err(|e| io(&e))?;
            let name_bytes = Array1::from_vec(self.name.as_bytes().to_vec());
            npz.add_array("name_utf8", &name_bytes)
                .map_err(|e| io(&e))?;
            if let Some(kp) = &self.keypoints {
                let k = kp.tracks.len();
                let mut pos = Vec::with_capacity(n * k * 3);
                for f in 0..kp.frames() {
                    for t in &kp.tracks {
                        pos.extend_from_slice(&t.pos[f]);
                    }
                }
                let arr = Array3::from_shape_vec((kp.frames(), k, 3), pos).unwrap();
                npz.add_array("keypoints", &arr).map_err(|e| io(&e))?;
                let names: Vec<&str> = kp.tracks.iter().map(|t| t.keypoint.name()).collect();
                let names = Array1::from_vec(names.join(",").into_bytes());
                npz.add_array("keypoint_names_utf8", &names)
                    .map_err(|e| io(&e))?;
            }
            let mut file = npz.finish().map_err(|e| io(&e))?;
            file.flush().map_err(|e| io(&e))
        })
        .map_err(|e| MotionError::Io {
            path: e.path,
            message: e.message,
        })
    }

    /// Reads `.npz`, checking every array's shape and values.
    pub fn load(path: &Path) -> Result<Clip> {
        let err = |field: &str, message: String| MotionError::Clip {
            path: path.to_path_buf(),
            field: field.into(),
            message,
        };
        let file = File::open(path).map_err(|e| MotionError::Io {
            path: path.to_path_buf(),
            message: format!("cannot open: {e}"),
        })?;
        let mut npz = NpzReader::new(file).map_err(|e| {
            err(
                "(archive)",
                format!("not a readable .npz ({e}); re-export the clip"),
            )
        })?;
        let mut f64_2d = |name: &str, cols: usize| -> Result<Vec<f64>> {
            let a: Array2<f64> = npz
                .by_name(name)
                .map_err(|e| err(name, format!("missing or not a float64 2-D array ({e})")))?;
            if a.ncols() != cols {
                return Err(err(
                    name,
                    format!("expected {cols} columns, got {}", a.ncols()),
                ));
            }
            let v: Vec<f64> = a.iter().copied().collect();
            if v.iter().any(|x| !x.is_finite()) {
                return Err(err(name, "contains NaN or infinite values".into()));
            }
            Ok(v)
        };
        let root_pos = f64_2d("root_pos", 3)?;
        let root_quat = f64_2d("root_quat", 4)?;
        let joint_pos = f64_2d("joint_pos", NUM_JOINTS)?;
        let n = root_pos.len() / 3;
        if n < 2 {
            return Err(err("root_pos", format!("needs at least 2 frames, got {n}")));
        }
        if root_quat.len() / 4 != n {
            return Err(err(
                "root_quat",
                format!("has {} frames, root_pos has {n}", root_quat.len() / 4),
            ));
        }
        if joint_pos.len() / NUM_JOINTS != n {
            return Err(err(
                "joint_pos",
                format!(
                    "has {} frames, root_pos has {n}",
                    joint_pos.len() / NUM_JOINTS
                ),
            ));
        }
        let fps: Array1<f64> = npz
            .by_name("fps")
            .map_err(|e| err("fps", format!("missing ({e})")))?;
        let fps = *fps.first().ok_or_else(|| err("fps", "is empty".into()))?;
        if !(fps.is_finite() && fps > 0.0) {
            return Err(err("fps", format!("must be > 0, got {fps}")));
        }
        let name = npz
            .by_name::<ndarray::OwnedRepr<u8>, ndarray::Ix1>("name_utf8")
            .ok()
            .and_then(|a| String::from_utf8(a.to_vec()).ok())
            .unwrap_or_else(|| {
                path.file_stem()
                    .map_or("clip".into(), |s| s.to_string_lossy().into_owned())
            });
        let mut quats = Vec::with_capacity(n);
        for (i, q) in root_quat.chunks(4).enumerate() {
            let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
            if (norm - 1.0).abs() > 1e-3 {
                return Err(err(
                    "root_quat",
                    format!("frame {i} is not a unit quaternion (norm {norm})"),
                ));
            }
            quats.push([q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm]);
        }
        let keypoints = match npz.by_name::<ndarray::OwnedRepr<f64>, ndarray::Ix3>("keypoints") {
            Ok(arr) => {
                let names: ndarray::Array1<u8> = npz
                    .by_name("keypoint_names_utf8")
                    .map_err(|e| err("keypoint_names_utf8", format!("missing ({e})")))?;
                let names = String::from_utf8(names.to_vec())
                    .map_err(|_| err("keypoint_names_utf8", "is not UTF-8".into()))?;
                let kinds = names
                    .split(',')
                    .map(|s| {
                        Keypoint::from_name(s).ok_or_else(|| {
                            err("keypoint_names_utf8", format!("unknown keypoint `{s}`"))
                        })
                    })
                    .collect::<Result<Vec<_>>>()?;
                let shape = arr.shape().to_vec();
                if shape[1] != kinds.len() || shape[2] != 3 {
                    return Err(err(
                        "keypoints",
                        format!("shape {shape:?} does not match {} names", kinds.len()),
                    ));
                }
                let tracks = kinds
                    .iter()
                    .enumerate()
                    .map(|(k, &kind)| Track {
                        keypoint: kind,
                        pos: (0..shape[0])
                            .map(|f| [arr[[f, k, 0]], arr[[f, k, 1]], arr[[f, k, 2]]])
                            .collect(),
                        quat: None,
                    })
                    .collect();
                Some(KeypointTrajectory { fps, tracks })
            }
            Err(_) => None,
        };
        Ok(Clip::new(
            name,
            fps,
            root_pos.chunks(3).map(|c| [c[0], c[1], c[2]]).collect(),
            quats,
            joint_pos
                .chunks(NUM_JOINTS)
                .map(|c| c.try_into().unwrap())
                .collect(),
            keypoints,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use drdp_sim::math::quat_from_yaw;

    #[test]
    fn action_smoothness_of_a_sinusoid() {
        // One joint q = A sin(2π f t): per step Δq ≈ A 2π f dt cos(·), mean square
        // (A 2π f dt)² / 2; in action units divide by the scale².
        let (fps, a, f, dt, scale) = (200.0, 0.3, 1.0, 0.02, 0.25);
        let n = 2001;
        let q = (0..n)
            .map(|i| {
                let mut v = [0.0; NUM_JOINTS];
                v[3] = a * (2.0 * std::f64::consts::PI * f * i as f64 / fps).sin();
                v
            })
            .collect();
        let clip = Clip::new(
            "s",
            fps,
            vec![[0.0; 3]; n],
            vec![[1.0, 0.0, 0.0, 0.0]; n],
            q,
            None,
        );
        let expect = (a * 2.0 * std::f64::consts::PI * f * dt / scale).powi(2) / 2.0 * 500.0;
        let got = clip.action_smoothness(scale, dt, 10.0);
        assert!((got - expect).abs() / expect < 0.01, "{got} vs {expect}");
        assert!((clip.joint_pos_at(0.25)[3] - a).abs() < 1e-9);
    }

    #[test]
    fn velocities_from_finite_differences() {
        let n = 50;
        let fps = 50.0;
        let clip = Clip::new(
            "t",
            fps,
            (0..n).map(|i| [0.5 * i as f64 / fps, 0.0, 1.0]).collect(),
            (0..n)
                .map(|i| quat_from_yaw(0.8 * i as f64 / fps))
                .collect(),
            (0..n).map(|i| [0.1 * i as f64 / fps; NUM_JOINTS]).collect(),
            None,
        );
        for i in [0, 10, 49] {
            assert!((clip.root_lin_vel[i][0] - 0.5).abs() < 1e-9);
            assert!(
                (clip.root_ang_vel[i][2] - 0.8).abs() < 1e-9,
                "{:?}",
                clip.root_ang_vel[i]
            );
            assert!((clip.joint_vel[i][7] - 0.1).abs() < 1e-9);
        }
        assert!((clip.mean_root_speed() - 0.5).abs() < 1e-9);
    }

    #[test]
    fn yaw_rate_through_a_full_turn_and_cadence_of_a_leg_swing() {
        // 6 s turning at 1.2 rad/s: 7.2 rad of heading, past ±π twice, counted in full.
        // The legs swing in antiphase at 1 Hz, ±0.4 rad: two passes per cycle = 120 steps/min;
        // a 0.05 rad sway (inside the dead band) counts none.
        let (fps, n) = (50.0, 301);
        let pi2 = 2.0 * std::f64::consts::PI;
        let legs = |amp: f64| -> Vec<[f64; NUM_JOINTS]> {
            (0..n)
                .map(|i| {
                    let s = amp * (pi2 * i as f64 / fps).sin();
                    let mut q = [0.0; NUM_JOINTS];
                    (q[2], q[7]) = (s, -s);
                    q
                })
                .collect()
        };
        let turning = |amp| {
            Clip::new(
                "t",
                fps,
                vec![[0.0, 0.0, 1.0]; n],
                (0..n)
                    .map(|i| quat_from_yaw(1.2 * i as f64 / fps))
                    .collect(),
                legs(amp),
                None,
            )
        };
        let walk = turning(0.4);
        assert!(
            (walk.mean_yaw_rate() - 1.2).abs() < 1e-9,
            "{}",
            walk.mean_yaw_rate()
        );
        let cadence = walk.cadence_steps_per_min();
        assert!((cadence - 120.0).abs() < 10.0 + 1e-9, "{cadence}");
        assert_eq!(turning(0.05).cadence_steps_per_min(), 0.0);
    }

    #[test]
    fn npz_round_trip_and_errors() {
        let dir = std::env::temp_dir().join(format!("drdp-clip-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("c.npz");
        let kp = KeypointTrajectory {
            fps: 50.0,
            tracks: vec![Track {
                keypoint: Keypoint::Pelvis,
                pos: vec![[0.0, 0.0, 1.0]; 3],
                quat: None,
            }],
        };
        let clip = Clip::new(
            "walk",
            50.0,
            vec![[0.0, 0.0, 1.0]; 3],
            vec![[1.0, 0.0, 0.0, 0.0]; 3],
            vec![[0.2; NUM_JOINTS]; 3],
            Some(kp),
        );
        clip.save(&path).unwrap();
        let back = Clip::load(&path).unwrap();
        assert_eq!(back, clip);
        std::fs::write(&path, b"not a zip").unwrap();
        let e = Clip::load(&path).unwrap_err().to_string();
        assert!(
            e.contains("c.npz") && e.contains("not a readable .npz"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}
