//! Gait synthesizer: the paper's reference clip kinds (forward, backward, sideways, turning
//! in place, circles, figure-8) plus standing, as keypoint trajectories from interpretable
//! parameters scaled to H1. Feet follow planned footholds — fixed in the world during stance,
//! a raised-cosine swing between — so nothing slides in stance. Deterministic from a seed.
use crate::keypoints::{Keypoint, KeypointTrajectory, Track};
use crate::retarget::Retargeter;
use drdp_sim::math::quat_from_yaw;
use drdp_sim::NUM_JOINTS;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// H1's leg length (hip pitch to ankle, m): thigh 0.4 + shank 0.4 (Menagerie h1.xml).
pub const H1_LEG_LENGTH_M: f64 = 0.8;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ClipKind {
    Forward,
    Backward,
    SidewaysLeft,
    SidewaysRight,
    TurnLeft,
    TurnRight,
    CircleLeft,
    CircleRight,
    Figure8,
    Standing,
}

impl ClipKind {
    pub const ALL: [ClipKind; 10] = [
        ClipKind::Forward,
        ClipKind::Backward,
        ClipKind::SidewaysLeft,
        ClipKind::SidewaysRight,
        ClipKind::TurnLeft,
        ClipKind::TurnRight,
        ClipKind::CircleLeft,
        ClipKind::CircleRight,
        ClipKind::Figure8,
        ClipKind::Standing,
    ];
    pub fn name(self) -> &'static str {
        match self {
            ClipKind::Forward => "walk_forward",
            ClipKind::Backward => "walk_backward",
            ClipKind::SidewaysLeft => "walk_sideways_left",
            ClipKind::SidewaysRight => "walk_sideways_right",
            ClipKind::TurnLeft => "turn_in_place_left",
            ClipKind::TurnRight => "turn_in_place_right",
            ClipKind::CircleLeft => "circle_left",
            ClipKind::CircleRight => "circle_right",
            ClipKind::Figure8 => "figure_8",
            ClipKind::Standing => "stand",
        }
    }
}

/// Interpretable gait parameters. Lengths default to fractions of H1's leg length.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GaitParams {
    /// Forward speed of the forward clip (m/s); other clips scale from it.
    pub speed_mps: f64,
    /// Steps per second (two steps per gait cycle). Step length = speed / cadence.
    pub cadence_hz: f64,
    /// Fraction of a gait cycle each foot spends in swing (walking: < 0.5, double support between).
    pub swing_fraction: f64,
    /// Peak foot lift during swing (m).
    pub foot_clearance_m: f64,
    /// Pelvis height change from the default standing pose (m, negative = lower).
    pub pelvis_height_offset_m: f64,
    /// Pelvis vertical bob amplitude (m), twice per cycle.
    pub pelvis_bob_m: f64,
    /// Fore-aft hand swing amplitude (m), opposite to the legs.
    pub arm_swing_m: f64,
    /// Clip length (s) and rate (Hz).
    pub duration_s: f64,
    pub fps: f64,
    /// Time to ramp the velocity from rest (s).
    pub ramp_s: f64,
}

impl Default for GaitParams {
    fn default() -> Self {
        GaitParams {
            speed_mps: 0.8,
            cadence_hz: 1.8,
            swing_fraction: 0.4,
            foot_clearance_m: 0.1 * H1_LEG_LENGTH_M,
            pelvis_height_offset_m: -0.025 * H1_LEG_LENGTH_M,
            pelvis_bob_m: 0.015 * H1_LEG_LENGTH_M,
            arm_swing_m: 0.12,
            duration_s: 10.0,
            fps: 50.0,
            ramp_s: 0.5,
        }
    }
}

impl GaitParams {
    pub fn step_length_m(&self) -> f64 {
        self.speed_mps / self.cadence_hz
    }

