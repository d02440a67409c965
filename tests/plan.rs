//! `rover plan` and `rover map roadmap` on real maps: paths are found, stay
//! clear, and bad input gets a clear message and exit 1 or 2.

mod common;
use common::*;

fn json(r: &Run) -> serde_json::Value {
    serde_json::from_str(&r.stdout).unwrap_or_else(|e| panic!("{e}: {}\n{}", r.stdout, r.stderr))
}

#[test]
fn plans_across_the_plant_along_the_roadmap() {
    let r = rover(&[
        "plan",
        "maps/plant.yaml",
        "--from",
        "1.0,0.8",
        "--to",
        "7.5,7.5",
        "--json",
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v = json(&r);
    let length = v["length_m"].as_f64().unwrap();
    let straight = ((7.5f64 - 1.0).powi(2) + (7.5f64 - 0.8).powi(2)).sqrt();
    assert!(
        length > straight && length < 3.0 * straight,
        "{length} vs {straight}"
    );
    assert!(v["min_clearance_m"].as_f64().unwrap() >= 0.0);
    assert_ne!(v["route"], "grid", "the roadmap joins these two");
    // Every sample of the smoothed path is in the robot's free space: at
    // least the footprint radius from walls (checked on the saved map).
    let map = rover::map::Map::load(&root().join("maps/plant.yaml")).unwrap();
    for p in v["path"].as_array().unwrap() {
        let (x, y) = (p[0].as_f64().unwrap(), p[1].as_f64().unwrap());
        let (cx, cy) = map.grid.world_to_cell(x, y).expect("on the map");
        assert!(map.grid.is_free(cx, cy), "({x}, {y}) is not free");
    }
    for key in [
        "load_us",
        "clearance_us",
        "skeleton_us",
        "roadmap_us",
        "search_us",
        "smooth_us",
    ] {
        assert!(v["times"][key].is_number(), "{key}");
    }
}

#[test]
fn plan_writes_a_png() {
    let dir = temp_dir("plan-png");
    let png = dir.join("path.png");
    let r = rover(&[
        "plan",
        "maps/plant.yaml",
        "--from",
        "1,0.8",
        "--to",
        "2.5,7.5",
        "--png",
        png.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    assert!(r.stdout.contains("length"), "{}", r.stdout);
}

#[test]
fn bad_ends_are_clear_errors() {
    let outside = rover(&["plan", "maps/plant.yaml", "--from", "-5,0", "--to", "2,2"]);
    assert_eq!(outside.code, 1);
    assert!(
        outside.stderr.contains("outside the map"),
        "{}",
        outside.stderr
    );
    let in_wall = rover(&[
        "plan",
        "maps/plant.yaml",
        "--from",
        "1,0.8",
        "--to",
        "5,3.3",
    ]);
    assert_eq!(in_wall.code, 1);
    assert!(
        in_wall.stderr.contains("not in free space"),
        "{}",
        in_wall.stderr
    );
    let garbage = rover(&[
        "plan",
        "maps/plant.yaml",
        "--from",
        "one,two",
        "--to",
        "2,2",
    ]);
    assert_eq!(garbage.code, 2, "{}", garbage.stderr);
    let missing = rover(&["plan", "maps/nope.yaml", "--from", "1,1", "--to", "2,2"]);
    assert_eq!(missing.code, 2, "{}", missing.stderr);
}

#[test]
fn a_map_with_no_free_space_is_refused() {
    let dir = temp_dir("plan-full");
    let grid = rover::map::OccupancyGrid::filled(40, 40, 0.05, 100);
    rover::map::Map::from_grid(grid, "full.pgm")
        .save(&dir.join("full.yaml"))
        .unwrap();
    let r = rover(&[
        "plan",
        dir.join("full.yaml").to_str().unwrap(),
        "--from",
        "0.5,0.5",
        "--to",
        "1,1",
    ]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(r.stderr.contains("no free space"), "{}", r.stderr);
}

#[test]
fn roadmaps_of_real_maps_have_nodes_and_edges() {
    let depot = test_data().join("ros_maps/nav2_depot/depot.yaml");
    let turtle = test_data().join("ros_maps/turtlebot3_world/map.yaml");
    for map in [root().join("maps/plant.yaml"), depot, turtle] {
        let r = rover(&["map", "roadmap", map.to_str().unwrap(), "--json"]);
        assert_eq!(r.code, 0, "{}: {}", map.display(), r.stderr);
        let v = json(&r);
        assert!(
            !v["nodes"].as_array().unwrap().is_empty(),
            "{}",
            map.display()
        );
        assert!(
            !v["edges"].as_array().unwrap().is_empty(),
            "{}",
            map.display()
        );
        for e in v["edges"].as_array().unwrap() {
            assert!(e["length_m"].as_f64().unwrap() > 0.0);
            assert!(e["min_clearance_m"].as_f64().unwrap() >= 0.0);
        }
    }
}

/// The Nav2 depot (30 m × 15 m, 5 cm) as shipped, and resampled to 3 cm
/// cells (nearest neighbour) in a temp folder: (label, map YAML).
fn depot_at_both_resolutions() -> Vec<(&'static str, std::path::PathBuf)> {
    let depot = test_data().join("ros_maps/nav2_depot/depot.yaml");
    let map = rover::map::Map::load(&depot).unwrap();
    assert_eq!(map.grid.resolution_m, 0.05);
    let fine = map.grid.resampled(0.03).expect("a 3 cm grid");
    assert_eq!((fine.width, fine.height), (1007, 512));
    let dir = temp_dir("plan-depot-3cm");
    let fine_yaml = dir.join("depot-3cm.yaml");
    rover::map::Map::from_grid(fine, "depot-3cm.pgm")
        .save(&fine_yaml)
        .unwrap();
    vec![("5 cm", depot), ("3 cm", fine_yaml)]
}

/// On the depot at 3 cm, the old 40-cell join radius (1.2 m) left these ends
/// unjoined and `rover plan` fell back to grid A*, hugging the inflated
/// shelves; with metric joins both resolutions plan on the roadmap, with
/// clearance and length alike.
#[test]
fn the_depot_plans_on_the_roadmap_at_5_cm_and_at_3_cm() {
    let maps = depot_at_both_resolutions();
    let pairs = [
        ((4.0, 1.5), (8.5, 4.5)),
        ((8.0, 9.5), (15.0, 11.5)),
        ((27.0, 1.5), (9.0, 10.0)),
        ((13.0, 5.0), (26.0, 14.5)),
        ((6.5, 6.0), (25.0, 8.0)),
        ((15.5, 1.5), (7.0, 11.0)),
        ((29.5, 4.0), (2.5, 1.0)),
    ];
    for (from, to) in pairs {
        let mut seen = Vec::new();
        for (label, yaml) in &maps {
            let (f, t) = (
                format!("{},{}", from.0, from.1),
                format!("{},{}", to.0, to.1),
            );
            let r = rover(&[
                "plan",
                yaml.to_str().unwrap(),
                "--from",
                &f,
                "--to",
                &t,
                "--json",
            ]);
            assert_eq!(r.code, 0, "{label} {from:?} → {to:?}: {}", r.stderr);
            let v = json(&r);
            assert_eq!(
                v["route"], "roadmap",
                "{label} {from:?} → {to:?}: {}",
                v["route"]
            );
            seen.push((
                v["min_clearance_m"].as_f64().unwrap(),
                v["length_m"].as_f64().unwrap(),
            ));
        }
        let ((c5, l5), (c3, l3)) = (seen[0], seen[1]);
        eprintln!(
            "{from:?} → {to:?}: 5 cm {l5:.2} m, clearance {c5:.2} m; 3 cm {l3:.2} m, clearance {c3:.2} m"
        );
        // Alike to within a 5 cm cell plus a tenth, and a fifth in length.
        assert!(
            (c5 - c3).abs() <= 0.05 + 0.1 * c5.max(c3),
            "{from:?} → {to:?}: clearance {c5} m at 5 cm, {c3} m at 3 cm"
        );
        assert!(
            (l5 - l3).abs() <= 0.2 * l5,
            "{from:?} → {to:?}: length {l5} m at 5 cm, {l3} m at 3 cm"
        );
    }
}
