//! The action nodes of a mission: long actions are stateful (start /
//! running / halted) and ticked at the control rate.

use super::context::{BACK_OFF_S, ExecContext};
use super::record::Reading;
use crate::bt::{Action, Status};
use crate::localize::odometry::wrap_angle;
use crate::mission::plan::{BleTarget, Goal};
use crate::modules::follower::Follower;
use crate::robot::BlePoll;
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
        follower: Box<dyn Follower>,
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
                (ctx.nav.start_pose.x_m, ctx.nav.start_pose.y_m),
                Some(ctx.nav.start_pose.theta_rad),
            )),
            Goal::Sensor { id, standoff_m } => {
                let id = match id {
                    Some(id) => id.clone(),
                    None => ctx
                        .current_sensor()
                        .ok_or("no current sensor: `goto sensor` outside `for each sensor`")?,
                };
                let (sx, sy) = ctx
                    .sensor_position(&id)
                    .ok_or_else(|| format!("sensor `{id}` has no known position"))?;
                // Not where the lidar or the bumper found something the map lacks.
                let mut seen = ctx.nav.bundle.traversable.clone();
                ctx.nav.obstacles.apply(
                    &mut seen,
                    crate::plan::Footprint {
                        radius_m: ctx.settings.profile.footprint_radius_m,
                    },
                );
                let blocked = |cx: usize, cy: usize| !seen.is_free(cx, cy);
                let stand = ctx
                    .nav
                    .bundle
                    .approach_point_avoiding(sx, sy, *standoff_m, (here.x_m, here.y_m), &blocked)
                    .ok_or_else(|| {
                        format!("no free place within {standoff_m} m of sensor `{id}`")
                    })?;
                // Face the sensor, so the camera sees it.
                Ok((stand, Some((sy - stand.1).atan2(sx - stand.0))))
            }
        }
    }

    fn start_following(&mut self, ctx: &mut Ctx) -> Status {
        let (target, heading) = match self.target(ctx) {
            Ok(t) => t,
            Err(e) => return self.fail(ctx, e),
        };
        let radius = ctx.settings.profile.footprint_radius_m;
        let path = match ctx.nav.route(target, &self.label, radius) {
            Ok(p) => p,
            Err(e) => return self.fail(ctx, e),
        };
        let remaining = path_length(&path);
        let now = ctx.now_s();
        let points: Vec<[f64; 2]> = path.iter().step_by(5).map(|&(x, y)| [x, y]).collect();
        ctx.record.run.trace(&serde_json::json!({
            "t": now, "event": "route", "to": self.label, "points_m": points,
        }));
        ctx.record.mcap.path(now, &self.label, &path);
        let follower = match ctx.follower(path) {
            Ok(f) => f,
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
        let now = ctx.link.robot.now_s();
        if ctx.link.robot.bumper_pressed() && !matches!(self.state, GotoState::BackingOff { .. }) {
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
                let cmd = follower.update(pose, ctx.settings.control_dt_s);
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
                    let min = ctx.settings.profile.min_reliable_speed_kmh / 3.6;
                    let w = (err.abs() * ctx.settings.profile.wheel_base_m / 2.0)
                        .clamp(min, ctx.settings.speed_limit_mps.max(min))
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

pub(super) fn path_length(p: &[(f64, f64)]) -> f64 {
    p.windows(2)
        .map(|w| ((w[1].0 - w[0].0).powi(2) + (w[1].1 - w[0].1).powi(2)).sqrt())
        .sum()
}

/// `read ble`: connect, read, keep the reading; fail after the timeout.
///
/// A sensor the camera detected has no address yet: the robot, at its
/// standoff, listens for `PAIR_LISTEN_S` and pairs it with the strongest
/// advertised address of the bundle's inventory that no other sensor has
/// taken and no reading of this run came from. It must be clearly the
/// strongest and near; else the step fails, saying what it heard. An
/// address the bundle does not list is never connected to: it is logged.
pub struct ReadBle {
    pub target: BleTarget,
    pub timeout_s: f64,
    deadline_s: f64,
    sensor: Option<String>,
    reason: Option<String>,
    pairing: Option<Pairing>,
}

/// Listening before pairing a detected sensor.
struct Pairing {
    detected_id: String,
    until_s: f64,
    next_scan_s: f64,
    /// Address → (sum of RSSI, samples).
    heard: std::collections::BTreeMap<String, (f64, u32)>,
}

/// How long a pairing listens, and how often it scans. Rover's choices: 10
/// samples average the simulated radio's 2 dB noise down to 0.6 dB.
const PAIR_LISTEN_S: f64 = 1.0;
const PAIR_SCAN_PERIOD_S: f64 = 0.1;
/// The paired address must be at least this strong. With the simulated
/// radio's path loss (−59 dBm at 1 m, exponent 2.2) a sensor at the 0.8 m
/// standoff gives −57 dBm and −62 dBm is 1.4 m: a sensor 2 m behind a blue
/// bin (−66 dBm) is not taken for the bin in front of the robot.
const PAIR_MIN_RSSI_DBM: f64 = -62.0;
/// ... and this much stronger than the next candidate.
const PAIR_MARGIN_DB: f64 = 3.0;

enum Resolved {
    Address {
        sensor: Option<String>,
        address: String,
    },
    /// A detected sensor with no address yet.
    Pair(String),
}

impl ReadBle {
    pub fn new(target: BleTarget, timeout_s: f64) -> ReadBle {
        ReadBle {
            target,
            timeout_s,
            deadline_s: 0.0,
            sensor: None,
            reason: None,
            pairing: None,
        }
    }

    fn resolve(&self, ctx: &mut Ctx) -> Result<Resolved, String> {
        match &self.target {
            BleTarget::Address { address } => Ok(Resolved::Address {
                sensor: ctx
                    .nav
                    .bundle
                    .places
                    .sensor_by_address(address)
                    .map(|s| s.id.clone()),
                address: address.clone(),
            }),
            BleTarget::Sensor { id, address } => Ok(Resolved::Address {
                sensor: Some(id.clone()),
                address: address.clone(),
            }),
            BleTarget::Current => {
                let id = ctx
                    .current_sensor()
                    .ok_or("no current sensor: `read ble` outside `for each sensor`")?;
                if let Some(s) = ctx.nav.bundle.places.sensor(&id) {
                    return Ok(Resolved::Address {
                        sensor: Some(id),
                        address: s.ble_address.clone(),
                    });
                }
                match ctx.nav.sensors.detected(&id) {
                    Some(d) => Ok(match &d.ble_address {
                        Some(a) => Resolved::Address {
                            sensor: Some(d.listed_id.clone().unwrap_or(id)),
                            address: a.clone(),
                        },
                        None => Resolved::Pair(id),
                    }),
                    None => Err(format!("sensor `{id}` has no known BLE address")),
                }
            }
        }
    }

    fn start_read(&mut self, ctx: &mut Ctx, sensor: Option<String>, address: &str) {
        self.sensor = sensor;
        ctx.link.robot.ble_start_read(address);
    }

    /// Listen, then pair; `Err` is the step's failure.
    fn pair(&mut self, ctx: &mut Ctx) -> Result<Option<(String, String)>, String> {
        let now = ctx.link.robot.now_s();
        let Some(p) = &mut self.pairing else {
            return Ok(None);
        };
        if now >= p.next_scan_s {
            p.next_scan_s = now + PAIR_SCAN_PERIOD_S;
            for a in ctx.link.robot.ble_scan() {
                let e = p.heard.entry(a.address).or_insert((0.0, 0));
                e.0 += a.rssi_dbm;
                e.1 += 1;
            }
        }
        if now < p.until_s {
            return Ok(None);
        }
        let p = self.pairing.take().expect("pairing was checked above");
        let places = &ctx.nav.bundle.places;
        let book = &ctx.nav.sensors;
        let read: Vec<&str> = ctx
            .record
            .readings
            .iter()
            .map(|r| r.reading.address.as_str())
            .collect();
        let mut candidates = Vec::new();
        let mut unlisted = Vec::new();
        for (address, (sum, n)) in &p.heard {
            let rssi = sum / f64::from(*n);
            if !places.lists_address(address) {
                unlisted.push(format!("{address} ({rssi:.0} dBm)"));
                continue;
            }
            let taken = book.detected.iter().any(|d| {
                d.ble_address
                    .as_deref()
                    .is_some_and(|a| a.eq_ignore_ascii_case(address))
            });
            let listed = places
                .inventory
                .iter()
                .find(|s| s.ble_address.eq_ignore_ascii_case(address));
            if let Some(listed) = listed
                && !taken
                && !read.iter().any(|a| a.eq_ignore_ascii_case(address))
            {
                candidates.push((rssi, address.clone(), listed.id.clone()));
            }
        }
        if !unlisted.is_empty() {
            let t = ctx.link.robot.now_s();
            let line = format!(
                "pairing {}: heard addresses the bundle does not list, never connected to: {}",
                p.detected_id,
                unlisted.join(", ")
            );
            ctx.record.run.trace(&serde_json::json!({ "t": t, "event": "ble_unlisted", "sensor": p.detected_id, "heard": unlisted }));
            ctx.record.log(t, line);
        }
        candidates.sort_by(|a, b| b.0.total_cmp(&a.0));
        let heard: Vec<String> = candidates
            .iter()
            .map(|(r, a, _)| format!("{a} {r:.0} dBm"))
            .collect();
        let Some((best, address, listed_id)) = candidates.first().cloned() else {
            return Err(format!(
                "{} was detected by the camera, but no unread address of the inventory is advertised here",
                p.detected_id
            ));
        };
        if best < PAIR_MIN_RSSI_DBM {
            return Err(format!(
                "{} was detected by the camera, but the strongest unread address of the inventory is weak ({}), so it is not this sensor",
                p.detected_id,
                heard.join(", ")
            ));
        }
        if candidates
            .get(1)
            .is_some_and(|c| best - c.0 < PAIR_MARGIN_DB)
        {
            return Err(format!(
                "cannot tell which inventory address {} has: {}",
                p.detected_id,
                heard.join(", ")
            ));
        }
        let d = ctx
            .nav
            .sensors
            .detected_mut(&p.detected_id)
            .expect("a pairing is for a detected sensor");
        d.ble_address = Some(address.clone());
        d.listed_id = listed_id.clone();
        let t = ctx.link.robot.now_s();
        ctx.record.run.trace(&serde_json::json!({ "t": t, "event": "ble_paired", "sensor": p.detected_id, "address": address, "rssi_dbm": best, "listed_id": listed_id }));
        ctx.record.log(
            t,
            format!(
                "paired {} with {address} ({best:.0} dBm{})",
                p.detected_id,
                listed_id
                    .as_ref()
                    .map(|i| format!(", inventory `{i}`"))
                    .unwrap_or_default()
            ),
        );
        Ok(Some((listed_id.unwrap_or(p.detected_id), address)))
    }
}

impl<'a> Action<Ctx<'a>> for ReadBle {
    fn on_start(&mut self, ctx: &mut Ctx<'a>) -> Status {
        self.reason = None;
        self.pairing = None;
        self.deadline_s = ctx.link.robot.now_s() + self.timeout_s;
        match self.resolve(ctx) {
            Ok(Resolved::Address { sensor, address }) => {
                self.start_read(ctx, sensor, &address);
                Status::Running
            }
            Ok(Resolved::Pair(id)) => {
                let now = ctx.link.robot.now_s();
                self.sensor = Some(id.clone());
                self.pairing = Some(Pairing {
                    detected_id: id,
                    until_s: now + PAIR_LISTEN_S,
                    next_scan_s: now,
                    heard: Default::default(),
                });
                self.on_running(ctx)
            }
            Err(e) => {
                self.reason = Some(e);
                Status::Failure
            }
        }
    }

    fn on_running(&mut self, ctx: &mut Ctx<'a>) -> Status {
        if self.pairing.is_some() {
            return match self.pair(ctx) {
                Ok(None) => Status::Running,
                Ok(Some((sensor, address))) => {
                    self.start_read(ctx, Some(sensor), &address);
                    Status::Running
                }
                Err(e) => {
                    self.reason = Some(e);
                    Status::Failure
                }
            };
        }
        match ctx.link.robot.ble_poll() {
            BlePoll::Done(reading) => {
                let sim_time_s = ctx.link.robot.now_s();
                let reading = Reading {
                    sensor: self.sensor.clone(),
                    sim_time_s,
                    reading,
                };
                match ctx.keep_reading(reading) {
                    Ok(()) => Status::Success,
                    Err(e) => {
                        self.reason = Some(e);
                        Status::Failure
                    }
                }
            }
            BlePoll::Failed(why) => {
                self.reason = Some(format!(
                    "BLE read of {} failed: {why}",
                    self.sensor.as_deref().unwrap_or("the sensor")
                ));
                Status::Failure
            }
            BlePoll::Pending if ctx.link.robot.now_s() >= self.deadline_s => {
                self.reason = Some(format!("no BLE reply within {} s", self.timeout_s));
                Status::Failure
            }
            BlePoll::Pending => Status::Running,
        }
    }

    fn on_halted(&mut self, _ctx: &mut Ctx<'a>) {
        self.pairing = None;
    }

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
        self.until_s = ctx.link.robot.now_s() + self.duration_s;
        self.on_running(ctx)
    }

    fn on_running(&mut self, ctx: &mut Ctx<'a>) -> Status {
        if ctx.link.robot.now_s() + 1e-9 >= self.until_s {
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
        let t = ctx.link.robot.now_s();
        ctx.record.log(t, &self.message);
        ctx.record
            .run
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
