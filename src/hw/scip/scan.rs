//! One URG-04LX scan as SCIP sends it, and its conversion to the
//! executor's [`LaserScan`].

use super::codec::{self, Response};
use super::error::ScipError;
use crate::robot::LaserScan;
use std::f64::consts::TAU;

/// Steps in a full turn (PP's ARES).
pub const ARES: u32 = 1024;
/// The first and last measured steps (PP's AMIN, AMAX).
pub const AMIN: u32 = 44;
pub const AMAX: u32 = 725;
/// The step straight ahead (PP's AFRT).
pub const AFRT: u32 = 384;
/// The largest step a request may name (the spec's "maximum step").
pub const MAX_STEP: u32 = 768;
/// Readings below this are the URG's error codes, not distances (DMIN).
pub const DMIN_MM: u32 = 20;
pub const DMAX_MM: u32 = 5600;

/// One scan: ranges in millimetres, one per cluster of `cluster` steps
/// from `first_step`; readings under [`DMIN_MM`] are error codes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UrgScan {
    /// The sensor's 24-bit millisecond timer at the scan (the driver
    /// unwraps it past 2²⁴).
    pub timestamp_ms: u32,
    pub first_step: u32,
    pub last_step: u32,
    /// Steps merged into one reading (1 when the request said 0).
    pub cluster: u32,
    pub ranges_mm: Vec<u32>,
}

impl UrgScan {
    /// The first step of reading `i`'s cluster.
    pub fn step(&self, i: usize) -> u32 {
        self.first_step + i as u32 * self.cluster
    }

    /// The bearing of reading `i`, radians, counter-clockwise from ahead:
    /// the centre of its cluster.
    pub fn angle_rad(&self, i: usize) -> f64 {
        let centre = f64::from(self.step(i)) + f64::from(self.cluster - 1) / 2.0;
        (centre - f64::from(AFRT)) * TAU / f64::from(ARES)
    }

    /// Readings that are distances, not error codes.
    pub fn valid_ranges_mm(&self) -> impl Iterator<Item = u32> + '_ {
        self.ranges_mm.iter().copied().filter(|&r| r >= DMIN_MM)
    }

    /// As the executor sees scans: metres, error codes as 0.0 (no return,
    /// as `sim::lidar` documents), stamped by the caller's clock.
    pub fn to_laser_scan(&self, stamp_s: f64) -> LaserScan {
        LaserScan {
            stamp_s,
            angle_min_rad: self.angle_rad(0),
            angle_step_rad: f64::from(self.cluster) * TAU / f64::from(ARES),
            ranges_m: self
                .ranges_mm
                .iter()
                .map(|&r| if r < DMIN_MM { 0.0 } else { r as f32 / 1000.0 })
                .collect(),
        }
    }
}

/// Which of the four scan commands, and so how wide a value is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScanCommand {
    Gd,
    Gs,
    Md,
    Ms,
}

impl ScanCommand {
    pub fn from_echo(echo: &[u8]) -> Option<ScanCommand> {
        match echo.get(..2)? {
            b"GD" => Some(ScanCommand::Gd),
            b"GS" => Some(ScanCommand::Gs),
            b"MD" => Some(ScanCommand::Md),
            b"MS" => Some(ScanCommand::Ms),
            _ => None,
        }
    }

    /// Characters per value: 3 (GD, MD) or 2 (GS, MS).
    pub fn width(self) -> usize {
        match self {
            ScanCommand::Gd | ScanCommand::Md => 3,
            ScanCommand::Gs | ScanCommand::Ms => 2,
        }
    }

    pub fn continuous(self) -> bool {
        matches!(self, ScanCommand::Md | ScanCommand::Ms)
    }
}

/// A scan command's parameters, from the host's line or its echo.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScanRequest {
    pub command: ScanCommand,
    pub start_step: u32,
    pub end_step: u32,
    /// As sent: 0 and 1 both mean one step per reading.
    pub cluster: u32,
    /// MD/MS only: scans skipped between two sent.
    pub interval: u32,
    /// MD/MS only: scans asked for (0 = until QT); in a data reply's
    /// echo, the scans still to come.
    pub scans: u32,
}

impl ScanRequest {
    /// Parse `GDssssEEEEcc` / `MDssssEEEEccisS` (string characters after
    /// `;` ignored). `Err` is the status the URG answers such a line with.
    pub fn parse(line: &[u8]) -> Result<ScanRequest, [u8; 2]> {
        let body = line.split(|&b| b == b';').next().unwrap_or(line);
        let command = ScanCommand::from_echo(body).ok_or(*b"0E")?;
        let want = if command.continuous() { 15 } else { 12 };
        if body.len() < want {
            return Err(*b"0C");
        }
        if body.len() > want {
            return Err(*b"0D");
        }
        let num = |range: std::ops::Range<usize>, status: [u8; 2]| {
            let digits = &body[range];
            if digits.iter().all(u8::is_ascii_digit) {
                Ok(digits
                    .iter()
                    .fold(0u32, |v, &d| v * 10 + u32::from(d - b'0')))
            } else {
                Err(status)
            }
        };
        let start_step = num(2..6, *b"01")?;
        let end_step = num(6..10, *b"02")?;
        let cluster = num(10..12, *b"03")?;
        let (interval, scans) = if command.continuous() {
            (num(12..13, *b"06")?, num(13..15, *b"07")?)
        } else {
            (0, 0)
        };
        if end_step > MAX_STEP {
            return Err(*b"04");
        }
        if end_step < start_step {
            return Err(*b"05");
        }
        Ok(ScanRequest {
            command,
            start_step,
            end_step,
            cluster,
            interval,
            scans,
        })
    }

