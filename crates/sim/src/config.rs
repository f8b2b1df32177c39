//! Every number of the simulated task in one serde struct, mirrored one-to-one by the TOML
//! presets in `configs/env/`. Defaults are the training setup (SPEC §2–§4); the presets
//! `eval-flat` and `eval-randomized` are the study's two evaluation targets (SPEC §5).
//!
//! Unknown keys are rejected, and `validate()` names the key of any out-of-range value.
use crate::error::{config_err, Result, SimError};
use crate::rewards::{FeetAirTimeRule, TrackingKernel};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A closed interval `[min, max]`, written as a two-element TOML array.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(from = "[f64; 2]", into = "[f64; 2]")]
pub struct Range {
    pub min: f64,
    pub max: f64,
}

impl From<[f64; 2]> for Range {
    fn from(v: [f64; 2]) -> Self {
        Range {
            min: v[0],
            max: v[1],
        }
    }
}
impl From<Range> for [f64; 2] {
    fn from(r: Range) -> Self {
        [r.min, r.max]
    }
}

impl Range {
    pub const fn new(min: f64, max: f64) -> Self {
        Range { min, max }
    }
    pub const fn point(v: f64) -> Self {
        Range { min: v, max: v }
    }
    pub fn contains(&self, v: f64) -> bool {
        v >= self.min && v <= self.max
    }
    fn validate(&self, key: &str) -> Result<()> {
        if !self.min.is_finite() || !self.max.is_finite() {
            return Err(config_err(key, "bounds must be finite numbers"));
        }
        if self.min > self.max {
            return Err(config_err(
                key,
                format!("min {} > max {}; write [min, max]", self.min, self.max),
            ));
        }
        Ok(())
    }
    fn validate_within(&self, key: &str, lo: f64, hi: f64) -> Result<()> {
        self.validate(key)?;
        if self.min < lo || self.max > hi {
            return Err(config_err(
                key,
                format!("[{}, {}] must lie within [{lo}, {hi}]", self.min, self.max),
            ));
        }
        Ok(())
    }
}

fn positive(key: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(config_err(
            key,
            format!("must be a positive number, got {v}"),
        ))
    }
}

fn probability(key: &str, v: f64) -> Result<()> {
    if (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(config_err(key, "must lie in [0, 1]"))
    }
}

fn non_negative(key: &str, v: f64) -> Result<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(config_err(key, format!("must be ≥ 0, got {v}")))
    }
}

/// The whole simulated task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    pub control: ControlConfig,
    pub physics: PhysicsConfig,
    pub commands: CommandConfig,
    pub episode: EpisodeConfig,
    pub termination: TerminationConfig,
    pub rewards: RewardConfig,
    pub randomization: RandomizationConfig,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            control: ControlConfig::default(),
            physics: PhysicsConfig::default(),
            commands: CommandConfig::default(),
            episode: EpisodeConfig::default(),
            termination: TerminationConfig::default(),
            rewards: RewardConfig::default(),
            randomization: RandomizationConfig::default(),
        }
    }
}

/// The presets shipped in `configs/env/`, embedded so the binary works from any folder.
pub const PRESETS: &[(&str, &str)] = &[
    (
        "training",
        include_str!("../../../configs/env/training.toml"),
    ),
    (
        "eval-flat",
        include_str!("../../../configs/env/eval-flat.toml"),
    ),
    (
        "eval-randomized",
        include_str!("../../../configs/env/eval-randomized.toml"),
    ),
];

impl SimConfig {
    /// Parses TOML text; `origin` names the source in error messages.
    pub fn from_toml_str(text: &str, origin: &Path) -> Result<Self> {
        let cfg: SimConfig = toml::from_str(text).map_err(|e| SimError::ConfigFile {
            path: origin.to_path_buf(),
            message: e.to_string().trim().replace('\n', " "),
        })?;
        cfg.validate()?;
        Ok(cfg)
    }

    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| SimError::ConfigFile {
            path: path.to_path_buf(),
            message: format!("cannot read: {e}"),
        })?;
        Self::from_toml_str(&text, path)
    }

    /// One of the embedded presets: `training`, `eval-flat`, `eval-randomized`.
    pub fn preset(name: &str) -> Result<Self> {
        let (_, text) = PRESETS.iter().find(|(n, _)| *n == name).ok_or_else(|| {
            let names: Vec<_> = PRESETS.iter().map(|(n, _)| *n).collect();
            config_err(
                "preset",
                format!("unknown preset `{name}`; choose one of {names:?}"),
            )
        })?;
        Self::from_toml_str(text, Path::new(&format!("configs/env/{name}.toml")))
    }

    /// This config with `over` (tables below the config's root, e.g. `{rewards = {action_rate
    /// = -0.01}}`) merged in table by table, then checked; a key the config does not have, or a
    /// bad value, is an error (`key` names the override in it).
    pub fn with_table(&self, over: &toml::Table, key: &str) -> Result<SimConfig> {
        let mut table = toml::Table::try_from(self).expect("SimConfig always serializes");
        merge_toml(&mut table, over);
        let cfg: SimConfig = table.try_into().map_err(|e: toml::de::Error| {
            config_err(key, e.to_string().trim().replace('\n', " "))
        })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// This config with one setting replaced: `key` a dotted TOML path
    /// (`physics.terrain_contacts`), `value` a TOML value (`"feet"`, `0.5`, `[0, 1]`; a bare
    /// word is taken as a string). An unknown key or a bad value is an error naming it.
    pub fn with_setting(&self, key: &str, value: &str) -> Result<SimConfig> {
        let mut node = toml::from_str::<toml::Table>(&format!("v = {value}"))
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(value.to_string()));
        let table = toml::Table::try_from(self).expect("SimConfig always serializes");
        let parts: Vec<&str> = key.split('.').collect();
        let mut at = &table;
        for (i, p) in parts.iter().enumerate() {
            match at.get(*p) {
                Some(toml::Value::Table(t)) if i + 1 < parts.len() => at = t,
                Some(_) if i + 1 == parts.len() => {}
                _ => return Err(config_err(key, format!("no setting `{key}`"))),
            }
        }
        for p in parts.iter().rev() {
            node = toml::Value::Table(toml::Table::from_iter([(p.to_string(), node)]));
        }
        match node {
            toml::Value::Table(over) => self.with_table(&over, key),
            _ => unreachable!("wrapped in at least one table"),
        }
    }

    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("SimConfig always serializes")
    }

    /// Policy steps per episode before a time-out.
    pub fn episode_steps(&self) -> u32 {
        (self.episode.length_s / self.control.policy_dt_s()).round() as u32
    }

    /// The gait clock the actor sees and the feet follow, when `rewards.gait_clock_period_s`
    /// is set.
    pub fn gait_clock(&self) -> Option<crate::GaitClock> {
        self.rewards
            .gait_clock_period_s
            .map(|period_s| crate::GaitClock {
                period_s,
                dt_s: self.control.policy_dt_s(),
                hz_per_mps: self.rewards.gait_clock_hz_per_mps,
                input_scale: self.rewards.gait_clock_input_scale,
                max_speed_mps: self.rewards.gait_clock_max_speed_mps,
            })
    }

    pub fn validate(&self) -> Result<()> {
        self.control.validate()?;
        self.physics.validate()?;
        self.commands.validate()?;
        self.episode.validate()?;
        self.termination.validate()?;
        self.rewards.validate()?;
        self.randomization.validate()?;
        Ok(())
    }
}

/// PD gains of one joint group (N·m/rad, N·m·s/rad).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pd {
    pub kp: f64,
    pub kd: f64,
}

/// Gains per joint group; left and right share them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GainsConfig {
    pub hip: Pd,
    pub knee: Pd,
    pub ankle: Pd,
    pub torso: Pd,
    pub shoulder: Pd,
    pub elbow: Pd,
}

