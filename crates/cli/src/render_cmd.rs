//! `drdp render`: a headless video of policies on a target — one panel per policy, side by
//! side, all facing the same episode (same seed: terrain, dynamics, kicks) — with overlays
//! (policy, time, command, measured velocity, a fall marker) and an arrow at each kick,
//! encoded to H.264 by ffmpeg (the system's, or the static one `make deps` fetches).
use anyhow::{anyhow, bail, Context, Result};
use clap::Args;
use drdp_sim::view::{View, ViewOptions};
use drdp_sim::{
    default_assets_dir, BatchPolicy, EnvShared, H1Env, ZeroPolicy, ACTION_DIM, OBS_DIM,
    PRIVILEGED_DIM,
};
use plotters::prelude::*;
use serde_json::json;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

#[derive(Args)]
pub struct RenderArgs {
    /// expert:DIR, dp:DIR, zero, or clip:NAME (a reference clip played kinematically: a name
    /// in models/motions, e.g. clip:walk_forward, or an .npz path); repeat for side-by-side
    /// panels.
    #[arg(long, required = true)]
    policy: Vec<String>,
    #[arg(long, default_value = "flat")]
    target: String,
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    #[arg(long)]
    out: PathBuf,
    #[arg(long, default_value_t = 25)]
    fps: u32,
    #[arg(long, default_value_t = 640)]
    width: usize,
    #[arg(long, default_value_t = 480)]
    height: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Override the command (vx,vy,yaw_rate), e.g. -0.5,0,0.
    #[arg(long, allow_hyphen_values = true)]
    command: Option<String>,
    /// DDIM steps of diffusion policies.
    #[arg(long, default_value_t = 10)]
    ddim_steps: usize,
    /// Shadows and reflections (≈5× slower on a software rasterizer).
    #[arg(long)]
    shadows: bool,
    /// H.264 quality (ffmpeg -crf: lower is better and bigger).
    #[arg(long, default_value_t = 30)]
    crf: u32,
    #[arg(long)]
    json: bool,
}

pub(crate) fn load_policy(
    spec: &str,
    ddim: usize,
    seed: u64,
) -> Result<(String, Box<dyn BatchPolicy>)> {
    let (kind, dir) = spec.split_once(':').unwrap_or((spec, ""));
    Ok(match kind {
        "zero" => ("zero".into(), Box::new(ZeroPolicy)),
        "expert" => (
            "expert".into(),
            Box::new(
                drdp_rl::policy::ExpertPolicy::load(Path::new(dir))
                    .with_context(|| format!("--policy {spec}"))?,
            ),
        ),
        "dp" => (
            format!(
                "DP {}",
                Path::new(dir)
                    .file_name()
                    .map(|f| f.to_string_lossy().to_string())
                    .unwrap_or_default()
            ),
            Box::new(
                drdp_diffusion::policy::DpPolicy::load(Path::new(dir), ddim, 1, seed)
                    .with_context(|| format!("--policy {spec}"))?,
            ),
        ),
        "clip" => bail!("--policy {spec}: a reference clip is shown by `drdp render` only"),
        other => bail!("--policy {spec}: unknown kind `{other}`; use expert:DIR, dp:DIR or zero"),
    })
}

