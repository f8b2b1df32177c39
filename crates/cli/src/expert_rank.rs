//! Ranking an expert run's kept snapshots by evaluation: `drdp expert rank` (one target, a
//! table), and the ranking `drdp expert train` runs when it ends (`[rank]` in the config:
//! every target and held command, a validation seed, the best written as `RUN/best/`). Each
//! snapshot's result is cached as soon as it is known
//! (`snapshots/ranking-CASE-ENVS-SEED.jsonl`), so a killed ranking resumes where it stopped.
use crate::expert_cmd::{Episodes, RankArgs};
use anyhow::{Context, Result};
use drdp_eval::{EvalResult, Target};
use drdp_rl::amp_diagnostics::Verdict;
use drdp_rl::config::ExpertConfig;
use drdp_rl::policy::ExpertPolicy;
use drdp_sim::default_assets_dir;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::Path;

/// What a snapshot is ranked on: a target with its own command, or the target with one
/// command held for the whole episode.
#[derive(Debug, Clone, Copy)]
pub struct Case {
    pub target: Target,
    pub command: Option<[f64; 3]>,
}

impl Case {
    /// "flat", or "flat @ (-0.5, 0, 0)".
    pub fn label(&self) -> String {
        match self.command {
            None => self.target.name().to_string(),
            Some(c) => format!("{} @ ({}, {}, {})", self.target.name(), c[0], c[1], c[2]),
        }
    }
    /// The case in a file name: "flat", "flat-cmd-0.5_0_0".
    fn file_label(&self) -> String {
        match self.command {
            None => self.target.name().to_string(),
            Some(c) => format!("{}-cmd{}_{}_{}", self.target.name(), c[0], c[1], c[2]),
        }
    }
    fn config(&self) -> Result<Option<drdp_sim::SimConfig>> {
        self.command
            .map(|c| crate::expert_cmd::command_config(self.target, c))
            .transpose()
    }
}

/// A result's error: linear tracking (m/s) plus the turn-rate error (rad/s) — turning in
/// place has no linear velocity to miss. The turn-rate error (the heading's drift from the
/// commanded one), not the instantaneous yaw-rate error: a gait whose pelvis twists with
/// every step but turns as asked would otherwise lose to one that twists less and turns less
/// (BENCHMARKS, session 21).
fn error(r: &EvalResult) -> f64 {
    r.metrics.tracking + r.turn_rate_error
}

/// The index of the best snapshot, given each one's results on every case: the lowest mean
/// error (`error`) among those with success ≥ `min_success` on every case, else the one
/// whose worst success is highest (ties: lower error).
pub fn best_snapshot(results: &[Vec<&EvalResult>], min_success: f64) -> Option<usize> {
    best_snapshot_by_gait(results, min_success, &vec![0.0; results.len()])
}

/// As `best_snapshot`, with each snapshot's distance from the gait goals (`shortfall`, 0:
/// met): among those with the success rate, the ones that meet the goals come first (the
/// lowest error of them wins); when none meets them, the nearest does (ties: lower error).
pub fn best_snapshot_by_gait(
    results: &[Vec<&EvalResult>],
    min_success: f64,
    shortfall: &[f64],
) -> Option<usize> {
    let worst_success = |i: &usize| {
        results[*i]
            .iter()
            .map(|r| r.metrics.success_rate)
            .fold(f64::INFINITY, f64::min)
    };
    let tracking =
        |i: &usize| results[*i].iter().map(|r| error(r)).sum::<f64>() / results[*i].len() as f64;
    let reaching = |i: &usize| worst_success(i) >= min_success;
    let all = 0..results.len();
    if all.clone().any(|i| reaching(&i)) {
        all.filter(reaching).min_by(|a, b| {
            shortfall[*a]
                .total_cmp(&shortfall[*b])
                .then(tracking(a).total_cmp(&tracking(b)))
        })
    } else {
        all.min_by(|a, b| {
            worst_success(b)
                .total_cmp(&worst_success(a))
                .then(tracking(a).total_cmp(&tracking(b)))
        })
    }
}

