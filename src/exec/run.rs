//! The run loop: advance the robot one control period, fold the encoders and
//! the lidar into the estimate and the obstacle layer, tick the tree; until
//! the tree finishes, the mission's time runs out, or Ctrl-C.

use super::context::{ExecContext, Link, Modules, Navigation, RunRecord, Settings, TreeBook};
use super::looking::SensorBook;
use super::lower::{Lowered, lower};
use super::record::{Checkpoint, Outcome, Reading, Report, RunDir, text_hash};
use crate::bt::{Blackboard, Status, Tree};
use crate::bundle::Bundle;
use crate::localize::WheelOdometry;
use crate::mission::check::Checked;
use crate::plan::ObstacleLayer;
use crate::recording::RunRecorder;
use crate::robot::Robot;
use crate::robot::{Health, Pose2};
use std::rc::Rc;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The behaviour tree and the path follower run at this rate. Not in the
/// seed (its Pi loop rate is not given); rover's choice.
pub const CONTROL_RATE_HZ: f64 = 50.0;
/// Poses go into the trace at this rate.
pub const TRACE_POSE_RATE_HZ: f64 = 10.0;
/// A mission that has not finished after this much sim time has failed.
pub const MAX_MISSION_S: f64 = 8.0 * 3600.0;

pub struct RunOptions {
    /// Pace sim time to the wall clock.
    pub realtime: bool,
    /// Set from a signal handler: stop safely, checkpoint, exit.
    pub interrupt: Arc<AtomicBool>,
    /// Shows the current step and sim time; `None` when stdout is not a terminal.
    pub progress: Option<indicatif::ProgressBar>,
    /// The simulator's true layout, for scoring maps `map room` builds.
    pub truth_layout: Option<crate::map::OccupancyGrid>,
    /// Record `run.mcap` in the run folder (`--no-record` turns it off).
    pub record: bool,
}

/// Where a resumed run picks up.
pub struct Resume {
    pub checkpoint: Checkpoint,
    pub from: String,
}

