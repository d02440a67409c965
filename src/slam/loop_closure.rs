//! Loop closure: notice that the robot is back somewhere it has been, prove
//! it by scan matching, and hand the pose graph a constraint.
//!
//! Steps for each new keyframe:
//! 1. **Candidates** ([`candidates`]): old keyframes near the current pose
//!    estimate (`search_radius_m`), at least `min_travel_m` of path ago, the
//!    nearest few first;
//! 2. **Coarse search** ([`verify`]): a correlative scan matcher (Olson, "Real-time
//!    correlative scan matching", ICRA 2009) scores every pose of a window
//!    (±`window_m`, ±`window_rad`) around the estimate against a
//!    distance field of the old keyframes' points, so a drift of a metre
//!    that ICP's basin would not reach is still found;
//! 3. **Refinement**: point-to-line ICP from the best window pose;
//! 4. **Acceptance test**: enough of the new points land on old walls
//!    (`min_inlier_fraction`), the residual is small, and the points pin all
//!    directions (`min_constraint`: a corridor would slide along itself).
//!
//! A verified closure becomes an edge `old → new`; the mapper optimises the
//! graph and rebuilds its submaps.

use super::icp::{self, IcpMetric, IcpOptions, IcpResult, Target};
use super::preprocess::ScanPoint;
use super::se2;
use crate::plan::distance_transform;
use crate::robot::Pose2;

/// Tuning of loop closure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopClosureOptions {
    /// Old keyframes closer than this to the current estimate are candidates.
    pub search_radius_m: f64,
    /// ...if at least this much path lies between them.
    pub min_travel_m: f64,
    /// Candidates verified per keyframe, nearest first.
    pub max_candidates: usize,
    /// Keyframes each side of the old one that make its submap.
    pub submap_half_width: usize,
    /// Correlative search window and steps.
    pub window_m: f64,
    pub window_step_m: f64,
    pub window_rad: f64,
    pub window_step_rad: f64,
    /// Distance-field cell size and the score's fall-off.
    pub field_resolution_m: f64,
    pub score_sigma_m: f64,
    /// Acceptance test.
    pub min_inlier_fraction: f64,
    pub max_rms_m: f64,
    pub min_constraint: f64,
    /// Keyframes to wait after an accepted closure before trying again.
    pub cooldown_keyframes: usize,
    /// Try closures on every n-th keyframe only.
    pub every_keyframes: usize,
    /// Points scored in the correlative search (the rest only in ICP).
    pub max_search_points: usize,
}

impl Default for LoopClosureOptions {
    fn default() -> Self {
        LoopClosureOptions {
            search_radius_m: 5.0,
            min_travel_m: 10.0,
            max_candidates: 2,
            submap_half_width: 5,
            window_m: 1.0,
            window_step_m: 0.1,
            window_rad: 12f64.to_radians(),
            window_step_rad: 1.5f64.to_radians(),
            field_resolution_m: 0.05,
            score_sigma_m: 0.1,
            min_inlier_fraction: 0.6,
            max_rms_m: 0.08,
            min_constraint: 0.08,
            cooldown_keyframes: 3,
            every_keyframes: 1,
            max_search_points: 100,
        }
    }
}

/// Old keyframes worth verifying against keyframe `new`, nearest first.
/// `poses` and `travelled_m` (path length up to each keyframe) are per keyframe.
pub fn candidates(
    poses: &[Pose2],
    travelled_m: &[f64],
    new: usize,
    opts: &LoopClosureOptions,
) -> Vec<usize> {
    let (Some(p), Some(&t)) = (poses.get(new), travelled_m.get(new)) else {
        return Vec::new();
    };
    let mut near: Vec<(usize, f64)> = (0..new)
        .filter(|&j| t - travelled_m[j] >= opts.min_travel_m)
        .map(|j| (j, (poses[j].x_m - p.x_m).hypot(poses[j].y_m - p.y_m)))
        .filter(|&(_, d)| d <= opts.search_radius_m)
        .collect();
    near.sort_by(|a, b| a.1.total_cmp(&b.1));
    // Candidates next to each other would test the same place twice.
    let mut out: Vec<usize> = Vec::new();
    for (j, _) in near {
        if out.iter().all(|&k| k.abs_diff(j) > opts.submap_half_width) {
            out.push(j);
        }
        if out.len() >= opts.max_candidates {
            break;
        }
    }
    out
}

