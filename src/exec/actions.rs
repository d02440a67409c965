//! The action nodes of a mission: long actions are stateful (start /
//! running / halted) and ticked at the control rate. An action whose module
//! is not built yet fails with "not available yet" instead of pretending.

use super::context::{BACK_OFF_S, ExecContext};
use super::record::Reading;
use crate::bt::{Action, Status};
use crate::bundle::CLEARANCE_MARGIN_M;
use crate::control::follower::PathFollower;
use crate::localize::odometry::wrap_angle;
use crate::mission::plan::{BleTarget, Goal};
use crate::plan::{Footprint, densify, grid_astar, shortcut, smooth};
use crate::robot::BlePoll;

/// Path points handed to the follower, at most this far apart.
pub(super) const PATH_STEP_M: f64 = 0.1;
/// A goto that makes no progress for this long has failed. Not in the seed.
const STUCK_AFTER_S: f64 = 20.0;
/// Bumper contacts a goto survives (each one backs off and re-plans). Not in the seed.
const MAX_BUMPS: u32 = 3;
/// Heading tolerance when a goto asks for a final heading. Not in the seed.
const HEADING_TOLERANCE_RAD: f64 = 3.0 * std::f64::consts::PI / 180.0;

type Ctx<'a> = ExecContext<'a>;

pub struct Goto {
    pub goal: Goal,
    pub label: String,
    state: GotoState,
    heading_rad: Option<f64>,
    reason: Option<String>,
    bumps: u32,
}

enum GotoState {
    Idle,
    /// Backing away from a bumper contact until this time.
    BackingOff {
        until_s: f64,
    },
    Following {
        follower: Box<PathFollower>,
        target: (f64, f64),
        best_remaining_m: f64,
        progress_at_s: f64,
    },
    Turning {
        heading_rad: f64,
    },
}

impl Goto {
    pub fn new(goal: Goal, label: String) -> Goto {
        Goto {
            goal,
            label,
            state: GotoState::Idle,
            heading_rad: None,
            reason: None,
            bumps: 0,
        }
    }

    fn fail(&mut self, ctx: &mut Ctx, reason: String) -> Status {
        ctx.stop();
        self.state = GotoState::Idle;
        self.reason = Some(reason);
        Status::Failure
    }

    /// Where this goal lies now, in map coordinates.
    fn target(&self, ctx: &mut Ctx) -> Result<((f64, f64), Option<f64>), String> {
        let here = ctx.pose();
        match &self.goal {
            Goal::Place(p) => Ok(((p.pose.x_m, p.pose.y_m), p.pose.heading_rad)),
            Goal::Pose(p) => Ok(((p.x_m, p.y_m), p.heading_rad)),
            Goal::Start => Ok((
                (ctx.start_pose.x_m, ctx.start_pose.y_m),
                Some(ctx.start_pose.theta_rad),
            )),
            Goal::Sensor { id, standoff_m } => {
                let id = match id {
                    Some(id) => id.clone(),
                    None => ctx
                        .current_sensor()
                        .ok_or("no current sensor: `goto sensor` outside `for each sensor`")?,
                };
                let s = ctx
                    .bundle
                    .places
                    .sensor(&id)
                    .ok_or_else(|| format!("sensor `{id}` has no known position"))?;
                let (sx, sy) = (s.x_m, s.y_m);
                let stand = ctx
                    .bundle
                    .approach_point(sx, sy, *standoff_m, (here.x_m, here.y_m))
                    .ok_or_else(|| {
                        format!("no free place within {standoff_m} m of sensor `{id}`")
                    })?;
                // Face the sensor, so the camera sees it.
                Ok((stand, Some((sy - stand.1).atan2(sx - stand.0))))
            }
        }
    }

