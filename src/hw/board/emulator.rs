//! The motor board's side of the protocol, for `rover sim-device`: it turns
//! requests into wheel speed setpoints of a simulated robot and answers with
//! its encoder ticks and bumpers, with the firmware's watchdog. The wheel
//! PIDs are the simulator's (`sim/arduino.rs`), as the firmware's are.

use super::protocol::{
    FrameError, PROTOCOL_VERSION, Reply, Request, Splitter, State, Version, decode_request,
    error_code, flags,
};
use crate::robot::Robot;

/// The firmware's watchdog (`docs/board-protocol.md`).
pub const WATCHDOG_MS: u64 = 200;
pub const FIRMWARE_VERSION: (u8, u8) = (0, 1);

/// Faults a test or a technician switches on (`sim-device`'s commands).
#[derive(Debug, Clone, Default)]
pub struct BoardFaults {
    /// Answers nothing and ignores everything (a hung or unplugged board).
    pub silent: bool,
    /// Corrupts the CRC of this many coming replies.
    pub corrupt_replies: u32,
    /// Claims this protocol version instead of ours.
    pub version: Option<u8>,
}

/// What the board did on its own, for the device's log.
#[derive(Debug, Clone, PartialEq)]
pub enum BoardEvent {
    /// The watchdog stopped the motors this long after the last valid frame.
    WatchdogStop {
        silent_ms: u64,
    },
    BumperStop,
}

pub struct BoardEmulator {
    splitter: Splitter,
    last_valid_ms: Option<u64>,
    flags: u8,
    rx_errors: u16,
    pub faults: BoardFaults,
    pid_rate_hz: u16,
    ticks_per_wheel_rev: u16,
}

impl BoardEmulator {
    pub fn new(pid_rate_hz: u16, ticks_per_wheel_rev: u16) -> BoardEmulator {
        BoardEmulator {
            splitter: Splitter::default(),
            last_valid_ms: None,
            flags: 0,
            rx_errors: 0,
            faults: BoardFaults::default(),
            pid_rate_hz,
            ticks_per_wheel_rev,
        }
    }

    /// Bytes from the host, at board time `now_ms`; replies go to `out`.
    pub fn feed(&mut self, bytes: &[u8], now_ms: u64, hw: &mut dyn Robot, out: &mut Vec<u8>) {
        if self.faults.silent {
            return;
        }
        let mut frames = Vec::new();
        let before = self.splitter.dropped_bytes;
        self.splitter.feed(bytes, |f| frames.push(f.to_vec()));
        if self.splitter.dropped_bytes > before {
            self.rx_errors = self.rx_errors.wrapping_add(1);
        }
        let version = self.faults.version.unwrap_or(PROTOCOL_VERSION);
        for f in frames {
            let seq = super::protocol::cobs_decode(&f)
                .ok()
                .and_then(|raw| raw.get(2).copied())
                .unwrap_or(0);
            let reply = match decode_request(&f) {
                // A board of another version reads the header only.
                Ok(frame) if version != PROTOCOL_VERSION => {
                    Some((frame.seq, self.bad_version(version)))
                }
                Ok(frame) => {
                    self.last_valid_ms = Some(now_ms);
                    Some((frame.seq, self.handle(frame.message, now_ms, hw)))
                }
                Err(FrameError::Version(..)) => Some((seq, self.bad_version(version))),
                Err(FrameError::UnknownType(t)) => Some((
                    seq,
                    Reply::Error {
                        code: error_code::UNKNOWN_TYPE,
                        detail: t,
                    },
                )),
                Err(FrameError::Length(t, _)) => Some((
                    seq,
                    Reply::Error {
                        code: error_code::BAD_LENGTH,
                        detail: t,
                    },
                )),
                Err(_) => {
                    self.rx_errors = self.rx_errors.wrapping_add(1);
                    None
                }
            };
            if let Some((seq, reply)) = reply {
                let mut bytes = reply.encode(seq);
                if let Reply::Error {
                    code: error_code::BAD_VERSION,
                    ..
                } = reply
                {
                    // The reply's own header carries the board's version.
                    bytes = reencode_version(&bytes, version);
                }
                if self.faults.corrupt_replies > 0 {
                    self.faults.corrupt_replies -= 1;
                    // The CRC's low byte sits just before the delimiter.
                    let n = bytes.len();
                    if n >= 3 {
                        bytes[n - 3] ^= 0x5A;
                        if bytes[n - 3] == 0 {
                            bytes[n - 3] = 0x5A;
                        }
                    }
                }
                out.extend_from_slice(&bytes);
            }
        }
    }

