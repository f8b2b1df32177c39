//! `drdp render` writes a decodable H.264 video with one frame per 1/fps s, and frames change.
use std::path::Path;
use std::process::Command;

#[test]
fn renders_a_one_second_clip() {
    let d = std::env::temp_dir().join(format!("drdp-render-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let out = d.join("zero.mp4");
    let r = Command::new(env!("CARGO_BIN_EXE_drdp"))
        .args([
            "render",
            "--policy",
            "zero",
            "--target",
            "randomized",
            "--seconds",
            "1",
        ])
        .args(["--width", "160", "--height", "120", "--json", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let j: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert_eq!(j["frames"], 25);
    assert!(
        !d.join("zero.tmp.mp4").exists(),
        "the temp file was renamed"
    );
    // Decode it back with the same ffmpeg and compare frames.
    let ffmpeg = std::env::var("DRDP_FFMPEG").unwrap_or_else(|_| {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../.deps/ffmpeg/ffmpeg")
            .display()
            .to_string()
    });
    let dec = Command::new(ffmpeg)
        .args(["-loglevel", "error", "-i"])
        .arg(&out)
        .args(["-f", "rawvideo", "-pix_fmt", "rgb24", "-"])
        .output()
        .unwrap();
    assert!(dec.status.success());
    let frame = 160 * 120 * 3;
    assert_eq!(dec.stdout.len(), 25 * frame);
    let (first, last) = (&dec.stdout[..frame], &dec.stdout[24 * frame..]);
    let differing = first
        .iter()
        .zip(last)
        .filter(|(a, b)| a.abs_diff(**b) > 24)
        .count();
    assert!(
        differing > 100,
        "first and last frames barely differ ({differing} bytes)"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_reference_clip_plays_beside_a_policy() {
    let d = std::env::temp_dir().join(format!("drdp-render-clip-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let out = d.join("cmp.mp4");
    let r = Command::new(env!("CARGO_BIN_EXE_drdp"))
        .args([
            "render",
            "--policy",
            "zero",
            "--policy",
            "clip:walk_forward",
        ])
        .args([
            "--seconds",
            "1",
            "--width",
            "160",
            "--height",
            "120",
            "--json",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let j: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert_eq!(j["width"], 320);
    assert_eq!(j["policies"][1]["name"], "clip walk_forward");
    assert!(j["policies"][1]["fell_at_s"].is_null());
    // An unknown clip is one clear error.
    let bad = Command::new(env!("CARGO_BIN_EXE_drdp"))
        .args([
            "render",
            "--policy",
            "clip:no_such_clip",
            "--seconds",
            "1",
            "--out",
        ])
        .arg(d.join("bad.mp4"))
        .output()
        .unwrap();
    assert!(!bad.status.success());
    let e = String::from_utf8_lossy(&bad.stderr);
    assert!(e.contains("no clip `no_such_clip`"), "{e}");
    let _ = std::fs::remove_dir_all(&d);
}