    /// Plan with the route planner (skeleton roadmap, max clearance) while
    /// the lidar has seen nothing the map lacks; otherwise, and where the
    /// roadmap fails, grid A* over the map with the obstacles seen so far:
    /// with a clearance margin where there is room for it, else with the bare
    /// footprint. The turn points are smoothed by a cubic spline.
    fn plan(&self, ctx: &mut Ctx, target: (f64, f64)) -> Result<Vec<(f64, f64)>, String> {
        let grid = &ctx.bundle.map.grid;
        let here = ctx.pose();
        let from = grid.world_to_cell(here.x_m, here.y_m).ok_or_else(|| {
            format!(
                "the robot ({:.2}, {:.2}) is off the map",
                here.x_m, here.y_m
            )
        })?;
        let to = grid.world_to_cell(target.0, target.1).ok_or_else(|| {
            format!(
                "{} ({:.2}, {:.2}) is off the map",
                self.label, target.0, target.1
            )
        })?;
        let planner = ctx.bundle.planner();
        let finish = |turns: Vec<(usize, usize)>, t: &crate::plan::Traversability| {
            let mut points: Vec<(f64, f64)> = turns
                .iter()
                .map(|&(cx, cy)| grid.cell_to_world(cx, cy))
                .collect();
            if let Some(first) = points.first_mut() {
                *first = (here.x_m, here.y_m);
            }
            if let Some(last) = points.last_mut() {
                *last = target;
            }
            densify(
                &smooth(&points, PATH_STEP_M, t, |x, y| grid.world_to_cell(x, y)),
                PATH_STEP_M,
            )
        };
        if ctx.obstacles.count() == 0
            && let Some(start) = nearest_free(&planner.traversable, from)
            && let Ok(p) = planner.plan(start, to)
        {
            return Ok(finish(p.turns, &planner.traversable));
        }
        let radius = ctx.profile.footprint_radius_m;
        let mut last_err = String::new();
        for (base, r) in [
            (&planner.traversable, radius + CLEARANCE_MARGIN_M),
            (&ctx.bundle.traversable, radius),
        ] {
            let mut t = base.clone();
            ctx.obstacles.apply(&mut t, Footprint { radius_m: r });
            // The robot may stand a little inside the inflated zone (a tight
            // dock, a margin): search from the nearest free cell.
            let Some(start) = nearest_free(&t, from) else {
                last_err = "the robot is boxed in: no free cell near it".into();
                continue;
            };
            if !t.is_free(to.0, to.1) {
                let why = if base.is_free(to.0, to.1) {
                    " (an obstacle the map does not show is in the way)"
                } else {
                    ""
                };
                last_err = format!(
                    "{} ({:.2}, {:.2}) is blocked{why}",
                    self.label, target.0, target.1
                );
                continue;
            }
            let Some(path) = grid_astar(&t, start, to) else {
                let why = if ctx.obstacles.count() > 0 {
                    ": blocked by obstacles the map does not show"
                } else {
                    ""
                };
                last_err = format!("no path to {}{why}", self.label);
                continue;
            };
            let turns = shortcut(&t, &path.cells);
            return Ok(finish(turns, &t));
        }
        Err(last_err)
    }

    fn start_following(&mut self, ctx: &mut Ctx) -> Status {
        let (target, heading) = match self.target(ctx) {
            Ok(t) => t,
            Err(e) => return self.fail(ctx, e),
        };
        let path = match self.plan(ctx, target) {
            Ok(p) => p,
            Err(e) => return self.fail(ctx, e),
        };
        let params = ctx.follower_params();
        let remaining = path_length(&path);
        let now = ctx.robot.now_s();
        let follower = match PathFollower::new(path, params) {
            Ok(f) => Box::new(f),
            Err(e) => {
                return self.fail(
                    ctx,
                    format!("cannot follow the path to {}: {e}", self.label),
                );
            }
        };
        self.state = GotoState::Following {
            follower,
            target,
            best_remaining_m: remaining,
            progress_at_s: now,
        };
        self.heading_rad = heading;
        Status::Running
    }

