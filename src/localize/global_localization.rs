//! The mission's `localize` action as a pure state machine: the executor
//! calls [`GlobalLocalization::step`] every tick with the odometry pose,
//! the newest scan (if one came) and the clock, and does what it answers.
//!
//! 1. **Look round**: spin on the spot (`spin_radps`), stitching the scans
//!    by odometry into a panorama until the robot has turned
//!    `panorama_turn_rad` (the 240° field of view then covers the circle).
//!    A look round with too few usable returns (the middle of a big room,
//!    walls past the URG's 4.095 m) makes it creep forward instead,
//!    while nothing is close ahead.
//! 2. **Seed** (the seed's design, DESIGN.md §3 row 5): template-match the
//!    panorama against the map ([`TemplateLocator`]) and put particles
//!    around the candidates plus some uniformly over free space.
//! 3. **Filter** every scan after that ([`ParticleFilter`]); while the
//!    likelihood has collapsed, recovery particles are drawn around fresh
//!    candidates too.
//! 4. **Check for rivals** once the estimate has stayed settled (a tight
//!    cloud, whatever the newest scan fits) for `stable_updates` steps:
//!    the filter is overconfident by design, so the recent panorama is
//!    scan-matched at the estimate, at every hypothesis still open and at
//!    every template-matching candidate, and each place is scored by a
//!    beam model ([`BeamCheck`]: do the beams stop where the map's walls
//!    are?). If another place scores about as well, it is ambiguous within
//!    sensor range: the places not clearly worse stay open as hypotheses
//!    (carried by odometry), the filter is re-seeded around them, and the
//!    robot creeps `explore_m` on before judging again. If even the best
//!    place explains the sweep poorly (`min_agreement`), the truth may be
//!    none of them: uniform particles go back in. Every place the filter
//!    settles on joins the hypotheses, and while the sweep shows less than
//!    `min_surface_m` the robot creeps on at once.
//! 5. **Done** when no rival is left, with the newest second of scans
//!    fitted from the judged place as the fix; from then on
//!    [`GlobalLocalization::track`] keeps the pose.
//! 6. **Failed** when `timeout_s` passes first, with the modes the belief
//!    was split between (a square room gives four).
//!
//! `step` after `Done` keeps answering `Done` (with the tracked estimate);
//! [`GlobalLocalization::restart`] starts over.

use super::beam_check::{BeamCheck, Ray};
use super::beams::{BeamSelector, subsample};
use super::odometry::wrap_angle;
use super::particle_filter::{Estimate, ParticleFilter, ParticleFilterParams};
use super::scan_match::ScanMatcher;
use super::template_locator::{TemplateLocator, TemplateLocatorParams};
use crate::map::OccupancyGrid;
use crate::profile::RobotProfile;
use crate::robot::{LaserScan, Pose2};
use crate::slam::se2::{compose, inverse, relative};

/// Modes reported on failure: at most this many, each with this share at least.
const MAX_MODES: usize = 8;
const MIN_MODE_WEIGHT: f64 = 0.05;

/// The coarse refinement's inlier distance: past a template candidate's
/// grid step (0.1–0.3 m).
const COARSE_INLIER_M: f64 = 0.4;
/// Places kept open at once (a square room has 4; the plant's corridors a few more).
const MAX_HYPOTHESES: usize = 16;
/// 10 s of scans at 10 Hz: older ones carry too much odometry drift.
const MAX_SWEEP_SCANS: usize = 100;
/// Points of the sweep that rival poses are refined on, and beams they are judged on.
const RIVAL_POINTS: usize = 400;
const RIVAL_BEAMS_PER_SCAN: usize = 24;
/// The fix is fitted on the newest scans, 1 s at 10 Hz: enough view to
/// pin the pose, too little motion for odometry to bend it.
const FIX_SCANS: usize = 10;
/// The particle set a fix starts tracking from: about the scan match's error.
const FIX_SIGMA_XY_M: f64 = 0.02;
const FIX_SIGMA_THETA_RAD: f64 = 0.01;
/// A return within this of the cast range agrees: 2 cells, past the ±1 %
/// range noise (DESIGN.md §2) and a little odometry drift in the sweep.
const BEAM_TOLERANCE_M: f64 = 0.1;

