//! Scan-to-map matching: correct a pose guess by fitting a lidar scan to the
//! saved map. The map becomes a likelihood field (the distance from every
//! cell to the nearest mapped obstacle); Gauss-Newton moves the pose so that
//! the scan's points fall where that distance is zero (the Hector / AMCL
//! likelihood-field idea). Points far from any mapped obstacle (things the
//! map does not hold) are left out as outliers.
//!
//! rover uses it to keep dead reckoning on the map while the particle filter
//! (the localization issue) is not built.

use crate::map::OccupancyGrid;
use crate::plan::distance_transform;
use crate::robot::Pose2;
use nalgebra::{Matrix3, Vector3};

/// Signed distance to the nearest obstacle edge of the map, metres,
/// clamped: positive in free space, negative inside obstacles.
pub struct LikelihoodField {
    width: usize,
    height: usize,
    resolution_m: f64,
    origin: (f64, f64),
    /// cos and sin of the origin's yaw, once: `sample` is the filter's hot path.
    yaw_cos_sin: (f64, f64),
    distance_m: Vec<f32>,
}

impl LikelihoodField {
    /// `max_distance_m` clamps the field: beyond it a point is an outlier anyway.
    pub fn new(grid: &OccupancyGrid, max_distance_m: f64) -> LikelihoodField {
        let (w, h) = (grid.width, grid.height);
        // A beam stops at an occupied cell's edge, half a cell before its
        // centre: measure from edges. Inside obstacles the distance is
        // negative (to the nearest free edge), so a fit cannot sink points
        // into a wall for free.
        let to_occupied = distance_transform(w, h, |x, y| grid.is_occupied(x, y));
        let to_free = distance_transform(w, h, |x, y| grid.is_free(x, y));
        let distance_m = (0..w * h)
            .map(|i| {
                let d = if grid.is_occupied(i % w, i / w) {
                    -(to_free[i] - 0.5)
                } else {
                    to_occupied[i] - 0.5
                };
                (d * grid.resolution_m).clamp(-max_distance_m, max_distance_m) as f32
            })
            .collect();
        LikelihoodField {
            width: w,
            height: h,
            resolution_m: grid.resolution_m,
            origin: (grid.origin_x_m, grid.origin_y_m),
            yaw_cos_sin: (grid.origin_yaw_rad.cos(), grid.origin_yaw_rad.sin()),
            distance_m,
        }
    }

    pub fn resolution_m(&self) -> f64 {
        self.resolution_m
    }

    /// A map point in continuous cell coordinates, 0 at the first cell's corner.
    fn cell_coords(&self, x: f64, y: f64) -> (f64, f64) {
        let (ox, oy) = self.origin;
        let (dx, dy) = (x - ox, y - oy);
        let (c, s) = self.yaw_cos_sin;
        (
            (c * dx + s * dy) / self.resolution_m,
            (-s * dx + c * dy) / self.resolution_m,
        )
    }

    /// The distance at the cell holding a map point (no interpolation:
    /// cheap, for ray marching).
    pub fn distance_at(&self, x: f64, y: f64) -> Option<f64> {
        let (u, v) = self.cell_coords(x, y);
        if !(u >= 0.0 && v >= 0.0 && u < self.width as f64 && v < self.height as f64) {
            return None;
        }
        Some(f64::from(
            self.distance_m[v as usize * self.width + u as usize],
        ))
    }

    /// Bilinear distance and its gradient (per metre) at a map point.
    pub fn sample(&self, x: f64, y: f64) -> Option<(f64, f64, f64)> {
        // 0 at the first cell's centre.
        let (u, v) = self.cell_coords(x, y);
        let (u, v) = (u - 0.5, v - 0.5);
        if !(u >= 0.0 && v >= 0.0) {
            return None;
        }
        let (i, j) = (u.floor() as usize, v.floor() as usize);
        if i + 1 >= self.width || j + 1 >= self.height {
            return None;
        }
        let (fu, fv) = (u - i as f64, v - j as f64);
        let at = |a: usize, b: usize| f64::from(self.distance_m[b * self.width + a]);
        let (d00, d10, d01, d11) = (at(i, j), at(i + 1, j), at(i, j + 1), at(i + 1, j + 1));
        let d = d00 * (1.0 - fu) * (1.0 - fv)
            + d10 * fu * (1.0 - fv)
            + d01 * (1.0 - fu) * fv
            + d11 * fu * fv;
        let du = ((d10 - d00) * (1.0 - fv) + (d11 - d01) * fv) / self.resolution_m;
        let dv = ((d01 - d00) * (1.0 - fu) + (d11 - d10) * fu) / self.resolution_m;
        // Back from cell axes to map axes.
        let (c, s) = self.yaw_cos_sin;
        Some((d, c * du - s * dv, s * du + c * dv))
    }
}

