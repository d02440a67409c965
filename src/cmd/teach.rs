//! `rover teach`: drive the robot from the terminal once, mark the round on
//! the way, and save it as a mission (`crate::teach` holds the pure parts).
//!
//! The session is kept in `NAME.teach.json` beside the mission after every
//! mark, so Ctrl-C, a closed terminal or a crash loses nothing marked:
//! `rover teach NAME.mis --recover NAME.teach.json` writes the mission from
//! it. A named place goes into the bundle's places file at once, by an
//! atomic replace of a file re-read just before, so edits made to it during
//! the session are kept.

use crate::cmd::exec::{robot_ports, simulator_for, usage};
use crate::cmd::new::{abs, relative};
use crate::exit::{Outcome, eprint_diags};
use crate::localize::{ReversalInterlock, WheelOdometry};
use crate::map::{Map, OccupancyGrid};
use crate::mission::{check, fmt};
use crate::places::{Places, places_path};
use crate::profile::RobotProfile;
use crate::robot::{Pose2, Robot};
use crate::sim::SimOptions;
use crate::source::Source;
use crate::teach::teleop::Drive;
use crate::teach::{MarkKind, PathPoint, ReadTarget, Session, Teleop, places_edit, writer};
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEvent, KeyEventKind, KeyModifiers};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// "Read the sensor here" takes the nearest known sensor within this
/// (rover's choice: a standoff of a metre or so, plus the machine's depth).
const READ_NEAR_M: f64 = 2.0;
/// The screen is redrawn this often (wall clock).
const FRAME_S: f64 = 0.1;
/// The wait a `t` mark offers.
const DEFAULT_WAIT_S: f64 = 10.0;

pub struct TeachArgs {
    pub mission: PathBuf,
    pub map: Option<PathBuf>,
    pub sim: Option<PathBuf>,
    pub seed: Option<u64>,
    pub robot: Option<String>,
    pub lidar: Option<String>,
    pub recover: Option<PathBuf>,
}

/// The session file beside the mission: `round.mis` → `round.teach.json`.
pub fn session_path(mission: &Path) -> PathBuf {
    mission.with_extension("teach.json")
}

