//! SLAM on recorded and synthetic data: the log readers on the real logs in
//! `tests/data`, ICP on real URG-04LX scans, loop closure on a synthetic
//! loop with drifting odometry, the whole MIT-CSAIL log (its central loop
//! must close), and the `rover slam` command.

mod common;

use rand::{Rng, SeedableRng, rngs::StdRng};
use rand_distr::{Distribution, Normal};
use rover::robot::{LaserScan, Pose2};
use rover::slam::icp::{self, IcpMetric, IcpOptions, Target};
use rover::slam::log::{self, SkipKind};
use rover::slam::loop_closure::LoopClosureOptions;
use rover::slam::mapper::{Mapper, MapperOptions, MatchPrior};
use rover::slam::preprocess::{PreprocessOptions, preprocess};
use rover::slam::se2::{compose, inverse, relative};
use std::f64::consts::PI;
use std::path::PathBuf;
use std::process::Command;

fn data(rel: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/")).join(rel)
}

fn read(rel: &str) -> Vec<u8> {
    rover::cmd::slam::read_log(&data(rel)).expect("tests/data holds the log")
}

#[test]
fn breezyslam_loader_counts_756_scans_of_682_ranges() {
    let log = log::parse(&read("hokuyo_urg04lx/breezyslam_exp1.dat")).unwrap();
    assert_eq!(log.format, log::LogFormat::BreezySlam);
    assert_eq!(log.scans.len(), 756);
    assert!(log.skipped.is_empty(), "{:?}", log.skipped.first());
    assert!(log.has_odometry);
    assert!(log.scans.iter().all(|s| s.scan.ranges_m.len() == 682));
    // 212387282 µs to 287007421 µs.
    assert!((log.duration_s() - (287.007421 - 212.387282)).abs() < 1e-6);
    // The robot drives somewhere: dead reckoning leaves the origin.
    let end = log.scans.last().unwrap().odom;
    assert!(end.x_m.hypot(end.y_m) > 1.0, "{end:?}");
}

#[test]
fn carmen_logs_read_every_scan() {
    let mit = log::parse(&read("slam_mit_csail/mit-csail.clf.gz")).unwrap();
    assert_eq!(mit.scans.len(), 1988);
    assert!(mit.scans.iter().all(|s| s.scan.ranges_m.len() == 361));
    assert!((mit.scans[0].stamp_s - 1134864629.895182).abs() < 1e-6);
    assert!(mit.skipped.is_empty());
    let intel = log::parse(&read("slam_intel_lab/intel-corrected.log.gz")).unwrap();
    assert_eq!(intel.scans.len(), 910);
    assert_eq!(intel.odometry_lines, 14541);
    // NEFF and PARAM lines (and comments) are ignored, and counted.
    assert!(intel.ignored_lines >= 912);
    assert!((intel.scans[0].scan.angle_step_rad - PI / 180.0).abs() < 1e-12);
}

#[test]
fn corrupt_lines_are_counted_with_their_line_numbers_not_panicking() {
    let text = read("slam_mit_csail/mit-csail.clf.gz");
    let text = String::from_utf8(text).unwrap();
    let lines: Vec<&str> = text.lines().take(200).collect();
    let mut rng = StdRng::seed_from_u64(5);
    let mut broken = Vec::new();
    let mut bad_lines = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        if line.starts_with("FLASER") && rng.random_bool(0.2) {
            bad_lines.push(i + 1);
            let fields: Vec<&str> = line.split(' ').collect();
            broken.push(match rng.random_range(0..4) {
                // Truncated mid-line.
                0 => line[..rng.random_range(1..line.len() / 2)].to_string(),
                // A NaN, a negative, a word in place of a range.
                k => {
                    let mut f = fields.clone();
                    let at = rng.random_range(2..300);
                    f[at] = ["nan", "-1.5", "abc"][k - 1];
                    f.join(" ")
                }
            });
        } else {
            broken.push(line.to_string());
        }
    }
    let log = log::parse(broken.join("\n").as_bytes()).unwrap();
    let skipped: Vec<usize> = log.skipped.iter().map(|s| s.line).collect();
    assert_eq!(skipped, bad_lines);
    assert!(log.skipped.iter().all(|s| s.kind != SkipKind::EmptyScan));
    // Binary garbage and empty input: errors, not panics.
    assert!(log::parse(&[0xff, 0xfe, 0x00, 0x10]).is_err());
    assert!(log::parse(b"").is_err());
    assert!(log::parse(b"FLASER 0 0 0 0 0 0 0 1 h 1\n").is_err());
}

