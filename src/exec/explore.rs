//! `map room`: frontier-based exploration (Yamauchi 1997) with SLAM running.
//! The robot drives to the nearest reachable frontier, looks round, and
//! repeats until no frontier is left inside the size limit; then the map is
//! saved as a ROS bundle and becomes the mission's map for the steps after.
//!
//! The new map's frame is where the robot stood when `map room` began.
//! In the simulator the map is scored against the true layout.

use super::actions::{PATH_STEP_M, nearest_free};
use super::context::{BACK_OFF_S, ExecContext};
use crate::bt::{Action, Status};
use crate::bundle::Bundle;
use crate::control::follower::PathFollower;
use crate::localize::odometry::wrap_angle;
use crate::map::{Map, OccupancyGrid};
use crate::places::Places;
use crate::plan::frontier::{ExploreParams, explorable, reachable_frontiers};
use crate::plan::{densify, grid_astar, shortcut};
use crate::robot::Pose2;
use crate::slam::mapper::{Mapper, MapperOptions};
use crate::slam::occupancy::LogOddsGrid;
use crate::slam::preprocess::PreprocessOptions;
use crate::slam::se2::{compose, relative};
use std::path::PathBuf;

/// Rebuild the map and re-check the goal this often while driving. Not in the seed.
const REPLAN_EVERY_S: f64 = 3.0;
/// No progress toward a goal for this long: give it up. Not in the seed.
const STUCK_AFTER_S: f64 = 15.0;
/// Exploration gives up after this much robot time. Not in the seed.
const MAX_EXPLORE_S: f64 = 1800.0;
/// Turn on the spot at each goal, to see behind (the lidar covers 240°).
const LOOK_ROUND_RAD: f64 = std::f64::consts::TAU;
/// Keyframe and submap settings while exploring (see `on_start`). Not in the seed.
const EXPLORE_KEYFRAME_ANGLE_RAD: f64 = 0.5;
const EXPLORE_SUBMAP_KEYFRAMES: usize = 20;
const EXPLORE_SUBMAP_NEARBY_M: f64 = 2.0;
const EXPLORE_MAX_CORRECTION_M: f64 = 0.25;
const EXPLORE_MAX_CORRECTION_RAD: f64 = 0.2;
const EXPLORE_MIN_POSE_CONSTRAINT: f64 = 0.02;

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
    pub goals_reached: usize,
    pub exploration_s: f64,
    /// Against the simulator's true layout; absent on hardware.
    pub agreement: Option<crate::map::compare::Agreement>,
}

