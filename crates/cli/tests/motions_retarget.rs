//! `drdp motions retarget` as a user meets it (issue 19's acceptance): a real clip with one
//! broken frame still retargets (exit 0) but says which frame failed, on stderr and in
//! `--json`'s `worst_frames`; a file that cannot be read is one line on stderr and exit 1, with
//! no output file left behind.
mod common;
use common::root;
use std::path::Path;
use std::process::{Command, Output};

/// `drdp motions retarget BVH --out NPZ [--json]`, run.
fn retarget(bvh: &Path, npz: &Path, json: bool) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_drdp"));
    c.args(["motions", "retarget"])
        .arg(bvh)
        .arg("--out")
        .arg(npz);
    if json {
        c.arg("--json");
    }
    c.output().unwrap()
}

/// `text` with `degrees` added to the first rotation channel of `joint` on motion frame `frame`.
fn break_frame(text: &str, joint: &str, frame: usize, degrees: f64) -> String {
    let (hierarchy, motion) = text.split_once("MOTION").unwrap();
    // Channels are laid out in the order their CHANNELS lines appear.
    let mut offset = 0;
    let mut found = None;
    let mut lines = hierarchy.lines();
    while let Some(l) = lines.next() {
        let l = l.trim();
        if l == format!("JOINT {joint}") {
            found = Some(offset);
        }
        if let Some(rest) = l.strip_prefix("CHANNELS ") {
            let n: usize = rest.split_whitespace().next().unwrap().parse().unwrap();
            if found == Some(offset) && l.contains("rotation") {
                break;
            }
            offset += n;
        }
    }
    let channel = found.expect("joint in the hierarchy");
    let mut out = format!("{hierarchy}MOTION");
    let mut data_line = 0;
    for l in motion.lines() {
        let is_data = l
            .trim_start()
            .starts_with(|c: char| c.is_ascii_digit() || c == '-');
        if is_data {
            if data_line == frame {
                let mut v: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
                v[channel] += degrees;
                let line: Vec<String> = v.iter().map(|x| format!("{x:.6}")).collect();
                out.push_str(&line.join(" "));
                out.push('\n');
                data_line += 1;
                continue;
            }
            data_line += 1;
        }
        out.push_str(l);
        out.push('\n');
    }
    out
}

#[test]
fn a_broken_frame_is_reported_and_an_unreadable_file_is_one_line() {
    let dir = std::env::temp_dir().join(format!("drdp-retarget-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(root().join("models/mocap/cmu_02_01_walk.bvh")).unwrap();
    // Frame 80 of 60 Hz (t = 1.33 s): the left knee twisted 120° sideways, a marker swap's
    // typical glitch; the H1 knee cannot follow, so the foot lands far from its target.
    let bad = dir.join("walk_glitch.bvh");
    std::fs::write(&bad, break_frame(&text, "ltibia", 80, 120.0)).unwrap();
    let out_npz = dir.join("walk_glitch.npz");
    let out = retarget(&bad, &out_npz, true);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(out_npz.exists());
    assert!(
        stderr.contains("warning") && stderr.contains("more than 10 cm"),
        "{stderr}"
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(
        report["frames_over_limit"].as_u64().unwrap() >= 1,
        "{report}"
    );
    let worst = &report["worst_frames"][0];
    let t = worst["t_s"].as_f64().unwrap();
    assert!(
        (t - 80.0 / 60.0).abs() < 0.05,
        "the worst frame is the broken one: {worst}"
    );
    assert!(worst["error_m"].as_f64().unwrap() > 0.15, "{worst}");
    assert!(
        worst["keypoint"].as_str().unwrap().starts_with("left_"),
        "{worst}"
    );
    // The clean clip's max is 10.2 cm (tests/mocap.rs holds it under 12): the glitch raised it.
    assert!(report["max_keypoint_error_m"].as_f64().unwrap() > 0.15);

    // A file that is not BVH: one line naming it, exit 1, nothing written.
    let junk = dir.join("junk.bvh");
    std::fs::write(&junk, "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0\n").unwrap();
    let junk_out = dir.join("junk.npz");
    let out = retarget(&junk, &junk_out, false);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("junk.bvh"), "{stderr}");
    assert!(!junk_out.exists());
    // A file that is not there at all.
    let out = retarget(&dir.join("missing.bvh"), &junk_out, false);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("missing.bvh") && stderr.trim().lines().count() == 1,
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
