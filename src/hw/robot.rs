//! [`SerialRobot`]: the seed robot's hardware behind the [`Robot`] seam —
//! the motor board over its serial port, the URG-04LX over SCIP 2.0 (serial
//! or TCP) — at wall-clock pace.
//!
//! - The board is driven from the control loop itself: each `advance`
//!   sends the wheel command (or `STOP`) when it starts and again when it
//!   ends (for fresh encoder counts), so a rover that hangs sends nothing
//!   and the board's watchdog stops it.
//! - The lidar streams (`MD`, 3-character ranges, every scan) on a thread
//!   of its own, which reconnects with back-off when the link goes.
//! - [`Robot::health`]: the board silent for `BOARD_SILENCE` fails every
//!   step (the robot cannot move safely); the lidar gone holds the robot
//!   still for up to `LIDAR_HOLD`, then fails the steps until it is back.
//! - BLE goes through the [`BleLink`] given with [`SerialRobot::with_ble`]
//!   (BlueZ on the robot); without one, every read fails with the reason
//!   it could not be opened (`no BLE adapter: …`).

use super::board::driver::{Board, BoardError};
use super::board::protocol::Request;
use super::camera::{CameraFeed, OpenCamera};
use super::port::{self, Address, Link};
use super::scip::driver::{LinkStats, Urg, UrgError, UrgInfo};
use super::scip::transport::Transport;
use crate::ble::BleLink;
use crate::robot::{BleAdvert, BlePoll, CameraFrame, EncoderTicks, Health, LaserScan, Robot};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant};

/// No valid reply for this long and the board counts as gone
/// (`docs/board-protocol.md`: within the 500 ms rover must stop in).
pub const BOARD_SILENCE: Duration = Duration::from_millis(300);
/// How long the robot holds still, waiting for a lost lidar, before the
/// steps fail. Rover's choice: a USB device re-enumerates in about a second.
pub const LIDAR_HOLD: Duration = Duration::from_secs(5);
/// No scan for this long and the lidar counts as gone (it scans at 10 Hz).
pub const LIDAR_STALE: Duration = Duration::from_millis(600);
/// How long `advance` waits at its end for the board's fresh counts.
const FRESH_COUNTS_WAIT: Duration = Duration::from_millis(10);
/// How old the board's counts may be when read: replies come late on a
/// loaded link or host, and a count can lag the wheel. Two 50 Hz readings
/// without a count (40 ms) were not enough: two late replies in a row let
/// a wheel still coasting at 0.3 m/s be reversed, and its counts, taken
/// the wrong way, cost 40° of heading (tests/hardware.rs, the resumed
/// route, about one run in three). Rover's choice: 0.15 s, under the
/// board's 200 ms watchdog; one tick in 0.15 s at 1536 ticks per turn is
/// under 2 mm/s.
const ENCODER_LAG_S: f64 = 0.15;
const BACKOFF_MIN: Duration = Duration::from_millis(100);
const BACKOFF_MAX: Duration = Duration::from_secs(2);
/// A reconnecting board gets this long to answer HELLO (the first connect
/// waits longer, for an Uno's boot loader).
const RECONNECT_HELLO: Duration = Duration::from_millis(400);

/// The scip driver's transport over any device link.
pub struct LinkTransport(pub Box<dyn Link>);

impl Transport for LinkTransport {
    fn write_all(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        self.0.send(bytes)
    }

    fn read_some(&mut self, buf: &mut [u8], timeout: Duration) -> std::io::Result<usize> {
        self.0.recv(buf, timeout)
    }
}

