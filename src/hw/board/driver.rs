//! The host's side of the motor-board link (`docs/board-protocol.md`).
//! Single-threaded on purpose: requests go out only when the control loop
//! calls, so a rover that hangs lets the board's watchdog stop the motors.

use super::protocol::{
    FrameError, PROTOCOL_VERSION, Reply, Request, Splitter, State, Version, decode_reply,
    error_code, flags,
};
use crate::hw::port::{self, Address, Link};
use serde::Serialize;
use std::collections::VecDeque;
use std::time::{Duration, Instant};
use thiserror::Error;

/// A reply later than this counts as lost (the protocol's figure).
pub const REPLY_TIMEOUT: Duration = Duration::from_millis(100);
/// How long `connect` says HELLO before it gives up: an Uno resets when its
/// port opens and listens to its boot loader for about 1.5 s first.
pub const HELLO_FOR: Duration = Duration::from_secs(3);
const HELLO_EVERY: Duration = Duration::from_millis(250);

#[derive(Debug, Error)]
pub enum BoardError {
    #[error("cannot open {address}: {source}")]
    Open {
        address: String,
        source: std::io::Error,
    },
    #[error("{address}: no rover board answered within {secs:.1} s{noise}")]
    NoAnswer {
        address: String,
        secs: f64,
        noise: String,
    },
    #[error(
        "{address}: the board speaks protocol version {board}, rover speaks {PROTOCOL_VERSION}; flash the firmware in firmware/ (see firmware/README.md)"
    )]
    WrongVersion { address: String, board: u8 },
    #[error("{address}: {source}")]
    Io {
        address: String,
        source: std::io::Error,
    },
}

/// Link quality, for the run report.
#[derive(Debug, Clone, Default, Serialize)]
pub struct BoardStats {
    pub requests: u64,
    pub replies: u64,
    pub lost: u64,
    pub crc_errors: u64,
    pub garbage_bytes: u64,
    pub error_replies: u64,
    pub reconnects: u64,
    /// The board's own count of frames it dropped (`STATE.rx_errors`).
    pub board_rx_errors: u16,
    #[serde(skip)]
    pub rtt_ms: Vec<f32>,
}

impl BoardStats {
    /// Mean, p50, p95 and max round-trip time in ms.
    pub fn rtt_summary(&self) -> Option<[f64; 4]> {
        if self.rtt_ms.is_empty() {
            return None;
        }
        let mut v = self.rtt_ms.clone();
        v.sort_by(f32::total_cmp);
        let at = |q: f64| f64::from(v[((v.len() - 1) as f64 * q).round() as usize]);
        let mean = v.iter().map(|&x| f64::from(x)).sum::<f64>() / v.len() as f64;
        Some([mean, at(0.5), at(0.95), at(1.0)])
    }

    pub fn to_json(&self) -> serde_json::Value {
        let mut v = serde_json::to_value(self).unwrap_or_default();
        if let (Some(m), Some([mean, p50, p95, max])) = (v.as_object_mut(), self.rtt_summary()) {
            m.insert(
                "rtt_ms".into(),
                serde_json::json!({ "mean": mean, "p50": p50, "p95": p95, "max": max }),
            );
        }
        v
    }
}

pub struct Board {
    link: Box<dyn Link>,
    seq: u8,
    splitter: Splitter,
    outstanding: VecDeque<(u8, Instant)>,
    /// When the first request since the last reply went out: the board is
    /// silent only when it leaves a request unanswered, not when rover
    /// itself asked nothing for a while.
    unanswered_since: Option<Instant>,
    state: Option<State>,
    ticks: [u64; 2],
    last_raw: Option<[u32; 2]>,
    pub version: Version,
    pub stats: BoardStats,
}

impl Board {
    /// Opens the port and says HELLO until a `VERSION` comes back.
    pub fn connect(address: &Address) -> Result<Board, BoardError> {
        let name = address.to_string();
        let link = port::open(address).map_err(|source| BoardError::Open {
            address: name.clone(),
            source,
        })?;
        Board::handshake(link, name, BoardStats::default(), HELLO_FOR)
    }

    fn handshake(
        mut link: Box<dyn Link>,
        address: String,
        stats: BoardStats,
        hello_for: Duration,
    ) -> Result<Board, BoardError> {
        let io = |source| BoardError::Io {
            address: address.clone(),
            source,
        };
        let start = Instant::now();
        let mut splitter = Splitter::default();
        let mut noise = 0u64;
        let mut seq = 0u8;
        let mut buf = [0u8; 256];
        while start.elapsed() < hello_for {
            link.send(&Request::Hello.encode(seq)).map_err(io)?;
            let asked = Instant::now();
            while asked.elapsed() < HELLO_EVERY {
                let n = link.recv(&mut buf, Duration::from_millis(20)).map_err(io)?;
                let mut frames = Vec::new();
                splitter.feed(&buf[..n], |f| frames.push(f.to_vec()));
                for f in frames {
                    match decode_reply(&f) {
                        Ok(frame) => match frame.message {
                            Reply::Version(version) if version.protocol == PROTOCOL_VERSION => {
                                return Ok(Board {
                                    link,
                                    seq: seq.wrapping_add(1),
                                    splitter: Splitter::default(),
                                    outstanding: VecDeque::new(),
                                    unanswered_since: None,
                                    state: None,
                                    ticks: [0; 2],
                                    last_raw: None,
                                    version,
                                    stats,
                                });
                            }
                            Reply::Version(v) => {
                                return Err(BoardError::WrongVersion {
                                    address,
                                    board: v.protocol,
                                });
                            }
                            Reply::Error {
                                code: error_code::BAD_VERSION,
                                detail,
                            } => {
                                return Err(BoardError::WrongVersion {
                                    address,
                                    board: detail,
                                });
                            }
                            _ => {}
                        },
                        Err(FrameError::Version(v, _)) => {
                            return Err(BoardError::WrongVersion { address, board: v });
                        }
                        Err(_) => noise += f.len() as u64,
                    }
                }
            }
            seq = seq.wrapping_add(1);
        }
        let noise = noise + splitter.dropped_bytes;
        let noise = if noise > 0 {
            format!(
                " ({noise} bytes came back but no valid frame: a wrong baud rate, or not a rover board?)"
            )
        } else {
            " (nothing came back: is it powered, flashed with firmware/, and set to the same baud rate?)"
                .to_string()
        };
        Err(BoardError::NoAnswer {
            address,
            secs: hello_for.as_secs_f64(),
            noise,
        })
    }