#[derive(Debug, Clone, PartialEq)]
pub struct LocalizeParams {
    pub filter: ParticleFilterParams,
    pub locator: TemplateLocatorParams,
    /// Particles seeded around each template-matching candidate.
    pub particles_per_candidate: usize,
    /// Particles seeded uniformly over free space, in case no candidate is right.
    pub uniform_particles: usize,
    /// Spread around a candidate: about the template's pixel and heading step.
    pub candidate_sigma_xy_m: f64,
    pub candidate_sigma_theta_rad: f64,
    /// Spin rate while localizing. 0.8 rad/s keeps the wheels at 0.42 km/h
    /// rim speed (the seed's PIDs manage it) and turns the 240° field of
    /// view through a full circle in about 2.6 s.
    pub spin_radps: f64,
    /// Forward speed when the scan sees too little or places are in
    /// question: 0.7 m/s, 84 % of the seed's 3 km/h, gets past a bare wall
    /// sooner (0.5 m/s: 276/300 seed-room starts within 10 s, 0.7: 280).
    /// The URG's 100 ms scan then spans 7 cm, a skew the simulator does not
    /// model.
    pub creep_mps: f64,
    /// Creep only while nothing is closer than this ahead (±`creep_cone_rad`).
    pub creep_clearance_m: f64,
    pub creep_cone_rad: f64,
    /// Fewer usable returns than this and the view is too poor to start from.
    pub min_points: usize,
    /// Filter steps in a row the estimate must stay settled.
    pub stable_updates: usize,
    pub timeout_s: f64,
    /// How often recovery candidates are recomputed while injecting.
    pub proposal_refresh_s: f64,
    /// Spin this far, stitching the scans by odometry, before the template
    /// match: the 240° field of view then covers the full circle, and a
    /// panorama is far less ambiguous than one scan. Rover's choice.
    pub panorama_turn_rad: f64,
    /// Points kept per scan in the panorama (the filter still weighs only
    /// `filter.max_beams` of them).
    pub panorama_points_per_scan: usize,
    /// Another pose whose sweep fit is within this share of beams of the
    /// estimate's, and farther than the separation, makes it ambiguous.
    pub rival_fit_margin: f64,
    /// While ambiguous, hypotheses this far below the best are dropped.
    /// Generous: while the robot creeps the truth can score below a
    /// look-alike for a while (0.1 lost it 3 more times in 300 seed-room runs).
    pub keep_fit_margin: f64,
    /// A place is only taken when at least this share of the sweep's beams
    /// agree with the map from it ([`BeamCheck`]); true places scored
    /// 0.87–0.96 in the plant, a wrong one the template match alone
    /// proposed 0.82.
    pub min_agreement: f64,
    /// A fix needs this much surface in the sweep's view, metres (measured
    /// as [`SURFACE_BIN_M`] bins holding returns): one pillar is too little,
    /// and a chair unmapped can pass for a mapped pillar, with the true
    /// place never proposed to the rival check. Over 900 seed-room starts,
    /// 5 m let 3 such wrong places through, 6 m 1 (and 7 fewer starts
    /// localized within 10 s); with 4 m, 1 wrong in 300 already.
    pub min_surface_m: f64,
    pub rival_separation_m: f64,
    pub rival_separation_rad: f64,
    pub rival_check_interval_s: f64,
    /// When ambiguous, drive this far before judging again.
    pub explore_m: f64,
}

impl Default for LocalizeParams {
    fn default() -> Self {
        LocalizeParams {
            filter: ParticleFilterParams::default(),
            locator: TemplateLocatorParams::default(),
            particles_per_candidate: 250,
            uniform_particles: 1500,
            candidate_sigma_xy_m: 0.1,
            candidate_sigma_theta_rad: 3f64.to_radians(),
            spin_radps: 0.8,
            creep_mps: 0.7,
            creep_clearance_m: 0.8,
            creep_cone_rad: 45f64.to_radians(),
            min_points: 40,
            stable_updates: 5,
            timeout_s: 30.0,
            proposal_refresh_s: 1.0,
            panorama_turn_rad: 130f64.to_radians(),
            panorama_points_per_scan: 120,
            rival_fit_margin: 0.02,
            keep_fit_margin: 0.25,
            min_agreement: 0.85,
            min_surface_m: 6.0,
            rival_separation_m: 0.3,
            rival_separation_rad: 10f64.to_radians(),
            rival_check_interval_s: 0.5,
            explore_m: 2.0,
        }
    }
}

