//! One H1 environment: our PD law at 200 Hz under a 50 Hz policy, observations (SPEC §2),
//! rewards (SPEC §3), terminations, time-outs, command resampling, kicks and the per-episode
//! randomization (SPEC §4). The vector env runs many of these; PPO, data collection and
//! diffusion-policy evaluation all drive this one type.
use crate::config::SimConfig;
use crate::error::{Result, SimError};
use crate::init_state::{DefaultPose, InitStateSource};
use crate::math::{quat_from_yaw, quat_mul, quat_to_mat, roll_pitch, rotate_inverse, wrap_angle};
use crate::model::{build_model, Ground, H1Layout, H1Model, NUM_JOINTS, QPOS_JOINTS, QVEL_JOINTS};
use crate::obs_layout::{ObsLayout, PrivilegedLayout};
use crate::randomization::{EpisodeParams, InitStateParams, Kick};
use crate::rewards::{self, FeetAirTimeRule, RewardTerms};
use crate::seeds::stream_seed;
use crate::terrain::Heightmap;
use mujoco_rs::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;
use std::sync::Arc;

/// Policy observation size (layout: `ObsLayout`).
pub const OBS_DIM: usize = ObsLayout::DIM;
/// Privileged (critic) observation size (layout: `PrivilegedLayout`).
pub const PRIVILEGED_DIM: usize = PrivilegedLayout::DIM;
pub const ACTION_DIM: usize = NUM_JOINTS;

/// What every environment of a vector env shares: config, compiled models, layout.
pub struct EnvShared {
    pub cfg: SimConfig,
    pub layout: H1Layout,
    pub ground: Ground,
    /// One nominal model per active scale, in `cfg.randomization.scale.active_values()` order.
    pub models: Vec<H1Model>,
    pub init_source: Arc<dyn InitStateSource>,
}

impl EnvShared {
    /// Compiles the models the config needs (one per active body scale).
    pub fn new(cfg: SimConfig, assets: &Path) -> Result<Arc<EnvShared>> {
        Self::with_init_source(cfg, assets, None)
    }

    /// As `new`, with a reference-state source for the init-state family.
    pub fn with_init_source(
        cfg: SimConfig,
        assets: &Path,
        source: Option<Arc<dyn InitStateSource>>,
    ) -> Result<Arc<EnvShared>> {
        cfg.validate()?;
        let ground = Ground::for_config(&cfg);
        let models = cfg
            .randomization
            .scale
            .active_values()
            .into_iter()
            .map(|k| build_model(assets, k, &ground, &cfg))
            .collect::<Result<Vec<_>>>()?;
        let layout = H1Layout::from_model(&models[0].model)?;
        let init_source = source.unwrap_or_else(|| {
            Arc::new(DefaultPose {
                joint_pos: cfg.control.default_joint_pos_rad,
            })
        });
        Ok(Arc::new(EnvShared {
            cfg,
            layout,
            ground,
            models,
            init_source,
        }))
    }

    fn model_index(&self, scale: f64) -> usize {
        self.models
            .iter()
            .position(|m| m.scale == scale)
            .unwrap_or(0)
    }
}

/// Result of one policy step of one environment.
#[derive(Debug, Clone, Copy, Default)]
pub struct StepResult {
    /// Σ weighted task and regularization terms (no style reward).
    pub reward: f32,
    /// The weighted terms, by name.
    pub terms: RewardTerms,
    /// Fell (height, tilt or base contact): a true terminal, no bootstrap.
    pub terminated: bool,
    /// Reached the episode length without falling: bootstrap the value.
    pub timed_out: bool,
}

impl StepResult {
    pub fn done(&self) -> bool {
        self.terminated || self.timed_out
    }
}

