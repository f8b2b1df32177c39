//! `metrics.jsonl`: one JSON object per line, appended as a job goes. A job killed after its
//! last checkpoint has written lines the resumed job will write again; [`MetricsLog::resume`]
//! keeps only the lines the checkpoint covers, so none is lost or duplicated.
use crate::{atomic, Result, RunError};
use serde::Serialize;
use serde_json::Value;
use std::io::Write;
use std::path::{Path, PathBuf};

pub const METRICS_FILE: &str = "metrics.jsonl";

/// An open `metrics.jsonl`, appending.
pub struct MetricsLog {
    path: PathBuf,
    file: std::fs::File,
}

impl MetricsLog {
    /// A new, empty log at `path` (an old one is emptied).
    pub fn fresh(path: &Path) -> Result<MetricsLog> {
        atomic::write_file(path, b"")?;
        Self::open(path)
    }

    /// The log of a resumed job: keeps the lines from the start for as long as they parse and
    /// `covered` says the checkpoint holds them, drops the rest (rewritten atomically), and
    /// returns the kept lines. A missing file is an empty log.
    pub fn resume(
        path: &Path,
        mut covered: impl FnMut(&Value) -> bool,
    ) -> Result<(MetricsLog, Vec<Value>)> {
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
            Err(e) => return Err(RunError::new(path, format!("cannot read: {e}"))),
        };
        let mut kept_text = String::new();
        let mut kept = Vec::new();
        for line in text.lines() {
            let Ok(v) = serde_json::from_str::<Value>(line) else {
                break;
            };
            if !covered(&v) {
                break;
            }
            kept_text += line;
            kept_text.push('\n');
            kept.push(v);
        }
        atomic::write_file(path, kept_text.as_bytes())?;
        Ok((Self::open(path)?, kept))
    }

    fn open(path: &Path) -> Result<MetricsLog> {
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| RunError::new(path, format!("cannot open: {e}")))?;
        Ok(MetricsLog {
            path: path.to_path_buf(),
            file,
        })
    }

    /// Appends one line.
    pub fn append(&mut self, line: &impl Serialize) -> Result<()> {
        let text = serde_json::to_string(line).map_err(|e| RunError::new(&self.path, e))?;
        writeln!(self.file, "{text}")
            .map_err(|e| RunError::new(&self.path, format!("write failed (disk full?): {e}")))
    }

    /// Pushes what was appended to the file (before a checkpoint, so the log covers it).
    pub fn flush(&mut self) -> Result<()> {
        self.file
            .flush()
            .and_then(|_| self.file.sync_data())
            .map_err(|e| RunError::new(&self.path, format!("write failed (disk full?): {e}")))
    }
}

/// Appends one line to a JSON-lines log at `path` (created if missing) and syncs it: for
/// logs that only grow (a study's timings, a ranking's cache), with no checkpoint to trim to.
pub fn append_to(path: &Path, line: &impl Serialize) -> Result<()> {
    let text = serde_json::to_string(line).map_err(|e| RunError::new(path, e))?;
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| RunError::new(path, format!("cannot append: {e}")))?;
    writeln!(f, "{text}")
        .and_then(|_| f.sync_data())
        .map_err(|e| RunError::new(path, format!("write failed (disk full?): {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn resume_keeps_the_covered_lines_and_drops_a_torn_tail() {
        let dir = std::env::temp_dir().join(format!("drdp-metrics-{}", std::process::id()));
        let p = dir.join(METRICS_FILE);
        let mut log = MetricsLog::fresh(&p).unwrap();
        for i in 1..=5 {
            log.append(&json!({ "iteration": i, "loss": 0.5 })).unwrap();
        }
        log.flush().unwrap();
        drop(log);
        // A kill mid-line.
        std::fs::OpenOptions::new()
            .append(true)
            .open(&p)
            .unwrap()
            .write_all(b"{\"iterat")
            .unwrap();
        let (mut log, kept) =
            MetricsLog::resume(&p, |v| v["iteration"].as_u64() <= Some(3)).unwrap();
        assert_eq!(kept.len(), 3);
        log.append(&json!({ "iteration": 4 })).unwrap();
        drop(log);
        let text = std::fs::read_to_string(&p).unwrap();
        let its: Vec<u64> = text
            .lines()
            .map(|l| {
                serde_json::from_str::<Value>(l).unwrap()["iteration"]
                    .as_u64()
                    .unwrap()
            })
            .collect();
        assert_eq!(its, [1, 2, 3, 4]);
        // The torn line stops the log even when later lines would parse.
        std::fs::write(&p, "{\"iteration\":1}\n{bad\n{\"iteration\":2}\n").unwrap();
        let (_, kept) = MetricsLog::resume(&p, |_| true).unwrap();
        assert_eq!(kept.len(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