/// What the executor should do this tick.
#[derive(Debug, Clone, PartialEq)]
pub enum LocalizeStep {
    /// Command this body motion (m/s forward, rad/s counter-clockwise).
    Drive { v_mps: f64, omega_radps: f64 },
    /// Localized: stop, and use [`GlobalLocalization::track`] from now on.
    Done(Estimate),
    /// Gave up: stop.
    Failed(LocalizeFailure),
}

#[derive(Debug, Clone, PartialEq)]
pub enum LocalizeFailure {
    /// `timeout_s` passed without a converged estimate; `best` is the
    /// filter's belief then (if it had started), `modes` the poses its
    /// belief is split between with their weights (several: the map looks
    /// alike from each, as a square room does from four).
    Timeout {
        elapsed_s: f64,
        best: Option<Estimate>,
        modes: Vec<(Pose2, f64)>,
    },
}

impl std::fmt::Display for LocalizeFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LocalizeFailure::Timeout {
                elapsed_s,
                best,
                modes,
            } => {
                write!(f, "not localized after {elapsed_s:.1} s")?;
                if modes.len() > 1 {
                    write!(
                        f,
                        ": the map looks alike from {} places; drive somewhere less symmetric",
                        modes.len()
                    )?;
                }
                if let Some(b) = best {
                    write!(
                        f,
                        " (best guess x {:.2} m, y {:.2} m, heading {:.1}°, σ {:.2} m / {:.1}°, {:.0} % of beams on the map)",
                        b.pose.x_m,
                        b.pose.y_m,
                        b.pose.theta_rad.to_degrees(),
                        b.sigma_xy_m(),
                        b.sigma_theta_rad().to_degrees(),
                        100.0 * b.fit_fraction
                    )?;
                }
                Ok(())
            }
        }
    }
}

/// One scan of the sweep: the odometry pose it was taken at, its points
/// (robot frame) and its beams.
type SweepScan = (Pose2, Vec<(f64, f64)>, Vec<Ray>);

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Localizing,
    Tracking,
    Failed,
}

pub struct GlobalLocalization {
    params: LocalizeParams,
    beams: BeamSelector,
    locator: TemplateLocator,
    filter: ParticleFilter,
    phase: Phase,
    started_s: Option<f64>,
    initialised: bool,
    stable: usize,
    last_points: Vec<(f64, f64)>,
    front_clear: bool,
    last_estimate: Option<Estimate>,
    /// The odometry pose `last_estimate` is of.
    estimate_odom: Option<Pose2>,
    proposals_at_s: f64,
    failure: Option<LocalizeFailure>,
    /// Scans since the start for the panorama: odometry pose, robot-frame
    /// points, and beams for the rival check.
    sweep: Vec<SweepScan>,
    last_rays: Vec<Ray>,
    /// The newest scan's beams with no return within range.
    last_misses: Vec<Ray>,
    beam_check: BeamCheck,
    /// Rotation the odometry has seen since the start, radians.
    turned_rad: f64,
    /// Path length the odometry has seen since the start, metres.
    travelled_m: f64,
    /// Rotation since the last scan with `min_points` usable returns.
    turned_blind_rad: f64,
    /// The panorama shows less than `min_surface_m`: no fix can come from
    /// here, so creep on without waiting for the filter.
    poor_view: bool,
    /// While ambiguous: drive on until `travelled_m` reaches this.
    explore_until_m: f64,
    rivals_checked_s: f64,
    /// While ambiguous: the places still in question, each as the map pose
    /// of the odometry origin (so odometry carries them all alike).
    hypotheses: Vec<Pose2>,
    matcher: ScanMatcher,
    last_odom: Option<Pose2>,
}

