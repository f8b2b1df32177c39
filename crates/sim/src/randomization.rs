//! Per-episode sampling of the five randomization families (SPEC §4) and applying the
//! sampled dynamics to a model copy. The sampled values are kept in `EpisodeParams` so the
//! dataset can store them; a family that is off samples nothing and is `None`.
use crate::config::{DynamicsConfig, RandomizationConfig, Range};
use crate::model::{H1Layout, NUM_JOINTS, QVEL_JOINTS};
use crate::terrain::TerrainParams;
use mujoco_rs::prelude::*;
use rand::Rng;
use serde::{Deserialize, Serialize};

fn uniform(rng: &mut impl Rng, r: &Range) -> f64 {
    if r.max > r.min {
        rng.random_range(r.min..=r.max)
    } else {
        r.min
    }
}

/// Sampled physical parameters of one episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DynamicsParams {
    pub friction_mult: f64,
    pub added_base_mass_kg: f64,
    /// Per body, indexed by MuJoCo body id (world = index 0, always 1).
    pub link_mass_mult: Vec<f64>,
    pub kp_mult: f64,
    pub kd_mult: f64,
    pub com_displacement_m: [f64; 3],
    pub joint_friction: f64,
    pub joint_damping: f64,
}

impl DynamicsParams {
    pub fn sample(cfg: &DynamicsConfig, nbody: usize, rng: &mut impl Rng) -> DynamicsParams {
        DynamicsParams {
            friction_mult: uniform(rng, &cfg.friction),
            added_base_mass_kg: uniform(rng, &cfg.added_base_mass_kg),
            link_mass_mult: (0..nbody)
                .map(|b| {
                    if b == 0 {
                        1.0
                    } else {
                        uniform(rng, &cfg.link_mass_mult)
                    }
                })
                .collect(),
            kp_mult: uniform(rng, &cfg.pd_gain_mult),
            kd_mult: uniform(rng, &cfg.pd_gain_mult),
            com_displacement_m: [
                uniform(rng, &cfg.com_displacement_m),
                uniform(rng, &cfg.com_displacement_m),
                uniform(rng, &cfg.com_displacement_m),
            ],
            joint_friction: uniform(rng, &cfg.joint_friction),
            joint_damping: uniform(rng, &cfg.joint_damping),
        }
    }

    /// Applies to a fresh copy of the nominal model of scale `k`. Joint friction and damping
    /// are torques, so they scale by k⁴ like the gains.
    pub fn apply(&self, model: &mut MjModel, layout: &H1Layout, k: f64) {
        for f in model.geom_friction_mut() {
            f[0] *= self.friction_mult;
        }
        {
            let masses = model.body_mass_mut();
            for (m, mult) in masses.iter_mut().zip(&self.link_mass_mult) {
                *m *= mult;
            }
        }
        {
            let inertia = model.body_inertia_mut();
            for (i, mult) in inertia.iter_mut().zip(&self.link_mass_mult) {
                i.iter_mut().for_each(|v| *v *= mult);
            }
        }
        let pelvis = layout.pelvis_body;
        {
            let m = &mut model.body_mass_mut()[pelvis];
            *m = (*m + self.added_base_mass_kg * k.powi(3)).max(0.1);
        }
        {
            let ipos = &mut model.body_ipos_mut()[pelvis];
            for a in 0..3 {
                ipos[a] += self.com_displacement_m[a] * k;
            }
        }
        let k4 = k.powi(4);
        let joints = QVEL_JOINTS..QVEL_JOINTS + NUM_JOINTS;
        for d in &mut model.dof_frictionloss_mut()[joints.clone()] {
            *d = self.joint_friction * k4;
        }
        for d in &mut model.dof_damping_mut()[joints] {
            *d = self.joint_damping * k4;
        }
    }
}

/// The kick schedule of the episode; kicks themselves are drawn when they happen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PerturbationParams {
    pub interval_s: f64,
    pub max_push_mps: f64,
}

/// How the episode started.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InitStateParams {
    /// Which reference frame the start came from (`default-pose` without a clip library).
    pub source: String,
    pub frame: usize,
    /// Whether the p = noise_prob joint noise was added.
    pub noise_added: bool,
}

/// One kick as it happened: policy step and velocity change (world frame, m/s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Kick {
    pub step: u32,
    pub delta_vel_mps: [f64; 2],
}

/// Everything sampled for one episode. `None` marks a family that is off.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeParams {
    pub episode: u64,
    /// Body scale k (1 when the family is off).
    pub scale: f64,
    pub spawn_yaw_rad: f64,
    pub dynamics: Option<DynamicsParams>,
    pub perturbations: Option<PerturbationParams>,
    pub terrain: Option<TerrainParams>,
    pub init_state: Option<InitStateParams>,
    /// Kicks applied so far in this episode.
    pub kicks: Vec<Kick>,
}

impl EpisodeParams {
    /// Samples every enabled family except the initial state (drawn by the env, which knows
    /// the reference source).
    pub fn sample(
        cfg: &RandomizationConfig,
        episode: u64,
        spawn_yaw: &Range,
        nbody: usize,
        rng: &mut impl Rng,
    ) -> EpisodeParams {
        let scale = if cfg.scale.enabled {
            cfg.scale.values[rng.random_range(0..cfg.scale.values.len())]
        } else {
            1.0
        };
        EpisodeParams {
            episode,
            scale,
            spawn_yaw_rad: uniform(rng, spawn_yaw),
            dynamics: cfg
                .dynamics
                .enabled
                .then(|| DynamicsParams::sample(&cfg.dynamics, nbody, rng)),
            perturbations: cfg.perturbations.enabled.then(|| PerturbationParams {
                interval_s: cfg.perturbations.interval_s,
                max_push_mps: cfg.perturbations.max_push_mps,
            }),
            terrain: cfg
                .terrain
                .enabled
                .then(|| TerrainParams::sample(&cfg.terrain, rng)),
            init_state: None,
            kicks: Vec::new(),
        }
    }
}
