//! The `localizer` slot: global initialisation (`localize`) and tracking
//! (every scan after it, fitted to the map) from scans and odometry.
//!
//! - `particle-filter` (the seed's, DESIGN.md §3.5): the
//!   [`GlobalLocalization`] state machine for `localize`; then the shared
//!   [`Tracker`]: each scan is fitted to the map's distance field as a MAP
//!   estimate against the odometry-propagated pose and its covariance (an
//!   iterated-EKF update, Bell & Cathey 1993), starting from the fix's
//!   covariance. Returns out to the lidar's full 4.095 m count, those past
//!   the reliable 3.5 m with twice the noise, so the pose holds in open
//!   floor where only far walls are in view; the depth camera's walls,
//!   to 10 m, are ranges cast through the map in the same update
//!   ([`crate::localize::range_fit`]); with no wall in view of either it
//!   is dead reckoning, and the covariance says so.
//! - `scan-match`: tracking only, the same tracker. `localize near PLACE`
//!   stands still, searches poses round the place (±0.5 m, every 15° of
//!   heading: `near` names where the robot is, not which way it faces; in
//!   the plant it starts beside the dock facing away from it) for the fit
//!   with most beams on the map, and takes it once three scans in a row
//!   confirm it. Without `near` it refuses: it cannot find the robot
//!   anywhere on the map.

use super::LocalizerKind;
use crate::localize::range_fit::{RangeRay, RayCaster, fit_ranges_with_prior};
use crate::localize::{
    GlobalLocalization, LikelihoodField, LocalizeParams, LocalizeStep, ScanMatcher, WeightedPoint,
};
use crate::map::OccupancyGrid;
use crate::profile::{LidarProfile, RobotProfile};
use crate::robot::{LaserScan, Pose2};
use nalgebra::{Matrix3, Vector3};

/// The particle filter's seed: fixed, so a run repeats exactly. Not in the seed robot.
const FILTER_SEED: u64 = 0x5EED_10CA;
/// How far the distance field reaches from walls (the fit's basin).
const FIELD_REACH_M: f64 = 0.5;

/// Where `localize near` says the robot is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hint {
    pub x_m: f64,
    pub y_m: f64,
    pub heading_rad: Option<f64>,
}

/// A localized pose and its covariance over (x, y, θ), m² and rad².
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fix {
    pub pose: Pose2,
    pub covariance: [[f64; 3]; 3],
}

impl Fix {
    pub fn sigma_xy_m(&self) -> f64 {
        crate::localize::particle_filter::sigma_xy_m(&self.covariance)
    }

    pub fn sigma_theta_rad(&self) -> f64 {
        crate::localize::particle_filter::sigma_theta_rad(&self.covariance)
    }
}

/// What the executor should do this tick of `localize`.
#[derive(Debug, Clone, PartialEq)]
pub enum GlobalStep {
    /// Command this body motion (m/s forward, rad/s counter-clockwise).
    Drive {
        v_mps: f64,
        omega_radps: f64,
    },
    Done(Fix),
    Failed(String),
}

pub trait Localizer {
    /// Begin `localize` on `grid`; refuses (with the reason) what it cannot do.
    fn start_global(&mut self, grid: &OccupancyGrid, near: Option<Hint>) -> Result<(), String>;
    /// One tick of `localize`: the odometry pose, the newest scan if one came.
    fn global_step(&mut self, odom: Pose2, scan: Option<&LaserScan>, now_s: f64) -> GlobalStep;
    /// Between `localize`s: the pose this scan puts the robot at, starting
    /// from the odometry pose; `None` keeps the odometry.
    fn track(&mut self, odom: Pose2, scan: &LaserScan) -> Option<Pose2>;
    /// The same with ranges along known bearings (a depth frame's walls).
    fn track_ranges(&mut self, odom: Pose2, rays: &[RangeRay]) -> Option<Pose2>;
    /// The map changed (`map room` built one).
    fn set_map(&mut self, grid: &OccupancyGrid);
}

pub fn new_localizer(
    kind: LocalizerKind,
    grid: &OccupancyGrid,
    profile: &RobotProfile,
) -> Box<dyn Localizer> {
    let tracker = Tracker::new(grid, &profile.lidar);
    match kind {
        LocalizerKind::ParticleFilter => Box::new(ParticleFilterLocalizer {
            profile: profile.clone(),
            tracker,
            global: None,
        }),
        LocalizerKind::ScanMatch => Box::new(ScanMatchLocalizer {
            tracker,
            search: None,
        }),
    }
}

