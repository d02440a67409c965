//! Coverage planning on the shipped maps: the sweep path stays where the
//! robot fits and out of keepout, covers the floor, and the view poses see
//! the walls. `cargo test --release --test coverage -- --nocapture` prints the figures.

mod common;
use common::*;
use rover::bundle::Bundle;
use rover::exit::Outcome;
use rover::map::{Map, OCCUPIED, OccupancyGrid, UNKNOWN};
use rover::places::{Places, Zone, places_path};
use rover::plan::Traversability;
use rover::plan::coverage::{
    Coverage, CoverageError, CoverageParams, LegKind, WallViewParams, plan_coverage,
};
use rover::plan::densify;
use rover::profile::RobotProfile;

/// A point of the path and the grid cell holding it (none off the grid).
type Sample = (f64, f64, Option<(usize, usize)>);

struct Loaded {
    bundle: Bundle,
    traversable: Traversability,
}

fn load(name: &str) -> Loaded {
    let path = root().join("maps").join(format!("{name}.yaml"));
    let map = Map::load(&path).expect("map loads");
    let places = Places::load(&places_path(&path)).expect("places load");
    let bundle = Bundle::new(
        path,
        map,
        places,
        RobotProfile::default().footprint_radius_m,
    );
    let traversable = bundle.traversability(RobotProfile::default().footprint_radius_m);
    Loaded {
        bundle,
        traversable,
    }
}

impl Loaded {
    fn plan(&self, zone: Option<&str>, params: &CoverageParams) -> Coverage {
        let zone = zone.map(|z| &self.bundle.places.zones[z]);
        plan_coverage(&self.bundle.map.grid, &self.traversable, zone, params).expect("plans")
    }

    fn start(&self) -> Option<(f64, f64)> {
        self.bundle
            .places
            .places
            .get("start")
            .map(|p| (p.x_m, p.y_m))
    }

    fn params(&self, spacing_m: f64) -> CoverageParams {
        CoverageParams {
            start_m: self.start(),
            ..CoverageParams::new(spacing_m)
        }
    }

    /// The path sampled every 2.5 cm.
    fn samples(&self, c: &Coverage) -> Vec<Sample> {
        densify(&c.points_m, 0.025)
            .into_iter()
            .map(|(x, y)| (x, y, self.bundle.map.grid.world_to_cell(x, y)))
            .collect()
    }
}

fn report(what: &str, c: &Coverage) {
    let w = &c.walls;
    println!(
        "{what}: {} cells, path {:.1} m ({:.1} m transit, {} points), area {:.1} % of traversable / {:.1} % of free floor, \
         walls {} cells: visible {:.1} %, seen {:.1} % of visible / {:.1} % of all, {} poses from {} candidates, \
         seen driving {:.1} % of visible, unreachable {} cells",
        c.decomposition.cells.len(),
        c.length_m,
        c.transit_length_m(),
        c.points_m.len(),
        100.0 * c.area.region_fraction(),
        100.0 * c.area.floor_fraction(),
        w.wall_cells(),
        100.0 * w.visible_cells() as f64 / w.wall_cells().max(1) as f64,
        100.0 * w.seen_of_visible(),
        100.0 * w.seen_of_all(),
        w.poses.len(),
        w.candidates,
        100.0 * w.driving_of_visible(),
        c.region.unreachable_cells,
    );
    let times: Vec<String> = c
        .times
        .iter()
        .map(|(n, d)| format!("{n} {:.1} ms", d.as_secs_f64() * 1e3))
        .collect();
    println!("  times (test build): {}", times.join(", "));
}

#[test]
fn plant_path_is_traversable_and_outside_keepout() {
    let plant = load("plant");
    let c = plant.plan(None, &plant.params(1.0));
    report("plant, 1 m", &c);
    assert!(
        c.length_m > 50.0,
        "a 10 m x 10 m plant at 1 m needs a long path"
    );
    let keepout: Vec<&Zone> = plant.bundle.places.keepout.values().collect();
    for (x, y, cell) in plant.samples(&c) {
        let (cx, cy) = cell.unwrap_or_else(|| panic!("({x:.3}, {y:.3}) is off the map"));
        assert!(
            plant.traversable.is_free(cx, cy),
            "({x:.3}, {y:.3}) is not traversable"
        );
        assert!(
            keepout.iter().all(|z| !z.contains(x, y)),
            "({x:.3}, {y:.3}) is in a keepout zone"
        );
    }
    assert_eq!(
        c.region.unreachable_cells, 0,
        "every room of the plant is reachable"
    );
    assert!(
        c.area.region_fraction() >= 0.95,
        "{}",
        c.area.region_fraction()
    );
}

