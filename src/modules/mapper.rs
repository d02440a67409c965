//! The `mapper` slot: SLAM during `map room`, one scan at a time, with a
//! map to explore on while it runs, finishing with the map it built.
//!
//! - `icp-graph` (the seed's, DESIGN.md §3.4): [`crate::slam::mapper::Mapper`],
//!   point-to-line ICP to a submap of recent keyframes, a keyframe pose
//!   graph with loop closures, log-odds occupancy. Its exploring settings
//!   are below; a recorded log (`rover slam`) uses the mapper's own.

use super::MapperKind;
use crate::map::OccupancyGrid;
use crate::robot::{LaserScan, Pose2};
use crate::slam::icp::IcpOptions;
use crate::slam::loop_closure::Rejection;
use crate::slam::mapper::{
    CastChunks, Mapper as IcpGraphMapper, MapperOptions, MatchPrior, SWITCHED_OFF_WEIGHT,
};
use crate::slam::occupancy::{LogOddsGrid, OccupancyOptions};
use crate::slam::preprocess::PreprocessOptions;

/// Keyframe and submap settings while exploring. Not in the seed.
const EXPLORE_KEYFRAME_ANGLE_RAD: f64 = 0.5;
const EXPLORE_SUBMAP_KEYFRAMES: usize = 20;
const EXPLORE_SUBMAP_NEARBY_M: f64 = 2.0;
/// Submap points are averaged over this much of their wall
/// ([`MapperOptions::submap_fuse_m`]): two 5 cm feature spacings. With the
/// kernel alone a match kept ~35 % of the heading error it started with
/// (each point pairs with the nearest keyframe's noisy copy of its wall);
/// fused, ~20 %. Survey seeds 1-8, mean max pose error with the kernel
/// alone → with both: plant 0.30 → 0.26 m, seed room 0.52 → 0.22 m
/// (ARCHITECTURE.md, `map room`). Not in the seed.
const EXPLORE_SUBMAP_FUSE_M: f64 = 0.1;
const EXPLORE_MAX_CORRECTION_M: f64 = 0.25;
const EXPLORE_MAX_CORRECTION_RAD: f64 = 0.2;
/// The odometry prediction inside each scan match ([`MatchPrior::WHEEL_ODOMETRY`]): a
/// pair's distance to its wall is trusted to 3 cm, the prediction to 1 cm
/// and 0.01 rad a scan (0.1 s; slip is 2 % of ≤ 5.5 cm a scan, slack a few
/// mm at a reversal). Over seeds 1-5 of the seed room (tuned there; 5 mm
/// and 0.005 rad did as well on average, worse on seed 2) the mean max pose
/// error went from 1.03 m to 0.44 m. Not in the seed.
///
/// The pair σ is also the scale of the matcher's Cauchy kernel
/// ([`IcpOptions::robust_scale_m`]). The plant's 3-6° heading drift
/// (issue 17) was the least-squares match: points on a wall the submap did
/// not hold yet (through a door, round a pallet), paired with the nearest
/// mapped wall inside the 0.5 m coarse gate, turned the fit by up to 1.2° a
/// scan, and the fine 0.2 m pass started from there and stayed; keyframes
/// locked it in. Matched from the true pose against the previous 20
/// keyframes at their true poses (plant, seed 1, 2000 scans), the heading
/// was 0.39° rms off with 166 scans over 0.5° least squares, 0.08° and none
/// with the kernel. Loop closures, the prior's σ (0.003-0.03 rad or none),
/// the submap's size and keyframe angle did not change the drift (a replay
/// of the recorded run with each). Measured with the survey in both worlds,
/// seeds 1-8 (`scripts/map_room_table.sh`): ARCHITECTURE.md, `map room`.
const EXPLORE_PAIR_SIGMA_M: f64 = MatchPrior::WHEEL_ODOMETRY.point_sigma_m;
/// After a loop closure the live map is recast from every scan at most
/// once in this many scans (10 a second); in between, new scans go into
/// the map as it stood. Exploring needs the map near the robot; when each
/// recast cast every scan's rays, recasting after each of the ~70 closures
/// of a survey took half its wall time (`perf`, seed room, seed 71).
const EXPLORE_RECAST_EVERY_SCANS: usize = 150;
/// A recast goes through [`CastChunks`]: runs of this many scans (5 s,
/// ≤ 1.5 m of driving, so a run's grid stays small) cast once, then moved
/// whole with their first keyframe, and cast again only when the graph bent
/// one by more than a quarter cell (5 cm cells). Casting every scan at each
/// recast had been 54 % of a plant survey's run time, this 11 % (`perf
/// record` of `rover exec missions/survey.mis --sim maps/plant.world.yaml
/// --seed 1`; ray casting in all, the saved map and scan-by-scan included).
const EXPLORE_CHUNK_SCANS: usize = 50;
const EXPLORE_CHUNK_TOLERANCE_M: f64 = 0.0125;
/// Readings mapped while exploring, metres: the seed drops readings past
/// the reliable 3.5 m. Those from here up to the profile's `match_range_m`
/// can still be matched, weighed down ([`MapperStart::beyond_reliable_weight`],
/// 0 for the seed's URG): in the seed room's open middle a wall 3.5–4 m off
/// is all that pins the heading, which otherwise follows the wheels' slip
/// by 2–3° a metre.
const EXPLORE_MAX_RANGE_M: f64 = 3.5;

