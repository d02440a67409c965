//! CARMEN logs (the format of the Freiburg / Radish SLAM benchmark logs).
//!
//! Messages read (fields after the tag, space-separated):
//! - `FLASER n r1..rn x y theta odom_x odom_y odom_theta ipc_timestamp hostname logger_timestamp`:
//!   beam i at −90° + i·res, res = 180°/(n−1) for odd n (181, 361) and
//!   180°/n otherwise (180 beams at 1°, CARMEN's FLASER default);
//! - `ROBOTLASER1 type start_angle fov res max_range accuracy remission_mode n r1..rn
//!   m e1..em laser_x laser_y laser_theta robot_x robot_y robot_theta tv rv fwd side turn
//!   ipc_timestamp hostname logger_timestamp`;
//! - `ODOM x y theta tv rv accel ipc_timestamp hostname logger_timestamp`: counted only
//!   (the laser messages carry the odometry pose of their own time).
//!
//! Every other line (`PARAM`, `NEFF`, `SYNC`, `#` comments, ...) is ignored
//! and counted. The laser pose fields of `FLASER` are not used: in a raw log
//! they are the odometry again, in a corrected log someone's SLAM result.

use super::{LaserScan, Log, LogError, LogFormat, LogScan, SensorInfo, SkipKind, Skipped};
use crate::robot::Pose2;
use std::f64::consts::PI;
use std::io::BufRead;

/// SICK LMS readings of 81.83 m (Intel) or 81.91 m (MIT) mean no return;
/// everything from 80 m up is treated as that code.
pub const NO_RETURN_M: f32 = 80.0;

/// Reads a CARMEN log.
pub fn parse(reader: impl BufRead) -> Result<Log, LogError> {
    let mut scans: Vec<LogScan> = Vec::new();
    let mut skipped = Vec::new();
    let (mut ignored, mut odometry) = (0usize, 0usize);
    let mut backwards = Vec::new();
    let lines = super::for_each_line(reader, |line_no, line| {
        let fields: Vec<&str> = line.split_ascii_whitespace().collect();
        let parsed = match fields.first().copied() {
            Some("FLASER") => flaser(&fields),
            Some("ROBOTLASER1") => robotlaser1(&fields),
            Some("ODOM") => {
                match odom(&fields) {
                    Ok(()) => odometry += 1,
                    Err((kind, message)) => skipped.push(Skipped {
                        line: line_no,
                        kind,
                        message,
                    }),
                }
                return;
            }
            _ => {
                ignored += 1;
                return;
            }
        };
        match parsed {
            Ok(mut scan) => {
                // Kept: the corrected Intel log has four such scans, and they
                // are real measurements; only the count is reported.
                if scans.last().is_some_and(|prev| scan.stamp_s < prev.stamp_s) {
                    backwards.push(line_no);
                }
                scan.line = line_no;
                scans.push(scan);
            }
            Err((kind, message)) => skipped.push(Skipped {
                line: line_no,
                kind,
                message,
            }),
        }
    })?;
    let sensor = SensorInfo {
        no_return_m: NO_RETURN_M,
        min_range_m: 0.0,
        // CARMEN logs give ranges in the laser frame and this reader returns
        // the odometry of the robot; the benchmark logs put both at the same
        // point (`robot_frontlaser_offset 0.0`).
        mount: Pose2::default(),
    };
    let mut log = Log::finish(
        LogFormat::Carmen,
        sensor,
        scans,
        skipped,
        ignored,
        odometry,
        lines,
    )?;
    log.time_backwards = backwards;
    Ok(log)
}

type Field<T> = Result<T, (SkipKind, String)>;

fn ranges(fields: &[&str], first: usize, n: usize) -> Field<Vec<f32>> {
    if fields.len() < first + n {
        return Err((
            SkipKind::Truncated,
            format!(
                "{} fields, {n} ranges need at least {}",
                fields.len(),
                first + n
            ),
        ));
    }
    (0..n)
        .map(|i| {
            let r = super::number(fields, first + i, &format!("range {i}"))?;
            if r < 0.0 {
                return Err((SkipKind::BadRange, format!("range {i} is negative ({r})")));
            }
            Ok(r as f32)
        })
        .collect()
}

fn count(fields: &[&str], i: usize, what: &str) -> Field<usize> {
    let v = super::number(fields, i, what)?;
    if v < 0.0 || v.fract() != 0.0 || v > 100_000.0 {
        return Err((SkipKind::BadNumber, format!("{what} is {v}")));
    }
    Ok(v as usize)
}