    fn bad_version(&self, version: u8) -> Reply {
        Reply::Error {
            code: error_code::BAD_VERSION,
            detail: version,
        }
    }

    fn handle(&mut self, request: Request, now_ms: u64, hw: &mut dyn Robot) -> Reply {
        match request {
            Request::Hello => {
                return Reply::Version(Version {
                    protocol: self.faults.version.unwrap_or(PROTOCOL_VERSION),
                    firmware_major: FIRMWARE_VERSION.0,
                    firmware_minor: FIRMWARE_VERSION.1,
                    pid_rate_hz: self.pid_rate_hz,
                    ticks_per_wheel_rev: self.ticks_per_wheel_rev,
                });
            }
            Request::SetSpeeds {
                left_mm_s,
                right_mm_s,
            } => {
                self.flags &= !(flags::WATCHDOG_STOP | flags::BUMPER_STOP);
                if left_mm_s == 0 && right_mm_s == 0 {
                    hw.stop();
                    self.flags &= !flags::MOTORS_ON;
                } else {
                    hw.set_wheel_speeds(
                        f64::from(left_mm_s) / 1000.0,
                        f64::from(right_mm_s) / 1000.0,
                    );
                    self.flags |= flags::MOTORS_ON;
                }
            }
            Request::Stop => {
                hw.stop();
                self.flags &= !flags::MOTORS_ON;
            }
            Request::Heartbeat => {}
        }
        Reply::State(self.state(now_ms, hw))
    }

    pub fn state(&self, now_ms: u64, hw: &dyn Robot) -> State {
        let t = hw.encoders();
        State {
            board_ms: now_ms as u32,
            left_ticks: t.left as u32,
            right_ticks: t.right as u32,
            bumpers: u8::from(hw.bumper_pressed()),
            flags: self.flags,
            rx_errors: self.rx_errors,
        }
    }

    /// The board's own loop, at every physics step: watchdog and bumpers.
    pub fn tick(&mut self, now_ms: u64, hw: &mut dyn Robot) -> Option<BoardEvent> {
        if self.flags & flags::MOTORS_ON != 0 && hw.bumper_pressed() {
            self.flags = (self.flags & !flags::MOTORS_ON) | flags::BUMPER_STOP;
            hw.stop();
            return Some(BoardEvent::BumperStop);
        }
        let silent_ms = now_ms.saturating_sub(self.last_valid_ms.unwrap_or(0));
        if self.flags & flags::MOTORS_ON != 0 && silent_ms >= WATCHDOG_MS {
            self.flags = (self.flags & !flags::MOTORS_ON) | flags::WATCHDOG_STOP;
            hw.stop();
            return Some(BoardEvent::WatchdogStop { silent_ms });
        }
        None
    }
}

/// `bytes` (one encoded frame) with its version byte set to `version`.
fn reencode_version(bytes: &[u8], version: u8) -> Vec<u8> {
    let body = &bytes[..bytes.len() - 1];
    let Ok(mut raw) = super::protocol::cobs_decode(body) else {
        return bytes.to_vec();
    };
    raw[0] = version;
    let n = raw.len() - 2;
    let crc = super::protocol::crc16(&raw[..n]);
    raw[n..].copy_from_slice(&crc.to_le_bytes());
    let mut out = Vec::new();
    super::protocol::cobs_encode(&raw, &mut out);
    out
}
