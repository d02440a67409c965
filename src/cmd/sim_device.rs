//! `rover sim-device WORLD`: the seed robot's devices, emulated and backed
//! by the simulator at wall-clock pace, on pseudo-terminals (and the lidar
//! also on TCP), so that `rover exec --robot serial:… --lidar scip:…` runs
//! through the real drivers: hardware in the loop without the hardware.
//!
//! - **board**: rover's motor-board protocol (`docs/board-protocol.md`) at
//!   115200 baud; a client that sets another baud rate is not understood,
//!   as a real UART would not be.
//! - **lidar**: a URG-04LX speaking SCIP 2.0 byte for byte (USB: any baud);
//!   each TCP connection is a session of its own (as Hokuyo's Ethernet
//!   models are).
//! - Faults, typed on stdin: `unplug board|lidar [SECONDS]`, `silence board
//!   [SECONDS]`, `garbage board|lidar BYTES`, `corrupt board N`,
//!   `bad-status lidar CODE` (`bad-status lidar off`), `quit`.
//!
//! Everything it does is printed on stdout, one line per event, stamped
//! with the simulation's clock.

use crate::exit::{Outcome, eprint_diags};
use crate::hw::board::emulator::{BoardEmulator, BoardEvent};
use crate::hw::port::Pty;
use crate::hw::scip::emulator::UrgEmulator;
use crate::map::Map;
use crate::profile::RobotProfile;
use crate::robot::Robot;
use crate::sim::{Sim, SimOptions};
use crate::world::World;
use std::io::{BufRead, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::PathBuf;
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// The board's UART (`docs/board-protocol.md`).
pub const BOARD_BAUD: u32 = 115_200;

pub struct SimDeviceArgs {
    pub world: PathBuf,
    pub robot: Option<PathBuf>,
    /// Stable names: DIR/board and DIR/lidar link to the ptys, across unplugs.
    pub dir: Option<PathBuf>,
    pub tcp: Option<u16>,
    /// Serve the simulated camera here (`hw::camera`'s link).
    pub camera_tcp: Option<u16>,
    pub seed: Option<u64>,
    pub board_version: Option<u8>,
    /// Stop after this much time (tests); default: until `quit`.
    pub duration_s: Option<f64>,
    /// Write every scan the simulator made here, one JSON line each:
    /// `{"t_ms": …, "ranges_mm": […]}` (steps 44..=725).
    pub scan_log: Option<PathBuf>,
    /// Write the robot's true pose here at 10 Hz (JSON lines), to score a
    /// run through the drivers, which cannot know it.
    pub truth_log: Option<PathBuf>,
}

fn say(t_s: f64, message: impl std::fmt::Display) {
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "[{t_s:9.3} s] {message}");
    let _ = out.flush();
}

/// A pty that can be unplugged and plugged back (a new pty, the same link).
struct Socket {
    label: &'static str,
    pty: Option<Pty>,
    link: Option<PathBuf>,
    back_at: Option<f64>,
}

impl Socket {
    fn plug(&mut self, t_s: f64) -> std::io::Result<()> {
        let pty = Pty::open()?;
        if let Some(link) = &self.link {
            let _ = std::fs::remove_file(link);
            std::os::unix::fs::symlink(pty.path(), link)?;
        }
        say(t_s, format_args!("{} {}", self.label, self.describe(&pty)));
        self.pty = Some(pty);
        self.back_at = None;
        Ok(())
    }

    fn describe(&self, pty: &Pty) -> String {
        match &self.link {
            Some(l) => format!("{} -> {}", l.display(), pty.path().display()),
            None => pty.path().display().to_string(),
        }
    }

    fn unplug(&mut self, t_s: f64, for_s: Option<f64>) {
        if let Some(link) = &self.link {
            let _ = std::fs::remove_file(link);
        }
        self.pty = None;
        self.back_at = for_s.map(|s| t_s + s);
        let back = for_s.map_or(String::from("until `plug`"), |s| format!("for {s} s"));
        say(t_s, format_args!("{}: unplugged {back}", self.label));
    }
}

struct TcpSession {
    stream: TcpStream,
    urg: UrgEmulator,
    peer: String,
}