/// Why a candidate was not accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Rejection {
    TooFewPoints,
    IcpFailed,
    FewInliers,
    LargeResidual,
    Degenerate,
}

/// A verified loop closure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Verified {
    /// The new keyframe's pose in the map frame, aligned to the old submap.
    pub pose: Pose2,
    /// How far it is from the estimate the search started from.
    pub correction_m: f64,
    pub icp: IcpResult,
}

/// An old keyframe's neighbourhood, ready to verify closures against: the
/// points (map frame), their k-d tree, and the correlative search's score
/// field. Built once and reused while the robot passes by (the mapper drops
/// it when the graph is optimised and the points move).
pub struct OldSubmap {
    target: Target,
    field: Option<ScoreField>,
}

impl OldSubmap {
    pub fn new(points: Vec<ScanPoint>, opts: &LoopClosureOptions) -> OldSubmap {
        let field = ScoreField::new(&points, opts.window_m + 0.5, opts);
        OldSubmap {
            target: Target::new(points),
            field,
        }
    }
}

/// A distance field of target points, as scores: `exp(−d²/2σ²)`.
struct ScoreField {
    origin: [f64; 2],
    resolution_m: f64,
    width: usize,
    height: usize,
    score: Vec<f32>,
}

impl ScoreField {
    fn new(points: &[ScanPoint], margin_m: f64, opts: &LoopClosureOptions) -> Option<ScoreField> {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in points {
            lo = [lo[0].min(p.x_m), lo[1].min(p.y_m)];
            hi = [hi[0].max(p.x_m), hi[1].max(p.y_m)];
        }
        if !(lo[0].is_finite() && hi[0].is_finite() && lo[1].is_finite() && hi[1].is_finite()) {
            return None;
        }
        let res = opts.field_resolution_m;
        let origin = [lo[0] - margin_m, lo[1] - margin_m];
        let width = (((hi[0] - lo[0]) + 2.0 * margin_m) / res).ceil() as usize + 1;
        let height = (((hi[1] - lo[1]) + 2.0 * margin_m) / res).ceil() as usize + 1;
        if width.saturating_mul(height) > 16_000_000 {
            return None;
        }
        let mut hit = vec![false; width * height];
        for p in points {
            let cx = ((p.x_m - origin[0]) / res) as usize;
            let cy = ((p.y_m - origin[1]) / res) as usize;
            if cx < width && cy < height {
                hit[cy * width + cx] = true;
            }
        }
        let d = distance_transform(width, height, |x, y| hit[y * width + x]);
        let k = res * res / (2.0 * opts.score_sigma_m * opts.score_sigma_m);
        let score = d.iter().map(|&c| (-(c * c) * k).exp() as f32).collect();
        Some(ScoreField {
            origin,
            resolution_m: res,
            width,
            height,
            score,
        })
    }
}