impl GlobalLocalization {
    /// Everything derived from the map (likelihood field, wall image) is
    /// built here, once.
    pub fn new(
        map: &OccupancyGrid,
        profile: &RobotProfile,
        params: LocalizeParams,
        seed: u64,
    ) -> GlobalLocalization {
        let mut filter_params = params.filter.clone();
        filter_params.z_max_m = profile.lidar.max_range_m;
        filter_params.reliable_range_m = profile.lidar.reliable_range_m;
        filter_params.sensor_forward_m = profile.lidar.mount_forward_m;
        GlobalLocalization {
            beams: BeamSelector::from_profile(profile),
            locator: TemplateLocator::new(map, params.locator.clone()),
            filter: ParticleFilter::new(map, filter_params, seed),
            params,
            phase: Phase::Localizing,
            started_s: None,
            initialised: false,
            stable: 0,
            last_points: Vec::new(),
            front_clear: false,
            last_estimate: None,
            estimate_odom: None,
            proposals_at_s: f64::NEG_INFINITY,
            failure: None,
            sweep: Vec::new(),
            last_rays: Vec::new(),
            last_misses: Vec::new(),
            beam_check: BeamCheck::new(map, profile.lidar.max_range_m, BEAM_TOLERANCE_M),
            turned_rad: 0.0,
            travelled_m: 0.0,
            turned_blind_rad: 0.0,
            explore_until_m: 0.0,
            poor_view: false,
            rivals_checked_s: f64::NEG_INFINITY,
            hypotheses: Vec::new(),
            matcher: ScanMatcher::default(),
            last_odom: None,
        }
    }

    pub fn filter(&self) -> &ParticleFilter {
        &self.filter
    }

    pub fn locator(&self) -> &TemplateLocator {
        &self.locator
    }

    /// The newest estimate, once the filter has started.
    pub fn estimate(&self) -> Option<Estimate> {
        self.last_estimate
    }

    pub fn is_localized(&self) -> bool {
        self.phase == Phase::Tracking
    }

    /// Forget everything and localize from scratch at the next `step`.
    pub fn restart(&mut self) {
        self.phase = Phase::Localizing;
        self.started_s = None;
        self.initialised = false;
        self.stable = 0;
        self.last_estimate = None;
        self.estimate_odom = None;
        self.failure = None;
        self.proposals_at_s = f64::NEG_INFINITY;
        self.sweep.clear();
        self.turned_rad = 0.0;
        self.travelled_m = 0.0;
        self.turned_blind_rad = 0.0;
        self.explore_until_m = 0.0;
        self.poor_view = false;
        self.rivals_checked_s = f64::NEG_INFINITY;
        self.hypotheses.clear();
        self.last_odom = None;
    }

    /// One tick of the `localize` action.
    pub fn step(&mut self, odom_pose: Pose2, scan: Option<&LaserScan>, now_s: f64) -> LocalizeStep {
        match self.phase {
            Phase::Tracking => {
                if let Some(scan) = scan {
                    self.track(odom_pose, Some(scan));
                }
                if let Some(e) = self.last_estimate {
                    return LocalizeStep::Done(e);
                }
            }
            Phase::Failed => {
                if let Some(f) = &self.failure {
                    return LocalizeStep::Failed(f.clone());
                }
            }
            Phase::Localizing => {}
        }
        let started = *self.started_s.get_or_insert(now_s);
        if let Some(last) = self.last_odom.replace(odom_pose) {
            let turn = wrap_angle(odom_pose.theta_rad - last.theta_rad).abs();
            self.turned_rad += turn;
            self.turned_blind_rad += turn;
            self.travelled_m += (odom_pose.x_m - last.x_m).hypot(odom_pose.y_m - last.y_m);
        }
        if let Some(scan) = scan {
            self.take_scan(scan);
            if self.last_points.len() >= self.params.min_points {
                self.turned_blind_rad = 0.0;
            }
            if self.localize_with(odom_pose, now_s) {
                if let Some(e) = self.last_estimate {
                    self.phase = Phase::Tracking;
                    return LocalizeStep::Done(e);
                }
            }
        }
        let elapsed_s = now_s - started;
        if elapsed_s.is_nan() || elapsed_s > self.params.timeout_s {
            let modes = if self.initialised {
                self.filter.modes(MAX_MODES, MIN_MODE_WEIGHT)
            } else {
                Vec::new()
            };
            let failure = LocalizeFailure::Timeout {
                elapsed_s,
                best: self.last_estimate,
                modes,
            };
            self.phase = Phase::Failed;
            self.failure = Some(failure.clone());
            return LocalizeStep::Failed(failure);
        }
        self.drive()
    }

