//! `drdp study --slurm DIR`: the study as Slurm job arrays, as the paper's authors ran it on a
//! cluster. One array per stage kind — collect (one task per dataset), train (per policy),
//! eval (per evaluation) — chained with `afterok` dependencies, then a merge job that writes
//! the results table. Every task runs `drdp study --stage KIND --index I`, which skips a
//! finished stage, so resubmitting after a failure or preemption redoes only what is missing.
use crate::study::{Stage, Study, StudyError};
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
        let (kind, i) = match st {
            Stage::Collect(i) => ("collect", i),
            Stage::Train(i) => ("train", i),
            Stage::Eval(i) => ("eval", i),
        };
        let label = g.label(st);
        let id = label.split_once(' ').map(|x| x.1).unwrap_or(&label);
        cells += &format!("{kind}\t{i}\t{id}\n");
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
        "#!/bin/bash\n# Submits the study `{}`: collect → train → eval → merge (afterok chain).\n\
         # Safe to rerun: finished stages are skipped by the tasks themselves.\n\
         set -euo pipefail\ncd \"$(dirname \"$0\")\"\n\
         c=$(sbatch --parsable collect.sbatch)\n\
         t=$(sbatch --parsable --dependency=afterok:${{c%%;*}} train.sbatch)\n\
         e=$(sbatch --parsable --dependency=afterok:${{t%%;*}} eval.sbatch)\n\
         m=$(sbatch --parsable --dependency=afterok:${{e%%;*}} merge.sbatch)\n\
         echo \"submitted: collect $c, train $t, eval $e, merge $m\"\n",
        study.preset.name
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