    /// (vx, vy, ωz) of a clip kind at time t, before the ramp.
    fn command(&self, kind: ClipKind, t: f64) -> [f64; 3] {
        let v = self.speed_mps;
        match kind {
            ClipKind::Forward => [v, 0.0, 0.0],
            ClipKind::Backward => [-0.6 * v, 0.0, 0.0],
            ClipKind::SidewaysLeft => [0.0, 0.4 * v, 0.0],
            ClipKind::SidewaysRight => [0.0, -0.4 * v, 0.0],
            ClipKind::TurnLeft => [0.0, 0.0, 0.8],
            ClipKind::TurnRight => [0.0, 0.0, -0.8],
            ClipKind::CircleLeft => [0.75 * v, 0.0, 0.5],
            ClipKind::CircleRight => [0.75 * v, 0.0, -0.5],
            ClipKind::Figure8 => {
                // One loop each way over the clip.
                let w = 2.0 * PI / (0.5 * self.duration_s);
                [0.5 * v, 0.0, if t < 0.5 * self.duration_s { w } else { -w }]
            }
            ClipKind::Standing => [0.0; 3],
        }
    }
}

/// H1's standing keypoints relative to the pelvis (heading frame), from forward kinematics of
/// the default pose: the synthesizer places feet and hands around these.
#[derive(Debug, Clone)]
pub struct Nominal {
    pub pelvis_height_m: f64,
    pub foot_offset: [[f64; 3]; 2],
    pub hand_offset: [[f64; 3]; 2],
}

impl Nominal {
    pub fn of_h1(retargeter: &mut Retargeter, default_pose: &[f64; NUM_JOINTS]) -> Nominal {
        let mut qpos = [0.0; 26];
        qpos[2] = 1.0;
        qpos[3] = 1.0;
        qpos[7..].copy_from_slice(default_pose);
        let kinds = [
            Keypoint::LeftFoot,
            Keypoint::RightFoot,
            Keypoint::LeftHand,
            Keypoint::RightHand,
        ];
        let k = retargeter.keypoints_of(&qpos, &kinds);
        // Put the lower ankle at its height above a flat floor.
        let ankle_height = 0.0713;
        let drop = k[0].0[2].min(k[1].0[2]) - ankle_height;
        let rel = |p: [f64; 3]| [p[0], p[1], p[2] - 1.0];
        Nominal {
            pelvis_height_m: 1.0 - drop,
            foot_offset: [rel(k[0].0), rel(k[1].0)],
            hand_offset: [rel(k[2].0), rel(k[3].0)],
        }
    }
}

fn smooth(u: f64) -> f64 {
    0.5 - 0.5 * (PI * u.clamp(0.0, 1.0)).cos()
}

fn rotate_z(yaw: f64, v: [f64; 3]) -> [f64; 3] {
    let (s, c) = yaw.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]]
}

/// The root's planar path (x, y, yaw), integrated finely from the clip's commands over a
/// margin before and after the clip, so every stance interval has a mid-point on it.
struct RootPath {
    samples: Vec<(f64, f64, f64)>,
    /// Integration step (s).
    h: f64,
    /// Time covered before t = 0 (s).
    margin: f64,
}

impl RootPath {
    fn integrate(kind: ClipKind, params: &GaitParams, margin: f64, speed_jitter: f64) -> RootPath {
        let sub = 10;
        let h = 1.0 / params.fps / sub as f64;
        let total = ((params.duration_s + 2.0 * margin) / h).ceil() as usize + 1;
        let mut samples = Vec::with_capacity(total);
        let (mut x, mut y, mut yaw) = (0.0f64, 0.0f64, 0.0f64);
        for i in 0..total {
            let t = i as f64 * h - margin;
            samples.push((x, y, yaw));
            let ramp = if params.ramp_s > 0.0 {
                smooth((t / params.ramp_s).clamp(0.0, 1.0))
            } else {
                1.0
            };
            let ramp = if t < 0.0 { 0.0 } else { ramp };
            let c = params.command(kind, t.max(0.0));
            let (vx, vy, wz) = (
                c[0] * ramp * speed_jitter,
                c[1] * ramp * speed_jitter,
                c[2] * ramp,
            );
            let (s, co) = yaw.sin_cos();
            x += (co * vx - s * vy) * h;
            y += (s * vx + co * vy) * h;
            yaw += wz * h;
        }
        RootPath { samples, h, margin }
    }

