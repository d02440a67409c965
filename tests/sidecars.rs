//! Robot profiles, places files and world files: the shipped ones load, and
//! broken ones give positioned errors instead of panics.

mod common;
use common::*;
use rover::places::Places;
use rover::profile::RobotProfile;
use rover::world::World;

#[test]
fn shipped_seed_profile_equals_the_built_in_defaults() {
    let p = RobotProfile::load(&root().join("robots/nexus-2wd.yaml")).expect("profile loads");
    assert_eq!(p, RobotProfile::default());
    assert_eq!(
        p.encoder_ticks_per_wheel_rev,
        12 * 2 * 64,
        "both edges of a 12 CPR disc through a 1:64 gearbox"
    );
    assert!((p.max_speed_mps() - 3.0 / 3.6).abs() < 1e-12);
}

#[test]
fn shipped_plant_world_loads_and_matches_its_places() {
    let world = World::load(&root().join("maps/plant.world.yaml")).expect("world loads");
    let places = Places::load(&root().join("maps/plant.places.yaml")).expect("places load");
    assert!(
        world
            .layout_path(&root().join("maps/plant.world.yaml"))
            .is_file()
    );
    // Every known sensor is in the world, near where the places file says.
    for s in &places.sensors {
        let w = world
            .sensors
            .iter()
            .find(|w| w.id == s.id)
            .expect("known sensor exists in the world");
        assert_eq!(w.ble_address, s.ble_address);
        assert!(((w.x_m - s.x_m).powi(2) + (w.y_m - s.y_m).powi(2)).sqrt() < 0.1);
    }
    assert!(
        world.sensors.len() > places.sensors.len(),
        "one sensor is left for the camera to find"
    );
    assert!(
        !world.distractors.is_empty() && world.obstacles.iter().any(|o| o.height_m < 0.125),
        "a low obstacle the lidar cannot see"
    );
}

fn write(name: &str, text: &str) -> std::path::PathBuf {
    let dir = temp_dir(name);
    let p = dir.join("f.yaml");
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn bad_sidecars_are_positioned_errors() {
    let cases: &[(&str, &str, &str)] = &[
        (
            "places",
            "places:\n  dock: { x_m: 1, y_m: oops }\n",
            "f.yaml",
        ),
        (
            "places",
            "sensors:\n  - { id: a, ble_address: \"nope\", x_m: 1, y_m: 1 }\n",
            "BLE address",
        ),
        (
            "places",
            "sensors:\n  - { id: a, ble_address: \"C4:7C:8D:6A:12:01\", x_m: 1, y_m: 1 }\n  - { id: a, ble_address: \"C4:7C:8D:6A:12:02\", x_m: 1, y_m: 1 }\n",
            "used twice",
        ),
        (
            "places",
            "zones:\n  z: { polygon_m: [[0, 0], [1, 1]] }\n",
            "at least 3 corners",
        ),
        ("places", "placez: {}\n", "f.yaml:1:"),
        (
            "world",
            "layout: x.yaml\nseed: 1\nstart: { x_m: 0, y_m: 0 }\nnoise: { ble_connect_failure_probability: 2 }\n",
            "between 0 and 1",
        ),
        (
            "world",
            "layout: x.yaml\nseed: -1\nstart: { x_m: 0, y_m: 0 }\n",
            "f.yaml",
        ),
        ("world", "[unclosed\n", "f.yaml"),
        ("robot", "wheel_base_m: -1\n", "positive"),
        ("robot", "lidar: { max_range_mm: 4 }\n", "f.yaml:1:"),
        (
            "robot",
            "camera: { obstacle_rate_hz: 30 }\n",
            "`camera.obstacle_rate_hz` must be above 0 and at most",
        ),
        (
            "robot",
            "camera: { free_floor: { median_px: 4 } }\n",
            "`median_px` must be odd",
        ),
        (
            "robot",
            "camera: { free_floor: { canny_low: 200 } }\n",
            "at most `canny_high`",
        ),
        ("robot", "camera: { pitch_deg: 75 }\n", "`camera.pitch_deg`"),
        (
            "robot",
            "lidar: { beyond_reliable_weight: 1.5 }\n",
            "`lidar.beyond_reliable_weight` must be between 0 and 1",
        ),
        (
            "robot",
            "lidar: { match_range_m: -1 }\n",
            "`lidar.match_range_m` must be a positive number",
        ),
        (
            "robot",
            "camera: { wall_tracking: { band_m: [0.6, 0.1] } }\n",
            "`camera.wall_tracking` needs `band_m` [low, high] with low < high",
        ),
        (
            "robot",
            "camera: { wall_tracking: { below_lidar_share: 2 } }\n",
            "`below_lidar_share` between 0 and 1",
        ),
        (
            "robot",
            "camera: { wall_tracking: { rate_hz: 0 } }\n",
            "`camera.wall_tracking.rate_hz` must be above 0",
        ),
    ];
    for (i, (kind, text, want)) in cases.iter().enumerate() {
        let p = write(&format!("sidecar-{i}"), text);
        let err = match *kind {
            "places" => Places::load(&p).err(),
            "world" => World::load(&p).err(),
            _ => RobotProfile::load(&p).err(),
        }
        .unwrap_or_else(|| panic!("case {i} ({kind}) must fail"));
        let rendered = err.render(None);
        assert!(
            rendered.contains(want),
            "case {i}: expected `{want}` in\n{rendered}"
        );
        assert!(
            rendered.contains("f.yaml"),
            "case {i} names the file:\n{rendered}"
        );
    }
}
