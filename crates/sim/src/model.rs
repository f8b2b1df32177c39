//! Loading the Menagerie Unitree H1 through MjSpec and editing it for our control law:
//! motor actuators without MuJoCo-side clamping (we clip torques ourselves, so gains and
//! limits can be scaled), the body scale k, the ground (plane or height field), visual
//! elements discarded. Also the name → index layout every other module relies on.
use crate::config::{Cone, SimConfig, Solver, TerrainConfig, TerrainContacts};
use crate::error::{Result, SimError};
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_editing::{MjsBody, MjtLimited};
use std::path::{Path, PathBuf};

/// Actuated joints, in the order of qpos[7:26], qvel[6:25] and the action (SPEC §2).
pub const JOINT_NAMES: [&str; 19] = [
    "left_hip_yaw",
    "left_hip_roll",
    "left_hip_pitch",
    "left_knee",
    "left_ankle",
    "right_hip_yaw",
    "right_hip_roll",
    "right_hip_pitch",
    "right_knee",
    "right_ankle",
    "torso",
    "left_shoulder_pitch",
    "left_shoulder_roll",
    "left_shoulder_yaw",
    "left_elbow",
    "right_shoulder_pitch",
    "right_shoulder_roll",
    "right_shoulder_yaw",
    "right_elbow",
];
pub const NUM_JOINTS: usize = 19;
/// qpos index of the first actuated joint (after the 7-dof free joint).
pub const QPOS_JOINTS: usize = 7;
/// qvel index of the first actuated joint (after the 6-dof free joint).
pub const QVEL_JOINTS: usize = 6;

const FLOOR_GEOM: &str = "floor";
const HFIELD_NAME: &str = "terrain";

