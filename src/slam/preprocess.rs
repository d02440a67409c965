//! Scan preprocessing (seed §6.1–6.2): ranges → robot-frame points, keeping
//! only what ICP should match.
//!
//! Steps, in order:
//! 1. drop error codes (below `min_range_m`), no-returns and readings past
//!    `max_range_m` (the seed drops URG readings past 3.5 m: too short there)
//!    or, up to `match_max_range_m`, keep those for matching only, weighed
//!    down;
//! 2. the lidar mount transform (the seed's lidar is 0.15 m ahead of the centre);
//! 3. split the sweep into runs of neighbouring points (a jump breaks a run);
//! 4. split-and-merge line extraction on each run (split at the farthest point
//!    from the chord while it is farther than the tolerance, then merge
//!    neighbours that still fit one line);
//! 5. keep points on segments that are long and dense enough, with the
//!    segment's normal (for point-to-line ICP), corners (where two segments
//!    meet at an angle) weighted up: they pin both directions;
//! 6. thin them to `min_spacing_m` so near walls do not outvote far ones.
//!
//! Where a sweep has too few line points (clutter, people), every valid
//! point is used instead, normals from its neighbours, so matching still has data.

use crate::robot::{LaserScan, Pose2};

/// A robot-frame point with the unit normal of the surface it lies on and
/// its weight in ICP.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanPoint {
    pub x_m: f64,
    pub y_m: f64,
    pub nx: f64,
    pub ny: f64,
    pub weight: f64,
}

impl ScanPoint {
    pub fn xy(&self) -> [f64; 2] {
        [self.x_m, self.y_m]
    }

    /// The point and its normal moved by `pose`.
    pub fn transformed(&self, pose: Pose2) -> ScanPoint {
        let (s, c) = pose.theta_rad.sin_cos();
        ScanPoint {
            x_m: pose.x_m + c * self.x_m - s * self.y_m,
            y_m: pose.y_m + s * self.x_m + c * self.y_m,
            nx: c * self.nx - s * self.ny,
            ny: s * self.nx + c * self.ny,
            weight: self.weight,
        }
    }
}

/// Tuning of [`preprocess`]. Defaults: the seed's URG-04LX robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PreprocessOptions {
    /// Readings below this are error codes (URG: 0..19 mm).
    pub min_range_m: f64,
    /// Readings at or beyond this are dropped (seed: 3.5 m for the URG-04LX).
    pub max_range_m: f64,
    /// Lidar pose on the robot (seed: 0.15 m ahead of the centre).
    pub mount: Pose2,
    /// A gap wider than this plus `jump_ratio` times the range breaks a run.
    pub jump_m: f64,
    pub jump_ratio: f64,
    /// Split-and-merge tolerance: `split_m` plus `split_ratio` times the range
    /// (URG-04LX accuracy is ±1 % of the range).
    pub split_m: f64,
    pub split_ratio: f64,
    /// A segment needs this many points and this length to count as a line.
    pub min_segment_points: usize,
    pub min_segment_length_m: f64,
    /// Two segments meeting at more than this angle make a corner.
    pub corner_angle_rad: f64,
    pub corner_weight: f64,
    /// Kept points are at least this far apart along a segment.
    pub min_spacing_m: f64,
    /// Below this many line points the sweep falls back to all points.
    pub min_line_points: usize,
    /// Beams with no return (a 0, or a reading at or past `max_range_m`)
    /// say nothing is within this far along them: the mapper clears free
    /// space out to it. 0 turns it off (log replay: what a log's no-return
    /// value means varies). Only every second such beam is kept: at 3.5 m
    /// the URG's 0.36° steps are 2.2 cm apart, under half a 5 cm cell.
    pub clear_no_return_m: f64,
    /// Readings from `max_range_m` up to this are matched but not mapped,
    /// their points weighed `far_weight`: past the URG's reliable range a
    /// wall still pins the heading where nothing nearer does. At or below
    /// `max_range_m`, or with `far_weight` 0: off.
    pub match_max_range_m: f64,
    pub far_weight: f64,
}

impl Default for PreprocessOptions {
    fn default() -> Self {
        PreprocessOptions {
            min_range_m: 0.02,
            max_range_m: 3.5,
            mount: Pose2 {
                x_m: 0.15,
                y_m: 0.0,
                theta_rad: 0.0,
            },
            jump_m: 0.1,
            jump_ratio: 0.05,
            split_m: 0.03,
            split_ratio: 0.01,
            min_segment_points: 5,
            min_segment_length_m: 0.2,
            corner_angle_rad: 30f64.to_radians(),
            corner_weight: 2.0,
            min_spacing_m: 0.05,
            min_line_points: 20,
            clear_no_return_m: 0.0,
            match_max_range_m: 0.0,
            far_weight: 1.0,
        }
    }
}

