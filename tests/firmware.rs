//! The motor board's firmware (`firmware/`) against rover's side of
//! `docs/board-protocol.md`: the AVR image builds and fits the ATmega328P;
//! the same protocol.c and pid.c, built for the host as
//! `firmware/build/host/harness`, answer the frames rover's codec makes with
//! frames rover's codec reads, and their PIDs give rover's duties; and the
//! real image, run on simavr (`firmware/sim/board_sim.c`), talks to rover's
//! codec over a pty and its watchdog keeps the spec's 200 ms.
//!
//! Needs make, cc, avr-gcc and simavr's library (`scripts/setup` installs
//! them); without them the tests fail, saying so.
//!
//! `cargo test --release --test firmware -- --nocapture` prints the image's
//! size, the worst C-vs-rover duty difference and simavr's timings.

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::sync::{OnceLock, mpsc};
use std::time::{Duration, Instant};

use rover::control::Pid;
use rover::hw::board::protocol::{
    Frame, PROTOCOL_VERSION, Reply, Request, Splitter, State, Version, cobs_encode, crc16,
    decode_reply, error_code, flags,
};
use rover::profile::RobotProfile;

fn firmware_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("firmware")
}

fn need(tool: &str) {
    if Command::new(tool).arg("--version").output().is_err() {
        panic!(
            "{tool} is missing: run scripts/setup (as root on Debian it installs the AVR toolchain and simavr)"
        );
    }
}

/// `make -C firmware TARGET`, its stdout; panics with make's output.
fn make(target: &str) -> String {
    need("make");
    let out = Command::new("make")
        .arg("-C")
        .arg(firmware_dir())
        .arg("--no-print-directory")
        .args((!target.is_empty()).then_some(target))
        .output()
        .expect("make runs");
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "make {target} failed:\n{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    text
}

/// Built once: tests run in parallel and must not race two makes.
fn avr_image() -> &'static PathBuf {
    static ELF: OnceLock<PathBuf> = OnceLock::new();
    ELF.get_or_init(|| {
        need("avr-gcc");
        make("");
        firmware_dir().join("build/rover-board.elf")
    })
}

fn harness_path() -> &'static PathBuf {
    static HARNESS: OnceLock<PathBuf> = OnceLock::new();
    HARNESS.get_or_init(|| {
        need("cc");
        make("host");
        firmware_dir().join("build/host/harness")
    })
}

#[test]
fn the_avr_image_fits_the_atmega328p() {
    let elf = avr_image();
    let out = Command::new("avr-size")
        .arg(elf)
        .output()
        .expect("avr-size runs");
    let text = String::from_utf8_lossy(&out.stdout);
    // Berkeley format: a header line, then "text data bss dec hex file".
    let fields: Vec<u64> = text
        .lines()
        .nth(1)
        .unwrap_or_else(|| panic!("avr-size said {text:?}"))
        .split_whitespace()
        .take(3)
        .map(|f| f.parse().expect("a size"))
        .collect();
    let (text_b, data_b, bss_b) = (fields[0], fields[1], fields[2]);
    let flash = text_b + data_b;
    let ram = data_b + bss_b;
    eprintln!("rover-board.elf: flash {flash} B, RAM {ram} B (data {data_b}, bss {bss_b})");
    // 32 KiB of flash less the Uno's 512-byte Optiboot boot loader.
    assert!(flash <= 32 * 1024 - 512, "flash {flash} B");
    // 2 KiB of RAM, leaving the stack at least 512 bytes.
    assert!(ram <= 2048 - 512, "RAM {ram} B");
    assert!(firmware_dir().join("build/rover-board.hex").is_file());
}

/// The host harness, spoken to a line at a time (firmware/test/harness.c).
struct Harness {
    child: Child,
    stdin: Option<ChildStdin>,
    stdout: BufReader<ChildStdout>,
}

impl Harness {
    fn new() -> Harness {
        let mut child = Command::new(harness_path())
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .expect("the harness runs");
        let stdin = child.stdin.take();
        let stdout = BufReader::new(child.stdout.take().unwrap());
        Harness {
            child,
            stdin,
            stdout,
        }
    }

    fn cmd(&mut self, line: &str) -> String {
        let stdin = self.stdin.as_mut().unwrap();
        writeln!(stdin, "{line}").unwrap();
        stdin.flush().unwrap();
        let mut answer = String::new();
        self.stdout.read_line(&mut answer).unwrap();
        let answer = answer.trim_end().to_string();
        assert!(
            !answer.is_empty() && !answer.starts_with("err"),
            "{line:?} -> {answer:?}"
        );
        answer
    }