#[test]
fn slam_survives_empty_and_nan_scans() {
    let mut mapper = Mapper::new(MapperOptions::default());
    let bad = |ranges: Vec<f32>| LaserScan {
        stamp_s: 0.0,
        angle_min_rad: -1.0,
        angle_step_rad: 0.01,
        ranges_m: ranges,
    };
    for (k, scan) in [
        bad(vec![]),
        bad(vec![f32::NAN; 100]),
        bad(vec![-1.0; 100]),
        bad(vec![f32::INFINITY; 100]),
        bad(vec![1.0; 100]),
    ]
    .iter()
    .enumerate()
    {
        let odom = Pose2 {
            x_m: k as f64 * 0.1,
            y_m: 0.0,
            theta_rad: f64::NAN,
        };
        mapper.add_scan(Some(odom), scan);
    }
    assert_eq!(mapper.trajectory().len(), 5);
    let grid = mapper.build_map();
    assert!(grid.width >= 1 && grid.height >= 1);
}

/// The features of BreezySLAM scan `i`, robot frame.
fn urg_features(i: usize) -> Vec<rover::slam::preprocess::ScanPoint> {
    let log = log::parse(&read("hokuyo_urg04lx/breezyslam_exp1.dat")).unwrap();
    let opts = PreprocessOptions {
        mount: log.sensor.mount,
        ..PreprocessOptions::default()
    };
    preprocess(&log.scans[i].scan, &opts).features
}

#[test]
fn both_icps_recover_a_known_transform_on_a_real_urg_scan() {
    let target_pts = urg_features(100);
    assert!(target_pts.len() > 50, "{} features", target_pts.len());
    let truth = Pose2 {
        x_m: 0.12,
        y_m: -0.07,
        theta_rad: 4f64.to_radians(),
    };
    // The same scene seen from `truth`: the points moved by its inverse.
    let source: Vec<_> = target_pts
        .iter()
        .map(|p| p.transformed(inverse(truth)))
        .collect();
    let target = Target::new(target_pts);
    for metric in [IcpMetric::PointToPoint, IcpMetric::PointToLine] {
        let opts = IcpOptions {
            metric,
            max_iterations: 100,
            ..IcpOptions::default()
        };
        let r = icp::align(&source, &target, Pose2::default(), &opts).unwrap();
        let e = relative(truth, r.pose);
        assert!(e.x_m.hypot(e.y_m) < 0.01, "{metric:?}: {r:?}");
        assert!(e.theta_rad.abs() < 0.2f64.to_radians(), "{metric:?}: {r:?}");
    }
}

/// A quarter of the scan lies 0.3 m off the walls the target holds (a wall
/// seen through a door, not yet in the submap): paired with the nearest
/// mapped wall inside the 0.5 m gate, it turns a least-squares fit; with a
/// Cauchy kernel at the pairs' noise the fit keeps to the walls.
#[test]
fn a_robust_kernel_keeps_icp_to_the_walls_when_part_of_the_scan_is_unmapped() {
    let target_pts = urg_features(100);
    let truth = Pose2 {
        x_m: 0.05,
        y_m: -0.03,
        theta_rad: 1f64.to_radians(),
    };
    let n = target_pts.len();
    let source: Vec<_> = target_pts
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let mut p = *p;
            if i < n / 4 {
                // Moved away from the sensor, along the wall's normal.
                p.x_m -= 0.3 * p.nx;
                p.y_m -= 0.3 * p.ny;
            }
            p.transformed(inverse(truth))
        })
        .collect();
    let target = Target::new(target_pts);
    let error = |robust_scale_m: f64| {
        let opts = IcpOptions {
            robust_scale_m,
            ..IcpOptions::default()
        };
        let r = icp::align(&source, &target, Pose2::default(), &opts).unwrap();
        let e = relative(truth, r.pose);
        (e.x_m.hypot(e.y_m), e.theta_rad.abs().to_degrees())
    };
    let (plain_m, plain_deg) = error(0.0);
    let (robust_m, robust_deg) = error(0.03);
    // Measured: plain 12 cm and 2.4°, robust 6 mm and 0.04°.
    assert!(
        robust_m < 0.01 && robust_deg < 0.2,
        "{robust_m} m, {robust_deg}°"
    );
    assert!(
        plain_m > 3.0 * robust_m && plain_deg > 3.0 * robust_deg,
        "plain {plain_m} m, {plain_deg}°: the outliers no longer bias it"
    );
}

