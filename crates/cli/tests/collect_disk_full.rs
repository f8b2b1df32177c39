//! A collection that runs out of disk (a 1.2 MB tmpfs, in a private user + mount namespace)
//! stops with a clear error and exit code ≠ 0, keeps the files written before, leaves no
//! partial file, does not verify as complete; with room again the same command finishes it.
use std::path::Path;
use std::process::Command;

#[test]
fn disk_full_gives_a_clear_error_and_keeps_earlier_files() {
    if !Command::new("unshare")
        .args(["-rm", "true"])
        .status()
        .is_ok_and(|s| s.success())
    {
        eprintln!("skipped: `unshare -rm` (user namespaces) is not available here");
        return;
    }
    let exe = env!("CARGO_BIN_EXE_drdp");
    let expert = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/expert-h1-wip");
    let d = std::env::temp_dir().join(format!("drdp-full-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let err_path = d.with_extension("stderr.txt");
    let collect = format!(
        "'{exe}' collect --expert '{}' --setup none --size 3000 --envs 8 --threads 1 --transitions-per-file 1000 --out \"$D/ds\"",
        expert.display()
    );
    // One 1000-transition shard is ~0.9 MB: the first fits in 1.2 MB, the second does not.
    let script = format!(
        "D='{}'; mount -t tmpfs -o size=1200k tmpfs \"$D\" || exit 99\n\
         {collect} 2> '{}'; echo \"rc1=$?\"\n\
         echo \"tmp=$(find \"$D/ds\" -name '*.tmp' | wc -l)\"\n\
         echo \"parquet=$(find \"$D/ds/data\" -name '*.parquet' | wc -l)\"\n\
         '{exe}' dataset verify \"$D/ds\" >/dev/null 2>&1; echo \"verify1=$?\"\n\
         mount -o remount,size=20m \"$D\"\n\
         {collect} 2>/dev/null; echo \"rc2=$?\"\n\
         '{exe}' dataset verify \"$D/ds\" >/dev/null 2>&1; echo \"verify2=$?\"\n",
        d.display(),
        err_path.display()
    );
    let out = Command::new("unshare")
        .args(["-rm", "bash", "-c", &script])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    let err = std::fs::read_to_string(&err_path).unwrap_or_default();
    let _ = std::fs::remove_dir_all(&d);
    let _ = std::fs::remove_file(&err_path);
    let get = |k: &str| -> i64 {
        text.lines()
            .find_map(|l| l.strip_prefix(&format!("{k}=")))
            .and_then(|v| v.trim().parse().ok())
            .unwrap_or_else(|| {
                panic!(
                    "no {k} in {text}\nstderr: {}",
                    String::from_utf8_lossy(&out.stderr)
                )
            })
    };
    assert_ne!(get("rc1"), 0, "{text}");
    assert!(
        err.contains("drdp: error:") && err.contains("disk full?"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "one-line error: {err}");
    assert_eq!(get("tmp"), 0, "a partial file was left");
    assert!(get("parquet") >= 1, "the first shard must survive: {text}");
    assert_ne!(get("verify1"), 0, "an incomplete dataset must not verify");
    assert_eq!(get("rc2"), 0, "{text}");
    assert_eq!(get("verify2"), 0, "{text}");
}