#[derive(Debug, Clone, Copy)]
pub struct ScanMatcher {
    pub max_iterations: usize,
    /// Points farther than this from the map are outliers. Rover's choice.
    pub inlier_distance_m: f64,
    /// Too few inliers and the match is not trusted.
    pub min_inliers: usize,
    /// A correction larger than this is refused (a wrong local minimum).
    pub max_correction_m: f64,
    pub max_correction_rad: f64,
    /// Damping of the Gauss-Newton step (Levenberg).
    pub damping: f64,
}

impl Default for ScanMatcher {
    fn default() -> Self {
        ScanMatcher {
            max_iterations: 12,
            inlier_distance_m: 0.15,
            min_inliers: 40,
            max_correction_m: 0.5,
            max_correction_rad: 0.35,
            damping: 1e-3,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanMatch {
    pub pose: Pose2,
    pub inliers: usize,
    pub rms_m: f64,
}

impl ScanMatcher {
    /// The fitted `p` (x, y, θ) as a pose, or `None` when it is not finite
    /// or strays past the allowed correction from `guess`.
    fn accepted(&self, guess: Pose2, p: Vector3<f64>) -> Option<Pose2> {
        let moved = ((p.x - guess.x_m).powi(2) + (p.y - guess.y_m).powi(2)).sqrt();
        let turned = super::odometry::wrap_angle(p.z - guess.theta_rad).abs();
        (p.iter().all(|v| v.is_finite())
            && moved <= self.max_correction_m
            && turned <= self.max_correction_rad)
            .then(|| Pose2 {
                x_m: p.x,
                y_m: p.y,
                theta_rad: super::odometry::wrap_angle(p.z),
            })
    }

    /// Fit `points` (robot frame, metres) to the field, starting from `guess`.
    /// `None` when the fit cannot be trusted.
    pub fn fit(
        &self,
        field: &LikelihoodField,
        guess: Pose2,
        points: &[(f64, f64)],
    ) -> Option<ScanMatch> {
        let mut p = Vector3::new(guess.x_m, guess.y_m, guess.theta_rad);
        let mut last = (0usize, f64::INFINITY);
        for _ in 0..self.max_iterations {
            let (c, s) = (p.z.cos(), p.z.sin());
            let mut h = Matrix3::zeros();
            let mut g = Vector3::zeros();
            let (mut n, mut sq) = (0usize, 0.0);
            for &(qx, qy) in points {
                let (wx, wy) = (p.x + c * qx - s * qy, p.y + s * qx + c * qy);
                let Some((d, gx, gy)) = field.sample(wx, wy) else {
                    continue;
                };
                if d.abs() > self.inlier_distance_m {
                    continue;
                }
                let j = Vector3::new(gx, gy, gx * (-s * qx - c * qy) + gy * (c * qx - s * qy));
                h += j * j.transpose();
                g += j * d;
                n += 1;
                sq += d * d;
            }
            if n < self.min_inliers {
                return None;
            }
            last = (n, (sq / n as f64).sqrt());
            let damped = h + Matrix3::identity() * (self.damping * h.trace().max(1e-9));
            let step = damped.lu().solve(&(-g))?;
            p += step;
            if step.xy().norm() < 1e-4 && step.z.abs() < 1e-4 {
                break;
            }
        }
        let pose = self.accepted(guess, p)?;
        Some(ScanMatch {
            pose,
            inliers: last.0,
            rms_m: last.1,
        })
    }
}

/// A scan point in the robot frame with the weight of its residual,
/// 1/σ² in 1/m²: far and unreliable returns count for less.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeightedPoint {
    pub x_m: f64,
    pub y_m: f64,
    pub weight_per_m2: f64,
}

/// A fit that weighs the scan against a prior pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PriorFit {
    pub pose: Pose2,
    /// Information (inverse covariance) of `pose`: the prior's plus the
    /// scan's, so a direction the scan does not pin keeps the prior's.
    pub information: Matrix3<f64>,
    pub inliers: usize,
}

/// One Gauss-Newton step of a MAP fit: the data's normal equations (`h`,
/// `g` at `p`) plus the prior's pull back to `prior`; the step and the
/// total information. `None` where they are singular.
pub(super) fn prior_step(
    p: Vector3<f64>,
    prior: Vector3<f64>,
    h: Matrix3<f64>,
    g: Vector3<f64>,
    prior_information: &Matrix3<f64>,
) -> Option<(Vector3<f64>, Matrix3<f64>)> {
    let mut off = p - prior;
    off.z = super::odometry::wrap_angle(off.z);
    let h = h + prior_information;
    let g = g + prior_information * off;
    Some((h.lu().solve(&(-g))?, h))
}

/// A step too small to go on for.
pub(super) fn converged(step: &Vector3<f64>) -> bool {
    step.xy().norm() < 1e-5 && step.z.abs() < 1e-5
}

impl ScanMatcher {
    /// The maximum a-posteriori pose: weighted point residuals on the field
    /// plus the prior `(guess, prior_information)`, by Gauss-Newton (the
    /// measurement update of an iterated EKF; Bell & Cathey 1993). Unlike
    /// [`ScanMatcher::fit`], a scan that sees one wall corrects only across
    /// it, and a scan of far, noisy points moves the pose only as much as
    /// it is worth. Points farther than `gate_m` from the map are outliers
    /// (the caller widens it with the prior's uncertainty). `None` when too
    /// few points land near the map.
    pub fn fit_with_prior(
        &self,
        field: &LikelihoodField,
        guess: Pose2,
        prior_information: &Matrix3<f64>,
        points: &[WeightedPoint],
        gate_m: f64,
    ) -> Option<PriorFit> {
        let prior = Vector3::new(guess.x_m, guess.y_m, guess.theta_rad);
        let mut p = prior;
        let mut last = (0usize, *prior_information);
        for _ in 0..self.max_iterations {
            let (c, s) = (p.z.cos(), p.z.sin());
            let mut h = Matrix3::zeros();
            let mut g = Vector3::zeros();
            let mut n = 0usize;
            for q in points {
                let (qx, qy) = (q.x_m, q.y_m);
                let (wx, wy) = (p.x + c * qx - s * qy, p.y + s * qx + c * qy);
                let Some((d, gx, gy)) = field.sample(wx, wy) else {
                    continue;
                };
                if d.abs() > gate_m {
                    continue;
                }
                let j = Vector3::new(gx, gy, gx * (-s * qx - c * qy) + gy * (c * qx - s * qy));
                h += q.weight_per_m2 * j * j.transpose();
                g += q.weight_per_m2 * d * j;
                n += 1;
            }
            if n < self.min_inliers {
                return None;
            }
            let (step, h) = prior_step(p, prior, h, g, prior_information)?;
            last = (n, h);
            p += step;
            if converged(&step) {
                break;
            }
        }
        let pose = self.accepted(guess, p)?;
        Some(PriorFit {
            pose,
            information: last.1,
            inliers: last.0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 6 m × 4 m room with a pillar, at 5 cm.
    fn room() -> OccupancyGrid {
        let mut g = OccupancyGrid::filled(120, 80, 0.05, 0);
        for x in 0..120 {
            g.set(x, 0, 100);
            g.set(x, 79, 100);
        }
        for y in 0..80 {
            g.set(0, y, 100);
            g.set(119, y, 100);
        }
        for x in 70..76 {
            for y in 30..36 {
                g.set(x, y, 100);
            }
        }
        g
    }

    /// A perfect scan of `room()` from a pose, by marching rays.
    fn scan(g: &OccupancyGrid, pose: Pose2) -> Vec<(f64, f64)> {
        (0..360)
            .filter_map(|i| {
                let a = (i as f64).to_radians();
                let mut r = 0.05;
                while r < 4.0 {
                    let (x, y) = (
                        pose.x_m + r * (pose.theta_rad + a).cos(),
                        pose.y_m + r * (pose.theta_rad + a).sin(),
                    );
                    if g.world_to_cell(x, y)
                        .is_none_or(|(cx, cy)| g.is_occupied(cx, cy))
                    {
                        return Some((r * a.cos(), r * a.sin()));
                    }
                    r += 0.01;
                }
                None
            })
            .collect()
    }

    #[test]
    fn pulls_a_wrong_guess_back_onto_the_map() {
        let g = room();
        let field = LikelihoodField::new(&g, 0.5);
        let truth = Pose2 {
            x_m: 2.0,
            y_m: 1.5,
            theta_rad: 0.3,
        };
        let points = scan(&g, truth);
        let guess = Pose2 {
            x_m: 2.08,
            y_m: 1.44,
            theta_rad: 0.35,
        };
        let m = ScanMatcher::default()
            .fit(&field, guess, &points)
            .expect("a match");
        assert!(
            (m.pose.x_m - truth.x_m).abs() < 0.02 && (m.pose.y_m - truth.y_m).abs() < 0.02,
            "{m:?}"
        );
        assert!((m.pose.theta_rad - truth.theta_rad).abs() < 0.01, "{m:?}");
    }

    #[test]
    fn too_few_points_is_no_match() {
        let g = room();
        let field = LikelihoodField::new(&g, 0.5);
        assert!(
            ScanMatcher::default()
                .fit(&field, Pose2::default(), &[(1.0, 0.0)])
                .is_none()
        );
    }
}
