//! The LQR against python-control, and the path follower in closed loop on
//! the ideal unicycle (DESIGN.md §3.1–3.2).
//!
//! `cargo test --release --test control -- --nocapture` prints the max cross-track
//! error of every course.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use nalgebra::{Matrix2, Matrix3, SMatrix, Vector2, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rover::control::kinematics::{
    body_velocity, seed_model, seed_model_at_speed, tracking_error_model, unicycle_step,
    wheel_speeds_mps,
};
use rover::control::{
    FollowerError, FollowerParams, LqrError, PathFollower, cross_track_error_m, dlqr,
    finite_horizon,
};

// ---------------------------------------------------------------------------
// Reference numbers: `scripts/lqr_reference.py` (python-control 0.10.2,
// scipy 1.17.1, numpy 2.4.6), pasted as printed.
// dt = 0.02 s, v_ref = 0.8333333333333333 m/s (3 km/h), theta = 0.3 rad,
// R = diag(0.1, 0.2).

// tracking_error_model, Q = diag(0.5, 0.5, 1.0) (the seed's robot).
const TRACKING_ROBOT_K: [[f64; 3]; 2] = [
    [
        2.186626924634505,
        -1.1622890574420077e-16,
        -1.5718062955247616e-16,
    ],
    [
        -7.762174056170305e-17,
        1.5380496288507455,
        2.7137009443202036,
    ],
];
const TRACKING_ROBOT_P: [[f64; 3]; 3] = [
    [
        11.433134623172522,
        -6.3410957179561115e-16,
        -8.578341052874631e-16,
    ],
    [
        -6.3410957179561115e-16,
        52.93134031730459,
        16.254351960462525,
    ],
    [
        -8.578341052874631e-16,
        16.254351960462525,
        28.40791530920975,
    ],
];
// tracking_error_model, Q = diag(0.3, 0.3, 1.0) (the seed's simulation).
const TRACKING_SIM_K: [[f64; 3]; 2] = [
    [
        1.7023105957073663,
        -4.990765980564591e-17,
        -1.666138844067432e-16,
    ],
    [
        -8.289104503832454e-17,
        1.1926753487080333,
        2.6040616752828165,
    ],
];
const TRACKING_SIM_P: [[f64; 3]; 3] = [
    [
        8.811552978536833,
        -2.7991849051712445e-16,
        -9.048946867239235e-16,
    ],
    [
        -2.7991849051712445e-16,
        39.30081241795126,
        12.576767027379525,
    ],
    [
        -9.048946867239235e-16,
        12.576767027379525,
        27.25022953661783,
    ],
];
// seed_model_at_speed at theta = 0.3 rad, Q = diag(0.5, 0.5, 1.0).
const WORLD_ROBOT_K: [[f64; 3]; 2] = [
    [
        2.0889644892078243,
        0.6461924406592552,
        9.102569503423817e-15,
    ],
    [-0.45452474417339894, 1.4693549325273247, 2.713700944320243],
];
const WORLD_ROBOT_P: [[f64; 3]; 3] = [
    [15.05726391313123, -11.715824752296014, -4.803489450502354],
    [-11.715824752296014, 49.30721102734846, 15.528375534921375],
    [-4.803489450502354, 15.528375534921375, 28.407915309210164],
];
// The seed's A = I at theta = 0.3 rad: python-control's dlqr raises
// "LinAlgError: The associated symplectic pencil has eigenvalues too close to
// the unit circle". Its finite-horizon recursion (N = 50 from P_N = Q, K from
// P_1), in numpy:
const SEED_FINITE_K: [[f64; 3]; 2] = [
    [2.042771383218443, 0.6319032384946552, 0.0],
    [0.0, 0.0, 2.1382742169600752],
];
const SEED_FINITE_P1: [[f64; 3]; 3] = [
    [12.376909460150683, -3.9047794860797023, 0.0],
    [-3.9047794860797023, 23.792110158223508, 0.0],
    [0.0, 0.0, 22.338039236748386],
];

const DT_S: f64 = 0.02;
const V_REF_MPS: f64 = 3.0 / 3.6;
const THETA_RAD: f64 = 0.3;