    /// After `Done`: one filter step per scan; the estimate to steer by,
    /// carried on by odometry between scans. Before any localization it
    /// starts a global one on the first scan (without driving), so it never
    /// lacks an answer; if the robot is carried off, augmented MCL's
    /// recovery particles find it again (or call [`Self::restart`] and `step`).
    pub fn track(&mut self, odom_pose: Pose2, scan: Option<&LaserScan>) -> Estimate {
        if let Some(scan) = scan {
            self.take_scan(scan);
            if !self.initialised {
                self.start_filter(odom_pose, f64::NEG_INFINITY);
            } else if self.filter.update_with_misses(
                odom_pose,
                &self.last_points,
                &self.last_misses,
            ) {
                if self.filter.injection_probability() > 0.0 {
                    // Lost: recovery particles around where this scan fits.
                    let c = self.locator.candidates(&self.last_points);
                    self.filter
                        .set_proposals(c.iter().map(|c| c.pose).collect());
                }
                self.last_estimate = Some(self.filter.estimate(&self.last_points));
                self.estimate_odom = Some(odom_pose);
            }
        }
        let e = self
            .last_estimate
            .unwrap_or_else(|| self.filter.estimate(&self.last_points));
        // Between filter steps, carry the estimate on by the odometry since.
        match self.estimate_odom {
            Some(at) => Estimate {
                pose: compose(e.pose, relative(at, odom_pose)),
                ..e
            },
            None => e,
        }
    }

    fn take_scan(&mut self, scan: &LaserScan) {
        let rays = self.beams.rays(scan);
        self.last_points = rays.iter().filter_map(Ray::end).collect();
        self.last_misses = rays
            .iter()
            .filter(|r| r.range_m.is_none())
            .copied()
            .collect();
        self.last_rays = subsample(&rays, RIVAL_BEAMS_PER_SCAN);
        self.front_clear = self
            .beams
            .front_clearance_m(scan, self.params.creep_cone_rad)
            .is_none_or(|d| d > self.params.creep_clearance_m);
    }

