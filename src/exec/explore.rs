//! `map room`: frontier-based exploration (Yamauchi 1997) with SLAM running.
//! The robot drives to the nearest reachable frontier, looks round, and
//! repeats until no frontier is left inside the size limit; then the map is
//! saved as a ROS bundle and becomes the mission's map for the steps after.
//!
//! The new map's frame is where the robot stood when `map room` began.
//! In the simulator the map is scored against the true layout.

use super::context::{BACK_OFF_S, ExecContext};
use super::floor::MappingView;
use crate::bt::{Action, Status};
use crate::bundle::Bundle;
use crate::localize::odometry::wrap_angle;
use crate::map::{Map, OccupancyGrid};
use crate::modules::follower::Follower;
use crate::modules::mapper::{Mapper, MapperStart};
use crate::modules::planner::PATH_STEP_M;
use crate::places::Places;
use crate::plan::ObstacleLayer;
use crate::plan::frontier::{ExploreParams, explorable, reachable_frontiers};
use crate::plan::{densify, grid_astar, nearest_free, shortcut};
use crate::robot::Pose2;
use crate::slam::se2::{compose, relative};
use std::path::PathBuf;

/// Rebuild the map and re-check the goal this often while driving. Not in the seed.
const REPLAN_EVERY_S: f64 = 3.0;
/// No progress toward a goal for this long: give it up. Not in the seed.
const STUCK_AFTER_S: f64 = 15.0;
/// Exploration gives up after this much robot time. Not in the seed.
const MAX_EXPLORE_S: f64 = 1800.0;
/// Exploring keeps the robot's centre this much farther from walls than
/// its footprint radius: the map it plans on is the one SLAM is building,
/// a few centimetres off, and a path grazing a wall by 1 cm became a bump.
/// Not in the seed.
const CLEARANCE_M: f64 = 0.1;
/// Coastal frontiers ([`ExploreParams::coast_m`]): goals within this of a
/// wall cost their path; each metre farther out costs this many metres
/// more. Not in the seed: rover's choice, below the lidar's 3.5 m.
const COAST_M: f64 = 2.0;
const COAST_WEIGHT: f64 = 2.0;
/// A bumper contact marks the map it plans on occupied this far ahead of
/// the robot's centre (its front), over this radius: what bumped is below
/// the lidar or was not where the map says, and the same place should not
/// be bumped twice.
const BUMP_AHEAD_M: f64 = 0.22;
const BUMP_MARK_RADIUS_M: f64 = 0.08;
/// A frontier chosen this often (goals within [`ExploreParams`]'s exclusion
/// radius of each other) without being cleared is not chosen again. On the
/// plant's seed 4 the live map's small frontiers (scan noise, recast after
/// closures) kept reappearing and being given up unreached from afar, and
/// exploration ran out its 30 min. Not in the seed.
const MAX_GOAL_TRIES: usize = 3;
/// Turn on the spot at each goal, to see behind (the lidar covers 240°).
const LOOK_ROUND_RAD: f64 = std::f64::consts::TAU;
type Ctx<'a> = ExecContext<'a>;

/// What `map room` leaves in the run report.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct MappedRoom {
    pub saved_to: Option<String>,
    pub width_m: f64,
    pub height_m: f64,
    pub scans: usize,
    pub keyframes: usize,
    pub loop_closures: usize,
    /// Closure candidates tried, why the scan matcher refused the ones it
    /// did (`low_score`, `few_inliers`, ...), and how many it verified
    /// that the agreement tests kept out: a bent map with no closures says
    /// here whether the places came round again and failed to match.
    #[serde(default)]
    pub closures_tried: usize,
    #[serde(default)]
    pub closures_refused: std::collections::BTreeMap<String, usize>,
    #[serde(default)]
    pub closures_kept_out: usize,
    /// Closures in the graph that the back end switched off.
    #[serde(default)]
    pub closures_switched_off: usize,
    /// The closures in force against the simulator's truth: the largest
    /// error of a measured relative pose, in position (m) and heading (°),
    /// each over all of them. Absent on hardware or with no closure.
    #[serde(default)]
    pub closure_error_max_m: Option<f64>,
    #[serde(default)]
    pub closure_error_max_deg: Option<f64>,
    pub goals_reached: usize,
    pub exploration_s: f64,
    /// How far the robot drove while exploring (wheel odometry), metres.
    #[serde(default)]
    pub distance_m: f64,
    /// Against the simulator's true layout; absent on hardware.
    pub agreement: Option<crate::map::compare::Agreement>,
    /// The saved map's poses (every scan's, after the last optimisation)
    /// against the simulator's truth: the largest distance, metres. The
    /// run's max pose error is the live estimate's, before closures mend
    /// it. Absent on hardware.
    #[serde(default)]
    pub map_pose_error_m: Option<f64>,
}