fn q_robot() -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::new(0.5, 0.5, 1.0))
}

fn q_sim() -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::new(0.3, 0.3, 1.0))
}

fn r_seed() -> Matrix2<f64> {
    Matrix2::from_diagonal(&Vector2::new(0.1, 0.2))
}

/// Each entry within 1e-9 of the reference, relative to the entry; entries
/// that are zero up to python's rounding (1e-16) get 1e-12 of the largest.
fn assert_matches<const R: usize, const C: usize>(
    what: &str,
    actual: &SMatrix<f64, R, C>,
    expected: [[f64; C]; R],
) {
    let largest = expected
        .iter()
        .flatten()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    for (i, row) in expected.iter().enumerate() {
        for (j, &e) in row.iter().enumerate() {
            let a = actual[(i, j)];
            let tolerance = 1e-9 * e.abs() + 1e-12 * largest;
            assert!(
                (a - e).abs() <= tolerance,
                "{what}[{i},{j}]: rover {a:e}, python-control {e:e}"
            );
        }
    }
}

// ---------------------------------------------------------------------------
// The LQR.

#[test]
fn dlqr_matches_python_control_on_the_tracking_model_with_the_robot_q() {
    let (a, b) = tracking_error_model(V_REF_MPS, DT_S);
    let lqr = dlqr(&a, &b, &q_robot(), &r_seed()).unwrap();
    assert_matches("K", &lqr.k, TRACKING_ROBOT_K);
    assert_matches("P", &lqr.p, TRACKING_ROBOT_P);
    println!(
        "tracking model, robot Q: K = {} ({} doublings)",
        lqr.k, lqr.iterations
    );
}

#[test]
fn dlqr_matches_python_control_on_the_tracking_model_with_the_simulation_q() {
    let (a, b) = tracking_error_model(V_REF_MPS, DT_S);
    let lqr = dlqr(&a, &b, &q_sim(), &r_seed()).unwrap();
    assert_matches("K", &lqr.k, TRACKING_SIM_K);
    assert_matches("P", &lqr.p, TRACKING_SIM_P);
}

#[test]
fn dlqr_matches_python_control_in_the_world_frame() {
    let (a, b) = seed_model_at_speed(THETA_RAD, V_REF_MPS, DT_S);
    let lqr = dlqr(&a, &b, &q_robot(), &r_seed()).unwrap();
    assert_matches("K", &lqr.k, WORLD_ROBOT_K);
    assert_matches("P", &lqr.p, WORLD_ROBOT_P);
}

#[test]
fn world_gain_is_the_robot_frame_gain_rotated() {
    // With equal x and y weights the cost does not see the frame, so the
    // follower may solve once in the robot frame: K_world = K_robot·T(θ),
    // T = the world-to-robot rotation.
    let (a, b) = tracking_error_model(V_REF_MPS, DT_S);
    let robot = dlqr(&a, &b, &q_robot(), &r_seed()).unwrap().k;
    let (s, c) = THETA_RAD.sin_cos();
    let t = Matrix3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0);
    assert_matches("K_robot·T", &(robot * t), WORLD_ROBOT_K);
}

#[test]
fn dlqr_refuses_the_seeds_identity_model_as_python_control_does() {
    let (a, b) = seed_model(THETA_RAD, DT_S);
    let refused = dlqr(&a, &b, &q_robot(), &r_seed());
    assert!(
        matches!(
            refused,
            Err(LqrError::NotConverged { .. } | LqrError::NotStabilising { .. })
        ),
        "{refused:?}"
    );
}

#[test]
fn finite_horizon_matches_the_seeds_recursion() {
    let (a, b) = seed_model(THETA_RAD, DT_S);
    let lqr = finite_horizon(&a, &b, &q_robot(), &r_seed(), 50).unwrap();
    assert_matches("K", &lqr.k, SEED_FINITE_K);
    assert_matches("P_1", &lqr.p, SEED_FINITE_P1);
    // No gain across the heading: [−sin θ, cos θ, 0] is in K's null space.
    let across = Vector3::new(-THETA_RAD.sin(), THETA_RAD.cos(), 0.0);
    assert!((lqr.k * across).amax() < 1e-12);
}

