//! `rover new mission` and `rover new map`: the files they write check and
//! load, and nothing is overwritten.

mod common;
use common::*;
use std::path::Path;

fn plant_workspace(name: &str) -> std::path::PathBuf {
    let dir = temp_dir(name);
    std::fs::create_dir_all(dir.join("missions")).unwrap();
    std::fs::create_dir_all(dir.join("maps")).unwrap();
    for f in ["plant.yaml", "plant.pgm", "plant.places.yaml"] {
        std::fs::copy(root().join("maps").join(f), dir.join("maps").join(f)).unwrap();
    }
    dir
}

#[test]
fn new_mission_checks_clean_and_is_formatted() {
    let dir = plant_workspace("new-mission");
    let r = rover_in(
        &dir,
        &[
            "new",
            "mission",
            "missions/round",
            "--map",
            "maps/plant.yaml",
        ],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    let text = std::fs::read_to_string(dir.join("missions/round.mis")).unwrap();
    // Every place, zone and known sensor of the bundle is listed.
    let places = rover::places::Places::load(&dir.join("maps/plant.places.yaml")).unwrap();
    for name in places.places.keys().chain(places.zones.keys()) {
        assert!(
            text.contains(&format!("#   {name} ")) || text.contains(name.as_str()),
            "{name} missing:\n{text}"
        );
    }
    for s in &places.sensors {
        assert!(
            text.contains(&s.id) && text.contains(&s.ble_address),
            "{} missing:\n{text}",
            s.id
        );
    }
    assert!(text.contains("map \"../maps/plant.yaml\""), "{text}");
    assert!(
        text.contains("sweep spacing") && text.contains("for each sensor {"),
        "{text}"
    );

    let check = rover_in(&dir, &["check", "missions/round.mis"]);
    assert_eq!(
        check.code, 0,
        "rover check:\n{}{}",
        check.stdout, check.stderr
    );
    assert!(
        check.stderr.is_empty(),
        "no warnings expected:\n{}",
        check.stderr
    );
    let fmt = rover_in(&dir, &["fmt", "--check", "missions/round.mis"]);
    assert_eq!(fmt.code, 0, "not in fmt form:\n{}", fmt.stderr);

    // A second run refuses and leaves the file as it was.
    std::fs::write(dir.join("missions/round.mis"), "edited").unwrap();
    let again = rover_in(
        &dir,
        &[
            "new",
            "mission",
            "missions/round.mis",
            "--map",
            "maps/plant.yaml",
        ],
    );
    assert_eq!(again.code, 2);
    assert!(again.stderr.contains("exists"), "{}", again.stderr);
    assert_eq!(
        std::fs::read_to_string(dir.join("missions/round.mis")).unwrap(),
        "edited"
    );

    let bad_map = rover_in(
        &dir,
        &["new", "mission", "missions/x", "--map", "maps/none.yaml"],
    );
    assert_ne!(bad_map.code, 0);
    assert!(
        bad_map.stderr.contains("maps/none.yaml"),
        "{}",
        bad_map.stderr
    );
    assert!(!dir.join("missions/x.mis").exists());
}

/// A 40 x 20 floor plan: a black border, a black block in the top-left
/// corner and a mid-grey (light) smudge that must read as free.
fn write_plan(path: &Path) {
    let mut img = image::GrayImage::from_pixel(40, 20, image::Luma([255]));
    for (x, y, p) in img.enumerate_pixels_mut() {
        if x == 0 || y == 0 || x == 39 || y == 19 || (x < 10 && y < 5) {
            *p = image::Luma([20]);
        } else if (20..25).contains(&x) && (8..12).contains(&y) {
            *p = image::Luma([180]);
        }
    }
    img.save(path).unwrap();
}

#[test]
fn new_map_from_a_floor_plan() {
    let dir = temp_dir("new-map");
    std::fs::create_dir_all(dir.join("maps")).unwrap();
    write_plan(&dir.join("plan.png"));
    let r = rover_in(
        &dir,
        &[
            "new",
            "map",
            "maps/hall",
            "--from",
            "plan.png",
            "--resolution",
            "0.05m",
        ],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    let map = rover::map::Map::load(&dir.join("maps/hall.yaml")).expect("the bundle loads");
    assert_eq!((map.grid.width, map.grid.height), (40, 20));
    assert!((map.grid.resolution_m - 0.05).abs() < 1e-12);
    // The image's top-left block is the map's north-west corner.
    assert!(
        map.grid.is_occupied(5, 17),
        "top-left block, flipped to the top rows"
    );
    assert!(map.grid.is_free(5, 2), "bottom-left is free floor");
    assert!(map.grid.is_free(22, 10), "light grey is free");
    assert!(map.grid.is_occupied(39, 10), "east wall");
    let places =
        rover::places::Places::load(&dir.join("maps/hall.places.yaml")).expect("places load");
    assert!(places.places.is_empty() && places.sensors.is_empty());
    let info = rover_in(&dir, &["map", "info", "maps/hall.yaml"]);
    assert_eq!(info.code, 0, "{}", info.stderr);

    // Never overwrites: the bundle is left as it was.
    let before = std::fs::read(dir.join("maps/hall.pgm")).unwrap();
    let again = rover_in(
        &dir,
        &[
            "new",
            "map",
            "maps/hall",
            "--from",
            "plan.png",
            "--resolution",
            "0.1m",
        ],
    );
    assert_eq!(again.code, 2);
    assert!(again.stderr.contains("exists"), "{}", again.stderr);
    assert_eq!(std::fs::read(dir.join("maps/hall.pgm")).unwrap(), before);
}

#[test]
fn new_map_rejects_bad_images_and_resolutions() {
    let dir = temp_dir("new-map-bad");
    write_plan(&dir.join("plan.png"));
    std::fs::write(dir.join("garbage.png"), b"not a png at all").unwrap();
    let bad = rover_in(
        &dir,
        &[
            "new",
            "map",
            "a",
            "--from",
            "garbage.png",
            "--resolution",
            "0.05m",
        ],
    );
    assert_eq!(bad.code, 1, "{}", bad.stderr);
    assert!(
        bad.stderr.contains("garbage.png") && bad.stderr.contains("not a readable image"),
        "{}",
        bad.stderr
    );
    assert!(!dir.join("a.yaml").exists() && !dir.join("a.places.yaml").exists());

    let missing = rover_in(
        &dir,
        &[
            "new",
            "map",
            "a",
            "--from",
            "none.png",
            "--resolution",
            "0.05m",
        ],
    );
    assert_eq!(missing.code, 2, "{}", missing.stderr);
    for res in ["5kg", "0m", "abc", "3m"] {
        let r = rover_in(
            &dir,
            &["new", "map", "a", "--from", "plan.png", "--resolution", res],
        );
        assert_eq!(r.code, 2, "{res}: {}", r.stderr);
        assert!(
            r.stderr.contains(res) || r.stderr.contains("resolution"),
            "{res}: {}",
            r.stderr
        );
        assert!(!dir.join("a.yaml").exists());
    }
}