/// The snapshot folders of `run` (`snapshots/it-NNNNN/` with a policy), in order.
fn snapshots(run: &Path) -> Result<Vec<String>> {
    let dir = run.join("snapshots");
    let mut snaps: Vec<String> = std::fs::read_dir(&dir)
        .with_context(|| {
            format!(
                "{}: no snapshots (train with `runner.keep_snapshots = true`)",
                dir.display()
            )
        })?
        .filter_map(|e| e.ok())
        .filter(|e| e.path().join("policy").is_dir())
        .filter_map(|e| e.file_name().into_string().ok())
        .filter(|n| iteration_of(n).is_some())
        .collect();
    snaps.sort();
    Ok(snaps)
}

/// The iteration of a snapshot folder's name (`it-NNNNN`).
fn iteration_of(snapshot: &str) -> Option<usize> {
    snapshot.strip_prefix("it-")?.parse().ok()
}

/// One snapshot's cached result (one line of a `snapshots/*.jsonl` cache).
#[derive(serde::Serialize, serde::Deserialize)]
struct Cached<T> {
    snapshot: String,
    result: T,
}

type Ranked = Cached<EvalResult>;

/// `measure` applied to every snapshot of `run` from iteration `from` on, in snapshot order,
/// cached in `snapshots/CACHE` as each is known: earlier results first (a line `keep`
/// refuses, or one that does not parse — a killed write — is dropped and redone), then the
/// missing ones.
fn per_snapshot<T: serde::Serialize + serde::de::DeserializeOwned>(
    run: &Path,
    from: usize,
    cache: &str,
    what: &str,
    keep: impl Fn(&str) -> bool,
    mut measure: impl FnMut(&Path) -> Result<T>,
) -> Result<Vec<Cached<T>>> {
    let dir = run.join("snapshots");
    let on_disk = snapshots(run)?;
    let snaps: Vec<String> = on_disk
        .iter()
        .filter(|s| iteration_of(s).is_some_and(|i| i >= from))
        .cloned()
        .collect();
    anyhow::ensure!(
        !snaps.is_empty(),
        "{}: no snapshot folders (it-NNNNN/policy) from iteration {from} on",
        dir.display()
    );
    let cache = dir.join(cache);
    let mut done: Vec<Cached<T>> = std::fs::read_to_string(&cache)
        .unwrap_or_default()
        .lines()
        .filter(|l| keep(l))
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    // Results of snapshots before `from` stay cached for a later ranking of them all.
    done.retain(|r| on_disk.contains(&r.snapshot));
    let todo: Vec<&String> = snaps
        .iter()
        .filter(|s| !done.iter().any(|r| &r.snapshot == *s))
        .collect();
    let text: String = done
        .iter()
        .map(|r| serde_json::to_string(r).expect("serializes") + "\n")
        .collect();
    drdp_run::atomic::write_file(&cache, text.as_bytes())?;
    let bar = ProgressBar::new(todo.len() as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:30} {pos}/{len} snapshots {elapsed_precise} eta {eta} {msg}",
        )
        .expect("template"),
    );
    for s in todo {
        bar.set_message(format!("{s}: {what}"));
        let r = Cached {
            snapshot: s.clone(),
            result: measure(&dir.join(s))?,
        };
        drdp_run::metrics::append_to(&cache, &r)?;
        done.push(r);
        bar.inc(1);
    }
    bar.finish_and_clear();
    done.retain(|r| snaps.contains(&r.snapshot));
    done.sort_by(|x, y| x.snapshot.cmp(&y.snapshot));
    Ok(done)
}