#[test]
fn open_test_room_is_covered_at_least_95_percent_at_1m_spacing() {
    let room = load("test-room");
    let c = room.plan(None, &room.params(1.0));
    report("test-room, 1 m", &c);
    assert!(
        c.area.region_fraction() >= 0.95,
        "area covered {:.3}",
        c.area.region_fraction()
    );
    assert!(
        c.decomposition.cells.len() <= 3,
        "an empty room is (nearly) one cell: {}",
        c.decomposition.cells.len()
    );
    for (x, y, cell) in room.samples(&c) {
        let (cx, cy) = cell.expect("on the map");
        assert!(room.traversable.is_free(cx, cy), "({x:.3}, {y:.3})");
    }
    // A 9.6 m wide traversable room at 1 m: ten lanes of 9.6 m, plus turns.
    assert!(
        (85.0..115.0).contains(&c.length_m),
        "length {:.1} m",
        c.length_m
    );
}

#[test]
fn plant_view_poses_see_95_percent_of_the_visible_wall() {
    let plant = load("plant");
    let c = plant.plan(None, &plant.params(1.0));
    let w = &c.walls;
    assert!(w.seen_of_visible() >= 0.95, "{:.3}", w.seen_of_visible());
    assert!(w.visible_cells() > 0 && w.poses.len() > 1);
    // Each pose adds something, the first the most.
    assert!(w.poses.iter().all(|p| p.new_wall_cells > 0));
    assert!(
        w.poses
            .windows(2)
            .all(|p| p[0].new_wall_cells >= p[1].new_wall_cells)
    );
    for p in &w.poses {
        let (cx, cy) = plant
            .bundle
            .map
            .grid
            .world_to_cell(p.x_m, p.y_m)
            .expect("on map");
        assert!(plant.traversable.is_free(cx, cy));
    }

    // A camera that cannot spin needs more poses to see as much.
    let fixed = CoverageParams {
        wall_view: WallViewParams {
            spin_at_viewpoints: false,
            ..WallViewParams::default()
        },
        ..plant.params(1.0)
    };
    let f = plant.plan(None, &fixed);
    report("plant, 1 m, camera not spinning", &f);
    assert!(
        f.walls.seen_of_visible() >= 0.95,
        "{:.3}",
        f.walls.seen_of_visible()
    );
    assert!(f.walls.poses.len() > w.poses.len());
    assert_eq!(
        f.walls.visible, w.visible,
        "what is visible does not depend on the poses"
    );
}

#[test]
fn zone_paths_stay_in_their_zone() {
    let plant = load("plant");
    for name in ["hall", "room-a", "room-b"] {
        let c = plant.plan(Some(name), &plant.params(1.0));
        report(&format!("plant zone {name}, 1 m"), &c);
        let zone = &plant.bundle.places.zones[name];
        for (x, y, _) in plant.samples(&c) {
            assert!(zone.contains(x, y), "{name}: ({x:.3}, {y:.3}) is outside");
        }
        assert!(
            c.area.region_fraction() >= 0.95,
            "{name}: {}",
            c.area.region_fraction()
        );
        assert!(c.walls.seen_of_visible() >= 0.95, "{name}");
        let whole = plant.plan(None, &plant.params(1.0));
        assert!(c.length_m < whole.length_m);
    }
}

#[test]
fn a_map_with_no_free_space_is_an_error() {
    let params = CoverageParams::new(1.0);
    for value in [OCCUPIED, UNKNOWN] {
        let grid = OccupancyGrid::filled(40, 30, 0.05, value);
        let t = rover::plan::Footprint { radius_m: 0.2 }.inflate(&grid);
        let e = plan_coverage(&grid, &t, None, &params).expect_err("nothing to cover");
        assert_eq!(e, CoverageError::NoFreeSpace);
    }
    let empty = OccupancyGrid::filled(0, 0, 0.05, 0);
    let t = Traversability::all_free(0, 0, 0.05);
    assert_eq!(
        plan_coverage(&empty, &t, None, &params).err(),
        Some(CoverageError::NoFreeSpace)
    );
}

#[test]
fn a_zone_without_free_cells_and_a_bad_spacing_are_errors() {
    let plant = load("plant");
    let grid = &plant.bundle.map.grid;
    let far = Zone {
        polygon_m: vec![[50.0, 50.0], [60.0, 50.0], [60.0, 60.0]],
    };
    let keepout = &plant.bundle.places.keepout["electrical-panel"];
    for zone in [&far, keepout] {
        let e = plan_coverage(
            grid,
            &plant.traversable,
            Some(zone),
            &CoverageParams::new(1.0),
        );
        assert_eq!(e.err(), Some(CoverageError::EmptyZone));
    }
    for spacing in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let e = plan_coverage(
            grid,
            &plant.traversable,
            None,
            &CoverageParams::new(spacing),
        );
        assert!(matches!(e, Err(CoverageError::BadSpacing(_))), "{spacing}");
    }
    let small = Traversability::all_free(3, 3, 0.05);
    assert!(matches!(
        plan_coverage(grid, &small, None, &CoverageParams::new(1.0)),
        Err(CoverageError::GridMismatch { .. })
    ));
}

