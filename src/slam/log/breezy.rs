//! BreezySLAM / CoreSLAM URG-04LX logs (`exp1.dat`, Mines ParisTech; Steux &
//! El Hamzaoui, ICARCV 2010).
//!
//! One scan a line, space-separated: field 0 the time stamp in µs, fields 2
//! and 3 the left and right wheel encoder counts, fields 4..=23 other robot
//! data, fields 24..=705 682 ranges in mm (URG-04LX steps 44..725, 0 = no
//! detection). A last field, if present, is ignored (BreezySLAM drops it too).
//!
//! Odometry: BreezySLAM's `Rover` (2000 ticks per wheel revolution, wheel
//! radius 77 mm, half axle 165 mm), integrated as a differential drive.

use super::{LaserScan, Log, LogError, LogFormat, LogScan, SensorInfo, SkipKind, Skipped};
use crate::localize::odometry::wrap_angle;
use crate::robot::Pose2;
use std::f64::consts::TAU;
use std::io::BufRead;

/// Ranges per line (URG-04LX steps 44..=725).
pub const RANGES: usize = 682;
/// Index of the first range field.
pub const FIRST_RANGE_FIELD: usize = 24;

/// The robot and sensor constants of the log (BreezySLAM's `Rover` and
/// `URG04LX` classes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BreezyOptions {
    pub ticks_per_rev: f64,
    pub wheel_radius_m: f64,
    pub half_axle_m: f64,
    /// BreezySLAM's `URG04LX(offset_mm=145)`: the lidar is 0.145 m ahead of
    /// the wheel axle.
    pub lidar_ahead_m: f64,
    /// URG-04LX: step 384 is straight ahead, 1024 steps a turn, first step 44.
    pub angle_min_rad: f64,
    pub angle_step_rad: f64,
}

impl Default for BreezyOptions {
    fn default() -> Self {
        let step = TAU / 1024.0;
        BreezyOptions {
            ticks_per_rev: 2000.0,
            wheel_radius_m: 0.077,
            half_axle_m: 0.165,
            lidar_ahead_m: 0.145,
            angle_min_rad: (44.0 - 384.0) * step,
            angle_step_rad: step,
        }
    }
}

