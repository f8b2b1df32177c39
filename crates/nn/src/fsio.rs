//! Writing files so that a reader — or a job resumed after a kill — never sees a partial one:
//! a temp name beside the target, fsync, rename, then fsync of the folder so the rename
//! itself survives a crash.
use std::io::Write;
use std::path::{Path, PathBuf};

/// `path` with `.tmp` appended to its extension (`a.json` → `a.json.tmp`).
pub fn temp_name(path: &Path) -> PathBuf {
    path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ))
}

/// Writes `bytes` to `path` atomically (creating its folder); the error names the file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), String> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .map_err(|e| format!("{}: cannot create: {e}", parent.display()))?;
    }
    let tmp = temp_name(path);
    let mut f = std::fs::File::create(&tmp).map_err(|e| format!("{}: {e}", tmp.display()))?;
    f.write_all(bytes)
        .and_then(|_| f.sync_all())
        .map_err(|e| format!("{}: write failed (disk full?): {e}", tmp.display()))?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(|e| format!("{}: {e}", path.display()))?;
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        if let Ok(d) = std::fs::File::open(parent) {
            let _ = d.sync_all();
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_whole_files_and_leaves_no_temp_behind() {
        let dir = std::env::temp_dir().join(format!("drdp-fsio-{}", std::process::id()));
        let p = dir.join("sub").join("x.json");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert!(!temp_name(&p).exists());
        assert_eq!(temp_name(&p).file_name().unwrap(), "x.json.tmp");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