pub fn run(args: TeachArgs) -> Outcome {
    if args.mission.extension().is_none_or(|e| e != "mis") {
        return usage(format!(
            "{}: a mission file ends in .mis",
            args.mission.display()
        ));
    }
    if args.mission.exists() {
        return usage(format!(
            "{} exists; rover teach does not overwrite missions\n   = help: choose another name or remove the file",
            args.mission.display()
        ));
    }
    if args.lidar.is_some() && args.robot.is_none() {
        return usage("--lidar comes with --robot serial:PORT (the real robot)");
    }
    if let Some(file) = &args.recover {
        return recover(&args, file);
    }
    let Some(map_path) = args.map.clone() else {
        return usage("name the map bundle: --map maps/NAME.yaml");
    };
    let session_file = session_path(&args.mission);
    if session_file.exists() {
        return usage(format!(
            "{} exists, from an earlier session: write its mission with `rover teach {} --recover {}`, or remove it",
            session_file.display(),
            args.mission.display(),
            session_file.display()
        ));
    }
    let map = match Map::load(&map_path) {
        Ok(m) => m,
        Err(e) => {
            eprint_diags(&[check::map_diagnostic(&e)], None);
            return Outcome::Invalid;
        }
    };
    let places_file = places_path(&map_path);
    // Read once: the text is what a later edit is compared with.
    let loaded = crate::yaml::read_text(&places_file, "places file", crate::yaml::MAX_YAML_BYTES)
        .and_then(|text| Places::parse(&places_file, &text).map(|p| (text, p)));
    let (places_text, places) = match loaded {
        Ok(l) => l,
        Err(d) => {
            eprint_diags(&[d], None);
            return Outcome::Invalid;
        }
    };
    // Before any port opens or the robot moves.
    if !std::io::stdin().is_terminal() || !std::io::stdout().is_terminal() {
        return usage("rover teach needs a terminal to drive from (stdin and stdout are not one)");
    }
    let profile = RobotProfile::default();
    let (mut robot, what): (Box<dyn Robot>, String) = match &args.robot {
        Some(board) => {
            if args.sim.is_some() || args.seed.is_some() {
                return usage("--sim and --seed are for the simulator, not with --robot");
            }
            let (board_addr, lidar_addr) = match robot_ports(board, args.lidar.as_deref()) {
                Ok(a) => a,
                Err(o) => return o,
            };
            let robot = match crate::hw::robot::SerialRobot::open(
                &board_addr,
                &lidar_addr,
                None,
                profile.camera.frame_rate_hz,
                0.0,
            ) {
                Ok(r) => r,
                Err(e) => return usage(e),
            };
            let link =
                crate::ble::bluez::BluezLink::open(crate::ble::Directory::from_places(&places))
                    .map(|l| Box::new(l) as Box<dyn crate::ble::BleLink>);
            let what = format!(
                "the robot ({board}, lidar {})",
                args.lidar.as_deref().unwrap_or("")
            );
            (Box::new(robot.with_ble(link)), what)
        }
        None => {
            let world = args
                .sim
                .clone()
                .unwrap_or_else(|| crate::world::world_path(&map_path));
            if !world.is_file() {
                return usage(format!(
                    "{} has no simulated world ({}); pass --sim WORLD, or --robot serial:PORT --lidar scip:PORT for the real robot",
                    map_path.display(),
                    world.display()
                ));
            }
            let options = SimOptions {
                seed: args.seed,
                camera_enabled: false,
                ..SimOptions::default()
            };
            match simulator_for(&world, &profile, Some(&places), options) {
                Ok((sim, _)) => {
                    let seed = args.seed.map(|s| format!(", seed {s}")).unwrap_or_default();
                    (
                        Box::new(sim),
                        format!("the simulator ({}{seed})", world.display()),
                    )
                }
                Err(o) => return o,
            }
        }
    };
    let name = args
        .mission
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "taught".into());
    let session = Session::new(
        &name,
        &map_path.display().to_string(),
        &args.mission.display().to_string(),
        &crate::store::time::now_rfc3339(),
        &what,
    );
    let interrupt = Arc::new(AtomicBool::new(false));
    for signal in [
        signal_hook::consts::SIGINT,
        signal_hook::consts::SIGTERM,
        signal_hook::consts::SIGHUP,
    ] {
        if let Err(e) = signal_hook::flag::register(signal, Arc::clone(&interrupt)) {
            return usage(format!("cannot install the signal handler: {e}"));
        }
    }
    let start = match &places.places.get("start") {
        Some(p) => Pose2 {
            x_m: p.x_m,
            y_m: p.y_m,
            theta_rad: p.heading_deg.to_radians(),
        },
        None => robot.true_pose().unwrap_or_default(),
    };
    let mut teach = Teach {
        robot: robot.as_mut(),
        profile: &profile,
        odometry: WheelOdometry::new(
            start,
            profile.wheel_diameter_m,
            profile.encoder_ticks_per_wheel_rev,
            profile.wheel_base_m,
        ),
        interlock: ReversalInterlock::default(),
        commanded: (0.0, 0.0),
        localizer: crate::modules::localizer::new_localizer(
            profile.module_set().localizer,
            &map.grid,
            &profile,
        ),
        teleop: Teleop::new(profile.max_speed_mps()),
        session,
        session_file: session_file.clone(),
        places_file,
        places_text,
        places,
        prompt: None,
        message: "drive with the arrows or WASD; m marks a waypoint; q saves".into(),
        t0: 0.0,
    };
    teach.t0 = teach.robot.now_s();
    let mut terminal = match ratatui::try_init() {
        Ok(t) => t,
        Err(e) => {
            ratatui::restore();
            return usage(format!("rover teach needs a terminal: {e}"));
        }
    };
    // Written before the robot moves: a session that cannot keep its
    // marks must not start.
    if let Err(e) = teach.save_session() {
        ratatui::restore();
        return usage(e);
    }
    let view = View::new(&map.grid);
    let ended = teach.drive(&mut terminal, &view, &interrupt);
    ratatui::restore();
    teach.robot.stop();
    match ended {
        Ended::Quit => {
            teach.session.finished = true;
            if let Err(e) = teach.save_session() {
                eprintln!("warning: {e}");
            }
            let places = Places::load(&teach.places_file).unwrap_or(teach.places);
            write_mission(
                &args.mission,
                &teach.session,
                &places,
                &map_path,
                &session_file,
            )
        }
        Ended::Interrupted(why) => {
            let saved = teach.save_session();
            eprintln!(
                "interrupted ({why}): the robot is stopped; {} mark(s) {}",
                teach.session.marks.len(),
                match saved {
                    Ok(()) => format!(
                        "are saved in {}\n   = help: `rover teach {} --recover {}` writes the mission from them",
                        session_file.display(),
                        args.mission.display(),
                        session_file.display()
                    ),
                    Err(e) => format!("could not be saved: {e}"),
                }
            );
            Outcome::Invalid
        }
        Ended::Failed(e) => {
            let _ = teach.save_session();
            eprintln!(
                "error: {e}; the robot is stopped and the marks are in {}",
                session_file.display()
            );
            Outcome::IoError
        }
    }
}

