//! `rover teach` in a real terminal: tmux runs it, `send-keys` drives and
//! marks, `capture-pane` reads the screen. A short round in the plant is
//! taught, saved, checked and replayed with `rover exec`; another session
//! is stopped with Ctrl-C and recovered from its file. Without `tmux` the
//! tests fail: scripts/setup installs Debian's `tmux`.
//!
//! Teleop runs at the wall clock's pace, so these take about a minute;
//! each wait is on what the screen shows, not on time alone.

mod common;
use common::*;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// A tmux server of the test's own, gone when the test ends.
struct Tmux {
    socket: String,
    dir: PathBuf,
}

impl Tmux {
    /// `rover teach ARGS` in a 120×36 pane in `dir`; its exit code goes to `code.txt`.
    fn start(name: &str, dir: &Path, args: &str) -> Tmux {
        let found = Command::new("tmux").arg("-V").output();
        assert!(
            found.is_ok_and(|o| o.status.success()),
            "tmux is not installed: this test drives rover teach in a terminal; \
             run scripts/setup (as root it runs `apt-get install -y tmux`)"
        );
        let t = Tmux {
            socket: format!("rover-teach-{name}-{}", std::process::id()),
            dir: dir.to_path_buf(),
        };
        let command = format!(
            "{} teach {args} 2> stderr.txt; echo $? > code.txt; sleep 600",
            env!("CARGO_BIN_EXE_rover")
        );
        let ok = Command::new("tmux")
            .args(["-L", &t.socket, "-f", "/dev/null", "new-session", "-d"])
            .args(["-x", "120", "-y", "36", "-c"])
            .arg(dir)
            .arg(command)
            .env("XDG_DATA_HOME", data_home())
            .status()
            .unwrap();
        assert!(ok.success(), "tmux new-session");
        t
    }

    fn keys(&self, keys: &[&str]) {
        let ok = Command::new("tmux")
            .args(["-L", &self.socket, "send-keys", "-t", "0"])
            .args(keys)
            .status()
            .unwrap();
        assert!(ok.success(), "tmux send-keys {keys:?}");
    }

    /// Typed as text, not key names.
    fn type_text(&self, text: &str) {
        let ok = Command::new("tmux")
            .args(["-L", &self.socket, "send-keys", "-t", "0", "-l", text])
            .status()
            .unwrap();
        assert!(ok.success());
    }

