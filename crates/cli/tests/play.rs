//! `drdp play` tried as a person would: on a virtual X display (Xvfb), keys pressed with
//! xdotool (real XTEST events, as from a keyboard), screenshots taken with F12. Checks that
//! the command shown changed, that the robot walked, that Tab switched the policy and that
//! the pictures before and after differ where the overlay shows the command.
//!
//! Needs Debian's `xvfb` and `xdotool` (`apt-get install xvfb xdotool`); without them the
//! test says so and passes, unless DRDP_REQUIRE_XVFB=1 (then it fails), which is how a CI
//! machine that has them makes sure it ran.
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn have(tool: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {tool}")])
        .stdout(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

struct Killed(Child);
impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn xdotool(display: &str, args: &[&str]) -> String {
    let out = Command::new("xdotool")
        .args(args)
        .env("DISPLAY", display)
        .output()
        .expect("xdotool runs");
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

fn read_png(p: &Path) -> (u32, u32, Vec<u8>) {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(p).unwrap()));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

/// Fraction of pixels that differ between two RGB images in the rectangle [x0, x1) × [y0, y1).
fn changed(a: &[u8], b: &[u8], w: u32, (x0, y0, x1, y1): (u32, u32, u32, u32)) -> f64 {
    let mut n = 0;
    let mut d = 0;
    for y in y0..y1 {
        for x in x0..x1 {
            let i = ((y * w + x) * 3) as usize;
            n += 1;
            if a[i..i + 3] != b[i..i + 3] {
                d += 1;
            }
        }
    }
    d as f64 / n as f64
}

#[test]
fn keys_steer_the_robot_in_a_live_window() {
    if !have("Xvfb") || !have("xdotool") {
        assert!(
            std::env::var("DRDP_REQUIRE_XVFB").as_deref() != Ok("1"),
            "DRDP_REQUIRE_XVFB=1 but Xvfb or xdotool is missing (apt-get install xvfb xdotool)"
        );
        eprintln!("skipped: Xvfb or xdotool is missing (apt-get install xvfb xdotool)");
        return;
    }
    let exe = env!("CARGO_BIN_EXE_drdp");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let dir = std::env::temp_dir().join(format!("drdp-play-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let n = 90 + std::process::id() % 100;
    let display = format!(":{n}");
    let _xvfb = Killed(
        Command::new("Xvfb")
            .args([&display, "-screen", "0", "1024x768x24", "-nolisten", "tcp"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("Xvfb starts"),
    );
    let socket = PathBuf::from(format!("/tmp/.X11-unix/X{n}"));
    let t0 = Instant::now();
    while !socket.exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "Xvfb did not come up on {display}"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let trace = dir.join("trace.jsonl");
    let shots = dir.join("shots");
    let play = Command::new(exe)
        .args(["play", "--policy"])
        .arg(format!(
            "expert:{}",
            root.join("models/expert-h1").display()
        ))
        .args([
            "--policy",
            "zero",
            "--width",
            "640",
            "--height",
            "400",
            "--seconds",
            "40",
        ])
        .arg("--trace")
        .arg(&trace)
        .arg("--screenshots")
        .arg(&shots)
        .env("DISPLAY", &display)
        .stderr(Stdio::piped())
        .spawn()
        .expect("drdp play starts");
    let mut play = Killed(play);

    // The window, once it is mapped (model building takes a second or two).
    let t0 = Instant::now();
    let wid = loop {
        let w = xdotool(&display, &["search", "--name", "drdp play"]);
        if let Some(id) = w.lines().next().filter(|s| !s.is_empty()) {
            break id.to_string();
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no drdp play window appeared"
        );
        assert!(
            play.0.try_wait().unwrap().is_none(),
            "drdp play exited early"
        );
        std::thread::sleep(Duration::from_millis(200));
    };
    // No window manager runs on Xvfb: give the window the keyboard focus directly.
    xdotool(&display, &["windowfocus", "--sync", &wid]);
    std::thread::sleep(Duration::from_secs(2));
    xdotool(&display, &["key", "F12"]);
    std::thread::sleep(Duration::from_millis(500));
    for _ in 0..5 {
        xdotool(&display, &["key", "w"]);
        std::thread::sleep(Duration::from_millis(50));
    }
    xdotool(&display, &["key", "q"]);
    std::thread::sleep(Duration::from_secs(8));
    xdotool(&display, &["key", "F12"]);
    std::thread::sleep(Duration::from_millis(500));
    xdotool(&display, &["key", "Tab"]);
    std::thread::sleep(Duration::from_secs(1));
    xdotool(&display, &["key", "Escape"]);
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = play.0.try_wait().unwrap() {
            break s;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "Escape did not quit drdp play"
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    let mut err = String::new();
    use std::io::Read;
    play.0
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert!(status.success(), "drdp play failed: {err}");

    let lines: Vec<serde_json::Value> = std::fs::read_to_string(&trace)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert!(lines.len() > 50, "only {} trace lines", lines.len());
    let cmd = |l: &serde_json::Value| l["command"][0].as_f64().unwrap();
    let xy = |l: &serde_json::Value| {
        [
            l["base"][0].as_f64().unwrap(),
            l["base"][1].as_f64().unwrap(),
        ]
    };
    assert_eq!(cmd(&lines[0]), 0.0, "the session starts standing");
    let keys: Vec<String> = lines
        .iter()
        .flat_map(|l| {
            l["keys"]
                .as_array()
                .unwrap()
                .iter()
                .map(|k| k.as_str().unwrap().to_string())
        })
        .collect();
    assert_eq!(
        keys,
        ["F12", "W", "W", "W", "W", "W", "Q", "F12", "Tab"],
        "keys seen"
    );
    assert_eq!(
        lines.last().unwrap()["command"],
        serde_json::json!([0.5, 0.0, 0.2])
    );
    let first_walk = lines
        .iter()
        .position(|l| cmd(l) > 0.45)
        .unwrap_or_else(|| panic!("W never raised the command; stderr: {err}"));
    assert_eq!(cmd(&lines[first_walk]), 0.5, "five presses of W: 0.5 m/s");
    let last_expert = lines.iter().rposition(|l| l["policy"] == "expert").unwrap();
    // The spawn heading is random: the distance walked, whatever the direction.
    let (p, q) = (xy(&lines[first_walk]), xy(&lines[last_expert]));
    let walked = (q[0] - p[0]).hypot(q[1] - p[1]);
    let seconds =
        lines[last_expert]["t"].as_f64().unwrap() - lines[first_walk]["t"].as_f64().unwrap();
    assert!(
        walked > 0.25 * seconds && seconds > 5.0,
        "the robot moved {walked:.2} m in {seconds:.1} s at 0.5 m/s commanded"
    );
    assert_eq!(lines[last_expert]["falls"], 0, "the expert fell");
    // The commanded way, in the robot's frame: ahead at about 0.5 m/s, turning left once Q
    // asked for 0.2 rad/s (heading unwrapped over the 0.1 s lines).
    let q_at = lines
        .iter()
        .position(|l| l["keys"].as_array().unwrap().iter().any(|k| k == "Q"))
        .unwrap();
    let span = &lines[q_at + 20..=last_expert];
    let mean =
        |f: &dyn Fn(&serde_json::Value) -> f64| span.iter().map(f).sum::<f64>() / span.len() as f64;
    let vx = mean(&|l| l["velocity"][0].as_f64().unwrap());
    let vy = mean(&|l| l["velocity"][1].as_f64().unwrap());
    assert!(
        vx > 0.3 && vy.abs() < 0.2,
        "measured ({vx:.2}, {vy:.2}) m/s, commanded (0.5, 0)"
    );
    let mut turned = 0.0;
    for w in lines[q_at..=last_expert].windows(2) {
        let d = w[1]["heading"].as_f64().unwrap() - w[0]["heading"].as_f64().unwrap();
        turned +=
            (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    }
    let turn_s = lines[last_expert]["t"].as_f64().unwrap() - lines[q_at]["t"].as_f64().unwrap();
    assert!(
        turned > 0.25 * 0.2 * turn_s,
        "turned {turned:.2} rad in {turn_s:.1} s at 0.2 rad/s commanded"
    );
    assert_eq!(
        lines.last().unwrap()["policy"],
        "zero",
        "Tab did not switch to the second policy"
    );

    let a = read_png(&shots.join("play-0001.png"));
    let b = read_png(&shots.join("play-0002.png"));
    assert_eq!((a.0, a.1), (640, 400));
    // The overlay's command line (third line, y ≈ 48–68 px) and the scene both changed.
    assert!(
        changed(&a.2, &b.2, a.0, (10, 48, 300, 68)) > 0.01,
        "the command shown did not change"
    );
    assert!(
        changed(&a.2, &b.2, a.0, (0, 0, a.0, a.1)) > 0.05,
        "the picture did not change"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
