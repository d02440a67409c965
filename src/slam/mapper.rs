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
//!    a verified one is offered to [`Mapper::offer_closure`], which admits it
//!    only once another closure of its cluster agrees with it
//!    ([`super::consistency`]); an admitted one adds an edge, the graph is
//!    optimised (least squares, then dynamic covariance scaling on the loop
//!    edges, which switches off a closure the others contradict), the
//!    submap rebuilt.
//!
//! At the end, [`Mapper::trajectory`] gives every scan's pose (its keyframe's
//! optimised pose composed with the scan's offset from it) and
//! [`Mapper::build_map`] ray-casts every scan into a log-odds grid.

use super::consistency::{self, Hypothesis};
use super::icp::{self, IcpOptions, IcpPrior, Target};
use super::loop_closure::{self, LoopClosureOptions, OldSubmap, Rejection};
use super::occupancy::{LogOddsGrid, OccupancyOptions};
use super::pose_graph::{OptimizeOptions, PoseGraph, RobustEdges, RobustKernel};
use super::preprocess::{PreprocessOptions, ScanPoint, preprocess};
use super::se2::{compose, inverse, relative};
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
    /// Each submap point is moved to the mean of the submap's points within
    /// this distance on the same wall (normals within 25°), its normal to
    /// theirs: the wall as all recent keyframes saw it, where a point
    /// pairs with whichever keyframe's noisy copy of its wall is nearest
    /// and so keeps much of the error the match starts with. 0 turns it
    /// off (the logs' default).
    pub submap_fuse_m: f64,
    /// A match is trusted when this share of points found a wall...
    pub min_inlier_fraction: f64,
    /// ...and it moved the prediction by less than this.
    pub max_correction_m: f64,
    pub max_correction_rad: f64,
    /// ...and it pins the whole pose at least this well
    /// ([`icp::IcpResult::min_pose_constraint`]); 0 turns the test off.
    pub min_pose_constraint: f64,
    /// Weigh the prediction in each match ([`icp::IcpPrior`]): a direction
    /// the scan pins follows the walls, one it does not (along a lone wall)
    /// stays with the prediction. `None`: the walls alone.
    pub match_prior: Option<MatchPrior>,
    /// `None`: no loop closure (scan matching alone).
    pub loop_closure: Option<LoopClosureOptions>,
    /// Standard deviation of a scan-matched edge (odometry and loop alike).
    pub edge_sigma_m: f64,
    pub edge_sigma_rad: f64,
    pub optimize: OptimizeOptions,
    /// After `optimize` converges, optimise again with this kernel on the
    /// loop edges only (the back end's say over closures: DCS switches off
    /// one the rest of the graph contradicts). `None`: `optimize` alone.
    pub switch_kernel: Option<RobustKernel>,
    /// The map built as scans come (`map room` explores on it).
    pub occupancy: OccupancyOptions,
    /// The finished map ([`Mapper::build_map`]).
    pub final_occupancy: OccupancyOptions,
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
            submap_fuse_m: 0.0,
            min_inlier_fraction: 0.3,
            max_correction_m: 1.0,
            max_correction_rad: 0.5,
            min_pose_constraint: 0.0,
            match_prior: None,
            loop_closure: Some(LoopClosureOptions::default()),
            edge_sigma_m: 0.05,
            edge_sigma_rad: 1f64.to_radians(),
            optimize: OptimizeOptions {
                // A wrong closure that passed the test should not bend the map.
                robust_kernel: Some(RobustKernel::Huber { width: 3.0 }),
                max_iterations: 30,
                ..OptimizeOptions::default()
            },
            // Agarwal et al.'s Φ = 1: started from the least-squares
            // optimum, a closure that agrees keeps its χ² under 1 (weight 1).
            switch_kernel: Some(RobustKernel::Dcs { phi: 1.0 }),
            occupancy: OccupancyOptions::default(),
            // `map room` finishes with the counting model; `rover slam`'s
            // maps keep this one, which MIT-CSAIL's free-floor check (loop
            // closed under 930 m²) was measured on: counted, the closed
            // loop's map has 922 m², too near it to tell.
            final_occupancy: OccupancyOptions::default(),
        }
    }
}

/// How much a scan match's pairs and the prediction are trusted
/// ([`MapperOptions::match_prior`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatchPrior {
    /// Standard deviation of one matched point's distance to its line.
    pub point_sigma_m: f64,
    /// Standard deviation of the prediction, per scan.
    pub sigma_m: f64,
    pub sigma_rad: f64,
}

impl MatchPrior {
    /// Wheel odometry as `map room` trusts it (see `modules::mapper`'s
    /// `EXPLORE_PAIR_SIGMA_M`): a pair to 3 cm, the prediction to 1 cm and
    /// 0.01 rad a scan. On the CARMEN logs too (not tuned there): Intel
    /// 0.1141 m → 0.1007 m on its scorable relations, MIT-CSAIL's central
    /// loop still closed (815 m² free floor); a prediction σ of 5 mm to
    /// 5 cm (0.005-0.05 rad), or pairs at 5 cm, gave 0.100-0.105 m and kept
    /// the loop closed.
    pub const WHEEL_ODOMETRY: MatchPrior = MatchPrior {
        point_sigma_m: 0.03,
        sigma_m: 0.01,
        sigma_rad: 0.01,
    };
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
    /// ICP's inlier fraction (NaN for a closure offered from outside).
    pub inlier_fraction: f64,
    /// The back end's weight on it after the last optimisation
    /// ([`MapperOptions::switch_kernel`]): 1 kept, near 0 switched off.
    pub weight: f64,
    /// Index into [`MapperStats::offered`].
    pub offer: usize,
}

