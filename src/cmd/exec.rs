//! `rover exec` as a command: find the mission, check it, pick the robot
//! (the simulator, for now), run, print the summary, set the exit code.

use crate::exec::context::{ReadingSink, SinkReading};
use crate::exec::record::{
    KeptReading, Outcome as RunOutcome, Report, RunDir, StepRecord, StepStatus, text_hash,
};
use crate::exec::run::{Resume, RunOptions, reading_line, run};
use crate::exit::{Outcome, eprint_diags, read_mission};
use crate::map::Map;
use crate::mission::check;
use crate::sim::{Sim, SimOptions};
use crate::store::{NewReading, RunRow, Store};
use crate::units::human_duration;
use crate::world::{World, world_path};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

pub struct ExecArgs {
    pub mission: Option<PathBuf>,
    pub sim: Option<PathBuf>,
    pub realtime: bool,
    pub out: Option<PathBuf>,
    pub resume: Option<PathBuf>,
    pub seed: Option<u64>,
    /// `serial:PORT[@BAUD]`: the motor board; the real robot instead of the simulator.
    pub robot: Option<String>,
    /// `scip:PORT` or `scip-tcp:HOST:PORT`: the URG-04LX (with `robot`).
    pub lidar: Option<String>,
    /// `v4l2:NODE` or `sim-tcp:HOST:PORT`: the camera (with `robot`).
    pub camera: Option<String>,
    /// `v4l2:NODE`: the depth of a `v4l2:` camera.
    pub depth: Option<String>,
    /// The readings store; default [`crate::store::default_path`].
    pub store: Option<PathBuf>,
    /// `mqtt://HOST:PORT/PREFIX`: publish the outbox to the plant's broker.
    pub publish: Option<String>,
    /// A YAML file with the broker's `username` and `password`.
    pub mqtt_config: Option<PathBuf>,
    /// Do not record `run.mcap`.
    pub no_record: bool,
}

/// Each reading into the store, then a line on stdout: a printed
/// `stored reading` line is a committed one.
struct StoreSink {
    store: Store,
    run_id: String,
    progress: Option<indicatif::ProgressBar>,
    /// A step's message could not be queued: said once, not per step.
    step_warned: bool,
}

impl ReadingSink for StoreSink {
    fn run_id(&self) -> &str {
        &self.run_id
    }

    fn keep(&mut self, r: &SinkReading) -> Result<(), String> {
        let time_utc = crate::store::time::now_rfc3339();
        self.store.insert_reading(&NewReading {
            run_id: &self.run_id,
            seq: r.seq,
            step_id: r.step_id,
            loop_sensor: r.loop_sensor,
            time_utc: &time_utc,
            pose: r.pose,
            raw_payload: r.reading.reading.raw.as_deref(),
            reading: r.reading,
        })?;
        let line = format!("  stored reading {}: {}", r.seq, reading_line(r.reading));
        match &self.progress {
            Some(bar) => bar.suspend(|| println!("{line}")),
            None => println!("{line}"),
        }
        Ok(())
    }

    fn step_ended(&mut self, step: &StepRecord) {
        let topic = format!(
            "runs/{}/steps/{}",
            crate::store::topic_level(&self.run_id),
            crate::store::topic_level(&step.id)
        );
        if let Err(e) = self
            .store
            .enqueue(&topic, &step_payload(&self.run_id, step))
            && !std::mem::replace(&mut self.step_warned, true)
        {
            let line = format!(
                "warning: step {}'s outcome is not queued for the broker: {e}",
                step.id
            );
            match &self.progress {
                Some(bar) => bar.suspend(|| eprintln!("{line}")),
                None => eprintln!("{line}"),
            }
        }
    }
}

/// A step's outcome message (`runs/<run>/steps/<step>`).
fn step_payload(run_id: &str, step: &StepRecord) -> serde_json::Value {
    serde_json::json!({
        "run_id": run_id,
        "step_id": step.id,
        "line": step.line,
        "text": step.text,
        "status": step.status,
        "reason": step.reason,
        "runs": step.runs,
        "time_utc": crate::store::time::now_rfc3339(),
    })
}

