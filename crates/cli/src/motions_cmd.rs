//! `drdp motions …`: synthesize the reference set, retarget BVH mocap, inspect clips.
use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use drdp_motion::bvh::{self, BvhImportConfig};
use drdp_motion::{reference_clips, Clip, ClipKind, GaitParams, IkConfig, Retargeter};
use drdp_sim::default_assets_dir;
use serde_json::json;
use std::path::PathBuf;

#[derive(Subcommand)]
pub enum MotionsCommand {
    /// Synthesize and retarget the reference clips (forward, backward, sideways, turns,
    /// circles, figure-8, standing) into DIR as .npz.
    Synth(SynthArgs),
    /// Retarget a BVH mocap file (CMU, LAFAN1, Mixamo naming, detected) to an H1 clip.
    Retarget(RetargetArgs),
    /// Summarize a clip file.
    Inspect(InspectArgs),
}

#[derive(Args)]
pub struct SynthArgs {
    #[arg(long)]
    out: PathBuf,
    /// Gait parameters (TOML, drdp_motion::GaitParams); default: H1-scaled walking.
    #[arg(long)]
    params: Option<PathBuf>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Only these clip kinds, comma-separated clip names (e.g. walk_forward); default: all.
    #[arg(long, value_delimiter = ',')]
    kinds: Vec<String>,
    /// Appended to every clip's name and file name (e.g. `_fast` for a faster set that
    /// trains beside the shipped one through `amp.extra_clips`).
    #[arg(long, default_value = "")]
    suffix: String,
    #[arg(long)]
    assets: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct RetargetArgs {
    /// The .bvh file.
    file: PathBuf,
    #[arg(long)]
    out: PathBuf,
    /// Import settings (TOML: unit_scale_m, y_up, skeleton, [joint_map], fps).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Skeleton naming, when no --config: auto (detected from the joint names), cmu, cmu-asf,
    /// cmu-hip, lafan1, mixamo or generic.
    #[arg(long, default_value = "auto")]
    skeleton: String,
    #[arg(long)]
    assets: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct InspectArgs {
    file: PathBuf,
    #[arg(long)]
    json: bool,
}

pub fn run(cmd: MotionsCommand) -> Result<()> {
    match cmd {
        MotionsCommand::Synth(a) => synth(a),
        MotionsCommand::Retarget(a) => retarget(a),
        MotionsCommand::Inspect(a) => inspect(a),
    }
}

fn synth(a: SynthArgs) -> Result<()> {
    let params = match &a.params {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            toml::from_str::<GaitParams>(&text).map_err(|e| {
                anyhow::anyhow!(
                    "{}: {}",
                    p.display(),
                    e.to_string().trim().replace('\n', " ")
                )
            })?
        }
        None => GaitParams::default(),
    };
    let kinds: Vec<ClipKind> = if a.kinds.is_empty() {
        ClipKind::ALL.to_vec()
    } else {
        a.kinds
            .iter()
            .map(|k| {
                ClipKind::ALL
                    .into_iter()
                    .find(|c| c.name() == k.trim())
                    .ok_or_else(|| {
                        let known: Vec<&str> = ClipKind::ALL.iter().map(|c| c.name()).collect();
                        anyhow::anyhow!("--kinds: no clip kind `{k}` (kinds: {})", known.join(", "))
                    })
            })
            .collect::<Result<_>>()?
    };
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let assets = a.assets.unwrap_or_else(default_assets_dir);
    let mut set = reference_clips(&assets, &params, a.seed, &kinds)?;
    for (clip, _) in &mut set {
        clip.name.push_str(&a.suffix);
    }
    let mut clips = Vec::new();
    for (clip, report) in &set {
        let path = a.out.join(format!("{}.npz", clip.name));
        clip.save(&path)?;
        clips.push(json!({
            "name": clip.name, "frames": report.frames, "file": path,
            "mean_keypoint_error_m": report.mean_keypoint_error_m,
            "max_keypoint_error_m": report.max_keypoint_error_m,
            "max_foot_penetration_m": report.max_foot_penetration_m,
            "mean_root_speed_mps": clip.mean_root_speed(), "mean_yaw_rate_radps": clip.mean_yaw_rate(),
        "cadence_steps_per_min": clip.cadence_steps_per_min(),
        }));
        if !a.json {
            println!(
                "{:<22} {:>4} frames  keypoint error mean {:.2} cm, max {:.2} cm  speed {:.2} m/s",
                clip.name,
                report.frames,
                100.0 * report.mean_keypoint_error_m,
                100.0 * report.max_keypoint_error_m,
                clip.mean_root_speed()
            );
        }
    }
    drdp_run::atomic::write_file(
        &a.out.join("gait_params.toml"),
        toml::to_string_pretty(&params)?.as_bytes(),
    )?;
    if a.json {
        println!(
            "{}",
            json!({ "out": a.out, "seed": a.seed, "clips": clips })
        );
    } else {
        println!("wrote {} clips to {}", set.len(), a.out.display());
    }
    Ok(())
}

/// A frame with a keypoint farther than this from its target is reported (issue 19: ≤ 10 cm
/// on every frame of a walking clip).
const FRAME_ERROR_LIMIT_M: f64 = 0.10;

fn retarget(a: RetargetArgs) -> Result<()> {
    let cfg = match &a.config {
        Some(p) => BvhImportConfig::from_file(p)?,
        None => BvhImportConfig {
            skeleton: a.skeleton.clone(),
            ..BvhImportConfig::default()
        },
    };
    let parsed = bvh::Bvh::load(&a.file)?;
    let (skeleton, traj) = bvh::to_keypoints_detected(&parsed, &cfg, &a.file)?;
    if !a.json {
        eprintln!("{}: skeleton `{skeleton}`", a.file.display());
    }
    let assets = a.assets.unwrap_or_else(default_assets_dir);
    let mut rt = Retargeter::new(&assets, IkConfig::default())?;
    let name = a
        .file
        .file_stem()
        .map_or("clip".into(), |s| s.to_string_lossy().into_owned());
    let (clip, report) = rt.retarget(&name, &traj)?;
    clip.save(&a.out)?;
    let over = report.frames_over(FRAME_ERROR_LIMIT_M);
    let worst: Vec<serde_json::Value> = report
        .worst_frames(10)
        .into_iter()
        .map(|(f, e, k)| json!({"frame": f, "t_s": f as f64 / traj.fps, "error_m": e, "keypoint": k}))
        .collect();
    if over > 0 {
        let (f, e, k) = report.worst_frames(1).remove(0);
        eprintln!(
            "drdp: warning: {}: {over} of {} frames have a keypoint more than {:.0} cm off (worst: frame {f}, t {:.2} s, {k} {:.1} cm); see worst_frames in --json",
            a.file.display(),
            report.frames,
            100.0 * FRAME_ERROR_LIMIT_M,
            f as f64 / traj.fps,
            100.0 * e
        );
    }
    if a.json {
        println!(
            "{}",
            json!({
                "file": a.file, "out": a.out, "frames": report.frames, "skeleton": skeleton,
                "mean_keypoint_error_m": report.mean_keypoint_error_m,
                "max_keypoint_error_m": report.max_keypoint_error_m,
                "max_foot_penetration_m": report.max_foot_penetration_m,
                "max_error_by_keypoint_m": report.max_error_by_keypoint.iter().map(|(k, e)| (k.clone(), *e)).collect::<std::collections::BTreeMap<_, _>>(),
                "frames_over_limit": over, "frame_error_limit_m": FRAME_ERROR_LIMIT_M,
                "worst_frames": worst,
            })
        );
    } else {
        println!(
            "{} → {}: {} frames, keypoint error mean {:.2} cm, max {:.2} cm",
            a.file.display(),
            a.out.display(),
            report.frames,
            100.0 * report.mean_keypoint_error_m,
            100.0 * report.max_keypoint_error_m
        );
    }
    Ok(())
}

fn inspect(a: InspectArgs) -> Result<()> {
    let clip = Clip::load(&a.file)?;
    let first = clip.root_pos[0];
    let last = clip.root_pos[clip.frames() - 1];
    // What the study's smoothness metric would be for a policy that tracks the clip exactly.
    let control = drdp_sim::config::ControlConfig::default();
    let smoothness = clip.action_smoothness(control.action_scale, control.policy_dt_s(), 10.0);
    // The gait metrics of `drdp expert eval`, of the clip posed frame by frame (left out
    // where the H1 model is not fetched: the rest needs only the clip).
    let gait = drdp_eval::reference::replay_gait(&clip, &drdp_sim::default_assets_dir())
        .ok()
        .flatten();
    let out = json!({
        "name": clip.name, "frames": clip.frames(), "fps": clip.fps, "duration_s": clip.duration_s(),
        "mean_root_speed_mps": clip.mean_root_speed(), "mean_yaw_rate_radps": clip.mean_yaw_rate(),
        "cadence_steps_per_min": clip.cadence_steps_per_min(),
        "root_start": first, "root_end": last, "tracking_smoothness_10s": smoothness,
        "keypoints": clip.keypoints.as_ref().map(|k| k.tracks.iter().map(|t| t.keypoint.name()).collect::<Vec<_>>()),
        "gait": gait,
    });
    if a.json {
        println!("{out}");
    } else {
        println!(
            "{} — {} frames at {} Hz ({:.2} s), mean root speed {:.3} m/s, heading rate {:+.2} rad/s, cadence {:.0} steps/min",
            clip.name,
            clip.frames(),
            clip.fps,
            clip.duration_s(),
            clip.mean_root_speed(),
            clip.mean_yaw_rate(),
            clip.cadence_steps_per_min()
        );
        println!(
            "root from [{:.2}, {:.2}, {:.2}] to [{:.2}, {:.2}, {:.2}]",
            first[0], first[1], first[2], last[0], last[1], last[2]
        );
        println!(
            "smoothness of exact tracking (SPEC §5, 10 s at {} Hz, action scale {}): {smoothness:.1}",
            (1.0 / control.policy_dt_s()).round(),
            control.action_scale
        );
        if let Some(g) = gait {
            println!(
                "gait when replayed: {:.2} steps/s, stride {:.3} m, clearance {:.3} m, double support {:.2}, asymmetry {:.2}",
                g.step_frequency_hz, g.stride_length_m, g.foot_clearance_m, g.double_support_fraction, g.step_time_asymmetry
            );
        }
    }
    Ok(())
}