pub struct MapRoom {
    pub max_width_m: f64,
    pub max_height_m: f64,
    pub save_to: Option<PathBuf>,
    mapper: Option<Box<dyn Mapper>>,
    /// Wheel odometry alone, in the new map's frame: the mapper's prior.
    raw_odom: Pose2,
    /// The estimate as last set from the mapper.
    last_set: Pose2,
    /// The robot's true pose when exploration began (simulator only).
    truth_origin: Option<Pose2>,
    /// The true pose as each scan went to SLAM (the simulator only).
    scan_truth: Vec<Option<Pose2>>,
    /// The mapper's map, as of the last goal choice or replan.
    map: Option<OccupancyGrid>,
    excluded: Vec<(f64, f64)>,
    /// Goals chosen so far, and how often one near each was chosen.
    tried: Vec<((f64, f64), usize)>,
    /// Where the bumper pressed, map frame: marked occupied in `map`.
    bumps_m: Vec<(f64, f64)>,
    goals_reached: usize,
    /// Wheel-odometry path length since `map room` began.
    distance_m: f64,
    /// Where and when the bumper last pressed, and how many bumps in a row
    /// came there.
    last_bump: Option<(f64, f64, f64)>,
    wedged_bumps: usize,
    started_s: f64,
    state: State,
    reason: Option<String>,
}

enum State {
    Choose,
    Following {
        follower: Box<dyn Follower>,
        goal_m: (f64, f64),
        best_remaining_m: f64,
        progress_at_s: f64,
        replan_at_s: f64,
    },
    LookRound {
        turned_rad: f64,
        last_heading_rad: f64,
    },
    /// Reversing away from a contact; `arc` when wedged (the last back-off
    /// did not free the robot: a corner, or a wall behind): a slow forward
    /// arc turning this way (+1 left, −1 right) instead.
    BackingOff {
        until_s: f64,
        arc: Option<f64>,
    },
}

/// A bump within this distance and time of the last one means wedged.
const WEDGED_WITHIN_M: f64 = 0.3;
const WEDGED_WITHIN_S: f64 = 10.0;

impl MapRoom {
    pub fn new(max_width_m: f64, max_height_m: f64, save_to: Option<PathBuf>) -> MapRoom {
        MapRoom {
            max_width_m,
            max_height_m,
            save_to,
            mapper: None,
            raw_odom: Pose2::default(),
            last_set: Pose2::default(),
            truth_origin: None,
            scan_truth: Vec::new(),
            map: None,
            excluded: Vec::new(),
            tried: Vec::new(),
            bumps_m: Vec::new(),
            goals_reached: 0,
            distance_m: 0.0,
            last_bump: None,
            wedged_bumps: 0,
            started_s: 0.0,
            state: State::Choose,
            reason: None,
        }
    }

    fn fail(&mut self, ctx: &mut Ctx, reason: String) -> Status {
        ctx.stop();
        ctx.nav.mapping = false;
        ctx.nav.floor.mapping = None;
        self.mapper = None;
        self.reason = Some(reason);
        Status::Failure
    }

    /// Feed the latest scan to SLAM and put its pose estimate into the context.
    fn map_scan(&mut self, ctx: &mut Ctx) {
        let Some(scan) = ctx.nav.latest_scan.take() else {
            return;
        };
        let Some(mapper) = self.mapper.as_mut() else {
            return;
        };
        let moved = relative(self.last_set, ctx.pose());
        self.distance_m += moved.x_m.hypot(moved.y_m);
        self.raw_odom = compose(self.raw_odom, moved);
        let pose = mapper.add_scan(self.raw_odom, &scan);
        self.scan_truth.push(ctx.true_pose());
        ctx.nav.set_pose(pose);
        self.last_set = ctx.pose();
    }

