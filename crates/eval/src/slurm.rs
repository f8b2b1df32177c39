//! `drdp study --slurm DIR`: the study as Slurm job arrays, as the paper's authors ran it on a
//! cluster. One array per stage kind — collect (one task per dataset), train (per policy),
//! eval (per evaluation) — chained with `afterok` dependencies, then a merge job that writes
//! the results table. Every task runs `drdp study --stage KIND --index I`, which skips a
//! finished stage; `submit.sh` submits each array over its unfinished stages only, so
//! resubmitting after a failure or preemption redoes only what is missing.
use crate::study::{Grid, Study, StudyError};
use std::path::{Path, PathBuf};

/// The files written, in submission order (`submit.sh` last).
pub struct SlurmScripts {
    pub files: Vec<PathBuf>,
}

fn q(p: &Path) -> String {
    format!("'{}'", p.display().to_string().replace('\'', r"'\''"))
}

/// Writes collect/train/eval/merge `.sbatch` files, `cells.tsv` (array index → cell) and
/// `submit.sh` into `dir`. `exe`: the drdp binary the tasks run; `preset`: its preset file.
pub fn write_slurm(
    study: &Study,
    dir: &Path,
    exe: &Path,
    preset: &Path,
) -> Result<SlurmScripts, StudyError> {
    let g = &study.grid;
    let sl = &study.preset.slurm;
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs)
        .map_err(|e| StudyError(format!("{}: cannot create: {e}", logs.display())))?;
    let mut cells = String::from("stage\tindex\tcell\n");
    for st in g.stages() {
        let label = g.label(st);
        let id = label.split_once(' ').map(|x| x.1).unwrap_or(&label);
        cells += &format!("{}\t{}\t{id}\n", Grid::kind(st), st.index());
    }
    let mut files = Vec::new();
    let cells_path = dir.join("cells.tsv");
    crate::study::write_atomic(&cells_path, cells.as_bytes())?;
    files.push(cells_path);
    let base = |kind: &str, n: usize, time: &str, gpus: usize, cpus: usize| {
        let mut t = String::from("#!/bin/bash\n");
        t += &format!("#SBATCH --job-name=drdp-{}-{kind}\n", study.preset.name);
        if n > 0 {
            t += &format!("#SBATCH --array=0-{}\n", n - 1);
        }
        t += &format!("#SBATCH --cpus-per-task={cpus}\n");
        t += &format!("#SBATCH --mem={}\n", sl.mem);
        t += &format!("#SBATCH --time={time}\n");
        if gpus > 0 {
            t += &format!("#SBATCH --gres=gpu:{gpus}\n");
        }
        let log = if n > 0 {
            format!("{kind}-%a.out")
        } else {
            format!("{kind}.out")
        };
        t += &format!("#SBATCH --output={}\n", logs.join(log).display());
        // A preempted or requeued task appends to its log; SIGTERM 2 minutes before the time
        // limit reaches `drdp study` (the batch shell it replaces), which passes it on: a
        // training saves its checkpoint and the task fails cleanly, to be resubmitted.
        t += "#SBATCH --open-mode=append\n#SBATCH --requeue\n#SBATCH --signal=B:TERM@120\n";
        for line in &sl.extra {
            t += &format!("#SBATCH {line}\n");
        }
        t += "set -euo pipefail\n";
        let index = if n > 0 {
            " --index \"$SLURM_ARRAY_TASK_ID\""
        } else {
            ""
        };
        t += &format!(
            "exec {} study --preset {} --out {} --stage {kind}{index}\n",
            q(exe),
            q(preset),
            q(&study.dir)
        );
        t
    };
    let jobs = [
        (
            "collect",
            base(
                "collect",
                g.datasets.len(),
                &sl.collect_time,
                0,
                sl.cpus_per_task,
            ),
        ),
        (
            "train",
            base(
                "train",
                g.trains.len(),
                &sl.train_time,
                sl.train_gpus,
                sl.cpus_per_task,
            ),
        ),
        (
            "eval",
            base("eval", g.evals.len(), &sl.eval_time, 0, sl.cpus_per_task),
        ),
        ("merge", base("merge", 0, "00:10:00", 0, 1)),
    ];
    for (kind, text) in &jobs {
        let p = dir.join(format!("{kind}.sbatch"));
        crate::study::write_atomic(&p, text.as_bytes())?;
        files.push(p);
    }
    let submit = format!(
        r#"#!/bin/bash
# Submits the study `{name}`: collect → train → eval → merge, each array over its unfinished
# stages only (`drdp study --missing KIND`), chained with afterok. A task that fails or is
# cancelled cancels what waits on it (--kill-on-invalid-dep=yes) instead of leaving it pending
# forever; then rerun this script, which submits only what is still missing. Progress without
# squeue: drdp study --status {out}
set -euo pipefail
cd "$(dirname "$0")"
drdp={exe}
preset={preset}
out={out}
if [[ -s jobs.txt ]]; then
    live=$(squeue -h -o %i -j "$(paste -sd, jobs.txt)" 2>/dev/null || true)
    if [[ -n "$live" ]]; then
        echo "submit.sh: jobs of the previous submission are still queued or running ($(echo $live | tr ' ' ,)); wait for them or scancel them, then rerun" >&2
        exit 1
    fi
fi
dep=()
ids=()
for kind in collect train eval; do
    idx=$("$drdp" study --preset "$preset" --out "$out" --missing "$kind")
    if [[ -z "$idx" ]]; then
        echo "$kind: nothing missing"
        continue
    fi
    j=$(sbatch --parsable --array="$idx" "${{dep[@]}}" "$kind.sbatch")
    j=${{j%%;*}}
    echo "$kind: job $j, array tasks $idx"
    ids+=("$j")
    dep=(--dependency=afterok:"$j" --kill-on-invalid-dep=yes)
done
m=$(sbatch --parsable "${{dep[@]}}" merge.sbatch)
m=${{m%%;*}}
ids+=("$m")
echo "merge: job $m"
printf '%s\n' "${{ids[@]}}" > jobs.txt.tmp && mv jobs.txt.tmp jobs.txt
"#,
        name = study.preset.name,
        exe = q(exe),
        preset = q(preset),
        out = q(&study.dir),
    );
    let p = dir.join("submit.sh");
    crate::study::write_atomic(&p, submit.as_bytes())?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755));
    }
    files.push(p);
    Ok(SlurmScripts { files })
}