#[derive(Debug, thiserror::Error)]
pub enum HardwareError {
    #[error("motor board: {0}")]
    Board(#[from] BoardError),
    #[error("lidar at {address}: {source}")]
    Lidar { address: String, source: UrgError },
    #[error("camera: {0}")]
    Camera(std::io::Error),
    #[error("lidar: cannot open {address}: {source}")]
    LidarOpen {
        address: String,
        source: std::io::Error,
    },
}

/// Opens the lidar, checks it is a URG-04LX, and starts it streaming.
pub fn start_lidar(address: &Address) -> Result<(Urg<LinkTransport>, UrgInfo), HardwareError> {
    let name = address.to_string();
    let link = port::open(address).map_err(|source| HardwareError::LidarOpen {
        address: name.clone(),
        source,
    })?;
    let mut urg = Urg::new(LinkTransport(link));
    let lidar = |source| HardwareError::Lidar {
        address: name.clone(),
        source,
    };
    let info = urg.connect().map_err(lidar)?.clone();
    urg.laser_on().map_err(lidar)?;
    urg.start_continuous(false).map_err(lidar)?;
    Ok((urg, info))
}

enum LidarMsg {
    Scan(LaserScan, LinkStats),
    Down(String, LinkStats),
    Up,
}

#[derive(Debug, Clone, Default, serde::Serialize)]
struct LidarLink {
    address: String,
    scans: u64,
    checksum_errors: u64,
    bad_status: u64,
    timeouts: u64,
    garbage_bytes: u64,
    outages: u64,
    reconnects: u64,
    /// Scans a second over the run so far.
    scan_rate_hz: f64,
    /// Each outage: when it began (robot time) and what it was.
    events: Vec<String>,
}

pub struct SerialRobot {
    start: Instant,
    board: Option<Board>,
    board_address: Address,
    board_retry_at: Instant,
    board_backoff: Duration,
    ticks: [u64; 2],
    bumpers: u8,
    command: Option<(i16, i16)>,
    next_tick_s: f64,
    lidar_rx: mpsc::Receiver<LidarMsg>,
    lidar_stop: Arc<AtomicBool>,
    lidar_thread: Option<std::thread::JoinHandle<()>>,
    lidar: LidarLink,
    lidar_stats_base: LinkStats,
    lidar_last: Instant,
    lidar_down: Option<(Instant, String)>,
    newest_scan: Option<LaserScan>,
    board_failure: Option<String>,
    /// The board's driver while its port is gone: its counts live on.
    parked: Option<Board>,
    camera: Option<CameraFeed>,
    bumps: u32,
    /// The BLE link, or why there is none.
    ble: Result<Box<dyn BleLink>, String>,
}

impl SerialRobot {
    /// Read sensors through `link`; `Err(why)`: BLE reads fail with `why`.
    pub fn with_ble(mut self, link: Result<Box<dyn BleLink>, String>) -> SerialRobot {
        self.ble = link;
        self
    }

    /// Connects to both devices; any that is missing, busy, silent or not
    /// what it should be is an error before anything moves. The robot's
    /// clock starts at `start_time_s` (a resumed run goes on from its
    /// checkpoint's time).
    pub fn open(
        board: &Address,
        lidar: &Address,
        camera: Option<OpenCamera>,
        camera_rate_hz: f64,
        start_time_s: f64,
    ) -> Result<SerialRobot, HardwareError> {
        let now = Instant::now();
        let start = Duration::try_from_secs_f64(start_time_s)
            .ok()
            .and_then(|d| now.checked_sub(d))
            .unwrap_or(now);
        let camera = camera
            .map(|c| CameraFeed::start(c, camera_rate_hz, start))
            .transpose()
            .map_err(HardwareError::Camera)?;
        let (urg, _info) = start_lidar(lidar)?;
        let board_link = Board::connect(board)?;
        let (tx, rx) = mpsc::channel();
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let stop = Arc::clone(&stop);
            let address = lidar.clone();
            std::thread::spawn(move || lidar_loop(urg, address, tx, stop, start))
        };
        Ok(SerialRobot {
            start,
            board: Some(board_link),
            board_address: board.clone(),
            board_retry_at: now,
            board_backoff: BACKOFF_MIN,
            ticks: [0; 2],
            bumpers: 0,
            command: None,
            next_tick_s: 0.0,
            lidar_rx: rx,
            lidar_stop: stop,
            lidar_thread: Some(thread),
            lidar: LidarLink {
                address: lidar.to_string(),
                ..Default::default()
            },
            lidar_stats_base: LinkStats::default(),
            lidar_last: now,
            lidar_down: None,
            newest_scan: None,
            board_failure: None,
            parked: None,
            camera,
            bumps: 0,
            ble: Err("no BLE adapter: no BLE link was opened".into()),
        })
    }

