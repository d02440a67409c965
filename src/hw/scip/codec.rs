//! SCIP 2.0's bytes: the character encoding, checksums, data blocks, and
//! the shape of a reply. No I/O.
//!
//! A value is cut into 6-bit groups, most significant first, each sent as
//! the group + 0x30 (so `0`..`o`). A line ends in its checksum — the sum of
//! its data bytes, low 6 bits, + 0x30 — and LF; a reply is
//!
//! ```text
//! echo LF  status(2) sum LF  [line sum LF]…  LF
//! ```
//!
//! Scan data is one long string of encoded values cut into 64-byte
//! blocks, each with its own checksum, so a value may straddle two blocks:
//! the blocks are joined before decoding.

use super::error::ScipError;

pub const LF: u8 = b'\n';
/// The most data bytes one line of scan data carries.
pub const BLOCK_BYTES: usize = 64;

/// The checksum character of a line's data bytes.
pub fn checksum(data: &[u8]) -> u8 {
    let sum = data.iter().fold(0u32, |s, &b| s.wrapping_add(u32::from(b)));
    (sum & 0x3F) as u8 + 0x30
}

/// Append `value` as `width` characters (2, 3 or 4); bits above
/// `6 * width` are dropped, so callers clamp first where that matters.
pub fn encode(value: u32, width: usize, out: &mut Vec<u8>) {
    for i in (0..width).rev() {
        out.push(((value >> (6 * i)) & 0x3F) as u8 + 0x30);
    }
}

/// Whether `b` is a character of the 6-bit encoding.
pub fn is_encoded_char(b: u8) -> bool {
    (0x30..0x30 + 64).contains(&b)
}

/// Decode 1..=5 encoded characters; `None` if one is outside `0`..`o`.
pub fn decode(chars: &[u8]) -> Option<u32> {
    chars.iter().try_fold(0u32, |v, &c| {
        is_encoded_char(c).then(|| (v << 6) | u32::from(c - 0x30))
    })
}

/// Append `data`, its checksum and LF.
pub fn push_line(out: &mut Vec<u8>, data: &[u8]) {
    out.extend_from_slice(data);
    out.push(checksum(data));
    out.push(LF);
}

/// Append an info line, `KEY:VALUE;sum LF`; the `;` is not summed.
pub fn push_info_line(out: &mut Vec<u8>, key: &str, value: &str) {
    let start = out.len();
    out.extend_from_slice(key.as_bytes());
    out.push(b':');
    out.extend_from_slice(value.as_bytes());
    let sum = checksum(&out[start..]);
    out.extend_from_slice(&[b';', sum, LF]);
}

/// Append encoded scan data as 64-byte blocks, each with its checksum and
/// LF (the reply's closing LF is the caller's).
pub fn push_blocks(out: &mut Vec<u8>, data: &[u8]) {
    for block in data.chunks(BLOCK_BYTES) {
        push_line(out, block);
    }
}

/// One line of a reply after the status line, without its LF.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Line {
    pub bytes: Vec<u8>,
    /// 1-based, counted from the start of the buffer parsed.
    pub line: usize,
    /// Byte offset of the line's first byte.
    pub offset: usize,
}

impl Line {
    /// The data bytes of a plain line (`data sum`), checksum verified.
    pub fn data(&self) -> Result<&[u8], ScipError> {
        let Some((&sum, data)) = self.bytes.split_last() else {
            return Err(self.malformed("an empty line inside the reply".into()));
        };
        let expected = checksum(data);
        if sum != expected {
            return Err(ScipError::Checksum {
                line: self.line,
                offset: self.offset + data.len(),
                expected: char::from(expected),
                found: char::from(sum),
            });
        }
        Ok(data)
    }

    /// `KEY:VALUE;sum` as (key, value), checksum verified. The spec sums
    /// the bytes before the `;`; a sum that also counts the `;` is
    /// accepted too, as some firmware sends it that way.
    pub fn info(&self) -> Result<(String, String), ScipError> {
        let n = self.bytes.len();
        if n < 3 || self.bytes[n - 2] != b';' {
            return Err(self.malformed("an info line must end in `;` and a checksum".into()));
        }
        let content = &self.bytes[..n - 2];
        let sum = self.bytes[n - 1];
        if sum != checksum(content) && sum != checksum(&self.bytes[..n - 1]) {
            return Err(ScipError::Checksum {
                line: self.line,
                offset: self.offset + n - 1,
                expected: char::from(checksum(content)),
                found: char::from(sum),
            });
        }
        let text = String::from_utf8_lossy(content);
        match text.split_once(':') {
            Some((k, v)) => Ok((k.to_string(), v.to_string())),
            None => Err(self.malformed(format!("info line `{text}` has no `:`"))),
        }
    }

    pub fn malformed(&self, what: String) -> ScipError {
        ScipError::Malformed {
            line: self.line,
            offset: self.offset,
            what,
        }
    }
}