    /// Sends a request now; its reply is read by [`Board::poll`].
    pub fn request(&mut self, request: Request) -> std::io::Result<()> {
        let bytes = request.encode(self.seq);
        self.link.send(&bytes)?;
        let now = Instant::now();
        self.outstanding.push_back((self.seq, now));
        self.unanswered_since.get_or_insert(now);
        self.seq = self.seq.wrapping_add(1);
        self.stats.requests += 1;
        Ok(())
    }

    /// Reads what has come, waiting up to `wait` for the first byte.
    pub fn poll(&mut self, wait: Duration) -> std::io::Result<()> {
        let mut buf = [0u8; 512];
        let n = self.link.recv(&mut buf, wait)?;
        let mut frames = Vec::new();
        let before = self.splitter.dropped_bytes;
        self.splitter.feed(&buf[..n], |f| frames.push(f.to_vec()));
        self.stats.garbage_bytes += self.splitter.dropped_bytes - before;
        let now = Instant::now();
        for f in frames {
            match decode_reply(&f) {
                Ok(frame) => self.on_reply(frame.seq, frame.message, now),
                Err(FrameError::Cobs | FrameError::Size(_) | FrameError::Crc { .. }) => {
                    self.stats.crc_errors += 1;
                }
                Err(_) => self.stats.error_replies += 1,
            }
        }
        // Requests whose reply is overdue are lost.
        while let Some(&(_, sent)) = self.outstanding.front() {
            if now.duration_since(sent) > REPLY_TIMEOUT {
                self.outstanding.pop_front();
                self.stats.lost += 1;
            } else {
                break;
            }
        }
        Ok(())
    }

    fn on_reply(&mut self, seq: u8, reply: Reply, now: Instant) {
        // Replies come in order: those before this one are lost.
        let Some(pos) = self.outstanding.iter().position(|&(s, _)| s == seq) else {
            self.stats.lost += 1;
            return;
        };
        for _ in 0..pos {
            self.outstanding.pop_front();
            self.stats.lost += 1;
        }
        let Some((_, sent)) = self.outstanding.pop_front() else {
            return;
        };
        self.stats.replies += 1;
        self.stats
            .rtt_ms
            .push(now.duration_since(sent).as_secs_f32() * 1000.0);
        self.unanswered_since = None;
        match reply {
            Reply::State(s) => {
                let raw = [s.left_ticks, s.right_ticks];
                if let Some(last) = self.last_raw {
                    for i in 0..2 {
                        self.ticks[i] += u64::from(raw[i].wrapping_sub(last[i]));
                    }
                }
                self.last_raw = Some(raw);
                self.stats.board_rx_errors = s.rx_errors;
                self.state = Some(s);
            }
            Reply::Error { .. } => self.stats.error_replies += 1,
            Reply::Version(_) => {}
        }
    }

    /// Sends STOP until the board answers with its motors off, for up to
    /// `limit`; true once it has. For the last words to a board: a port
    /// closed right after a write can lose what the device had not read.
    pub fn stop_confirmed(&mut self, limit: Duration) -> bool {
        let start = Instant::now();
        while start.elapsed() < limit {
            let asked = Instant::now();
            if self.request(Request::Stop).is_err() {
                return false;
            }
            let before = self.stats.replies;
            while asked.elapsed() < Duration::from_millis(50) {
                if self.poll(Duration::from_millis(10)).is_err() {
                    return false;
                }
                if self.stats.replies > before
                    && self.state.is_some_and(|s| s.flags & flags::MOTORS_ON == 0)
                {
                    return true;
                }
            }
        }
        false
    }

    /// How long the board has left a request unanswered.
    pub fn silent_for(&self) -> Duration {
        self.unanswered_since
            .map_or(Duration::ZERO, |t| t.elapsed())
    }

    pub fn state(&self) -> Option<State> {
        self.state
    }

    /// Encoder ticks since this driver's first `STATE`, continued across
    /// reconnections (a board that reset starts counting from 0 again).
    pub fn ticks(&self) -> [u64; 2] {
        self.ticks
    }

    /// Reopens the port after it went away; the counts go on.
    pub fn reconnect(&mut self, address: &Address, hello_for: Duration) -> Result<(), BoardError> {
        let name = address.to_string();
        let link = port::open(address).map_err(|source| BoardError::Open {
            address: name.clone(),
            source,
        })?;
        let mut stats = self.stats.clone();
        stats.reconnects += 1;
        let ticks = self.ticks;
        *self = Board::handshake(link, name, stats, hello_for)?;
        self.ticks = ticks;
        Ok(())
    }
}