/// ffmpeg: $DRDP_FFMPEG, then the one `make deps` fetched, then the system's.
pub fn find_ffmpeg() -> Result<PathBuf> {
    if let Ok(p) = std::env::var("DRDP_FFMPEG") {
        return Ok(PathBuf::from(p));
    }
    let deps = default_assets_dir()
        .parent()
        .map(|d| d.join("ffmpeg/ffmpeg"));
    if let Some(p) = deps.filter(|p| p.is_file()) {
        return Ok(p);
    }
    if Command::new("ffmpeg")
        .arg("-version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
    {
        return Ok(PathBuf::from("ffmpeg"));
    }
    bail!("no ffmpeg found: run `make deps` (fetches a static ffmpeg into .deps/ffmpeg), install Debian's ffmpeg, or set DRDP_FFMPEG")
}

/// What moves a panel's robot: a policy in closed loop, or a reference clip's frames.
enum Driver {
    Policy(Box<dyn BatchPolicy>),
    Clip(drdp_motion::Clip),
}

/// `clip:NAME`: models/motions/NAME.npz, or NAME as a path.
fn load_clip(spec: &str) -> Result<Option<drdp_motion::Clip>> {
    let Some(name) = spec.strip_prefix("clip:") else {
        return Ok(None);
    };
    let shipped = drdp_motion::default_clips_dir().join(format!("{name}.npz"));
    let path = if shipped.is_file() {
        shipped
    } else {
        PathBuf::from(name)
    };
    let clip = drdp_motion::Clip::load(&path).with_context(|| {
        format!("--policy {spec}: no clip `{name}` in models/motions and no such .npz file")
    })?;
    Ok(Some(clip))
}

struct Panel {
    name: String,
    env: H1Env,
    driver: Driver,
    view: View,
    fell_at: Option<f64>,
    kick_shown: Option<(u32, [f64; 2])>,
}

pub(crate) fn overlay(
    buf: &mut [u8],
    w: usize,
    h: usize,
    lines: &[(String, RGBColor)],
) -> Result<()> {
    overlay_at(buf, w, h, lines, (4, 4))
}

/// A translucent box of text lines with its top left corner at `at` (pixels).
pub(crate) fn overlay_at(
    buf: &mut [u8],
    w: usize,
    h: usize,
    lines: &[(String, RGBColor)],
    at: (i32, i32),
) -> Result<()> {
    crate::plot::register_font();
    let root = BitMapBackend::with_buffer(buf, (w as u32, h as u32)).into_drawing_area();
    let (x0, y0) = at;
    let box_w = 12 + 9 * lines.iter().map(|l| l.0.chars().count()).max().unwrap_or(0) as i32;
    root.draw(&Rectangle::new(
        [(x0, y0), (x0 + box_w, y0 + 8 + 20 * lines.len() as i32)],
        BLACK.mix(0.55).filled(),
    ))
    .map_err(|e| anyhow!("{e:?}"))?;
    for (i, (text, color)) in lines.iter().enumerate() {
        root.draw(&Text::new(
            text.clone(),
            (x0 + 6, y0 + 4 + 20 * i as i32),
            ("sans-serif", 17).into_font().color(color),
        ))
        .map_err(|e| anyhow!("{e:?}"))?;
    }
    root.present().map_err(|e| anyhow!("{e:?}"))?;
    Ok(())
}

/// The target's env config, with `--command vx,vy,yaw_rate` fixed when given.
fn env_config(a: &RenderArgs) -> Result<drdp_sim::SimConfig> {
    let target = drdp_eval::Target::parse(&a.target)?;
    let mut cfg = target.config()?;
    if let Some(c) = &a.command {
        let v: Vec<f64> = c
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| anyhow!("--command {c}: expected vx,vy,yaw_rate"))?;
        anyhow::ensure!(
            v.len() == 3,
            "--command {c}: expected three numbers vx,vy,yaw_rate"
        );
        cfg.commands.lin_vel_x_mps = drdp_sim::config::Range::new(v[0], v[0]);
        cfg.commands.lin_vel_y_mps = drdp_sim::config::Range::new(v[1], v[1]);
        cfg.commands.ang_vel_yaw_radps = drdp_sim::config::Range::new(v[2], v[2]);
    }
    Ok(cfg)
}

/// ffmpeg reading raw RGB frames of `width`×`height` on stdin, writing H.264 MP4 to `tmp`.
fn spawn_encoder(
    a: &RenderArgs,
    width: usize,
    height: usize,
    tmp: &Path,
) -> Result<std::process::Child> {
    let ffmpeg = find_ffmpeg()?;
    Command::new(&ffmpeg)
        .args([
            "-y",
            "-loglevel",
            "error",
            "-f",
            "rawvideo",
            "-pix_fmt",
            "rgb24",
            "-s",
        ])
        .arg(format!("{width}x{height}"))
        .args([
            "-r",
            &a.fps.to_string(),
            "-i",
            "-",
            "-an",
            "-c:v",
            "libx264",
            "-preset",
            "veryfast",
            "-crf",
            &a.crf.to_string(),
            "-pix_fmt",
            "yuv420p",
            "-movflags",
            "+faststart",
            "-f",
            "mp4",
        ])
        .arg(tmp)
        .stdin(Stdio::piped())
        .spawn()
        .with_context(|| format!("starting {}", ffmpeg.display()))
}