pub fn run(
    checked: &Checked,
    mission_text: &str,
    robot: &mut dyn Robot,
    run_dir: &mut RunDir,
    resume: Option<&Resume>,
    options: &RunOptions,
    sink: Option<&mut dyn super::context::ReadingSink>,
) -> std::io::Result<Report> {
    let profile = &checked.robot;
    let bundle = match (checked.bundle.as_ref(), first_map_room(&checked.plan)) {
        (Some(b), _) => Rc::new(Bundle::new(
            b.path.clone(),
            b.map.clone(),
            b.places.clone(),
            profile.footprint_radius_m,
        )),
        // Nothing known yet: a blank map, until `map room` replaces it.
        (None, Some((w_m, h_m, path))) => Rc::new(blank_bundle(w_m, h_m, path, profile)),
        (None, None) => {
            return Err(std::io::Error::other(
                "a mission without a map bundle must begin with `map room`",
            ));
        }
    };
    let wall_start = Instant::now();
    let mission_file = checked.plan.source.display().to_string();
    let cp = resume.map(|r| &r.checkpoint);
    // Where the robot believes it starts: the bundle's start place (a robot
    // starts docked); without one, the simulator's start (nothing else can
    // know it until `localize`); a blank map starts at its origin.
    let start_pose = match (cp, &bundle.start) {
        (Some(c), _) => c.estimated_pose,
        (None, Some((_, p))) => Pose2 {
            x_m: p.x_m,
            y_m: p.y_m,
            theta_rad: p.heading_rad.unwrap_or(0.0),
        },
        (None, None) if checked.bundle.is_none() => Pose2::default(),
        (None, None) => robot.true_pose().unwrap_or_default(),
    };
    let Lowered {
        root,
        steps,
        step_of_node,
        for_each_blocks,
        sensor_lists,
    } = lower(&checked.plan, cp.map_or(&[][..], |c| &c.finished_steps));
    let mut blackboard = Blackboard::new();
    let detected_before = cp.map_or_else(Vec::new, |c| c.sensors_detected.clone());
    for list in &sensor_lists {
        let ids = bundle.places.sensors.iter().map(|s| &s.id);
        for id in ids.chain(detected_before.iter().map(|d| &d.id)) {
            let visited = cp.is_some_and(|c| {
                c.visited_sensors.iter().any(|(i, v)| {
                    list == &super::lower::sensor_list_key(&(i + 1).to_string()) && v.contains(id)
                })
            });
            if !visited {
                blackboard.push(list.clone(), id.clone());
            }
        }
    }
    let mission_start = cp.and_then(|c| c.true_pose).unwrap_or(start_pose);
    let set = profile.module_set();
    let modules = match start_modules(set, &bundle, profile, &checked.plan.source) {
        Ok(m) => m,
        Err(reason) => {
            // Before the robot moves: the report says why, nothing else is written.
            let report = Report {
                mission: checked.plan.name.clone(),
                mission_file,
                outcome: Outcome::Failed,
                reason: Some(reason),
                steps,
                sim_time_s: cp.map_or(0.0, |c| c.sim_time_s),
                wall_time_s: wall_start.elapsed().as_secs_f64(),
                distance_m: cp.map_or(0.0, |c| c.distance_m),
                max_cross_track_error_m: cp.map_or(0.0, |c| c.max_cross_track_error_m),
                max_position_error_m: None,
                readings: cp.map_or_else(Vec::new, |c| c.readings.clone()),
                log: Vec::new(),
                mapped: Vec::new(),
                collisions: cp.map_or(0, |c| c.collisions),
                resumed_from: resume.map(|r| r.from.clone()),
                modules: set,
                sensors_detected: detected_before,
                sensors_confirmed: Vec::new(),
                floor_camera: Default::default(),
                links: robot.links(),
            };
            run_dir.write_report(&report)?;
            return Ok(report);
        }
    };
    // The recording starts with the robot's time; failing to start it is a
    // warning, never a reason not to run.
    let mut record_warning = None;
    let mcap = if options.record {
        let path = crate::recording::run_mcap_path(&run_dir.path);
        RunRecorder::create(&path, robot.now_s()).unwrap_or_else(|e| {
            eprintln!("warning: {e}; the run is not recorded");
            record_warning = Some(format!("not recorded: {e}"));
            RunRecorder::off()
        })
    } else {
        RunRecorder::off()
    };
    let mut ctx = ExecContext {
        settings: Settings {
            profile,
            speed_limit_mps: checked.plan.speed_limit_mps,
            control_dt_s: 1.0 / CONTROL_RATE_HZ,
        },
        nav: Navigation {
            bundle: Rc::clone(&bundle),
            bundle_changed: false,
            odometry: WheelOdometry::new(
                start_pose,
                profile.wheel_diameter_m,
                profile.encoder_ticks_per_wheel_rev,
                profile.wheel_base_m,
            ),
            obstacles: ObstacleLayer::new(&bundle.map.grid),
            obstacles_changed: false,
            modules,
            mapping: false,
            latest_scan: None,
            start_pose: if cp.is_some() {
                mission_start
            } else {
                start_pose
            },
            // A blank map's frame is where the robot starts.
            frame_in_truth: match checked.bundle {
                None => robot.true_pose().unwrap_or_default(),
                Some(_) => Pose2::default(),
            },
            truth_layout: options.truth_layout.clone().map(Rc::new),
            sensors: SensorBook::with_detected(profile, detected_before),
            floor: super::floor::FloorCamera::new(profile),
            pose_history: Default::default(),
        },
        record: RunRecord {
            run: run_dir,
            // Shortened to the context's lifetime (`&mut` is invariant).
            sink: match sink {
                Some(s) => Some(s),
                None => None,
            },
            sink_error: None,
            steps,
            readings: cp.map_or_else(Vec::new, |c| c.readings.clone()),
            logs: Vec::new(),
            max_cross_track_error_m: cp.map_or(0.0, |c| c.max_cross_track_error_m),
            cross_track_error_m: 0.0,
            mapped: Vec::new(),
            finished_top_level: cp.map_or_else(Vec::new, |c| c.finished_steps.clone()),
            visited_sensors: cp.map_or_else(Default::default, |c| {
                c.visited_sensors.iter().cloned().collect()
            }),
            checkpoint_due: false,
            mcap,
        },
        tree: TreeBook {
            blackboard,
            step_of_node,
            for_each_blocks,
            current_step: None,
            sensor_lists,
        },
        link: Link {
            robot,
            commanded_mps: (0.0, 0.0),
            interlock: Default::default(),
            fault: None,
        },
    };
    let mut holding: Option<String> = None;
    let mut tree = Tree::new(root);
    let distance_before = cp.map_or(0.0, |c| c.distance_m);
    let collisions_before = cp.map_or(0, |c| c.collisions);
    let t0 = ctx.link.robot.now_s();
    let sim_before = cp.map_or(0.0, |c| c.sim_time_s);
    let save_checkpoint = |ctx: &mut ExecContext| {
        let sim_time_s = sim_before + ctx.link.robot.now_s() - t0;
        let c = checkpoint(
            ctx,
            &mission_file,
            mission_text,
            distance_before,
            collisions_before,
            sim_time_s,
        );
        ctx.record.run.write_checkpoint(&c)
    };
    let mut next_pose_trace = t0;
    let mut max_position_error_m: Option<f64> = None;
    ctx.update_odometry();
    if let Some(w) = record_warning {
        ctx.record.log(t0, w);
    }
    record_start(&mut ctx, t0);

    let mut store_failed = false;
    let (outcome, reason) = loop {
        if options.interrupt.load(Ordering::SeqCst) {
            // Wheels first, then everything else.
            ctx.stop();
            tree.halt(&mut ctx);
            settle(&mut ctx);
            break (
                Outcome::Interrupted,
                Some("interrupted (Ctrl-C)".to_string()),
            );
        }
        // A device that is away holds the robot still (the tree waits);
        // one that failed fails every action, and the steps' policies decide.
        match ctx.link.robot.health() {
            Health::Ok => {
                if let Some(reason) = holding.take() {
                    device_event(&mut ctx, format!("resumed: {reason} is over"));
                }
                ctx.link.fault = None;
            }
            Health::Holding(reason) => {
                if holding.is_none() {
                    ctx.stop();
                    device_event(&mut ctx, format!("holding still: {reason}"));
                }
                holding = Some(reason);
                ctx.link.robot.advance(ctx.settings.control_dt_s);
                // The wheels still roll to a stop: keep counting them.
                ctx.update_odometry();
                continue;
            }
            Health::Failed(reason) => {
                if ctx.link.fault.is_none() {
                    ctx.stop();
                    device_event(&mut ctx, format!("device fault: {reason}"));
                }
                holding = None;
                ctx.link.fault = Some(reason);
            }
        }
        let status = tree.tick(&mut ctx);
        if let Some(reason) = ctx.record.sink_error.take() {
            // Readings could no longer be kept: stop here, safely, with
            // the checkpoint at the last stored reading.
            ctx.stop();
            if status == Status::Running {
                tree.halt(&mut ctx);
            }
            store_failed = true;
            break (Outcome::Failed, Some(reason));
        }
        if status != Status::Running {
            ctx.stop();
            break match (status, tree.aborted()) {
                (Status::Success, _) => (Outcome::Succeeded, None),
                (_, true) => (Outcome::Aborted, tree.abort_reason().map(str::to_string)),
                _ => (Outcome::Failed, tree.reason().map(str::to_string)),
            };
        }
        if ctx.record.checkpoint_due {
            ctx.record.checkpoint_due = false;
            save_checkpoint(&mut ctx)?;
        }
        let now = ctx.link.robot.advance(ctx.settings.control_dt_s);
        ctx.update_odometry();
        // Frames are rendered when taken: only while a step looks, at the
        // rate it needs.
        let looking = ctx.nav.sensors.frame_due(now);
        let (l, r) = ctx.link.commanded_mps;
        let turn_rad_s = (r - l) / profile.wheel_base_m;
        let tracking = profile.camera.wall_tracking.enabled
            && !ctx.nav.mapping
            && ctx.nav.floor.lidar_sees_little;
        let walls = ctx
            .nav
            .floor
            .wall_frame_due(now, (l + r) / 2.0, turn_rad_s, tracking);
        let floor = ctx
            .nav
            .floor
            .frame_due(now, (l + r) / 2.0, turn_rad_s, looking || walls);
        if (looking || floor || walls)
            && let Some(frame) = ctx.link.robot.take_frame()
        {
            ctx.record.mcap.frame(&frame);
            if looking {
                super::looking::process_frame(&mut ctx, &frame);
            }
            if floor {
                super::floor::process_frame(&mut ctx, &frame);
            }
            super::floor::track_walls(&mut ctx, &frame);
        }
        if std::mem::take(&mut ctx.nav.bundle_changed) {
            let nav = &mut ctx.nav;
            nav.modules.localizer.set_map(&nav.bundle.map.grid);
            nav.obstacles = ObstacleLayer::new(&nav.bundle.map.grid);
            ctx.record.mcap.map(now, &nav.bundle.map.grid);
        }
        let scan = ctx.link.robot.take_scan();
        if let Some(s) = &scan {
            ctx.record.mcap.scan(s);
            ctx.nav.floor.lidar_sees_little =
                super::floor::sees_little(s, &profile.lidar, &profile.camera.wall_tracking);
        }
        if ctx.nav.mapping {
            if scan.is_some() {
                ctx.nav.latest_scan = scan;
            }
        } else if let Some(scan) = scan {
            // Keep dead reckoning on the map: the localizer tracks, with
            // the estimate of when the scan was taken.
            let then = ctx.nav.pose_at(scan.stamp_s);
            let p = match ctx.nav.modules.localizer.track(then, &scan) {
                Some(p) => {
                    ctx.nav.correct_since(then, p);
                    p
                }
                None => then,
            };
            let mount = profile.lidar.mount_forward_m;
            let sensor = (
                p.x_m + mount * p.theta_rad.cos(),
                p.y_m + mount * p.theta_rad.sin(),
                p.theta_rad,
            );
            let bundle = Rc::clone(&ctx.nav.bundle);
            let new = ctx.nav.obstacles.add_scan(
                &bundle.map.grid,
                sensor,
                scan.angle_min_rad,
                scan.angle_step_rad,
                &scan.ranges_m,
                profile.lidar.reliable_range_m,
            );
            ctx.nav.obstacles_changed |= new > 0;
        }
        if now >= next_pose_trace {
            next_pose_trace = now + 1.0 / TRACE_POSE_RATE_HZ;
            let est = ctx.pose();
            let truth = ctx.link.robot.true_pose();
            if let Some(t) = ctx.true_pose() {
                let e = ((t.x_m - est.x_m).powi(2) + (t.y_m - est.y_m).powi(2)).sqrt();
                max_position_error_m = Some(max_position_error_m.map_or(e, |m: f64| m.max(e)));
            }
            let truth_in_map = ctx.true_pose();
            let nav = &ctx.nav;
            let mcap = &mut ctx.record.mcap;
            mcap.poses(now, est, truth_in_map);
            mcap.obstacles(now, &nav.obstacles, &nav.bundle.map.grid, false);
            let wheels = [ctx.link.commanded_mps.0, ctx.link.commanded_mps.1];
            ctx.record.run.trace(&serde_json::json!({ "t": now, "event": "pose", "estimated": est, "true": truth, "wheels_mps": wheels, "cross_track_error_m": ctx.record.cross_track_error_m }));
            if let Some(bar) = &options.progress {
                let step = ctx
                    .tree
                    .current_step
                    .map(|i| format!("[{}] {}", ctx.record.steps[i].id, ctx.record.steps[i].text))
                    .unwrap_or_default();
                bar.set_message(format!("sim {:>7.1} s  {step}", sim_before + now - t0));
                bar.tick();
            }
        }
        if now - t0 > MAX_MISSION_S {
            ctx.stop();
            tree.halt(&mut ctx);
            break (
                Outcome::Failed,
                Some(format!(
                    "the mission ran longer than {} h of robot time",
                    MAX_MISSION_S / 3600.0
                )),
            );
        }
        if options.realtime {
            let ahead = (now - t0) - wall_start.elapsed().as_secs_f64();
            if ahead > 0.0 {
                std::thread::sleep(Duration::from_secs_f64(ahead));
            }
        }
    };
    if let Some(bar) = &options.progress {
        bar.finish_and_clear();
    }
    let sim_time_s = sim_before + ctx.link.robot.now_s() - t0;
    // Steps still running stop here, before the recording is finished.
    let (now_s, odometry_m) = (ctx.link.robot.now_s(), ctx.nav.odometry.distance_m());
    for i in 0..ctx.record.steps.len() {
        ctx.record.step_interrupted(i, now_s, odometry_m);
    }
    record_end(&mut ctx);
    // After a store failure the last checkpoint stands: this tick's policy
    // may have skipped the sensor whose reading was lost, and a resume must
    // read it again.
    if !store_failed {
        save_checkpoint(&mut ctx)?;
    }
    let report = Report {
        mission: checked.plan.name.clone(),
        mission_file: checked.plan.source.display().to_string(),
        outcome,
        reason,
        steps: ctx.record.steps.clone(),
        sim_time_s,
        wall_time_s: wall_start.elapsed().as_secs_f64(),
        distance_m: distance_before + ctx.nav.odometry.distance_m(),
        max_cross_track_error_m: ctx.record.max_cross_track_error_m,
        max_position_error_m,
        readings: ctx.record.readings.clone(),
        log: ctx.record.logs.clone(),
        mapped: ctx.record.mapped.clone(),
        collisions: collisions_before + ctx.link.robot.collisions(),
        resumed_from: resume.map(|r| r.from.clone()),
        modules: set,
        sensors_detected: ctx.nav.sensors.detected.clone(),
        sensors_confirmed: confirmed_sensors(&ctx),
        floor_camera: super::floor::FloorCameraStats {
            obstacle_cells_m: ctx
                .nav
                .obstacles
                .camera_cells()
                .into_iter()
                .map(|(cx, cy)| {
                    let (x, y) = ctx.nav.bundle.map.grid.cell_to_world(cx, cy);
                    [x, y]
                })
                .collect(),
            ..ctx.nav.floor.stats.clone()
        },
        links: ctx.link.robot.links(),
    };
    ctx.record.run.write_report(&report)?;
    Ok(report)
}

