//! The SLAM orchestrator: scans in, a trajectory and a map out.
//!
//! Per scan ([`Mapper::add_scan`]):
//! 1. preprocess the sweep (mount transform, range limits, line features);
//! 2. predict the pose from the motion prior (wheel odometry by default);
//! 3. match the scan against the submap (the last keyframes' points) by ICP,
//!    seeded with the prediction; a poor match keeps the prediction;
//! 4. when the robot has moved enough since the last keyframe, make this
//!    scan a keyframe: a pose-graph node, tied to the previous one by the
//!    matched motion;
//! 5. on a new keyframe, look for a loop closure ([`super::loop_closure`]);
//!    an accepted one adds an edge, the graph is optimised, the submap rebuilt.
//!
//! At the end, [`Mapper::trajectory`] gives every scan's pose (its keyframe's
//! optimised pose composed with the scan's offset from it) and
//! [`Mapper::build_map`] ray-casts every scan into a log-odds grid.

use super::icp::{self, IcpOptions, Target};
use super::loop_closure::{self, LoopClosureOptions, OldSubmap, Rejection};
use super::occupancy::{LogOddsGrid, OccupancyOptions};
use super::pose_graph::{OptimizeOptions, PoseGraph, RobustKernel};
use super::preprocess::{PreprocessOptions, ScanPoint, preprocess};
use super::se2::{compose, relative};
use crate::map::OccupancyGrid;
use crate::robot::{LaserScan, Pose2};
use std::collections::HashMap;

/// Where the prediction of each pose comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum MotionPrior {
    /// The log's odometry increments.
    Odometry,
    /// The last matched motion again.
    ConstantVelocity,
    /// No motion.
    Zero,
}

/// Tuning of the whole pipeline.
#[derive(Debug, Clone, PartialEq)]
pub struct MapperOptions {
    pub preprocess: PreprocessOptions,
    /// Scan-to-submap ICP: a first pass with this gate...
    pub icp: IcpOptions,
    /// ...and a second one with this tighter gate.
    pub fine_correspondence_m: f64,
    pub prior: MotionPrior,
    /// A new keyframe after this much motion.
    pub keyframe_distance_m: f64,
    pub keyframe_angle_rad: f64,
    /// Keyframes whose points make the submap.
    pub submap_keyframes: usize,
    /// Also older keyframes within this distance of the robot (up to
    /// `submap_keyframes` more, nearest first): matching against what was
    /// seen here before keeps a robot that turns and returns a lot (an
    /// exploring one) from drifting. 0 turns it off (the logs' default).
    pub submap_nearby_m: f64,
    /// A match is trusted when this share of points found a wall...
    pub min_inlier_fraction: f64,
    /// ...and it moved the prediction by less than this.
    pub max_correction_m: f64,
    pub max_correction_rad: f64,
    /// ...and it pins the whole pose at least this well
    /// ([`icp::IcpResult::min_pose_constraint`]); 0 turns the test off.
    pub min_pose_constraint: f64,
    /// `None`: no loop closure (scan matching alone).
    pub loop_closure: Option<LoopClosureOptions>,
    /// Standard deviation of a scan-matched edge (odometry and loop alike).
    pub edge_sigma_m: f64,
    pub edge_sigma_rad: f64,
    pub optimize: OptimizeOptions,
    pub occupancy: OccupancyOptions,
}

impl Default for MapperOptions {
    fn default() -> Self {
        MapperOptions {
            preprocess: PreprocessOptions::default(),
            icp: IcpOptions {
                max_correspondence_m: 0.5,
                ..IcpOptions::default()
            },
            fine_correspondence_m: 0.2,
            prior: MotionPrior::Odometry,
            keyframe_distance_m: 0.3,
            keyframe_angle_rad: 10f64.to_radians(),
            submap_keyframes: 10,
            submap_nearby_m: 0.0,
            min_inlier_fraction: 0.3,
            max_correction_m: 1.0,
            max_correction_rad: 0.5,
            min_pose_constraint: 0.0,
            loop_closure: Some(LoopClosureOptions::default()),
            edge_sigma_m: 0.05,
            edge_sigma_rad: 1f64.to_radians(),
            optimize: OptimizeOptions {
                // A wrong closure that passed the test should not bend the map.
                robust_kernel: Some(RobustKernel::Huber { width: 3.0 }),
                max_iterations: 30,
                ..OptimizeOptions::default()
            },
            occupancy: OccupancyOptions::default(),
        }
    }
}