/// Scratch buffers for one policy step.
struct StepBuffers {
    obs: Vec<f32>,
    privileged: Vec<f32>,
    action: Vec<f32>,
}

impl Panel {
    /// Control step `step` of the panel: the policy acts and the physics steps (a fall is
    /// recorded, a kick remembered for the overlay), or the clip's frame is posed.
    fn advance(&mut self, step: u32, dt: f64, b: &mut StepBuffers) {
        if self.fell_at.is_some() {
            return;
        }
        let policy = match &mut self.driver {
            Driver::Policy(policy) => policy,
            Driver::Clip(clip) => {
                // The clip's frame at this time, looped; kinematics only, no physics.
                let n = clip.frames();
                let f = (((step + 1) as f64 * dt * clip.fps).round() as usize) % n;
                let q = self.env.data_mut().qpos_mut();
                q[..3].copy_from_slice(&clip.root_pos[f]);
                q[3..7].copy_from_slice(&clip.root_quat[f]);
                q[7..7 + clip.joint_pos[f].len()].copy_from_slice(&clip.joint_pos[f]);
                return;
            }
        };
        self.env.write_observations(&mut b.obs, &mut b.privileged);
        policy.act(&b.obs, &b.privileged, &mut b.action);
        let r = self.env.step(&b.action);
        if r.terminated {
            self.fell_at = Some((step + 1) as f64 * dt);
        }
        if let Some(k) = self.env.params().kicks.last() {
            if k.step == self.env.step_in_episode() {
                self.kick_shown = Some((k.step, k.delta_vel_mps));
            }
        }
    }

    /// The panel's picture at control step `step` with its overlay, into `buf` (w × h RGB).
    fn draw(&mut self, step: u32, dt: f64, buf: &mut [u8], w: usize, h: usize) -> Result<()> {
        // Show each kick's arrow for 0.4 s.
        let kick = self
            .kick_shown
            .filter(|(s, _)| self.env.step_in_episode() < s + (0.4 / dt) as u32)
            .map(|k| k.1);
        let img = self.view.render(&self.env, kick)?;
        buf.copy_from_slice(img);
        let (lin, _) = self.env.base_velocity_local();
        let c = self.env.command();
        let mut lines = vec![
            (self.name.clone(), WHITE),
            (format!("t {:.1} s", (step + 1) as f64 * dt), WHITE),
        ];
        match &self.driver {
            Driver::Clip(clip) => lines.push((
                format!(
                    "reference motion, mean speed {:.2} m/s",
                    clip.mean_root_speed()
                ),
                RGBColor(140, 190, 255),
            )),
            Driver::Policy(_) => {
                lines.push((
                    format!("command vx {:+.2} vy {:+.2} yaw {:+.2}", c[0], c[1], c[2]),
                    RGBColor(140, 190, 255),
                ));
                lines.push((
                    format!("measured vx {:+.2} vy {:+.2} m/s", lin[0], lin[1]),
                    RGBColor(140, 240, 150),
                ));
            }
        }
        if let Some(t) = self.fell_at {
            lines.push((format!("FELL at {t:.2} s"), RGBColor(255, 80, 80)));
        }
        if kick.is_some() {
            lines.push(("kick".into(), RGBColor(255, 150, 60)));
        }
        overlay(buf, w, h, &lines)
    }
}