impl Default for GainsConfig {
    /// The H1's own PD law, as Unitree trains and deploys it (unitree_rl_gym `h1_config.py`,
    /// `deploy_mujoco/configs/h1.yaml`; SPEC §2). A zero action does not stand on these — H1
    /// is an inverted pendulum of stiffness m·g·h ≈ 450 N·m/rad about the ankles, far above
    /// 2 × 40 — and need not: standing is the policy's job under a zero command. The stiffer
    /// legs chosen earlier for zero-action standing (`GainsConfig::stiff_legs`) made experts
    /// that balanced by shuffling at 5–6 steps/s.
    fn default() -> Self {
        GainsConfig {
            hip: Pd { kp: 150.0, kd: 2.0 },
            knee: Pd { kp: 200.0, kd: 4.0 },
            ankle: Pd { kp: 40.0, kd: 2.0 },
            torso: Pd { kp: 300.0, kd: 6.0 },
            shoulder: Pd { kp: 150.0, kd: 2.0 },
            elbow: Pd { kp: 100.0, kd: 2.0 },
        }
    }
}

impl GainsConfig {
    /// The gains drdp used before the H1's own (legs 600/5, shoulders 100/2): what every
    /// policy trained before they changed ran on, and what a diffusion-policy checkpoint
    /// that records no control block was trained under (`ControlConfig::legacy`).
    pub fn stiff_legs() -> Self {
        let leg = Pd { kp: 600.0, kd: 5.0 };
        GainsConfig {
            hip: leg,
            knee: leg,
            ankle: leg,
            shoulder: Pd { kp: 100.0, kd: 2.0 },
            ..GainsConfig::default()
        }
    }

    /// (kp, kd) per actuated joint, in SPEC §2 joint order.
    pub fn per_joint(&self) -> ([f64; 19], [f64; 19]) {
        let leg = [self.hip, self.hip, self.hip, self.knee, self.ankle];
        let arm = [self.shoulder, self.shoulder, self.shoulder, self.elbow];
        let mut all = Vec::with_capacity(19);
        all.extend_from_slice(&leg);
        all.extend_from_slice(&leg);
        all.push(self.torso);
        all.extend_from_slice(&arm);
        all.extend_from_slice(&arm);
        let mut kp = [0.0; 19];
        let mut kd = [0.0; 19];
        for (i, g) in all.iter().enumerate() {
            kp[i] = g.kp;
            kd[i] = g.kd;
        }
        (kp, kd)
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlConfig {
    /// Physics step (s). SPEC §2: 0.005.
    pub physics_dt_s: f64,
    /// Physics steps per policy step. SPEC §2: 4 → 50 Hz.
    pub decimation: u32,
    /// q_des = q_default + action_scale · a. SPEC §2: 0.25.
    pub action_scale: f64,
    /// Actions are clipped to ±action_clip before use (guards against runaway policies).
    pub action_clip: f64,
    /// Standing pose q_default (rad), SPEC §2 joint order.
    pub default_joint_pos_rad: [f64; 19],
    pub gains: GainsConfig,
}

impl Default for ControlConfig {
    fn default() -> Self {
        ControlConfig {
            physics_dt_s: 0.005,
            decimation: 4,
            action_scale: 0.25,
            action_clip: 10.0,
            // MuJoCo Playground's H1 home pose (SPEC §2): the COM sits over the feet.
            default_joint_pos_rad: [
                0.0, 0.0, -0.267, 0.8, -0.543, // left leg: hip yaw, roll, pitch, knee, ankle
                0.0, 0.0, -0.267, 0.8, -0.543, // right leg
                0.0,    // torso
                0.0, 0.2, 0.0, 1.14, // left arm: shoulder pitch, roll, yaw, elbow
                0.0, -0.2, 0.0, 1.14, // right arm
            ],
            gains: GainsConfig::default(),
        }
    }
}

impl ControlConfig {
    /// The control block drdp used before the H1's own gains (`GainsConfig::stiff_legs`):
    /// the one a diffusion-policy checkpoint that records none was trained under.
    pub fn legacy() -> Self {
        ControlConfig {
            gains: GainsConfig::stiff_legs(),
            ..ControlConfig::default()
        }
    }
    pub fn policy_dt_s(&self) -> f64 {
        self.physics_dt_s * self.decimation as f64
    }
    fn validate(&self) -> Result<()> {
        positive("control.physics_dt_s", self.physics_dt_s)?;
        if self.decimation == 0 {
            return Err(config_err("control.decimation", "must be ≥ 1"));
        }
        positive("control.action_scale", self.action_scale)?;
        positive("control.action_clip", self.action_clip)?;
        for (name, g) in [
            ("hip", self.gains.hip),
            ("knee", self.gains.knee),
            ("ankle", self.gains.ankle),
            ("torso", self.gains.torso),
            ("shoulder", self.gains.shoulder),
            ("elbow", self.gains.elbow),
        ] {
            non_negative(&format!("control.gains.{name}.kp"), g.kp)?;
            non_negative(&format!("control.gains.{name}.kd"), g.kd)?;
        }
        if self.default_joint_pos_rad.iter().any(|v| !v.is_finite()) {
            return Err(config_err(
                "control.default_joint_pos_rad",
                "must be finite",
            ));
        }
        Ok(())
    }
}

/// MuJoCo solver settings; fewer iterations trade accuracy for speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsConfig {
    /// Constraint solver iterations (MuJoCo default 100; the solver stops early at tolerance).
    pub solver_iterations: u32,
    /// Line-search iterations of the Newton solver (MuJoCo default 50).
    pub ls_iterations: u32,
    /// Contacts between the robot's own geoms (Menagerie's H1 has them, minus two
    /// torso–shoulder pairs). Off, only robot–ground contacts are generated: collection runs
    /// 1.1–1.3× faster, but the shipped expert (trained with them) tracks worse on the
    /// randomized target (0.279 vs 0.244 m/s; BENCHMARKS.md), so it stays on.
    pub self_collisions: bool,
    /// MuJoCo's implicit joint damping in the Euler integrator (its default). Off saves a
    /// second mass-matrix factorization per step (measured no faster here).
    pub euler_damping: bool,
    /// Which robot geoms collide with a height-field ground (the plane: always all). Each
    /// geom near the field is tested against the field's prisms one by one, the largest
    /// share of a rough-ground step (BENCHMARKS.md, issue 16).
    pub terrain_contacts: TerrainContacts,
    /// MuJoCo's own convex collision (GJK/EPA, its default); off: libccd's MPR.
    pub native_ccd: bool,
    /// Iterations of the convex collision solver (0: MuJoCo's default, 35).
    pub ccd_iterations: u32,
    /// MuJoCo's constraint solver (its default: Newton). Not written when the default, as
    /// are the two keys below, so configs from before they existed read back unchanged.
    #[serde(skip_serializing_if = "is_default")]
    pub solver: Solver,
    /// The friction cone (MuJoCo's default: pyramidal).
    #[serde(skip_serializing_if = "is_default")]
    pub cone: Cone,
    /// The solver stops when the cost improves by less than this (MuJoCo's default 1e-8).
    #[serde(skip_serializing_if = "is_default_tolerance")]
    pub solver_tolerance: f64,
}

const MUJOCO_TOLERANCE: f64 = 1e-8;

fn is_default_tolerance(x: &f64) -> bool {
    *x == MUJOCO_TOLERANCE
}

/// Whether a key holds its type's default: keys added after configs were first written are
/// left out then, so older configs read back (and hash) unchanged.
pub(crate) fn is_default<T: Default + PartialEq>(x: &T) -> bool {
    *x == T::default()
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Solver {
    #[default]
    Newton,
    Cg,
    Pgs,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Cone {
    #[default]
    Pyramidal,
    Elliptic,
}

/// Robot geoms that meet the height field; the others still collide with the robot itself
/// (when `self_collisions` is on), so only robot–terrain pairs go.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TerrainContacts {
    /// Every collision geom (Menagerie's model as it is).
    All,
    /// Legs and torso: the arms pass through the terrain (they meet it only in a fall,
    /// which ends the episode).
    Legs,
    /// The feet, and the torso (its ground contact ends an episode).
    Feet,
}

impl TerrainContacts {
    /// Whether the geoms of `body` (a Menagerie H1 body name) meet the terrain.
    pub fn touches_terrain(self, body: &str) -> bool {
        match self {
            TerrainContacts::All => true,
            TerrainContacts::Legs => !(body.contains("shoulder") || body.contains("elbow")),
            TerrainContacts::Feet => body.contains("ankle") || body.starts_with("torso"),
        }
    }
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        PhysicsConfig {
            solver_iterations: 100,
            ls_iterations: 50,
            self_collisions: true,
            euler_damping: true,
            terrain_contacts: TerrainContacts::All,
            native_ccd: true,
            ccd_iterations: 0,
            solver: Solver::Newton,
            cone: Cone::Pyramidal,
            solver_tolerance: MUJOCO_TOLERANCE,
        }
    }
}

impl PhysicsConfig {
    fn validate(&self) -> Result<()> {
        if self.solver_iterations == 0 {
            return Err(config_err("physics.solver_iterations", "must be ≥ 1"));
        }
        if self.ls_iterations == 0 {
            return Err(config_err("physics.ls_iterations", "must be ≥ 1"));
        }
        non_negative("physics.solver_tolerance", self.solver_tolerance)
    }
}

/// Velocity commands, in the base (heading) frame, sampled uniformly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CommandConfig {
    /// Forward velocity (m/s). SPEC §2: [−1, 1].
    pub lin_vel_x_mps: Range,
    /// Lateral velocity (m/s). SPEC §2: [−0.7, 0.7].
    pub lin_vel_y_mps: Range,
    /// Yaw rate (rad/s). SPEC §2: [−1.57, 1.57].
    pub ang_vel_yaw_radps: Range,
    /// Resampling period (s). SPEC §2: 10.
    pub resample_interval_s: f64,
    /// Probability that a resampled command is (0, 0, 0), standing (Isaac Lab's
    /// `rel_standing_envs`). SPEC §2: 0 (purely uniform, so a command of exactly zero never
    /// occurs and a policy may never learn to stand still).
    pub standing_fraction: f64,
    /// Probability that each component of a (non-standing) resampled command is set to zero,
    /// independently of the others: the pure commands — straight, sideways, turning in
    /// place — then occur often instead of almost never (a uniform draw from the box is
    /// nearly always a forward walk with a little drift and turn). Default 0 (SPEC §2:
    /// uniform); not written when 0, so older configs read back unchanged.
    #[serde(skip_serializing_if = "is_default")]
    pub axis_zero_fraction: f64,
    /// Probability that a (non-standing) resampled command is a turn in place: vx = vy = 0
    /// and the yaw rate drawn from its range. With `axis_zero_fraction` alone a pure turn is
    /// its square times the rest (~8 % at 0.35), while walking forward comes up in most
    /// episodes; this key sets the share of turning practice directly. Drawn after the
    /// standing draw and before the axis-zero draws (which it skips). Default 0 (SPEC §2);
    /// not written when 0, so older configs read back unchanged.
    #[serde(skip_serializing_if = "is_default")]
    pub turn_in_place_fraction: f64,
    /// Probability that an episode started from a reference clip (reference-state init)
    /// gets, until its first resampling, the command that clip follows at that frame instead
    /// of a drawn one: the policy then starts some episodes mid-turn or mid-sidestep with the
    /// command that asks for just that. The clip's command is used as it is, not clipped to
    /// the command ranges. Default 0 (SPEC §2: commands drawn independently of the start);
    /// not written when 0.
    #[serde(skip_serializing_if = "is_default")]
    pub reference_command_fraction: f64,
    /// Probability that a (non-standing) resampled command holds a heading instead of a yaw
    /// rate (legged_gym's `heading_command`): a heading target is drawn within ±π of the
    /// robot's heading, and at every control step the yaw-rate command — what the policy
    /// sees and the yaw term tracks — is `heading_gain` × the heading error (wrapped to ±π),
    /// clipped to `ang_vel_yaw_radps`. A robot that does not turn keeps being asked to, one
    /// that turns is asked for less as it nears the target, and one that drifts off a
    /// straight walk is asked to turn back. Drawn after every other command draw. Default 0
    /// (SPEC §2: yaw-rate commands); not written when 0.
    #[serde(skip_serializing_if = "is_default")]
    pub heading_fraction: f64,
    /// Yaw-rate command per radian of heading error (1/s) under `heading_fraction`;
    /// legged_gym's 0.5. Not written when 0.5.
    #[serde(skip_serializing_if = "is_default_heading_gain")]
    pub heading_gain: f64,
}

