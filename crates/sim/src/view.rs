//! Offscreen pictures of an env (MuJoCo's renderer on EGL; Mesa's llvmpipe works headless):
//! a visual copy of the H1 model mirrors the env's state — joint positions, the episode's
//! height field — and is drawn from a camera that tracks the pelvis, with an arrow at each
//! kick. Shadows and reflections are off: they cost ~5× on a software rasterizer.
use crate::env::{EnvShared, H1Env};
use crate::error::{Result, SimError};
use crate::model::build_view_model;
use mujoco_rs::prelude::*;
use mujoco_rs::renderer::MjRenderer;
use std::path::Path;

pub struct View {
    data: MjData<Box<MjModel>>,
    renderer: MjRenderer,
    pub width: usize,
    pub height: usize,
    scale: f64,
    /// MuJoCo's mouse perturbation (a selected body dragged by a spring), computed on the
    /// visual copy and handed to the env as `xfrc_applied` (`View::apply_perturbation`).
    pert: MjvPerturb,
}

fn err(e: impl std::fmt::Display) -> SimError {
    SimError::Model(format!("rendering: {e}"))
}

/// Camera and lighting choices.
#[derive(Debug, Clone, Copy)]
pub struct ViewOptions {
    pub width: usize,
    pub height: usize,
    pub shadows: bool,
    /// 4× multisampling (MuJoCo's default): smooth edges at about half the frame rate on a
    /// software rasterizer (`drdp play` turns it off: 21 instead of 10 frames/s at 960×600).
    pub antialias: bool,
    /// Camera distance (m), azimuth and elevation (degrees).
    pub distance: f64,
    pub azimuth: f64,
    pub elevation: f64,
}

impl Default for ViewOptions {
    fn default() -> Self {
        ViewOptions {
            width: 640,
            height: 480,
            shadows: false,
            antialias: true,
            distance: 3.2,
            azimuth: 120.0,
            elevation: -15.0,
        }
    }
}

impl View {
    /// A view of `env`'s robot (its body scale and ground). Fails with a clear message when no
    /// OpenGL/EGL context can be made (e.g. no Mesa libEGL).
    pub fn new(shared: &EnvShared, env: &H1Env, assets: &Path, opts: ViewOptions) -> Result<View> {
        let scale = env.params().scale;
        let mut m = build_view_model(assets, scale, &shared.ground, &shared.cfg)?.model;
        // SAFETY: only visual settings change; no sizes or addresses.
        unsafe {
            let f = m.ffi_mut();
            if !opts.shadows {
                f.vis.quality.shadowsize = 0;
                for i in 0..f.nlight as usize {
                    *f.light_castshadow.add(i) = false;
                }
            }
            for i in 0..f.nmat as usize {
                *f.mat_reflectance.add(i) = 0.0;
            }
            // A brighter headlight: Menagerie's H1 is dark grey on a dark checker floor.
            f.vis.headlight.ambient = [0.45, 0.45, 0.45];
            f.vis.headlight.diffuse = [0.7, 0.7, 0.7];
            if !opts.antialias {
                f.vis.quality.offsamples = 0;
            }
            f.vis.global.offwidth = f.vis.global.offwidth.max(opts.width as i32);
            f.vis.global.offheight = f.vis.global.offheight.max(opts.height as i32);
        }
        let pelvis = shared.layout.pelvis_body;
        let renderer = MjRenderer::builder()
            .width(opts.width as u32)
            .height(opts.height as u32)
            .num_visual_user_geom(8)
            .build(&m)
            .map_err(|e| {
                err(format!(
                    "{e} (headless rendering needs EGL, e.g. Debian's libegl1 + libgl1-mesa-dri)"
                ))
            })?;
        let mut view = View {
            data: MjData::new(Box::new(m)),
            renderer,
            width: opts.width,
            height: opts.height,
            scale,
            pert: MjvPerturb::default(),
        };
        let cam = view.renderer.camera_mut();
        *cam = MjvCamera::new_tracking(pelvis);
        cam.distance = opts.distance * scale;
        cam.azimuth = opts.azimuth;
        cam.elevation = opts.elevation;
        Ok(view)
    }