/// What happened to one scan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ScanReport {
    /// ICP matched it to the submap (else the prediction was kept).
    pub matched: bool,
    pub keyframe: bool,
    pub closures_tried: usize,
    pub closures_accepted: usize,
}

/// An accepted loop closure, for the report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Closure {
    /// Keyframe indices (= pose-graph node indices).
    pub old: usize,
    pub new: usize,
    /// Edge index in the graph.
    pub edge: usize,
    /// How far the estimate was from the verified pose, metres.
    pub correction_m: f64,
    pub inlier_fraction: f64,
}

/// Counters over a run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MapperStats {
    pub scans: usize,
    pub matched: usize,
    /// Scans with too few points to match (kept at the prediction).
    pub too_few_points: usize,
    pub match_failed: usize,
    pub closures_tried: usize,
    pub closures: Vec<Closure>,
    pub rejections: Vec<(Rejection, usize)>,
    pub optimisations: usize,
    /// Seconds spent verifying closures and optimising.
    pub loop_closure_s: f64,
    pub optimise_s: f64,
}

struct Keyframe {
    features: Vec<ScanPoint>,
}

struct ScanRecord {
    keyframe: usize,
    offset: Pose2,
    points: Vec<[f32; 2]>,
    /// Ends of beams with no return (`clear_no_return_m`).
    free: Vec<[f32; 2]>,
}

/// Incremental SLAM over a stream of scans.
pub struct Mapper {
    opts: MapperOptions,
    /// One node per keyframe; the graph holds the keyframe poses.
    pub graph: PoseGraph,
    keyframes: Vec<Keyframe>,
    /// Path length up to each keyframe.
    travelled_m: Vec<f64>,
    /// Per keyframe, path length plus `failed_match_path_m` for every scan
    /// kept at its prediction so far: what the closure window grows with.
    drift_path_m: Vec<f64>,
    failed_matches: usize,
    submap: Target,
    scans: Vec<ScanRecord>,
    last_pose: Pose2,
    last_odom: Option<Pose2>,
    velocity: Pose2,
    path_m: f64,
    since_closure: usize,
    /// Old keyframes' submaps built for closure checks, until the next optimisation.
    old_submaps: HashMap<usize, OldSubmap>,
    pub stats: MapperStats,
}

impl Mapper {
    pub fn new(opts: MapperOptions) -> Mapper {
        Mapper {
            opts,
            graph: PoseGraph::new(),
            keyframes: Vec::new(),
            travelled_m: Vec::new(),
            drift_path_m: Vec::new(),
            failed_matches: 0,
            submap: Target::default(),
            scans: Vec::new(),
            last_pose: Pose2::default(),
            last_odom: None,
            velocity: Pose2::default(),
            path_m: 0.0,
            since_closure: usize::MAX,
            old_submaps: HashMap::new(),
            stats: MapperStats::default(),
        }
    }

    pub fn options(&self) -> &MapperOptions {
        &self.opts
    }

