//! `rover slam LOG --out MAP.yaml [--poses POSES.txt] [--png OUT] [--json]`:
//! replay a recorded log through the SLAM pipeline, then write the map
//! bundle, the trajectory and a picture.
//!
//! This file does the I/O (reading, gunzip, writing) and picks the options
//! for the log's sensor; `crate::slam` does the rest.

use crate::cmd::picture::Picture;
use crate::exit::Outcome;
use crate::map::Map;
use crate::recording::MappingRecorder;
use crate::robot::Pose2;
use crate::slam::icp::IcpMetric;
use crate::slam::log::{self, Log, LogFormat};
use crate::slam::loop_closure::LoopClosureOptions;
use crate::slam::mapper::{ClosureRejection, Mapper, MapperOptions, MatchPrior, MotionPrior};
use std::io::Read as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

pub struct SlamArgs {
    pub log: PathBuf,
    pub out: Option<PathBuf>,
    pub poses: Option<PathBuf>,
    /// The keyframe pose graph, as g2o.
    pub graph: Option<PathBuf>,
    pub png: Option<PathBuf>,
    /// Record the mapping as MCAP for Foxglove.
    pub mcap: Option<PathBuf>,
    /// `odometry`, `constant-velocity` or `zero` (see [`MotionPrior`]).
    pub prior: String,
    /// `point-to-line` or `point-to-point`.
    pub icp: String,
    pub json: bool,
}

/// The options for a log: the seed's URG values for the URG-04LX log, SICK
/// LMS values for the CARMEN benchmark logs.
pub fn options_for(log: &Log, prior: MotionPrior) -> MapperOptions {
    let mut opts = MapperOptions::default();
    opts.preprocess.mount = log.sensor.mount;
    opts.preprocess.min_range_m = f64::from(log.sensor.min_range_m).max(0.01);
    match log.format {
        LogFormat::Carmen => {
            // SICK LMS 2xx: 81.83 / 81.91 m is its no-return code. Real
            // returns reach ~30 m, but at 0.5-1° per beam points are 17-35 cm
            // apart at 20 m, coarser than the matching tolerance, and far
            // corridor ends add little but error: 20 m keeps the building's
            // walls without them.
            opts.preprocess.max_range_m = 20.0;
            // cm-resolution SICK ranges: looser line tolerance, and fewer
            // points (0.1 m apart) since a scan spans up to 40 m.
            opts.preprocess.split_m = 0.05;
            opts.preprocess.min_spacing_m = 0.1;
            opts.loop_closure = opts.loop_closure.map(|_| LoopClosureOptions::long_range());
        }
        LogFormat::BreezySlam => {
            // The seed's URG-04LX rule: past 3.5 m the readings are unreliable.
            opts.preprocess.max_range_m = 3.5;
        }
    }
    if !log.has_odometry && prior == MotionPrior::Odometry {
        opts.prior = MotionPrior::ConstantVelocity;
    } else {
        opts.prior = prior;
    }
    // The robots' own odometry in the CARMEN logs is a measurement: along
    // a lone corridor wall, where the scan pins only the distance to it,
    // the match keeps its step. Not for the URG log, whose odometry is
    // dead-reckoned here from encoder ticks with BreezySLAM's nominal wheel
    // size and axle: with it in the fit that map's long walls bend. Nor
    // for a constant-velocity guess, which measures nothing.
    if log.format == LogFormat::Carmen && opts.prior == MotionPrior::Odometry {
        opts.match_prior = Some(MatchPrior::WHEEL_ODOMETRY);
    }
    opts
}

/// The bytes of a log file, gunzipped when they start with gzip's magic.
pub fn read_log(path: &Path) -> Result<Vec<u8>, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read the log: {e}"))?;
    if bytes.starts_with(&[0x1f, 0x8b]) {
        let mut out = Vec::new();
        flate2::read::MultiGzDecoder::new(&bytes[..])
            .read_to_end(&mut out)
            .map_err(|e| format!("the gzip data is corrupt: {e}"))?;
        Ok(out)
    } else {
        Ok(bytes)
    }
}