#[test]
fn dlqr_rejects_non_finite_and_bad_weights_without_panicking() {
    let (a, b) = tracking_error_model(V_REF_MPS, DT_S);
    let q = q_robot();
    let r = r_seed();
    let mut b_inf = b;
    b_inf[(2, 1)] = f64::INFINITY;
    assert_eq!(dlqr(&a, &b_inf, &q, &r), Err(LqrError::NonFinite));
    let mut r_neg = r;
    r_neg[(1, 1)] = -0.2;
    assert_eq!(dlqr(&a, &b, &q, &r_neg), Err(LqrError::BadInputWeights));
    // Standing still (v_ref = 0) is the seed's uncontrollable case again.
    let (a0, b0) = tracking_error_model(0.0, DT_S);
    assert!(dlqr(&a0, &b0, &q, &r).is_err());
}

// ---------------------------------------------------------------------------
// Kinematics.

#[test]
fn wheel_speed_conversion_identities() {
    let d = 0.29;
    for &(v, w) in &[(0.0, 0.0), (0.5, 0.0), (0.0, 2.0), (0.3, -1.1), (-0.2, 0.7)] {
        let (l, r) = wheel_speeds_mps(v, w, d);
        assert!(((l + r) / 2.0 - v).abs() < 1e-12);
        assert!(((r - l) / d - w).abs() < 1e-12);
        let (v2, w2) = body_velocity(l, r, d);
        assert!((v2 - v).abs() < 1e-12 && (w2 - w).abs() < 1e-12);
    }
    // Turning in place: the wheels run opposite at ω·D/2.
    let (l, r) = wheel_speeds_mps(0.0, 1.0, d);
    assert!((l + 0.145).abs() < 1e-12 && (r - 0.145).abs() < 1e-12);
}

#[test]
fn unicycle_step_is_the_seeds_equation() {
    let (x, y, t) = unicycle_step((1.0, 2.0, FRAC_PI_2), 0.5, 0.25, 0.1);
    assert!((x - 1.0).abs() < 1e-12 && (y - 2.05).abs() < 1e-12);
    assert!((t - (FRAC_PI_2 + 0.025)).abs() < 1e-12);
}

// ---------------------------------------------------------------------------
// The follower in closed loop on the ideal unicycle at 50 Hz.

/// Points along the polyline `corners`, `spacing_m` apart (the last piece of
/// each leg may be shorter), corners included.
fn densify(corners: &[(f64, f64)], spacing_m: f64) -> Vec<(f64, f64)> {
    let mut path = vec![corners[0]];
    for w in corners.windows(2) {
        let (a, b) = (w[0], w[1]);
        let length = (b.0 - a.0).hypot(b.1 - a.1);
        let n = (length / spacing_m).ceil().max(1.0) as usize;
        for i in 1..=n {
            let t = i as f64 / n as f64;
            path.push((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)));
        }
    }
    path
}

/// Points on a curve `f(t)`, t in [0, 1], about `spacing_m` apart.
fn sample(f: impl Fn(f64) -> (f64, f64), length_m: f64, spacing_m: f64) -> Vec<(f64, f64)> {
    let n = (length_m / spacing_m).ceil() as usize;
    (0..=n).map(|i| f(i as f64 / n as f64)).collect()
}

struct Run {
    max_cross_track_m: f64,
    max_wheel_mps: f64,
    time_s: f64,
    done: bool,
    final_distance_m: f64,
}

