//! Skeleton speed on real maps, for comparison with scikit-image
//! (`scripts/bench_skeleton_skimage.py` times it on the same images):
//!
//!     cargo bench --bench skeleton
//!     /tmp/skvenv/bin/python scripts/bench_skeleton_skimage.py
//!
//! The image is a map's free space (grey 254 = foreground), read once; only
//! the skeletonisation is timed, in process, as on the Python side.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use rover::map::Pgm;
use rover::plan::skeleton::{Method, skeletonize};
use std::hint::black_box;
use std::path::Path;

/// The grey map_saver writes for free space.
const FREE_PIXEL: u8 = 254;

/// (name, path from the crate root) of the maps timed.
const MAPS: [(&str, &str); 3] = [
    ("depot", "tests/data/ros_maps/nav2_depot/depot.pgm"),
    (
        "turtlebot3_world",
        "tests/data/ros_maps/turtlebot3_world/map.pgm",
    ),
    ("plant", "maps/plant.pgm"),
];

fn free_space(path: &Path) -> Option<(usize, usize, Vec<bool>)> {
    let bytes = std::fs::read(path).ok()?;
    let pgm = Pgm::parse(&bytes).ok()?;
    let free = pgm.pixels.iter().map(|&v| v == FREE_PIXEL).collect();
    Some((pgm.width, pgm.height, free))
}

fn bench(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut group = c.benchmark_group("skeleton");
    for (name, relative) in MAPS {
        let Some((width, height, free)) = free_space(&root.join(relative)) else {
            eprintln!("skipping {name}: cannot read {relative}");
            continue;
        };
        for method in Method::ALL {
            let id = BenchmarkId::new(method.name(), format!("{name} {width}x{height}"));
            group.bench_function(id, |b| {
                b.iter(|| skeletonize(method, width, height, black_box(&free)))
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