fn is_default_heading_gain(x: &f64) -> bool {
    *x == CommandConfig::default().heading_gain
}

impl Default for CommandConfig {
    fn default() -> Self {
        CommandConfig {
            lin_vel_x_mps: Range::new(-1.0, 1.0),
            lin_vel_y_mps: Range::new(-0.7, 0.7),
            ang_vel_yaw_radps: Range::new(-1.57, 1.57),
            resample_interval_s: 10.0,
            standing_fraction: 0.0,
            axis_zero_fraction: 0.0,
            turn_in_place_fraction: 0.0,
            reference_command_fraction: 0.0,
            heading_fraction: 0.0,
            heading_gain: 0.5,
        }
    }
}

impl CommandConfig {
    fn validate(&self) -> Result<()> {
        self.lin_vel_x_mps.validate("commands.lin_vel_x_mps")?;
        self.lin_vel_y_mps.validate("commands.lin_vel_y_mps")?;
        self.ang_vel_yaw_radps
            .validate("commands.ang_vel_yaw_radps")?;
        probability("commands.standing_fraction", self.standing_fraction)?;
        probability("commands.axis_zero_fraction", self.axis_zero_fraction)?;
        probability(
            "commands.turn_in_place_fraction",
            self.turn_in_place_fraction,
        )?;
        probability(
            "commands.reference_command_fraction",
            self.reference_command_fraction,
        )?;
        probability("commands.heading_fraction", self.heading_fraction)?;
        positive("commands.heading_gain", self.heading_gain)?;
        positive("commands.resample_interval_s", self.resample_interval_s)
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EpisodeConfig {
    /// Time-out (s). SPEC §2: 20 in training, 10 (500 steps) in evaluation.
    pub length_s: f64,
    /// Initial heading (rad), uniform.
    pub spawn_yaw_rad: Range,
}

impl Default for EpisodeConfig {
    fn default() -> Self {
        EpisodeConfig {
            length_s: 20.0,
            spawn_yaw_rad: Range::new(-std::f64::consts::PI, std::f64::consts::PI),
        }
    }
}

impl EpisodeConfig {
    fn validate(&self) -> Result<()> {
        positive("episode.length_s", self.length_s)?;
        self.spawn_yaw_rad.validate("episode.spawn_yaw_rad")
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TerminationConfig {
    /// Pelvis height above the terrain under it (m, scaled by k). SPEC §2: 0.6.
    pub min_base_height_m: f64,
    /// |roll| or |pitch| limit (rad). SPEC §2: 1.
    pub max_roll_pitch_rad: f64,
    /// Terminate on contact of the torso/pelvis with the ground. SPEC §2: yes.
    pub base_contact: bool,
}

impl Default for TerminationConfig {
    fn default() -> Self {
        TerminationConfig {
            min_base_height_m: 0.6,
            max_roll_pitch_rad: 1.0,
            base_contact: true,
        }
    }
}

impl TerminationConfig {
    fn validate(&self) -> Result<()> {
        non_negative("termination.min_base_height_m", self.min_base_height_m)?;
        positive("termination.max_roll_pitch_rad", self.max_roll_pitch_rad)
    }
}

/// Task and regularization reward weights (SPEC §3, paper eq. 1 and Table 1). The style
/// reward and the λ mix belong to the AMP trainer, not to the environment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    /// w_v in w_v·exp(−‖v̂_xy − v_xy‖).
    pub tracking_lin_vel: f64,
    /// w_ω in w_ω·exp(−|ω̂ − ω|).
    pub tracking_ang_vel: f64,
    /// Weight of Σ |q beyond soft limit| (paper: −4.0).
    pub dof_pos_limits: f64,
    /// Fraction of the joint range used as the soft limit (legged_gym: 0.9).
    pub soft_dof_pos_limit: f64,
    /// Weight of ‖θ̇‖² (paper: −3e−5).
    pub dof_vel: f64,
    /// Weight of ‖θ̈‖² at the policy rate (paper: −1e−7).
    pub dof_acc: f64,
    /// Weight of ‖g_xy‖², gravity in the base frame (paper: −1.0).
    pub base_orientation: f64,
    /// Weight of ‖a_t − a_{t−1}‖² (legged_gym: −0.01; not in the paper, default 0).
    pub action_rate: f64,
    /// Weight of legged_gym's feet-air-time term (legged_gym: 1.0; default 0).
    pub feet_air_time: f64,
    /// The air time a step must last to pay (legged_gym: 0.5 s).
    pub feet_air_time_target_s: f64,
    /// Pay the air time under a turn-in-place command too (|ω̂| > 0.1 rad/s while
    /// ‖v̂_xy‖ ≤ 0.1); legged_gym pays it only for a linear command (default false).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub feet_air_time_when_turning: bool,
    /// How swing and stance times become the air-time term: `legged-gym` (the default:
    /// air time − target at each touch-down) or `positive-biped` (Isaac Lab's H1 rule: every
    /// step in single stance pays min(stance time, swing time) capped at the target, so
    /// weight it per control step — Isaac Lab: 0.25 beside a linear-tracking weight of 1).
    #[serde(skip_serializing_if = "is_default")]
    pub feet_air_time_rule: FeetAirTimeRule,
    /// Time constant (s) of a first-order low-pass on the base velocities the two tracking
    /// terms compare with the command; 0 (the default, paper eq. 1): the instantaneous ones.
    /// Tried (run P, BENCHMARKS "Session 15") because the instantaneous yaw term pays less in
    /// training than standing still would; the wander proved slow, and the filter did not
    /// make the policy turn.
    #[serde(skip_serializing_if = "is_default")]
    pub tracking_filter_s: f64,
    /// The yaw term's own filter time constant (s), when set; `tracking_filter_s` for both
    /// terms when not (the default, not written). Why: the gait twists the pelvis every
    /// step (the mean-action walk at 1 m/s straight has 0.1–0.5 rad/s of instantaneous yaw
    /// error at a mean yaw rate of ~0), and while that twist is as large as the commanded
    /// rate the instantaneous yaw term hardly changes with the mean turn rate: filtering
    /// yaw alone (the stride at ~2.9 Hz passes a 0.5 s filter at ~1/9) makes turning pay,
    /// without smoothing the linear term the forward walk is tracked on.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub yaw_tracking_filter_s: Option<f64>,
    /// The two tracking terms' kernel: `exponential` (the default, paper eq. 1) or `gaussian`
    /// (legged_gym's exp(−e²/σ)). Added because under exp(−e) standing still under a
    /// turn-in-place command keeps much of the yaw term while the stepping it takes to turn
    /// costs the linear term; in the turn probe (BENCHMARKS "Session 17") neither kernel
    /// turned in place by iteration 400, and the gaussian one learned to stand later.
    #[serde(skip_serializing_if = "is_default")]
    pub tracking_kernel: TrackingKernel,
    /// σ of the `gaussian` kernel, in (m/s)² or (rad/s)² (legged_gym: 0.25); unused by
    /// `exponential`.
    #[serde(skip_serializing_if = "is_default_sigma")]
    pub tracking_sigma: f64,
    /// The yaw term's own σ, when set; `tracking_sigma` for both terms when not (the
    /// default, not written). Why: at σ 0.25 standing still under a 0.5 rad/s turn in place
    /// keeps exp(−1) = 37 % of the yaw term, and a tighter σ for both terms also makes the
    /// linear term charge the sway of stepping in place more (a 0.14 m/s wobble costs 8 % at
    /// 0.25, 18 % at 0.1): what turning gains on the yaw term it loses on the linear one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub yaw_tracking_sigma: Option<f64>,
    /// Weight of unitree_rl_gym's contact-schedule term (`rewards::gait_contact`, 0–2 per
    /// step; its H1 task: 0.18); needs `gait_clock_period_s`. Default 0, not written.
    #[serde(skip_serializing_if = "is_default")]
    pub gait_contact: f64,
    /// The gait clock's period (s), when set (`drdp_sim::gait_clock`; unitree_rl_gym: 0.8):
    /// the expert trainer appends the clock to the actor's input and `gait_contact` pays the
    /// feet for following it. Unset (the default, not written): no clock. Measured (session
    /// 24): 0.8 s was never followed, 0.36 s (the runs' own cadence) was.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gait_clock_period_s: Option<f64>,
    /// How much the clock's cycle frequency rises per m/s of commanded planar speed (Hz per
    /// m/s; `gait_clock_period_s` is then the period under a zero planar command, used by
    /// standing and turning in place): the cadence follows the speed instead of capping it
    /// (run AL, session 25: a fixed 0.36 s clock held every command to 5.5 steps/s and the
    /// walk to ~0.9 m/s). Default 0, not written: a fixed clock. Needs `gait_clock_period_s`.
    #[serde(skip_serializing_if = "is_default")]
    pub gait_clock_hz_per_mps: f64,
    /// What the actor's clock input is multiplied by, in [0, 1] (`GaitClock::input_scale`):
    /// a curriculum stage can fade the clock out, the clock as a scaffold the actor learns to
    /// step with and then does without (run AY, BENCHMARKS "Session 30": it kept the turn in
    /// place, and tracked no better). The phase and the rewards are unchanged.
    /// Default 1, not written. Needs `gait_clock_period_s`.
    #[serde(skip_serializing_if = "crate::gait_clock::is_unit")]
    pub gait_clock_input_scale: f64,
    /// When set (m/s): the clock is shown to the actor, and the contact and joint-reference
    /// terms pay, only while the commanded planar speed is at most this
    /// (`GaitClock::max_speed_mps`) — a clock for stepping in place and sidestepping, with the
    /// walk clockless. Unset (the default, not written): always. Needs `gait_clock_period_s`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gait_clock_max_speed_mps: Option<f64>,
    /// The part of each leg's cycle it should stand (unitree_rl_gym: 0.55; both feet stand
    /// for 2 · (fraction − 0.5) of the cycle).
    #[serde(skip_serializing_if = "is_default_stance")]
    pub gait_stance_fraction: f64,
    /// Weight of Humanoid-Gym's joint-reference term on the gait clock
    /// (`rewards::gait_joint_reference`, in (0, 1] per step; Humanoid-Gym: 1.6 beside
    /// linear / yaw tracking weights of 1.2 / 1.1); needs `gait_clock_period_s`. Default 0,
    /// not written.
    #[serde(skip_serializing_if = "is_default")]
    pub gait_joint_reference: f64,
    /// How far (rad, at the hip pitch and ankle; twice at the knee) the joint reference bends
    /// a leg at the middle of its swing (Humanoid-Gym: 0.25 at the hip for its XBot).
    #[serde(skip_serializing_if = "is_default_swing")]
    pub gait_swing_amplitude_rad: f64,
    /// Weights (≤ 0) of Isaac Lab's joint-deviation penalties (its H1 velocity task: −0.2,
    /// −0.2, −0.1 beside a tracking weight of 1): Σ |q − q_default| over the hip yaw and roll
    /// joints, over the shoulders and elbows, and at the torso — the joints the walk does not
    /// need to move, logged together as the `joint_deviation` term. Why: nothing else pins
    /// them, the clips hold them at the default pose (shoulder yaws 0 ± 0.007 rad), and the
    /// policy's arms drift there (shoulder yaw +0.04 → −0.16 rad over runs BD/BK) — one
    /// feature by which the discriminator tells it from the clips at 0.999 (BENCHMARKS,
    /// session 34). Default 0, not written.
    #[serde(skip_serializing_if = "is_default")]
    pub joint_deviation_hip: f64,
    #[serde(skip_serializing_if = "is_default")]
    pub joint_deviation_arms: f64,
    #[serde(skip_serializing_if = "is_default")]
    pub joint_deviation_torso: f64,
    /// Weight (≤ 0) of unitree_rl_gym's swing-height term (`rewards::feet_swing_height`; its
    /// H1 task: −20 beside a tracking weight of 1): Σ over feet in the air of (rise − target)²,
    /// m². Default 0, not written.
    #[serde(skip_serializing_if = "is_default")]
    pub feet_swing_height: f64,
    /// The swing foot's rise above its stance height that `feet_swing_height` aims at (m;
    /// unitree_rl_gym: 0.08 of ankle height).
    #[serde(skip_serializing_if = "is_default_swing_height")]
    pub feet_swing_height_target_m: f64,
}

const UNITREE_SWING_HEIGHT_M: f64 = 0.08;

fn is_default_swing_height(x: &f64) -> bool {
    *x == UNITREE_SWING_HEIGHT_M
}

const HUMANOID_GYM_SWING_RAD: f64 = 0.25;

fn is_default_swing(x: &f64) -> bool {
    *x == HUMANOID_GYM_SWING_RAD
}

const UNITREE_STANCE_FRACTION: f64 = 0.55;

fn is_default_stance(x: &f64) -> bool {
    *x == UNITREE_STANCE_FRACTION
}

const LEGGED_GYM_TRACKING_SIGMA: f64 = 0.25;

fn is_default_sigma(x: &f64) -> bool {
    *x == LEGGED_GYM_TRACKING_SIGMA
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            tracking_lin_vel: 1.0,
            tracking_ang_vel: 0.5,
            dof_pos_limits: -4.0,
            soft_dof_pos_limit: 0.9,
            dof_vel: -3e-5,
            dof_acc: -1e-7,
            base_orientation: -1.0,
            action_rate: 0.0,
            feet_air_time: 0.0,
            feet_air_time_target_s: 0.5,
            feet_air_time_when_turning: false,
            feet_air_time_rule: FeetAirTimeRule::LeggedGym,
            tracking_filter_s: 0.0,
            yaw_tracking_filter_s: None,
            tracking_kernel: TrackingKernel::Exponential,
            tracking_sigma: LEGGED_GYM_TRACKING_SIGMA,
            yaw_tracking_sigma: None,
            gait_contact: 0.0,
            gait_clock_period_s: None,
            gait_clock_hz_per_mps: 0.0,
            gait_clock_input_scale: 1.0,
            gait_clock_max_speed_mps: None,
            gait_stance_fraction: UNITREE_STANCE_FRACTION,
            gait_joint_reference: 0.0,
            gait_swing_amplitude_rad: HUMANOID_GYM_SWING_RAD,
            joint_deviation_hip: 0.0,
            joint_deviation_arms: 0.0,
            joint_deviation_torso: 0.0,
            feet_swing_height: 0.0,
            feet_swing_height_target_m: UNITREE_SWING_HEIGHT_M,
        }
    }
}

impl RewardConfig {
    /// The joint-deviation weight of each joint (`JOINT_NAMES` order): hip yaw and roll,
    /// torso, shoulders and elbows from their keys; hip pitch, knees and ankles 0.
    pub fn joint_deviation_weights(&self) -> [f64; 19] {
        let (h, t, a) = (
            self.joint_deviation_hip,
            self.joint_deviation_torso,
            self.joint_deviation_arms,
        );
        [
            h, h, 0.0, 0.0, 0.0, // left leg: hip yaw, roll, pitch, knee, ankle
            h, h, 0.0, 0.0, 0.0, // right leg
            t,   // torso
            a, a, a, a, // left arm: shoulder pitch, roll, yaw, elbow
            a, a, a, a, // right arm
        ]
    }