    /// A filter step on the newest scan; true once settled for long enough and judged alone.
    fn localize_with(&mut self, odom_pose: Pose2, now_s: f64) -> bool {
        // Every scan joins the sweep: the panorama the filter starts from,
        // and the local map rival poses are judged on.
        let keep = subsample(&self.last_points, self.params.panorama_points_per_scan);
        self.sweep.push((odom_pose, keep, self.last_rays.clone()));
        if self.sweep.len() > MAX_SWEEP_SCANS {
            self.sweep.drain(..self.sweep.len() - MAX_SWEEP_SCANS);
        }
        if !self.initialised {
            // The step that completes the panorama seeds the filter;
            // convergence is judged from the next one.
            if self.turned_rad >= self.params.panorama_turn_rad {
                let panorama = self.panorama(odom_pose);
                self.start_filter_with(odom_pose, &panorama, now_s);
            }
            return false;
        }
        // Stitched once per scan: for the view test and the rival check.
        let panorama = self.panorama(odom_pose);
        self.poor_view = surface_in_view_m(&panorama) < self.params.min_surface_m;
        if !self
            .filter
            .update_with_misses(odom_pose, &self.last_points, &self.last_misses)
        {
            return false;
        }
        if self.filter.injection_probability() > 0.0
            && now_s - self.proposals_at_s >= self.params.proposal_refresh_s
        {
            let c = self.locator.candidates(&self.last_points);
            self.filter
                .set_proposals(c.iter().map(|c| c.pose).collect());
            self.proposals_at_s = now_s;
        }
        let e = self.filter.estimate(&self.last_points);
        self.last_estimate = Some(e);
        self.estimate_odom = Some(odom_pose);
        // Settled, not converged: the newest scan's fit is no test of a
        // place while it looks at something unmapped (the seed room's
        // chair) or at little of the map; the rival check below weighs the
        // whole sweep instead. With the one-scan test the robot spun on
        // while the cloud sat on the truth: 844/900 seed-room starts
        // localized within 10 s, 871/900 without it (both with a 5 m
        // `min_surface_m`).
        self.stable = if e.settled { self.stable + 1 } else { 0 };
        if e.settled {
            self.remember(e.pose, odom_pose);
        }
        if self.stable < self.params.stable_updates.max(1)
            || now_s - self.rivals_checked_s < self.params.rival_check_interval_s
        {
            return false;
        }
        // Converged, but the filter is overconfident by design (beams
        // taken as independent): a place that looks the same within the
        // lidar's range would win or lose by chance. So judge the whole
        // sweep at the estimate, at every hypothesis still open and at
        // every place template matching proposes.
        self.rivals_checked_s = now_s;
        let panorama = subsample(&panorama, RIVAL_POINTS);
        let open: Vec<Pose2> = self
            .hypotheses
            .iter()
            .map(|&t| compose(t, odom_pose))
            .collect();
        let rays = self.panorama_rays(odom_pose);
        let judged = self.judge(e.pose, &open, &panorama, &rays);
        // A view of one pillar fits many places (and four headings) as
        // well as the true one, and template matching need not propose the
        // true one at all: no fix without enough surface in view.
        let trusted = judged
            .first()
            .is_some_and(|j| j.1 >= self.params.min_agreement)
            && surface_in_view_m(&panorama) >= self.params.min_surface_m;
        if judged.len() == 1 && trusted && self.near(judged[0].0, e.pose) {
            // The filter's cluster and the sweep's place agree. The sweep
            // is stitched by odometry (slip bends it while creeping), so
            // the fix is the newest scan fitted from there; the filter
            // tracks on from a tight set around it.
            let recent = self.sweep.len().saturating_sub(FIX_SCANS);
            let (fix, _) = self.fit(judged[0].0, &self.stitched(odom_pose, recent));
            self.filter.init_gaussian(
                fix,
                FIX_SIGMA_XY_M,
                FIX_SIGMA_THETA_RAD,
                self.params.particles_per_candidate,
            );
            self.filter
                .update_with_misses(odom_pose, &self.last_points, &self.last_misses);
            self.last_estimate = Some(Estimate { pose: fix, ..e });
            self.hypotheses.clear();
            return true;
        }
        // Ambiguous, or the filter sits on a worse place than another:
        // keep every hypothesis that is not clearly worse and drive on
        // until the views differ.
        let poses: Vec<Pose2> = judged.iter().map(|&(p, _)| p).collect();
        self.hypotheses = poses
            .iter()
            .map(|&p| compose(p, inverse(odom_pose)))
            .collect();
        // No uniform particles while the places are known: they let a
        // wrong look-alike win (tried: 1 wrong claim in 50 on each map).
        // But when even the best place explains the sweep poorly, the
        // truth may be none of them (template matching missed it).
        self.filter.init_candidates(
            &poses,
            self.params.particles_per_candidate,
            if trusted {
                0
            } else {
                self.params.uniform_particles
            },
            self.params.candidate_sigma_xy_m,
            self.params.candidate_sigma_theta_rad,
        );
        self.filter
            .update_with_misses(odom_pose, &self.last_points, &self.last_misses);
        self.stable = 0;
        if judged.len() > 1 || !trusted {
            self.explore_until_m = self.travelled_m + self.params.explore_m;
        }
        false
    }

    /// Keep a place the filter settled on open as a hypothesis until the
    /// beams rule it out: injection can swap the truth for a look-alike
    /// between checks (an unmapped chair in view made the truth look
    /// worse), and the judge only weighs the places it is shown.
    fn remember(&mut self, pose: Pose2, odom_pose: Pose2) {
        let known = self
            .hypotheses
            .iter()
            .any(|&h| self.near(compose(h, odom_pose), pose));
        if !known && self.hypotheses.len() < MAX_HYPOTHESES {
            self.hypotheses.push(compose(pose, inverse(odom_pose)));
        }
    }