    /// Processes one scan; `odom` is the odometry pose at its time, if any.
    pub fn add_scan(&mut self, odom: Option<Pose2>, scan: &LaserScan) -> ScanReport {
        let mut report = ScanReport::default();
        self.stats.scans += 1;
        // Step 1: preprocess.
        let pre = preprocess(scan, &self.opts.preprocess);

        // Step 2: predict.
        let delta = match (self.opts.prior, odom, self.last_odom) {
            (MotionPrior::Odometry, Some(now), Some(before)) => relative(before, now),
            (MotionPrior::ConstantVelocity, _, _) => self.velocity,
            _ => Pose2::default(),
        };
        if odom.is_some() {
            self.last_odom = odom;
        }
        if self.keyframes.is_empty() {
            // The first scan anchors the map where its odometry says.
            let start = match (self.opts.prior, odom) {
                (MotionPrior::Odometry, Some(o)) => o,
                _ => Pose2::default(),
            };
            self.last_pose = start;
            self.new_keyframe(start, pre.features, &mut report);
            self.record(start, &pre.all, &pre.free);
            return report;
        }
        let predicted = compose(self.last_pose, delta);

        // Step 3: match against the submap.
        let pose = if pre.features.len() < self.opts.icp.min_pairs {
            self.stats.too_few_points += 1;
            predicted
        } else {
            match self.match_submap(&pre.features, predicted) {
                Some(p) => {
                    report.matched = true;
                    self.stats.matched += 1;
                    p
                }
                None => {
                    self.stats.match_failed += 1;
                    self.failed_matches += 1;
                    predicted
                }
            }
        };
        self.velocity = relative(self.last_pose, pose);
        self.path_m += self.velocity.x_m.hypot(self.velocity.y_m);
        self.last_pose = pose;

        // Step 4: a keyframe?
        let last_kf = self.graph.nodes[self.keyframes.len() - 1].pose;
        let since = relative(last_kf, pose);
        if since.x_m.hypot(since.y_m) >= self.opts.keyframe_distance_m
            || since.theta_rad.abs() >= self.opts.keyframe_angle_rad
        {
            self.new_keyframe(pose, pre.features, &mut report);
        }
        self.record(self.last_pose, &pre.all, &pre.free);
        report
    }

    fn match_submap(&self, features: &[ScanPoint], predicted: Pose2) -> Option<Pose2> {
        let coarse = icp::align(features, &self.submap, predicted, &self.opts.icp)?;
        let fine_opts = IcpOptions {
            max_correspondence_m: self.opts.fine_correspondence_m,
            ..self.opts.icp
        };
        let fine = icp::align(features, &self.submap, coarse.pose, &fine_opts)?;
        let d = relative(predicted, fine.pose);
        (fine.inlier_fraction >= self.opts.min_inlier_fraction
            && fine.min_pose_constraint >= self.opts.min_pose_constraint
            && d.x_m.hypot(d.y_m) <= self.opts.max_correction_m
            && d.theta_rad.abs() <= self.opts.max_correction_rad)
            .then_some(fine.pose)
    }

    fn information(&self) -> [[f64; 3]; 3] {
        let (a, b) = (
            1.0 / self.opts.edge_sigma_m.powi(2),
            1.0 / self.opts.edge_sigma_rad.powi(2),
        );
        [[a, 0.0, 0.0], [0.0, a, 0.0], [0.0, 0.0, b]]
    }

    fn new_keyframe(&mut self, pose: Pose2, features: Vec<ScanPoint>, report: &mut ScanReport) {
        report.keyframe = true;
        let k = self.graph.add_node(pose);
        if k > 0 {
            let prev = self.graph.nodes[k - 1].pose;
            self.graph
                .add_edge(k - 1, k, relative(prev, pose), self.information());
        }
        self.keyframes.push(Keyframe { features });
        self.travelled_m.push(self.path_m);
        let failed_path_m = self.opts.loop_closure.map_or(0.0, |lc| {
            lc.failed_match_path_m * self.failed_matches as f64
        });
        self.drift_path_m.push(self.path_m + failed_path_m);
        self.since_closure = self.since_closure.saturating_add(1);

        // Step 5: loop closure.
        if let Some(lc) = self.opts.loop_closure {
            if self.since_closure > lc.cooldown_keyframes && k % lc.every_keyframes.max(1) == 0 {
                self.close_loops(k, &lc, report);
            }
        }
        self.rebuild_submap();
    }