    /// The live map with the bumper contacts marked, also recorded as it
    /// grows (`/map`).
    fn rebuild(&mut self, ctx: &mut Ctx) {
        if let Some(mapper) = self.mapper.as_mut() {
            let mut map = mapper.live_map();
            mark_bumps(&mut map, &self.bumps_m);
            // The camera judges its marks against this map, and they go
            // onto the copy planned on.
            let layer = match ctx.nav.floor.mapping.take() {
                Some(v) if (v.layer.width, v.layer.height) == (map.width, map.height) => v.layer,
                _ => ObstacleLayer::new(&map),
            };
            let grid = map.clone();
            for (cx, cy) in layer.camera_cells() {
                map.set(cx, cy, crate::map::OCCUPIED);
            }
            ctx.nav.floor.mapping = Some(MappingView {
                grid,
                layer,
                changed: false,
            });
            ctx.record.mcap.map(ctx.link.now_s(), &map);
            self.map = Some(map);
        }
    }

    /// Frontiers count while the known free space plus the frontier fits the
    /// size limit.
    fn bounds(&self, grid: &OccupancyGrid) -> (f64, f64, f64, f64) {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for cy in 0..grid.height {
            for cx in 0..grid.width {
                if grid.is_free(cx, cy) {
                    let (x, y) = grid.cell_to_world(cx, cy);
                    lo = [lo[0].min(x), lo[1].min(y)];
                    hi = [hi[0].max(x), hi[1].max(y)];
                }
            }
        }
        (
            hi[0] - self.max_width_m,
            hi[1] - self.max_height_m,
            lo[0] + self.max_width_m,
            lo[1] + self.max_height_m,
        )
    }

    /// The goal still looks at unknown space and the path there is clear.
    fn still_worth_it(&self, ctx: &Ctx, goal_m: (f64, f64), rest: &[(f64, f64)]) -> bool {
        let Some(grid) = self.map.as_ref() else {
            return false;
        };
        let t = explorable(grid, ctx.settings.profile.footprint_radius_m + CLEARANCE_M);
        let clear = rest.iter().all(|&(x, y)| {
            grid.world_to_cell(x, y)
                .is_some_and(|(cx, cy)| t.is_free(cx, cy) || !grid.is_occupied(cx, cy))
        });
        let Some((gx, gy)) = grid.world_to_cell(goal_m.0, goal_m.1) else {
            return false;
        };
        let reach =
            (ctx.settings.profile.footprint_radius_m / grid.resolution_m).ceil() as isize + 2;
        let faces_unknown = (-reach..=reach).any(|dy| {
            (-reach..=reach).any(|dx| {
                let (x, y) = (gx as isize + dx, gy as isize + dy);
                x >= 0 && y >= 0 && grid.is_unknown(x as usize, y as usize)
            })
        });
        clear && faces_unknown
    }