/// One whole reply: echo, status, and the lines up to the empty one.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Response {
    pub echo: Vec<u8>,
    pub status: [u8; 2],
    pub lines: Vec<Line>,
    /// Bytes the reply took, closing LF included.
    pub len: usize,
    /// Lines the reply took, the empty closing line included.
    pub line_count: usize,
}

impl Response {
    pub fn echo_str(&self) -> String {
        String::from_utf8_lossy(&self.echo).into_owned()
    }

    pub fn status_str(&self) -> String {
        String::from_utf8_lossy(&self.status).into_owned()
    }

    /// "00", or "99" for streamed MD/MS data.
    pub fn status_ok(&self) -> bool {
        &self.status == b"00" || (&self.status == b"99" && self.echo.starts_with(b"M"))
    }

    /// `Err(Status)` unless the status is one of the two good ones.
    pub fn ok(&self) -> Result<&Response, ScipError> {
        if self.status_ok() {
            Ok(self)
        } else {
            Err(ScipError::Status {
                command: self.echo_str(),
                code: self.status_str(),
            })
        }
    }

    /// The info lines (VV, PP, II) as (key, value) pairs.
    pub fn info(&self) -> Result<Vec<(String, String)>, ScipError> {
        self.lines.iter().map(Line::info).collect()
    }

    /// `Err(WrongEcho)` unless the echo is exactly `sent` (without its LF).
    pub fn check_echo(&self, sent: &[u8]) -> Result<(), ScipError> {
        let sent = sent.strip_suffix(b"\n").unwrap_or(sent);
        if self.echo == sent {
            Ok(())
        } else {
            Err(ScipError::WrongEcho {
                sent: String::from_utf8_lossy(sent).into_owned(),
                found: self.echo_str(),
            })
        }
    }
}

/// Parse the reply at the start of `buf`. Every byte must be printable
/// ASCII; offsets and lines in errors count from `buf[0]`.
pub fn parse_response(buf: &[u8]) -> Result<Response, ScipError> {
    let mut pos = 0;
    let mut line_no = 1;
    let next_line = |what: &'static str, pos: &mut usize, line_no: &mut usize| {
        let start = *pos;
        let stop = buf[start..]
            .iter()
            .position(|&b| !(0x20..=0x7E).contains(&b))
            .map(|i| start + i);
        let end = match stop {
            Some(end) if buf[end] == LF => end,
            Some(at) => {
                return Err(ScipError::BadChar {
                    line: *line_no,
                    offset: at,
                    byte: buf[at],
                    what: "a SCIP reply (printable ASCII only)",
                });
            }
            None => {
                return Err(ScipError::Truncated {
                    line: *line_no,
                    offset: buf.len(),
                    what,
                });
            }
        };
        let bytes = &buf[start..end];
        let line = Line {
            bytes: bytes.to_vec(),
            line: *line_no,
            offset: start,
        };
        *pos = end + 1;
        *line_no += 1;
        Ok(line)
    };
    let echo = next_line("no LF after the command echo", &mut pos, &mut line_no)?;
    if echo.bytes.is_empty() {
        return Err(echo.malformed("an empty line where the command echo should be".into()));
    }
    let status = next_line("no LF after the status", &mut pos, &mut line_no)?;
    let [a, b, sum] = status.bytes[..] else {
        return Err(status.malformed(format!(
            "the status line is `{}`, not two characters and a checksum",
            String::from_utf8_lossy(&status.bytes)
        )));
    };
    if sum != checksum(&[a, b]) {
        return Err(ScipError::Checksum {
            line: status.line,
            offset: status.offset + 2,
            expected: char::from(checksum(&[a, b])),
            found: char::from(sum),
        });
    }
    let mut lines = Vec::new();
    loop {
        let line = next_line("no empty line closing the reply", &mut pos, &mut line_no)?;
        if line.bytes.is_empty() {
            break;
        }
        lines.push(line);
    }
    Ok(Response {
        echo: echo.bytes,
        status: [a, b],
        lines,
        len: pos,
        line_count: line_no - 1,
    })
}

/// Where the first complete reply in `buf` ends (one past its closing LF),
/// if there is one yet: replies end at the first LF LF.
pub fn complete_len(buf: &[u8]) -> Option<usize> {
    buf.windows(2).position(|w| w == [LF, LF]).map(|i| i + 2)
}

/// The timestamp line (4 characters and a checksum) as milliseconds.
pub fn decode_timestamp(line: &Line) -> Result<u32, ScipError> {
    let data = line.data()?;
    if data.len() != 4 {
        return Err(line.malformed(format!(
            "a timestamp is 4 characters, this line has {}",
            data.len()
        )));
    }
    decode_checked(data, line, 0)
}

/// Decode `chars` found at `at` bytes into `line`, naming the bad byte.
fn decode_checked(chars: &[u8], line: &Line, at: usize) -> Result<u32, ScipError> {
    match chars.iter().position(|&c| !is_encoded_char(c)) {
        Some(i) => Err(ScipError::BadChar {
            line: line.line,
            offset: line.offset + at + i,
            byte: chars[i],
            what: "encoded data (`0`..`o`)",
        }),
        None => Ok(decode(chars).unwrap_or(0)),
    }
}