    fn validate(&self) -> Result<()> {
        for (key, w) in [
            ("rewards.joint_deviation_hip", self.joint_deviation_hip),
            ("rewards.joint_deviation_arms", self.joint_deviation_arms),
            ("rewards.joint_deviation_torso", self.joint_deviation_torso),
        ] {
            if !(w.is_finite() && w <= 0.0) {
                return Err(config_err(
                    key,
                    format!("is {w}: a penalty weight must be ≤ 0 (Isaac Lab's H1: −0.2 hip and arms, −0.1 torso; 0: off)"),
                ));
            }
        }
        if !(self.feet_swing_height.is_finite() && self.feet_swing_height <= 0.0) {
            return Err(config_err(
                "rewards.feet_swing_height",
                format!(
                    "is {}: a penalty weight must be ≤ 0 (unitree_rl_gym's H1: −20; 0: off)",
                    self.feet_swing_height
                ),
            ));
        }
        positive(
            "rewards.feet_swing_height_target_m",
            self.feet_swing_height_target_m,
        )?;
        non_negative("rewards.tracking_filter_s", self.tracking_filter_s)?;
        if let Some(tau) = self.yaw_tracking_filter_s {
            non_negative("rewards.yaw_tracking_filter_s", tau)?;
        }
        if let Some(sigma) = self.yaw_tracking_sigma {
            positive("rewards.yaw_tracking_sigma", sigma)?;
        }
        non_negative("rewards.gait_clock_hz_per_mps", self.gait_clock_hz_per_mps)?;
        if let Some(period) = self.gait_clock_period_s {
            positive("rewards.gait_clock_period_s", period)?;
        } else if let Some(key) = [
            ("rewards.gait_contact", self.gait_contact != 0.0),
            (
                "rewards.gait_joint_reference",
                self.gait_joint_reference != 0.0,
            ),
            (
                "rewards.gait_clock_hz_per_mps",
                self.gait_clock_hz_per_mps != 0.0,
            ),
            (
                "rewards.gait_clock_input_scale",
                self.gait_clock_input_scale != 1.0,
            ),
            (
                "rewards.gait_clock_max_speed_mps",
                self.gait_clock_max_speed_mps.is_some(),
            ),
        ]
        .iter()
        .find(|(_, set)| *set)
        .map(|(k, _)| k)
        {
            // Every clock key set away from its default needs the clock itself.
            return Err(config_err(
                *key,
                "needs the gait clock: set rewards.gait_clock_period_s (e.g. 0.36, the cadence the runs step at) or leave this key at its default",
            ));
        }
        non_negative(
            "rewards.gait_swing_amplitude_rad",
            self.gait_swing_amplitude_rad,
        )?;
        if !(0.0..=1.0).contains(&self.gait_clock_input_scale) {
            return Err(config_err(
                "rewards.gait_clock_input_scale",
                format!(
                    "must lie in [0, 1] (1: the clock as it is, 0: none), got {}",
                    self.gait_clock_input_scale
                ),
            ));
        }
        if let Some(max) = self.gait_clock_max_speed_mps {
            positive("rewards.gait_clock_max_speed_mps", max)?;
        }
        if !(self.gait_stance_fraction > 0.0 && self.gait_stance_fraction < 1.0) {
            return Err(config_err(
                "rewards.gait_stance_fraction",
                format!("must lie in (0, 1), got {}", self.gait_stance_fraction),
            ));
        }
        positive("rewards.tracking_sigma", self.tracking_sigma)
    }
}

/// The five randomization families (SPEC §4), each switchable.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RandomizationConfig {
    pub dynamics: DynamicsConfig,
    pub perturbations: PerturbationConfig,
    pub terrain: TerrainConfig,
    pub init_state: InitStateConfig,
    pub scale: ScaleConfig,
}