pub struct H1Env {
    shared: Arc<EnvShared>,
    data: MjData<Box<MjModel>>,
    heightmap: Option<Heightmap>,
    seed: u64,
    index: u64,
    episode: u64,
    rng: ChaCha8Rng,
    params: EpisodeParams,
    kp: [f64; NUM_JOINTS],
    kd: [f64; NUM_JOINTS],
    torque_limit: [f64; NUM_JOINTS],
    q_des: [f64; NUM_JOINTS],
    command: [f64; 3],
    /// The heading (world yaw, rad, unwrapped) the command holds under
    /// `commands.heading_fraction`; the yaw-rate command follows it every step.
    heading_target: Option<f64>,
    last_action: [f32; NUM_JOINTS],
    last_dof_vel: [f64; NUM_JOINTS],
    /// Seconds each foot (left, right) has been off the ground, and its contact last step.
    feet_air_time: [f64; 2],
    /// Time each foot has been on the ground (the `positive-biped` air-time rule).
    feet_contact_time: [f64; 2],
    feet_contact: [bool; 2],
    /// Each foot's height above the terrain under it when it last stood (the swing-height
    /// term's zero).
    feet_stance_height: [f64; 2],
    /// The swing-height term of the step being evaluated.
    step_swing_height: f64,
    /// ‖a_t − a_{t−1}‖² and the air-time term of the step being evaluated.
    step_action_rate: f64,
    step_air_time: f64,
    /// The gait-contact term of the step being evaluated (`rewards.gait_contact`).
    step_gait_contact: f64,
    /// The gait joint-reference term of the step being evaluated.
    step_gait_reference: f64,
    /// The gait clock the feet are paid to follow, when the config sets one.
    gait_clock: Option<crate::GaitClock>,
    /// Its phase in the current state (0 at an episode's start).
    clock_phase: f64,
    /// The base velocities the tracking terms see (vx, vy, ω_z; base frame): low-passed with
    /// `rewards.tracking_filter_s` (ω_z with `rewards.yaw_tracking_filter_s` when set), the
    /// instantaneous ones when it is 0.
    tracked_velocity: [f64; 3],
    /// The low-pass gains per control step of (vx, vy, ω_z): 1 passes the velocity through.
    /// Fixed by the config, so computed once.
    tracking_alpha: [f64; 3],
    step: u32,
    episode_steps: u32,
    command_steps: u32,
    push_steps: u32,
}

impl H1Env {
    /// A new environment, already reset to its first episode.
    pub fn new(shared: Arc<EnvShared>, seed: u64, index: u64) -> H1Env {
        let model = Box::new(shared.models[0].model.clone());
        let data = MjData::new(model);
        let heightmap = shared
            .cfg
            .randomization
            .terrain
            .enabled
            .then(|| Heightmap::flat(&shared.cfg.randomization.terrain));
        let cfg = &shared.cfg;
        let dt = cfg.control.policy_dt_s();
        let tracking_alpha = tracking_alpha(&cfg.rewards, dt);
        let episode_steps = cfg.episode_steps();
        let gait_clock = cfg.gait_clock();
        let command_steps = ((cfg.commands.resample_interval_s / dt).round() as u32).max(1);
        let push_steps = ((cfg.randomization.perturbations.interval_s / dt).round() as u32).max(1);
        let nbody = shared.models[0].model.ffi().nbody as usize;
        let mut rng = ChaCha8Rng::seed_from_u64(stream_seed(seed, index, 0));
        let params = EpisodeParams::sample(
            &cfg.randomization,
            0,
            &cfg.episode.spawn_yaw_rad,
            nbody,
            &mut rng,
        );
        let mut env = H1Env {
            shared,
            data,
            heightmap,
            seed,
            index,
            episode: 0,
            rng,
            params,
            kp: [0.0; NUM_JOINTS],
            kd: [0.0; NUM_JOINTS],
            torque_limit: [0.0; NUM_JOINTS],
            q_des: [0.0; NUM_JOINTS],
            command: [0.0; 3],
            heading_target: None,
            last_action: [0.0; NUM_JOINTS],
            last_dof_vel: [0.0; NUM_JOINTS],
            feet_air_time: [0.0; 2],
            feet_contact_time: [0.0; 2],
            feet_contact: [true; 2],
            feet_stance_height: [0.0; 2],
            step_swing_height: 0.0,
            step_action_rate: 0.0,
            step_air_time: 0.0,
            step_gait_contact: 0.0,
            step_gait_reference: 0.0,
            gait_clock,
            clock_phase: 0.0,
            tracked_velocity: [0.0; 3],
            tracking_alpha,
            step: 0,
            episode_steps,
            command_steps,
            push_steps,
        };
        env.start_episode(0);
        env
    }

    /// Ends the current episode and starts the next one.
    pub fn reset(&mut self) {
        self.start_episode(self.episode + 1);
    }

