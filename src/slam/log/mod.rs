//! Recorded lidar logs, parsed into one common shape: a list of [`LogScan`]s
//! (a laser sweep plus the odometry pose at its time) and the lines that were
//! skipped, each with its line number and why.
//!
//! Entry points:
//! - [`parse`] sniffs the format of a log's text and calls the right reader;
//! - [`carmen::parse`]: CARMEN `FLASER` / `ROBOTLASER1` / `ODOM` logs;
//! - [`breezy::parse`]: BreezySLAM's URG-04LX `.dat` logs (ranges in mm, wheel ticks).
//!
//! **Architecture Invariant:** readers take text (`impl BufRead`), never
//! paths, and no input makes them panic: a bad line is skipped and counted
//! ([`Skipped`]), a log that cannot be used at all is a [`LogError`] with its
//! line number. Decompression (gzip) is the caller's business.

pub mod breezy;
pub mod carmen;

use crate::robot::{LaserScan, Pose2};
use std::fmt;
use std::io::BufRead;

/// Which reader a log went through.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LogFormat {
    Carmen,
    BreezySlam,
}

/// One laser sweep with the odometry pose of the robot at its time.
#[derive(Debug, Clone, PartialEq)]
pub struct LogScan {
    /// 1-based line of the log the scan came from.
    pub line: usize,
    /// The log's own time stamp (CARMEN: `ipc_timestamp`; BreezySLAM: µs → s).
    pub stamp_s: f64,
    /// Odometry pose of the robot centre (dead reckoning, any origin).
    pub odom: Pose2,
    /// Ranges in metres; readings the format marks as "no return" are
    /// kept as they are, [`Log::no_return_m`] says from where they count.
    pub scan: LaserScan,
}

/// A laser sensor's fixed facts, as the log format knows them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorInfo {
    /// Readings at or above this are the format's "no return" code.
    pub no_return_m: f32,
    /// Readings below this are error codes (URG: 0..19 mm), not distances.
    pub min_range_m: f32,
    /// Where the lidar sits on the robot (x forward).
    pub mount: Pose2,
}

/// A parsed log.
#[derive(Debug, Clone, PartialEq)]
pub struct Log {
    pub format: LogFormat,
    pub scans: Vec<LogScan>,
    pub sensor: SensorInfo,
    /// Lines that were laser or odometry messages but could not be used.
    pub skipped: Vec<Skipped>,
    /// Lines of other message types (`NEFF`, `PARAM`, comments, ...), ignored.
    pub ignored_lines: usize,
    /// Stand-alone odometry messages (CARMEN `ODOM`) read; the laser lines
    /// carry their own odometry pose, so these are only counted.
    pub odometry_lines: usize,
    /// False when every scan's odometry pose is the same: the log has no
    /// usable odometry and SLAM has to use another motion prior.
    pub has_odometry: bool,
    /// Lines of scans whose time stamp is earlier than the previous scan's
    /// (kept, in log order).
    pub time_backwards: Vec<usize>,
}

impl Log {
    /// Seconds from the first to the last scan (0 for fewer than two).
    pub fn duration_s(&self) -> f64 {
        match (self.scans.first(), self.scans.last()) {
            (Some(a), Some(b)) => (b.stamp_s - a.stamp_s).max(0.0),
            _ => 0.0,
        }
    }

    /// Skipped lines counted by reason, in a fixed order.
    pub fn skipped_by_reason(&self) -> Vec<(SkipKind, usize)> {
        let mut counts: Vec<(SkipKind, usize)> = Vec::new();
        for s in &self.skipped {
            match counts.iter_mut().find(|(k, _)| *k == s.kind) {
                Some((_, n)) => *n += 1,
                None => counts.push((s.kind, 1)),
            }
        }
        counts.sort_by_key(|(k, _)| *k as u8);
        counts
    }