pub fn run(args: SimDeviceArgs) -> Outcome {
    let world = match World::load(&args.world) {
        Ok(w) => w,
        Err(d) => {
            eprint_diags(&[d], None);
            return Outcome::Invalid;
        }
    };
    let layout = match Map::load(&world.layout_path(&args.world)) {
        Ok(m) => m,
        Err(e) => {
            eprint_diags(&[crate::mission::check::map_diagnostic(&e)], None);
            return Outcome::Invalid;
        }
    };
    let profile = match &args.robot {
        None => RobotProfile::default(),
        Some(p) => match RobotProfile::load(p) {
            Ok(p) => p,
            Err(d) => {
                eprint_diags(&[d], None);
                return Outcome::Invalid;
            }
        },
    };
    let options = SimOptions {
        seed: args.seed,
        // Frames are rendered only for a camera client.
        camera_enabled: args.camera_tcp.is_some(),
        ..SimOptions::default()
    };
    let mut sim = match Sim::new(&world, &layout, &profile, options) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {}: {e}", args.world.display());
            return Outcome::Invalid;
        }
    };
    if let Some(dir) = &args.dir
        && let Err(e) = std::fs::create_dir_all(dir)
    {
        eprintln!("error: {}: {e}", dir.display());
        return Outcome::IoError;
    }
    let link = |name: &str| args.dir.as_ref().map(|d| d.join(name));
    let mut board_socket = Socket {
        label: "board",
        pty: None,
        link: link("board"),
        back_at: None,
    };
    let mut lidar_socket = Socket {
        label: "lidar",
        pty: None,
        link: link("lidar"),
        back_at: None,
    };
    for s in [&mut board_socket, &mut lidar_socket] {
        if let Err(e) = s.plug(0.0) {
            eprintln!(
                "error: cannot open a pseudo-terminal for the {}: {e}",
                s.label
            );
            return Outcome::IoError;
        }
    }
    let listen = |port: Option<u16>, what: &str| match port {
        None => Ok(None),
        Some(port) => match TcpListener::bind(("127.0.0.1", port)) {
            Ok(l) => {
                let _ = l.set_nonblocking(true);
                if let Ok(a) = l.local_addr() {
                    say(0.0, format_args!("{what} tcp {a}"));
                }
                Ok(Some(l))
            }
            Err(e) => {
                eprintln!("error: cannot listen on 127.0.0.1:{port}: {e}");
                Err(Outcome::IoError)
            }
        },
    };
    let listener = match listen(args.tcp, "lidar") {
        Ok(l) => l,
        Err(o) => return o,
    };
    let camera_listener = match listen(args.camera_tcp, "camera") {
        Ok(l) => l,
        Err(o) => return o,
    };
    let mut cameras: Vec<TcpStream> = Vec::new();
    let ticks_per_rev = u16::try_from(profile.encoder_ticks_per_wheel_rev).unwrap_or(u16::MAX);
    let mut board = BoardEmulator::new(50, ticks_per_rev);
    board.faults.version = args.board_version;
    let mut urg = UrgEmulator::new(0);
    let mut sessions: Vec<TcpSession> = Vec::new();
    let (mut scan_log, mut truth_log) = match (
        line_log(args.scan_log.as_deref()),
        line_log(args.truth_log.as_deref()),
    ) {
        (Ok(s), Ok(t)) => (s, t),
        (Err(o), _) | (_, Err(o)) => return o,
    };
    let mut next_truth_s = 0.0;
    let commands = stdin_lines();
    say(0.0, "ready");

    let start = Instant::now();
    let mut input = Vec::new();
    let mut out = Vec::new();
    let mut board_silent_until: Option<f64> = None;
    let mut wrong_baud_said = false;
    let mut rng_state: u64 = 0x9E37_79B9_7F4A_7C15 ^ args.seed.unwrap_or(world.seed);
    loop {
        let wall_s = start.elapsed().as_secs_f64();
        if args.duration_s.is_some_and(|d| wall_s >= d) {
            say(sim.now_s(), "done");
            return Outcome::Ok;
        }
        let behind = wall_s - sim.now_s();
        if behind > 0.0 {
            sim.advance(behind);
        }
        let t = sim.now_s();
        let now_ms = (t * 1000.0) as u64;

        // Typed faults.
        // stdin closing ends the commands, not the devices.
        while let Ok(Some(line)) = commands.try_recv() {
            let words: Vec<&str> = line.split_whitespace().collect();
            let secs = |i: usize| words.get(i).and_then(|w| w.parse::<f64>().ok());
            match words.as_slice() {
                [] => {}
                ["quit"] => {
                    say(t, "quit");
                    return Outcome::Ok;
                }
                ["unplug", "board", ..] => board_socket.unplug(t, secs(2)),
                ["unplug", "lidar", ..] => lidar_socket.unplug(t, secs(2)),
                ["plug", "board"] => board_socket.back_at = Some(t),
                ["plug", "lidar"] => lidar_socket.back_at = Some(t),
                ["silence", "board", ..] => {
                    board.faults.silent = true;
                    board_silent_until = secs(2).map(|s| t + s);
                    say(t, "board: silent");
                }
                ["garbage", which @ ("board" | "lidar"), n] => {
                    let n: usize = n.parse().unwrap_or(0).min(1 << 20);
                    let bytes: Vec<u8> = (0..n).map(|_| next_byte(&mut rng_state)).collect();
                    let socket = if *which == "board" {
                        &mut board_socket
                    } else {
                        &mut lidar_socket
                    };
                    if let Some(p) = &mut socket.pty {
                        let _ = p.write(&bytes);
                    }
                    say(t, format_args!("{which}: sent {n} garbage bytes"));
                }
                ["corrupt", "board", n] => {
                    board.faults.corrupt_replies = n.parse().unwrap_or(0);
                    say(t, format_args!("board: corrupting the next {n} replies"));
                }
                ["bad-status", "lidar", code] => {
                    let status = (code.len() == 2 && *code != "off")
                        .then(|| [code.as_bytes()[0], code.as_bytes()[1]]);
                    urg.set_bad_status(status);
                    for s in &mut sessions {
                        s.urg.set_bad_status(status);
                    }
                    say(t, format_args!("lidar: answering with status {code}"));
                }
                _ => say(t, format_args!("unknown command `{line}`")),
            }
        }
        if board_silent_until.is_some_and(|u| t >= u) {
            board.faults.silent = false;
            board_silent_until = None;
            say(t, "board: talking again");
        }
        for s in [&mut board_socket, &mut lidar_socket] {
            if s.pty.is_none()
                && s.back_at.is_some_and(|b| t >= b)
                && let Err(e) = s.plug(t)
            {
                say(t, format_args!("{}: cannot plug back in: {e}", s.label));
                s.back_at = Some(t + 1.0);
            }
        }

        // The board.
        if let Some(pty) = &mut board_socket.pty {
            input.clear();
            let _ = pty.read_available(&mut input);
            if !input.is_empty() {
                match pty.client_baud() {
                    Some(BOARD_BAUD) | None => {
                        out.clear();
                        board.feed(&input, now_ms, &mut sim, &mut out);
                        if !out.is_empty() {
                            let _ = pty.write(&out);
                        }
                    }
                    Some(baud) => {
                        if !wrong_baud_said {
                            say(
                                t,
                                format_args!(
                                    "board: the host talks at {baud} baud, the board at {BOARD_BAUD}: its bytes are noise"
                                ),
                            );
                            wrong_baud_said = true;
                        }
                    }
                }
            }
        }
        match board.tick(now_ms, &mut sim) {
            Some(BoardEvent::WatchdogStop { silent_ms }) => say(
                t,
                format_args!(
                    "board: watchdog stopped the motors, {silent_ms} ms after the last valid frame"
                ),
            ),
            Some(BoardEvent::BumperStop) => say(t, "board: bumper pressed, motors cut"),
            None => {}
        }

        // The lidar: one scan for every session.
        if let Some(l) = &listener {
            while let Ok((stream, peer)) = l.accept() {
                let _ = stream.set_nonblocking(true);
                let _ = stream.set_nodelay(true);
                say(t, format_args!("lidar tcp: {peer} connected"));
                let mut urg = UrgEmulator::new(now_ms as u32);
                // Hokuyo's Ethernet models answer `%ST` (hokuyolx asks it).
                urg.set_answer_state_command(true);
                sessions.push(TcpSession {
                    stream,
                    urg,
                    peer: peer.to_string(),
                });
            }
        }
        // Stamped when the simulator took it, not when this loop got to it.
        let scan = sim.take_scan();
        let scan_ms = scan
            .as_ref()
            .map_or(now_ms, |s| (s.stamp_s * 1000.0) as u64) as u32;
        let scan_mm = scan.map(|s| {
            s.ranges_m
                .iter()
                .map(|&r| (f64::from(r) * 1000.0).round() as u32)
                .collect::<Vec<u32>>()
        });
        if let Some(log) = &mut truth_log
            && t >= next_truth_s
            && let Some(p) = sim.true_pose()
        {
            next_truth_s = t + 0.1;
            let _ = writeln!(
                log,
                "{}",
                serde_json::json!({ "t": t, "x_m": p.x_m, "y_m": p.y_m, "theta_rad": p.theta_rad, "collisions": sim.collisions() })
            );
        }
        if let (Some(log), Some(mm)) = (&mut scan_log, &scan_mm) {
            let _ = writeln!(
                log,
                "{}",
                serde_json::json!({ "t_ms": now_ms, "ranges_mm": mm })
            );
        }
        if let Some(pty) = &mut lidar_socket.pty {
            input.clear();
            let _ = pty.read_available(&mut input);
            out.clear();
            if !input.is_empty() {
                urg.feed(&input, now_ms as u32, &mut out);
            }
            if let Some(mm) = &scan_mm {
                urg.on_scan(mm, scan_ms, &mut out);
            }
            if !out.is_empty() {
                let _ = pty.write(&out);
            }
        }
        sessions.retain_mut(|s| {
            let mut buf = [0u8; 1024];
            out.clear();
            loop {
                match s.stream.read(&mut buf) {
                    Ok(0) => {
                        say(t, format_args!("lidar tcp: {} disconnected", s.peer));
                        return false;
                    }
                    Ok(n) => s.urg.feed(&buf[..n], now_ms as u32, &mut out),
                    Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                    Err(_) => return false,
                }
            }
            if let Some(mm) = &scan_mm {
                s.urg.on_scan(mm, scan_ms, &mut out);
            }
            write_blocking(&mut s.stream, &out).is_ok()
        });
        // The camera: a frame for each request.
        if let Some(l) = &camera_listener {
            while let Ok((stream, peer)) = l.accept() {
                let _ = stream.set_nonblocking(true);
                let _ = stream.set_nodelay(true);
                say(t, format_args!("camera tcp: {peer} connected"));
                cameras.push(stream);
            }
        }
        cameras.retain_mut(|c| {
            let mut buf = [0u8; 64];
            let asked = match c.read(&mut buf) {
                Ok(0) => return false,
                Ok(n) => buf[..n].iter().filter(|&&b| b == b'F').count(),
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => 0,
                Err(_) => return false,
            };
            for _ in 0..asked {
                out.clear();
                let frame = sim.take_frame();
                let age_s = frame
                    .as_ref()
                    .map_or(0.0, |f| (sim.now_s() - f.stamp_s).max(0.0));
                crate::hw::camera::encode_frame(frame.as_ref(), age_s, &mut out);
                if write_blocking(c, &out).is_err() {
                    return false;
                }
            }
            true
        });
        std::thread::sleep(Duration::from_micros(500));
    }
}