    /// (x, y, yaw) at time `t`, interpolated.
    fn at(&self, t: f64) -> (f64, f64, f64) {
        let total = self.samples.len();
        let f = ((t + self.margin) / self.h).clamp(0.0, (total - 1) as f64);
        let a = (f.floor() as usize).min(total - 2);
        let u = f - a as f64;
        let (p, q) = (self.samples[a], self.samples[a + 1]);
        (
            p.0 + u * (q.0 - p.0),
            p.1 + u * (q.1 - p.1),
            p.2 + u * (q.2 - p.2),
        )
    }
}

/// The stepping pattern along a root path: the left foot swings during gait phase
/// [0, swing_fraction), the right during [0.5, 0.5 + swing_fraction).
struct Steps<'a> {
    path: &'a RootPath,
    params: &'a GaitParams,
    nominal: &'a Nominal,
    /// Gait cycle (s): two steps.
    cycle: f64,
    phase0: f64,
    stepping: bool,
}

impl Steps<'_> {
    fn phase(&self, t: f64) -> f64 {
        ((t / self.cycle) + self.phase0).rem_euclid(1.0)
    }

    /// Foothold (position, yaw) of foot `side` for the stance interval whose middle is at
    /// `stance_mid`.
    fn foothold(&self, side: usize, stance_mid: f64) -> ([f64; 3], f64) {
        let (px, py, pyaw) = self.path.at(stance_mid);
        let off = rotate_z(pyaw, self.nominal.foot_offset[side]);
        (
            [
                px + off[0],
                py + off[1],
                self.nominal.pelvis_height_m + self.nominal.foot_offset[side][2],
            ],
            pyaw,
        )
    }

    /// Foot `side` at time `t`: on its foothold in stance, on a smooth lifted arc between
    /// two footholds in swing.
    fn foot_at(&self, side: usize, t: f64) -> ([f64; 3], f64) {
        if !self.stepping {
            return self.foothold(side, 0.0);
        }
        let (cycle, s) = (self.cycle, self.params.swing_fraction);
        let start = if side == 0 { 0.0 } else { 0.5 };
        // Cycle index whose swing for this foot starts at or before t.
        let rel = (t / cycle + self.phase0 - start).floor();
        let swing_start = (rel + start - self.phase0) * cycle;
        let swing_end = swing_start + s * cycle;
        let next_swing = swing_start + cycle;
        if t < swing_end {
            // In swing from the previous stance (ending at swing_start) to the next one.
            let prev_mid = swing_start - 0.5 * (1.0 - s) * cycle;
            let next_mid = swing_end + 0.5 * (1.0 - s) * cycle;
            let (a, ya) = self.foothold(side, prev_mid);
            let (b, yb) = self.foothold(side, next_mid);
            let u = (t - swing_start) / (swing_end - swing_start);
            let w = smooth(u);
            let lift = self.params.foot_clearance_m * (PI * u).sin();
            (
                [
                    a[0] + w * (b[0] - a[0]),
                    a[1] + w * (b[1] - a[1]),
                    a[2] + lift,
                ],
                ya + w * (yb - ya),
            )
        } else {
            self.foothold(side, 0.5 * (swing_end + next_swing))
        }
    }
}