    /// Body scale the view was built for (a new episode with another scale needs a new view).
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// Draws the env's current state; `kick`: a kick to show this frame (world-frame Δv, m/s).
    /// Returns the RGB image, row-major from the top, `width × height × 3` bytes.
    pub fn render(&mut self, env: &H1Env, kick: Option<[f64; 2]>) -> Result<&[u8]> {
        {
            let src = env.data();
            let nq = src.qpos().len();
            self.data.qpos_mut()[..nq].copy_from_slice(src.qpos());
            let hf = src.model().hfield_data();
            if !hf.is_empty() {
                // SAFETY: same ground config → same height-field size; values only.
                let dst = unsafe { self.data.model_mut() }.hfield_data_mut();
                if dst.len() == hf.len() && dst != hf {
                    dst.copy_from_slice(hf);
                    // The GPU copy of the height field must follow.
                    self.renderer
                        .update_hfields_from(self.data.model())
                        .map_err(err)?;
                }
            }
        }
        // Full forward pass: the tracking camera looks at the subtree centre of mass.
        self.data.forward();
        self.renderer.sync_data(&mut self.data).map_err(err)?;
        let us = self.renderer.user_scene_mut();
        us.clear_geom();
        if self.pert.active != 0 && self.pert.select > 0 {
            // The spring of a mouse drag: from the grabbed point to where the mouse holds it.
            let b = self.pert.select as usize;
            let (xpos, xmat) = (self.data.xpos()[b], self.data.xmat()[b]);
            let l = self.pert.localpos;
            let mut from = xpos;
            for (r, f) in from.iter_mut().enumerate() {
                *f += xmat[3 * r] * l[0] + xmat[3 * r + 1] * l[1] + xmat[3 * r + 2] * l[2];
            }
            // SAFETY: the user scene was built with room for 8 geoms; at most two are made.
            let g = unsafe {
                us.create_geom(
                    MjtGeom::mjGEOM_CAPSULE,
                    None,
                    None,
                    None,
                    Some([0.3, 0.8, 1.0, 1.0]),
                )
            };
            g.connect(0.015, from, self.pert.refpos);
        }
        if let Some(dv) = kick {
            let q = self.data.qpos();
            let from = [q[0] - dv[0] * 0.8, q[1] - dv[1] * 0.8, q[2] + 0.2];
            let to = [q[0], q[1], q[2] + 0.2];
            // SAFETY: the user scene was built with room for 8 geoms; at most two are made.
            let g = unsafe {
                us.create_geom(
                    MjtGeom::mjGEOM_ARROW,
                    None,
                    None,
                    None,
                    Some([1.0, 0.15, 0.1, 1.0]),
                )
            };
            g.connect(0.03, from, to);
        }
        self.renderer.render().map_err(err)?;
        self.renderer
            .rgb_flat()
            .ok_or_else(|| err("RGB rendering is off"))
    }
}

/// What a mouse drag does (MuJoCo's viewer conventions: left rotates, right moves; with Ctrl
/// on a selected body, left twists it and right pulls it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Drag {
    Rotate,
    Move,
    Zoom,
}

impl View {
    /// The camera (e.g. to carry it over to the view of a new body scale).
    pub fn camera(&self) -> MjvCamera {
        self.renderer.camera().clone()
    }

    pub fn set_camera(&mut self, camera: MjvCamera) {
        self.renderer.set_camera(camera);
    }

