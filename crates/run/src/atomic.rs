//! Files that a reader — or a job resumed after a kill — never sees half-written.
//!
//! One file: written under a temp name beside the target, fsynced, renamed over it, and the
//! folder fsynced so the rename itself survives a crash ([`write_file`], [`write_file_with`]).
//!
//! Several files that must agree (a model and its config, a training state's tensors and its
//! metadata): a [`Commit`] writes each under its temp name, fsyncs them, then writes a commit
//! record (`.commit.json`, itself atomic) naming them — the commit point — renames each into
//! place and removes the record. [`recover`] finishes a commit a kill interrupted after its
//! record was written; before it, the old files are untouched. Every reader of such a group
//! calls [`recover`] first.
//!
//! A whole folder (the expert's `checkpoint/` and `policy/`): [`commit_dir`] fills a staging
//! folder and swaps it in by two renames; [`recover_dir`] puts the previous folder back if a
//! kill fell between them.
use crate::{Result, RunError};
use std::io::Write;
use std::path::{Path, PathBuf};

/// `path` with `.tmp` appended to its extension (`a.json` → `a.json.tmp`).
pub fn temp_name(path: &Path) -> PathBuf {
    path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ))
}

/// `path` with `.tmp` before its extension (`a.mp4` → `a.tmp.mp4`), for writers that pick
/// the format from the extension (ffmpeg).
pub fn temp_name_keeping_extension(path: &Path) -> PathBuf {
    match path.extension().and_then(|e| e.to_str()) {
        Some(ext) => path.with_extension(format!("tmp.{ext}")),
        None => path.with_extension("tmp"),
    }
}

fn parent_of(path: &Path) -> Option<&Path> {
    path.parent().filter(|p| !p.as_os_str().is_empty())
}

fn create_parent(path: &Path) -> Result<()> {
    if let Some(parent) = parent_of(path) {
        std::fs::create_dir_all(parent)
            .map_err(|e| RunError::new(parent, format!("cannot create: {e}")))?;
    }
    Ok(())
}

fn fsync_file(path: &Path) -> Result<()> {
    std::fs::File::open(path)
        .and_then(|f| f.sync_all())
        .map_err(|e| RunError::new(path, format!("write failed (disk full?): {e}")))
}

/// fsync of a folder, so renames and new names in it are durable. Best effort: some file
/// systems refuse to open a folder for it.
pub fn fsync_dir(dir: &Path) {
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
}

/// Writes `bytes` to `path` atomically (creating its folder).
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    write_file_with(path, |tmp| {
        let mut f = std::fs::File::create(tmp).map_err(|e| e.to_string())?;
        f.write_all(bytes).map_err(|e| e.to_string())
    })
}

/// As [`write_file`], for writers that take a path (safetensors, parquet, npz): `write` fills
/// the temp file, which is then fsynced and renamed onto `path`. On an error the temp file is
/// removed, so nothing partial is left behind.
pub fn write_file_with(
    path: &Path,
    write: impl FnOnce(&Path) -> std::result::Result<(), String>,
) -> Result<()> {
    create_parent(path)?;
    let tmp = temp_name(path);
    if let Err(e) = write(&tmp) {
        let _ = std::fs::remove_file(&tmp);
        return Err(RunError::new(
            &tmp,
            format!("write failed (disk full?): {e}"),
        ));
    }
    publish(&tmp, path)
}

/// Makes a finished temp file `tmp` (written by another process, say ffmpeg) the file `path`:
/// fsync, rename, folder fsync. On a failed fsync the temp file is removed.
pub fn publish(tmp: &Path, path: &Path) -> Result<()> {
    if let Err(e) = fsync_file(tmp) {
        let _ = std::fs::remove_file(tmp);
        return Err(e);
    }
    std::fs::rename(tmp, path).map_err(|e| RunError::new(path, format!("rename failed: {e}")))?;
    if let Some(parent) = parent_of(path) {
        fsync_dir(parent);
    }
    Ok(())
}

const COMMIT_RECORD: &str = ".commit.json";

/// A group of files in one folder that become visible together (see the module docs).
pub struct Commit {
    dir: PathBuf,
    names: Vec<String>,
}

