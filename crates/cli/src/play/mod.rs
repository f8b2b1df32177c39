//! `drdp play`: a live window on a policy walking the H1 at real time, steered from the
//! keyboard (W/S, A/D, Q/E, space), pushed (P), reset (R), switched between loaded policies
//! mid-episode (Tab). The mouse works as in MuJoCo's viewer: drag to turn (left), pan (right)
//! or zoom (middle, wheel) the camera; double-click a body to select it, then Ctrl + right
//! drag pulls it (Ctrl + left twists it).
//!
//! Why not mujoco-rs's own viewer: in 7.0 it offers no way to set its camera (the robot
//! walks out of view in seconds) and binds E, F1, Backspace and more to its own toggles. The
//! window here shows frames from the offscreen renderer `drdp render` uses (same camera, same
//! visual model); MuJoCo's own selection and perturbation functions drive the mouse.
mod controls;
mod window;

use crate::render_cmd::{load_policy, overlay, overlay_at};
use anyhow::{bail, Context, Result};
use clap::Args;
use controls::{Action, Steering, KEYS};
use drdp_sim::view::{Drag, View, ViewOptions};
use drdp_sim::{
    default_assets_dir, BatchPolicy, EnvShared, H1Env, ACTION_DIM, OBS_DIM, PRIVILEGED_DIM,
};
use plotters::style::RGBColor;
use rand::{Rng, SeedableRng};
use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;
use window::FrameWindow;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::keyboard::{KeyCode, ModifiersState, PhysicalKey};

#[derive(Args)]
pub struct PlayArgs {
    /// expert:DIR, dp:DIR or zero; repeat to load several and switch with Tab.
    #[arg(long, required = true)]
    policy: Vec<String>,
    /// flat or randomized (its terrain, dynamics, body scale and pushes, new each reset).
    #[arg(long, default_value = "flat")]
    target: String,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// DDIM steps of diffusion policies.
    #[arg(long, default_value_t = 10)]
    ddim_steps: usize,
    /// Rendered picture size (the window scales it when resized).
    #[arg(long, default_value_t = 960)]
    width: usize,
    #[arg(long, default_value_t = 600)]
    height: usize,
    /// 4× multisampled edges: smoother, about half the frame rate on a software rasterizer.
    #[arg(long)]
    antialias: bool,
    /// Quit after this many seconds (scripted sessions, tests).
    #[arg(long)]
    seconds: Option<f64>,
    /// Folder for F12 screenshots (play-0001.png, …).
    #[arg(long, default_value = ".")]
    screenshots: PathBuf,
    /// Write one JSON line every 0.1 s of simulated time (time, policy, command, measured
    /// velocity, base position and heading, falls, keys pressed since the line before): what a script or
    /// a test reads back.
    #[arg(long)]
    trace: Option<PathBuf>,
}

/// How long a fallen robot lies before the episode restarts (s).
const FALL_PAUSE_S: f64 = 1.0;
/// A frame may run at most this many control steps to catch up; beyond, the session slows
/// down rather than stalls (the overlay shows the real-time factor).
const MAX_STEPS_PER_FRAME: u32 = 10;
/// Two left presses closer than this select the body under the cursor.
const DOUBLE_CLICK_S: f64 = 0.35;

struct Loaded {
    name: String,
    policy: Box<dyn BatchPolicy>,
}

/// The mouse as the camera and perturbation code needs it.
#[derive(Default)]
struct Mouse {
    x: f64,
    y: f64,
    left: bool,
    right: bool,
    middle: bool,
    mods: ModifiersState,
    last_left_press: Option<Instant>,
}