    fn finish(
        format: LogFormat,
        sensor: SensorInfo,
        scans: Vec<LogScan>,
        skipped: Vec<Skipped>,
        ignored_lines: usize,
        odometry_lines: usize,
        lines: usize,
    ) -> Result<Log, LogError> {
        if scans.is_empty() {
            return Err(LogError {
                line: lines,
                message: match skipped.first() {
                    Some(first) => format!(
                        "no usable laser scan in {lines} lines ({} skipped; the first: {first})",
                        skipped.len()
                    ),
                    None => format!("no laser scan in {lines} lines"),
                },
                help: match format {
                    LogFormat::Carmen => "a CARMEN log needs FLASER or ROBOTLASER1 lines",
                    LogFormat::BreezySlam => "each line needs a timestamp, ticks and 682 ranges",
                }
                .to_string(),
            });
        }
        let first = scans[0].odom;
        let has_odometry = scans.iter().any(|s| s.odom != first);
        Ok(Log {
            format,
            scans,
            sensor,
            skipped,
            ignored_lines,
            odometry_lines,
            has_odometry,
            time_backwards: Vec::new(),
        })
    }
}

/// Why a line was skipped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SkipKind {
    /// Fewer fields than the message needs.
    Truncated,
    /// A field that should be a number is not.
    BadNumber,
    /// A range is NaN, infinite or negative.
    BadRange,
    /// The sweep has no readings.
    EmptyScan,
    /// The time stamp does not follow the previous scan's (BreezySLAM: µs
    /// stamps strictly increase).
    BadTime,
}

impl SkipKind {
    pub fn as_str(self) -> &'static str {
        match self {
            SkipKind::Truncated => "truncated",
            SkipKind::BadNumber => "bad number",
            SkipKind::BadRange => "bad range",
            SkipKind::EmptyScan => "empty scan",
            SkipKind::BadTime => "bad time stamp",
        }
    }
}

/// A skipped line: where, what kind of problem, and the detail.
#[derive(Debug, Clone, PartialEq)]
pub struct Skipped {
    pub line: usize,
    pub kind: SkipKind,
    pub message: String,
}

impl fmt::Display for Skipped {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "line {}: {}: {}",
            self.line,
            self.kind.as_str(),
            self.message
        )
    }
}

/// A log that cannot be used at all.
#[derive(Debug, Clone, PartialEq)]
pub struct LogError {
    /// 1-based line number (the last line read for whole-file problems).
    pub line: usize,
    pub message: String,
    pub help: String,
}

impl fmt::Display for LogError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "line {}: {}", self.line, self.message)
    }
}

/// Reads a log of either format (plain text; gunzip first): BreezySLAM when
/// the first data line starts with a number, CARMEN otherwise.
pub fn parse(bytes: &[u8]) -> Result<Log, LogError> {
    let first = bytes
        .split(|&b| b == b'\n')
        .map(|l| l.trim_ascii())
        .find(|l| !l.is_empty() && !l.starts_with(b"#"));
    let numeric = first
        .and_then(|l| l.split(|b| b.is_ascii_whitespace()).next())
        .and_then(|t| std::str::from_utf8(t).ok())
        .is_some_and(|t| t.parse::<f64>().is_ok());
    if numeric {
        breezy::parse(bytes, &breezy::BreezyOptions::default())
    } else {
        carmen::parse(bytes)
    }
}

/// Reads lines, numbering them from 1; an I/O or UTF-8 error is a [`LogError`].
pub(crate) fn for_each_line(
    mut reader: impl BufRead,
    mut f: impl FnMut(usize, &str),
) -> Result<usize, LogError> {
    let mut buf = String::new();
    let mut n = 0;
    loop {
        buf.clear();
        match reader.read_line(&mut buf) {
            Ok(0) => return Ok(n),
            Ok(_) => {
                n += 1;
                f(n, buf.trim_end());
            }
            Err(e) => {
                return Err(LogError {
                    line: n + 1,
                    message: format!("cannot read the line: {e}"),
                    help: "the log must be plain text (or gzip of it)".to_string(),
                });
            }
        }
    }
}

/// Parses field `i` of `fields` as a number, or says which field is wrong.
pub(crate) fn number(fields: &[&str], i: usize, what: &str) -> Result<f64, (SkipKind, String)> {
    let Some(text) = fields.get(i) else {
        return Err((
            SkipKind::Truncated,
            format!("{} fields, the {what} (field {i}) is missing", fields.len()),
        ));
    };
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) if what.starts_with("range") => Err((
            SkipKind::BadRange,
            format!("{what} is `{text}` (not a finite number)"),
        )),
        _ => Err((
            SkipKind::BadNumber,
            format!("{what} (field {i}) is `{text}`, not a number"),
        )),
    }
}