    /// Pick the nearest reachable frontier and start driving to it; none
    /// left: the room is mapped.
    fn choose(&mut self, ctx: &mut Ctx) -> Status {
        self.rebuild(ctx);
        let Some(grid) = self.map.as_ref() else {
            return Status::Running; // no scan yet
        };
        let pose = ctx.pose();
        let radius = ctx.settings.profile.footprint_radius_m + CLEARANCE_M;
        let t = explorable(grid, radius);
        let Some(from) = grid
            .world_to_cell(pose.x_m, pose.y_m)
            .and_then(|c| nearest_free(&t, c))
        else {
            return self.fail(
                ctx,
                format!(
                    "map room: the robot ({:.2}, {:.2}) is not in mapped free space",
                    pose.x_m, pose.y_m
                ),
            );
        };
        let params = ExploreParams {
            bounds_m: Some(self.bounds(grid)),
            exclude_m: self.excluded.clone(),
            // Half a metre of frontier: smaller ones are gaps between
            // beams and scan noise, which a 10 m room has hundreds of.
            min_frontier_cells: 10,
            coast_m: COAST_M,
            coast_weight: COAST_WEIGHT,
            ..ExploreParams::new(radius)
        };
        let frontiers = reachable_frontiers(grid, from, &params);
        let Some(f) = frontiers.first() else {
            return self.finish(ctx);
        };
        let goal_m = f.goal_m;
        let near =
            |p: &(f64, f64)| (p.0 - goal_m.0).hypot(p.1 - goal_m.1) < params.exclude_radius_m;
        let tries = match self.tried.iter_mut().find(|(p, _)| near(p)) {
            Some((_, n)) => {
                *n += 1;
                *n
            }
            None => {
                self.tried.push((goal_m, 1));
                1
            }
        };
        if tries > MAX_GOAL_TRIES {
            self.excluded.push(goal_m);
            return Status::Running;
        }
        ctx.record.run.trace(&serde_json::json!({
            "t": ctx.now_s(), "event": "frontier", "goal_m": [goal_m.0, goal_m.1],
            "cells": f.cells.len(), "cost_m": f.cost_m, "frontiers": frontiers.len(),
        }));
        let Some(path) = grid_astar(&t, from, f.goal) else {
            self.excluded.push(goal_m);
            return Status::Running;
        };
        let mut points: Vec<(f64, f64)> = shortcut(&t, &path.cells)
            .iter()
            .map(|&(cx, cy)| grid.cell_to_world(cx, cy))
            .collect();
        if let Some(first) = points.first_mut() {
            *first = (pose.x_m, pose.y_m);
        }
        let points = densify(&points, PATH_STEP_M);
        if points.len() < 2 {
            // Standing at the goal already, and it still faces unknown space.
            self.excluded.push(goal_m);
            return Status::Running;
        }
        let now = ctx.now_s();
        match ctx.follower_without_turn_in_place(points) {
            Ok(follower) => {
                let d = ((goal_m.0 - pose.x_m).powi(2) + (goal_m.1 - pose.y_m).powi(2)).sqrt();
                self.state = State::Following {
                    follower,
                    goal_m,
                    best_remaining_m: d,
                    progress_at_s: now,
                    replan_at_s: now + REPLAN_EVERY_S,
                };
                Status::Running
            }
            Err(e) => self.fail(ctx, format!("map room: cannot follow the path: {e}")),
        }
    }