    /// Bytes arriving at board time `t_ms`; the reply frames, decoded.
    fn send(&mut self, t_ms: u32, bytes: &[u8]) -> Vec<Frame<Reply>> {
        let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
        let answer = self.cmd(&format!("rx {t_ms} {hex}"));
        let hex = answer.strip_prefix("tx").expect("a tx line").trim();
        let raw: Vec<u8> = (0..hex.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
            .collect();
        assert_eq!(raw.last().copied().unwrap_or(0), 0, "replies end with 0x00");
        let mut frames = Vec::new();
        let mut splitter = Splitter::default();
        splitter.feed(&raw, |f| {
            frames.push(decode_reply(f).expect("a reply rover reads"))
        });
        assert_eq!(splitter.dropped_bytes, 0, "stray bytes in {hex}");
        frames
    }

    /// One request, which must get exactly one reply with its seq.
    fn request(&mut self, t_ms: u32, seq: u8, request: Request) -> Reply {
        let frames = self.send(t_ms, &request.encode(seq));
        assert_eq!(frames.len(), 1, "{request:?} -> {frames:?}");
        assert_eq!(frames[0].seq, seq, "the seq is echoed");
        assert_eq!(frames[0].version, PROTOCOL_VERSION);
        frames[0].message
    }

    fn state(&mut self, t_ms: u32, seq: u8, request: Request) -> State {
        match self.request(t_ms, seq, request) {
            Reply::State(s) => s,
            other => panic!("{request:?} -> {other:?}, not STATE"),
        }
    }

    fn hw(&mut self, left: u32, right: u32, bumpers: u8) {
        self.cmd(&format!("hw {left} {right} {bumpers}"));
    }

    fn tick(&mut self, t_ms: u32) {
        self.cmd(&format!("tick {t_ms}"));
    }

    /// The setpoints the board holds, mm/s.
    fn setpoints(&mut self) -> (i32, i32) {
        let answer = self.cmd("state");
        let f: Vec<i32> = answer
            .split_whitespace()
            .skip(1)
            .map(|x| x.parse().unwrap())
            .collect();
        (f[0], f[1])
    }

    fn duty(&mut self, side: u8, setpoint_mm_s: i16, ticks: u32, elapsed_s: f64) -> f64 {
        let answer = self.cmd(&format!("wheel {side} {setpoint_mm_s} {ticks} {elapsed_s}"));
        answer.strip_prefix("duty ").unwrap().parse().unwrap()
    }
}

impl Drop for Harness {
    fn drop(&mut self) {
        drop(self.stdin.take()); // end of input: the harness exits
        let _ = self.child.wait();
    }
}

/// A frame with any header and body, CRC and COBS done right.
fn raw_frame(version: u8, kind: u8, seq: u8, body: &[u8]) -> Vec<u8> {
    let mut raw = vec![version, kind, seq];
    raw.extend_from_slice(body);
    let crc = crc16(&raw);
    raw.extend_from_slice(&crc.to_le_bytes());
    let mut out = Vec::new();
    cobs_encode(&raw, &mut out);
    out
}

const GO: Request = Request::SetSpeeds {
    left_mm_s: 300,
    right_mm_s: -250,
};

#[test]
fn hello_is_answered_with_the_version() {
    let mut h = Harness::new();
    assert_eq!(
        h.request(10, 0, Request::Hello),
        Reply::Version(Version {
            protocol: 1,
            firmware_major: 0,
            firmware_minor: 1,
            pid_rate_hz: 50,
            ticks_per_wheel_rev: 1536,
        })
    );
}

#[test]
fn set_speeds_stop_and_heartbeat_answer_state() {
    let mut h = Harness::new();
    h.hw(1536, 0xFFFF_FFF0, 0);
    let s = h.state(20, 77, GO);
    assert_eq!(
        s,
        State {
            board_ms: 20,
            left_ticks: 1536,
            right_ticks: 0xFFFF_FFF0,
            bumpers: 0,
            flags: flags::MOTORS_ON,
            rx_errors: 0,
        }
    );
    assert_eq!(h.setpoints(), (300, -250));
    // One wheel alone still counts as tracking.
    let one = Request::SetSpeeds {
        left_mm_s: 0,
        right_mm_s: -1,
    };
    assert_eq!(h.state(30, 78, one).flags, flags::MOTORS_ON);
    assert_eq!(h.state(40, 255, Request::Heartbeat).flags, flags::MOTORS_ON);
    assert_eq!(h.setpoints(), (0, -1), "HEARTBEAT changes nothing");
    let s = h.state(50, 0, Request::Stop);
    assert_eq!((s.flags, s.board_ms), (0, 50));
    assert_eq!(h.setpoints(), (0, 0));
}

#[test]
fn a_bad_crc_is_counted_and_not_answered() {
    let mut h = Harness::new();
    let mut bytes = Request::Heartbeat.encode(3);
    bytes[2] ^= 0x40;
    assert_ne!(bytes[2], 0);
    assert!(h.send(10, &bytes).is_empty());
    // Broken COBS (a code running past the frame's end), and a frame too
    // short to hold a header and CRC: dropped and counted too.
    assert!(h.send(11, &[9, 1, 0]).is_empty());
    assert!(h.send(12, &[2, 1, 0]).is_empty());
    assert_eq!(h.state(20, 4, Request::Heartbeat).rx_errors, 3);
}

#[test]
fn garbage_then_a_good_frame_is_answered() {
    let mut h = Harness::new();
    // A short run of garbage ends at the host's next delimiter.
    let mut bytes = vec![0x12, 0x34, 0x56, 0x00];
    bytes.extend(Request::Hello.encode(1));
    let frames = h.send(10, &bytes);
    assert_eq!(frames.len(), 1);
    assert!(matches!(frames[0].message, Reply::Version(_)));
    // Over-long garbage swallows the frame after it (COBS finds its place
    // at the next 0x00; the whole run is one dropped frame), and the one
    // after that is read. Empty frames (0x00 0x00) are padding, not errors.
    let mut bytes: Vec<u8> = (1..=200).collect();
    bytes.extend(Request::Stop.encode(2));
    bytes.extend([0, 0, 0]);
    bytes.extend(Request::Heartbeat.encode(3));
    let frames = h.send(20, &bytes);
    assert_eq!(frames.len(), 1, "{frames:?}");
    assert_eq!(frames[0].seq, 3);
    match frames[0].message {
        Reply::State(s) => assert_eq!(s.rx_errors, 2),
        other => panic!("{other:?}"),
    }
}

#[test]
fn another_version_is_answered_bad_version_in_the_boards_version() {
    let mut h = Harness::new();
    let frames = h.send(10, &Request::Stop.encode_as(2, 9));
    assert_eq!(frames.len(), 1);
    assert_eq!((frames[0].version, frames[0].seq), (PROTOCOL_VERSION, 9));
    assert_eq!(
        frames[0].message,
        Reply::Error {
            code: error_code::BAD_VERSION,
            detail: PROTOCOL_VERSION,
        }
    );
}

#[test]
fn unknown_types_and_bad_lengths_are_answered_with_error() {
    let mut h = Harness::new();
    for (kind, seq) in [(0x07, 1), (0x82, 2), (0x00, 3)] {
        let frames = h.send(10, &raw_frame(1, kind, seq, &[]));
        assert_eq!(frames.len(), 1);
        assert_eq!(frames[0].seq, seq);
        assert_eq!(
            frames[0].message,
            Reply::Error {
                code: error_code::UNKNOWN_TYPE,
                detail: kind,
            }
        );
    }
    for (kind, body, seq) in [
        (0x02, &[1u8, 2][..], 4),
        (0x02, &[1, 2, 3, 4, 5][..], 5),
        (0x01, &[0][..], 6),
        (0x04, &[7, 7][..], 7),
    ] {
        let frames = h.send(20, &raw_frame(1, kind, seq, body));
        assert_eq!(frames.len(), 1);
        assert_eq!(frames[0].seq, seq);
        assert_eq!(
            frames[0].message,
            Reply::Error {
                code: error_code::BAD_LENGTH,
                detail: kind,
            }
        );
    }
    // A bad length is also one of the spec's counted drops; an unknown
    // type is not (the spec's list has no such entry).
    assert_eq!(h.state(30, 8, Request::Heartbeat).rx_errors, 4);
    assert_eq!(h.setpoints(), (0, 0), "no SET_SPEEDS was obeyed");
}

#[test]
fn the_watchdog_stops_the_motors_after_200_ms_of_silence() {
    // 199 ms after the last frame the motors still run.
    let mut h = Harness::new();
    assert_eq!(h.state(1000, 0, GO).flags, flags::MOTORS_ON);
    h.tick(1199);
    assert_eq!(h.setpoints(), (300, -250));
    assert_eq!(h.state(1199, 1, Request::Heartbeat).flags, flags::MOTORS_ON);
    // A heartbeat fed it: 199 ms from there, still running.
    assert_eq!(h.state(1398, 2, Request::Heartbeat).flags, flags::MOTORS_ON);
    // 200 ms: stopped, whether a tick or a late frame sees it first.
    h.tick(1598);
    assert_eq!(h.setpoints(), (0, 0));
    assert_eq!(
        h.state(1600, 3, Request::Heartbeat).flags,
        flags::WATCHDOG_STOP
    );
    assert_eq!(h.state(1650, 4, Request::Stop).flags, flags::WATCHDOG_STOP);
    // A new SET_SPEEDS starts them again and clears the flag.
    assert_eq!(h.state(1700, 5, GO).flags, flags::MOTORS_ON);

    let mut h = Harness::new();
    h.state(2000, 0, GO);
    assert_eq!(
        h.state(2200, 1, Request::Heartbeat).flags,
        flags::WATCHDOG_STOP,
        "a frame 200 ms late finds the motors already stopped"
    );

    // The clock wraps after 49 days; the watchdog does not notice.
    let mut h = Harness::new();
    h.state(u32::MAX - 50, 0, GO);
    assert_eq!(h.state(148, 1, Request::Heartbeat).flags, flags::MOTORS_ON);
    h.tick(348);
    assert_eq!(h.setpoints(), (0, 0));
}

#[test]
fn a_bumper_stops_the_motors_until_the_next_set_speeds() {
    let mut h = Harness::new();
    h.state(10, 0, GO);
    h.hw(5, 6, 0b010);
    h.tick(11);
    assert_eq!(h.setpoints(), (0, 0), "cut at once");
    let s = h.state(12, 1, Request::Heartbeat);
    assert_eq!((s.flags, s.bumpers), (flags::BUMPER_STOP, 0b010));
    // A SET_SPEEDS while the bumper is still pressed is obeyed (backing off).
    let back = Request::SetSpeeds {
        left_mm_s: -100,
        right_mm_s: -100,
    };
    assert_eq!(h.state(20, 2, back).flags, flags::MOTORS_ON);
    h.tick(30);
    assert_eq!(h.setpoints(), (-100, -100));
    // Another bumper pressed: cut again.
    h.hw(5, 6, 0b110);
    assert_eq!(h.state(40, 3, Request::Heartbeat).flags, flags::BUMPER_STOP);
}

/// Rover's wheel controller (src/sim/arduino.rs) around its public `Pid`:
/// `Arduino` is crate-private, so its per-wheel step is restated here.
struct RoverWheel {
    pid: Pid,
    sign: f64,
    last_ticks: u32,
    tick_m: f64,
}

impl RoverWheel {
    fn step(&mut self, setpoint_mm_s: i16, ticks: u32, elapsed_s: f64) -> f64 {
        let counted = ticks.wrapping_sub(self.last_ticks);
        self.last_ticks = ticks;
        let setpoint_mps = f64::from(setpoint_mm_s) / 1000.0;
        if setpoint_mps != 0.0 {
            self.sign = setpoint_mps.signum();
        }
        let measured_mps = self.sign * f64::from(counted) * self.tick_m / elapsed_s;
        if setpoint_mps == 0.0 {
            self.pid.reset();
            0.0
        } else {
            self.pid
                .update(setpoint_mps * 3.6, measured_mps * 3.6, 1.0 / 50.0)
        }
    }
}

#[test]
fn the_c_pid_gives_rovers_duties() {
    let profile =
        RobotProfile::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("robots/nexus-2wd.yaml"))
            .expect("the seed's profile");
    assert_eq!(profile.encoder_ticks_per_wheel_rev, 1536);
    let tick_m = std::f64::consts::PI * profile.wheel_diameter_m
        / f64::from(profile.encoder_ticks_per_wheel_rev);
    let mut h = Harness::new();
    for (side, gains) in [(0u8, profile.pid_left), (1, profile.pid_right)] {
        let mut rover = RoverWheel {
            pid: Pid::new(gains, -1.0, 1.0),
            sign: 1.0,
            last_ticks: 0,
            tick_m,
        };
        // Setpoints (mm/s), edges counted in the period, the period's length:
        // a start from rest (saturating), tracking, overshoot, a reversal,
        // a stop (reset) and a restart, a late loop, a full-speed step.
        let mut steps: Vec<(i16, u32, f64)> = Vec::new();
        for k in 0..15 {
            steps.push((300, k * 2, 0.02));
        }
        for k in 0..10 {
            steps.push((300, 22 - k, 0.02));
        }
        steps.extend([(300, 40, 0.02), (300, 0, 0.021), (-200, 15, 0.02)]);
        for k in 0..8 {
            steps.push((-200, 10 + k, 0.019));
        }
        steps.extend([(0, 5, 0.02), (0, 0, 0.02), (150, 0, 0.02), (150, 3, 0.02)]);
        for k in 0..10 {
            steps.push((833, 30 + 3 * k, 0.02));
        }
        steps.extend([(-833, 60, 0.02), (-833, 0, 0.02), (1, 0, 0.02)]);
        let mut ticks: u32 = 0xFFFF_FF00; // wraps along the way
        let mut worst: f64 = 0.0;
        for (i, &(sp, counted, elapsed)) in steps.iter().enumerate() {
            ticks = ticks.wrapping_add(counted);
            if i == 0 {
                rover.last_ticks = 0xFFFF_FF00;
                // The C wheel starts at 0: align it with a stopped period.
                h.duty(side, 0, 0xFFFF_FF00, 0.02);
            }
            let want = rover.step(sp, ticks, elapsed);
            let got = h.duty(side, sp, ticks, elapsed);
            worst = worst.max((want - got).abs());
            assert!(
                (want - got).abs() < 1e-5,
                "wheel {side}, step {i} ({sp} mm/s, {counted} edges): rover {want}, C {got}"
            );
        }
        eprintln!("wheel {side}: worst |rover - C| duty {worst:.2e}");
    }
}

