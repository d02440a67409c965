//! The motor-board protocol's bytes (`docs/board-protocol.md`): COBS framing,
//! CRC-16/CCITT-FALSE, the messages. No I/O.

use thiserror::Error;

pub const PROTOCOL_VERSION: u8 = 1;
/// A decoded frame's size limit, CRC included.
pub const MAX_FRAME: usize = 32;
const HEADER: usize = 3;
const CRC: usize = 2;

pub mod flags {
    pub const MOTORS_ON: u8 = 1;
    pub const WATCHDOG_STOP: u8 = 2;
    pub const BUMPER_STOP: u8 = 4;
}

pub mod error_code {
    pub const BAD_VERSION: u8 = 1;
    pub const UNKNOWN_TYPE: u8 = 2;
    pub const BAD_LENGTH: u8 = 3;
}

/// What the host asks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Request {
    Hello,
    SetSpeeds { left_mm_s: i16, right_mm_s: i16 },
    Stop,
    Heartbeat,
}

/// The board's `VERSION` reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Version {
    pub protocol: u8,
    pub firmware_major: u8,
    pub firmware_minor: u8,
    pub pid_rate_hz: u16,
    pub ticks_per_wheel_rev: u16,
}

/// The board's `STATE` reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct State {
    pub board_ms: u32,
    pub left_ticks: u32,
    pub right_ticks: u32,
    pub bumpers: u8,
    pub flags: u8,
    pub rx_errors: u16,
}

/// What the board answers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reply {
    Version(Version),
    State(State),
    Error { code: u8, detail: u8 },
}

/// A decoded frame: its header and message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame<M> {
    pub version: u8,
    pub seq: u8,
    pub message: M,
}

#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum FrameError {
    #[error("broken COBS encoding")]
    Cobs,
    #[error("frame of {0} bytes (5..={MAX_FRAME} allowed)")]
    Size(usize),
    #[error("CRC mismatch (frame says {got:#06x}, bytes give {want:#06x})")]
    Crc { got: u16, want: u16 },
    /// The version byte is not ours; the rest was not read.
    #[error("protocol version {0}, rover speaks {PROTOCOL_VERSION}")]
    Version(u8, u8),
    #[error("unknown message type {0:#04x}")]
    UnknownType(u8),
    #[error("message type {0:#04x} with a body of {1} bytes")]
    Length(u8, usize),
}

/// CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection.
pub fn crc16(bytes: &[u8]) -> u16 {
    let mut crc: u16 = 0xFFFF;
    for &b in bytes {
        crc ^= u16::from(b) << 8;
        for _ in 0..8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ 0x1021
            } else {
                crc << 1
            };
        }
    }
    crc
}

/// COBS-encodes `data` onto `out`, then the `0x00` delimiter.
pub fn cobs_encode(data: &[u8], out: &mut Vec<u8>) {
    let mut code_at = out.len();
    out.push(0);
    let mut code: u8 = 1;
    for &b in data {
        if b == 0 {
            out[code_at] = code;
            code_at = out.len();
            out.push(0);
            code = 1;
        } else {
            out.push(b);
            code += 1;
            if code == 0xFF {
                out[code_at] = code;
                code_at = out.len();
                out.push(0);
                code = 1;
            }
        }
    }
    out[code_at] = code;
    out.push(0);
}

/// Decodes one COBS frame (without its `0x00`).
pub fn cobs_decode(data: &[u8]) -> Result<Vec<u8>, FrameError> {
    let mut out = Vec::with_capacity(data.len());
    let mut i = 0;
    while i < data.len() {
        let code = data[i] as usize;
        if code == 0 || i + code > data.len() {
            return Err(FrameError::Cobs);
        }
        out.extend_from_slice(&data[i + 1..i + code]);
        i += code;
        if code < 0xFF && i < data.len() {
            out.push(0);
        }
    }
    Ok(out)
}

fn frame(version: u8, kind: u8, seq: u8, body: &[u8]) -> Vec<u8> {
    let mut raw = Vec::with_capacity(HEADER + body.len() + CRC);
    raw.extend_from_slice(&[version, kind, seq]);
    raw.extend_from_slice(body);
    let crc = crc16(&raw);
    raw.extend_from_slice(&crc.to_le_bytes());
    let mut out = Vec::with_capacity(raw.len() + 2);
    cobs_encode(&raw, &mut out);
    out
}

impl Request {
    pub fn kind(&self) -> u8 {
        match self {
            Request::Hello => 0x01,
            Request::SetSpeeds { .. } => 0x02,
            Request::Stop => 0x03,
            Request::Heartbeat => 0x04,
        }
    }

    /// The wire bytes, delimiter included.
    pub fn encode(&self, seq: u8) -> Vec<u8> {
        self.encode_as(PROTOCOL_VERSION, seq)
    }

    /// As [`Request::encode`], claiming another protocol version (tests).
    pub fn encode_as(&self, version: u8, seq: u8) -> Vec<u8> {
        let mut body = Vec::new();
        if let Request::SetSpeeds {
            left_mm_s,
            right_mm_s,
        } = self
        {
            body.extend_from_slice(&left_mm_s.to_le_bytes());
            body.extend_from_slice(&right_mm_s.to_le_bytes());
        }
        frame(version, self.kind(), seq, &body)
    }
}