/// Every snapshot of `run` from iteration `from` on evaluated on `case`, in snapshot order
/// (cached).
fn evaluate_snapshots(
    run: &Path,
    from: usize,
    case: &Case,
    episodes: &Episodes,
) -> Result<Vec<Ranked>> {
    let cache = format!(
        "ranking-{}-{}-{}.jsonl",
        case.file_label(),
        episodes.envs,
        episodes.seed
    );
    // A result written before evaluations measured the turn-rate error would count as 0.
    let keep = |l: &str| l.contains("\"turn_rate_error\"");
    per_snapshot(run, from, &cache, &case.label(), keep, |path| {
        let mut policy = ExpertPolicy::load(path)
            .with_context(|| format!("loading the expert from {}", path.display()))?;
        episodes.evaluate(&mut policy, case.target, case.config()?, false)
    })
}

/// Seconds of mean-action walking each snapshot's discriminator judges.
const JUDGED_SECONDS: f64 = 10.0;

/// Every snapshot's own discriminator on that snapshot's mean-action transitions (flat
/// target, its own commands, `episodes.envs` × 10 s) against as many clip transitions.
/// Training's `disc_policy_accuracy` judges rollouts with exploration noise, which gives a
/// policy away by itself (BENCHMARKS, session 12); this is what the discriminator makes of the
/// gait the expert shows when evaluated or collecting. `None` when the run has no AMP.
fn judge_snapshots(
    run: &Path,
    from: usize,
    cfg: &ExpertConfig,
    episodes: &Episodes,
) -> Result<Option<Vec<Cached<Verdict>>>> {
    use drdp_rl::amp_diagnostics as diag;
    if !cfg.amp.enabled {
        return Ok(None);
    }
    let assets = episodes.assets.clone().unwrap_or_else(default_assets_dir);
    let lib = drdp_rl::runner::motion_library(&cfg.amp, &assets)?;
    let norm = drdp_rl::runner::amp_feature_normalizer(Some(&lib), &cfg.amp, cfg.ppo.obs_clip);
    let env = Target::Flat.config()?;
    let steps = (JUDGED_SECONDS / env.control.policy_dt_s()).round() as usize;
    let cache = format!(
        "discriminator-flat-{}-{}.jsonl",
        episodes.envs, episodes.seed
    );
    let judged = per_snapshot(
        run,
        from,
        &cache,
        "its discriminator",
        |_| true,
        |path| {
            let mut policy = ExpertPolicy::load(path)
                .with_context(|| format!("loading the expert from {}", path.display()))?;
            let pairs = diag::policy_transitions(
                &mut policy,
                env.clone(),
                episodes.envs,
                steps,
                episodes.seed,
                episodes.threads,
                0.0,
                0.0,
                cfg.amp.feature_filter_s,
                &assets,
            )?;
            let reference = diag::reference_transitions(&lib, pairs.len(), episodes.seed);
            let d = diag::TrainedDiscriminator::load(&path.join("checkpoint"), &cfg.amp)?;
            Ok(d.verdict(&pairs, &reference, &norm))
        },
    )?;
    Ok(Some(judged))
}

/// The line under the ranking table: the discriminators' verdicts on mean actions over the
/// last half of the snapshots (issue 16's accuracy and style goals, without the exploration
/// noise training's own numbers judge).
fn judged_summary(judged: &[Cached<Verdict>]) -> String {
    let half = &judged[judged.len() / 2..];
    let mean = |f: &dyn Fn(&Verdict) -> f64| {
        half.iter().map(|j| f(&j.result)).sum::<f64>() / half.len() as f64
    };
    format!(
        "\nEach snapshot's own discriminator on its mean-action walking (flat target, its \
         commands, {JUDGED_SECONDS} s per env): over the last {} snapshots, accuracy on policy \
         samples {:.3}, style reward {:.3}; on the clips, accuracy {:.3}, style reward {:.3}.\n",
        half.len(),
        mean(&|j| 1.0 - j.policy.judged_reference),
        mean(&|j| j.policy.style_reward),
        mean(&|j| j.reference.judged_reference),
        mean(&|j| j.reference.style_reward),
    )
}