// ---- A synthetic loop: a ring corridor, a lap and a bit, drifting odometry.

/// Wall segments of a 14 m x 10 m ring around a 8 m x 4 m block, with
/// pillars so that no stretch of corridor is featureless.
fn world() -> Vec<[f64; 4]> {
    let mut w = Vec::new();
    let mut rect = |x0: f64, y0: f64, x1: f64, y1: f64| {
        w.push([x0, y0, x1, y0]);
        w.push([x1, y0, x1, y1]);
        w.push([x1, y1, x0, y1]);
        w.push([x0, y1, x0, y0]);
    };
    rect(-7.0, -5.0, 7.0, 5.0);
    rect(-4.0, -2.0, 4.0, 2.0);
    for (x, y) in [
        (-5.5, -4.3),
        (-1.0, -4.4),
        (3.0, -4.3),
        (6.3, 0.5),
        (2.0, 4.3),
        (-2.5, 4.4),
        (-6.3, -0.8),
    ] {
        rect(x - 0.2, y - 0.2, x + 0.2, y + 0.2);
    }
    w
}

fn cast(world: &[[f64; 4]], pose: Pose2, rng: &mut StdRng) -> LaserScan {
    let noise = Normal::new(0.0, 0.01).unwrap();
    let n = 360;
    let step = 2.0 * PI / n as f64;
    let ranges_m = (0..n)
        .map(|i| {
            let a = pose.theta_rad - PI + i as f64 * step;
            let (dx, dy) = (a.cos(), a.sin());
            let mut best = 10.0f64;
            for s in world {
                let (ex, ey) = (s[2] - s[0], s[3] - s[1]);
                let den = dx * ey - dy * ex;
                if den.abs() < 1e-12 {
                    continue;
                }
                let (wx, wy) = (s[0] - pose.x_m, s[1] - pose.y_m);
                let t = (wx * ey - wy * ex) / den;
                let u = (wx * dy - wy * dx) / den;
                if t > 0.0 && (0.0..=1.0).contains(&u) {
                    best = best.min(t);
                }
            }
            (best + noise.sample(rng)) as f32
        })
        .collect();
    LaserScan {
        stamp_s: 0.0,
        angle_min_rad: -PI,
        angle_step_rad: step,
        ranges_m,
    }
}

/// True poses around the ring (centre line at 1.5 m from the outer wall).
fn lap() -> Vec<Pose2> {
    let corners = [
        (-5.5, -3.5),
        (5.5, -3.5),
        (5.5, 3.5),
        (-5.5, 3.5),
        (-5.5, -3.5),
        (0.0, -3.5),
    ];
    // Turn in place in 5° steps, then drive in 0.1 m steps.
    common::turn_and_drive(&corners, 5f64.to_radians(), |len_m| {
        (len_m / 0.1).round() as usize
    })
}

/// Runs the mapper over the lap; returns the mean position error (m).
fn run_loop(loop_closure: bool, prior_sigma: f64) -> (f64, usize) {
    run_loop_with(loop_closure, prior_sigma, 0.0, 0.0)
}

/// [`run_loop`] with the scan match's Cauchy kernel and submap fusion.
fn run_loop_with(
    loop_closure: bool,
    prior_sigma: f64,
    robust_scale_m: f64,
    submap_fuse_m: f64,
) -> (f64, usize) {
    let world = world();
    let truth = lap();
    let mut rng = StdRng::seed_from_u64(11);
    let slip = Normal::new(0.0, prior_sigma).unwrap();
    let opts = MapperOptions {
        preprocess: PreprocessOptions {
            max_range_m: 9.9,
            mount: Pose2::default(),
            ..PreprocessOptions::default()
        },
        // A short submap lets scan matching drift, as in a long building.
        submap_keyframes: 3,
        loop_closure: loop_closure.then(LoopClosureOptions::default),
        submap_fuse_m,
        ..MapperOptions::default()
    };
    let opts = MapperOptions {
        icp: IcpOptions {
            robust_scale_m,
            ..opts.icp
        },
        ..opts
    };
    let mut mapper = Mapper::new(opts);
    let mut odom = truth[0];
    for (k, &t) in truth.iter().enumerate() {
        if k > 0 {
            // Odometry: the true step, 3 % short on turns, plus noise.
            let mut d = relative(truth[k - 1], t);
            d.theta_rad *= 0.97;
            d.x_m += slip.sample(&mut rng);
            d.theta_rad += slip.sample(&mut rng) * 0.2;
            odom = compose(odom, d);
        }
        let scan = cast(&world, t, &mut rng);
        mapper.add_scan(Some(odom), &scan);
    }
    mapper.finish();
    let est = mapper.trajectory();
    let err: f64 = est
        .iter()
        .zip(&truth)
        .map(|(e, t)| (e.x_m - t.x_m).hypot(e.y_m - t.y_m))
        .sum::<f64>()
        / truth.len() as f64;
    (err, mapper.stats.closures.len())
}

