//! Particle-filter localization (DESIGN.md §3 row 5): the parts against
//! hand-computed numbers, then global localization in the simulator from
//! random start poses, and recovery of a kidnapped robot.
//!
//! The full figure (50 seeded start poses on each map) is ignored by default:
//!
//! ```text
//! cargo test --release --test particle_filter -- --ignored --nocapture
//! ```
//!
//! The seed's empty 10 m × 10 m room (`maps/test-room`) is a square: a view
//! from a pose and from that pose turned 90°, 180° or 270° about the room's
//! centre is the same, so no localizer can tell them apart. There the test
//! scores a run both strictly and "up to the room's symmetry"; the strict
//! success figure is on the plant (`maps/plant`), which has no symmetry.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rover::localize::beam_check::Ray;
use rover::localize::kld::{KldBins, kld_bound};
use rover::localize::motion_model::OdometryMotionModel;
use rover::localize::odometry::wrap_angle;
use rover::localize::template_match::{
    BinaryTemplate, BinaryTemplateMatcher, Image, match_template_ccoeff_normed,
};
use rover::localize::{
    GlobalLocalization, LocalizeFailure, LocalizeParams, LocalizeStep, Particle, ParticleFilter,
    ParticleFilterParams, ReversalInterlock, TemplateLocator, TemplateLocatorParams, WheelOdometry,
};
use rover::map::{Map, OCCUPIED, OccupancyGrid};
use rover::plan::distance_transform;
use rover::profile::RobotProfile;
use rover::robot::{LaserScan, Pose2, Robot};
use rover::sim::{Sim, SimOptions};
use rover::world::World;
use std::path::Path;

// ---------------------------------------------------------------- the parts

#[test]
fn the_motion_model_is_centred_on_the_odometry_motion() {
    let model = OdometryMotionModel::default();
    let from = Pose2 {
        x_m: 1.0,
        y_m: 2.0,
        theta_rad: 0.3,
    };
    let to = Pose2 {
        x_m: 1.2,
        y_m: 2.1,
        theta_rad: 0.5,
    };
    let delta = model.delta(from, to);
    // Noise-free, the decomposition reproduces the motion exactly.
    let exact = OdometryMotionModel::apply(from, &delta);
    assert!((exact.x_m - to.x_m).abs() < 1e-12 && (exact.y_m - to.y_m).abs() < 1e-12);
    assert!((exact.theta_rad - to.theta_rad).abs() < 1e-12);
    // Sampled, the mean lands there and the spread follows the α's.
    let mut rng = StdRng::seed_from_u64(1);
    let n = 20_000;
    let (mut sx, mut sy, mut sc, mut ss, mut sxx) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for _ in 0..n {
        let p = model.sample(from, &delta, &mut rng);
        sx += p.x_m;
        sy += p.y_m;
        sc += p.theta_rad.cos();
        ss += p.theta_rad.sin();
        sxx += (p.x_m - to.x_m).powi(2) + (p.y_m - to.y_m).powi(2);
    }
    let n = n as f64;
    assert!((sx / n - to.x_m).abs() < 0.003, "{}", sx / n);
    assert!((sy / n - to.y_m).abs() < 0.003, "{}", sy / n);
    assert!((ss.atan2(sc) - to.theta_rad).abs() < 0.003);
    assert!(sxx / n > 1e-5, "the samples spread");
}

#[test]
fn a_turn_on_the_spot_has_no_first_turn_and_backing_up_is_a_negative_move() {
    let model = OdometryMotionModel::default();
    let o = Pose2::default();
    let spin = model.delta(
        o,
        Pose2 {
            theta_rad: 0.4,
            ..o
        },
    );
    assert_eq!((spin.rot1_rad, spin.trans_m), (0.0, 0.0));
    assert!((spin.rot2_rad - 0.4).abs() < 1e-12);
    let back = model.delta(o, Pose2 { x_m: -0.1, ..o });
    assert!(back.rot1_rad.abs() < 1e-12 && (back.trans_m + 0.1).abs() < 1e-12);
}