fn pose(fields: &[&str], i: usize, what: &str) -> Field<Pose2> {
    Ok(Pose2 {
        x_m: super::number(fields, i, &format!("{what} x"))?,
        y_m: super::number(fields, i + 1, &format!("{what} y"))?,
        theta_rad: super::number(fields, i + 2, &format!("{what} theta"))?,
    })
}

fn flaser(fields: &[&str]) -> Field<LogScan> {
    let n = count(fields, 1, "num_readings")?;
    if n == 0 {
        return Err((SkipKind::EmptyScan, "num_readings is 0".to_string()));
    }
    let ranges_m = ranges(fields, 2, n)?;
    let after = 2 + n;
    let odom = pose(fields, after + 3, "odom")?;
    let stamp_s = super::number(fields, after + 6, "ipc_timestamp")?;
    let step = if n % 2 == 1 && n > 1 {
        PI / (n - 1) as f64
    } else {
        PI / n as f64
    };
    Ok(LogScan {
        line: 0,
        stamp_s,
        odom,
        scan: LaserScan {
            stamp_s,
            angle_min_rad: -PI / 2.0,
            angle_step_rad: step,
            ranges_m,
        },
    })
}

fn robotlaser1(fields: &[&str]) -> Field<LogScan> {
    let start = super::number(fields, 2, "start_angle")?;
    let res = super::number(fields, 4, "angular_resolution")?;
    let n = count(fields, 8, "num_readings")?;
    if n == 0 {
        return Err((SkipKind::EmptyScan, "num_readings is 0".to_string()));
    }
    let ranges_m = ranges(fields, 9, n)?;
    let m = count(fields, 9 + n, "num_remissions")?;
    let after = 10 + n + m;
    let odom = pose(fields, after + 3, "robot pose")?;
    let stamp_s = super::number(fields, after + 11, "ipc_timestamp")?;
    Ok(LogScan {
        line: 0,
        stamp_s,
        odom,
        scan: LaserScan {
            stamp_s,
            angle_min_rad: start,
            angle_step_rad: res,
            ranges_m,
        },
    })
}

fn odom(fields: &[&str]) -> Field<()> {
    pose(fields, 1, "odom")?;
    super::number(fields, 7, "ipc_timestamp")?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flaser_and_bad_lines() {
        let text = "# comment\n\
            FLASER 3 1.0 2.0 81.91 0 0 0 1.5 2.5 0.1 100.25 host 0.1\n\
            FLASER 3 1.0 2.0\n\
            FLASER 3 1.0 nan 3.0 0 0 0 1.5 2.5 0.1 101 host 0.1\n\
            FLASER 3 1.0 -2 3.0 0 0 0 1.5 2.5 0.1 101 host 0.1\n\
            FLASER 0 0 0 0 0 0 0 101 host 0.1\n\
            ODOM 1 2 3 0 0 0 101 host 101\n\
            NEFF 12\n";
        let log = parse(text.as_bytes()).unwrap();
        assert_eq!(log.scans.len(), 1);
        let s = &log.scans[0];
        assert_eq!(s.line, 2);
        assert_eq!(s.stamp_s, 100.25);
        assert_eq!(s.odom.x_m, 1.5);
        assert!((s.scan.angle_step_rad - PI / 2.0).abs() < 1e-12);
        let kinds: Vec<_> = log.skipped.iter().map(|s| (s.line, s.kind)).collect();
        assert_eq!(
            kinds,
            vec![
                (3, SkipKind::Truncated),
                (4, SkipKind::BadRange),
                (5, SkipKind::BadRange),
                (6, SkipKind::EmptyScan)
            ]
        );
        assert_eq!(log.odometry_lines, 1);
        assert_eq!(log.ignored_lines, 2);
    }

    #[test]
    fn robotlaser1_fields() {
        let text = "ROBOTLASER1 0 -1.5708 3.1416 1.5708 81.9 0.01 0 3 1 2 3 0 \
            9 9 9 1 2 0.5 0 0 0 0 0 55.5 host 55.5\n";
        let log = parse(text.as_bytes()).unwrap();
        let s = &log.scans[0];
        assert_eq!(
            s.odom,
            Pose2 {
                x_m: 1.0,
                y_m: 2.0,
                theta_rad: 0.5
            }
        );
        assert_eq!(s.stamp_s, 55.5);
        assert_eq!(s.scan.ranges_m, vec![1.0, 2.0, 3.0]);
    }

    #[test]
    fn no_scans_is_an_error() {
        let err = parse("ODOM 1 2 3 0 0 0 101 host 101\n".as_bytes()).unwrap_err();
        assert!(err.message.contains("no laser scan"), "{err}");
    }
}
