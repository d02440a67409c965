//! The relation metric of Kümmerle et al. 2009, "On measuring the accuracy
//! of SLAM algorithms" (Autonomous Robots 27:397–407).
//!
//! A relations file holds ground-truth relative poses between pairs of scan
//! times: `t1 t2 x y z roll pitch yaw` (the pose at `t2` in the frame of the
//! pose at `t1`; in 2D z, roll and pitch are 0 and are ignored). A trajectory
//! is scored by looking up its poses at both times, taking their relative
//! pose δ and comparing it with the truth δ*: the error is `δ* ⁻¹ ∘ δ`
//! (δ ⊖ δ*), split into its translation norm and its absolute angle, and
//! averaged over the relations (mean and standard deviation, of the
//! absolute and of the squared errors, as the paper's tables give them).
//!
//! Matching: each relation time is matched to the nearest pose time (after
//! adding `time_offset_s` to the poses), and a relation counts only if both
//! of its ends are within `match_tolerance_s`. The default, 10 ms, is well
//! under a scan period; a robot at 0.5 m/s moves 5 mm in that time, small
//! next to the few-centimetre errors the metric measures.

use crate::robot::Pose2;
use crate::slam::se2;
use std::fmt;

/// Half-width of the window in which a pose time matches a relation time.
pub const DEFAULT_MATCH_TOLERANCE_S: f64 = 0.010;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Relation {
    pub t1_s: f64,
    pub t2_s: f64,
    /// The true pose at `t2` in the frame of the pose at `t1`.
    pub delta: Pose2,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StampedPose {
    pub stamp_s: f64,
    pub pose: Pose2,
}

/// A bad line in a relations or poses file.
#[derive(Debug, Clone, PartialEq)]
pub struct ParseError {
    pub line: usize,
    pub message: String,
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "line {}: {}", self.line, self.message)
    }
}

impl std::error::Error for ParseError {}

/// Reads a relations file; blank lines and `#` comments are skipped.
pub fn parse_relations(text: &str) -> Result<Vec<Relation>, ParseError> {
    parse_rows::<8>(text, "timestamp1 timestamp2 x y z roll pitch yaw").map(|rows| {
        rows.into_iter()
            .map(|v| Relation {
                t1_s: v[0],
                t2_s: v[1],
                delta: Pose2 {
                    x_m: v[2],
                    y_m: v[3],
                    theta_rad: v[7],
                },
            })
            .collect()
    })
}

/// Reads a POSES.txt: `timestamp x y theta` per line.
pub fn parse_poses(text: &str) -> Result<Vec<StampedPose>, ParseError> {
    parse_rows::<4>(text, "timestamp x y theta").map(|rows| {
        rows.into_iter()
            .map(|v| StampedPose {
                stamp_s: v[0],
                pose: Pose2 {
                    x_m: v[1],
                    y_m: v[2],
                    theta_rad: v[3],
                },
            })
            .collect()
    })
}

fn parse_rows<const N: usize>(text: &str, form: &str) -> Result<Vec<[f64; N]>, ParseError> {
    let mut rows = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let trimmed = raw.trim();
        if trimmed.is_empty() || trimmed.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = trimmed.split_whitespace().collect();
        if fields.len() != N {
            return Err(ParseError {
                line,
                message: format!("expected {N} values (`{form}`), found {}", fields.len()),
            });
        }
        let mut row = [0.0; N];
        for (k, (slot, text)) in row.iter_mut().zip(&fields).enumerate() {
            let v: f64 = text.parse().map_err(|_| ParseError {
                line,
                message: format!("value {} `{text}` is not a number", k + 1),
            })?;
            if !v.is_finite() {
                return Err(ParseError {
                    line,
                    message: format!("value {} is NaN or infinite", k + 1),
                });
            }
            *slot = v;
        }
        rows.push(row);
    }
    Ok(rows)
}

#[derive(Debug, Clone, PartialEq)]
pub struct ScoreOptions {
    /// Added to every pose time before matching.
    pub time_offset_s: f64,
    pub match_tolerance_s: f64,
}

