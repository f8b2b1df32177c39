//! Collection into the LeRobot v3 layout on the real env: resume after a kill gives the same
//! bytes, metadata is consistent, verify catches corruption, stats match a recomputation.
use drdp_data::collect::{collect, read_manifest, CollectConfig};
use drdp_data::reader::{load, WindowSampler};
use drdp_data::verify::{compute_stats, verify};
use drdp_data::Setup;
use drdp_sim::{default_assets_dir, SimConfig, ZeroPolicy};
use std::path::{Path, PathBuf};

fn cfg(setup: Setup) -> CollectConfig {
    CollectConfig {
        setup,
        size: 1500,
        seed: 3,
        num_envs: 4,
        threads: 1,
        transitions_per_file: 500,
        expert: "zero".into(),
    }
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("drdp-data-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn run(c: &CollectConfig, out: &Path) {
    collect(
        &mut ZeroPolicy,
        c,
        &SimConfig::default(),
        out,
        &default_assets_dir(),
        None,
        &mut |_, _| {},
    )
    .unwrap();
}

fn files(out: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v = Vec::new();
    let mut stack = vec![out.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                v.push((
                    p.strip_prefix(out).unwrap().display().to_string(),
                    std::fs::read(&p).unwrap(),
                ));
            }
        }
    }
    v.sort();
    v
}

#[test]
fn killed_collection_resumes_to_identical_bytes() {
    let c = cfg(Setup::Perturbations);
    let a = dir("a");
    run(&c, &a);
    // Kill at several points inside the run: the progress callback panics mid-shard.
    let b = dir("b");
    for stop_at in [200u64, 700, 1400] {
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            collect(
                &mut ZeroPolicy,
                &c,
                &SimConfig::default(),
                &b,
                &default_assets_dir(),
                None,
                &mut |done, _| {
                    if done >= stop_at {
                        panic!("simulated kill");
                    }
                },
            )
        }));
        assert!(r.is_err(), "the simulated kill at {stop_at} did not happen");
    }
    // A stray temp file from a kill during a write must not matter.
    std::fs::write(b.join("data/chunk-000/file-002.parquet.tmp"), b"partial").ok();
    run(&c, &b);
    let (fa, mut fb) = (files(&a), files(&b));
    fb.retain(|(n, _)| !n.ends_with(".tmp"));
    assert_eq!(
        fa.iter().map(|f| &f.0).collect::<Vec<_>>(),
        fb.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    for ((n, x), (_, y)) in fa.iter().zip(&fb) {
        assert!(x == y, "{n} differs after resume");
    }
    assert_eq!(verify(&b).unwrap().0, 1500);
    std::fs::remove_dir_all(&a).ok();
    std::fs::remove_dir_all(&b).ok();
}