/// Scan-to-map fits fused with odometry: what keeps the pose between
/// `localize`s. The estimate carries a covariance that grows with the
/// wheels' travel and shrinks with each scan's fit, and each fit is a
/// maximum a-posteriori one against it ([`ScanMatcher::fit_with_prior`]):
/// a scan of one far wall corrects only across that wall, and returns
/// beyond the reliable range count, at a quarter of the weight, instead of
/// being dropped, so the pose holds in open floor where the walls lie
/// between 3.5 m and 4.095 m.
struct Tracker {
    field: LikelihoodField,
    matcher: ScanMatcher,
    lidar: LidarProfile,
    caster: RayCaster,
    resolution_m: f64,
    /// The last tracked pose and its covariance; `None` before the first scan.
    state: Option<(Pose2, Matrix3<f64>)>,
}

/// The covariance a first tracked scan starts from: the mission's start
/// pose, as known as a placed robot is (rover's choice).
const START_SIGMA_M: f64 = 0.02;
const START_SIGMA_RAD: f64 = 1.0 * std::f64::consts::PI / 180.0;
/// Odometry's error growth, as variances per metre driven and per radian
/// turned: the seed's wheel slip and slack (DESIGN.md §2: ±1.7° of slack
/// per wheel, about 0.42° of heading when one wheel is in slack), taken
/// generously so that the scans, not the wheels, win where they see walls.
const ALONG_VAR_M2_PER_M: f64 = 0.02 * 0.02;
const ACROSS_VAR_M2_PER_M: f64 = 0.005 * 0.005;
const HEADING_VAR_RAD2_PER_M: f64 = 0.05 * 0.05;
const HEADING_VAR_RAD2_PER_RAD: f64 = 0.05 * 0.05;
/// Returns past the reliable range come back too short (DESIGN.md §2):
/// their σ is this many times a reliable one's.
const BEYOND_RELIABLE_SIGMA_FACTOR: f64 = 2.0;
/// A scan's residuals are not independent (the map's cells, the beam
/// pattern): each point counts as this fraction of an independent one.
const POINT_INFORMATION_SHARE: f64 = 0.02;
/// Ranges (a depth frame's walls) count while within this many σ of the
/// map's; the map is cast this far.
const RANGE_GATE_SIGMAS: f64 = 3.0;
const RANGE_LIMIT_M: f64 = 12.0;
/// A range fit needs this many rays on mapped walls.
const RANGE_MIN_RAYS: usize = 20;

impl Tracker {
    fn new(grid: &OccupancyGrid, lidar: &LidarProfile) -> Tracker {
        Tracker {
            field: LikelihoodField::new(grid, FIELD_REACH_M),
            matcher: ScanMatcher::default(),
            lidar: lidar.clone(),
            caster: RayCaster::new(grid),
            resolution_m: grid.resolution_m,
            state: None,
        }
    }

    /// Start tracking from a fix (after `localize`).
    fn start_from(&mut self, fix: &Fix) {
        self.state = Some((fix.pose, Matrix3::from(fix.covariance)));
    }

    /// The same tracker on another map.
    fn on(&self, grid: &OccupancyGrid) -> Tracker {
        Tracker::new(grid, &self.lidar)
    }

    fn track(&mut self, odom: Pose2, scan: &LaserScan) -> Option<Pose2> {
        let points = weighted_scan_points(scan, &self.lidar, self.resolution_m);
        self.fit(odom, &points)
    }

    /// Ranges along known bearings, cast through the map.
    fn track_ranges(&mut self, odom: Pose2, rays: &[RangeRay]) -> Option<Pose2> {
        let covariance = self.predicted(odom);
        let Some(information) = covariance.try_inverse() else {
            self.state = Some((odom, covariance));
            return None;
        };
        let fit = fit_ranges_with_prior(
            &self.caster,
            odom,
            &information,
            rays,
            RANGE_GATE_SIGMAS,
            RANGE_LIMIT_M,
            RANGE_MIN_RAYS,
        );
        self.settle(odom, covariance, fit)
    }

    /// The covariance at `odom`: the last estimate's, grown by the motion since.
    fn predicted(&self, odom: Pose2) -> Matrix3<f64> {
        match self.state {
            None => Matrix3::from_diagonal(&Vector3::new(
                START_SIGMA_M.powi(2),
                START_SIGMA_M.powi(2),
                START_SIGMA_RAD.powi(2),
            )),
            Some((last, covariance)) => propagate(last, odom, covariance),
        }
    }