pub(super) fn usage(msg: impl std::fmt::Display) -> Outcome {
    eprintln!("error: {msg}");
    Outcome::IoError
}

pub fn exec(args: ExecArgs) -> Outcome {
    // Ctrl-C only sets a flag: the run loop stops the wheels, halts the tree
    // and writes a checkpoint before exiting.
    let interrupt = Arc::new(AtomicBool::new(false));
    if let Err(e) = signal_hook::flag::register(signal_hook::consts::SIGINT, Arc::clone(&interrupt))
    {
        return usage(format!("cannot install the Ctrl-C handler: {e}"));
    }
    let mut resume = match &args.resume {
        None => None,
        Some(dir) => match RunDir::read_checkpoint(dir) {
            Ok(checkpoint) => Some(Resume {
                checkpoint,
                from: dir.display().to_string(),
            }),
            Err(e) => return usage(format!("cannot resume: {e}")),
        },
    };
    let mission_path = match (&args.mission, &resume) {
        (Some(m), _) => m.clone(),
        (None, Some(r)) => PathBuf::from(&r.checkpoint.mission_file),
        (None, None) => return usage("name a mission, or a run to --resume"),
    };
    let source = match read_mission(&mission_path) {
        Ok(s) => s,
        Err(o) => return o,
    };
    if let Some(r) = &resume
        && r.checkpoint.mission_hash != text_hash(&source.text)
    {
        return usage(format!(
            "{} changed since the run in {} was interrupted; start a new run instead",
            mission_path.display(),
            r.from
        ));
    }
    let checked = match check::check_source(&source) {
        Ok(c) => c,
        Err(diags) => {
            eprint_diags(&diags, Some(&source));
            eprintln!(
                "{}: the mission is not valid; nothing was run",
                mission_path.display()
            );
            return Outcome::Invalid;
        }
    };
    eprint_diags(&checked.warnings, Some(&source));
    let store_path = match args
        .store
        .clone()
        .map_or_else(crate::store::default_path, Ok)
    {
        Ok(p) => p,
        Err(e) => return usage(e),
    };
    let store = match Store::open(&store_path) {
        Ok(s) => s,
        Err(e) => return usage(format!("readings store: {e}")),
    };
    if let Some(r) = &mut resume {
        // Readings stored after the checkpoint was written count as read.
        let id = run_id_of(r.checkpoint.run_id.as_deref(), Path::new(&r.from));
        let kept = match store.run_readings(&id) {
            Ok(k) => k,
            Err(e) => return usage(format!("readings store: {e}")),
        };
        let taken = r.checkpoint.absorb(
            kept.into_iter()
                .map(|k| KeptReading {
                    seq: k.seq,
                    step_id: k.step_id.clone(),
                    loop_sensor: k.loop_sensor.clone(),
                    reading: k.to_reading(),
                })
                .collect(),
        );
        if taken > 0 {
            eprintln!(
                "note: {taken} reading(s) of run {id} were stored after its last checkpoint; those sensors are not read again"
            );
        }
        r.checkpoint.run_id = Some(id);
    }
    let (mut robot, truth_layout): (Box<dyn crate::robot::Robot>, _) = match &args.robot {
        Some(board) => match hardware(
            board,
            args.lidar.as_deref(),
            &checked,
            &args,
            resume.as_ref(),
        ) {
            Ok(r) => (Box::new(r), None),
            Err(o) => return o,
        },
        None => match simulator(
            &checked,
            &mission_path,
            args.sim.as_deref(),
            args.seed,
            resume.as_ref(),
            // The camera's obstacle layer runs whenever the robot drives.
            true,
        ) {
            Ok((sim, truth)) => (Box::new(sim), Some(truth)),
            Err(o) => return o,
        },
    };
    let run_dir = match &args.resume {
        Some(dir) => RunDir::open(dir.clone()),
        None => {
            let parent = args.out.clone().unwrap_or_else(|| PathBuf::from("runs"));
            let stem = mission_path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            RunDir::create(&parent, &stem)
        }
    };
    let mut run_dir = match run_dir {
        Ok(d) => d,
        Err(e) => return usage(format!("cannot create the run folder: {e}")),
    };
    let progress = std::io::stdout().is_terminal().then(|| {
        let bar = indicatif::ProgressBar::new_spinner();
        bar.set_style(
            indicatif::ProgressStyle::with_template("{spinner} {msg}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
        );
        bar
    });
    let mut started = RunRow {
        id: match &resume {
            Some(r) => r.checkpoint.run_id.clone().unwrap_or_default(),
            None => run_id_of(None, &run_dir.path),
        },
        mission: checked.plan.name.clone(),
        mission_file: mission_path.display().to_string(),
        run_dir: run_dir.path.display().to_string(),
        started_utc: crate::store::time::now_rfc3339(),
        ended_utc: None,
        outcome: None,
        reason: None,
    };
    let began = match &resume {
        Some(_) => store.start_run(&started),
        None => store.create_run(&started).map(|id| started.id = id),
    };
    if let Err(e) = began {
        return usage(format!("readings store: {e}"));
    }
    queue_status(
        &store,
        &started.id,
        &run_status(&started, "started", None, None),
    );
    // A bad URL or config does not stop the mission: the messages wait in
    // the outbox for `rover publish --pending`.
    let publisher = match args
        .publish
        .as_deref()
        .map(|u| crate::cmd::publish::broker(u, args.mqtt_config.as_deref()))
    {
        None => None,
        Some(Ok(b)) => Some((crate::mqtt::Publisher::start(&store_path, b.clone()), b)),
        Some(Err(e)) => {
            eprintln!(
                "warning: {e}; nothing is published, the messages wait in the store's outbox"
            );
            None
        }
    };
    let mut sink = StoreSink {
        store,
        run_id: started.id.clone(),
        progress: progress.clone(),
        step_warned: false,
    };
    let run_options = RunOptions {
        realtime: args.realtime,
        interrupt,
        progress,
        truth_layout,
        record: !args.no_record,
    };
    let report = match run(
        &checked,
        &source.text,
        robot.as_mut(),
        &mut run_dir,
        resume.as_ref(),
        &run_options,
        Some(&mut sink),
    ) {
        Ok(r) => r,
        Err(e) => {
            finish_publishing(publisher);
            return usage(format!("{}: {e}", run_dir.path.display()));
        }
    };
    print!("{}", summary(&report, &run_dir.path));
    let outcome = serde_json::to_value(report.outcome)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default();
    if let Err(e) = sink.store.finish_run(
        &sink.run_id,
        &outcome,
        report.reason.as_deref(),
        &report.steps,
    ) {
        // The readings are stored; only the run's end is not.
        eprintln!("error: readings store: {e}");
        finish_publishing(publisher);
        return Outcome::IoError;
    }
    // Each step's outcome went out as it ended (`step_ended`); the run's
    // end follows them.
    queue_status(
        &sink.store,
        &sink.run_id,
        &run_status(&started, "ended", Some(&outcome), report.reason.as_deref()),
    );
    finish_publishing(publisher);
    match report.outcome {
        RunOutcome::Succeeded => Outcome::Ok,
        _ => Outcome::Invalid,
    }
}

/// A run's status message (`runs/<run>/status`).
fn run_status(
    run: &RunRow,
    state: &str,
    outcome: Option<&str>,
    reason: Option<&str>,
) -> serde_json::Value {
    serde_json::json!({
        "run_id": run.id,
        "mission": run.mission,
        "state": state,
        "outcome": outcome,
        "reason": reason,
        "started_utc": run.started_utc,
        "time_utc": crate::store::time::now_rfc3339(),
    })
}

/// Queue a run's status for the broker; a failure is a warning, since the
/// run itself is recorded in the store.
fn queue_status(store: &Store, run_id: &str, payload: &serde_json::Value) {
    let topic = format!("runs/{}/status", crate::store::topic_level(run_id));
    if let Err(e) = store.enqueue(&topic, payload) {
        eprintln!("warning: readings store: {e}");
    }
}

/// Give the publisher a bounded time to drain the outbox, and say what is left.
fn finish_publishing(publisher: Option<(crate::mqtt::Publisher, crate::mqtt::Broker)>) {
    if let Some((p, broker)) = publisher {
        let stats = p.finish(crate::cmd::publish::EXEC_DRAIN);
        crate::cmd::publish::report(&broker, &stats);
    }
}

/// A run's id in the store: the checkpoint's when resuming, else (a new
/// run, or a checkpoint from before the store) its folder's name.
fn run_id_of(from_checkpoint: Option<&str>, dir: &Path) -> String {
    from_checkpoint.map(str::to_string).unwrap_or_else(|| {
        dir.file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| dir.display().to_string())
    })
}