/// Reads a BreezySLAM `.dat` log.
pub fn parse(reader: impl BufRead, opts: &BreezyOptions) -> Result<Log, LogError> {
    let mut scans: Vec<LogScan> = Vec::new();
    let mut skipped = Vec::new();
    let mut ignored = 0usize;
    // (left, right) ticks of the previous good line, and the pose so far.
    let mut last_ticks: Option<(f64, f64)> = None;
    let mut pose = Pose2::default();
    let metres_per_tick = TAU * opts.wheel_radius_m / opts.ticks_per_rev;
    let lines = super::for_each_line(reader, |line_no, line| {
        let fields: Vec<&str> = line.split_ascii_whitespace().collect();
        if fields.is_empty() || fields[0].starts_with('#') {
            ignored += 1;
            return;
        }
        let mut skip = |(kind, message): (SkipKind, String)| {
            skipped.push(Skipped {
                line: line_no,
                kind,
                message,
            })
        };
        let parsed = (|| {
            if fields.len() < FIRST_RANGE_FIELD + RANGES {
                return Err((
                    SkipKind::Truncated,
                    format!(
                        "{} fields, a scan line needs {}",
                        fields.len(),
                        FIRST_RANGE_FIELD + RANGES
                    ),
                ));
            }
            let stamp_us = super::number(&fields, 0, "timestamp")?;
            let left = super::number(&fields, 2, "left ticks")?;
            let right = super::number(&fields, 3, "right ticks")?;
            let mut ranges_m = Vec::with_capacity(RANGES);
            for i in 0..RANGES {
                let mm = super::number(&fields, FIRST_RANGE_FIELD + i, &format!("range {i}"))?;
                if mm < 0.0 {
                    return Err((
                        SkipKind::BadRange,
                        format!("range {i} is negative ({mm} mm)"),
                    ));
                }
                ranges_m.push((mm / 1000.0) as f32);
            }
            Ok((stamp_us * 1e-6, left, right, ranges_m))
        })();
        let (stamp_s, left, right, ranges_m) = match parsed {
            Ok(v) => v,
            Err(e) => return skip(e),
        };
        if scans.last().is_some_and(|p| stamp_s <= p.stamp_s) {
            return skip((
                SkipKind::BadTime,
                format!("time stamp {stamp_s} s does not follow the previous scan's"),
            ));
        }
        if ranges_m.iter().all(|&r| r == 0.0) {
            return skip((
                SkipKind::EmptyScan,
                "every range is 0 (no detection)".into(),
            ));
        }
        // Dead reckoning from the tick increments (midpoint heading).
        if let Some((l0, r0)) = last_ticks {
            let dl = (left - l0) * metres_per_tick;
            let dr = (right - r0) * metres_per_tick;
            let ds = 0.5 * (dl + dr);
            let dtheta = (dr - dl) / (2.0 * opts.half_axle_m);
            let mid = pose.theta_rad + 0.5 * dtheta;
            pose.x_m += ds * mid.cos();
            pose.y_m += ds * mid.sin();
            pose.theta_rad = wrap_angle(pose.theta_rad + dtheta);
        }
        last_ticks = Some((left, right));
        scans.push(LogScan {
            line: line_no,
            stamp_s,
            odom: pose,
            scan: LaserScan {
                stamp_s,
                angle_min_rad: opts.angle_min_rad,
                angle_step_rad: opts.angle_step_rad,
                ranges_m,
            },
        });
    })?;
    let sensor = SensorInfo {
        // BreezySLAM's URG04LX: 4000 mm is its no-detection distance.
        no_return_m: 4.0,
        // URG error codes are 0..19 mm; BreezySLAM's detection margin is 70 mm.
        min_range_m: 0.02,
        mount: Pose2 {
            x_m: opts.lidar_ahead_m,
            y_m: 0.0,
            theta_rad: 0.0,
        },
    };
    Log::finish(
        LogFormat::BreezySlam,
        sensor,
        scans,
        skipped,
        ignored,
        0,
        lines,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(t_us: u64, left: i64, right: i64, range_mm: &str) -> String {
        let mut f = vec![
            t_us.to_string(),
            "0".into(),
            left.to_string(),
            right.to_string(),
        ];
        f.extend((4..24).map(|_| "0".to_string()));
        f.extend((0..RANGES).map(|_| range_mm.to_string()));
        f.push("0".into());
        f.join(" ")
    }

    #[test]
    fn ticks_become_odometry() {
        // One wheel revolution on both wheels: 2π·0.077 m straight ahead.
        let text = [
            line(1_000_000, 0, 0, "1000"),
            line(1_100_000, 2000, 2000, "1000"),
        ]
        .join("\n");
        let log = parse(text.as_bytes(), &BreezyOptions::default()).unwrap();
        assert_eq!(log.scans.len(), 2);
        assert!((log.scans[1].odom.x_m - TAU * 0.077).abs() < 1e-9);
        assert!((log.scans[1].stamp_s - 1.1).abs() < 1e-12);
        assert_eq!(log.scans[1].scan.ranges_m[0], 1.0);
    }

    #[test]
    fn bad_lines_are_counted() {
        let text = [
            line(1_000_000, 0, 0, "1000"),
            "1 2 3".to_string(),
            line(1_100_000, 0, 0, "-5"),
            line(1_200_000, 0, 0, "0"),
            line(1_300_000, 0, 0, "x"),
            line(1_400_000, 0, 0, "1000"),
        ]
        .join("\n");
        let log = parse(text.as_bytes(), &BreezyOptions::default()).unwrap();
        assert_eq!(log.scans.len(), 2);
        let kinds: Vec<_> = log.skipped.iter().map(|s| (s.line, s.kind)).collect();
        assert_eq!(
            kinds,
            vec![
                (2, SkipKind::Truncated),
                (3, SkipKind::BadRange),
                (4, SkipKind::EmptyScan),
                (5, SkipKind::BadNumber)
            ]
        );
        assert!(!log.has_odometry);
    }
}