    fn send(&mut self, request: Request) {
        let Some(board) = &mut self.board else {
            return;
        };
        if let Err(e) = board.request(request) {
            self.board_lost(format!("{e}"));
        }
    }

    fn board_lost(&mut self, why: String) {
        if let Some(b) = self.board.take() {
            // Keep the driver's counts for the report and for reconnecting.
            self.parked = Some(b);
        }
        self.board_failure = Some(why);
        self.board_retry_at = Instant::now() + self.board_backoff;
    }

    fn poll_board(&mut self, wait: Duration) {
        let Some(board) = &mut self.board else {
            std::thread::sleep(wait);
            return;
        };
        if let Err(e) = board.poll(wait) {
            let why = format!("{e}");
            self.board_lost(why);
            return;
        }
        self.ticks = board.ticks();
        if let Some(s) = board.state() {
            if s.bumpers != 0 && self.bumpers == 0 {
                self.bumps += 1;
            }
            self.bumpers = s.bumpers;
        }
        if board.silent_for() > BOARD_SILENCE {
            let why = format!("no reply for {:.1} s", board.silent_for().as_secs_f64());
            // Silent but connected: keep the port, keep asking.
            self.board_failure = Some(why);
        } else if self.board_failure.is_some() {
            self.board_failure = None;
            self.board_backoff = BACKOFF_MIN;
        }
    }

    fn try_reconnect_board(&mut self) {
        if self.board.is_some() || Instant::now() < self.board_retry_at {
            return;
        }
        let Some(parked) = self.parked.as_mut() else {
            return;
        };
        match parked.reconnect(&self.board_address, RECONNECT_HELLO) {
            Ok(()) => {
                self.board = self.parked.take();
                self.board_failure = None;
                self.board_backoff = BACKOFF_MIN;
            }
            Err(_) => {
                self.board_backoff = (self.board_backoff * 2).min(BACKOFF_MAX);
                self.board_retry_at = Instant::now() + self.board_backoff;
            }
        }
    }

    fn drain_lidar(&mut self) {
        while let Ok(msg) = self.lidar_rx.try_recv() {
            match msg {
                LidarMsg::Scan(scan, stats) => {
                    self.lidar_last = Instant::now();
                    self.newest_scan = Some(scan);
                    self.lidar_stats_base = stats;
                    if let Some((since, _)) = self.lidar_down.take() {
                        let t = since.duration_since(self.start).as_secs_f64();
                        self.lidar.events.push(format!(
                            "back at {:.1} s after {:.1} s",
                            self.now_s(),
                            self.now_s() - t
                        ));
                    }
                }
                LidarMsg::Down(why, stats) => {
                    self.lidar_stats_base = stats;
                    if self.lidar_down.is_none() {
                        self.lidar.outages += 1;
                        self.lidar
                            .events
                            .push(format!("lost at {:.1} s: {why}", self.now_s()));
                        self.lidar_down = Some((Instant::now(), why));
                    }
                }
                LidarMsg::Up => self.lidar.reconnects += 1,
            }
        }
        if self.lidar_down.is_none() && self.lidar_last.elapsed() > LIDAR_STALE {
            self.lidar.outages += 1;
            let why = format!(
                "no scan for {:.1} s",
                self.lidar_last.elapsed().as_secs_f64()
            );
            self.lidar
                .events
                .push(format!("lost at {:.1} s: {why}", self.now_s()));
            self.lidar_down = Some((Instant::now(), why));
        }
    }
}