    /// Readings a reply carries: steps / cluster, rounded up.
    pub fn readings(&self) -> usize {
        let steps = self.end_step - self.start_step + 1;
        steps.div_ceil(self.cluster.max(1)) as usize
    }
}

/// The scan in a GD/GS reply or an MD/MS data reply. `Ok(None)` for an
/// MD/MS acknowledgement (status 00, no data yet).
pub fn decode_scan(r: &Response) -> Result<Option<UrgScan>, ScipError> {
    let malformed = |what: String| ScipError::Malformed {
        line: 1,
        offset: 0,
        what,
    };
    let req = ScanRequest::parse(&r.echo).map_err(|_| {
        malformed(format!(
            "`{}` is not a GD, GS, MD or MS command echo",
            r.echo_str()
        ))
    })?;
    r.ok()?;
    if req.command.continuous() && &r.status == b"00" {
        return Ok(None);
    }
    let Some((stamp, blocks)) = r.lines.split_first() else {
        return Err(ScipError::Malformed {
            line: 3,
            offset: 0,
            what: "a scan reply with no timestamp line".into(),
        });
    };
    let timestamp_ms = codec::decode_timestamp(stamp)?;
    let ranges_mm = codec::decode_blocks(blocks, req.command.width())?;
    if ranges_mm.len() != req.readings() {
        let last = blocks.last().unwrap_or(stamp);
        return Err(last.malformed(format!(
            "steps {}..={} in clusters of {} are {} readings, the data holds {}",
            req.start_step,
            req.end_step,
            req.cluster.max(1),
            req.readings(),
            ranges_mm.len()
        )));
    }
    Ok(Some(UrgScan {
        timestamp_ms,
        first_step: req.start_step,
        last_step: req.end_step,
        cluster: req.cluster.max(1),
        ranges_mm,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hw::scip::codec::parse_response;

    const CAPTURE: &[u8] = include_bytes!(
        "../../../tests/data/hokuyo_urg04lx/scip2_GD0044072501_urg04lx-ug01_H1620274.bin"
    );

    #[test]
    fn the_real_capture_decodes_to_682_readings() {
        let r = parse_response(CAPTURE).unwrap();
        assert_eq!(r.len, CAPTURE.len());
        let scan = decode_scan(&r).unwrap().unwrap();
        assert_eq!(
            (scan.first_step, scan.last_step, scan.cluster),
            (44, 725, 1)
        );
        assert_eq!(scan.ranges_mm.len(), 682);
        assert_eq!(&scan.ranges_mm[..4], &[6, 6, 6, 4190]);
        let laser = scan.to_laser_scan(1.5);
        assert_eq!(laser.ranges_m[0], 0.0, "an error code is no return");
        assert!((laser.ranges_m[3] - 4.19).abs() < 1e-6);
        assert!((laser.angle_min_rad - -2.086214).abs() < 1e-6);
        assert!((scan.angle_rad(681) - 2.092350).abs() < 1e-6);
    }

    #[test]
    fn clusters_are_centred() {
        let scan = UrgScan {
            timestamp_ms: 0,
            first_step: 383,
            last_step: 385,
            cluster: 3,
            ranges_mm: vec![100],
        };
        assert!(scan.angle_rad(0).abs() < 1e-12);
    }

    #[test]
    fn requests_answer_the_documented_statuses() {
        assert_eq!(ScanRequest::parse(b"GD0044072501").unwrap().readings(), 682);
        assert_eq!(ScanRequest::parse(b"GD0044072503").unwrap().readings(), 228);
        assert_eq!(ScanRequest::parse(b"GDx044072501"), Err(*b"01"));
        assert_eq!(ScanRequest::parse(b"GD00440725x1"), Err(*b"03"));
        assert_eq!(ScanRequest::parse(b"GD0044080001"), Err(*b"04"));
        assert_eq!(ScanRequest::parse(b"GD0100005001"), Err(*b"05"));
        assert_eq!(ScanRequest::parse(b"MD0044072501x00"), Err(*b"06"));
        assert_eq!(ScanRequest::parse(b"MD004407250100x"), Err(*b"07"));
        assert_eq!(ScanRequest::parse(b"GD00440725"), Err(*b"0C"));
    }
}