impl Default for RandomizationConfig {
    fn default() -> Self {
        RandomizationConfig {
            dynamics: DynamicsConfig::default(),
            perturbations: PerturbationConfig::default(),
            terrain: TerrainConfig::default(),
            init_state: InitStateConfig::default(),
            scale: ScaleConfig::default(),
        }
    }
}

/// Names of the families, as the CLI and the study setups spell them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Family {
    Dynamics,
    Perturbations,
    Terrain,
    InitState,
    Scale,
}

impl Family {
    pub const ALL: [Family; 5] = [
        Family::Dynamics,
        Family::Perturbations,
        Family::Terrain,
        Family::InitState,
        Family::Scale,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Family::Dynamics => "dynamics",
            Family::Perturbations => "perturbations",
            Family::Terrain => "terrain",
            Family::InitState => "init-state",
            Family::Scale => "scale",
        }
    }

    pub fn parse(s: &str) -> Result<Family> {
        match s.trim() {
            "dynamics" => Ok(Family::Dynamics),
            "perturbations" | "perturbation" | "pushes" => Ok(Family::Perturbations),
            "terrain" => Ok(Family::Terrain),
            "init-state" | "init_state" => Ok(Family::InitState),
            "scale" | "scales" => Ok(Family::Scale),
            other => Err(config_err(
                "randomize",
                format!(
                    "unknown family `{other}`; choose from dynamics, perturbations, terrain, \
                     init-state, scale (comma-separated), or none / all"
                ),
            )),
        }
    }

    /// Parses `none`, `all` or a comma-separated list of families.
    pub fn parse_list(s: &str) -> Result<Vec<Family>> {
        match s.trim() {
            "none" | "" => Ok(vec![]),
            "all" => Ok(Family::ALL.to_vec()),
            list => {
                let mut out = Vec::new();
                for part in list.split([',', '+']) {
                    let f = Family::parse(part)?;
                    if !out.contains(&f) {
                        out.push(f);
                    }
                }
                Ok(out)
            }
        }
    }
}