/// What a mapper is started with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapperStart {
    /// The room's size limit each way from the start: the live map covers
    /// twice that round the start.
    pub max_width_m: f64,
    pub max_height_m: f64,
    /// A beam with no return clears free space out to this far (the lidar's
    /// reliable range).
    pub clear_no_return_m: f64,
    /// Readings from `clear_no_return_m` up to this are matched, not
    /// mapped, at `beyond_reliable_weight` (the profile's lidar).
    pub match_range_m: f64,
    pub beyond_reliable_weight: f64,
}

/// A loop closure in the graph, between scans (indices in the order added).
#[derive(Debug, Clone, Copy)]
pub struct ScanClosure {
    pub old_scan: usize,
    pub new_scan: usize,
    /// The new scan's pose in the old one's frame.
    pub measurement: Pose2,
    /// The back end kept it (not switched off).
    pub in_force: bool,
}

/// What a finished mapper hands over.
#[derive(Debug, Clone)]
pub struct BuiltMap {
    pub grid: OccupancyGrid,
    pub pose: Pose2,
    pub scans: usize,
    pub keyframes: usize,
    pub loop_closures: usize,
    /// Loop-closure candidates the scan matcher tried against old submaps;
    /// those it refused, by reason; and those it verified that the
    /// agreement tests kept out of the graph. Every try is one of the three
    /// or an accepted closure.
    pub closures_tried: usize,
    pub closures_refused: Vec<(Rejection, usize)>,
    pub closures_kept_out: usize,
    /// The closures in the graph, between scans.
    pub closures: Vec<ScanClosure>,
    /// Every scan's pose after the last optimisation, in the order added.
    pub trajectory: Vec<Pose2>,
}

pub trait Mapper {
    /// Add a scan taken at odometry pose `odom` (the mapper's prior);
    /// returns the corrected pose.
    fn add_scan(&mut self, odom: Pose2, scan: &LaserScan) -> Pose2;
    /// The map so far, for exploring on.
    fn live_map(&mut self) -> OccupancyGrid;
    /// Optimise once more and build the final map.
    fn finish(&mut self) -> BuiltMap;
}

pub fn new_mapper(kind: MapperKind, start: MapperStart) -> Box<dyn Mapper> {
    match kind {
        MapperKind::IcpGraph => Box::new(IcpGraph::new(start)),
    }
}

struct IcpGraph {
    mapper: IcpGraphMapper,
    start: MapperStart,
    /// Each scan cast at its pose as it comes; recast from all scans after
    /// a loop closure moves the poses.
    live: Option<LogOddsGrid>,
    chunks: CastChunks,
    recast: bool,
    /// `stats.scans` at the last full recast.
    recast_at_scan: usize,
}