    /// Keep a fit's pose and covariance, or the odometry's without one.
    fn settle(
        &mut self,
        odom: Pose2,
        covariance: Matrix3<f64>,
        fit: Option<crate::localize::PriorFit>,
    ) -> Option<Pose2> {
        match fit {
            Some(fit) => {
                let posterior = fit.information.try_inverse().unwrap_or(covariance);
                self.state = Some((fit.pose, symmetric(posterior)));
                Some(fit.pose)
            }
            None => {
                self.state = Some((odom, covariance));
                None
            }
        }
    }

    fn fit(&mut self, odom: Pose2, points: &[WeightedPoint]) -> Option<Pose2> {
        let covariance = self.predicted(odom);
        let Some(information) = covariance.try_inverse() else {
            self.state = Some((odom, covariance));
            return None;
        };
        // Where the estimate may be metres off after open floor, its walls
        // lie that far from the scan's: widen the outlier gate with the
        // position's σ (3σ), up to where the distance field ends.
        let sigma_m = covariance[(0, 0)].max(covariance[(1, 1)]).sqrt();
        let gate_m = (self.matcher.inlier_distance_m + 3.0 * sigma_m).min(0.9 * FIELD_REACH_M);
        let fit = self
            .matcher
            .fit_with_prior(&self.field, odom, &information, points, gate_m);
        self.settle(odom, covariance, fit)
    }
}

/// The covariance of `now`, `last`'s with odometry's error for the motion
/// between them added (first-order: the heading's error sweeps the position).
fn propagate(last: Pose2, now: Pose2, covariance: Matrix3<f64>) -> Matrix3<f64> {
    let (gx, gy) = (now.x_m - last.x_m, now.y_m - last.y_m);
    let travelled_m = gx.hypot(gy);
    let turned_rad = crate::localize::odometry::wrap_angle(now.theta_rad - last.theta_rad).abs();
    let f = Matrix3::new(1.0, 0.0, -gy, 0.0, 1.0, gx, 0.0, 0.0, 1.0);
    let (c, s) = (now.theta_rad.cos(), now.theta_rad.sin());
    let rotation = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
    let q = Matrix3::from_diagonal(&Vector3::new(
        ALONG_VAR_M2_PER_M * travelled_m,
        ACROSS_VAR_M2_PER_M * travelled_m,
        HEADING_VAR_RAD2_PER_M * travelled_m + HEADING_VAR_RAD2_PER_RAD * turned_rad,
    ));
    symmetric(f * covariance * f.transpose() + rotation * q * rotation.transpose())
}

fn symmetric(m: Matrix3<f64>) -> Matrix3<f64> {
    (m + m.transpose()) * 0.5
}

/// Every second return up to the lidar's maximum range, weighted by its
/// range noise (the datasheet's ±1 % above 1 m, `range_noise_fraction`)
/// and the map's cell size; past the reliable range, down-weighted.
fn weighted_scan_points(
    scan: &LaserScan,
    lidar: &LidarProfile,
    resolution_m: f64,
) -> Vec<WeightedPoint> {
    // A wall's edge lies anywhere in its cell: the uniform's σ.
    let map_var_m2 = resolution_m.powi(2) / 12.0;
    beam_ends(scan, lidar, lidar.max_range_m)
        .map(|(r, x_m, y_m)| {
            let mut sigma_m = lidar.range_noise_fraction * r.max(1.0);
            if r > lidar.reliable_range_m {
                sigma_m *= BEYOND_RELIABLE_SIGMA_FACTOR;
            }
            WeightedPoint {
                x_m,
                y_m,
                weight_per_m2: POINT_INFORMATION_SHARE / (sigma_m.powi(2) + map_var_m2),
            }
        })
        .collect()
}

/// Every second beam's return up to `max_range_m`: its range and where it
/// ends in the robot frame (the lidar sits `mount_forward_m` ahead of the
/// centre, DESIGN.md §3.3).
fn beam_ends<'a>(
    scan: &'a LaserScan,
    lidar: &'a LidarProfile,
    max_range_m: f64,
) -> impl Iterator<Item = (f64, f64, f64)> + 'a {
    scan.ranges_m
        .iter()
        .enumerate()
        .step_by(2)
        .filter_map(move |(i, &r)| {
            let r = f64::from(r);
            (r.is_finite() && r >= lidar.min_range_m && r <= max_range_m).then(|| {
                let a = scan.angle_min_rad + i as f64 * scan.angle_step_rad;
                (r, lidar.mount_forward_m + r * a.cos(), r * a.sin())
            })
        })
}

/// The reliable returns of a scan as points in the robot frame, every
/// second beam (the lidar sits `mount_forward_m` ahead of the centre,
/// DESIGN.md §3.3).
pub fn scan_points(scan: &LaserScan, lidar: &LidarProfile) -> Vec<(f64, f64)> {
    beam_ends(scan, lidar, lidar.reliable_range_m)
        .map(|(_, x_m, y_m)| (x_m, y_m))
        .collect()
}