fn board_sim_path() -> &'static PathBuf {
    static SIM: OnceLock<PathBuf> = OnceLock::new();
    SIM.get_or_init(|| {
        assert!(
            Path::new("/usr/include/simavr/sim_avr.h").is_file(),
            "simavr's headers are missing: run scripts/setup (it installs libsimavr-dev)"
        );
        make("sim");
        firmware_dir().join("build/board_sim")
    })
}

/// rover's side of a serial link to the simulated board, over its pty.
struct Link {
    port: std::fs::File,
    bytes: std::sync::mpsc::Receiver<u8>,
}

impl Link {
    /// Sends a request and waits up to `timeout` for a frame that decodes.
    fn request(&mut self, seq: u8, request: Request, timeout: Duration) -> Option<Frame<Reply>> {
        self.port.write_all(&request.encode(seq)).unwrap();
        self.port.flush().unwrap();
        let deadline = Instant::now() + timeout;
        let mut splitter = Splitter::default();
        loop {
            let left = deadline.checked_duration_since(Instant::now())?;
            let b = self.bytes.recv_timeout(left).ok()?;
            let mut got = None;
            splitter.feed(&[b], |f| got = decode_reply(f).ok());
            // A late answer to an earlier request is not this one's.
            if let Some(frame) = got.filter(|f| f.seq == seq) {
                return Some(frame);
            }
        }
    }