impl Drop for SerialRobot {
    fn drop(&mut self) {
        // The board's watchdog would stop it 200 ms later anyway; a robot
        // that stops now, and is seen to, is better.
        if let Some(b) = &mut self.board {
            b.stop_confirmed(Duration::from_millis(300));
        }
        self.lidar_stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.lidar_thread.take() {
            let _ = t.join();
        }
    }
}

fn mm_s(v_mps: f64) -> i16 {
    (v_mps * 1000.0).round().clamp(-32_000.0, 32_000.0) as i16
}

impl Robot for SerialRobot {
    fn set_wheel_speeds(&mut self, left_mps: f64, right_mps: f64) {
        if !(left_mps.is_finite() && right_mps.is_finite()) {
            self.stop();
            return;
        }
        let c = (mm_s(left_mps), mm_s(right_mps));
        self.command = (c != (0, 0)).then_some(c);
    }

    fn stop(&mut self) {
        self.command = None;
        self.send(Request::Stop);
    }

    /// Sends the wheel command, then reads the devices until `dt_s` has
    /// passed on the wall clock since the last period ended.
    fn advance(&mut self, dt_s: f64) -> f64 {
        if dt_s.is_nan() || dt_s <= 0.0 {
            return self.now_s();
        }
        let now = self.now_s();
        // Periods follow each other; a late one does not push the rest.
        self.next_tick_s = (self.next_tick_s + dt_s).max(now);
        self.try_reconnect_board();
        let request = match self.command {
            Some((l, r)) if self.board_failure.is_none() => Request::SetSpeeds {
                left_mm_s: l,
                right_mm_s: r,
            },
            Some(_) => Request::Stop,
            None => Request::Stop,
        };
        self.send(request);
        loop {
            self.drain_lidar();
            let left = self.next_tick_s - self.now_s();
            if left <= 0.0 {
                break;
            }
            self.poll_board(Duration::from_secs_f64(left.min(0.005)));
        }
        // The odometry this period ends with wants counts of now, not of
        // its start: ask again (the same command) and wait briefly.
        let replies = self.board.as_ref().map(|b| b.stats.replies);
        self.send(request);
        let asked = Instant::now();
        while let Some(r) = replies
            && self.board.as_ref().is_some_and(|b| b.stats.replies == r)
            && asked.elapsed() < FRESH_COUNTS_WAIT
        {
            self.poll_board(Duration::from_millis(1));
        }
        self.now_s()
    }