/// The points of one sweep, robot frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Preprocessed {
    /// Every valid reading (for mapping and for the fallback).
    pub all: Vec<[f64; 2]>,
    /// Range of each point in `all`, metres.
    pub all_ranges_m: Vec<f64>,
    /// End points (robot frame) of beams with no return, at
    /// `clear_no_return_m`: free space, no hit.
    pub free: Vec<[f64; 2]>,
    /// The selected, weighted points ICP matches.
    pub features: Vec<ScanPoint>,
    /// Line segments found (robot frame end points).
    pub segments: usize,
    /// True when too few line points were found and every point is used.
    pub fallback: bool,
}

/// Preprocesses one sweep (see the module doc for the steps).
pub fn preprocess(scan: &LaserScan, opts: &PreprocessOptions) -> Preprocessed {
    // Steps 1-2: valid readings → robot frame, with their beam index.
    let (ms, mc) = opts.mount.theta_rad.sin_cos();
    let mut pts: Vec<(usize, [f64; 2], f64)> = Vec::with_capacity(scan.ranges_m.len());
    let mut free = Vec::new();
    let to_robot = |a: f64, r: f64| {
        let (sx, sy) = (r * a.cos(), r * a.sin());
        [
            opts.mount.x_m + mc * sx - ms * sy,
            opts.mount.y_m + ms * sx + mc * sy,
        ]
    };
    let mut no_returns = 0usize;
    for (i, &r) in scan.ranges_m.iter().enumerate() {
        let r = f64::from(r);
        let a = scan.angle_min_rad + i as f64 * scan.angle_step_rad;
        if !(r.is_finite() && r >= opts.min_range_m && r < opts.max_range_m) {
            let no_return = r == 0.0 || (r.is_finite() && r >= opts.max_range_m);
            if no_return && opts.clear_no_return_m > 0.0 && a.is_finite() {
                no_returns += 1;
                if no_returns % 2 == 1 {
                    free.push(to_robot(a, opts.clear_no_return_m));
                }
            }
            if opts.far_weight > 0.0
                && r.is_finite()
                && r >= opts.max_range_m
                && r < opts.match_max_range_m
            {
                pts.push((i, to_robot(a, r), r));
            }
            continue;
        }
        pts.push((i, to_robot(a, r), r));
    }
    let sensor = [opts.mount.x_m, opts.mount.y_m];
    let near = |p: &&(usize, [f64; 2], f64)| p.2 < opts.max_range_m;
    let mut out = Preprocessed {
        all: pts.iter().filter(near).map(|p| p.1).collect(),
        all_ranges_m: pts.iter().filter(near).map(|p| p.2).collect(),
        free,
        ..Preprocessed::default()
    };
    let weight = |k: usize| {
        if pts[k].2 < opts.max_range_m {
            1.0
        } else {
            opts.far_weight
        }
    };

    // Step 3: runs of neighbouring points.
    let mut runs: Vec<(usize, usize)> = Vec::new();
    let mut start = 0;
    for k in 1..=pts.len() {
        let broken = k == pts.len() || {
            let (a, b) = (&pts[k - 1], &pts[k]);
            let gap = dist(a.1, b.1);
            let beams = (b.0 - a.0) as f64;
            gap > opts.jump_m + opts.jump_ratio * a.2.max(b.2) * beams
        };
        if broken {
            if k > start {
                runs.push((start, k));
            }
            start = k;
        }
    }

    // Step 4: split-and-merge on each run.
    let xy: Vec<[f64; 2]> = pts.iter().map(|p| p.1).collect();
    let tol = |k: usize| opts.split_m + opts.split_ratio * pts[k].2;
    let mut segments: Vec<(usize, usize)> = Vec::new(); // [first, last] inclusive
    for &(lo, hi) in &runs {
        let mut pieces = Vec::new();
        split(&xy, lo, hi - 1, &tol, &mut pieces);
        merge(&xy, &mut pieces, &tol);
        segments.extend(pieces);
    }

    // Step 5: keep long, dense segments, with their fitted normals.
    let mut lines: Vec<(usize, usize, [f64; 2])> = Vec::new();
    for &(a, b) in &segments {
        if b + 1 - a < opts.min_segment_points || dist(xy[a], xy[b]) < opts.min_segment_length_m {
            continue;
        }
        let mut n = fit_normal(&xy[a..=b]);
        let mid = xy[(a + b) / 2];
        if n[0] * (sensor[0] - mid[0]) + n[1] * (sensor[1] - mid[1]) < 0.0 {
            n = [-n[0], -n[1]];
        }
        lines.push((a, b, n));
    }
    out.segments = lines.len();
    for (j, &(a, b, n)) in lines.iter().enumerate() {
        // A corner: this segment starts where the previous one ended, turned.
        let corner_before = j > 0 && {
            let (_, pb, pn) = lines[j - 1];
            a <= pb + 2 && angle_between(pn, n) > opts.corner_angle_rad
        };
        let corner_after = j + 1 < lines.len() && {
            let (na, _, nn) = lines[j + 1];
            na <= b + 2 && angle_between(n, nn) > opts.corner_angle_rad
        };
        // Step 6: thin along the segment.
        let mut last: Option<[f64; 2]> = None;
        for (k, &p) in xy.iter().enumerate().take(b + 1).skip(a) {
            let end = k == a || k == b;
            let keep = match last {
                None => true,
                Some(l) => dist(l, p) >= opts.min_spacing_m || (k == b && corner_after),
            };
            if !keep {
                continue;
            }
            last = Some(p);
            let corner = end && ((k == a && corner_before) || (k == b && corner_after));
            out.features.push(ScanPoint {
                x_m: p[0],
                y_m: p[1],
                nx: n[0],
                ny: n[1],
                weight: weight(k) * if corner { opts.corner_weight } else { 1.0 },
            });
        }
    }

    // The fallback: every point, normals from neighbours.
    if out.features.len() < opts.min_line_points {
        out.fallback = true;
        out.features.clear();
        let mut last: Option<[f64; 2]> = None;
        for (k, &p) in xy.iter().enumerate() {
            if last.is_some_and(|l| dist(l, p) < opts.min_spacing_m) {
                continue;
            }
            last = Some(xy[k]);
            let (a, b) = (k.saturating_sub(2), (k + 2).min(xy.len() - 1));
            let mut n = if b > a {
                fit_normal(&xy[a..=b])
            } else {
                let d = dist(sensor, xy[k]).max(1e-9);
                [(sensor[0] - xy[k][0]) / d, (sensor[1] - xy[k][1]) / d]
            };
            if n[0] * (sensor[0] - xy[k][0]) + n[1] * (sensor[1] - xy[k][1]) < 0.0 {
                n = [-n[0], -n[1]];
            }
            out.features.push(ScanPoint {
                x_m: xy[k][0],
                y_m: xy[k][1],
                nx: n[0],
                ny: n[1],
                weight: weight(k),
            });
        }
    }
    out
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

fn angle_between(a: [f64; 2], b: [f64; 2]) -> f64 {
    // Normals may point either way along a line: compare as lines.
    (a[0] * b[0] + a[1] * b[1]).abs().clamp(0.0, 1.0).acos()
}

/// Distance of `p` from the line through `a` and `b`.
fn line_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len = (dx * dx + dy * dy).sqrt();
    if len < 1e-12 {
        return dist(p, a);
    }
    ((p[0] - a[0]) * dy - (p[1] - a[1]) * dx).abs() / len
}

