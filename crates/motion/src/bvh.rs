//! BVH motion capture import: a parser for the format (HIERARCHY with ROOT / JOINT /
//! End Site, CHANNELS in any order, MOTION frames), forward kinematics, unit and axis
//! conversion (Y-up → Z-up), joint-name maps for the common skeletons, detected (overridable in
//! TOML), and scaling of the human to H1's proportions — producing a `KeypointTrajectory`.
//! Malformed input gives an error naming the line and what was expected; no input panics.
use crate::error::{MotionError, Result};
use crate::keypoints::{Keypoint, KeypointTrajectory, Track};
use crate::synth::H1_LEG_LENGTH_M;
use drdp_sim::math::quat_from_yaw;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Upper bound on frames × channels, so a corrupt header cannot ask for unbounded memory.
const MAX_VALUES: usize = 200_000_000;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    Xposition,
    Yposition,
    Zposition,
    Xrotation,
    Yrotation,
    Zrotation,
}

#[derive(Debug, Clone, PartialEq)]
pub struct BvhJoint {
    pub name: String,
    pub parent: Option<usize>,
    pub offset: [f64; 3],
    pub channels: Vec<Channel>,
    /// Index of this joint's first channel in a frame's values.
    pub channel_start: usize,
    /// End Site offset, if the joint has one.
    pub end_site: Option<[f64; 3]>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Bvh {
    pub joints: Vec<BvhJoint>,
    pub frame_time_s: f64,
    /// frames × total channels.
    pub values: Vec<f64>,
    pub num_channels: usize,
}

struct Tokens<'a> {
    items: Vec<(usize, &'a str)>,
    pos: usize,
    path: &'a Path,
}

impl<'a> Tokens<'a> {
    fn new(text: &'a str, path: &'a Path) -> Tokens<'a> {
        let items = text
            .lines()
            .enumerate()
            .flat_map(|(i, l)| l.split_whitespace().map(move |t| (i + 1, t)))
            .collect();
        Tokens {
            items,
            pos: 0,
            path,
        }
    }
    fn line(&self) -> usize {
        self.items
            .get(self.pos)
            .or(self.items.last())
            .map_or(1, |t| t.0)
    }
    fn err(&self, message: impl Into<String>) -> MotionError {
        MotionError::Bvh {
            path: self.path.to_path_buf(),
            line: self.line(),
            message: message.into(),
        }
    }
    fn peek(&self) -> Option<&'a str> {
        self.items.get(self.pos).map(|t| t.1)
    }
    fn next(&mut self, what: &str) -> Result<&'a str> {
        let t = self
            .peek()
            .ok_or_else(|| self.err(format!("unexpected end of file, expected {what}")))?;
        self.pos += 1;
        Ok(t)
    }
    fn expect(&mut self, word: &str) -> Result<()> {
        let t = self.next(&format!("`{word}`"))?;
        if t != word {
            self.pos -= 1;
            return Err(self.err(format!("expected `{word}`, found `{t}`")));
        }
        Ok(())
    }
    fn number(&mut self, what: &str) -> Result<f64> {
        let t = self.next(what)?;
        match t.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => {
                self.pos -= 1;
                Err(self.err(format!("expected {what} (a number), found `{t}`")))
            }
        }
    }
}

fn parse_channel(t: &str) -> Option<Channel> {
    Some(match t {
        "Xposition" => Channel::Xposition,
        "Yposition" => Channel::Yposition,
        "Zposition" => Channel::Zposition,
        "Xrotation" => Channel::Xrotation,
        "Yrotation" => Channel::Yrotation,
        "Zrotation" => Channel::Zrotation,
        _ => return None,
    })
}