pub fn run(a: RenderArgs) -> Result<()> {
    anyhow::ensure!(a.seconds > 0.0, "--seconds must be > 0");
    anyhow::ensure!(
        a.fps > 0 && a.fps <= 50,
        "--fps must be in 1..=50 (the policy runs at 50 Hz)"
    );
    anyhow::ensure!(
        a.width >= 64 && a.height >= 64 && a.width % 2 == 0 && a.height % 2 == 0,
        "--width/--height: even numbers ≥ 64 (H.264 needs even sizes)"
    );
    let cfg = env_config(&a)?;
    let dt = cfg.control.policy_dt_s();
    let assets = default_assets_dir();
    let opts = ViewOptions {
        width: a.width,
        height: a.height,
        shadows: a.shadows,
        ..ViewOptions::default()
    };
    tch::set_num_threads(1);
    let mut panels = Vec::new();
    for spec in &a.policy {
        let (name, driver) = match load_clip(spec)? {
            Some(clip) => (format!("clip {}", clip.name), Driver::Clip(clip)),
            None => {
                let (name, mut policy) = load_policy(spec, a.ddim_steps, a.seed)?;
                policy.reset_env(0);
                (name, Driver::Policy(policy))
            }
        };
        // Each panel's robot runs the PD law its policy was trained on (an old expert beside
        // a new one keeps its own gains); the target sets the rest.
        let panel_cfg = match &driver {
            Driver::Policy(p) => drdp_sim::run_on_own_control(cfg.clone(), p.as_ref()),
            Driver::Clip(_) => cfg.clone(),
        };
        anyhow::ensure!(
            panel_cfg.control.policy_dt_s() == dt,
            "--policy {spec}: runs at another control rate than the other panels; render it alone"
        );
        let shared = EnvShared::new(panel_cfg, &assets)?;
        let env = H1Env::new(shared.clone(), a.seed, 0);
        let view = View::new(&shared, &env, &assets, opts)?;
        panels.push(Panel {
            name,
            env,
            driver,
            view,
            fell_at: None,
            kick_shown: None,
        });
    }
    let (w, h) = (a.width, a.height);
    let total_w = w * panels.len();
    if let Some(p) = a.out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(p).with_context(|| format!("creating {}", p.display()))?;
    }
    let tmp = drdp_run::atomic::temp_name_keeping_extension(&a.out);
    let mut enc = spawn_encoder(&a, total_w, h, &tmp)?;
    let mut stdin = enc.stdin.take().expect("piped");
    let steps = (a.seconds / dt).round() as u32;
    let every = ((1.0 / a.fps as f64) / dt).round().max(1.0) as u32;
    let mut frame = vec![0u8; total_w * h * 3];
    let mut panel_buf = vec![0u8; w * h * 3];
    let mut buffers = StepBuffers {
        obs: vec![0.0f32; OBS_DIM],
        privileged: vec![0.0f32; PRIVILEGED_DIM],
        action: vec![0.0f32; ACTION_DIM],
    };
    let t0 = Instant::now();
    let mut render_s = 0.0;
    let mut frames = 0u32;
    for step in 0..steps {
        for p in panels.iter_mut() {
            p.advance(step, dt, &mut buffers);
        }
        if step % every != 0 {
            continue;
        }
        let tr = Instant::now();
        for (i, p) in panels.iter_mut().enumerate() {
            p.draw(step, dt, &mut panel_buf, w, h)?;
            for row in 0..h {
                let dst = (row * total_w + i * w) * 3;
                frame[dst..dst + w * 3].copy_from_slice(&panel_buf[row * w * 3..(row + 1) * w * 3]);
            }
        }
        render_s += tr.elapsed().as_secs_f64();
        stdin
            .write_all(&frame)
            .context("writing frames to ffmpeg (did it exit?)")?;
        frames += 1;
    }
    drop(stdin);
    let status = enc.wait()?;
    if !status.success() {
        let _ = std::fs::remove_file(&tmp);
        bail!("ffmpeg failed ({status}) encoding {}", a.out.display());
    }
    drdp_run::atomic::publish(&tmp, &a.out)?;
    let wall = t0.elapsed().as_secs_f64();
    let video_s = frames as f64 / a.fps as f64;
    let report = json!({
        "out": a.out, "frames": frames, "fps": a.fps, "width": total_w, "height": h,
        "video_seconds": video_s, "wall_seconds": wall, "render_seconds": render_s,
        "render_frames_per_s": frames as f64 * panels.len() as f64 / render_s.max(1e-9),
        "realtime_factor": video_s / wall,
        "policies": panels.iter().map(|p| json!({"name": p.name, "fell_at_s": p.fell_at})).collect::<Vec<_>>(),
    });
    if a.json {
        println!("{report}");
    } else {
        eprintln!(
            "{}: {frames} frames ({video_s:.1} s of video) in {wall:.1} s — {:.2}× real time; rendering {:.1} frames/s",
            a.out.display(),
            video_s / wall,
            report["render_frames_per_s"].as_f64().unwrap_or(0.0)
        );
    }
    Ok(())
}
