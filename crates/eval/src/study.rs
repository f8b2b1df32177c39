//! The study (SPEC §5, paper §5): a preset names the grid — collection setups × dataset sizes
//! × training seeds × evaluation targets — and this module expands it into stages with their
//! commands, their outputs and their completion markers. Executing the stages (in order, in
//! parallel, or as Slurm array tasks) is the binary's job; every stage is an idempotent `drdp`
//! command whose output is written atomically, so a killed study rerun with the same command
//! skips what is finished and redoes the rest.
//!
//! Study folder:
//! ```text
//! STUDY/study.json                 the resolved preset (a rerun must match it)
//! STUDY/dp.toml                    the diffusion-policy training config every cell uses
//! STUDY/data/<setup>-<size>/       datasets (drdp collect; complete when manifest says so)
//! STUDY/dp/<setup>-<size>-s<seed>/ diffusion policies (drdp dp train; train_done.json)
//! STUDY/eval/<cell>-<target>.json  evaluations (drdp dp|expert eval --json)
//! STUDY/results.csv, results.json  the merged table
//! ```
use crate::evaluate::EvalResult;
use crate::metrics::Summary;
use crate::target::Target;
use drdp_data::Setup;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct StudyError(pub String);

impl From<drdp_run::RunError> for StudyError {
    fn from(e: drdp_run::RunError) -> StudyError {
        StudyError(e.to_string())
    }
}