fn drive(path: &[(f64, f64)], start: (f64, f64, f64), params: FollowerParams) -> Run {
    let length: f64 = path
        .windows(2)
        .map(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1))
        .sum();
    // Bounded time: half the top speed on average, plus 10 s.
    let limit_s = length / (0.5 * params.max_wheel_speed_mps) + 10.0;
    let mut follower = PathFollower::new(path.to_vec(), params).unwrap();
    let mut pose = start;
    let mut run = Run {
        max_cross_track_m: 0.0,
        max_wheel_mps: 0.0,
        time_s: 0.0,
        done: false,
        final_distance_m: f64::NAN,
    };
    while run.time_s < limit_s {
        let command = follower.update(pose.0, pose.1, pose.2, DT_S);
        run.max_cross_track_m = run.max_cross_track_m.max(command.cross_track_error_m);
        run.max_wheel_mps = run
            .max_wheel_mps
            .max(command.left_mps.abs())
            .max(command.right_mps.abs());
        if command.done {
            run.done = true;
            break;
        }
        pose = unicycle_step(pose, command.v_mps, command.omega_rad_s, DT_S);
        run.time_s += DT_S;
    }
    let end = path[path.len() - 1];
    run.final_distance_m = (pose.0 - end.0).hypot(pose.1 - end.1);
    run
}

fn start_of(path: &[(f64, f64)]) -> (f64, f64, f64) {
    let (a, b) = (path[0], path[1]);
    (a.0, a.1, (b.1 - a.1).atan2(b.0 - a.0))
}

/// Drives `path` from its start with the seed's robot and simulation
/// weights, prints the figures and checks the requirements.
fn check_course(name: &str, path: &[(f64, f64)], max_cross_track_m: f64) {
    for (weights, params) in [
        ("robot Q", FollowerParams::default()),
        ("simulation Q", FollowerParams::seed_simulation()),
    ] {
        let run = drive(path, start_of(path), params);
        println!(
            "{name:<28} {weights:<13} max cross-track {:.4} m, max wheel {:.4} m/s, \
             done {} after {:.2} s",
            run.max_cross_track_m, run.max_wheel_mps, run.done, run.time_s
        );
        assert!(run.done, "{name}: not done in bounded time");
        assert!(run.final_distance_m <= params.waypoint_threshold_m + 1e-9);
        assert!(
            run.max_cross_track_m < max_cross_track_m,
            "{name}, {weights}: max cross-track {} m",
            run.max_cross_track_m
        );
        assert!(
            run.max_wheel_mps <= params.max_wheel_speed_mps + 1e-12,
            "{name}: wheel at {} m/s",
            run.max_wheel_mps
        );
    }
}

#[test]
fn follows_a_straight_line() {
    for spacing in [0.05, 0.10] {
        let path = densify(&[(0.0, 0.0), (4.0, 1.0)], spacing);
        check_course(&format!("straight, {spacing} m"), &path, 0.05);
    }
}

#[test]
fn follows_a_90_degree_corner() {
    for spacing in [0.05, 0.10] {
        let path = densify(&[(0.0, 0.0), (2.0, 0.0), (2.0, 2.0)], spacing);
        check_course(&format!("90° corner, {spacing} m"), &path, 0.05);
    }
}

#[test]
fn follows_a_circle_arc() {
    // A straight, then a half circle of radius 1 m.
    for spacing in [0.05, 0.10] {
        let mut path = densify(&[(-1.0, -1.0), (0.0, -1.0)], spacing);
        path.extend(
            sample(|t| ((PI * t).sin(), -(PI * t).cos()), PI, spacing)
                .into_iter()
                .skip(1),
        );
        check_course(&format!("arc r = 1 m, {spacing} m"), &path, 0.05);
    }
}

#[test]
fn follows_a_figure_eight() {
    // Lemniscates of Gerono (x = a·sin s, y = a·sin s·cos s), crossing
    // themselves at the origin; the tightest radius, at the ends, is a.
    for (size, spacing) in [(1.5, 0.05), (1.5, 0.10), (0.75, 0.07)] {
        let f = |t: f64| {
            let s = TAU * t;
            (size * s.sin(), size * s.sin() * s.cos())
        };
        let path = sample(f, 6.1 * size, spacing);
        check_course(&format!("figure eight {size} m, {spacing} m"), &path, 0.05);
    }
}