fn parse_joint(
    tok: &mut Tokens,
    joints: &mut Vec<BvhJoint>,
    parent: Option<usize>,
    channels: &mut usize,
    depth: usize,
) -> Result<()> {
    if depth > 256 {
        return Err(tok.err("hierarchy nested deeper than 256 joints"));
    }
    let name = tok.next("a joint name")?.to_string();
    if name == "{" {
        tok.pos -= 1;
        return Err(tok.err("expected a joint name before `{`"));
    }
    tok.expect("{")?;
    tok.expect("OFFSET")?;
    let offset = [
        tok.number("OFFSET x")?,
        tok.number("OFFSET y")?,
        tok.number("OFFSET z")?,
    ];
    tok.expect("CHANNELS")?;
    let count_tok = tok.next("the channel count")?;
    let count: usize = count_tok.parse().map_err(|_| {
        tok.pos -= 1;
        tok.err(format!(
            "expected the channel count (0–6), found `{count_tok}`"
        ))
    })?;
    if count > 6 {
        tok.pos -= 1;
        return Err(tok.err(format!("a joint has at most 6 channels, found {count}")));
    }
    let mut chans = Vec::with_capacity(count);
    for _ in 0..count {
        let t = tok.next("a channel name")?;
        let c = parse_channel(t).ok_or_else(|| {
            tok.pos -= 1;
            tok.err(format!(
                "unknown channel `{t}`; expected X/Y/Z position or rotation"
            ))
        })?;
        chans.push(c);
    }
    let index = joints.len();
    joints.push(BvhJoint {
        name,
        parent,
        offset,
        channels: chans,
        channel_start: *channels,
        end_site: None,
    });
    *channels += count;
    loop {
        match tok.next("`JOINT`, `End Site` or `}`")? {
            "JOINT" => parse_joint(tok, joints, Some(index), channels, depth + 1)?,
            "End" => {
                tok.expect("Site")?;
                tok.expect("{")?;
                tok.expect("OFFSET")?;
                let o = [
                    tok.number("OFFSET x")?,
                    tok.number("OFFSET y")?,
                    tok.number("OFFSET z")?,
                ];
                tok.expect("}")?;
                joints[index].end_site = Some(o);
            }
            "}" => return Ok(()),
            other => {
                tok.pos -= 1;
                return Err(tok.err(format!(
                    "expected `JOINT`, `End Site` or `}}`, found `{other}`"
                )));
            }
        }
    }
}

impl Bvh {
    pub fn parse(text: &str, path: &Path) -> Result<Bvh> {
        let mut tok = Tokens::new(text, path);
        tok.expect("HIERARCHY")?;
        tok.expect("ROOT")?;
        let mut joints = Vec::new();
        let mut channels = 0;
        parse_joint(&mut tok, &mut joints, None, &mut channels, 0)?;
        if tok.peek() == Some("ROOT") {
            return Err(tok.err("only one ROOT is supported"));
        }
        tok.expect("MOTION")?;
        tok.expect("Frames:")?;
        let ft = tok.next("the frame count")?;
        let frames: usize = ft.parse().map_err(|_| {
            tok.pos -= 1;
            tok.err(format!(
                "expected the frame count (a whole number ≥ 1), found `{ft}`"
            ))
        })?;
        if frames == 0 {
            tok.pos -= 1;
            return Err(tok.err("Frames: must be ≥ 1"));
        }
        tok.expect("Frame")?;
        tok.expect("Time:")?;
        let frame_time_s = tok.number("the frame time in seconds")?;
        if frame_time_s <= 0.0 {
            tok.pos -= 1;
            return Err(tok.err(format!("Frame Time: must be > 0, found {frame_time_s}")));
        }
        let total = frames
            .checked_mul(channels)
            .filter(|&t| t <= MAX_VALUES)
            .ok_or_else(|| {
                tok.err(format!(
                    "{frames} frames × {channels} channels is too large"
                ))
            })?;
        let remaining = tok.items.len() - tok.pos;
        if remaining < total {
            let have_frames = if channels == 0 {
                0
            } else {
                remaining / channels
            };
            return Err(tok.err(format!(
                "the header says {frames} frames of {channels} values, but only {remaining} values follow ({have_frames} whole frames)"
            )));
        }
        let mut values = Vec::with_capacity(total);
        for f in 0..frames {
            for _ in 0..channels {
                values.push(tok.number(&format!("a value of frame {}", f + 1))?);
            }
        }
        if let Some(t) = tok.peek() {
            return Err(tok.err(format!(
                "unexpected `{t}` after the last frame ({frames} frames of {channels} values)"
            )));
        }
        Ok(Bvh {
            joints,
            frame_time_s,
            values,
            num_channels: channels,
        })
    }

    pub fn load(path: &Path) -> Result<Bvh> {
        let text = std::fs::read_to_string(path).map_err(|e| MotionError::Io {
            path: path.to_path_buf(),
            message: format!("cannot read: {e}"),
        })?;
        Bvh::parse(&text, path)
    }

    pub fn frames(&self) -> usize {
        if self.num_channels == 0 {
            1
        } else {
            self.values.len() / self.num_channels
        }
    }

    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// As `joint_index`, also matching a name behind a namespace prefix (Mixamo's
    /// `mixamorig:LeftUpLeg` for `LeftUpLeg`).
    pub fn find_joint(&self, name: &str) -> Option<usize> {
        self.joint_index(name).or_else(|| {
            self.joints
                .iter()
                .position(|j| j.name.rsplit_once(':').is_some_and(|(_, n)| n == name))
        })
    }

