//! The module slots: every implementation of every slot runs a mission,
//! the profile's `modules:` section is checked with positions, and a module
//! that cannot start stops the run before the robot moves.

mod common;
use common::*;
use std::path::{Path, PathBuf};

/// A workspace with the plant's map bundle, a robot profile that ends with
/// `modules`, and `mission` as `missions/m.mis`.
fn workspace(name: &str, modules: &str, mission: &str) -> PathBuf {
    let dir = temp_dir(name);
    for sub in ["maps", "missions", "robots"] {
        std::fs::create_dir_all(dir.join(sub)).unwrap();
    }
    for f in [
        "plant.yaml",
        "plant.pgm",
        "plant.places.yaml",
        "plant.world.yaml",
    ] {
        std::fs::copy(root().join("maps").join(f), dir.join("maps").join(f)).unwrap();
    }
    // The shipped profile's own `modules:` section (the last one) gives way to the test's.
    let profile = std::fs::read_to_string(root().join("robots/nexus-2wd.yaml")).unwrap();
    let own = profile.find("\nmodules:").map_or(profile.len(), |i| i + 1);
    std::fs::write(
        dir.join("robots/nexus-2wd.yaml"),
        format!("{}{modules}", &profile[..own]),
    )
    .unwrap();
    std::fs::write(dir.join("missions/m.mis"), mission).unwrap();
    dir
}

/// Find the robot, drive to the hall and back: planner, follower, localizer.
const ROUND: &str = "mission \"modules\" {\n  map \"../maps/plant.yaml\"\n  robot \"nexus-2wd\"\n  speed limit 3 km/h\n\n  localize near \"dock\" within 0.3 m\n  goto \"hall-centre\"\n  goto \"dock\"\n}\n";

fn exec_in(dir: &Path) -> (Run, serde_json::Value, PathBuf) {
    let out = dir.join("runs");
    let r = rover_in(
        dir,
        &["exec", "missions/m.mis", "--out", out.to_str().unwrap()],
    );
    let run = run_dir(&out);
    (r, report(&run), run)
}

#[test]
fn every_planner_follower_and_localizer_runs_the_round() {
    let choices = [
        ("", ["roadmap", "lqr", "particle-filter"]),
        (
            "modules:\n  planner: grid\n",
            ["grid", "lqr", "particle-filter"],
        ),
        (
            "modules:\n  follower: pure-pursuit\n",
            ["roadmap", "pure-pursuit", "particle-filter"],
        ),
        (
            "modules:\n  localizer: scan-match\n",
            ["roadmap", "lqr", "scan-match"],
        ),
    ];
    for (i, (modules, [planner, follower, localizer])) in choices.iter().enumerate() {
        let dir = workspace(&format!("modules-{i}"), modules, ROUND);
        let (r, rep, _) = exec_in(&dir);
        assert_eq!(r.code, 0, "{modules}\n{}\n{}", r.stdout, r.stderr);
        assert_eq!(rep["outcome"], "succeeded", "{modules}: {rep}");
        let m = &rep["modules"];
        assert_eq!(
            (&m["planner"], &m["follower"], &m["localizer"]),
            (
                &serde_json::json!(planner),
                &serde_json::json!(follower),
                &serde_json::json!(localizer)
            ),
            "report.json names the modules that ran"
        );
        let xte = rep["max_cross_track_error_m"].as_f64().unwrap();
        let pose_error = rep["max_position_error_m"].as_f64().unwrap();
        println!(
            "{planner} / {follower} / {localizer}: {:.1} m, max cross-track {xte:.3} m, max pose error {pose_error:.3} m, {} collisions",
            rep["distance_m"].as_f64().unwrap(),
            rep["collisions"]
        );
        assert!(xte < 0.3 && pose_error < 0.2, "{modules}: {rep}");
    }
}