    fn screen(&self) -> String {
        let out = Command::new("tmux")
            .args(["-L", &self.socket, "capture-pane", "-p", "-t", "0"])
            .output()
            .unwrap();
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    /// Wait (up to a generous bound for a loaded machine) until the screen shows `text`.
    fn wait_for(&self, text: &str) -> String {
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            let s = self.screen();
            if s.contains(text) {
                return s;
            }
            if Instant::now() > deadline {
                panic!(
                    "the screen never showed `{text}`; it shows:\n{s}\nstderr: {}",
                    std::fs::read_to_string(self.dir.join("stderr.txt")).unwrap_or_default()
                );
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// The exit code of `rover teach`, once it has one.
    fn exit_code(&self) -> i32 {
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            if let Ok(c) = std::fs::read_to_string(self.dir.join("code.txt"))
                && let Ok(code) = c.trim().parse()
            {
                return code;
            }
            if Instant::now() > deadline {
                panic!("rover teach did not exit; the screen:\n{}", self.screen());
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    fn stderr(&self) -> String {
        std::fs::read_to_string(self.dir.join("stderr.txt")).unwrap_or_default()
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = Command::new("tmux")
            .args(["-L", &self.socket, "kill-server"])
            .status();
    }
}

/// A workspace with a copy of the plant bundle and its world (teach writes
/// the places file).
fn workspace(name: &str) -> PathBuf {
    let ws = temp_dir(name);
    std::fs::create_dir_all(ws.join("missions")).unwrap();
    std::fs::create_dir_all(ws.join("maps")).unwrap();
    for f in [
        "plant.yaml",
        "plant.pgm",
        "plant.places.yaml",
        "plant.world.yaml",
    ] {
        std::fs::copy(root().join("maps").join(f), ws.join("maps").join(f)).unwrap();
    }
    ws
}

/// Drive at 0.2 m/s (four presses) for `s` seconds, then stop.
fn forward(t: &Tmux, s: f64) {
    t.keys(&["w", "w", "w", "w"]);
    t.wait_for("speed  +0.20 m/s");
    std::thread::sleep(Duration::from_secs_f64(s));
    t.keys(&["Space"]);
    t.wait_for("speed  +0.00 m/s  turn +0.0");
}

fn distance_to_polyline(p: (f64, f64), line: &[(f64, f64)]) -> f64 {
    line.windows(2)
        .map(|w| rover::teach::writer::segment_distance(p, w[0], w[1]))
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn a_taught_round_checks_and_replays_through_the_same_places() {
    let ws = workspace("teach-round");
    let t = Tmux::start("round", &ws, "missions/taught.mis --map maps/plant.yaml");
    t.wait_for("pose     1.00   0.80");
    // East along the hall's south wall, 1.4 m.
    forward(&t, 7.0);
    // Someone edits the places file during the session: kept.
    let places = ws.join("maps/plant.places.yaml");
    let text = std::fs::read_to_string(&places).unwrap();
    let edited = text.replacen(
        "places:\n",
        "places:\n  hand-added: { x_m: 9.0, y_m: 0.9, heading_deg: 0 }\n",
        1,
    );
    assert_ne!(edited, text);
    std::fs::write(&places, &edited).unwrap();
    t.keys(&["p"]);
    t.wait_for("place name");
    t.type_text("bench-a");
    t.keys(&["Enter"]);
    t.wait_for("1. place bench-a");
    // A quarter turn left (0.5 rad/s for π/4 s... π/2 / 0.5), then north 1.2 m.
    t.keys(&["a", "a", "a", "a", "a"]);
    t.wait_for("turn +0.5");
    std::thread::sleep(Duration::from_secs_f64(std::f64::consts::FRAC_PI_2 / 0.5));
    t.keys(&["Space"]);
    forward(&t, 6.0);
    t.keys(&["m"]);
    t.wait_for("2. waypoint");
    t.keys(&["r"]);
    t.wait_for("3. read");
    t.keys(&["t"]);
    t.wait_for("wait, seconds");
    t.keys(&["BSpace", "BSpace", "5", "Enter"]);
    let screen = t.wait_for("4. wait 5 s");
    println!("---- the teach screen before quitting ----\n{screen}");
    t.keys(&["q"]);
    assert_eq!(t.exit_code(), 0, "stderr: {}", t.stderr());

    let mission = std::fs::read_to_string(ws.join("missions/taught.mis")).unwrap();
    println!("---- missions/taught.mis ----\n{mission}");
    assert!(mission.contains("goto \"bench-a\""), "{mission}");
    assert!(mission.contains("read ble of"), "{mission}");
    assert!(mission.contains("wait 5 s"), "{mission}");
    assert!(mission.contains("# 1. place `bench-a` at "), "{mission}");
    let places_after = std::fs::read_to_string(&places).unwrap();
    assert!(places_after.contains("hand-added:"), "{places_after}");
    assert!(places_after.contains("bench-a: {"), "{places_after}");
    assert!(places_after.starts_with(&edited[..edited.find("places:").unwrap()]));
    let check = rover_in(&ws, &["check", "missions/taught.mis"]);
    assert_eq!(check.code, 0, "{}{}", check.stdout, check.stderr);
    let fmt = rover_in(&ws, &["fmt", "--check", "missions/taught.mis"]);
    assert_eq!(fmt.code, 0, "{}{}", fmt.stdout, fmt.stderr);

    let session: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(ws.join("missions/taught.teach.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(session["finished"], true);
    let marks = session["marks"].as_array().unwrap();
    assert_eq!(marks.len(), 4);
    let taught: Vec<(f64, f64)> = session["path"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let t = &p["true_pose"];
            (t["x_m"].as_f64().unwrap(), t["y_m"].as_f64().unwrap())
        })
        .collect();

    let out = ws.join("runs");
    let run = rover_in(
        &ws,
        &[
            "exec",
            "missions/taught.mis",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    println!("---- replay ----\n{}{}", run.stdout, run.stderr);
    assert_eq!(run.code, 0, "{}{}", run.stdout, run.stderr);
    let dir = run_dir(&out);
    let trace = std::fs::read_to_string(dir.join("trace.jsonl")).unwrap();
    let replayed: Vec<(f64, f64)> = trace
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter(|e| e["event"] == "pose")
        .map(|e| {
            (
                e["true"]["x_m"].as_f64().unwrap(),
                e["true"]["y_m"].as_f64().unwrap(),
            )
        })
        .collect();
    // Every mark is visited: the replay passes within 0.25 m of where it was taken.
    for (i, m) in marks.iter().enumerate() {
        let p = (
            m["pose"]["x_m"].as_f64().unwrap(),
            m["pose"]["y_m"].as_f64().unwrap(),
        );
        let nearest = replayed
            .iter()
            .map(|q| (q.0 - p.0).hypot(q.1 - p.1))
            .fold(f64::INFINITY, f64::min);
        println!(
            "mark {}: {:?} at ({:.2}, {:.2}); replay passes {nearest:.3} m from it",
            i + 1,
            m["kind"],
            p.0,
            p.1
        );
        assert!(nearest < 0.25, "mark {} not visited: {nearest:.3} m", i + 1);
    }
    // The replay's cross-track error against the taught path, both true poses.
    let xte = replayed
        .iter()
        .map(|&q| distance_to_polyline(q, &taught))
        .fold(0.0, f64::max);
    let report = report(&dir);
    println!(
        "replay: max cross-track error against the taught path {xte:.3} m ({} taught poses, {} replayed), collisions {}",
        taught.len(),
        replayed.len(),
        report["collisions"]
    );
    assert!(
        xte < 0.3,
        "the replay strays {xte:.3} m from the taught path"
    );
}

#[test]
fn ctrl_c_keeps_the_marks_and_recover_writes_the_mission() {
    let ws = workspace("teach-ctrl-c");
    let t = Tmux::start("ctrl-c", &ws, "missions/cut.mis --map maps/plant.yaml");
    t.wait_for("pose     1.00   0.80");
    forward(&t, 3.0);
    t.keys(&["m"]);
    t.wait_for("1. waypoint");
    t.keys(&["w", "w"]);
    t.wait_for("speed  +0.10");
    t.keys(&["C-c"]);
    assert_eq!(t.exit_code(), 1);
    let stderr = t.stderr();
    assert!(stderr.contains("interrupted (Ctrl-C): the robot is stopped; 1 mark(s) are saved in missions/cut.teach.json"), "{stderr}");
    assert!(!ws.join("missions/cut.mis").exists());
    let session = std::fs::read_to_string(ws.join("missions/cut.teach.json")).unwrap();
    assert!(session.contains("\"finished\": false"), "{session}");

    // A second session will not start over the first one's file.
    let again = rover_in(
        &ws,
        &["teach", "missions/cut.mis", "--map", "maps/plant.yaml"],
    );
    assert_eq!(again.code, 2);
    assert!(
        again.stderr.contains("--recover missions/cut.teach.json"),
        "{}",
        again.stderr
    );

    let rec = rover_in(
        &ws,
        &[
            "teach",
            "missions/cut.mis",
            "--recover",
            "missions/cut.teach.json",
        ],
    );
    assert_eq!(rec.code, 0, "{}{}", rec.stdout, rec.stderr);
    let mission = std::fs::read_to_string(ws.join("missions/cut.mis")).unwrap();
    assert!(mission.contains("# 1. waypoint at "), "{mission}");
    let check = rover_in(&ws, &["check", "missions/cut.mis"]);
    assert_eq!(check.code, 0, "{}{}", check.stdout, check.stderr);
}

#[test]
fn bad_teach_input_is_refused_with_its_reason() {
    let ws = workspace("teach-bad");
    let run = |args: &[&str]| rover_in(&ws, args);
    let r = run(&["teach", "missions/a.mis"]);
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("--map"), "{}", r.stderr);
    let r = run(&[
        "teach",
        "missions/a.mis",
        "--map",
        "maps/plant.yaml",
        "--lidar",
        "scip:/dev/null",
    ]);
    assert_eq!(r.code, 2);
    assert!(
        r.stderr.contains("--lidar comes with --robot"),
        "{}",
        r.stderr
    );
    let r = run(&["teach", "missions/a.txt", "--map", "maps/plant.yaml"]);
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("ends in .mis"), "{}", r.stderr);
    let r = run(&["teach", "missions/a.mis", "--map", "maps/nowhere.yaml"]);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("maps/nowhere.yaml"), "{}", r.stderr);
    // Not a terminal: refused before anything is written.
    let r = run(&["teach", "missions/a.mis", "--map", "maps/plant.yaml"]);
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("needs a terminal"), "{}", r.stderr);
    assert!(!ws.join("missions/a.teach.json").exists());
    // A broken session file names itself and the line.
    std::fs::write(
        ws.join("missions/b.teach.json"),
        "{\n  \"version\": 1,\n  oops\n}\n",
    )
    .unwrap();
    let r = run(&[
        "teach",
        "missions/b.mis",
        "--recover",
        "missions/b.teach.json",
    ]);
    assert_eq!(r.code, 1);
    assert!(
        r.stderr.contains("missions/b.teach.json: line 3"),
        "{}",
        r.stderr
    );
    // A mission that exists is never overwritten.
    std::fs::write(ws.join("missions/c.mis"), "keep me").unwrap();
    let r = run(&["teach", "missions/c.mis", "--map", "maps/plant.yaml"]);
    assert_eq!(r.code, 2);
    assert_eq!(
        std::fs::read_to_string(ws.join("missions/c.mis")).unwrap(),
        "keep me"
    );
}

/// The real robot's path through its serial drivers: `rover sim-device`
/// emulates the motor board and the URG-04LX on pseudo-terminals.
#[test]
fn teach_drives_the_robot_over_its_serial_ports() {
    let ws = workspace("teach-serial");
    let dev_dir = ws.join("dev");
    let mut device = Command::new(env!("CARGO_BIN_EXE_rover"))
        .args(["sim-device", "maps/plant.world.yaml", "--dir"])
        .arg(&dev_dir)
        .current_dir(&ws)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("start sim-device");
    let mut out = std::io::BufReader::new(device.stdout.take().unwrap());
    let mut line = String::new();
    while !line.contains("ready") {
        line.clear();
        let n = std::io::BufRead::read_line(&mut out, &mut line).unwrap();
        assert!(n > 0, "sim-device ended before it was ready");
    }
    std::thread::spawn(move || std::io::copy(&mut out, &mut std::io::sink()));
    let args = format!(
        "missions/serial.mis --map maps/plant.yaml --robot serial:{} --lidar scip:{}",
        dev_dir.join("board").display(),
        dev_dir.join("lidar").display()
    );
    let t = Tmux::start("serial", &ws, &args);
    t.wait_for("pose     1.00   0.80");
    forward(&t, 3.0);
    t.keys(&["m"]);
    t.wait_for("1. waypoint");
    t.keys(&["q"]);
    let code = t.exit_code();
    let _ = device.kill();
    let _ = device.wait();
    assert_eq!(code, 0, "stderr: {}", t.stderr());
    let mission = std::fs::read_to_string(ws.join("missions/serial.mis")).unwrap();
    println!("{mission}");
    assert!(mission.contains("on the robot (serial:"), "{mission}");
    let x: f64 = mission
        .split("# 1. waypoint at ")
        .nth(1)
        .and_then(|s| s.split(',').next())
        .and_then(|s| s.parse().ok())
        .expect("the waypoint's x");
    // 0.2 m/s for 3 s from x = 1.0, give or take the ramps and the keys.
    assert!((1.3..2.0).contains(&x), "the waypoint is at x = {x}");
    let check = rover_in(&ws, &["check", "missions/serial.mis"]);
    assert_eq!(check.code, 0, "{}{}", check.stdout, check.stderr);
}
