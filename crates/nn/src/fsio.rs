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
    write_atomic_with(path, |tmp| {
        let mut f = std::fs::File::create(tmp).map_err(|e| e.to_string())?;
        f.write_all(bytes).map_err(|e| e.to_string())
    })
}

/// As `write_atomic`, for writers that take a path (e.g. safetensors): `write` fills the temp
/// file, which is then fsynced and renamed onto `path`.
pub fn write_atomic_with(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), String>,
) -> Result<(), String> {
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty());
    if let Some(parent) = parent {
        std::fs::create_dir_all(parent)
            .map_err(|e| format!("{}: cannot create: {e}", parent.display()))?;
    }
    let tmp = temp_name(path);
    write(&tmp)
        .and_then(|_| {
            std::fs::File::open(&tmp)
                .and_then(|f| f.sync_all())
                .map_err(|e| e.to_string())
        })
        .map_err(|e| format!("{}: write failed (disk full?): {e}", tmp.display()))?;
    std::fs::rename(&tmp, path).map_err(|e| format!("{}: {e}", path.display()))?;
    if let Some(d) = parent.and_then(|p| std::fs::File::open(p).ok()) {
        let _ = d.sync_all();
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
