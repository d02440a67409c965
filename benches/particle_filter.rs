//! Particle-filter localization speed (issue 5: "the particle filter update
//! at 2,000 particles"), on the plant map with a scan from the simulator:
//!
//! - `pf_update_2000`: one filter step (predict + weigh 60 returns and 20
//!   beams with none + resample) with 2,000 particles spread 0.2 m and
//!   0.1 rad around the true pose;
//! - `template_candidates`: the seed's global initialisation, a panorama
//!   template-matched against the map at 72 headings;
//! - `global_localization_new`: building the likelihood field and the wall image.
//!
//! `cargo bench --bench particle_filter`

use criterion::{Criterion, criterion_group, criterion_main};
use rover::localize::beam_check::Ray;
use rover::localize::beams::BeamSelector;
use rover::localize::{
    GlobalLocalization, LocalizeParams, ParticleFilter, ParticleFilterParams, TemplateLocator,
    TemplateLocatorParams,
};
use rover::map::Map;
use rover::profile::RobotProfile;
use rover::robot::{Pose2, Robot};
use rover::sim::{Sim, SimOptions};
use rover::world::World;
use std::hint::black_box;
use std::path::Path;

fn plant_scan() -> (Map, Pose2, Vec<(f64, f64)>, Vec<Ray>) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let world_file = root.join("maps/plant.world.yaml");
    let world = World::load(&world_file).expect("the plant world loads");
    let layout = Map::load(&world.layout_path(&world_file)).expect("the plant map loads");
    let profile = RobotProfile::default();
    let options = SimOptions {
        camera_enabled: false,
        ..SimOptions::default()
    };
    let mut sim = Sim::new(&world, &layout, &profile, options).expect("the plant simulates");
    sim.take_scan();
    sim.advance(0.1);
    let scan = sim.take_scan().expect("a scan every 0.1 s");
    let rays = BeamSelector::from_profile(&profile).rays(&scan);
    let points = rays.iter().filter_map(Ray::end).collect();
    let misses = rays.into_iter().filter(|r| r.range_m.is_none()).collect();
    (
        layout,
        sim.true_pose().expect("ground truth"),
        points,
        misses,
    )
}

fn benches(c: &mut Criterion) {
    let (map, truth, points, misses) = plant_scan();
    let params = ParticleFilterParams {
        min_particles: 2000,
        max_particles: 2000,
        ..ParticleFilterParams::default()
    };
    let mut pf = ParticleFilter::new(&map.grid, params, 1);
    pf.init_gaussian(truth, 0.2, 0.1, 2000);
    let (from, to) = (
        Pose2::default(),
        Pose2 {
            x_m: 0.02,
            y_m: 0.0,
            theta_rad: 0.08,
        },
    );
    c.bench_function("pf_update_2000", |b| {
        b.iter(|| {
            // The three steps of `update`, resampling forced.
            pf.predict(from, to);
            pf.measure_with_misses(black_box(&points), black_box(&misses));
            pf.resample();
            black_box(pf.particles().len())
        })
    });
    let locator = TemplateLocator::new(&map.grid, TemplateLocatorParams::default());
    c.bench_function("template_candidates", |b| {
        b.iter(|| black_box(locator.candidates(black_box(&points))))
    });
    let profile = RobotProfile::default();
    c.bench_function("global_localization_new", |b| {
        b.iter(|| {
            black_box(GlobalLocalization::new(
                &map.grid,
                &profile,
                LocalizeParams::default(),
                1,
            ))
        })
    });
}

criterion_group! {
    name = particle_filter;
    config = Criterion::default().sample_size(20);
    targets = benches
}
criterion_main!(particle_filter);