/// `--recover FILE`: the mission from an interrupted session, no driving.
fn recover(args: &TeachArgs, file: &Path) -> Outcome {
    let text = match std::fs::read_to_string(file) {
        Ok(t) => t,
        Err(e) => {
            return usage(format!(
                "{}: {}",
                file.display(),
                crate::yaml::io_reason(&e)
            ));
        }
    };
    let session = match Session::from_json(&text) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {}: {e}", file.display());
            return Outcome::Invalid;
        }
    };
    let map_path = args
        .map
        .clone()
        .unwrap_or_else(|| PathBuf::from(&session.map));
    let places = match Places::load(&places_path(&map_path)) {
        Ok(p) => p,
        Err(d) => {
            eprint_diags(&[d], None);
            return Outcome::Invalid;
        }
    };
    write_mission(&args.mission, &session, &places, &map_path, file)
}

/// The session as a formatted mission that checks clean, written as a new file.
fn write_mission(
    mission: &Path,
    session: &Session,
    places: &Places,
    map_path: &Path,
    session_file: &Path,
) -> Outcome {
    let dir = mission
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let map_rel = relative(&abs(map_path), &abs(dir));
    let text = match writer::mission_text(session, places, &map_rel) {
        Ok(t) => t,
        Err(e) => {
            eprintln!(
                "error: {e}; no mission written (the session is in {})",
                session_file.display()
            );
            return Outcome::Invalid;
        }
    };
    let source = Source::new(mission, text);
    let text = match fmt::format_source(&source) {
        Ok(t) => t,
        Err(d) => {
            eprint_diags(&d, Some(&source));
            return Outcome::Invalid;
        }
    };
    let source = Source::new(mission, text.clone());
    if let Err(d) = check::check_source(&source) {
        eprint_diags(&d, Some(&source));
        eprintln!(
            "error: the taught mission does not check; not written (the session is in {})",
            session_file.display()
        );
        return Outcome::Invalid;
    }
    let file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(mission);
    if let Err(e) = file.and_then(|mut f| std::io::Write::write_all(&mut f, text.as_bytes())) {
        return usage(format!(
            "cannot write {}: {} (the session is in {})",
            mission.display(),
            crate::yaml::io_reason(&e),
            session_file.display()
        ));
    }
    let steps = text
        .lines()
        .filter(|l| {
            let t = l.trim();
            !t.is_empty() && !t.starts_with('#') && !t.starts_with("mission") && t != "}"
        })
        .count()
        .saturating_sub(1);
    println!(
        "wrote {} ({} mark(s), {steps} step(s)); it checks clean\n  replay it: rover exec {}",
        mission.display(),
        session.marks.len(),
        mission.display()
    );
    Outcome::Ok
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), String> {
    crate::files::write_atomically(path, bytes)
        .map_err(|e| format!("cannot write: {}", crate::yaml::io_reason(&e)))
}

enum Ended {
    Quit,
    Interrupted(String),
    Failed(String),
}

/// What a typed line is for.
enum PromptKind {
    PlaceName,
    WaitSeconds,
}

struct Prompt {
    kind: PromptKind,
    text: String,
}

