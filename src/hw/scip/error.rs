//! What can be wrong with SCIP bytes. Every error says where: the line
//! (1-based) and the byte offset (0-based) in the buffer it was read from;
//! [`ScipError::shifted`] moves both when that buffer was a slice of a file.

/// A SCIP 2.0 reply that could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ScipError {
    #[error("line {line} (byte {offset}): checksum `{found}`, expected `{expected}`")]
    Checksum {
        line: usize,
        offset: usize,
        expected: char,
        found: char,
    },
    #[error(
        "`{command}` answered status {code}: {}",
        status_meaning(command, code)
    )]
    Status { command: String, code: String },
    #[error("line {line} (byte {offset}): truncated, {what}")]
    Truncated {
        line: usize,
        offset: usize,
        what: &'static str,
    },
    #[error("line {line} (byte {offset}): byte {byte:#04x} is not allowed in {what}")]
    BadChar {
        line: usize,
        offset: usize,
        byte: u8,
        what: &'static str,
    },
    #[error("echo `{found}` does not match the command sent, `{sent}`")]
    WrongEcho { sent: String, found: String },
    #[error("line {line} (byte {offset}): {what}")]
    Malformed {
        line: usize,
        offset: usize,
        what: String,
    },
}

impl ScipError {
    /// The same error for a buffer that starts at `offset` bytes and
    /// `lines` complete lines into a larger one (a capture file).
    pub fn shifted(self, offset_bytes: usize, lines: usize) -> ScipError {
        use ScipError::*;
        match self {
            Checksum {
                line,
                offset,
                expected,
                found,
            } => Checksum {
                line: line + lines,
                offset: offset + offset_bytes,
                expected,
                found,
            },
            Truncated { line, offset, what } => Truncated {
                line: line + lines,
                offset: offset + offset_bytes,
                what,
            },
            BadChar {
                line,
                offset,
                byte,
                what,
            } => BadChar {
                line: line + lines,
                offset: offset + offset_bytes,
                byte,
                what,
            },
            Malformed { line, offset, what } => Malformed {
                line: line + lines,
                offset: offset + offset_bytes,
                what,
            },
            other => other,
        }
    }
}

/// What a SCIP 2.0 status means, from the URG series' SCIP 2.0
/// specification (C-42-03320B): the meaning of "01" depends on the command.
pub fn status_meaning(command: &str, code: &str) -> &'static str {
    let cmd = command.get(..2).unwrap_or(command);
    let number: Option<u8> = if code.bytes().all(|b| b.is_ascii_digit()) {
        code.parse().ok()
    } else {
        None
    };
    match (cmd, code) {
        (_, "00") => "ok",
        ("MD" | "MS", "99") => "ok, scan data follows",
        ("GD" | "GS" | "MD" | "MS", "01") => "the starting step is not a number",
        ("GD" | "GS" | "MD" | "MS", "02") => "the end step is not a number",
        ("GD" | "GS" | "MD" | "MS", "03") => "the cluster count is not a number",
        ("GD" | "GS" | "MD" | "MS", "04") => "the end step is out of range",
        ("GD" | "GS" | "MD" | "MS", "05") => "the end step is before the starting step",
        ("MD" | "MS", "06") => "the scan interval is not a number",
        ("MD" | "MS", "07") => "the number of scans is not a number",
        ("GD" | "GS", "10") => "the laser is off (send BM first)",
        ("MD" | "MS", "98") => "measuring again after the laser was confirmed normal",
        ("BM", "01") => "the laser could not be switched on (laser malfunction)",
        ("BM", "02") => "the laser is already on",
        ("TM", "01") => "invalid control code",
        ("TM", "02") => "already in time adjust mode",
        ("TM", "03") => "not in time adjust mode (already left it)",
        ("TM", "04") => "time requested outside time adjust mode (send TM0 first)",
        (_, "0A") => "the sensor could not build the reply",
        (_, "0B") => "buffer shortage, or the command repeated while it is processed",
        (_, "0C") => "the command has too few parameters",
        (_, "0D") => "undefined command (1)",
        (_, "0E") => "undefined command",
        (_, "0F") => "the command has too few parameters (2)",
        (_, "0G") => "the string characters are longer than 16",
        (_, "0H") => "the string characters hold an invalid character",
        (_, "0I") => "the sensor is in firmware update mode",
        ("MD" | "MS", _) if matches!(number, Some(21..=49)) => {
            "processing stopped to verify an error"
        }
        ("MD" | "MS", _) if matches!(number, Some(50..=97)) => "hardware trouble (laser, motor)",
        ("GD" | "GS", _) if matches!(number, Some(50..=98)) => "hardware trouble (laser, motor)",
        _ => "not a status the URG-04LX documents",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statuses_read_as_the_spec_documents_them() {
        assert_eq!(
            status_meaning("GD0044072501", "10"),
            "the laser is off (send BM first)"
        );
        assert_eq!(
            status_meaning("MD0044072501000", "99"),
            "ok, scan data follows"
        );
        assert_eq!(
            status_meaning("MD0044072501000", "55"),
            "hardware trouble (laser, motor)"
        );
        assert_eq!(status_meaning("XX", "0E"), "undefined command");
        assert_eq!(
            status_meaning("TM1", "04"),
            "time requested outside time adjust mode (send TM0 first)"
        );
        let e = ScipError::Status {
            command: "GD0044072501".into(),
            code: "01".into(),
        };
        assert_eq!(
            e.to_string(),
            "`GD0044072501` answered status 01: the starting step is not a number"
        );
    }

    #[test]
    fn shifted_moves_line_and_offset() {
        let e = ScipError::Truncated {
            line: 2,
            offset: 10,
            what: "x",
        }
        .shifted(100, 7);
        assert_eq!(
            e,
            ScipError::Truncated {
                line: 9,
                offset: 110,
                what: "x"
            }
        );
    }
}