/// TM_CCOEFF_NORMED at one placement, by hand: T = [[1, 0], [0, 1]],
/// window [[2, 1], [0, 4]]. mean T = 0.5, T' = ±0.5, Σ T'² = 1; window mean
/// 1.75, I' = [0.25, −0.75, −1.75, 2.25], Σ I'² = 8.75;
/// Σ T'·I' = 0.5·(0.25 + 0.75 + 1.75 + 2.25) = 2.5; R = 2.5 / sqrt(8.75).
#[test]
fn template_matching_gives_the_hand_computed_coefficient() {
    let image = Image::from_rows(&[&[2.0, 1.0, 5.0], &[0.0, 4.0, 1.0]]);
    let template = Image::from_rows(&[&[1.0, 0.0], &[0.0, 1.0]]);
    let r = match_template_ccoeff_normed(&image, &template);
    assert_eq!((r.width, r.height), (2, 1));
    let expect = 2.5 / 8.75f64.sqrt();
    assert!(
        (f64::from(r.get(0, 0)) - expect).abs() < 1e-6,
        "{}",
        r.get(0, 0)
    );
    // Second placement: window [[1, 5], [4, 1]], mean 2.75,
    // I' = [−1.75, 2.25, 1.25, −1.75], Σ I'² = 12.75,
    // Σ T'·I' = 0.5·(−1.75 − 1.75) − 0.5·(2.25 + 1.25) = −3.5.
    let expect = -3.5 / 12.75f64.sqrt();
    assert!(
        (f64::from(r.get(1, 0)) - expect).abs() < 1e-6,
        "{}",
        r.get(1, 0)
    );
}

#[test]
fn template_matching_finds_a_template_cut_from_the_image() {
    let mut rng = StdRng::seed_from_u64(3);
    let mut image = Image::new(30, 20);
    for v in &mut image.data {
        *v = rng.random::<f32>();
    }
    let mut template = Image::new(6, 5);
    for y in 0..5 {
        for x in 0..6 {
            template.set(x, y, image.get(17 + x, 9 + y) * 3.0 + 1.0);
        }
    }
    let r = match_template_ccoeff_normed(&image, &template);
    let best = (0..r.data.len())
        .max_by(|&a, &b| r.data[a].total_cmp(&r.data[b]))
        .unwrap();
    assert_eq!((best % r.width, best / r.width), (17, 9));
    // Brightness and contrast do not matter: a perfect 1.
    assert!((r.get(17, 9) - 1.0).abs() < 1e-5);
}

#[test]
fn the_binary_matcher_agrees_with_the_direct_formula() {
    let mut rng = StdRng::seed_from_u64(4);
    let mut image = Image::new(25, 18);
    for v in &mut image.data {
        *v = rng.random::<f32>();
    }
    let ones = vec![(0, 0), (3, 1), (2, 4), (5, 5), (1, 2)];
    let binary = BinaryTemplate {
        width: 6,
        height: 6,
        ones: ones.clone(),
    };
    let mut dense = Image::new(6, 6);
    for &(x, y) in &ones {
        dense.set(x, y, 1.0);
    }
    let a = match_template_ccoeff_normed(&image, &dense);
    let b = BinaryTemplateMatcher::new(image).match_all(&binary);
    assert_eq!((a.width, a.height), (b.width, b.height));
    for (x, y) in a.data.iter().zip(&b.data) {
        assert!((x - y).abs() < 1e-4, "{x} vs {y}");
    }
}

#[test]
fn a_constant_window_or_an_oversized_template_scores_nothing() {
    let flat = Image::from_rows(&[&[1.0, 1.0, 1.0], &[1.0, 1.0, 1.0]]);
    let t = Image::from_rows(&[&[1.0, 0.0], &[0.0, 1.0]]);
    assert!(
        match_template_ccoeff_normed(&flat, &t)
            .data
            .iter()
            .all(|&v| v == 0.0)
    );
    let big = Image::new(5, 5);
    assert_eq!(match_template_ccoeff_normed(&flat, &big).data.len(), 0);
}

#[test]
fn the_kld_bound_follows_fox_2003() {
    // One bin: no more than the minimum.
    assert_eq!(kld_bound(1, 0.01, 2.326), 0);
    // k = 2: (1 / 0.02) · (1 − 2/9 + sqrt(2/9) · 2.326)³.
    let b = 2.0f64 / 9.0;
    let x = 1.0 - b + b.sqrt() * 2.326;
    assert_eq!(
        kld_bound(2, 0.01, 2.326),
        (50.0 * x * x * x).ceil() as usize
    );
    // Grows with the support, and about linearly for large k (≈ k / 2ε).
    let mut last = 0;
    for k in 2..500 {
        let n = kld_bound(k, 0.01, 2.326);
        assert!(n > last);
        last = n;
    }
    let n = kld_bound(1001, 0.05, 2.326) as f64;
    assert!(n > 1000.0 / 0.1 && n < 1.2 * 1000.0 / 0.1, "{n}");
    // A looser ε needs fewer.
    assert!(kld_bound(50, 0.05, 2.326) < kld_bound(50, 0.01, 2.326));
    // Bad input is no particles, not a panic.
    assert_eq!(kld_bound(10, f64::NAN, 2.326), 0);
    assert_eq!(kld_bound(10, 0.01, f64::INFINITY), 0);
}