/// The metrics every ranking table shows per case, by column name; `cells` gives their values.
const COLUMNS: [&str; 5] = [
    "success",
    "tracking m/s",
    "turn err rad/s",
    "yaw err rad/s",
    "smoothness",
];

/// A result's values in the order of `COLUMNS`.
fn cells(r: &EvalResult) -> [String; 5] {
    let m = &r.metrics;
    [
        format!("{:.3}", m.success_rate),
        format!("{:.3}", m.tracking),
        format!("{:.3}", r.turn_rate_error),
        format!("{:.3}", r.yaw_rate_error),
        format!("{:.1}", m.smoothness),
    ]
}

/// One terminal table row: `COLUMNS` right-aligned under their names, then the mean
/// (vx, vy, yaw rate).
fn row(r: &EvalResult) -> String {
    let v = r.mean_velocity_xy;
    let cols: Vec<String> = cells(r)
        .iter()
        .zip(COLUMNS)
        .map(|(c, name)| format!("{c:>w$}", w = name.len()))
        .collect();
    format!(
        "{}  ({:.3}, {:.3}, {:.3})",
        cols.join("  "),
        v[0],
        v[1],
        r.mean_yaw_rate
    )
}

/// `drdp expert rank`: one target, a table (or JSON lines), the best snapshot named; with
/// `--best` the whole ranking of a `[rank]` section, written as RUN/best/.
pub fn rank(a: RankArgs) -> Result<()> {
    if a.best {
        let path = a
            .config
            .clone()
            .unwrap_or_else(|| a.run.join("config.toml"));
        let mut cfg = drdp_rl::config::ExpertConfig::from_file(&path)?;
        if let Some(from) = a.from_iteration {
            cfg.rank.from_iteration = from;
        }
        let table = rank_run(
            &a.run,
            &cfg,
            a.episodes.threads,
            a.episodes.assets.as_deref(),
        )?;
        println!("{table}");
        eprintln!("best policy in {}", a.run.join("best").display());
        return Ok(());
    }
    let target = Target::parse(&a.target)?;
    let case = Case {
        target,
        command: a.command,
    };
    let done = evaluate_snapshots(&a.run, a.from_iteration.unwrap_or(0), &case, &a.episodes)?;
    let results: Vec<Vec<&EvalResult>> = done.iter().map(|r| vec![&r.result]).collect();
    let best = best_snapshot(&results, a.min_success);
    if a.json {
        for r in &done {
            println!("{}", serde_json::to_string(r)?);
        }
    } else {
        println!(
            "{} on {} ({} envs, seed {}):",
            a.run.display(),
            case.label(),
            a.episodes.envs,
            a.episodes.seed
        );
        println!(
            "  snapshot   {}  mean (vx, vy, yaw rate)",
            COLUMNS.join("  ")
        );
        for (i, r) in done.iter().enumerate() {
            let mark = if Some(i) == best { "*" } else { " " };
            println!("{mark} {:<10} {}", r.snapshot, row(&r.result));
        }
    }
    if let Some(i) = best {
        let dir = a.run.join("snapshots").join(&done[i].snapshot);
        eprintln!("best: {}", dir.display());
    }
    Ok(())
}

/// How far `r`'s gait is from `goals` (`GaitGoals::shortfall`); an evaluation in which no
/// episode stepped misses them all.
fn gait_shortfall(goals: &drdp_rl::config::GaitGoals, r: &EvalResult) -> f64 {
    match &r.gait {
        Some(g) if g.walking_episodes > 0 => goals.shortfall(
            g.step_frequency_hz,
            g.stride_length_m,
            g.foot_clearance_m,
            g.double_support_fraction,
            g.step_time_asymmetry,
        ),
        _ => f64::INFINITY,
    }
}

/// The gait columns of the ranking table (the flat target's walk).
const GAIT_COLUMNS: [&str; 6] = [
    "steps/s",
    "stride m",
    "clearance m",
    "double support",
    "asymmetry",
    "gait shortfall",
];