#[test]
fn layout_meta_and_stats_are_consistent() {
    let c = cfg(Setup::All);
    let out = dir("meta");
    run(&c, &out);
    let (frames, episodes) = verify(&out).unwrap();
    assert_eq!(frames, 1500);
    for f in [
        "meta/info.json",
        "meta/stats.json",
        "meta/tasks.parquet",
        "meta/episodes/chunk-000/file-000.parquet",
        "data/chunk-000/file-000.parquet",
        "data/chunk-000/file-002.parquet",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("meta/info.json")).unwrap())
            .unwrap();
    assert_eq!(info["codebase_version"], "v3.0");
    assert_eq!(info["fps"], 50);
    assert_eq!(info["robot_type"], "unitree_h1");
    assert_eq!(info["total_frames"], 1500);
    assert_eq!(info["total_episodes"], episodes);
    assert_eq!(info["features"]["observation.state"]["shape"][0], 63);
    assert_eq!(info["features"]["action"]["names"][3], "left_knee");
    // Stats on disk equal a recomputation from the data files.
    let m = read_manifest(&out).unwrap().unwrap();
    let on_disk: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("meta/stats.json")).unwrap())
            .unwrap();
    let again = serde_json::to_value(compute_stats(&out, &m).unwrap()).unwrap();
    fn close(a: &serde_json::Value, b: &serde_json::Value) -> bool {
        match (a, b) {
            (serde_json::Value::Object(x), serde_json::Value::Object(y)) => {
                x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| close(v, w)))
            }
            (serde_json::Value::Array(x), serde_json::Value::Array(y)) => {
                x.len() == y.len() && x.iter().zip(y).all(|(v, w)| close(v, w))
            }
            (serde_json::Value::Number(x), serde_json::Value::Number(y)) => {
                let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
                (x - y).abs() <= 1e-12 * (1.0 + x.abs())
            }
            _ => a == b,
        }
    }
    assert!(
        close(&on_disk, &again),
        "stats.json differs from a recomputation"
    );
    // And the mean equals the loaded column's mean.
    let d = load(&[out.clone()], &["action", "observation.state"]).unwrap();
    assert_eq!(d.frames(), 1500);
    let col = d.column("observation.state");
    let mean0 = (0..1500).map(|r| col[r * 63] as f64).sum::<f64>() / 1500.0;
    assert!((on_disk["observation.state"]["mean"][0].as_f64().unwrap() - mean0).abs() < 1e-6);
    // Episodes carry their randomization parameters.
    assert!(m.shards[0].episode_params[0].contains("dynamics"));
    let w = WindowSampler::new(&d, 8, 16);
    assert_eq!(w.len(), 1500);
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn verify_catches_corruption() {
    let c = CollectConfig {
        size: 600,
        transitions_per_file: 300,
        ..cfg(Setup::None)
    };
    let out = dir("verify");
    run(&c, &out);
    assert!(verify(&out).is_ok());
    let f = out.join("data/chunk-000/file-001.parquet");
    let bytes = std::fs::read(&f).unwrap();
    // A truncated file.
    std::fs::write(&f, &bytes[..bytes.len() / 2]).unwrap();
    let e = verify(&out).unwrap_err().to_string();
    assert!(e.contains("file-001.parquet"), "{e}");
    std::fs::write(&f, &bytes).unwrap();
    // A wrong count in the metadata.
    let info_path = out.join("meta/info.json");
    let info = std::fs::read_to_string(&info_path).unwrap();
    std::fs::write(
        &info_path,
        info.replace("\"total_frames\": 600", "\"total_frames\": 601"),
    )
    .unwrap();
    let e = verify(&out).unwrap_err().to_string();
    assert!(e.contains("total_frames"), "{e}");
    std::fs::write(&info_path, &info).unwrap();
    assert!(verify(&out).is_ok());
    // Bytes flipped in the middle of the file, inside its float data: the file still parses
    // and every value is finite, so only the hash the manifest recorded at commit shows it.
    let mut flipped = bytes.clone();
    let mid = flipped.len() / 2;
    for b in &mut flipped[mid..mid + 4] {
        *b ^= 0x01;
    }
    std::fs::write(&f, &flipped).unwrap();
    let e = verify(&out).unwrap_err().to_string();
    assert!(
        e.contains("file-001.parquet") && e.contains("contents changed"),
        "{e}"
    );
    let unhashed = |out: &Path| {
        let mut m = read_manifest(out).unwrap().unwrap();
        m.shards.iter_mut().for_each(|s| s.sha256 = None);
        drdp_data::manifest::write_manifest(out, &m).unwrap();
    };
    unhashed(&out);
    assert!(
        verify(&out).is_ok(),
        "without the hash (a dataset from before it) the flip goes unseen"
    );
    std::fs::write(&f, &bytes).unwrap();
    // A NaN in the data (rewrite a file through the library with one value poisoned).
    let mut batch = drdp_data::files::read_parquet(&f, None).unwrap();
    let state = drdp_data::files::f32_list(&batch, "observation.state", &f).unwrap();
    let mut poisoned = state.clone();
    poisoned[5 * 63 + 2] = f32::NAN;
    let field = std::sync::Arc::new(arrow::datatypes::Field::new(
        "item",
        arrow::datatypes::DataType::Float32,
        true,
    ));
    let col = arrow::array::FixedSizeListArray::new(
        field,
        63,
        std::sync::Arc::new(arrow::array::Float32Array::from(poisoned)),
        None,
    );
    let mut cols = batch.columns().to_vec();
    cols[0] = std::sync::Arc::new(col);
    batch = arrow::array::RecordBatch::try_new(batch.schema(), cols).unwrap();
    drdp_data::files::write_parquet(&f, &batch).unwrap();
    let e = verify(&out).unwrap_err().to_string();
    assert!(e.contains("NaN") && e.contains("row 5"), "{e}");
    // A different collection into the same folder is refused.
    let other = CollectConfig {
        seed: 4,
        ..c.clone()
    };
    let e = collect(
        &mut ZeroPolicy,
        &other,
        &SimConfig::default(),
        &out,
        &default_assets_dir(),
        None,
        &mut |_, _| {},
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("different collection"), "{e}");
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn datasets_of_two_control_blocks_do_not_load_together() {
    let small = CollectConfig {
        size: 100,
        transitions_per_file: 100,
        ..cfg(Setup::parse("none").unwrap())
    };
    let (a, b) = (dir("ctl-a"), dir("ctl-b"));
    let mut stiff = SimConfig::default();
    stiff.control = drdp_sim::config::ControlConfig::legacy();
    for (out, env) in [(&a, SimConfig::default()), (&b, stiff)] {
        collect(
            &mut ZeroPolicy,
            &small,
            &env,
            out,
            &default_assets_dir(),
            None,
            &mut |_, _| {},
        )
        .unwrap();
    }
    // Each alone records the control block it was collected under.
    let one = load(std::slice::from_ref(&b), &["action"]).unwrap();
    assert_eq!(one.control, Some(drdp_sim::config::ControlConfig::legacy()));
    let e = load(&[a.clone(), b.clone()], &["action"])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("control block") && e.contains("manifest.json"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}