impl RandomizationConfig {
    pub fn enabled(&self, family: Family) -> bool {
        match family {
            Family::Dynamics => self.dynamics.enabled,
            Family::Perturbations => self.perturbations.enabled,
            Family::Terrain => self.terrain.enabled,
            Family::InitState => self.init_state.enabled,
            Family::Scale => self.scale.enabled,
        }
    }

    pub fn set_enabled(&mut self, family: Family, on: bool) {
        match family {
            Family::Dynamics => self.dynamics.enabled = on,
            Family::Perturbations => self.perturbations.enabled = on,
            Family::Terrain => self.terrain.enabled = on,
            Family::InitState => self.init_state.enabled = on,
            Family::Scale => self.scale.enabled = on,
        }
    }

    /// Switches on exactly `families`, keeping every range as configured.
    pub fn only(&mut self, families: &[Family]) {
        for f in Family::ALL {
            self.set_enabled(f, families.contains(&f));
        }
    }

    pub fn enabled_families(&self) -> Vec<Family> {
        Family::ALL
            .into_iter()
            .filter(|f| self.enabled(*f))
            .collect()
    }

    fn validate(&self) -> Result<()> {
        self.dynamics.validate()?;
        self.perturbations.validate()?;
        self.terrain.validate()?;
        self.init_state.validate()?;
        self.scale.validate()
    }
}

/// Physical parameters resampled per episode (SPEC §4, "dynamics").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DynamicsConfig {
    pub enabled: bool,
    /// Multiplier of every geom's sliding friction, ground included.
    pub friction: Range,
    /// Mass added to the pelvis (kg).
    pub added_base_mass_kg: Range,
    /// Multiplier of each link's mass (and inertia), sampled per link.
    pub link_mass_mult: Range,
    /// Multiplier of kp and of kd, sampled once each per episode.
    pub pd_gain_mult: Range,
    /// Displacement of the pelvis centre of mass, per axis (m).
    pub com_displacement_m: Range,
    /// Joint dry friction (frictionloss, N·m), one value for all joints.
    pub joint_friction: Range,
    /// Joint viscous damping (N·m·s/rad), one value for all joints.
    pub joint_damping: Range,
}

impl Default for DynamicsConfig {
    fn default() -> Self {
        DynamicsConfig {
            enabled: true,
            friction: Range::new(0.7, 1.3),
            added_base_mass_kg: Range::new(-2.0, 2.0),
            link_mass_mult: Range::new(0.8, 1.2),
            pd_gain_mult: Range::new(0.8, 1.2),
            com_displacement_m: Range::new(-0.15, 0.15),
            joint_friction: Range::new(0.01, 1.15),
            joint_damping: Range::new(0.3, 1.5),
        }
    }
}

impl DynamicsConfig {
    fn validate(&self) -> Result<()> {
        let k = "randomization.dynamics";
        self.friction
            .validate_within(&format!("{k}.friction"), 0.0, 10.0)?;
        self.added_base_mass_kg
            .validate_within(&format!("{k}.added_base_mass_kg"), -5.0, 50.0)?;
        self.link_mass_mult
            .validate_within(&format!("{k}.link_mass_mult"), 0.01, 10.0)?;
        self.pd_gain_mult
            .validate_within(&format!("{k}.pd_gain_mult"), 0.0, 10.0)?;
        self.com_displacement_m
            .validate_within(&format!("{k}.com_displacement_m"), -0.5, 0.5)?;
        self.joint_friction
            .validate_within(&format!("{k}.joint_friction"), 0.0, 100.0)?;
        self.joint_damping
            .validate_within(&format!("{k}.joint_damping"), 0.0, 100.0)
    }
}

/// Horizontal velocity kicks to the base (SPEC §4, "perturbations").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PerturbationConfig {
    pub enabled: bool,
    /// Time between kicks (s). SPEC §4: 3.
    pub interval_s: f64,
    /// Kick amplitude U(0, max) (m/s), random direction. SPEC §4: 0.6.
    pub max_push_mps: f64,
}

impl Default for PerturbationConfig {
    fn default() -> Self {
        PerturbationConfig {
            enabled: true,
            interval_s: 3.0,
            max_push_mps: 0.6,
        }
    }
}

impl PerturbationConfig {
    fn validate(&self) -> Result<()> {
        positive("randomization.perturbations.interval_s", self.interval_s)?;
        non_negative(
            "randomization.perturbations.max_push_mps",
            self.max_push_mps,
        )
    }
}

/// Relative frequency of each procedural terrain kind (any non-negative weights).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TerrainMix {
    pub flat: f64,
    pub bumps: f64,
    pub slopes: f64,
    pub stairs_up: f64,
    pub stairs_down: f64,
    pub obstacles: f64,
    pub waves: f64,
}

impl Default for TerrainMix {
    fn default() -> Self {
        TerrainMix {
            flat: 0.1,
            bumps: 0.2,
            slopes: 0.15,
            stairs_up: 0.15,
            stairs_down: 0.15,
            obstacles: 0.1,
            waves: 0.15,
        }
    }
}

impl TerrainMix {
    pub fn weights(&self) -> [f64; 7] {
        [
            self.flat,
            self.bumps,
            self.slopes,
            self.stairs_up,
            self.stairs_down,
            self.obstacles,
            self.waves,
        ]
    }
}

/// Height-field terrain, a grid of square tiles of procedural kinds (SPEC §4, "terrain").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TerrainConfig {
    pub enabled: bool,
    /// Side of one tile (m).
    pub tile_size_m: f64,
    /// Tiles per side (odd, so the robot spawns on the centre of the middle tile).
    pub tiles_per_side: u32,
    /// Grid spacing of the height field (m).
    pub resolution_m: f64,
    /// Heights are clamped to ±max_height_m (also the height field's elevation range).
    pub max_height_m: f64,
    /// Difficulty of each tile, uniform in this range (0 easiest, 1 hardest).
    pub difficulty: Range,
    /// Side of the flat square kept at each tile centre (m), where the robot may spawn.
    pub platform_size_m: f64,
    pub mix: TerrainMix,
}

impl Default for TerrainConfig {
    fn default() -> Self {
        TerrainConfig {
            enabled: true,
            tile_size_m: 8.0,
            tiles_per_side: 5,
            resolution_m: 0.1,
            max_height_m: 1.0,
            difficulty: Range::new(0.0, 1.0),
            platform_size_m: 2.0,
            mix: TerrainMix::default(),
        }
    }
}

impl TerrainConfig {
    /// Height-field vertices per side.
    pub fn grid_points(&self) -> usize {
        (self.tile_size_m * self.tiles_per_side as f64 / self.resolution_m).round() as usize + 1
    }
    /// Half the side of the whole field (m).
    pub fn half_extent_m(&self) -> f64 {
        0.5 * self.tile_size_m * self.tiles_per_side as f64
    }
    fn validate(&self) -> Result<()> {
        let k = "randomization.terrain";
        positive(&format!("{k}.tile_size_m"), self.tile_size_m)?;
        if self.tiles_per_side == 0 || self.tiles_per_side % 2 == 0 {
            return Err(config_err(
                format!("{k}.tiles_per_side"),
                format!("must be odd and ≥ 1, got {}", self.tiles_per_side),
            ));
        }
        positive(&format!("{k}.resolution_m"), self.resolution_m)?;
        if self.resolution_m > self.tile_size_m / 4.0 {
            return Err(config_err(
                format!("{k}.resolution_m"),
                "must be ≤ tile_size_m / 4",
            ));
        }
        if self.grid_points() > 2001 {
            return Err(config_err(
                format!("{k}.resolution_m"),
                format!(
                    "{} grid points per side is too many (max 2001)",
                    self.grid_points()
                ),
            ));
        }
        positive(&format!("{k}.max_height_m"), self.max_height_m)?;
        self.difficulty
            .validate_within(&format!("{k}.difficulty"), 0.0, 1.0)?;
        non_negative(&format!("{k}.platform_size_m"), self.platform_size_m)?;
        if self.platform_size_m > self.tile_size_m {
            return Err(config_err(
                format!("{k}.platform_size_m"),
                "must be ≤ tile_size_m",
            ));
        }
        let w = self.mix.weights();
        let names = [
            "flat",
            "bumps",
            "slopes",
            "stairs_up",
            "stairs_down",
            "obstacles",
            "waves",
        ];
        for (name, v) in names.iter().zip(w) {
            non_negative(&format!("{k}.mix.{name}"), v)?;
        }
        if w.iter().sum::<f64>() <= 0.0 {
            return Err(config_err(
                format!("{k}.mix"),
                "at least one weight must be > 0",
            ));
        }
        Ok(())
    }
}

