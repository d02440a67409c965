//! `ExecContext`: what the behaviour tree is ticked with during a run. It
//! holds the `Robot` (the only way to the world), the map bundle, the pose
//! estimate, and the run's records, and turns every node status change into
//! a trace line and a step status.

use super::record::{Reading, RunDir, StepRecord, StepStatus};
use crate::bt::{Blackboard, Context, NodeId, Status, StatusChange};
use crate::bundle::Bundle;
use crate::localize::{ReversalInterlock, WheelOdometry};
use crate::plan::ObstacleLayer;
use crate::profile::RobotProfile;
use crate::robot::{Pose2, Robot};
use std::collections::HashMap;

/// The blackboard key of the sensor a `for each sensor` is at.
pub const CURRENT_SENSOR: &str = "sensor";
/// Size of the obstacle a bumper contact puts in the obstacle layer. Not in the seed.
pub const BUMP_OBSTACLE_RADIUS_M: f64 = 0.15;
/// How long to reverse after a contact, at the slowest reliable speed (≈ 0.2 m). Not in the seed.
pub const BACK_OFF_S: f64 = 1.5;

pub struct ExecContext<'a> {
    pub robot: &'a mut dyn Robot,
    /// The map bundle the mission runs on; `map room` replaces it with the
    /// map it built.
    pub bundle: std::rc::Rc<Bundle>,
    pub profile: &'a RobotProfile,
    pub speed_limit_mps: f64,
    pub control_dt_s: f64,
    pub blackboard: Blackboard,
    pub odometry: WheelOdometry,
    /// Wheel speeds last commanded: their signs give the direction-blind
    /// encoders a direction.
    pub commanded_mps: (f64, f64),
    pub interlock: ReversalInterlock,
    pub obstacles: ObstacleLayer,
    /// Where the mission began (`goto start`).
    pub start_pose: Pose2,
    pub max_cross_track_error_m: f64,
    /// The latest cross-track error of a goto, for the trace.
    pub cross_track_error_m: f64,
    pub readings: Vec<Reading>,
    pub logs: Vec<String>,
    pub run: &'a mut RunDir,
    /// Node name → step index in `steps`, for the outermost node of each step.
    pub step_of_node: HashMap<String, usize>,
    pub steps: Vec<StepRecord>,
    /// The step shown on the progress line.
    pub current_step: Option<usize>,
    /// Top-level steps that finished (done or skipped), for the checkpoint.
    pub finished_top_level: Vec<usize>,
    /// Sensors each top-level `for each sensor` has finished.
    pub visited_sensors: HashMap<usize, Vec<String>>,
    pub checkpoint_due: bool,
    /// See [`super::lower::Lowered::for_each_blocks`].
    pub for_each_blocks: HashMap<String, (usize, String)>,
    /// The lidar saw something the map does not hold since the last check.
    pub obstacles_changed: bool,
    /// While set (`map room`, `localize`), the run loop leaves each scan in
    /// `latest_scan` for the action instead of matching it to the bundle's map.
    pub mapping: bool,
    pub latest_scan: Option<crate::robot::LaserScan>,
    /// `map room` replaced the bundle: the run loop rebuilds what it derives from it.
    pub bundle_changed: bool,
    /// The simulator's true layout, for scoring a built map; `None` on hardware.
    pub truth_layout: Option<std::rc::Rc<crate::map::OccupancyGrid>>,
    /// What each `map room` built.
    pub mapped: Vec<super::explore::MappedRoom>,
    /// The pose of the estimate's frame in the simulator's world frame:
    /// identity on a bundle's map; where `map room` began on a map it built.
    pub frame_in_truth: Pose2,
}