    fn state(&mut self, seq: u8, request: Request) -> State {
        // Generous: simavr on a loaded machine may run below real time.
        let frame = self
            .request(seq, request, Duration::from_secs(3))
            .unwrap_or_else(|| panic!("no reply to {request:?}"));
        assert_eq!(frame.seq, seq);
        match frame.message {
            Reply::State(s) => s,
            other => panic!("{request:?} -> {other:?}"),
        }
    }
}

/// Kills the simulator however the test ends.
struct Sim(Child);

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The real image on simavr (firmware/sim/board_sim.c: UART0 on a pty,
/// encoder edges in proportion to the PWM duty), spoken to over the pty
/// with rover's codec.
#[test]
fn the_image_on_simavr_answers_rover_and_its_watchdog_stops_the_motors() {
    let elf = avr_image();
    let mut sim = Sim(Command::new(board_sim_path())
        .arg(elf)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("board_sim runs"));
    // Its stdout: "pty PATH", then "motors on|off MS" (simulated ms).
    let (lines_tx, lines) = mpsc::channel::<String>();
    let stdout = BufReader::new(sim.0.stdout.take().unwrap());
    std::thread::spawn(move || {
        for line in stdout.lines().map_while(Result::ok) {
            if lines_tx.send(line).is_err() {
                break;
            }
        }
    });
    let pty = loop {
        let line = lines
            .recv_timeout(Duration::from_secs(10))
            .expect("board_sim names its pty");
        if let Some(p) = line.strip_prefix("pty ") {
            break p.to_string();
        }
    };
    // Raw, as a serial port: no echo, no newline translation.
    let stty = Command::new("stty")
        .args(["-F", &pty, "raw", "-echo"])
        .status()
        .expect("stty runs");
    assert!(stty.success());
    let port = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&pty)
        .unwrap();
    let (bytes_tx, bytes) = mpsc::channel();
    let mut reader = port.try_clone().unwrap();
    std::thread::spawn(move || {
        let mut buf = [0u8; 256];
        while let Ok(n @ 1..) = std::io::Read::read(&mut reader, &mut buf) {
            if buf[..n].iter().any(|&b| bytes_tx.send(b).is_err()) {
                break;
            }
        }
    });
    let mut link = Link { port, bytes };

    let hello = (0..3)
        .find_map(|seq| link.request(seq, Request::Hello, Duration::from_secs(3)))
        .expect("the board answers HELLO");
    assert!(
        matches!(
            hello.message,
            Reply::Version(Version {
                protocol: 1,
                pid_rate_hz: 50,
                ticks_per_wheel_rev: 1536,
                ..
            })
        ),
        "{hello:?}"
    );

    let go = Request::SetSpeeds {
        left_mm_s: 300,
        right_mm_s: 200,
    };
    let first = link.state(10, go);
    assert_eq!(first.flags, flags::MOTORS_ON);
    // Rover's pace: a request each 20 ms, for two seconds; the wheels'
    // speeds are taken over the second one, once the PIDs have settled.
    let mut last = first;
    let mut first = first;
    for seq in 11..111u8 {
        std::thread::sleep(Duration::from_millis(20));
        last = link.state(seq, Request::Heartbeat);
        assert_eq!(last.flags, flags::MOTORS_ON, "{last:?}");
        if seq == 60 {
            first = last;
        }
    }
    let dt_s = f64::from(last.board_ms - first.board_ms) / 1000.0;
    let tick_mm = std::f64::consts::PI * 145.0 / 1536.0;
    let speed = |a: u32, b: u32| f64::from(b.wrapping_sub(a)) * tick_mm / dt_s;
    let (left, right) = (
        speed(first.left_ticks, last.left_ticks),
        speed(first.right_ticks, last.right_ticks),
    );
    eprintln!(
        "simavr: SET_SPEEDS 300/200 mm/s, the wheels over {dt_s:.3} board-s after 1 s: {left:.0}/{right:.0} mm/s"
    );
    // The PIDs hold the setpoints (loosely: the motor model is crude).
    assert!((left - 300.0).abs() < 60.0, "left {left} mm/s");
    assert!((right - 200.0).abs() < 60.0, "right {right} mm/s");

    // Silence: the board's watchdog cuts the motors 200 ms after the last
    // frame, on its own clock.
    let mut off = None;
    let deadline = Instant::now() + Duration::from_secs(10);
    while let Some(left) = deadline.checked_duration_since(Instant::now()) {
        let Ok(line) = lines.recv_timeout(left) else {
            break;
        };
        let mut f = line.split_whitespace();
        if let (Some("motors"), Some(state), Some(ms)) = (f.next(), f.next(), f.next()) {
            let ms: f64 = ms.parse().unwrap();
            if ms > f64::from(last.board_ms) {
                // The last change wins: a duty crossing zero is no stop.
                off = (state == "off").then_some(ms);
                if off.is_some() {
                    // Wait a little for any change after it.
                    if let Ok(more) = lines.recv_timeout(Duration::from_millis(300)) {
                        assert!(!more.starts_with("motors on"), "{more}");
                    }
                    break;
                }
            }
        }
    }
    let off = off.expect("the watchdog cut the motors");
    let silence = off - f64::from(last.board_ms);
    eprintln!("simavr: watchdog cut the motors {silence:.1} board-ms after the last frame");
    assert!((199.0..=205.0).contains(&silence), "{silence} ms");
    let s = link.state(111, Request::Heartbeat);
    assert_eq!(s.flags, flags::WATCHDOG_STOP, "{s:?}");
    assert_eq!(link.state(112, go).flags, flags::MOTORS_ON);
    assert_eq!(link.state(113, Request::Stop).flags, 0);
}