    /// World positions of every joint at every frame, in the file's units and axes.
    pub fn forward_kinematics(&self) -> Vec<Vec<[f64; 3]>> {
        let mut out = Vec::with_capacity(self.frames());
        let mut rot: Vec<[[f64; 3]; 3]> = vec![[[0.0; 3]; 3]; self.joints.len()];
        for f in 0..self.frames() {
            let vals = &self.values[f * self.num_channels..(f + 1) * self.num_channels];
            let mut pos = vec![[0.0; 3]; self.joints.len()];
            for (i, j) in self.joints.iter().enumerate() {
                let mut t = j.offset;
                let mut r = IDENTITY;
                for (c, ch) in j.channels.iter().enumerate() {
                    let v = vals[j.channel_start + c];
                    match ch {
                        Channel::Xposition => t[0] = j.offset[0] + v,
                        Channel::Yposition => t[1] = j.offset[1] + v,
                        Channel::Zposition => t[2] = j.offset[2] + v,
                        Channel::Xrotation => r = mat_mul(&r, &axis_rot(0, v.to_radians())),
                        Channel::Yrotation => r = mat_mul(&r, &axis_rot(1, v.to_radians())),
                        Channel::Zrotation => r = mat_mul(&r, &axis_rot(2, v.to_radians())),
                    }
                }
                match j.parent {
                    None => {
                        pos[i] = t;
                        rot[i] = r;
                    }
                    Some(p) => {
                        let pr = rot[p];
                        let d = mat_vec(&pr, &t);
                        pos[i] = [pos[p][0] + d[0], pos[p][1] + d[1], pos[p][2] + d[2]];
                        rot[i] = mat_mul(&pr, &r);
                    }
                }
            }
            out.push(pos);
        }
        out
    }
}

const IDENTITY: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

fn axis_rot(axis: usize, a: f64) -> [[f64; 3]; 3] {
    let (s, c) = a.sin_cos();
    match axis {
        0 => [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]],
        1 => [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]],
        _ => [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
    }
}

fn mat_mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

fn mat_vec(a: &[[f64; 3]; 3], v: &[f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| a[i][0] * v[0] + a[i][1] * v[1] + a[i][2] * v[2])
}

/// Skeleton joint names for each keypoint, plus the joints used for heading and scale.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointMap {
    /// Hip joints: their midpoint is the pelvis, their axis the heading.
    pub left_hip: String,
    pub right_hip: String,
    pub left_knee: String,
    pub right_knee: String,
    pub left_foot: String,
    pub right_foot: String,
    pub left_toe: Option<String>,
    pub right_toe: Option<String>,
    /// Shoulder joints, to widen or narrow the arms to H1's shoulder width.
    pub left_shoulder: Option<String>,
    pub right_shoulder: Option<String>,
    pub left_elbow: Option<String>,
    pub right_elbow: Option<String>,
    pub left_hand: Option<String>,
    pub right_hand: Option<String>,
}

/// The skeleton namings `--skeleton auto` recognizes, in the order it tries them: (name,
/// what it is, its joint map).
pub fn known_skeletons() -> Vec<(&'static str, &'static str, JointMap)> {
    vec![
        (
            "cmu",
            "CMU as converted to BVH by cgspeed (LeftUpLeg, LeftLeg, LeftFoot, LeftToeBase)",
            JointMap::cmu(),
        ),
        (
            "cmu-asf",
            "CMU converted straight from ASF/AMC (lfemur, ltibia, lfoot, ltoes, lhumerus)",
            JointMap::cmu_asf(),
        ),
        (
            "cmu-hip",
            "CMU with LeftHip, LeftKnee, LeftAnkle, LeftToe (the 3ds Max-friendly release)",
            JointMap::cmu_hip(),
        ),
        (
            "lafan1",
            "Ubisoft LAFAN1 (LeftUpLeg, LeftLeg, LeftFoot, LeftToe)",
            JointMap::lafan1(),
        ),
        (
            "mixamo",
            "Mixamo (mixamorig:LeftUpLeg, …; any `prefix:` is ignored)",
            JointMap::cmu(),
        ),
        (
            "generic",
            "LeftUpLeg / LeftLeg / LeftFoot without toes or arms",
            JointMap::generic(),
        ),
    ]
}