/// Recursive split of `xy[a..=b]` at the point farthest from the chord.
fn split(
    xy: &[[f64; 2]],
    a: usize,
    b: usize,
    tol: &dyn Fn(usize) -> f64,
    out: &mut Vec<(usize, usize)>,
) {
    // An explicit stack: a long run must not recurse deeply.
    let mut stack = vec![(a, b)];
    let mut found = Vec::new();
    while let Some((a, b)) = stack.pop() {
        let far = (a + 1..b)
            .map(|k| (k, line_distance(xy[k], xy[a], xy[b])))
            .max_by(|x, y| x.1.total_cmp(&y.1));
        match far {
            Some((k, d)) if d > tol(k) => {
                stack.push((k, b));
                stack.push((a, k));
            }
            _ => found.push((a, b)),
        }
    }
    found.sort_unstable();
    out.extend(found);
}

/// Merges neighbouring pieces whose points all fit the joint chord.
fn merge(xy: &[[f64; 2]], pieces: &mut Vec<(usize, usize)>, tol: &dyn Fn(usize) -> f64) {
    let mut k = 0;
    while k + 1 < pieces.len() {
        let (a, _) = pieces[k];
        let (_, b) = pieces[k + 1];
        if (a..=b).all(|i| line_distance(xy[i], xy[a], xy[b]) <= tol(i)) {
            pieces[k] = (a, b);
            pieces.remove(k + 1);
        } else {
            k += 1;
        }
    }
}

