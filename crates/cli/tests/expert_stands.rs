//! The expert stands under a zero command (SPEC §2: standing is the policy's job, not the
//! gains'), and every policy runs on the control block it was trained with: the shipped
//! expert's own `policy/env.toml`, whatever the evaluation target's defaults are.
use std::path::{Path, PathBuf};
use std::process::Command;

fn shipped() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/expert-h1")
}

/// `drdp expert eval … --json` → (success rate, mean planar speed m/s).
fn eval(checkpoint: &Path, target: &str, extra: &[&str]) -> (f64, f64) {
    let out = Command::new(env!("CARGO_BIN_EXE_drdp"))
        .args(["expert", "eval", "--checkpoint"])
        .arg(checkpoint)
        .args([
            "--target",
            target,
            "--envs",
            "10",
            "--threads",
            "2",
            "--json",
        ])
        .args(extra)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let xy = &v["mean_velocity_xy"];
    let speed = xy[0].as_f64().unwrap().hypot(xy[1].as_f64().unwrap());
    (v["success_rate"].as_f64().unwrap(), speed)
}

#[test]
fn the_shipped_expert_stands_under_a_zero_command() {
    for target in ["flat", "randomized"] {
        let (success, speed) = eval(&shipped(), target, &["--command", "0,0,0"]);
        let need = if target == "flat" { 1.0 } else { 0.9 };
        assert!(success >= need, "{target}: success {success}");
        // Issue 55 asks ≤ 0.1 m/s of the next expert; the one shipped now (stiff legs)
        // drifts 0.11 m/s on flat ground (10 envs, seed 0).
        assert!(speed <= 0.15, "{target}: drifts at {speed} m/s");
    }
}

#[test]
fn an_expert_runs_on_the_gains_in_its_own_folder() {
    // The same weights with the gains in their env.toml swapped for the other control
    // block: evaluated on those, they walk differently — so the evaluation reads the
    // policy's folder, not the target's defaults.
    let src = shipped().join("policy");
    let env = std::fs::read_to_string(src.join("env.toml")).unwrap();
    let own = drdp_sim::SimConfig::from_toml_str(&env, &src.join("env.toml")).unwrap();
    let other_gains = if own.control == drdp_sim::config::ControlConfig::legacy() {
        drdp_sim::config::GainsConfig::default()
    } else {
        drdp_sim::config::GainsConfig::stiff_legs()
    };
    let swapped = std::env::temp_dir().join(format!("drdp-gains-{}", std::process::id()));
    std::fs::create_dir_all(&swapped).unwrap();
    for f in ["policy.json", "policy.safetensors"] {
        std::fs::copy(src.join(f), swapped.join(f)).unwrap();
    }
    let mut cfg = own.clone();
    cfg.control.gains = other_gains;
    std::fs::write(swapped.join("env.toml"), cfg.to_toml()).unwrap();
    let (own_success, own_speed) = eval(&shipped(), "flat", &[]);
    let (success, speed) = eval(&swapped, "flat", &[]);
    let _ = std::fs::remove_dir_all(&swapped);
    assert_eq!(own_success, 1.0);
    assert!(
        success < own_success || (speed - own_speed).abs() > 0.05,
        "the swapped gains changed nothing: success {success} vs {own_success}, speed {speed} vs {own_speed}"
    );
    // A control key on the command line is refused, not silently overridden.
    let out = Command::new(env!("CARGO_BIN_EXE_drdp"))
        .args(["expert", "eval", "--checkpoint"])
        .arg(shipped())
        .args(["--envs", "1", "--set", "control.gains.knee.kp=100"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("control block"), "{err}");
}