struct ParticleFilterLocalizer {
    profile: RobotProfile,
    tracker: Tracker,
    global: Option<Box<GlobalLocalization>>,
}

impl Localizer for ParticleFilterLocalizer {
    fn start_global(&mut self, grid: &OccupancyGrid, _near: Option<Hint>) -> Result<(), String> {
        // `near` is not a prior: the filter searches the whole map, and
        // the action reports how far from the place it found the robot.
        self.global = Some(Box::new(GlobalLocalization::new(
            grid,
            &self.profile,
            LocalizeParams::default(),
            FILTER_SEED,
        )));
        Ok(())
    }

    fn global_step(&mut self, odom: Pose2, scan: Option<&LaserScan>, now_s: f64) -> GlobalStep {
        let Some(global) = self.global.as_mut() else {
            return GlobalStep::Failed("the localizer was not started".into());
        };
        match global.step(odom, scan, now_s) {
            LocalizeStep::Drive { v_mps, omega_radps } => GlobalStep::Drive { v_mps, omega_radps },
            LocalizeStep::Failed(f) => {
                self.global = None;
                GlobalStep::Failed(f.to_string())
            }
            LocalizeStep::Done(est) => {
                self.global = None;
                let fix = Fix {
                    pose: est.pose,
                    covariance: est.covariance,
                };
                self.tracker.start_from(&fix);
                GlobalStep::Done(fix)
            }
        }
    }

    fn track(&mut self, odom: Pose2, scan: &LaserScan) -> Option<Pose2> {
        self.tracker.track(odom, scan)
    }

    fn track_ranges(&mut self, odom: Pose2, rays: &[RangeRay]) -> Option<Pose2> {
        self.tracker.track_ranges(odom, rays)
    }

    fn set_map(&mut self, grid: &OccupancyGrid) {
        self.tracker = self.tracker.on(grid);
        self.global = None;
    }
}

/// Search offsets round the hint (m) and headings without one (rad).
const SEARCH_RADIUS_M: f64 = 0.5;
const SEARCH_STEP_M: f64 = 0.125;
const SEARCH_HEADINGS: usize = 24;
/// A fit is a fix when this share of the scan's points lie on the map.
const MIN_INLIER_SHARE: f64 = 0.5;
/// Consecutive scans whose fits agree within these before the fix is taken.
const CONFIRM_SCANS: usize = 3;
const CONFIRM_XY_M: f64 = 0.03;
const CONFIRM_THETA_RAD: f64 = 2.0 * std::f64::consts::PI / 180.0;
/// Give up after this long standing still. Not in the seed.
const SCAN_MATCH_TIMEOUT_S: f64 = 10.0;

struct ScanMatchLocalizer {
    tracker: Tracker,
    search: Option<Search>,
}

struct Search {
    hint: Hint,
    started_s: Option<f64>,
    /// The fits that agree so far, newest last.
    confirmed: Vec<Pose2>,
    best_share: f64,
}

impl ScanMatchLocalizer {
    /// The best fit of `points` from seeds round the hint: (pose, share of points on the map).
    fn search(&self, hint: Hint, points: &[(f64, f64)]) -> Option<(Pose2, f64)> {
        let first = hint.heading_rad.unwrap_or(0.0);
        let headings: Vec<f64> = (0..SEARCH_HEADINGS)
            .map(|k| first + k as f64 * std::f64::consts::TAU / SEARCH_HEADINGS as f64)
            .collect();
        let n = (SEARCH_RADIUS_M / SEARCH_STEP_M).round() as i32;
        let mut best: Option<(Pose2, usize, f64)> = None;
        for dy in -n..=n {
            for dx in -n..=n {
                for &theta_rad in &headings {
                    let seed = Pose2 {
                        x_m: hint.x_m + f64::from(dx) * SEARCH_STEP_M,
                        y_m: hint.y_m + f64::from(dy) * SEARCH_STEP_M,
                        theta_rad,
                    };
                    let Some(m) = self.tracker.matcher.fit(&self.tracker.field, seed, points)
                    else {
                        continue;
                    };
                    let better = best.is_none_or(|(_, inl, rms)| {
                        m.inliers > inl || (m.inliers == inl && m.rms_m < rms)
                    });
                    if better {
                        best = Some((m.pose, m.inliers, m.rms_m));
                    }
                }
            }
        }
        best.map(|(p, inliers, _)| (p, inliers as f64 / points.len().max(1) as f64))
    }
}