impl JointMap {
    /// CMU mocap as converted to BVH (cgspeed): Hips, LeftUpLeg, LeftLeg, LeftFoot, LeftToeBase, …
    pub fn cmu() -> JointMap {
        Self::named("LeftToeBase", "RightToeBase")
    }
    /// Ubisoft LAFAN1: the same names except the toes (LeftToe, RightToe).
    pub fn lafan1() -> JointMap {
        Self::named("LeftToe", "RightToe")
    }
    /// The legs only, in the LeftUpLeg scheme.
    pub fn generic() -> JointMap {
        let mut m = Self::named("", "");
        m.optional_mut().into_iter().for_each(|o| *o = None);
        m
    }
    /// CMU ASF bone names: a BVH joint sits at its bone's start (lfemur at the hip).
    pub fn cmu_asf() -> JointMap {
        Self::from_names(
            [
                "lfemur", "rfemur", "ltibia", "rtibia", "lfoot", "rfoot", "ltoes", "rtoes",
            ],
            [
                "lhumerus", "rhumerus", "lradius", "rradius", "lwrist", "rwrist",
            ],
        )
    }
    /// CMU's 3ds Max-friendly naming: LeftHip (the hip), LeftKnee, LeftAnkle, LeftToe,
    /// LeftShoulder (the shoulder), LeftElbow, LeftWrist.
    pub fn cmu_hip() -> JointMap {
        Self::from_names(
            [
                "LeftHip",
                "RightHip",
                "LeftKnee",
                "RightKnee",
                "LeftAnkle",
                "RightAnkle",
                "LeftToe",
                "RightToe",
            ],
            [
                "LeftShoulder",
                "RightShoulder",
                "LeftElbow",
                "RightElbow",
                "LeftWrist",
                "RightWrist",
            ],
        )
    }
    /// Legs (hips, knees, feet, toes; left then right) and arms (shoulders, elbows, hands).
    fn from_names(legs: [&str; 8], arms: [&str; 6]) -> JointMap {
        let s = |v: &str| v.to_string();
        JointMap {
            left_hip: s(legs[0]),
            right_hip: s(legs[1]),
            left_knee: s(legs[2]),
            right_knee: s(legs[3]),
            left_foot: s(legs[4]),
            right_foot: s(legs[5]),
            left_toe: Some(s(legs[6])),
            right_toe: Some(s(legs[7])),
            left_shoulder: Some(s(arms[0])),
            right_shoulder: Some(s(arms[1])),
            left_elbow: Some(s(arms[2])),
            right_elbow: Some(s(arms[3])),
            left_hand: Some(s(arms[4])),
            right_hand: Some(s(arms[5])),
        }
    }
    fn named(ltoe: &str, rtoe: &str) -> JointMap {
        Self::from_names(
            [
                "LeftUpLeg",
                "RightUpLeg",
                "LeftLeg",
                "RightLeg",
                "LeftFoot",
                "RightFoot",
                ltoe,
                rtoe,
            ],
            [
                "LeftArm",
                "RightArm",
                "LeftForeArm",
                "RightForeArm",
                "LeftHand",
                "RightHand",
            ],
        )
    }

    /// The joints a skeleton must have: hips, knees, feet.
    fn required(&self) -> [&String; 6] {
        [
            &self.left_hip,
            &self.right_hip,
            &self.left_knee,
            &self.right_knee,
            &self.left_foot,
            &self.right_foot,
        ]
    }

    /// The joints it may lack: toes, shoulders, elbows, hands.
    fn optional_mut(&mut self) -> [&mut Option<String>; 8] {
        [
            &mut self.left_toe,
            &mut self.right_toe,
            &mut self.left_shoulder,
            &mut self.right_shoulder,
            &mut self.left_elbow,
            &mut self.right_elbow,
            &mut self.left_hand,
            &mut self.right_hand,
        ]
    }
}

/// How to read a BVH file: units, axes, skeleton names. Mirrors a TOML file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BvhImportConfig {
    /// Metres per file unit (CMU and LAFAN1 are in centimetres: 0.01).
    pub unit_scale_m: f64,
    /// The file's up axis is Y (BVH's usual convention); false means it is already Z.
    pub y_up: bool,
    /// `auto` (detected from the joint names), or one of `known_skeletons()`: `cmu`,
    /// `cmu-asf`, `cmu-hip`, `lafan1`, `mixamo`, `generic`; `joint_map` overrides it.
    pub skeleton: String,
    pub joint_map: Option<JointMap>,
    /// Output rate (Hz); the policy rate.
    pub fps: f64,
}