/// The recording's first messages: the map, the fixed frames, the sensors
/// known so far and where the robot starts.
fn record_start(ctx: &mut ExecContext, t0: f64) {
    let mcap = &mut ctx.record.mcap;
    if !mcap.is_on() {
        return;
    }
    let nav = &ctx.nav;
    mcap.map(t0, &nav.bundle.map.grid);
    mcap.fixed_frames(t0, ctx.settings.profile);
    for s in &nav.bundle.places.sensors {
        mcap.sensor(t0, &s.id, [s.x_m, s.y_m, s.z_m], false);
    }
    for d in &nav.sensors.detected {
        mcap.sensor(t0, &d.id, [d.x_m, d.y_m, d.z_m], true);
    }
    let truth = ctx.true_pose();
    ctx.record.mcap.poses(t0, ctx.nav.pose(), truth);
}

/// The last pose and obstacles, then the file is finished (a recording
/// cut short says so in the run's log).
fn record_end(ctx: &mut ExecContext) {
    let now = ctx.link.robot.now_s();
    let truth = ctx.true_pose();
    let (nav, record) = (&ctx.nav, &mut ctx.record);
    record.mcap.poses(now, nav.pose(), truth);
    record
        .mcap
        .obstacles(now, &nav.obstacles, &nav.bundle.map.grid, true);
    if let Some(w) = record.mcap.finish() {
        record.log(now, w);
    }
}

