//! The simulated camera: one 640×480 RGB-D frame of the plant, in front of
//! `pump-1` (the blue bin in view too) and turning in place, so the frame
//! rate a mission runs at (15 Hz) can be checked against the render cost.
//!
//! Run: `cargo bench --bench camera`.

use criterion::{Criterion, criterion_group, criterion_main};
use rover::robot::{Pose2, Robot as _};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let root = env!("CARGO_MANIFEST_DIR");
    let world_file = std::path::Path::new(root).join("maps/plant.world.yaml");
    let world = rover::world::World::load(&world_file).expect("plant world");
    let layout = rover::map::Map::load(&world.layout_path(&world_file)).expect("plant layout");
    let profile = rover::profile::RobotProfile::default();
    let mut group = c.benchmark_group("camera");
    for camera in [false, true] {
        let options = rover::sim::SimOptions {
            start_pose: Some(Pose2 {
                x_m: 7.0,
                y_m: 1.4,
                theta_rad: 0.0,
            }),
            camera_enabled: camera,
            ..rover::sim::SimOptions::default()
        };
        let mut sim = rover::sim::Sim::new(&world, &layout, &profile, options).expect("sim");
        // Without the camera: the physics of a frame period alone, to subtract.
        let name = if camera {
            "frame-640x480"
        } else {
            "physics-only"
        };
        group.bench_function(name, |b| {
            b.iter(|| {
                // One frame period, turning slowly: a new frame each time.
                sim.set_wheel_speeds(-0.05, 0.05);
                sim.advance(1.0 / 15.0);
                black_box(sim.take_frame())
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