impl Reply {
    pub fn kind(&self) -> u8 {
        match self {
            Reply::Version(_) => 0x81,
            Reply::State(_) => 0x82,
            Reply::Error { .. } => 0x8F,
        }
    }

    pub fn encode(&self, seq: u8) -> Vec<u8> {
        let mut body = Vec::new();
        match self {
            Reply::Version(v) => {
                body.extend_from_slice(&[v.protocol, v.firmware_major, v.firmware_minor]);
                body.extend_from_slice(&v.pid_rate_hz.to_le_bytes());
                body.extend_from_slice(&v.ticks_per_wheel_rev.to_le_bytes());
            }
            Reply::State(s) => {
                body.extend_from_slice(&s.board_ms.to_le_bytes());
                body.extend_from_slice(&s.left_ticks.to_le_bytes());
                body.extend_from_slice(&s.right_ticks.to_le_bytes());
                body.extend_from_slice(&[s.bumpers, s.flags]);
                body.extend_from_slice(&s.rx_errors.to_le_bytes());
            }
            Reply::Error { code, detail } => body.extend_from_slice(&[*code, *detail]),
        }
        frame(PROTOCOL_VERSION, self.kind(), seq, &body)
    }
}

/// Checks COBS, size and CRC; returns (version, type, seq, body).
fn open(encoded: &[u8]) -> Result<(u8, u8, u8, Vec<u8>), FrameError> {
    let raw = cobs_decode(encoded)?;
    if !(HEADER + CRC..=MAX_FRAME).contains(&raw.len()) {
        return Err(FrameError::Size(raw.len()));
    }
    let (data, crc) = raw.split_at(raw.len() - CRC);
    let got = u16::from_le_bytes([crc[0], crc[1]]);
    let want = crc16(data);
    if got != want {
        return Err(FrameError::Crc { got, want });
    }
    Ok((data[0], data[1], data[2], data[HEADER..].to_vec()))
}

fn u16_at(b: &[u8], i: usize) -> u16 {
    u16::from_le_bytes([b[i], b[i + 1]])
}

fn u32_at(b: &[u8], i: usize) -> u32 {
    u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]])
}

/// Decodes a request frame (COBS bytes without the delimiter).
pub fn decode_request(encoded: &[u8]) -> Result<Frame<Request>, FrameError> {
    let (version, kind, seq, body) = open(encoded)?;
    if version != PROTOCOL_VERSION {
        return Err(FrameError::Version(version, seq));
    }
    let want_len = match kind {
        0x02 => 4,
        0x01 | 0x03 | 0x04 => 0,
        _ => return Err(FrameError::UnknownType(kind)),
    };
    if body.len() != want_len {
        return Err(FrameError::Length(kind, body.len()));
    }
    let message = match kind {
        0x01 => Request::Hello,
        0x02 => Request::SetSpeeds {
            left_mm_s: u16_at(&body, 0) as i16,
            right_mm_s: u16_at(&body, 2) as i16,
        },
        0x03 => Request::Stop,
        _ => Request::Heartbeat,
    };
    Ok(Frame {
        version,
        seq,
        message,
    })
}

/// Decodes a reply frame. A reply in another protocol version is decoded
/// as far as its header: `Version(v, seq)`.
pub fn decode_reply(encoded: &[u8]) -> Result<Frame<Reply>, FrameError> {
    let (version, kind, seq, body) = open(encoded)?;
    // An ERROR answering a version mismatch carries the board's version:
    // read it whatever that is, so the host can say which it was.
    if kind == 0x8F && body.len() == 2 {
        return Ok(Frame {
            version,
            seq,
            message: Reply::Error {
                code: body[0],
                detail: body[1],
            },
        });
    }
    if version != PROTOCOL_VERSION {
        return Err(FrameError::Version(version, seq));
    }
    let message = match (kind, body.len()) {
        (0x81, 7) => Reply::Version(Version {
            protocol: body[0],
            firmware_major: body[1],
            firmware_minor: body[2],
            pid_rate_hz: u16_at(&body, 3),
            ticks_per_wheel_rev: u16_at(&body, 5),
        }),
        (0x82, 16) => Reply::State(State {
            board_ms: u32_at(&body, 0),
            left_ticks: u32_at(&body, 4),
            right_ticks: u32_at(&body, 8),
            bumpers: body[12],
            flags: body[13],
            rx_errors: u16_at(&body, 14),
        }),
        (0x81 | 0x82 | 0x8F, n) => return Err(FrameError::Length(kind, n)),
        (k, _) => return Err(FrameError::UnknownType(k)),
    };
    Ok(Frame {
        version,
        seq,
        message,
    })
}

/// Splits a byte stream into frames at `0x00`; bytes of an over-long frame
/// are thrown away up to the next delimiter, and counted.
#[derive(Debug, Default)]
pub struct Splitter {
    buf: Vec<u8>,
    overflow: bool,
    /// Bytes thrown away: over-long runs, and empty frames.
    pub dropped_bytes: u64,
}