/// After a stop, let the robot coast to a standstill (up to 1.5 s),
/// counting the wheels, so that the checkpoint's pose is where it stands
/// and not where it was when the stop was sent: a resumed run starts from
/// there. Still means no encoder count for three control periods.
fn settle(ctx: &mut ExecContext) {
    let periods = (1.5 / ctx.settings.control_dt_s).ceil() as usize;
    let mut still = 0;
    let mut last = ctx.link.robot.encoders();
    for _ in 0..periods {
        ctx.link.robot.advance(ctx.settings.control_dt_s);
        ctx.update_odometry();
        let now = ctx.link.robot.encoders();
        still = if now == last { still + 1 } else { 0 };
        last = now;
        if still >= 3 {
            break;
        }
    }
}

fn checkpoint(
    ctx: &ExecContext,
    mission_file: &str,
    mission_text: &str,
    distance_before: f64,
    collisions_before: u32,
    sim_time_s: f64,
) -> Checkpoint {
    let mut finished = ctx.record.finished_top_level.clone();
    finished.sort_unstable();
    finished.dedup();
    let mut visited: Vec<(usize, Vec<String>)> = ctx
        .record
        .visited_sensors
        .iter()
        .map(|(k, v)| (*k, v.clone()))
        .collect();
    visited.sort();
    Checkpoint {
        mission_file: mission_file.to_string(),
        mission_hash: text_hash(mission_text),
        finished_steps: finished,
        visited_sensors: visited,
        sim_time_s,
        estimated_pose: ctx.pose(),
        true_pose: ctx.link.robot.true_pose(),
        distance_m: distance_before + ctx.nav.odometry.distance_m(),
        max_cross_track_error_m: ctx.record.max_cross_track_error_m,
        readings: ctx.record.readings.clone(),
        collisions: collisions_before + ctx.link.robot.collisions(),
        sensors_detected: ctx.nav.sensors.detected.clone(),
        run_id: ctx.record.sink.as_ref().map(|s| s.run_id().to_string()),
    }
}