    fn start_episode(&mut self, episode: u64) {
        let shared = Arc::clone(&self.shared);
        let cfg = &shared.cfg;
        let layout = &shared.layout;
        self.episode = episode;
        self.rng = ChaCha8Rng::seed_from_u64(stream_seed(self.seed, self.index, episode));
        let nbody = shared.models[0].model.ffi().nbody as usize;
        self.params = EpisodeParams::sample(
            &cfg.randomization,
            episode,
            &cfg.episode.spawn_yaw_rad,
            nbody,
            &mut self.rng,
        );
        let k = self.params.scale;
        let nominal = &shared.models[shared.model_index(k)].model;

        // SAFETY: every model of `shared.models` has the same sizes (same MJCF, same ground),
        // so copying one into this data's model keeps every buffer of the data valid.
        unsafe {
            let dst = self.data.model_mut();
            mujoco_rs::mujoco_c::mj_copyModel(dst.ffi_mut(), nominal.ffi());
        }
        if let Some(dynamics) = &self.params.dynamics {
            // SAFETY: only parameter values change, no sizes or addresses.
            dynamics.apply(unsafe { self.data.model_mut() }, layout, k);
        }
        if let (Some(map), Some(tp)) = (self.heightmap.as_mut(), self.params.terrain.as_ref()) {
            map.generate(&cfg.randomization.terrain, tp);
            // SAFETY: the height field keeps its size; only elevations change.
            map.write_hfield(unsafe { self.data.model_mut() }.hfield_data_mut());
        }

        // Gains and torque limits: nominal × PD multiplier × k⁴ (SPEC §4).
        let (kp, kd) = cfg.control.gains.per_joint();
        let k4 = k.powi(4);
        let (kp_mult, kd_mult) = self
            .params
            .dynamics
            .as_ref()
            .map_or((1.0, 1.0), |d| (d.kp_mult, d.kd_mult));
        for j in 0..NUM_JOINTS {
            self.kp[j] = kp[j] * kp_mult * k4;
            self.kd[j] = kd[j] * kd_mult * k4;
            self.torque_limit[j] = layout.torque_limits[j] * k4;
        }

        let reference_command = self.place_initial_state();

        self.step = 0;
        self.clock_phase = 0.0;
        self.last_action = [0.0; NUM_JOINTS];
        self.feet_air_time = [0.0; 2];
        self.feet_contact_time = [0.0; 2];
        self.feet_contact = self.feet_touching_ground();
        self.feet_stance_height = self.feet_height_above_terrain();
        self.resample_command();
        // Drawn only when on (the random streams of other configs stay as they were).
        let p = cfg.commands.reference_command_fraction;
        if let Some(command) = reference_command.filter(|_| p > 0.0) {
            if self.rng.random_bool(p) {
                self.command = command;
                self.heading_target = None;
            }
        }
        let qvel = self.data.qvel();
        for j in 0..NUM_JOINTS {
            self.last_dof_vel[j] = qvel[QVEL_JOINTS + j];
        }
        self.tracked_velocity = self.base_velocity_planar();
    }

    /// Places the robot in its start state; returns the command that start follows, if its
    /// source knows one.
    fn place_initial_state(&mut self) -> Option<[f64; 3]> {
        let shared = Arc::clone(&self.shared);
        let cfg = &shared.cfg;
        let init_cfg = &cfg.randomization.init_state;
        // The draw only when the fraction is set, so runs without it keep their numbers.
        let from_default = init_cfg.enabled
            && init_cfg.default_pose_fraction > 0.0
            && self.rng.random::<f64>() < init_cfg.default_pose_fraction;
        let mut start = if init_cfg.enabled && !from_default {
            shared.init_source.sample(&mut self.rng)
        } else {
            DefaultPose {
                joint_pos: cfg.control.default_joint_pos_rad,
            }
            .sample(&mut self.rng)
        };
        let mut noise_added = false;
        if init_cfg.enabled && self.rng.random::<f64>() < init_cfg.noise_prob {
            noise_added = true;
            let (p, v) = (init_cfg.joint_pos_noise_rad, init_cfg.joint_vel_noise_radps);
            for j in 0..NUM_JOINTS {
                if p > 0.0 {
                    start.joint_pos[j] += self.rng.random_range(-p..=p);
                }
                if v > 0.0 {
                    start.joint_vel[j] += self.rng.random_range(-v..=v);
                }
            }
        }
        if init_cfg.enabled {
            self.params.init_state = Some(InitStateParams {
                source: start.source.clone(),
                frame: start.frame,
                noise_added,
            });
        }
        // Keep joints inside their limits.
        for (j, q) in start.joint_pos.iter_mut().enumerate() {
            let r = shared.layout.joint_ranges[j];
            *q = q.clamp(r[0], r[1]);
        }
        let yaw = quat_from_yaw(self.params.spawn_yaw_rad);
        let quat = quat_mul(&yaw, &start.root_quat);
        let r = quat_to_mat(&yaw);
        // Yaw the world-frame root velocity with the robot.
        let v = start.root_lin_vel;
        let lin = [
            r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
            r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
            r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2],
        ];