#[test]
fn follows_the_seeds_test_course() {
    // missions/test-course.mis: straights, 90° turns, an arc, sharp turns
    // and self-crossings; the seed's requirement is 20 cm, the aim on an
    // ideal unicycle 3 cm (0.028 m measured with the robot's Q).
    let corners = [
        (1.0, 1.0),
        (5.0, 1.0),
        (5.0, 3.0),
        (4.932, 3.518),
        (4.732, 4.000),
        (4.414, 4.414),
        (4.000, 4.732),
        (3.518, 4.932),
        (3.000, 5.000),
        (3.0, 8.0),
        (8.0, 8.0),
        (2.0, 6.5),
        (8.5, 3.0),
        (1.0, 1.0),
    ];
    check_course("seed test course, 0.07 m", &densify(&corners, 0.07), 0.035);
}

#[test]
fn follows_the_seeds_test_course_given_as_its_corners_only() {
    // The follower resamples a sparse path itself.
    let corners = [
        (1.0, 1.0),
        (5.0, 1.0),
        (5.0, 3.0),
        (4.932, 3.518),
        (4.732, 4.000),
        (4.414, 4.414),
        (4.000, 4.732),
        (3.518, 4.932),
        (3.000, 5.000),
        (3.0, 8.0),
        (8.0, 8.0),
        (2.0, 6.5),
        (8.5, 3.0),
        (1.0, 1.0),
    ];
    check_course("seed test course, corners", &corners, 0.035);
}

#[test]
fn follows_random_polylines_and_always_arrives() {
    // Sharp turns and reversals of every angle; a stall anywhere shows as
    // "not done".
    let mut rng = StdRng::seed_from_u64(20211207);
    let mut worst: f64 = 0.0;
    for _ in 0..100 {
        let n = rng.random_range(2..8);
        let path: Vec<(f64, f64)> = (0..n)
            .map(|_| (rng.random_range(0.0..4.0), rng.random_range(0.0..4.0)))
            .collect();
        let params = FollowerParams::default();
        let run = drive(&path, start_of(&path), params);
        assert!(run.done, "{path:?}: not done in bounded time");
        assert!(run.max_wheel_mps <= params.max_wheel_speed_mps + 1e-12);
        assert!(
            run.max_cross_track_m < 0.05,
            "{path:?}: {}",
            run.max_cross_track_m
        );
        worst = worst.max(run.max_cross_track_m);
    }
    println!(
        "{:<42} max cross-track {worst:.4} m",
        "100 random polylines, robot Q"
    );
}

#[test]
fn stays_within_the_seeds_requirement_with_lagging_wheels_and_a_noisy_pose() {
    // Not the ideal model: wheels that follow their command with a 0.1 s
    // first-order lag (standing in for the wheel PIDs) and a pose off by up
    // to 1 cm each period. The seed's requirement is 20 cm.
    let mut rng = StdRng::seed_from_u64(5);
    let params = FollowerParams::default();
    let path = densify(&[(0.0, 0.0), (3.0, 0.0), (3.0, 2.0), (0.5, 0.5)], 0.07);
    let mut follower = PathFollower::new(path.clone(), params).unwrap();
    let mut pose = start_of(&path);
    let (mut left, mut right) = (0.0, 0.0);
    let mut worst: f64 = 0.0;
    let mut time_s = 0.0;
    while !follower.is_done() && time_s < 60.0 {
        let (nx, ny) = (rng.random_range(-0.01..0.01), rng.random_range(-0.01..0.01));
        let command = follower.update(pose.0 + nx, pose.1 + ny, pose.2, DT_S);
        worst = worst.max(cross_track_error_m(&path, pose.0, pose.1));
        left += DT_S / 0.1 * (command.left_mps - left);
        right += DT_S / 0.1 * (command.right_mps - right);
        let (v, w) = body_velocity(left, right, params.wheel_base_m);
        pose = unicycle_step(pose, v, w, DT_S);
        time_s += DT_S;
    }
    println!(
        "{:<42} max cross-track {worst:.4} m",
        "lagging wheels, noisy pose, robot Q"
    );
    assert!(follower.is_done() && worst < 0.20, "{worst}");
}