#[test]
fn kld_bins_count_distinct_cells() {
    let mut bins = KldBins::new(0.5, 10f64.to_radians());
    let p = |x_m, y_m, theta_rad| Pose2 {
        x_m,
        y_m,
        theta_rad,
    };
    assert!(bins.insert(p(0.1, 0.1, 0.0)));
    assert!(!bins.insert(p(0.4, 0.2, 0.1)));
    assert!(bins.insert(p(0.6, 0.2, 0.1)));
    assert!(bins.insert(p(0.1, 0.1, 0.5)));
    assert_eq!(bins.len(), 3);
}

/// A 6 m × 4 m room with a pillar, at 5 cm.
fn small_room() -> OccupancyGrid {
    let mut g = OccupancyGrid::filled(120, 80, 0.05, 0);
    for x in 0..120 {
        g.set(x, 0, OCCUPIED);
        g.set(x, 79, OCCUPIED);
    }
    for y in 0..80 {
        g.set(0, y, OCCUPIED);
        g.set(119, y, OCCUPIED);
    }
    for x in 80..90 {
        for y in 20..30 {
            g.set(x, y, OCCUPIED);
        }
    }
    g
}

/// A beam from the robot's centre along `angle_rad` that saw nothing.
fn miss(angle_rad: f64) -> Ray {
    Ray {
        origin: (0.0, 0.0),
        angle_rad,
        range_m: None,
    }
}

#[test]
fn no_return_counts_against_a_place_with_a_wall_in_range() {
    let pf = ParticleFilter::new(&small_room(), ParticleFilterParams::default(), 1);
    let blocked = ParticleFilterParams::default().z_miss_blocked.ln();
    // Facing the east wall 2.9 m away (inside the 3.5 m range, less the
    // 0.15 m margin): the beam should have come back.
    let facing_wall = Pose2 {
        x_m: 3.0,
        y_m: 2.0,
        theta_rad: 0.0,
    };
    assert!((pf.miss_log_likelihood(facing_wall, &[miss(0.0)]) - blocked).abs() < 1e-12);
    // Along the diagonal nothing is within range: no cost.
    let open = Pose2 {
        x_m: 1.0,
        y_m: 1.0,
        theta_rad: 2.9f64.atan2(4.9),
    };
    assert_eq!(pf.miss_log_likelihood(open, &[miss(0.0)]), 0.0);
    assert_eq!(
        pf.miss_log_likelihood(facing_wall, &[miss(0.0), miss(0.0)]),
        2.0 * blocked
    );
}

#[test]
fn a_return_off_the_map_costs_more_than_one_from_something_unmapped() {
    let params = ParticleFilterParams {
        sensor_forward_m: 0.0,
        ..ParticleFilterParams::default()
    };
    let pf = ParticleFilter::new(&small_room(), params.clone(), 1);
    let pose = Pose2 {
        x_m: 2.0,
        y_m: 2.0,
        theta_rad: 0.0,
    };
    // 1 m ahead, in open floor well clear of every wall: a chair the map lacks.
    let unmapped = pf.log_likelihood(pose, &[(1.0, 0.0)]);
    assert!((unmapped - params.z_short.ln()).abs() < 1e-9, "{unmapped}");
    // 4.5 m ahead lies past the east wall: the beam went through it.
    let past_wall = pf.log_likelihood(pose, &[(4.5, 0.0)]);
    assert!(past_wall < unmapped - 1.0, "{past_wall} vs {unmapped}");
    // On the wall itself beats both.
    let on_wall = pf.log_likelihood(pose, &[(3.95, 0.0)]);
    assert!(on_wall > unmapped, "{on_wall} vs {unmapped}");
}

#[test]
fn resampling_draws_in_proportion_to_the_weights_and_keeps_a_good_set() {
    let params = ParticleFilterParams {
        min_particles: 1000,
        max_particles: 1000,
        ..ParticleFilterParams::default()
    };
    let mut pf = ParticleFilter::new(&small_room(), params, 9);
    let at = |x_m| Pose2 {
        x_m,
        y_m: 2.0,
        theta_rad: 0.0,
    };
    let weights = [0.5, 0.3, 0.15, 0.05];
    let set: Vec<Particle> = weights
        .iter()
        .enumerate()
        .map(|(i, &w)| Particle {
            pose: at(1.0 + i as f64),
            weight: w,
        })
        .collect();
    pf.set_particles(set.clone());
    // Four particles, N_eff = 1/Σw² ≈ 2.9 > 0.5 · 4: no resampling, weights kept.
    assert!(!pf.resample_if_needed());
    let kept: Vec<f64> = pf.particles().iter().map(|p| p.weight).collect();
    assert_eq!(kept, weights);
    // Low-variance resampling: each drawn floor or ceil of N·w times.
    pf.resample();
    assert_eq!(pf.particles().len(), 1000);
    for (i, &w) in weights.iter().enumerate() {
        let count = pf
            .particles()
            .iter()
            .filter(|p| p.pose.x_m == 1.0 + i as f64)
            .count();
        assert!((count as f64 - 1000.0 * w).abs() <= 1.0, "{i}: {count}");
    }
    let total: f64 = pf.particles().iter().map(|p| p.weight).sum();
    assert!((total - 1.0).abs() < 1e-9);
    assert!(pf.particles().iter().all(|p| p.weight == 1e-3));
}