/// Where the H1 model folder is: `$DRDP_H1_DIR`, else `.deps/unitree_h1` of this checkout.
pub fn default_assets_dir() -> PathBuf {
    if let Ok(dir) = std::env::var("DRDP_H1_DIR") {
        return PathBuf::from(dir);
    }
    let deps = std::env::var("DRDP_DEPS_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|_| PathBuf::from(env!("DRDP_DEPS_DIR_BUILD")));
    deps.join("unitree_h1")
}

fn check_assets(dir: &Path) -> Result<PathBuf> {
    let scene = dir.join("scene.xml");
    if !scene.is_file() || !dir.join("h1.xml").is_file() {
        return Err(SimError::MissingAssets {
            path: dir.to_path_buf(),
            hint: "run `make deps` (python3 scripts/deps.py) or set DRDP_H1_DIR to Menagerie's \
                   unitree_h1 folder"
                .into(),
        });
    }
    Ok(scene)
}

/// Indices into the compiled model, identical for every scale and ground variant.
#[derive(Debug, Clone)]
pub struct H1Layout {
    pub pelvis_body: usize,
    pub torso_body: usize,
    pub left_foot_body: usize,
    pub right_foot_body: usize,
    pub left_hand_body: usize,
    pub right_hand_body: usize,
    /// The ground geom (plane or height field).
    pub floor_geom: usize,
    /// Collision geoms of the feet (capsules), for ground placement and contacts.
    pub foot_geoms: Vec<usize>,
    /// Torque limits of the unscaled robot (N·m): Menagerie's ctrlrange, joint order.
    pub torque_limits: [f64; NUM_JOINTS],
    /// Joint ranges (rad), joint order.
    pub joint_ranges: [[f64; 2]; NUM_JOINTS],
    pub nq: usize,
    pub nv: usize,
    pub nu: usize,
}

/// A compiled H1 for one body scale.
pub struct H1Model {
    pub model: MjModel,
    pub scale: f64,
}

/// The ground variant compiled into the model.
#[derive(Debug, Clone, PartialEq)]
pub enum Ground {
    /// MuJoCo's infinite plane (cheapest contacts).
    Plane,
    /// A square height field matching the terrain config.
    HeightField {
        points: usize,
        half_extent_m: f64,
        max_height_m: f64,
    },
}

impl Ground {
    pub fn for_config(cfg: &SimConfig) -> Ground {
        if cfg.randomization.terrain.enabled {
            Ground::height_field(&cfg.randomization.terrain)
        } else {
            Ground::Plane
        }
    }
    pub fn height_field(t: &TerrainConfig) -> Ground {
        Ground::HeightField {
            points: t.grid_points(),
            half_extent_m: t.half_extent_m(),
            max_height_m: t.max_height_m,
        }
    }
}

fn model_err(e: impl std::fmt::Display) -> SimError {
    SimError::Model(e.to_string())
}

/// Builds the H1 model: motors, scale `k`, chosen ground, solver options, no visuals.
pub fn build_model(assets: &Path, scale: f64, ground: &Ground, cfg: &SimConfig) -> Result<H1Model> {
    build(assets, scale, ground, cfg, false)
}

/// As `build_model`, keeping the visual meshes and materials: the model `view` renders (the
/// physics never runs on it; it only mirrors qpos).
pub fn build_view_model(
    assets: &Path,
    scale: f64,
    ground: &Ground,
    cfg: &SimConfig,
) -> Result<H1Model> {
    build(assets, scale, ground, cfg, true)
}

fn build(
    assets: &Path,
    scale: f64,
    ground: &Ground,
    cfg: &SimConfig,
    visual: bool,
) -> Result<H1Model> {
    let scene = check_assets(assets)?;
    let mut spec = MjSpec::from_xml(&scene).map_err(model_err)?;

    {
        let opt = spec.option_mut();
        opt.timestep = cfg.control.physics_dt_s;
        opt.iterations = cfg.physics.solver_iterations as i32;
        opt.ls_iterations = cfg.physics.ls_iterations as i32;
        if !cfg.physics.euler_damping {
            opt.disableflags |= MjtDisableBit::mjDSBL_EULERDAMP as i32;
        }
        if !cfg.physics.native_ccd {
            opt.disableflags |= MjtDisableBit::mjDSBL_NATIVECCD as i32;
        }
        if cfg.physics.ccd_iterations > 0 {
            opt.ccd_iterations = cfg.physics.ccd_iterations as i32;
        }
        opt.solver = match cfg.physics.solver {
            Solver::Newton => MjtSolver::mjSOL_NEWTON,
            Solver::Cg => MjtSolver::mjSOL_CG,
            Solver::Pgs => MjtSolver::mjSOL_PGS,
        } as i32;
        opt.cone = match cfg.physics.cone {
            Cone::Pyramidal => MjtCone::mjCONE_PYRAMIDAL,
            Cone::Elliptic => MjtCone::mjCONE_ELLIPTIC,
        } as i32;
        opt.tolerance = cfg.physics.solver_tolerance;
    }
    if !cfg.physics.self_collisions {
        // contype 0, conaffinity 1: a robot geom still meets the ground (contype 1) but no
        // other robot geom; MuJoCo prunes those body pairs before the narrow phase.
        for_each_robot_body(&mut spec, &mut |body| {
            for geom in body.geom_iter_mut(false) {
                if geom.contype() != 0 || geom.conaffinity() != 0 {
                    geom.set_contype(0);
                    geom.set_conaffinity(1);
                }
            }
        });
    }

    let terrain = cfg.physics.terrain_contacts;
    if matches!(ground, Ground::HeightField { .. }) && terrain != TerrainContacts::All {
        // The ground is contype 1 / conaffinity 1. A geom kept off the terrain moves to bit
        // 2 (contype 2, conaffinity 2: no pair with the ground), the others take both bits
        // (3 / 3), so robot–robot pairs keep colliding exactly as before. Without self
        // collisions (contype 0 / conaffinity 1 from above) a kept-off geom collides with
        // nothing.
        let self_collide = cfg.physics.self_collisions;
        for_each_robot_body(&mut spec, &mut |body| {
            let touches = terrain.touches_terrain(body.name());
            for geom in body.geom_iter_mut(false) {
                if geom.contype() == 0 && geom.conaffinity() == 0 {
                    continue; // visual only
                }
                let (contype, conaffinity) = match (touches, self_collide) {
                    (true, true) => (3, 3),
                    (false, true) => (2, 2),
                    (true, false) => (0, 1),
                    (false, false) => (0, 0),
                };
                geom.set_contype(contype);
                geom.set_conaffinity(conaffinity);
            }
        });
    }

    // Motors with unit gain and no MuJoCo-side clamp: τ comes from our PD law, clipped by us.
    for act in spec.actuator_iter_mut() {
        act.set_gaintype(MjtGain::mjGAIN_FIXED);
        act.set_biastype(MjtBias::mjBIAS_NONE);
        act.set_dyntype(MjtDyn::mjDYN_NONE);
        let g = act.gainprm_mut();
        g.iter_mut().for_each(|v| *v = 0.0);
        g[0] = 1.0;
        act.biasprm_mut().iter_mut().for_each(|v| *v = 0.0);
        act.set_ctrllimited(MjtLimited::mjLIMITED_FALSE);
        act.set_forcelimited(MjtLimited::mjLIMITED_FALSE);
    }

    if scale != 1.0 {
        scale_spec(&mut spec, scale);
    }

    if let Ground::HeightField {
        points,
        half_extent_m,
        max_height_m,
    } = ground
    {
        let n = *points as i32;
        let mut data = vec![0.5f32; points * points];
        // Keep the compiler's normalisation well defined; the data is rewritten at reset.
        data[0] = 0.0;
        data[1] = 1.0;
        spec.add_hfield()
            .with_name(HFIELD_NAME)
            .with_nrow(n)
            .with_ncol(n)
            .with_size([*half_extent_m, *half_extent_m, 2.0 * max_height_m, 0.1])
            .set_userdata(&data);
        let floor = spec
            .geom_mut(FLOOR_GEOM)
            .ok_or_else(|| model_err("scene has no floor geom"))?;
        floor.set_type(MjtGeomBase::mjGEOM_HFIELD);
        floor.set_hfieldname(HFIELD_NAME);
        // Data 0.5 is height 0: the field spans [−max_height, +max_height].
        *floor.pos_mut() = [0.0, 0.0, -max_height_m];
    }

    if !visual {
        spec.discard_visual().map_err(model_err)?;
    }
    let model = spec.compile().map_err(model_err)?;
    Ok(H1Model { model, scale })
}

/// Lengths ×k, masses ×k³, inertias ×k⁵ (and armature, a rotor inertia, ×k⁵), for every
/// body below the world; the ground (a world geom) is left alone.
fn scale_spec(spec: &mut MjSpec, k: f64) {
    for_each_robot_body(spec, &mut |body| scale_body(body, k));
}

/// `f` on every body below the world (the robot), parents before children; the world's own
/// geoms (the ground) are not visited.
fn for_each_robot_body(spec: &mut MjSpec, f: &mut dyn FnMut(&mut MjsBody)) {
    fn walk(body: &mut MjsBody, f: &mut dyn FnMut(&mut MjsBody)) {
        f(body);
        for child in body.body_iter_mut() {
            walk(child, f);
        }
    }
    for body in spec.world_body_mut().body_iter_mut() {
        walk(body, f);
    }
}

fn scale_body(body: &mut MjsBody, k: f64) {
    let k3 = k * k * k;
    let k5 = k3 * k * k;
    let scale3 = |v: &mut [f64; 3]| v.iter_mut().for_each(|x| *x *= k);
    scale3(body.pos_mut());
    scale3(body.ipos_mut());
    body.set_mass(body.mass() * k3);
    body.inertia_mut().iter_mut().for_each(|x| *x *= k5);
    body.fullinertia_mut().iter_mut().for_each(|x| *x *= k5);
    for geom in body.geom_iter_mut(false) {
        scale3(geom.pos_mut());
        scale3(geom.size_mut());
        // An unset fromto is NaN and stays NaN.
        geom.fromto_mut().iter_mut().for_each(|x| *x *= k);
    }
    for joint in body.joint_iter_mut(false) {
        scale3(joint.pos_mut());
        joint.set_armature(joint.armature() * k5);
    }
    for site in body.site_iter_mut(false) {
        scale3(site.pos_mut());
        scale3(site.size_mut());
    }
}

impl H1Layout {
    pub fn from_model(model: &MjModel) -> Result<H1Layout> {
        let body = |name: &str| {
            model
                .name_to_id(MjtObjBase::mjOBJ_BODY, name)
                .ok_or_else(|| model_err(format!("H1 model has no body `{name}`")))
        };
        let f = model.ffi();
        let (nq, nv, nu) = (f.nq as usize, f.nv as usize, f.nu as usize);
        if nu != NUM_JOINTS || nq != QPOS_JOINTS + NUM_JOINTS || nv != QVEL_JOINTS + NUM_JOINTS {
            return Err(model_err(format!(
                "expected the 19-joint H1 (nq 26, nv 25, nu 19), got nq {nq}, nv {nv}, nu {nu}"
            )));
        }
        let jnt_qposadr = model.jnt_qposadr();
        let jnt_dofadr = model.jnt_dofadr();
        let jnt_range = model.jnt_range();
        let trnid = model.actuator_trnid();
        let mut joint_ranges = [[0.0; 2]; NUM_JOINTS];
        // Menagerie's ctrlrange stays in the compiled model although MuJoCo no longer clamps
        // with it (we clip, scaled by k⁴), and the editor does not scale actuators.
        let ctrlrange = model.actuator_ctrlrange();
        let mut torque_limits = [0.0; NUM_JOINTS];
        for (i, name) in JOINT_NAMES.iter().enumerate() {
            let j = model
                .name_to_id(MjtObjBase::mjOBJ_JOINT, name)
                .ok_or_else(|| model_err(format!("H1 model has no joint `{name}`")))?;
            if jnt_qposadr[j] as usize != QPOS_JOINTS + i
                || jnt_dofadr[j] as usize != QVEL_JOINTS + i
            {
                return Err(model_err(format!(
                    "joint `{name}` is not at position {i} of SPEC §2"
                )));
            }
            if trnid[i][0] as usize != j {
                return Err(model_err(format!(
                    "actuator {i} does not drive joint `{name}`"
                )));
            }
            joint_ranges[i] = jnt_range[j];
            torque_limits[i] = ctrlrange[i][1];
        }
        let floor_geom = model
            .name_to_id(MjtObjBase::mjOBJ_GEOM, FLOOR_GEOM)
            .ok_or_else(|| model_err("model has no floor geom"))?;
        let left_foot_body = body("left_ankle_link")?;
        let right_foot_body = body("right_ankle_link")?;
        let geom_body = model.geom_bodyid();
        let foot_geoms = (0..f.ngeom as usize)
            .filter(|&g| {
                let b = geom_body[g] as usize;
                b == left_foot_body || b == right_foot_body
            })
            .collect();
        Ok(H1Layout {
            pelvis_body: body("pelvis")?,
            torso_body: body("torso_link")?,
            left_foot_body,
            right_foot_body,
            left_hand_body: body("left_elbow_link")?,
            right_hand_body: body("right_elbow_link")?,
            floor_geom,
            foot_geoms,
            torque_limits,
            joint_ranges,
            nq,
            nv,
            nu,
        })
    }
}

/// Reads the actuator ctrlrange of the unedited Menagerie model (for checks and `sim info`).
pub fn menagerie_ctrlrange(assets: &Path) -> Result<Vec<[f64; 2]>> {
    let scene = check_assets(assets)?;
    let model = MjModel::from_xml(&scene).map_err(model_err)?;
    Ok(model.actuator_ctrlrange().to_vec())
}

/// Sum of body masses (kg).
pub fn total_mass(model: &MjModel) -> f64 {
    model.body_mass().iter().sum()
}