    fn now_s(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    fn encoders(&self) -> EncoderTicks {
        EncoderTicks {
            left: self.ticks[0],
            right: self.ticks[1],
        }
    }

    fn encoder_lag_s(&self) -> f64 {
        ENCODER_LAG_S
    }

    fn take_scan(&mut self) -> Option<LaserScan> {
        self.newest_scan.take()
    }

    fn take_frame(&mut self) -> Option<CameraFrame> {
        self.camera.as_ref()?.take()
    }

    /// Bumper presses: on the robot a collision is what the bumper felt.
    fn collisions(&self) -> u32 {
        self.bumps
    }

    fn bumper_pressed(&self) -> bool {
        self.bumpers != 0
    }

    fn ble_scan(&mut self) -> Vec<BleAdvert> {
        match &mut self.ble {
            Ok(link) => link.scan(),
            Err(_) => Vec::new(),
        }
    }

    fn ble_start_read(&mut self, address: &str) {
        if let Ok(link) = &mut self.ble {
            link.start_read(address);
        }
    }

    fn ble_poll(&mut self) -> BlePoll {
        match &mut self.ble {
            Ok(link) => link.poll(),
            Err(why) => BlePoll::Failed(why.clone()),
        }
    }

    fn health(&mut self) -> Health {
        if let Some(why) = &self.board_failure {
            return Health::Failed(format!(
                "the motor board at {} is lost: {why}",
                self.board_address
            ));
        }
        match &self.lidar_down {
            None => Health::Ok,
            Some((since, why)) if since.elapsed() < LIDAR_HOLD => Health::Holding(format!(
                "the lidar at {} is lost ({why}); reconnecting",
                self.lidar.address
            )),
            Some((since, why)) => Health::Failed(format!(
                "the lidar at {} is lost for {:.0} s ({why})",
                self.lidar.address,
                since.elapsed().as_secs_f64()
            )),
        }
    }

    fn links(&self) -> Option<serde_json::Value> {
        let board = self
            .board
            .as_ref()
            .or(self.parked.as_ref())
            .map(|b| b.stats.to_json());
        let s = self.lidar_stats_base;
        let t = self.now_s();
        let lidar = LidarLink {
            scans: s.scans,
            checksum_errors: s.checksum_errors,
            bad_status: s.bad_status,
            timeouts: s.timeouts,
            garbage_bytes: s.garbage_bytes,
            scan_rate_hz: if t > 0.0 { s.scans as f64 / t } else { 0.0 },
            ..self.lidar.clone()
        };
        let camera = self.camera.as_ref().map(
            |c| serde_json::json!({ "address": c.name, "frames": c.frames(), "error": c.error() }),
        );
        Some(serde_json::json!({ "board": board, "lidar": lidar, "camera": camera }))
    }
}

/// The lidar's thread: scans to the robot; on a failure, reopen the port
/// with back-off and start streaming again. Counts go on across reconnects.
fn lidar_loop(
    urg: Urg<LinkTransport>,
    address: Address,
    tx: mpsc::Sender<LidarMsg>,
    stop: Arc<AtomicBool>,
    start: Instant,
) {
    let mut base = LinkStats::default();
    let add = |a: LinkStats, b: LinkStats| LinkStats {
        checksum_errors: a.checksum_errors + b.checksum_errors,
        bad_status: a.bad_status + b.bad_status,
        timeouts: a.timeouts + b.timeouts,
        garbage_bytes: a.garbage_bytes + b.garbage_bytes,
        scans: a.scans + b.scans,
    };
    let mut backoff = BACKOFF_MIN;
    let mut current = Some(urg);
    // Our clock minus the sensor's, at the smallest delay seen; a new
    // connection may be a sensor that restarted its clock.
    let mut clock_offset: Option<f64> = None;
    while !stop.load(Ordering::SeqCst) {
        let Some(u) = current.as_mut() else {
            std::thread::sleep(backoff);
            match start_lidar(&address) {
                Ok((u, _)) => {
                    current = Some(u);
                    clock_offset = None;
                    backoff = BACKOFF_MIN;
                    let _ = tx.send(LidarMsg::Up);
                }
                Err(_) => backoff = (backoff * 2).min(BACKOFF_MAX),
            }
            continue;
        };
        match u.next_scan() {
            Ok(scan) => {
                // The sensor's clock says when it scanned; the smallest
                // delay seen maps it onto ours, so late delivery (a busy
                // link, a busy host) does not move the scan in time.
                let received_s = start.elapsed().as_secs_f64();
                let sensor_s = f64::from(scan.timestamp_ms) / 1000.0;
                let offset = clock_offset.get_or_insert(received_s - sensor_s);
                *offset = offset.min(received_s - sensor_s);
                let stamp_s = sensor_s + *offset;
                let stats = add(base, u.stats());
                if tx
                    .send(LidarMsg::Scan(scan.to_laser_scan(stamp_s), stats))
                    .is_err()
                {
                    return;
                }
            }
            // A bad line or a bad status: the stream goes on.
            Err(UrgError::Scip(_)) => {}
            Err(e) => {
                let stats = add(base, u.stats());
                base = stats;
                current = None;
                if tx.send(LidarMsg::Down(e.to_string(), stats)).is_err() {
                    return;
                }
            }
        }
    }
    if let Some(mut u) = current {
        let _ = u.stop();
        let _ = u.laser_off();
    }
}