    fn tick(&mut self, ctx: &mut Ctx) -> Status {
        self.map_scan(ctx);
        let now = ctx.link.robot.now_s();
        if now - self.started_s > MAX_EXPLORE_S {
            // Keep what was mapped: save it, then fail.
            self.finish(ctx);
            self.reason = Some(format!(
                "map room: still frontiers left after {} min of exploring (the partial map was saved)",
                MAX_EXPLORE_S / 60.0
            ));
            return Status::Failure;
        }
        let pose = ctx.pose();
        if ctx.link.robot.bumper_pressed() && !matches!(self.state, State::BackingOff { .. }) {
            // Something below the lidar: this goal is not for us.
            if let State::Following { goal_m, .. } = &self.state {
                self.excluded.push(*goal_m);
            }
            ctx.stop();
            ctx.record.run.trace(
                &serde_json::json!({ "t": now, "event": "bump", "x_m": pose.x_m, "y_m": pose.y_m }),
            );
            let wedged = self.last_bump.is_some_and(|(x, y, t)| {
                (x - pose.x_m).hypot(y - pose.y_m) < WEDGED_WITHIN_M && now - t < WEDGED_WITHIN_S
            });
            self.last_bump = Some((pose.x_m, pose.y_m, now));
            self.bumps_m.push((
                pose.x_m + BUMP_AHEAD_M * pose.theta_rad.cos(),
                pose.y_m + BUMP_AHEAD_M * pose.theta_rad.sin(),
            ));
            self.wedged_bumps = if wedged { self.wedged_bumps + 1 } else { 0 };
            // Wedged: alternate forward arcs (left, then right) with backing.
            let arc = match self.wedged_bumps % 4 {
                1 => Some(1.0),
                3 => Some(-1.0),
                _ => None,
            };
            self.state = State::BackingOff {
                until_s: now + BACK_OFF_S,
                arc,
            };
            return Status::Running;
        }
        match &mut self.state {
            State::Choose => self.choose(ctx),
            State::BackingOff { until_s, arc } => {
                if now >= *until_s {
                    ctx.stop();
                    self.state = State::Choose;
                } else if let Some(turn) = *arc {
                    // Pivot forward on one wheel: the body sweeps away
                    // from whatever is behind it.
                    let v = ctx.settings.profile.min_reliable_speed_kmh / 3.6;
                    let (l, r) = if turn > 0.0 { (0.0, v) } else { (v, 0.0) };
                    ctx.drive(l, r);
                } else {
                    ctx.back_off();
                }
                Status::Running
            }
            State::LookRound {
                turned_rad,
                last_heading_rad,
            } => {
                *turned_rad += wrap_angle(pose.theta_rad - *last_heading_rad).abs();
                *last_heading_rad = pose.theta_rad;
                if *turned_rad >= LOOK_ROUND_RAD {
                    ctx.stop();
                    self.state = State::Choose;
                } else {
                    // The seed's wheel PIDs need 0.5 km/h or more.
                    let w = (ctx.settings.profile.min_reliable_speed_kmh / 3.6).max(0.15);
                    ctx.drive(-w, w);
                }
                Status::Running
            }
            State::Following {
                follower,
                goal_m,
                best_remaining_m,
                progress_at_s,
                replan_at_s,
            } => {
                let cmd = follower.update(pose, ctx.settings.control_dt_s);
                let remaining =
                    ((goal_m.0 - pose.x_m).powi(2) + (goal_m.1 - pose.y_m).powi(2)).sqrt();
                if remaining < *best_remaining_m - 0.05 {
                    *best_remaining_m = remaining;
                    *progress_at_s = now;
                }
                if cmd.done {
                    // The lidar sees 240° ahead: no need to spin at every
                    // goal (spins are where the heading drifts). A frontier
                    // still there once the robot stood at it cannot be
                    // cleared from there (a shadow, a gap): not again.
                    ctx.stop();
                    self.goals_reached += 1;
                    self.excluded.push(*goal_m);
                    self.state = State::Choose;
                    return Status::Running;
                }
                if now - *progress_at_s > STUCK_AFTER_S {
                    self.excluded.push(*goal_m);
                    ctx.stop();
                    self.state = State::Choose;
                    return Status::Running;
                }
                // The camera saw something below the lidar: plan round it now.
                let seen = ctx.nav.floor.mapping.as_ref().is_some_and(|v| v.changed);
                if now >= *replan_at_s || seen {
                    // The map grew: keep going while the goal still faces a
                    // frontier and the rest of the path is clear; else choose
                    // again (switching goals on every replan makes the robot
                    // turn back and forth, and turns are where SLAM drifts).
                    *replan_at_s = now + REPLAN_EVERY_S;
                    let (goal, rest) =
                        (*goal_m, follower.path()[follower.target_index()..].to_vec());
                    self.rebuild(ctx);
                    if !self.still_worth_it(ctx, goal, &rest) {
                        ctx.stop();
                        self.state = State::Choose;
                        return Status::Running;
                    }
                    return Status::Running;
                }
                ctx.drive(cmd.left_mps, cmd.right_mps);
                Status::Running
            }
        }
    }