#[test]
fn loop_closure_reduces_the_error_of_a_drifting_loop() {
    let (without, _) = run_loop(false, 0.02);
    let (with, closures) = run_loop(true, 0.02);
    eprintln!(
        "mean position error: {without:.3} m without loop closure, {with:.3} m with ({closures} closures)"
    );
    assert!(closures >= 1);
    assert!(with < without, "{with} >= {without}");
}

/// Scan matching alone round the lap (1 cm range noise): the Cauchy kernel
/// and the fused submap each cut the drift (measured: mean position error
/// 2.6 cm least squares, 1.2 cm with the kernel, 0.4 cm with both).
#[test]
fn a_robust_kernel_and_a_fused_submap_cut_the_drift_of_scan_matching() {
    let (plain, _) = run_loop_with(false, 0.02, 0.0, 0.0);
    let (robust, _) = run_loop_with(false, 0.02, 0.03, 0.0);
    let (both, _) = run_loop_with(false, 0.02, 0.03, 0.1);
    assert!(
        robust < plain,
        "kernel {robust} m >= least squares {plain} m"
    );
    assert!(both < 0.5 * plain, "both {both} m, least squares {plain} m");
}

/// MIT-CSAIL's odometry repeats one reading for 4 scans of a spin and then
/// jumps by the whole turn. The scans follow the turn meanwhile (with the
/// odometry's prediction in the match, as the log settings have it); the
/// jump must then not be added on top. Here the reading stalls for 8 scans
/// of 5°: counted twice, the prediction after it is 40° off, more than a
/// match may correct, and the heading stays that far off.
#[test]
fn a_stalled_odometry_reading_is_not_counted_twice() {
    let world = world();
    let truth = lap();
    let mut rng = StdRng::seed_from_u64(5);
    let opts = MapperOptions {
        preprocess: PreprocessOptions {
            max_range_m: 9.9,
            mount: Pose2::default(),
            ..PreprocessOptions::default()
        },
        loop_closure: None,
        match_prior: Some(MatchPrior::WHEEL_ODOMETRY),
        ..MapperOptions::default()
    };
    let mut mapper = Mapper::new(opts);
    // The first turn: the scans where the true heading changes.
    let turning: Vec<usize> = (1..truth.len())
        .filter(|&k| (truth[k].theta_rad - truth[k - 1].theta_rad).abs() > 1e-9)
        .collect();
    let stalled = turning[3]..turning[3] + 8;
    assert!(stalled.clone().all(|k| turning.contains(&k)));
    let mut worst_rad = 0.0f64;
    for (k, &t) in truth.iter().enumerate() {
        let odom = if stalled.contains(&k) {
            truth[stalled.start - 1]
        } else {
            t
        };
        mapper.add_scan(Some(odom), &cast(&world, t, &mut rng));
        let e = mapper.pose().theta_rad - t.theta_rad;
        worst_rad = worst_rad.max(e.sin().atan2(e.cos()).abs());
    }
    assert!(
        worst_rad < 2f64.to_radians(),
        "heading off by {:.1}° at worst",
        worst_rad.to_degrees()
    );
}