/// Unit normal of the total-least-squares line through `pts`.
fn fit_normal(pts: &[[f64; 2]]) -> [f64; 2] {
    let n = pts.len() as f64;
    let (mx, my) = pts
        .iter()
        .fold((0.0, 0.0), |(x, y), p| (x + p[0] / n, y + p[1] / n));
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in pts {
        let (dx, dy) = (p[0] - mx, p[1] - my);
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
    }
    // Direction of largest spread: angle of the principal axis.
    let phi = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    [-phi.sin(), phi.cos()]
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// A sweep from inside a 4 m x 3 m box, lidar at the origin.
    fn box_scan() -> LaserScan {
        let n = 361;
        let step = 2.0 * PI / n as f64;
        let ranges_m = (0..n)
            .map(|i| {
                let a = -PI + i as f64 * step;
                let (c, s) = (a.cos(), a.sin());
                let tx = if c.abs() > 1e-9 {
                    2.0 / c.abs()
                } else {
                    f64::INFINITY
                };
                let ty = if s.abs() > 1e-9 {
                    1.5 / s.abs()
                } else {
                    f64::INFINITY
                };
                tx.min(ty) as f32
            })
            .collect();
        LaserScan {
            stamp_s: 0.0,
            angle_min_rad: -PI,
            angle_step_rad: step,
            ranges_m,
        }
    }

    #[test]
    fn a_box_gives_lines_and_corners() {
        let opts = PreprocessOptions {
            max_range_m: 10.0,
            mount: Pose2::default(),
            ..PreprocessOptions::default()
        };
        let p = preprocess(&box_scan(), &opts);
        assert!(!p.fallback);
        assert!((4..=6).contains(&p.segments), "{} segments", p.segments);
        let corners = p.features.iter().filter(|f| f.weight > 1.0).count();
        assert!(corners >= 4, "{corners} corners");
        // Normals are axis-aligned and point back at the sensor.
        for f in &p.features {
            assert!(f.nx.abs() > 0.99 || f.ny.abs() > 0.99, "{f:?}");
            assert!(f.nx * -f.x_m + f.ny * -f.y_m > 0.0);
        }
    }

    #[test]
    fn far_readings_are_matched_weighed_down_but_not_mapped() {
        // The box scan scaled: its walls 2.7-4.6 m off.
        let mut scan = box_scan();
        for r in &mut scan.ranges_m {
            *r *= 1.8;
        }
        let opts = PreprocessOptions {
            mount: Pose2::default(),
            ..PreprocessOptions::default()
        };
        let dropped = preprocess(&scan, &opts);
        let far = preprocess(
            &scan,
            &PreprocessOptions {
                match_max_range_m: 4.0,
                far_weight: 0.25,
                ..opts
            },
        );
        assert_eq!(far.all, dropped.all, "mapped points are unchanged");
        assert!(dropped.all.iter().all(|p| p[0].hypot(p[1]) < 3.5));
        let weights = |p: &Preprocessed, far: bool| {
            p.features
                .iter()
                .filter(|f| (f.x_m.hypot(f.y_m) >= 3.5) == far)
                .map(|f| f.weight)
                .collect::<Vec<_>>()
        };
        assert!(weights(&dropped, true).is_empty());
        let far_weights = weights(&far, true);
        assert!(far_weights.len() > 10, "{} far features", far_weights.len());
        assert!(
            far_weights.iter().all(|&w| w == 0.25 || w == 0.5),
            "{far_weights:?}"
        );
        assert!(far.features.iter().all(|f| f.x_m.hypot(f.y_m) < 4.0));
        assert!(weights(&far, false).iter().all(|&w| w >= 1.0));
    }

    #[test]
    fn max_range_and_error_codes_are_dropped() {
        let scan = LaserScan {
            stamp_s: 0.0,
            angle_min_rad: 0.0,
            angle_step_rad: 0.01,
            ranges_m: vec![0.0, 0.007, 3.6, f32::NAN, 1.0],
        };
        let p = preprocess(&scan, &PreprocessOptions::default());
        assert_eq!(p.all.len(), 1);
        // The mount offset moves it 0.15 m ahead.
        assert!((p.all[0][0] - (0.15 + 0.04f64.cos())).abs() < 1e-6);
    }

    #[test]
    fn beams_with_no_return_clear_out_to_the_set_range_only_when_asked() {
        let scan = LaserScan {
            stamp_s: 0.0,
            angle_min_rad: 0.0,
            angle_step_rad: 0.01,
            // no echo, an error code, past the range, NaN, a return, no echo
            ranges_m: vec![0.0, 0.007, 3.6, f32::NAN, 1.0, 0.0],
        };
        assert!(
            preprocess(&scan, &PreprocessOptions::default())
                .free
                .is_empty()
        );
        let opts = PreprocessOptions {
            clear_no_return_m: 3.5,
            ..PreprocessOptions::default()
        };
        let p = preprocess(&scan, &opts);
        // Three beams had no return (0, 3.6, 0); every second one is kept.
        assert_eq!(p.free.len(), 2);
        assert!((p.free[0][0] - (0.15 + 3.5)).abs() < 1e-9, "{:?}", p.free);
        let a = 0.05f64;
        assert!((p.free[1][0] - (0.15 + 3.5 * a.cos())).abs() < 1e-9);
        assert!((p.free[1][1] - 3.5 * a.sin()).abs() < 1e-9);
        assert_eq!(p.all.len(), 1);
    }
}