#[test]
fn check_prints_the_modules_the_plan_uses() {
    let dir = workspace(
        "modules-check",
        "modules:\n  follower: pure-pursuit\n",
        ROUND,
    );
    let r = rover_in(&dir, &["check", "missions/m.mis"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(
        r.stdout.contains(
            "modules planner roadmap, follower pure-pursuit, localizer particle-filter\n"
        ),
        "{}",
        r.stdout
    );
    let r = rover_in(&dir, &["check", "--json", "missions/m.mis"]);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    assert_eq!(
        v["summary"]["modules"][1],
        serde_json::json!({ "slot": "follower", "module": "pure-pursuit" })
    );
}

#[test]
fn a_wrong_module_name_is_a_positioned_error_in_the_profile() {
    let cases = [
        (
            "modules:\n  follower: pure-persuit\n",
            "unknown follower `pure-persuit`",
            "did you mean `pure-pursuit`?",
        ),
        (
            "modules:\n  planner: lqr\n",
            "`lqr` is a follower, not a planner",
            "set it under `follower:`",
        ),
        (
            "modules:\n  plannr: grid\n",
            "unknown field `plannr`",
            "did you mean `planner`?",
        ),
    ];
    for (i, (modules, message, help)) in cases.iter().enumerate() {
        let dir = workspace(&format!("modules-bad-{i}"), modules, ROUND);
        let r = rover_in(&dir, &["check", "missions/m.mis"]);
        assert_eq!(r.code, 1, "{}", r.stderr);
        assert!(r.stderr.contains(message), "{}", r.stderr);
        assert!(r.stderr.contains(help), "{}", r.stderr);
        // The profile's last lines are the modules section: its line:col.
        let lines = std::fs::read_to_string(dir.join("robots/nexus-2wd.yaml"))
            .unwrap()
            .lines()
            .count();
        assert!(
            r.stderr
                .contains(&format!("robots/nexus-2wd.yaml:{lines}:")),
            "{}",
            r.stderr
        );
        // `exec` refuses the same way, before anything runs.
        let r = rover_in(&dir, &["exec", "missions/m.mis", "--out", "runs"]);
        assert_eq!(r.code, 1, "{}", r.stderr);
        assert!(!dir.join("runs").exists(), "nothing ran");
    }
}

#[test]
fn a_module_that_cannot_start_fails_before_the_robot_moves() {
    let dir = workspace(
        "modules-mobilenet",
        "modules:\n  detector: mobilenet\n",
        ROUND,
    );
    // The workspace's own model (it overrides the built-in one) is not ONNX.
    std::fs::create_dir_all(dir.join("models")).unwrap();
    let bad = root().join("tests/fixtures/vision/models/corrupt");
    std::fs::copy(
        bad.with_extension("onnx"),
        dir.join("models/sensor-detector.onnx"),
    )
    .unwrap();
    std::fs::copy(
        bad.with_extension("json"),
        dir.join("models/sensor-detector.json"),
    )
    .unwrap();
    let (r, rep, run) = exec_in(&dir);
    assert_eq!(r.code, 1, "{}", r.stdout);
    assert_eq!(rep["outcome"], "failed");
    let reason = rep["reason"].as_str().unwrap();
    assert!(
        reason.contains("cannot start detector `mobilenet`")
            && reason.contains("is not a usable ONNX model"),
        "{reason}"
    );
    assert_eq!(rep["distance_m"], 0.0);
    assert!(
        rep["steps"]
            .as_array()
            .unwrap()
            .iter()
            .all(|s| s["status"] == "not_started")
    );
    let files: Vec<_> = std::fs::read_dir(&run)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(files, ["report.json"], "only the report is written");
}

#[test]
fn modules_lists_every_slot_with_one_default() {
    let r = rover(&["modules", "--json"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    let slots = v["slots"].as_array().unwrap();
    let names: Vec<_> = slots.iter().map(|s| s["slot"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        ["planner", "follower", "localizer", "mapper", "detector"]
    );
    for s in slots {
        let modules = s["modules"].as_array().unwrap();
        assert_eq!(
            modules.iter().filter(|m| m["default"] == true).count(),
            1,
            "{s}"
        );
        assert!(
            modules
                .iter()
                .all(|m| !m["summary"].as_str().unwrap().is_empty())
        );
    }
    let text = rover(&["modules"]);
    assert!(text.stdout.contains("pure-pursuit"), "{}", text.stdout);
}

#[test]
fn scan_match_refuses_localize_without_near_at_check_time() {
    let mission = ROUND.replace("localize near \"dock\" within 0.3 m", "localize");
    let dir = workspace(
        "modules-no-near",
        "modules:\n  localizer: scan-match\n",
        &mission,
    );
    let r = rover_in(&dir, &["check", "missions/m.mis"]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(
        r.stderr
            .contains("localizes with `scan-match`, which only tracks")
            && r.stderr.contains("missions/m.mis:6:3"),
        "{}",
        r.stderr
    );
    // With the particle filter the same mission is valid.
    let dir = workspace("modules-no-near-pf", "", &mission);
    let r = rover_in(&dir, &["check", "missions/m.mis"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
}

/// `map room` in a small room, then `goto start` on the map it built:
/// mapper, planner, follower and the localizer's tracking all run; the
/// detector is started with the others.
#[test]
fn one_mission_runs_through_every_implementation_of_every_slot() {
    let all = rover::modules::implementations();
    for imp in &all {
        let dir = small_room_workspace(&format!("every-{}", imp.name));
        std::fs::create_dir_all(dir.join("robots")).unwrap();
        std::fs::write(
            dir.join("robots/nexus-2wd.yaml"),
            format!(
                "name: nexus-2wd\nmodules:\n  {}: {}\n",
                imp.slot.name(),
                imp.name
            ),
        )
        .unwrap();
        let (r, run) = explore_small_room(&dir);
        let rep = report(&run);
        assert_eq!(
            rep["modules"][imp.slot.name()],
            imp.name,
            "report.json names the module"
        );
        assert_eq!(
            r.code,
            0,
            "{} {}: {}\n{}",
            imp.slot.name(),
            imp.name,
            r.stdout,
            r.stderr
        );
        assert_eq!(rep["outcome"], "succeeded", "{rep}");
        println!(
            "{:<9} {:<16} {:>5.1} m, {:>5.1} s, max cross-track {:.3} m, {} closures",
            imp.slot.name(),
            imp.name,
            rep["distance_m"].as_f64().unwrap(),
            rep["sim_time_s"].as_f64().unwrap(),
            rep["max_cross_track_error_m"].as_f64().unwrap(),
            rep["mapped"][0]["loop_closures"]
        );
    }
}