fn err(path: &Path, msg: impl std::fmt::Display) -> StudyError {
    StudyError(format!("{}: {msg}", path.display()))
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyPreset {
    pub name: String,
    /// The expert that collects every dataset (relative paths: to the preset's folder).
    pub expert: PathBuf,
    /// Collection setups, by name (SPEC §5: the 8 of the paper).
    pub setups: Vec<String>,
    /// Dataset sizes: 500K, 2M, 8M or numbers of transitions.
    pub sizes: Vec<String>,
    /// The paper's size each entry of `sizes` stands for, in order (500K, 2M, 8M), so the
    /// report can set a scaled-down study beside the paper's tables. Empty: a size stands for
    /// the paper's size of the same name, if any.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub paper_sizes: Vec<String>,
    /// Diffusion-policy training seeds (the paper: 3).
    pub seeds: Vec<u64>,
    /// Evaluation targets: flat, randomized.
    pub targets: Vec<String>,
    /// Stages run at once when `drdp study` is given no `--jobs` (each with the threads its
    /// section names). It does not change any number, so a study folder does not record it.
    #[serde(default, skip_serializing)]
    pub jobs: Option<usize>,
    #[serde(default)]
    pub collect: CollectSection,
    pub dp: DpSection,
    #[serde(default)]
    pub eval: EvalSection,
    #[serde(default)]
    pub slurm: SlurmSection,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CollectSection {
    /// One collection seed for every dataset (the paper collects each dataset once).
    pub seed: u64,
    pub envs: usize,
    pub threads: usize,
    pub transitions_per_file: u64,
}

impl Default for CollectSection {
    fn default() -> Self {
        CollectSection {
            seed: 0,
            envs: 64,
            threads: 2,
            transitions_per_file: 250_000,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DpSection {
    /// Training config (keys of drdp_diffusion::trainer::TrainConfig), relative to the preset.
    pub config: PathBuf,
    #[serde(default = "two")]
    pub threads: usize,
    /// `drdp dp train --device`: cpu, cuda or auto.
    #[serde(default = "cpu")]
    pub device: String,
}

fn two() -> usize {
    2
}

fn cpu() -> String {
    "cpu".into()
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EvalSection {
    /// Environments per evaluation (SPEC §5: 100).
    pub envs: usize,
    /// DDIM steps of the diffusion policies at evaluation.
    pub ddim_steps: usize,
    pub seed: u64,
    pub threads: usize,
}

impl Default for EvalSection {
    fn default() -> Self {
        EvalSection {
            envs: 100,
            ddim_steps: 10,
            seed: 0,
            threads: 2,
        }
    }
}

/// Resources asked of Slurm per array task (`drdp study --slurm`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SlurmSection {
    pub cpus_per_task: usize,
    pub mem: String,
    pub collect_time: String,
    pub train_time: String,
    pub eval_time: String,
    /// GPUs per training task (0: CPU training).
    pub train_gpus: usize,
    /// Extra `#SBATCH` lines (partition, account, …), written verbatim.
    pub extra: Vec<String>,
}

impl Default for SlurmSection {
    fn default() -> Self {
        SlurmSection {
            cpus_per_task: 8,
            mem: "32G".into(),
            collect_time: "02:00:00".into(),
            train_time: "24:00:00".into(),
            eval_time: "01:00:00".into(),
            train_gpus: 1,
            extra: Vec::new(),
        }
    }
}

impl StudyPreset {
    /// Our size label → the paper's size it stands for (`paper_sizes`, or the same name).
    pub fn paper_size_map(&self) -> std::collections::BTreeMap<String, String> {
        self.sizes
            .iter()
            .enumerate()
            .filter_map(|(i, s)| {
                let p = self.paper_sizes.get(i).cloned().or_else(|| {
                    crate::compare::PAPER_SIZES
                        .contains(&s.as_str())
                        .then(|| s.clone())
                })?;
                Some((s.clone(), p))
            })
            .collect()
    }

    /// Reads and validates a preset; relative paths are resolved against its folder.
    pub fn from_file(path: &Path) -> Result<StudyPreset, StudyError> {
        let text = std::fs::read_to_string(path).map_err(|e| err(path, e))?;
        let mut p: StudyPreset = toml::from_str(&text)
            .map_err(|e| err(path, e.to_string().trim().replace('\n', " ")))?;
        let base = path.parent().unwrap_or(Path::new("."));
        let abs = |p: &Path| -> PathBuf {
            let j = if p.is_absolute() {
                p.to_path_buf()
            } else {
                base.join(p)
            };
            std::fs::canonicalize(&j).unwrap_or(j)
        };
        p.expert = abs(&p.expert);
        p.dp.config = abs(&p.dp.config);
        p.validate().map_err(|m| err(path, m))?;
        Ok(p)
    }

    pub fn validate(&self) -> Result<(), String> {
        for (key, n) in [
            ("setups", self.setups.len()),
            ("sizes", self.sizes.len()),
            ("seeds", self.seeds.len()),
            ("targets", self.targets.len()),
        ] {
            if n == 0 {
                return Err(format!("`{key}` is empty; list at least one"));
            }
        }
        for s in &self.setups {
            Setup::parse(s).map_err(|e| format!("setups: {e}"))?;
        }
        for s in &self.sizes {
            drdp_data::parse_size(s).map_err(|e| format!("sizes: {e}"))?;
        }
        for t in &self.targets {
            Target::parse(t).map_err(|e| format!("targets: {e}"))?;
        }
        if !self.paper_sizes.is_empty() {
            if self.paper_sizes.len() != self.sizes.len() {
                return Err(format!(
                    "`paper_sizes` has {} entries for {} sizes; give one per size, in order",
                    self.paper_sizes.len(),
                    self.sizes.len()
                ));
            }
            for p in &self.paper_sizes {
                if !crate::compare::PAPER_SIZES.contains(&p.as_str()) {
                    return Err(format!(
                        "paper_sizes: `{p}` is not one of the paper's sizes {:?}",
                        crate::compare::PAPER_SIZES
                    ));
                }
            }
        }
        let dup = |v: Vec<String>| {
            let mut s = v.clone();
            s.sort();
            s.dedup();
            s.len() != v.len()
        };
        if dup(self.setups.clone())
            || dup(self.sizes.clone())
            || dup(self.targets.clone())
            || dup(self.seeds.iter().map(|s| s.to_string()).collect())
        {
            return Err("setups, sizes, seeds and targets must not repeat an entry".into());
        }
        if self.jobs == Some(0) {
            return Err("`jobs` must be ≥ 1".into());
        }
        for (key, v) in [
            ("collect.envs", self.collect.envs),
            ("collect.threads", self.collect.threads),
            ("dp.threads", self.dp.threads),
            ("eval.envs", self.eval.envs),
            ("eval.ddim_steps", self.eval.ddim_steps),
            ("eval.threads", self.eval.threads),
        ] {
            if v == 0 {
                return Err(format!("`{key}` must be ≥ 1"));
            }
        }
        if self.collect.transitions_per_file == 0 {
            return Err("`collect.transitions_per_file` must be ≥ 1".into());
        }
        Ok(())
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct DatasetCell {
    pub id: String,
    pub setup: Setup,
    pub size: u64,
    pub size_label: String,
}

#[derive(Debug, Clone, PartialEq)]
pub struct TrainCell {
    pub id: String,
    pub dataset: usize,
    pub seed: u64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Evaluated {
    Expert,
    Dp(usize),
}

#[derive(Debug, Clone, PartialEq)]
pub struct EvalCell {
    pub id: String,
    pub policy: Evaluated,
    pub target: Target,
}

/// One unit of work.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stage {
    Collect(usize),
    Train(usize),
    Eval(usize),
}

impl Stage {
    /// Its index in its kind's list (the Slurm array index).
    pub fn index(self) -> usize {
        match self {
            Stage::Collect(i) | Stage::Train(i) | Stage::Eval(i) => i,
        }
    }
}

/// The expanded grid: datasets (setup × size), policies (dataset × seed) and evaluations
/// (policy × target, plus the expert on every target), in a fixed order.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    pub datasets: Vec<DatasetCell>,
    pub trains: Vec<TrainCell>,
    pub evals: Vec<EvalCell>,
}

impl Grid {
    pub fn expand(p: &StudyPreset) -> Result<Grid, StudyError> {
        let mut datasets = Vec::new();
        for label in &p.sizes {
            let size = drdp_data::parse_size(label).map_err(|e| StudyError(e.to_string()))?;
            for s in &p.setups {
                let setup = Setup::parse(s).map_err(|e| StudyError(e.to_string()))?;
                datasets.push(DatasetCell {
                    id: format!("{}-{}", setup.name(), label),
                    setup,
                    size,
                    size_label: label.clone(),
                });
            }
        }
        let mut trains = Vec::new();
        for (d, ds) in datasets.iter().enumerate() {
            for &seed in &p.seeds {
                trains.push(TrainCell {
                    id: format!("{}-s{seed}", ds.id),
                    dataset: d,
                    seed,
                });
            }
        }
        let targets: Vec<Target> = p
            .targets
            .iter()
            .map(|t| Target::parse(t).map_err(|e| StudyError(e.to_string())))
            .collect::<Result<_, _>>()?;
        let mut evals = Vec::new();
        for &target in &targets {
            evals.push(EvalCell {
                id: format!("expert-{}", target.name()),
                policy: Evaluated::Expert,
                target,
            });
        }
        for (t, tc) in trains.iter().enumerate() {
            for &target in &targets {
                evals.push(EvalCell {
                    id: format!("{}-{}", tc.id, target.name()),
                    policy: Evaluated::Dp(t),
                    target,
                });
            }
        }
        Ok(Grid {
            datasets,
            trains,
            evals,
        })
    }

    /// Every stage in an order that respects the dependencies, cell by cell: the expert's
    /// evaluations, then per dataset its collection, its policies' trainings and their
    /// evaluations. A study stopped part-way thus leaves whole table cells finished (whose
    /// evaluation files alone let a later run skip them; see `Study::needed`), not a layer of
    /// datasets with nothing evaluated.
    pub fn stages(&self) -> Vec<Stage> {
        let mut out: Vec<Stage> = (0..self.evals.len())
            .filter(|&e| self.evals[e].policy == Evaluated::Expert)
            .map(Stage::Eval)
            .collect();
        for d in 0..self.datasets.len() {
            out.push(Stage::Collect(d));
            for t in (0..self.trains.len()).filter(|&t| self.trains[t].dataset == d) {
                out.push(Stage::Train(t));
                out.extend(
                    (0..self.evals.len())
                        .filter(|&e| self.evals[e].policy == Evaluated::Dp(t))
                        .map(Stage::Eval),
                );
            }
        }
        out
    }

    /// The stage kind's name, as `--stage` takes it.
    pub fn kind(s: Stage) -> &'static str {
        match s {
            Stage::Collect(_) => "collect",
            Stage::Train(_) => "train",
            Stage::Eval(_) => "eval",
        }
    }

    /// Every stage of a kind ("collect", "train", "eval"), by grid index; `None` for another
    /// name.
    pub fn stages_of(&self, kind: &str) -> Option<Vec<Stage>> {
        Some(match kind {
            "collect" => (0..self.datasets.len()).map(Stage::Collect).collect(),
            "train" => (0..self.trains.len()).map(Stage::Train).collect(),
            "eval" => (0..self.evals.len()).map(Stage::Eval).collect(),
            _ => return None,
        })
    }

    /// The stage that must be finished before `s` can start.
    pub fn dependency(&self, s: Stage) -> Option<Stage> {
        match s {
            Stage::Collect(_) => None,
            Stage::Train(i) => Some(Stage::Collect(self.trains[i].dataset)),
            Stage::Eval(i) => match self.evals[i].policy {
                Evaluated::Expert => None,
                Evaluated::Dp(t) => Some(Stage::Train(t)),
            },
        }
    }

    pub fn label(&self, s: Stage) -> String {
        match s {
            Stage::Collect(i) => format!("collect {}", self.datasets[i].id),
            Stage::Train(i) => format!("train {}", self.trains[i].id),
            Stage::Eval(i) => format!("eval {}", self.evals[i].id),
        }
    }
}

/// A study folder with its resolved preset and grid.
pub struct Study {
    pub dir: PathBuf,
    pub preset: StudyPreset,
    pub grid: Grid,
}

/// A stage as a command line of the `drdp` binary; `stdout_to`: the file its stdout (one JSON
/// object) is written to, atomically, when it succeeds.
#[derive(Debug, Clone, PartialEq)]
pub struct StageCommand {
    pub args: Vec<String>,
    pub stdout_to: Option<PathBuf>,
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

impl Study {
    /// Opens (or creates) the study folder: a new folder records the preset; an existing one
    /// must hold the same preset (otherwise its results would mix two studies).
    pub fn open(dir: &Path, preset: StudyPreset) -> Result<Study, StudyError> {
        let grid = Grid::expand(&preset)?;
        std::fs::create_dir_all(dir).map_err(|e| err(dir, format!("cannot create: {e}")))?;
        let dir = std::fs::canonicalize(dir).map_err(|e| err(dir, e))?;
        let rec = dir.join("study.json");
        let dp_cfg =
            std::fs::read_to_string(&preset.dp.config).map_err(|e| err(&preset.dp.config, e))?;
        if rec.exists() {
            let text = std::fs::read_to_string(&rec).map_err(|e| err(&rec, e))?;
            let mut old: StudyPreset = serde_json::from_str(&text)
                .map_err(|e| err(&rec, format!("malformed study record: {e}")))?;
            old.jobs = preset.jobs;
            if old != preset {
                return Err(err(
                    &dir,
                    format!(
                        "already holds a different study (`{}`); use another --out or delete it",
                        old.name
                    ),
                ));
            }
            let old_cfg = std::fs::read_to_string(dir.join("dp.toml")).unwrap_or_default();
            if old_cfg != dp_cfg {
                return Err(err(
                    &preset.dp.config,
                    format!(
                        "differs from the copy in {} the study was started with; use another --out or delete it",
                        dir.join("dp.toml").display()
                    ),
                ));
            }
        } else {
            write_atomic(&dir.join("dp.toml"), dp_cfg.as_bytes())?;
            let text = serde_json::to_string_pretty(&preset).expect("json");
            write_atomic(&rec, text.as_bytes())?;
        }
        Ok(Study { dir, preset, grid })
    }

    /// An existing study folder as its record (`study.json`) describes it: for `--status`,
    /// which needs no preset file.
    pub fn load(dir: &Path) -> Result<Study, StudyError> {
        let rec = dir.join("study.json");
        let text = std::fs::read_to_string(&rec)
            .map_err(|e| err(&rec, format!("not a study folder ({e})")))?;
        let preset: StudyPreset = serde_json::from_str(&text)
            .map_err(|e| err(&rec, format!("malformed study record: {e}")))?;
        let grid = Grid::expand(&preset)?;
        let dir = std::fs::canonicalize(dir).map_err(|e| err(dir, e))?;
        Ok(Study { dir, preset, grid })
    }

    pub fn dataset_dir(&self, i: usize) -> PathBuf {
        self.dir.join("data").join(&self.grid.datasets[i].id)
    }

    pub fn dp_dir(&self, i: usize) -> PathBuf {
        self.dir.join("dp").join(&self.grid.trains[i].id)
    }

    pub fn eval_file(&self, i: usize) -> PathBuf {
        self.dir
            .join("eval")
            .join(format!("{}.json", self.grid.evals[i].id))
    }

    /// The stages of `stages` that still have to run: an evaluation whose result is missing,
    /// a training some missing evaluation needs (and whose completion marker is missing), a
    /// collection some such training needs. So a finished cell is never redone, even when
    /// its dataset or checkpoint was deleted to free disk or was never copied to this machine.
    pub fn needed(&self, stages: &[Stage]) -> Vec<Stage> {
        let g = &self.grid;
        let eval_missing: Vec<bool> = (0..g.evals.len())
            .map(|e| !self.is_done(Stage::Eval(e)))
            .collect();
        let train_needed: Vec<bool> = (0..g.trains.len())
            .map(|t| {
                !self.is_done(Stage::Train(t))
                    && (0..g.evals.len())
                        .any(|e| eval_missing[e] && g.evals[e].policy == Evaluated::Dp(t))
            })
            .collect();
        let collect_needed: Vec<bool> = (0..g.datasets.len())
            .map(|d| {
                !self.is_done(Stage::Collect(d))
                    && (0..g.trains.len()).any(|t| train_needed[t] && g.trains[t].dataset == d)
            })
            .collect();
        stages
            .iter()
            .copied()
            .filter(|s| match *s {
                Stage::Collect(d) => collect_needed[d],
                Stage::Train(t) => train_needed[t],
                Stage::Eval(e) => eval_missing[e],
            })
            .collect()
    }

    /// Whether a stage's output is complete on disk.
    pub fn is_done(&self, st: Stage) -> bool {
        match st {
            Stage::Collect(i) => drdp_data::collect::read_manifest(&self.dataset_dir(i))
                .ok()
                .flatten()
                .is_some_and(|m| m.complete),
            Stage::Train(i) => drdp_run::marker::is_set(&self.dp_dir(i), TRAIN_DONE),
            Stage::Eval(i) => read_eval(&self.eval_file(i)).is_ok(),
        }
    }

    pub fn command(&self, st: Stage) -> StageCommand {
        let p = &self.preset;
        match st {
            Stage::Collect(i) => {
                let d = &self.grid.datasets[i];
                StageCommand {
                    args: vec![
                        "collect".into(),
                        "--expert".into(),
                        s(&p.expert),
                        "--setup".into(),
                        d.setup.name().into(),
                        "--size".into(),
                        d.size.to_string(),
                        "--seed".into(),
                        p.collect.seed.to_string(),
                        "--envs".into(),
                        p.collect.envs.to_string(),
                        "--threads".into(),
                        p.collect.threads.to_string(),
                        "--transitions-per-file".into(),
                        p.collect.transitions_per_file.to_string(),
                        "--out".into(),
                        s(&self.dataset_dir(i)),
                    ],
                    stdout_to: None,
                }
            }
            Stage::Train(i) => {
                let t = &self.grid.trains[i];
                StageCommand {
                    args: vec![
                        "dp".into(),
                        "train".into(),
                        "--dataset".into(),
                        s(&self.dataset_dir(t.dataset)),
                        "--config".into(),
                        s(&self.dir.join("dp.toml")),
                        "--seed".into(),
                        t.seed.to_string(),
                        "--threads".into(),
                        p.dp.threads.to_string(),
                        "--device".into(),
                        p.dp.device.clone(),
                        "--out".into(),
                        s(&self.dp_dir(i)),
                        "--resume".into(),
                    ],
                    stdout_to: None,
                }
            }
            Stage::Eval(i) => {
                let e = &self.grid.evals[i];
                let mut args: Vec<String> = match e.policy {
                    Evaluated::Expert => vec![
                        "expert".into(),
                        "eval".into(),
                        "--checkpoint".into(),
                        s(&p.expert),
                    ],
                    Evaluated::Dp(t) => vec![
                        "dp".into(),
                        "eval".into(),
                        "--checkpoint".into(),
                        s(&self.dp_dir(t)),
                        "--ddim-steps".into(),
                        p.eval.ddim_steps.to_string(),
                    ],
                };
                args.extend([
                    "--target".into(),
                    e.target.name().into(),
                    "--envs".into(),
                    p.eval.envs.to_string(),
                    "--seed".into(),
                    p.eval.seed.to_string(),
                    "--threads".into(),
                    p.eval.threads.to_string(),
                    "--json".into(),
                ]);
                StageCommand {
                    args,
                    stdout_to: Some(self.eval_file(i)),
                }
            }
        }
    }

    /// Appends one line to `timings.jsonl`: the stage, its kind, its wall time and how many
    /// stages ran at once (the times of a `--jobs 2` run share the cores).
    pub fn record_timing(
        &self,
        st: Stage,
        seconds: f64,
        jobs: usize,
        drdp: &str,
    ) -> Result<(), StudyError> {
        let line = StageTiming {
            stage: self.grid.label(st),
            kind: Grid::kind(st).into(),
            seconds,
            jobs,
            drdp: drdp.into(),
            transitions: match st {
                Stage::Collect(d) => Some(self.grid.datasets[d].size),
                _ => None,
            },
        };
        Ok(drdp_run::metrics::append_to(
            &self.dir.join(TIMINGS),
            &line,
        )?)
    }

    /// Reads every finished evaluation into result rows (unfinished ones are left out).
    pub fn results(&self) -> Vec<ResultRow> {
        let mut rows = Vec::new();
        for (i, e) in self.grid.evals.iter().enumerate() {
            let Ok(r) = read_eval(&self.eval_file(i)) else {
                continue;
            };
            let (setup, size, seed) = match e.policy {
                Evaluated::Expert => (None, None, None),
                Evaluated::Dp(t) => {
                    let tc = &self.grid.trains[t];
                    let d = &self.grid.datasets[tc.dataset];
                    (
                        Some(d.setup.name().to_string()),
                        Some(d.size_label.clone()),
                        Some(tc.seed),
                    )
                }
            };
            rows.push(ResultRow {
                policy: match e.policy {
                    Evaluated::Expert => PolicyKind::Expert,
                    Evaluated::Dp(_) => PolicyKind::Dp,
                },
                setup,
                size,
                seed,
                target: e.target.name().into(),
                success_rate: r.metrics.success_rate,
                tracking: r.metrics.tracking,
                smoothness: r.metrics.smoothness,
                episodes: r.episodes,
                mean_episode_steps: r.mean_episode_length_s / e.target.policy_dt_s(),
            });
        }
        rows
    }

    /// Writes results.csv (one row per evaluation) and results.json (rows and the per-cell
    /// mean ± std over seeds), atomically.
    pub fn write_results(&self) -> Result<Vec<CellResult>, StudyError> {
        let rows = self.results();
        let cells = aggregate(&rows);
        write_atomic(&self.dir.join("results.csv"), rows_csv(&rows).as_bytes())?;
        let j = serde_json::json!({
            "study": self.preset.name,
            "paper_sizes": self.preset.paper_size_map(),
            "rows": rows,
            "cells": cells,
        });
        write_atomic(
            &self.dir.join("results.json"),
            serde_json::to_string_pretty(&j).expect("json").as_bytes(),
        )?;
        Ok(cells)
    }
}

/// One stage's wall time (`timings.jsonl`, one line per finished stage).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageTiming {
    pub stage: String,
    pub kind: String,
    pub seconds: f64,
    pub jobs: usize,
    /// The drdp commit that ran the stage (`drdp --version`), so a study resumed with another
    /// binary shows it.
    #[serde(default)]
    pub drdp: String,
    /// A collection's dataset size (for transitions per second).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub transitions: Option<u64>,
}

pub const TIMINGS: &str = "timings.jsonl";

/// The stage timings of a study folder (lines that do not parse — a torn last line after a
/// kill — are skipped).
pub fn read_timings(dir: &Path) -> Vec<StageTiming> {
    std::fs::read_to_string(dir.join(TIMINGS))
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

/// Written by `drdp dp train` when the last step's checkpoint is on disk.
pub use drdp_run::marker::TRAIN_DONE;

pub fn read_eval(path: &Path) -> Result<EvalResult, StudyError> {
    let text = std::fs::read_to_string(path).map_err(|e| err(path, e))?;
    serde_json::from_str(&text).map_err(|e| err(path, format!("not an evaluation result: {e}")))
}

/// Atomic (temp name, fsync, rename): readers never see a partial file.
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), StudyError> {
    Ok(drdp_run::atomic::write_file(path, bytes)?)
}

/// Which kind of policy a result row is of. JSON: `"expert"` or `"dp"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PolicyKind {
    Expert,
    Dp,
}

impl PolicyKind {
    pub fn name(self) -> &'static str {
        match self {
            PolicyKind::Expert => "expert",
            PolicyKind::Dp => "dp",
        }
    }
}

/// One evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResultRow {
    pub policy: PolicyKind,
    pub setup: Option<String>,
    pub size: Option<String>,
    pub seed: Option<u64>,
    pub target: String,
    pub success_rate: f64,
    pub tracking: f64,
    pub smoothness: f64,
    pub episodes: usize,
    /// Control steps the episodes ran on average (500 when none falls): smoothness is a sum
    /// over them, so a policy that falls early looks smooth unless divided by this.
    #[serde(default)]
    pub mean_episode_steps: f64,
}

impl ResultRow {
    /// Successful episodes (the success rate is a fraction of whole episodes).
    pub fn successes(&self) -> u64 {
        (self.success_rate * self.episodes as f64).round() as u64
    }

    /// Σ‖a_t − a_{t−1}‖² per control step actually run.
    pub fn smoothness_per_step(&self) -> f64 {
        self.smoothness / self.mean_episode_steps.max(1.0)
    }
}

/// A table cell: one (target, setup, size), mean ± std over its seeds. The expert has
/// setup and size `None`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CellResult {
    pub target: String,
    pub setup: Option<String>,
    pub size: Option<String>,
    pub seeds: usize,
    #[serde(flatten)]
    pub summary: Summary,
    /// Successful episodes and episodes, pooled over the seeds (for a binomial interval).
    #[serde(default)]
    pub successes: u64,
    #[serde(default)]
    pub episodes: u64,
    /// Smoothness per control step run: mean ± std over seeds.
    #[serde(default)]
    pub smoothness_per_step: f64,
    #[serde(default)]
    pub smoothness_per_step_std: f64,
}

/// Groups rows by (target, setup, size) in first-seen order; mean ± std over seeds.
pub fn aggregate(rows: &[ResultRow]) -> Vec<CellResult> {
    let mut keys: Vec<(String, Option<String>, Option<String>)> = Vec::new();
    for r in rows {
        let k = (r.target.clone(), r.setup.clone(), r.size.clone());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    keys.into_iter()
        .map(|(target, setup, size)| {
            let mine: Vec<&ResultRow> = rows
                .iter()
                .filter(|r| r.target == target && r.setup == setup && r.size == size)
                .collect();
            let per_seed: Vec<Summary> = mine
                .iter()
                .map(|r| Summary {
                    success_rate: r.success_rate,
                    tracking: r.tracking,
                    smoothness: r.smoothness,
                    ..Summary::default()
                })
                .collect();
            let per_step: Vec<f64> = mine.iter().map(|r| r.smoothness_per_step()).collect();
            let (sps, sps_std) = crate::metrics::mean_std(&per_step);
            CellResult {
                target,
                setup,
                size,
                seeds: per_seed.len(),
                summary: Summary::over_seeds(&per_seed),
                successes: mine.iter().map(|r| r.successes()).sum(),
                episodes: mine.iter().map(|r| r.episodes as u64).sum(),
                smoothness_per_step: sps,
                smoothness_per_step_std: sps_std,
            }
        })
        .collect()
}

fn rows_csv(rows: &[ResultRow]) -> String {
    let mut out = String::from(
        "policy,setup,size,seed,target,success_rate,tracking,smoothness,episodes,mean_episode_steps\n",
    );
    for r in rows {
        out += &format!(
            "{},{},{},{},{},{},{},{},{},{}\n",
            r.policy.name(),
            r.setup.as_deref().unwrap_or(""),
            r.size.as_deref().unwrap_or(""),
            r.seed.map(|s| s.to_string()).unwrap_or_default(),
            r.target,
            r.success_rate,
            r.tracking,
            r.smoothness,
            r.episodes,
            r.mean_episode_steps
        );
    }
    out
}

/// A study's merged results as the report reads them (results.json).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Results {
    pub study: String,
    /// Our size label → the paper's (see `StudyPreset::paper_sizes`).
    #[serde(default)]
    pub paper_sizes: std::collections::BTreeMap<String, String>,
    pub rows: Vec<ResultRow>,
    pub cells: Vec<CellResult>,
}

/// Reads results.json back (the report's input).
pub fn read_results(dir: &Path) -> Result<Results, StudyError> {
    let p = dir.join("results.json");
    let text = std::fs::read_to_string(&p).map_err(|e| {
        err(
            &p,
            format!("{e}; run `drdp study` first (it writes this file)"),
        )
    })?;
    serde_json::from_str(&text).map_err(|e| err(&p, format!("malformed results: {e}")))
}
