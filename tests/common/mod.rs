//! Drive the real `rover` binary from tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Third-party test data, vendored unedited with its sources and licences
/// (`tests/data/SOURCES.md`), so the suite passes on a bare clone.
pub fn test_data() -> PathBuf {
    root().join("tests/data")
}

#[must_use]
pub struct Run {
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
}

/// Run `rover ARGS` in the crate root.
pub fn rover(args: &[&str]) -> Run {
    rover_in(&root(), args)
}

pub fn rover_in(dir: &Path, args: &[&str]) -> Run {
    rover_env(dir, args, &[])
}

/// Run `rover ARGS` in `dir` with extra environment variables.
pub fn rover_env(dir: &Path, args: &[&str], env: &[(&str, &str)]) -> Run {
    let out: Output = Command::new(env!("CARGO_BIN_EXE_rover"))
        .args(args)
        .env("XDG_DATA_HOME", data_home())
        .envs(env.iter().copied())
        .current_dir(dir)
        .output()
        .expect("the rover binary runs");
    Run {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// `XDG_DATA_HOME` for every rover the tests run, so a run's default
/// readings store is in the temp dir, never in the real home.
pub fn data_home() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rover-test-data-home-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    dir
}

pub fn report(run_dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(run_dir.join("report.json")).expect("report.json");
    serde_json::from_str(&text).expect("report is JSON")
}

/// The single run folder under `out`.
pub fn run_dir(out: &Path) -> PathBuf {
    let dirs: Vec<PathBuf> = std::fs::read_dir(out)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_dir())
        .collect();
    assert_eq!(dirs.len(), 1, "one run folder in {}", out.display());
    dirs[0].clone()
}

/// A fresh, empty folder under the system temp dir.
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rover-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// A 5 m × 4 m room with one corner cut off and a pillar, as a world with
/// no map bundle: `map room` has to build the map the mission then uses.
pub fn small_room_workspace(name: &str) -> PathBuf {
    use rover::map::{FREE, Map, OCCUPIED, OccupancyGrid};
    let dir = temp_dir(name);
    std::fs::create_dir_all(dir.join("maps")).unwrap();
    std::fs::create_dir_all(dir.join("missions")).unwrap();
    let mut g = OccupancyGrid::filled(100, 80, 0.05, FREE);
    let mut block = |x0: usize, y0: usize, x1: usize, y1: usize| {
        for y in y0..y1 {
            for x in x0..x1 {
                g.set(x, y, OCCUPIED);
            }
        }
    };
    block(0, 0, 100, 2);
    block(0, 78, 100, 80);
    block(0, 0, 2, 80);
    block(98, 0, 100, 80);
    block(70, 50, 100, 80);
    block(30, 30, 38, 38);
    Map::from_grid(g, "room.pgm")
        .save(&dir.join("maps/room.yaml"))
        .unwrap();
    std::fs::write(
        dir.join("maps/room.world.yaml"),
        "layout: room.yaml\nseed: 3\nstart: { x_m: 1.0, y_m: 1.0, heading_deg: 0 }\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("missions/explore.mis"),
        "mission \"map a small room\" {\n  robot \"nexus-2wd\"\n  map room up to 6 m x 6 m save \"../maps/built.yaml\"\n  goto start\n}\n",
    )
    .unwrap();
    dir
}

/// Run the small room's `map room` mission on its world; the run and its folder.
pub fn explore_small_room(dir: &Path) -> (Run, PathBuf) {
    let out = dir.join("runs");
    let r = rover_in(
        dir,
        &[
            "exec",
            "missions/explore.mis",
            "--sim",
            "maps/room.world.yaml",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    (r, run_dir(&out))
}

/// Poses along `waypoints`: at each one a turn in place towards the next
/// in steps of at most `turn_step_rad`, then the leg driven in
/// `drive_steps(leg length)` equal steps (the last waypoint itself is not
/// included). What the SLAM tests replay their scans along.
pub fn turn_and_drive(
    waypoints: &[(f64, f64)],
    turn_step_rad: f64,
    drive_steps: impl Fn(f64) -> usize,
) -> Vec<rover::robot::Pose2> {
    use rover::robot::Pose2;
    let mut poses: Vec<Pose2> = Vec::new();
    for w in waypoints.windows(2) {
        let ((x0, y0), (x1, y1)) = (w[0], w[1]);
        let heading = f64::atan2(y1 - y0, x1 - x0);
        if let Some(last) = poses.last().copied() {
            let turn = rover::slam::se2::wrap(heading - last.theta_rad);
            let k = (turn.abs() / turn_step_rad).ceil() as usize;
            for j in 1..=k {
                poses.push(Pose2 {
                    theta_rad: last.theta_rad + turn * j as f64 / k as f64,
                    ..last
                });
            }
        }
        let k = drive_steps(f64::hypot(x1 - x0, y1 - y0));
        for j in 0..k {
            let f = j as f64 / k as f64;
            poses.push(Pose2 {
                x_m: x0 + f * (x1 - x0),
                y_m: y0 + f * (y1 - y0),
                theta_rad: heading,
            });
        }
    }
    poses
}
