//! The command line: exit codes, `fmt`, `map info`, and what a mission may
//! not name.

mod common;
use common::*;

#[test]
fn usage_errors_exit_2_and_help_exits_0() {
    assert_eq!(rover(&[]).code, 2);
    assert_eq!(rover(&["frobnicate"]).code, 2);
    assert_eq!(rover(&["check"]).code, 2);
    assert_eq!(rover(&["--help"]).code, 0);
}

#[test]
fn missing_mission_file_is_an_io_error() {
    let r = rover(&["check", "missions/nope.mis"]);
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("missions/nope.mis"), "{}", r.stderr);
    assert!(r.stderr.contains("no such file"), "{}", r.stderr);
}

#[test]
fn check_json_reports_errors_with_positions() {
    let r = rover(&["check", "--json", "tests/bad/unknown-place.mis"]);
    assert_eq!(r.code, 1);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).expect("json");
    assert_eq!(v["valid"], false);
    let d = &v["diagnostics"][0];
    assert_eq!(d["line"], 3);
    assert_eq!(d["column"], 8);
    assert_eq!(d["help"], "did you mean `dock`?");
}

const MESSY: &str = "# header\nMISSION \"messy\"{map \"../maps/plant.yaml\" Robot nexus-2wd\n# own line\n\n\nGOTO dock   # trailing\n  try { goto 1 meters , 2 metres heading 90 degrees } else { goto start } on failure ABORT\nrepeat 2 { wait 5 seconds # inner\n}\n}\n# end\n";

const MESSY_FORMATTED: &str = "# header
mission \"messy\" {
  map \"../maps/plant.yaml\"
  robot \"nexus-2wd\"
  # own line

  goto \"dock\"  # trailing
  try {
    goto 1 m, 2 m heading 90 deg
  } else {
    goto start
  } on failure abort
  repeat 2 times {
    wait 5 s  # inner
  }
}
# end
";

#[test]
fn fmt_rewrites_canonically_keeps_comments_and_is_idempotent() {
    let dir = temp_dir("fmt");
    let file = dir.join("messy.mis");
    std::fs::write(&file, MESSY).unwrap();
    let f = file.to_str().unwrap();
    assert_eq!(rover(&["fmt", "--check", f]).code, 1);
    assert_eq!(
        std::fs::read_to_string(&file).unwrap(),
        MESSY,
        "--check changes nothing"
    );
    let r = rover(&["fmt", f]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(std::fs::read_to_string(&file).unwrap(), MESSY_FORMATTED);
    assert_eq!(
        rover(&["fmt", "--check", f]).code,
        0,
        "formatted output is stable"
    );
}

#[test]
fn fmt_of_an_invalid_file_leaves_it_untouched() {
    let dir = temp_dir("fmt-bad");
    let file = dir.join("bad.mis");
    let text = "mission \"x\" {\n  gotoo \"dock\"\n}\n";
    std::fs::write(&file, text).unwrap();
    let r = rover(&["fmt", file.to_str().unwrap()]);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("bad.mis:2:3"), "{}", r.stderr);
    assert_eq!(std::fs::read_to_string(&file).unwrap(), text);
}