/// Why an offered closure was not admitted to the graph.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ClosureRejection {
    /// Keyframes that do not exist, the same one twice, or a non-finite pose.
    Invalid,
    /// It claims more drift than the search window allows for.
    OutsideWindow,
    /// It disagrees with the closures already admitted from its cluster, or
    /// is not in the cluster's largest agreeing set.
    Inconsistent,
    /// Its cluster ended before another closure agreed with it.
    Unconfirmed,
}

/// Where an offered closure stands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ClosureStatus {
    /// Waiting for another closure of its cluster to agree with it.
    Pending,
    /// In the graph as edge `edge` (its weight is in [`Closure::weight`]).
    Accepted {
        edge: usize,
    },
    Rejected(ClosureRejection),
}

/// A closure hypothesis offered to the graph ([`Mapper::offer_closure`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OfferedClosure {
    pub old: usize,
    pub new: usize,
    /// Keyframe `new`'s pose in keyframe `old`'s frame.
    pub measurement: Pose2,
    pub status: ClosureStatus,
}

/// Weight under which an accepted closure counts as switched off.
pub const SWITCHED_OFF_WEIGHT: f64 = 0.5;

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
    /// Every closure offered to the graph, verified by the scan matcher or
    /// from outside, with its fate.
    pub offered: Vec<OfferedClosure>,
    /// Old keyframes' submaps built for the correlative search (each is
    /// reused until an optimisation bends its neighbourhood).
    pub submaps_built: usize,
    /// Of `loop_closure_s`: building old submaps, and verifying (correlative
    /// search + ICP) against them.
    pub submap_s: f64,
    pub verify_s: f64,
}

impl MapperStats {
    /// Offered closures rejected by the agreement test (or still pending).
    pub fn rejected_by_consistency(&self) -> usize {
        self.offered
            .iter()
            .filter(|o| !matches!(o.status, ClosureStatus::Accepted { .. }))
            .count()
    }

    /// Closures in the graph that the back end switched off.
    pub fn switched_off(&self) -> usize {
        self.closures
            .iter()
            .filter(|c| c.weight < SWITCHED_OFF_WEIGHT)
            .count()
    }

    /// Offered closures by rejection reason.
    pub fn rejected_by(&self, why: ClosureRejection) -> usize {
        self.offered
            .iter()
            .filter(|o| o.status == ClosureStatus::Rejected(why))
            .count()
    }
}

/// An old keyframe's submap in its own frame, and the relative poses of
/// the keyframes it was built from (to tell when it has gone stale).
struct CachedSubmap {
    members: Vec<(usize, Pose2)>,
    submap: OldSubmap,
    last_used: u64,
}

/// A cached submap is rebuilt once a member keyframe moved this much
/// relative to the old keyframe (metres, radians).
const STALE_M: f64 = 0.02;
const STALE_RAD: f64 = 0.005;
/// The submap cache's budget: MIT-CSAIL's 40 m fields are ~2.5 MB each
/// (f32 scores, byte levels). Its tries reuse submaps within a few
/// keyframes: 16 MB already gives the same closures as 192 MB did, and a
/// cache that size is also one whose pages were faulted in once (at 192 MB,
/// first touches of new submaps were a third of building them).
const SUBMAP_CACHE_BYTES: usize = 32 << 20;