    /// No frontier left: optimise once more, save, score, and make the map
    /// the mission's.
    fn finish(&mut self, ctx: &mut Ctx) -> Status {
        ctx.stop();
        let Some(mut mapper) = self.mapper.take() else {
            return self.fail(ctx, "map room: SLAM was not running".into());
        };
        let built = mapper.finish();
        // Each scan's final pose against the truth as it was taken; only
        // when every scan has both (the simulator).
        let map_pose_error_m = (built.trajectory.len() == self.scan_truth.len())
            .then(|| {
                built
                    .trajectory
                    .iter()
                    .zip(&self.scan_truth)
                    .map(|(e, t)| t.map(|t| (e.x_m - t.x_m).hypot(e.y_m - t.y_m)))
                    .try_fold(0.0f64, |worst, d| d.map(|d| worst.max(d)))
            })
            .flatten();
        let closure_errors: Vec<(f64, f64)> = built
            .closures
            .iter()
            .filter(|c| c.in_force)
            .filter_map(|c| {
                let (t_old, t_new) = (
                    self.scan_truth.get(c.old_scan)?.as_ref()?,
                    self.scan_truth.get(c.new_scan)?.as_ref()?,
                );
                let d = relative(relative(*t_old, *t_new), c.measurement);
                Some((
                    d.x_m.hypot(d.y_m),
                    wrap_angle(d.theta_rad).abs().to_degrees(),
                ))
            })
            .collect();
        let worst = |f: fn(&(f64, f64)) -> f64| closure_errors.iter().map(f).reduce(f64::max);
        let (closure_error_max_m, closure_error_max_deg) = (worst(|e| e.0), worst(|e| e.1));
        let grid = built.grid;
        ctx.nav.set_pose(built.pose);
        ctx.nav.mapping = false;
        ctx.nav.floor.mapping = None;
        let agreement = match (&ctx.nav.truth_layout, self.truth_origin) {
            (Some(truth), Some(origin)) => {
                let region = (
                    origin.x_m - self.max_width_m,
                    origin.y_m - self.max_height_m,
                    origin.x_m + self.max_width_m,
                    origin.y_m + self.max_height_m,
                );
                Some(crate::map::compare::compare(
                    truth,
                    &grid,
                    origin,
                    Some(region),
                ))
            }
            _ => None,
        };
        let image = self
            .save_to
            .as_ref()
            .and_then(|p| p.file_stem())
            .map(|s| format!("{}.pgm", s.to_string_lossy()))
            .unwrap_or_else(|| "room.pgm".into());
        let map = Map::from_grid(grid.clone(), &image);
        if let Some(path) = &self.save_to {
            if let Err(e) = map.save(path) {
                return self.fail(ctx, format!("map room: cannot save the map: {e}"));
            }
        }
        let t = ctx.link.robot.now_s();
        let room = MappedRoom {
            saved_to: self.save_to.as_ref().map(|p| p.display().to_string()),
            width_m: grid.width_m(),
            height_m: grid.height_m(),
            scans: built.scans,
            keyframes: built.keyframes,
            loop_closures: built.loop_closures,
            closures_tried: built.closures_tried,
            closures_refused: built
                .closures_refused
                .iter()
                .map(|(why, n)| (why.as_str().to_string(), *n))
                .collect(),
            closures_kept_out: built.closures_kept_out,
            closures_switched_off: built.closures.iter().filter(|c| !c.in_force).count(),
            closure_error_max_m,
            closure_error_max_deg,
            goals_reached: self.goals_reached,
            exploration_s: t - self.started_s,
            distance_m: self.distance_m,
            agreement,
            map_pose_error_m,
        };
        let poses = map_pose_error_m.map_or(String::new(), |e| {
            format!("the map's poses at most {e:.3} m off, ")
        });
        let poses = match (closure_error_max_m, closure_error_max_deg) {
            (Some(m), Some(deg)) => {
                format!("{poses}its closures at most {m:.3} m and {deg:.1}° off, ")
            }
            _ => poses,
        };
        let scored = agreement.map_or(String::new(), |a| {
            format!(
                "; against the truth: {poses}{:.1} % of cells agree ({:.1} % of those a lidar can see), free-space IoU {:.3}, {:.1} % of walls found",
                100.0 * a.agreement,
                100.0 * a.visible_agreement,
                a.free_iou,
                100.0 * a.walls_found
            )
        });
        ctx.record.logs.push(format!(
            "[{t:.1} s] map room: {:.1} m x {:.1} m mapped from {} scans in {:.0} s over {:.1} m, {} loop closures ({}){}{scored}",
            room.width_m,
            room.height_m,
            room.scans,
            room.exploration_s,
            room.distance_m,
            room.loop_closures,
            closure_tries(&room),
            room.saved_to
                .as_ref()
                .map_or(String::new(), |p| format!(", saved to {p}")),
        ));
        ctx.record
            .run
            .trace(&serde_json::json!({ "t": t, "event": "map_room_done", "room": room }));
        ctx.record.mapped.push(room);
        let path = self
            .save_to
            .clone()
            .unwrap_or_else(|| ctx.nav.bundle.path.clone());
        ctx.nav.bundle = std::rc::Rc::new(Bundle::new(
            path,
            map,
            Places::default(),
            ctx.settings.profile.footprint_radius_m,
        ));
        ctx.nav.bundle_changed = true;
        Status::Success
    }
}