struct Teach<'a> {
    robot: &'a mut dyn Robot,
    profile: &'a RobotProfile,
    odometry: WheelOdometry,
    interlock: ReversalInterlock,
    commanded: (f64, f64),
    localizer: Box<dyn crate::modules::localizer::Localizer>,
    teleop: Teleop,
    session: Session,
    session_file: PathBuf,
    places_file: PathBuf,
    /// The places file as last read or written: a change on disk since
    /// shows in the next write.
    places_text: String,
    places: Places,
    prompt: Option<Prompt>,
    message: String,
    t0: f64,
}

impl Teach<'_> {
    fn drive(
        &mut self,
        terminal: &mut ratatui::DefaultTerminal,
        view: &View,
        interrupt: &AtomicBool,
    ) -> Ended {
        let dt_s = 1.0 / crate::exec::run::CONTROL_RATE_HZ;
        let wall0 = Instant::now();
        let mut next_frame_s = 0.0;
        loop {
            if interrupt.load(Ordering::SeqCst) {
                return Ended::Interrupted("a signal".into());
            }
            loop {
                match event::poll(Duration::ZERO) {
                    Ok(false) => break,
                    Ok(true) => {}
                    Err(e) => return Ended::Failed(format!("the terminal: {e}")),
                }
                match event::read() {
                    Ok(Event::Key(k)) if k.kind != KeyEventKind::Release => {
                        if let Some(end) = self.key(k) {
                            return end;
                        }
                    }
                    Ok(_) => {}
                    Err(e) => return Ended::Failed(format!("the terminal: {e}")),
                }
            }
            // A device away or failed stops the robot; the session goes on,
            // so what was marked can still be saved.
            match self.robot.health() {
                crate::robot::Health::Ok => {}
                crate::robot::Health::Holding(why) | crate::robot::Health::Failed(why) => {
                    self.teleop.apply(Drive::Stop);
                    self.message = format!("stopped: {why}");
                }
            }
            let (l, r) = self.teleop.wheel_speeds(self.profile.wheel_base_m);
            let (l, r) = self.interlock.command(l, r);
            self.commanded = (l, r);
            self.robot.set_wheel_speeds(l, r);
            let now = self.robot.advance(dt_s);
            let ticks = self.robot.encoders();
            self.interlock
                .observe(ticks, now, self.robot.encoder_lag_s());
            self.odometry.update(ticks, l, r);
            if self.robot.bumper_pressed() && self.teleop.v_mps != 0.0 {
                self.teleop.apply(Drive::Stop);
                self.message = "bumper: stopped; back away with s or turn".into();
            }
            if let Some(scan) = self.robot.take_scan()
                && let Some(p) = self.localizer.track(self.odometry.pose(), &scan)
            {
                self.odometry.reset_to(p);
            }
            let point = PathPoint {
                t_s: now - self.t0,
                pose: self.odometry.pose(),
                true_pose: self.robot.true_pose(),
            };
            self.session.record(point);
            let wall_s = wall0.elapsed().as_secs_f64();
            if wall_s >= next_frame_s {
                next_frame_s = wall_s + FRAME_S;
                if let Err(e) = terminal.draw(|f| view.draw(f, self)) {
                    return Ended::Failed(format!("the terminal: {e}"));
                }
            }
            // Teleop runs at the wall clock's pace, on the simulator too.
            let ahead_s = (now - self.t0) - wall0.elapsed().as_secs_f64();
            if ahead_s > 0.0 {
                std::thread::sleep(Duration::from_secs_f64(ahead_s));
            }
        }
    }

    fn key(&mut self, k: KeyEvent) -> Option<Ended> {
        if k.modifiers.contains(KeyModifiers::CONTROL)
            && matches!(k.code, KeyCode::Char('c') | KeyCode::Char('d'))
        {
            return Some(Ended::Interrupted("Ctrl-C".into()));
        }
        if let Some(prompt) = &mut self.prompt {
            match k.code {
                KeyCode::Esc => {
                    self.prompt = None;
                    self.message = "cancelled".into();
                }
                KeyCode::Backspace => {
                    prompt.text.pop();
                }
                KeyCode::Enter => {
                    let Prompt { kind, text } = self.prompt.take()?;
                    match kind {
                        PromptKind::PlaceName => self.mark_place(text.trim()),
                        PromptKind::WaitSeconds => self.mark_wait(text.trim()),
                    }
                }
                KeyCode::Char(c) if !c.is_control() && prompt.text.len() < 40 => {
                    prompt.text.push(c);
                }
                _ => {}
            }
            return None;
        }
        let drive = match k.code {
            KeyCode::Up | KeyCode::Char('w') => Some(Drive::Faster),
            KeyCode::Down | KeyCode::Char('s') => Some(Drive::Slower),
            KeyCode::Left | KeyCode::Char('a') => Some(Drive::Left),
            KeyCode::Right | KeyCode::Char('d') => Some(Drive::Right),
            KeyCode::Char(' ') => Some(Drive::Stop),
            _ => None,
        };
        if let Some(d) = drive {
            self.teleop.apply(d);
            return None;
        }
        match k.code {
            KeyCode::Char('q') => return Some(Ended::Quit),
            KeyCode::Char('m') => {
                self.mark(MarkKind::Waypoint);
                self.message = format!("mark {}: waypoint", self.session.marks.len());
            }
            KeyCode::Char('p') => {
                // Typing a name with the robot rolling is how it hits things.
                self.teleop.apply(Drive::Stop);
                self.prompt = Some(Prompt {
                    kind: PromptKind::PlaceName,
                    text: String::new(),
                });
            }
            KeyCode::Char('t') => {
                self.teleop.apply(Drive::Stop);
                self.prompt = Some(Prompt {
                    kind: PromptKind::WaitSeconds,
                    text: format!("{DEFAULT_WAIT_S}"),
                });
            }
            KeyCode::Char('r') => self.mark_read(),
            _ => {}
        }
        None
    }

    fn mark(&mut self, kind: MarkKind) {
        let t_s = self.robot.now_s() - self.t0;
        let utc = crate::store::time::now_rfc3339();
        let truth = self.robot.true_pose();
        self.session
            .mark(t_s, &utc, self.odometry.pose(), truth, kind);
        if let Err(e) = self.save_session() {
            self.message = format!("{e}: the marks are only in memory");
        }
    }

    fn save_session(&self) -> Result<(), String> {
        write_atomic(&self.session_file, self.session.to_json().as_bytes())
            .map_err(|e| format!("{}: {e}", self.session_file.display()))
    }

    fn mark_wait(&mut self, text: &str) {
        let seconds = text.trim_end_matches('s').trim().parse::<f64>();
        match seconds {
            Ok(s) if s.is_finite() && s > 0.0 && s <= 3600.0 => {
                self.mark(MarkKind::Wait { seconds: s });
                self.message = format!("mark {}: wait {s} s", self.session.marks.len());
            }
            _ => self.message = format!("`{text}` is not a wait: give seconds, 0 to 3600"),
        }
    }

    fn mark_read(&mut self) {
        let p = self.odometry.pose();
        let nearest = self
            .places
            .sensors
            .iter()
            .map(|s| (s, (s.x_m - p.x_m).hypot(s.y_m - p.y_m)))
            .filter(|&(_, d)| d <= READ_NEAR_M)
            .min_by(|a, b| a.1.total_cmp(&b.1));
        let (target, why) = match nearest {
            Some((s, d)) => (
                ReadTarget::Sensor(s.id.clone()),
                format!("`{}`, the nearest known sensor ({d:.1} m)", s.id),
            ),
            None => {
                let heard = self.robot.ble_scan();
                let best = heard
                    .iter()
                    .filter(|a| self.places.lists_address(&a.address))
                    .max_by(|a, b| a.rssi_dbm.total_cmp(&b.rssi_dbm));
                match best {
                    Some(a) => {
                        let why = format!(
                            "{}, the strongest of the bundle's sensors heard ({:.0} dBm)",
                            a.address, a.rssi_dbm
                        );
                        match self.places.sensor_by_address(&a.address) {
                            Some(s) => (ReadTarget::Sensor(s.id.clone()), why),
                            None => (ReadTarget::Address(a.address.to_ascii_uppercase()), why),
                        }
                    }
                    None => {
                        self.message = format!(
                            "no known sensor within {READ_NEAR_M} m and none of the bundle's heard: nothing marked"
                        );
                        return;
                    }
                }
            }
        };
        self.message = format!("mark {}: read {why}", self.session.marks.len() + 1);
        self.mark(MarkKind::Read { target, why });
    }

    /// A named place: into the places file now, then marked.
    fn mark_place(&mut self, name: &str) {
        let p = self.odometry.pose();
        let added = match self.add_place(name, p) {
            Ok(note) => {
                self.message = format!(
                    "mark {}: place `{name}` added to {}{note}",
                    self.session.marks.len() + 1,
                    self.places_file.display()
                );
                true
            }
            Err(AddPlace::Retry(e)) => {
                self.message = e;
                self.prompt = Some(Prompt {
                    kind: PromptKind::PlaceName,
                    text: name.to_string(),
                });
                return;
            }
            Err(AddPlace::Failed(e)) => {
                self.message = format!(
                    "mark {}: `{name}` kept by its coordinates: {e}",
                    self.session.marks.len() + 1
                );
                false
            }
        };
        self.mark(MarkKind::Place {
            name: name.to_string(),
            added,
        });
    }

    fn add_place(&mut self, name: &str, p: Pose2) -> Result<&'static str, AddPlace> {
        places_edit::check_name(name).map_err(AddPlace::Retry)?;
        let file = &self.places_file;
        // Re-read: someone may have edited the file during the session.
        let text = crate::yaml::read_text(file, "places file", crate::yaml::MAX_YAML_BYTES)
            .map_err(|d| AddPlace::Failed(d.message))?;
        let changed = text != self.places_text;
        let before = Places::parse(file, &text)
            .map_err(|d| AddPlace::Failed(format!("it no longer reads: {}", d.message)))?;
        if let Some(q) = before.places.get(name) {
            return Err(AddPlace::Retry(format!(
                "`{name}` is already a place ({:.2}, {:.2}); give another name",
                q.x_m, q.y_m
            )));
        }
        let comment = format!("taught {}", crate::store::time::now_rfc3339());
        let new_text = places_edit::add_place(
            &text,
            name,
            p.x_m,
            p.y_m,
            p.theta_rad.to_degrees(),
            &comment,
        )
        .map_err(AddPlace::Failed)?;
        let after = Places::parse(file, &new_text)
            .map_err(|d| AddPlace::Failed(format!("the edit would not read: {}", d.message)))?;
        let mut expected = before.clone();
        expected.places.insert(
            name.to_string(),
            crate::places::Pose {
                x_m: (p.x_m * 100.0).round() / 100.0,
                y_m: (p.y_m * 100.0).round() / 100.0,
                heading_deg: p.theta_rad.to_degrees().round(),
            },
        );
        if after != expected {
            return Err(AddPlace::Failed(
                "the edit would change more than the new place; add it by hand".into(),
            ));
        }
        write_atomic(file, new_text.as_bytes()).map_err(AddPlace::Failed)?;
        self.places_text = new_text;
        self.places = after;
        Ok(if changed {
            " (the file had changed on disk; those edits are kept)"
        } else {
            ""
        })
    }
}

