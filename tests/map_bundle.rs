//! Map bundles: the shipped ROS maps and `maps/plant.*` load with the right
//! geometry and save back byte-for-byte; pixels become occupancy exactly as in
//! Nav2's map server; bad inputs are errors that name the file, never panics.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rover::map::*;
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data");
const MAPS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/maps");

const TOLERANCE: f64 = 1e-9;

fn turtlebot3_yaml() -> PathBuf {
    Path::new(DATA).join("ros_maps/turtlebot3_world/map.yaml")
}

fn depot_yaml() -> PathBuf {
    Path::new(DATA).join("ros_maps/nav2_depot/depot.yaml")
}

fn plant_yaml() -> PathBuf {
    Path::new(MAPS).join("plant.yaml")
}

/// A fresh folder under the system temp dir, removed when dropped.
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> TempDir {
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let dir = std::env::temp_dir().join(format!(
            "rover-map-test-{}-{name}-{}",
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed)
        ));
        fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }

    fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }

    /// Writes `m.yaml` (and `m.pgm` when given) and returns the yaml path.
    fn bundle(&self, yaml: &str, pgm: Option<&[u8]>) -> PathBuf {
        if let Some(pgm) = pgm {
            fs::write(self.path("m.pgm"), pgm).unwrap();
        }
        fs::write(self.path("m.yaml"), yaml).unwrap();
        self.path("m.yaml")
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

/// A one-image bundle YAML with Nav2's map_saver thresholds (0.65 / 0.25).
fn yaml_with(mode: &str, negate: u8) -> String {
    format!(
        "image: m.pgm\nmode: {mode}\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: {negate}\n\
         occupied_thresh: 0.65\nfree_thresh: 0.25\n"
    )
}

/// One-row P2 image of `values` out of `maxval`.
fn p2_row(values: &[u8], maxval: u8) -> Vec<u8> {
    let body: Vec<String> = values.iter().map(|v| v.to_string()).collect();
    format!("P2\n{} 1\n{maxval}\n{}\n", values.len(), body.join(" ")).into_bytes()
}

/// Loads a one-row image under `yaml` and returns its cells left to right.
fn cells(yaml: &str, values: &[u8], maxval: u8) -> Vec<i8> {
    let dir = TempDir::new("cells");
    let map = Map::load(&dir.bundle(yaml, Some(&p2_row(values, maxval)))).unwrap();
    (0..values.len())
        .map(|x| map.grid.get(x, 0).unwrap())
        .collect()
}

fn load_err(dir: &TempDir, yaml: &str, pgm: Option<&[u8]>) -> String {
    let yaml_path = dir.bundle(yaml, pgm);
    match Map::load(&yaml_path) {
        Ok(_) => panic!("expected an error for:\n{yaml}"),
        Err(e) => e.to_string(),
    }
}

// --- the shipped maps ---

#[test]
fn turtlebot3_world_loads_with_ros_geometry() {
    let map = Map::load(&turtlebot3_yaml()).unwrap();
    let g = &map.grid;
    assert_eq!((g.width, g.height), (384, 384));
    assert_eq!(g.data.len(), 384 * 384);
    assert_eq!(map.meta.resolution_m, 0.05);
    assert_eq!(
        [g.origin_x_m, g.origin_y_m, g.origin_yaw_rad],
        [-10.0, -10.0, 0.0]
    );
    // No `mode:` key: Nav2 defaults to trinary.
    assert_eq!(map.meta.mode, MapMode::Trinary);
    assert_eq!(map.meta.free_thresh, 0.196);
    assert!(!map.meta.negate);
    assert!(map.meta.unknown_keys.is_empty());
    assert_eq!(map.image.comments, [" CREATOR: map_saver.cpp 0.050 m/pix"]);
    assert!((g.width_m() - 19.2).abs() < TOLERANCE);
}

#[test]
fn nav2_depot_loads_with_ros_geometry() {
    let map = Map::load(&depot_yaml()).unwrap();
    let g = &map.grid;
    assert_eq!((g.width, g.height), (604, 307));
    assert_eq!(map.meta.resolution_m, 0.05);
    assert_eq!(
        [g.origin_x_m, g.origin_y_m, g.origin_yaw_rad],
        [0.0, 0.0, 0.0]
    );
    assert_eq!(map.meta.mode, MapMode::Trinary);
    assert!(map.image.comments.is_empty());
}

#[test]
fn fractions_sum_to_one_for_every_shipped_map() {
    for yaml in [turtlebot3_yaml(), depot_yaml(), plant_yaml()] {
        let map = Map::load(&yaml).unwrap();
        let f = map.grid.fractions();
        assert!(
            (f.free + f.occupied + f.unknown - 1.0).abs() < TOLERANCE,
            "{yaml:?}: {f:?}"
        );
        assert!(f.free > 0.0 && f.occupied > 0.0, "{yaml:?}: {f:?}");
    }
}

#[test]
fn nav2_default_free_thresh_reads_unknown_grey_as_free() {
    // depot.yaml has Nav2's `free_thresh: 0.25`; grey 205 has occupancy
    // 1 - 205/255 = 0.196 < 0.25, so Nav2 (and rover) read it as free.
    let depot = Map::load(&depot_yaml()).unwrap();
    assert!(depot.image.pixels.contains(&UNKNOWN_PIXEL));
    assert_eq!(depot.grid.fractions().unknown, 0.0);
    let warnings = info(&depot).warnings;
    assert!(
        warnings.iter().any(|w| w.contains("free_thresh: 0.196")),
        "{warnings:?}"
    );
    // With 0.196 (turtlebot3, and what rover saves) it stays unknown.
    for yaml in [turtlebot3_yaml(), plant_yaml()] {
        let map = Map::load(&yaml).unwrap();
        assert!(map.grid.fractions().unknown > 0.0, "{yaml:?}");
        assert!(info(&map).warnings.is_empty(), "{yaml:?}");
    }
}

#[test]
fn ros_map_images_resave_byte_for_byte() {
    // Both headers are in map_saver's canonical layout (turtlebot3 with its
    // CREATOR comment, depot with none), so both reproduce exactly.
    for yaml in [turtlebot3_yaml(), depot_yaml()] {
        let map = Map::load(&yaml).unwrap();
        let original = fs::read(map.meta.image_path(&yaml)).unwrap();
        assert_eq!(map.image.to_bytes(), original, "{yaml:?}");

        let dir = TempDir::new("ros-resave");
        let saved_yaml = dir.path("saved.yaml");
        map.save(&saved_yaml).unwrap();
        let saved_image = fs::read(map.meta.image_path(&saved_yaml)).unwrap();
        assert!(saved_image == original, "{yaml:?}: saved image differs");
    }
}

#[test]
fn ros_map_yaml_resaves_to_the_same_meta() {
    // The YAML is rewritten in map_saver's layout (`0.050000` becomes `0.05`),
    // so it is equal in meaning, not in bytes.
    for yaml in [turtlebot3_yaml(), depot_yaml()] {
        let map = Map::load(&yaml).unwrap();
        let dir = TempDir::new("ros-yaml");
        let saved = dir.path("saved.yaml");
        map.save(&saved).unwrap();
        let reloaded = Map::load(&saved).unwrap();
        assert_eq!(reloaded.meta, map.meta, "{yaml:?}");
        assert_eq!(reloaded.grid, map.grid, "{yaml:?}");
    }
}

#[test]
fn plant_bundle_round_trips_byte_for_byte() {
    let map = Map::load(&plant_yaml()).unwrap();
    let dir = TempDir::new("plant");
    let saved = dir.path("plant.yaml");
    map.save(&saved).unwrap();
    assert!(fs::read(&saved).unwrap() == fs::read(plant_yaml()).unwrap());
    assert!(
        fs::read(dir.path("plant.pgm")).unwrap()
            == fs::read(Path::new(MAPS).join("plant.pgm")).unwrap()
    );
}

#[test]
fn plant_map_matches_its_drawing() {
    let map = Map::load(&plant_yaml()).unwrap();
    let g = &map.grid;
    assert_eq!((g.width, g.height), (220, 220));
    let at = |x: f64, y: f64| g.get_world(x, y);
    let free = [
        (2.0, 6.1, "door-a"),
        (7.5, 6.1, "door-b"),
        (5.1, 8.5, "door-c"),
        (1.0, 1.0, "south hall"),
        (3.5, 2.3, "beside a pillar"),
    ];
    for (x, y, what) in free {
        assert_eq!(at(x, y), Some(FREE), "{what} at ({x}, {y})");
    }
    let occupied = [
        (-0.1, 5.0, "west wall"),
        (10.1, 5.0, "east wall"),
        (5.0, 10.1, "north wall"),
        (3.0, 6.1, "W1"),
        (5.1, 7.0, "W2"),
        (3.5, 2.0, "pillar"),
        (6.5, 4.6, "pillar"),
        (8.6, 1.4, "pump-1"),
        (5.0, 3.3, "conveyor-drive"),
        (1.5, 9.0, "compressor"),
        (8.8, 8.9, "motor"),
        (0.1, 0.8, "dock block"),
    ];
    for (x, y, what) in occupied {
        assert_eq!(at(x, y), Some(OCCUPIED), "{what} at ({x}, {y})");
    }
    assert_eq!(at(-0.4, -0.4), Some(UNKNOWN), "outside the walls");
    assert_eq!(at(10.45, 10.45), Some(UNKNOWN), "outside the walls");
    assert_eq!(at(10.6, 5.0), None, "off the map");
}

#[test]
fn plant_rooms_connect_through_the_doors() {
    let map = Map::load(&plant_yaml()).unwrap();
    let g = &map.grid;
    let start = g.world_to_cell(1.0, 1.0).unwrap();
    let reached = flood_free(g, start);
    for (x, y, room) in [
        (2.0, 8.0, "north-west"),
        (7.0, 8.0, "north-east"),
        (9.0, 5.0, "south"),
    ] {
        let (cx, cy) = g.world_to_cell(x, y).unwrap();
        assert!(reached[cy * g.width + cx], "{room} room unreachable");
    }
    // The walls are closed: nothing outside the interior is reached.
    let (cx, cy) = g.world_to_cell(-0.4, 5.0).unwrap();
    assert!(!reached[cy * g.width + cx]);
}

fn flood_free(g: &OccupancyGrid, start: (usize, usize)) -> Vec<bool> {
    let mut reached = vec![false; g.width * g.height];
    let mut stack = vec![start];
    while let Some((cx, cy)) = stack.pop() {
        if !g.is_free(cx, cy) || reached[cy * g.width + cx] {
            continue;
        }
        reached[cy * g.width + cx] = true;
        stack.extend([(cx + 1, cy), (cx, cy + 1)]);
        stack.extend(cx.checked_sub(1).map(|x| (x, cy)));
        stack.extend(cy.checked_sub(1).map(|y| (cx, y)));
    }
    reached
}

#[test]
fn info_reports_sizes_in_metres_and_fractions() {
    let map = Map::load(&plant_yaml()).unwrap();
    let info = info(&map);
    assert_eq!((info.width_px, info.height_px), (220, 220));
    assert!((info.width_m - 11.0).abs() < TOLERANCE);
    assert_eq!(info.origin, [-0.5, -0.5, 0.0]);
    let json = serde_json::to_value(&info).unwrap();
    assert_eq!(json["mode"], "trinary");
    assert!(json["fractions"]["free"].as_f64().unwrap() > 0.5);
}

// --- Nav2 pixel semantics ---

#[test]
fn trinary_thresholds_follow_nav2() {
    // occ = 1 - v/255: occupied when occ > 0.65 (v <= 89), free when occ < 0.25 (v >= 192).
    let yaml = yaml_with("trinary", 0);
    assert_eq!(
        cells(&yaml, &[0, 89, 90, 191, 192, 205, 254, 255], 255),
        [100, 100, -1, -1, 0, 0, 0, 0]
    );
}

#[test]
fn negate_makes_dark_pixels_free() {
    // occ = v/255: occupied when v >= 166, free when v <= 63.
    let yaml = yaml_with("trinary", 1);
    assert_eq!(
        cells(&yaml, &[0, 63, 64, 165, 166, 255], 255),
        [0, 0, -1, -1, 100, 100]
    );
}

#[test]
fn scale_mode_interpolates_between_the_thresholds() {
    // In between: rint((occ - 0.25) / 0.4 * 100).
    let yaml = yaml_with("scale", 0);
    assert_eq!(
        cells(&yaml, &[0, 89, 90, 128, 140, 191, 192, 255], 255),
        [100, 100, 99, 62, 50, 0, 0, 0]
    );
}

#[test]
fn raw_mode_copies_pixel_values_and_ignores_negate() {
    for negate in [0, 1] {
        let yaml = yaml_with("raw", negate);
        assert_eq!(
            cells(&yaml, &[0, 1, 50, 100, 101, 205, 255], 255),
            [0, 1, 50, 100, -1, -1, -1]
        );
    }
}

#[test]
fn maxval_below_255_scales_the_shade() {
    let yaml = yaml_with("trinary", 0);
    assert_eq!(
        cells(&yaml, &[0, 30, 50, 80, 100], 100),
        [100, 100, -1, 0, 0]
    );
    // Raw: round(v / maxval * 255).
    let yaml = yaml_with("raw", 0);
    assert_eq!(cells(&yaml, &[0, 20, 40, 100], 100), [0, 51, -1, -1]);
}

#[test]
fn pixel_exactly_on_a_threshold_is_decided_as_nav2_decides_it() {
    // 204/255 = 0.8, so the pixel sits on free_thresh 0.2. Nav2 computes
    // 1.0 - 0.8 = 0.19999999999999996 < 0.2: free. (255 - 204)/255 would say unknown.
    let yaml = yaml_with("trinary", 0).replace("free_thresh: 0.25", "free_thresh: 0.2");
    assert_eq!(cells(&yaml, &[204], 255), [0]);
}

// --- geometry ---

#[test]
fn grid_row_zero_is_the_bottom_image_row() {
    let dir = TempDir::new("rows");
    // Top row occupied, middle unknown, bottom free.
    let pgm = b"P2\n2 3\n255\n0 0\n128 128\n254 254\n";
    let map = Map::load(&dir.bundle(&yaml_with("trinary", 0), Some(pgm))).unwrap();
    let g = &map.grid;
    assert_eq!(g.data, [0, 0, -1, -1, 100, 100]);
    assert!(g.is_free(0, 0) && g.is_unknown(1, 1) && g.is_occupied(1, 2));
    assert_eq!(g.world_to_cell(0.01, 0.01), Some((0, 0)));
    assert_eq!(g.get_world(0.01, 0.14), Some(OCCUPIED));
}

#[test]
fn world_to_cell_inverts_cell_to_world() {
    let mut rng = StdRng::seed_from_u64(0x6d6170);
    for _ in 0..200 {
        let mut g = OccupancyGrid::filled(
            rng.random_range(1..300),
            rng.random_range(1..300),
            rng.random_range(0.01..0.5),
            UNKNOWN,
        );
        g.origin_x_m = rng.random_range(-50.0..50.0);
        g.origin_y_m = rng.random_range(-50.0..50.0);
        g.origin_yaw_rad = rng.random_range(-3.2..3.2);
        let cell = (rng.random_range(0..g.width), rng.random_range(0..g.height));
        let (x, y) = g.cell_to_world(cell.0, cell.1);
        assert_eq!(g.world_to_cell(x, y), Some(cell), "{g:?}");
        // A cell width beyond the last column is off the grid.
        let (x, y) = g.cell_to_world(g.width, cell.1);
        assert_eq!(g.world_to_cell(x, y), None);
    }
}

#[test]
fn origin_yaw_rotates_the_grid_about_its_corner() {
    let mut g = OccupancyGrid::filled(10, 4, 0.5, FREE);
    g.origin_x_m = 1.0;
    g.origin_yaw_rad = std::f64::consts::FRAC_PI_2;
    // Grid x now points along map +y.
    let (x, y) = g.cell_to_world(0, 0);
    assert!((x - 0.75).abs() < TOLERANCE && (y - 0.25).abs() < TOLERANCE);
    assert_eq!(g.world_to_cell(0.9, 4.9), Some((9, 0)));
    assert_eq!(g.world_to_cell(1.1, 1.0), None);
    assert_eq!(g.world_to_cell(f64::NAN, 1.0), None);
}

// --- building and saving ---

#[test]
fn from_grid_writes_map_saver_pixels_and_reloads_to_the_same_grid() {
    let mut g = OccupancyGrid::filled(3, 2, 0.1, FREE);
    g.origin_x_m = -1.0;
    g.set(1, 0, OCCUPIED);
    g.set(2, 1, UNKNOWN);
    let map = Map::from_grid(g.clone(), "built.pgm");
    // Image row 0 is grid row 1.
    assert_eq!(map.image.pixels, [254, 254, 205, 254, 0, 254]);
    assert_eq!(map.grid, g);
    let dir = TempDir::new("from-grid");
    let yaml = dir.path("built.yaml");
    map.save(&yaml).unwrap();
    let reloaded = Map::load(&yaml).unwrap();
    assert_eq!(reloaded.grid, g);
    assert_eq!(reloaded, map);
    assert_eq!(
        fs::read_to_string(&yaml).unwrap(),
        "image: built.pgm\nmode: trinary\nresolution: 0.1\norigin: [-1, 0, 0]\nnegate: 0\n\
         occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    );
}

#[test]
fn save_replaces_an_existing_map_and_leaves_no_temp_files() {
    let dir = TempDir::new("replace");
    let yaml = dir.path("m.yaml");
    Map::from_grid(OccupancyGrid::filled(4, 4, 0.05, FREE), "m.pgm")
        .save(&yaml)
        .unwrap();
    Map::from_grid(OccupancyGrid::filled(2, 3, 0.05, OCCUPIED), "m.pgm")
        .save(&yaml)
        .unwrap();
    let map = Map::load(&yaml).unwrap();
    assert_eq!((map.grid.width, map.grid.height), (2, 3));
    let mut names: Vec<String> = fs::read_dir(&dir.0)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["m.pgm", "m.yaml"]);
}

#[test]
fn saving_an_invalid_map_is_refused_before_writing() {
    let dir = TempDir::new("invalid-save");
    let mut map = Map::from_grid(OccupancyGrid::filled(2, 2, 0.05, FREE), "m.pgm");
    map.meta.resolution_m = 0.0;
    let err = map.save(&dir.path("m.yaml")).unwrap_err();
    assert!(
        err.to_string().contains("m.yaml") && err.to_string().contains("resolution"),
        "{err}"
    );
    let mut map = Map::from_grid(OccupancyGrid::filled(2, 2, 0.05, FREE), "m.pgm");
    map.image.pixels.pop();
    let err = map.save(&dir.path("m.yaml")).unwrap_err();
    assert!(err.to_string().contains("m.pgm"), "{err}");
    assert!(
        fs::read_dir(&dir.0).unwrap().next().is_none(),
        "nothing written"
    );
}

// --- bad inputs: errors that name the file, never panics ---

const P5_2X2: &[u8] = b"P5\n2 2\n255\n\x00\xfe\xcd\xfe";

#[test]
fn truncated_p5_is_an_error_naming_the_image() {
    let dir = TempDir::new("truncated");
    let err = load_err(
        &dir,
        &yaml_with("trinary", 0),
        Some(&P5_2X2[..P5_2X2.len() - 1]),
    );
    assert!(err.contains("m.pgm") && err.contains("truncated"), "{err}");
}

#[test]
fn trailing_bytes_after_the_raster_are_an_error() {
    let dir = TempDir::new("trailing");
    let pgm = [P5_2X2, b"\n"].concat();
    let err = load_err(&dir, &yaml_with("trinary", 0), Some(&pgm));
    assert!(err.contains("m.pgm") && err.contains("trailing"), "{err}");
}

#[test]
fn bad_magic_is_an_error_naming_the_image() {
    let dir = TempDir::new("magic");
    for (pgm, expected) in [
        (&b"P6\n2 2\n255\n"[..], "PPM"),
        (b"\x89PNG\r\n\x1a\n", "PNG"),
        (b"hello", "`hello`"),
        (b"", "empty"),
    ] {
        let err = load_err(&dir, &yaml_with("trinary", 0), Some(pgm));
        assert!(err.contains("m.pgm") && err.contains(expected), "{err}");
    }
}

#[test]
fn sixteen_bit_pgm_is_refused_with_a_message() {
    let dir = TempDir::new("16bit");
    let err = load_err(
        &dir,
        &yaml_with("trinary", 0),
        Some(b"P5\n1 1\n65535\n\x00\x00"),
    );
    assert!(err.contains("m.pgm") && err.contains("16-bit"), "{err}");
}

#[test]
fn absurd_image_sizes_are_refused() {
    let dir = TempDir::new("absurd");
    for pgm in [
        &b"P5\n99999999999999999999999 1\n255\n"[..],
        b"P5\n20001 1\n255\n",
        b"P5\n0 5\n255\n",
    ] {
        let err = load_err(&dir, &yaml_with("trinary", 0), Some(pgm));
        assert!(err.contains("m.pgm") && err.contains("1..=20000"), "{err}");
    }
}

#[test]
fn missing_yaml_key_is_named() {
    let dir = TempDir::new("missing-key");
    let yaml = yaml_with("trinary", 0).replace("resolution: 0.05\n", "");
    let err = load_err(&dir, &yaml, Some(P5_2X2));
    assert!(
        err.contains("m.yaml") && err.contains("`resolution`"),
        "{err}"
    );
}

#[test]
fn yaml_syntax_error_reports_its_line() {
    let dir = TempDir::new("syntax");
    let yaml = "image: m.pgm\nmode: trinary\nresolution: [0.05\norigin: [0, 0, 0]\n";
    let err = load_err(&dir, yaml, Some(P5_2X2));
    assert!(
        err.starts_with(&format!("{}:", dir.path("m.yaml").display())),
        "{err}"
    );
    let line: usize = err
        .split(':')
        .nth(1)
        .and_then(|l| l.parse().ok())
        .unwrap_or_else(|| panic!("no line number in {err}"));
    assert!((3..=5).contains(&line), "{err}");
}

#[test]
fn wrong_value_type_reports_its_line() {
    let dir = TempDir::new("type");
    let yaml = yaml_with("trinary", 0).replace("resolution: 0.05", "resolution: fine");
    let err = load_err(&dir, &yaml, Some(P5_2X2));
    assert!(err.contains("m.yaml:3:"), "{err}");
}

#[test]
fn free_thresh_above_occupied_thresh_is_refused() {
    let dir = TempDir::new("thresh");
    let yaml = yaml_with("trinary", 0).replace("free_thresh: 0.25", "free_thresh: 0.7");
    let err = load_err(&dir, &yaml, Some(P5_2X2));
    assert!(
        err.contains("m.yaml:7:") && err.contains("must be less than"),
        "{err}"
    );
    assert!(err.contains("help:"), "{err}");
}

#[test]
fn bad_values_are_refused() {
    let dir = TempDir::new("values");
    let base = yaml_with("trinary", 0);
    for (from, to, expected) in [
        ("resolution: 0.05", "resolution: -1", "resolution"),
        ("resolution: 0.05", "resolution: .nan", "resolution"),
        ("origin: [0, 0, 0]", "origin: [0, 0]", "3"),
        ("origin: [0, 0, 0]", "origin: [0, .inf, 0]", "finite"),
        ("image: m.pgm", "image: ''", "empty"),
        ("mode: trinary", "mode: fancy", "mode"),
        (
            "occupied_thresh: 0.65",
            "occupied_thresh: 1.5",
            "occupied_thresh",
        ),
        ("negate: 0", "negate: 3", "negate"),
    ] {
        let err = load_err(&dir, &base.replace(from, to), Some(P5_2X2));
        assert!(
            err.contains("m.yaml") && err.contains(expected),
            "{to}: {err}"
        );
    }
}

#[test]
fn missing_image_file_names_the_image_and_the_yaml() {
    let dir = TempDir::new("no-image");
    let err = load_err(&dir, &yaml_with("trinary", 0), None);
    assert!(err.contains("m.pgm") && err.contains("m.yaml"), "{err}");
}

#[test]
fn missing_yaml_file_names_it() {
    let dir = TempDir::new("no-yaml");
    let err = Map::load(&dir.path("nope.yaml")).unwrap_err();
    assert!(err.to_string().contains("nope.yaml"), "{err}");
}

#[test]
fn image_path_is_relative_to_the_yaml_folder_unless_absolute() {
    let meta = MapMeta::trinary("sub/m.pgm", 0.05, [0.0; 3]);
    assert_eq!(
        meta.image_path(Path::new("/a/b/m.yaml")),
        Path::new("/a/b/sub/m.pgm")
    );
    assert_eq!(meta.image_path(Path::new("m.yaml")), Path::new("sub/m.pgm"));
    let meta = MapMeta::trinary("/abs/m.pgm", 0.05, [0.0; 3]);
    assert_eq!(
        meta.image_path(Path::new("/a/b/m.yaml")),
        Path::new("/abs/m.pgm")
    );
}

#[test]
fn garbage_input_never_panics() {
    let mut rng = StdRng::seed_from_u64(0x70676d);
    let real = fs::read(Path::new(DATA).join("ros_maps/nav2_depot/depot.pgm")).unwrap();
    // Every prefix of a header plus a little raster.
    for len in 0..40 {
        let _ = Pgm::parse(&real[..len]);
    }
    for _ in 0..2000 {
        let mut bytes: Vec<u8> = b"P5 3 2 255\n\x00\x01\x02\x03\x04\x05".to_vec();
        if rng.random_bool(0.5) {
            bytes = b"P2 3 2 255\n0 1 2\n3 4 5\n".to_vec();
        }
        for _ in 0..rng.random_range(1..4) {
            let i = rng.random_range(0..bytes.len());
            match rng.random_range(0..3) {
                0 => bytes[i] = rng.random(),
                1 => {
                    bytes.remove(i);
                }
                _ => bytes.insert(i, rng.random()),
            }
        }
        let _ = Pgm::parse(&bytes);
    }
    let yaml = fs::read_to_string(plant_yaml()).unwrap().into_bytes();
    for _ in 0..2000 {
        let mut bytes = yaml.clone();
        for _ in 0..rng.random_range(1..4) {
            let i = rng.random_range(0..bytes.len());
            let alphabet = b"[]{}:,#&*!|>'\"%@` \n-0.1e";
            bytes[i] = alphabet[rng.random_range(0..alphabet.len())];
        }
        if let Ok(text) = String::from_utf8(bytes) {
            let _ = MapMeta::parse(&text);
        }
    }
}