/// Synthesizes one clip kind's keypoints (pelvis with orientation, feet with orientation,
/// hands) at `params.fps`.
pub fn synthesize(
    kind: ClipKind,
    params: &GaitParams,
    nominal: &Nominal,
    seed: u64,
) -> KeypointTrajectory {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ kind as u64);
    // Small, seeded variation so clips of the same kind differ between seeds.
    let speed_jitter = 1.0 + rng.random_range(-0.03..=0.03);
    let phase0 = rng.random_range(0.0..0.05);
    let dt = 1.0 / params.fps;
    let n = (params.duration_s * params.fps).round() as usize + 1;
    let cycle = 2.0 / params.cadence_hz;
    let stepping = kind != ClipKind::Standing;
    let path = RootPath::integrate(kind, params, 2.0 * cycle, speed_jitter);
    let steps = Steps {
        path: &path,
        params,
        nominal,
        cycle,
        phase0,
        stepping,
    };
    let s = params.swing_fraction;
    let mut pelvis = Track::empty(Keypoint::Pelvis, true);
    let mut feet = [
        Track::empty(Keypoint::LeftFoot, true),
        Track::empty(Keypoint::RightFoot, true),
    ];
    let mut hands = [
        Track::empty(Keypoint::LeftHand, false),
        Track::empty(Keypoint::RightHand, false),
    ];
    for i in 0..n {
        let t = i as f64 * dt;
        let (px, py, pyaw) = path.at(t);
        let ph = steps.phase(t);
        let bob = if stepping {
            params.pelvis_bob_m * (4.0 * PI * ph).cos()
        } else {
            0.0
        };
        let z = nominal.pelvis_height_m
            + if stepping {
                params.pelvis_height_offset_m
            } else {
                0.0
            }
            + bob;
        pelvis.pos.push([px, py, z]);
        pelvis.quat.as_mut().unwrap().push(quat_from_yaw(pyaw));
        for side in 0..2 {
            let (p, fy) = steps.foot_at(side, t);
            feet[side].pos.push(p);
            feet[side].quat.as_mut().unwrap().push(quat_from_yaw(fy));
        }
        let swing = if stepping {
            params.arm_swing_m * (2.0 * PI * (ph - 0.5 * s)).sin()
        } else {
            0.0
        };
        for side in 0..2 {
            let sign = if side == 0 { -1.0 } else { 1.0 };
            let mut off = nominal.hand_offset[side];
            off[0] += sign * swing;
            let o = rotate_z(pyaw, off);
            hands[side].pos.push([px + o[0], py + o[1], z + o[2]]);
        }
    }
    let [lf, rf] = feet;
    let [lh, rh] = hands;
    KeypointTrajectory {
        fps: params.fps,
        tracks: vec![pelvis, lf, rf, lh, rh],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn nominal() -> Nominal {
        Nominal {
            pelvis_height_m: 0.976,
            foot_offset: [[-0.05, 0.2, -0.905], [-0.05, -0.2, -0.905]],
            hand_offset: [[0.1, 0.3, -0.2], [0.1, -0.3, -0.2]],
        }
    }

    #[test]
    fn stance_feet_do_not_slide_and_swing_clears() {
        let p = GaitParams::default();
        let traj = synthesize(ClipKind::Forward, &p, &nominal(), 0);
        let lf = traj.track(Keypoint::LeftFoot).unwrap();
        let ground = 0.976 - 0.905;
        let mut max_lift: f64 = 0.0;
        let mut stance_slide: f64 = 0.0;
        for w in lf.pos.windows(2) {
            let lift = w[0][2] - ground;
            max_lift = max_lift.max(lift);
            if lift.abs() < 1e-9 && (w[1][2] - ground).abs() < 1e-9 {
                stance_slide = stance_slide
                    .max(((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt());
            }
        }
        assert!(
            stance_slide < 1e-9,
            "stance foot slid {stance_slide} m in a frame"
        );
        assert!(
            (max_lift - p.foot_clearance_m).abs() < 0.01,
            "lift {max_lift}"
        );
        // Same seed, same clip; different seed, different clip.
        assert_eq!(synthesize(ClipKind::Forward, &p, &nominal(), 0), traj);
        assert_ne!(synthesize(ClipKind::Forward, &p, &nominal(), 1), traj);
    }

    #[test]
    fn forward_pelvis_speed_matches_parameter() {
        let p = GaitParams::default();
        let traj = synthesize(ClipKind::Forward, &p, &nominal(), 0);
        let pel = &traj.track(Keypoint::Pelvis).unwrap().pos;
        let dist = pel.last().unwrap()[0] - pel[0][0];
        let speed = dist / p.duration_s;
        assert!((speed / p.speed_mps - 1.0).abs() < 0.1, "speed {speed}");
    }
}