impl Default for ScoreOptions {
    fn default() -> Self {
        ScoreOptions {
            time_offset_s: 0.0,
            match_tolerance_s: DEFAULT_MATCH_TOLERANCE_S,
        }
    }
}

/// Mean and (population) standard deviation of a set of errors and of their
/// squares. All zero when nothing matched.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct ErrorStats {
    pub mean: f64,
    pub std: f64,
    pub mean_squared: f64,
    pub std_squared: f64,
    pub max: f64,
}

impl ErrorStats {
    fn of(errors: &[f64]) -> ErrorStats {
        if errors.is_empty() {
            return ErrorStats::default();
        }
        let (mean, std) = mean_std(errors.iter().copied());
        let (mean_squared, std_squared) = mean_std(errors.iter().map(|e| e * e));
        ErrorStats {
            mean,
            std,
            mean_squared,
            std_squared,
            max: errors.iter().copied().fold(0.0, f64::max),
        }
    }

    /// The same statistics with every error multiplied by `k` (rad → deg).
    fn scaled(self, k: f64) -> ErrorStats {
        ErrorStats {
            mean: self.mean * k,
            std: self.std * k,
            mean_squared: self.mean_squared * k * k,
            std_squared: self.std_squared * k * k,
            max: self.max * k,
        }
    }
}

fn mean_std(values: impl Iterator<Item = f64> + Clone) -> (f64, f64) {
    let n = values.clone().count() as f64;
    let mean = values.clone().sum::<f64>() / n;
    let var = values.map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
    (mean, var.sqrt())
}

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Score {
    /// Relations whose both ends matched a pose.
    pub matched: usize,
    pub total: usize,
    /// Relations with only one end matched.
    pub matched_one_end: usize,
    pub translation_m: ErrorStats,
    pub rotation_rad: ErrorStats,
    pub rotation_deg: ErrorStats,
}

/// Scores a trajectory against ground-truth relations.
pub fn score(relations: &[Relation], poses: &[StampedPose], opts: &ScoreOptions) -> Score {
    let mut sorted: Vec<StampedPose> = poses
        .iter()
        .map(|p| StampedPose {
            stamp_s: p.stamp_s + opts.time_offset_s,
            pose: p.pose,
        })
        .collect();
    sorted.sort_by(|a, b| a.stamp_s.total_cmp(&b.stamp_s));
    let mut translation = Vec::new();
    let mut rotation = Vec::new();
    let mut matched_one_end = 0;
    for r in relations {
        let a = nearest(&sorted, r.t1_s, opts.match_tolerance_s);
        let b = nearest(&sorted, r.t2_s, opts.match_tolerance_s);
        let (Some(a), Some(b)) = (a, b) else {
            if a.is_some() || b.is_some() {
                matched_one_end += 1;
            }
            continue;
        };
        // δ ⊖ δ*: the estimated relative pose seen from the true one.
        let delta = se2::relative(a, b);
        let err = se2::relative(r.delta, delta);
        translation.push(err.x_m.hypot(err.y_m));
        rotation.push(se2::wrap(err.theta_rad).abs());
    }
    let rotation_rad = ErrorStats::of(&rotation);
    Score {
        matched: translation.len(),
        total: relations.len(),
        matched_one_end,
        translation_m: ErrorStats::of(&translation),
        rotation_rad,
        rotation_deg: rotation_rad.scaled(180.0 / std::f64::consts::PI),
    }
}

/// The pose whose time is nearest `t_s`, if within `tolerance_s`.
fn nearest(sorted: &[StampedPose], t_s: f64, tolerance_s: f64) -> Option<Pose2> {
    let i = sorted.partition_point(|p| p.stamp_s < t_s);
    [i.checked_sub(1), Some(i)]
        .into_iter()
        .flatten()
        .filter_map(|k| sorted.get(k))
        .map(|p| ((p.stamp_s - t_s).abs(), p.pose))
        .filter(|(dt, _)| *dt <= tolerance_s)
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, pose)| pose)
}