    fn follow(&mut self, ctx: &mut Ctx) -> Status {
        let pose = ctx.pose();
        let now = ctx.robot.now_s();
        if ctx.robot.bumper_pressed() && !matches!(self.state, GotoState::BackingOff { .. }) {
            // Something the lidar cannot see (lower than its scan plane):
            // remember it, back off, and plan around it.
            self.bumps += 1;
            if self.bumps > MAX_BUMPS {
                return self.fail(
                    ctx,
                    format!(
                        "bumped into something {} times on the way to {}; last at ({:.2}, {:.2})",
                        self.bumps, self.label, pose.x_m, pose.y_m
                    ),
                );
            }
            ctx.mark_bump();
            self.state = GotoState::BackingOff {
                until_s: now + BACK_OFF_S,
            };
            return Status::Running;
        }
        let next = match &mut self.state {
            GotoState::Idle => return self.start_following(ctx),
            GotoState::BackingOff { until_s } => {
                if now >= *until_s {
                    Next::Replan
                } else {
                    ctx.back_off();
                    Next::Continue
                }
            }
            GotoState::Following {
                follower,
                target,
                best_remaining_m,
                progress_at_s,
            } => {
                let cmd = follower.update(pose.x_m, pose.y_m, pose.theta_rad, ctx.control_dt_s);
                ctx.record_cross_track(follower.path(), cmd.cross_track_error_m);
                let remaining =
                    ((target.0 - pose.x_m).powi(2) + (target.1 - pose.y_m).powi(2)).sqrt();
                if remaining < *best_remaining_m - 0.05 {
                    *best_remaining_m = remaining;
                    *progress_at_s = now;
                }
                if cmd.done {
                    Next::Arrived
                } else if now - *progress_at_s > STUCK_AFTER_S {
                    Next::Fail(format!(
                        "stuck at ({:.2}, {:.2}): no progress toward {} for {STUCK_AFTER_S} s",
                        pose.x_m, pose.y_m, self.label
                    ))
                } else {
                    ctx.drive(cmd.left_mps, cmd.right_mps);
                    let rest =
                        &follower.path()[follower.target_index().min(follower.path().len())..];
                    if ctx.path_blocked(rest) {
                        Next::Replan
                    } else {
                        Next::Continue
                    }
                }
            }
            GotoState::Turning { heading_rad } => {
                let err = wrap_angle(*heading_rad - pose.theta_rad);
                if err.abs() < HEADING_TOLERANCE_RAD {
                    Next::Done
                } else {
                    // Turn on the spot, slowing into the heading; the seed's
                    // wheel PIDs struggle below 0.5 km/h, so no wheel goes slower.
                    let min = ctx.profile.min_reliable_speed_kmh / 3.6;
                    let w = (err.abs() * ctx.profile.wheel_base_m / 2.0)
                        .clamp(min, ctx.speed_limit_mps.max(min))
                        * err.signum();
                    ctx.drive(-w, w);
                    Next::Continue
                }
            }
        };
        match next {
            Next::Continue => Status::Running,
            Next::Fail(reason) => self.fail(ctx, reason),
            Next::Replan => {
                ctx.stop();
                self.start_following(ctx)
            }
            Next::Arrived => {
                ctx.stop();
                match self.heading_rad {
                    Some(h) => {
                        self.state = GotoState::Turning { heading_rad: h };
                        Status::Running
                    }
                    None => self.finish(),
                }
            }
            Next::Done => {
                ctx.stop();
                self.finish()
            }
        }
    }

    fn finish(&mut self) -> Status {
        self.state = GotoState::Idle;
        Status::Success
    }
}

enum Next {
    Continue,
    Arrived,
    Done,
    Replan,
    Fail(String),
}

impl<'a> Action<Ctx<'a>> for Goto {
    fn on_start(&mut self, ctx: &mut Ctx<'a>) -> Status {
        self.reason = None;
        self.bumps = 0;
        self.start_following(ctx)
    }

    fn on_running(&mut self, ctx: &mut Ctx<'a>) -> Status {
        self.follow(ctx)
    }

    fn on_halted(&mut self, ctx: &mut Ctx<'a>) {
        ctx.stop();
        self.state = GotoState::Idle;
    }

    fn name(&self) -> String {
        format!("goto {}", self.label)
    }

    fn failure_reason(&self) -> Option<String> {
        self.reason.clone()
    }
}

pub(super) fn nearest_free(
    t: &crate::plan::Traversability,
    c: (usize, usize),
) -> Option<(usize, usize)> {
    if t.is_free(c.0, c.1) {
        return Some(c);
    }
    for r in 1..=10isize {
        for dy in -r..=r {
            for dx in -r..=r {
                let (x, y) = (c.0 as isize + dx, c.1 as isize + dy);
                if x >= 0 && y >= 0 && t.is_free(x as usize, y as usize) {
                    return Some((x as usize, y as usize));
                }
            }
        }
    }
    None
}

pub(super) fn path_length(p: &[(f64, f64)]) -> f64 {
    p.windows(2)
        .map(|w| ((w[1].0 - w[0].0).powi(2) + (w[1].1 - w[0].1).powi(2)).sqrt())
        .sum()
}

/// `read ble`: connect, read, keep the reading; fail after the timeout.
pub struct ReadBle {
    pub target: BleTarget,
    pub timeout_s: f64,
    deadline_s: f64,
    sensor: Option<String>,
    reason: Option<String>,
}

impl ReadBle {
    pub fn new(target: BleTarget, timeout_s: f64) -> ReadBle {
        ReadBle {
            target,
            timeout_s,
            deadline_s: 0.0,
            sensor: None,
            reason: None,
        }
    }

    fn address(&self, ctx: &mut Ctx) -> Result<(Option<String>, String), String> {
        match &self.target {
            BleTarget::Address { address } => Ok((
                ctx.bundle
                    .places
                    .sensor_by_address(address)
                    .map(|s| s.id.clone()),
                address.clone(),
            )),
            BleTarget::Sensor { id, address } => Ok((Some(id.clone()), address.clone())),
            BleTarget::Current => {
                let id = ctx
                    .current_sensor()
                    .ok_or("no current sensor: `read ble` outside `for each sensor`")?;
                let s = ctx
                    .bundle
                    .places
                    .sensor(&id)
                    .ok_or_else(|| format!("sensor `{id}` has no known BLE address"))?;
                Ok((Some(id), s.ble_address.clone()))
            }
        }
    }
}