/// The real robot: the board at `board` (`serial:PORT[@BAUD]`), the lidar
/// at `lidar`. Reports its own errors (exit 2: a port or device problem).
fn hardware(
    board: &str,
    lidar: Option<&str>,
    checked: &check::Checked,
    args: &ExecArgs,
    resume: Option<&Resume>,
) -> Result<crate::hw::robot::SerialRobot, Outcome> {
    if args.sim.is_some() || args.seed.is_some() {
        return Err(usage(
            "--sim and --seed are for the simulator, not with --robot",
        ));
    }
    let (board, lidar) = robot_ports(board, lidar)?;
    let profile = checked.robot.camera.clone();
    let mut has_depth = false;
    let camera: Option<crate::hw::camera::OpenCamera> = match args.camera.as_deref() {
        None => {
            if let Some(d) = &args.depth {
                return Err(usage(format!(
                    "--depth `{d}` comes with --camera v4l2:COLOUR_NODE"
                )));
            }
            None
        }
        Some(c) => {
            if let Some(p) = c.strip_prefix("sim-tcp:") {
                let Ok(crate::hw::port::Address::Tcp { host, port }) =
                    crate::hw::port::parse_address(p, true, 0)
                else {
                    return Err(usage(format!("--camera `{c}`: give sim-tcp:HOST:PORT")));
                };
                if args.depth.is_some() {
                    return Err(usage(
                        "--depth is for a V4L2 camera; the simulator's camera sends its depth aligned",
                    ));
                }
                has_depth = true;
                Some(Box::new(move || {
                    crate::hw::camera::SimCameraLink::connect(&host, port)
                        .map(|l| Box::new(l) as Box<dyn crate::hw::camera::FrameSource>)
                }))
            } else if let Some(colour) = c.strip_prefix("v4l2:") {
                let depth = match args.depth.as_deref() {
                    None => None,
                    Some(d) => match d.strip_prefix("v4l2:") {
                        Some(p) => Some(p.to_string()),
                        None => {
                            return Err(usage(format!(
                                "--depth `{d}`: give v4l2:NODE (a D435's Z16 node; `rover camera list`)"
                            )));
                        }
                    },
                };
                has_depth = depth.is_some();
                let colour = colour.to_string();
                Some(Box::new(move || {
                    crate::hw::v4l2::V4l2Camera::open(&colour, depth.as_deref(), &profile)
                        .map(|c| Box::new(c) as Box<dyn crate::hw::camera::FrameSource>)
                }))
            } else {
                return Err(usage(format!(
                    "--camera `{c}`: give v4l2:NODE (a D435's colour node or a webcam, `rover camera list`) or sim-tcp:HOST:PORT (`rover sim-device --camera-tcp`)"
                )));
            }
        }
    };
    if let Some(step) = checked.plan.first_camera_step() {
        let why = if camera.is_none() {
            "needs the camera, and there is none (--camera v4l2:NODE, or sim-tcp:HOST:PORT for the simulator's)"
        } else if !has_depth {
            "places what it sees by depth, and the camera has none (--depth v4l2:NODE, a D435's Z16 node)"
        } else {
            ""
        };
        if !why.is_empty() {
            return Err(usage(format!(
                "{}: line {}: `{}` {why}; missions without camera steps run",
                checked.plan.source.display(),
                step.0,
                step.1
            )));
        }
    }
    let start_time_s = resume.map_or(0.0, |r| r.checkpoint.sim_time_s);
    let robot = crate::hw::robot::SerialRobot::open(
        &board,
        &lidar,
        camera,
        checked.robot.camera.frame_rate_hz,
        start_time_s,
    )
    .map_err(usage)?;
    // BLE only where the mission reads: opening it waits for BlueZ.
    if !checked.plan.reads_ble() {
        return Ok(robot.with_ble(Err(
            "no BLE adapter: the mission has no `read ble`, so none was opened".into(),
        )));
    }
    let directory = checked
        .bundle
        .as_ref()
        .map(|b| crate::ble::Directory::from_places(&b.places))
        .unwrap_or_default();
    let link = crate::ble::bluez::BluezLink::open(directory)
        .map(|l| Box::new(l) as Box<dyn crate::ble::BleLink>);
    if let Err(why) = &link {
        eprintln!("warning: {why}; `read ble` steps will fail");
    }
    Ok(robot.with_ble(link))
}