/// Coarse-to-fine check that the new keyframe's points (robot frame) fit
/// the old submap (map frame, current estimates) near `guess`.
pub fn verify(
    new_points: &[ScanPoint],
    guess: Pose2,
    old: &OldSubmap,
    opts: &LoopClosureOptions,
) -> Result<Verified, Rejection> {
    if new_points.len() < 20 || old.target.points.len() < 20 {
        return Err(Rejection::TooFewPoints);
    }
    // Step 2: correlative search over the window, on at most
    // `max_search_points` of the new points.
    let field = old.field.as_ref().ok_or(Rejection::TooFewPoints)?;
    let stride = new_points.len().div_ceil(opts.max_search_points.max(1));
    let res = field.resolution_m;
    let cells_step = (opts.window_step_m / res).round().max(1.0) as i64;
    let reach = (opts.window_m / opts.window_step_m).round() as i64;
    let turns = (opts.window_rad / opts.window_step_rad).round() as i64;
    let mut best = (f64::NEG_INFINITY, guess);
    let mut cells: Vec<(i64, i64)> = Vec::with_capacity(new_points.len());
    for kt in -turns..=turns {
        let theta = guess.theta_rad + kt as f64 * opts.window_step_rad;
        let (s, c) = theta.sin_cos();
        cells.clear();
        for p in new_points.iter().step_by(stride) {
            let x = guess.x_m + c * p.x_m - s * p.y_m;
            let y = guess.y_m + s * p.x_m + c * p.y_m;
            cells.push((
                ((x - field.origin[0]) / res).floor() as i64,
                ((y - field.origin[1]) / res).floor() as i64,
            ));
        }
        for ky in -reach..=reach {
            for kx in -reach..=reach {
                let (ox, oy) = (kx * cells_step, ky * cells_step);
                let mut total = 0.0f32;
                for &(cx, cy) in &cells {
                    let (x, y) = (cx + ox, cy + oy);
                    if x >= 0 && y >= 0 && (x as usize) < field.width && (y as usize) < field.height
                    {
                        total += field.score[y as usize * field.width + x as usize];
                    }
                }
                // Ties go to the smaller correction.
                let total = f64::from(total) - 1e-6 * ((kx * kx + ky * ky + kt * kt) as f64);
                if total > best.0 {
                    best = (
                        total,
                        Pose2 {
                            x_m: guess.x_m + ox as f64 * res,
                            y_m: guess.y_m + oy as f64 * res,
                            theta_rad: se2::wrap(theta),
                        },
                    );
                }
            }
        }
    }

    // Step 3: refine with point-to-line ICP, wide then tight.
    let target = &old.target;
    let coarse = IcpOptions {
        metric: IcpMetric::PointToLine,
        max_correspondence_m: 2.0 * opts.window_step_m,
        ..IcpOptions::default()
    };
    let r = icp::align(new_points, target, best.1, &coarse).ok_or(Rejection::IcpFailed)?;
    let fine = IcpOptions {
        max_correspondence_m: 0.15,
        ..coarse
    };
    let r = icp::align(new_points, target, r.pose, &fine).ok_or(Rejection::IcpFailed)?;

    // Step 4: the acceptance test.
    if r.inlier_fraction < opts.min_inlier_fraction {
        return Err(Rejection::FewInliers);
    }
    if r.rms_m > opts.max_rms_m {
        return Err(Rejection::LargeResidual);
    }
    if r.min_constraint < opts.min_constraint {
        return Err(Rejection::Degenerate);
    }
    Ok(Verified {
        pose: r.pose,
        correction_m: (r.pose.x_m - guess.x_m).hypot(r.pose.y_m - guess.y_m),
        icp: r,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn candidates_skip_recent_and_far_keyframes() {
        // A square loop of 4 m sides, one keyframe a metre: back at the start.
        let mut poses = Vec::new();
        for k in 0..=16 {
            let t = k as f64;
            let (x, y) = match k {
                0..=4 => (t, 0.0),
                5..=8 => (4.0, t - 4.0),
                9..=12 => (12.0 - t, 4.0),
                _ => (0.0, 16.0 - t),
            };
            poses.push(Pose2 {
                x_m: x,
                y_m: y,
                theta_rad: 0.0,
            });
        }
        let travelled: Vec<f64> = (0..=16).map(f64::from).collect();
        let opts = LoopClosureOptions {
            search_radius_m: 1.5,
            ..LoopClosureOptions::default()
        };
        assert_eq!(candidates(&poses, &travelled, 16, &opts), vec![0]);
        assert!(candidates(&poses, &travelled, 5, &opts).is_empty());
    }
}
