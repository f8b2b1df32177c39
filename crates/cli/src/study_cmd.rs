//! `drdp study` and `drdp report`: the study's grid run stage by stage (each stage is a `drdp`
//! subcommand run as a child process, so the study, a Slurm array task and a user typing the
//! command by hand all do the same thing), and the paper-layout report.
use anyhow::{bail, Context, Result};
use clap::Args;
use drdp_eval::report::{self, Paper};
use drdp_eval::study::{Stage, Study, StudyPreset};
use drdp_run::atomic::write_file as write_atomic;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

#[derive(Args)]
pub struct StudyArgs {
    /// `quick`, `paper` (configs/<preset>/study.toml) or the path of a study TOML.
    #[arg(long, default_value = "quick")]
    preset: String,
    /// Study folder (default: runs/study-<preset name>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write Slurm job-array scripts into this folder instead of running.
    #[arg(long)]
    slurm: Option<PathBuf>,
    /// Run one stage kind only (collect, train, eval, merge); with --index, one stage.
    #[arg(long)]
    stage: Option<String>,
    #[arg(long)]
    index: Option<usize>,
    /// Stages run at once (each with the preset's threads; default: the preset's `jobs`, else
    /// 1). The numbers do not depend on it.
    #[arg(long)]
    jobs: Option<usize>,
    /// Print how far the study in this folder is — stages done, running, failed, interrupted,
    /// missing, by kind — from its files alone; exit 0 when every stage is done, else 3.
    #[arg(long, value_name = "DIR")]
    status: Option<PathBuf>,
    /// Print the grid indices of this kind's unfinished stages as Slurm's --array takes them
    /// ("0-3,7"; empty when none): what `submit.sh` resubmits.
    #[arg(long, value_name = "KIND")]
    missing: Option<String>,
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct ReportArgs {
    /// A study folder (with results.json).
    study: PathBuf,
    /// Report folder (default: STUDY/report).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Also render a video of this many seconds per setup (its largest dataset's first seed,
    /// flat target) into OUT/videos, shown in index.html.
    #[arg(long, default_value_t = 0.0)]
    videos: f64,
}

/// One `drdp render` per setup: the policy trained on the setup's largest dataset (first
/// seed) on the flat target, plus the expert.
fn render_videos(study: &Path, out: &Path, seconds: f64) -> Result<()> {
    let text = std::fs::read_to_string(study.join("study.json"))
        .with_context(|| format!("{}: not a study folder", study.display()))?;
    let preset: StudyPreset = serde_json::from_str(&text)?;
    let exe = std::env::current_exe()?;
    let size = preset.sizes.last().cloned().unwrap_or_default();
    let seed = preset.seeds.first().copied().unwrap_or(0);
    let mut jobs: Vec<(String, String)> = vec![(
        "expert".into(),
        format!("expert:{}", preset.expert.display()),
    )];
    for setup in &preset.setups {
        let name = drdp_data::Setup::parse(setup)?.name().to_string();
        let dir = study.join("dp").join(format!("{name}-{size}-s{seed}"));
        if drdp_run::marker::is_set(&dir, drdp_run::marker::TRAIN_DONE) {
            jobs.push((format!("dp_{name}_{size}"), format!("dp:{}", dir.display())));
        }
    }
    for (file, policy) in jobs {
        let dst = out
            .join("videos")
            .join(format!("{}.mp4", file.replace('+', "-")));
        if dst.exists() {
            continue;
        }
        eprintln!("rendering {}", dst.display());
        let st = Command::new(&exe)
            .args([
                "render",
                "--policy",
                &policy,
                "--target",
                "flat",
                "--seconds",
            ])
            .arg(seconds.to_string())
            .args(["--width", "480", "--height", "360", "--out"])
            .arg(&dst)
            .status()?;
        if !st.success() {
            bail!("rendering {} failed ({st})", dst.display());
        }
    }
    Ok(())
}

fn preset_path(p: &str) -> PathBuf {
    let path = Path::new(p);
    if path.extension().is_some_and(|e| e == "toml") || path.exists() {
        return path.to_path_buf();
    }
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../configs")
        .join(p)
        .join("study.toml")
}

/// `drdp study --status DIR`.
fn print_status(dir: &Path, json: bool) -> Result<()> {
    use drdp_eval::progress::StageState;
    let study = Study::load(dir)?;
    let states = study.stage_states();
    let kinds = ["collect", "train", "eval"];
    let all = StageState::ALL;
    let count = |kind: &str, s: StageState| {
        states
            .iter()
            .filter(|(st, x, _)| drdp_eval::study::Grid::kind(*st) == kind && *x == s)
            .count()
    };
    let complete = states.iter().all(|(_, s, _)| *s == StageState::Done);
    if json {
        let by_kind: serde_json::Map<String, serde_json::Value> = kinds
            .iter()
            .map(|k| {
                let m: serde_json::Map<String, serde_json::Value> = all
                    .iter()
                    .map(|s| (s.name().to_string(), count(k, *s).into()))
                    .collect();
                (k.to_string(), m.into())
            })
            .collect();
        let stages: Vec<serde_json::Value> = states
            .iter()
            .filter(|(_, s, _)| *s != StageState::Done)
            .map(|(st, s, m)| serde_json::json!({"stage": study.grid.label(*st), "state": s, "marker": m}))
            .collect();
        println!(
            "{}",
            serde_json::json!({"study": study.preset.name, "complete": complete, "kinds": by_kind, "unfinished": stages})
        );
    } else {
        println!("study `{}` in {}", study.preset.name, study.dir.display());
        println!(
            "{:<8} {:>5} {:>8} {:>7} {:>12} {:>8}",
            "stage", "done", "running", "failed", "interrupted", "missing"
        );
        for k in kinds {
            println!(
                "{k:<8} {:>5} {:>8} {:>7} {:>12} {:>8}",
                count(k, StageState::Done),
                count(k, StageState::Running),
                count(k, StageState::Failed),
                count(k, StageState::Interrupted),
                count(k, StageState::Missing)
            );
        }
        for (st, s, m) in &states {
            if *s == StageState::Done || *s == StageState::Missing {
                continue;
            }
            let m = m.as_ref();
            let on = m.map_or(String::new(), |m| match &m.slurm_job {
                Some(j) => format!(" (Slurm job {j} on {}, pid {})", m.host, m.pid),
                None => format!(" ({}, pid {})", m.host, m.pid),
            });
            let why = m
                .and_then(|m| {
                    m.status
                        .as_ref()
                        .map(|st| format!(": {st}; log {}", m.log.clone().unwrap_or_default()))
                })
                .unwrap_or_default();
            let state = s.name();
            println!("  {state} {}{on}{why}", study.grid.label(*st));
        }
        if complete {
            println!("complete: every stage is done");
        }
    }
    if !complete {
        std::process::exit(3);
    }
    Ok(())
}

pub fn run_study(a: StudyArgs) -> Result<()> {
    if let Some(dir) = &a.status {
        return print_status(dir, a.json);
    }
    let ppath = preset_path(&a.preset);
    if !ppath.exists() {
        bail!(
            "--preset {}: no such preset ({} does not exist); use quick, paper or a study TOML",
            a.preset,
            ppath.display()
        );
    }
    let ppath = std::fs::canonicalize(&ppath)?;
    let preset = StudyPreset::from_file(&ppath)?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("runs/study-{}", preset.name)));
    let study = Study::open(&out, preset)?;
    if let Some(kind) = &a.missing {
        println!("{}", study.missing_indices(kind)?);
        return Ok(());
    }
    let exe = std::env::current_exe().context("locating the drdp binary")?;
    if let Some(dir) = &a.slurm {
        let s = drdp_eval::slurm::write_slurm(&study, dir, &exe, &ppath)?;
        for f in &s.files {
            eprintln!("wrote {}", f.display());
        }
        eprintln!("submit with: bash {}", dir.join("submit.sh").display());
        return Ok(());
    }
    let g = &study.grid;
    let stages: Vec<Stage> = match a.stage.as_deref() {
        None => g.stages(),
        Some("merge") => Vec::new(),
        Some(kind) => {
            // By grid index (as cells.tsv and the Slurm arrays number them), not by position
            // in the run order.
            let Some(all) = g.stages_of(kind).filter(|v| !v.is_empty()) else {
                bail!("--stage {kind}: choose collect, train, eval or merge");
            };
            match a.index {
                Some(i) if i < all.len() => vec![all[i]],
                Some(i) => bail!(
                    "--index {i}: the study has {} {kind} stages (0..{})",
                    all.len(),
                    all.len() - 1
                ),
                None => all,
            }
        }
    };
    let jobs = a.jobs.or(study.preset.jobs).unwrap_or(1).max(1);
    // The whole study holds its folder; one stage (a Slurm array task) holds only the stage's
    // own output folder (its collect or dp train does), so tasks of one array run side by side.
    let _lock = match a.stage {
        None => Some(drdp_run::RunLock::acquire(&study.dir, "drdp study")?),
        Some(_) => None,
    };
    run_stages(&study, &exe, &stages, jobs, a.stage.is_some())?;
    if a.stage.is_none() || a.stage.as_deref() == Some("merge") {
        let cells = study.write_results()?;
        if a.json {
            println!("{}", serde_json::to_string(&cells)?);
        } else {
            let paper = Paper::load().with_sizes(&study.preset.paper_size_map());
            println!("{}", report::markdown(&study.preset.name, &cells, &paper));
            eprintln!(
                "results: {} and results.json; report: drdp report {}",
                study.dir.join("results.csv").display(),
                study.dir.display()
            );
        }
    }
    Ok(())
}