/// The result of one replay, for printing and for tests.
pub struct Replay {
    pub log: Log,
    pub mapper: Mapper,
    pub poses: Vec<Pose2>,
    /// Seconds of SLAM (front end, loop closure, optimisation; not the map).
    pub slam_s: f64,
    /// Seconds to ray-cast the map.
    pub map_s: f64,
    /// Loop-closure corrections (drift found) when each closure was accepted.
    pub closure_before_m: Vec<f64>,
    /// The closures' residuals after the final optimisation.
    pub closure_after_m: Vec<f64>,
    pub grid: crate::map::OccupancyGrid,
}

/// Runs SLAM over a parsed log.
pub fn replay(log: Log, opts: MapperOptions) -> Replay {
    replay_recorded(log, opts, None)
}

/// Runs SLAM over a parsed log, recording each step into `mcap` (its time
/// counts in `slam_s`); the recording is finished by the caller.
pub fn replay_recorded(
    log: Log,
    opts: MapperOptions,
    mut mcap: Option<&mut MappingRecorder>,
) -> Replay {
    let use_odom = opts.prior == MotionPrior::Odometry;
    let mut mapper = Mapper::new(opts);
    let start = Instant::now();
    for s in &log.scans {
        mapper.add_scan(use_odom.then_some(s.odom), &s.scan);
        if let Some(m) = mcap.as_deref_mut() {
            m.scan(s.stamp_s, &s.scan, &mapper);
        }
    }
    mapper.finish();
    let slam_s = start.elapsed().as_secs_f64();
    let closure_before_m = mapper
        .stats
        .closures
        .iter()
        .map(|c| c.correction_m)
        .collect();
    let closure_after_m = mapper.closure_residuals_m();
    let poses = mapper.trajectory();
    let start = Instant::now();
    let grid = mapper.build_map();
    let map_s = start.elapsed().as_secs_f64();
    Replay {
        log,
        mapper,
        poses,
        slam_s,
        map_s,
        closure_before_m,
        closure_after_m,
        grid,
    }
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        0.0
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

pub fn run_log(args: SlamArgs) -> Outcome {
    let prior = match args.prior.as_str() {
        "odometry" => MotionPrior::Odometry,
        "constant-velocity" => MotionPrior::ConstantVelocity,
        "zero" => MotionPrior::Zero,
        other => {
            eprintln!("error: --prior {other}: expected odometry, constant-velocity or zero");
            return Outcome::IoError;
        }
    };
    let name = args.log.display().to_string();
    let bytes = match read_log(&args.log) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("error: {name}: {e}");
            return Outcome::IoError;
        }
    };
    let log = match log::parse(&bytes) {
        Ok(l) => l,
        Err(e) => {
            eprintln!(
                "error: {name}:{}: {}\n  help: {}",
                e.line, e.message, e.help
            );
            return Outcome::Invalid;
        }
    };
    for s in log.skipped.iter().take(10) {
        eprintln!(
            "warning: {name}:{}: skipped: {}: {}",
            s.line,
            s.kind.as_str(),
            s.message
        );
    }
    if log.skipped.len() > 10 {
        eprintln!(
            "warning: {name}: {} more lines skipped",
            log.skipped.len() - 10
        );
    }
    if let Some(first) = log.time_backwards.first() {
        eprintln!(
            "warning: {name}:{first}: the time stamp runs backwards ({} scans like this, kept)",
            log.time_backwards.len()
        );
    }
    if !log.has_odometry {
        eprintln!(
            "warning: {name}: the log has no odometry (every pose is the same); using a constant-velocity prior"
        );
    }
    let opts = options_for(&log, prior);
    let mut opts = opts;
    if args.icp == "point-to-point" {
        opts.icp.metric = IcpMetric::PointToPoint;
    }
    let prior_used = opts.prior;
    // Started before the replay, so an unwritable path fails at once.
    let mut mcap = match &args.mcap {
        None => None,
        Some(path) => {
            let first_s = log.scans.first().map_or(0.0, |s| s.stamp_s);
            match MappingRecorder::create(path, first_s, log.duration_s(), opts.preprocess.mount) {
                Ok(m) => Some(m),
                Err(e) => {
                    eprintln!("error: {e}");
                    return Outcome::IoError;
                }
            }
        }
    };
    let r = replay_recorded(log, opts, mcap.as_mut());
    if let Some(m) = mcap.as_mut() {
        let last_s = r.log.scans.last().map_or(0.0, |s| s.stamp_s);
        if let Err(e) = m.finish(last_s, &r.grid, &r.poses) {
            eprintln!("error: {e}");
            return Outcome::IoError;
        }
    }

    // Outputs: map bundle, poses, picture.
    if let Some(out) = &args.out {
        let stem = out
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "map".into());
        let map = Map::from_grid(r.grid.clone(), &format!("{stem}.pgm"));
        if let Err(e) = map.save(out) {
            eprintln!("error: {e}");
            return Outcome::IoError;
        }
    }
    if let Some(path) = &args.poses {
        let mut text = String::new();
        for (s, p) in r.log.scans.iter().zip(&r.poses) {
            text.push_str(&format!(
                "{:.6} {:.6} {:.6} {:.6}\n",
                s.stamp_s, p.x_m, p.y_m, p.theta_rad
            ));
        }
        if let Err(e) = crate::files::write_atomically(path, text.as_bytes()) {
            eprintln!("error: {}: cannot write the poses: {e}", path.display());
            return Outcome::IoError;
        }
    }
    if let Some(path) = &args.graph {
        let text = crate::slam::g2o::to_string(&unoptimised(&r.mapper.graph));
        if let Err(e) = crate::files::write_atomically(path, text.as_bytes()) {
            eprintln!("error: {}: cannot write the graph: {e}", path.display());
            return Outcome::IoError;
        }
    }
    if let Some(path) = &args.png {
        if let Err(e) = picture(&r).save(path) {
            eprintln!("error: {}: cannot write the picture: {e}", path.display());
            return Outcome::IoError;
        }
    }

    // The report.
    let n = r.log.scans.len();
    let duration_s = r.log.duration_s();
    let total_s = r.slam_s + r.map_s;
    let per_scan_ms = 1000.0 * r.slam_s / n.max(1) as f64;
    let speed = if total_s > 0.0 {
        duration_s / total_s
    } else {
        0.0
    };
    let st = &r.mapper.stats;
    let skipped: Vec<(String, usize)> = r
        .log
        .skipped_by_reason()
        .into_iter()
        .map(|(k, c)| (k.as_str().to_string(), c))
        .collect();
    let rejections: Vec<(String, usize)> = st
        .rejections
        .iter()
        .map(|(k, c)| (format!("{k:?}"), *c))
        .collect();
    let (before, after) = (mean(&r.closure_before_m), mean(&r.closure_after_m));
    if args.json {
        let v = serde_json::json!({
            "log": name,
            "format": r.log.format,
            "prior": prior_used,
            "metric": r.mapper.options().icp.metric,
            "scans": n,
            "skipped": skipped,
            "ignored_lines": r.log.ignored_lines,
            "matched": st.matched,
            "match_failed": st.match_failed,
            "too_few_points": st.too_few_points,
            "keyframes": r.mapper.keyframes(),
            "closures_tried": st.closures_tried,
            "closures_accepted": st.closures.len(),
            "rejections": rejections,
            "closures_offered": st.offered.len(),
            "closures_rejected_by_consistency": {
                "outside_window": st.rejected_by(ClosureRejection::OutsideWindow),
                "inconsistent": st.rejected_by(ClosureRejection::Inconsistent),
                "unconfirmed": st.rejected_by(ClosureRejection::Unconfirmed),
                "invalid": st.rejected_by(ClosureRejection::Invalid),
            },
            "closures_switched_off": st.switched_off(),
            "submaps_built": st.submaps_built,
            "loop_closure_s": st.loop_closure_s,
            "optimise_s": st.optimise_s,
            "submap_s": st.submap_s,
            "verify_s": st.verify_s,
            "loop_closure_share": if r.slam_s > 0.0 { st.loop_closure_s / r.slam_s } else { 0.0 },
            "closure_correction_mean_m": before,
            "closure_residual_after_mean_m": after,
            "final_chi2": r.mapper.graph.chi2(),
            "slam_s": r.slam_s,
            "map_s": r.map_s,
            "ms_per_scan": per_scan_ms,
            "log_duration_s": duration_s,
            "speed_x_real_time": speed,
            "map_cells": [r.grid.width, r.grid.height],
            "map_resolution_m": r.grid.resolution_m,
            "map_extent_m": [r.grid.width_m(), r.grid.height_m()],
        });
        println!("{v:#}");
    } else {
        println!(
            "{name}: {:?} log, {n} scans ({} skipped, {} other lines ignored)",
            r.log.format,
            r.log.skipped.len(),
            r.log.ignored_lines
        );
        for (k, c) in &skipped {
            println!("  skipped, {k}: {c}");
        }
        println!(
            "  prior {:?}, ICP {}: {} matched, {} kept at the prediction (match failed), {} with too few points",
            prior_used,
            r.mapper.options().icp.metric.as_str(),
            st.matched,
            st.match_failed,
            st.too_few_points
        );
        println!(
            "  keyframes {}, loop closures: {} tried, {} accepted {:?}",
            r.mapper.keyframes(),
            st.closures_tried,
            st.closures.len(),
            rejections
        );
        println!(
            "  closures offered to the graph {}: rejected by agreement {} (outside the window {}, inconsistent {}, unconfirmed {}); switched off by the back end {}",
            st.offered.len(),
            st.rejected_by_consistency(),
            st.rejected_by(ClosureRejection::OutsideWindow),
            st.rejected_by(ClosureRejection::Inconsistent),
            st.rejected_by(ClosureRejection::Unconfirmed),
            st.switched_off()
        );
        println!(
            "  closures: mean correction {before:.3} m when found, mean residual {after:.3} m after optimisation; graph chi2 {:.1}",
            r.mapper.graph.chi2()
        );
        println!(
            "  loop closure {:.3} s, {:.0} % of SLAM (submaps {:.3} s, verify {:.3} s, optimise {:.3} s)\n  time: SLAM {:.3} s ({per_scan_ms:.3} ms/scan), map {:.3} s; log {duration_s:.1} s: {speed:.0}x real time",
            st.loop_closure_s,
            if r.slam_s > 0.0 {
                100.0 * st.loop_closure_s / r.slam_s
            } else {
                0.0
            },
            st.submap_s,
            st.verify_s,
            st.optimise_s,
            r.slam_s,
            r.map_s
        );
        println!(
            "  map {} x {} cells at {} m ({:.1} x {:.1} m)",
            r.grid.width,
            r.grid.height,
            r.grid.resolution_m,
            r.grid.width_m(),
            r.grid.height_m()
        );
    }
    Outcome::Ok
}