        self.data.reset();
        {
            let qpos = self.data.qpos_mut();
            qpos[0] = 0.0;
            qpos[1] = 0.0;
            qpos[2] = 1.0 * self.params.scale;
            qpos[3..7].copy_from_slice(&quat);
            qpos[QPOS_JOINTS..QPOS_JOINTS + NUM_JOINTS].copy_from_slice(&start.joint_pos);
        }
        {
            let qvel = self.data.qvel_mut();
            qvel[0..3].copy_from_slice(&lin);
            qvel[3..6].copy_from_slice(&start.root_ang_vel);
            qvel[QVEL_JOINTS..QVEL_JOINTS + NUM_JOINTS].copy_from_slice(&start.joint_vel);
        }
        // Drop the robot so its lowest foot point rests 1 mm above the terrain under it.
        self.data.kinematics();
        let mut lift = f64::MIN;
        {
            let gpos = self.data.geom_xpos();
            let gmat = self.data.geom_xmat();
            let size = self.data.model().geom_size();
            for &g in &shared.layout.foot_geoms {
                let axis_z = gmat[g][8].abs();
                let lowest = gpos[g][2] - axis_z * size[g][1] - size[g][0];
                let ground = self.terrain_height(gpos[g][0], gpos[g][1]);
                lift = lift.max(ground - lowest);
            }
        }
        self.data.qpos_mut()[2] += lift + 0.001;
        self.data.forward();
        self.q_des = cfg.control.default_joint_pos_rad;
        start.command
    }

    fn resample_command(&mut self) {
        self.heading_target = None;
        let c = &self.shared.cfg.commands;
        let (standing, p) = (c.standing_fraction, c.heading_fraction);
        // Drawn only when on, so configs without it keep their exact random streams.
        if standing > 0.0 && self.rng.random_bool(standing) {
            self.command = [0.0; 3];
            return;
        }
        self.draw_moving_command();
        // Drawn only when on, after every other draw (other configs keep their streams).
        if p > 0.0 && self.rng.random_bool(p) {
            let offset = self
                .rng
                .random_range(-std::f64::consts::PI..std::f64::consts::PI);
            self.heading_target = Some(self.heading() + offset);
            self.follow_heading();
        }
    }

    /// A non-standing command: a turn in place (`turn_in_place_fraction`) or a draw from the
    /// command box with each component zeroed with `axis_zero_fraction`.
    fn draw_moving_command(&mut self) {
        let c = &self.shared.cfg.commands;
        // Drawn only when on, as the standing draw.
        let turn = c.turn_in_place_fraction > 0.0 && self.rng.random_bool(c.turn_in_place_fraction);
        let mut draw = |r: &crate::config::Range| {
            if r.max > r.min {
                self.rng.random_range(r.min..=r.max)
            } else {
                r.min
            }
        };
        if turn {
            self.command = [0.0, 0.0, draw(&c.ang_vel_yaw_radps)];
            return;
        }
        self.command = [
            draw(&c.lin_vel_x_mps),
            draw(&c.lin_vel_y_mps),
            draw(&c.ang_vel_yaw_radps),
        ];
        // Drawn only when on (the random streams of other configs stay as they were).
        if c.axis_zero_fraction > 0.0 {
            for v in &mut self.command {
                if self.rng.random_bool(c.axis_zero_fraction) {
                    *v = 0.0;
                }
            }
        }
    }

    /// Overrides the velocity command (base frame: vx, vy m/s; yaw rate rad/s) until the
    /// next resampling.
    pub fn set_command(&mut self, command: [f64; 3]) {
        self.command = command;
        self.heading_target = None;
    }

    /// The base's heading: world yaw (rad).
    fn heading(&self) -> f64 {
        crate::math::yaw(&self.base_quat())
    }

    /// Under a heading command, sets the yaw-rate command from the heading error:
    /// gain × wrap(target − heading), clipped to the yaw-rate range (legged_gym).
    fn follow_heading(&mut self) {
        let Some(target) = self.heading_target else {
            return;
        };
        let c = &self.shared.cfg.commands;
        let error = wrap_angle(target - self.heading());
        let r = &c.ang_vel_yaw_radps;
        self.command[2] = (c.heading_gain * error).clamp(r.min, r.max);
    }

    /// The heading target of the current command, if it holds one (`heading_fraction`).
    pub fn heading_target(&self) -> Option<f64> {
        self.heading_target
    }

    /// Adds a horizontal velocity change to the base (world frame, m/s).
    pub fn kick(&mut self, delta_vel_mps: [f64; 2]) {
        let qvel = self.data.qvel_mut();
        qvel[0] += delta_vel_mps[0];
        qvel[1] += delta_vel_mps[1];
        self.params.kicks.push(Kick {
            step: self.step,
            delta_vel_mps,
        });
    }

    /// One policy step. `action` has `ACTION_DIM` entries.
    pub fn step(&mut self, action: &[f32]) -> StepResult {
        let cfg = &self.shared.cfg.control;
        let clip = cfg.action_clip as f32;
        let mut a = [0.0f32; NUM_JOINTS];
        for j in 0..NUM_JOINTS {
            a[j] = action[j].clamp(-clip, clip);
            self.q_des[j] = cfg.default_joint_pos_rad[j] + cfg.action_scale * a[j] as f64;
        }
        for _ in 0..cfg.decimation {
            self.apply_pd();
            self.data.step();
        }
        if let Some(c) = self.gait_clock {
            // Under the command the step ran with (the one its observation showed).
            self.clock_phase = c.next_phase(self.clock_phase, self.step, self.command_xy());
        }
        self.step += 1;

        let rand_cfg = &self.shared.cfg.randomization;
        if rand_cfg.perturbations.enabled && self.step % self.push_steps == 0 {
            let amp = self
                .rng
                .random_range(0.0..=rand_cfg.perturbations.max_push_mps);
            let dir = self.rng.random_range(0.0..std::f64::consts::TAU);
            self.kick([amp * dir.cos(), amp * dir.sin()]);
        }
        if self.step % self.command_steps == 0 {
            self.resample_command();
        } else {
            self.follow_heading();
        }

        self.step_action_rate = a
            .iter()
            .zip(&self.last_action)
            .map(|(x, y)| ((x - y) as f64).powi(2))
            .sum();
        let w = &self.shared.cfg.rewards;
        let contact =
            (w.feet_air_time != 0.0 || w.gait_contact != 0.0 || w.feet_swing_height != 0.0)
                .then(|| self.feet_touching_ground());
        self.step_swing_height = 0.0;
        if let Some(contact) = contact.filter(|_| w.feet_swing_height != 0.0) {
            let h = self.feet_height_above_terrain();
            let mut rise = [0.0; 2];
            for f in 0..2 {
                if contact[f] {
                    self.feet_stance_height[f] = h[f];
                }
                rise[f] = h[f] - self.feet_stance_height[f];
            }
            self.step_swing_height = rewards::feet_swing_height(
                contact,
                rise,
                w.feet_swing_height_target_m,
                self.command,
            );
        }
        // The phase of the state the step reached, which the next observation's clock shows
        // too (unitree_rl_gym's order); a gated clock (`max_speed_mps`) pays nothing under
        // the commands it is hidden at, as the next observation shows it (0, 0) there.
        let command_xy = self.command_xy();
        self.step_gait_contact = 0.0;
        self.step_gait_reference = 0.0;
        if let Some(phases) = self
            .gait_clock
            .filter(|c| c.shown(command_xy))
            .map(|_| crate::gait_clock::leg_phases(self.clock_phase))
        {
            if let Some(contact) = contact.filter(|_| w.gait_contact != 0.0) {
                self.step_gait_contact =
                    rewards::gait_contact(contact, phases, w.gait_stance_fraction, self.command);
            }
            if w.gait_joint_reference != 0.0 {
                self.step_gait_reference = rewards::gait_joint_reference(
                    &self.data.qpos()[QPOS_JOINTS..QPOS_JOINTS + NUM_JOINTS],
                    &self.shared.cfg.control.default_joint_pos_rad,
                    phases,
                    w.gait_stance_fraction,
                    w.gait_swing_amplitude_rad,
                    self.command,
                );
            }
        }
        if let Some(contact) = contact.filter(|_| w.feet_air_time != 0.0) {
            let dt = self.shared.cfg.control.policy_dt_s();
            let mut first = [false; 2];
            for f in 0..2 {
                self.feet_air_time[f] += dt;
                self.feet_contact_time[f] = if contact[f] {
                    self.feet_contact_time[f] + dt
                } else {
                    0.0
                };
                first[f] = contact[f] && !self.feet_contact[f];
            }
            let w = &self.shared.cfg.rewards;
            self.step_air_time = match w.feet_air_time_rule {
                FeetAirTimeRule::LeggedGym => rewards::feet_air_time(
                    first,
                    self.feet_air_time,
                    w.feet_air_time_target_s,
                    self.command,
                    w.feet_air_time_when_turning,
                ),
                FeetAirTimeRule::PositiveBiped => rewards::feet_air_time_positive_biped(
                    contact,
                    self.feet_air_time,
                    self.feet_contact_time,
                    w.feet_air_time_target_s,
                    self.command,
                    w.feet_air_time_when_turning,
                ),
            };
            for f in 0..2 {
                if contact[f] {
                    self.feet_air_time[f] = 0.0;
                }
            }
            self.feet_contact = contact;
        }
        self.track_velocity();
        let result = self.evaluate();
        self.last_action = a;
        let qvel = self.data.qvel();
        for j in 0..NUM_JOINTS {
            self.last_dof_vel[j] = qvel[QVEL_JOINTS + j];
        }
        result
    }

    /// τ = kp (q_des − q) − kd q̇, clipped to the (scaled) torque limits.
    fn apply_pd(&mut self) {
        let mut tau = [0.0f64; NUM_JOINTS];
        {
            let qpos = self.data.qpos();
            let qvel = self.data.qvel();
            for j in 0..NUM_JOINTS {
                let q = qpos[QPOS_JOINTS + j];
                let qd = qvel[QVEL_JOINTS + j];
                let t = self.kp[j] * (self.q_des[j] - q) - self.kd[j] * qd;
                tau[j] = t.clamp(-self.torque_limit[j], self.torque_limit[j]);
            }
        }
        self.data.ctrl_mut().copy_from_slice(&tau);
    }

    /// Physics only, holding the default pose with the same PD law: the "raw" loop that
    /// `sim bench` compares the full env step against.
    pub fn step_physics_only(&mut self, physics_steps: u32) {
        for _ in 0..physics_steps {
            self.apply_pd();
            self.data.step();
        }
    }

    fn base_quat(&self) -> [f64; 4] {
        let q = self.data.qpos();
        [q[3], q[4], q[5], q[6]]
    }

    /// Base linear (world frame) velocity.
    pub fn base_lin_vel_world(&self) -> [f64; 3] {
        let v = self.data.qvel();
        [v[0], v[1], v[2]]
    }

    /// Base linear and angular velocity in the base frame.
    pub fn base_velocity_local(&self) -> ([f64; 3], [f64; 3]) {
        let r = quat_to_mat(&self.base_quat());
        let v = self.data.qvel();
        (rotate_inverse(&r, &[v[0], v[1], v[2]]), [v[3], v[4], v[5]])
    }

    /// (vx, vy, ω_z) in the base frame, as the tracking terms compare them with the command.
    fn base_velocity_planar(&self) -> [f64; 3] {
        let (lin, ang) = self.base_velocity_local();
        [lin[0], lin[1], ang[2]]
    }

    /// One policy step of the tracking terms' low-pass (exact first-order discretization:
    /// the same time constant whatever the policy rate).
    fn track_velocity(&mut self) {
        let v = self.base_velocity_planar();
        for ((f, v), &a) in self
            .tracked_velocity
            .iter_mut()
            .zip(v)
            .zip(&self.tracking_alpha)
        {
            if a == 1.0 {
                *f = v;
            } else {
                *f += a * (v - *f);
            }
        }
    }

    fn evaluate(&self) -> StepResult {
        let shared = &self.shared;
        let w = &shared.cfg.rewards;
        let quat = self.base_quat();
        let r = quat_to_mat(&quat);
        let tv = self.tracked_velocity;
        let qpos = self.data.qpos();
        let qvel = self.data.qvel();
        let q = &qpos[QPOS_JOINTS..QPOS_JOINTS + NUM_JOINTS];
        let qd = &qvel[QVEL_JOINTS..QVEL_JOINTS + NUM_JOINTS];
        let dt = shared.cfg.control.policy_dt_s();
        let mut acc = [0.0f64; NUM_JOINTS];
        for j in 0..NUM_JOINTS {
            acc[j] = (qd[j] - self.last_dof_vel[j]) / dt;
        }
        let g = rotate_inverse(&r, &[0.0, 0.0, -1.0]);
        let terms = RewardTerms {
            tracking_lin_vel: w.tracking_lin_vel
                * rewards::lin_vel_tracking(
                    w.tracking_kernel,
                    w.tracking_sigma,
                    [self.command[0], self.command[1]],
                    [tv[0], tv[1]],
                ),
            tracking_ang_vel: w.tracking_ang_vel
                * rewards::ang_vel_tracking(
                    w.tracking_kernel,
                    w.yaw_tracking_sigma.unwrap_or(w.tracking_sigma),
                    self.command[2],
                    tv[2],
                ),
            dof_pos_limits: w.dof_pos_limits
                * rewards::dof_pos_limit_violation(
                    q,
                    &shared.layout.joint_ranges,
                    w.soft_dof_pos_limit,
                ),
            dof_vel: w.dof_vel * rewards::squared_norm(qd),
            dof_acc: w.dof_acc * rewards::squared_norm(&acc),
            base_orientation: w.base_orientation * (g[0] * g[0] + g[1] * g[1]),
            action_rate: w.action_rate * self.step_action_rate,
            feet_air_time: w.feet_air_time * self.step_air_time,
            gait_contact: w.gait_contact * self.step_gait_contact,
            gait_joint_reference: w.gait_joint_reference * self.step_gait_reference,
            joint_deviation: rewards::joint_deviation(
                q,
                &shared.cfg.control.default_joint_pos_rad,
                &w.joint_deviation_weights(),
            ),
            feet_swing_height: w.feet_swing_height * self.step_swing_height,
        };
        let mut out = StepResult {
            reward: terms.total() as f32,
            terms: terms.map(|t| t as f32),
            ..StepResult::default()
        };
        out.terminated = self.fell();
        out.timed_out = !out.terminated && self.step >= self.episode_steps;
        out
    }

    /// SPEC §2 terminations: low pelvis, large tilt, base contact with the ground.
    pub fn fell(&self) -> bool {
        let t = &self.shared.cfg.termination;
        let qpos = self.data.qpos();
        let height = qpos[2] - self.terrain_height(qpos[0], qpos[1]);
        if height < t.min_base_height_m * self.params.scale {
            return true;
        }
        let (roll, pitch) = roll_pitch(&self.base_quat());
        if roll.abs() > t.max_roll_pitch_rad || pitch.abs() > t.max_roll_pitch_rad {
            return true;
        }
        t.base_contact && self.base_touches_ground()
    }

    /// Whether each foot (left, right) touches the ground (plane or height field), from
    /// MuJoCo's contacts of the last step.
    pub fn feet_touching_ground(&self) -> [bool; 2] {
        let layout = &self.shared.layout;
        let geom_body = self.data.model().geom_bodyid();
        let mut out = [false; 2];
        for c in self.data.contact() {
            let (g1, g2) = (c.geom[0] as usize, c.geom[1] as usize);
            let other = if g1 == layout.floor_geom {
                g2
            } else if g2 == layout.floor_geom {
                g1
            } else {
                continue;
            };
            let b = geom_body[other] as usize;
            if b == layout.left_foot_body {
                out[0] = true;
            } else if b == layout.right_foot_body {
                out[1] = true;
            }
        }
        out
    }

    fn base_touches_ground(&self) -> bool {
        let layout = &self.shared.layout;
        let geom_body = self.data.model().geom_bodyid();
        self.data.contact().iter().any(|c| {
            let (g1, g2) = (c.geom[0] as usize, c.geom[1] as usize);
            let other = if g1 == layout.floor_geom {
                g2
            } else if g2 == layout.floor_geom {
                g1
            } else {
                return false;
            };
            let b = geom_body[other] as usize;
            b == layout.torso_body || b == layout.pelvis_body
        })
    }

    /// Terrain height (m) at world (x, y); 0 on the plane.
    pub fn terrain_height(&self, x: f64, y: f64) -> f64 {
        self.heightmap.as_ref().map_or(0.0, |m| m.height_at(x, y))
    }

    /// Pelvis height above the terrain under it (m).
    pub fn base_height_above_terrain(&self) -> f64 {
        let q = self.data.qpos();
        q[2] - self.terrain_height(q[0], q[1])
    }

    /// World position of each foot (left, right): the ankle body's origin.
    pub fn feet_position(&self) -> [[f64; 3]; 2] {
        let l = &self.shared.layout;
        let xpos = self.data.xpos();
        [l.left_foot_body, l.right_foot_body].map(|b| xpos[b])
    }

    /// Each foot's (ankle body origin's) height above the terrain under it (left, right).
    pub fn feet_height_above_terrain(&self) -> [f64; 2] {
        let p = self.feet_position();
        let t = self.terrain_under_feet();
        [p[0][2] - t[0], p[1][2] - t[1]]
    }

    /// Terrain height under each foot (left, right), at the ankle body's xy.
    pub fn terrain_under_feet(&self) -> [f64; 2] {
        let l = &self.shared.layout;
        let xpos = self.data.xpos();
        [l.left_foot_body, l.right_foot_body].map(|b| self.terrain_height(xpos[b][0], xpos[b][1]))
    }

    /// Writes the policy (`OBS_DIM`) and privileged (`PRIVILEGED_DIM`) observations.
    pub fn write_observations(&self, obs: &mut [f32], privileged: &mut [f32]) {
        let quat = self.base_quat();
        let r = quat_to_mat(&quat);
        let g = rotate_inverse(&r, &[0.0, 0.0, -1.0]);
        let qpos = self.data.qpos();
        let qvel = self.data.qvel();
        let q0 = &self.shared.cfg.control.default_joint_pos_rad;
        // A plain generic function (not a closure over `dyn Iterator`): this runs for every
        // env at every control step.
        fn put(seg: &mut [f32], v: impl IntoIterator<Item = f64>) {
            seg.iter_mut().zip(v).for_each(|(o, v)| *o = v as f32);
        }
        put(&mut obs[ObsLayout::GRAVITY], g);
        put(
            &mut obs[ObsLayout::JOINT_POS],
            (0..NUM_JOINTS).map(|j| qpos[QPOS_JOINTS + j] - q0[j]),
        );
        put(
            &mut obs[ObsLayout::JOINT_VEL],
            (0..NUM_JOINTS).map(|j| qvel[QVEL_JOINTS + j]),
        );
        put(&mut obs[ObsLayout::COMMAND], self.command);
        put(
            &mut obs[ObsLayout::PREV_ACTION],
            self.last_action.iter().map(|&v| v as f64),
        );
        let (lin, ang) = self.base_velocity_local();
        put(&mut privileged[PrivilegedLayout::BASE_LIN_VEL], lin);
        put(&mut privileged[PrivilegedLayout::BASE_ANG_VEL], ang);
        privileged[PrivilegedLayout::POLICY_OBS].copy_from_slice(&obs[..OBS_DIM]);
    }

    pub fn params(&self) -> &EpisodeParams {
        &self.params
    }
    pub fn episode(&self) -> u64 {
        self.episode
    }
    pub fn step_in_episode(&self) -> u32 {
        self.step
    }
    /// The actor's gait-clock input for the current state (scaled by the clock's
    /// `input_scale`; (0, 0) under a command a gated clock hides at), when the config has a
    /// clock.
    pub fn gait_clock_features(&self) -> Option<[f32; crate::gait_clock::CLOCK_DIM]> {
        self.gait_clock
            .map(|c| c.features(self.clock_phase, self.command_xy()))
    }

    /// The planar command (vx, vy) as the observation carries it (f32), which the gait clock
    /// reads, so the env and a saved policy gate and advance it alike.
    fn command_xy(&self) -> [f32; 2] {
        [self.command[0] as f32, self.command[1] as f32]
    }
    pub fn command(&self) -> [f64; 3] {
        self.command
    }
    pub fn data(&self) -> &MjData<Box<MjModel>> {
        &self.data
    }
    /// Mutable access to the MuJoCo data (ray casts, IK, setting states by hand); the env's
    /// own bookkeeping (command, step counter) is not touched.
    pub fn data_mut(&mut self) -> &mut MjData<Box<MjModel>> {
        &mut self.data
    }
    pub fn shared(&self) -> &Arc<EnvShared> {
        &self.shared
    }
    /// Current joint torque limits (N·m), after the scale.
    pub fn torque_limits(&self) -> &[f64; NUM_JOINTS] {
        &self.torque_limit
    }
    /// Current (kp, kd) per joint, after the PD multiplier and the scale.
    pub fn gains(&self) -> (&[f64; NUM_JOINTS], &[f64; NUM_JOINTS]) {
        (&self.kp, &self.kd)
    }
}

/// The tracking filter's gain per control step `dt` for vx, vy (`tracking_filter_s`) and ω_z
/// (`yaw_tracking_filter_s`, else the same): the exact first-order discretization, 1 for τ = 0.
fn tracking_alpha(w: &crate::config::RewardConfig, dt: f64) -> [f64; 3] {
    let alpha = |tau: f64| match tau {
        0.0 => 1.0,
        tau => 1.0 - (-dt / tau).exp(),
    };
    let tau = w.tracking_filter_s;
    let lin = alpha(tau);
    [lin, lin, alpha(w.yaw_tracking_filter_s.unwrap_or(tau))]
}

/// Checks a flat action buffer's length.
pub(crate) fn check_len(what: &str, got: usize, want: usize) -> Result<()> {
    if got != want {
        return Err(SimError::Usage(format!(
            "{what}: expected {want} values, got {got}"
        )));
    }
    Ok(())
}