struct Running {
    stage: Stage,
    cmd: drdp_eval::study::StageCommand,
    log: PathBuf,
    child: Child,
    started: Instant,
}

/// Runs the unfinished stages, at most `jobs` at a time, each once its dependency is done.
/// `single`: a Slurm task or a `--stage` run: dependencies must already be finished.
fn run_stages(
    study: &Study,
    exe: &Path,
    stages: &[Stage],
    jobs: usize,
    single: bool,
) -> Result<()> {
    let g = &study.grid;
    let logs = study.dir.join("logs");
    std::fs::create_dir_all(&logs)?;
    let mut todo: Vec<Stage> = study.needed(stages);
    let total = stages.len();
    let skipped = total - todo.len();
    if skipped > 0 {
        eprintln!("{skipped} of {total} stages already finished or not needed by what is left; skipping them");
    }
    let mut running: Vec<Running> = Vec::new();
    let mut finished = skipped;
    let t0 = Instant::now();
    // SIGTERM (Slurm's preemption or time limit, or `kill`): pass it on to the stages, let
    // them checkpoint, record them as interrupted, stop.
    crate::signals::catch_term();
    // Where a stage's messages went: its own log, or with one job at a time the study's
    // stderr (under Slurm: the task's --output file).
    let log_of = |r: &Running| {
        if jobs == 1 {
            match drdp_eval::progress::slurm_job() {
                Some(j) => format!("the output file of Slurm task {j}"),
                None => "the study's stderr".to_string(),
            }
        } else {
            r.log.display().to_string()
        }
    };
    while !todo.is_empty() || !running.is_empty() {
        // Start what is ready.
        while running.len() < jobs {
            let ready = todo
                .iter()
                .position(|s| g.dependency(*s).is_none_or(|d| study.is_done(d)));
            let Some(k) = ready else { break };
            let st = todo.remove(k);
            let cmd = study.command(st);
            let log = logs.join(format!("{}.log", g.label(st).replace(' ', "-")));
            let mut c = Command::new(exe);
            c.args(&cmd.args);
            c.stdout(if cmd.stdout_to.is_some() {
                Stdio::piped()
            } else {
                Stdio::null()
            });
            if jobs == 1 {
                c.stderr(Stdio::inherit());
            } else {
                c.stderr(std::fs::File::create(&log)?);
            }
            eprintln!(
                "[{}/{}] {}",
                finished + running.len() + 1,
                total,
                g.label(st)
            );
            let child = c
                .spawn()
                .with_context(|| format!("starting {}", exe.display()))?;
            study.mark_running(st, child.id())?;
            running.push(Running {
                stage: st,
                cmd,
                log,
                child,
                started: Instant::now(),
            });
        }
        if running.is_empty() {
            let blocked: Vec<String> = todo.iter().map(|s| g.label(*s)).collect();
            if single {
                bail!(
                    "cannot run {}: its input stage is not finished (run the earlier stage kind first)",
                    blocked.join(", ")
                );
            }
            bail!("stages blocked: {}", blocked.join(", "));
        }
        // Wait for one to end.
        let mut ended = None;
        while ended.is_none() {
            if crate::signals::terminated() {
                for r in &running {
                    // SAFETY: a plain kill(2) of our own child.
                    unsafe {
                        libc::kill(r.child.id() as libc::pid_t, libc::SIGTERM);
                    }
                }
                let n = running.len();
                for mut r in running.drain(..) {
                    let status = r.child.wait()?;
                    study.mark_ended(
                        r.stage,
                        Some((format!("stopped by SIGTERM ({status})"), log_of(&r))),
                    )?;
                }
                bail!("stopped by SIGTERM; {n} running stage(s) checkpointed where they could; rerun the same command to resume");
            }
            for (i, r) in running.iter_mut().enumerate() {
                if let Some(status) = r.child.try_wait()? {
                    ended = Some((i, status));
                    break;
                }
            }
            if ended.is_none() {
                std::thread::sleep(Duration::from_millis(100));
            }
        }
        let (i, status) = ended.expect("one ended");
        let mut r = running.swap_remove(i);
        let label = g.label(r.stage);
        if !status.success() {
            study.mark_ended(r.stage, Some((status.to_string(), log_of(&r))))?;
            for mut o in running.drain(..) {
                let ok = o.child.wait().is_ok_and(|s| s.success());
                let fail = (!ok).then(|| ("failed".to_string(), log_of(&o)));
                study.mark_ended(o.stage, fail)?;
            }
            let hint = if jobs == 1 {
                String::new()
            } else {
                format!("; its log: {}", r.log.display())
            };
            bail!("stage `{label}` failed ({status}){hint}; rerun the same command to resume");
        }
        if let Some(to) = &r.cmd.stdout_to {
            use std::io::Read;
            let mut text = String::new();
            r.child
                .stdout
                .take()
                .expect("piped")
                .read_to_string(&mut text)?;
            write_atomic(to, text.trim().as_bytes())?;
            if !study.is_done(r.stage) {
                study.mark_ended(
                    r.stage,
                    Some(("no valid result".into(), to.display().to_string())),
                )?;
                bail!(
                    "stage `{label}` printed no valid result into {}",
                    to.display()
                );
            }
        }
        finished += 1;
        study.mark_ended(r.stage, None)?;
        study.record_timing(
            r.stage,
            r.started.elapsed().as_secs_f64(),
            jobs,
            env!("DRDP_COMMIT"),
        )?;
        eprintln!(
            "    done: {label} in {:.1} s (study {:.0} s)",
            r.started.elapsed().as_secs_f64(),
            t0.elapsed().as_secs_f64()
        );
    }
    Ok(())
}