fn confirmed_sensors(ctx: &ExecContext) -> Vec<super::record::ConfirmedSensor> {
    ctx.nav
        .sensors
        .confirmed_known
        .iter()
        .map(|(id, t)| super::record::ConfirmedSensor {
            id: id.clone(),
            x_m: t.x_m,
            y_m: t.y_m,
            sigma_m: t.sigma_m,
            sightings: t.sightings,
            offset_m: ctx
                .nav
                .bundle
                .places
                .sensor(id)
                .map_or(f64::NAN, |s| (s.x_m - t.x_m).hypot(s.y_m - t.y_m)),
        })
        .collect()
}

/// Readings of a report, for the summary.
pub fn reading_line(r: &Reading) -> String {
    let mean = if r.reading.values.is_empty() {
        f64::NAN
    } else {
        r.reading.values.iter().sum::<f64>() / r.reading.values.len() as f64
    };
    format!(
        "{} {}: {} values, mean {mean:.2} {} ({} dBm)",
        r.sensor.as_deref().unwrap_or("?"),
        r.reading.address,
        r.reading.values.len(),
        r.reading.unit,
        r.reading.rssi_dbm.round()
    )
}

/// The size limit and save path of the plan's first step, when it is `map room`.
fn first_map_room(
    plan: &crate::mission::plan::Plan,
) -> Option<(f64, f64, Option<std::path::PathBuf>)> {
    match &plan.steps.first()?.action {
        crate::mission::plan::Action::MapRoom {
            max_width_m,
            max_height_m,
            save_to,
        } => Some((*max_width_m, *max_height_m, save_to.clone())),
        _ => None,
    }
}