/// Join data blocks (checksums verified) and decode `width`-character
/// values; a value may span two blocks.
pub fn decode_blocks(lines: &[Line], width: usize) -> Result<Vec<u32>, ScipError> {
    let mut joined = Vec::new();
    for line in lines {
        let data = line.data()?;
        if data.len() > BLOCK_BYTES {
            return Err(line.malformed(format!(
                "a data block holds at most {BLOCK_BYTES} bytes, this one {}",
                data.len()
            )));
        }
        decode_checked(data, line, 0)?;
        joined.extend_from_slice(data);
    }
    if joined.len() % width != 0 {
        let at = lines.last().map_or(0, |l| l.line);
        let offset = lines.last().map_or(0, |l| l.offset);
        return Err(ScipError::Malformed {
            line: at,
            offset,
            what: format!(
                "{} data characters are not a whole number of {width}-character values",
                joined.len()
            ),
        });
    }
    Ok(joined
        .chunks(width)
        .map(|c| decode(c).unwrap_or(0))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encoding_round_trips_at_every_width() {
        for (width, values) in [
            (2, vec![0, 1, 63, 64, 1234, 4095]),
            (3, vec![0, 5, 4095, 4096, 5600, 262_143]),
            (4, vec![0, 1, 16_777_215, 123_456]),
        ] {
            for v in values {
                let mut out = Vec::new();
                encode(v, width, &mut out);
                assert_eq!(out.len(), width);
                assert_eq!(decode(&out), Some(v), "{v} at width {width}");
            }
        }
    }

    #[test]
    fn encoding_matches_the_specs_examples() {
        // SCIP 2.0 §5: 1234 in 2 characters is "CB", 5432 in 3 is "1Dh".
        let mut out = Vec::new();
        encode(1234, 2, &mut out);
        assert_eq!(out, b"CB");
        out.clear();
        encode(5432, 3, &mut out);
        assert_eq!(out, b"1Dh");
        assert_eq!(decode(b"1Dh"), Some(5432));
        assert_eq!(decode(b"1D\x7f"), None);
    }

    #[test]
    fn status_checksums_are_the_documented_ones() {
        assert_eq!(checksum(b"00"), b'P');
        assert_eq!(checksum(b"99"), b'b');
        assert_eq!(checksum(b"DMIN:20"), b'4');
    }

    #[test]
    fn blocks_split_at_64_bytes_and_join_across_the_boundary() {
        let values: Vec<u32> = (0..50).map(|i| i * 97 % 4096).collect();
        let mut data = Vec::new();
        for &v in &values {
            encode(v, 3, &mut data);
        }
        let mut reply = b"GD0000004900\n00P\n".to_vec();
        push_line(&mut reply, b"0000");
        push_blocks(&mut reply, &data);
        reply.push(LF);
        let r = parse_response(&reply).unwrap();
        assert_eq!(r.len, reply.len());
        assert_eq!(r.lines.len(), 1 + 3, "150 bytes are 3 blocks");
        assert_eq!(r.lines[1].bytes.len(), 65);
        assert_eq!(decode_blocks(&r.lines[1..], 3).unwrap(), values);
    }

    #[test]
    fn a_flipped_byte_is_a_checksum_error_naming_its_line() {
        let mut reply = b"GD0044004600\n00P\n".to_vec();
        push_line(&mut reply, b"0000");
        push_line(&mut reply, b"0000000000");
        reply.push(LF);
        reply[25] = b'1';
        let r = parse_response(&reply).unwrap();
        let e = decode_blocks(&r.lines[1..], 3).unwrap_err();
        assert!(matches!(e, ScipError::Checksum { line: 4, .. }), "{e}");
    }

    #[test]
    fn truncated_and_garbage_replies_are_errors_not_panics() {
        let good = b"VV\n00P\nPROT:SCIP 2.0;N\n\n";
        for n in 0..good.len() {
            assert!(parse_response(&good[..n]).is_err(), "cut at {n}");
        }
        assert!(parse_response(good).is_ok());
        let e = parse_response(b"VV\n0\x00P\n\n").unwrap_err();
        assert!(
            matches!(
                e,
                ScipError::BadChar {
                    line: 2,
                    offset: 4,
                    ..
                }
            ),
            "{e}"
        );
        let e = parse_response(b"VV\n01Q\n\n").unwrap().ok().unwrap_err();
        assert!(e.to_string().contains("status 01"), "{e}");
    }

    #[test]
    fn info_lines_are_checked() {
        let mut out = Vec::new();
        push_info_line(&mut out, "DMIN", "20");
        assert_eq!(out, b"DMIN:20;4\n");
        let line = Line {
            bytes: b"DMIN:20;5".to_vec(),
            line: 3,
            offset: 7,
        };
        assert!(matches!(
            line.info(),
            Err(ScipError::Checksum { line: 3, .. })
        ));
    }
}