pub fn run_report(a: ReportArgs) -> Result<()> {
    let results = drdp_eval::study::read_results(&a.study)?;
    let (name, cells) = (results.study.clone(), results.cells.clone());
    let out = a.out.unwrap_or_else(|| a.study.join("report"));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let paper = Paper::load().with_sizes(&results.paper_sizes);
    let timings = drdp_eval::study::read_timings(&a.study);
    let md = report::markdown(&name, &cells, &paper)
        + &report::comparison::markdown(&cells, &paper, &timings);
    write_atomic(&out.join("report.md"), md.as_bytes())?;
    let tex = report::latex(&cells, &paper) + &report::comparison::latex(&cells, &paper);
    write_atomic(&out.join("report.tex"), tex.as_bytes())?;
    if let Some(cmp) = report::comparison::comparison(&cells, &paper) {
        write_atomic(
            &out.join("comparison.json"),
            serde_json::to_string_pretty(&cmp)?.as_bytes(),
        )?;
    }
    write_atomic(
        &out.join("tables.csv"),
        report::csv(&cells, &paper).as_bytes(),
    )?;
    let mut plots = Vec::new();
    for target in ["flat", "randomized"] {
        let norm = report::normalized(&cells, target);
        if norm.is_empty() {
            continue;
        }
        let (setups, sizes) = report::axes(&cells, target);
        let cats: Vec<String> = setups
            .iter()
            .map(|s| report::setup_title(s).to_string())
            .collect();
        let panel = |title: &str, f: &dyn Fn(&report::Normalized) -> f64| crate::plot::BarPanel {
            title: format!("{target} target: {title}"),
            categories: cats.clone(),
            groups: sizes
                .iter()
                .map(|size| {
                    let vals = setups
                        .iter()
                        .map(|s| {
                            norm.iter()
                                .find(|n| &n.setup == s && &n.size == size)
                                .map(f)
                                .unwrap_or(f64::NAN)
                        })
                        .collect();
                    (size.clone(), vals)
                })
                .collect(),
        };
        let stem = out.join(format!("normalized-{target}"));
        crate::plot::write_bars(
            &stem,
            &[
                panel("success rate", &|n| n.success),
                panel("tracking (inverted, normalized)", &|n| n.tracking),
                panel("smoothness (inverted, normalized)", &|n| n.smoothness),
            ],
        )?;
        plots.push(stem.with_extension("png"));
    }
    // Videos: whatever `drdp render` left in OUT/videos (see `--videos`).
    if a.videos > 0.0 {
        render_videos(&a.study, &out, a.videos)?;
    }
    let mut videos = Vec::new();
    if let Ok(rd) = std::fs::read_dir(out.join("videos")) {
        let mut names: Vec<String> = rd
            .flatten()
            .map(|e| e.file_name().to_string_lossy().to_string())
            .filter(|n| n.ends_with(".mp4") && !n.ends_with(".tmp.mp4"))
            .collect();
        names.sort();
        for n in names {
            videos.push((
                n.trim_end_matches(".mp4").replace('_', " "),
                format!("videos/{n}"),
            ));
        }
    }
    let plot_names: Vec<String> = plots
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().to_string())
        .collect();
    write_atomic(
        &out.join("index.html"),
        report::html(&name, &cells, &paper, &plot_names, &videos).as_bytes(),
    )?;
    println!("{md}");
    eprintln!(
        "report: {} and {} (report.tex, tables.csv{})",
        out.join("index.html").display(),
        out.join("report.md").display(),
        plots
            .iter()
            .map(|p| format!(", {}", p.file_name().unwrap().to_string_lossy()))
            .collect::<String>()
    );
    Ok(())
}