    /// Selects the body under the pixel (x, y from the top left, in render pixels); `None`
    /// (and no selection) when the ray hits only the ground or nothing.
    pub fn select(&mut self, x: f64, y: f64) -> Option<usize> {
        let (w, h) = (self.width as f64, self.height as f64);
        let sel = self.renderer.scene().find_selection(
            &mut self.data,
            self.renderer.opts(),
            w / h,
            x / w,
            1.0 - y / h,
        );
        // Body 0 is the world (the ground): not something to drag.
        match sel.body_id.filter(|&b| b > 0) {
            Some(b) => {
                self.pert.select = b as i32;
                self.pert.flexselect = -1;
                self.pert.skinselect = -1;
                self.pert.active = 0;
                self.pert.update_local_pos(&sel.point, &self.data);
                Some(b)
            }
            None => {
                self.pert.select = -1;
                self.pert.active = 0;
                None
            }
        }
    }

    /// The selected body's name, if one is selected.
    pub fn selected(&self) -> Option<String> {
        (self.pert.select > 0).then(|| {
            let b = self.pert.select as usize;
            self.data
                .model()
                .id_to_name(MjtObjBase::mjOBJ_BODY, b)
                .map_or_else(|| format!("body {b}"), str::to_string)
        })
    }

    /// Starts pulling (`translate`) or twisting the selected body; false when none is selected
    /// or no frame has been drawn yet (the scene's cameras must exist).
    pub fn start_perturbation(&mut self, translate: bool) -> bool {
        if self.pert.select <= 0 || self.renderer.scene().ffi().camera[0].frustum_near == 0.0 {
            return false;
        }
        let kind = if translate {
            MjtPertBit::mjPERT_TRANSLATE
        } else {
            MjtPertBit::mjPERT_ROTATE
        };
        self.pert.start(kind, &mut self.data, self.renderer.scene());
        true
    }

    pub fn stop_perturbation(&mut self) {
        self.pert.active = 0;
    }

    pub fn perturbing(&self) -> bool {
        self.pert.active != 0
    }

    /// A mouse drag by (dx, dy) pixels: moves the perturbation's target while one is active,
    /// the camera otherwise. `horizontal`: Shift held (the horizontal-plane variants).
    pub fn drag(&mut self, drag: Drag, dx: f64, dy: f64, horizontal: bool) {
        let h = self.height as f64;
        let (dx, dy) = (dx / h, dy / h);
        let action = match (drag, horizontal) {
            (Drag::Rotate, false) => MjtMouse::mjMOUSE_ROTATE_V,
            (Drag::Rotate, true) => MjtMouse::mjMOUSE_ROTATE_H,
            (Drag::Move, false) => MjtMouse::mjMOUSE_MOVE_V,
            (Drag::Move, true) => MjtMouse::mjMOUSE_MOVE_H,
            (Drag::Zoom, _) => MjtMouse::mjMOUSE_ZOOM,
        };
        if self.pert.active != 0 {
            // A translate perturbation follows the mouse in a plane; a rotate one turns.
            let action = if self.pert.active == MjtPertBit::mjPERT_TRANSLATE as i32 {
                if horizontal {
                    MjtMouse::mjMOUSE_MOVE_H
                } else {
                    MjtMouse::mjMOUSE_MOVE_V
                }
            } else {
                action
            };
            self.pert
                .move_(&self.data, action, dx, dy, self.renderer.scene());
        } else {
            let m = self.data.model();
            self.renderer.camera_mut().move_(action, m, dx, dy);
        }
    }

    /// Scroll: zoom the camera.
    pub fn zoom(&mut self, amount: f64) {
        let m = self.data.model();
        self.renderer
            .camera_mut()
            .move_(MjtMouse::mjMOUSE_ZOOM, m, 0.0, -0.05 * amount);
    }

    /// Writes the active perturbation's spring force into `env`'s `xfrc_applied` (zero when
    /// none is active): call after `render`, whose pose it uses. The bodies of the visual copy
    /// and of the env's model are the same, in the same order.
    pub fn apply_perturbation(&mut self, env: &mut H1Env) {
        self.pert.apply(&mut self.data);
        let src = self.data.xfrc_applied();
        let dst = env.data_mut().xfrc_applied_mut();
        let n = src.len().min(dst.len());
        dst[..n].copy_from_slice(&src[..n]);
    }
}
