//! Hardware in the loop: `rover sim-device` emulates the board and the
//! URG-04LX on pseudo-terminals, backed by the simulator at wall-clock
//! pace, and rover drives them through its real serial drivers.
//!
//! These run in wall-clock time, so they take one lock: two at once would
//! share the machine's cores and each other's timing.

mod common;
use common::*;
use rover::hw::board::driver::Board;
use rover::hw::board::protocol::{Request, flags};
use rover::hw::port::Address;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

static WALL_CLOCK: Mutex<()> = Mutex::new(());

fn serial() -> MutexGuard<'static, ()> {
    WALL_CLOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// A running `rover sim-device`: its stdin for faults, its log lines.
struct Device {
    child: Child,
    stdin: ChildStdin,
    lines: Arc<Mutex<Vec<String>>>,
    dir: PathBuf,
    camera_port: Option<u16>,
    lidar_tcp: Option<String>,
}

impl Device {
    fn start(name: &str, extra: &[&str]) -> Device {
        let dir = std::env::temp_dir().join(format!("rover-hw-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut child = Command::new(env!("CARGO_BIN_EXE_rover"))
            .args(["sim-device", "maps/plant.world.yaml", "--dir"])
            .arg(dir.join("dev"))
            .args(extra)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start sim-device");
        let stdin = child.stdin.take().unwrap();
        let stdout = child.stdout.take().unwrap();
        let lines = Arc::new(Mutex::new(Vec::new()));
        {
            let lines = Arc::clone(&lines);
            std::thread::spawn(move || {
                for l in BufReader::new(stdout).lines().map_while(Result::ok) {
                    lines.lock().unwrap().push(l);
                }
            });
        }
        let mut d = Device {
            child,
            stdin,
            lines,
            dir,
            camera_port: None,
            lidar_tcp: None,
        };
        d.wait_for("ready", Duration::from_secs(20));
        for l in d.log() {
            if let Some(a) = l.split("camera tcp ").nth(1) {
                d.camera_port = a.rsplit(':').next().and_then(|p| p.trim().parse().ok());
            }
            if let Some(a) = l.split("lidar tcp ").nth(1) {
                d.lidar_tcp = Some(a.trim().to_string());
            }
        }
        d
    }

    fn log(&self) -> Vec<String> {
        self.lines.lock().unwrap().clone()
    }

    fn wait_for(&self, text: &str, limit: Duration) -> String {
        let start = Instant::now();
        while start.elapsed() < limit {
            if let Some(l) = self.log().into_iter().find(|l| l.contains(text)) {
                return l;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        panic!("sim-device never said `{text}`:\n{}", self.log().join("\n"));
    }

    fn say(&mut self, command: &str) {
        writeln!(self.stdin, "{command}").unwrap();
        self.stdin.flush().unwrap();
    }

    fn port(&self, which: &str) -> String {
        self.dir.join("dev").join(which).display().to_string()
    }

    fn exec_args(&self, mission: &str) -> Vec<String> {
        let mut a = vec![
            "exec".to_string(),
            mission.to_string(),
            "--robot".into(),
            format!("serial:{}", self.port("board")),
            "--lidar".into(),
            format!("scip:{}", self.port("lidar")),
            "--out".into(),
            self.dir.join("runs").display().to_string(),
            "--store".into(),
            self.dir.join("readings.sqlite").display().to_string(),
        ];
        if let Some(p) = self.camera_port {
            a.push("--camera".into());
            a.push(format!("sim-tcp:127.0.0.1:{p}"));
        }
        a
    }

    fn exec(&self, mission: &str) -> Command {
        let mut c = Command::new(env!("CARGO_BIN_EXE_rover"));
        c.args(self.exec_args(mission))
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        c
    }
}

impl Drop for Device {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        // A failed test leaves its runs for the post-mortem.
        if std::thread::panicking() {
            eprintln!("kept {} for the failed test", self.dir.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// The silence a `board: watchdog stopped the motors, N ms after …` line names.
fn watchdog_ms(line: &str) -> u64 {
    line.split(", ")
        .nth(1)
        .and_then(|w| w.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{line}"))
}

fn report(dir: &Path) -> serde_json::Value {
    let runs = dir.join("runs");
    let run = std::fs::read_dir(&runs)
        .expect("runs folder")
        .filter_map(Result::ok)
        .map(|e| e.path())
        .max()
        .expect("a run");
    serde_json::from_str(&std::fs::read_to_string(run.join("report.json")).unwrap()).unwrap()
}

/// The board's watchdog, measured on the board's own clock: motors on,
/// then no frame for a while; the first frame after shows the stop.
#[test]
fn the_board_watchdog_stops_the_motors_200_ms_after_the_last_frame() {
    let _g = serial();
    let dev = Device::start("watchdog", &[]);
    let address = Address::Serial {
        path: dev.port("board").into(),
        baud: 115_200,
    };
    let mut board = Board::connect(&address).expect("connect");
    assert_eq!(board.version.protocol, 1);
    assert_eq!(board.version.ticks_per_wheel_rev, 1536);
    let set = Request::SetSpeeds {
        left_mm_s: 200,
        right_mm_s: 200,
    };
    for _ in 0..10 {
        board.request(set).unwrap();
        board.poll(Duration::from_millis(20)).unwrap();
    }
    let s = board.state().expect("a state");
    assert_ne!(s.flags & flags::MOTORS_ON, 0, "{s:?}");
    std::thread::sleep(Duration::from_millis(400));
    let line = dev.wait_for("watchdog stopped the motors", Duration::from_secs(2));
    let silent_ms = watchdog_ms(&line);
    // 200 ms, plus the emulator's loop: the simulator's 5 ms physics steps,
    // and more when a busy machine deschedules it (230 ms seen in a full
    // suite run). The firmware's own timing is tests/firmware.rs's.
    assert!((200..=250).contains(&silent_ms), "{line}");
    board.request(Request::Heartbeat).unwrap();
    board.poll(Duration::from_millis(100)).unwrap();
    let s = board.state().unwrap();
    assert_eq!(s.flags & flags::MOTORS_ON, 0, "{s:?}");
    assert_ne!(s.flags & flags::WATCHDOG_STOP, 0, "{s:?}");
    let stats = board.stats.clone();
    assert_eq!(stats.lost + stats.crc_errors, 0, "{stats:?}");
    assert!(stats.rtt_summary().unwrap()[3] < 100.0, "{stats:?}");
}

/// rover killed mid-drive: nothing more comes, and the board stops.
#[test]
fn killing_rover_mid_mission_lets_the_board_stop_the_motors() {
    let _g = serial();
    let dev = Device::start("kill", &[]);
    let mut exec = dev.exec("missions/route.mis").spawn().unwrap();
    // Driving to hall-centre by then (it waits there from 5.6 s).
    std::thread::sleep(Duration::from_secs(3));
    assert!(!dev.log().iter().any(|l| l.contains("watchdog")));
    exec.kill().unwrap();
    let _ = exec.wait();
    let line = dev.wait_for("watchdog stopped the motors", Duration::from_secs(2));
    let silent_ms = watchdog_ms(&line);
    assert!(silent_ms <= 250, "{line}");
}

/// The board goes silent: rover stops and ends the mission with the reason.
#[test]
fn a_silent_board_fails_the_step_with_a_reason() {
    let _g = serial();
    let mut dev = Device::start("silent", &[]);
    let exec = dev.exec("missions/route.mis").spawn().unwrap();
    std::thread::sleep(Duration::from_secs(3));
    dev.say("silence board");
    let silenced = Instant::now();
    let out = exec.wait_with_output().unwrap();
    let took = silenced.elapsed();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("motor board"), "{stdout}");
    assert!(stdout.contains("no reply for"), "{stdout}");
    // The fault comes 0.3 s after the last reply; the rest is writing files.
    assert!(took < Duration::from_secs(5), "{took:?}");
    let r = report(&dev.dir);
    let trace_dir = std::fs::read_dir(dev.dir.join("runs"))
        .unwrap()
        .filter_map(Result::ok)
        .next()
        .unwrap()
        .path();
    let trace = std::fs::read_to_string(trace_dir.join("trace.jsonl")).unwrap();
    let fault = trace
        .lines()
        .find(|l| l.contains("\"device fault"))
        .expect("a device event");
    let e: serde_json::Value = serde_json::from_str(fault).unwrap();
    // Then the wheels: the last pose line after the fault commands zero.
    let after: Vec<serde_json::Value> = trace
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter(|p| p["event"] == "pose" && p["t"].as_f64() > e["t"].as_f64())
        .collect();
    assert!(
        after
            .iter()
            .all(|p| p["wheels_mps"] == serde_json::json!([0.0, 0.0])),
        "{after:?}"
    );
    assert_eq!(r["outcome"], "failed", "{r}");
    // The board, silent, still has its watchdog.
    dev.wait_for("watchdog stopped the motors", Duration::from_secs(2));
}

#[test]
fn bad_ports_and_wrong_devices_exit_2_with_a_clear_message() {
    let _g = serial();
    let dev = Device::start("bad", &[]);
    let board = dev.port("board");
    let lidar = dev.port("lidar");
    let run = |robot: &str, lidar: &str| {
        rover(&[
            "exec",
            "missions/route.mis",
            "--robot",
            robot,
            "--lidar",
            lidar,
            "--out",
            &dev.dir.join("bad-runs").display().to_string(),
        ])
    };
    let r = run("serial:/dev/ttyNOPE9", &format!("scip:{lidar}"));
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("/dev/ttyNOPE9"), "{}", r.stderr);
    let r = run(&format!("serial:{board}@57600"), &format!("scip:{lidar}"));
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("no rover board answered"), "{}", r.stderr);
    assert!(r.stderr.contains("57600"), "{}", r.stderr);
    // The board's port where the lidar should be: not a URG.
    let r = run(&format!("serial:{board}"), &format!("scip:{board}"));
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("lidar"), "{}", r.stderr);
    // Busy: another program holds the board's port.
    let held = rover::hw::port::Serial::open(Path::new(&board), 115_200).expect("open");
    let r = run(&format!("serial:{board}"), &format!("scip:{lidar}"));
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("busy"), "{}", r.stderr);
    drop(held);
    let r = run("usb:/dev/x", &format!("scip:{lidar}"));
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("serial:PORT"), "{}", r.stderr);
    // A mission that looks for sensors, with no camera.
    let r = rover(&[
        "exec",
        "missions/plant.mis",
        "--robot",
        &format!("serial:{board}"),
        "--lidar",
        &format!("scip:{lidar}"),
    ]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("needs the camera"), "{}", r.stderr);
    // The real camera: a node that is not there, one that is no camera,
    // and colour alone for a mission that places sensors by depth.
    let with_camera = |mission: &str, camera: &[&str]| {
        let (b, l) = (format!("serial:{board}"), format!("scip:{lidar}"));
        let mut a = vec!["exec", mission, "--robot", &b, "--lidar", &l];
        a.extend_from_slice(camera);
        rover(&a)
    };
    let r = with_camera("missions/route.mis", &["--camera", "v4l2:/dev/video-none"]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(
        r.stderr.contains("no camera at /dev/video-none"),
        "{}",
        r.stderr
    );
    let r = with_camera("missions/route.mis", &["--camera", "v4l2:/dev/null"]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(
        r.stderr.contains("/dev/null is not a V4L2 device"),
        "{}",
        r.stderr
    );
    let r = with_camera("missions/plant.mis", &["--camera", "v4l2:/dev/null"]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("--depth v4l2:NODE"), "{}", r.stderr);
    let r = with_camera(
        "missions/route.mis",
        &["--camera", "v4l2:/dev/null", "--depth", "/dev/video1"],
    );
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("give v4l2:NODE"), "{}", r.stderr);
    let r = with_camera("missions/route.mis", &["--camera", "realsense"]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("v4l2:NODE"), "{}", r.stderr);
    // For technicians: one frame from a node.
    let r = rover(&["camera", "grab", "/dev/null", "--png", "/tmp/never.png"]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("not a V4L2 device"), "{}", r.stderr);
}

#[test]
fn a_board_of_another_protocol_version_is_refused() {
    let _g = serial();
    let dev = Device::start("version", &["--board-version", "2"]);
    let r = rover(&[
        "exec",
        "missions/route.mis",
        "--robot",
        &format!("serial:{}", dev.port("board")),
        "--lidar",
        &format!("scip:{}", dev.port("lidar")),
    ]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(
        r.stderr.contains("protocol version 2, rover speaks 1"),
        "{}",
        r.stderr
    );
}

/// A SCIP 2.0 client nobody here wrote (hokuyolx, PyPI; scripts/setup puts
/// it in .pydeps/) reads the emulated URG-04LX over TCP: its identity, its
/// time, and GD and MD scans equal to the simulator's.
#[test]
fn hokuyolx_reads_the_emulated_urg_04lx_over_tcp() {
    let _g = serial();
    let log = std::env::temp_dir().join(format!("rover-hw-scans-{}.jsonl", std::process::id()));
    let log_arg = log.display().to_string();
    let dev = Device::start("hokuyolx", &["--tcp", "0", "--scan-log", &log_arg]);
    let port = dev
        .lidar_tcp
        .as_deref()
        .and_then(|a| a.rsplit(':').next())
        .expect("a TCP port")
        .to_string();
    let root = env!("CARGO_MANIFEST_DIR");
    let out = Command::new("python3")
        .arg("scripts/hokuyolx_client.py")
        .arg(&port)
        .env("PYTHONPATH", format!("{root}/.pydeps"))
        .current_dir(root)
        .output()
        .expect("python3");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "hokuyolx failed (is .pydeps/ there? run scripts/setup):\n{stderr}"
    );
    let got: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    let p = &got["parameters"];
    assert_eq!(
        (&p["ARES"], &p["AMIN"], &p["AMAX"], &p["AFRT"]),
        (
            &serde_json::json!(1024),
            &serde_json::json!(44),
            &serde_json::json!(725),
            &serde_json::json!(384)
        ),
        "{p}"
    );
    assert!(
        got["version"]["PROD"]
            .as_str()
            .unwrap()
            .contains("URG-04LX")
    );
    assert_eq!(got["version"]["PROT"], "SCIP 2.0");
    assert_eq!(got["state"]["LASR"], "ON");
    // The simulator's scans, by the device's clock.
    let scans: Vec<(i64, Vec<i64>)> = std::fs::read_to_string(&log)
        .unwrap()
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            let r = v["ranges_mm"].as_array().unwrap();
            (
                v["t_ms"].as_i64().unwrap(),
                r.iter().map(|x| x.as_i64().unwrap()).collect(),
            )
        })
        .collect();
    let _ = std::fs::remove_file(&log);
    let mut offsets = Vec::new();
    let mut check = |what: &str, s: &serde_json::Value| {
        let ranges: Vec<i64> = s["ranges_mm"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_i64().unwrap())
            .collect();
        assert_eq!(ranges.len(), 682, "{what}");
        let (t_ms, _) = scans
            .iter()
            .find(|(_, r)| *r == ranges)
            .unwrap_or_else(|| panic!("{what}: no simulated scan has these ranges"));
        offsets.push(t_ms - s["timestamp_ms"].as_i64().unwrap());
    };
    check("GD", &got["gd"]);
    let md = got["md"].as_array().unwrap();
    assert_eq!(md.len(), 3);
    for (i, s) in md.iter().enumerate() {
        assert_eq!(s["pending"], 2 - i as i64);
        check("MD", s);
    }
    // One clock: the sensor's timestamps are the simulator's, less the
    // moment the session's sensor came up.
    assert!(offsets.iter().all(|&o| o == offsets[0]), "{offsets:?}");
}

#[test]
fn lidar_scan_reads_the_emulated_urg_and_refuses_a_board() {
    let _g = serial();
    let dev = Device::start("scan", &[]);
    let png = dev.dir.join("scan.png");
    let r = rover(&[
        "lidar",
        "scan",
        &dev.port("lidar"),
        "--count",
        "3",
        "--png",
        &png.display().to_string(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stdout.contains("URG-04LX"), "{}", r.stdout);
    assert!(r.stdout.contains("steps 44..725 of 1024"), "{}", r.stdout);
    assert!(r.stdout.contains("scan 3: "), "{}", r.stdout);
    assert!(r.stdout.contains("0 checksum errors"), "{}", r.stdout);
    let img = image::open(&png).expect("a PNG");
    assert_eq!((img.width(), img.height()), (600, 600));
    // The board's port answers no SCIP: a clear error, exit 2.
    let r = rover(&["lidar", "scan", &dev.port("board")]);
    assert_eq!(r.code, 2, "{}", r.stdout);
    assert!(
        r.stderr.contains("VV") || r.stderr.contains("QT"),
        "{}",
        r.stderr
    );
}

fn step_statuses(r: &serde_json::Value) -> Vec<(i64, String)> {
    r["steps"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| (s["line"].as_i64().unwrap(), s["status"].to_string()))
        .collect()
}

/// The fixed route through the drivers in the loop, with bad bytes, a bad
/// lidar status and the lidar's cable pulled on the way: the same outcome,
/// step for step, as in-process, and the report counts every fault.
#[test]
fn the_route_through_the_serial_drivers_ends_as_in_process_despite_faults() {
    let _g = serial();
    let in_process_dir =
        std::env::temp_dir().join(format!("rover-hw-inproc-{}", std::process::id()));
    let r = rover(&[
        "exec",
        "missions/route.mis",
        "--out",
        &in_process_dir.join("runs").display().to_string(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stdout);
    let in_process = report(&in_process_dir);
    let _ = std::fs::remove_dir_all(&in_process_dir);

    let mut dev = Device::start("route", &["--camera-tcp", "0"]);
    let exec = dev.exec("missions/route.mis").spawn().unwrap();
    let at = |s: f64| std::thread::sleep(Duration::from_secs_f64(s));
    at(8.0);
    dev.say("garbage board 300");
    dev.say("corrupt board 3");
    at(2.0);
    dev.say("garbage lidar 200");
    at(2.0);
    dev.say("bad-status lidar 0A");
    at(0.35);
    dev.say("bad-status lidar off");
    at(5.0);
    dev.say("unplug lidar 1");
    let out = exec.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{stdout}\n{}",
        dev.log().join("\n")
    );
    let hil = report(&dev.dir);
    assert_eq!(hil["outcome"], in_process["outcome"], "{stdout}");
    assert_eq!(step_statuses(&hil), step_statuses(&in_process), "{stdout}");
    assert_eq!(hil["collisions"], 0, "{stdout}");
    // At wall-clock pace it varies from run to run (0.04 to 0.30 m seen;
    // 0.04 m in-process); a diverged estimate shows as metres.
    let xte = hil["max_cross_track_error_m"].as_f64().unwrap();
    assert!(xte < 0.5, "max cross-track error {xte} m");
    let board = &hil["links"]["board"];
    let lidar = &hil["links"]["lidar"];
    let n = |v: &serde_json::Value| v.as_u64().unwrap_or(0);
    // Three corrupted replies: each is a CRC error, or lost when the
    // corruption made a 0x00 and split it.
    assert!(n(&board["crc_errors"]) >= 1, "{board}");
    assert!(n(&board["crc_errors"]) + n(&board["lost"]) >= 3, "{board}");
    assert!(
        n(&board["garbage_bytes"]) + n(&board["crc_errors"]) > 3,
        "{board}"
    );
    assert!(n(&board["replies"]) > 4000, "{board}");
    assert!(
        n(&lidar["checksum_errors"]) + n(&lidar["garbage_bytes"]) > 0,
        "{lidar}"
    );
    assert!(n(&lidar["outages"]) >= 1, "{lidar}");
    assert!(n(&lidar["reconnects"]) >= 1, "{lidar}");
    let rate = lidar["scan_rate_hz"].as_f64().unwrap();
    assert!(rate > 8.0, "{lidar}");
    // The pulled cable is in the log: held still, then resumed.
    let log = hil["log"].to_string();
    assert!(log.contains("holding still"), "{log}");
    assert!(log.contains("resumed"), "{log}");
}

/// Ctrl-C through the serial drivers: the robot stops at once (the truth
/// log stands still), the run is interrupted with a checkpoint, and
/// `--resume` finishes the route from where it stood, each step once.
#[test]
fn ctrl_c_stops_the_robot_and_resume_finishes_the_route() {
    let _g = serial();
    let truth = std::env::temp_dir().join(format!(
        "rover-hw-resume-truth-{}.jsonl",
        std::process::id()
    ));
    // With the camera: it sees the cable tray under the lidar's plane.
    let dev = Device::start(
        "resume",
        &[
            "--truth-log",
            &truth.display().to_string(),
            "--camera-tcp",
            "0",
        ],
    );
    let exec = dev.exec("missions/route.mis").spawn().unwrap();
    // Into the third step (the route's `try`), well past the wait.
    std::thread::sleep(Duration::from_secs(22));
    // SAFETY: a signal to our own child.
    assert_eq!(unsafe { libc::kill(exec.id() as i32, libc::SIGINT) }, 0);
    let interrupted_at = Instant::now();
    let out = exec.wait_with_output().unwrap();
    let stopped_in = interrupted_at.elapsed();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(
        stopped_in < Duration::from_secs(2),
        "took {stopped_in:?} to stop"
    );
    let first = report(&dev.dir);
    assert_eq!(first["outcome"], "interrupted", "{stdout}");
    let run_dir = stdout
        .lines()
        .find_map(|l| l.trim().strip_prefix("resume with: rover exec --resume "))
        .unwrap_or_else(|| panic!("no resume line in {stdout}"))
        .to_string();
    // Standing: the true pose half a second after the exit and a second later.
    std::thread::sleep(Duration::from_millis(500));
    let pose_now = || {
        let text = std::fs::read_to_string(&truth).unwrap();
        let last = text.lines().last().unwrap().to_string();
        let v: serde_json::Value = serde_json::from_str(&last).unwrap();
        (v["x_m"].as_f64().unwrap(), v["y_m"].as_f64().unwrap())
    };
    let a = pose_now();
    std::thread::sleep(Duration::from_secs(1));
    let b = pose_now();
    assert!(
        (a.0 - b.0).hypot(a.1 - b.1) < 0.005,
        "moved from {a:?} to {b:?} after Ctrl-C"
    );

    let mut args = dev.exec_args("missions/route.mis");
    // `--resume RUN` in place of the mission.
    args[1] = "--resume".into();
    args.insert(2, run_dir.clone());
    let out = Command::new(env!("CARGO_BIN_EXE_rover"))
        .args(&args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let stdout2 = String::from_utf8_lossy(&out.stdout).into_owned();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{stdout2}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let done: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(Path::new(&run_dir).join("report.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(done["outcome"], "succeeded", "{stdout2}");
    assert!(done["resumed_from"].is_string(), "{done}");
    // What finished before the interrupt is not run again: done, and no
    // runs in the resumed run.
    let statuses = |r: &serde_json::Value| -> Vec<(String, String, u64)> {
        r["steps"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|s| !s["id"].as_str().unwrap().contains('.'))
            .map(|s| {
                (
                    s["id"].as_str().unwrap().to_string(),
                    s["status"].as_str().unwrap().to_string(),
                    s["runs"].as_u64().unwrap(),
                )
            })
            .collect()
    };
    let before = statuses(&first);
    let after = statuses(&done);
    for ((id, status, _), (_, status2, runs2)) in before.iter().zip(&after) {
        if status == "done" {
            assert_eq!(
                (status2.as_str(), *runs2),
                ("done", 0),
                "step {id} ran again: {after:?}"
            );
        }
    }
    assert!(
        before.iter().filter(|s| s.1 == "done").count() >= 2,
        "{before:?}"
    );
    assert_eq!(done["collisions"], 0, "{stdout2}");
    let _ = std::fs::remove_file(&truth);
}

/// The board's cable pulled and plugged back, through `SerialRobot`
/// itself: the robot fails (within the 500 ms the protocol allows), keeps
/// reopening the port with back-off, and is whole again once it is back,
/// its encoder counts carried across.
#[test]
fn the_board_pulled_and_plugged_back_reconnects() {
    use rover::robot::{Health, Robot};
    let _g = serial();
    let mut dev = Device::start("replug", &[]);
    let board = Address::Serial {
        path: PathBuf::from(dev.port("board")),
        baud: 115_200,
    };
    let lidar = Address::Serial {
        path: PathBuf::from(dev.port("lidar")),
        baud: 19_200,
    };
    let mut robot =
        rover::hw::robot::SerialRobot::open(&board, &lidar, None, 15.0, 0.0).expect("open");
    let run_for =
        |robot: &mut rover::hw::robot::SerialRobot, s: f64, until: &dyn Fn(&Health) -> bool| {
            let start = Instant::now();
            while start.elapsed().as_secs_f64() < s {
                robot.set_wheel_speeds(0.1, 0.1);
                robot.advance(0.02);
                let h = robot.health();
                if until(&h) {
                    return Some((start.elapsed(), h));
                }
            }
            None
        };
    assert!(
        run_for(&mut robot, 1.0, &|h| *h != Health::Ok).is_none(),
        "unhealthy before the fault"
    );
    let before = robot.encoders();
    assert!(before.left > 0, "the wheels did not turn: {before:?}");
    dev.say("unplug board 1.5");
    let (took, h) =
        run_for(&mut robot, 2.0, &|h| matches!(h, Health::Failed(_))).expect("never failed");
    assert!(took < Duration::from_millis(500), "failed after {took:?}");
    let Health::Failed(why) = h else {
        unreachable!()
    };
    assert!(why.contains("motor board"), "{why}");
    // Back within the back-off's 2 s after the port returns.
    let (_, _) = run_for(&mut robot, 6.0, &|h| *h == Health::Ok).expect("never came back");
    assert!(
        run_for(&mut robot, 1.0, &|h| *h != Health::Ok).is_none(),
        "unhealthy after it came back"
    );
    let after = robot.encoders();
    assert!(
        after.left > before.left,
        "counts did not go on: {before:?} then {after:?}"
    );
    let links = robot.links().expect("links");
    assert!(links["board"]["reconnects"].as_u64() >= Some(1), "{links}");
    robot.stop();
}

/// On the serial robot BLE goes through BlueZ; this machine and CI have no
/// D-Bus system bus or adapter, so rover warns and the read fails with
/// the reason, while the mission's policy decides the rest.
#[test]
fn without_a_ble_adapter_the_serial_robots_read_fails_with_the_reason() {
    let _g = serial();
    let dir = std::env::temp_dir().join(format!("rover-hw-ble-mission-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    for d in ["maps", "missions"] {
        std::fs::create_dir_all(dir.join(d)).unwrap();
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for f in ["plant.yaml", "plant.pgm", "plant.places.yaml"] {
        std::fs::copy(root.join("maps").join(f), dir.join("maps").join(f)).unwrap();
    }
    let mission = dir.join("missions/ble.mis");
    std::fs::write(
        &mission,
        "mission \"ble\" {\n  map \"../maps/plant.yaml\"\n  read ble of sensor \"pump-1\" timeout 5 s\n}\n",
    )
    .unwrap();
    let dev = Device::start("ble", &[]);
    let out = dev.exec(&mission.display().to_string()).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stdout}{stderr}");
    assert!(stderr.contains("warning: no BLE adapter"), "{stderr}");
    let r = report(&dev.dir);
    let reason = r["steps"][0]["reason"].to_string();
    assert!(reason.contains("no BLE adapter: "), "{r}");
    let _ = std::fs::remove_dir_all(&dir);
}