fn action_of(key: KeyCode) -> Option<Action> {
    Some(match key {
        KeyCode::KeyW | KeyCode::ArrowUp => Action::Faster,
        KeyCode::KeyS | KeyCode::ArrowDown => Action::Slower,
        KeyCode::KeyA => Action::Left,
        KeyCode::KeyD => Action::Right,
        KeyCode::KeyQ | KeyCode::ArrowLeft => Action::TurnLeft,
        KeyCode::KeyE | KeyCode::ArrowRight => Action::TurnRight,
        KeyCode::Space => Action::Stop,
        KeyCode::KeyP => Action::Push,
        KeyCode::KeyR => Action::Reset,
        KeyCode::Tab => Action::SwitchPolicy,
        KeyCode::F1 => Action::Help,
        KeyCode::F12 => Action::Screenshot,
        KeyCode::Escape => Action::Quit,
        _ => return None,
    })
}

/// "W", "Tab", "F12", "Space": the key as a person names it (the trace's `keys`).
fn key_name(code: KeyCode) -> String {
    let s = format!("{code:?}");
    s.strip_prefix("Key").unwrap_or(&s).to_string()
}

/// One line, naming what is missing, when no window can be opened at all.
fn check_display() -> Result<()> {
    let set = |v: &str| std::env::var_os(v).is_some_and(|s| !s.is_empty());
    if !set("DISPLAY") && !set("WAYLAND_DISPLAY") {
        bail!(
            "drdp play needs a display and DISPLAY is not set: run it on a desktop, over `ssh -X`, \
             or under Xvfb (`xvfb-run -s '-screen 0 1280x800x24' drdp play …`); `drdp render` makes a video headless"
        );
    }
    Ok(())
}