#[test]
fn kld_sampling_shrinks_a_tight_set_and_keeps_a_spread_one() {
    let params = ParticleFilterParams::default();
    let (min, max) = (params.min_particles, params.max_particles);
    let mut pf = ParticleFilter::new(&small_room(), params, 10);
    // In the middle of one 0.5 m × 0.5 m × 10° bin.
    pf.init_gaussian(
        Pose2 {
            x_m: 2.25,
            y_m: 2.25,
            theta_rad: 5f64.to_radians(),
        },
        0.02,
        0.01,
        3000,
    );
    pf.resample();
    assert_eq!(
        pf.particles().len(),
        min,
        "a tracked pose needs only the minimum"
    );
    pf.init_uniform(max);
    pf.resample();
    assert!(
        pf.particles().len() > 4 * min,
        "a spread posterior keeps many: {}",
        pf.particles().len()
    );
}

/// How far `march_scan`'s beams reach: the seed's 3.5 m.
const MARCH_RANGE_M: f64 = 3.5;

/// A perfect scan of `g` from `pose` by marching rays, as lidar points in
/// the robot frame (no mount offset).
fn march_scan(g: &OccupancyGrid, pose: Pose2, beams: usize) -> Vec<(f64, f64)> {
    (0..beams)
        .filter_map(|i| {
            let a = i as f64 * std::f64::consts::TAU / beams as f64;
            let mut r = 0.05;
            while r < MARCH_RANGE_M {
                let (x, y) = (
                    pose.x_m + r * (pose.theta_rad + a).cos(),
                    pose.y_m + r * (pose.theta_rad + a).sin(),
                );
                if g.world_to_cell(x, y)
                    .is_none_or(|(cx, cy)| g.is_occupied(cx, cy))
                {
                    return Some((r * a.cos(), r * a.sin()));
                }
                r += 0.01;
            }
            None
        })
        .collect()
}

#[test]
fn the_template_locator_proposes_the_true_pose() {
    let g = small_room();
    let truth = Pose2 {
        x_m: 1.6,
        y_m: 2.3,
        theta_rad: 0.6,
    };
    let points = march_scan(&g, truth, 360);
    let locator = TemplateLocator::new(&g, TemplateLocatorParams::default());
    let c = locator.candidates(&points);
    assert!(!c.is_empty());
    let hit = c.iter().any(|c| {
        (c.pose.x_m - truth.x_m).hypot(c.pose.y_m - truth.y_m) < 0.2
            && wrap_angle(c.pose.theta_rad - truth.theta_rad).abs() < 6f64.to_radians()
    });
    assert!(hit, "{c:?}");
    // Too few points: no candidates, no panic.
    assert!(locator.candidates(&points[..3]).is_empty());
    assert!(locator.candidates(&[]).is_empty());
}

#[test]
fn the_filter_tracks_a_known_start_and_skips_bad_input() {
    let g = small_room();
    // march_scan's beams reach 3.5 m: the filter's range limit with them.
    let params = ParticleFilterParams {
        z_max_m: MARCH_RANGE_M,
        ..ParticleFilterParams::default()
    };
    let mut pf = ParticleFilter::new(&g, params, 11);
    let truth = Pose2 {
        x_m: 2.0,
        y_m: 1.5,
        theta_rad: 0.3,
    };
    pf.init_gaussian(truth, 0.2, 0.1, 2000);
    let mut points = Vec::new();
    for i in 0..8 {
        // Turn back and forth a little so that each step weighs.
        let turn = if i % 2 == 0 { 0.0 } else { 0.1 };
        let odom = Pose2 {
            theta_rad: turn,
            ..Pose2::default()
        };
        let pose = Pose2 {
            theta_rad: truth.theta_rad + turn,
            ..truth
        };
        points = march_scan(&g, pose, 240);
        pf.update(odom, &points);
    }
    let e = pf.estimate(&points);
    assert!(
        (e.pose.x_m - truth.x_m).hypot(e.pose.y_m - truth.y_m) < 0.1,
        "{e:?}"
    );
    // Empty and non-finite input changes nothing and does not panic.
    let before = pf.particles().len();
    assert!(!pf.update(
        Pose2 {
            x_m: f64::NAN,
            ..Pose2::default()
        },
        &points
    ));
    pf.update(Pose2::default(), &[]);
    assert_eq!(pf.particles().len(), before);
    let scan = LaserScan {
        stamp_s: 0.0,
        angle_min_rad: -1.0,
        angle_step_rad: 0.01,
        ranges_m: vec![f32::NAN, 0.0, -1.0, f32::INFINITY, 1.0],
    };
    let beams = rover::localize::beams::BeamSelector::from_profile(&RobotProfile::default());
    assert_eq!(beams.points(&scan).len(), 1);
}

