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
        if let Some(dv) = kick {
            let q = self.data.qpos();
            let from = [q[0] - dv[0] * 0.8, q[1] - dv[1] * 0.8, q[2] + 0.2];
            let to = [q[0], q[1], q[2] + 0.2];
            // SAFETY: the user scene was built with room for 8 geoms; this is the only one.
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