    fn close_loops(&mut self, k: usize, lc: &LoopClosureOptions, report: &mut ScanReport) {
        let started = std::time::Instant::now();
        let poses: Vec<Pose2> = self.graph.nodes.iter().map(|n| n.pose).collect();
        let found = loop_closure::candidates(&poses, &self.travelled_m, k, lc);
        if found.is_empty() {
            self.stats.loop_closure_s += started.elapsed().as_secs_f64();
            return;
        }
        let edges: Vec<(usize, usize)> = self.graph.edges.iter().map(|e| (e.from, e.to)).collect();
        let uncorrected = loop_closure::uncorrected_path_m(&edges, &self.drift_path_m, k);
        let mut accepted = false;
        for j in found {
            report.closures_tried += 1;
            self.stats.closures_tried += 1;
            if !self.old_submaps.contains_key(&j) {
                // Keyframes around the old one, but none less than half the
                // closure's path length behind the new one.
                let lo = j.saturating_sub(lc.submap_half_width);
                let hi = (j + lc.submap_half_width).min(k);
                let points: Vec<ScanPoint> = (lo..=hi)
                    .filter(|&i| self.travelled_m[i] - self.travelled_m[j] <= 0.5 * lc.min_travel_m)
                    .flat_map(|i| {
                        let p = poses[i];
                        self.keyframes[i]
                            .features
                            .iter()
                            .map(move |f| f.transformed(p))
                    })
                    .collect();
                self.old_submaps.insert(j, OldSubmap::new(points, lc));
            }
            let old = &self.old_submaps[&j];
            let window = lc.widened(uncorrected[j]);
            match loop_closure::verify(&self.keyframes[k].features, poses[k], old, &window) {
                Ok(v) => {
                    let edge = self.graph.edges.len();
                    self.graph
                        .add_edge(j, k, relative(poses[j], v.pose), self.information());
                    self.stats.closures.push(Closure {
                        old: j,
                        new: k,
                        edge,
                        correction_m: v.correction_m,
                        inlier_fraction: v.icp.inlier_fraction,
                    });
                    report.closures_accepted += 1;
                    accepted = true;
                    break;
                }
                Err(why) => match self.stats.rejections.iter_mut().find(|(r, _)| *r == why) {
                    Some((_, n)) => *n += 1,
                    None => self.stats.rejections.push((why, 1)),
                },
            }
        }
        if accepted {
            self.since_closure = 0;
            self.optimise();
            // The current scan is this keyframe: continue from its new pose.
            self.last_pose = self.graph.nodes[k].pose;
        }
        self.stats.loop_closure_s += started.elapsed().as_secs_f64();
    }

    fn optimise(&mut self) {
        let t = std::time::Instant::now();
        self.graph.optimize(&self.opts.optimize);
        self.old_submaps.clear();
        self.stats.optimise_s += t.elapsed().as_secs_f64();
        self.stats.optimisations += 1;
    }

    fn rebuild_submap(&mut self) {
        let n = self.keyframes.len();
        let from = n.saturating_sub(self.opts.submap_keyframes);
        let mut chosen: Vec<usize> = (from..n).collect();
        if self.opts.submap_nearby_m > 0.0 && n > 0 {
            let here = self.graph.nodes[n - 1].pose;
            let mut near: Vec<(f64, usize)> = (0..from)
                .map(|i| {
                    let p = self.graph.nodes[i].pose;
                    ((p.x_m - here.x_m).hypot(p.y_m - here.y_m), i)
                })
                .filter(|&(d, _)| d < self.opts.submap_nearby_m)
                .collect();
            near.sort_by(|a, b| a.0.total_cmp(&b.0));
            chosen.extend(
                near.iter()
                    .take(self.opts.submap_keyframes)
                    .map(|&(_, i)| i),
            );
        }
        let points: Vec<ScanPoint> = chosen
            .into_iter()
            .flat_map(|i| {
                let p = self.graph.nodes[i].pose;
                self.keyframes[i]
                    .features
                    .iter()
                    .map(move |f| f.transformed(p))
            })
            .collect();
        self.submap = Target::new(points);
    }

    fn record(&mut self, pose: Pose2, points: &[[f64; 2]], free: &[[f64; 2]]) {
        let k = self.keyframes.len() - 1;
        let narrow = |v: &[[f64; 2]]| v.iter().map(|p| [p[0] as f32, p[1] as f32]).collect();
        self.scans.push(ScanRecord {
            keyframe: k,
            offset: relative(self.graph.nodes[k].pose, pose),
            points: narrow(points),
            free: narrow(free),
        });
    }