impl Localizer for ScanMatchLocalizer {
    fn start_global(&mut self, _grid: &OccupancyGrid, near: Option<Hint>) -> Result<(), String> {
        let Some(hint) = near else {
            return Err(
                "the `scan-match` localizer only tracks: it needs `localize near PLACE` to start from"
                    .into(),
            );
        };
        self.search = Some(Search {
            hint,
            started_s: None,
            confirmed: Vec::new(),
            best_share: 0.0,
        });
        Ok(())
    }

    fn global_step(&mut self, _odom: Pose2, scan: Option<&LaserScan>, now_s: f64) -> GlobalStep {
        let Some(mut s) = self.search.take() else {
            return GlobalStep::Failed("the localizer was not started".into());
        };
        let started = *s.started_s.get_or_insert(now_s);
        if now_s - started > SCAN_MATCH_TIMEOUT_S {
            return GlobalStep::Failed(format!(
                "no pose within {SEARCH_RADIUS_M} m of the place fits the scans for {SCAN_MATCH_TIMEOUT_S} s (best: {:.0} % of the beams on the map, {:.0} % needed)",
                100.0 * s.best_share,
                100.0 * MIN_INLIER_SHARE
            ));
        }
        let still = GlobalStep::Drive {
            v_mps: 0.0,
            omega_radps: 0.0,
        };
        let Some(scan) = scan else {
            self.search = Some(s);
            return still;
        };
        let points = scan_points(scan, &self.tracker.lidar);
        let fit = match s.confirmed.last() {
            // Confirm from the last fit: the robot stands still.
            Some(&last) => self
                .tracker
                .matcher
                .fit(&self.tracker.field, last, &points)
                .map(|m| (m.pose, m.inliers as f64 / points.len().max(1) as f64)),
            None => self.search(s.hint, &points),
        };
        match fit {
            Some((pose, share)) if share >= MIN_INLIER_SHARE => {
                s.best_share = s.best_share.max(share);
                let agrees = s.confirmed.last().is_none_or(|l| {
                    (l.x_m - pose.x_m).hypot(l.y_m - pose.y_m) <= CONFIRM_XY_M
                        && crate::localize::odometry::wrap_angle(l.theta_rad - pose.theta_rad).abs()
                            <= CONFIRM_THETA_RAD
                });
                if !agrees {
                    s.confirmed.clear();
                }
                s.confirmed.push(pose);
            }
            Some((_, share)) => {
                s.best_share = s.best_share.max(share);
                s.confirmed.clear();
            }
            None => s.confirmed.clear(),
        }
        if s.confirmed.len() >= CONFIRM_SCANS {
            let fix = fix_of(&s.confirmed);
            self.tracker.start_from(&fix);
            return GlobalStep::Done(fix);
        }
        self.search = Some(s);
        still
    }

    fn track(&mut self, odom: Pose2, scan: &LaserScan) -> Option<Pose2> {
        self.tracker.track(odom, scan)
    }

    fn track_ranges(&mut self, odom: Pose2, rays: &[RangeRay]) -> Option<Pose2> {
        self.tracker.track_ranges(odom, rays)
    }

    fn set_map(&mut self, grid: &OccupancyGrid) {
        self.tracker = self.tracker.on(grid);
        self.search = None;
    }
}

/// The newest fit, with the spread of the agreeing fits as its covariance
/// (at least a map cell's worth: the fits share the scan's noise).
fn fix_of(fits: &[Pose2]) -> Fix {
    let n = fits.len() as f64;
    let pose = fits[fits.len() - 1];
    let mean = |f: fn(&Pose2) -> f64| fits.iter().map(f).sum::<f64>() / n;
    let (mx, my) = (mean(|p| p.x_m), mean(|p| p.y_m));
    let var =
        |f: fn(&Pose2) -> f64, m: f64| fits.iter().map(|p| (f(p) - m).powi(2)).sum::<f64>() / n;
    let dtheta: Vec<f64> = fits
        .iter()
        .map(|p| crate::localize::odometry::wrap_angle(p.theta_rad - pose.theta_rad))
        .collect();
    let mt = dtheta.iter().sum::<f64>() / n;
    let vt = dtheta.iter().map(|d| (d - mt).powi(2)).sum::<f64>() / n;
    const FLOOR_M2: f64 = 0.025 * 0.025;
    const FLOOR_RAD2: f64 = 0.01 * 0.01;
    Fix {
        pose,
        covariance: [
            [var(|p| p.x_m, mx).max(FLOOR_M2), 0.0, 0.0],
            [0.0, var(|p| p.y_m, my).max(FLOOR_M2), 0.0],
            [0.0, 0.0, vt.max(FLOOR_RAD2)],
        ],
    }
}