#[test]
fn joins_a_path_from_off_it() {
    let path = densify(&[(0.0, 0.0), (3.0, 0.0)], 0.05);
    let run = drive(&path, (-0.5, 0.4, -2.0), FollowerParams::default());
    assert!(run.done && run.final_distance_m <= 0.05);
}

#[test]
fn speed_can_change_between_updates() {
    // Jittering dt recomputes the gain; the loop still tracks.
    let path = densify(&[(0.0, 0.0), (2.0, 0.0), (2.0, 2.0)], 0.05);
    let mut follower = PathFollower::new(path.clone(), FollowerParams::default()).unwrap();
    let mut pose = start_of(&path);
    let mut worst: f64 = 0.0;
    for i in 0..2000 {
        let dt = if i % 2 == 0 { 0.015 } else { 0.025 };
        let command = follower.update(pose.0, pose.1, pose.2, dt);
        worst = worst.max(command.cross_track_error_m);
        if command.done {
            break;
        }
        pose = unicycle_step(pose, command.v_mps, command.omega_rad_s, dt);
    }
    assert!(follower.is_done() && worst < 0.05, "{worst}");
}

// ---------------------------------------------------------------------------
// Edge cases: values, never panics.

#[test]
fn an_empty_path_is_done_at_once() {
    let mut follower = PathFollower::new(vec![], FollowerParams::default()).unwrap();
    let command = follower.update(1.0, 2.0, 0.0, DT_S);
    assert!(command.done);
    assert_eq!((command.left_mps, command.right_mps), (0.0, 0.0));
}

#[test]
fn a_one_point_path_is_driven_to() {
    let run = drive(&[(1.0, 1.0)], (0.0, 0.0, PI), FollowerParams::default());
    assert!(run.done && run.final_distance_m <= 0.05);
}

#[test]
fn a_non_finite_pose_stops_without_being_done() {
    let path = densify(&[(0.0, 0.0), (1.0, 0.0)], 0.05);
    let mut follower = PathFollower::new(path, FollowerParams::default()).unwrap();
    for (x, y, t, dt) in [
        (f64::NAN, 0.0, 0.0, DT_S),
        (0.0, f64::INFINITY, 0.0, DT_S),
        (0.0, 0.0, f64::NAN, DT_S),
        (0.0, 0.0, 0.0, 0.0),
        (0.0, 0.0, 0.0, f64::NAN),
    ] {
        let command = follower.update(x, y, t, dt);
        assert!(!command.done);
        assert_eq!((command.v_mps, command.omega_rad_s), (0.0, 0.0));
        assert_eq!((command.left_mps, command.right_mps), (0.0, 0.0));
    }
    // And it carries on from a good pose.
    assert!(follower.update(0.0, 0.0, 0.0, DT_S).v_mps > 0.0);
}

#[test]
fn bad_paths_and_parameters_are_errors() {
    let params = FollowerParams::default();
    assert_eq!(
        PathFollower::new(vec![(0.0, 0.0), (f64::NAN, 1.0)], params).unwrap_err(),
        FollowerError::NonFinitePath { index: 1 }
    );
    let slow = FollowerParams {
        max_wheel_speed_mps: 0.0,
        ..params
    };
    assert!(matches!(
        PathFollower::new(vec![(0.0, 0.0)], slow),
        Err(FollowerError::BadParameter("max_wheel_speed_mps"))
    ));
    let free_turns = FollowerParams {
        r_turn_per_rad_s2: 0.0,
        ..params
    };
    assert!(matches!(
        PathFollower::new(vec![(0.0, 0.0)], free_turns),
        Err(FollowerError::Lqr(LqrError::BadInputWeights))
    ));
}

#[test]
fn cross_track_error_is_the_distance_to_the_polyline() {
    let path = [(0.0, 0.0), (2.0, 0.0), (2.0, 2.0)];
    assert!((cross_track_error_m(&path, 1.0, -0.3) - 0.3).abs() < 1e-12);
    assert!((cross_track_error_m(&path, 2.1, 1.0) - 0.1).abs() < 1e-12);
    assert!((cross_track_error_m(&path, 3.0, 3.0) - 2f64.sqrt()).abs() < 1e-12);
}