/// The mapper's settings while exploring (`map room`): what [`new_mapper`]'s
/// `icp-graph` runs with.
pub fn explore_options(start: &MapperStart) -> MapperOptions {
    // In-place spins are where scan-to-submap matching drifts in heading:
    // keyframes by angle would fill the submap with the spin's own
    // (drifting) views, pushing out the ones that anchor it.
    let defaults = MapperOptions::default();
    MapperOptions {
        icp: IcpOptions {
            robust_scale_m: EXPLORE_PAIR_SIGMA_M,
            ..defaults.icp
        },
        // Along a lone wall (the seed room's open middle, the 3.5 m
        // lidar) the pairs pin only the distance to it, and the match
        // slid along it by up to half a metre a scan: the robot "stood
        // still" at full speed. With the odometry's prediction in the
        // fit, that direction keeps the odometry.
        match_prior: Some(MatchPrior::WHEEL_ODOMETRY),
        keyframe_angle_rad: EXPLORE_KEYFRAME_ANGLE_RAD,
        submap_keyframes: EXPLORE_SUBMAP_KEYFRAMES,
        submap_nearby_m: EXPLORE_SUBMAP_NEARBY_M,
        submap_fuse_m: EXPLORE_SUBMAP_FUSE_M,
        // At 10 scans a second and ≤ 3 km/h the robot moves ≤ 9 cm a
        // scan: a bigger correction is a wrong match (often right after
        // a bumper contact, when the wheels slip).
        max_correction_m: EXPLORE_MAX_CORRECTION_M,
        max_correction_rad: EXPLORE_MAX_CORRECTION_RAD,
        // No `min_pose_constraint` gate: it kept the odometry for all
        // of a pose a lone wall pins two thirds of (0.02 had taken the
        // mean max pose error over 5 seeds of both worlds from 1.8 m
        // and 2.6 m to 1.1 m and 1.3 m before the prediction was in
        // the fit); with the prediction the pinned part follows the wall.
        // A beam with no return says the room is open that far: in a
        // 10 m room the 3.5 m lidar sees no wall from the middle, and
        // without this the middle stays unknown until driven through.
        preprocess: PreprocessOptions {
            clear_no_return_m: start.clear_no_return_m,
            max_range_m: EXPLORE_MAX_RANGE_M,
            match_max_range_m: start.match_range_m,
            far_weight: start.beyond_reliable_weight,
            ..PreprocessOptions::default()
        },
        // The saved map without the clamped model's thick walls: with the
        // lattice-aligned cells, seen cells agreeing with the truth went
        // from 94.4 % to 95.8 % (plant) and 96.0 % to 97.0 % (seed room),
        // mean over seeds 1–13 (ARCHITECTURE.md, "Map agreement").
        final_occupancy: OccupancyOptions::counting(),
        ..defaults
    }
}

impl IcpGraph {
    fn new(start: MapperStart) -> IcpGraph {
        IcpGraph {
            mapper: IcpGraphMapper::new(explore_options(&start)),
            start,
            live: None,
            chunks: CastChunks::new(EXPLORE_CHUNK_SCANS, EXPLORE_CHUNK_TOLERANCE_M),
            recast: false,
            recast_at_scan: 0,
        }
    }
}

impl Mapper for IcpGraph {
    fn add_scan(&mut self, odom: Pose2, scan: &LaserScan) -> Pose2 {
        let report = self.mapper.add_scan(Some(odom), scan);
        self.recast |= report.closures_accepted > 0;
        if let Some(live) = self.live.as_mut() {
            self.mapper.cast_last(live);
        }
        self.mapper.pose()
    }

    fn live_map(&mut self) -> OccupancyGrid {
        let scans = self.mapper.stats.scans;
        let due = self.recast && scans >= self.recast_at_scan + EXPLORE_RECAST_EVERY_SCANS;
        if due || self.live.is_none() {
            let (w, h) = (self.start.max_width_m, self.start.max_height_m);
            let mut live =
                LogOddsGrid::covering([-w, -h], [w, h], &self.mapper.options().occupancy);
            self.mapper.cast_chunked(&mut self.chunks, &mut live);
            self.live = Some(live);
            self.recast = false;
            self.recast_at_scan = scans;
        }
        self.live
            .as_ref()
            .map(LogOddsGrid::to_grid)
            .unwrap_or_else(|| self.mapper.build_map())
    }

    fn finish(&mut self) -> BuiltMap {
        self.mapper.finish();
        BuiltMap {
            grid: self.mapper.build_map(),
            pose: self.mapper.pose(),
            scans: self.mapper.stats.scans,
            keyframes: self.mapper.keyframes(),
            loop_closures: self.mapper.stats.closures.len(),
            closures_tried: self.mapper.stats.closures_tried,
            closures_refused: self.mapper.stats.rejections.clone(),
            closures_kept_out: self.mapper.stats.rejected_by_consistency(),
            closures: {
                let scan_of = self.mapper.keyframe_scans();
                let st = &self.mapper.stats;
                st.closures
                    .iter()
                    .map(|c| ScanClosure {
                        old_scan: scan_of[c.old],
                        new_scan: scan_of[c.new],
                        measurement: st.offered[c.offer].measurement,
                        in_force: c.weight >= SWITCHED_OFF_WEIGHT,
                    })
                    .collect()
            },
            trajectory: self.mapper.trajectory(),
        }
    }
}