    fn near(&self, a: Pose2, b: Pose2) -> bool {
        let (m, rad) = pose_distance(a, b);
        m <= self.params.rival_separation_m && rad <= self.params.rival_separation_rad
    }

    /// The estimate, the open hypotheses and the template-matching
    /// candidates, each refined by scan matching on `points` and told
    /// apart by the share of `rays` (both robot frame) that agree with the
    /// map from there ([`BeamCheck`]): the best first, then
    /// every other within `keep_fit_margin` of it. A single answer means
    /// no other place comes within `rival_fit_margin`.
    fn judge(
        &self,
        estimate: Pose2,
        open: &[Pose2],
        points: &[(f64, f64)],
        rays: &[Ray],
    ) -> Vec<(Pose2, f64)> {
        let mut all: Vec<(Pose2, f64)> = Vec::new();
        let guesses = std::iter::once(estimate)
            .chain(open.iter().copied())
            .chain(self.locator.candidates(points).into_iter().map(|c| c.pose));
        for guess in guesses {
            let (pose, _) = self.fit(guess, points);
            let fit = self.beam_check.agreement(pose, rays);
            match all.iter_mut().find(|(p, _)| self.near(*p, pose)) {
                Some(same) if fit > same.1 => *same = (pose, fit),
                Some(_) => {}
                None => all.push((pose, fit)),
            }
        }
        all.sort_by(|a, b| b.1.total_cmp(&a.1));
        let Some(&(_, best)) = all.first() else {
            return all;
        };
        if all
            .get(1)
            .is_none_or(|r| r.1 < best - self.params.rival_fit_margin)
        {
            all.truncate(1);
        } else {
            all.retain(|r| r.1 >= best - self.params.keep_fit_margin);
        }
        all
    }

    /// `guess` refined by scan matching, and the share of `points` on the map from there.
    fn fit(&self, guess: Pose2, points: &[(f64, f64)]) -> (Pose2, f64) {
        let field = self.filter.field();
        // Coarse, then fine: template candidates sit on a grid, and from a
        // corner 0.25 m off most points lie past the fine fit's inlier
        // distance, so it refused, and a rival left unrefined scored low
        // (a square room's mirror corner lost to the truth that way).
        let coarse = ScanMatcher {
            inlier_distance_m: COARSE_INLIER_M,
            ..self.matcher
        };
        let start = coarse.fit(field, guess, points).map_or(guess, |m| m.pose);
        let pose = self
            .matcher
            .fit(field, start, points)
            .map_or(start, |m| m.pose);
        let inlier = self.filter.params().fit_inlier_m;
        let (s, c) = pose.theta_rad.sin_cos();
        let on = points
            .iter()
            .filter(|&&(qx, qy)| {
                let (x, y) = (pose.x_m + c * qx - s * qy, pose.y_m + s * qx + c * qy);
                field
                    .sample(x, y)
                    .is_some_and(|(d, _, _)| d.abs() <= inlier)
            })
            .count();
        (pose, on as f64 / points.len().max(1) as f64)
    }

    /// The newest scans of the sweep that together turned through
    /// `panorama_turn_rad` (older ones only add odometry drift), in the
    /// robot frame at `odom_pose`, stitched by odometry.
    fn panorama(&self, odom_pose: Pose2) -> Vec<(f64, f64)> {
        self.stitched(odom_pose, self.panorama_start())
    }

    /// The sweep's points from scan `first` on, in the robot frame at
    /// `odom_pose`, stitched by odometry.
    fn stitched(&self, odom_pose: Pose2, first: usize) -> Vec<(f64, f64)> {
        let (s0, c0) = odom_pose.theta_rad.sin_cos();
        let mut out = Vec::new();
        for (o, points, _) in &self.sweep[first..] {
            let (s, c) = o.theta_rad.sin_cos();
            for &(qx, qy) in points {
                // Into the odometry frame, then into the robot frame now.
                let (x, y) = (o.x_m + c * qx - s * qy, o.y_m + s * qx + c * qy);
                let (dx, dy) = (x - odom_pose.x_m, y - odom_pose.y_m);
                out.push((c0 * dx + s0 * dy, -s0 * dx + c0 * dy));
            }
        }
        out
    }