impl Commit {
    /// Starts a commit into `dir` (created if needed), finishing any a kill left half-done.
    pub fn new(dir: &Path) -> Result<Commit> {
        std::fs::create_dir_all(dir)
            .map_err(|e| RunError::new(dir, format!("cannot create: {e}")))?;
        recover(dir)?;
        Ok(Commit {
            dir: dir.to_path_buf(),
            names: Vec::new(),
        })
    }

    /// The temp path to write `name` to; it joins the commit.
    pub fn temp(&mut self, name: &str) -> PathBuf {
        if !self.names.iter().any(|n| n == name) {
            self.names.push(name.to_string());
        }
        temp_name(&self.dir.join(name))
    }

    /// Writes `name` through a path-taking writer.
    pub fn file_with(
        &mut self,
        name: &str,
        write: impl FnOnce(&Path) -> std::result::Result<(), String>,
    ) -> Result<()> {
        let tmp = self.temp(name);
        write(&tmp).map_err(|e| RunError::new(&tmp, format!("write failed (disk full?): {e}")))
    }

    /// Writes `name` with these bytes.
    pub fn bytes(&mut self, name: &str, bytes: &[u8]) -> Result<()> {
        self.file_with(name, |tmp| {
            std::fs::write(tmp, bytes).map_err(|e| e.to_string())
        })
    }

    /// Makes every file of the commit visible at once.
    pub fn finish(self) -> Result<()> {
        for name in &self.names {
            fsync_file(&temp_name(&self.dir.join(name)))?;
        }
        let record = serde_json::json!({ "files": self.names });
        write_file(&self.dir.join(COMMIT_RECORD), record.to_string().as_bytes())?;
        recover(&self.dir)
    }
}

/// Finishes a [`Commit`] into `dir` that a kill interrupted after its commit point: renames
/// the temp files its record names into place and removes the record. Nothing to do (Ok)
/// when there is no record.
pub fn recover(dir: &Path) -> Result<()> {
    let record = dir.join(COMMIT_RECORD);
    let text = match std::fs::read_to_string(&record) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(RunError::new(&record, format!("cannot read: {e}"))),
    };
    let names: Vec<String> = serde_json::from_str::<serde_json::Value>(&text)
        .ok()
        .and_then(|v| serde_json::from_value(v["files"].clone()).ok())
        .ok_or_else(|| {
            RunError::new(
                &record,
                "malformed commit record; delete it and the *.tmp files beside it, then resume",
            )
        })?;
    for name in &names {
        let target = dir.join(name);
        let tmp = temp_name(&target);
        if tmp.exists() {
            std::fs::rename(&tmp, &target)
                .map_err(|e| RunError::new(&target, format!("rename failed: {e}")))?;
        }
    }
    fsync_dir(dir);
    std::fs::remove_file(&record).map_err(|e| RunError::new(&record, e))?;
    fsync_dir(dir);
    Ok(())
}

fn staging_of(dir: &Path) -> (PathBuf, PathBuf) {
    (dir.with_extension("tmp"), dir.with_extension("old"))
}

/// Writes a whole folder atomically: `write` fills a staging folder (`DIR.tmp`), whose files
/// are fsynced; the old folder moves to `DIR.old`, the staging folder to `DIR`, and the old
/// one is removed.
pub fn commit_dir<E: From<RunError>>(
    dir: &Path,
    write: impl FnOnce(&Path) -> std::result::Result<(), E>,
) -> std::result::Result<(), E> {
    recover_dir(dir)?;
    let (tmp, old) = staging_of(dir);
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp)
        .map_err(|e| RunError::new(&tmp, format!("cannot create: {e}")))?;
    write(&tmp)?;
    Ok(swap_in(dir, &tmp, &old)?)
}

/// fsyncs the staging folder's files and renames it onto `dir` (the old one via `old`).
fn swap_in(dir: &Path, tmp: &Path, old: &Path) -> Result<()> {
    for entry in std::fs::read_dir(tmp).map_err(|e| RunError::new(tmp, e))? {
        let p = entry.map_err(|e| RunError::new(tmp, e))?.path();
        fsync_file(&p)?;
    }
    fsync_dir(tmp);
    let _ = std::fs::remove_dir_all(old);
    if dir.exists() {
        std::fs::rename(dir, old).map_err(|e| RunError::new(dir, e))?;
    }
    std::fs::rename(tmp, dir).map_err(|e| RunError::new(dir, e))?;
    if let Some(parent) = parent_of(dir) {
        fsync_dir(parent);
    }
    let _ = std::fs::remove_dir_all(old);
    Ok(())
}