/// The motor board's and the lidar's addresses from `--robot` and `--lidar`.
pub(super) fn robot_ports(
    board: &str,
    lidar: Option<&str>,
) -> Result<(crate::hw::port::Address, crate::hw::port::Address), Outcome> {
    use crate::hw::port::parse_address;
    let Some(path) = board.strip_prefix("serial:") else {
        return Err(usage(format!(
            "--robot `{board}`: give serial:PORT[@BAUD], e.g. serial:/dev/ttyACM0"
        )));
    };
    let board = parse_address(path, false, crate::cmd::sim_device::BOARD_BAUD).map_err(usage)?;
    let Some(lidar) = lidar else {
        return Err(usage(
            "--robot needs --lidar scip:PORT (or scip-tcp:HOST:PORT): rover cannot localize without its lidar",
        ));
    };
    let lidar = if let Some(p) = lidar.strip_prefix("scip-tcp:") {
        parse_address(p, true, 0)
    } else if let Some(p) = lidar.strip_prefix("scip:") {
        // The URG-04LX's USB port ignores the baud rate; its RS-232 one
        // starts at 19200.
        parse_address(p, false, 19_200)
    } else {
        Err(format!(
            "--lidar `{lidar}`: give scip:PORT or scip-tcp:HOST:PORT"
        ))
    }
    .map_err(usage)?;
    Ok((board, lidar))
}