/// Initial state (SPEC §4, "init state"): reference-state init plus random joint noise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitStateConfig {
    pub enabled: bool,
    /// Probability of adding joint noise to the sampled start. SPEC §4: 0.5.
    pub noise_prob: f64,
    /// Joint position noise, uniform ±value (rad).
    pub joint_pos_noise_rad: f64,
    /// Joint velocity noise, uniform ±value (rad/s).
    pub joint_vel_noise_radps: f64,
    /// Probability that an episode starts standing still in the default pose instead of in a
    /// frame of the reference source (a clip), under a drawn command (0: RSI only, SPEC §4).
    /// The study's targets start every episode so; under RSI alone a policy seldom starts from
    /// rest under a walking command and gets up to speed slowly (BENCHMARKS session 42).
    pub default_pose_fraction: f64,
}

impl Default for InitStateConfig {
    fn default() -> Self {
        InitStateConfig {
            enabled: true,
            noise_prob: 0.5,
            joint_pos_noise_rad: 0.1,
            joint_vel_noise_radps: 0.5,
            default_pose_fraction: 0.0,
        }
    }
}

impl InitStateConfig {
    fn validate(&self) -> Result<()> {
        let k = "randomization.init_state";
        probability(&format!("{k}.noise_prob"), self.noise_prob)?;
        probability(
            &format!("{k}.default_pose_fraction"),
            self.default_pose_fraction,
        )?;
        non_negative(
            &format!("{k}.joint_pos_noise_rad"),
            self.joint_pos_noise_rad,
        )?;
        non_negative(
            &format!("{k}.joint_vel_noise_radps"),
            self.joint_vel_noise_radps,
        )
    }
}

/// Body scale k (SPEC §4, "scale"): lengths ×k, masses ×k³, inertias ×k⁵, gains and torque
/// limits ×k⁴.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScaleConfig {
    pub enabled: bool,
    /// The scales drawn uniformly per episode. SPEC §4: {0.8, 1.0, 1.2}.
    pub values: Vec<f64>,
}

impl Default for ScaleConfig {
    fn default() -> Self {
        ScaleConfig {
            enabled: true,
            values: vec![0.8, 1.0, 1.2],
        }
    }
}