impl ExecContext<'_> {
    pub fn pose(&self) -> Pose2 {
        self.odometry.pose()
    }

    /// The path follower's settings for this robot and mission speed.
    pub fn follower_params(&self) -> crate::control::follower::FollowerParams {
        crate::control::follower::FollowerParams {
            max_wheel_speed_mps: self.speed_limit_mps.min(self.profile.max_speed_mps()),
            wheel_base_m: self.profile.wheel_base_m,
            waypoint_threshold_m: self.profile.control.waypoint_threshold_m,
            nominal_period_s: self.control_dt_s,
            ..Default::default()
        }
    }

    /// Note the cross-track error of this control period: where there is
    /// ground truth (the simulator), the true robot's distance from the
    /// planned path, else the follower's own figure.
    pub fn record_cross_track(&mut self, path: &[(f64, f64)], follower_xte_m: f64) {
        let xte = match self.true_pose() {
            Some(t) => crate::control::follower::cross_track_error_m(path, t.x_m, t.y_m),
            None => follower_xte_m,
        };
        if xte.is_finite() {
            self.cross_track_error_m = xte;
            self.max_cross_track_error_m = self.max_cross_track_error_m.max(xte);
        }
    }

    /// A bumper contact: something the lidar cannot see (lower than its
    /// scan plane) is just ahead. Stop, put it in the obstacle layer, trace it.
    pub fn mark_bump(&mut self) {
        let (pose, now) = (self.pose(), self.robot.now_s());
        let ahead = self.profile.footprint_radius_m + BUMP_OBSTACLE_RADIUS_M / 2.0;
        let (bx, by) = (
            pose.x_m + ahead * pose.theta_rad.cos(),
            pose.y_m + ahead * pose.theta_rad.sin(),
        );
        self.obstacles
            .mark_disc(&self.bundle.map.grid, bx, by, BUMP_OBSTACLE_RADIUS_M);
        self.run
            .trace(&serde_json::json!({ "t": now, "event": "bump", "x_m": bx, "y_m": by }));
        self.stop();
    }

    /// Reverse at the slowest speed the wheel PIDs hold.
    pub fn back_off(&mut self) {
        let v = self.profile.min_reliable_speed_kmh / 3.6;
        self.drive(-v, -v);
    }

    /// Ground truth in the estimate's frame (the simulator only).
    pub fn true_pose(&self) -> Option<Pose2> {
        self.robot
            .true_pose()
            .map(|t| crate::slam::se2::relative(self.frame_in_truth, t))
    }

    /// Command wheel speeds through the reversal interlock
    /// ([`ReversalInterlock`]: the seed's encoders cannot sense direction).
    pub fn drive(&mut self, left_mps: f64, right_mps: f64) {
        let (left, right) = self.interlock.command(left_mps, right_mps);
        self.commanded_mps = (left, right);
        self.robot.set_wheel_speeds(left, right);
    }

    pub fn stop(&mut self) {
        self.robot.stop();
        self.commanded_mps = (0.0, 0.0);
    }

    /// Read the encoders into the pose estimate.
    pub fn update_odometry(&mut self) {
        let (l, r) = self.commanded_mps;
        let ticks = self.robot.encoders();
        self.interlock.observe(ticks);
        self.odometry.update(ticks, l, r);
    }

    /// Whether a path (map points) passes through a detected obstacle,
    /// checked only when the lidar has added any since the last call.
    pub fn path_blocked(&mut self, points: &[(f64, f64)]) -> bool {
        if !std::mem::take(&mut self.obstacles_changed) {
            return false;
        }
        let mut t = self.bundle.traversable.clone();
        self.obstacles.apply(
            &mut t,
            crate::plan::Footprint {
                radius_m: self.profile.footprint_radius_m,
            },
        );
        let grid = &self.bundle.map.grid;
        points.iter().any(|&(x, y)| {
            grid.world_to_cell(x, y).is_some_and(|(cx, cy)| {
                !t.is_free(cx, cy) && self.bundle.traversable.is_free(cx, cy)
            })
        })
    }

    pub fn current_sensor(&mut self) -> Option<String> {
        self.blackboard.get(CURRENT_SENSOR).map(str::to_string)
    }

    fn top_level_index(&self, step: usize) -> Option<usize> {
        let id = &self.steps[step].id;
        (!id.contains('.'))
            .then(|| id.parse::<usize>().ok().map(|n| n - 1))
            .flatten()
    }
}

impl Context for ExecContext<'_> {
    fn now_s(&self) -> f64 {
        self.robot.now_s()
    }

    fn blackboard(&mut self) -> &mut Blackboard {
        &mut self.blackboard
    }

    fn on_status_change(&mut self, change: &StatusChange<'_>) {
        let t = self.robot.now_s();
        self.run.trace(&serde_json::json!({
            "t": t, "event": "status", "node": change.node.0, "name": change.name,
            "from": change.from.map(status_name), "to": status_name(change.to), "reason": change.reason,
        }));
        if change.to != Status::Running
            && let Some((top, _)) = self.for_each_blocks.get(change.name)
            && let Some(sensor) = self.blackboard.get(CURRENT_SENSOR)
        {
            self.visited_sensors
                .entry(*top)
                .or_default()
                .push(sensor.to_string());
            self.checkpoint_due = true;
        }
        let Some(&i) = self.step_of_node.get(change.name) else {
            return;
        };
        let rec = &mut self.steps[i];
        match change.to {
            Status::Running => {
                rec.status = StepStatus::Running;
                rec.runs += 1;
                self.current_step = Some(i);
            }
            Status::Success => {
                rec.status = if change.skipped() {
                    StepStatus::Skipped
                } else {
                    StepStatus::Done
                };
                rec.reason = change.reason.map(str::to_string);
            }
            Status::Failure => {
                rec.status = StepStatus::Failed;
                rec.reason = change.reason.map(str::to_string);
            }
        }
        if change.from.is_none() && change.to != Status::Running {
            rec.runs += 1;
        }
        let failed = rec.status == StepStatus::Failed;
        if change.to != Status::Running {
            if let Some(top) = self.top_level_index(i)
                && !failed
            {
                self.finished_top_level.push(top);
            }
            self.checkpoint_due = true;
        }
    }

    fn on_halted(&mut self, node: NodeId, name: &str) {
        let t = self.robot.now_s();
        self.run
            .trace(&serde_json::json!({ "t": t, "event": "halted", "node": node.0, "name": name }));
        if let Some(&i) = self.step_of_node.get(name)
            && self.steps[i].status == StepStatus::Running
        {
            self.steps[i].status = StepStatus::NotStarted;
        }
    }
}

pub fn status_name(s: Status) -> &'static str {
    match s {
        Status::Running => "running",
        Status::Success => "success",
        Status::Failure => "failure",
    }
}