pub struct MapRoom {
    pub max_width_m: f64,
    pub max_height_m: f64,
    pub save_to: Option<PathBuf>,
    mapper: Option<Box<Mapper>>,
    /// Wheel odometry alone, in the new map's frame: the mapper's prior.
    raw_odom: Pose2,
    /// The estimate as last set from the mapper.
    last_set: Pose2,
    /// The robot's true pose when exploration began (simulator only).
    truth_origin: Option<Pose2>,
    map: Option<OccupancyGrid>,
    /// The map while exploring: each scan cast at its pose as it comes;
    /// recast from all scans after a loop closure moves the poses.
    live: Option<LogOddsGrid>,
    recast: bool,
    excluded: Vec<(f64, f64)>,
    goals_reached: usize,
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
        follower: Box<PathFollower>,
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
            map: None,
            live: None,
            recast: false,
            excluded: Vec::new(),
            goals_reached: 0,
            last_bump: None,
            wedged_bumps: 0,
            started_s: 0.0,
            state: State::Choose,
            reason: None,
        }
    }

    fn fail(&mut self, ctx: &mut Ctx, reason: String) -> Status {
        ctx.stop();
        ctx.mapping = false;
        self.mapper = None;
        self.reason = Some(reason);
        Status::Failure
    }

    /// Feed the latest scan to SLAM and put its pose estimate into the context.
    fn map_scan(&mut self, ctx: &mut Ctx) {
        let Some(scan) = ctx.latest_scan.take() else {
            return;
        };
        let Some(mapper) = self.mapper.as_mut() else {
            return;
        };
        let moved = relative(self.last_set, ctx.pose());
        self.raw_odom = compose(self.raw_odom, moved);
        let report = mapper.add_scan(Some(self.raw_odom), &scan);
        let pose = mapper.pose();
        ctx.odometry.reset_to(pose);
        self.last_set = ctx.pose();
        if report.closures_accepted > 0 {
            self.recast = true;
        } else if let Some(live) = self.live.as_mut() {
            mapper.cast_last(live);
        }
    }

    fn rebuild(&mut self) {
        let Some(mapper) = &self.mapper else { return };
        if self.recast || self.live.is_none() {
            let (w, h) = (self.max_width_m, self.max_height_m);
            let mut live = LogOddsGrid::covering([-w, -h], [w, h], &mapper.options().occupancy);
            mapper.cast_all(&mut live);
            self.live = Some(live);
            self.recast = false;
        }
        self.map = self.live.as_ref().map(LogOddsGrid::to_grid);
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
        let t = explorable(grid, ctx.profile.footprint_radius_m);
        let clear = rest.iter().all(|&(x, y)| {
            grid.world_to_cell(x, y)
                .is_some_and(|(cx, cy)| t.is_free(cx, cy) || !grid.is_occupied(cx, cy))
        });
        let Some((gx, gy)) = grid.world_to_cell(goal_m.0, goal_m.1) else {
            return false;
        };
        let reach = (ctx.profile.footprint_radius_m / grid.resolution_m).ceil() as isize + 2;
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
        self.rebuild();
        let Some(grid) = self.map.as_ref() else {
            return Status::Running; // no scan yet
        };
        let pose = ctx.pose();
        let radius = ctx.profile.footprint_radius_m;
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
            ..ExploreParams::new(radius)
        };
        let frontiers = reachable_frontiers(grid, from, &params);
        let Some(f) = frontiers.first() else {
            return self.finish(ctx);
        };
        let goal_m = f.goal_m;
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
        let params = ctx.follower_params();
        let now = ctx.robot.now_s();
        match PathFollower::new(points, params) {
            Ok(follower) => {
                let d = ((goal_m.0 - pose.x_m).powi(2) + (goal_m.1 - pose.y_m).powi(2)).sqrt();
                self.state = State::Following {
                    follower: Box::new(follower),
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
        let now = ctx.robot.now_s();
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
        if ctx.robot.bumper_pressed() && !matches!(self.state, State::BackingOff { .. }) {
            // Something below the lidar: this goal is not for us.
            if let State::Following { goal_m, .. } = &self.state {
                self.excluded.push(*goal_m);
            }
            ctx.stop();
            ctx.run.trace(
                &serde_json::json!({ "t": now, "event": "bump", "x_m": pose.x_m, "y_m": pose.y_m }),
            );
            let wedged = self.last_bump.is_some_and(|(x, y, t)| {
                (x - pose.x_m).hypot(y - pose.y_m) < WEDGED_WITHIN_M && now - t < WEDGED_WITHIN_S
            });
            self.last_bump = Some((pose.x_m, pose.y_m, now));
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
                    let v = ctx.profile.min_reliable_speed_kmh / 3.6;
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
                    let w = (ctx.profile.min_reliable_speed_kmh / 3.6).max(0.15);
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
                let cmd = follower.update(pose.x_m, pose.y_m, pose.theta_rad, ctx.control_dt_s);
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
                if now >= *replan_at_s {
                    // The map grew: keep going while the goal still faces a
                    // frontier and the rest of the path is clear; else choose
                    // again (switching goals on every replan makes the robot
                    // turn back and forth, and turns are where SLAM drifts).
                    *replan_at_s = now + REPLAN_EVERY_S;
                    let (goal, rest) =
                        (*goal_m, follower.path()[follower.target_index()..].to_vec());
                    self.rebuild();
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
        mapper.finish();
        let grid = mapper.build_map();
        ctx.odometry.reset_to(mapper.pose());
        ctx.mapping = false;
        let agreement = match (&ctx.truth_layout, self.truth_origin) {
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
        let t = ctx.robot.now_s();
        let room = MappedRoom {
            saved_to: self.save_to.as_ref().map(|p| p.display().to_string()),
            width_m: grid.width_m(),
            height_m: grid.height_m(),
            scans: mapper.stats.scans,
            keyframes: mapper.keyframes(),
            loop_closures: mapper.stats.closures.len(),
            goals_reached: self.goals_reached,
            exploration_s: t - self.started_s,
            agreement,
        };
        let scored = agreement.map_or(String::new(), |a| {
            format!(
                "; against the true layout: {:.1} % of cells agree, free-space IoU {:.3}, {:.1} % of walls found",
                100.0 * a.agreement,
                a.free_iou,
                100.0 * a.walls_found
            )
        });
        ctx.logs.push(format!(
            "[{t:.1} s] map room: {:.1} m x {:.1} m mapped from {} scans in {:.0} s, {} loop closures{}{scored}",
            room.width_m,
            room.height_m,
            room.scans,
            room.exploration_s,
            room.loop_closures,
            room.saved_to
                .as_ref()
                .map_or(String::new(), |p| format!(", saved to {p}")),
        ));
        ctx.run
            .trace(&serde_json::json!({ "t": t, "event": "map_room_done", "room": room }));
        ctx.mapped.push(room);
        let path = self
            .save_to
            .clone()
            .unwrap_or_else(|| ctx.bundle.path.clone());
        ctx.bundle = std::rc::Rc::new(Bundle::new(
            path,
            map,
            Places::default(),
            ctx.profile.footprint_radius_m,
        ));
        ctx.bundle_changed = true;
        Status::Success
    }
}

impl<'a> Action<Ctx<'a>> for MapRoom {
    fn on_start(&mut self, ctx: &mut Ctx<'a>) -> Status {
        self.reason = None;
        // The new map's frame is here; `goto start` keeps meaning the start.
        let here = ctx.pose();
        ctx.start_pose = relative(here, ctx.start_pose);
        ctx.frame_in_truth = compose(ctx.frame_in_truth, here);
        ctx.odometry.reset_to(Pose2::default());
        self.raw_odom = Pose2::default();
        self.last_set = Pose2::default();
        self.truth_origin = ctx.robot.true_pose();
        // In-place spins are where scan-to-submap matching drifts in heading:
        // keyframes by angle would fill the submap with the spin's own
        // (drifting) views, pushing out the ones that anchor it.
        let opts = MapperOptions {
            keyframe_angle_rad: EXPLORE_KEYFRAME_ANGLE_RAD,
            submap_keyframes: EXPLORE_SUBMAP_KEYFRAMES,
            submap_nearby_m: EXPLORE_SUBMAP_NEARBY_M,
            // At 10 scans a second and ≤ 3 km/h the robot moves ≤ 9 cm a
            // scan: a bigger correction is a wrong match (often right after
            // a bumper contact, when the wheels slip).
            max_correction_m: EXPLORE_MAX_CORRECTION_M,
            max_correction_rad: EXPLORE_MAX_CORRECTION_RAD,
            // In open space the view may be one pillar or one wall: a match
            // that does not pin the pose slides, and the heading drifts with
            // it. Keep the odometry instead. Over 5 seeds in the plant and
            // the seed room, 0.02 took the mean max pose error from 1.8 m
            // and 2.6 m to 1.1 m and 1.3 m (0.005 and 0.05 did worse).
            min_pose_constraint: EXPLORE_MIN_POSE_CONSTRAINT,
            // A beam with no return says the room is open that far: in a
            // 10 m room the 3.5 m lidar sees no wall from the middle, and
            // without this the middle stays unknown until driven through.
            preprocess: PreprocessOptions {
                clear_no_return_m: ctx.profile.lidar.reliable_range_m,
                ..PreprocessOptions::default()
            },
            ..MapperOptions::default()
        };
        self.mapper = Some(Box::new(Mapper::new(opts)));
        self.map = None;
        self.live = None;
        self.recast = false;
        self.excluded.clear();
        self.goals_reached = 0;
        self.started_s = ctx.robot.now_s();
        self.state = State::LookRound {
            turned_rad: 0.0,
            last_heading_rad: 0.0,
        };
        ctx.mapping = true;
        ctx.latest_scan = None;
        Status::Running
    }

    fn on_running(&mut self, ctx: &mut Ctx<'a>) -> Status {
        self.tick(ctx)
    }

    fn on_halted(&mut self, ctx: &mut Ctx<'a>) {
        ctx.stop();
        ctx.mapping = false;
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