    /// Where the panorama's scans begin in the sweep.
    fn panorama_start(&self) -> usize {
        let mut first = self.sweep.len().saturating_sub(1);
        let mut turned = 0.0;
        while first > 0 && turned < self.params.panorama_turn_rad {
            turned +=
                wrap_angle(self.sweep[first].0.theta_rad - self.sweep[first - 1].0.theta_rad).abs();
            first -= 1;
        }
        first
    }

    /// The panorama's beams, in the robot frame at `odom_pose`.
    fn panorama_rays(&self, odom_pose: Pose2) -> Vec<Ray> {
        let mut out = Vec::new();
        for (o, _, rays) in &self.sweep[self.panorama_start()..] {
            let d = relative(odom_pose, *o);
            let (s, c) = d.theta_rad.sin_cos();
            out.extend(rays.iter().map(|r| Ray {
                origin: (
                    d.x_m + c * r.origin.0 - s * r.origin.1,
                    d.y_m + s * r.origin.0 + c * r.origin.1,
                ),
                angle_rad: d.theta_rad + r.angle_rad,
                range_m: r.range_m,
            }));
        }
        out
    }

    /// Global initialisation from the newest scan; false when it says too little.
    fn start_filter(&mut self, odom_pose: Pose2, now_s: f64) -> bool {
        let points = std::mem::take(&mut self.last_points);
        let started = self.start_filter_with(odom_pose, &points, now_s);
        self.last_points = points;
        started
    }

    /// Global initialisation from `points` (robot frame at `odom_pose`).
    fn start_filter_with(&mut self, odom_pose: Pose2, points: &[(f64, f64)], now_s: f64) -> bool {
        if points.len() < self.params.min_points {
            return false;
        }
        let candidates = self.locator.candidates(points);
        let poses: Vec<Pose2> = candidates.iter().map(|c| c.pose).collect();
        self.filter.init_candidates(
            &poses,
            self.params.particles_per_candidate,
            self.params.uniform_particles,
            self.params.candidate_sigma_xy_m,
            self.params.candidate_sigma_theta_rad,
        );
        self.filter.set_proposals(poses);
        self.proposals_at_s = now_s;
        self.filter.update(odom_pose, points);
        self.sweep.clear();
        self.initialised = true;
        self.last_estimate = Some(self.filter.estimate(points));
        self.estimate_odom = Some(odom_pose);
        true
    }

    fn drive(&self) -> LocalizeStep {
        // Blind: turned far enough for the 240° field of view to have swept
        // the whole circle, without a usable view (the middle of a big room).
        let blind = self.turned_blind_rad >= self.params.panorama_turn_rad;
        let exploring = self.travelled_m < self.explore_until_m;
        if (blind || exploring || self.poor_view) && self.front_clear {
            LocalizeStep::Drive {
                v_mps: self.params.creep_mps,
                omega_radps: 0.0,
            }
        } else {
            LocalizeStep::Drive {
                v_mps: 0.0,
                omega_radps: self.params.spin_radps,
            }
        }
    }
}

/// Bin size for [`surface_in_view_m`].
pub const SURFACE_BIN_M: f64 = 0.25;

/// How much surface `points` show: the number of `SURFACE_BIN_M` squares
/// holding a point, times the bin size (a wall seen along 3 m gives about
/// 3 m; a 0.5 m pillar about 1 m).
fn surface_in_view_m(points: &[(f64, f64)]) -> f64 {
    let mut bins: Vec<(i64, i64)> = points
        .iter()
        .map(|&(x, y)| {
            (
                (x / SURFACE_BIN_M).floor() as i64,
                (y / SURFACE_BIN_M).floor() as i64,
            )
        })
        .collect();
    bins.sort_unstable();
    bins.dedup();
    bins.len() as f64 * SURFACE_BIN_M
}

/// Distance and absolute heading difference between two poses.
fn pose_distance(a: Pose2, b: Pose2) -> (f64, f64) {
    (
        (a.x_m - b.x_m).hypot(a.y_m - b.y_m),
        wrap_angle(a.theta_rad - b.theta_rad).abs(),
    )
}