fn write_blocking(stream: &mut TcpStream, mut bytes: &[u8]) -> std::io::Result<()> {
    while !bytes.is_empty() {
        match stream.write(bytes) {
            Ok(0) => return Err(std::io::ErrorKind::WriteZero.into()),
            Ok(n) => bytes = &bytes[n..],
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_micros(200));
            }
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

/// A JSON-lines log file, if one is asked for.
fn line_log(
    path: Option<&std::path::Path>,
) -> Result<Option<std::io::LineWriter<std::fs::File>>, Outcome> {
    let Some(p) = path else {
        return Ok(None);
    };
    std::fs::File::create(p)
        .map(|f| Some(std::io::LineWriter::new(f)))
        .map_err(|e| {
            eprintln!("error: {}: {e}", p.display());
            Outcome::IoError
        })
}

/// stdin's lines on a channel; `None` once it closes.
fn stdin_lines() -> mpsc::Receiver<Option<String>> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in std::io::stdin().lock().lines() {
            match line {
                Ok(l) => {
                    if tx.send(Some(l)).is_err() {
                        return;
                    }
                }
                Err(_) => break,
            }
        }
        let _ = tx.send(None);
    });
    rx
}

/// splitmix64: garbage bytes that are the same for the same seed.
fn next_byte(state: &mut u64) -> u8 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    (z ^ (z >> 31)) as u8
}
