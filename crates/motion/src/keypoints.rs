//! Keypoint trajectories: the one type every motion source (synthesizer, BVH import)
//! produces and the IK retargeter consumes. World frame, z up, metres, a fixed frame rate.
use serde::{Deserialize, Serialize};

/// The body points a source may provide. Pelvis and feet are required for retargeting.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Keypoint {
    Pelvis,
    LeftFoot,
    RightFoot,
    LeftHand,
    RightHand,
    LeftKnee,
    RightKnee,
    LeftElbow,
    RightElbow,
}

impl Keypoint {
    pub const ALL: [Keypoint; 9] = [
        Keypoint::Pelvis,
        Keypoint::LeftFoot,
        Keypoint::RightFoot,
        Keypoint::LeftHand,
        Keypoint::RightHand,
        Keypoint::LeftKnee,
        Keypoint::RightKnee,
        Keypoint::LeftElbow,
        Keypoint::RightElbow,
    ];
    pub fn name(self) -> &'static str {
        match self {
            Keypoint::Pelvis => "pelvis",
            Keypoint::LeftFoot => "left_foot",
            Keypoint::RightFoot => "right_foot",
            Keypoint::LeftHand => "left_hand",
            Keypoint::RightHand => "right_hand",
            Keypoint::LeftKnee => "left_knee",
            Keypoint::RightKnee => "right_knee",
            Keypoint::LeftElbow => "left_elbow",
            Keypoint::RightElbow => "right_elbow",
        }
    }
    pub fn from_name(s: &str) -> Option<Keypoint> {
        Keypoint::ALL.into_iter().find(|k| k.name() == s)
    }
}

/// One keypoint over time: positions, and orientations (w, x, y, z) where the source has them.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    pub keypoint: Keypoint,
    pub pos: Vec<[f64; 3]>,
    pub quat: Option<Vec<[f64; 4]>>,
}

impl Track {
    /// An empty track, with an orientation series when `with_quat`.
    pub fn empty(keypoint: Keypoint, with_quat: bool) -> Track {
        Track {
            keypoint,
            pos: Vec::new(),
            quat: with_quat.then(Vec::new),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct KeypointTrajectory {
    pub fps: f64,
    pub tracks: Vec<Track>,
}

impl KeypointTrajectory {
    pub fn frames(&self) -> usize {
        self.tracks.first().map_or(0, |t| t.pos.len())
    }
    pub fn track(&self, k: Keypoint) -> Option<&Track> {
        self.tracks.iter().find(|t| t.keypoint == k)
    }

    /// Linear resampling (orientations by normalized lerp) to `fps`.
    pub fn resample(&self, fps: f64) -> KeypointTrajectory {
        let n = self.frames();
        if n < 2 || (fps - self.fps).abs() < 1e-9 {
            return self.clone();
        }
        let duration = (n - 1) as f64 / self.fps;
        let m = (duration * fps).floor() as usize + 1;
        let lerp_at = |i: usize| {
            let t = i as f64 / fps * self.fps;
            let a = (t.floor() as usize).min(n - 2);
            (a, (t - a as f64).clamp(0.0, 1.0))
        };
        let tracks = self
            .tracks
            .iter()
            .map(|tr| Track {
                keypoint: tr.keypoint,
                pos: (0..m)
                    .map(|i| {
                        let (a, u) = lerp_at(i);
                        let (p, q) = (tr.pos[a], tr.pos[a + 1]);
                        [0, 1, 2].map(|k| p[k] + u * (q[k] - p[k]))
                    })
                    .collect(),
                quat: tr.quat.as_ref().map(|qs| {
                    (0..m)
                        .map(|i| {
                            let (a, u) = lerp_at(i);
                            let (p, mut q) = (qs[a], qs[a + 1]);
                            if p.iter().zip(&q).map(|(x, y)| x * y).sum::<f64>() < 0.0 {
                                q = q.map(|v| -v);
                            }
                            let r = [0, 1, 2, 3].map(|k| p[k] + u * (q[k] - p[k]));
                            let norm = r.iter().map(|v| v * v).sum::<f64>().sqrt();
                            r.map(|v| v / norm)
                        })
                        .collect()
                }),
            })
            .collect();
        KeypointTrajectory { fps, tracks }
    }
}