/// The map, the trajectory (blue), keyframes and loop closures (red).
fn picture(r: &Replay) -> Picture {
    let g = &r.grid;
    let mut pic = Picture::of_grid(g);
    let cell = |p: Pose2| g.world_to_cell(p.x_m, p.y_m);
    for w in r.poses.windows(2) {
        if let (Some(a), Some(b)) = (cell(w[0]), cell(w[1])) {
            pic.line(a, b, [40, 90, 220]);
        }
    }
    for c in &r.mapper.stats.closures {
        let (a, b) = (
            r.mapper.graph.nodes[c.old].pose,
            r.mapper.graph.nodes[c.new].pose,
        );
        if let (Some(a), Some(b)) = (cell(a), cell(b)) {
            pic.line(a, b, [220, 40, 40]);
            pic.dot(b, 2, [220, 40, 40]);
        }
    }
    pic
}

/// The graph as a back end receives it: nodes at the chain of scan-matched
/// steps (no loop closure applied), every edge kept. This is what
/// `rover slam --optimize` and GTSAM are benchmarked on.
pub fn unoptimised(
    graph: &crate::slam::pose_graph::PoseGraph,
) -> crate::slam::pose_graph::PoseGraph {
    let mut g = graph.clone();
    for k in 1..g.nodes.len() {
        if let Some(e) = graph.edges.iter().find(|e| e.from == k - 1 && e.to == k) {
            g.nodes[k].pose = crate::slam::se2::compose(g.nodes[k - 1].pose, e.measurement);
        }
    }
    g
}