/// The frame an old keyframe's submap is kept in: at the keyframe, but
/// turned as the map is. The correlative search's window and grid are then
/// the map's (as when submaps were built in the map frame, so the same
/// closures are found), and the submap stays valid while an optimisation
/// only shifts its neighbourhood; a turn of the keyframe makes it stale.
fn submap_frame(old: Pose2) -> Pose2 {
    Pose2 {
        x_m: old.x_m,
        y_m: old.y_m,
        theta_rad: 0.0,
    }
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

/// A live map's runs of scans, each cast once into a grid of its own
/// ([`Mapper::cast_chunked`]), after Cartographer's submaps (Hess et al.
/// 2016): a loop closure that moves a run rigidly costs resampling its
/// cells, not recasting its rays. The log-odds clamp then applies per run
/// and per cell added, not per ray, so the map is not bit-identical to
/// [`Mapper::cast_all`]'s.
#[derive(Debug, Clone)]
pub struct CastChunks {
    chunk_scans: usize,
    tolerance_m: f64,
    chunks: Vec<CastChunk>,
}

impl CastChunks {
    /// Runs of at least `chunk_scans` scans (to the end of a keyframe); a
    /// run is cast again once the graph has moved one of its keyframes
    /// against its first by more than `tolerance_m` anywhere in it.
    pub fn new(chunk_scans: usize, tolerance_m: f64) -> CastChunks {
        CastChunks {
            chunk_scans: chunk_scans.max(1),
            tolerance_m,
            chunks: Vec::new(),
        }
    }
}

#[derive(Debug, Clone)]
struct CastChunk {
    scans: std::ops::Range<usize>,
    first_keyframe: usize,
    /// Its keyframes' poses when it was cast, from `first_keyframe` on.
    cast_poses: Vec<Pose2>,
    /// The box it saw then (map frame), as corners.
    corners: [[f64; 2]; 4],
    /// `None` when it lay off the map.
    grid: Option<LogOddsGrid>,
}

/// Normals within this of each other are one wall ([`fuse_copies`]): 25°.
const SAME_WALL_COS: f64 = 0.9;

/// Each point at the mean of the points within `radius_m` on its wall, with
/// their mean normal ([`MapperOptions::submap_fuse_m`]).
fn fuse_copies(points: &[ScanPoint], radius_m: f64) -> Vec<ScanPoint> {
    let cell = |x: f64| (x / radius_m).floor() as i64;
    // Points sorted by cell, column-major: a cell's 3 × 3 neighbourhood is
    // then 3 runs, visited in the order a per-cell lookup would (column,
    // row, index), so the sums come out the same.
    let mut order: Vec<(i64, i64, usize)> = points
        .iter()
        .enumerate()
        .map(|(i, p)| (cell(p.x_m), cell(p.y_m), i))
        .collect();
    order.sort_unstable();
    let keys: Vec<(i64, i64)> = order.iter().map(|&(x, y, _)| (x, y)).collect();
    let column = |f: fn(&ScanPoint) -> f64| -> Vec<f64> {
        order.iter().map(|&(_, _, i)| f(&points[i])).collect()
    };
    let (xs, ys) = (column(|p| p.x_m), column(|p| p.y_m));
    let (nxs, nys) = (column(|p| p.nx), column(|p| p.ny));
    // Squared distances decide, but within rounding of the radius `hypot`
    // does (as the definition has it).
    let r2 = radius_m * radius_m;
    let (sure_in, sure_out) = (r2 * (1.0 - 1e-9), r2 * (1.0 + 1e-9));
    let fuse = |p: &ScanPoint| {
        let (cx, cy) = (cell(p.x_m), cell(p.y_m));
        let sum = |exact: bool| {
            let (mut sx, mut sy, mut nx, mut ny, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0);
            let mut unsure = false;
            for x in cx - 1..=cx + 1 {
                let from = keys.partition_point(|&k| k < (x, cy - 1));
                let to = from + keys[from..].partition_point(|&k| k <= (x, cy + 1));
                for j in from..to {
                    let (dx, dy) = (xs[j] - p.x_m, ys[j] - p.y_m);
                    let d2 = dx * dx + dy * dy;
                    let same = p.nx * nxs[j] + p.ny * nys[j] > SAME_WALL_COS;
                    let near = if exact && d2 >= sure_in && d2 <= sure_out {
                        dx.hypot(dy) <= radius_m
                    } else {
                        d2 < sure_in
                    };
                    unsure |= same & (d2 >= sure_in) & (d2 <= sure_out);
                    // Without branches: 0 × a point adds nothing.
                    let k = f64::from(u8::from(near & same));
                    (sx, sy, nx, ny, n) = (
                        sx + k * xs[j],
                        sy + k * ys[j],
                        nx + k * nxs[j],
                        ny + k * nys[j],
                        n + k,
                    );
                }
            }
            (sx, sy, nx, ny, n, unsure)
        };
        let mut s = sum(false);
        if s.5 {
            s = sum(true);
        }
        let (sx, sy, nx, ny, n, _) = s;
        // `p` itself is always among them.
        let len = nx.hypot(ny);
        ScanPoint {
            x_m: sx / n,
            y_m: sy / n,
            nx: nx / len,
            ny: ny / len,
            weight: p.weight,
        }
    };
    // Halves on as many threads as there are cores: each point's mean is
    // its own, so the result is the same.
    let threads = crate::cores::threads();
    let share = points.len().div_ceil(threads).max(1);
    let Some(&blank) = points.first() else {
        return Vec::new();
    };
    let mut out = vec![blank; points.len()];
    crate::cores::each_on_a_thread(
        out.chunks_mut(share).zip(points.chunks(share)),
        |(dst, src)| dst.iter_mut().zip(src).for_each(|(d, p)| *d = fuse(p)),
    );
    out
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
    /// The motion since the scan whose odometry reading is still the
    /// latest, while readings repeat ([`Mapper::add_scan`]'s step 2).
    stale_motion: Option<Pose2>,
    velocity: Pose2,
    path_m: f64,
    since_closure: usize,
    /// Old keyframes' submaps built for closure checks, in their frames.
    old_submaps: HashMap<usize, CachedSubmap>,
    /// Arrays of dropped submaps, for the next ones.
    field_buffers: loop_closure::FieldBuffers,
    submap_clock: u64,
    /// Offers (indices into `stats.offered`) of the current closure cluster.
    cluster: Vec<usize>,
    pub stats: MapperStats,
    uncorrected: Option<UncorrectedCache>,
}

/// Searches of one version of the graph ([`Mapper::search_uncorrected`]).
struct UncorrectedCache {
    version: (usize, usize),
    paths: loop_closure::UncorrectedPaths,
    from: HashMap<usize, Vec<f64>>,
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
            stale_motion: None,
            velocity: Pose2::default(),
            path_m: 0.0,
            since_closure: usize::MAX,
            old_submaps: HashMap::new(),
            field_buffers: loop_closure::FieldBuffers::default(),
            submap_clock: 0,
            cluster: Vec::new(),
            stats: MapperStats::default(),
            uncorrected: None,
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
        // A reading that repeats the last one bit for bit may be stale:
        // MIT-CSAIL's odometry stands still for 4 scans of a spin and then
        // jumps by the whole 85°. The jump is then composed on the pose of
        // the scan that last had a new reading, not on the latest one, so
        // a spin the scans already followed is not counted twice.
        let (delta, stale) = match (self.opts.prior, odom, self.last_odom) {
            (MotionPrior::Odometry, Some(now), Some(before)) => {
                (relative(before, now), now == before)
            }
            (MotionPrior::ConstantVelocity, _, _) => (self.velocity, false),
            _ => (Pose2::default(), false),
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
        let predicted = match self.stale_motion {
            Some(m) if !stale => compose(compose(self.last_pose, inverse(m)), delta),
            _ => compose(self.last_pose, delta),
        };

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
        self.stale_motion = stale.then(|| match self.stale_motion {
            Some(m) => compose(m, self.velocity),
            None => self.velocity,
        });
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
        let prior = self.opts.match_prior.map(|m| {
            let pair = m.point_sigma_m.powi(2);
            IcpPrior {
                pose: predicted,
                information: [
                    pair / m.sigma_m.powi(2),
                    pair / m.sigma_m.powi(2),
                    pair / m.sigma_rad.powi(2),
                ],
            }
        });
        let coarse_opts = IcpOptions {
            prior,
            ..self.opts.icp
        };
        let coarse = icp::align(features, &self.submap, predicted, &coarse_opts)?;
        let fine_opts = IcpOptions {
            max_correspondence_m: self.opts.fine_correspondence_m,
            ..coarse_opts
        };
        let fine = icp::align(features, &self.submap, coarse.pose, &fine_opts)?;
        let pose = fine.pose;
        let d = relative(predicted, pose);
        (fine.inlier_fraction >= self.opts.min_inlier_fraction
            && fine.min_pose_constraint >= self.opts.min_pose_constraint
            && d.x_m.hypot(d.y_m) <= self.opts.max_correction_m
            && d.theta_rad.abs() <= self.opts.max_correction_rad)
            .then_some(pose)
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
        // While the cluster's closures wait for agreement they are not in
        // the graph, so its estimate still carries the drift they found: the
        // search looks where the newest of them says the robot is (what an
        // admitted closure would do through the optimiser, as the closures
        // that follow an admitted one are searched for), and a closure found
        // there is judged by the agreement test all the same.
        let mut searched = poses.clone();
        if let Some(t) = self.pending_correction() {
            searched[k] = compose(t, poses[k]);
        }
        let found = loop_closure::candidates(&searched, &self.travelled_m, k, lc);
        if found.is_empty() {
            self.stats.loop_closure_s += started.elapsed().as_secs_f64();
            return;
        }
        // Kept apart from the cache: the loop below changes the graph.
        let uncorrected = self.search_uncorrected([k]).from[&k].clone();
        let mut changed = false;
        for j in found {
            report.closures_tried += 1;
            self.stats.closures_tried += 1;
            let t = std::time::Instant::now();
            self.old_submap(j, k, &poses, lc);
            self.stats.submap_s += t.elapsed().as_secs_f64();
            let old = &self.old_submaps[&j].submap;
            let window = lc.widened(uncorrected[j]);
            // The search runs in the submap's frame (see `submap_frame`).
            let frame = submap_frame(poses[j]);
            let guess = relative(frame, searched[k]);
            let t = std::time::Instant::now();
            let verified = loop_closure::verify(&self.keyframes[k].features, guess, old, &window);
            self.stats.verify_s += t.elapsed().as_secs_f64();
            match verified {
                Ok(v) => {
                    let measurement = relative(poses[j], compose(frame, v.pose));
                    let (id, graph_changed) =
                        self.offer_relative(j, k, measurement, v.icp.inlier_fraction, false);
                    changed |= graph_changed;
                    if graph_changed {
                        report.closures_accepted += 1;
                    }
                    // A closure waiting for agreement also starts the cooldown.
                    if self.stats.offered[id].status
                        != ClosureStatus::Rejected(ClosureRejection::OutsideWindow)
                    {
                        self.since_closure = 0;
                    }
                    break;
                }
                Err(why) => match self.stats.rejections.iter_mut().find(|(r, _)| *r == why) {
                    Some((_, n)) => *n += 1,
                    None => self.stats.rejections.push((why, 1)),
                },
            }
        }
        if changed {
            // The current scan is this keyframe: continue from its new pose.
            self.last_pose = self.graph.nodes[k].pose;
        }
        self.stats.loop_closure_s += started.elapsed().as_secs_f64();
    }

    /// Makes sure `old_submaps[j]` is keyframe `j`'s submap (its neighbours'
    /// points in its frame): kept while its neighbourhood is not bent.
    fn old_submap(&mut self, j: usize, k: usize, poses: &[Pose2], lc: &LoopClosureOptions) {
        self.submap_clock += 1;
        // Keyframes around the old one, but none less than half the
        // closure's path length behind the new one.
        let lo = j.saturating_sub(lc.submap_half_width);
        let hi = (j + lc.submap_half_width).min(k);
        let members: Vec<(usize, Pose2)> = (lo..=hi)
            .filter(|&i| self.travelled_m[i] - self.travelled_m[j] <= 0.5 * lc.min_travel_m)
            .map(|i| (i, relative(submap_frame(poses[j]), poses[i])))
            .collect();
        let fresh = self.old_submaps.get(&j).is_some_and(|c| {
            c.members.len() == members.len()
                && c.members.iter().zip(&members).all(|(a, b)| {
                    let d = relative(a.1, b.1);
                    a.0 == b.0 && d.x_m.hypot(d.y_m) <= STALE_M && d.theta_rad.abs() <= STALE_RAD
                })
        });
        if !fresh {
            let points: Vec<ScanPoint> = members
                .iter()
                .flat_map(|&(i, p)| {
                    self.keyframes[i]
                        .features
                        .iter()
                        .map(move |f| f.transformed(p))
                })
                .collect();
            let submap = OldSubmap::reusing(points, lc, &mut self.field_buffers);
            self.stats.submaps_built += 1;
            let stale = self.old_submaps.insert(
                j,
                CachedSubmap {
                    members,
                    submap,
                    last_used: 0,
                },
            );
            if let Some(stale) = stale {
                stale.submap.recycle(&mut self.field_buffers);
            }
            self.evict_submaps(j);
        }
        let clock = self.submap_clock;
        if let Some(cached) = self.old_submaps.get_mut(&j) {
            cached.last_used = clock;
        }
    }

    /// Drops the least recently used submaps (never `keep`) over the budget.
    fn evict_submaps(&mut self, keep: usize) {
        let mut total: usize = self.old_submaps.values().map(|c| c.submap.bytes()).sum();
        while total > SUBMAP_CACHE_BYTES {
            let Some((&oldest, _)) = self
                .old_submaps
                .iter()
                .filter(|(j, _)| **j != keep)
                .min_by_key(|(_, c)| c.last_used)
            else {
                break;
            };
            if let Some(c) = self.old_submaps.remove(&oldest) {
                total -= c.submap.bytes();
                c.submap.recycle(&mut self.field_buffers);
            }
        }
    }

    /// Offers a loop closure: keyframe `new` is at `measurement` in keyframe
    /// `old`'s frame. This is where the scan matcher's verified closures go
    /// too, so a closure from elsewhere (place recognition) passes the same
    /// tests: the drift the search window allows, then agreement with the
    /// other closures of its cluster ([`super::consistency`]). Admitted
    /// closures are optimised into the graph at once. Returns the offer's
    /// index in [`MapperStats::offered`], where its fate is kept.
    pub fn offer_closure(&mut self, old: usize, new: usize, measurement: Pose2) -> usize {
        let started = std::time::Instant::now();
        let poses_before = self.graph.nodes.len();
        let (id, changed) = self.offer_relative(old, new, measurement, f64::NAN, true);
        if changed && poses_before > 0 {
            self.last_pose = self.pose();
        }
        self.stats.loop_closure_s += started.elapsed().as_secs_f64();
        id
    }

    /// [`loop_closure::uncorrected_path_m`] from each of `ends` in the graph
    /// as it is, kept in `self.uncorrected` (read it there): edges and
    /// keyframes are only ever added, so their counts say when the graph
    /// (and every search on it) is stale.
    fn search_uncorrected(&mut self, ends: impl IntoIterator<Item = usize>) -> &UncorrectedCache {
        let version = (self.graph.edges.len(), self.drift_path_m.len());
        if self
            .uncorrected
            .as_ref()
            .is_none_or(|u| u.version != version)
        {
            let edges: Vec<(usize, usize)> =
                self.graph.edges.iter().map(|e| (e.from, e.to)).collect();
            self.uncorrected = Some(UncorrectedCache {
                version,
                paths: loop_closure::UncorrectedPaths::new(&edges, &self.drift_path_m),
                from: HashMap::new(),
            });
        }
        let cache = self.uncorrected.as_mut().expect("just built");
        for end in ends {
            let paths = &cache.paths;
            cache.from.entry(end).or_insert_with(|| paths.from(end));
        }
        cache
    }

    fn offer_relative(
        &mut self,
        old: usize,
        new: usize,
        measurement: Pose2,
        inlier_fraction: f64,
        from_outside: bool,
    ) -> (usize, bool) {
        let lc = self.opts.loop_closure.unwrap_or_default();
        let id = self.stats.offered.len();
        self.stats.offered.push(OfferedClosure {
            old,
            new,
            measurement,
            status: ClosureStatus::Pending,
        });
        let n = self.keyframes.len();
        let finite = [measurement.x_m, measurement.y_m, measurement.theta_rad]
            .iter()
            .all(|v| v.is_finite());
        if old >= new || new >= n || !finite {
            return self.reject(id, ClosureRejection::Invalid);
        }
        // The drift it claims, against what the search would look for.
        let here = self.graph.nodes[new].pose;
        let claimed = compose(self.graph.nodes[old].pose, measurement);
        let d = relative(here, claimed);
        let path_m = self.search_uncorrected([new]).from[&new][old];
        let window = lc.widened(path_m);
        // The square window's corner, plus what ICP may add after it.
        let reach_m = window.window_m * std::f64::consts::SQRT_2 + 3.0 * window.window_step_m;
        let reach_rad = window.window_rad + 3.0 * window.window_step_rad;
        if from_outside && (d.x_m.hypot(d.y_m) > reach_m || d.theta_rad.abs() > reach_rad) {
            return self.reject(id, ClosureRejection::OutsideWindow);
        }

        // A cluster ends when no closure came for `cluster_keyframes`.
        if let Some(&last) = self.cluster.last() {
            if new > self.stats.offered[last].new + lc.cluster_keyframes {
                self.end_cluster();
            }
        }
        let poses: Vec<Pose2> = self.graph.nodes.iter().map(|n| n.pose).collect();
        let hyp = |o: &OfferedClosure| Hypothesis {
            old: o.old,
            new: o.new,
            measurement: o.measurement,
        };
        let this = hyp(&self.stats.offered[id]);
        // Drift grows along the path no admitted closure shortcuts, from
        // each end of the closures to be compared.
        let ends: Vec<usize> = (self.cluster.iter().copied().chain([id]))
            .flat_map(|c| [self.stats.offered[c].old, self.stats.offered[c].new])
            .collect();
        self.search_uncorrected(ends);
        let from = &self.uncorrected.as_ref().expect("just searched").from;
        let path = |i: usize, j: usize| {
            from.get(&i)
                .and_then(|d| d.get(j))
                .copied()
                .unwrap_or(f64::INFINITY)
        };
        let admitted: Vec<usize> = self
            .cluster
            .iter()
            .copied()
            .filter(|&c| matches!(self.stats.offered[c].status, ClosureStatus::Accepted { .. }))
            .collect();
        let mut to_admit = Vec::new();
        if !admitted.is_empty() {
            // A confirmed cluster: agree with every closure admitted from it,
            // and with the graph they bent, at the new keyframe.
            let agrees = admitted.iter().all(|&c| {
                consistency::agree(&this, &hyp(&self.stats.offered[c]), &poses, &path, &lc)
            }) && consistency::shift_chi2(&this, &poses, path_m, &lc) <= lc.shift_chi2;
            if !agrees {
                return self.reject(id, ClosureRejection::Inconsistent);
            }
            self.cluster.push(id);
            to_admit.push(id);
        } else {
            // Each of a new cluster too: pairs along a look-alike agree with
            // each other (plant seed 5 took a pair 3.3 m off along an aisle,
            // 0.08 m into its drift).
            if consistency::shift_chi2(&this, &poses, path_m, &lc) > lc.shift_chi2 {
                return self.reject(id, ClosureRejection::Inconsistent);
            }
            self.cluster.push(id);
            let pending: Vec<usize> = self
                .cluster
                .iter()
                .copied()
                .filter(|&c| self.stats.offered[c].status == ClosureStatus::Pending)
                .collect();
            if pending.len() >= lc.min_cluster_size.max(1) {
                let set: Vec<Hypothesis> = pending
                    .iter()
                    .map(|&c| hyp(&self.stats.offered[c]))
                    .collect();
                let best = consistency::largest_consistent_set(&set, &poses, &path, &lc);
                if best.len() >= lc.min_cluster_size.max(1) {
                    for (i, &c) in pending.iter().enumerate() {
                        if best.contains(&i) {
                            to_admit.push(c);
                        } else {
                            self.stats.offered[c].status =
                                ClosureStatus::Rejected(ClosureRejection::Inconsistent);
                        }
                    }
                }
            }
        }
        if to_admit.is_empty() {
            return (id, false);
        }
        for c in to_admit {
            let o = self.stats.offered[c];
            let edge = self.graph.edges.len();
            self.graph
                .add_edge(o.old, o.new, o.measurement, self.information());
            let estimate = compose(self.graph.nodes[o.old].pose, o.measurement);
            let now = self.graph.nodes[o.new].pose;
            self.stats.offered[c].status = ClosureStatus::Accepted { edge };
            self.stats.closures.push(Closure {
                old: o.old,
                new: o.new,
                edge,
                correction_m: (estimate.x_m - now.x_m).hypot(estimate.y_m - now.y_m),
                inlier_fraction: if c == id { inlier_fraction } else { f64::NAN },
                weight: 1.0,
                offer: c,
            });
        }
        self.optimise();
        (id, true)
    }

    /// The map-frame correction the newest closure of the current cluster
    /// claims while none of the cluster is admitted (`None` once one is,
    /// since the graph carries it then). It guides the search until the
    /// next closure is offered, even past `cluster_keyframes`: stopping it
    /// there left MIT-CSAIL's central loop open (987 m² of free floor
    /// against 834 m²), as the closures that confirm the loop come 35
    /// keyframes after the first two.
    fn pending_correction(&self) -> Option<Pose2> {
        let offered = &self.stats.offered;
        if self
            .cluster
            .iter()
            .any(|&c| matches!(offered[c].status, ClosureStatus::Accepted { .. }))
        {
            return None;
        }
        let o = self
            .cluster
            .iter()
            .rev()
            .map(|&c| offered[c])
            .find(|o| o.status == ClosureStatus::Pending)?;
        let (old, new) = (self.graph.nodes[o.old].pose, self.graph.nodes[o.new].pose);
        Some(compose(compose(old, o.measurement), inverse(new)))
    }

    fn reject(&mut self, id: usize, why: ClosureRejection) -> (usize, bool) {
        self.stats.offered[id].status = ClosureStatus::Rejected(why);
        (id, false)
    }

    /// Closes the current cluster: what never found agreement is rejected.
    fn end_cluster(&mut self) {
        for &c in &self.cluster {
            if self.stats.offered[c].status == ClosureStatus::Pending {
                self.stats.offered[c].status =
                    ClosureStatus::Rejected(ClosureRejection::Unconfirmed);
            }
        }
        self.cluster.clear();
    }

    fn optimise(&mut self) {
        let t = std::time::Instant::now();
        if let Some(kernel) = self.opts.switch_kernel {
            let switch = self.switch_options(kernel);
            self.graph
                .optimize_passes(&[self.opts.optimize.clone(), switch.clone()]);
            for c in &mut self.stats.closures {
                c.weight = self.graph.edge_weight(c.edge, &switch).unwrap_or(0.0);
            }
        } else {
            self.graph.optimize(&self.opts.optimize);
        }
        self.stats.optimise_s += t.elapsed().as_secs_f64();
        self.stats.optimisations += 1;
    }

    fn switch_options(&self, kernel: RobustKernel) -> OptimizeOptions {
        OptimizeOptions {
            robust_kernel: Some(kernel),
            robust_edges: RobustEdges::LoopsOnly,
            ..self.opts.optimize.clone()
        }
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
        let points = if self.opts.submap_fuse_m > 0.0 {
            fuse_copies(&points, self.opts.submap_fuse_m)
        } else {
            points
        };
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

    /// Ends the closure cluster (its unconfirmed closures are rejected) and
    /// optimises the graph once more when it has loop closures.
    pub fn finish(&mut self) {
        self.end_cluster();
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

    /// For each keyframe, the index (in the order added) of the scan it was
    /// made from: a closure between keyframes is one between these scans.
    pub fn keyframe_scans(&self) -> Vec<usize> {
        let mut first = vec![usize::MAX; self.keyframes.len()];
        for (i, s) in self.scans.iter().enumerate().rev() {
            first[s.keyframe] = i;
        }
        first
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

    /// Ray-casts every scan at its trajectory pose into `grid`, as
    /// [`Self::cast_all`] does, but through `chunks`: runs of scans cast
    /// once each into a small grid of their own and added in at their first
    /// keyframe's current pose, cast again only when the graph has bent the
    /// run itself (see [`CastChunks`]). `grid` must be the same each call
    /// (size and lattice), as the chunks are cut from it.
    pub fn cast_chunked(&self, chunks: &mut CastChunks, grid: &mut LogOddsGrid) {
        let kf_pose = |k: usize| self.graph.nodes[k].pose;
        // Close runs of at least `chunk_scans` scans that end where a
        // keyframe does (its scans are all in once a newer one exists).
        let mut start = chunks.chunks.last().map_or(0, |c| c.scans.end);
        while start + chunks.chunk_scans < self.scans.len() {
            let mut end = start + chunks.chunk_scans;
            while end < self.scans.len() && self.scans[end].keyframe == self.scans[end - 1].keyframe
            {
                end += 1;
            }
            if end == self.scans.len() {
                break;
            }
            chunks.chunks.push(CastChunk {
                scans: start..end,
                first_keyframe: self.scans[start].keyframe,
                cast_poses: Vec::new(),
                corners: [[0.0; 2]; 4],
                grid: None,
            });
            start = end;
        }
        for chunk in &mut chunks.chunks {
            let anchor = chunk.first_keyframe;
            // The run moved as its first keyframe did...
            let moved = chunk
                .cast_poses
                .first()
                .map(|&then| compose(kf_pose(anchor), inverse(then)));
            // ...and each keyframe's own move differs from that by this
            // much, at worst at a corner of what the run saw.
            let bent_m = moved.map_or(f64::INFINITY, |moved| {
                let back = inverse(moved);
                let mut worst: f64 = 0.0;
                for (i, &then) in chunk.cast_poses.iter().enumerate() {
                    let own = compose(kf_pose(anchor + i), inverse(then));
                    let e = compose(back, own);
                    let (s, c) = e.theta_rad.sin_cos();
                    for p in chunk.corners {
                        let q = [e.x_m + c * p[0] - s * p[1], e.y_m + s * p[0] + c * p[1]];
                        worst = worst.max((q[0] - p[0]).hypot(q[1] - p[1]));
                    }
                }
                worst
            });
            match moved {
                Some(moved) if bent_m <= chunks.tolerance_m => {
                    if let Some(part) = &chunk.grid {
                        grid.add_moved(part, moved);
                    }
                }
                _ => {
                    self.cast_chunk(chunk, grid);
                    if let Some(part) = &chunk.grid {
                        grid.add_moved(part, Pose2::default());
                    }
                }
            }
        }
        let tail = chunks.chunks.last().map_or(0, |c| c.scans.end);
        let scans = &self.scans[tail..];
        let poses = scans.iter().map(|s| compose(kf_pose(s.keyframe), s.offset));
        self.cast_scans(grid, scans.iter().zip(poses));
    }

    /// Casts `chunk`'s scans at their current poses into a window of `like`.
    fn cast_chunk(&self, chunk: &mut CastChunk, like: &LogOddsGrid) {
        let scans = &self.scans[chunk.scans.clone()];
        let last_keyframe = scans.last().map_or(chunk.first_keyframe, |s| s.keyframe);
        chunk.cast_poses = (chunk.first_keyframe..=last_keyframe)
            .map(|k| self.graph.nodes[k].pose)
            .collect();
        let poses: Vec<Pose2> = scans
            .iter()
            .map(|s| compose(self.graph.nodes[s.keyframe].pose, s.offset))
            .collect();
        let (lo, hi) = self.extent(scans.iter().zip(&poses));
        chunk.corners = [lo, [hi[0], lo[1]], [lo[0], hi[1]], hi];
        chunk.grid = like.window(lo, hi).map(|mut part| {
            self.cast_scans(&mut part, scans.iter().zip(poses.iter().copied()));
            part
        });
    }

    /// The box round the scans' sensor positions and beam ends, map frame.
    fn extent<'a>(
        &self,
        scans: impl IntoIterator<Item = (&'a ScanRecord, &'a Pose2)>,
    ) -> ([f64; 2], [f64; 2]) {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        let to_map = |pose: &Pose2, p: [f32; 2]| {
            let (s, c) = pose.theta_rad.sin_cos();
            let (x, y) = (f64::from(p[0]), f64::from(p[1]));
            [pose.x_m + c * x - s * y, pose.y_m + s * x + c * y]
        };
        for (scan, pose) in scans {
            let ends = scan.points.iter().chain(&scan.free);
            for &p in ends.chain(std::iter::once(&[0.0, 0.0])) {
                let q = to_map(pose, p);
                lo = [lo[0].min(q[0]), lo[1].min(q[1])];
                hi = [hi[0].max(q[0]), hi[1].max(q[1])];
            }
        }
        (lo, hi)
    }

    /// Ray-casts every scan at its trajectory pose into a log-odds grid
    /// with the finished map's model ([`MapperOptions::final_occupancy`]).
    pub fn build_map(&self) -> OccupancyGrid {
        let poses = self.trajectory();
        let (lo, hi) = self.extent(self.scans.iter().zip(&poses));
        let mut grid = LogOddsGrid::covering(lo, hi, &self.opts.final_occupancy);
        self.cast_scans(&mut grid, self.scans.iter().zip(poses));
        grid.to_grid()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng, rngs::StdRng};

    fn point(x_m: f64, y_m: f64, nx: f64, ny: f64) -> ScanPoint {
        ScanPoint {
            x_m,
            y_m,
            nx,
            ny,
            weight: 1.0,
        }
    }

    /// The definition: every point within the radius on the same wall.
    fn fuse_by_brute_force(points: &[ScanPoint], radius_m: f64) -> Vec<ScanPoint> {
        points
            .iter()
            .map(|p| {
                let same: Vec<&ScanPoint> = points
                    .iter()
                    .filter(|q| {
                        (q.x_m - p.x_m).hypot(q.y_m - p.y_m) <= radius_m
                            && p.nx * q.nx + p.ny * q.ny > SAME_WALL_COS
                    })
                    .collect();
                let n = same.len() as f64;
                let (nx, ny) = same
                    .iter()
                    .fold((0.0, 0.0), |a, q| (a.0 + q.nx, a.1 + q.ny));
                let len = nx.hypot(ny);
                point(
                    same.iter().map(|q| q.x_m).sum::<f64>() / n,
                    same.iter().map(|q| q.y_m).sum::<f64>() / n,
                    nx / len,
                    ny / len,
                )
            })
            .collect()
    }

    #[test]
    fn two_copies_of_a_wall_meet_in_the_middle_and_the_corner_stays_apart() {
        // A wall along x seen twice, 2 cm apart; a wall along y at its end.
        let mut points = Vec::new();
        for i in 0..20 {
            let x = 0.05 * f64::from(i);
            points.push(point(x, 0.0, 0.0, 1.0));
            points.push(point(x, 0.02, 0.0, 1.0));
        }
        points.push(point(1.0, 0.03, -1.0, 0.0));
        // Within 6 cm: its neighbours along both copies, both sides alike.
        let fused = fuse_copies(&points, 0.06);
        for f in &fused[2..38] {
            assert!((f.y_m - 0.01).abs() < 1e-12, "{f:?}");
            assert!((f.ny - 1.0).abs() < 1e-12, "{f:?}");
        }
        // The corner's point has only itself on its wall.
        assert_eq!(fused[40], points[40]);
    }

    #[test]
    fn fusing_by_cells_gives_what_the_definition_gives() {
        let mut rng = StdRng::seed_from_u64(17);
        let points: Vec<ScanPoint> = (0..600)
            .map(|_| {
                let a: f64 = rng.random_range(-3.2..3.2);
                point(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    a.cos(),
                    a.sin(),
                )
            })
            .collect();
        let fused = fuse_copies(&points, 0.1);
        let expected = fuse_by_brute_force(&points, 0.1);
        for (f, e) in fused.iter().zip(&expected) {
            assert!((f.x_m - e.x_m).abs() < 1e-12 && (f.y_m - e.y_m).abs() < 1e-12);
            assert!((f.nx - e.nx).abs() < 1e-12 && (f.ny - e.ny).abs() < 1e-12);
        }
    }
}