    /// Optimises the graph once more when it has loop closures.
    pub fn finish(&mut self) {
        if !self.stats.closures.is_empty() {
            self.optimise();
        }
    }

    /// The newest scan's pose: cheap, for a robot mapping live (the
    /// [`Mapper::trajectory`] recomputes every scan's).
    pub fn pose(&self) -> Pose2 {
        match self.scans.last() {
            Some(s) => compose(self.graph.nodes[s.keyframe].pose, s.offset),
            None => self.last_pose,
        }
    }

    /// Every scan's pose, in the order they were added.
    pub fn trajectory(&self) -> Vec<Pose2> {
        self.scans
            .iter()
            .map(|s| compose(self.graph.nodes[s.keyframe].pose, s.offset))
            .collect()
    }

    /// Translational error of each accepted closure's edge at the current
    /// estimate, metres (how far the graph disagrees with the closures).
    pub fn closure_residuals_m(&self) -> Vec<f64> {
        self.stats
            .closures
            .iter()
            .map(|c| {
                let e = &self.graph.edges[c.edge];
                let now = relative(self.graph.nodes[e.from].pose, self.graph.nodes[e.to].pose);
                let d = relative(e.measurement, now);
                d.x_m.hypot(d.y_m)
            })
            .collect()
    }

    pub fn keyframes(&self) -> usize {
        self.keyframes.len()
    }

    /// Ray-casts every scan at its trajectory pose into `grid`.
    pub fn cast_all(&self, grid: &mut LogOddsGrid) {
        self.cast_scans(grid, self.scans.iter().zip(self.trajectory()));
    }

    /// Ray-casts the latest scan at the current pose into `grid` (a map kept
    /// up to date scan by scan, until a loop closure moves the poses).
    pub fn cast_last(&self, grid: &mut LogOddsGrid) {
        self.cast_scans(grid, self.scans.last().map(|s| (s, self.pose())));
    }

    fn cast_scans<'a>(
        &self,
        grid: &mut LogOddsGrid,
        scans: impl IntoIterator<Item = (&'a ScanRecord, Pose2)>,
    ) {
        let sensor = [
            self.opts.preprocess.mount.x_m,
            self.opts.preprocess.mount.y_m,
        ];
        let widen = |v: &[[f32; 2]], buf: &mut Vec<[f64; 2]>| {
            buf.clear();
            buf.extend(v.iter().map(|p| [f64::from(p[0]), f64::from(p[1])]));
        };
        let (mut hits, mut free): (Vec<[f64; 2]>, Vec<[f64; 2]>) = (Vec::new(), Vec::new());
        for (scan, pose) in scans {
            widen(&scan.points, &mut hits);
            widen(&scan.free, &mut free);
            grid.insert_scan(pose, sensor, &hits, &free);
        }
    }

    /// Ray-casts every scan at its trajectory pose into a log-odds grid.
    pub fn build_map(&self) -> OccupancyGrid {
        let poses = self.trajectory();
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        let to_map = |pose: Pose2, p: [f32; 2]| {
            let (s, c) = pose.theta_rad.sin_cos();
            let (x, y) = (f64::from(p[0]), f64::from(p[1]));
            [pose.x_m + c * x - s * y, pose.y_m + s * x + c * y]
        };
        for (scan, &pose) in self.scans.iter().zip(&poses) {
            let ends = scan.points.iter().chain(&scan.free);
            for &p in ends.chain(std::iter::once(&[0.0, 0.0])) {
                let q = to_map(pose, p);
                lo = [lo[0].min(q[0]), lo[1].min(q[1])];
                hi = [hi[0].max(q[0]), hi[1].max(q[1])];
            }
        }
        let mut grid = LogOddsGrid::covering(lo, hi, &self.opts.occupancy);
        self.cast_scans(&mut grid, self.scans.iter().zip(poses));
        grid.to_grid()
    }
}