/// "124 tried: 76 low score, 34 few inliers; 1 verified, kept out".
fn closure_tries(room: &MappedRoom) -> String {
    let mut refused: Vec<(&String, &usize)> = room.closures_refused.iter().collect();
    refused.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
    let mut out = format!("{} tried", room.closures_tried);
    for (i, (why, n)) in refused.iter().enumerate() {
        out += if i == 0 { ": " } else { ", " };
        out += &format!("{n} {}", why.replace('_', " "));
    }
    if room.closures_kept_out > 0 {
        out += &format!("; {} verified, kept out", room.closures_kept_out);
    }
    if room.closures_switched_off > 0 {
        out += &format!("; {} switched off", room.closures_switched_off);
    }
    out
}

/// Cells within [`BUMP_MARK_RADIUS_M`] of each contact become occupied.
fn mark_bumps(grid: &mut OccupancyGrid, bumps_m: &[(f64, f64)]) {
    for &(x, y) in bumps_m {
        for (cx, cy) in grid.cells_in_disc(x, y, BUMP_MARK_RADIUS_M) {
            grid.set(cx, cy, crate::map::OCCUPIED);
        }
    }
}

impl<'a> Action<Ctx<'a>> for MapRoom {
    fn on_start(&mut self, ctx: &mut Ctx<'a>) -> Status {
        self.reason = None;
        // The new map's frame is here; `goto start` keeps meaning the start.
        let here = ctx.pose();
        ctx.nav.start_pose = relative(here, ctx.nav.start_pose);
        ctx.nav.frame_in_truth = compose(ctx.nav.frame_in_truth, here);
        ctx.nav.set_pose(Pose2::default());
        self.raw_odom = Pose2::default();
        self.last_set = Pose2::default();
        self.truth_origin = ctx.link.robot.true_pose();
        self.scan_truth.clear();
        self.mapper = Some(ctx.nav.modules.mapper(MapperStart {
            max_width_m: self.max_width_m,
            max_height_m: self.max_height_m,
            clear_no_return_m: ctx.settings.profile.lidar.reliable_range_m,
            match_range_m: ctx.settings.profile.lidar.match_range_m,
            beyond_reliable_weight: ctx.settings.profile.lidar.beyond_reliable_weight,
        }));
        self.map = None;
        self.excluded.clear();
        self.tried.clear();
        self.bumps_m.clear();
        self.goals_reached = 0;
        self.distance_m = 0.0;
        self.started_s = ctx.link.robot.now_s();
        self.state = State::LookRound {
            turned_rad: 0.0,
            last_heading_rad: 0.0,
        };
        ctx.nav.mapping = true;
        ctx.nav.floor.mapping = None;
        ctx.nav.latest_scan = None;
        Status::Running
    }

    fn on_running(&mut self, ctx: &mut Ctx<'a>) -> Status {
        self.tick(ctx)
    }

    fn on_halted(&mut self, ctx: &mut Ctx<'a>) {
        ctx.stop();
        ctx.nav.mapping = false;
        ctx.nav.floor.mapping = None;
        self.mapper = None;
        self.state = State::Choose;
    }

    fn name(&self) -> String {
        format!("map room {} m x {} m", self.max_width_m, self.max_height_m)
    }

    fn failure_reason(&self) -> Option<String> {
        self.reason.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::FREE;

    #[test]
    fn a_bump_marks_a_disc_and_nothing_else() {
        let mut g = OccupancyGrid::filled(40, 40, 0.05, FREE);
        let at = g.cell_to_world(20, 20);
        mark_bumps(&mut g, &[at, (-5.0, -5.0)]);
        let r = (BUMP_MARK_RADIUS_M / 0.05).ceil() as usize;
        assert!(g.is_occupied(20, 20));
        assert!(g.is_occupied(20 + r, 20) && g.is_occupied(20, 20 - r));
        assert!(!g.is_occupied(20 + r, 20 + r), "a disc, not a square");
        assert!(!g.is_occupied(20 + r + 1, 20));
        let occupied = (0..40)
            .flat_map(|y| (0..40).map(move |x| (x, y)))
            .filter(|&(x, y)| g.is_occupied(x, y))
            .count();
        assert!(occupied < 40, "only round the contact: {occupied} cells");
    }
}