/// The simulator for a checked mission (`--sim WORLD`, else the bundle's
/// world file) and its true layout. Reports its own errors.
pub(super) fn simulator(
    checked: &check::Checked,
    mission_path: &Path,
    world_file: Option<&Path>,
    seed: Option<u64>,
    resume: Option<&Resume>,
    camera_enabled: bool,
) -> Result<(Sim, crate::map::OccupancyGrid), Outcome> {
    let world_file = match (world_file, &checked.bundle) {
        (Some(w), _) => w.to_path_buf(),
        (None, Some(bundle)) => {
            let w = world_path(&bundle.path);
            if !w.is_file() {
                return Err(usage(format!(
                    "{} has no simulated world ({}); pass --sim WORLD, or --robot serial:PORT --lidar scip:PORT for the real robot",
                    bundle.path.display(),
                    w.display()
                )));
            }
            w
        }
        (None, None) => {
            return Err(usage(format!(
                "{}: the mission has no map bundle, so no world to simulate; pass --sim WORLD, or --robot serial:PORT --lidar scip:PORT for the real robot",
                mission_path.display()
            )));
        }
    };
    let options = SimOptions {
        seed,
        start_pose: resume.and_then(|r| r.checkpoint.true_pose),
        start_time_s: resume.map_or(0.0, |r| r.checkpoint.sim_time_s),
        camera_enabled,
        ..SimOptions::default()
    };
    let places = checked.bundle.as_ref().map(|b| &b.places);
    simulator_for(&world_file, &checked.robot, places, options)
}