#[test]
fn same_input_gives_the_same_path() {
    let plant = load("plant");
    let a = plant.plan(None, &plant.params(0.8));
    let b = plant.plan(None, &plant.params(0.8));
    assert_eq!(a.points_m, b.points_m);
    assert_eq!(a.walls.poses, b.walls.poses);
}

#[test]
fn narrow_spacing_covers_more_with_a_longer_path() {
    let room = load("test-room");
    let coarse = room.plan(None, &room.params(2.0));
    let fine = room.plan(None, &room.params(0.5));
    report("test-room, 0.5 m", &fine);
    assert!(fine.length_m > coarse.length_m * 1.5);
    assert!(fine.area.region_fraction() >= 0.95);
    assert!(
        fine.legs
            .iter()
            .any(|l| matches!(l.kind, LegKind::Sweep { .. }))
    );
}

#[test]
fn the_command_writes_a_picture_and_reports_bad_input() {
    let dir = temp_dir("coverage");
    let png = dir.join("plant-coverage.png");
    let map = root().join("maps/plant.yaml");
    let ok = rover::cmd::coverage::run(&map, 1.0, Some("room-b"), Some(&png), true);
    assert!(matches!(ok, Outcome::Ok));
    let bytes = std::fs::read(&png).expect("picture written");
    assert_eq!(&bytes[1..4], b"PNG");

    let unknown = rover::cmd::coverage::run(&map, 1.0, Some("hal"), None, false);
    assert!(matches!(unknown, Outcome::Invalid), "unknown zone");
    let missing = rover::cmd::coverage::run(&dir.join("nope.yaml"), 1.0, None, None, false);
    assert!(matches!(missing, Outcome::IoError), "missing map");
    let unwritable = rover::cmd::coverage::run(
        &map,
        1.0,
        None,
        Some(&dir.join("no-such-dir/out.png")),
        false,
    );
    assert!(matches!(unwritable, Outcome::IoError), "unwritable picture");

    // A map with no free space: exit 1.
    let grid = OccupancyGrid::filled(20, 20, 0.05, OCCUPIED);
    let blocked = dir.join("blocked.yaml");
    Map::from_grid(grid, "blocked.pgm")
        .save(&blocked)
        .expect("saved");
    let none = rover::cmd::coverage::run(&blocked, 1.0, None, None, false);
    assert!(matches!(none, Outcome::Invalid), "no free space");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn random_small_maps_never_panic_and_paths_stay_in_the_region() {
    use rand::{Rng, SeedableRng, rngs::StdRng};
    let mut rng = StdRng::seed_from_u64(7);
    let mut planned = 0;
    for round in 0..150 {
        let (w, h) = (rng.random_range(1..40), rng.random_range(1..40));
        let mut grid = OccupancyGrid::filled(w, h, 0.05, 0);
        let density = rng.random_range(0.0..0.4);
        for y in 0..h {
            for x in 0..w {
                if rng.random_bool(density) {
                    grid.set(
                        x,
                        y,
                        if rng.random_bool(0.8) {
                            OCCUPIED
                        } else {
                            UNKNOWN
                        },
                    );
                }
            }
        }
        let radius_m = [0.0, 0.05, 0.1][round % 3];
        let t = rover::plan::Footprint { radius_m }.inflate(&grid);
        let zone = rng.random_bool(0.5).then(|| {
            let (x0, y0) = (rng.random_range(0.0..1.0), rng.random_range(0.0..1.0));
            Zone {
                polygon_m: vec![[x0, y0], [x0 + 1.0, y0], [x0 + 0.5, y0 + 1.5]],
            }
        });
        let params = CoverageParams {
            start_m: Some((rng.random_range(-0.5..2.5), rng.random_range(-0.5..2.5))),
            wall_view: WallViewParams {
                spin_at_viewpoints: rng.random_bool(0.5),
                detection_range_m: rng.random_range(0.0..3.0),
                ..WallViewParams::default()
            },
            ..CoverageParams::new(rng.random_range(0.01..1.5))
        };
        let Ok(c) = plan_coverage(&grid, &t, zone.as_ref(), &params) else {
            continue;
        };
        planned += 1;
        for w in c.path.windows(2) {
            assert!(
                rover::plan::line_of_sight(&t, w[0], w[1]),
                "round {round}: {:?} -> {:?} leaves free space",
                w[0],
                w[1]
            );
        }
        assert!(c.area.region_fraction() <= 1.0 && c.walls.seen_of_all() <= 1.0);
        assert!(c.walls.seen_cells() <= c.walls.visible_cells());
    }
    assert!(planned > 50, "only {planned} of the maps had free space");
}