impl<'a> Action<Ctx<'a>> for ReadBle {
    fn on_start(&mut self, ctx: &mut Ctx<'a>) -> Status {
        self.reason = None;
        match self.address(ctx) {
            Ok((sensor, address)) => {
                self.sensor = sensor;
                self.deadline_s = ctx.robot.now_s() + self.timeout_s;
                ctx.robot.ble_start_read(&address);
                Status::Running
            }
            Err(e) => {
                self.reason = Some(e);
                Status::Failure
            }
        }
    }

    fn on_running(&mut self, ctx: &mut Ctx<'a>) -> Status {
        match ctx.robot.ble_poll() {
            BlePoll::Done(reading) => {
                let sim_time_s = ctx.robot.now_s();
                ctx.readings.push(Reading {
                    sensor: self.sensor.clone(),
                    sim_time_s,
                    reading,
                });
                Status::Success
            }
            BlePoll::Failed(why) => {
                self.reason = Some(format!(
                    "BLE read of {} failed: {why}",
                    self.sensor.as_deref().unwrap_or("the sensor")
                ));
                Status::Failure
            }
            BlePoll::Pending if ctx.robot.now_s() >= self.deadline_s => {
                self.reason = Some(format!("no BLE reply within {} s", self.timeout_s));
                Status::Failure
            }
            BlePoll::Pending => Status::Running,
        }
    }

    fn on_halted(&mut self, _ctx: &mut Ctx<'a>) {}

    fn name(&self) -> String {
        match &self.target {
            BleTarget::Current => "read ble".into(),
            BleTarget::Sensor { id, .. } => format!("read ble of sensor \"{id}\""),
            BleTarget::Address { address } => format!("read ble of {address}"),
        }
    }

    fn failure_reason(&self) -> Option<String> {
        self.reason.clone()
    }
}

/// `wait`: stand still for a while.
pub struct Wait {
    pub duration_s: f64,
    until_s: f64,
}

impl Wait {
    pub fn new(duration_s: f64) -> Wait {
        Wait {
            duration_s,
            until_s: 0.0,
        }
    }
}

impl<'a> Action<Ctx<'a>> for Wait {
    fn on_start(&mut self, ctx: &mut Ctx<'a>) -> Status {
        ctx.stop();
        self.until_s = ctx.robot.now_s() + self.duration_s;
        self.on_running(ctx)
    }

    fn on_running(&mut self, ctx: &mut Ctx<'a>) -> Status {
        if ctx.robot.now_s() + 1e-9 >= self.until_s {
            Status::Success
        } else {
            Status::Running
        }
    }

    fn on_halted(&mut self, _ctx: &mut Ctx<'a>) {}

    fn name(&self) -> String {
        format!("wait {} s", self.duration_s)
    }
}

/// `log`: a line in the run's log.
pub struct Log {
    pub message: String,
}

impl<'a> Action<Ctx<'a>> for Log {
    fn on_start(&mut self, ctx: &mut Ctx<'a>) -> Status {
        let t = ctx.robot.now_s();
        ctx.logs.push(format!("[{t:.1} s] {}", self.message));
        ctx.run
            .trace(&serde_json::json!({ "t": t, "event": "log", "message": self.message }));
        Status::Success
    }

    fn on_running(&mut self, ctx: &mut Ctx<'a>) -> Status {
        self.on_start(ctx)
    }

    fn on_halted(&mut self, _ctx: &mut Ctx<'a>) {}

    fn name(&self) -> String {
        format!("log \"{}\"", self.message)
    }
}

/// An action whose module is not built yet: it fails, saying so.
pub struct NotAvailable {
    pub action: &'static str,
    pub needs: &'static str,
}

impl<'a> Action<Ctx<'a>> for NotAvailable {
    fn on_start(&mut self, ctx: &mut Ctx<'a>) -> Status {
        ctx.stop();
        Status::Failure
    }

    fn on_running(&mut self, ctx: &mut Ctx<'a>) -> Status {
        self.on_start(ctx)
    }

    fn on_halted(&mut self, _ctx: &mut Ctx<'a>) {}

    fn name(&self) -> String {
        self.action.to_string()
    }

    fn failure_reason(&self) -> Option<String> {
        Some(format!(
            "`{}` is not available yet: it needs {}, which rover does not have yet",
            self.action, self.needs
        ))
    }
}