enum AddPlace {
    /// Ask for the name again.
    Retry(String),
    /// Keep the mark without a place.
    Failed(String),
}

/// What the screen draws that does not change during a session.
struct View {
    walls: Vec<(f64, f64)>,
    x_bounds: [f64; 2],
    y_bounds: [f64; 2],
}

impl View {
    fn new(grid: &OccupancyGrid) -> View {
        let mut walls = Vec::new();
        for cy in 0..grid.height {
            for cx in 0..grid.width {
                if grid.is_occupied(cx, cy) {
                    walls.push(grid.cell_to_world(cx, cy));
                }
            }
        }
        let (x0, y0) = grid.cell_to_world(0, 0);
        let (x1, y1) =
            grid.cell_to_world(grid.width.saturating_sub(1), grid.height.saturating_sub(1));
        View {
            walls,
            x_bounds: [x0.min(x1), x0.max(x1)],
            y_bounds: [y0.min(y1), y0.max(y1)],
        }
    }

    fn draw(&self, f: &mut ratatui::Frame, t: &Teach) {
        use ratatui::layout::{Constraint, Layout};
        use ratatui::style::Color;
        use ratatui::text::Line;
        use ratatui::widgets::canvas::{Canvas, Line as Segment, Points};
        use ratatui::widgets::{Block, Paragraph};
        let [top, bottom] =
            Layout::vertical([Constraint::Min(5), Constraint::Length(4)]).areas(f.area());
        let [map_area, side] =
            Layout::horizontal([Constraint::Min(20), Constraint::Length(38)]).areas(top);
        let pose = t.odometry.pose();
        let path: Vec<(f64, f64)> = t
            .session
            .path
            .iter()
            .map(|p| (p.pose.x_m, p.pose.y_m))
            .collect();
        let canvas = Canvas::default()
            .block(Block::bordered().title(format!(" {} ", t.session.map)))
            .marker(ratatui::symbols::Marker::Braille)
            .x_bounds(self.x_bounds)
            .y_bounds(self.y_bounds)
            .paint(|ctx| {
                ctx.draw(&Points {
                    coords: &self.walls,
                    color: Color::Gray,
                });
                ctx.draw(&Points {
                    coords: &path,
                    color: Color::Cyan,
                });
                ctx.layer();
                for (name, p) in &t.places.places {
                    ctx.print(p.x_m, p.y_m, Line::from(format!("·{name}")));
                }
                for (i, m) in t.session.marks.iter().enumerate() {
                    ctx.print(m.pose.x_m, m.pose.y_m, Line::from(format!("{}", i + 1)));
                }
                let (c, s) = (pose.theta_rad.cos(), pose.theta_rad.sin());
                ctx.draw(&Segment {
                    x1: pose.x_m,
                    y1: pose.y_m,
                    x2: pose.x_m + 0.4 * c,
                    y2: pose.y_m + 0.4 * s,
                    color: Color::Yellow,
                });
                ctx.print(pose.x_m, pose.y_m, Line::from("@"));
            });
        f.render_widget(canvas, map_area);
        let mut lines = vec![
            format!(
                "pose   {:6.2} {:6.2} {:5.0} deg",
                pose.x_m,
                pose.y_m,
                pose.theta_rad.to_degrees()
            ),
            format!(
                "speed  {:+.2} m/s  turn {:+.1} rad/s",
                t.teleop.v_mps, t.teleop.omega_radps
            ),
            format!(
                "time   {:.0} s  driven {:.1} m",
                t.robot.now_s() - t.t0,
                t.odometry.distance_m()
            ),
            format!("marks  {}", t.session.marks.len()),
        ];
        for (i, m) in t.session.marks.iter().enumerate().rev().take(12) {
            let what = match &m.kind {
                MarkKind::Waypoint => "waypoint".to_string(),
                MarkKind::Place { name, added: true } => format!("place {name}"),
                MarkKind::Place { name, added: false } => format!("place {name} (not in file)"),
                MarkKind::Read {
                    target: ReadTarget::Sensor(id),
                    ..
                } => format!("read {id}"),
                MarkKind::Read {
                    target: ReadTarget::Address(a),
                    ..
                } => format!("read {a}"),
                MarkKind::Wait { seconds } => format!("wait {seconds} s"),
            };
            lines.push(format!(" {:>2}. {what}", i + 1));
        }
        f.render_widget(
            Paragraph::new(lines.join("\n")).block(Block::bordered().title(" teach ")),
            side,
        );
        let bottom_text = match &t.prompt {
            Some(Prompt {
                kind: PromptKind::PlaceName,
                text,
            }) => {
                format!("place name (Enter adds it, Esc cancels): {text}_")
            }
            Some(Prompt {
                kind: PromptKind::WaitSeconds,
                text,
            }) => {
                format!("wait, seconds (Enter marks it, Esc cancels): {text}_")
            }
            None => format!(
                "{}\narrows/WASD drive  space stop  m waypoint  p place  r read  t wait  q save+quit  Ctrl-C stop",
                t.message
            ),
        };
        f.render_widget(Paragraph::new(bottom_text).block(Block::bordered()), bottom);
    }
}