impl ScaleConfig {
    /// The distinct scales an environment may need a model for.
    pub fn active_values(&self) -> Vec<f64> {
        if self.enabled {
            self.values.clone()
        } else {
            vec![1.0]
        }
    }
    fn validate(&self) -> Result<()> {
        let k = "randomization.scale.values";
        if self.values.is_empty() {
            return Err(config_err(k, "needs at least one scale"));
        }
        for v in &self.values {
            if !(v.is_finite() && *v >= 0.3 && *v <= 3.0) {
                return Err(config_err(k, format!("scale {v} is outside [0.3, 3.0]")));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn training_preset_is_the_default() {
        assert_eq!(SimConfig::preset("training").unwrap(), SimConfig::default());
    }

    #[test]
    fn eval_presets_parse_and_differ() {
        let flat = SimConfig::preset("eval-flat").unwrap();
        let rough = SimConfig::preset("eval-randomized").unwrap();
        assert!(flat.randomization.enabled_families().is_empty());
        assert_eq!(
            rough.randomization.enabled_families(),
            vec![Family::Dynamics, Family::Terrain]
        );
        assert_eq!(flat.episode_steps(), 500);
        assert_eq!(rough.randomization.dynamics.friction, Range::new(0.8, 1.2));
    }

    /// A key added after configs were first written: absent from the default config's text
    /// (older configs read back and hash unchanged), read from `set` and round-tripped. (Its
    /// out-of-range values are in `out_of_range_values_are_named`.)
    fn check_late_key(omitted: &[&str], set: &str) -> SimConfig {
        let text = toml::to_string(&SimConfig::default()).unwrap();
        for k in omitted {
            assert!(!text.contains(k), "{k} in {text}");
        }
        let on = SimConfig::from_toml_str(set, Path::new("x.toml")).unwrap();
        let back: SimConfig = toml::from_str(&toml::to_string(&on).unwrap()).unwrap();
        assert_eq!(back, on);
        on
    }

    #[test]
    fn the_solver_keys_are_written_only_when_not_mujocos_defaults() {
        let set = check_late_key(
            &["solver =", "cone =", "solver_tolerance"],
            "[physics]\nsolver = \"cg\"\ncone = \"elliptic\"\nsolver_tolerance = 1e-6\n",
        );
        assert_eq!(set.physics.solver, Solver::Cg);
        assert_eq!(set.physics.cone, Cone::Elliptic);
    }

    #[test]
    fn the_axis_zero_fraction_is_checked_and_written_only_when_on() {
        let on = check_late_key(
            &["axis_zero_fraction"],
            "[commands]\naxis_zero_fraction = 0.3\n",
        );
        assert_eq!(on.commands.axis_zero_fraction, 0.3);
    }

    #[test]
    fn the_turn_in_place_fraction_is_checked_and_written_only_when_on() {
        let on = check_late_key(
            &["turn_in_place_fraction"],
            "[commands]\nturn_in_place_fraction = 0.3\n",
        );
        assert_eq!(on.commands.turn_in_place_fraction, 0.3);
        let e = SimConfig::from_toml_str(
            "[commands]\nturn_in_place_fraction = 1.5\n",
            Path::new("x.toml"),
        )
        .unwrap_err();
        assert!(
            e.to_string().contains("commands.turn_in_place_fraction"),
            "{e}"
        );
    }

    #[test]
    fn the_heading_keys_are_written_only_when_not_their_defaults() {
        let on = check_late_key(
            &["heading_fraction", "heading_gain"],
            "[commands]\nheading_fraction = 0.5\nheading_gain = 1.0\n",
        );
        assert_eq!(on.commands.heading_fraction, 0.5);
        assert_eq!(on.commands.heading_gain, 1.0);
    }

    #[test]
    fn the_turning_air_time_key_is_written_only_when_on() {
        let on = check_late_key(
            &["feet_air_time_when_turning"],
            "[rewards]\nfeet_air_time_when_turning = true\n",
        );
        assert!(on.rewards.feet_air_time_when_turning);
    }

    #[test]
    fn the_air_time_rule_is_written_only_when_not_legged_gym() {
        let on = check_late_key(
            &["feet_air_time_rule"],
            "[rewards]\nfeet_air_time_rule = \"positive-biped\"\n",
        );
        assert_eq!(
            on.rewards.feet_air_time_rule,
            FeetAirTimeRule::PositiveBiped
        );
    }

    #[test]
    fn the_tracking_filter_is_checked_and_written_only_when_on() {
        let on = check_late_key(
            &["tracking_filter_s"],
            "[rewards]\ntracking_filter_s = 0.3\n",
        );
        assert_eq!(on.rewards.tracking_filter_s, 0.3);
        let yaw = check_late_key(
            &["yaw_tracking_filter_s"],
            "[rewards]\nyaw_tracking_filter_s = 0.5\n",
        );
        assert_eq!(yaw.rewards.yaw_tracking_filter_s, Some(0.5));
        let sigma = check_late_key(
            &["yaw_tracking_sigma"],
            "[rewards]\nyaw_tracking_sigma = 0.1\n",
        );
        assert_eq!(sigma.rewards.yaw_tracking_sigma, Some(0.1));
    }

    #[test]
    fn the_joint_deviation_weights_are_penalties_written_only_when_on() {
        let on = check_late_key(
            &["joint_deviation"],
            "[rewards]\njoint_deviation_hip = -0.2\njoint_deviation_arms = -0.2\njoint_deviation_torso = -0.1\n",
        );
        assert_eq!(on.rewards.joint_deviation_weights()[13], -0.2);
        for bad in ["0.2", "nan"] {
            let e = SimConfig::from_toml_str(
                &format!("[rewards]\njoint_deviation_arms = {bad}\n"),
                Path::new("x.toml"),
            )
            .unwrap_err()
            .to_string();
            assert!(
                e.contains("rewards.joint_deviation_arms") && e.contains("≤ 0"),
                "{e}"
            );
        }
    }

    #[test]
    fn the_gait_clock_is_written_only_when_on_and_its_weight_needs_it() {
        let on = check_late_key(
            &[
                "gait_contact",
                "gait_clock_period_s",
                "gait_clock_hz_per_mps",
                "gait_stance_fraction",
                "gait_joint_reference",
                "gait_swing_amplitude_rad",
            ],
            "[rewards]\ngait_contact = 0.3\ngait_clock_period_s = 0.8\ngait_clock_hz_per_mps = 0.5\ngait_stance_fraction = 0.6\ngait_joint_reference = 1.0\ngait_swing_amplitude_rad = 0.3\n",
        );
        let clock = on.gait_clock().unwrap();
        assert_eq!(
            (clock.period_s, clock.dt_s, clock.hz_per_mps),
            (0.8, 0.02, 0.5)
        );
        assert_eq!(SimConfig::default().gait_clock(), None);
        let e = SimConfig::from_toml_str("[rewards]\ngait_contact = 0.3\n", Path::new("x.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("rewards.gait_contact") && e.contains("gait_clock_period_s"),
            "{e}"
        );
        let e = SimConfig::from_toml_str(
            "[rewards]\ngait_joint_reference = 1.0\n",
            Path::new("x.toml"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("rewards.gait_joint_reference"), "{e}");
        let e = SimConfig::from_toml_str(
            "[rewards]\ngait_clock_hz_per_mps = 0.5\n",
            Path::new("x.toml"),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("rewards.gait_clock_hz_per_mps") && e.contains("gait_clock_period_s"),
            "{e}"
        );
    }

    #[test]
    fn the_clock_input_scale_is_written_only_when_set_and_checked() {
        let on = check_late_key(
            &["gait_clock_input_scale"],
            "[rewards]\ngait_clock_period_s = 0.4\ngait_clock_input_scale = 0.33\n",
        );
        let clock = on.gait_clock().unwrap();
        assert_eq!(clock.input_scale, 0.33);
        assert_eq!(clock.unscaled().input_scale, 1.0);
        for (text, needle) in [
            (
                "gait_clock_period_s = 0.4\ngait_clock_input_scale = 1.5",
                "[0, 1]",
            ),
            (
                "gait_clock_period_s = 0.4\ngait_clock_input_scale = -0.1",
                "[0, 1]",
            ),
            ("gait_clock_input_scale = 0.5", "gait_clock_period_s"),
        ] {
            let e = SimConfig::from_toml_str(&format!("[rewards]\n{text}\n"), Path::new("x.toml"))
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("rewards.gait_clock_input_scale") && e.contains(needle),
                "{e}"
            );
        }
    }

    #[test]
    fn unknown_key_is_named() {
        let e = SimConfig::from_toml_str("[control]\nactoin_scale = 0.3\n", Path::new("x.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.toml") && e.contains("actoin_scale"), "{e}");
    }

    #[test]
    fn min_above_max_is_named() {
        let text = "[randomization.dynamics]\nfriction = [1.3, 0.7]\n";
        let e = SimConfig::from_toml_str(text, Path::new("x.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("randomization.dynamics.friction") && e.contains("min 1.3 > max 0.7"),
            "{e}"
        );
    }

    #[test]
    fn out_of_range_values_are_named() {
        for (text, key) in [
            (
                "[physics]\nsolver_tolerance = -1\n",
                "physics.solver_tolerance",
            ),
            (
                "[commands]\naxis_zero_fraction = 1.5\n",
                "commands.axis_zero_fraction",
            ),
            (
                "[rewards]\ntracking_filter_s = -0.1\n",
                "rewards.tracking_filter_s",
            ),
            (
                "[rewards]\nyaw_tracking_filter_s = -0.5\n",
                "rewards.yaw_tracking_filter_s",
            ),
            (
                "[commands]\nreference_command_fraction = -0.2\n",
                "commands.reference_command_fraction",
            ),
            (
                "[commands]\nheading_fraction = 1.01\n",
                "commands.heading_fraction",
            ),
            ("[commands]\nheading_gain = 0\n", "commands.heading_gain"),
            ("[rewards]\ntracking_sigma = 0\n", "rewards.tracking_sigma"),
            (
                "[rewards]\nyaw_tracking_sigma = -0.1\n",
                "rewards.yaw_tracking_sigma",
            ),
            (
                "[rewards]\ngait_clock_period_s = 0\n",
                "rewards.gait_clock_period_s",
            ),
            (
                "[rewards]\ngait_clock_period_s = 0.4\ngait_clock_hz_per_mps = -1\n",
                "rewards.gait_clock_hz_per_mps",
            ),
            (
                "[rewards]\ngait_stance_fraction = 1.0\n",
                "rewards.gait_stance_fraction",
            ),
            (
                "[rewards]\ntracking_kernel = \"laplace\"\n",
                "tracking_kernel",
            ),
            (
                "[rewards]\nfeet_air_time_rule = \"quadruped\"\n",
                "feet_air_time_rule",
            ),
            (
                "[randomization.terrain]\ntile_size_m = -8.0\n",
                "randomization.terrain.tile_size_m",
            ),
            ("[episode]\nlength_s = -1.0\n", "episode.length_s"),
            (
                "[randomization.perturbations]\nmax_push_mps = -0.1\n",
                "max_push_mps",
            ),
            (
                "[randomization.terrain]\ntiles_per_side = 4\n",
                "tiles_per_side",
            ),
        ] {
            let e = SimConfig::from_toml_str(text, Path::new("x.toml"))
                .unwrap_err()
                .to_string();
            assert!(e.contains(key), "{text}: {e}");
        }
    }

    #[test]
    fn family_lists_parse() {
        assert_eq!(Family::parse_list("none").unwrap(), vec![]);
        assert_eq!(Family::parse_list("all").unwrap().len(), 5);
        assert_eq!(
            Family::parse_list("terrain+perturbations").unwrap(),
            vec![Family::Terrain, Family::Perturbations]
        );
        let e = Family::parse_list("dynamics,gravity")
            .unwrap_err()
            .to_string();
        assert!(e.contains("gravity") && e.contains("init-state"), "{e}");
    }

    #[test]
    fn gains_follow_joint_order() {
        let (kp, kd) = GainsConfig::default().per_joint();
        let g = GainsConfig::default();
        assert_eq!(kp[3], g.knee.kp);
        assert_eq!(kp[9], g.ankle.kp);
        assert_eq!(kp[10], g.torso.kp);
        assert_eq!(kd[18], g.elbow.kd);
    }

    #[test]
    fn the_training_preset_runs_the_h1s_own_gains() {
        // SPEC §2: Unitree's training gains (unitree_rl_gym h1_config.py), within 1.5×.
        let unitree = [
            ("hip", 150.0, 2.0),
            ("knee", 200.0, 4.0),
            ("ankle", 40.0, 2.0),
            ("torso", 300.0, 6.0),
            ("shoulder", 150.0, 2.0),
            ("elbow", 100.0, 2.0),
        ];
        let g = SimConfig::preset("training").unwrap().control.gains;
        let ours = [g.hip, g.knee, g.ankle, g.torso, g.shoulder, g.elbow];
        for ((name, kp, kd), pd) in unitree.iter().zip(ours) {
            for (have, want, what) in [(pd.kp, *kp, "kp"), (pd.kd, *kd, "kd")] {
                assert!(
                    have / want <= 1.5 && want / have <= 1.5,
                    "{name} {what} {have}, Unitree's {want}"
                );
            }
        }
        // The evaluation targets set no gains of their own: a policy brings its own.
        for t in ["eval-flat", "eval-randomized"] {
            assert_eq!(
                SimConfig::preset(t).unwrap().control,
                ControlConfig::default(),
                "{t}"
            );
        }
        // Old policies' control block keeps the stiff legs.
        assert_eq!(ControlConfig::legacy().gains.knee.kp, 600.0);
        assert_eq!(
            ControlConfig::legacy().action_scale,
            ControlConfig::default().action_scale
        );
    }
}

/// Merges `over` into `base`, table by table (a value that is not a table replaces).
fn merge_toml(base: &mut toml::Table, over: &toml::Table) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_toml(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}