// ---- The command.

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rover-slam-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn rover_slam_writes_the_map_the_poses_and_the_picture() {
    let dir = temp_dir("cli");
    // The first 150 scans of the MIT log, as plain text (gzip is sniffed).
    let text = String::from_utf8(read("slam_mit_csail/mit-csail.clf.gz")).unwrap();
    let head: Vec<&str> = text.lines().take(153).collect();
    let log = dir.join("mit_head.clf");
    std::fs::write(&log, head.join("\n")).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_rover"))
        .arg("slam")
        .arg(&log)
        .arg("--out")
        .arg(dir.join("mit.yaml"))
        .arg("--poses")
        .arg(dir.join("poses.txt"))
        .arg("--png")
        .arg(dir.join("mit.png"))
        .arg("--json")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["scans"], 150);
    let poses = std::fs::read_to_string(dir.join("poses.txt")).unwrap();
    assert_eq!(poses.lines().count(), 150);
    let first: Vec<f64> = poses
        .lines()
        .next()
        .unwrap()
        .split(' ')
        .map(|t| t.parse().unwrap())
        .collect();
    assert!((first[0] - 1134864629.895182).abs() < 1e-5, "{first:?}");
    let map = rover::map::Map::load(&dir.join("mit.yaml")).unwrap();
    assert!(map.grid.fractions().free > 0.1);
    assert!(dir.join("mit.png").exists());

    // Garbage is invalid input (1), a missing file an I/O error (2).
    std::fs::write(dir.join("bad.log"), "FLASER 3 1 2\nODOM x\n").unwrap();
    let bad = Command::new(env!("CARGO_BIN_EXE_rover"))
        .args(["slam", "--out", "/nonexistent/x.yaml"])
        .arg(dir.join("bad.log"))
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&bad.stderr);
    assert!(
        stderr.contains("no usable laser scan in 2 lines"),
        "{stderr}"
    );
    assert!(stderr.contains("the first: line 1: truncated"), "{stderr}");
    let missing = Command::new(env!("CARGO_BIN_EXE_rover"))
        .arg("slam")
        .arg(dir.join("missing.log"))
        .output()
        .unwrap();
    assert_eq!(missing.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}

/// MIT-CSAIL raw log, the whole of it, loop closure on: a building-sized map
/// (the CSAIL floor is about 80 m x 60 m), the closures agree with the
/// optimised graph, and the central loop is closed (6 s in the dev profile).
#[test]
fn mit_csail_map_has_a_sane_extent_and_consistent_closures() {
    let log = log::parse(&read("slam_mit_csail/mit-csail.clf.gz")).unwrap();
    let opts = rover::cmd::slam::options_for(&log, rover::slam::mapper::MotionPrior::Odometry);
    let r = rover::cmd::slam::replay(log, opts);
    let (w, h) = (r.grid.width_m(), r.grid.height_m());
    eprintln!(
        "MIT: {w:.1} m x {h:.1} m, {} closures",
        r.closure_after_m.len()
    );
    assert!(
        (60.0..120.0).contains(&w.max(h)) && (40.0..100.0).contains(&w.min(h)),
        "{w} x {h}"
    );
    assert!(r.closure_after_m.len() >= 5);
    let mean = r.closure_after_m.iter().sum::<f64>() / r.closure_after_m.len() as f64;
    assert!(mean < 0.05, "closure residual {mean} m");
    // With the central loop left open, one corridor and part of the
    // courtyard are mapped twice: 1,006-1,029 m² of free floor in the maps
    // that did so, 859 m² in the one that closed it.
    let g = &r.grid;
    let free = (0..g.height)
        .flat_map(|y| (0..g.width).map(move |x| (x, y)))
        .filter(|&(x, y)| g.is_free(x, y))
        .count();
    let free_m2 = free as f64 * g.resolution_m * g.resolution_m;
    eprintln!("MIT: {free_m2:.0} m² free");
    assert!(
        free_m2 < 930.0,
        "{free_m2:.0} m² of free floor: a loop left open?"
    );
}

#[test]
fn the_slam_pose_graph_is_written_as_g2o_and_optimises_back() {
    let dir = temp_dir("graph");
    let graph = dir.join("exp1.g2o");
    let run = |args: &[&std::ffi::OsStr]| {
        Command::new(env!("CARGO_BIN_EXE_rover"))
            .args(args)
            .output()
            .unwrap()
    };
    let log = data("hokuyo_urg04lx/breezyslam_exp1.dat");
    let out = run(&[
        "slam".as_ref(),
        log.as_os_str(),
        "--graph".as_ref(),
        graph.as_os_str(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&graph).unwrap();
    let parsed = rover::slam::g2o::parse(&text).expect("rover's own g2o parses");
    assert!(
        parsed.graph.nodes.len() > 100,
        "{} keyframes",
        parsed.graph.nodes.len()
    );
    // Written before optimisation: the optimiser has work to do.
    let opt = dir.join("exp1-opt.g2o");
    let out = run(&[
        "slam".as_ref(),
        "--optimize".as_ref(),
        graph.as_os_str(),
        "--out".as_ref(),
        opt.as_os_str(),
        "--json".as_ref(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let (before, after) = (
        r["initial_chi2"].as_f64().unwrap(),
        r["final_chi2"].as_f64().unwrap(),
    );
    assert!(after < before, "{r}");
}