#[test]
fn map_info_describes_the_plant_bundle() {
    let r = rover(&["map", "info", "maps/plant.yaml"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stdout.contains("220 x 220 px"), "{}", r.stdout);
    assert!(
        r.stdout.contains("pump-1 C4:7C:8D:6A:12:01"),
        "{}",
        r.stdout
    );
    let j = rover(&["map", "info", "--json", "maps/plant.yaml"]);
    let v: serde_json::Value = serde_json::from_str(&j.stdout).expect("json");
    let f = &v["info"]["fractions"];
    let sum = f["free"].as_f64().unwrap()
        + f["occupied"].as_f64().unwrap()
        + f["unknown"].as_f64().unwrap();
    assert!((sum - 1.0).abs() < 1e-9);
    assert_eq!(v["places"]["sensors"].as_array().unwrap().len(), 4);
}

#[test]
fn map_info_reads_the_ros_maps() {
    let data = test_data().join("ros_maps");
    let r = rover(&[
        "map",
        "info",
        data.join("turtlebot3_world/map.yaml").to_str().unwrap(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stdout.contains("384 x 384 px"), "{}", r.stdout);
    let r = rover(&[
        "map",
        "info",
        data.join("nav2_depot/depot.yaml").to_str().unwrap(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stdout.contains("604 x 307 px"), "{}", r.stdout);
}

#[test]
fn map_info_on_broken_yaml_names_file_and_line() {
    let dir = temp_dir("badmap");
    let yaml = dir.join("m.yaml");
    std::fs::write(
        &yaml,
        "image: m.pgm\nresolution: [oops\norigin: [0, 0, 0]\n",
    )
    .unwrap();
    let r = rover(&["map", "info", yaml.to_str().unwrap()]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(r.stderr.contains("m.yaml:"), "{}", r.stderr);
    let r = rover(&["map", "info", dir.join("none.yaml").to_str().unwrap()]);
    assert_eq!(r.code, 2, "{}", r.stderr);
}

#[test]
fn places_file_errors_name_the_file() {
    let dir = temp_dir("badplaces");
    std::fs::create_dir_all(dir.join("maps")).unwrap();
    std::fs::create_dir_all(dir.join("missions")).unwrap();
    for f in ["plant.yaml", "plant.pgm"] {
        std::fs::copy(root().join("maps").join(f), dir.join("maps").join(f)).unwrap();
    }
    std::fs::write(
        dir.join("maps/plant.places.yaml"),
        "places:\n  dock: { x_m: 1, y: 2 }\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("missions/m.mis"),
        "mission \"m\" {\n  map \"../maps/plant.yaml\"\n  goto \"dock\"\n}\n",
    )
    .unwrap();
    let r = rover_in(&dir, &["check", "missions/m.mis"]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(r.stderr.contains("plant.places.yaml:2:"), "{}", r.stderr);
}

#[cfg(unix)]
#[test]
fn a_symlink_out_of_the_workspace_is_refused() {
    let dir = temp_dir("symlink");
    std::fs::create_dir_all(dir.join("maps")).unwrap();
    std::fs::create_dir_all(dir.join("missions")).unwrap();
    let outside = temp_dir("symlink-outside");
    for f in ["plant.yaml", "plant.pgm"] {
        std::fs::copy(root().join("maps").join(f), outside.join(f)).unwrap();
    }
    std::os::unix::fs::symlink(outside.join("plant.yaml"), dir.join("maps/plant.yaml")).unwrap();
    std::fs::write(
        dir.join("missions/m.mis"),
        "mission \"m\" {\n  map \"../maps/plant.yaml\"\n}\n",
    )
    .unwrap();
    let r = rover_in(&dir, &["check", "missions/m.mis"]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(
        r.stderr.contains("outside the mission's workspace"),
        "{}",
        r.stderr
    );
}

#[test]
fn a_robot_profile_overrides_only_what_it_names() {
    let dir = temp_dir("profile");
    for d in ["maps", "missions", "robots"] {
        std::fs::create_dir_all(dir.join(d)).unwrap();
    }
    for f in ["plant.yaml", "plant.pgm", "plant.places.yaml"] {
        std::fs::copy(root().join("maps").join(f), dir.join("maps").join(f)).unwrap();
    }
    std::fs::write(
        dir.join("robots/slow.yaml"),
        "name: slow\nmax_wheel_speed_kmh: 1.0\n",
    )
    .unwrap();
    std::fs::write(dir.join("missions/m.mis"), "mission \"m\" {\n  map \"../maps/plant.yaml\"\n  robot \"slow\"\n  speed limit 2 km/h\n}\n").unwrap();
    let r = rover_in(&dir, &["check", "missions/m.mis"]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(
        r.stderr.contains("above what `slow` can drive"),
        "{}",
        r.stderr
    );
    std::fs::write(
        dir.join("robots/slow.yaml"),
        "name: slow\nmax_wheel_speed_kmh: 1.0\nwheel_diamter_m: 0.2\n",
    )
    .unwrap();
    let r = rover_in(&dir, &["check", "missions/m.mis"]);
    assert_eq!(r.code, 1);
    assert!(
        r.stderr.contains("slow.yaml:3:"),
        "a typo in a profile is positioned: {}",
        r.stderr
    );
}