/// The simulator of `world_file` for `profile`'s robot, and its true
/// layout. With `places`, its radio keeps the robot's policy: only the
/// bundle's sensors, each in its kind's layout. Reports its own errors.
pub(super) fn simulator_for(
    world_file: &Path,
    profile: &crate::profile::RobotProfile,
    places: Option<&crate::places::Places>,
    options: SimOptions,
) -> Result<(Sim, crate::map::OccupancyGrid), Outcome> {
    let world = World::load(world_file).map_err(|d| {
        eprint_diags(&[d], None);
        Outcome::Invalid
    })?;
    let layout = Map::load(&world.layout_path(world_file)).map_err(|e| {
        eprint_diags(&[check::map_diagnostic(&e)], None);
        Outcome::Invalid
    })?;
    let mut sim = Sim::new(&world, &layout, profile, options).map_err(|e| {
        eprintln!("error: {}: {e}", world_file.display());
        Outcome::Invalid
    })?;
    if let Some(places) = places {
        sim.set_ble_directory(crate::ble::Directory::from_places(places));
    }
    let truth = sim.scan_plane_truth(&layout.grid);
    Ok((sim, truth))
}

/// One screen: outcome, figures, each step's status, readings, where the files are.
fn summary(r: &Report, dir: &Path) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let verdict = match r.outcome {
        RunOutcome::Succeeded => "succeeded",
        RunOutcome::Failed => "FAILED",
        RunOutcome::Aborted => "ABORTED",
        RunOutcome::Interrupted => "interrupted",
    };
    let speedup = if r.wall_time_s > 0.0 {
        r.sim_time_s / r.wall_time_s
    } else {
        f64::INFINITY
    };
    let _ = writeln!(
        out,
        "mission \"{}\" {verdict} after {} of robot time ({:.1} s wall, {speedup:.0}x)",
        r.mission,
        human_duration(r.sim_time_s),
        r.wall_time_s
    );
    if let Some(reason) = &r.reason {
        let _ = writeln!(out, "  reason: {reason}");
    }
    let pose_error = r
        .max_position_error_m
        .map(|e| format!(", max pose error {e:.3} m"))
        .unwrap_or_default();
    let _ = writeln!(
        out,
        "  distance {:.1} m, max cross-track error {:.3} m{pose_error}, collisions {}, readings {}",
        r.distance_m,
        r.max_cross_track_error_m,
        r.collisions,
        r.readings.len()
    );
    for s in &r.steps {
        let depth = s.id.matches('.').count() - s.id.matches(".else").count();
        let status = match s.status {
            StepStatus::NotStarted => "not started",
            StepStatus::Running => "running",
            StepStatus::Done => "done",
            StepStatus::Skipped => "skipped",
            StepStatus::Failed => "failed",
            StepStatus::Interrupted => "interrupted",
        };
        let progress = s
            .progress
            .map(|p| format!(" after {:.1} m, {}", p.distance_m, human_duration(p.time_s)))
            .unwrap_or_default();
        let runs = if s.runs > 1 {
            format!(" ({} runs)", s.runs)
        } else {
            String::new()
        };
        let reason = s
            .reason
            .as_deref()
            .map(|r| format!(": {r}"))
            .unwrap_or_default();
        let _ = writeln!(
            out,
            "  {:>4}  {}{:<40} {status}{progress}{runs}{reason}",
            s.line,
            "  ".repeat(depth),
            s.text
        );
    }
    for reading in &r.readings {
        let _ = writeln!(out, "  read  {}", reading_line(reading));
    }
    for line in &r.log {
        let _ = writeln!(out, "  log   {line}");
    }
    let _ = writeln!(out, "  run   {}", dir.display());
    if r.outcome == RunOutcome::Interrupted {
        let _ = writeln!(out, "  resume with: rover exec --resume {}", dir.display());
    }
    out
}