pub fn run(a: PlayArgs) -> Result<()> {
    anyhow::ensure!(
        a.width >= 64 && a.height >= 64,
        "--width/--height: at least 64 pixels"
    );
    if let Some(s) = a.seconds {
        anyhow::ensure!(s > 0.0, "--seconds must be > 0");
    }
    let target = drdp_eval::Target::parse(&a.target)?;
    let mut policies = Vec::new();
    for spec in &a.policy {
        let (name, policy) = load_policy(spec, a.ddim_steps, a.seed)?;
        policies.push(Loaded { name, policy });
    }
    // One robot for every policy the keys switch between: it runs the PD law they were
    // trained on, so they must share it.
    let cfg = drdp_sim::run_on_own_control(target.config()?, policies[0].policy.as_ref());
    if let Some(other) = policies[1..]
        .iter()
        .find(|p| p.policy.control().is_some_and(|c| c != cfg.control))
    {
        anyhow::bail!(
            "{} was trained on other gains (or action scale, default pose) than {}: one play \
             window drives one robot; play them one at a time, or `drdp render` them side by side",
            other.name,
            policies[0].name
        );
    }
    let max_push = if cfg.randomization.perturbations.max_push_mps > 0.0 {
        cfg.randomization.perturbations.max_push_mps
    } else {
        drdp_sim::config::PerturbationConfig::default().max_push_mps
    };
    // The targets fix their command (1 m/s ahead); a person steers within the range the
    // experts are trained on (SPEC §2).
    let mut steering = Steering::new(&drdp_sim::config::CommandConfig::default());
    let dt = cfg.control.policy_dt_s();
    tch::set_num_threads(1);
    check_display()?;
    let assets = default_assets_dir();
    let shared = EnvShared::new(cfg, &assets)?;
    let mut env = H1Env::new(shared.clone(), a.seed, 0);
    let opts = ViewOptions {
        width: a.width,
        height: a.height,
        antialias: a.antialias,
        ..ViewOptions::default()
    };
    let mut view = View::new(&shared, &env, &assets, opts)?;
    let mut win = FrameWindow::open(
        &format!("drdp play — {} target", target.name()),
        a.width as u32,
        a.height as u32,
    )?;
    let mut trace = match &a.trace {
        Some(p) => Some(std::io::BufWriter::new(
            std::fs::File::create(p).with_context(|| format!("--trace {}", p.display()))?,
        )),
        None => None,
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(a.seed ^ 0x9u64.rotate_left(40));

    let (mut obs, mut priv_obs, mut act) = (
        vec![0.0f32; OBS_DIM],
        vec![0.0f32; PRIVILEGED_DIM],
        vec![0.0f32; ACTION_DIM],
    );
    let mut active = 0usize;
    policies[active].policy.reset_env(0);
    let mut help = true;
    let mut falls = 0u32;
    let mut fallen_since: Option<f64> = None;
    let mut kick_shown: Option<(f64, [f64; 2])> = None;
    let mut mouse = Mouse::default();
    let mut last_keys: Vec<String> = Vec::new();
    let mut shot = 0u32;
    let mut message: Option<(f64, String)> = None;
    // Simulated time of this episode and of the session; the session clock runs against the
    // wall clock, which it may fall behind but never runs ahead of.
    let (mut t_episode, mut t_session) = (0.0f64, 0.0f64);
    let (mut next_trace, mut episode) = (0.0f64, 0u64);
    let start = Instant::now();
    let mut wall_behind = 0.0f64;
    let mut rgb = vec![0u8; a.width * a.height * 3];
    let mut frames = 0u64;
    // Seconds spent drawing the scene, the text and showing the frame.
    let mut times = [0.0f64; 3];

    'session: loop {
        for ev in win.poll() {
            match ev {
                WindowEvent::KeyboardInput { event, .. }
                    if event.state == ElementState::Pressed =>
                {
                    let PhysicalKey::Code(code) = event.physical_key else {
                        continue;
                    };
                    let Some(action) = action_of(code) else {
                        continue;
                    };
                    last_keys.push(key_name(code));
                    if steering.apply(action) {
                        continue;
                    }
                    match action {
                        Action::Push => {
                            let dir = rng.random_range(0.0..std::f64::consts::TAU);
                            let dv = [max_push * dir.cos(), max_push * dir.sin()];
                            env.kick(dv);
                            kick_shown = Some((t_session, dv));
                        }
                        Action::Reset => {
                            env.reset();
                            episode += 1;
                            policies[active].policy.reset_env(0);
                            t_episode = 0.0;
                            fallen_since = None;
                        }
                        Action::SwitchPolicy => {
                            active = (active + 1) % policies.len();
                            // A diffusion policy's history is of another controller: restart it.
                            policies[active].policy.reset_env(0);
                        }
                        Action::Help => help = !help,
                        Action::Screenshot => {
                            let p = save_screenshot(
                                &a.screenshots,
                                &mut shot,
                                &rgb,
                                a.width,
                                a.height,
                            )?;
                            message = Some((t_session, format!("saved {}", p.display())));
                        }
                        Action::Quit => break 'session,
                        _ => {}
                    }
                }
                WindowEvent::ModifiersChanged(m) => mouse.mods = m.state(),
                WindowEvent::MouseInput { state, button, .. } => {
                    let pressed = state == ElementState::Pressed;
                    let (ww, wh) = win.size();
                    let (x, y) = (
                        mouse.x * a.width as f64 / ww as f64,
                        mouse.y * a.height as f64 / wh as f64,
                    );
                    match button {
                        MouseButton::Left => {
                            mouse.left = pressed;
                            if pressed {
                                let now = Instant::now();
                                if mouse.last_left_press.is_some_and(|t| {
                                    now.duration_since(t).as_secs_f64() < DOUBLE_CLICK_S
                                }) {
                                    view.select(x, y);
                                }
                                mouse.last_left_press = Some(now);
                                if mouse.mods.control_key() {
                                    view.start_perturbation(mouse.mods.alt_key());
                                }
                            }
                        }
                        MouseButton::Right => {
                            mouse.right = pressed;
                            if pressed && mouse.mods.control_key() {
                                view.start_perturbation(true);
                            }
                        }
                        MouseButton::Middle => mouse.middle = pressed,
                        _ => {}
                    }
                    if !pressed {
                        view.stop_perturbation();
                    }
                }
                WindowEvent::CursorMoved { position, .. } => {
                    let (ww, wh) = win.size();
                    let sx = a.width as f64 / ww as f64;
                    let sy = a.height as f64 / wh as f64;
                    let (dx, dy) = ((position.x - mouse.x) * sx, (position.y - mouse.y) * sy);
                    mouse.x = position.x;
                    mouse.y = position.y;
                    let drag = if mouse.left {
                        Some(Drag::Rotate)
                    } else if mouse.right {
                        Some(Drag::Move)
                    } else if mouse.middle {
                        Some(Drag::Zoom)
                    } else {
                        None
                    };
                    if let Some(d) = drag {
                        view.drag(d, dx, dy, mouse.mods.shift_key());
                    }
                }
                WindowEvent::MouseWheel { delta, .. } => {
                    let amount = match delta {
                        MouseScrollDelta::LineDelta(_, y) => y as f64,
                        MouseScrollDelta::PixelDelta(p) => p.y / 20.0,
                    };
                    view.zoom(amount);
                }
                _ => {}
            }
        }
        if win.closed() {
            break;
        }
        let wall = start.elapsed().as_secs_f64();
        if a.seconds.is_some_and(|s| wall >= s) {
            break;
        }

        // Step the simulation up to the wall clock.
        let mut steps = 0;
        while t_session + dt <= wall - wall_behind && steps < MAX_STEPS_PER_FRAME {
            steps += 1;
            t_session += dt;
            if let Some(t0) = fallen_since {
                if t_session - t0 >= FALL_PAUSE_S {
                    env.reset();
                    episode += 1;
                    policies[active].policy.reset_env(0);
                    t_episode = 0.0;
                    fallen_since = None;
                }
                continue;
            }
            env.set_command(steering.command);
            env.write_observations(&mut obs, &mut priv_obs);
            policies[active].policy.act(&obs, &priv_obs, &mut act);
            let r = env.step(&act);
            t_episode += dt;
            if let Some(k) = env.params().kicks.last() {
                if k.step == env.step_in_episode() {
                    kick_shown = Some((t_session, k.delta_vel_mps));
                }
            }
            // A time-out ends nothing here: the session goes on until a fall, R or quit.
            if r.terminated {
                falls += 1;
                fallen_since = Some(t_session);
            }
            if t_session >= next_trace {
                next_trace += 0.1;
                if let Some(tr) = trace.as_mut() {
                    let (lin, ang) = env.base_velocity_local();
                    let q = env.data().qpos();
                    // Heading (yaw of the base, rad) from its quaternion (w, x, y, z).
                    let heading = (2.0 * (q[3] * q[6] + q[4] * q[5]))
                        .atan2(1.0 - 2.0 * (q[5] * q[5] + q[6] * q[6]));
                    let line = serde_json::json!({
                        "t": (t_session * 1000.0).round() / 1000.0,
                        "episode": episode, "t_episode": (t_episode * 1000.0).round() / 1000.0,
                        "policy": policies[active].name,
                        "command": steering.command,
                        "velocity": [lin[0], lin[1], ang[2]],
                        "base": [q[0], q[1], q[2]], "heading": heading,
                        "falls": falls, "keys": last_keys,
                        "perturbing": view.perturbing(),
                    });
                    writeln!(tr, "{line}")
                        .and_then(|_| tr.flush())
                        .context("--trace")?;
                    last_keys.clear();
                }
            }
        }
        if wall - wall_behind - t_session > 0.25 {
            // Too slow for real time: let the clock slip rather than run a burst later.
            wall_behind = wall - t_session;
        }

        // A body scale of its own (randomized target): a new visual model, same camera.
        if env.params().scale != view.scale() {
            let cam = view.camera();
            view = View::new(&shared, &env, &assets, opts)?;
            view.set_camera(cam);
        }
        let kick = kick_shown.filter(|(t, _)| t_session - t < 0.4).map(|k| k.1);
        let t_render = Instant::now();
        rgb.copy_from_slice(view.render(&env, kick)?);
        times[0] += t_render.elapsed().as_secs_f64();
        view.apply_perturbation(&mut env);
        let (lin, ang) = env.base_velocity_local();
        let c = steering.command;
        let rt = t_session / wall.max(1e-9);
        let mut lines = vec![
            (
                format!(
                    "{} ({}/{}{})",
                    policies[active].name,
                    active + 1,
                    policies.len(),
                    if policies.len() > 1 {
                        ", Tab: next"
                    } else {
                        ""
                    }
                ),
                RGBColor(255, 255, 255),
            ),
            (
                format!("t {t_episode:.1} s   falls {falls}   real time ×{rt:.2}"),
                RGBColor(255, 255, 255),
            ),
            (
                format!(
                    "command  vx {:+.2}  vy {:+.2}  yaw {:+.2}",
                    c[0], c[1], c[2]
                ),
                RGBColor(140, 190, 255),
            ),
            (
                format!(
                    "measured vx {:+.2}  vy {:+.2}  yaw {:+.2}",
                    lin[0], lin[1], ang[2]
                ),
                RGBColor(140, 240, 150),
            ),
        ];
        if fallen_since.is_some() {
            lines.push(("FELL: restarting".into(), RGBColor(255, 80, 80)));
        }
        if kick.is_some() {
            lines.push(("push".into(), RGBColor(255, 150, 60)));
        }
        if let Some(b) = view.selected() {
            let what = if view.perturbing() {
                "dragging"
            } else {
                "selected"
            };
            lines.push((
                format!("{what} {b} (Ctrl + right drag pulls)"),
                RGBColor(120, 170, 255),
            ));
        }
        if let Some((t, m)) = &message {
            if t_session - t < 3.0 {
                lines.push((m.clone(), RGBColor(255, 230, 120)));
            }
        }
        let t_overlay = Instant::now();
        overlay(&mut rgb, a.width, a.height, &lines)?;
        if help {
            // Bottom left, clear of the robot the camera keeps in the middle.
            let mut keys: Vec<(String, RGBColor)> = KEYS
                .iter()
                .map(|(k, _, what)| (format!("{k:<6} {what}"), RGBColor(220, 220, 220)))
                .collect();
            for l in [
                "drag   turn (left), pan (right)",
                "wheel  zoom",
                "double-click  select a body",
                "Ctrl + right drag  pull it",
            ] {
                keys.push((l.into(), RGBColor(220, 220, 220)));
            }
            let top = a.height as i32 - 12 - 20 * keys.len() as i32;
            overlay_at(&mut rgb, a.width, a.height, &keys, (4, top.max(4)))?;
        }
        let t_show = Instant::now();
        times[1] += t_show.duration_since(t_overlay).as_secs_f64();
        win.show(&rgb, a.width, a.height)?;
        times[2] += t_show.elapsed().as_secs_f64();
        frames += 1;
    }
    let wall = start.elapsed().as_secs_f64();
    let ms = |t: f64| 1000.0 * t / frames.max(1) as f64;
    eprintln!(
        "drdp play: {t_session:.1} s simulated in {wall:.1} s ({:.2}× real time), {falls} falls; \
         {frames} frames ({:.1} per s; per frame: scene {:.1} ms, text {:.1} ms, window {:.1} ms)",
        t_session / wall.max(1e-9),
        frames as f64 / wall.max(1e-9),
        ms(times[0]),
        ms(times[1]),
        ms(times[2])
    );
    Ok(())
}

/// Writes the frame shown (overlay included) as the next free play-NNNN.png.
fn save_screenshot(
    dir: &std::path::Path,
    n: &mut u32,
    rgb: &[u8],
    w: usize,
    h: usize,
) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).with_context(|| format!("--screenshots {}", dir.display()))?;
    let path = loop {
        *n += 1;
        let p = dir.join(format!("play-{:04}.png", *n));
        if !p.exists() {
            break p;
        }
    };
    let mut png_bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut png_bytes, w as u32, h as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().context("screenshot PNG")?;
        wr.write_image_data(rgb).context("screenshot PNG")?;
    }
    drdp_run::atomic::write_file(&path, &png_bytes)?;
    Ok(path)
}
