//! `rover plan` on the 10 m × 10 m plant map at 5 cm (220 × 220 cells):
//! the whole pipeline including the roadmap build, and a query on a cached
//! roadmap; then the same on the Nav2 depot (30 m × 15 m) at its own 5 cm and
//! resampled to 3 cm, where the query must go along the roadmap.
//! Run: `cargo bench --bench plan`.

use criterion::{Criterion, criterion_group, criterion_main};
use rover::map::Map;
use rover::places::{Places, places_path};
use rover::plan::{RoadmapPlanner, smooth};
use std::hint::black_box;
use std::path::Path;

fn bench(c: &mut Criterion) {
    let yaml = Path::new(env!("CARGO_MANIFEST_DIR")).join("maps/plant.yaml");
    let map = Map::load(&yaml).expect("plant map");
    let places = Places::load(&places_path(&yaml)).expect("plant places");
    let grid = &map.grid;
    let (from, to) = ((1.0, 0.8), (7.5, 7.5));
    let (a, b) = (
        grid.world_to_cell(from.0, from.1).unwrap(),
        grid.world_to_cell(to.0, to.1).unwrap(),
    );
    let query = |p: &RoadmapPlanner| {
        let path = p.plan(a, b).expect("a path");
        let pts: Vec<(f64, f64)> = path
            .turns
            .iter()
            .map(|&(x, y)| grid.cell_to_world(x, y))
            .collect();
        smooth(&pts, 0.05, &p.traversable, |x, y| grid.world_to_cell(x, y))
    };
    c.bench_function("plan: inflate + roadmap build + query + spline", |bch| {
        bch.iter(|| {
            let t = rover::bundle::traversability(&map, &places, 0.2);
            let p = RoadmapPlanner::new(t, rover::plan::skeleton::zhang);
            black_box(query(&p))
        })
    });
    let t = rover::bundle::traversability(&map, &places, 0.2);
    let cached = RoadmapPlanner::new(t, rover::plan::skeleton::zhang);
    c.bench_function("plan: query + spline on a cached roadmap", |bch| {
        bch.iter(|| black_box(query(&cached)))
    });
}

/// The depot at `resolution_m`: build and query, and query alone.
fn depot(c: &mut Criterion) {
    let yaml =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/ros_maps/nav2_depot/depot.yaml");
    let shipped = Map::load(&yaml).expect("depot map");
    for (label, resolution_m) in [("5 cm", 0.05), ("3 cm", 0.03)] {
        let grid = shipped.grid.resampled(resolution_m).expect("resampled");
        let map = Map::from_grid(grid, "depot.pgm");
        let grid = &map.grid;
        let (a, b) = (
            grid.world_to_cell(4.0, 1.5).unwrap(),
            grid.world_to_cell(8.5, 4.5).unwrap(),
        );
        let build = || {
            let t = rover::bundle::traversability(&map, &Places::default(), 0.2);
            RoadmapPlanner::new(t, rover::plan::skeleton::zhang)
        };
        let cached = build();
        let path = cached.plan(a, b).expect("a path");
        assert_eq!(path.route, rover::plan::Route::Roadmap, "{label}");
        c.bench_function(
            &format!("plan depot {label}: inflate + roadmap build + query"),
            |bch| bch.iter(|| black_box(build().plan(a, b).map(|p| p.length_cells))),
        );
        c.bench_function(
            &format!("plan depot {label}: query on a cached roadmap"),
            |bch| bch.iter(|| black_box(cached.plan(a, b).map(|p| p.length_cells))),
        );
    }
}

criterion_group!(benches, bench, depot);
criterion_main!(benches);