// ------------------------------------------------------ in the simulator

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

struct Scenario {
    world: World,
    layout: Map,
    /// The saved map the robot localizes in (the layout itself here).
    map: OccupancyGrid,
    /// Centre of the room's 4-fold symmetry, if it has one.
    symmetry_centre: Option<(f64, f64)>,
    /// Cells at least 0.45 m from anything in the map: start candidates.
    starts: Vec<(f64, f64)>,
}

fn scenario(name: &str) -> Scenario {
    let world_file = root().join(format!("maps/{name}.world.yaml"));
    let world = World::load(&world_file).expect("the world loads");
    let layout = Map::load(&world.layout_path(&world_file)).expect("the layout loads");
    let map = layout.grid.clone();
    let clearance = distance_transform(map.width, map.height, |x, y| !map.is_free(x, y));
    let need = 0.45 / map.resolution_m;
    let starts = (0..map.width * map.height)
        .filter(|&i| clearance[i] >= need)
        .map(|i| map.cell_to_world(i % map.width, i / map.width))
        .collect();
    let symmetry_centre = (name == "test-room").then(|| free_centre(&map));
    Scenario {
        world,
        layout,
        map,
        symmetry_centre,
        starts,
    }
}

/// The centre of the free cells' bounding box.
fn free_centre(g: &OccupancyGrid) -> (f64, f64) {
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for cy in 0..g.height {
        for cx in 0..g.width {
            if g.is_free(cx, cy) {
                let (x, y) = g.cell_to_world(cx, cy);
                (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
            }
        }
    }
    ((x0 + x1) / 2.0, (y0 + y1) / 2.0)
}

#[derive(Debug, Clone, Copy)]
struct RunResult {
    // Both read through `Debug` in the report of failed runs.
    #[allow(dead_code)]
    start: Pose2,
    #[allow(dead_code)]
    seed: u64,
    /// Sim time from start to `Done`, if it came within the limit.
    done_after_s: Option<f64>,
    error_m: f64,
    error_deg: f64,
    /// The same, to the nearest of the 4 symmetric poses (square room).
    sym_error_m: f64,
    sym_error_deg: f64,
    /// On a timeout: how many poses the belief was split between, and
    /// whether one of them was the truth (within 20 cm and 5°).
    modes: usize,
    truth_among_modes: bool,
    /// The error of the mode nearest the truth, m and degrees.
    nearest_mode: (f64, f64),
}

impl RunResult {
    fn success(&self, limit_s: f64) -> bool {
        self.done_after_s.is_some_and(|t| t <= limit_s)
            && self.error_m < 0.10
            && self.error_deg < 3.0
    }

    fn success_up_to_symmetry(&self, limit_s: f64) -> bool {
        self.done_after_s.is_some_and(|t| t <= limit_s)
            && self.sym_error_m < 0.10
            && self.sym_error_deg < 3.0
    }

    /// Claimed a pose, and it was wrong.
    fn wrong(&self) -> bool {
        self.done_after_s.is_some() && !(self.error_m < 0.10 && self.error_deg < 3.0)
    }
}

fn pose_error(a: Pose2, b: Pose2) -> (f64, f64) {
    (
        (a.x_m - b.x_m).hypot(a.y_m - b.y_m),
        wrap_angle(a.theta_rad - b.theta_rad).abs().to_degrees(),
    )
}

/// Rotate `p` by `k` quarter turns about `c`.
fn quarter_turns(p: Pose2, c: (f64, f64), k: usize) -> Pose2 {
    let a = k as f64 * std::f64::consts::FRAC_PI_2;
    let (s, co) = a.sin_cos();
    let (dx, dy) = (p.x_m - c.0, p.y_m - c.1);
    Pose2 {
        x_m: c.0 + co * dx - s * dy,
        y_m: c.1 + s * dx + co * dy,
        theta_rad: wrap_angle(p.theta_rad + a),
    }
}

/// Wheel speeds for a body motion (DESIGN.md §3 row 1).
fn wheels(profile: &RobotProfile, v: f64, omega: f64) -> (f64, f64) {
    let half = omega * profile.wheel_base_m / 2.0;
    (v - half, v + half)
}

/// A random start the simulator accepts.
fn random_start(s: &Scenario, rng: &mut StdRng, profile: &RobotProfile) -> Pose2 {
    loop {
        let (x, y) = s.starts[rng.random_range(0..s.starts.len())];
        let pose = Pose2 {
            x_m: x,
            y_m: y,
            theta_rad: rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
        };
        let options = SimOptions {
            start_pose: Some(pose),
            camera_enabled: false,
            ..SimOptions::default()
        };
        if Sim::new(&s.world, &s.layout, profile, options).is_ok() {
            return pose;
        }
    }
}

fn new_sim(s: &Scenario, profile: &RobotProfile, start: Pose2, seed: u64) -> Sim {
    let options = SimOptions {
        seed: Some(seed),
        start_pose: Some(start),
        camera_enabled: false,
        ..SimOptions::default()
    };
    Sim::new(&s.world, &s.layout, profile, options).expect("the start was checked")
}

fn odometry(profile: &RobotProfile) -> WheelOdometry {
    WheelOdometry::new(
        Pose2::default(),
        profile.wheel_diameter_m,
        profile.encoder_ticks_per_wheel_rev,
        profile.wheel_base_m,
    )
}

/// The wheels as the executor drives them: odometry from the
/// direction-blind encoders, commands through the reversal interlock.
struct Wheels {
    odo: WheelOdometry,
    interlock: ReversalInterlock,
    commanded: (f64, f64),
}

impl Wheels {
    fn new(odo: WheelOdometry) -> Wheels {
        Wheels {
            odo,
            interlock: ReversalInterlock::default(),
            commanded: (0.0, 0.0),
        }
    }

    /// The odometry pose now.
    fn read(&mut self, sim: &Sim) -> Pose2 {
        let ticks = sim.encoders();
        self.interlock.observe(ticks, sim.now_s(), 0.0);
        self.odo.update(ticks, self.commanded.0, self.commanded.1)
    }

    fn drive(&mut self, sim: &mut Sim, profile: &RobotProfile, v_mps: f64, omega_radps: f64) {
        let (l, r) = wheels(profile, v_mps, omega_radps);
        self.commanded = self.interlock.command(l, r);
        sim.set_wheel_speeds(self.commanded.0, self.commanded.1);
    }
}

/// Drive the `localize` state machine as the executor would, 50 ms ticks.
fn localize_once(s: &Scenario, start: Pose2, seed: u64, limit_s: f64) -> RunResult {
    let profile = RobotProfile::default();
    let mut sim = new_sim(s, &profile, start, seed);
    let mut wheels = Wheels::new(odometry(&profile));
    let params = LocalizeParams {
        timeout_s: limit_s,
        ..LocalizeParams::default()
    };
    let mut loc = GlobalLocalization::new(&s.map, &profile, params, seed);
    let t0 = sim.now_s();
    let mut truth_at_scan = start;
    let mut out = RunResult {
        start,
        seed,
        done_after_s: None,
        error_m: f64::INFINITY,
        error_deg: f64::INFINITY,
        sym_error_m: f64::INFINITY,
        sym_error_deg: f64::INFINITY,
        modes: 0,
        truth_among_modes: false,
        nearest_mode: (f64::INFINITY, f64::INFINITY),
    };
    // The state machine times out at `limit_s`; a little longer here so
    // that its `Failed` (with the modes it was split between) is seen.
    while sim.now_s() - t0 <= limit_s + 1.0 {
        let odom = wheels.read(&sim);
        let scan = sim.take_scan();
        if scan.is_some() {
            // The pose the newest scan (and so the filter's belief) is of.
            truth_at_scan = sim.true_pose().expect("the simulator knows");
        }
        match loc.step(odom, scan.as_ref(), sim.now_s()) {
            LocalizeStep::Drive { v_mps, omega_radps } => {
                wheels.drive(&mut sim, &profile, v_mps, omega_radps);
            }
            LocalizeStep::Done(e) => {
                let truth = truth_at_scan;
                (out.error_m, out.error_deg) = pose_error(e.pose, truth);
                (out.sym_error_m, out.sym_error_deg) = (out.error_m, out.error_deg);
                if let Some(c) = s.symmetry_centre {
                    for k in 1..4 {
                        let (m, d) = pose_error(quarter_turns(e.pose, c, k), truth);
                        if m + d / 30.0 < out.sym_error_m + out.sym_error_deg / 30.0 {
                            (out.sym_error_m, out.sym_error_deg) = (m, d);
                        }
                    }
                }
                out.done_after_s = Some(sim.now_s() - t0);
                break;
            }
            LocalizeStep::Failed(LocalizeFailure::Timeout { modes, .. }) => {
                let truth = truth_at_scan;
                out.modes = modes.len();
                for &(p, _) in &modes {
                    let (m, d) = pose_error(p, truth);
                    if m + d / 30.0 < out.nearest_mode.0 + out.nearest_mode.1 / 30.0 {
                        out.nearest_mode = (m, d);
                    }
                }
                // A mode is the mean of a spread cluster: looser than a fix.
                out.truth_among_modes = modes.iter().any(|&(p, _)| {
                    let (m, d) = pose_error(p, truth);
                    m < 0.2 && d < 5.0
                });
                break;
            }
        }
        sim.advance(0.05);
    }
    out
}

struct Figure {
    runs: Vec<RunResult>,
    limit_s: f64,
}

impl Figure {
    fn successes(&self) -> usize {
        self.runs.iter().filter(|r| r.success(self.limit_s)).count()
    }

    fn wrong(&self) -> usize {
        self.runs.iter().filter(|r| r.wrong()).count()
    }

    fn successes_up_to_symmetry(&self) -> usize {
        self.runs
            .iter()
            .filter(|r| r.success_up_to_symmetry(self.limit_s))
            .count()
    }

    fn report(&self, name: &str) {
        let n = self.runs.len();
        let ok: Vec<&RunResult> = self
            .runs
            .iter()
            .filter(|r| r.success(self.limit_s))
            .collect();
        let mean = |f: &dyn Fn(&RunResult) -> f64, v: &[&RunResult]| {
            v.iter().map(|r| f(r)).sum::<f64>() / v.len().max(1) as f64
        };
        let max = |f: &dyn Fn(&RunResult) -> f64, v: &[&RunResult]| {
            v.iter().map(|r| f(r)).fold(0.0, f64::max)
        };
        println!(
            "{name}: {}/{n} localized within {:.0} s with error < 10 cm and < 3° ({:.0} %); \
             up to the room's 4-fold symmetry {}/{n}",
            ok.len(),
            self.limit_s,
            100.0 * ok.len() as f64 / n.max(1) as f64,
            self.successes_up_to_symmetry(),
        );
        let ambiguous = self.runs.iter().filter(|r| r.modes > 1).count();
        let among = self
            .runs
            .iter()
            .filter(|r| r.modes > 1 && r.truth_among_modes)
            .count();
        println!(
            "  timed out split between several poses: {ambiguous}/{n}, the truth among them in {among}; \
             claimed a wrong pose: {}/{n}",
            self.wrong()
        );
        println!(
            "  successful runs: time to converge mean {:.2} s (max {:.2} s); error mean {:.3} m / {:.2}° (max {:.3} m / {:.2}°)",
            mean(&|r| r.done_after_s.unwrap_or(0.0), &ok),
            max(&|r| r.done_after_s.unwrap_or(0.0), &ok),
            mean(&|r| r.error_m, &ok),
            mean(&|r| r.error_deg, &ok),
            max(&|r| r.error_m, &ok),
            max(&|r| r.error_deg, &ok),
        );
        let failed = self.runs.iter().filter(|r| !r.success(self.limit_s));
        for r in failed {
            println!("  failed: {r:?}");
        }
    }
}

fn figure(name: &str, poses: usize, seed: u64, limit_s: f64) -> Figure {
    let s = scenario(name);
    let profile = RobotProfile::default();
    let mut rng = StdRng::seed_from_u64(seed);
    let runs = (0..poses)
        .map(|i| {
            let start = random_start(&s, &mut rng, &profile);
            localize_once(&s, start, seed + i as u64, limit_s)
        })
        .collect();
    Figure { runs, limit_s }
}

#[test]
fn global_localization_in_the_plant_from_random_starts() {
    let f = figure("plant", 8, 100, 10.0);
    f.report("plant (8 poses)");
    assert!(f.successes() >= 7, "{} of 8", f.successes());
}

#[test]
fn global_localization_in_the_seed_room_from_random_starts() {
    let f = figure("seed-room", 6, 300, 10.0);
    f.report("seed-room (6 poses)");
    assert_eq!(f.wrong(), 0, "claimed a wrong pose");
    assert!(f.successes() >= 5, "{} of 6", f.successes());
}

#[test]
fn global_localization_in_the_square_room_says_it_is_ambiguous() {
    let f = figure("test-room", 4, 200, 10.0);
    f.report("test-room (4 poses)");
    // A square room looks the same from 4 poses: the honest answer is
    // "one of these", never one wrong pose.
    assert_eq!(f.wrong(), 0, "claimed a wrong pose");
    let honest = f
        .runs
        .iter()
        .filter(|r| r.success(f.limit_s) || (r.done_after_s.is_none() && r.modes > 1))
        .count();
    assert!(
        honest >= 3,
        "{honest} of 4 localized or said it was ambiguous"
    );
}

/// In a corner of the square room, template matching proposes the mirror
/// corners a grid step off; unrefined there, they scored low and the
/// corner was once claimed (a guess: 1 in 4 right).
#[test]
fn a_corner_of_the_square_room_is_not_claimed() {
    let s = scenario("test-room");
    let start = Pose2 {
        x_m: 9.475,
        y_m: 9.075,
        theta_rad: 3.1236503233638206,
    };
    let r = localize_once(&s, start, 2006, 10.0);
    assert!(r.done_after_s.is_none(), "claimed a pose: {r:?}");
}

#[test]
#[ignore = "the 50-pose figure: run with --release -- --ignored --nocapture"]
fn global_localization_success_rate_over_50_random_starts() {
    // ROVER_PF_POSES / ROVER_PF_SEED / ROVER_PF_LIMIT_S vary the sample and the time allowed.
    let var = |name: &str, default: u64| {
        std::env::var(name)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(default)
    };
    let poses = var("ROVER_PF_POSES", 50) as usize;
    let seed = var("ROVER_PF_SEED", 1000);
    let limit_s = var("ROVER_PF_LIMIT_S", 10) as f64;
    // ROVER_PF_ROOMS=seed-room (a comma list) runs only those rooms.
    let rooms =
        std::env::var("ROVER_PF_ROOMS").unwrap_or_else(|_| "plant,seed-room,test-room".into());
    let wanted = |room: &str| rooms.split(',').any(|r| r.trim() == room);
    if wanted("plant") {
        figure("plant", poses, seed, limit_s).report(&format!("plant ({poses} poses)"));
    }
    if wanted("seed-room") {
        figure("seed-room", poses, seed + 3000, limit_s)
            .report(&format!("seed-room ({poses} poses)"));
    }
    if wanted("test-room") {
        figure("test-room", 50, 2000, 10.0).report("test-room (50 poses)");
    }
}

/// Localize in the plant's south hall, track, then carry the robot into the
/// north-east room without telling the filter: augmented MCL's random
/// particles (around where the new scans fit, and uniform) must find it.
#[test]
fn a_kidnapped_robot_recovers() {
    let s = scenario("plant");
    let profile = RobotProfile::default();
    let seed = 42;
    let start = Pose2 {
        x_m: 3.0,
        y_m: 2.0,
        theta_rad: 0.5,
    };
    let mut sim = new_sim(&s, &profile, start, seed);
    let mut wheels = Wheels::new(odometry(&profile));
    let mut loc = GlobalLocalization::new(&s.map, &profile, LocalizeParams::default(), seed);
    let mut localized = false;
    while sim.now_s() < 10.0 {
        let odom = wheels.read(&sim);
        let scan = sim.take_scan();
        match loc.step(odom, scan.as_ref(), sim.now_s()) {
            LocalizeStep::Drive { v_mps, omega_radps } => {
                wheels.drive(&mut sim, &profile, v_mps, omega_radps);
            }
            LocalizeStep::Done(_) => {
                localized = true;
                break;
            }
            LocalizeStep::Failed(f) => panic!("{f}"),
        }
        sim.advance(0.05);
    }
    assert!(localized, "localized before the kidnapping");

    // Teleport: a new simulator elsewhere; odometry carries on as if nothing happened.
    let there = Pose2 {
        x_m: 7.5,
        y_m: 7.8,
        theta_rad: -2.0,
    };
    let mut sim = new_sim(&s, &profile, there, seed + 1);
    let mut wheels = Wheels::new(WheelOdometry::new(
        wheels.odo.pose(),
        profile.wheel_diameter_m,
        profile.encoder_ticks_per_wheel_rev,
        profile.wheel_base_m,
    ));
    let t0 = sim.now_s();
    let mut recovered_at = None;
    let mut lost_seen = false;
    while sim.now_s() - t0 < 30.0 {
        let odom = wheels.read(&sim);
        let scan = sim.take_scan();
        let had_scan = scan.is_some();
        let e = loc.track(odom, scan.as_ref());
        lost_seen |= e.injection_probability > 0.0;
        if had_scan {
            let (m, d) = pose_error(e.pose, sim.true_pose().unwrap());
            let good = e.converged && m < 0.1 && d < 3.0;
            match (good, recovered_at) {
                (true, None) => recovered_at = Some(sim.now_s() - t0),
                (false, Some(_)) => recovered_at = None,
                _ => {}
            }
        }
        wheels.drive(&mut sim, &profile, 0.0, 0.8);
        sim.advance(0.05);
    }
    println!("kidnapped robot: recovered after {recovered_at:?} s");
    assert!(lost_seen, "the collapse of the likelihood was noticed");
    assert!(recovered_at.is_some(), "recovered and stayed recovered");
}