/// What `RUN/best/ranking.json` holds.
#[derive(serde::Serialize)]
struct Ranking<'a> {
    best: &'a str,
    envs: usize,
    seed: u64,
    min_success: f64,
    /// The cases, in the order of each snapshot's results.
    cases: Vec<String>,
    /// Per snapshot, its result on each case.
    snapshots: Vec<(&'a str, Vec<&'a EvalResult>)>,
    /// Per snapshot, its own discriminator on its mean-action flat walking and on the clips
    /// (empty without AMP).
    discriminator: Vec<(&'a str, &'a Verdict)>,
}

/// The ranking at the end of `drdp expert train`: every snapshot (from `rank.from_iteration`
/// on) on every target and command of `cfg`,
/// the best one's policy copied to `RUN/best/policy/` with `ranking.json` and `ranking.md`
/// beside it (one commit: a kill leaves the old `best/` or the new one). Returns the table.
pub fn rank_run(
    run: &Path,
    expert: &ExpertConfig,
    threads: usize,
    assets: Option<&Path>,
) -> Result<String> {
    let cfg = &expert.rank;
    let episodes = Episodes {
        envs: cfg.envs,
        seed: cfg.seed,
        threads,
        assets: assets.map(Path::to_path_buf),
    };
    let mut cases: Vec<Case> = cfg
        .targets
        .iter()
        .map(|t| {
            Ok(Case {
                target: Target::parse(t)?,
                command: None,
            })
        })
        .collect::<Result<_>>()?;
    cases.extend(cfg.commands.iter().map(|&c| Case {
        target: Target::Flat,
        command: Some(c),
    }));
    let per_case: Vec<Vec<Ranked>> = cases
        .iter()
        .map(|c| evaluate_snapshots(run, cfg.from_iteration, c, &episodes))
        .collect::<Result<_>>()?;
    let names: Vec<&str> = per_case[0].iter().map(|r| r.snapshot.as_str()).collect();
    let results: Vec<Vec<&EvalResult>> = (0..names.len())
        .map(|i| per_case.iter().map(|rs| &rs[i].result).collect())
        .collect();
    // The gait goals judge the flat target's own walk (1 m/s ahead).
    let flat = cases
        .iter()
        .position(|c| c.target == Target::Flat && c.command.is_none());
    let shortfall: Vec<f64> = results
        .iter()
        .map(|rs| match (&cfg.gait, flat) {
            (Some(goals), Some(f)) => gait_shortfall(goals, rs[f]),
            _ => 0.0,
        })
        .collect();
    let best = best_snapshot_by_gait(&results, cfg.min_success, &shortfall)
        .expect("at least one snapshot");
    let judged = judge_snapshots(run, cfg.from_iteration, expert, &episodes)?;
    let mut table = format!(
        "{} snapshots of {} ({} envs per case, validation seed {}; best: lowest mean error — \
         tracking m/s + turn-rate error rad/s — with success ≥ {} on every case{})\n\n| snapshot |",
        names.len(),
        run.display(),
        cfg.envs,
        cfg.seed,
        cfg.min_success,
        match &cfg.gait {
            Some(g) => format!(
                ", first among those whose flat walk meets the gait goals ({}–{} steps/s, \
                 stride ≥ {} m, clearance ≥ {} m, double support {}–{}, asymmetry ≤ {})",
                g.step_frequency_hz[0],
                g.step_frequency_hz[1],
                g.min_stride_m,
                g.min_clearance_m,
                g.double_support[0],
                g.double_support[1],
                g.max_asymmetry
            ),
            None => String::new(),
        }
    );
    for c in &cases {
        for name in COLUMNS {
            table += &format!(" {} {name} |", c.label());
        }
    }
    let gait = cfg.gait.is_some().then_some(flat).flatten();
    if gait.is_some() {
        for name in GAIT_COLUMNS {
            table += &format!(" flat {name} |");
        }
    }
    if judged.is_some() {
        table += " D accuracy on mean actions | D style on mean actions |";
    }
    let judged_cols = if judged.is_some() { "---|---|" } else { "" };
    let gait_cols = "---|".repeat(if gait.is_some() {
        GAIT_COLUMNS.len()
    } else {
        0
    });
    table += &format!(
        "\n|---|{}{gait_cols}{judged_cols}\n",
        "---|".repeat(COLUMNS.len() * cases.len())
    );
    for (i, name) in names.iter().enumerate() {
        let mark = if i == best { " (best)" } else { "" };
        table += &format!("| {name}{mark} |");
        for r in &results[i] {
            for c in cells(r) {
                table += &format!(" {c} |");
            }
        }
        if let Some(f) = gait {
            match &results[i][f].gait {
                Some(g) => {
                    table += &format!(
                        " {:.2} | {:.3} | {:.3} | {:.3} | {:.3} |",
                        g.step_frequency_hz,
                        g.stride_length_m,
                        g.foot_clearance_m,
                        g.double_support_fraction,
                        g.step_time_asymmetry
                    )
                }
                None => table += " – | – | – | – | – |",
            }
            table += &format!(" {:.3} |", shortfall[i]);
        }
        if let Some(j) = &judged {
            let p = &j[i].result.policy;
            table += &format!(" {:.3} | {:.3} |", 1.0 - p.judged_reference, p.style_reward);
        }
        table += "\n";
    }
    if let Some(j) = &judged {
        table += &judged_summary(j);
    }
    let ranking = Ranking {
        best: names[best],
        envs: cfg.envs,
        seed: cfg.seed,
        min_success: cfg.min_success,
        cases: cases.iter().map(Case::label).collect(),
        snapshots: names.iter().copied().zip(results.iter().cloned()).collect(),
        discriminator: judged
            .iter()
            .flatten()
            .map(|j| (j.snapshot.as_str(), &j.result))
            .collect(),
    };
    let source = run.join("snapshots").join(names[best]).join("policy");
    drdp_run::atomic::commit_dir(&run.join("best"), |tmp| -> Result<()> {
        let policy = tmp.join("policy");
        std::fs::create_dir_all(&policy)?;
        for entry in std::fs::read_dir(&source).with_context(|| source.display().to_string())? {
            let entry = entry?;
            std::fs::copy(entry.path(), policy.join(entry.file_name()))
                .with_context(|| format!("copying {}", entry.path().display()))?;
        }
        drdp_run::atomic::write_file(
            &tmp.join("ranking.json"),
            serde_json::to_string_pretty(&ranking)?.as_bytes(),
        )?;
        drdp_run::atomic::write_file(&tmp.join("ranking.md"), table.as_bytes())?;
        Ok(())
    })?;
    Ok(table)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn result(success: f64, tracking: f64) -> EvalResult {
        serde_json::from_value(serde_json::json!({
            "target": "randomized", "policy": "x", "episodes": 1, "steps": 500,
            "success_rate": success, "success_rate_std": 0.0, "tracking": tracking,
            "tracking_std": 0.0, "smoothness": 0.0, "smoothness_std": 0.0,
            "mean_episode_length_s": 10.0
        }))
        .unwrap()
    }

    #[test]
    fn best_snapshot_tracks_best_among_the_successful_ones() {
        let rs = [result(0.97, 0.21), result(0.90, 0.15), result(0.99, 0.23)];
        let one: Vec<Vec<&EvalResult>> = rs.iter().map(|r| vec![r]).collect();
        assert_eq!(best_snapshot(&one, 0.95), Some(0));
        // None reaches the bar: the most successful one.
        assert_eq!(best_snapshot(&one, 0.995), Some(2));
        assert_eq!(best_snapshot(&[], 0.95), None);
    }

    #[test]
    fn best_snapshot_counts_the_turn_rate_error() {
        // Same linear tracking; snapshot 0 ignores a turning command (turn error 0.5).
        let mut stands = result(1.0, 0.10);
        (stands.turn_rate_error, stands.yaw_rate_error) = (0.5, 0.5);
        let mut turns = result(1.0, 0.12);
        (turns.turn_rate_error, turns.yaw_rate_error) = (0.1, 0.1);
        let rs = vec![vec![&stands], vec![&turns]];
        assert_eq!(best_snapshot(&rs, 0.95), Some(1));
        // A twist within the stride (yaw-rate error) does not count against a turn that
        // follows the command on average.
        let mut twists = result(1.0, 0.12);
        (twists.turn_rate_error, twists.yaw_rate_error) = (0.02, 0.6);
        let rs = vec![vec![&turns], vec![&twists]];
        assert_eq!(best_snapshot(&rs, 0.95), Some(1));
    }

    #[test]
    fn gait_goals_rank_first_among_the_successful_snapshots() {
        use drdp_rl::config::GaitGoals;
        let goals = GaitGoals::default();
        let gait = |f: f64, stride: f64| {
            serde_json::from_value::<drdp_eval::gait::GaitSummary>(serde_json::json!({
                "walking_episodes": 10, "step_frequency_hz": f, "stride_length_m": stride,
                "foot_clearance_m": 0.06, "double_support_fraction": 0.12,
                "step_time_asymmetry": 0.03
            }))
            .unwrap()
        };
        // 0: a shuffle that tracks best; 1: an H1 gait; 2: nearer the goals than 0; 3: falls.
        let mut rs = [
            result(1.0, 0.10),
            result(1.0, 0.14),
            result(1.0, 0.12),
            result(0.5, 0.05),
        ];
        for (r, g) in rs
            .iter_mut()
            .zip([(5.8, 0.32), (2.5, 0.78), (3.4, 0.6), (2.5, 0.8)])
        {
            r.gait = Some(gait(g.0, g.1));
        }
        let sf: Vec<f64> = rs.iter().map(|r| gait_shortfall(&goals, r)).collect();
        assert!(sf[0] > sf[2] && sf[2] > 0.0, "{sf:?}");
        assert_eq!((sf[1], sf[3]), (0.0, 0.0));
        let one: Vec<Vec<&EvalResult>> = rs.iter().map(|r| vec![r]).collect();
        assert_eq!(best_snapshot_by_gait(&one, 0.95, &sf), Some(1));
        // Without the H1 gait: the nearest to the goals, not the best tracker.
        assert_eq!(best_snapshot_by_gait(&one[..1], 0.95, &sf[..1]), Some(0));
        let no_h1 = vec![one[0].clone(), one[2].clone()];
        assert_eq!(
            best_snapshot_by_gait(&no_h1, 0.95, &[sf[0], sf[2]]),
            Some(1)
        );
        // No gait at all (it stood): the largest miss.
        let mut stood = result(1.0, 0.5);
        stood.gait = None;
        assert!(gait_shortfall(&goals, &stood) > sf[0]);
        // Without goals the ranking is as before.
        assert_eq!(best_snapshot(&one, 0.95), Some(0));
    }

    #[test]
    fn best_snapshot_needs_every_target() {
        // Snapshot 0 tracks best on flat but fails the randomized bar; 1 passes both.
        let (f0, r0) = (result(1.0, 0.10), result(0.80, 0.20));
        let (f1, r1) = (result(1.0, 0.15), result(0.96, 0.25));
        let (f2, r2) = (result(1.0, 0.30), result(0.99, 0.30));
        let both = vec![vec![&f0, &r0], vec![&f1, &r1], vec![&f2, &r2]];
        assert_eq!(best_snapshot(&both, 0.95), Some(1));
        // Nobody reaches 0.995 on both: the highest worst-case success.
        assert_eq!(best_snapshot(&both, 0.995), Some(2));
    }
}
