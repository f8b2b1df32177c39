//! One job per folder. [`RunLock::acquire`] creates `DIR/.lock` holding the job's pid and
//! what it is; while that process lives, a second job on the folder fails at once with a
//! one-line error naming it (two `drdp collect` on one `--out` would otherwise race on the same
//! temp names). A lock whose process is gone — a job killed with SIGKILL, a machine that
//! rebooted — is stale and taken over. The lock goes when the holder drops it or exits.
use crate::{Result, RunError};
use std::path::{Path, PathBuf};

pub const LOCK_FILE: &str = ".lock";

/// Held while a job writes into a folder.
#[derive(Debug)]
pub struct RunLock {
    path: PathBuf,
    token: String,
}

/// Whether process `pid` exists (signal 0 checks without sending anything) and, where
/// `/proc` tells, is a drdp process — a pid reused by something else after a reboot does not
/// hold the folder.
fn alive(pid: i32) -> bool {
    if pid <= 0 {
        return false;
    }
    // SAFETY: kill with signal 0 only checks that the process exists and may be signalled.
    let r = unsafe { libc::kill(pid, 0) };
    let exists = r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM);
    exists
        && match std::fs::read(format!("/proc/{pid}/cmdline")) {
            Ok(cmd) => String::from_utf8_lossy(&cmd).contains("drdp"),
            Err(_) => true,
        }
}

/// The holder recorded in a lock file: (pid, what).
fn holder(text: &str) -> Option<(i32, String)> {
    let (pid, what) = text.trim().split_once(' ').unwrap_or((text.trim(), ""));
    Some((pid.parse().ok()?, what.to_string()))
}

impl RunLock {
    /// Locks `dir` (created if needed) for `job` (e.g. "drdp collect"), or says who holds it.
    pub fn acquire(dir: &Path, job: &str) -> Result<RunLock> {
        std::fs::create_dir_all(dir)
            .map_err(|e| RunError::new(dir, format!("cannot create: {e}")))?;
        let path = dir.join(LOCK_FILE);
        let pid = std::process::id();
        // The thread id makes two locks taken in one process (tests) distinct.
        let token = format!("{pid} {job} #{:?}", std::thread::current().id());
        for _ in 0..3 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    use std::io::Write;
                    f.write_all(token.as_bytes())
                        .map_err(|e| RunError::new(&path, e))?;
                    return Ok(RunLock { path, token });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
                Err(e) => return Err(RunError::new(&path, format!("cannot create the lock: {e}"))),
            }
            let text = std::fs::read_to_string(&path).unwrap_or_default();
            match holder(&text) {
                Some((other, what)) if alive(other) => {
                    let what = what.split(" #").next().unwrap_or("").trim().to_string();
                    let what = if what.is_empty() {
                        "another job".to_string()
                    } else {
                        what
                    };
                    return Err(RunError::new(
                        dir,
                        format!(
                            "in use by {what} (pid {other}); wait for it to finish or stop it, or use another folder"
                        ),
                    ));
                }
                // Stale (its process is gone) or unreadable: take it over. Replacing it by a
                // rename is atomic; if another job took it over at the same moment, the
                // read-back below sees whose it is.
                _ => {
                    let mine = dir.join(format!("{LOCK_FILE}.{pid}"));
                    std::fs::write(&mine, token.as_bytes()).map_err(|e| RunError::new(&mine, e))?;
                    std::fs::rename(&mine, &path).map_err(|e| RunError::new(&path, e))?;
                    if std::fs::read_to_string(&path).unwrap_or_default() == token {
                        return Ok(RunLock { path, token });
                    }
                }
            }
        }
        Err(RunError::new(
            dir,
            "could not take the folder's lock; is another job starting on it?",
        ))
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        if std::fs::read_to_string(&self.path).unwrap_or_default() == self.token {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_job_is_refused_and_a_stale_lock_taken_over() {
        let dir = std::env::temp_dir().join(format!("drdp-lock-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let first = RunLock::acquire(&dir, "drdp collect").unwrap();
        let second = std::thread::spawn({
            let dir = dir.clone();
            move || {
                RunLock::acquire(&dir, "drdp collect")
                    .unwrap_err()
                    .to_string()
            }
        })
        .join()
        .unwrap();
        assert!(
            second.contains("in use by drdp collect")
                && second.contains(&format!("pid {}", std::process::id())),
            "{second}"
        );
        drop(first);
        assert!(!dir.join(LOCK_FILE).exists());
        // A lock left by a process that no longer exists (pid beyond pid_max).
        std::fs::write(dir.join(LOCK_FILE), "2147483000 drdp dp train #x").unwrap();
        let taken = RunLock::acquire(&dir, "drdp study").unwrap();
        assert!(std::fs::read_to_string(dir.join(LOCK_FILE))
            .unwrap()
            .contains("drdp study"));
        drop(taken);
        assert!(!dir.join(LOCK_FILE).exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
