//! The study's grid, its resume markers, and the Slurm scripts, without running any stage.
use drdp_eval::study::{Evaluated, Grid, Stage, Study, StudyPreset, TRAIN_DONE};
use std::path::Path;

fn preset(dir: &Path, setups: &str) -> std::path::PathBuf {
    std::fs::write(dir.join("dp.toml"), "steps = 10\n").unwrap();
    let p = dir.join("study.toml");
    std::fs::write(
        &p,
        format!(
            "name = \"t\"\nexpert = \"expert\"\nsetups = [{setups}]\nsizes = [\"1K\", \"2M\"]\n\
             seeds = [1, 2, 3]\ntargets = [\"flat\", \"randomized\"]\n[dp]\nconfig = \"dp.toml\"\n"
        ),
    )
    .unwrap();
    p
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("drdp-grid-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn a_grid_of_8_setups_2_sizes_3_seeds_2_targets_expands_in_dependency_order() {
    let d = tmp("paper");
    let all = "\"none\", \"dynamics\", \"perturbations\", \"terrain\", \"scales\", \"init-state\", \"terrain+perturbations\", \"all\"";
    let p = StudyPreset::from_file(&preset(&d, all)).unwrap();
    let g = Grid::expand(&p).unwrap();
    assert_eq!(g.datasets.len(), 8 * 2);
    assert_eq!(g.trains.len(), 8 * 2 * 3);
    assert_eq!(g.evals.len(), 2 + 8 * 2 * 3 * 2);
    // Ids are unique and readable.
    let mut ids: Vec<&str> = g.trains.iter().map(|t| t.id.as_str()).collect();
    ids.sort();
    ids.dedup();
    assert_eq!(ids.len(), g.trains.len());
    assert!(g
        .trains
        .iter()
        .any(|t| t.id == "terrain+perturbations-2M-s3"));
    // Dependencies: train ← its dataset, eval ← its policy, expert evals ← nothing.
    let t = g.trains.iter().position(|t| t.id == "all-1K-s2").unwrap();
    assert_eq!(g.datasets[g.trains[t].dataset].id, "all-1K");
    assert_eq!(
        g.dependency(Stage::Train(t)),
        Some(Stage::Collect(g.trains[t].dataset))
    );
    assert_eq!(g.dependency(Stage::Eval(0)), None);
    assert!(matches!(g.evals[0].policy, Evaluated::Expert));
    let order = g.stages();
    for (k, s) in order.iter().enumerate() {
        if let Some(dep) = g.dependency(*s) {
            assert!(order[..k].contains(&dep), "{s:?} before its dependency");
        }
    }
}

#[test]
fn bad_presets_get_a_message_naming_the_key() {
    let d = tmp("bad");
    let e = StudyPreset::from_file(&preset(&d, "\"none\", \"gravity\"")).unwrap_err();
    assert!(
        e.to_string().contains("setups") && e.to_string().contains("gravity"),
        "{e}"
    );
    let e = StudyPreset::from_file(&preset(&d, "")).unwrap_err();
    assert!(e.to_string().contains("`setups` is empty"), "{e}");
    let p = d.join("typo.toml");
    std::fs::write(&p, "name = \"t\"\nexpert = \"e\"\nsetup = [\"none\"]\n").unwrap();
    let e = StudyPreset::from_file(&p).unwrap_err();
    assert!(
        e.to_string().contains("typo.toml") && e.to_string().contains("setup"),
        "{e}"
    );
}

#[test]
fn a_study_folder_keeps_its_preset_and_markers_say_what_is_done() {
    let d = tmp("open");
    let p = StudyPreset::from_file(&preset(&d, "\"none\"")).unwrap();
    let dir = d.join("study");
    let s = Study::open(&dir, p.clone()).unwrap();
    assert!(
        !s.is_done(Stage::Train(0)) && !s.is_done(Stage::Eval(0)) && !s.is_done(Stage::Collect(0))
    );
    std::fs::create_dir_all(s.dp_dir(0)).unwrap();
    std::fs::write(s.dp_dir(0).join(TRAIN_DONE), "{}").unwrap();
    assert!(s.is_done(Stage::Train(0)));
    // An evaluation counts only when its file parses.
    std::fs::create_dir_all(s.eval_file(0).parent().unwrap()).unwrap();
    std::fs::write(s.eval_file(0), "{\"trunc").unwrap();
    assert!(!s.is_done(Stage::Eval(0)));
    // Reopening with the same preset is fine; with another grid it is refused.
    Study::open(&dir, p.clone()).unwrap();
    let mut q = p;
    q.seeds = vec![9];
    let e = Study::open(&dir, q)
        .err()
        .expect("different study")
        .to_string();
    assert!(e.contains("different study"), "{e}");
    // The commands are the CLI's, with the study's paths.
    let c = s.command(Stage::Eval(2));
    assert_eq!(&c.args[..2], &["dp".to_string(), "eval".to_string()]);
    assert!(c.args.contains(&"--json".to_string()));
    assert_eq!(c.stdout_to.as_deref(), Some(s.eval_file(2).as_path()));
}

#[test]
fn slurm_scripts_are_well_formed_and_cover_every_cell() {
    let d = tmp("slurm");
    let p = StudyPreset::from_file(&preset(&d, "\"none\", \"all\"")).unwrap();
    let s = Study::open(&d.join("study"), p).unwrap();
    let out = d.join("slurm");
    let files =
        drdp_eval::slurm::write_slurm(&s, &out, Path::new("/opt/drdp"), &d.join("study.toml"))
            .unwrap()
            .files;
    assert_eq!(files.len(), 6);
    let g = &s.grid;
    for (kind, n) in [
        ("collect", g.datasets.len()),
        ("train", g.trains.len()),
        ("eval", g.evals.len()),
    ] {
        let text = std::fs::read_to_string(out.join(format!("{kind}.sbatch"))).unwrap();
        assert!(text.starts_with("#!/bin/bash\n#SBATCH "), "{text}");
        assert!(
            text.contains(&format!("#SBATCH --array=0-{}\n", n - 1)),
            "{text}"
        );
        assert!(
            text.contains(&format!("--stage {kind} --index \"$SLURM_ARRAY_TASK_ID\"")),
            "{text}"
        );
        // Every #SBATCH line comes before the first command.
        let first_cmd = text.lines().position(|l| !l.starts_with('#')).unwrap();
        assert!(text
            .lines()
            .skip(first_cmd)
            .all(|l| !l.starts_with("#SBATCH")));
    }
    let train = std::fs::read_to_string(out.join("train.sbatch")).unwrap();
    assert!(train.contains("#SBATCH --gres=gpu:1"));
    let cells = std::fs::read_to_string(out.join("cells.tsv")).unwrap();
    for t in &g.trains {
        assert!(cells.contains(&format!("\t{}\n", t.id)), "{} missing", t.id);
    }
    assert_eq!(cells.lines().count(), 1 + g.stages().len());
    let submit = std::fs::read_to_string(out.join("submit.sh")).unwrap();
    // Each array over its missing stages, chained, a failure cancelling what waits on it.
    assert!(submit.contains("--missing \"$kind\""), "{submit}");
    assert!(submit.contains("--array=\"$idx\""), "{submit}");
    assert!(
        submit.contains("--dependency=afterok:\"$j\" --kill-on-invalid-dep=yes"),
        "{submit}"
    );
    assert!(train.contains("#SBATCH --signal=B:TERM@120\n"), "{train}");
    // bash parses every script.
    for f in files
        .iter()
        .filter(|f| f.extension().is_some_and(|e| e != "tsv"))
    {
        let st = std::process::Command::new("bash")
            .arg("-n")
            .arg(f)
            .status()
            .unwrap();
        assert!(st.success(), "bash -n {}", f.display());
    }
}

#[test]
fn stages_run_cell_by_cell_and_only_what_a_missing_result_needs() {
    let d = tmp("needed");
    let p = StudyPreset::from_file(&preset(&d, "\"none\", \"all\"")).unwrap();
    let s = Study::open(&d.join("study"), p).unwrap();
    let g = &s.grid;
    let order = g.stages();
    assert_eq!(
        order.len(),
        g.datasets.len() + g.trains.len() + g.evals.len()
    );
    // Expert evaluations first, then dataset 0's collection, its first training and that
    // policy's two evaluations, before anything of dataset 1.
    assert!(matches!(order[0], Stage::Eval(_)) && matches!(order[1], Stage::Eval(_)));
    assert_eq!(order[2], Stage::Collect(0));
    assert_eq!(order[3], Stage::Train(0));
    assert!(matches!(
        g.evals[match order[4] {
            Stage::Eval(e) => e,
            _ => panic!(),
        }]
        .policy,
        Evaluated::Dp(0)
    ));
    let first_of_1 = order.iter().position(|x| *x == Stage::Collect(1)).unwrap();
    assert!(order[..first_of_1].iter().all(|x| match x {
        Stage::Train(t) => g.trains[*t].dataset == 0,
        Stage::Eval(e) => match g.evals[*e].policy {
            Evaluated::Dp(t) => g.trains[t].dataset == 0,
            Evaluated::Expert => true,
        },
        Stage::Collect(c) => *c == 0,
    }));
    // Nothing done: everything is needed.
    assert_eq!(s.needed(&order), order);
    // Every evaluation of dataset 0's policies is on disk (its data and checkpoints are not):
    // dataset 0, its trainings and their evaluations are skipped; the rest still runs.
    let eval = |t: usize| -> Vec<usize> {
        (0..g.evals.len())
            .filter(|&e| g.evals[e].policy == Evaluated::Dp(t))
            .collect()
    };
    let result = r#"{"target":"flat","policy":"dp","episodes":100,"steps":500,"success_rate":1.0,"success_rate_std":0.0,"tracking":0.1,"tracking_std":0.0,"smoothness":150.0,"smoothness_std":0.0,"mean_episode_length_s":10.0}"#;
    std::fs::create_dir_all(s.dir.join("eval")).unwrap();
    for t in (0..g.trains.len()).filter(|&t| g.trains[t].dataset == 0) {
        for e in eval(t) {
            std::fs::write(s.eval_file(e), result).unwrap();
        }
    }
    let need = s.needed(&order);
    assert!(!need.contains(&Stage::Collect(0)));
    assert!(need.contains(&Stage::Collect(1)));
    for t in 0..g.trains.len() {
        assert_eq!(
            need.contains(&Stage::Train(t)),
            g.trains[t].dataset != 0,
            "train {t}"
        );
    }
    // One evaluation of a dataset-1 policy done: that policy still trains (its other
    // evaluation needs it), and its dataset is still collected.
    let t1 = (0..g.trains.len())
        .find(|&t| g.trains[t].dataset == 1)
        .unwrap();
    std::fs::write(s.eval_file(eval(t1)[0]), result).unwrap();
    let need = s.needed(&order);
    assert!(need.contains(&Stage::Train(t1)) && need.contains(&Stage::Collect(1)));
    assert!(!need.contains(&Stage::Eval(eval(t1)[0])));
    // A training already finished is not redone, and its collection is not needed for it.
    for t in (0..g.trains.len()).filter(|&t| g.trains[t].dataset == 1) {
        std::fs::create_dir_all(s.dp_dir(t)).unwrap();
        std::fs::write(s.dp_dir(t).join(TRAIN_DONE), "{}").unwrap();
    }
    let need = s.needed(&order);
    assert!(!need.contains(&Stage::Collect(1)) && !need.contains(&Stage::Train(t1)));
    assert!(need.contains(&Stage::Eval(eval(t1)[1])));
    // Results: rows carry the episode length, cells the pooled successes.
    let rows = s.results();
    assert!(rows
        .iter()
        .all(|r| (r.mean_episode_steps - 500.0).abs() < 1e-9));
    assert!(rows
        .iter()
        .all(|r| (r.smoothness_per_step() - 0.3).abs() < 1e-12));
    let cells = drdp_eval::study::aggregate(&rows);
    let c = cells
        .iter()
        .find(|c| {
            c.setup.as_deref() == Some("none")
                && c.size.as_deref() == Some("1K")
                && c.target == "flat"
        })
        .unwrap();
    assert_eq!((c.successes, c.episodes, c.seeds), (300, 300, 3));
}

#[test]
fn paper_sizes_map_a_scaled_study_onto_the_papers_columns() {
    let d = tmp("paper-sizes");
    let p = preset(&d, "\"all\"");
    let text = std::fs::read_to_string(&p).unwrap();
    std::fs::write(
        &p,
        text.replace("seeds =", "paper_sizes = [\"500K\", \"2M\"]\nseeds ="),
    )
    .unwrap();
    let pr = StudyPreset::from_file(&p).unwrap();
    let m = pr.paper_size_map();
    assert_eq!(m.get("1K").map(String::as_str), Some("500K"));
    assert_eq!(m.get("2M").map(String::as_str), Some("2M"));
    // Without the key, a size maps only to a paper size of the same name.
    let plain = StudyPreset::from_file(&preset(&d, "\"all\""))
        .unwrap()
        .paper_size_map();
    assert_eq!(plain.len(), 1);
    assert_eq!(plain.get("2M").map(String::as_str), Some("2M"));
    // A wrong count or an unknown size is refused, naming the key.
    std::fs::write(
        &p,
        text.replace("seeds =", "paper_sizes = [\"500K\"]\nseeds ="),
    )
    .unwrap();
    let e = StudyPreset::from_file(&p).unwrap_err().to_string();
    assert!(
        e.contains("paper_sizes") && e.contains("1 entries for 2 sizes"),
        "{e}"
    );
    std::fs::write(
        &p,
        text.replace("seeds =", "paper_sizes = [\"500K\", \"4M\"]\nseeds ="),
    )
    .unwrap();
    let e = StudyPreset::from_file(&p).unwrap_err().to_string();
    assert!(e.contains("paper_sizes") && e.contains("4M"), "{e}");
}

#[test]
fn status_reads_markers_and_missing_lists_what_submit_resubmits() {
    use drdp_eval::progress::StageState;
    let d = tmp("status");
    let p = StudyPreset::from_file(&preset(&d, "\"none\", \"all\"")).unwrap();
    let s = Study::open(&d.join("study"), p).unwrap();
    let g = &s.grid;
    let all = |k: &str| match k {
        "collect" => g.datasets.len(),
        "train" => g.trains.len(),
        _ => g.evals.len(),
    };
    for kind in ["collect", "train", "eval"] {
        assert_eq!(
            s.missing_indices(kind).unwrap(),
            format!("0-{}", all(kind) - 1)
        );
    }
    assert!(s.missing_indices("merge").is_err());
    let state = |s: &Study, st: Stage| {
        s.stage_states()
            .into_iter()
            .find(|x| x.0 == st)
            .map(|x| (x.1, x.2))
            .unwrap()
    };
    assert_eq!(state(&s, Stage::Train(0)).0, StageState::Missing);
    // Running here (this process is alive), interrupted (a pid that is gone), failed.
    s.mark_running(Stage::Train(0), std::process::id()).unwrap();
    s.mark_running(Stage::Train(1), 999_999_999).unwrap();
    assert_eq!(state(&s, Stage::Train(0)).0, StageState::Running);
    assert_eq!(state(&s, Stage::Train(1)).0, StageState::Interrupted);
    s.mark_ended(
        Stage::Train(1),
        Some(("exit status: 1".into(), "log.txt".into())),
    )
    .unwrap();
    let (st, m) = state(&s, Stage::Train(1));
    assert_eq!(st, StageState::Failed);
    assert_eq!(m.unwrap().status.as_deref(), Some("exit status: 1"));
    s.mark_ended(Stage::Train(0), None).unwrap();
    assert_eq!(state(&s, Stage::Train(0)).0, StageState::Missing);
    // A finished training is done and drops out of what is resubmitted.
    std::fs::create_dir_all(s.dp_dir(0)).unwrap();
    std::fs::write(s.dp_dir(0).join(TRAIN_DONE), "{}").unwrap();
    assert_eq!(state(&s, Stage::Train(0)).0, StageState::Done);
    let missing = s.missing_indices("train").unwrap();
    assert!(!missing.starts_with('0'), "{missing}");
    // The folder alone describes the study.
    let loaded = Study::load(&s.dir).unwrap();
    assert_eq!(loaded.grid.stages(), g.stages());
}