/// All unknown, twice the size limit each way around the start (the room
/// may lie to any side of it), at the seed's 5 cm cells.
fn blank_bundle(
    max_width_m: f64,
    max_height_m: f64,
    save_to: Option<std::path::PathBuf>,
    profile: &crate::profile::RobotProfile,
) -> Bundle {
    const RES_M: f64 = 0.05;
    let (w, h) = (
        (2.0 * max_width_m / RES_M).ceil() as usize + 2,
        (2.0 * max_height_m / RES_M).ceil() as usize + 2,
    );
    let mut grid = crate::map::OccupancyGrid::filled(w, h, RES_M, crate::map::UNKNOWN);
    grid.origin_x_m = -(w as f64) * RES_M / 2.0;
    grid.origin_y_m = -(h as f64) * RES_M / 2.0;
    let path = save_to.unwrap_or_else(|| "room.yaml".into());
    let map = crate::map::Map::from_grid(grid, "room.pgm");
    Bundle::new(
        path,
        map,
        crate::places::Places::default(),
        profile.footprint_radius_m,
    )
}

/// Start the modules the profile chose, before the robot moves; `Err` is
/// why one cannot start.
fn start_modules(
    set: crate::modules::ModuleSet,
    bundle: &Bundle,
    profile: &crate::profile::RobotProfile,
    mission_file: &std::path::Path,
) -> Result<Modules, String> {
    let workspace = crate::mission::workspace::Workspace::for_mission(mission_file);
    let detector =
        crate::modules::detector::new_detector(set.detector, &profile.camera, &workspace.root)
            .map_err(|e| format!("cannot start detector `{}`: {e}", set.detector.name()))?;
    Ok(Modules {
        set,
        planner: crate::modules::planner::new_planner(set.planner),
        localizer: crate::modules::localizer::new_localizer(
            set.localizer,
            &bundle.map.grid,
            profile,
        ),
        detector,
    })
}

/// A device going away or coming back: in the log and the trace.
fn device_event(ctx: &mut ExecContext, message: String) {
    let t = ctx.link.robot.now_s();
    ctx.record
        .run
        .trace(&serde_json::json!({ "t": t, "event": "device", "message": message }));
    ctx.record.log(t, message);
}
