//! How far a study is, from its folder alone (no `squeue`/`sacct`): each stage is done (its
//! output is complete), running (a marker its runner wrote when it started it), failed (the
//! marker its runner left when it exited ≠ 0), interrupted (a running marker whose process is
//! gone from this machine: killed, preempted) or missing.
//!
//! Markers live in `STUDY/state/<kind>-<index>.{running,failed}` (JSON): host, pid, Slurm job,
//! start time; a failed one adds the exit status and the log. They are bookkeeping only: what
//! counts as done is always the stage's own output (`Study::is_done`).
use crate::study::{Grid, Stage, Study, StudyError};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Marker {
    pub host: String,
    pub pid: u32,
    /// `SLURM_JOB_ID` / `SLURM_ARRAY_JOB_ID_SLURM_ARRAY_TASK_ID`, when Slurm ran it.
    pub slurm_job: Option<String>,
    /// Seconds since the Unix epoch.
    pub started: u64,
    /// Failed markers: how it ended and where its messages went.
    pub status: Option<String>,
    pub log: Option<String>,
}

/// What `drdp study --status` says of one stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum StageState {
    Done,
    Running,
    Failed,
    Interrupted,
    Missing,
}

impl StageState {
    pub const ALL: [StageState; 5] = [
        StageState::Done,
        StageState::Running,
        StageState::Failed,
        StageState::Interrupted,
        StageState::Missing,
    ];

    /// As `--status` prints it (and as it is serialized).
    pub fn name(self) -> &'static str {
        match self {
            StageState::Done => "done",
            StageState::Running => "running",
            StageState::Failed => "failed",
            StageState::Interrupted => "interrupted",
            StageState::Missing => "missing",
        }
    }
}

/// This machine's name (markers from other machines cannot be checked for a live process).
pub fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .or_else(|_| std::env::var("HOSTNAME"))
        .unwrap_or_else(|_| "unknown".into())
}

/// The Slurm job this process runs in, as `squeue`/`scancel` name it.
pub fn slurm_job() -> Option<String> {
    let var = |k: &str| std::env::var(k).ok().filter(|v| !v.is_empty());
    match (var("SLURM_ARRAY_JOB_ID"), var("SLURM_ARRAY_TASK_ID")) {
        (Some(j), Some(t)) => Some(format!("{j}_{t}")),
        _ => var("SLURM_JOB_ID"),
    }
}

fn now() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}

fn pid_alive(pid: u32) -> bool {
    std::path::Path::new(&format!("/proc/{pid}")).exists()
}

impl Study {
    fn marker_path(&self, st: Stage, ext: &str) -> PathBuf {
        let name = format!("{}-{}.{ext}", Grid::kind(st), st.index());
        self.dir.join("state").join(name)
    }

    /// Records that `pid` (on this machine) started `st`; clears an earlier failure.
    pub fn mark_running(&self, st: Stage, pid: u32) -> Result<(), StudyError> {
        let m = Marker {
            host: hostname(),
            pid,
            slurm_job: slurm_job(),
            started: now(),
            status: None,
            log: None,
        };
        let _ = std::fs::remove_file(self.marker_path(st, "failed"));
        let text = serde_json::to_string(&m).expect("json");
        crate::study::write_atomic(&self.marker_path(st, "running"), text.as_bytes())
    }

    /// `st` ended: `Ok` removes its markers; `Err((status, log))` leaves a failed marker.
    pub fn mark_ended(
        &self,
        st: Stage,
        failure: Option<(String, String)>,
    ) -> Result<(), StudyError> {
        let running = self.marker_path(st, "running");
        if let Some((status, log)) = failure {
            let mut m: Marker = std::fs::read_to_string(&running)
                .ok()
                .and_then(|t| serde_json::from_str(&t).ok())
                .unwrap_or(Marker {
                    host: hostname(),
                    pid: std::process::id(),
                    slurm_job: slurm_job(),
                    started: now(),
                    status: None,
                    log: None,
                });
            m.status = Some(status);
            m.log = Some(log);
            let text = serde_json::to_string(&m).expect("json");
            crate::study::write_atomic(&self.marker_path(st, "failed"), text.as_bytes())?;
        } else {
            let _ = std::fs::remove_file(self.marker_path(st, "failed"));
        }
        let _ = std::fs::remove_file(running);
        Ok(())
    }

    fn read_marker(&self, st: Stage, ext: &str) -> Option<Marker> {
        let text = std::fs::read_to_string(self.marker_path(st, ext)).ok()?;
        serde_json::from_str(&text).ok()
    }

    /// The state of every stage, in grid order, with its marker when it has one. A stage
    /// that is not done but no longer needed (its cell's evaluations are finished) is done.
    pub fn stage_states(&self) -> Vec<(Stage, StageState, Option<Marker>)> {
        let all = self.grid.stages();
        let needed = self.needed(&all);
        let host = hostname();
        all.into_iter()
            .map(|st| {
                if self.is_done(st) || !needed.contains(&st) {
                    return (st, StageState::Done, None);
                }
                if let Some(m) = self.read_marker(st, "running") {
                    let gone = m.host == host && !pid_alive(m.pid);
                    let state = if gone {
                        StageState::Interrupted
                    } else {
                        StageState::Running
                    };
                    return (st, state, Some(m));
                }
                if let Some(m) = self.read_marker(st, "failed") {
                    return (st, StageState::Failed, Some(m));
                }
                (st, StageState::Missing, None)
            })
            .collect()
    }

    /// Grid indices of the stages of `kind` ("collect", "train", "eval") that still have to
    /// run, as Slurm's `--array` takes them ("0-3,7"); empty when none.
    pub fn missing_indices(&self, kind: &str) -> Result<String, StudyError> {
        let all = self.grid.stages_of(kind).ok_or_else(|| {
            StudyError(format!("--missing {kind}: choose collect, train or eval"))
        })?;
        let idx: Vec<usize> = self.needed(&all).into_iter().map(Stage::index).collect();
        Ok(ranges(&idx))
    }
}

/// "0-3,7,9-10" from sorted indices.
pub fn ranges(idx: &[usize]) -> String {
    let mut out: Vec<String> = Vec::new();
    let mut k = 0;
    while k < idx.len() {
        let start = idx[k];
        let mut end = start;
        while k + 1 < idx.len() && idx[k + 1] == end + 1 {
            k += 1;
            end = idx[k];
        }
        out.push(if end > start {
            format!("{start}-{end}")
        } else {
            start.to_string()
        });
        k += 1;
    }
    out.join(",")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_compress_runs() {
        assert_eq!(ranges(&[]), "");
        assert_eq!(ranges(&[4]), "4");
        assert_eq!(ranges(&[0, 1, 2, 3, 7, 9, 10]), "0-3,7,9-10");
    }
}