/// Puts back the previous folder when a kill fell between [`commit_dir`]'s two renames (no
/// `DIR`, a complete `DIR.old`). Readers of such folders call it first.
pub fn recover_dir(dir: &Path) -> Result<()> {
    let (_, old) = staging_of(dir);
    if !dir.exists() && old.is_dir() {
        std::fs::rename(&old, dir)
            .map_err(|e| RunError::new(dir, format!("cannot restore {}: {e}", old.display())))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("drdp-run-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn writes_whole_files_and_leaves_no_temp_behind() {
        let dir = scratch("file");
        let p = dir.join("sub").join("x.json");
        write_file(&p, b"one").unwrap();
        write_file(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert!(!temp_name(&p).exists());
        assert_eq!(temp_name(&p).file_name().unwrap(), "x.json.tmp");
        assert_eq!(
            temp_name_keeping_extension(&p.with_extension("mp4"))
                .file_name()
                .unwrap(),
            "x.tmp.mp4"
        );
        // A writer that fails leaves the old file and no temp.
        let e = write_file_with(&p, |tmp| {
            std::fs::write(tmp, b"par").unwrap();
            Err("no space".into())
        })
        .unwrap_err()
        .to_string();
        assert!(e.contains("x.json.tmp") && e.contains("no space"), "{e}");
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert!(!temp_name(&p).exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_commit_is_all_or_nothing_across_a_kill() {
        let dir = scratch("commit");
        let mut c = Commit::new(&dir).unwrap();
        c.bytes("model.bin", b"m1").unwrap();
        c.bytes("config.json", b"c1").unwrap();
        c.finish().unwrap();
        let read = |n: &str| std::fs::read(dir.join(n)).unwrap();
        assert_eq!(
            (read("model.bin"), read("config.json")),
            (b"m1".to_vec(), b"c1".to_vec())
        );
        assert!(!dir.join(COMMIT_RECORD).exists());

        // Killed before the commit point: temps written, no record — the old pair stays.
        let mut c = Commit::new(&dir).unwrap();
        c.bytes("model.bin", b"m2").unwrap();
        c.bytes("config.json", b"c2").unwrap();
        drop(c);
        recover(&dir).unwrap();
        assert_eq!(
            (read("model.bin"), read("config.json")),
            (b"m1".to_vec(), b"c1".to_vec())
        );

        // Killed after the record, with one file renamed: recover completes the new pair.
        write_file(
            &dir.join(COMMIT_RECORD),
            br#"{"files":["model.bin","config.json"]}"#,
        )
        .unwrap();
        std::fs::rename(temp_name(&dir.join("model.bin")), dir.join("model.bin")).unwrap();
        assert_eq!(
            (read("model.bin"), read("config.json")),
            (b"m2".to_vec(), b"c1".to_vec())
        );
        recover(&dir).unwrap();
        assert_eq!(
            (read("model.bin"), read("config.json")),
            (b"m2".to_vec(), b"c2".to_vec())
        );
        assert!(!dir.join(COMMIT_RECORD).exists());
        // A garbled record is named, with the fix.
        std::fs::write(dir.join(COMMIT_RECORD), b"{").unwrap();
        let e = recover(&dir).unwrap_err().to_string();
        assert!(e.contains(".commit.json") && e.contains("malformed"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_folder_swap_interrupted_between_its_renames_is_undone() {
        let root = scratch("dir");
        let dir = root.join("checkpoint");
        let put = |v: &'static [u8]| {
            move |d: &Path| -> Result<()> { write_file(&d.join("state.json"), v) }
        };
        commit_dir(&dir, put(b"1")).unwrap();
        commit_dir(&dir, put(b"2")).unwrap();
        assert_eq!(std::fs::read(dir.join("state.json")).unwrap(), b"2");
        assert!(!dir.with_extension("old").exists() && !dir.with_extension("tmp").exists());
        // The kill: the old folder moved aside, the new one not yet in place.
        std::fs::rename(&dir, dir.with_extension("old")).unwrap();
        recover_dir(&dir).unwrap();
        assert_eq!(std::fs::read(dir.join("state.json")).unwrap(), b"2");
        std::fs::remove_dir_all(&root).unwrap();
    }
}