impl Splitter {
    /// Feeds bytes; calls `frame` with each complete frame's COBS bytes.
    pub fn feed(&mut self, bytes: &[u8], mut frame: impl FnMut(&[u8])) {
        for &b in bytes {
            if b == 0 {
                if self.overflow {
                    self.dropped_bytes += self.buf.len() as u64 + 1;
                } else if !self.buf.is_empty() {
                    frame(&self.buf);
                }
                self.buf.clear();
                self.overflow = false;
            } else if self.overflow || self.buf.len() >= MAX_FRAME + 2 {
                // More than COBS can make of a maximal frame: garbage.
                if !self.overflow {
                    self.dropped_bytes += self.buf.len() as u64;
                    self.buf.clear();
                }
                self.overflow = true;
                self.dropped_bytes += 1;
            } else {
                self.buf.push(b);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn split(bytes: &[u8]) -> Vec<Vec<u8>> {
        let mut frames = Vec::new();
        Splitter::default().feed(bytes, |f| frames.push(f.to_vec()));
        frames
    }

    #[test]
    fn crc_matches_the_catalogue_check_value() {
        // CRC-16/CCITT-FALSE's check value (the CRC catalogue's "123456789").
        assert_eq!(crc16(b"123456789"), 0x29B1);
    }

    #[test]
    fn cobs_round_trips_zeros_and_long_runs() {
        for data in [
            vec![],
            vec![0],
            vec![0, 0],
            vec![1, 0, 2, 0],
            (1..=254).collect::<Vec<u8>>(),
            (0..=255).collect::<Vec<u8>>(),
        ] {
            let mut enc = Vec::new();
            cobs_encode(&data, &mut enc);
            assert_eq!(enc.last(), Some(&0));
            assert!(!enc[..enc.len() - 1].contains(&0));
            assert_eq!(cobs_decode(&enc[..enc.len() - 1]).unwrap(), data);
        }
        // The published example: 11 22 00 33 → 03 11 22 02 33.
        let mut enc = Vec::new();
        cobs_encode(&[0x11, 0x22, 0x00, 0x33], &mut enc);
        assert_eq!(enc, [0x03, 0x11, 0x22, 0x02, 0x33, 0x00]);
    }

    #[test]
    fn requests_and_replies_round_trip() {
        for (seq, r) in [
            Request::Hello,
            Request::SetSpeeds {
                left_mm_s: -833,
                right_mm_s: 256,
            },
            Request::Stop,
            Request::Heartbeat,
        ]
        .into_iter()
        .enumerate()
        {
            let bytes = r.encode(seq as u8 * 100);
            let frames = split(&bytes);
            assert_eq!(frames.len(), 1);
            let f = decode_request(&frames[0]).unwrap();
            assert_eq!((f.message, f.seq), (r, seq as u8 * 100));
        }
        let state = State {
            board_ms: 0xDEAD_0000,
            left_ticks: 1536,
            right_ticks: 0,
            bumpers: 0b101,
            flags: flags::WATCHDOG_STOP,
            rx_errors: 7,
        };
        for r in [
            Reply::State(state),
            Reply::Version(Version {
                protocol: 1,
                firmware_major: 0,
                firmware_minor: 3,
                pid_rate_hz: 50,
                ticks_per_wheel_rev: 1536,
            }),
            Reply::Error { code: 2, detail: 9 },
        ] {
            let frames = split(&r.encode(0));
            assert_eq!(decode_reply(&frames[0]).unwrap().message, r);
        }
    }

    #[test]
    fn bad_frames_are_named() {
        let mut bytes = Request::Heartbeat.encode(3);
        bytes[2] ^= 0x40;
        let f = split(&bytes);
        assert!(matches!(decode_request(&f[0]), Err(FrameError::Crc { .. })));
        let f = split(&Request::Stop.encode_as(2, 5));
        assert_eq!(decode_request(&f[0]), Err(FrameError::Version(2, 5)));
        assert_eq!(decode_request(&[1, 1]), Err(FrameError::Size(1)));
        assert_eq!(decode_request(&[9, 1]), Err(FrameError::Cobs));
    }

    #[test]
    fn the_splitter_resyncs_after_garbage() {
        // Garbage with no delimiter swallows the frame after it (COBS
        // finds its place at the next 0x00); the one after that is read.
        let mut bytes: Vec<u8> = (1..=200).collect();
        bytes.extend(Request::Stop.encode(1));
        bytes.extend([0, 0, 0]);
        bytes.extend(Request::Hello.encode(2));
        bytes.extend([7, 7, 7, 0]);
        bytes.extend(Request::Heartbeat.encode(3));
        let mut s = Splitter::default();
        let mut frames = Vec::new();
        s.feed(&bytes, |f| {
            frames.push(decode_request(f).map(|f| f.message))
        });
        assert_eq!(frames[0], Ok(Request::Hello));
        assert!(frames[1].is_err());
        assert_eq!(frames[2], Ok(Request::Heartbeat));
        assert!(s.dropped_bytes >= 200);
    }
}