impl Default for BvhImportConfig {
    fn default() -> Self {
        BvhImportConfig {
            unit_scale_m: 0.01,
            y_up: true,
            skeleton: "auto".into(),
            joint_map: None,
            fps: 50.0,
        }
    }
}

impl BvhImportConfig {
    pub fn from_file(path: &Path) -> Result<BvhImportConfig> {
        let text = std::fs::read_to_string(path).map_err(|e| MotionError::Io {
            path: path.to_path_buf(),
            message: format!("cannot read: {e}"),
        })?;
        let cfg: BvhImportConfig = toml::from_str(&text).map_err(|e| MotionError::Io {
            path: path.to_path_buf(),
            message: e.to_string().trim().replace('\n', " "),
        })?;
        if cfg.skeleton != "auto" {
            cfg.map()?;
        }
        if !(cfg.unit_scale_m.is_finite() && cfg.unit_scale_m > 0.0) {
            return Err(MotionError::Config {
                key: "unit_scale_m".into(),
                message: "must be > 0".into(),
            });
        }
        if !(cfg.fps.is_finite() && cfg.fps > 0.0) {
            return Err(MotionError::Config {
                key: "fps".into(),
                message: "must be > 0".into(),
            });
        }
        Ok(cfg)
    }

    pub fn map(&self) -> Result<JointMap> {
        if let Some(m) = &self.joint_map {
            return Ok(m.clone());
        }
        known_skeletons()
            .into_iter()
            .find(|(name, _, _)| *name == self.skeleton)
            .map(|(_, _, m)| m)
            .ok_or_else(|| MotionError::Config {
                key: "skeleton".into(),
                message: format!(
                    "unknown skeleton `{}`; use auto, {} or give [joint_map]",
                    self.skeleton,
                    known_skeletons()
                        .iter()
                        .map(|k| k.0)
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            })
    }

    /// The joint map for `bvh`: `[joint_map]` if given, the named skeleton, or with `auto`
    /// the first known naming whose hip, knee and foot joints the file has (optional joints it
    /// lacks are left out). Returns the skeleton's name with it.
    pub fn resolve(&self, bvh: &Bvh, path: &Path) -> Result<(String, JointMap)> {
        if self.joint_map.is_some() || self.skeleton != "auto" {
            let name = if self.joint_map.is_some() {
                "joint_map"
            } else {
                self.skeleton.as_str()
            };
            return Ok((name.to_string(), self.map()?));
        }
        // Every naming whose hips, knees and feet the file has; the best is the one with the
        // most of its optional joints present less those missing (LAFAN1's toes beat cgspeed's
        // absent ones; a legs-only file gets the legs-only scheme); ties go to the first.
        let has = |n: &str| !n.is_empty() && bvh.find_joint(n).is_some();
        let mut best: Option<(i32, &'static str, JointMap)> = None;
        for (name, _, mut map) in known_skeletons() {
            if !map.required().iter().all(|n| has(n)) {
                continue;
            }
            let score: i32 = map
                .optional_mut()
                .iter()
                .filter_map(|o| o.as_deref())
                .map(|n| if has(n) { 1 } else { -1 })
                .sum();
            if best.as_ref().is_none_or(|b| score > b.0) {
                best = Some((score, name, map));
            }
        }
        if let Some((_, name, mut m)) = best {
            for o in m.optional_mut() {
                if !o.as_deref().is_some_and(has) {
                    *o = None;
                }
            }
            // Mixamo and cgspeed share names; say which one by the prefix.
            let name = if name == "cmu" && bvh.joints.iter().any(|j| j.name.contains(':')) {
                "mixamo"
            } else {
                name
            };
            return Ok((name.to_string(), m));
        }
        Err(MotionError::Config {
            key: "skeleton".into(),
            message: format!(
                "{}: no known skeleton naming matches ({}); its joints are: {}; give --config with [joint_map]",
                path.display(),
                known_skeletons().iter().map(|k| k.0).collect::<Vec<_>>().join(", "),
                bvh.joints.iter().map(|j| j.name.as_str()).collect::<Vec<_>>().join(", ")
            ),
        })
    }
}

/// How far a foot may point away from the pelvis heading (rad): within H1's hip yaw range
/// (±0.43 rad) with room for the IK.
const FOOT_YAW_MAX_RAD: f64 = 0.3;

/// H1's ankle height above flat ground with the sole flat (m).
const H1_ANKLE_HEIGHT_M: f64 = 0.0713;
/// Lateral distance of H1's legs and shoulders from the pelvis centre (m), from forward
/// kinematics of Menagerie's model.
const H1_HIP_HALF_WIDTH_M: f64 = 0.2029;
const H1_SHOULDER_HALF_WIDTH_M: f64 = 0.2135;
/// H1's pelvis origin above its hip-pitch axes, shoulders above the pelvis origin, and arm
/// lengths (shoulder to elbow, elbow to hand point), from Menagerie's h1.xml.
const H1_PELVIS_ABOVE_HIP_M: f64 = 0.1742;
const H1_SHOULDER_ABOVE_PELVIS_M: f64 = 0.439;
const H1_UPPER_ARM_M: f64 = 0.333;
const H1_ARM_LENGTH_M: f64 = 0.613;

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Converts parsed BVH motion into H1-scaled keypoints (z up, metres, `cfg.fps`).
pub fn to_keypoints(bvh: &Bvh, cfg: &BvhImportConfig, path: &Path) -> Result<KeypointTrajectory> {
    Ok(to_keypoints_detected(bvh, cfg, path)?.1)
}

/// The BVH joints each keypoint is read from (indices into `Bvh::joints`).
struct KeyJoints {
    hip: [usize; 2],
    knee: [usize; 2],
    foot: [usize; 2],
    toe: [Option<usize>; 2],
    shoulder: [Option<usize>; 2],
    elbow: [Option<usize>; 2],
    hand: [Option<usize>; 2],
}

const LEFT: usize = 0;
const RIGHT: usize = 1;

impl KeyJoints {
    /// Finds the joints `map` names; a missing one is an error naming the key and listing the
    /// file's joints.
    fn find(bvh: &Bvh, map: &JointMap, skeleton: &str, path: &Path) -> Result<KeyJoints> {
        let find = |name: &str, field: &str| {
            bvh.find_joint(name).ok_or_else(|| MotionError::Config {
                key: format!("joint_map.{field}"),
                message: format!(
                    "{}: no joint named `{name}` (skeleton `{}`); the file has: {}",
                    path.display(),
                    skeleton,
                    bvh.joints
                        .iter()
                        .map(|j| j.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            })
        };
        let opt = |name: &Option<String>, field: &str| -> Result<Option<usize>> {
            name.as_ref().map(|n| find(n, field)).transpose()
        };
        Ok(KeyJoints {
            hip: [
                find(&map.left_hip, "left_hip")?,
                find(&map.right_hip, "right_hip")?,
            ],
            knee: [
                find(&map.left_knee, "left_knee")?,
                find(&map.right_knee, "right_knee")?,
            ],
            foot: [
                find(&map.left_foot, "left_foot")?,
                find(&map.right_foot, "right_foot")?,
            ],
            toe: [
                opt(&map.left_toe, "left_toe")?,
                opt(&map.right_toe, "right_toe")?,
            ],
            shoulder: [
                opt(&map.left_shoulder, "left_shoulder")?,
                opt(&map.right_shoulder, "right_shoulder")?,
            ],
            elbow: [
                opt(&map.left_elbow, "left_elbow")?,
                opt(&map.right_elbow, "right_elbow")?,
            ],
            hand: [
                opt(&map.left_hand, "left_hand")?,
                opt(&map.right_hand, "right_hand")?,
            ],
        })
    }

    /// The pelvis heading (rad) of frame `f`: forward is the left-pointing hip axis turned
    /// −90° about z.
    fn heading(&self, f: &[[f64; 3]]) -> f64 {
        let (l, r) = (f[self.hip[LEFT]], f[self.hip[RIGHT]]);
        let lat = [l[0] - r[0], l[1] - r[1]];
        (-lat[0]).atan2(lat[1])
    }

    /// A foot's yaw from its toe, kept within what H1's hips can turn (its ankles have no
    /// yaw): the heading when the toe points mostly down (a swinging or pushing-off foot,
    /// whose horizontal toe direction is noise), and at most FOOT_YAW_MAX_RAD from the
    /// heading. Unclamped, a toe-out or pointed foot drove the hip yaw to its limit and the
    /// knee 20 cm sideways.
    fn foot_yaw(&self, f: &[[f64; 3]], side: usize) -> f64 {
        let h = self.heading(f);
        let (foot, Some(t)) = (self.foot[side], self.toe[side]) else {
            return h;
        };
        let d = [
            f[t][0] - f[foot][0],
            f[t][1] - f[foot][1],
            f[t][2] - f[foot][2],
        ];
        let horizontal = d[0].hypot(d[1]);
        if horizontal < 0.5 * (horizontal.hypot(d[2])) {
            return h;
        }
        let rel = (d[1].atan2(d[0]) - h + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        h + rel.clamp(-FOOT_YAW_MAX_RAD, FOOT_YAW_MAX_RAD)
    }
}

/// How the human skeleton maps onto H1's proportions, from the first frame.
struct H1Fit {
    /// Human → H1 length scale (leg lengths).
    k: f64,
    /// Height subtracted after scaling so the feet stand on the floor.
    floor: f64,
    /// Sideways shift of each leg (H1's hips are wider than a human's).
    leg_shift: f64,
    /// Scale of the arm offsets from the shoulders (H1's arm length over the human's).
    arm_scale: f64,
}

impl H1Fit {
    fn of(fk: &[Vec<[f64; 3]>], j: &KeyJoints, path: &Path) -> Result<H1Fit> {
        let f0 = &fk[0];
        let human_leg = 0.5
            * (0..2)
                .map(|s| dist(&f0[j.hip[s]], &f0[j.knee[s]]) + dist(&f0[j.knee[s]], &f0[j.foot[s]]))
                .sum::<f64>();
        if !(human_leg > 1e-6) {
            return Err(MotionError::Invalid(format!(
                "{}: the legs have zero length in frame 1",
                path.display()
            )));
        }
        let k = H1_LEG_LENGTH_M / human_leg;
        // Floor: the 5th-percentile foot height maps to H1's ankle height.
        let mut foot_z: Vec<f64> = fk
            .iter()
            .flat_map(|f| [f[j.foot[LEFT]][2], f[j.foot[RIGHT]][2]])
            .collect();
        foot_z.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
        let floor = foot_z[foot_z.len() / 20] * k - H1_ANKLE_HEIGHT_M;
        // Humans have narrower hips than H1 (legs 0.203 m either side of the pelvis centre):
        // move each leg's keypoints sideways by the difference, in the pelvis heading frame.
        // A shift, not a stretch: scaling the whole lateral offset by H1/human hip width
        // (≈ 2–3) put a wide step's foot a metre out, beyond the leg's reach.
        let leg_shift = H1_HIP_HALF_WIDTH_M - 0.5 * k * dist(&f0[j.hip[LEFT]], &f0[j.hip[RIGHT]]);
        // Arms are re-based on H1's shoulders and scaled to H1's arm length.
        let arm_len = |side: usize, sho: usize| match (j.elbow[side], j.hand[side]) {
            (Some(e), Some(h)) => k * (dist(&f0[sho], &f0[e]) + dist(&f0[e], &f0[h])),
            (Some(e), None) => k * dist(&f0[sho], &f0[e]) * H1_ARM_LENGTH_M / H1_UPPER_ARM_M,
            (None, Some(h)) => k * dist(&f0[sho], &f0[h]),
            (None, None) => 0.0,
        };
        let arm_scale = match j.shoulder {
            [Some(l), Some(r)] => {
                let human = 0.5 * (arm_len(LEFT, l) + arm_len(RIGHT, r));
                if human > 1e-6 {
                    H1_ARM_LENGTH_M / human
                } else {
                    1.0
                }
            }
            _ => 1.0,
        };
        Ok(H1Fit {
            k,
            floor,
            leg_shift,
            arm_scale,
        })
    }

    /// A human point scaled to H1 and set on the floor.
    fn place(&self, p: &[f64; 3]) -> [f64; 3] {
        [p[0] * self.k, p[1] * self.k, p[2] * self.k - self.floor]
    }
}

/// The keypoints of one frame, appended to `tracks` (pelvis, feet, knees, then the arm
/// keypoints listed in `optional`).
fn push_frame(
    f: &[[f64; 3]],
    j: &KeyJoints,
    fit: &H1Fit,
    optional: &[(Keypoint, usize)],
    tracks: &mut [Track],
) {
    let yaw = j.heading(f);
    let (sy, cy) = yaw.sin_cos();
    let to_world = |fwd: f64, lat: f64, up: f64, at: [f64; 3]| {
        [
            at[0] + cy * fwd - sy * lat,
            at[1] + sy * fwd + cy * lat,
            at[2] + up,
        ]
    };
    // H1's pelvis origin sits 0.174 m above its hip-pitch axes: put it there above the human
    // hip-joint centre, so leg geometry carries over unchanged.
    let (lh, rh) = (fit.place(&f[j.hip[LEFT]]), fit.place(&f[j.hip[RIGHT]]));
    let hips = [
        0.5 * (lh[0] + rh[0]),
        0.5 * (lh[1] + rh[1]),
        0.5 * (lh[2] + rh[2]),
    ];
    let pelvis_target = [hips[0], hips[1], hips[2] + H1_PELVIS_ABOVE_HIP_M];
    // side: +1 left, −1 right.
    let leg = |joint: usize, side: f64| {
        let x = fit.place(&f[joint]);
        let d = [x[0] - hips[0], x[1] - hips[1]];
        let (fwd, lat) = (cy * d[0] + sy * d[1], -sy * d[0] + cy * d[1]);
        to_world(fwd, lat + side * fit.leg_shift, x[2] - hips[2], hips)
    };
    let arm = |joint: usize, side: f64, sho: Option<usize>| match sho {
        Some(s) => {
            let (x, o) = (fit.place(&f[joint]), fit.place(&f[s]));
            let shoulder = to_world(
                0.0,
                side * H1_SHOULDER_HALF_WIDTH_M,
                H1_SHOULDER_ABOVE_PELVIS_M,
                pelvis_target,
            );
            [0, 1, 2].map(|a| shoulder[a] + fit.arm_scale * (x[a] - o[a]))
        }
        None => fit.place(&f[joint]),
    };
    let mut put = |t: usize, pos: [f64; 3], yaw: Option<f64>| {
        tracks[t].pos.push(pos);
        if let Some(y) = yaw {
            tracks[t].quat.as_mut().unwrap().push(quat_from_yaw(y));
        }
    };
    put(0, pelvis_target, Some(yaw));
    put(1, leg(j.foot[LEFT], 1.0), Some(j.foot_yaw(f, LEFT)));
    put(2, leg(j.foot[RIGHT], -1.0), Some(j.foot_yaw(f, RIGHT)));
    put(3, leg(j.knee[LEFT], 1.0), None);
    put(4, leg(j.knee[RIGHT], -1.0), None);
    for (i, (kp, joint)) in optional.iter().enumerate() {
        let p = if matches!(kp, Keypoint::LeftElbow | Keypoint::LeftHand) {
            arm(*joint, 1.0, j.shoulder[LEFT])
        } else {
            arm(*joint, -1.0, j.shoulder[RIGHT])
        };
        put(5 + i, p, None);
    }
}

/// As `to_keypoints`, also returning the skeleton naming used (detected with `auto`).
pub fn to_keypoints_detected(
    bvh: &Bvh,
    cfg: &BvhImportConfig,
    path: &Path,
) -> Result<(String, KeypointTrajectory)> {
    let (skeleton, map) = cfg.resolve(bvh, path)?;
    let j = KeyJoints::find(bvh, &map, &skeleton, path)?;
    // World positions in metres, Z up (BVH Y-up with +Z forward → x forward, y left, z up).
    let convert = |p: &[f64; 3]| {
        let s = cfg.unit_scale_m;
        if cfg.y_up {
            [p[2] * s, p[0] * s, p[1] * s]
        } else {
            [p[0] * s, p[1] * s, p[2] * s]
        }
    };
    let fk: Vec<Vec<[f64; 3]>> = bvh
        .forward_kinematics()
        .iter()
        .map(|f| f.iter().map(convert).collect())
        .collect();
    let fit = H1Fit::of(&fk, &j, path)?;
    let mut tracks = vec![
        Track::empty(Keypoint::Pelvis, true),
        Track::empty(Keypoint::LeftFoot, true),
        Track::empty(Keypoint::RightFoot, true),
        Track::empty(Keypoint::LeftKnee, false),
        Track::empty(Keypoint::RightKnee, false),
    ];
    let mut optional: Vec<(Keypoint, usize)> = Vec::new();
    for (kp, joint) in [
        (Keypoint::LeftElbow, j.elbow[LEFT]),
        (Keypoint::RightElbow, j.elbow[RIGHT]),
        (Keypoint::LeftHand, j.hand[LEFT]),
        (Keypoint::RightHand, j.hand[RIGHT]),
    ] {
        if let Some(joint) = joint {
            optional.push((kp, joint));
            tracks.push(Track::empty(kp, false));
        }
    }
    for f in &fk {
        push_frame(f, &j, &fit, &optional, &mut tracks);
    }
    let traj = KeypointTrajectory {
        fps: 1.0 / bvh.frame_time_s,
        tracks,
    }
    .resample(cfg.fps);
    Ok((skeleton, traj))
}

/// Reads a BVH file into H1 keypoints in one call.
pub fn import(path: &Path, cfg: &BvhImportConfig) -> Result<KeypointTrajectory> {
    let bvh = Bvh::load(path)?;
    to_keypoints(&bvh, cfg, path)
}
